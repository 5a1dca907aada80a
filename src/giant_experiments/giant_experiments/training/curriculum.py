"""Which training scenario a world draws next: uniformly, or more often where the policy fails.

Why adaptive: most of the training scenarios are solved early (open squares and circles at
about 99 % of robots), while the doorways and walled rooms stay well below. Drawn uniformly,
most robot-steps go where there is nothing left to learn. ``adaptive`` draws scenario ``s``
with probability proportional to ``floor + (1 - success_s)``, where ``success_s`` is an
exponential moving average of the outcomes of ``s``'s finished robot-episodes (arrived = 1,
collided or timed out = 0) with a time constant of ``horizon`` robot-episodes. The floor
keeps every scenario in the mix, so a skill that is forgotten is noticed and trained again.
Before a scenario has any outcome its rate is the prior 0.5, which makes the first draws
uniform.

This is prioritised level sampling on the "1 - success" score (as in prioritized level replay,
Jiang et al. 2021, with the fixed set of generators as the levels), deliberately simple:
one rate per scenario, no per-layout memory.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

MODES = ("uniform", "adaptive")
PRIOR_SUCCESS = 0.5


class ScenarioCurriculum:
    """Draws training scenario names and keeps each one's recent success rate."""

    def __init__(self, names: Sequence[str], mode: str = "uniform", floor: float = 0.1,
                 horizon: float = 200.0) -> None:
        if mode not in MODES:
            raise ValueError(f"curriculum mode {mode!r}; valid: {', '.join(MODES)}")
        if not names:
            raise ValueError("curriculum: no scenario names")
        if not floor > 0.0:
            raise ValueError(f"curriculum floor must be > 0, got {floor!r}")
        if not horizon >= 1.0:
            raise ValueError(f"curriculum horizon must be >= 1 robot-episode, got {horizon!r}")
        self.names = [str(n) for n in names]
        self.mode, self.floor, self.horizon = mode, float(floor), float(horizon)
        self.success = np.full(len(self.names), PRIOR_SUCCESS)
        self._index = {n: i for i, n in enumerate(self.names)}

    def weights(self) -> np.ndarray:
        """Draw probabilities, in the order of ``names`` (sum 1)."""
        if self.mode == "uniform":
            w = np.ones(len(self.names))
        else:
            w = self.floor + (1.0 - self.success)
        return w / w.sum()

    def draw(self, rng: np.random.Generator) -> str:
        """The next scenario name. Uniform mode draws exactly as ``rng.choice(names)`` (the
        runs trained before this class existed), so their seeds still mean the same."""
        if self.mode == "uniform":
            return str(rng.choice(self.names))
        return self.names[int(rng.choice(len(self.names), p=self.weights()))]

    def record(self, name: str, arrived: int, ended: int) -> None:
        """``ended`` robot-episodes of ``name`` finished, ``arrived`` of them at their goal.

        The average moves as if the outcomes came one by one, each with weight
        ``1 / horizon``: after k outcomes the old rate keeps ``(1 - 1/horizon)^k``.
        """
        if ended <= 0:
            return
        if not 0 <= arrived <= ended:
            raise ValueError(f"curriculum: {arrived} arrivals of {ended} episodes")
        i = self._index[name]
        keep = (1.0 - 1.0 / self.horizon) ** ended
        self.success[i] = keep * self.success[i] + (1.0 - keep) * (arrived / ended)

    def state(self) -> dict[str, float]:
        """Each scenario's current success average (for the log)."""
        return dict(zip(self.names, self.success.tolist(), strict=True))
