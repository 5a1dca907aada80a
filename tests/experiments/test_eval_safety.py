"""The evaluation's ``--safety on``: any method behind the safety layer, end to end."""

from __future__ import annotations

import numpy as np
import pytest
from giant_experiments.evaluation.harness import EpisodeSpec, run_episode
from giant_experiments.evaluation.methods import METHODS, make_policy
from giant_local_nav.policy_api import params_for
from giant_local_nav.safety import SafePolicy

SPEC = EpisodeSpec("doorway_eval", 5, 1, "truth", "paper", 6.0, safety=True)


def test_no_method_is_a_safety_setting():
    """The methods are the methods alone; the safety layer is a switch, not a method."""
    assert not any("shield" in m or "safety" in m for m in METHODS)


@pytest.mark.parametrize("method", ["nh-orca", "drl-nav", "ga3c-cadrl"])
def test_a_baseline_behind_the_layer_runs_end_to_end(method):
    """Each baseline with its own robot and LiDAR (GA3C-CADRL's turn rate, DRL-Nav's
    front 180-degree scanner): the layer is built for them, acts on every active robot
    and the episode is scored."""
    policy = make_policy(method, safety=True)
    assert isinstance(policy, SafePolicy) and policy.name == method
    res = run_episode(policy, SPEC)
    assert len(res.records) == 5 and 0.0 <= res.summary["success_rate"] <= 1.0
    assert res.to_dict()["safety"] is True
    lay, own = policy.layer, params_for(policy)
    assert lay is not None and lay.n == 5
    assert len(lay.angles) == own.lidar.beams and lay.range_max == own.lidar.range_max
    assert lay.w_max == own.robot.w_max and lay.shield.radius == own.robot.radius
    assert (lay.recovery.ref_time >= 0.0).all()         # every robot went through the layer


def test_the_harness_puts_the_layer_in_when_the_spec_asks_for_it():
    """An episode with ``safety`` gives the same results whether the policy was built behind
    the layer or the harness wrapped it; a wrapped policy in an episode without the layer is
    refused (the stored result would claim the method alone)."""
    a = run_episode(make_policy("nh-orca", safety=True), SPEC, record=True)
    b = run_episode(make_policy("nh-orca"), SPEC, record=True)
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    with pytest.raises(ValueError, match="safety"):
        run_episode(make_policy("nh-orca", safety=True),
                    EpisodeSpec("doorway_eval", 5, 1, "truth", "paper", 1.0))
