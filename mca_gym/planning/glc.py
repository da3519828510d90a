"""gLC*: the global limit-cycle planner (limit_cycle_mca.md section 5), improved as the report asks.

The teaching code's planner, with the two improvements the report proposes (its section 4).

The planner knows the map. From a configuration it builds elementary limit-cycle segments
(spec 5.2): the robot moves at the planning speed with its heading on the limit-cycle field of
one obstacle (R_c = r + R_R + M_s, ideal tracking) until it crosses the line through the obstacle
perpendicular to the obstacle-target axis (x' from <= 0 to > 0). A segment is infeasible if the
robot enters any safety circle (R_c - 0.01 m, as the teaching code), does not reach the side of
the frame it was sent to, or ends more than 2 m from its tangent point. Segments also keep the
centre M_s inside the arena: the env ends an episode when the centre leaves it, and a plan along
the very edge leaves no room for tracking errors.

The tree (spec 5.4) expands, from each node, the straight segment to the target; the obstacles it
hits become children, both directions, each with its optimal mu (spec 5.3); obstacles hit while
trying those become children too. The cheapest root-to-target sequence is chosen (spec 5.5).

Improvements:

* **Hybrid mu search** (report section 4, item 2): a coarse log-spaced scan of mu R_c^2 over a
  broad interval, then ``refine_steps`` rounds of bisection around the best value, instead of
  the teaching code's bisection inside the fixed [4, 12], which can miss the optimum.
* **Euclidean segments** (report section 4, item 1): every node also tries the straight segment
  to the target, and while a limit-cycle segment runs, the first point from which the target
  is visible (straight line free of every safety circle) yields a leaf "limit cycle until
  visible, then straight". These leaves are added to, never substituted for, the teaching
  code's nodes, so with shortcuts a plan is never longer than without.

The search is best-first on cost + straight-line distance to the target, an admissible bound,
so the first target leaf taken is the cheapest in the tree; ``max_nodes`` bounds the worst case.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass, field

import numpy as np

from mca_gym.controllers.limit_cycle import CLOCKWISE, COUNTER_CLOCKWISE
from mca_gym.scenarios import Scenario


@dataclass(frozen=True)
class GLCConfig:
    """Planner parameters (defaults from the teaching code where it has them)."""

    speed: float = 0.2
    """Planning speed [m/s] (teaching code)."""
    dt: float = 0.25
    """Integration step [s]: 5 cm per step at the planning speed (teaching code: 0.1 s)."""
    safety_margin: float = 0.14
    """M_s [m]: R_c = r + R_R + M_s (teaching code: Marge = R_R + 0.14)."""
    collision_tolerance: float = 0.01
    """A segment collides when it comes within R_c - tolerance of a centre [m] (teaching code)."""
    mu_rc2_range: tuple[float, float] = (0.25, 32.0)
    """Broad interval of mu R_c^2 for the coarse scan (dimensionless)."""
    coarse_samples: int = 8
    """Log-spaced mu values of the coarse scan."""
    refine_steps: int = 5
    """Bisection rounds around the best coarse value."""
    max_end_offset: float = 2.0
    """A segment ending farther than this from its tangent point is infeasible [m] (teaching code)."""
    shortcuts: bool = True
    """Add the report's Euclidean segments."""
    cost: str = "length"
    """``"length"`` (the teaching code's active cost) or ``"multi"`` (its commented multi-criteria cost)."""
    k_setpoint: float = 0.01
    """multi: weight of the end point's distance to the tangent point."""
    k_curvature: float = 0.0005
    """multi: weight of the summed squared curvature [m^2]."""
    max_nodes: int = 400
    """Node budget of the tree."""

    def __post_init__(self) -> None:
        if self.cost not in ("length", "multi"):
            raise ValueError(f"GLCConfig.cost must be 'length' or 'multi', got {self.cost!r}")


