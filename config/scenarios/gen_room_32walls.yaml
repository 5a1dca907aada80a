name: gen_room_32walls
description: "Generalisation only (config/generalisation.yaml; never trained, tuned or selected on): a walled 15 x 15 m area with 32 random walls (training at most 16, the dev suite 24) and 16 robots."
generator: room
size: 15.0
robots: 16
params: {walls: 32, wall_length: [1.0, 3.0]}
