"""Stale and withdrawn inputs stop the robot within one control period; good data resumes it.

The real local_nav and planner node classes run in this process with their clock replaced by
a simulated one, so "within one control period" is checked on simulated time, exactly: the
node's timer is called every 10 ms of that clock, as the executor would, scans come every
0.1 s, and the first zero command must follow the moment an input passes
``stale_timeout_s`` (0.5 s, config/local_nav.yaml) by at most one period (robot.dt).
"""

from __future__ import annotations

import array
import dataclasses

import pytest

pytest.importorskip("rclpy")

from giant_bringup.faults.messages import ROBOTS, goal, occupancy, odom, path  # noqa: E402
from giant_bringup.faults.rig import node_rigs  # noqa: E402
from giant_common.robot import shared_params  # noqa: E402
from giant_local_nav.params import local_nav_params  # noqa: E402

STALE = local_nav_params().stale_timeout_s
PERIOD = shared_params().robot.dt
TIMER = 0.01


class Clock:
    """A settable clock standing in for the node's ROS clock."""

    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture(scope="module")
def rigs():
    with node_rigs() as r:
        yield r


@pytest.fixture
def nav(rigs):
    ln = rigs["local_nav"]
    clock = Clock()
    ln.node._now = clock
    ln.clock = clock
    ln.prime()
    assert ln.last(0) and ln.last(0) != (0.0, 0.0)
    yield ln
    del ln.node._now


def run(ln, seconds: float, inputs: dict[int, tuple[str, ...]]) -> float | None:
    """Advance the clock in timer ticks for ``seconds``; every 0.1 s send each robot the
    listed topics. Returns the time robot_0 was first commanded to stop, if it was."""
    stopped = None
    n0 = len(ln.cmds[0])
    steps = int(round(seconds / TIMER))
    for k in range(1, steps + 1):
        ln.clock.t += TIMER
        if k % int(round(PERIOD / TIMER)) == 0:
            for robot, topics in inputs.items():
                for topic in topics:
                    ln.good(robot, topic, ln.clock.t)
        ln.node._on_timer()
        if stopped is None and any(c == (0.0, 0.0) for c in ln.cmds[0][n0:]):
            stopped = ln.clock.t
    return stopped


ALL = ("odom", "tracked_clusters", "scan")


@pytest.mark.parametrize("missing", ["scan", "odom", "tracked_clusters"])
def test_stale_input_stops_within_one_period_and_resumes(nav, missing: str) -> None:
    last_good = nav.clock.t
    partial = tuple(t for t in ALL if t != missing)
    stopped = run(nav, 1.0, {0: partial, 1: ALL})
    assert stopped is not None, f"robot_0 kept driving without {missing}"
    assert STALE < stopped - last_good <= STALE + PERIOD + 1e-9
    assert nav.last(1) != (0.0, 0.0)                       # the other robot drives on
    assert nav.node.last_status[0].value.startswith(("stale", "no_"))
    run(nav, 0.2, {0: ALL, 1: ALL})
    assert nav.last(0) != (0.0, 0.0)                       # good data: it drives again


def test_plan_for_an_old_goal_stops_until_the_new_plan(nav) -> None:
    g = goal(nav.clock.t, 0)
    g.pose.position.y += 1.0                               # the user moved the goal
    nav.call(f"/{ROBOTS[0]}/goal_pose", g)
    run(nav, PERIOD, {0: ALL, 1: ALL})                     # the next control period
    assert nav.last(0) == (0.0, 0.0)
    assert nav.node.last_status[0].value == "plan_for_old_goal"
    assert nav.last(1) != (0.0, 0.0)
    p = path(nav.clock.t, 0)
    for ps in p.poses:                                     # the planner's answer
        ps.pose.position.y += 1.0
    nav.call(f"/{ROBOTS[0]}/plan", p)
    run(nav, PERIOD, {0: ALL, 1: ALL})
    assert nav.last(0) != (0.0, 0.0)
    nav.good(0, "goal_pose", nav.clock.t)
    nav.good(0, "plan", nav.clock.t)


def test_withdrawn_map_stops_robots_through_the_planner_and_returns(rigs, nav) -> None:
    """planner_node's answer to a 0 x 0 map (an empty Path per robot) fed to local_nav:
    both robots stop in the next period; the map's return replans and restarts them."""
    planner = rigs["planner"]
    planner.good(0, "map", 0.0)
    for robot in (0, 1):
        planner.request(robot)
    gone = occupancy()
    gone.info.width = gone.info.height = 0
    gone.data = array.array("b")
    marks = [len(m) for m in planner.messages]
    planner.call("/map", gone)
    for robot in (0, 1):
        (empty,) = planner.messages[robot][marks[robot]:]
        nav.call(f"/{ROBOTS[robot]}/plan", empty)
    run(nav, PERIOD, {0: ALL, 1: ALL})
    assert nav.last(0) == (0.0, 0.0) and nav.last(1) == (0.0, 0.0)
    assert nav.node.last_status[0].value == "empty_plan"
    marks = [len(m) for m in planner.messages]
    planner.call("/map", occupancy())
    for robot in (0, 1):
        new = planner.messages[robot][marks[robot]:]
        assert new and len(new[-1].poses) > 0
        nav.call(f"/{ROBOTS[robot]}/plan", new[-1])
    run(nav, PERIOD, {0: ALL, 1: ALL})
    assert nav.last(0) != (0.0, 0.0) and nav.last(1) != (0.0, 0.0)


def test_simulator_restart_clock_going_back_replans_at_once(rigs) -> None:
    """A new sim_node starts its clock at 0 again while the planner lives on: a robot that
    teleported to its new start must be replanned now, not once the new clock has passed
    the old one (replan.min_interval is paced on the node's clock)."""
    planner = rigs["planner"]
    planner.node.settings = dataclasses.replace(planner.node.settings, replan_min_interval=1.0)
    clock = [120.0]
    planner.node._clock_s = lambda: clock[0]
    try:
        planner.good(0, "map", 0.0)
        planner.request(0)                       # planned at t = 120 s of the old clock
        assert planner.paths[0][-1] > 0
        clock[0] = 0.2                           # the new simulator's clock
        n = len(planner.paths[0])
        moved = odom(0.0, 0)
        moved.pose.pose.position.y += 1.0        # 1 m off the plan: a deviation replan
        planner.call(f"/{ROBOTS[0]}/odom", moved)
        assert len(planner.paths[0]) == n + 1 and planner.paths[0][-1] > 0
    finally:
        del planner.node._clock_s
        planner.node.settings = dataclasses.replace(planner.node.settings,
                                                    replan_min_interval=0.0)
