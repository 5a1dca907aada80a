"""Map scenarios on a real map_server map (the TurtleBot3 world, ../shared/maps): unknown and
occupied space are filled obstacles, starts and goals there are refused with a message that
says where and why, and robots following the planner's paths reach their goals without ever
being inside an obstacle cell.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from giant_common.geometry import clearance
from giant_sim.controllers import goal_seeking
from giant_sim.lidar import beam_angles
from giant_sim.mapfile import load_map
from giant_sim.occupancy import OCCUPIED, UNKNOWN, world_grid
from giant_sim.scenarios import Scenario, ScenarioError, fixed_robot_count, load_scenario
from giant_sim.world import ARRIVED, COLLIDED, World

TB3 = Path(__file__).resolve().parents[2].parent / "shared" / "maps" / "turtlebot3_world"
pytestmark = pytest.mark.skipif(not (TB3 / "map.yaml").is_file(),
                                reason=f"{TB3} absent (the TurtleBot3 map lives in ../shared)")

# Free space inside the hexagonal arena (pillars at x, y in {-1.1, 0, 1.1}).
ROBOTS = [((-2.0, -0.5, 0.0), (2.0, 0.5)),
          ((0.55, -1.7, math.pi / 2), (-0.55, 1.7)),
          ((1.6, -0.55, math.pi), (-1.6, 0.55))]
GREY = (-5.0, -5.0)        # unknown space outside the arena


def scenario_file(tmp_path: Path, robots, unknown: str | None = None) -> str:
    lines = ["name: tb3", "generator: map", "params:", f"  map_file: {TB3 / 'map.yaml'}"]
    if unknown is not None:
        lines.append(f"  unknown: {unknown}")
    lines.append("  robots:")
    for s, g in robots:
        theta = s[2] if len(s) > 2 else 0.0
        lines.append(f"    - {{start: [{s[0]}, {s[1]}, {theta}], goal: [{g[0]}, {g[1]}]}}")
    path = tmp_path / "tb3.yaml"
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def cell_centre(value: int) -> tuple[float, float]:
    gm = load_map(TB3 / "map.yaml")
    r, c = np.argwhere(gm.data == value)[len(np.argwhere(gm.data == value)) // 2]
    return gm.origin[0] + (c + 0.5) * gm.resolution, gm.origin[1] + (r + 0.5) * gm.resolution


def in_bad_cell(gm, xy: np.ndarray) -> np.ndarray:
    """Points in an unknown or occupied cell or off the map, straight from the grid values."""
    col = np.floor((xy[:, 0] - gm.origin[0]) / gm.resolution).astype(int)
    row = np.floor((xy[:, 1] - gm.origin[1]) / gm.resolution).astype(int)
    H, W = gm.shape
    ok = (row >= 0) & (row < H) & (col >= 0) & (col < W)
    bad = np.ones(len(xy), dtype=bool)
    v = gm.data[row[ok], col[ok]]
    bad[ok] = (v == UNKNOWN) | (v == OCCUPIED)
    return bad


def test_robots_follow_plans_on_the_turtlebot3_map_and_never_enter_unknown(tmp_path):
    OccupancyMap = pytest.importorskip("giant_planner.grid").OccupancyMap
    GlobalPlanner = pytest.importorskip("giant_planner.planner").GlobalPlanner

    path = scenario_file(tmp_path, ROBOTS)
    assert fixed_robot_count(path) == 3
    sc = load_scenario(path)                    # the robot count is the scenario's list
    assert sc.n == 3
    gm = world_grid(sc.geometry, 0.05)          # what /map carries: unknown cells kept
    assert int((gm.data == UNKNOWN).sum()) == 138722
    H, W = gm.shape
    planner = GlobalPlanner()                   # planner.yaml: unknown is an obstacle
    planner.set_map(OccupancyMap.from_flat(gm.data.ravel(), W, H, gm.resolution, *gm.origin))
    plans = [planner.plan(tuple(s[:2]), tuple(g)).points for s, g in zip(sc.starts, sc.goals,
                                                                          strict=True)]
    for p in plans:
        assert not in_bad_cell(gm, p).any()
        assert clearance(p, sc.geometry).min() > 0.2   # the body keeps clear of every wall
    w = World(sc)
    rel = beam_angles(w.lidar_specs[0])
    progress = [0] * w.n
    for _ in range(600):
        carrots = np.zeros((w.n, 2))
        for i, p in enumerate(plans):           # follow a point 0.6 m ahead on the plan
            d = np.linalg.norm(p - w.poses[i, :2], axis=1)
            progress[i] += int(np.argmin(d[progress[i]:]))
            ahead = np.nonzero(d[progress[i]:] > 0.6)[0]
            carrots[i] = p[progress[i] + ahead[0]] if len(ahead) else p[-1]
        w.step(goal_seeking(w.poses, carrots, w.scan(), rel, w.params.robot))
        assert not in_bad_cell(gm, w.poses[:, :2]).any()
        assert np.all(clearance(w.poses[:, :2], sc.geometry) > 0.0)
        if w.done:
            break
    assert list(w.status) == [ARRIVED] * 3, w.collided_with


def test_starts_and_goals_in_unknown_occupied_or_outside_are_refused(tmp_path):
    ok = ROBOTS[:2]
    path = scenario_file(tmp_path, [((*GREY, 0.0), (5.0, -5.0)), *ok])  # the drive
    with pytest.raises(ScenarioError, match=r"robot 0 start \(-5\.000, -5\.000\) is in unknown "
                                            r"space.*unknown: free"):
        load_scenario(path)
    wall = cell_centre(OCCUPIED)
    path = scenario_file(tmp_path, [ok[0], (ok[1][0], wall)])
    with pytest.raises(ScenarioError, match=rf"robot 1 goal \({wall[0]:.3f}, {wall[1]:.3f}\) is "
                                            r"in occupied space \(a map cell of value 100\)"):
        load_scenario(path)
    path = scenario_file(tmp_path, [ok[0], (ok[1][0], (12.0, 0.0))])
    with pytest.raises(ScenarioError, match=r"robot 1 goal \(12\.000, 0\.000\) is outside the "
                                            r"map \(x -10\.\.9\.2, y -10\.\.9\.2\)"):
        load_scenario(path)


def test_unknown_free_opens_the_grey_area_but_not_the_outside(tmp_path):
    robots = [((*GREY, 0.0), (-5.0, 5.0)), ROBOTS[0]]
    with pytest.raises(ScenarioError, match="unknown space"):
        load_scenario(scenario_file(tmp_path, robots, unknown="obstacle"))
    sc = load_scenario(scenario_file(tmp_path, robots, unknown="free"))
    assert sc.n == 2
    with pytest.raises(ScenarioError, match="outside the map"):
        load_scenario(scenario_file(tmp_path, [((-10.5, 0.0), (-5.0, 5.0))], unknown="free"))
    with pytest.raises(ScenarioError, match=r"unknown = 'maybe'; accepted values are "
                                            r"\['obstacle', 'free'\]"):
        load_scenario(scenario_file(tmp_path, robots, unknown="maybe"))


def test_robot_count_of_a_map_scenario(tmp_path):
    path = scenario_file(tmp_path, ROBOTS)
    assert load_scenario(path, agents=2).n == 2           # the first robots of the list
    with pytest.raises(ScenarioError, match="lists 3 robots, asked for 10"):
        load_scenario(path, agents=10)
    assert fixed_robot_count("doorway_eval") is None      # generated: any count


def test_a_robot_put_inside_unknown_space_is_collided_at_once(tmp_path):
    # A World built from an unchecked Scenario: the filled cells catch what no outline does.
    sc = load_scenario(scenario_file(tmp_path, ROBOTS[:1]))
    bad = Scenario("inside", sc.geometry, np.array([[*GREY, 0.0], [-2.0, -0.5, 0.0]]),
                   np.array([[5.0, -5.0], [2.0, 0.5]]))
    w = World(bad)
    w.step(np.array([[1.0, 0.0], [0.0, 0.0]]))
    assert w.status[0] == COLLIDED and w.collided_with[0] == "static"
    assert w.status[1] != COLLIDED


def test_driving_at_the_arena_wall_collides_on_its_outline(tmp_path):
    sc = load_scenario(scenario_file(tmp_path, [((-2.0, -0.5, math.pi), (2.0, 0.5))]))
    w = World(sc)
    for _ in range(30):
        w.step(np.array([[0.5, 0.0]]))
    assert w.status[0] == COLLIDED
    c = clearance(w.poses[:, :2], sc.geometry)[0]
    assert 0.2 - 0.5 * 0.1 / w.substeps - 1e-9 <= c <= 0.2       # stopped on first touch
    assert not in_bad_cell(load_map(TB3 / "map.yaml"), w.poses[:, :2]).any()
