# The DRL-Nav baseline (Long et al. 2018, "Towards optimally decentralized multi-robot
# collision avoidance via deep reinforcement learning"), retrained with giant_train
# (`giant_train --variant drl_nav`). This file is the one source of its observation, network
# and reward: training reads it, and the run-time policy (giant_experiments.baselines.drl_nav)
# checks a model's metadata against it. Robot limits, dt and the running-target horizon H
# come from robot.yaml; PPO / DAgger hyperparameters from train.yaml (shared with GIANT).
# Usable as a ROS parameter file (nested keys become observation.beams, ...).
/**:
  ros__parameters:
    model: ""                   # ONNX file; "" = the shipped giant_local_nav/models/drl_nav.onnx
    observation:                # o = [3 stacked scans, local goal, own velocity] (the paper)
      beams: 512                # the paper's LiDAR: 512 beams ...
      fov_deg: 180.0            # ... over the front 180 degrees ...
      range_max: 4.0            # ... up to 4 m; scans are divided by this -> [0, 1]
      frames: 3                 # the last three scans, oldest first
      goal_distance_clip: 10.0  # m; the local goal (running target on the A* path) reads at
                                # most this far, as GIANT's (only matters off the path)
    network:                    # the paper's Fig. 3; actor and critic have this shape each
      conv1_channels: 32        # Conv1D 32 filters, kernel 5, stride 2, ReLU
      conv1_kernel: 5
      conv1_stride: 2
      conv2_channels: 32        # Conv1D 32 filters, kernel 3, stride 2, ReLU
      conv2_kernel: 3
      conv2_stride: 2
      conv_padding: 1           # zero padding of both convolutions (the paper does not state
                                # it; 1 as in the public PyTorch re-implementation: 512 -> 255
                                # -> 128 positions)
      scan_features: 256        # FC 256, ReLU, then concat local goal and velocity ...
      hidden: 128               # ... FC 128, ReLU; heads: v = sigmoid, w = tanh (mean action)
      log_std_init: -1.0        # learned state-independent log std of the Gaussian policy
    reward:                     # the paper's eq. (4)-(6), terms added
      goal: 15.0                # r_arrival on reaching the goal
      collision: -15.0          # r_collision on touching anything
      progress: 2.5             # w_g, times the decrease of the distance to the local goal
      rotation: -0.1            # w_w, times |w| (rad/s) ...
      rotation_threshold: 0.7   # ... when |w| > this (rad/s)
