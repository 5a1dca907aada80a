"""giant_planner.replan: the replanning rule planner_node and the evaluation harness share."""

from __future__ import annotations

import math

import numpy as np
from giant_planner.replan import distance_to_path, replan_due

PLAN = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])


def test_distance_to_path_is_to_the_segments_not_the_points() -> None:
    assert distance_to_path((1.0, 0.5), PLAN) == 0.5             # mid-segment
    assert math.isclose(distance_to_path((3.0, 3.0), PLAN), math.hypot(1.0, 1.0))
    assert distance_to_path((5.0, 4.0), PLAN[:1]) == math.hypot(5.0, 4.0)


def test_replan_due_first_attempt_retry_and_deviation() -> None:
    near, far = (1.0, 0.4), (1.0, 0.6)        # 0.4 m and 0.6 m from the plan
    assert replan_due(False, None, near, 0.0, 0.5, 1.0)          # first attempt: always
    assert not replan_due(True, None, near, 0.5, 0.5, 1.0)       # failed: retried later...
    assert replan_due(True, None, near, 1.0, 0.5, 1.0)           # ...after min_interval
    assert replan_due(True, np.zeros((0, 2)), near, 1.0, 0.5, 1.0)   # an empty plan is none
    assert not replan_due(True, PLAN, near, 5.0, 0.5, 1.0)       # on the plan: keep it
    assert replan_due(True, PLAN, far, 5.0, 0.5, 1.0)            # off the plan: replan...
    assert not replan_due(True, PLAN, far, 0.9, 0.5, 1.0)        # ...at most once per second
    assert replan_due(True, PLAN, far, -3.0, 0.5, 1.0)           # clock went back: due
    assert not replan_due(True, PLAN, (9.0, 9.0), 5.0, 0.0, 1.0)  # distance 0: never