@dataclass(frozen=True)
class Waypoint:
    """One element of a plan: a limit cycle around an obstacle, or a straight segment."""

    kind: str
    """``"limit-cycle"`` or ``"straight"``."""
    obstacle: int | None
    """Index in ``scenario.obstacles`` (None for straight segments)."""
    direction: int
    """+1 clockwise, -1 counter-clockwise, 0 straight."""
    mu: float
    """mu of the limit cycle [1/(m^2 s)] (0 for straight segments)."""


@dataclass
class Plan:
    """Result of :func:`glc_star`."""

    waypoints: list[Waypoint]
    path: np.ndarray
    """(M, 2) sampled path [m] from start to target; empty if no plan was found."""
    length: float
    """Path length [m]; inf if no plan."""
    cost: float
    nodes_expanded: int
    planning_time: float
    """Wall-clock seconds."""
    alternatives: list[np.ndarray] = field(default_factory=list)
    """Every feasible segment explored, for drawing."""

    @property
    def feasible(self) -> bool:
        """Whether a plan reaches the target."""
        return math.isfinite(self.length)


@dataclass
class _Segment:
    path: np.ndarray
    length: float
    cost: float
    end: tuple[float, float, float]
    hits: set[int]
    visible_at: int | None = None
    """Step at which the target first became visible."""
    visible_path: np.ndarray | None = None
    """The trajectory up to that step (it may run past the segment's end)."""


@dataclass
class _Node:
    config: tuple[float, float, float]
    cost: float
    parent: int | None
    waypoint: Waypoint | None
    path: np.ndarray
    obstacles_on_branch: frozenset[int]
    is_target: bool = False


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

    def simulate(self, config: tuple[float, float, float], j: int, s: int, mus: np.ndarray) -> list[_Segment]:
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
        out: list[_Segment] = []
        pt_y = s * r_c  # tangent point (0, +R_c) for cw, (0, -R_c) for ccw, in the obstacle frame
        for i in range(k):
            end_n = int(done_at[i]) if done_at[i] >= 0 and not failed[i] else None
            vis = int(visible_at[i]) if visible_at[i] >= 0 else None
            if end_n is None and vis is None:  # infeasible; its hits still name obstacles to try
                out.append(_Segment(trace_arr[i, :1], 0.0, math.inf, config, hits[i]))
                continue
            last = end_n if end_n is not None else vis
            path = trace_arr[i, : last + 1]
            seg = _Segment(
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


def segment_score(scene: PlanningScene, seg: _Segment | None) -> float:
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
) -> tuple[tuple[float, _Segment] | None, list[tuple[float, _Segment | None]]]:
    """Hybrid mu search (report section 4): coarse log scan, then bisection around the best.

    Returns ((mu*, segment) or None, every (mu, segment) evaluated). Segments are compared on
    cost + distance from their end to the target, so a short segment that leaves the robot far
    away does not win.
    """
    cfg = scene.cfg
    r_c2 = float(scene.r_c[j]) ** 2
    grid = np.geomspace(cfg.mu_rc2_range[0], cfg.mu_rc2_range[1], cfg.coarse_samples) / r_c2
    evaluated = list(zip(grid.tolist(), scene.simulate(config, j, s, grid), strict=True))

    def score(seg: _Segment | None) -> float:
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


