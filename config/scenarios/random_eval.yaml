name: random_eval
description: "Evaluation: 8 round obstacles in a walled 15 x 15 m square; the table uses 10, 20 and 40 robots."
generator: random
size: 15.0
robots: 20
params: {obstacles: 8, obstacle_radius: [0.25, 0.75]}
