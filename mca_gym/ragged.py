"""Index ranges of ragged rows, without a Python loop."""

from __future__ import annotations

import numpy as np


def expand(start: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(row, index) pairs: row k paired with start[k], start[k] + 1, ..., start[k] + count[k] - 1.

    ``start`` and ``count`` are integer arrays of one length; rows with count 0 give no pair.
    """
    row = np.repeat(np.arange(len(count)), count)
    return row, start[row] + np.arange(len(row)) - np.repeat(np.cumsum(count) - count, count)
