"""Row stores for the compiled kernels, element by element.

numba compiles ``a[i] = (x, y)`` or ``a[i] = b[j]`` (a tuple or an array assigned to a slice) with
a shape-mismatch error whose message it formats at run time, and that formatting code takes
seconds to compile: a fresh install's first run spends them once per kernel library. These
helpers store the same values one element at a time, so no kernel needs the message.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def put(a: np.ndarray, i: int, values: tuple) -> None:
    """``a[i, k] = values[k]`` for every k: row i of the 2-D ``a`` from a tuple of one type."""
    for k in range(len(values)):
        a[i, k] = values[k]


@njit(cache=True)
def copy_row(a: np.ndarray, i: int, b: np.ndarray, j: int) -> None:
    """``a[i, k] = b[j, k]`` for every k: row i of the 2-D ``a`` from row j of ``b``."""
    for k in range(a.shape[1]):
        a[i, k] = b[j, k]


@njit(cache=True)
def permute(a: np.ndarray, lo: int, hi: int, order: np.ndarray) -> None:
    """``a[lo:hi] = a[lo:hi][order]`` of the 1-D ``a``; ``order`` a permutation of ``range(hi - lo)``."""
    taken = a[lo:hi].copy()
    for k in range(hi - lo):
        a[lo + k] = taken[order[k]]
