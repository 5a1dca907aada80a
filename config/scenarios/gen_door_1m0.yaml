name: gen_door_1m0
description: "Generalisation only (config/generalisation.yaml; never trained, tuned or selected on): the 15 x 6 m doorway room with a 1.0 m door (training 0.8 m and others, the dev suite 1.2 m) and 15 robots."
generator: doorway
size: 15.0
robots: 15
params: {room_depth_frac: 0.4, door_width: 1.0}
