"""The model variants, and the sources of neighbour information: each name written once.

A variant is one trained model: the key ``giant_train --variant``, the ``variant`` parameter
of ``local_nav_node`` and the ONNX metadata use; the method name ``giant_eval`` and the table
show; the file shipped in ``share/giant_local_nav/models``; and the ONNX inputs the model
takes, in the order the network takes them (``observation`` documents each input). Every
module that lists variants, method names, model files or input lists derives them from
``TABLE``, so a new variant is one row here.

The neighbour source says where the neighbour graph o_C comes from: the robot's own LiDAR
tracker (``tracker_node``'s ``tracked_clusters``), ground truth with the paper's noise
(the in-process evaluation only: a robot has no ground truth) or nowhere (the graph stays
empty). Each tool accepts the subset it can provide (``NODE_NEIGHBOUR_SOURCES``,
``EVAL_NEIGHBOUR_SOURCES``) and names the accepted words on a bad value.

Plain Python: nothing here may import numpy, torch or ROS (everything else imports it).
"""

from __future__ import annotations

from dataclasses import dataclass

from giant_common.config import ConfigError

_GIANT_INPUTS = ("scans", "goal", "velocity", "path", "nodes", "mask")


@dataclass(frozen=True)
class Variant:
    """One trained model: its names, its shipped file and its inputs."""

    key: str
    """Training, ``local_nav_node``'s ``variant`` parameter, ONNX ``giant.variant`` metadata."""
    method: str
    """The evaluation method (``giant_eval --method``) and the table's row name."""
    model_file: str
    """The shipped ONNX file (``share/giant_local_nav/models/<model_file>``)."""
    inputs: tuple[str, ...]
    """ONNX input names, in the network's order."""
    giant: bool
    """A GIANT model (``observation.ObservationConfig``'s layout; ``local_nav_node`` runs it)
    rather than a baseline trained with the same machinery (its own layout)."""

    @property
    def uses_neighbours(self) -> bool:
        """Whether the model reads the neighbour graph (o_C); without it nobody computes one."""
        return "nodes" in self.inputs


GIANT = Variant("giant", "giant", "giant.onnx", _GIANT_INPUTS, giant=True)
NO_GP = Variant("no_gp", "giant-no-gp", "giant_no_gp.onnx",
                tuple(n for n in _GIANT_INPUTS if n != "path"), giant=True)
NO_GNN = Variant("no_gnn", "giant-no-gnn", "giant_no_gnn.onnx",
                 tuple(n for n in _GIANT_INPUTS if n not in ("nodes", "mask")), giant=True)
DRL_NAV = Variant("drl_nav", "drl-nav", "drl_nav.onnx", ("scans", "goal", "velocity"),
                  giant=False)
"""DRL-Nav (Long et al. 2018): scans, the local goal (the running target) and velocity."""

TABLE: tuple[Variant, ...] = (GIANT, NO_GP, NO_GNN, DRL_NAV)
"""Every model variant: the paper's full model, its two ablations (no global path, no GNN)
and the DRL-Nav baseline."""

BY_KEY = {v.key: v for v in TABLE}
BY_METHOD = {v.method: v for v in TABLE}

VARIANTS = tuple(BY_KEY)
"""Every variant key: what ``giant_train`` trains."""
GIANT_VARIANTS = tuple(v.key for v in TABLE if v.giant)
"""The GIANT variants: what ``local_nav_node`` and ``giant_bringup`` run."""


def variant(key: str, accepted: tuple[str, ...] = VARIANTS, name: str = "variant") -> Variant:
    """The table row of ``key``; ConfigError naming ``name`` and the ``accepted`` keys if it
    is not one of them."""
    if key not in accepted:
        raise ConfigError(f"{name} must be one of {list(accepted)}, got {key!r}")
    return BY_KEY[key]


def check_variant(key: str, accepted: tuple[str, ...] = GIANT_VARIANTS) -> str:
    """``key`` if it is one of ``accepted`` (the GIANT variants by default), else ConfigError
    naming the accepted values."""
    return variant(key, accepted).key


# --------------------------------------------------------------------------- neighbour source

TRACKER = "tracker"
"""The robot's own LiDAR tracker (``tracker_node`` -> ``tracked_clusters``), as on a robot."""
TRUTH = "truth"
"""Ground truth with the paper's noise: only the in-process evaluation has it."""
NONE = "none"
"""No neighbours: the graph stays empty (the node then waits for no ``tracked_clusters``)."""

NEIGHBOUR_SOURCES = (TRACKER, TRUTH, NONE)
NODE_NEIGHBOUR_SOURCES = (TRACKER, NONE)
"""``local_nav_node``'s ``neighbour_source`` and ``giant_bringup --neighbours``."""
EVAL_NEIGHBOUR_SOURCES = (TRACKER, TRUTH)
"""``giant_eval --neighbours`` (a method that reads no neighbours is given none anyway)."""


def check_neighbour_source(value: str, accepted: tuple[str, ...],
                           name: str = "neighbour_source") -> str:
    """``value`` if it is one of ``accepted``, else ConfigError naming ``name`` and them."""
    if value not in accepted:
        raise ConfigError(f"{name} must be one of {list(accepted)}, got {value!r}")
    return value


__all__ = [
    "BY_KEY", "BY_METHOD", "DRL_NAV", "EVAL_NEIGHBOUR_SOURCES", "GIANT", "GIANT_VARIANTS",
    "NEIGHBOUR_SOURCES", "NODE_NEIGHBOUR_SOURCES", "NONE", "NO_GNN", "NO_GP", "TABLE",
    "TRACKER", "TRUTH", "VARIANTS", "Variant", "check_neighbour_source", "check_variant",
    "variant",
]
