# The development suite: what giant_train evaluates each actor snapshot on (snapshot_every_s)
# for the dev-split learning curve and the choice of the shipped checkpoint
# (giant_experiments/training/dev_suite.py). Development seeds only: episode k of every cell
# uses seed `seed + k`, which must lie in 100000 .. 2**20 - 1 (splits.py: never the test
# split, never a training layout). The policy alone (no safety layer).
seed: 100000
# truth (ground-truth neighbours with the paper's noise), not the robot's own LiDAR tracker:
# the tracker makes an episode about 3x slower, too slow to evaluate every snapshot; the
# curve therefore does not see the tracker's cost at the door (issue 21: about 17 points in
# doorway-15), which the table (tracker) does.
neighbours: truth
noise: paper                   # paper (the paper's observation noise) | none
workers: 2                     # evaluation processes (training waits for them)
collision_weight: 1.0          # selection score = overall success - this x overall collision
# About 2-3 CPU-minutes per evaluation on 2 cores. Table cells where the policy alone is
# weak, then layouts no training world uses (config/scenarios/dev_*.yaml: other door
# widths, more robots than any training world, rooms with more walls).
cells:
  - {scenario: doorway_eval, agents: 15, episodes: 4}
  - {scenario: doorway_eval, agents: 10, episodes: 4}
  - {scenario: corridor_eval, agents: 12, episodes: 4}
  - {scenario: circle_eval, agents: 20, episodes: 3}
  - {scenario: random_eval, agents: 20, episodes: 3}
  - {scenario: dev_door_wide, agents: 18, episodes: 3}
  - {scenario: dev_door_narrow_crowd, agents: 20, episodes: 3}
  - {scenario: dev_room_walls, agents: 20, episodes: 4}
