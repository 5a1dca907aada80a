name: random
description: "Training: 8 round obstacles and 25 robots at random inside a walled 10 x 10 m square."
generator: random
size: 10.0
robots: 25
params: {obstacles: 8, obstacle_radius: [0.25, 0.75]}
