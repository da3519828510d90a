"""Compiled (numba) kernels of the tangent visibility graph of :mod:`mca_gym.planning.shortest_path`.

:func:`build_segments` lists every free tangent segment and the graph's nodes,
:func:`circle_nodes` orders each circle's nodes by angle (where two share an angle, the caller
sorts them with NumPy's default sort, whose order of ties the search has always seen),
:func:`solve` adds the free arcs between angularly consecutive nodes and runs Dijkstra, and
:func:`polyline` samples the path. Every arithmetic step is the one the
NumPy formulation took, in its order, so lengths and tangent points are the same to the bit.

Nodes: 0 = start, 1 = goal, then the two ends of every kept segment (all first ends, then all
second ends); an end that is the start or the goal is node 0 or 1 and its own slot stays unused.
Circle labels: -1 the start, -2 the goal.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mca_gym.connectivity import TOL, point_free
from mca_gym.rows import copy_row, permute, put

TWO_PI = 2.0 * math.pi
EXTREMES = np.array([0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi])
"""Angles [rad] of a circle's rightmost, top, leftmost and bottom points."""


@njit(cache=True)
def segment_gap(ax: float, ay: float, abx: float, aby: float, denom: float, cx: float, cy: float, r: float) -> float:
    """Signed distance [m] from the segment a -> a + ab (``denom`` = max(|ab|^2, 1e-300)) to a circle."""
    t = min(max(((cx - ax) * abx + (cy - ay) * aby) / denom, 0.0), 1.0)
    dx, dy = ax + t * abx - cx, ay + t * aby - cy
    return np.sqrt(dx * dx + dy * dy) - r


@njit(cache=True)
def segment_free(ax: float, ay: float, bx: float, by: float, centres: np.ndarray, radii: np.ndarray) -> bool:
    """Whether the segment a -> b keeps out of every circle, within ``TOL`` [m]."""
    abx, aby = bx - ax, by - ay
    denom = max(abx * abx + aby * aby, 1e-300)
    for j in range(len(radii)):
        if segment_gap(ax, ay, abx, aby, denom, centres[j, 0], centres[j, 1], radii[j]) < -TOL:
            return False
    return True


