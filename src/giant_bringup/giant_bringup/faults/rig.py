"""The four GIANT nodes in one process, fed malformed messages through their own callbacks.

Each rig builds the real node class (``SimNode``, ``PlannerNode``, ``TrackerNode``,
``LocalNavNode``) for two robots, replaces its publishers' ``publish`` and its logger with
recorders, and calls the subscription callbacks directly -- the code DDS would run, minus
the transport, so hundreds of cases take seconds. Every warning throttle is set to 0 so
each case's warning can be seen; the throttles themselves are tested on their own.

One case (:meth:`_Rig.case`): bring both robots into a driving state with good messages,
send robot_0 one broken message, send the good rest, then check

* no exception escaped a callback (the node survives),
* robot_1 is still served (it gets its cmd_vel / cloud / plan, and is not stopped),
* a message the mutation marks as unusable for this node was refused with a warning that
  names the field, and robot_0 was stopped (zero Twist; empty Path; no cloud for that scan;
  zero velocity in the simulator),
* a message the node may accept left robot_0's output finite and within the limits,
* robot_0 resumes once good messages come again.
"""

from __future__ import annotations

import contextlib
import gc
import math
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
import yaml
from giant_common.robot import shared_params

from giant_bringup.faults.messages import (
    GOOD,
    LOCAL_NAV,
    PLANNER,
    ROBOTS,
    SIM,
    TRACKER,
    CaseResult,
    Mutation,
    broken,
)
from giant_common.config import config_dir

LEVELS = ("debug", "info", "warning", "warn", "error", "fatal")


class SpyLogger:
    """Stands in for a node's rclpy logger: keeps (level, text) instead of printing."""

    def __init__(self) -> None:
        self.records: list[tuple[str, str]] = []

    def __getattr__(self, level: str):
        if level not in LEVELS:
            raise AttributeError(level)

        def log(text: str, **_kw: Any) -> bool:
            self.records.append((level, str(text)))
            return True
        return log

    def warned_since(self, mark: int) -> list[str]:
        return [t for lv, t in self.records[mark:] if lv in ("warning", "warn", "error", "fatal")]


def _overrides() -> dict:
    """Two robots, every warning throttle 0, immediate replans, a noise-free simulator."""
    def block(**kw):
        return {"ros__parameters": kw}
    return {
        "sim_node": block(agents=2, scenario="circle_eval", warn_throttle_s=0.0, noise=False),
        "planner_node": block(num_robots=2, warn_throttle_s=0.0, replan={"min_interval": 0.0}),
        "tracker_node": block(num_robots=2, node={"warn_throttle_s": 0.0}),
        "local_nav_node": block(num_robots=2, warn_throttle_s=0.0),
    }


class _Rig:
    """Common plumbing: the node, its subscription callbacks and the logger spy."""

    name = ""

    def __init__(self, node) -> None:
        self.node = node
        self.log = SpyLogger()
        node.get_logger = lambda: self.log
        self.subs = {s.topic_name: s.callback for s in node.subscriptions}
        self.crashed = False
        self.errors: list[str] = []

    def call(self, topic: str, msg) -> None:
        """Run the subscription callback of ``topic``; note anything that escapes it."""
        try:
            self.subs[topic](msg)
        except Exception as e:  # noqa: BLE001 - this is exactly what is looked for
            self.crashed = True
            self.errors.append(f"exception escaped the {topic} callback: {type(e).__name__}: {e}")

    def good(self, robot: int, topic: str, t: float) -> None:
        self.call(f"/{ROBOTS[robot]}/{topic}" if topic != "map" else "/map",
                  GOOD[topic](t, robot))

    def send_broken(self, m: Mutation, value: Any, t: float) -> None:
        self.call(f"/{ROBOTS[0]}/{m.topic}" if m.topic != "map" else "/map",
                  broken(m, value, t))

    def named(self, m: Mutation, mark: int, who: str = ROBOTS[0]) -> bool:
        """A warning since ``mark`` mentions ``who`` and one of the mutation's field words."""
        return any(who in t and any(w in t for w in m.words) for t in self.log.warned_since(mark))

    def case(self, m: Mutation, value: Any) -> CaseResult:
        self.crashed, self.errors = False, []
        res = CaseResult(self.name, m.name, value)
        try:
            self.run(m, value, res.problems)
        except Exception as e:  # noqa: BLE001 - a failing check must not end the fuzz run
            res.problems.append(f"rig error: {type(e).__name__}: {e}")
        res.crashed = self.crashed
        res.problems[:0] = self.errors
        return res

    def run(self, m: Mutation, value: Any, problems: list[str]) -> None:
        raise NotImplementedError


def _moving(cmd: tuple[float, float] | None) -> bool:
    return cmd is not None and (cmd[0] != 0.0 or cmd[1] != 0.0)


