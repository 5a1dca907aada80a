# The paper's recipe (Table I), the anchor the shipped recipe (train.yaml) is measured
# against (`giant_bench train`, learning curves in results/train/curves). PPO from scratch,
# no warm start, 10 epochs per rollout, the paper's learning rates, discounts, clip and
# reward, on the paper's six training scenarios. What the paper does not state (the number
# of worlds, rollout and minibatch sizes, robot counts) is the same as in train.yaml, so the
# two recipes differ only in what the README lists.
seed: 0
variant: giant                 # giant | no_gp | no_gnn
device: auto
threads: 2                     # torch CPU threads of the updates
collect_threads: 1             # ... and while stepping the worlds (small batches: one is faster)
env:
  worlds: 32
  max_robots: 24
  scenarios: [random, circle, plus, doorway, room, hallway]   # the paper's six, at 10 m
  robots:
    random: [6, 16]
    circle: [8, 24]
    plus: [4, 8]
    doorway: [4, 10]
    room: [4, 10]
    hallway: [4, 10]
  max_episode_s: 60.0
  noise: true
reward:                        # paper, Table I
  goal: 15.0
  collision: -25.0
  social: -0.25
  personal_space: 0.3
  progress: 2.5
ppo:                           # paper, Table I
  lr_actor: 2.0e-5
  lr_critic: 4.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  epochs: 10
  clip: 0.2
  entropy: 0.0
  rollout_steps: 32
  minibatch: 4096
  max_grad_norm: 0.5
  critic_warmup_updates: 0
  robot_steps: 2.0e+7
  init_log_std: -1.0           # unused without a warm start (the network's own initial std)
  critic_scale: 1.0            # the critic has the actor's structure (paper)
bc:
  expert: nh-orca
  robot_steps: 0               # no warm start: the paper trains PPO from scratch
  beta_start: 1.0
  beta_end: 0.0
  lr: 1.0e-3
  epochs: 4
  minibatch: 2048
  rollout_steps: 32
  buffer_size: 400000
max_wall_h: 2.0                # the same wall-clock budget as the shipped recipe
checkpoint_every: 10
snapshot_every_s: 1800         # actor snapshots for the learning curve
output_dir: results/train/paper_recipe
