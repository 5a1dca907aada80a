name: dev_door_narrow_crowd
description: "Development only (never trained on): the 15 x 6 m doorway room with the 0.8 m door and 20 robots, more than any training world or table cell; for the dev suite (config/dev_suite.yaml) on development seeds."
generator: doorway
size: 15.0
robots: 20
params: {room_depth_frac: 0.4, door_width: 0.8}
