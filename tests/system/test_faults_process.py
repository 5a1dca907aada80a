"""Process faults in the bringup (issue 9): a node process SIGKILLed mid-episode, Ctrl-C.

Two robots on the 15 m circle in real time, one process per node per robot, so that killing
``<node>[robot_0]`` hurts robot_0 only. With ``respawn.enabled`` the runner must report the
death (which child, when), restart it, and the robot must recover and finish; meanwhile
the affected robot stands still (the simulator's watchdog for a dead local_nav_node, stale
tracked_clusters for a dead tracker_node) and the other one drives on.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from giant_bringup.faults.process import kill_during_episode  # noqa: E402
from giant_bringup.stack import load_config  # noqa: E402
from giant_bringup.stack.processes import group_members  # noqa: E402
from giant_common.robot import shared_params  # noqa: E402
from giant_sim.params import sim_params  # noqa: E402
from rosutil import executable  # noqa: E402

KILL_AT_S = 2.0           # sim time: both robots are well under way, far from each other


def _cfg(tmp_path: Path, **over):
    base = {"agents": 2, "scenario": "circle_eval", "clock": "realtime",
            "grouping": "per_robot", "respawn.enabled": True, "episodes": 1,
            "output_dir": str(tmp_path), "render.png": False, "render.gif": False}
    return load_config(overrides={**base, **over})


def _check_recovered(rep, victim_robot: int) -> None:
    assert rep.exit_code == 0, rep.reason
    assert rep.robots == (victim_robot,)
    died = rep.died_event
    assert died is not None and "killed by SIGKILL" in died["detail"]
    assert died["sim_time_s"] is not None and abs(died["sim_time_s"] - rep.killed_at_s) < 2.0
    assert rep.respawned_event is not None
    assert rep.stopped_at_s is not None, "the victim's robot never stood still"
    assert rep.resumed_at_s is not None and rep.resumed_at_s > rep.stopped_at_s
    # The bystander drives on at no less than half its top speed while the victim is out;
    # the outage lasts about cmd_timeout_s plus the respawn, so no fixed distance holds.
    outage_s = rep.resumed_at_s - rep.killed_at_s
    assert rep.others_moved_m >= 0.5 * shared_params().robot.v_max * outage_s, (
        f"the other robot did not keep driving: {rep.others_moved_m:.2f} m in {outage_s:.2f} s")
    assert rep.summary["success_rate"] == 1.0, rep.summary      # both recovered and finished


def test_killed_local_nav_robot_stops_by_watchdog_respawn_recovers(tmp_path) -> None:
    rep = kill_during_episode(_cfg(tmp_path), "local_nav_node[robot_0]", KILL_AT_S)
    _check_recovered(rep, 0)
    # The simulator's watchdog: no cmd_vel for cmd_timeout_s of sim time -> standing.
    assert rep.stopped_at_s - rep.killed_at_s <= sim_params().cmd_timeout_s + 0.5
    assert rep.died_event["child"] == "local_nav_node[robot_0]" and rep.died_event["t_s"] > 0


def test_killed_tracker_robot_stops_on_stale_clusters_respawn_recovers(tmp_path) -> None:
    rep = kill_during_episode(_cfg(tmp_path), "tracker_node[robot_1]", KILL_AT_S)
    _check_recovered(rep, 1)


def test_killed_planner_is_reported_and_respawned_robots_finish(tmp_path) -> None:
    """The robot keeps the latched plan (still valid), so it need not stop; a respawned
    planner re-plans from the latched goal."""
    rep = kill_during_episode(_cfg(tmp_path), "planner_node[robot_0]", KILL_AT_S)
    assert rep.exit_code == 0, rep.reason
    assert rep.died_event and rep.respawned_event
    assert rep.summary["success_rate"] == 1.0, rep.summary


def test_killed_local_nav_without_respawn_others_finish(tmp_path) -> None:
    """respawn.keep_running: the dead child is reported, its robot stands (watchdog) until the
    time limit, the other robot finishes, and the run still exits CHILD_DIED (4)."""
    cfg = _cfg(tmp_path, **{"respawn.enabled": False, "respawn.keep_running": True,
                            "max_time_s": 30.0})
    rep = kill_during_episode(cfg, "local_nav_node[robot_0]", KILL_AT_S)
    assert rep.exit_code == 4, rep.reason
    assert rep.died_event is not None and "killed by SIGKILL" in rep.died_event["detail"]
    assert rep.respawned_event is None
    assert rep.stopped_at_s is not None and rep.resumed_at_s is None
    assert rep.others_moved_m > 1.0
    assert rep.summary["success_rate"] == 0.5, rep.summary      # robot_1 arrived, robot_0 not


def _children(out: Path) -> list[dict]:
    p = out / "logs" / "children.json"
    return json.loads(p.read_text())["children"] if p.exists() else []


@pytest.mark.parametrize("when", ["starting", "running"])
def test_ctrl_c_at_any_moment_stops_every_child_within_5_s(tmp_path, when: str) -> None:
    """SIGINT to giant_bringup while its children start, and mid-episode: every process
    group gone within 5 s, the results file written (partial), exit status 130."""
    out = tmp_path / "run"
    cmd = [executable("giant_bringup"), "--agents", "2", "--clock", "realtime",
           "--grouping", "per_robot", "--output", str(out)]
    log = tmp_path / "runner.log"
    with open(log, "w") as f:
        proc = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, env=dict(os.environ))
    seen: dict[int, str] = {}
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            kids = _children(out)
            seen.update({c["pgid"]: c["name"] for c in kids})
            text = log.read_text()
            if when == "starting" and len(kids) >= 4:
                break
            if when == "running" and "running" in text:
                time.sleep(1.0)
                break
            time.sleep(0.02)
        assert proc.poll() is None, log.read_text()[-3000:]
        seen.update({c["pgid"]: c["name"] for c in _children(out)})
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        left = seen
        while left and time.monotonic() - t0 < 10:
            left = {g: n for g, n in seen.items() if group_members(g)}
            time.sleep(0.02)
        gone_s = time.monotonic() - t0
        code = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not left and gone_s <= 5.0, (left, gone_s)
    assert code == 128 + signal.SIGINT, log.read_text()[-3000:]
    doc = json.loads((out / "bringup.json").read_text())
    assert doc["status"] == "finished" and doc["exit_code"] == 130
    assert doc["episodes"] and doc["episodes"][0]["outcome"] == "interrupted"
