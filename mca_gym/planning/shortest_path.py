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
convex, so a segment between two points inside it stays inside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from mca_gym.connectivity import TOL
from mca_gym.ragged import expand

TWO_PI = 2.0 * math.pi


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
    graph = _TangentGraph(centres, radii, bounds)
    if not (graph.point_free(start) and graph.point_free(goal)):
        return ShortestPath(math.inf, np.empty((0, 2)))
    if graph.segments_free(start[None], goal[None])[0]:
        return ShortestPath(float(np.linalg.norm(goal - start)), np.stack([start, goal]))
    return graph.solve(start, goal, arc_step)


@njit(cache=True)
def _points_free(
    pts: np.ndarray, centres: np.ndarray, radii: np.ndarray, bounded: bool, bounds: tuple[float, float, float, float]
) -> np.ndarray:
    """Which points (P, 2) lie outside every circle and, if ``bounded``, inside the bounds, within ``TOL`` [m]."""
    free = np.ones(len(pts), dtype=np.bool_)
    x0, y0, x1, y1 = bounds
    for p in range(len(pts)):
        px, py = pts[p, 0], pts[p, 1]
        for j in range(len(radii)):
            dx, dy = px - centres[j, 0], py - centres[j, 1]
            if not np.sqrt(dx * dx + dy * dy) >= radii[j] - TOL:  # _hypot's bits
                free[p] = False
                break
        if bounded and not (x0 - TOL <= px <= x1 + TOL and y0 - TOL <= py <= y1 + TOL):
            free[p] = False
    return free


@njit(cache=True)
def _segment_gap(ax: float, ay: float, abx: float, aby: float, denom: float, cx: float, cy: float, r: float) -> float:
    """Signed distance [m] from the segment a -> a + ab (``denom`` = max(|ab|^2, 1e-300)) to a circle."""
    t = min(max(((cx - ax) * abx + (cy - ay) * aby) / denom, 0.0), 1.0)
    dx, dy = ax + t * abx - cx, ay + t * aby - cy
    return np.sqrt(dx * dx + dy * dy) - r  # _hypot's bits


@njit(cache=True)
def _segments(a: np.ndarray, b: np.ndarray, centres: np.ndarray, radii: np.ndarray, stop_below: float) -> np.ndarray:
    """(S, N) signed distances [m] of segments a -> b to circles; a row ends (nan after) at a gap below stop_below."""
    gaps = np.full((len(a), len(radii)), np.nan)
    for k in range(len(a)):
        ax, ay = a[k, 0], a[k, 1]
        abx, aby = b[k, 0] - ax, b[k, 1] - ay
        denom = max(abx * abx + aby * aby, 1e-300)
        for j in range(len(radii)):
            gaps[k, j] = _segment_gap(ax, ay, abx, aby, denom, centres[j, 0], centres[j, 1], radii[j])
            if gaps[k, j] < stop_below:
                break
    return gaps


