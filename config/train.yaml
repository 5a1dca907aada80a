# giant_train defaults. PPO hyperparameters and reward are the paper's Table I; everything
# marked "ours" is a CPU-efficiency or sample-efficiency choice documented in the README.
seed: 0
variant: giant                 # giant | no_gp | no_gnn | drl_nav (the DRL-Nav baseline: config/drl_nav.yaml)
device: auto                   # auto (GPU when present) | cpu | cuda
threads: 2                     # torch CPU threads
env:
  worlds: 32                   # worlds stepped together (ours)
  max_robots: 24               # robot slots per world (ours; a policy trained with at most 16
                               # collided in 20-robot crowds: README, Results)
  scenarios: [random, circle, plus, doorway, room, hallway]   # the paper's six, at 10 m
  robots:                      # robot count drawn uniformly per episode (ours: curriculum range)
    random: [6, 16]
    circle: [8, 24]
    plus: [4, 8]
    doorway: [4, 10]
    room: [4, 10]
    hallway: [4, 10]
  max_episode_s: 60.0          # time limit of a training episode (truncation, not terminal)
  noise: true                  # the paper's observation noise (LiDAR 3.5 %, +-0.1 m, +-0.1 m/s)
reward:                        # paper, Table I
  goal: 15.0
  collision: -25.0
  social: -0.25                # r_s, times (PS - d_min) / PS within the personal space
  personal_space: 0.3          # PS, m (surface distance to the nearest other robot)
  progress: 2.5                # r_p, times the decrease of the distance to the running target
ppo:                           # paper, Table I (+ rollout and minibatch sizes: ours)
  lr_actor: 2.0e-5
  lr_critic: 4.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  epochs: 10
  clip: 0.2
  entropy: 0.0
  rollout_steps: 32            # control steps per world between updates
  minibatch: 4096
  max_grad_norm: 0.5
  critic_warmup_updates: 5     # value-only updates after the BC warm start (ours)
  robot_steps: 4.5e+6          # PPO budget in robot-steps (about 1.6 h at ~790/s on 2 cores)
  init_log_std: -2.3           # action std exp(-2.3) = 0.1 when PPO starts from the BC actor (ours)
bc:                            # behaviour-cloning / DAgger warm start from a privileged expert (ours)
  expert: nh-orca              # nh-orca (the baseline, true states) | potential_field (built-in controller)
  robot_steps: 1.5e+6          # robot-steps of expert-labelled data collected
  beta_start: 1.0              # probability of executing the expert's action (DAgger mixing)
  beta_end: 0.0
  lr: 1.0e-3
  epochs: 4                    # gradient steps per round = epochs x new samples / minibatch
  buffer_size: 400000          # DAgger's aggregated dataset (most recent samples; 0 = none)
  minibatch: 2048
  rollout_steps: 32
checkpoint_every: 10           # updates between checkpoints
output_dir: results/train      # checkpoints, CSV log, curves