class LocalNavRig(_Rig):
    """local_nav_node: cmd_vel per robot; unusable input -> zero Twist until good input."""

    name = LOCAL_NAV
    PER_TICK = ("odom", "tracked_clusters", "scan")

    def __init__(self, node) -> None:
        super().__init__(node)
        self.cmds: list[list[tuple[float, float]]] = [[] for _ in ROBOTS]
        for i, pub in enumerate(node.pubs):
            pub.publish = lambda msg, i=i: self.cmds[i].append((msg.linear.x, msg.angular.z))
        sp = shared_params()
        self.v_max, self.w_max = sp.robot.v_max, sp.robot.w_max

    def now(self) -> float:
        return self.node._now()

    def tick(self, skip0: tuple[str, ...] = ()) -> None:
        t = self.now()
        for robot in range(len(ROBOTS)):
            for topic in self.PER_TICK:
                if not (robot == 0 and topic in skip0):
                    self.good(robot, topic, t)
        self.node._on_timer()          # flush a partial batch, as the node's timer would

    def prime(self) -> None:
        t = self.now()
        for robot in range(len(ROBOTS)):
            self.good(robot, "goal_pose", t)
            self.good(robot, "plan", t)
        self.tick()

    def last(self, i: int) -> tuple[float, float] | None:
        return self.cmds[i][-1] if self.cmds[i] else None

    def run(self, m: Mutation, value: Any, problems: list[str]) -> None:
        self.prime()
        if not (_moving(self.last(0)) and _moving(self.last(1))):
            problems.append(f"baseline: robots not driving before the fault ({self.last(0)}, "
                            f"{self.last(1)})")
            return
        mark = [len(c) for c in self.cmds]
        wmark = len(self.log.records)
        self.send_broken(m, value, self.now())
        self.tick(skip0=(m.topic,))
        after0, after1 = self.cmds[0][mark[0]:], self.cmds[1][mark[1]:]
        if not after1 or not _moving(after1[-1]):
            problems.append(f"robot_1 not served after robot_0's fault (commands {after1})")
        if LOCAL_NAV in m.rejects(value):
            if not after0 or any(_moving(c) for c in after0):
                problems.append(f"robot_0 not stopped (commands after the fault: {after0})")
            if not self.named(m, wmark):
                problems.append(f"no warning naming {m.words} for robot_0: "
                                f"{self.log.warned_since(wmark)}")
        else:
            bad = [c for c in after0 if not (math.isfinite(c[0]) and math.isfinite(c[1])
                                             and 0.0 <= c[0] <= self.v_max
                                             and abs(c[1]) <= self.w_max)]
            if bad:
                problems.append(f"accepted input gave commands outside the limits: {bad}")
        if m.topic in ("goal_pose", "plan"):
            self.good(0, m.topic, self.now())
        self.tick()
        if not _moving(self.last(0)):
            problems.append(f"robot_0 did not resume on good input (last command {self.last(0)})")


class TrackerRig(_Rig):
    """tracker_node: a cloud per processed scan; a refused scan publishes nothing."""

    name = TRACKER

    def __init__(self, node) -> None:
        super().__init__(node)
        self.clouds = [0 for _ in ROBOTS]
        for i, io in enumerate(node.robots):
            io.cloud_pub.publish = lambda msg, i=i: self._count(i)
            io.marker_pub.publish = lambda msg: None
        self.t = 100.0

    def _count(self, i: int) -> None:
        self.clouds[i] += 1

    def tick(self, broken_msg: tuple[Mutation, Any] | None = None) -> None:
        self.t += 0.1
        m = broken_msg[0] if broken_msg else None
        if m is not None and m.topic == "map":
            self.send_broken(m, broken_msg[1], self.t)
        for robot in range(len(ROBOTS)):
            for topic in ("odom", "scan"):
                if robot == 0 and m is not None and m.topic == topic:
                    self.send_broken(m, broken_msg[1], self.t)
                else:
                    self.good(robot, topic, self.t)

    def run(self, m: Mutation, value: Any, problems: list[str]) -> None:
        self.good(0, "map", 0.0)
        self.tick()
        before = list(self.clouds)
        wmark = len(self.log.records)
        self.tick((m, value))
        if self.clouds[1] <= before[1]:
            problems.append("robot_1 got no cloud after robot_0's fault")
        if TRACKER in m.rejects(value):
            who = "map" if m.topic == "map" else ROBOTS[0]
            if not self.named(m, wmark, who):
                problems.append(f"no warning naming {m.words} for {who}: "
                                f"{self.log.warned_since(wmark)}")
            if m.topic == "scan" and self.clouds[0] > before[0]:
                problems.append("a refused scan still produced a cloud")
        self.good(0, "map", 0.0)
        n0 = self.clouds[0]
        self.tick()
        if self.clouds[0] <= n0:
            problems.append("robot_0 got no cloud once good input came back")


