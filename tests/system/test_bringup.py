"""giant_bringup: the whole stack as separate processes over DDS, run by the runner.

End-to-end tests start the ``giant_bringup`` executable (its children inherit the test's
ROS_DOMAIN_ID from conftest) and check what it reports against the simulator's ground truth
seen independently by a probe node, against /proc (no process left behind) and against the
exit codes documented in the README. The rest are fast checks of the pieces without ROS.
"""

from __future__ import annotations

import ast
import json
import math
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from rosutil import REPO, executable, spin_once

rclpy = pytest.importorskip("rclpy")
from giant_bringup.stack import Bringup, BringupError, ExitCode  # noqa: E402
from giant_bringup.stack.config import load_config  # noqa: E402
from giant_bringup.stack.layout import child_specs, params_document  # noqa: E402
from giant_common.robot import shared_params  # noqa: E402
from giant_local_nav.lockstep import InputSync  # noqa: E402
from giant_sim.episode_status import EpisodeStatus, from_msg, to_msg  # noqa: E402
from giant_sim.scenarios import load_scenario  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402

from giant_common.config import ConfigError  # noqa: E402

TINY = """name: tiny_circle
description: "3 robots swapping sides of a 4 m circle (bringup tests)"
generator: circle
size: 4.0
robots: 3
params: {radius_frac: 0.5}
"""
WAIT_S = 180.0   # generous: the machine may be loaded; nothing here asserts on speed


def start(tmp_path: Path, *args: str) -> tuple[subprocess.Popen, Path, Path]:
    """Start giant_bringup in its own session; returns (process, output dir, stderr file)."""
    out = tmp_path / "out"
    err = tmp_path / "stderr.txt"
    proc = subprocess.Popen([executable("giant_bringup"), "--output", str(out), *args],
                            stdout=subprocess.DEVNULL, stderr=open(err, "w"),  # noqa: SIM115
                            start_new_session=True, cwd=REPO)
    return proc, out, err


def wait_for_text(path: Path, text: str, proc: subprocess.Popen, timeout: float = WAIT_S
                  ) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text():
            return
        assert proc.poll() is None, f"giant_bringup exited early:\n{path.read_text()}"
        time.sleep(0.05)
    raise AssertionError(f"'{text}' not printed within {timeout} s:\n{path.read_text()}")


def process_groups_alive(pgids: list[int]) -> list[tuple[int, int, str]]:
    """(pid, pgid, state) of every live process in the given process groups, from /proc."""
    alive = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rfind(")") + 2:].split()
        if int(fields[2]) in pgids and fields[0] not in ("Z", "X"):
            alive.append((int(entry), int(fields[2]), fields[0]))
    return alive


def children_of(out: Path) -> list[dict]:
    return json.loads((out / "logs" / "children.json").read_text())["children"]


def finish(proc: subprocess.Popen) -> int:
    try:
        return proc.wait(timeout=WAIT_S)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


class GroundTruth:
    """A probe node recording every robot's /robot_<i>/ground_truth (stamp, x, y, v)."""

    def __init__(self, n: int) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node(f"gt_probe_{os.getpid()}", context=self.ctx)
        self.samples: dict[int, list[tuple[float, float, float, float]]] = {i: [] for i in
                                                                             range(n)}
        for i in range(n):
            self.node.create_subscription(Odometry, f"/robot_{i}/ground_truth",
                                          lambda m, i=i: self._add(i, m), 100)

    def _add(self, i: int, m: Odometry) -> None:
        t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        p = m.pose.pose.position
        self.samples[i].append((t, p.x, p.y, m.twist.twist.linear.x))

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


