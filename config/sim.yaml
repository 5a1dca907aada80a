# sim_node parameters (also the simulator core's defaults: giant_sim.params.sim_params()).
sim_node:
  ros__parameters:
    scenario: circle_eval       # a name from config/scenarios/ or a path to a scenario YAML
    agents: 0                   # robot count; 0 keeps the scenario's own count
    seed: 0                     # layout and noise seed (episodes are reproducible)
    scale: 1.0                  # multiplies the scenario size
    noise: true                 # the paper's observation noise on scan and odom
    substeps: 4                 # physics substeps per 0.1 s control step
    clock_mode: realtime        # realtime | lockstep
    real_time_factor: 1.0       # realtime mode: sim seconds per wall second
    lockstep_timeout_s: 1.0     # lockstep: wall seconds to wait for missing cmd_vel
    lockstep_republish_s: 0.2   # lockstep: re-send the current step's messages this often while waiting
    cmd_timeout_s: 0.5          # watchdog: sim seconds without cmd_vel -> that robot stops
    map_resolution: 0.05        # m per cell of the published /map
    no_return: "inf"            # LaserScan value for beams without a return: inf (REP 117) | max
    publish_ground_truth: true  # /<ns>/ground_truth (noise-free), for evaluation only
    exit_when_done: false       # shut down once every robot has arrived or collided
    warn_throttle_s: 2.0        # minimum seconds between repeated warnings of one kind
    start_paused: false         # publish step 0 (map, goals, odom; scans only once started) and wait
                                # for the ~/start service (std_srvs/Trigger) before the first step
    hold_when_done: false       # stop stepping once the episode is over: every robot arrived or
                                # collided, or the time limit passed (the state stays published)
    max_time_s: 0.0             # hold_when_done time limit in sim seconds; 0 = robot.yaml episode.max_time_s
    scan_drop_fraction: 0.0     # fault injection: share of scans not published (seeded by seed;
                                # lockstep does not wait for the robots whose scan was dropped)
    # Localisation tests (giant_sim.localisation_sim); both off: nothing changes. The LiDAR's
    # mount pose is robot.yaml's lidar.mount_x/mount_y/mount_yaw (sim_node raycasts from it and
    # publishes the scan in <ns>/laser when it is off-centre).
    odom_drift:                 # odometry drifts as wheel odometry does (only while driving)
      enabled: false
      scale_sigma: 0.02         # initial distance-scale error, N(0, sigma) per robot (seeded)
      scale_walk: 0.005         # its random walk per sqrt(m) driven
      curvature_sigma: 0.03     # initial heading bias in rad per m driven, N(0, sigma) per robot
      curvature_walk: 0.02      # its random walk, rad/m per sqrt(m) driven
    amcl_pose:                  # <ns>/amcl_pose (geometry_msgs/PoseWithCovarianceStamped, frame map)
      enabled: false
      rate_hz: 5.0              # measurements of the true pose per sim second
      latency_s: 0.2            # published this long after its stamp (AMCL is late)
      position_sigma_m: 0.03    # Gaussian noise per axis (and the published covariance)
      yaw_sigma_rad: 0.02
