"""Keyed warning throttle: at most one warning per key (robot and field) per period.

rclpy's ``throttle_duration_sec`` throttles per *call site*: in a node serving many robots,
one robot's stream of malformed scans would silence the warning about another robot's
malformed odometry written by the same line. Keying on ``"<robot>/<topic>"`` keeps every
robot's first warning visible while a flood still costs one line per period. Plain Python
(no rclpy) so the simulator, the policy node and the tests share it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable


class Throttle:
    """Decides whether a warning with a given key may be emitted now.

    ``period_s`` = 0 lets every warning through (tests use it to see each one);
    ``suppressed[key]`` counts what was held back since that key's last emitted warning, so
    the next one can say how many it stands for.
    """

    def __init__(self, period_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        if not (math.isfinite(period_s) and period_s >= 0.0):
            raise ValueError(f"warn_throttle_s must be a finite number >= 0, got {period_s!r}")
        self.period_s = float(period_s)
        self.clock = clock
        self.last: dict[str, float] = {}
        self.suppressed: dict[str, int] = {}

    def due(self, key: str) -> bool:
        """True (and the period restarts) if a warning for ``key`` may be emitted now."""
        now = self.clock()
        if now - self.last.get(key, -math.inf) >= self.period_s:
            self.last[key] = now
            return True
        self.suppressed[key] = self.suppressed.get(key, 0) + 1
        return False

    def emit(self, key: str, text: str, log: Callable[[str], object]) -> bool:
        """Call ``log(text)`` if ``key`` is due, with the count of warnings it stands for."""
        if not self.due(key):
            return False
        n = self.suppressed.pop(key, 0)
        log(f"{text} (+{n} similar since the last)" if n else text)
        return True
