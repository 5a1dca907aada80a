"""Every scenario lays out validly, reproducibly, and bad scenario input is a clear error."""

import copy

import numpy as np
import pytest
from giant_common.geometry import clearance
from giant_common.robot import shared_params
from giant_sim.scenarios import (
    ScenarioError,
    gen_doorway,
    gen_hallway,
    load_scenario,
    scenario_names,
    unreachable,
)

R = shared_params().robot.radius
TRAINING = {"random": 25, "circle": 24, "plus": 4, "doorway": 5, "room": 8, "hallway": 8}
EVALUATION = {"circle_eval": (10, 20, 40), "doorway_eval": (5, 10, 15),
              "corridor_eval": (8, 12, 16), "random_eval": (10, 20, 40)}
# at the evaluation's 15 m scale: training-only (train.yaml), development-only (dev suite)
# and generalisation-only (config/generalisation.yaml)
LARGE = {"doorway_train": (5, 16), "room_train": (8, 16), "dev_door_wide": (18,),
         "dev_door_narrow_crowd": (20,), "dev_room_walls": (20,), "gen_door_1m0": (15,),
         "gen_door_deep": (12,), "gen_room_32walls": (16,), "gen_corridor_1m8": (12,),
         "gen_random_32": (32,)}


def check_valid(sc):
    for pts in (sc.starts[:, :2], sc.goals):
        assert np.all(clearance(pts, sc.geometry) > R)
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + 1e9 * np.eye(len(pts))
        assert d.min() > 2 * R
    assert unreachable(sc.geometry, sc.starts, sc.goals, R) == []


def test_all_scenarios_are_listed():
    assert set(scenario_names()) == set(TRAINING) | set(EVALUATION) | set(LARGE)


@pytest.mark.parametrize("name,count", sorted(TRAINING.items()))
def test_training_scenarios(name, count):
    for seed in range(3):
        sc = load_scenario(name, seed=seed)
        assert sc.n == count and sc.size == 10.0
        check_valid(sc)


@pytest.mark.parametrize("name,counts", sorted({**EVALUATION, **LARGE}.items()))
def test_evaluation_scenarios(name, counts):
    for n in counts:
        sc = load_scenario(name, agents=n, seed=n)
        assert sc.n == n and sc.size == 15.0
        check_valid(sc)


def test_layout_specifics():
    c = load_scenario("circle_eval", agents=10)
    np.testing.assert_allclose(np.linalg.norm(c.starts[:, :2], axis=1), 7.5)
    np.testing.assert_allclose(c.goals, -c.starts[:, :2])
    r = load_scenario("random")
    assert len(r.geometry.discs) == 8
    room = load_scenario("room")
    assert len(room.geometry.segments) == 4 + 4 * 10      # inner walls: rectangles
    d = load_scenario("doorway")
    assert np.all(d.starts[:, 1] < 0) and np.all(d.goals[:, 1] > 0)
    xmin, ymin, xmax, ymax = d.geometry.bounds
    assert (xmax - xmin, ymax - ymin) == pytest.approx((10.0, 8.0))
    h = load_scenario("hallway")
    assert np.all(np.sign(h.starts[:, 0]) == -np.sign(h.goals[:, 0]))


def test_doorway_goals_leave_the_door_free():
    """No goal within 1 m of the door: a robot parked there would seal the only exit. The
    rule is what changed: with door_clearance 0 some evaluation seeds put a goal right there."""
    near_before = 0
    for seed in range(20):
        sc = load_scenario("doorway_eval", agents=15, seed=seed)
        assert np.hypot(*sc.goals.T).min() >= 1.0
        assert np.all(sc.goals[:, 1] > 0) and np.all(sc.starts[:, 1] < 0)
        _, _, old = gen_doorway(15.0, 15, np.random.default_rng(seed), 0.2,
                                door_clearance=0.0)
        near_before += bool(np.hypot(*old.T).min() < 1.0)
    assert near_before >= 2