def glc_star(scenario: Scenario, config: GLCConfig | None = None) -> Plan:
    """Plan the cheapest limit-cycle path to the target of ``scenario`` (spec 5.4, 5.5)."""
    cfg = config or GLCConfig()
    started = time.perf_counter()
    scene = PlanningScene(scenario, cfg)
    target = scene.target
    start = (float(scenario.start[0]), float(scenario.start[1]), float(scenario.start[2]))
    nodes = [_Node(start, 0.0, None, None, np.array([start[:2]]), frozenset())]
    heap: list[tuple[float, int]] = [(float(np.hypot(*(target - start[:2]))), 0)]
    alternatives: list[np.ndarray] = []
    expanded = 0

    def push(node: _Node) -> None:
        nodes.append(node)
        remaining = 0.0 if node.is_target else float(np.hypot(*(target - node.config[:2])))
        heapq.heappush(heap, (node.cost + remaining, len(nodes) - 1))

    while heap and expanded < cfg.max_nodes:
        _, index = heapq.heappop(heap)
        node = nodes[index]
        if node.is_target:
            return _plan(nodes, index, expanded, time.perf_counter() - started, alternatives)
        expanded += 1
        here = np.array(node.config[:2])
        blocking = scene.hits(here, target)
        if not blocking:  # the straight segment to the target is free: nothing is shorter
            straight = Waypoint("straight", None, 0, 0.0)
            push(
                _Node(
                    node.config,
                    node.cost + float(np.hypot(*(target - here))),
                    index,
                    straight,
                    np.stack([here, target]),
                    node.obstacles_on_branch,
                    True,
                )
            )
            continue
        # the first obstacle in the way that this branch has not avoided yet (spec 5.4)
        candidates, handled = [j for j in blocking if j not in node.obstacles_on_branch][:1], set()
        while candidates:
            j = candidates.pop(0)
            if j in handled or j in node.obstacles_on_branch:
                continue
            handled.add(j)
            for s in (CLOCKWISE, COUNTER_CLOCKWISE):
                best, evaluated = optimal_segment(scene, node.config, j, s)
                for _, seg in evaluated:  # obstacles hit by any try become children too (spec 5.4)
                    candidates += [k for k in seg.hits if k not in handled]
                if cfg.shortcuts:
                    _push_visible_leaf(push, node, index, j, s, evaluated, target)
                if best is not None:
                    mu, seg = best
                    alternatives.append(seg.path)
                    waypoint = Waypoint("limit-cycle", j, s, mu)
                    push(
                        _Node(seg.end, node.cost + seg.cost, index, waypoint, seg.path, node.obstacles_on_branch | {j})
                    )
    return Plan([], np.empty((0, 2)), math.inf, math.inf, expanded, time.perf_counter() - started, alternatives)


def _push_visible_leaf(push, node: _Node, index: int, j: int, s: int, evaluated, target: np.ndarray) -> None:
    """Report's Euclidean segment: limit cycle until the target is visible, then straight."""
    best = None
    for mu, seg in evaluated:
        if seg.visible_path is None:
            continue
        part = seg.visible_path
        length = float(np.sum(np.hypot(*np.diff(part, axis=0).T))) + float(np.hypot(*(target - part[-1])))
        if best is None or length < best[0]:
            best = (length, mu, part)
    if best is None:
        return
    length, mu, part = best
    # the leaf holds the limit-cycle part; its straight completion is appended by _plan
    leaf = _Node(
        (float(part[-1, 0]), float(part[-1, 1]), 0.0),
        node.cost + length,
        index,
        Waypoint("limit-cycle", j, s, mu),
        np.concatenate([part, target[None]]),
        node.obstacles_on_branch | {j},
        True,
    )
    push(leaf)


def _plan(nodes: list[_Node], index: int, expanded: int, elapsed: float, alternatives: list[np.ndarray]) -> Plan:
    chain = []
    while index is not None:
        chain.append(nodes[index])
        index = nodes[index].parent
    chain.reverse()
    waypoints = [n.waypoint for n in chain[1:] if n.waypoint is not None]
    leaf = chain[-1]
    if leaf.waypoint is not None and leaf.waypoint.kind == "limit-cycle":
        waypoints.append(Waypoint("straight", None, 0, 0.0))  # the visible-leaf's completion
    path = np.concatenate([chain[0].path] + [n.path[1:] for n in chain[1:]])
    length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
    return Plan(waypoints, path, length, leaf.cost, expanded, elapsed, alternatives)
