"""The per-episode memory of the MCA for N worlds, in arrays (one row per world).

The supervisor's rules (``mca_gym.controllers.supervisor``) read and write it in compiled code,
so every field is a NumPy array with the world as its first axis (:class:`MemoryArrays`).
Obstacles and range returns are remembered in fixed-capacity rows; :meth:`MCAMemory.reserve`
grows them before a step could overflow them. :func:`remember_obstacle` and :func:`remember_return`
fill them (rules 1 and 7 of the supervisor). All coordinates are in each world's odometry frame (the episode's start
pose is the origin).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from mca_gym.controllers.mode import Mode


class MemoryArrays(NamedTuple):
    """The fields of :class:`MCAMemory`, as the compiled rules take them."""

    pose: np.ndarray
    """(N, 3) odometry pose x, y [m], theta [rad] (not wrapped)."""
    started: np.ndarray
    """(N,) bool: a step was taken (the next one integrates odometry first)."""
    obstacles: np.ndarray
    """(N, M, 3) every obstacle observed so far, x, y, r [m]; the first ``count[i]`` rows are set."""
    count: np.ndarray
    """(N,) int: remembered obstacles per world."""
    radii: np.ndarray
    """(N, M, 2) R_c and R_I [m] per remembered obstacle (recomputed when an obstacle is added)."""
    cluster: np.ndarray
    """(N, M) int: a label per obstacle; obstacles with overlapping R_c circles (transitively) share it."""
    geometry: np.ndarray
    """(N,) int: obstacle count for which ``radii`` and ``cluster`` hold (-1: never computed)."""
    geometry_radius: np.ndarray
    """(N,) robot radius [m] for which ``radii`` hold."""
    direction: np.ndarray
    """(N, M) int: the direction s decided for each obstacle's cluster, 0 while undecided."""
    flipped: np.ndarray
    """(N, M) bool: the obstacle's cluster direction was flipped already (rules 7, 8: once)."""
    points: np.ndarray
    """(N, K, 2) unexplained range returns x, y [m] (rule 7); the first ``n_points[i]`` are set."""
    n_points: np.ndarray
    """(N,) int."""
    cells: np.ndarray
    """(N, K) int: sorted grid-cell keys of every range return ever remembered (one point per cell)."""
    n_cells: np.ndarray
    """(N,) int."""
    active: np.ndarray
    """(N,) int: index in ``obstacles`` of the avoided obstacle, -1 in attraction."""
    r_c: np.ndarray
    """(N,) current limit-cycle radius of the active obstacle [m] (grows in the escape phase)."""
    best_distance: np.ndarray
    """(N,) smallest goal distance so far [m]."""
    stalled_for: np.ndarray
    """(N,) time in avoidance since the last progress [s]."""
    mode: np.ndarray
    """(N,) int: the ``Mode`` of the last command."""
    lyapunov: np.ndarray
    """(N,) V of the controller of the last command (V1 [m^2] or V2 [rad^2])."""
    pid: np.ndarray
    """(N, 5) PID attraction memory (``attraction.pid_attraction_law``)."""


