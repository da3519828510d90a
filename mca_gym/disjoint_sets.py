"""Disjoint sets (union-find) over nodes 0..n-1 in arrays, compiled.

They give the supervisor's clusters of touching discs and the scenario generator's
two-colouring of a contact graph. A forest is ``parent`` (node -> parent, roots point to
themselves) and, for the two-colouring, ``parity`` (whether a node's colour differs from its
parent's). No path compression: n is a few dozen.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_jit = njit(cache=True, error_model="numpy")


@_jit
def root(parent: np.ndarray, a: int) -> int:
    """The representative of a's set."""
    while parent[a] != a:
        a = parent[a]
    return a


@_jit
def join(parent: np.ndarray, a: int, b: int) -> bool:
    """Merge the sets of a and b (a's root under b's); False if they were one already (the edge closes a cycle)."""
    ra, rb = root(parent, a), root(parent, b)
    if ra == rb:
        return False
    parent[ra] = rb
    return True


@_jit
def root_parity(parent: np.ndarray, parity: np.ndarray, a: int) -> tuple[int, bool]:
    """(root of a, whether a's colour differs from the root's)."""
    odd = False
    while parent[a] != a:
        odd ^= parity[a]
        a = parent[a]
    return a, odd


@_jit
def relate(parent: np.ndarray, parity: np.ndarray, a: int, b: int, different: bool) -> bool:
    """Record that a and b have different colours (or the same); False if that contradicts the relations so far.

    A contradiction means the edge a-b closes an odd cycle.
    """
    ra, pa = root_parity(parent, parity, a)
    rb, pb = root_parity(parent, parity, b)
    if ra == rb:
        return (pa ^ pb) == different
    parent[ra], parity[ra] = rb, pa ^ pb ^ different
    return True
