"""Failure codes of the global planner.

The codes and their numbers are Nav2's ``nav2_msgs/action/ComputePathToPose`` result codes, so
that a user who knows Nav2 reads our log lines without a glossary and a future action interface
can forward them unchanged. Every failure carries a message that names the cell (row, column),
the world point and the reason; the planner never "fixes" a request silently.
"""

from __future__ import annotations

from enum import IntEnum

from giant_common.config import ConfigError

__all__ = ["ConfigError", "MapError", "PlanErrorCode", "PlanningError"]


class PlanErrorCode(IntEnum):
    """Why no plan was produced (values as in Nav2's ComputePathToPose)."""

    NONE = 0
    START_OUTSIDE_MAP = 203
    GOAL_OUTSIDE_MAP = 204
    START_OCCUPIED = 205
    GOAL_OCCUPIED = 206
    TIMEOUT = 207
    NO_VALID_PATH = 208


class PlanningError(RuntimeError):
    """A request that cannot be planned; ``code`` says which kind, the text says why."""

    def __init__(self, code: PlanErrorCode, message: str) -> None:
        super().__init__(f"{code.name}: {message}")
        self.code = code
        self.message = message


class MapError(ValueError):
    """A map that cannot be used (wrong size, bad resolution, ...); the text names the field."""

