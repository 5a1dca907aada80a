# giant_bringup: the simulator and every robot's planner, tracker and policy as separate ROS 2
# processes joined only by DDS topics (README "Bringup"). Every key can be overridden on the
# command line (--scenario, --agents, --seed, --episodes, --clock, --grouping, --output, ...);
# launch/giant.launch.py reads this same file. Robot, sensor and episode constants stay in
# robot.yaml, node parameters in sim.yaml / planner.yaml / tracker.yaml / local_nav.yaml: the
# runner hands those files to the nodes and only overrides what is listed here.
scenario: circle_eval        # a name from config/scenarios/ or a path to a scenario YAML
agents: 10                   # robot count; 0 = the scenario's own count
seed: 0                      # episode k uses seed + k (as giant_eval does)
episodes: 1
clock: lockstep              # lockstep (deterministic, as fast as the nodes answer) | realtime
real_time_factor: 1.0        # realtime: sim seconds per wall second
noise: true                  # the paper's observation noise on scans and odometry
max_time_s: 0.0              # episode time limit in sim s; 0 = robot.yaml episode.max_time_s
grouping: auto               # per_robot (one process per node per robot) | per_package (one
                             # multi-robot process per package) | auto
auto_per_package_above: 3    # auto: per_robot up to this many robots, per_package above
variant: giant               # giant | no_gp | no_gnn
model: ""                    # ONNX file; "" = the shipped share/giant_local_nav/models/<variant>
neighbours: tracker          # tracker (tracker_node -> tracked_clusters) | none (no GNN input)
output_dir: results/bringup  # <output_dir>/<output_name>.json, .png, .gif and logs/
output_name: bringup
record: ""                   # MCAP file of every topic (giant_bringup.record); "" = no recording
diagnostics_period_s: 0.25   # local_nav_node's /diagnostics (the runner's readiness signal)
timeouts:                    # wall-clock seconds
  ready_s: 90.0              # from starting the children until every node is ready
  episode_s: 1800.0          # an episode, from its start to the simulator holding at the end
  stop_sigint_s: 2.0         # stopping a child: SIGINT, SIGTERM after this ...
  stop_sigterm_s: 1.5        # ... and SIGKILL after this (every child gone within 5 s)
  start_call_s: 10.0         # the simulator's ~/start service must answer within this
lockstep:                    # overrides of sim.yaml / local_nav.yaml for robust lockstep under load
  republish_s: 0.5           # sim re-sends a waiting robot's scan this often (a lost scan)
  sync_timeout_s: 2.0        # local_nav: odom/clusters of a held scan missing this long -> stop
  step_timeout_s: 5.0        # sim steps without a missing cmd_vel after this (counted)
respawn:
  enabled: false             # restart a planner/tracker/local_nav child that dies mid-episode
  max_restarts: 3            # per child and episode; one more death fails the run (exit 4)
  delay_s: 0.5               # wait this long before restarting
  keep_running: false        # a planner/tracker/local_nav child that died and is not restarted:
                             # false ends the run at once (exit 4); true lets the episode go on
                             # (its robots stop on the sim's cmd_vel watchdog, the others
                             # finish) and the run still exits 4 with the report
render:
  png: true                  # <name>.png: trajectories of the first episode
  gif: true                  # <name>.gif: animation of the first episode
  every_episode: false       # also episodes/ep<k>.png for every episode
parameters:                  # extra ROS parameters per node, over its own YAML file, e.g.
  sim: {}                    #   planner: {replan.distance: 0.0}  (CLI: --param planner.replan.distance=0.0)
  planner: {}
  tracker: {}
  local_nav: {}
