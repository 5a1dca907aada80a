name: plus
description: "Training: two crossing 2 x 10 m corridors (a plus); 4 robots go from an arm's end to the opposite one."
generator: plus
size: 10.0
robots: 4
params: {width: 2.0}
