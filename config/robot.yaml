# Robot, sensor, noise and episode constants shared by every GIANT package and node.
# This file is the single source of truth: the cores load it as their defaults and the
# bringup passes it to every node as a ROS parameter file (nested keys become robot.radius, ...).
/**:
  ros__parameters:
    robot:
      radius: 0.2          # m, disc robot (paper)
      v_min: 0.0           # m/s, no reverse (paper)
      v_max: 1.0           # m/s
      w_max: 1.0           # rad/s, |w| <= w_max
      dt: 0.1              # s, control period
    lidar:
      beams: 120           # 360 degrees, 120 beams (paper)
      fov_deg: 360.0
      range_max: 3.5       # m
      range_min: 0.0       # m
      frames: 3            # the policy sees the last three scans
      mount_x: 0.0         # m   the LiDAR's pose in base_link (TurtleBot3 burger base_scan:
      mount_y: 0.0         # m   x = -0.032); an off-centre scan is turned into one about the
      mount_yaw: 0.0       # rad centre (giant_common.lidar_mount); sim_node raycasts from it
    noise:                 # evaluation noise of the paper, applied to what robots observe
      lidar_sigma_frac: 0.035   # Gaussian, sigma = 3.5 % of the true range
      position_m: 0.1           # uniform in [-0.1, 0.1] m per axis
      velocity_mps: 0.1         # uniform in [-0.1, 0.1] m/s (and rad/s for w)
    episode:
      goal_tolerance: 0.2  # m, centre within 0.2 m of the goal
      max_time_s: 120.0    # success only within 120 s
      path_horizon: 5      # running target = nearest path index + H
      path_window: 10      # the nearest index is searched only this many points ahead of the
                           # last one (3 m at 0.3 m spacing), so a robot pushed against a wall
                           # is not sent to its path beyond the wall; 0 = the whole path, as
                           # the paper's eq. 3 (giant_local_nav.observation.PathProgress)
    localisation:          # map pose without tf2 (giant_common.localisation), for planner_node,
                           # tracker_node and local_nav_node
      pose_topic: ""       # "" = odometry is the map pose (the simulator); amcl_pose = correct
                           # odometry by AMCL's / slam_toolbox's PoseWithCovarianceStamped, as
                           # tf's map -> odom would (relative to the robot's namespace)
      before_first_pose: odom   # no map pose yet: odom (use odometry) | stop (not localised)
      max_correction_age_s: 0.0 # a correction older than this (odometry time) stops the robot;
                           # 0 = never (AMCL publishes only after the robot has moved)
      history_s: 2.0       # s of odometry kept to place late map poses
