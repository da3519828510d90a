"""Elementary limit-cycle segments of gLC* and the searches over mu (limit_cycle_mca.md 5.2-5.3).

A segment starts from a configuration and follows the limit-cycle field of one obstacle with
ideal heading tracking at the planning speed, until it crosses the obstacle's x' = 0 line. Many
mu values are simulated in one call of a compiled (numba) kernel.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from mca_gym.controllers.limit_cycle import CLOCKWISE, COUNTER_CLOCKWISE
from mca_gym.planning.config import GLCConfig
from mca_gym.scenarios import Scenario


@dataclass
class Segment:
    """One simulated segment; cost inf when infeasible (its hits still name obstacles to try)."""

    path: np.ndarray
    length: float
    cost: float
    end: tuple[float, float, float]
    hits: set[int]
    visible_at: int | None = None
    """Step at which the target first became visible."""
    visible_path: np.ndarray | None = None
    """The trajectory up to that step (it may run past the segment's end)."""


class PlanningScene:
    """The map as the planner sees it: safety circles, target, bounds; segment simulation."""

    def __init__(self, scenario: Scenario, cfg: GLCConfig) -> None:
        obs = scenario.obstacle_array
        self.centres = obs[:, :2]
        self.r_c = obs[:, 2] + scenario.robot_radius + cfg.safety_margin
        self.unsafe = self.r_c - cfg.collision_tolerance
        self.target = np.array(scenario.goal, dtype=float)
        x0, y0, x1, y1 = scenario.bounds
        m = cfg.safety_margin  # the centre keeps M_s from the edges, as from every safety circle
        self.inner_bounds = (x0 + m, y0 + m, x1 - m, y1 - m)
        self.cfg = cfg

    def hits(self, a: np.ndarray, b: np.ndarray) -> list[int]:
        """Safety circles the straight segment a -> b enters, in the order it enters them."""
        if not len(self.unsafe):
            return []
        ab = b - a
        length = float(np.hypot(*ab))
        if length == 0.0:
            return []
        u = ab / length
        rel = self.centres - a
        t = rel @ u
        dist_sq = np.einsum("ij,ij->i", rel, rel)
        d_perp_sq = dist_sq - t * t
        inside = dist_sq < self.unsafe**2
        entry = np.where(inside, 0.0, t - np.sqrt(np.maximum(self.unsafe**2 - d_perp_sq, 0.0)))
        hit = inside | ((d_perp_sq < self.unsafe**2) & (t >= 0.0) & (entry <= length))
        order = np.flatnonzero(hit)
        return order[np.argsort(entry[order], kind="stable")].tolist()

    def visible(self, pts: np.ndarray) -> np.ndarray:
        """For points (K, 2): is the straight segment to the target free of every safety circle?"""
        tx, ty = float(self.target[0]), float(self.target[1])
        return np.array(
            [_visible(float(px), float(py), tx, ty, self.centres, self.unsafe) for px, py in pts], dtype=bool
        )

    def simulate(self, config: tuple[float, float, float], j: int, s: int, mus: np.ndarray) -> list[Segment]:
        """Elementary limit-cycle segments around obstacle j for each mu (spec 5.2); cost inf if infeasible."""
        cfg = self.cfg
        k = len(mus)
        ox, oy = (float(v) for v in self.centres[j])
        r_c = float(self.r_c[j])
        alpha = math.atan2(self.target[1] - oy, self.target[0] - ox)
        ca, sa = math.cos(alpha), math.sin(alpha)
        step = cfg.speed * cfg.dt
        start_distance = math.hypot(config[0] - ox, config[1] - oy)
        max_steps = int((start_distance + 2.0 * math.pi * r_c + 2.0) / step) + 1
        extra = int(0.5 * math.pi * r_c / step) + 1
        trace_arr, done_at, visible_at, failed, hit = _simulate(
            float(config[0]), float(config[1]), (ox, oy, r_c, ca, sa), int(s), np.asarray(mus, dtype=float),
            step, max_steps, extra, self.centres, self.unsafe, self.inner_bounds, bool(cfg.shortcuts),
            (float(self.target[0]), float(self.target[1])),
        )  # fmt: skip
        hits = [{j for j, entered in enumerate(row) if entered} for row in hit.tolist()]
        out: list[Segment] = []
        pt_y = s * r_c  # tangent point (0, +R_c) for cw, (0, -R_c) for ccw, in the obstacle frame
        for i in range(k):
            end_n = int(done_at[i]) if done_at[i] >= 0 and not failed[i] else None
            vis = int(visible_at[i]) if visible_at[i] >= 0 else None
            if end_n is None and vis is None:  # infeasible; its hits still name obstacles to try
                out.append(Segment(trace_arr[i, :1], 0.0, math.inf, config, hits[i]))
                continue
            last = end_n if end_n is not None else vis
            path = trace_arr[i, : last + 1]
            seg = Segment(
                path,
                step * last,
                math.inf,
                self._end_config(path),
                hits[i],
                vis,
                trace_arr[i, : vis + 1] if vis is not None else None,
            )
            if end_n is not None:
                ex, ey = path[-1, 0] - ox, path[-1, 1] - oy
                xp_end, yp_end = ca * ex + sa * ey, -sa * ex + ca * ey
                reached = (s == CLOCKWISE and yp_end >= 0.0) or (s == COUNTER_CLOCKWISE and yp_end <= 0.0)
                offset = math.hypot(xp_end, yp_end - pt_y)
                if reached and offset <= cfg.max_end_offset:
                    seg.cost = self._cost(path, offset)
            out.append(seg)
        return out

    def _cost(self, path: np.ndarray, offset: float) -> float:
        length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
        if self.cfg.cost == "length":
            return length
        return (
            (1 - self.cfg.k_setpoint) * length
            + self.cfg.k_setpoint * offset
            + self.cfg.k_curvature * _curvature_sq(path)
        )

    @staticmethod
    def _end_config(path: np.ndarray) -> tuple[float, float, float]:
        if len(path) < 2:
            return float(path[-1, 0]), float(path[-1, 1]), 0.0
        d = path[-1] - path[-2]
        return float(path[-1, 0]), float(path[-1, 1]), math.atan2(d[1], d[0])


def _curvature_sq(path: np.ndarray) -> float:
    """Sum of squared discrete curvature of a polyline [1/m^2]."""
    if len(path) < 3:
        return 0.0
    d = np.diff(path, axis=0)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    ds = np.maximum(np.hypot(d[1:, 0], d[1:, 1]), 1e-12)
    return float(np.sum((np.diff(heading) / ds) ** 2))


def segment_score(scene: PlanningScene, seg: Segment | None) -> float:
    """What the mu searches minimise: segment cost plus the straight distance left to the target.

    The second term is a lower bound of the rest of the path; without it a short segment that
    leaves the robot far from the target would win.
    """
    if seg is None or not math.isfinite(seg.cost):
        return math.inf
    return seg.cost + float(np.hypot(*(seg.path[-1] - scene.target)))


def teaching_mu_search(
    scene: PlanningScene,
    config: tuple[float, float, float],
    j: int,
    s: int,
    interval: tuple[float, float] = (4.0, 12.0),
    steps: int = 5,
    tolerance: float = 0.05,
) -> tuple[float, float]:
    """The teaching code's bisection over a fixed mu interval (spec 5.3), for comparison.

    Returns (mu*, score) with the score of :func:`segment_score`.
    """
    evaluated: dict[float, float] = {}

    def score(mu: float) -> float:
        if mu not in evaluated:
            evaluated[mu] = segment_score(scene, scene.simulate(config, j, s, np.array([mu]))[0])
        return evaluated[mu]

    lo, hi = interval
    previous = None
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        current = score(mid)
        if score(lo) <= score(hi):
            hi = mid
        else:
            lo = mid
        if previous is not None and abs(previous - current) < tolerance:
            break
        previous = current
    score(0.5 * (lo + hi))
    best = min(evaluated, key=evaluated.__getitem__)
    return best, evaluated[best]


def optimal_segment(
    scene: PlanningScene, config: tuple[float, float, float], j: int, s: int
) -> tuple[tuple[float, Segment] | None, list[tuple[float, Segment | None]]]:
    """Hybrid mu search (report section 4): coarse log scan, then bisection around the best.

    Returns ((mu*, segment) or None, every (mu, segment) evaluated). Segments are compared on
    cost + distance from their end to the target, so a short segment that leaves the robot far
    away does not win.
    """
    cfg = scene.cfg
    r_c2 = float(scene.r_c[j]) ** 2
    grid = _coarse_grid(*cfg.mu_rc2_range, cfg.coarse_samples) / r_c2
    evaluated = list(zip(grid.tolist(), scene.simulate(config, j, s, grid), strict=True))

    def score(seg: Segment | None) -> float:
        return segment_score(scene, seg)

    scores = [score(seg) for _, seg in evaluated]
    b = int(np.argmin(scores))
    best_mu, best_score = grid[b], scores[b]
    lo, hi = grid[max(b - 1, 0)], grid[min(b + 1, len(grid) - 1)]
    if math.isfinite(best_score):
        for _ in range(cfg.refine_steps):
            trial = np.array([math.sqrt(lo * best_mu), math.sqrt(best_mu * hi)])  # geometric midpoints
            segs = scene.simulate(config, j, s, trial)
            evaluated += list(zip(trial.tolist(), segs, strict=True))
            trial_scores = [score(seg) for seg in segs]
            k = int(np.argmin(trial_scores))
            if trial_scores[k] < best_score:
                lo, hi = (lo, best_mu) if k == 0 else (best_mu, hi)
                best_mu, best_score = float(trial[k]), trial_scores[k]
            else:
                lo, hi = float(trial[0]), float(trial[1])
    if not math.isfinite(best_score):
        return None, evaluated
    best = next(seg for mu, seg in evaluated if mu == best_mu)
    return (best_mu, best), evaluated


@functools.lru_cache(maxsize=64)
def _coarse_grid(low: float, high: float, samples: int) -> np.ndarray:
    """``np.geomspace(low, high, samples)`` [m^2], made once per range (read-only)."""
    grid = np.geomspace(low, high, samples)
    grid.flags.writeable = False
    return grid


@njit(cache=True, error_model="numpy")
def _visible(px: float, py: float, tx: float, ty: float, centres: np.ndarray, unsafe: np.ndarray) -> bool:
    """Whether the straight segment (px, py) -> target (tx, ty) keeps out of every circle ``unsafe`` [m]."""
    abx, aby = tx - px, ty - py
    denom = abx * abx + aby * aby
    denom = 1e-300 if denom < 1e-300 else denom
    for j in range(len(unsafe)):
        cx, cy = centres[j, 0], centres[j, 1]
        t = ((cx - px) * abx + (cy - py) * aby) / denom
        t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
        if not math.hypot(px + t * abx - cx, py + t * aby - cy) >= unsafe[j]:
            return False
    return True


@njit(cache=True, error_model="numpy")
def _simulate(
    x0: float,
    y0: float,
    frame: tuple[float, float, float, float, float],
    s: int,
    mus: np.ndarray,
    step: float,
    max_steps: int,
    extra: int,
    centres: np.ndarray,
    unsafe: np.ndarray,
    bounds: tuple[float, float, float, float],
    shortcuts: bool,
    target: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Run the segments of every mu from (x0, y0) [m] around the obstacle of ``frame`` (ox, oy, R_c, cos, sin of alpha).

    Each step moves every live run ``step`` [m] along the normalised limit-cycle field of
    direction ``s``. A run dies on entering a circle ``unsafe`` (its hits are recorded; a failure
    unless it had already ended), on leaving ``bounds`` (a failure unless ended), and once ended
    (crossed x' = 0) when its target is seen, or without ``shortcuts``, or ``extra`` steps on.

    Returns (trace (K, steps + 1, 2) [m], the step each run ended or -1, the step its target
    became visible or -1, whether it failed, (K, N) the circles it entered).
    """
    ox, oy, r_c, ca, sa = frame
    bx0, by0, bx1, by1 = bounds
    k, n_obs = len(mus), len(unsafe)
    trace = np.empty((k, max_steps + 1, 2))
    x, y = np.full(k, x0), np.full(k, y0)
    trace[:, 0, 0], trace[:, 0, 1] = x0, y0
    alive = np.ones(k, dtype=np.bool_)
    done_at, visible_at = np.full(k, -1, dtype=np.int64), np.full(k, -1, dtype=np.int64)
    failed, hit = np.zeros(k, dtype=np.bool_), np.zeros((k, n_obs), dtype=np.bool_)
    prev_xp = ca * (x - ox) + sa * (y - oy)
    last = 0
    for n in range(1, max_steps + 1):
        last = n
        any_alive = False
        for i in range(k):
            xs, ys = x[i] - ox, y[i] - oy
            q = r_c * r_c - xs * xs - ys * ys
            fx = s * ys + mus[i] * xs * q
            fy = -s * xs + mus[i] * ys * q
            norm = math.hypot(fx, fy)
            norm = 1e-12 if norm < 1e-12 else norm
            if alive[i]:
                x[i], y[i] = x[i] + step * fx / norm, y[i] + step * fy / norm
            trace[i, n, 0], trace[i, n, 1] = x[i], y[i]
            if alive[i]:
                entered = False
                for j in range(n_obs):
                    if math.hypot(x[i] - centres[j, 0], y[i] - centres[j, 1]) < unsafe[j]:
                        hit[i, j] = entered = True
                if entered:
                    alive[i] = False
                    failed[i] = done_at[i] < 0
            if alive[i] and (x[i] < bx0 or x[i] > bx1 or y[i] < by0 or y[i] > by1):  # too close to the edge
                failed[i] |= done_at[i] < 0
                alive[i] = False
            if shortcuts and alive[i] and visible_at[i] < 0:
                if _visible(x[i], y[i], target[0], target[1], centres, unsafe):
                    visible_at[i] = n
            xp = ca * (x[i] - ox) + sa * (y[i] - oy)
            if alive[i] and done_at[i] < 0 and prev_xp[i] <= 0.0 and xp > 0.0:
                done_at[i] = n
            prev_xp[i] = xp
            # Past its end a segment only runs on (shortcuts) until the target shows, for at most
            # a quarter circle: the visible leaf can lie just beyond the x' = 0 line.
            if done_at[i] >= 0 and (visible_at[i] >= 0 or not shortcuts or n - done_at[i] > extra):
                alive[i] = False
            any_alive |= alive[i]
        if not any_alive:
            break
    return trace[:, : last + 1], done_at, visible_at, failed, hit