class MCAMemory:
    """Per-episode memory of the MCA in n worlds; its fields are those of :class:`MemoryArrays`."""

    def __init__(self, n: int, obstacles: int = 16, points: int = 128) -> None:
        self.arrays = MemoryArrays(
            pose=np.zeros((n, 3)),
            started=np.zeros(n, dtype=bool),
            obstacles=np.zeros((n, obstacles, 3)),
            count=np.zeros(n, dtype=np.int64),
            radii=np.zeros((n, obstacles, 2)),
            cluster=np.zeros((n, obstacles), dtype=np.int64),
            geometry=np.zeros(n, dtype=np.int64),
            geometry_radius=np.zeros(n),
            direction=np.zeros((n, obstacles), dtype=np.int64),
            flipped=np.zeros((n, obstacles), dtype=bool),
            points=np.zeros((n, points, 2)),
            n_points=np.zeros(n, dtype=np.int64),
            cells=np.zeros((n, points), dtype=np.int64),
            n_cells=np.zeros(n, dtype=np.int64),
            active=np.zeros(n, dtype=np.int64),
            r_c=np.zeros(n),
            best_distance=np.zeros(n),
            stalled_for=np.zeros(n),
            mode=np.zeros(n, dtype=np.int64),
            lyapunov=np.zeros(n),
            pid=np.zeros((n, 5)),
        )
        self.clear(np.ones(n, dtype=bool))

    def __len__(self) -> int:
        """The number of worlds."""
        return len(self.arrays.pose)

    def clear(self, rows: np.ndarray) -> None:
        """Start new episodes in the worlds of ``rows`` (bool mask or indices)."""
        a = self.arrays
        for name in ("pose", "started", "count", "direction", "flipped", "n_points", "n_cells"):
            getattr(a, name)[rows] = 0
        a.geometry[rows] = -1
        a.active[rows] = -1
        a.r_c[rows] = a.stalled_for[rows] = a.lyapunov[rows] = 0.0
        a.best_distance[rows] = np.inf
        a.mode[rows] = int(Mode.ATTRACTION)
        a.pid[rows] = 0.0

    def reserve(self, obstacles: int, points: int) -> None:
        """Grow the rows, if needed, so each world can take that many more obstacles and range returns.

        (Points are never more than cells: a point is forgotten when an obstacle explains it, its cell is not.)
        """
        a = self.arrays
        need_o, need_p = int(a.count.max(initial=0)) + obstacles, int(a.n_cells.max(initial=0)) + points
        have_o, have_p = a.obstacles.shape[1], a.points.shape[1]
        if need_o <= have_o and need_p <= have_p:
            return
        grown_o, grown_p = max(have_o, 2 * need_o), max(have_p, 2 * need_p)
        fields = {}
        for name, value in a._asdict().items():
            width = grown_o if name in _OBSTACLE_FIELDS else grown_p if name in _POINT_FIELDS else None
            if width is not None and width != value.shape[1]:
                grown = np.zeros((value.shape[0], width, *value.shape[2:]), dtype=value.dtype)
                grown[:, : value.shape[1]] = value
                value = grown
            fields[name] = value
        self.arrays = MemoryArrays(**fields)


BLOCKED_CELL = 0.1
"""Grid cell [m] on which the unexplained range returns are deduplicated (rule 7)."""


@njit(cache=True, error_model="numpy")
def cell_key(x: float, y: float) -> int:
    """One integer per ``BLOCKED_CELL`` grid cell of the point (x, y) [m]."""
    return int(math.floor(x / BLOCKED_CELL)) * 1_000_003 + int(math.floor(y / BLOCKED_CELL))


@njit(cache=True, error_model="numpy")
def remember_obstacle(m: MemoryArrays, i: int, x: float, y: float, r: float, tolerance: float) -> None:
    """Rule 1: add the observed obstacle (x, y, r) [m] unless remembered; forget the range returns it explains."""
    n = m.count[i]
    for q in range(n):
        mx, my, mr = m.obstacles[i, q, 0], m.obstacles[i, q, 1], m.obstacles[i, q, 2]
        if abs(r - mr) < 1e-3 and math.hypot(x - mx, y - my) < tolerance:
            return
    m.obstacles[i, n, 0], m.obstacles[i, n, 1], m.obstacles[i, n, 2] = x, y, r
    m.count[i] = n + 1
    kept = 0
    for p in range(m.n_points[i]):
        px, py = m.points[i, p, 0], m.points[i, p, 1]
        if abs(math.hypot(px - x, py - y) - r) > 0.02:
            m.points[i, kept, 0], m.points[i, kept, 1] = px, py
            kept += 1
    m.n_points[i] = kept


@njit(cache=True, error_model="numpy")
def remember_return(m: MemoryArrays, i: int, x: float, y: float) -> None:
    """Rule 7's memory: add the unexplained range return (x, y) [m] unless its grid cell had one."""
    key, n = cell_key(x, y), m.n_cells[i]
    lo, hi = 0, n  # binary search: the first cell >= key
    while lo < hi:
        mid = (lo + hi) // 2
        if m.cells[i, mid] < key:
            lo = mid + 1
        else:
            hi = mid
    at = lo
    if at < n and m.cells[i, at] == key:
        return
    for q in range(n, at, -1):
        m.cells[i, q] = m.cells[i, q - 1]
    m.cells[i, at] = key
    m.n_cells[i] = n + 1
    k = m.n_points[i]
    m.points[i, k, 0], m.points[i, k, 1] = x, y
    m.n_points[i] = k + 1


def _field(name: str) -> property:
    return property(lambda self: getattr(self.arrays, name), doc=f"``arrays.{name}`` (read only).")


for _name in MemoryArrays._fields:  # memory.pose is memory.arrays.pose, and so on
    setattr(MCAMemory, _name, _field(_name))

_OBSTACLE_FIELDS = frozenset({"obstacles", "radii", "cluster", "direction", "flipped"})
_POINT_FIELDS = frozenset({"points", "cells"})
