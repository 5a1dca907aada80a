name: circle_eval
description: "Evaluation: robots on a circle of radius 7.5 m (15 m scale); the table uses 10, 20 and 40 robots."
generator: circle
size: 15.0
robots: 20
params: {radius_frac: 0.5}
