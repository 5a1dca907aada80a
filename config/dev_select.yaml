# Choosing between finished training runs (giant_eval --suite config/dev_select.yaml --model
# ...): the development suite's cells (config/dev_suite.yaml) with three times its episodes, on
# development seeds of their own (120000 + k), so that the choice between two runs' best
# snapshots is not made on the episodes that chose each snapshot. The policy alone.
seed: 120000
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
  - {scenario: doorway_eval, agents: 15, episodes: 12}
  - {scenario: doorway_eval, agents: 10, episodes: 12}
  - {scenario: corridor_eval, agents: 12, episodes: 12}
  - {scenario: circle_eval, agents: 20, episodes: 9}
  - {scenario: random_eval, agents: 20, episodes: 9}
  - {scenario: dev_door_wide, agents: 18, episodes: 9}
  - {scenario: dev_door_narrow_crowd, agents: 20, episodes: 9}
  - {scenario: dev_room_walls, agents: 20, episodes: 12}
