name: corridor_eval
description: "Evaluation: the narrow corridor (the hallway at 15 m length, 2.5 m wide), robots swap ends; the table uses 8, 12 and 16 robots."
generator: hallway
size: 15.0
robots: 12
params: {width: 2.5}
