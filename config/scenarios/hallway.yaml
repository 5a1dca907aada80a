name: hallway
description: "Training: a 10 m long, 2.5 m wide hallway; 8 robots start at both ends and swap ends."
generator: hallway
size: 10.0
robots: 8
params: {width: 2.5}
