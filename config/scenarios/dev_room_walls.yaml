name: dev_room_walls
description: "Development only (never trained on): a walled 15 x 15 m area with 24 randomly placed walls (training's largest room has 16) and 20 robots; for the dev suite (config/dev_suite.yaml) on development seeds."
generator: room
size: 15.0
robots: 20
params: {walls: 24, wall_length: [1.0, 3.0]}