class PlannerRig(_Rig):
    """planner_node: a Path per goal; a refused goal or a withdrawn map -> empty Path."""

    name = PLANNER

    def __init__(self, node) -> None:
        super().__init__(node)
        self.paths: list[list[int]] = [[] for _ in ROBOTS]     # poses per published Path
        self.messages: list[list] = [[] for _ in ROBOTS]       # the Paths themselves
        for i, ns in enumerate(ROBOTS):
            node.robots[ns].plan_pub.publish = lambda msg, i=i: self._record(i, msg)

    def _record(self, i: int, msg) -> None:
        self.paths[i].append(len(msg.poses))
        self.messages[i].append(msg)

    def request(self, robot: int) -> None:
        self.good(robot, "odom", 0.0)
        self.good(robot, "goal_pose", 0.0)

    def run(self, m: Mutation, value: Any, problems: list[str]) -> None:
        self.good(0, "map", 0.0)
        mark = [len(p) for p in self.paths]
        wmark = len(self.log.records)
        self.send_broken(m, value, 0.0)
        after0 = self.paths[0][mark[0]:]
        if m.withdraws:
            if any(p[mark[i]:] != [0] for i, p in enumerate(self.paths)):
                problems.append(f"map withdrawn but not every robot got one empty Path: "
                                f"{[p[mark[i]:] for i, p in enumerate(self.paths)]}")
        elif PLANNER in m.rejects(value):
            who = "map" if m.topic == "map" else ROBOTS[0]
            if not self.named(m, wmark, who):
                problems.append(f"no warning naming {m.words} for {who}: "
                                f"{self.log.warned_since(wmark)}")
            if m.topic == "goal_pose" and (not after0 or after0[-1] != 0):
                problems.append(f"refused goal: robot_0 not sent an empty Path ({after0})")
        n1 = len(self.paths[1])
        self.request(1)
        got = self.paths[1][n1:]
        if not m.withdraws and (not got or got[-1] == 0):
            problems.append(f"robot_1 got no plan after robot_0's fault ({got})")
        self.good(0, "map", 0.0)
        n0 = len(self.paths[0])
        self.request(0)
        if not self.paths[0][n0:] or self.paths[0][-1] == 0:
            problems.append("robot_0 got no plan once good input came back")


class SimRig(_Rig):
    """sim_node: an unusable cmd_vel stops its robot; the other keeps its command."""

    name = SIM

    def __init__(self, node) -> None:
        super().__init__(node)
        sp = shared_params()
        self.v_max, self.w_max = sp.robot.v_max, sp.robot.w_max
        self.cmd = (GOOD["cmd_vel"](0.0).linear.x, GOOD["cmd_vel"](0.0).angular.z)

    def step(self) -> np.ndarray:
        self.node.step()
        return self.node.world.velocities.copy()

    def run(self, m: Mutation, value: Any, problems: list[str]) -> None:
        for robot in range(len(ROBOTS)):
            self.good(robot, "cmd_vel", 0.0)
        self.step()
        wmark = len(self.log.records)
        self.send_broken(m, value, 0.0)
        self.good(1, "cmd_vel", 0.0)
        vel = self.step()
        if not np.allclose(vel[1], self.cmd):
            problems.append(f"robot_1 did not keep its command: velocity {vel[1]}")
        if SIM in m.rejects(value):
            if np.any(vel[0] != 0.0):
                problems.append(f"robot_0 not stopped: velocity {vel[0]}")
            if not self.named(m, wmark):
                problems.append(f"no warning naming {m.words}: {self.log.warned_since(wmark)}")
        elif not (np.all(np.isfinite(vel[0])) and 0.0 <= vel[0][0] <= self.v_max + 1e-9
                  and abs(vel[0][1]) <= self.w_max + 1e-9):
            problems.append(f"accepted command drove robot_0 outside the limits: {vel[0]}")
        self.good(0, "cmd_vel", 0.0)
        if not np.allclose(self.step()[0], self.cmd):
            problems.append("robot_0 did not resume on a good command")


RIGS = {LOCAL_NAV: LocalNavRig, TRACKER: TrackerRig, PLANNER: PlannerRig, SIM: SimRig}


@contextlib.contextmanager
def node_rigs() -> Iterator[dict[str, _Rig]]:
    """The four nodes in this process (rclpy's default context, shut down on exit)."""
    from giant_local_nav.node import LocalNavNode
    from giant_planner.node import PlannerNode
    from giant_sim.node import SimNode
    from giant_tracker.node import TrackerNode

    cfg = config_dir()
    with tempfile.TemporaryDirectory(prefix="giant_fuzz_") as tmp:
        over = Path(tmp) / "overrides.yaml"
        over.write_text(yaml.safe_dump(_overrides()))
        args = ["--ros-args"]
        for f in ("robot.yaml", "sim.yaml", "planner.yaml", "tracker.yaml", "local_nav.yaml"):
            args += ["--params-file", str(cfg / f)]
        args += ["--params-file", str(over)]
        rclpy.init(args=args)
        nodes = []
        try:
            for cls in (SimNode, PlannerNode, TrackerNode, LocalNavNode):
                nodes.append(cls())
            yield {name: RIGS[name](node) for name, node in
                   zip((SIM, PLANNER, TRACKER, LOCAL_NAV), nodes, strict=True)}
        finally:
            for n in nodes:
                with contextlib.suppress(Exception):
                    n.destroy_node()
            nodes.clear()
            gc.collect()    # free the simulator's pymunk space now, not at interpreter exit
            rclpy.try_shutdown()
