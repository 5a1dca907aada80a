name: gen_corridor_1m8
description: "Generalisation only (config/generalisation.yaml; never trained, tuned or selected on): the 15 m corridor 1.8 m wide (the table and training 2.5 m, the plus crossing 2.0 m), 12 robots swap ends."
generator: hallway
size: 15.0
robots: 12
params: {width: 1.8}
