"""Fuzzing every node's message handlers with malformed messages (issue 9).

The four real node classes run in this process (``giant_bringup.faults.rig``); each case
sends robot_0 one broken message through the node's own subscription callback and checks:
no exception escapes, robot_1 keeps being served, an unusable message is refused with a
warning naming the field and robot_0 stops, an accepted one keeps every output within the
limits, and robot_0 resumes once good messages return. Every listed fault is run once, then
hypothesis draws more (any float where the field is a number) with a bounded example count.
"""

from __future__ import annotations

import array
import math

import numpy as np
import pytest

pytest.importorskip("rclpy")

from giant_bringup.faults.fuzz import (  # noqa: E402
    NODES,
    cases,
    fuzz_settings,
    listed_cases,
)
from giant_bringup.faults.messages import (  # noqa: E402
    LOCAL_NAV,
    MAP_RES,
    MUTATIONS,
    PLANNER,
    SIM,
    TRACKER,
    broken,
    occupancy,
    scan,
)
from giant_bringup.faults.rig import node_rigs  # noqa: E402
from giant_common.throttle import Throttle  # noqa: E402
from hypothesis import given  # noqa: E402

EXAMPLES = 40          # drawn cases per node on top of the listed ones (make test stays quick)


@pytest.fixture(scope="module")
def rigs():
    with node_rigs() as r:
        yield r


def test_every_listed_fault_is_survived_and_stops_the_robot(rigs) -> None:
    failures = []
    for node, m, v in listed_cases():
        res = rigs[node].case(m, v)
        if res.problems:
            failures.append(f"{node} {m.name} = {v!r}: {'; '.join(res.problems)}")
    assert not failures, "\n".join(failures)


def test_the_table_covers_every_topic_and_node() -> None:
    topics = {m.topic for m in MUTATIONS}
    assert topics == {"scan", "odom", "plan", "goal_pose", "tracked_clusters", "map", "cmd_vel"}
    must = {n for m in MUTATIONS for v in m.values for n in m.rejects(v)}
    assert must == set(NODES)                  # every node has faults it must refuse
    assert len(listed_cases()) > 250


@pytest.mark.parametrize("node", NODES)
def test_fuzz_node_handlers(rigs, node: str) -> None:
    @fuzz_settings(EXAMPLES)
    @given(case=cases(node))
    def check(case) -> None:
        m, v = case
        res = rigs[node].case(m, v)
        assert not res.problems, f"{node} {m.name} = {v!r}: {'; '.join(res.problems)}"
    check()


def test_full_size_10000_by_10000_map_is_refused_and_service_goes_on(rigs) -> None:
    """A real 100-million-cell map (data matching its size): refused at once by the size
    limit (grid.max_cells / node.max_map_cells), the old map kept, robots still served."""
    big = occupancy()
    big.info.width = big.info.height = 10_000
    big.data = array.array("b", bytes(10_000 * 10_000))
    planner, tracker = rigs[PLANNER], rigs[TRACKER]
    for rig in (planner, tracker):
        mark = len(rig.log.records)
        rig.call("/map", big)
        assert not rig.crashed
        assert any("10000 x 10000" in t and "max" in t for t in rig.log.warned_since(mark))
    n1 = len(planner.paths[1])
    planner.request(1)
    assert planner.paths[1][n1:] and planner.paths[1][-1] > 0      # old map still used
    before = list(tracker.clouds)
    tracker.tick()
    assert tracker.clouds[0] > before[0] and tracker.clouds[1] > before[1]


def test_withdrawn_map_stops_every_robot_and_a_new_map_resumes_them(rigs) -> None:
    planner = rigs[PLANNER]
    planner.good(0, "map", 0.0)
    for robot in (0, 1):
        planner.request(robot)
    mark = [len(p) for p in planner.paths]
    gone = occupancy()
    gone.info.width = gone.info.height = 0
    gone.data = array.array("b")
    planner.call("/map", gone)
    assert [p[mark[i]:] for i, p in enumerate(planner.paths)] == [[0], [0]]
    mark = [len(p) for p in planner.paths]
    moved = occupancy()
    moved.info.resolution = MAP_RES           # the same room again: both replanned at once
    planner.call("/map", moved)
    assert all(p[mark[i]:] and p[-1] > 0 for i, p in enumerate(planner.paths))


def test_warnings_are_throttled_per_robot_and_topic(rigs) -> None:
    """A flood of bad scans from robot_0 costs one line per period, and does not hide the
    first warning about robot_1 (rclpy's own throttle is per call site: it would)."""
    m = next(m for m in MUTATIONS if m.name == "scan.angle_increment")
    ln = rigs[LOCAL_NAV]
    ln.node.throttle = Throttle(60.0)
    try:
        mark = len(ln.log.records)
        for _ in range(20):
            ln.call("/robot_0/scan", broken(m, 0.0, ln.now()))
        ln.call("/robot_1/scan", broken(m, 0.0, ln.now()))
        warned = ln.log.warned_since(mark)
        assert sum("robot_0/scan" in t for t in warned) == 1
        assert sum("robot_1/scan" in t for t in warned) == 1
    finally:
        ln.node.throttle = Throttle(0.0)
    tr = rigs[TRACKER]
    throttle = tr.node.throttle
    tr.node.throttle = Throttle(60.0)  # fresh: the earlier cases' warnings were just now
    try:
        mark = len(tr.log.records)
        for robot in (0, 0, 0, 0, 1):
            tr.t += 0.1
            tr.good(robot, "odom", tr.t)
            s = scan(tr.t, robot)
            s.angle_increment = 0.0
            tr.call(f"/robot_{robot}/scan", s)
        warned = tr.log.warned_since(mark)
        assert sum("[robot_0] scan" in t for t in warned) == 1
        assert sum("[robot_1] scan" in t for t in warned) == 1
    finally:
        tr.node.throttle = throttle


def test_throttle_counts_what_it_held_back() -> None:
    now = [0.0]
    th = Throttle(2.0, clock=lambda: now[0])
    out: list[str] = []
    assert th.emit("a", "first", out.append)
    assert not th.emit("a", "again", out.append) and not th.emit("a", "again", out.append)
    assert th.emit("b", "other key", out.append)
    now[0] = 2.5
    assert th.emit("a", "later", out.append)
    assert out == ["first", "other key", "later (+2 similar since the last)"]
    with pytest.raises(ValueError, match="warn_throttle_s"):
        Throttle(math.nan)


def test_nan_command_stops_the_simulated_robot_at_once(rigs) -> None:
    """Not 'ignored until the 0.5 s watchdog': the very next step has the robot standing."""
    sim = rigs[SIM]
    m = next(m for m in MUTATIONS if m.name == "cmd_vel.linear.x")
    res = sim.case(m, math.nan)
    assert not res.problems
    assert np.all(sim.node.world.velocities[1] != 0.0)