def _hypot(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """sqrt(dx^2 + dy^2) elementwise [m]: the bits of ``np.linalg.norm`` over a stacked (dx, dy) axis, faster."""
    return np.sqrt(dx * dx + dy * dy)


def segment_clearance(a: np.ndarray, b: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Signed distance [m] from segments a->b (S, 2) to circles (N,): (S, N), < 0 means crossing."""
    return _segments(_c(a), _c(b), _c(centres), _c(radii), -np.inf)


def _c(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=float)


def _columns(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, 2) array of columns a and b: ``np.stack([a, b], axis=1)`` with less overhead."""
    out = np.empty((len(a), 2), dtype=np.result_type(a, b))
    out[:, 0], out[:, 1] = a, b
    return out


def _unit(angles: np.ndarray) -> np.ndarray:
    """(n, 2) unit vectors (cos, sin) of ``angles`` [rad]."""
    return _columns(np.cos(angles), np.sin(angles))


class _TangentGraph:
    """Visibility graph over tangent points of inflated circles."""

    def __init__(self, centres: np.ndarray, radii: np.ndarray, bounds: tuple[float, ...] | None) -> None:
        self.centres = centres
        self.radii = radii
        self.bounds = bounds

    # -- feasibility -------------------------------------------------------------------------
    def points_free(self, pts: np.ndarray) -> np.ndarray:
        bounded = self.bounds is not None
        bounds = tuple(float(v) for v in self.bounds) if bounded else (0.0, 0.0, 0.0, 0.0)
        return _points_free(np.ascontiguousarray(pts, dtype=float), self.centres, self.radii, bounded, bounds)

    def point_free(self, p: np.ndarray) -> bool:
        return bool(self.points_free(p[None])[0])

    def segments_free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        gaps = _segments(_c(a), _c(b), self.centres, self.radii, -TOL)  # a row stops at its first crossing
        return ~np.any(gaps < -TOL, axis=1)

    def arcs_free(self, circle: np.ndarray, a0: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """Which ccw arcs (on circles ``circle``, start angles a0, spans delta [rad]) stay free.

        An arc is blocked where it enters a crossing circle (each blocks the angular interval
        gamma +- half of the arc's circle) or passes an extreme point (angle 0, pi/2, pi, 3pi/2) of
        its circle that lies outside the bounds. All arcs of all circles in one pass.
        """
        c, r = self.centres, self.radii
        free = np.ones(len(a0), dtype=bool)
        d = _hypot(c[None, :, 0] - c[:, None, 0], c[None, :, 1] - c[:, None, 1])  # (i, j): |c_j - c_i|
        crossing = (d < r[:, None] + r[None, :] - TOL) & (d > np.abs(r[:, None] - r[None, :]) - TOL)
        np.fill_diagonal(crossing, False)
        ci, cj = np.nonzero(crossing)  # sorted by ci: each circle's crossings are one run
        if len(ci):
            ri, dj, rj = r[ci], d[ci, cj], r[cj]
            half = np.arccos(np.clip((ri * ri + dj * dj - rj * rj) / (2.0 * ri * dj), -1.0, 1.0))
            gamma = np.arctan2(*(c[cj] - c[ci]).T[::-1])
            arc, pair = expand(np.searchsorted(ci, circle), np.bincount(ci, minlength=len(r))[circle])
            gap = (gamma[pair] - a0[arc]) % TWO_PI
            blocked = (gap - half[pair] < delta[arc] - TOL) | (gap + half[pair] > TWO_PI + TOL)
            free[arc[blocked]] = False
        if self.bounds is not None:
            x0, y0, x1, y1 = self.bounds
            cx, cy = c[:, 0], c[:, 1]
            outside = np.stack([cx + r > x1 + TOL, cy + r > y1 + TOL, cx - r < x0 - TOL, cy - r < y0 - TOL], axis=1)
            extremes = np.array([0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi])
            passes = (extremes[None, :] - a0[:, None]) % TWO_PI < delta[:, None]
            free &= ~np.any(passes & outside[circle], axis=1)
        return free

    # -- graph ---------------------------------------------------------------------------------
    def solve(self, start: np.ndarray, goal: np.ndarray, arc_step: float) -> ShortestPath:
        seg_a, seg_b, seg_ca, seg_cb = self._candidate_tangents(start, goal)
        keep = self.points_free(seg_a)  # each test only on the candidates still standing (rows never mix)
        keep[keep] = self.points_free(seg_b[keep])
        keep[keep] = self.segments_free(seg_a[keep], seg_b[keep])
        seg_a, seg_b, seg_ca, seg_cb = seg_a[keep], seg_b[keep], seg_ca[keep], seg_cb[keep]

        # node 0 = start, 1 = goal, then two per kept segment (its ends)
        n_seg = len(seg_a)
        points = np.concatenate([start[None], goal[None], seg_a, seg_b]) if n_seg else np.stack([start, goal])
        circle_of = np.concatenate([[-1, -1], seg_ca, seg_cb]).astype(int)
        k = np.arange(n_seg)
        u, v = _endpoint_nodes(k, seg_ca, 0, n_seg), _endpoint_nodes(k, seg_cb, 1, n_seg)
        lengths = _hypot(seg_b[:, 0] - seg_a[:, 0], seg_b[:, 1] - seg_a[:, 1])
        line = _Edges.both_ways(u, v, lengths, np.full(n_seg, -1), np.zeros(n_seg), np.zeros(n_seg))
        edges = _Edges.concatenate(line, self._arcs(points, circle_of))
        return _shortest(points, edges, self.centres, self.radii, arc_step)

    def _candidate_tangents(self, start: np.ndarray, goal: np.ndarray):
        """All tangent segments (a, b, circle of a, circle of b); circle -1 = start, -2 = goal."""
        n = len(self.radii)
        parts = [_point_tangents(p, self.centres, self.radii, idx) for idx, p in ((-1, start), (-2, goal))]
        if n > 1:
            i, j = np.triu_indices(n, k=1)
            parts.append(_common_tangents(self.centres, self.radii, i, j))
        return tuple(np.concatenate(column) for column in zip(*parts, strict=True))

    def _arcs(self, points: np.ndarray, circle_of: np.ndarray) -> _Edges:
        """Arcs between angularly consecutive nodes of each circle, when free (circle by circle, ccw)."""
        on = np.flatnonzero(circle_of >= 0)
        circle = circle_of[on]
        rel = points[on] - self.centres[circle]
        angles = np.arctan2(rel[:, 1], rel[:, 0]) % TWO_PI
        order = np.argsort(circle, kind="stable")  # by circle, nodes in index order
        on, circle, angles = on[order], circle[order], angles[order]
        first = np.flatnonzero(np.r_[True, circle[1:] != circle[:-1]])  # each circle's run of nodes
        size = np.diff(np.r_[first, len(circle)])
        for lo, hi in zip(first.tolist(), (first + size).tolist(), strict=True):
            # then by angle, with NumPy's default sort per circle: ties (coincident tangent
            # points of collinear equal circles) keep the order the search has always seen
            by_angle = lo + angles[lo:hi].argsort()
            on[lo:hi], angles[lo:hi] = on[by_angle], angles[by_angle]
        run, count = np.repeat(first, size), np.repeat(size, size)
        nxt = run + (np.arange(len(circle)) - run + 1) % np.maximum(count, 1)  # successor, cyclically
        delta = (angles[nxt] - angles) % TWO_PI
        free = np.flatnonzero((count >= 2) & self.arcs_free(circle, angles, delta))
        arc_of = circle[free]
        lengths = self.radii[arc_of] * delta[free]
        return _Edges.both_ways(on[free], on[nxt[free]], lengths, arc_of, angles[free], delta[free])


class _Edges(NamedTuple):
    """Directed edges of the tangent graph, listed in the order the search relaxes them from each node."""

    source: np.ndarray
    target: np.ndarray
    length: np.ndarray
    """[m]"""
    circle: np.ndarray
    """Circle an arc runs on; -1 for a straight segment."""
    angle: np.ndarray
    """Arc start angle [rad]."""
    span: np.ndarray
    """Arc angle [rad], signed (ccw > 0)."""

    @staticmethod
    def both_ways(
        u: np.ndarray, v: np.ndarray, length: np.ndarray, circle: np.ndarray, angle: np.ndarray, span: np.ndarray
    ) -> _Edges:
        """Edges u -> v and v -> u of each pair, interleaved; the reverse of an arc starts at its end angle."""

        def interleave(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            return _columns(a, b).reshape(-1)

        return _Edges(
            interleave(u, v).astype(np.int64),
            interleave(v, u).astype(np.int64),
            interleave(length, length),
            interleave(circle, circle).astype(np.int64),
            interleave(angle, angle + span),
            interleave(span, -span),
        )

    @staticmethod
    def concatenate(*parts: _Edges) -> _Edges:
        return _Edges(*(np.concatenate(column) for column in zip(*parts, strict=True)))


def _endpoint_nodes(k: np.ndarray, circle: np.ndarray, end: int, n_seg: int) -> np.ndarray:
    """Node of end ``end`` (0 or 1) of segments k on ``circle`` (-1: the start, node 0; -2: the goal, node 1)."""
    return np.where(circle == -1, 0, np.where(circle == -2, 1, 2 + k + end * n_seg)).astype(np.int64)


def _point_tangents(p: np.ndarray, centres: np.ndarray, radii: np.ndarray, label: int):
    """Segments from point p to its two tangent points on every circle it lies outside of."""
    rel = p - centres
    d = np.hypot(rel[:, 0], rel[:, 1])
    ok = d > radii
    idx = np.flatnonzero(ok)
    phi = np.arctan2(rel[ok, 1], rel[ok, 0])
    beta = np.arccos(radii[ok] / d[ok])
    angles = np.concatenate([phi + beta, phi - beta])
    circle = np.concatenate([idx, idx])
    b = centres[circle] + radii[circle, None] * _unit(angles)
    a = np.broadcast_to(p, b.shape)
    return a, b, np.full(len(b), label), circle


def _common_tangents(centres: np.ndarray, radii: np.ndarray, i: np.ndarray, j: np.ndarray):
    """Outer (same side) and inner (crossing) common tangents of circle pairs (i, j).

    Tangent points are c_i + r_i n and c_j + sign r_j n with n . (c_j - c_i) = r_i - sign r_j;
    outer tangents (sign +1) need no containment, inner ones (sign -1) disjoint circles.
    """
    rel = centres[j] - centres[i]
    d = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-300)
    base = np.arctan2(rel[:, 1], rel[:, 0])
    a_out, b_out, ia, ib = [], [], [], []
    for sign in (1.0, -1.0):
        cos_value = (radii[i] - sign * radii[j]) / d
        ok = np.abs(cos_value) < 1.0
        gamma, base_ok = np.arccos(cos_value[ok]), base[ok]
        normal = _unit(np.concatenate([base_ok + gamma, base_ok - gamma]))  # side +1, then side -1
        i_ok, j_ok = np.tile(i[ok], 2), np.tile(j[ok], 2)
        a_out.append(centres[i_ok] + radii[i_ok, None] * normal)
        b_out.append(centres[j_ok] + sign * radii[j_ok, None] * normal)
        ia.append(i_ok)
        ib.append(j_ok)
    return np.concatenate(a_out), np.concatenate(b_out), np.concatenate(ia), np.concatenate(ib)


def _shortest(
    points: np.ndarray, edges: _Edges, centres: np.ndarray, radii: np.ndarray, arc_step: float
) -> ShortestPath:
    """Dijkstra from node 0 to node 1, then the polyline of the path (arcs sampled every ``arc_step`` [m])."""
    order = np.argsort(edges.source, kind="stable")  # each node's edges in the order they were listed
    offsets = np.searchsorted(edges.source[order], np.arange(len(points) + 1))
    distance, via = _dijkstra(offsets, edges.target[order], edges.length[order])
    if not math.isfinite(distance):
        return ShortestPath(math.inf, np.empty((0, 2)))
    chain = []
    node = 1
    while via[node] >= 0:
        e = order[via[node]]
        chain.append(e)
        node = edges.source[e]
    polyline = [points[0]]
    for e in reversed(chain):
        i = edges.circle[e]
        if i >= 0:
            a0, delta = edges.angle[e], edges.span[e]
            n = max(2, int(math.ceil(abs(delta) * radii[i] / arc_step)) + 1)
            ang = a0 + np.linspace(0.0, delta, n)[1:]
            polyline.extend(centres[i] + radii[i] * _unit(ang))
        else:
            polyline.append(points[edges.target[e]])
    return ShortestPath(float(distance), np.array(polyline))


@njit(cache=True)
def _dijkstra(offsets: np.ndarray, target: np.ndarray, length: np.ndarray) -> tuple[float, np.ndarray]:
    """(distance [m] from node 0 to node 1, the edge each node was reached by or -1) on a CSR graph.

    The queue orders (distance, node) pairs lexicographically and a pair enters it at most once,
    so the nodes settle in one order whatever the queue's implementation (heapq's before).
    """
    n = len(offsets) - 1
    dist = np.full(n, np.inf)
    via = np.full(n, -1, dtype=np.int64)
    dist[0] = 0.0
    keys, nodes = np.empty(len(target) + 1), np.empty(len(target) + 1, dtype=np.int64)
    size = _push(keys, nodes, 0, 0.0, 0)
    while size:
        d, u = keys[0], nodes[0]
        size = _pop(keys, nodes, size)
        if d > dist[u]:
            continue
        if u == 1:
            break
        for e in range(offsets[u], offsets[u + 1]):
            v, nd = target[e], d + length[e]
            if nd < dist[v] - 1e-12:
                dist[v], via[v] = nd, e
                size = _push(keys, nodes, size, nd, v)
    return dist[1], via


@njit(cache=True)
def _before(keys: np.ndarray, nodes: np.ndarray, a: int, b: int) -> bool:
    return keys[a] < keys[b] or (keys[a] == keys[b] and nodes[a] < nodes[b])


@njit(cache=True)
def _push(keys: np.ndarray, nodes: np.ndarray, size: int, key: float, node: int) -> int:
    """Add (key, node) to the binary heap of ``size`` entries; returns the new size."""
    keys[size], nodes[size] = key, node
    k = size
    while k > 0 and _before(keys, nodes, k, (k - 1) // 2):
        p = (k - 1) // 2
        keys[k], keys[p], nodes[k], nodes[p] = keys[p], keys[k], nodes[p], nodes[k]
        k = p
    return size + 1


@njit(cache=True)
def _pop(keys: np.ndarray, nodes: np.ndarray, size: int) -> int:
    """Remove the heap's first entry; returns the new size."""
    size -= 1
    keys[0], nodes[0] = keys[size], nodes[size]
    k = 0
    while True:
        left, best = 2 * k + 1, k
        if left < size and _before(keys, nodes, left, best):
            best = left
        if left + 1 < size and _before(keys, nodes, left + 1, best):
            best = left + 1
        if best == k:
            return size
        keys[k], keys[best], nodes[k], nodes[best] = keys[best], keys[k], nodes[best], nodes[k]
        k = best