# ------------------------------------------------------------------ end to end over DDS
def test_lockstep_episode_outcomes_match_ground_truth(tmp_path):
    """3 robots, one process per node per robot (auto grouping), lockstep, to the end."""
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(TINY)
    probe = GroundTruth(3)
    try:
        proc, out, err = start(tmp_path, "--scenario", str(scenario), "--agents", "3",
                               "--clock", "lockstep", "--max-time", "30", "--seed", "3")
        deadline = time.monotonic() + WAIT_S
        while proc.poll() is None and time.monotonic() < deadline:
            spin_once(probe.node, 0.05)
        for _ in range(10):                  # messages still queued for the probe
            spin_once(probe.node, 0.02)
        code = finish(proc)
    finally:
        probe.close()
    log = err.read_text()
    assert code == 0, log
    doc = json.loads((out / "bringup.json").read_text())
    assert doc["exit_code"] == 0 and doc["grouping"] == "per_robot"
    assert len(children_of(out)) == 1 + 3 * 3
    ep = doc["episodes"][0]
    assert ep["outcome"] == "complete" and ep["seed"] == 3
    sc = load_scenario(str(scenario), agents=3, seed=3)
    tol = shared_params().episode.goal_tolerance
    radius = shared_params().robot.radius
    finals = np.array([sorted(probe.samples[i])[-1][1:3] for i in range(3)])
    outcomes = [r["outcome"] for r in ep["robots_detail"]]
    for i, rec in enumerate(ep["robots_detail"]):
        gt = np.array(probe.samples[i])
        assert len(gt), f"no ground truth for robot_{i}"
        gt = gt[np.argsort(gt[:, 0])]
        d = np.hypot(gt[:, 1] - sc.goals[i, 0], gt[:, 2] - sc.goals[i, 1])
        if rec["outcome"] == "success":
            # it stopped within the tolerance, and the first such step ends within one
            # control period after the event time the runner reports
            assert d[-1] <= tol + 1e-9, (i, d[-1])
            t_first = gt[np.argmax(d <= tol + 1e-9), 0]
            assert rec["travel_time_s"] <= t_first + 1e-6 < rec["travel_time_s"] + 0.1 + 1e-6
            moving = gt[(gt[:, 0] > 0) & (gt[:, 0] <= t_first + 1e-6), 3]
            assert rec["avg_speed_mps"] == pytest.approx(np.mean(np.abs(moving)), abs=0.03)
        elif rec["outcome"] == "stuck":
            assert np.all(d > tol)
            assert ep["sim_time_s"] == pytest.approx(30.0, abs=1e-6)
        else:   # collision: the tiny circle has no walls, so it is frozen touching a robot
            assert rec["outcome"] == "collision"
            others = np.delete(finals, i, axis=0)
            assert np.min(np.hypot(*(others - finals[i]).T)) <= 2 * radius + 0.05
    assert doc["metrics"]["success_rate"] == pytest.approx(outcomes.count("success") / 3)
    assert doc["metrics"]["collision_rate"] == pytest.approx(outcomes.count("collision") / 3)
    assert (out / "bringup.png").stat().st_size > 0 and (out / "bringup.gif").stat().st_size > 0
    assert not process_groups_alive([c["pgid"] for c in children_of(out)])


def test_ctrl_c_during_an_episode_leaves_no_process(tmp_path):
    proc, out, err = start(tmp_path, "--scenario", "circle_eval", "--agents", "3",
                           "--grouping", "per_package", "--clock", "lockstep")
    wait_for_text(err, "running", proc)
    kids = children_of(out)
    assert {c["role"] for c in kids} == {"sim", "planner", "tracker", "local_nav"}
    proc.send_signal(signal.SIGINT)
    code = finish(proc)
    log = err.read_text()
    assert code == 130, log
    assert "interrupted by SIGINT" in log
    assert not process_groups_alive([c["pgid"] for c in kids])
    assert not any(Path(f"/proc/{c['pid']}").exists() for c in kids)
    doc = json.loads((out / "bringup.json").read_text())  # what was gathered is written
    assert doc["exit_code"] == 130 and doc["status"] == "finished"
    assert doc["episodes"][0]["outcome"] == "interrupted"
    assert doc["metrics"]["episodes"] == 0     # an interrupted episode is not scored


