name: gen_door_deep
description: "Generalisation only (config/generalisation.yaml; never trained, tuned or selected on): the doorway with a deeper room (room_depth_frac 0.55 against 0.4) and a 0.9 m door, 12 robots."
generator: doorway
size: 15.0
robots: 12
params: {room_depth_frac: 0.55, door_width: 0.9}