@njit(cache=True, error_model="numpy")
def build_segments(
    start: np.ndarray, goal: np.ndarray, centres: np.ndarray, radii: np.ndarray, bounded: bool, bounds: tuple
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The free tangent segments and the graph's nodes.

    Candidates, in this order: the start's two tangents to every circle it lies outside of (all
    +beta, then all -beta), the goal's, then per sign (outer, inner) the common tangents of the
    circle pairs i < j (all of one side, then the other). A candidate is kept when both ends are
    free and the segment crosses no circle.

    Returns (points (M, 2) [m], the circle of each node (M,), then per kept segment its first and
    second node and length [m]).
    """
    n = len(radii)
    cap = 4 * n + 2 * n * (n - 1)
    seg = np.empty((cap, 4))
    circ = np.empty((cap, 2), dtype=np.int64)
    kept = 0
    for label, p in ((-1, start), (-2, goal)):
        for side in (1.0, -1.0):
            for j in range(n):
                rx, ry = p[0] - centres[j, 0], p[1] - centres[j, 1]
                d = np.hypot(rx, ry)
                if not d > radii[j]:
                    continue
                phi, beta = np.arctan2(ry, rx), np.arccos(radii[j] / d)
                angle = phi + beta if side > 0 else phi - beta
                bx, by = centres[j, 0] + radii[j] * np.cos(angle), centres[j, 1] + radii[j] * np.sin(angle)
                if _keep(p[0], p[1], bx, by, centres, radii, bounded, bounds):
                    put(seg, kept, (p[0], p[1], bx, by))
                    put(circ, kept, (label, j))
                    kept += 1
    for sign in (1.0, -1.0):
        for side in (1.0, -1.0):
            for i in range(n):
                for j in range(i + 1, n):
                    rx, ry = centres[j, 0] - centres[i, 0], centres[j, 1] - centres[i, 1]
                    d = max(np.hypot(rx, ry), 1e-300)
                    cos_value = (radii[i] - sign * radii[j]) / d
                    if not abs(cos_value) < 1.0:
                        continue
                    gamma = np.arccos(cos_value)
                    angle = np.arctan2(ry, rx) + gamma if side > 0 else np.arctan2(ry, rx) - gamma
                    nx, ny = np.cos(angle), np.sin(angle)
                    ax, ay = centres[i, 0] + radii[i] * nx, centres[i, 1] + radii[i] * ny
                    bx, by = centres[j, 0] + sign * radii[j] * nx, centres[j, 1] + sign * radii[j] * ny
                    if _keep(ax, ay, bx, by, centres, radii, bounded, bounds):
                        put(seg, kept, (ax, ay, bx, by))
                        put(circ, kept, (i, j))
                        kept += 1
    points = np.empty((2 + 2 * kept, 2))
    put(points, 0, (start[0], start[1]))
    put(points, 1, (goal[0], goal[1]))
    circle_of = np.full(2 + 2 * kept, -1, dtype=np.int64)
    u, v, length = np.empty(kept, dtype=np.int64), np.empty(kept, dtype=np.int64), np.empty(kept)
    for k in range(kept):
        ax, ay, bx, by = seg[k]
        put(points, 2 + k, (ax, ay))
        put(points, 2 + kept + k, (bx, by))
        circle_of[2 + k], circle_of[2 + kept + k] = circ[k, 0], circ[k, 1]
        u[k] = _node(circ[k, 0], 2 + k)
        v[k] = _node(circ[k, 1], 2 + kept + k)
        dx, dy = bx - ax, by - ay
        length[k] = np.sqrt(dx * dx + dy * dy)
    return points, circle_of, u, v, length


@njit(cache=True)
def _keep(
    ax: float, ay: float, bx: float, by: float, centres: np.ndarray, radii: np.ndarray, bounded: bool, bounds: tuple
) -> bool:
    return (
        point_free(ax, ay, centres, radii, bounded, bounds)
        and point_free(bx, by, centres, radii, bounded, bounds)
        and segment_free(ax, ay, bx, by, centres, radii)
    )


@njit(cache=True)
def _node(circle: int, slot: int) -> int:
    return 0 if circle == -1 else 1 if circle == -2 else slot


@njit(cache=True)
def _group(keys: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A stable counting sort of the items with a key in [0, n) (negative keys are left out).

    Returns (the items' indices grouped by key, in index order within a group; (n + 1,) offsets:
    group g is ``order[offsets[g]:offsets[g + 1]]``).
    """
    offsets = np.zeros(n + 1, dtype=np.int64)
    for k in range(len(keys)):
        if keys[k] >= 0:
            offsets[keys[k] + 1] += 1
    offsets = np.cumsum(offsets)
    order, fill = np.empty(offsets[-1], dtype=np.int64), offsets[:-1].copy()
    for k in range(len(keys)):
        if keys[k] >= 0:
            order[fill[keys[k]]] = k
            fill[keys[k]] += 1
    return order, offsets


