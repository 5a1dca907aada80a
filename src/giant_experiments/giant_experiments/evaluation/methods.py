"""The methods ``giant_eval`` knows, and how to build each as a ``policy_api.Policy``."""

from __future__ import annotations

from pathlib import Path

from giant_local_nav.policy_api import Policy

GIANT_VARIANTS = {"giant": "giant", "giant-no-gp": "no_gp", "giant-no-gnn": "no_gnn",
                  "giant-no-shield": "giant"}
NO_SHIELD = ("giant-no-shield",)
"""The full model with the safety layer -- LiDAR collision shield (``shield``) and deadlock
recovery (``recovery``) -- switched off: what the policy alone does, to measure what the
safety layer adds."""
METHODS = ("giant", "giant-no-gp", "giant-no-gnn", "giant-no-shield", "nh-orca", "drl-nav",
           "ga3c-cadrl")
DEFAULT_NEIGHBOURS = {"giant": "tracker", "giant-no-gp": "tracker", "giant-no-gnn": "tracker",
                      "giant-no-shield": "tracker",
                      "nh-orca": "truth", "drl-nav": "truth", "ga3c-cadrl": "truth"}
"""GIANT perceives neighbours with its own LiDAR tracker, as in the paper; the baselines get
ground truth with the paper's noise (NH-ORCA, GA3C-CADRL) or need none (DRL-Nav)."""


def make_policy(method: str, model: str | Path | None = None) -> Policy:
    """Build ``method``; ValueError lists the accepted names, ModelError a missing model."""
    if method in GIANT_VARIANTS:
        from giant_experiments.evaluation.giant_policy import GiantPolicy

        return GiantPolicy(GIANT_VARIANTS[method], model, name=method,
                           shield=method not in NO_SHIELD)
    if method == "drl-nav":
        from giant_experiments.baselines.drl_nav import DrlNavPolicy

        return DrlNavPolicy(model)
    if method in ("nh-orca", "ga3c-cadrl"):
        from giant_experiments.baselines import make_baseline

        return make_baseline(method)
    raise ValueError(f"unknown method {method!r}; accepted: {list(METHODS)}")
