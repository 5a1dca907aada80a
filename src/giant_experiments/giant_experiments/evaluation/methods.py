"""The methods ``giant_eval`` knows, and how to build each as a ``policy_api.Policy``.

The model methods come from the variant table (``giant_local_nav.variants``); the baselines
that are not trained models (NH-ORCA, GA3C-CADRL) from ``baselines.BASELINES``.
"""

from __future__ import annotations

from pathlib import Path

from giant_local_nav.policy_api import Policy
from giant_local_nav.variants import DRL_NAV, TABLE, TRACKER, TRUTH

from giant_experiments.baselines import BASELINES

GIANT_METHODS = {v.method: v.key for v in TABLE if v.giant}
"""Evaluation method -> GIANT variant, as the node runs it (``GiantPolicy``)."""
METHODS = (*GIANT_METHODS, DRL_NAV.method, *BASELINES)
"""Every method, alone as the paper compares them: the GIANT variants, the trained baseline
(DRL-Nav) and the others. Any of them can run behind our safety layer
(``make_policy(..., safety=True)``, ``giant_eval --safety on``)."""
DEFAULT_NEIGHBOURS = {m: TRACKER if m in GIANT_METHODS else TRUTH for m in METHODS}
"""GIANT perceives neighbours with its own LiDAR tracker, as in the paper; the baselines get
ground truth with the paper's noise (NH-ORCA, GA3C-CADRL) or need none (DRL-Nav)."""


def make_policy(method: str, model: str | Path | None = None, safety: bool = False) -> Policy:
    """Build ``method``, behind the safety layer (``safety.SafePolicy``) when ``safety``;
    ValueError lists the accepted names, ModelError a missing model."""
    policy = _method(method, model)
    if safety:
        from giant_local_nav.safety import SafePolicy

        return SafePolicy(policy)
    return policy


def _method(method: str, model: str | Path | None) -> Policy:
    if method in GIANT_METHODS:
        from giant_experiments.evaluation.giant_policy import GiantPolicy

        return GiantPolicy(GIANT_METHODS[method], model, name=method)
    if method == DRL_NAV.method:
        from giant_experiments.baselines.drl_nav import DrlNavPolicy

        return DrlNavPolicy(model)
    if method in BASELINES:
        from giant_experiments.baselines import make_baseline

        return make_baseline(method)
    raise ValueError(f"unknown method {method!r}; accepted: {list(METHODS)}")


__all__ = ["DEFAULT_NEIGHBOURS", "GIANT_METHODS", "METHODS", "make_policy"]
