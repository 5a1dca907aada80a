# The recipe the shipped DRL-Nav baseline (giant_local_nav/models/drl_nav.onnx) was trained
# with, as its model card records it: `giant_train --config config/train_drl_nav.yaml`
# reproduces it. Its own file so that changing GIANT's recipe (train.yaml) does not change
# the baseline's. PPO hyperparameters are the paper's Table I (shared by both papers' PPO);
# the DAgger warm start from NH-ORCA is ours, as for GIANT.
seed: 0
variant: drl_nav
device: auto
threads: 2                     # torch CPU threads of the updates
collect_threads: 1             # ... and while stepping the worlds (small batches: one is faster)
env:
  worlds: 32
  max_robots: 16
  scenarios: [random, circle, plus, doorway, room, hallway]
  robots:
    random: [6, 16]
    circle: [6, 16]
    plus: [4, 8]
    doorway: [3, 8]
    room: [4, 10]
    hallway: [4, 10]
  max_episode_s: 60.0
  noise: true
reward:                        # GIANT's section; the DRL-Nav task uses config/drl_nav.yaml's
  goal: 15.0
  collision: -25.0
  social: -0.25
  personal_space: 0.3
  progress: 2.5
ppo:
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
  critic_warmup_updates: 5
  robot_steps: 1.0e+6
  init_log_std: -2.3
bc:
  expert: nh-orca
  robot_steps: 1.5e+6
  beta_start: 1.0
  beta_end: 0.0
  lr: 1.0e-3
  epochs: 4
  minibatch: 2048
  rollout_steps: 32
  buffer_size: 200000
checkpoint_every: 10
output_dir: results/train/drl_nav
