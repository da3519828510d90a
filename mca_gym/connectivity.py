"""Whether start and goal lie in one piece of the free space among discs, exactly and without a search.

The scenario generator's feasibility proof (every drawn map has a path), compiled with numba
(the generator calls it on every candidate map). It agrees with
:func:`mca_gym.planning.shortest_path.shortest_path` being finite; a test holds the two together.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mca_gym.disjoint_sets import join, relate
from mca_gym.rows import put

TOL = 1e-7
"""Geometric tolerance [m] of the exact planners: a point this close to a disc still counts as free, so a
tangent touches its own circle at distance exactly R (``mca_gym.planning.shortest_path`` uses it too)."""


def connected(
    start: np.ndarray,
    goal: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    bounds: tuple[float, float, float, float],
) -> bool | None:
    """Exact test, without a search, that ``start`` and ``goal`` lie in one piece of the free space.

    The free space is the arena minus the discs (``centres`` (N, 2), ``radii`` (N,) [m]); the test
    agrees with :func:`mca_gym.planning.shortest_path.shortest_path` being finite. ``None`` when a
    disc is at least as wide as the arena (it could touch opposite walls): the caller then asks
    that exact solver.

    Take the contact graph whose nodes are the discs and the region outside the arena, with an
    edge per connected piece of each pairwise intersection (a disc crossing two adjacent walls
    without covering their corner meets the outside in two pieces). Draw it inside the obstacles:
    a disc at its centre, a disc-disc edge as the segment between the centres, a disc-outside
    edge as the perpendicular from the centre to that wall (nothing when the centre lies outside).
    Its cycles generate the loops of the obstacles (a nerve argument: discs with a common point
    cover the hull of their centres). A loop of obstacles separates start from goal exactly when
    the segment start-goal crosses it an odd number of times, so the two are separated exactly when
    these crossing parities, edge by edge, admit no two-colouring of the nodes: an odd cycle.
    """
    x0, y0, x1, y1 = (float(b) for b in bounds)
    verdict = connected_verdict(
        float(start[0]), float(start[1]), float(goal[0]), float(goal[1]),
        np.ascontiguousarray(centres, dtype=float).reshape(-1, 2), np.ascontiguousarray(radii, dtype=float),
        x0, y0, x1, y1,
    )  # fmt: skip
    return None if verdict < 0 else bool(verdict)


_jit = njit(cache=True, error_model="numpy")


@_jit
def _side(ox: float, oy: float, ux: float, uy: float, px: float, py: float) -> bool:
    """Whether p lies strictly left of the line through o along u."""
    return (ux * (py - oy) - uy * (px - ox)) > 0.0


@_jit
def _crosses(sx: float, sy: float, gx: float, gy: float, px: float, py: float, qx: float, qy: float) -> bool:
    """Whether the segment s-g crosses the segment p-q (s and g lie off p-q)."""
    ux, uy = gx - sx, gy - sy
    if _side(sx, sy, ux, uy, px, py) == _side(sx, sy, ux, uy, qx, qy):
        return False
    vx, vy = qx - px, qy - py
    return _side(px, py, vx, vy, sx, sy) != _side(px, py, vx, vy, gx, gy)


@_jit
def outside_discs(px: float, py: float, centres: np.ndarray, radii: np.ndarray) -> bool:
    """Whether p lies outside every disc (centres (N, 2), radii (N,)), within ``TOL`` [m]."""
    for i in range(len(radii)):
        dx, dy = px - centres[i, 0], py - centres[i, 1]
        if not (math.sqrt(dx * dx + dy * dy) >= radii[i] - TOL):
            return False
    return True


@_jit
def in_box(px: float, py: float, x0: float, y0: float, x1: float, y1: float) -> bool:
    """Whether p lies inside the bounds [x0, x1] x [y0, y1], within ``TOL`` [m]."""
    return px >= x0 - TOL and px <= x1 + TOL and py >= y0 - TOL and py <= y1 + TOL


@_jit
def point_free(px: float, py: float, centres: np.ndarray, radii: np.ndarray, bounded: bool, bounds: tuple) -> bool:
    """Whether p lies outside every disc and, if ``bounded``, inside ``bounds`` (x0, y0, x1, y1), within ``TOL`` [m]."""
    x0, y0, x1, y1 = bounds
    return outside_discs(px, py, centres, radii) and (not bounded or in_box(px, py, x0, y0, x1, y1))


@_jit
def connected_verdict(
    sx: float,
    sy: float,
    gx: float,
    gy: float,
    centres: np.ndarray,
    radii: np.ndarray,
    x0: float,
    y0: float,
    x1: float,
    y1: float,
) -> int:
    """1 connected, 0 separated, -1 undecided (a disc as wide as the arena); see :func:`connected`."""
    n = len(radii)
    if n == 0:
        return 1
    for i in range(n):
        if 2.0 * radii[i] >= min(x1 - x0, y1 - y0):
            return -1
    box = (x0, y0, x1, y1)
    if not (point_free(sx, sy, centres, radii, True, box) and point_free(gx, gy, centres, radii, True, box)):
        return 0
    # the contact graph's edges (node n: the outside), each with the segment drawn for it
    ends = np.empty((n * (n - 1) // 2 + 4 * n, 2), dtype=np.int64)
    segments = np.empty((len(ends), 4))
    through = np.empty(len(ends), dtype=np.bool_)  # whether the segment counts for the crossing parity
    e = 0
    for a in range(n):
        for b in range(a + 1, n):
            if math.hypot(centres[a, 0] - centres[b, 0], centres[a, 1] - centres[b, 1]) <= radii[a] + radii[b]:
                put(ends, e, (a, b))
                put(segments, e, (centres[a, 0], centres[a, 1], centres[b, 0], centres[b, 1]))
                through[e] = True
                e += 1
    corners = ((0, 1, x0, y0), (1, 2, x1, y0), (2, 3, x1, y1), (3, 0, x0, y1))
    for i in range(n):
        cx, cy, r = centres[i, 0], centres[i, 1], radii[i]
        walls = [cx - r <= x0, cy - r <= y0, cx + r >= x1, cy + r >= y1]
        # one edge per wall crossed, but one for two walls whose corner the disc covers
        for first, second, px, py in corners:
            if walls[first] and walls[second] and math.hypot(px - cx, py - cy) < r:
                walls[second] = False
        inside = x0 < cx and cx < x1 and y0 < cy and cy < y1  # else it meets the outside where it lies
        for wall in range(4):
            if walls[wall]:
                foot_x = x0 if wall == 0 else (x1 if wall == 2 else cx)
                foot_y = y0 if wall == 1 else (y1 if wall == 3 else cy)
                put(ends, e, (i, n))
                put(segments, e, (cx, cy, foot_x, foot_y))
                through[e] = inside
                e += 1
    parent, parity = np.arange(n + 1), np.zeros(n + 1, dtype=np.bool_)
    forest = True
    for k in range(e):
        if not join(parent, ends[k, 0], ends[k, 1]):
            forest = False
            break
    if forest:
        return 1  # no loop of obstacles at all
    for k in range(n + 1):  # element by element, as mca_gym.rows explains
        parent[k] = k
    for k in range(e):
        p = segments[k]
        odd = through[k] and _crosses(sx, sy, gx, gy, p[0], p[1], p[2], p[3])
        if not relate(parent, parity, ends[k, 0], ends[k, 1], odd):
            return 0
    return 1
