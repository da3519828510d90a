"""Elementary limit-cycle segments of gLC* and the searches over mu (limit_cycle_mca.md 5.2-5.3).

A segment starts from a configuration and follows the limit-cycle field of one obstacle with
ideal heading tracking at the planning speed, until it crosses the obstacle's x' = 0 line. Many
mu values are simulated at once, vectorised over mu.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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
        if not len(self.unsafe):
            return np.ones(len(pts), dtype=bool)
        ab = self.target - pts  # (K, 2)
        denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
        rel = self.centres[None, :, :] - pts[:, None, :]  # (K, N, 2)
        t = np.clip(np.einsum("knj,kj->kn", rel, ab) / denom[:, None], 0.0, 1.0)
        nearest = pts[:, None, :] + t[..., None] * ab[:, None, :]
        gap = np.hypot(nearest[..., 0] - self.centres[None, :, 0], nearest[..., 1] - self.centres[None, :, 1])
        return np.all(gap >= self.unsafe[None, :], axis=1)

    def simulate(self, config: tuple[float, float, float], j: int, s: int, mus: np.ndarray) -> list[Segment]:
        """Elementary limit-cycle segments around obstacle j for each mu (spec 5.2); cost inf if infeasible."""
        cfg = self.cfg
        k = len(mus)
        ox, oy = self.centres[j]
        r_c = float(self.r_c[j])
        alpha = math.atan2(self.target[1] - oy, self.target[0] - ox)
        ca, sa = math.cos(alpha), math.sin(alpha)
        step = cfg.speed * cfg.dt
        start_distance = math.hypot(config[0] - ox, config[1] - oy)
        max_steps = int((start_distance + 2.0 * math.pi * r_c + 2.0) / step) + 1
        extra = int(0.5 * math.pi * r_c / step) + 1
        x = np.full(k, config[0])
        y = np.full(k, config[1])
        trace = [np.stack([x, y], axis=1)]
        alive = np.ones(k, dtype=bool)
        done_at = np.full(k, -1)
        visible_at = np.full(k, -1)
        hits: list[set[int]] = [set() for _ in range(k)]
        failed = np.zeros(k, dtype=bool)
        prev_xp = ca * (x - ox) + sa * (y - oy)
        for n in range(1, max_steps + 1):
            xs, ys = x - ox, y - oy
            q = r_c * r_c - xs * xs - ys * ys
            fx = s * ys + mus * xs * q
            fy = -s * xs + mus * ys * q
            norm = np.maximum(np.hypot(fx, fy), 1e-12)
            x = np.where(alive, x + step * fx / norm, x)
            y = np.where(alive, y + step * fy / norm, y)
            pts = np.stack([x, y], axis=1)
            trace.append(pts)
            if len(self.unsafe):
                d = np.hypot(x[:, None] - self.centres[None, :, 0], y[:, None] - self.centres[None, :, 1])
                inside = (d < self.unsafe[None, :]) & alive[:, None]
                for i in np.flatnonzero(inside.any(axis=1)):
                    hits[i].update(np.flatnonzero(inside[i]).tolist())
                    alive[i] = False
                    failed[i] = done_at[i] < 0
            x0, y0, x1, y1 = self.inner_bounds
            outside = alive & ((x < x0) | (x > x1) | (y < y0) | (y > y1))  # too close to the arena's edge
            failed |= outside & (done_at < 0)
            alive &= ~outside
            if cfg.shortcuts:
                look = alive & (visible_at < 0)
                if look.any():
                    seen = np.zeros(k, dtype=bool)
                    seen[look] = self.visible(pts[look])
                    visible_at[seen] = n
            xp = ca * (x - ox) + sa * (y - oy)
            crossed = alive & (done_at < 0) & (prev_xp <= 0.0) & (xp > 0.0)
            done_at[crossed] = n
            prev_xp = xp
            # Past its end a segment only runs on (shortcuts) until the target shows, for at most
            # a quarter circle: the visible leaf can lie just beyond the x' = 0 line.
            over = (done_at >= 0) & ((visible_at >= 0) | (not cfg.shortcuts) | (n - done_at > extra))
            alive &= ~over
            if not alive.any():
                break
        trace_arr = np.stack(trace, axis=1)  # (K, steps + 1, 2)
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
    grid = np.geomspace(cfg.mu_rc2_range[0], cfg.mu_rc2_range[1], cfg.coarse_samples) / r_c2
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
