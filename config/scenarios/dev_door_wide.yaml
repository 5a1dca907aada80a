name: dev_door_wide
description: "Development only (never trained on): the 15 x 6 m doorway room with a wider 1.2 m door and 18 robots, more than any table cell; for the dev suite (config/dev_suite.yaml) on development seeds."
generator: doorway
size: 15.0
robots: 18
params: {room_depth_frac: 0.4, door_width: 1.2}