@njit(cache=True, error_model="numpy")
def circle_nodes(
    points: np.ndarray, circle_of: np.ndarray, centres: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The nodes on circles grouped by circle, each group in ccw order, and the groups with tied angles.

    Returns (nodes, their circles, their angles [rad] in [0, 2 pi) about the centre, (G, 2) the
    [lo, hi) ranges of the groups in which two nodes share an angle). Those groups stay in node
    order, for the caller to sort with NumPy's default sort (the order of ties the search has
    always seen); every other group is sorted here (distinct angles have one order).
    """
    n = len(centres)
    on, first = _group(circle_of, n)
    circle, angles = circle_of[on], np.empty(len(on))
    for k in range(len(on)):
        c = circle[k]
        angles[k] = np.arctan2(points[on[k], 1] - centres[c, 1], points[on[k], 0] - centres[c, 0]) % TWO_PI
    tied = np.empty((n, 2), dtype=np.int64)
    n_tied = 0
    for c in range(n):
        lo, hi = first[c], first[c + 1]
        order = np.argsort(angles[lo:hi], kind="mergesort")
        ties = False
        for k in range(1, hi - lo):
            ties |= angles[lo + order[k]] == angles[lo + order[k - 1]]
        if ties:
            put(tied, n_tied, (lo, hi))
            n_tied += 1
        else:
            permute(on, lo, hi, order)
            permute(angles, lo, hi, order)
    return on, circle, angles, tied[:n_tied]


@njit(cache=True, error_model="numpy")
def solve(
    n_nodes: int,
    on: np.ndarray,
    circle: np.ndarray,
    angles: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    length: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    bounded: bool,
    bounds: tuple,
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Dijkstra from node 0 to node 1 over the segments (u, v, length) and the free arcs.

    ``on``, ``circle``, ``angles``: the nodes on circles, grouped by circle, each group in ccw
    order; an arc joins each node to the next of its group (cyclically; groups of two or more).
    Edges are listed both ways, the segments' first, in the order the search relaxes them.

    Returns (distance [m], then per edge of the path from the start: its circle (-1 a segment),
    start angle [rad], signed span [rad] and target node); distance ``inf`` and empty edges when
    start and goal are not connected.
    """
    k_on = len(on)
    nxt, delta = np.empty(k_on, dtype=np.int64), np.empty(k_on)
    free = np.zeros(k_on, dtype=np.bool_)
    lo = 0
    while lo < k_on:
        hi = lo
        while hi < k_on and circle[hi] == circle[lo]:
            hi += 1
        for k in range(lo, hi):
            nxt[k] = lo + (k - lo + 1) % (hi - lo)
            delta[k] = (angles[nxt[k]] - angles[k]) % TWO_PI
            free[k] = hi - lo >= 2 and _arc_free(circle[k], angles[k], delta[k], centres, radii, bounded, bounds)
        lo = hi
    n_arcs = int(free.sum())
    n_edges = 2 * len(u) + 2 * n_arcs
    source, target = np.empty(n_edges, dtype=np.int64), np.empty(n_edges, dtype=np.int64)
    weight, arc_circle = np.empty(n_edges), np.full(n_edges, -1, dtype=np.int64)
    angle, span = np.zeros(n_edges), np.zeros(n_edges)
    for k in range(len(u)):
        source[2 * k], target[2 * k], source[2 * k + 1], target[2 * k + 1] = u[k], v[k], v[k], u[k]
        weight[2 * k] = weight[2 * k + 1] = length[k]
    e = 2 * len(u)
    for k in range(k_on):
        if free[k]:
            c, a0, d = circle[k], angles[k], delta[k]
            source[e], target[e], source[e + 1], target[e + 1] = on[k], on[nxt[k]], on[nxt[k]], on[k]
            weight[e] = weight[e + 1] = radii[c] * d
            arc_circle[e] = arc_circle[e + 1] = c
            angle[e], span[e], angle[e + 1], span[e + 1] = a0, d, a0 + d, -d
            e += 2
    order, offsets = _group(source, n_nodes)  # CSR by source, each node's edges in listed order
    distance, via = dijkstra(offsets, target[order], weight[order])
    count, node = 0, 1
    while math.isfinite(distance) and via[node] >= 0:
        count += 1
        node = source[order[via[node]]]
    path = np.empty(count, dtype=np.int64)
    node = 1
    for k in range(count - 1, -1, -1):
        path[k] = order[via[node]]
        node = source[path[k]]
    return distance, arc_circle[path], angle[path], span[path], target[path]


@njit(cache=True, error_model="numpy")
def _arc_free(
    i: int, a0: float, delta: float, centres: np.ndarray, radii: np.ndarray, bounded: bool, bounds: tuple
) -> bool:
    """Whether the ccw arc of circle i from a0 over delta [rad] stays out of the circles crossing i and in bounds.

    A crossing circle j blocks the angular interval gamma +- half about the direction gamma of
    its centre; the bounds block an arc that passes an extreme point of its circle lying outside.
    """
    cx, cy, ri = centres[i, 0], centres[i, 1], radii[i]
    for j in range(len(radii)):
        dx, dy = centres[j, 0] - cx, centres[j, 1] - cy
        dj, rj = np.sqrt(dx * dx + dy * dy), radii[j]
        if j == i or not (dj < ri + rj - TOL and dj > abs(ri - rj) - TOL):
            continue
        cos_half = (ri * ri + dj * dj - rj * rj) / (2.0 * ri * dj)
        if cos_half < -1.0:
            cos_half = -1.0
        elif cos_half > 1.0:
            cos_half = 1.0
        half = np.arccos(cos_half)
        gap = (np.arctan2(dy, dx) - a0) % TWO_PI
        if gap - half < delta - TOL or gap + half > TWO_PI + TOL:
            return False
    if bounded:
        x0, y0, x1, y1 = bounds
        outside = (cx + ri > x1 + TOL, cy + ri > y1 + TOL, cx - ri < x0 - TOL, cy - ri < y0 - TOL)
        for k in range(4):
            if outside[k] and (EXTREMES[k] - a0) % TWO_PI < delta:
                return False
    return True


