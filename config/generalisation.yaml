# Layouts no training world, dev-suite cell or table cell uses (issue 21, "beyond the table"):
# other door widths and depths, rooms with more walls, a narrower corridor (1.8 m), more robots than
# any training world (training worlds hold at most 24). Development seeds 300000 and up,
# which nothing else draws (the dev suite starts at 100000 and needs 4 per cell). Run with
#   giant_eval --method giant --suite config/generalisation.yaml --json results/generalisation/giant.json
# The robots' own LiDAR trackers give the neighbours, as in the running stack and the table.
seed: 300000
neighbours: tracker
noise: paper
workers: 2
success_min: 0.90              # issue 21's target for unseen layouts, per cell
collision_max: 0.02
cells:
  - {scenario: gen_door_1m0, agents: 15, episodes: 10}
  - {scenario: gen_door_deep, agents: 12, episodes: 10}
  - {scenario: gen_room_32walls, agents: 16, episodes: 10}
  - {scenario: gen_corridor_1m8, agents: 12, episodes: 10}
  - {scenario: gen_random_32, agents: 32, episodes: 10}