def test_a_child_that_dies_is_reported_and_fails_the_run(tmp_path):
    proc, out, err = start(tmp_path, "--scenario", "circle_eval", "--agents", "3",
                           "--grouping", "per_package")
    wait_for_text(err, "running", proc)
    kids = children_of(out)
    tracker = next(c for c in kids if c["role"] == "tracker")
    os.killpg(tracker["pgid"], signal.SIGKILL)
    code = finish(proc)
    log = err.read_text()
    assert code == 4, log
    assert f"tracker_node (pid {tracker['pid']}) died" in log and "killed by SIGKILL" in log
    doc = json.loads((out / "bringup.json").read_text())
    died = [e for e in doc["events"] if e["event"] == "died"]
    assert [(e["child"], e["pid"]) for e in died] == [("tracker_node", tracker["pid"])]
    assert doc["episodes"][0]["outcome"] == "failed"
    assert not process_groups_alive([c["pgid"] for c in kids])


def test_respawn_brings_a_dead_child_back(tmp_path):
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(TINY)
    proc, out, err = start(tmp_path, "--scenario", str(scenario), "--agents", "3",
                           "--grouping", "per_package", "--respawn", "--max-time", "30")
    wait_for_text(err, "running", proc)
    nav = next(c for c in children_of(out) if c["role"] == "local_nav")
    os.killpg(nav["pgid"], signal.SIGKILL)
    wait_for_text(err, "respawned", proc)
    new = next(c for c in children_of(out) if c["role"] == "local_nav")
    assert new["pid"] != nav["pid"] and new["restarts"] == 1
    code = finish(proc)
    log = err.read_text()
    assert code == 0, log
    doc = json.loads((out / "bringup.json").read_text())
    assert [e["event"] for e in doc["events"] if e["child"] == "local_nav_node"] == [
        "died", "respawned"]
    ep = doc["episodes"][0]
    assert ep["outcome"] == "complete"
    # its robots recovered: the new process drove robots to their goals after the restart
    died_at = next(e["sim_time_s"] for e in doc["events"] if e["event"] == "died")
    assert any(r["outcome"] == "success" and r["travel_time_s"] > died_at + 1.0
               for r in ep["robots_detail"]), (died_at, ep["robots_detail"])
    assert not process_groups_alive([c["pgid"] for c in children_of(out)])


