"""``giant_topic list`` / ``info`` answer as ``ros2 topic list`` / ``info`` do, daemon running.

The daemon has listened to the graph all along; a fresh ``giant_topic`` must listen until it
has heard every participant (Fast DDS announces each one every 3 s) before it answers. Ten
rounds, each comparing both tools on the same graph: a simulator and a planner (so that /map
has a publisher and a subscriber).
"""

from __future__ import annotations

import subprocess

from ros2env import wait_for

ROUNDS = 10
START_S = 90.0


def test_giant_topic_matches_ros2_topic_with_a_daemon(ros2, tmp_path):
    with ros2.start("ros2", "run", "giant_sim", "sim_node", "--ros-args", "-p", "agents:=2",
                    log=tmp_path / "sim.log") as sim, \
            ros2.start("ros2", "run", "giant_planner", "planner_node", "--ros-args", "-r",
                       "__ns:=/robot_1", log=tmp_path / "planner.log"):
        ros2.run("ros2", "daemon", "start")
        full = "Type: nav_msgs/msg/OccupancyGrid\nPublisher count: 1\nSubscription count: 1\n"
        assert wait_for(lambda: ros2.run("ros2", "topic", "info", "/map").stdout == full,
                        START_S, sim, period=1.0), (tmp_path / "planner.log").read_text()
        reference = ros2.run("ros2", "topic", "list", "-t").stdout
        assert "/robot_1/plan [nav_msgs/msg/Path]" in reference.splitlines()
        mismatches = []
        for i in range(ROUNDS):
            # all four at once: each giant_topic listens to discovery for a few seconds
            cmds = [["giant_topic", "list", "-t"], ["giant_topic", "info", "/map"],
                    ["ros2", "topic", "list", "-t"], ["ros2", "topic", "info", "/map"]]
            procs = [subprocess.Popen(c, env=ros2.env, text=True, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE) for c in cmds]
            outs = [p.communicate(timeout=60) for p in procs]
            got, want = outs[:2], [out for out, _ in outs[2:]]
            assert want == [reference, full], "the graph changed under the test"
            for what, (out, err), ref in zip(("list -t", "info /map"), got, want, strict=True):
                if out != ref:
                    mismatches.append(f"round {i} {what}:\n{out}{err}")
        assert sim.poll() is None, (tmp_path / "sim.log").read_text()
    assert not mismatches, "\n".join(mismatches)
