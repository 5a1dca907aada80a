"""Baselines of the paper's table, each a ``policy_api.Policy`` driven by the running target on
the robot's own A* path: NH-ORCA (``nh_orca``), GA3C-CADRL (``ga3c_cadrl``) and DRL-Nav
(``drl_nav``: a model trained by ``giant_train --variant drl_nav``, so it is built with its
model file by ``evaluation.methods.make_policy("drl-nav", model)`` rather than here).

``make_baseline(name)`` builds one from ``config/baselines.yaml``. The policies are imported
lazily so that using one does not need the other's dependencies (pyrvo for NH-ORCA).
"""

from __future__ import annotations

from pathlib import Path

from giant_local_nav.policy_api import Policy

from giant_experiments.baselines.config import load_baseline_config

NH_ORCA, GA3C_CADRL = BASELINES = ("nh-orca", "ga3c-cadrl")


def make_baseline(name: str, config_path: str | Path | None = None) -> Policy:
    """A fresh baseline policy by name; ValueError lists the accepted names."""
    cfg = load_baseline_config(config_path)
    if name == "nh-orca":
        from giant_experiments.baselines.nh_orca import NhOrcaPolicy

        return NhOrcaPolicy(cfg.nh_orca)
    if name == "ga3c-cadrl":
        from giant_experiments.baselines.ga3c_cadrl import Ga3cCadrlPolicy

        return Ga3cCadrlPolicy(cfg.ga3c_cadrl)
    raise ValueError(f"unknown baseline {name!r}; accepted: {list(BASELINES)}")


__all__ = ["BASELINES", "GA3C_CADRL", "NH_ORCA", "make_baseline"]
