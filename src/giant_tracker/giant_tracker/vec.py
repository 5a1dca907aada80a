"""Small array helpers for the per-scan hot path.

The tracker runs once per scan per robot (40 robots x 10 Hz in an evaluation), on arrays of
a few dozen points, so the Python-level overhead of a numpy convenience function can cost
more than its arithmetic. These helpers do the same arithmetic -- bit for bit -- without it.
"""

from __future__ import annotations

import numpy as np


def norm(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Euclidean norm along ``axis`` of a real float array: exactly what
    ``np.linalg.norm(x, axis=axis)`` computes (sqrt of the summed squares), minus the
    argument handling around it."""
    return np.sqrt(np.add.reduce(x * x, axis=axis))
