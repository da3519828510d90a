"""Exact shortest collision-free path of a disc robot among circular obstacles.

The robot centre must stay outside every obstacle inflated by ``clearance`` (robot radius plus
any margin) and inside the arena bounds. In that free space, a shortest path is made of
straight segments tangent to the inflated circles and arcs along them, so the tangent
visibility graph is exact:

* nodes: start, goal, the tangent points of start and goal on every circle, and the endpoints
  of the (up to) four common tangents of every circle pair;
* segment edges: tangents that cross no inflated circle and whose ends are free;
* arc edges: between angularly consecutive nodes of one circle, along the boundary, unless the
  arc enters another circle (overlapping obstacles) or leaves the bounds.

Dijkstra on that graph returns the optimum. Walls never bend a geodesic here: the arena is
convex, so a segment between two points inside it stays inside. The graph is built, searched and
sampled by the compiled kernels of :mod:`mca_gym.planning.tangent_graph`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from mca_gym.connectivity import point_free
from mca_gym.planning import tangent_graph


@dataclass(frozen=True)
class ShortestPath:
    """Result of :func:`shortest_path`."""

    length: float
    """Path length [m]; ``inf`` when start and goal are not connected."""
    points: np.ndarray
    """(M, 2) polyline [m] from start to goal, arcs sampled; empty when no path exists."""

    @property
    def feasible(self) -> bool:
        """Whether a path exists."""
        return math.isfinite(self.length)


def shortest_path(
    start: np.ndarray | tuple[float, float],
    goal: np.ndarray | tuple[float, float],
    obstacles: np.ndarray,
    clearance: float,
    bounds: tuple[float, float, float, float] | None = None,
    arc_step: float = 0.05,
) -> ShortestPath:
    """Shortest path for the robot centre among circles ``obstacles`` (N, 3) = [x, y, r] [m].

    Args:
        start: start position of the centre [m].
        goal: goal position of the centre [m].
        obstacles: circles [x, y, r]; each is inflated by ``clearance``.
        clearance: robot radius plus safety margin [m].
        bounds: [xmin, ymin, xmax, ymax] the centre must stay within [m], or None.
        arc_step: sampling step of arcs in the returned polyline [m].
    """
    start = np.asarray(start, dtype=float)[:2]
    goal = np.asarray(goal, dtype=float)[:2]
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    centres = np.ascontiguousarray(obstacles[:, :2])
    radii = obstacles[:, 2] + clearance
    bounded = bounds is not None
    box = tuple(float(v) for v in bounds) if bounded else (0.0, 0.0, 0.0, 0.0)
    if not all(point_free(p[0], p[1], centres, radii, bounded, box) for p in (start, goal)):
        return ShortestPath(math.inf, np.empty((0, 2)))
    if tangent_graph.segment_free(start[0], start[1], goal[0], goal[1], centres, radii):
        return ShortestPath(float(np.linalg.norm(goal - start)), np.stack([start, goal]))
    points, circle_of, u, v, length = tangent_graph.build_segments(start, goal, centres, radii, bounded, box)
    on, circle, angles, tied = tangent_graph.circle_nodes(points, circle_of, centres)
    for lo, hi in tied.tolist():  # a circle whose nodes share an angle: NumPy's default sort orders them
        by_angle = lo + angles[lo:hi].argsort()
        on[lo:hi], angles[lo:hi] = on[by_angle], angles[by_angle]
    distance, *path = tangent_graph.solve(len(points), on, circle, angles, u, v, length, centres, radii, bounded, box)
    if not math.isfinite(distance):
        return ShortestPath(math.inf, np.empty((0, 2)))
    return ShortestPath(float(distance), tangent_graph.polyline(points, centres, radii, *path, arc_step))


@njit(cache=True)
def _segments(a: np.ndarray, b: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(S, N) signed distances [m] of segments a -> b to circles."""
    gaps = np.empty((len(a), len(radii)))
    for k in range(len(a)):
        ax, ay = a[k, 0], a[k, 1]
        abx, aby = b[k, 0] - ax, b[k, 1] - ay
        denom = max(abx * abx + aby * aby, 1e-300)
        for j in range(len(radii)):
            gaps[k, j] = tangent_graph.segment_gap(ax, ay, abx, aby, denom, centres[j, 0], centres[j, 1], radii[j])
    return gaps


def segment_clearance(a: np.ndarray, b: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Signed distance [m] from segments a->b (S, 2) to circles (N,): (S, N), < 0 means crossing."""
    return _segments(_c(a), _c(b), _c(centres), _c(radii))


def _c(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=float)
