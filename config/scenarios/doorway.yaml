name: doorway
description: "Training: 5 robots leave a 10 x 4 m room through a door twice the robot diameter (0.8 m) wide."
generator: doorway
size: 10.0
robots: 5
params: {room_depth_frac: 0.4, door_width: 0.8}
