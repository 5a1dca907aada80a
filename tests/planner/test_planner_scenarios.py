"""The planner on the simulator's evaluation maps: every robot gets a plan that keeps clear.

The clearance is measured against the exact static geometry (walls, discs), not the grid, so
this checks the whole chain: rasterisation, inflation defaults, search, straightening and
resampling. It is why the default safety margin is what it is: the 0.8 m door of doorway_eval
must stay passable while plans keep the body away from walls.
"""

from __future__ import annotations

import numpy as np
import pytest
from giant_planner.grid import OccupancyMap
from giant_planner.planner import GlobalPlanner

sim_occupancy = pytest.importorskip("giant_sim.occupancy")
sim_scenarios = pytest.importorskip("giant_sim.scenarios")
sim_geometry = pytest.importorskip("giant_common.geometry")


def dense(points: np.ndarray, step: float) -> np.ndarray:
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(2, int(np.ceil(np.hypot(*(b - a)) / step)) + 1)
        out.append(a + np.linspace(0.0, 1.0, n)[1:, None] * (b - a))
    return np.vstack(out)


@pytest.mark.parametrize("name", ["doorway_eval", "corridor_eval", "random_eval"])
def test_every_robot_gets_a_clear_plan(name):
    sc = sim_scenarios.load_scenario(name, seed=1)
    gm = sim_occupancy.occupancy_grid(sc.geometry, resolution=0.05)
    H, W = gm.data.shape
    planner = GlobalPlanner()
    planner.set_map(OccupancyMap.from_flat(gm.data.ravel(), W, H, gm.resolution, *gm.origin))
    p = planner.params
    worst = np.inf
    for start, goal in zip(sc.starts[:, :2], sc.goals, strict=True):
        plan = planner.plan(tuple(start), tuple(goal))
        assert np.array_equal(plan.points[-1], goal)
        gaps = np.hypot(*np.diff(plan.points, axis=0).T)
        assert gaps.max() <= p.path_spacing + 1e-9
        # samples within one cell of the ends may sit where the robot itself starts/stops
        samples = dense(plan.points, 0.01)
        near_end = (np.hypot(*(samples - start).T) < 0.05) | (np.hypot(*(samples - goal).T) < 0.05)
        c = sim_geometry.clearance(samples[~near_end], sc.geometry)
        worst = min(worst, float(c.min()))
    # the body (robot radius) never touches; the margin holds to within one grid cell
    assert worst >= p.inflation_radius - gm.resolution
    assert worst > p.robot_radius
