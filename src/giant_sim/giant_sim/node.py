"""``sim_node``: the simulator as a ROS 2 node (thin adapter over giant_sim.world).

Publishes /map (transient local), /clock and, per robot ``robot_<i>``: scan (sensor-data
QoS), odom (noisy, as the robot would measure it), goal_pose (transient local) and
ground_truth (noise-free, for evaluation only); subscribes cmd_vel. For localisation tests
(:mod:`giant_sim.localisation_sim`) odom may drift (``odom_drift.*``), ``amcl_pose``
(PoseWithCovarianceStamped in ``map``) may be published (``amcl_pose.*``), and the LiDAR may
sit off-centre (``lidar.mount_*``; the scan is then raycast from there, in ``<ns>/laser``).

Clock modes: ``realtime`` steps on a wall timer of dt / real_time_factor (the one parameter
that takes effect while the node runs: ``ros2 param set /sim_node real_time_factor 2.0``);
``lockstep`` publishes the observations of step k, waits until every active robot has
answered with a cmd_vel (or ``lockstep_timeout_s`` passes) and steps as soon as the last
answer is in -- fast and deterministic evaluation over DDS, whatever the machine's load.
While it waits it re-sends the step's messages of the robots that have not answered every
``lockstep_republish_s`` (a best-effort scan may be lost, a node may join late). A robot
with no command for ``cmd_timeout_s`` of sim time stops (watchdog). A NaN/inf command stops
its robot and is counted. ``scan_drop_fraction`` > 0 withholds that share of scans at random
(seeded), to test the stack under message loss; lockstep does not wait for the robots whose
scan was withheld.

Episodes for the bringup runner: with ``start_paused`` the node publishes step 0 (map, goals,
clock, odometry, ground truth -- no scans, so no node can act early) and re-sends it until
the ``~/start`` service (std_srvs/Trigger) is called; then the scans of step 0 go out and the
episode runs. With ``hold_when_done`` it stops stepping once every robot has arrived or
collided or the time limit (``max_time_s``, else robot.yaml's ``episode.max_time_s``) is
reached -- the condition of the in-process evaluation loop. ``/episode_status``
(:mod:`giant_sim.episode_status`, transient local) carries the ground truth every step.
"""

from __future__ import annotations

import array
import math
import sys
import time
from dataclasses import replace

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist
from giant_common.lidar_mount import LidarMount
from giant_common.robot import shared_params
from giant_common.ros import declare_parameters, latched_qos, run, sensor_qos, set_yaw
from giant_common.throttle import Throttle
from nav_msgs.msg import OccupancyGrid, Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_srvs.srv import Trigger

from giant_common.config import ConfigError, from_params, to_params
from giant_sim import episode_status
from giant_sim.lidar import beam_layout
from giant_sim.localisation_sim import SimLocalisation, sim_localisation_params
from giant_sim.occupancy import world_grid
from giant_sim.params import NODE_NAME, SimParams, sim_params
from giant_sim.scenarios import load_scenario
from giant_sim.world import ACTIVE, STATUS_NAMES, World

LATCHED = latched_qos()


def stamp(msg_header, t: float) -> None:
    sec = int(math.floor(t + 1e-9))
    msg_header.stamp.sec = sec
    msg_header.stamp.nanosec = int(round((t - sec) * 1e9)) % 1_000_000_000


