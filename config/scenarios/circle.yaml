name: circle
description: "Training: 24 robots on a 10 m diameter circle, each going to the opposite point."
generator: circle
size: 10.0
robots: 24
params: {radius_frac: 0.5}