@pytest.mark.parametrize("n", [8, 12, 16])
def test_corridor_goals_stay_reachable_in_any_order_of_arrival(n):
    """Worst case for each robot: every other robot has already arrived (and stays there as
    an obstacle). Its goal must still be reachable from the middle of the corridor. A
    three-lane layout, which would fail it, is refused (the planner-based check with a
    narrower corridor: tests/experiments/test_scenario_routes.py)."""
    def walled_off(lanes: int | None) -> list[int]:
        if lanes is None:
            sc = load_scenario("corridor_eval", agents=n)
            geom, goals = sc.geometry, sc.goals
        else:
            geom, _, goals = gen_hallway(15.0, n, np.random.default_rng(0), R, width=2.5,
                                         lanes=lanes)
        bad = []
        for i in range(n):
            g = copy.deepcopy(geom)
            others = np.delete(goals, i, axis=0)
            g.add_discs(np.column_stack([others, np.full(n - 1, R)]))
            if unreachable(g, np.zeros((1, 2)), goals[i:i + 1], R):
                bad.append(i)
        return bad

    assert walled_off(None) == []
    with pytest.raises(ScenarioError, match="fewer lanes"):   # some goal behind a parked column
        walled_off(3)


@pytest.mark.parametrize("n", [8, 12, 16, 7])
def test_corridor_front_robots_take_the_deepest_goals(n):
    """Robots swap ends; in each lane, the robot that starts nearer the middle (it arrives
    first and then stands still) gets the goal nearer the end wall, so no robot that arrived
    walls off a goal still to be reached."""
    sc = load_scenario("corridor_eval", agents=n)
    x0, y0, xg, yg = sc.starts[:, 0], sc.starts[:, 1], sc.goals[:, 0], sc.goals[:, 1]
    assert np.all(np.sign(x0) == -np.sign(xg)) and np.allclose(y0, yg)
    assert len({(round(a, 3), round(b, 3)) for a, b in sc.goals}) == n     # distinct goals
    lanes = np.round(y0 / 0.8).astype(int)
    for side in (-1, 1):
        for lane in set(lanes.tolist()):
            mine = (np.sign(x0) == side) & (lanes == lane)
            order = np.argsort(np.abs(x0[mine]))             # nearest the middle first
            depth = np.abs(xg[mine][order])
            assert np.all(np.diff(depth) < 0), (side, lane, depth)   # ... goes deepest


def test_seed_determinism_and_variety():
    a, b, c = (load_scenario("random", seed=s) for s in (5, 5, 6))
    np.testing.assert_array_equal(a.starts, b.starts)
    np.testing.assert_array_equal(a.geometry.discs, b.geometry.discs)
    assert not np.array_equal(a.starts, c.starts)


def test_overrides():
    sc = load_scenario("hallway", agents=4, scale=2.0)
    assert sc.n == 4 and sc.size == 20.0
    assert sc.geometry.bounds[2] == pytest.approx(10.0)


def test_unknown_scenario_names_valid_choices():
    with pytest.raises(ScenarioError, match="unknown scenario 'nope'.*circle_eval"):
        load_scenario("nope")


def test_malformed_yaml(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("generator: [circle\n")
    with pytest.raises(ScenarioError, match="malformed YAML"):
        load_scenario(str(p))


def test_unknown_generator_and_params(tmp_path):
    p = tmp_path / "g.yaml"
    p.write_text("generator: spiral\n")
    with pytest.raises(ScenarioError, match="unknown generator 'spiral'.*circle"):
        load_scenario(str(p))
    p.write_text("generator: circle\nparams: {radius_fraction: 0.5}\n")
    with pytest.raises(ScenarioError, match="unknown params.*accepted.*radius_frac"):
        load_scenario(str(p))


def test_too_many_robots_is_an_error():
    with pytest.raises(ScenarioError, match="at most"):
        load_scenario("circle", agents=200)


def test_robots_starting_in_collision(tmp_path):
    from PIL import Image

    Image.fromarray(np.full((40, 40), 254, dtype=np.uint8)).save(tmp_path / "m.pgm")
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    (tmp_path / "s.yaml").write_text(
        "generator: map\nrobots: 2\nparams:\n  map_file: m.yaml\n  robots:\n"
        "    - {start: [1.0, 1.0, 0], goal: [3, 3]}\n    - {start: [1.3, 1.0, 0], goal: [3, 1]}\n")
    with pytest.raises(ScenarioError, match="robots 0 and 1 start in collision"):
        load_scenario(str(tmp_path / "s.yaml"))
