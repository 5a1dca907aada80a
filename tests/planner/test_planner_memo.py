"""The planner's repeated-query shortcuts change nothing: the A* memo and batched shortcuts.

The reference is a fresh :class:`GlobalPlanner` that has answered no other query on the map,
and, for the batched line-of-sight checks, the same shortcut checked one block per vertex.
"""

from __future__ import annotations

import contextlib

import giant_planner.path as path_mod
import giant_planner.planner as planner_mod
import numpy as np
import pytest
from giant_planner.errors import PlanErrorCode, PlanningError
from giant_planner.grid import OccupancyMap
from giant_planner.planner import GlobalPlanner

RES = 0.1


def occupancy(blocked: np.ndarray) -> OccupancyMap:
    data = (np.asarray(blocked) * 100).astype(np.int8)
    H, W = data.shape
    return OccupancyMap.from_flat(data.ravel(), W, H, RES, 0.0, 0.0)


def room(door_row: int | None = 20) -> np.ndarray:
    """40 x 60 cells with a wall across x = 3 m, open at ``door_row`` (None: closed)."""
    b = np.zeros((40, 60), dtype=bool)
    b[:, 30] = True
    if door_row is not None:
        b[max(0, door_row - 6):door_row + 6, 30] = False
    b[8:12, 10:14] = True
    return b


def fields(plan) -> tuple:
    """Every field of a Plan but its timing."""
    return (plan.points, plan.length, plan.cells, plan.start, plan.goal, plan.start_snapped,
            plan.goal_snapped)


def assert_same(a, b) -> None:
    for x, y in zip(fields(a), fields(b), strict=True):
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y)
        else:
            assert x == y


def counting(p: GlobalPlanner) -> list:
    """Wrap the planner's compiled search so that each A* run is recorded."""
    calls = []
    search = p._search
    inner = search.search

    def wrapped(s, g):
        calls.append((s, g))
        return inner(s, g)

    search.search = wrapped
    return calls


def random_points(rng: np.random.Generator, n: int) -> list[tuple[float, float]]:
    return [(float(x), float(y)) for x, y in rng.uniform([0.05, 0.05], [5.95, 3.95], (n, 2))]


def test_repeated_query_is_answered_from_memo_with_an_equal_plan():
    p = GlobalPlanner()
    p.set_map(occupancy(room()))
    calls = counting(p)
    first = p.plan((0.52, 0.61), (5.3, 3.2))
    again = p.plan((0.52, 0.61), (5.3, 3.2))
    assert len(calls) == 1
    assert_same(first, again)
    # same cells, another point inside them: no new search, but the path starts at the point
    near = p.plan((0.57, 0.64), (5.3, 3.2))
    assert len(calls) == 1
    assert np.array_equal(near.cells, first.cells)
    assert near.start == (0.57, 0.64) and tuple(near.points[0]) == (0.57, 0.64)
    # a caller that edits its plan does not edit the memo
    again.cells[:] = 0
    assert_same(first, p.plan((0.52, 0.61), (5.3, 3.2)))


def test_memoised_plans_equal_a_fresh_planner():
    rng = np.random.default_rng(5)
    occ = occupancy(room())
    p = GlobalPlanner()
    p.set_map(occ)
    starts, goals = random_points(rng, 25), random_points(rng, 4)
    queries = [(s, goals[i % 4]) for i, s in enumerate(starts)]
    queries += queries[::3] + [((s[0] + 0.01, s[1] + 0.01), g) for s, g in queries[::2]]
    for s, g in queries:
        fresh = GlobalPlanner()
        fresh.set_map(occ)
        try:
            expected = fresh.plan(s, g)
        except PlanningError as e:
            with pytest.raises(PlanningError) as got:
                p.plan(s, g)
            assert got.value.code == e.code
            continue
        assert_same(p.plan(s, g), expected)


def test_a_new_map_empties_the_memo():
    p = GlobalPlanner()
    assert p.set_map(occupancy(room(door_row=5)))
    calls = counting(p)
    low = p.plan((1.0, 2.0), (5.0, 2.0))
    assert not p.set_map(occupancy(room(door_row=5)))    # same content: memo kept
    p.plan((1.0, 2.0), (5.0, 2.0))
    assert len(calls) == 1

    assert p.set_map(occupancy(room(door_row=35)))       # the door moved
    high = p.plan((1.0, 2.0), (5.0, 2.0))
    fresh = GlobalPlanner()
    fresh.set_map(occupancy(room(door_row=35)))
    assert_same(high, fresh.plan((1.0, 2.0), (5.0, 2.0)))
    assert high.points[:, 1].max() > 3.0 > low.points[:, 1].max()

    p.set_map(occupancy(room(door_row=None)))            # no door: a remembered path is gone
    with pytest.raises(PlanningError) as e:
        p.plan((1.0, 2.0), (5.0, 2.0))
    assert e.value.code == PlanErrorCode.NO_VALID_PATH
    p.clear_map()
    assert len(p._memo) == 0
    p.set_map(occupancy(room(door_row=35)))
    assert_same(p.plan((1.0, 2.0), (5.0, 2.0)), high)


def test_memo_size_is_bounded_least_recently_used_first(monkeypatch):
    monkeypatch.setattr(planner_mod, "SEARCH_MEMO_SIZE", 3)
    p = GlobalPlanner()
    p.set_map(occupancy(room()))
    calls = counting(p)
    goal = (5.5, 3.5)
    a, b, c, d = (0.55, 0.55), (0.55, 1.55), (0.55, 2.55), (1.55, 3.55)
    for s in (a, b, c, a, d):          # a is used again before d arrives: b is the oldest
        p.plan(s, goal)
    assert len(p._memo) == 3 and len(calls) == 4
    p.plan(a, goal)
    p.plan(c, goal)
    assert len(calls) == 4
    p.plan(b, goal)
    assert len(calls) == 5
    for s in random_points(np.random.default_rng(1), 20):
        with contextlib.suppress(PlanningError):
            p.plan(s, goal)
        assert len(p._memo) <= 3


@pytest.mark.parametrize("window", [64, 5, 2, 1])
def test_shortcut_does_not_depend_on_its_batching(monkeypatch, window):
    p = GlobalPlanner()
    p.set_map(occupancy(room()))
    grid = p.grid
    rng = np.random.default_rng(3)
    for _ in range(10):
        steps = rng.integers(-1, 2, (80, 2))
        poly = path_mod.turning_points(np.cumsum(steps, axis=0) + [15.5, 20.5])
        monkeypatch.setattr(path_mod, "SHORTCUT_BLOCK", 16384)
        whole = path_mod.shortcut(grid, poly, window)
        monkeypatch.setattr(path_mod, "SHORTCUT_BLOCK", 1)     # one vertex per check
        assert np.array_equal(path_mod.shortcut(grid, poly, window), whole)
        assert np.array_equal(whole[[0, -1]], poly[[0, -1]])
        assert path_mod.polyline_length(whole) <= path_mod.polyline_length(poly) + 1e-9
