"""The runner's own window on DDS: readiness, the start call and the episode's ground truth.

:class:`Monitor` owns an rclpy context (without rclpy's signal handlers: the runner handles
Ctrl-C itself) and an executor spinning in a background thread. Each episode gets a fresh
:class:`EpisodeWatch` node, so nothing of a previous episode's simulator can leak in. The
watch subscribes

* ``/episode_status`` (the simulator's ground truth, transient local, every step: outcomes,
  the trajectory for the pictures, the episode's end),
* every robot's ``plan`` (transient local: the planner is ready; drawn in the picture),
* ``/diagnostics`` (local_nav_node's per-robot input readiness and topic matching),

and calls ``/sim_node/start`` once everything is ready. Readiness is read from messages and
from DDS matching, never from sleeps.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from giant_sim.episode_status import TOPIC as STATUS_TOPIC
from giant_sim.episode_status import EpisodeStatus, from_msg
from nav_msgs.msg import Path
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger

from giant_local_nav import diagnostics

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
STATUS_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL,
                        history=HistoryPolicy.KEEP_LAST)
"""Transient local (the latest state at once) with a deep queue (every step, for the
trajectory, even when this process is slow to take them)."""
START_SERVICE = "/sim_node/start"


class Monitor:
    """An rclpy context and a spinning executor thread for the runner."""

    def __init__(self, domain_id: int | None = None) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.executor = SingleThreadedExecutor(context=self.context)
        self._thread = threading.Thread(target=self._spin, name="bringup-monitor", daemon=True)
        self._thread.start()
        self._count = 0

    def _spin(self) -> None:
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except (ExternalShutdownException, rclpy.executors.ShutdownException):
                return
            except Exception:  # noqa: BLE001 - a callback error must not end the monitor
                time.sleep(0.01)

    def watch(self, robots: list[str], scan_subscribers: int) -> EpisodeWatch:
        """A new watch for one episode with ``robots`` namespaces."""
        self._count += 1
        w = EpisodeWatch(self.context, f"giant_bringup_{self._count}", robots, scan_subscribers)
        self.executor.add_node(w.node)
        return w

    def release(self, watch: EpisodeWatch) -> None:
        self.executor.remove_node(watch.node)
        watch.node.destroy_node()

    def close(self) -> None:
        if self.context.ok():
            self.context.try_shutdown()
        self._thread.join(timeout=2.0)


class EpisodeWatch:
    """What the runner observes of one episode (callbacks run in the monitor thread)."""

    def __init__(self, context: Context, name: str, robots: list[str],
                 scan_subscribers: int) -> None:
        self.node = rclpy.create_node(name, context=context)
        self.robots = list(robots)
        self.scan_subscribers = scan_subscribers
        self._lock = threading.Lock()
        self.latest: EpisodeStatus | None = None
        self.frames: dict[int, tuple[np.ndarray, np.ndarray]] = {}   # step -> (poses, status)
        self.plans: dict[str, np.ndarray] = {}
        self.diag: dict[str, dict[str, str]] = {}
        self.bad_messages = 0
        self.node.create_subscription(DiagnosticArray, STATUS_TOPIC, self._on_status,
                                      STATUS_QOS)
        self.node.create_subscription(DiagnosticArray, diagnostics.TOPIC, self._on_diag, 100)
        for ns in self.robots:
            self.node.create_subscription(Path, f"/{ns}/plan",
                                          lambda m, ns=ns: self._on_plan(ns, m), LATCHED)
        self.start_client = self.node.create_client(Trigger, START_SERVICE)

    # ------------------------------------------------------------------ callbacks
    def _on_status(self, msg: DiagnosticArray) -> None:
        try:
            s = from_msg(msg)
        except ValueError:
            self.bad_messages += 1
            return
        with self._lock:
            if self.latest is None or s.steps >= self.latest.steps:
                self.latest = s
            self.frames[s.steps] = (s.poses.copy(), s.status.copy())

    def _on_plan(self, ns: str, msg: Path) -> None:
        pts = np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses],
                       dtype=float).reshape(-1, 2)
        with self._lock:
            self.plans[ns] = pts

    def _on_diag(self, msg: DiagnosticArray) -> None:
        with self._lock:
            for st in msg.status:
                got = diagnostics.robot_values(st)
                if got is not None:
                    self.diag[got[0]] = got[1]

    # ------------------------------------------------------------------ queries
    def status(self) -> EpisodeStatus | None:
        with self._lock:
            return self.latest

    def unready(self) -> dict[str, str]:
        """What is not ready yet, by component ('sim', 'planner[robot_1]', ...): empty = go."""
        out: dict[str, str] = {}
        with self._lock:
            latest, plans, diag = self.latest, dict(self.plans), dict(self.diag)
        if latest is None:
            out["sim"] = "no /episode_status yet"
        elif not latest.paused and latest.steps == 0:
            out["sim"] = "simulator is not waiting at step 0 (start_paused)"
        for ns in self.robots:
            if ns not in plans:
                out[f"planner[{ns}]"] = f"no /{ns}/plan yet"
            if ns not in diag:
                out[f"local_nav[{ns}]"] = "no /diagnostics yet"
            else:
                why = diagnostics.unready_reason(diag[ns])
                if why:
                    out[f"local_nav[{ns}]"] = why
            have = self.node.count_subscribers(f"/{ns}/scan")
            if have < self.scan_subscribers:
                out[f"scan[{ns}]"] = (f"{have} of {self.scan_subscribers} scan subscribers "
                                      "(tracker, local_nav) discovered")
        if not self.start_client.service_is_ready():
            out["sim_start"] = f"{START_SERVICE} not available yet"
        return out

    def call_start(self, timeout_s: float) -> str:
        """Call ~/start; returns the simulator's message. RuntimeError if it fails."""
        future = self.start_client.call_async(Trigger.Request())
        deadline = time.monotonic() + timeout_s
        while not future.done():
            if time.monotonic() > deadline:
                raise RuntimeError(f"{START_SERVICE} did not answer within {timeout_s} s")
            time.sleep(0.01)
        res = future.result()
        if res is None or not res.success:
            raise RuntimeError(f"{START_SERVICE} refused: {getattr(res, 'message', res)}")
        return res.message

    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """(T+1, N, 3) true poses and (T+1, N) statuses from step 0 to the latest; a step
        whose message this process missed repeats the previous one."""
        with self._lock:
            frames = dict(self.frames)
            last = self.latest.steps if self.latest else -1
        if not frames:
            return np.zeros((0, len(self.robots), 3)), np.zeros((0, len(self.robots)), np.int8)
        first = frames[min(frames)]
        poses, status, cur = [], [], first
        for k in range(0, last + 1):
            cur = frames.get(k, cur)
            poses.append(cur[0])
            status.append(cur[1])
        return np.array(poses), np.array(status)

    def plan_list(self) -> list[np.ndarray]:
        with self._lock:
            return [self.plans.get(ns, np.zeros((0, 2))) for ns in self.robots]
