# Tunables of the NH-ORCA and GA3C-CADRL baselines (giant_experiments.baselines).
# Robot size, limits and dt come from robot.yaml; only what is specific to a baseline is here.
# Read by giant_experiments.baselines.config.load_baseline_config (the cores' defaults) and
# usable as a ROS parameter file by any node that runs a baseline (nested keys become
# nh_orca.tracking_time_s, ...).
/**:
  ros__parameters:
    nh_orca:
      # Non-holonomic extension (Alonso-Mora et al. 2010)
      tracking_time_s: 0.4        # T: the robot turns onto ORCA's holonomic velocity within T
      tracking_error_m: 0.1       # E: largest tracking error allowed; every radius grows by E
      min_tracking_error_m: 0.01  # E shrinks down to this when the robot is already closer than
                                  # r + E to a wall (or than half the gap to a neighbour)
      safety_margin_m: 0.05       # extra radius on top of E, against the +-0.1 m position noise
                                  # (0.05 m: circle-40 collisions 43 % -> 10 %, 3 seeds)
      polygon_samples: 32         # directions sampled for the allowed-velocity polygon
      # ORCA (RVO2 through pyrvo)
      time_horizon_s: 3.0         # tau for other robots: avoid collisions this far ahead
      time_horizon_obst_s: 1.0    # tau for static obstacles
      neighbor_dist_m: 5.0        # other robots farther than this are ignored
      max_neighbors: 10           # at most this many closest robots get an ORCA line
      # Static obstacles from the scenario geometry
      wall_half_thickness_m: 0.02 # a wall segment becomes a rectangle this thick per side
      disc_sides: 12              # a round obstacle becomes a circumscribed polygon
      # Preferred velocity: towards the running target at v_max ...
      goal_slowdown_m: 0.5        # ... slowing linearly within this distance of the final goal
    ga3c_cadrl:
      model: ""                   # converted checkpoint (.npz); "" = the shipped ga3c_cadrl.npz
      max_others: 19              # agents fed to the LSTM (closest ones; 19 = the input size,
                                  # as the authors evaluate this checkpoint)
      sensing_horizon_m: .inf     # other agents farther than this (centre distance) are unseen
      pref_speed_mps: 0.0         # the network's preferred speed input; 0 = robot v_max
      radius_inflation_m: 0.0     # added to the robot radius the network is told about
      turn_time_s: 0.0            # heading change -> w = change / turn_time_s (0 = one control
                                  # period dt: the change is made within a step, as trained)
      w_max_radps: 5.236          # turn-rate limit for this method: the paper lets GA3C-CADRL
                                  # turn at up to 5.23 rad/s (= (pi/6) / 0.1 s) to match its
                                  # action set; the harness applies it to the robots via
                                  # policy_api.robot_params_for (0 = robot.yaml's w_max)
      # Static obstacles as chains of static discs (zero-velocity agents), as the paper did
      wall_disc_radius_m: 0.1     # radius of the discs along each wall segment
      wall_disc_spacing_m: 0.1    # centre spacing along the wall (<= radius leaves no gaps)
      wall_range_m: 2.0           # discs whose surface is farther than this are left out
      wall_sectors: 16            # the nearest disc in each of this many directions is shown ...
      max_wall_discs: 8           # ... and of those at most this many, the nearest first
