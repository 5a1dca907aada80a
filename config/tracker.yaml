# giant_tracker: LiDAR dynamic-cluster detection and tracking (tracker_node).
# This one file is both the core's defaults (giant_tracker.params.load_params) and the node's
# --params-file; nested keys become dotted ROS parameters (kalman.accel_sigma, ...).
# The sensor's noise model (noise.*) and the fleet's robot radius (robot.radius) are NOT
# repeated here: they are read from config/robot.yaml, the single source of those constants.
tracker_node:
  ros__parameters:
    node:                          # ROS adapter only (giant_tracker.node)
      use_map: true                # subscribe /map (reliable, transient local) as static background
      map_topic: /map              # absolute topic of the nav_msgs/OccupancyGrid
      odom_max_age_s: 0.25         # a scan uses the odometry closest in stamp, at most this far off
      warn_throttle_s: 2.0         # s between repeated warnings about malformed messages
      marker_height_m: 0.3         # height of the RViz cylinder drawn per track
      max_map_cells: 16000000      # larger maps are refused (static returns are then accumulated;
                                   # 4000 x 4000 costs ~5 s and 1.4 GB to prepare; 0 = no limit)
    scan:
      max_range_m: 0.0             # ignore returns beyond this (0: the scan's own range_max)
      no_return_margin_m: 0.01     # returns within this of range_max are "no return" (sim convention)
    ego:                           # the robot's own pose, fused from odometry pose + twist
      filter: true                 # smooth the odometry pose with its twist (sim pose noise is i.i.d.)
      heading_sigma_rad: 0.002     # assumed noise of the odometry heading (the sim adds none)
      jump_m: 0.8                  # pose innovation above this = teleport/reset: tracks are cleared
      jump_rad: 0.8                # heading innovation above this = reset as well
      max_gap_s: 1.0               # a pause between scans longer than this resets the tracker
    segmentation:
      gap_m: 0.25                  # consecutive returns further apart than gap_m + frac*range split
      gap_range_frac: 0.06         # range-proportional part of the split gap (LiDAR noise grows)
      min_points: 1                # smallest cluster that may update an existing track
      min_points_birth: 2          # smallest cluster that may start a new track
      max_extent_m: 1.0            # wider clusters are structure (walls), never moving objects
      disc_centre: true            # estimate a cluster's centre as a disc of robot.radius (fleet)
      split_reach_m: 0.2           # a run covering several tracks' predicted discs is cut between
                                   # them; returns within this of a disc surface belong to it
    background:
      point_tol_m: 0.12            # a return within this (+ range term) of the background is static
      point_tol_range_frac: 0.04   # range-proportional part of that tolerance
      static_fraction: 0.5         # a cluster whose share of static returns reaches this is static
      icp_iterations: 4            # ICP iterations aligning an ambiguous cluster to the background
      icp_max_shift_m: 0.25        # an alignment needing a larger shift is rejected (not static)
      icp_max_rot_rad: 0.15        # same for the rotation
      icp_inlier_m: 0.3            # correspondences further than this are outliers (rejected)
      occupied_threshold: 50       # OccupancyGrid cells >= this are occupied (unknown -1 is not)
      accum_resolution_m: 0.1      # cell of the accumulated static map used without /map
      accum_min_hits: 4.0          # decayed hit count from which an accumulated cell is static
      accum_half_life_s: 20.0      # half-life of accumulated hits
      accum_grid_m: 40.0           # side of the square accumulation window (re-centred on demand)
      accum_static_share: 0.3      # without a map, a cluster with this share of accumulated static
                                   # returns is background (a newly seen part of a known surface)
      free_margin_m: 0.15          # beams mark space free up to this (+ 3 sigma of range noise)
                                   # short of their return
      free_min_count: 2.0          # a cell seen free this often (decayed) ...
      free_max_static_hits: 1.0    # ... and holding fewer static hits is "where beams passed"
    kalman:                        # IMM of two coordinated-turn filters (x, y, vx, vy, omega)
      accel_sigma: 0.3             # m/s^2, white-noise acceleration of the steady mode
      omega_accel_sigma: 0.2       # rad/s^2, white-noise angular acceleration, steady mode
      manoeuvre_accel_sigma: 2.0   # m/s^2, the same for the manoeuvre mode (brake, start)
      manoeuvre_omega_accel_sigma: 1.0  # rad/s^2, manoeuvre mode
      p_manoeuvre_start: 0.01      # per-step probability steady -> manoeuvre
      p_manoeuvre_end: 0.3         # per-step probability manoeuvre -> steady
      omega_max: 1.5               # rad/s, |omega| is clipped to this
      init_vel_sigma: 0.6          # m/s, velocity std of a newborn track
      init_omega_sigma: 0.2        # rad/s, turn-rate std of a newborn track
      meas_floor_m: 0.03           # m, smallest measurement std (shape and discretisation)
    association:
      gate_chi2: 11.8              # Mahalanobis gate, chi-square with 2 dof (11.8 = 99.7 %)
      gate_max_m: 0.8              # and never further than this from the prediction
    lifecycle:
      confirm_hits: 2              # a track is born (published) after this many associated scans
      tentative_timeout_s: 0.25    # an unconfirmed track dies when unseen this long
      confirmed_timeout_s: 1.0     # a confirmed track dies when unseen this long (occlusions)
      output_max_coast_s: 0.0      # publish a track while unseen at most this long (0: only
                                   # tracks seen in this scan; raise to keep occluded robots)
      min_displacement_m: 0.3      # motion evidence: a track must have moved this far to be
      require_motion_with_map: false   # dynamic; required without a map, optional with one
      merge_distance_m: 0.25       # two tracks closer than this are one object: the younger goes
      free_space_hits: 2           # without a map, a track must also stand where beams passed
                                   # (observed free space) in this many scans to be born
      require_disc_shape: true     # with disc_centre, a track must also (map or not) fit a disc of
      max_disc_misfit: 3.0         # robot.radius: mean normalised squared residual <= this (~1
                                   # for a disc; walls missing from the map score far higher)
