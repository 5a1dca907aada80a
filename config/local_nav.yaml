# local_nav_node (giant_local_nav): the learned GIANT local policy.
# This one file is both the node's --params-file and the defaults of the package's cores
# (giant_local_nav.params), so training, evaluation and the node read the same values.
# Robot limits, the LiDAR geometry the model sees and the running-target horizon H are NOT
# repeated here: they come from robot.yaml (robot.*, lidar.*, episode.path_horizon,
# episode.path_window).
local_nav_node:
  ros__parameters:
    variant: giant            # giant | no_gp | no_gnn (the paper's full model and its ablations)
    model: ""                 # ONNX file; "" = the shipped share/giant_local_nav/models/<variant>
    # Which robots: robot_namespaces or num_robots (see README, giant_common.ros), deliberately
    # not set here: which robots is the caller's choice (`-p num_robots:=3`; a -p wins over
    # every params file).
    neighbour_source: tracker  # tracker (tracker_node's tracked_clusters topic) | none
    stale_timeout_s: 0.5      # scan/odom older than this -> zero Twist
    batch_window_s: 0.01      # pending scans of several robots are batched for this long at most
    arrival_margin_m: 0.15    # stop when odometry reads the goal within episode.goal_tolerance minus
                              # this: the worst odometry error (sim: 0.1 m per axis), so a noisy
                              # reading never parks a robot whose true centre is still outside
    goal_hysteresis_m: 0.15   # once stopped at the goal, stay stopped until odometry reads it
                              # farther than the stop distance + this (noise would restart it)
    onnx_threads: 1           # onnxruntime intra-op threads (one core per policy process)
    plan_goal_tolerance_m: 0.6  # a plan ending farther than this from the current goal is for an
                              # old goal -> stop until the planner answers (planner.yaml's
                              # search.snap_tolerance, 0.3 m, may move a plan's end that far)
    max_plan_distance_m: 2.0  # farther than this from every plan point -> stop (garbage odometry
                              # or a plan for another start; the planner replans at 0.5 m)
    max_nan_fraction: 0.5     # a scan with more NaN (REP 117: erroneous) beams than this share
                              # is a broken sensor, not open space -> rejected, robot stops
    warn_throttle_s: 5.0      # s between repeated warnings for one robot and topic
    sync_inputs: false        # lockstep: answer a scan only once odom and tracked_clusters with its
                              # stamp are in (what the in-process evaluation does); the bringup
                              # sets it in lockstep. false: answer every scan at once (real time)
    sync_timeout_s: 2.0       # wall s: inputs of a held scan missing this long -> stop command
    diagnostics_period_s: 1.0 # /diagnostics: per-robot status and input readiness, this often
    observation:
      goal_distance_clip: 10.0  # m; farther goals/targets read as this far (direction kept)
      max_neighbours: 16        # graph nodes kept (nearest first); padded with a mask
    safety:                     # the safety layer (giant_local_nav.safety) between the policy and
                                # cmd_vel: the LiDAR collision shield slows the forward speed when
                                # the commanded motion would bring the body within shield_margin_m
                                # of a scan return (turning is never limited), and the deadlock
                                # recovery (recovery.* below) moves a robot the shield holds still
      enabled: true             # one switch for both. On in the node: a robot-facing node is the
                                # last software between a learned policy and the motors, and the
                                # layer can only slow, stop or back a robot off (the learned policy
                                # alone grazes door jambs). Off = the paper's GIANT alone, what
                                # giant_eval measures by default (giant_eval --safety on|off)
      shield_margin_m: 0.03     # m between body and returns (3 x the sim's LiDAR noise at 0.3 m)
      shield_horizon_s: 0.2     # s of commanded motion that must stay clear (two control periods)
      shield_previous_scan: true  # also check the previous scan's returns, moved by odometry's
                                # twist: 120 beams are 3 deg apart and a door jamb seen at a grazing
                                # angle can fall between the beams of one scan
      shield_edge_extension_m: 0.2  # m a wall may run on, unseen, past its last return toward the
                                # next beam (its end -- a jamb -- is rarely hit); 0 = returns only
    recovery:                   # deadlock recovery (giant_local_nav.recovery), part of the safety
                                # layer (safety.enabled): a robot the shield has held still for its
                                # patience turns to the most open rear direction, drives away and
                                # waits, so the other robot can pass
      patience_s: [2.0, 5.0]    # s blocked before recovering, drawn uniformly per robot and time
                                # (two robots blocking each other must not give up together)
      retreat_speed: 0.3        # m/s driving away (still shielded)
      retreat_s: 1.5            # s driving away (0.45 m)
      wait_s: [0.0, 1.5]        # s standing still afterwards, drawn uniformly
      progress_s: 10.0          # progress checker (Nav2's): a robot that has not moved
      progress_radius_m: 0.4    # progress_radius_m within progress_s + its patience recovers too
                                # (a robot creeping against a jamb is slowed, not stopped); .inf = off
      seed: -1                  # draws' seed, combined with each robot's name; -1 = fresh OS
                                # entropy; giant_eval and giant_bringup pass the episode seed
