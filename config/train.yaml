# giant_train defaults: the shipped recipe. PPO's objective, discounts, clip, learning rates
# and the reward are the paper's Table I (config/train_paper.yaml is that recipe in full, the
# anchor `giant_bench train` and the learning curves compare against). Every "ours" below is
# a change for more learning per wall-clock hour on two CPU cores; the README lists them.
seed: 0
variant: giant                 # giant | no_gp | no_gnn (DRL-Nav: config/train_drl_nav.yaml)
device: auto                   # auto (GPU when present) | cpu | cuda
threads: 2                     # torch CPU threads of the updates
collect_threads: 1             # ... and while stepping the worlds (small batches: one is faster)
env:
  worlds: 32                   # worlds stepped together (ours)
  max_robots: 24               # robot slots per world (ours)
  # the paper's six at 10 m, plus (ours) the doorway at the evaluation's 15 m scale and
  # crowd sizes and a larger walled room: the places the policy alone failed
  scenarios: [random, circle, plus, doorway, room, hallway, doorway_train, room_train]
  curriculum: uniform          # uniform | adaptive (ours: drawn as floor + 1 - recent success)
  curriculum_floor: 0.1        # adaptive: the weight a fully solved scenario keeps
  curriculum_horizon: 200      # adaptive: robot-episodes the success average spans
  robots:                      # robot count drawn uniformly per episode (ours)
    random: [6, 16]
    circle: [8, 24]
    plus: [4, 8]
    doorway: [4, 10]
    room: [4, 10]
    hallway: [4, 10]
    doorway_train: [5, 16]
    room_train: [8, 16]
  max_episode_s: 60.0          # time limit of a training episode (truncation, not terminal)
  noise: true                  # the paper's observation noise (LiDAR 3.5 %, +-0.1 m, +-0.1 m/s)
reward:                        # paper, Table I, plus r_static (ours)
  goal: 15.0
  collision: -25.0
  social: -0.25                # r_s, times (PS - d_min) / PS within the personal space
  personal_space: 0.3          # PS, m (surface distance to the nearest other robot)
  progress: 2.5                # r_p, times the decrease of the distance to the running target
  static: -0.25                # ours: r_s's shape for the nearest wall or obstacle closer than
  static_margin: 0.15          # this (m); 0 = the paper's reward (run r4 against r2, dev split)
ppo:                           # paper, Table I, except where marked
  lr_actor: 2.0e-4             # ours (paper 2e-5): 10x the step size for 1/10 of the epochs, so
                               # that a sample moves the policy about as far as in the paper
  lr_critic: 1.0e-3            # ours (paper 4e-4), for the same reason, capped for stability
  gamma: 0.99
  gae_lambda: 0.95
  epochs: 1                    # ours (paper: 10): the update was 85 % of the paper recipe's
                               # time while the policy moved little per update (median KL 0.003)
  clip: 0.2
  entropy: 0.0
  rollout_steps: 64            # control steps per world between updates (ours)
  minibatch: 4096              # as the paper recipe's (ours): about 4 gradient steps per update
  max_grad_norm: 0.5
  critic_warmup_updates: 5     # value-only updates after the warm start (ours)
  robot_steps: 4.0e+7          # PPO budget; max_wall_h ends the run first on 2 cores
  init_log_std: -2.3           # action std exp(-2.3) = 0.1 when PPO starts from the BC actor (ours)
  critic_scale: 0.5            # ours: critic widths half the actor's (a quarter of its FLOPs)
bc:                            # DAgger warm start from a privileged expert (ours)
  expert: nh-orca              # nh-orca (the baseline, true states) | nh-orca-safe (the same behind
                               # the safety layer) | potential_field (built-in controller)
  robot_steps: 1.0e+6          # robot-steps of expert-labelled data collected
  beta_start: 1.0              # probability of executing the expert's action (DAgger mixing)
  beta_end: 0.0
  lr: 1.0e-3
  epochs: 4                    # gradient steps per round = epochs x new samples / minibatch
  buffer_size: 400000          # DAgger's aggregated dataset (most recent samples; 0 = none)
  minibatch: 2048
  rollout_steps: 32
max_wall_h: 2.0                # cap on training + dev-suite time over all resumes (the budget);
                               # no 3 h run (r2, r4) had its best dev-suite snapshot after 2.0 h
checkpoint_every: 10           # updates between checkpoints
snapshot_every_s: 1800         # actor snapshots (dev-split learning curve, checkpoint choice)
output_dir: results/train
