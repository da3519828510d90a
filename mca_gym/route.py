"""Route distance: the length [m] of the shortest collision-free route from a point to the goal.

The optional ``route`` reward term (``RewardConfig.route``) pays per metre of this distance
gained, as the ``progress`` term does for the straight-line distance: a potential-based shaping
whose potential is the distance left along the shortest route (as in PointNav's geodesic
reward), so a detour costs at the step it is taken, not only through the steps it adds later.

The robot centre must stay outside every obstacle inflated by the robot radius (the collision
rule) and inside the arena. Each inflated circle of radius R is replaced by the regular polygon
of :data:`SAMPLES` vertices circumscribed about it (vertex radius R / cos(pi / SAMPLES)), so a
route along an obstacle follows chords that never enter it: the distance is at most
1 / cos(pi / 32) - 1 = 0.48% longer than the exact optimum along each arc, and exact on every
straight part. Per episode, :func:`route_graph` runs Dijkstra from the goal over the visibility
graph of the goal and the free vertices (vertices inside another inflated circle or outside the
arena are dropped); per step, :func:`route_distance` is the minimum over the visible nodes of
the straight segment to the node plus the node's distance. Points that see no node (enclosed)
get the straight-line distance.

The single env calls these per episode and per step; the vector env calls the same functions
per world (``route_distances``), so the two agree to the bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mca_gym.connectivity import TOL
from mca_gym.planning.shortest_path import _segment_gap

SAMPLES = 32
"""Vertices of the polygon that stands for each inflated obstacle."""


@njit(cache=True)
def _visible(ax: float, ay: float, bx: float, by: float, centres: np.ndarray, radii: np.ndarray, count: int) -> bool:
    """Whether the segment a -> b stays outside the first ``count`` circles, within ``TOL`` [m]."""
    abx, aby = bx - ax, by - ay
    denom = max(abx * abx + aby * aby, 1e-300)
    for j in range(count):
        if _segment_gap(ax, ay, abx, aby, denom, centres[j, 0], centres[j, 1], radii[j]) < -TOL:
            return False
    return True


@njit(cache=True)
def route_graph(
    centres: np.ndarray,
    radii: np.ndarray,
    count: int,
    goal: np.ndarray,
    bounds: np.ndarray,
    nodes: np.ndarray,
    to_goal: np.ndarray,
) -> int:
    """Fill ``nodes`` (>= 1 + count * SAMPLES, 2) [m] and their route distances ``to_goal`` [m].

    ``centres`` (>= count, 2) and ``radii`` (>= count,) [m]: the first ``count`` obstacles,
    radii already inflated by the robot radius; ``bounds`` [xmin, ymin, xmax, ymax] [m]. Node 0 is
    the goal. Returns the number of nodes written; unreachable nodes get ``inf``.
    """
    nodes[0, 0], nodes[0, 1] = goal[0], goal[1]
    m = 1
    scale = 1.0 / math.cos(math.pi / SAMPLES)
    for k in range(count):
        for s in range(SAMPLES):
            angle = 2.0 * math.pi * (s + 0.5) / SAMPLES
            x = centres[k, 0] + radii[k] * scale * math.cos(angle)
            y = centres[k, 1] + radii[k] * scale * math.sin(angle)
            free = bounds[0] - TOL <= x <= bounds[2] + TOL and bounds[1] - TOL <= y <= bounds[3] + TOL
            for j in range(count):
                if free and j != k and math.hypot(x - centres[j, 0], y - centres[j, 1]) < radii[j] - TOL:
                    free = False
            if free:
                nodes[m, 0], nodes[m, 1] = x, y
                m += 1
    done = np.zeros(m, dtype=np.bool_)
    to_goal[:m] = np.inf
    to_goal[0] = 0.0
    for _ in range(m):  # dense Dijkstra: the graph is small and nearly complete
        u, best = -1, np.inf
        for i in range(m):
            if not done[i] and to_goal[i] < best:
                u, best = i, to_goal[i]
        if u < 0:
            break
        done[u] = True
        ux, uy = nodes[u, 0], nodes[u, 1]
        for v in range(m):
            if done[v]:
                continue
            d = best + math.hypot(nodes[v, 0] - ux, nodes[v, 1] - uy)
            if d < to_goal[v] and _visible(ux, uy, nodes[v, 0], nodes[v, 1], centres, radii, count):
                to_goal[v] = d
    return m


@njit(cache=True)
def route_distance(
    x: float,
    y: float,
    centres: np.ndarray,
    radii: np.ndarray,
    count: int,
    nodes: np.ndarray,
    to_goal: np.ndarray,
    m: int,
) -> float:
    """Route distance [m] from (x, y) to the goal over the first ``m`` nodes of :func:`route_graph`."""
    best = np.inf
    for i in range(m):  # node 0, the goal, first: when it is visible, nothing else can be shorter
        d = math.hypot(nodes[i, 0] - x, nodes[i, 1] - y) + to_goal[i]
        if d < best and _visible(x, y, nodes[i, 0], nodes[i, 1], centres, radii, count):
            best = d
    return best if best < np.inf else math.hypot(nodes[0, 0] - x, nodes[0, 1] - y)


@njit(cache=True)
def route_distances(
    mask: np.ndarray,
    pose: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    counts: np.ndarray,
    nodes: np.ndarray,
    to_goal: np.ndarray,
    sizes: np.ndarray,
    out: np.ndarray,
) -> None:
    """:func:`route_distance` of each world of ``mask`` into ``out`` (N,) [m]; per-world arrays stacked on axis 0."""
    for n in range(len(mask)):
        if mask[n]:
            out[n] = route_distance(
                pose[n, 0], pose[n, 1], centres[n], radii[n], counts[n], nodes[n], to_goal[n], sizes[n]
            )


class Route:
    """The route distances of one scenario: built once per episode, then queried per step."""

    def __init__(self, obstacles: np.ndarray, robot_radius: float, goal: np.ndarray, bounds: np.ndarray) -> None:
        """``obstacles`` (K, 3) [x, y, r] [m]; ``goal`` (2,) and ``bounds`` (4,) [m]."""
        obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
        self.count = len(obstacles)
        self.centres = np.ascontiguousarray(obstacles[:, :2])
        self.radii = np.ascontiguousarray(obstacles[:, 2] + robot_radius)
        self.nodes = np.zeros((1 + self.count * SAMPLES, 2))
        self.to_goal = np.zeros(1 + self.count * SAMPLES)
        goal, bounds = np.asarray(goal, dtype=float), np.asarray(bounds, dtype=float)
        self.size = route_graph(self.centres, self.radii, self.count, goal, bounds, self.nodes, self.to_goal)

    def distance(self, x: float, y: float) -> float:
        """Route distance [m] from the robot centre at (x, y) to the goal."""
        return route_distance(x, y, self.centres, self.radii, self.count, self.nodes, self.to_goal, self.size)
