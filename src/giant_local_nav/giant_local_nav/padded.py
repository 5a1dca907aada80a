"""Per-robot variable-length arrays kept pre-padded, so a batch is one fancy index.

Why: the controller's batched observation needs every robot's plan (P_i, 2) and neighbours
(K_i, 4) as one padded array. Padding them afresh on every control step is a Python loop
over the robots (40 robots: about a tenth of the step); a message arrives far less often
than a robot is stepped in a batch, so the padding is done once, when the message comes.
"""

from __future__ import annotations

import numpy as np


class PaddedRows:
    """``n`` rows, each a (length_i, width) float64 array, stored in one (n, capacity, width)
    buffer; the capacity grows (doubling) when a longer row arrives."""

    def __init__(self, n: int, width: int, capacity: int = 8) -> None:
        self.data = np.zeros((n, max(1, capacity), width))
        self.lengths = np.zeros(n, dtype=np.int64)

    def set(self, i: int, rows: np.ndarray) -> None:
        """Replace row ``i`` by ``rows`` (length, width)."""
        m = len(rows)
        if m > self.data.shape[1]:
            grown = np.zeros((len(self.data), max(m, 2 * self.data.shape[1]), self.data.shape[2]))
            grown[:, :self.data.shape[1]] = self.data
            self.data = grown
        self.data[i, :m] = rows
        self.lengths[i] = m

    def clear(self, i: int) -> None:
        """Row ``i`` becomes empty."""
        self.lengths[i] = 0

    def gather(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(values (m, L, width), lengths (m,)) of rows ``idx``, L = their longest length
        (at least 1). Entries past a row's length are stale: mask them with the lengths."""
        lengths = self.lengths[idx]
        return self.data[idx, :max(1, int(lengths.max(initial=0)))], lengths
