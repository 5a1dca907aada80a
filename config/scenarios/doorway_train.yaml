name: doorway_train
description: "Training: the doorway at the evaluation's 15 m scale (15 x 6 m room, 0.8 m door), drawn with training seeds only (evaluation.splits.training_seed)."
generator: doorway
size: 15.0
robots: 10
params: {room_depth_frac: 0.4, door_width: 0.8}
