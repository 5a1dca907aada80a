"""Generated layouts are solvable by the stack: every robot's goal has a global plan, and in a
corridor the robots parked on their goals leave a way through to every other goal.

The reference is the stack's own A* planner (``giant_planner``) on the rasterised world,
the same planner every method follows in the evaluation: a robot without a plan never moves.
"""

from dataclasses import replace

import numpy as np
import pytest
from giant_common.geometry import StaticGeometry
from giant_common.robot import shared_params
from giant_experiments.evaluation.harness import plan_paths
from giant_planner.errors import PlanningError
from giant_planner.grid import OccupancyMap
from giant_planner.params import load_params
from giant_planner.planner import GlobalPlanner
from giant_sim.occupancy import world_grid
from giant_sim.scenarios import ScenarioError, gen_hallway, load_scenario, route_margin

RADIUS = shared_params().robot.radius


@pytest.mark.parametrize("name,agents,seeds", [
    ("gen_room_32walls", 16, range(300000, 300006)),   # 10 of 16 robots had no plan at 300000
    ("dev_room_walls", 20, range(200000, 200006)),
    ("room_train", 16, range(200000, 200004)),
])
def test_every_robot_of_a_walled_room_has_a_plan(name, agents, seeds):
    """A gap the body fits through but the planner's inflated grid closes is no route: the
    room generator accepts a layout only if the planner can reach every goal."""
    for seed in seeds:
        sc = load_scenario(name, agents=agents, seed=seed)
        paths, _ = plan_paths(sc)
        planless = [i for i, p in enumerate(paths) if len(p) == 0]
        assert not planless, f"{name} seed {seed}: robots {planless} have no plan"


def test_route_margin_is_the_planners_safety_margin():
    p = load_params()
    assert route_margin() == pytest.approx(p.safety_margin)
    assert RADIUS + route_margin() == pytest.approx(p.inflation_radius)


BODY_MARGIN = 0.05
"""m: the gap a robot keeps from parked robots and walls on its way in the corridor test (a
physical margin; the planner's own 0.1 m does not apply to robots it does not see)."""


def _plan_among_parked(sc, parked: np.ndarray, start, goal):
    """Plan ``start`` -> ``goal`` with the robots at ``parked`` as disc obstacles, keeping
    ``BODY_MARGIN`` from everything."""
    geom = StaticGeometry(bounds=sc.geometry.bounds)
    geom.add_segments(sc.geometry.segments)
    if len(parked):
        geom.add_discs(np.column_stack([parked, np.full(len(parked), RADIUS)]))
    gm = world_grid(geom, 0.05)
    h, w = gm.shape
    planner = GlobalPlanner(replace(load_params(), safety_margin=BODY_MARGIN,
                                    max_planning_time=0.0))
    planner.set_map(OccupancyMap.from_flat(gm.data.ravel(), w, h, gm.resolution, *gm.origin))
    return planner.plan(tuple(start), tuple(goal))


@pytest.mark.parametrize("name,agents", [("gen_corridor_1m8", 12), ("corridor_eval", 16),
                                         ("corridor_eval", 8)])
def test_corridor_goals_stay_reachable_whatever_the_order_of_arrival(name, agents):
    """Robots that arrived stop and stay. With every other goal of its end taken by a
    parked robot, each goal is still reachable from the corridor's middle: the lanes leave
    a planner-wide passage between the parked robots and a way into each slot."""
    sc = load_scenario(name, agents=agents, seed=300000)
    for i in range(sc.n):
        same_end = np.sign(sc.goals[:, 0]) == np.sign(sc.goals[i, 0])
        others = sc.goals[same_end & (np.arange(sc.n) != i)]
        try:
            plan = _plan_among_parked(sc, others, (0.0, 0.0), sc.goals[i])
        except PlanningError as e:
            pytest.fail(f"{name} ({agents} robots): goal {i} {sc.goals[i].round(2)} walled off "
                        f"by the parked robots: {e}")
        assert plan.length > abs(sc.goals[i, 0]) - 0.5


def test_a_corridor_too_narrow_for_a_passage_between_parked_robots_is_refused():
    """Two lanes in a 1.6 m corridor would leave less than a robot plus the planner's margin
    on both sides between parked robots: an error naming the fix, not a layout no policy
    can solve. The generalisation suite's 1.8 m corridor is accepted."""
    rng = np.random.default_rng(0)
    with pytest.raises(ScenarioError, match="wider hallway or fewer lanes"):
        gen_hallway(15.0, 12, rng, RADIUS, width=1.6)
    _, starts, goals = gen_hallway(15.0, 12, rng, RADIUS, width=1.8)
    lanes = np.unique(np.sign(starts[:, 1]))
    assert len(lanes) == 2
    gap = np.abs(starts[:, 1]).min() * 2 - 2 * RADIUS
    assert gap >= 2 * (RADIUS + route_margin()) - 1e-9
