# Global planner (giant_planner): planner_node's ROS 2 parameter file AND the planning core's
# defaults (giant_planner.params reads this same file), so every value is set here only.
# The robot radius is not repeated here: it is robot.radius in robot.yaml (the one source of
# truth, also declared by planner_node); obstacles are inflated by robot.radius + safety_margin.
planner_node:
  ros__parameters:
    # Which robots: robot_namespaces (string array) or num_robots (robot_0..robot_{n-1}), or
    # neither under a namespace (-r __ns:=/robot_0: that one robot, relative topics). They are
    # declared by every node (giant_common.ros) and deliberately not set here: which robots is
    # the caller's choice (`-p num_robots:=3`; a -p wins over every params file).
    map_topic: /map              # nav_msgs/OccupancyGrid, reliable + transient_local, depth 1
    frame_id: map                # global frame: goals must be in it, plans are published in it
    warn_throttle_s: 5.0         # s between repeated warnings for one robot and topic
    grid:
      occupied_threshold: 65     # cell value >= this (0..100) is an obstacle (map_server's 0.65)
      free_threshold: 25         # cell value <= this is free; values in between count as unknown
      unknown: obstacle          # unknown (-1) cells and the outside of the map: obstacle | free
      max_cells: 16000000        # larger maps are refused (4000 x 4000 takes ~5 s and 1.4 GB to
                                 # prepare; 0 = no limit)
    inflation:
      safety_margin: 0.1         # m added to robot.radius: the plan keeps the body this far from
                                 # walls (0.3 m centre clearance fits the 0.8 m doorway_eval door)
      cost_scaling_distance: 0.5 # m beyond the inflated zone over which an extra cost decays
                                 # linearly to 0, so paths prefer the middle of passages (0 = off)
      cost_weight: 3.0           # extra cost factor right at the inflated edge: a cell costs
                                 # 1 + weight * decay (0 = off: plain shortest paths). On: a path
                                 # through the 0.8 m door goes through its centre instead of
                                 # grazing a jamb (doorway_eval-5, 10 seeds: 54 -> 92 % success)
    search:
      snap_tolerance: 0.3        # m: a start/goal in an obstacle or the inflated zone moves to the
                                 # nearest free cell within this; farther is START/GOAL_OCCUPIED
      max_planning_time: 1.0     # s: a search that took longer is reported as TIMEOUT (0 = none)
    path:
      spacing: 0.3               # m between path points: the policy's running target, nearest
                                 # point + H (robot.yaml episode.path_horizon = 5), is ~1.5 m ahead
      shortcut: true             # straighten the 8-connected staircase by line of sight; the
                                 # shortcut never enters an occupied or inflated cell
    replan:
      distance: 0.5              # m: replan when the robot is farther than this from its plan
                                 # (0 = never; a re-sent goal_pose always replans)
      min_interval: 1.0          # s: at most one deviation-triggered replan per robot per this
                                 # (node clock: sim time with use_sim_time)