class SimNode(Node):
    """The simulator node: owns a World and exchanges its state over DDS."""

    def __init__(self, cli_args: list[str] | None = None) -> None:
        super().__init__(NODE_NAME, cli_args=cli_args)   # -p rules: giant_common.ros.run
        values = declare_parameters(self, to_params(sim_params()))
        self.cfg = from_params(SimParams, values, f"{NODE_NAME} parameters")
        # Localisation tests (giant_sim.localisation_sim): drift, amcl_pose, the LiDAR mount.
        extra = {**to_params(sim_localisation_params()),
                 **{f"lidar.{k}": v for k, v in vars(shared_params().lidar).items()
                    if k.startswith("mount_")}}
        extra = declare_parameters(self, extra)
        self.loc_cfg = sim_localisation_params(extra)
        lidar = replace(shared_params().lidar, **{k[6:]: float(v) for k, v in extra.items()
                                                  if k.startswith("lidar.")})
        sc = load_scenario(self.cfg.scenario, agents=self.cfg.agents or None, seed=self.cfg.seed,
                           scale=self.cfg.scale)
        self.world = World(sc, seed=self.cfg.seed, noise=self.cfg.noise,
                           substeps=self.cfg.substeps, lidar_params=lidar)
        self.loc = SimLocalisation(self.loc_cfg, self.world.poses, self.cfg.seed)
        self.scan_frame = "base_link" if LidarMount.of(lidar).centred else "laser"
        n = self.world.n
        self.scenario_name = sc.name
        self.ns = [f"robot_{i}" for i in range(n)]
        self.cmds = np.zeros((n, 2))
        self.last_cmd_time = np.full(n, -np.inf)  # sim time of the last valid command
        self.pending: set[int] = set()
        self.bad_cmds = 0
        self.throttle = Throttle(self.cfg.warn_throttle_s)
        # Its own random stream: turning loss on does not change the noise of the episode.
        self.drop_rng = np.random.default_rng((self.cfg.seed, 1))
        self.dropped_scans = 0
        self.step_published_wall = self.last_send_wall = time.monotonic()
        self.outbox: list = []   # (publisher, message, robot index or -1, is_scan) of this step
        self.paused = self.cfg.start_paused
        self.held = False
        self.time_limit = self.cfg.max_time_s or self.world.params.episode.max_time_s
        self.travel_steps = np.zeros(n, dtype=np.int64)  # steps each robot was active for
        self.speed_sum = np.zeros(n)                     # sum of |v| over those steps
        self.lockstep_timeouts = 0

        self.map_pub = self.create_publisher(OccupancyGrid, "/map", LATCHED)
        self.clock_pub = self.create_publisher(Clock, "/clock", 10)
        self.scan_pubs = [self.create_publisher(LaserScan, f"/{ns}/scan", sensor_qos())
                          for ns in self.ns]
        self.odom_pubs = [self.create_publisher(Odometry, f"/{ns}/odom", 10) for ns in self.ns]
        self.gt_pubs = [self.create_publisher(Odometry, f"/{ns}/ground_truth", 10)
                        for ns in self.ns] if self.cfg.publish_ground_truth else []
        self.goal_pubs = [self.create_publisher(PoseStamped, f"/{ns}/goal_pose", LATCHED)
                          for ns in self.ns]
        self.amcl_pubs = [self.create_publisher(PoseWithCovarianceStamped, f"/{ns}/amcl_pose",
                                                10)
                          for ns in self.ns] if self.loc_cfg.amcl_pose.enabled else []
        self.status_pub = (self.create_publisher(DiagnosticArray, episode_status.TOPIC, LATCHED)
                           if self.cfg.publish_ground_truth else None)
        self.start_srv = self.create_service(Trigger, "~/start", self.on_start)
        self.cmd_subs = [self.create_subscription(Twist, f"/{ns}/cmd_vel",
                                                  lambda m, i=i: self.on_cmd(i, m), 10)
                         for i, ns in enumerate(self.ns)]
        self.publish_map(sc)
        self.publish_goals()
        self.publish_state()
        if self.cfg.clock_mode == "realtime":
            self.timer = self.create_timer(self.world.dt / self.cfg.real_time_factor, self.tick)
        else:   # steps happen on the last cmd_vel; the timer only re-sends and times out
            poll = min(self.cfg.lockstep_republish_s, self.cfg.lockstep_timeout_s) / 4.0
            self.timer = self.create_timer(poll, self.lockstep_poll)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.get_logger().info(
            f"scenario '{sc.name}' with {n} robots, clock {self.cfg.clock_mode}, "
            f"noise {'on' if self.cfg.noise else 'off'}"
            f"{', paused until ~/start' if self.paused else ''}")

    # ---------------------------------------------------------------- inputs
    def on_cmd(self, i: int, msg: Twist) -> None:
        try:
            v, w = float(msg.linear.x), float(msg.angular.z)
        except (TypeError, ValueError, AttributeError):
            v = w = float("nan")
        if not (math.isfinite(v) and math.isfinite(w)):
            self.bad_cmds += 1
            key = f"{self.ns[i]}/cmd_vel"
            self.throttle.emit(key, f"{key}: non-finite linear.x/angular.z ({v}, {w}): robot "
                               f"stopped ({self.bad_cmds} bad commands so far)",
                               self.get_logger().warning)
            v = w = 0.0                 # an unusable command stops the robot (not the last one)
        self.cmds[i] = (v, w)
        self.last_cmd_time[i] = self.world.time
        if i in self.pending:
            self.pending.discard(i)
            if not self.pending and self.cfg.clock_mode == "lockstep" and self.running:
                self.step()   # the last answer of this step: no polling delay

    @property
    def running(self) -> bool:
        """Stepping: started (not paused) and the episode not held at its end."""
        return not self.paused and not self.held

    def on_start(self, request: Trigger.Request, response: Trigger.Response
                 ) -> Trigger.Response:
        """``~/start``: leave the paused step 0; its scans go out now (the episode begins)."""
        if not self.paused:
            response.success, response.message = False, "already started"
            return response
        self.paused = False
        self.pending = set(self.expected)    # the robots whose step-0 scan goes out now
        self.step_published_wall = time.monotonic()
        self.send(self.outbox)
        self.publish_status()
        self.get_logger().info("started")
        response.success, response.message = True, f"started with {self.world.n} robots"
        return response

    def on_set_parameters(self, params: list) -> SetParametersResult:
        """``real_time_factor`` takes effect at once (the realtime step timer is retimed); the
        other parameters shape the world, which is laid out once, at start."""
        changes = {p.name: p.value for p in params if p.name == "real_time_factor"}
        if changes:
            try:
                self.cfg = replace(self.cfg, **changes)   # checked: > 0
            except ConfigError as e:
                return SetParametersResult(successful=False, reason=str(e))
            if self.cfg.clock_mode == "realtime":
                self.timer.timer_period_ns = round(self.world.dt / self.cfg.real_time_factor
                                                   * 1e9)
        return SetParametersResult(successful=True)

    # ---------------------------------------------------------------- stepping
    def step(self) -> None:
        w = self.world
        stale = w.time - self.last_cmd_time > self.cfg.cmd_timeout_s + 1e-9
        cmds = np.where(stale[:, None], 0.0, self.cmds)
        before = w.status.copy()
        w.step(cmds)
        self.loc.advance(w.poses)
        moving = before == ACTIVE              # as the in-process harness counts travel
        self.travel_steps += moving
        self.speed_sum += np.where(moving, np.abs(w.velocities[:, 0]), 0.0)
        for i in np.nonzero(before != w.status)[0]:
            extra = f" ({w.collided_with[i]})" if w.collided_with[i] else ""
            self.get_logger().info(f"{self.ns[i]} {STATUS_NAMES[int(w.status[i])]} at "
                                   f"t={w.event_time[i]:.1f} s{extra}")
        if self.cfg.hold_when_done and (w.done or w.time >= self.time_limit - 1e-9):
            self.held = True
            self.get_logger().info(f"episode over at t={w.time:.1f} s: holding")
        self.publish_state()
        if w.done and self.cfg.exit_when_done:
            self.get_logger().info("every robot has arrived or collided: exiting")
            raise SystemExit(0)

    def tick(self) -> None:
        if self.paused:
            self.send(self.outbox, scans=False)   # late joiners get step 0; nobody acts yet
        elif not self.held:
            self.step()

    def lockstep_poll(self) -> None:
        now = time.monotonic()
        if not self.running:
            if self.paused and now - self.last_send_wall >= self.cfg.lockstep_republish_s:
                self.send(self.outbox, scans=False)
            return
        waited = now - self.step_published_wall
        if self.pending and waited < self.cfg.lockstep_timeout_s:
            # Late joiners (and lost best-effort scans) would otherwise wait for a step that
            # never comes: re-send the waiting robots' messages, unchanged. Robots that have
            # answered get nothing twice, so no second answer can count for the next step.
            if now - self.last_send_wall >= self.cfg.lockstep_republish_s:
                self.send(self.outbox, robots=self.pending)
            return
        if self.pending:
            self.lockstep_timeouts += 1
            self.get_logger().warning(
                f"lockstep: no cmd_vel from {sorted(self.ns[i] for i in self.pending)} within "
                f"{self.cfg.lockstep_timeout_s} s; stepping anyway "
                f"({self.lockstep_timeouts} such steps so far)",
                throttle_duration_sec=self.cfg.warn_throttle_s)
        self.step()

    # ---------------------------------------------------------------- outputs
    def publish_map(self, sc) -> None:
        gm = world_grid(sc.geometry, self.cfg.map_resolution)
        msg = OccupancyGrid()
        msg.header.frame_id = "map"
        stamp(msg.header, self.world.time)
        msg.info.resolution = float(gm.resolution)
        msg.info.height, msg.info.width = (int(s) for s in gm.shape)
        msg.info.origin.position.x, msg.info.origin.position.y = (float(o) for o in gm.origin)
        msg.info.origin.orientation.w = 1.0
        msg.data = array.array("b", gm.data.astype(np.int8).tobytes())
        self.map_pub.publish(msg)

    def publish_goals(self) -> None:
        for i, pub in enumerate(self.goal_pubs):
            msg = PoseStamped()
            msg.header.frame_id = "map"
            stamp(msg.header, self.world.time)
            msg.pose.position.x, msg.pose.position.y = (float(g) for g in self.world.goals[i])
            msg.pose.orientation.w = 1.0
            pub.publish(msg)

    def publish_state(self) -> None:
        w = self.world
        t = w.time
        clock = Clock()
        clock.clock.sec = int(math.floor(t + 1e-9))
        clock.clock.nanosec = int(round((t - clock.clock.sec) * 1e9)) % 1_000_000_000
        outbox = self.outbox = [(self.clock_pub, clock, -1, False)]
        obs = w.observe()
        spec = w.lidar_specs[0]
        a0, inc, _ = beam_layout(spec)
        ranges = obs.scans.astype(np.float32)
        if self.cfg.no_return == "inf":
            ranges[obs.scans >= spec.range_max] = np.inf
        var_p = self.world.params.noise.position_m ** 2 / 3.0 if self.cfg.noise else 1e-6
        var_v = self.world.params.noise.velocity_mps ** 2 / 3.0 if self.cfg.noise else 1e-6
        drop = (self.drop_rng.random(w.n) < self.cfg.scan_drop_fraction
                if self.cfg.scan_drop_fraction > 0.0 else np.zeros(w.n, dtype=bool))
        self.dropped_scans += int(np.count_nonzero(drop & (w.status == ACTIVE)))
        odom_poses = self.loc.odometry(obs.poses)       # drifted when odom_drift is on
        odom_vel = obs.velocities * np.column_stack([self.loc.velocity_scale(),
                                                     np.ones(w.n)])
        for i, ns in enumerate(self.ns):
            scan = LaserScan()
            scan.header.frame_id = f"{ns}/{self.scan_frame}"
            stamp(scan.header, t)
            scan.angle_min, scan.angle_increment = float(a0), float(inc)
            scan.angle_max = float(a0 + inc * (spec.beams - 1))
            scan.scan_time = float(w.dt)
            scan.range_min, scan.range_max = float(spec.range_min), float(spec.range_max)
            scan.ranges = array.array("f", ranges[i].tobytes())
            # Odometry before the scan: a consumer that acts on the scan has this step's pose.
            outbox.append((self.odom_pubs[i], self.odometry(ns, f"{ns}/odom", t, odom_poses[i],
                                                            odom_vel[i], var_p, var_v),
                           i, False))
            if self.gt_pubs:
                outbox.append((self.gt_pubs[i], self.odometry(ns, "map", t, w.poses[i],
                                                              w.velocities[i], 0.0, 0.0),
                               i, False))
            if not drop[i]:                # scan_drop_fraction: this scan is lost
                outbox.append((self.scan_pubs[i], scan, i, True))
        for fix in self.loc.fixes(t, w.status == ACTIVE):   # amcl_pose, when enabled
            outbox.append((self.amcl_pubs[fix.robot], self.map_pose(fix), fix.robot, False))
        self.expected = {i for i in range(w.n) if w.status[i] == ACTIVE and not drop[i]}
        self.pending = set(self.expected) if self.running else set()
        self.step_published_wall = time.monotonic()
        self.send(self.outbox, scans=not self.paused)
        self.publish_status()

    def publish_status(self) -> None:
        """Ground truth of the episode on /episode_status (see giant_sim.episode_status)."""
        if self.status_pub is None or not self.context.ok():
            return
        w = self.world
        msg = episode_status.to_msg(episode_status.EpisodeStatus(
            time=w.time, steps=w.steps,
            done=bool(w.done or w.time >= self.time_limit - 1e-9), held=self.held,
            paused=self.paused, scenario=self.scenario_name, seed=self.cfg.seed,
            status=w.status, event_time=w.event_time, poses=w.poses,
            travel_steps=self.travel_steps, speed_sum=self.speed_sum,
            collided_with=[c or "" for c in w.collided_with],
            lockstep_timeouts=self.lockstep_timeouts, rejected_commands=self.bad_cmds))
        stamp(msg.header, w.time)
        self.status_pub.publish(msg)

    def send(self, outbox: list, robots: set[int] | None = None, scans: bool = True) -> None:
        """Publish ``outbox``: only ``robots``' messages (and the clock) if given; no scans
        while paused."""
        if not self.context.ok():   # Ctrl-C: the context is gone, a timer may still fire once
            return
        for pub, msg, i, is_scan in outbox:
            if (is_scan and not scans) or (robots is not None and i >= 0 and i not in robots):
                continue
            pub.publish(msg)
        self.last_send_wall = time.monotonic()

    @staticmethod
    def map_pose(fix) -> PoseWithCovarianceStamped:
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = "map"
        stamp(msg.header, fix.stamp)
        msg.pose.pose.position.x, msg.pose.pose.position.y = (float(v) for v in fix.pose[:2])
        set_yaw(msg.pose.pose.orientation, float(fix.pose[2]))
        cov = [0.0] * 36
        cov[0] = cov[7] = float(fix.var_xy)
        cov[35] = float(fix.var_yaw)
        msg.pose.covariance = cov
        return msg

    @staticmethod
    def odometry(ns: str, frame: str, t: float, pose: np.ndarray, vel: np.ndarray,
                 var_p: float, var_v: float) -> Odometry:
        msg = Odometry()
        msg.header.frame_id = frame
        msg.child_frame_id = f"{ns}/base_link"
        stamp(msg.header, t)
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(pose[0]), float(pose[1])
        set_yaw(msg.pose.pose.orientation, float(pose[2]))
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(vel[0]), float(vel[1])
        cov = [0.0] * 36
        cov[0] = cov[7] = var_p
        cov[35] = 1e-4
        msg.pose.covariance = cov
        tcov = [0.0] * 36
        tcov[0] = tcov[35] = var_v
        msg.twist.covariance = tcov
        return msg


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``sim_node`` (exit status: ``giant_common.ros.run``)."""
    return run(SimNode, NODE_NAME, argv)


if __name__ == "__main__":
    sys.exit(main())
