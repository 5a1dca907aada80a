name: room
description: "Training: 8 robots in a walled 10 x 10 m area with 10 randomly placed walls."
generator: room
size: 10.0
robots: 8
params: {walls: 10, wall_length: [1.0, 3.0]}