@njit(cache=True)
def dijkstra(offsets: np.ndarray, target: np.ndarray, length: np.ndarray) -> tuple[float, np.ndarray]:
    """(distance [m] from node 0 to node 1, the edge each node was reached by or -1) on a CSR graph.

    The queue orders (distance, node) pairs lexicographically and a pair enters it at most once,
    so the nodes settle in one order whatever the queue's implementation (heapq's before).
    """
    n = len(offsets) - 1
    dist = np.full(n, np.inf)
    via = np.full(n, -1, dtype=np.int64)
    dist[0] = 0.0
    keys, nodes = np.empty(len(target) + 1), np.empty(len(target) + 1, dtype=np.int64)
    size = push(keys, nodes, 0, 0.0, 0)
    while size:
        d, u = keys[0], nodes[0]
        size = pop(keys, nodes, size)
        if d > dist[u]:
            continue
        if u == 1:
            break
        for e in range(offsets[u], offsets[u + 1]):
            v, nd = target[e], d + length[e]
            if nd < dist[v] - 1e-12:
                dist[v], via[v] = nd, e
                size = push(keys, nodes, size, nd, v)
    return dist[1], via


@njit(cache=True)
def _before(keys: np.ndarray, nodes: np.ndarray, a: int, b: int) -> bool:
    return keys[a] < keys[b] or (keys[a] == keys[b] and nodes[a] < nodes[b])


@njit(cache=True)
def push(keys: np.ndarray, nodes: np.ndarray, size: int, key: float, node: int) -> int:
    """Add (key, node) to the binary heap of ``size`` entries; returns the new size."""
    keys[size], nodes[size] = key, node
    k = size
    while k > 0 and _before(keys, nodes, k, (k - 1) // 2):
        p = (k - 1) // 2
        keys[k], keys[p], nodes[k], nodes[p] = keys[p], keys[k], nodes[p], nodes[k]
        k = p
    return size + 1


@njit(cache=True)
def pop(keys: np.ndarray, nodes: np.ndarray, size: int) -> int:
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


@njit(cache=True)
def polyline(
    points: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    circle: np.ndarray,
    angle: np.ndarray,
    span: np.ndarray,
    target: np.ndarray,
    arc_step: float,
) -> np.ndarray:
    """(M, 2) polyline [m] of the path's edges (:func:`solve`) from the start, arcs sampled every ``arc_step`` [m].

    An arc of n samples takes the angles ``a0 + np.linspace(0, span, n)[1:]``, computed as NumPy does.
    """
    samples = np.empty(len(circle), dtype=np.int64)
    for e in range(len(circle)):
        i = circle[e]
        samples[e] = max(2, int(math.ceil(abs(span[e]) * radii[i] / arc_step)) + 1) - 1 if i >= 0 else 1
    out = np.empty((1 + samples.sum(), 2))
    copy_row(out, 0, points, 0)
    row = 1
    for e in range(len(circle)):
        i, d = circle[e], span[e]
        if i < 0:
            copy_row(out, row, points, target[e])
            row += 1
            continue
        div = samples[e]
        step = d / div
        for k in range(1, div + 1):
            t = d if k == div else (k / div * d if step == 0.0 else k * step) + 0.0
            a = angle[e] + t
            out[row, 0], out[row, 1] = centres[i, 0] + radii[i] * np.cos(a), centres[i, 1] + radii[i] * np.sin(a)
            row += 1
    return out