# ------------------------------------------------------------------ pieces, without DDS
def test_bad_config_is_a_clear_error_with_exit_2(tmp_path):
    cfg = tmp_path / "bad.yaml"
    text = (REPO / "config" / "bringup.yaml").read_text().replace("clock: lockstep",
                                                                  "clock: warp")
    cfg.write_text(text)
    r = subprocess.run([executable("giant_bringup"), "--config", str(cfg)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "parameter 'clock' must be one of ['lockstep', 'realtime'], got 'warp'" in r.stderr
    with pytest.raises(BringupError) as e:
        Bringup(load_config(overrides={"scenario": "atlantis"}))
    assert e.value.code == ExitCode.CONFIG == 2 and "unknown scenario 'atlantis'" in str(e.value)
    with pytest.raises(ConfigError, match=r"lockstep: need republish_s < sync_timeout_s"):
        load_config(overrides={"lockstep.sync_timeout_s": 9.0})


def test_grouping_and_parameters_of_the_children():
    cfg = load_config()
    above = cfg.auto_per_package_above
    few = child_specs(cfg, above, seed=4)
    many = child_specs(cfg, above + 1, seed=4)
    assert len(few) == 1 + 3 * above and len(many) == 4
    assert {s.namespace for s in few if s.kind.role == "tracker"} == {
        f"robot_{i}" for i in range(above)}
    sim = few[0]
    assert sim.kind.executable == "sim_node" and not sim.respawnable
    assert sim.parameters["seed"] == 4 and sim.parameters["start_paused"] is True
    assert sim.parameters["noise"] is True                       # sim.yaml's switch ...
    assert sim.parameters["noise.position_m"] == pytest.approx(0.1)   # ... robot.yaml's noise
    nav = many[-1]
    assert nav.parameters["num_robots"] == above + 1 and nav.parameters["sync_inputs"] is True
    # the recovery's draws come from the episode seed (and each robot's name)
    assert nav.parameters["recovery.seed"] == 4
    assert {s.parameters["recovery.seed"] for s in few if s.kind.role == "local_nav"} == {4}
    assert '"inf"' in params_document(sim)       # rcl must read no_return as a string
    rt = child_specs(load_config(overrides={"clock": "realtime", "neighbours": "none"}), 2, 0)
    assert [s.kind.role for s in rt].count("tracker") == 0
    assert all(s.parameters.get("sync_inputs") is False for s in rt if s.kind.role ==
               "local_nav")


def test_launch_file_parses_and_mirrors_the_runner_config():
    path = REPO / "launch" / "giant.launch.py"
    source = path.read_text()
    tree = ast.parse(source, str(path))
    compile(tree, str(path), "exec")
    names = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in names
    assert "load_config" in source and "child_specs" in source
    try:
        import launch_ros  # noqa: F401
    except ImportError:
        return    # the PyPI wheels have no launch_ros; with a full ROS install, build it
    ns: dict = {}
    exec(compile(tree, str(path), "exec"), ns)
    assert ns["generate_launch_description"]().entities


def test_input_sync_holds_a_scan_until_its_inputs_arrive():
    sync = InputSync(2, timeout_s=1.0, need_neighbours=True)
    odom, clusters = np.full(2, np.nan), np.full(2, np.nan)
    assert sync.is_new(0, 0.3)
    sync.hold(0, 0.3, wall=10.0)
    assert not sync.is_new(0, 0.3)             # a re-send while held
    odom[0] = 0.3
    assert sync.complete(odom, clusters) == [] and sync.missing(0, odom, clusters) == "neighbours"
    clusters[0] = 0.2                           # the clusters of the previous scan: not enough
    assert sync.complete(odom, clusters) == []
    clusters[0] = 0.3
    assert sync.complete(odom, clusters) == [0]
    sync.answer([0])
    assert not sync.is_new(0, 0.3) and sync.is_new(0, 0.4)   # answered once, never again
    sync.hold(1, 0.4, wall=10.0)
    assert sync.expired(10.5) == [] and sync.expired(11.1) == [1]
    assert sync.missing(1, odom, clusters) == "odom"


def test_episode_status_round_trip_is_exact():
    s = EpisodeStatus(
        time=12.3, steps=123, done=True, held=True, paused=False, scenario="x", seed=7,
        status=np.array([0, 1, 2], np.int8), event_time=np.array([np.nan, 11.975, 3.1]),
        poses=np.array([[1 / 3, -2.0, math.pi], [0.1, 0.2, 0.3], [4.0, 5.0, -1.0]]),
        travel_steps=np.array([123, 120, 31]), speed_sum=np.array([61.7, 99.9 / 7, 3.0]),
        collided_with=["", "", "robot_0"], lockstep_timeouts=2, rejected_commands=1)
    back = from_msg(to_msg(s))
    assert back.time == s.time and back.steps == 123 and back.done and not back.paused
    np.testing.assert_array_equal(back.status, s.status)
    np.testing.assert_array_equal(back.event_time, s.event_time)
    np.testing.assert_array_equal(back.poses, s.poses)
    np.testing.assert_array_equal(back.speed_sum, s.speed_sum)
    assert back.collided_with == s.collided_with and back.lockstep_timeouts == 2
    np.testing.assert_allclose(back.mean_speeds(), s.speed_sum / s.travel_steps)
