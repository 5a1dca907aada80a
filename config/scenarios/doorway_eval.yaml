name: doorway_eval
description: "Evaluation: the doorway at 15 m scale (15 x 6 m room, 0.8 m door); the table uses 5, 10 and 15 robots."
generator: doorway
size: 15.0
robots: 10
params: {room_depth_frac: 0.4, door_width: 0.8}
