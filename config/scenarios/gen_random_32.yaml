name: gen_random_32
description: "Generalisation only (config/generalisation.yaml; never trained, tuned or selected on): 12 round obstacles (the table's 8) in the walled 15 x 15 m square with 32 robots, more than any training world holds (24)."
generator: random
size: 15.0
robots: 32
params: {obstacles: 12, obstacle_radius: [0.25, 0.75]}
