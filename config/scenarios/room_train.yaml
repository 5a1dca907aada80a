name: room_train
description: "Training: a walled 15 x 15 m area with 16 randomly placed walls, at the evaluation's crowd sizes (walls close to the paths)."
generator: room
size: 15.0
robots: 12
params: {walls: 16, wall_length: [1.0, 3.0]}
