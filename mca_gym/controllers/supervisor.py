"""The supervisor of the Multi-Controller Architecture: which controller acts, around which obstacle.

Works in any fixed frame (the expert uses its odometry frame). Each rule names its source in
``limit_cycle_mca.md``; where the project departs from it, the docstring says why.

1. **Memory of obstacles.** Obstacles are static, so every one ever observed is kept (matched by
   radius and position); clusters and the conflict rule need the neighbours that left the
   sensor's k nearest slots.
2. **Obstruction** (spec 4.1 proposal, with R_c for the line test): obstacle j obstructs iff the
   robot is inside its influence circle (D_j <= R_I) and the straight segment robot -> goal
   enters its limit-cycle disc (0 < t_j < |T - R| and d_perp,j < R_c). R_c rather than the
   spec's R_I in the line test: the robot only leaves the straight line when holding it would
   bring it inside the safety circle, which keeps paths short.
3. **Which obstacle** (spec 4.2, with anticipation): (a) if the next ``lookahead`` metres along
   the current heading intrude into the safety (R_c) disc of obstacles inside their influence
   circle, the deepest intrusion is avoided: this is how the robot hands over from one circle
   to the next at a cluster's concave corner before it is inside the next one, and how it
   reacts to an obstacle its orbit swings toward; (b) otherwise, among the obstructing ones and the active one, the
   smallest D_j - R_c,j (nearest safety circle; spec: closest). The active one is kept unless
   another is 2 cm nearer (hysteresis).
4. **Direction** (spec 4.3, 4.5): decided once per *cluster* (obstacles whose R_c circles overlap,
   taken transitively: the robot cannot pass between them) and kept while the robot stays in
   the cluster's influence: the conflict rule (same direction between overlapping circles) made
   transitive. Which side: ``direction_rule="shortest-side"`` (default) takes the side on which
   the shortest path among everything sensed so far passes the obstacle; for one isolated
   obstacle this is Adouane's sign(y'), and in clutter it sees the dead ends (walls, pockets)
   that a local sign cannot, which is where the report says the reactive paths fail.
   ``"visible-extent"`` is the purely local alternative: the side where the cluster extends less
   from the goal line seen from the robot (sign(y') for one circle); it is also the fallback
   when the sensed map shows no way through.
5. **Phases** (spec 3.5): approach with R_c while x' <= 0; once past (x' > 0) R_c grows at
   ``escape_rate``, but not while another safety disc is within ``lookahead``: there a growing
   circle pushes the robot into its neighbours' discs (the pockets of a cluster), and rule 6
   leaves the envelope without it.
6. **Leaving** (spec 4.4 item 4, made explicit): the avoided cluster is left as soon as the goal
   direction enters none of its members' discs (t <= 0 or d_perp >= R_c for each), i.e. at the
   tangent point where a taut string would leave the cluster's envelope, or when the robot is
   beyond R_I + h of the active member (spec 4.5 hysteresis). Until then the active member
   changes only by rule 3a, so the robot follows the envelope forward and never jumps back to a
   member it has passed (the oscillation in a concave corner that a per-obstacle exit causes).
   Candidates are re-evaluated in the same step, so the next cluster takes over without a blip
   through attraction.
7. **Blocked side** (spec 4.5, dead ends): returns of the range sensor that no known circle
   explains (the arena walls, or obstacles outside the observed slots) are remembered as
   points. If, while avoiding, the heading would come within M_s of such a point within
   ``lookahead``, the orbit on this side is blocked: the cluster's direction is flipped, once.
   M_s, not R_R + M_s: the arena ends where the robot *centre* leaves it.
   These are Kim & Kim's virtual obstacles, used only to pick the side.
8. **Stuck** (spec 4.5): if avoidance makes no progress toward the goal (``stuck_progress``) for
   ``stuck_time``, the current cluster's direction is flipped, once.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mca_gym import validation as check
from mca_gym.controllers.attraction import AttractionConfig, lyapunov_attraction_command
from mca_gym.controllers.direction import extent_side, shortest_side
from mca_gym.controllers.limit_cycle import (
    CLOCKWISE,
    COUNTER_CLOCKWISE,
    LimitCycleConfig,
    circle_radii,
    limit_cycle_command,
    obstacle_frame,
)
from mca_gym.controllers.mode import Mode
from mca_gym.disjoint_sets import DisjointSets
from mca_gym.robot import Pose

_MODE_OF_DIRECTION = {CLOCKWISE: Mode.AVOID_CW, COUNTER_CLOCKWISE: Mode.AVOID_CCW}


@dataclass(frozen=True)
class SupervisorConfig:
    """Parameters of the MCA supervisor and its controllers."""

    attraction: AttractionConfig = field(default_factory=AttractionConfig)
    limit_cycle: LimitCycleConfig = field(default_factory=LimitCycleConfig)
    exit_hysteresis: float = 0.1
    """h [m]: an active obstacle is dropped beyond R_I + h (spec 4.5)."""
    switch_hysteresis: float = 0.02
    """Another obstacle replaces the active one only if its safety circle is this much nearer [m]."""
    stuck_time: float = 10.0
    """Avoidance without progress for this long flips the direction once [s]."""
    stuck_progress: float = 0.25
    """Progress toward the goal that resets the stuck timer [m]."""
    lookahead: float = 0.3
    """Distance along the heading [m] checked for intrusion into safety discs (rules 3a, 7)."""
    direction_rule: str = "shortest-side"
    """Rule 4: ``"shortest-side"`` or ``"visible-extent"`` (the purely local rule)."""
    match_tolerance: float = 0.05
    """An observed obstacle within this distance [m] and radius of a remembered one is the same."""

    def __post_init__(self) -> None:
        distances = ("exit_hysteresis", "switch_hysteresis", "stuck_progress", "lookahead", "match_tolerance")
        check.fields(self, {**dict.fromkeys(distances, check.NON_NEGATIVE), "stuck_time": check.SCALE})
        if self.direction_rule not in ("shortest-side", "visible-extent"):
            raise ValueError(
                "SupervisorConfig.direction_rule must be 'shortest-side' or 'visible-extent', "
                f"got {self.direction_rule!r}"
            )


@dataclass
class SupervisorMemory:
    """Per-episode memory of the supervisor."""

    obstacles: list[tuple[float, float, float]] = field(default_factory=list)
    """Every obstacle observed so far (x, y, r) [m] in the supervisor's frame."""
    blocked_points: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    """Unexplained range returns (x, y) [m] (rule 7), one per 10 cm cell."""
    _blocked_cells: set[int] = field(default_factory=set)
    active: int | None = None
    """Index in ``obstacles`` of the avoided obstacle, None in attraction."""
    r_c: float = 0.0
    """Current limit-cycle radius of the active obstacle [m] (grows in the escape phase)."""
    cluster_direction: dict[int, int] = field(default_factory=dict)
    """Direction s decided for each obstacle's cluster."""
    flipped: set[int] = field(default_factory=set)
    """Obstacles whose cluster direction was already flipped (rules 7, 8: once per cluster)."""
    best_distance: float = math.inf
    """Smallest goal distance so far [m]."""
    stalled_for: float = 0.0
    """Time in avoidance since the last progress [s]."""
    mode: Mode = Mode.ATTRACTION
    lyapunov: float = 0.0
    _geometry: tuple[int, float, list[tuple[float, float]], list[list[int]]] | None = None
    """(obstacle count, robot radius, (R_c, R_I) per obstacle, clusters): derived from ``obstacles``,
    which only grows, so it is recomputed only when an obstacle is added."""

    _array: np.ndarray | None = None

    @property
    def obstacle_array(self) -> np.ndarray:
        """``obstacles`` as an (N, 3) array [m] (rebuilt only when an obstacle is added)."""
        if self._array is None or len(self._array) != len(self.obstacles):
            self._array = np.array(self.obstacles, dtype=float).reshape(-1, 3)
        return self._array


def remember_obstacles(memory: SupervisorMemory, seen: list[tuple[float, float, float]], tolerance: float) -> None:
    """Add observed obstacles (x, y, r) not yet in memory (rule 1); forget range returns they explain."""
    for x, y, r in seen:
        if not any(abs(r - mr) < 1e-3 and math.hypot(x - mx, y - my) < tolerance for mx, my, mr in memory.obstacles):
            memory.obstacles.append((x, y, r))
            if len(memory.blocked_points):
                pts = memory.blocked_points
                memory.blocked_points = pts[np.abs(np.hypot(pts[:, 0] - x, pts[:, 1] - y) - r) > 0.02]


BLOCKED_CELL = 0.1
"""Grid cell [m] on which the unexplained range returns are deduplicated (rule 7)."""


def cell_keys(points: np.ndarray) -> np.ndarray:
    """One integer per ``BLOCKED_CELL`` grid cell of each point (..., 2) [m]: cheap set lookups."""
    cells = np.floor(points / BLOCKED_CELL).astype(np.int64)
    return cells[..., 0] * 1_000_003 + cells[..., 1]


def remember_blocked_points(memory: SupervisorMemory, points: np.ndarray, keys: list[int] | None = None) -> None:
    """Add unexplained range returns (N, 2) [m], one per grid cell (rule 7); ``keys``: their ``cell_keys``."""
    if not len(points):
        return
    seen, fresh = memory._blocked_cells, []
    for index, key in enumerate(cell_keys(points).tolist() if keys is None else keys):
        if key not in seen:
            seen.add(key)
            fresh.append(index)
    if fresh:
        memory.blocked_points = np.concatenate([memory.blocked_points, points[fresh]])


def supervise(
    pose: Pose,
    goal: tuple[float, float],
    robot_radius: float,
    memory: SupervisorMemory,
    dt: float,
    v_max: float,
    w_max: float,
    cfg: SupervisorConfig,
    attract: Callable[[Pose, tuple[float, float]], tuple[float, float, float]] | None = None,
) -> tuple[float, float]:
    """One MCA control step: update ``memory`` (mode, active obstacle, ...) and return (v, w).

    ``attract(pose, goal) -> (v, w, V)`` is the attraction controller; by default the Lyapunov
    law with ``cfg.attraction`` (the PID variant passes its own).
    """
    x, y, _ = pose
    lc = cfg.limit_cycle
    obstacles = memory.obstacles
    radii, clusters = _geometry(memory, robot_radius, lc)
    gx, gy = goal
    goal_distance = math.hypot(gx - x, gy - y)
    ux, uy = ((gx - x) / goal_distance, (gy - y) / goal_distance) if goal_distance > 0 else (1.0, 0.0)

    def line_test(j: int) -> tuple[bool, float]:
        """(goal segment enters R_c disc of j, distance from the robot to j's centre)."""
        ox, oy, _ = obstacles[j]
        rx, ry = ox - x, oy - y
        t = rx * ux + ry * uy
        d_perp = abs(rx * uy - ry * ux)
        return (0.0 < t < goal_distance and d_perp < radii[j][0]), math.hypot(rx, ry)

    tests = [line_test(j) for j in range(len(obstacles))]
    active = memory.active
    if active is not None:  # rule 6: leave the cluster at its tangent point, or beyond R_I + h
        cluster_obstructs = any(tests[j][0] for j in clusters[active])
        if not cluster_obstructs or tests[active][1] > radii[active][1] + cfg.exit_hysteresis:
            active = None

    # rule 3a: the next ``lookahead`` metres along the heading would intrude into a safety disc
    c, s = math.cos(pose[2]), math.sin(pose[2])
    depth = {}
    for j, (_, dist) in enumerate(tests):
        if dist <= radii[j][1]:
            d = heading_intrusion(obstacles[j][0] - x, obstacles[j][1] - y, c, s, radii[j][0], cfg.lookahead)
            if d > 0.0:
                depth[j] = d
    if depth:
        chosen = max(depth, key=depth.__getitem__)
        if memory.active in depth and depth[memory.active] >= depth[chosen] - cfg.switch_hysteresis:
            chosen = memory.active
    elif active is not None:  # inside a cluster, members take over only through rule 3a
        chosen = active
    else:  # rule 3b: the goal line is obstructed
        candidates = [j for j, (enters, dist) in enumerate(tests) if enters and dist <= radii[j][1]]
        gap = {j: tests[j][1] - radii[j][0] for j in candidates}
        chosen = min(candidates, key=gap.__getitem__) if candidates else None

    _forget_left_clusters(memory, tests, radii, clusters, cfg.exit_hysteresis)
    if chosen is None:
        memory.active = None
        memory.stalled_for = 0.0
        if attract is None:
            v, w, memory.lyapunov = lyapunov_attraction_command(pose, goal, v_max, w_max, cfg.attraction)
        else:
            v, w, memory.lyapunov = attract(pose, goal)
        memory.mode = Mode.ATTRACTION
        memory.best_distance = min(memory.best_distance, goal_distance)
        return v, w

    if chosen != memory.active:
        memory.r_c = radii[chosen][0]
    memory.active = chosen
    members = clusters[chosen]
    decided = [memory.cluster_direction[j] for j in members if j in memory.cluster_direction]
    if decided:  # rule 4: a cluster keeps its direction when it grows by newly seen members
        for j in members:
            memory.cluster_direction.setdefault(j, decided[0])
    else:
        s = None
        if cfg.direction_rule == "shortest-side":
            s = shortest_side((x, y), goal, chosen, obstacles, radii, memory.blocked_points, lc.safety_margin)
        if s is None:
            s = extent_side((x, y), goal, [obstacles[j] for j in members], [radii[j][0] for j in members])
        for j in members:
            memory.cluster_direction[j] = s
    _stuck_rule(memory, goal_distance, dt, clusters[chosen], cfg)

    if _side_blocked(memory.blocked_points, pose, lc.safety_margin, cfg.lookahead):
        if _flip_once(memory, clusters[chosen]):  # rule 7
            memory.r_c = radii[chosen][0]

    ox, oy, _ = obstacles[chosen]
    x_prime, _ = obstacle_frame((x, y), (ox, oy), goal)
    crowded = any(tests[j][1] - radii[j][0] < cfg.lookahead for j in range(len(obstacles)) if j != chosen)
    if x_prime > 0.0 and not crowded:  # rule 5: escape phase, unless another safety disc is near
        memory.r_c += lc.escape_rate * dt
    s = memory.cluster_direction[chosen]
    v, w, memory.lyapunov = limit_cycle_command(pose, (ox, oy), memory.r_c, s, v_max, w_max, lc)
    memory.mode = _MODE_OF_DIRECTION[s]
    return v, w


def _side_blocked(points: np.ndarray, pose: Pose, clearance: float, lookahead: float) -> bool:
    """Rule 7: would the heading come within ``clearance`` of an unexplained return within ``lookahead``?"""
    if not len(points):
        return False
    x, y, theta = pose
    rel = points - (x, y)
    t = rel[:, 0] * math.cos(theta) + rel[:, 1] * math.sin(theta)
    d_perp_sq = np.einsum("ij,ij->i", rel, rel) - t * t
    near = (t > 0.0) & (d_perp_sq < clearance * clearance)
    if not near.any():
        return False
    return bool(np.min(t[near] - np.sqrt(clearance * clearance - d_perp_sq[near])) <= lookahead)


def heading_intrusion(rx: float, ry: float, c: float, s: float, r_c: float, lookahead: float) -> float:
    """Intrusion [m] of the next ``lookahead`` metres of heading (c, s) into a disc.

    The disc has radius r_c and centre (rx, ry) relative to the robot; the intrusion is r_c
    minus the closest approach (negative: no intrusion).
    """
    t = min(max(rx * c + ry * s, 0.0), lookahead)
    return r_c - math.hypot(rx - t * c, ry - t * s)


def _geometry(
    memory: SupervisorMemory, robot_radius: float, lc: LimitCycleConfig
) -> tuple[list[tuple[float, float]], list[list[int]]]:
    """(R_c, R_I) per remembered obstacle and its cluster, cached until an obstacle is added."""
    cached = memory._geometry
    if cached is None or cached[0] != len(memory.obstacles) or cached[1] != robot_radius:
        radii = [circle_radii(r, robot_radius, lc) for _, _, r in memory.obstacles]
        cached = memory._geometry = (len(memory.obstacles), robot_radius, radii, _clusters(memory.obstacles, radii))
    return cached[2], cached[3]


def _clusters(obstacles: list[tuple[float, float, float]], radii: list[tuple[float, float]]) -> list[list[int]]:
    """For each obstacle, the members of its cluster: transitively overlapping R_c circles."""
    n = len(obstacles)
    sets = DisjointSets(n)
    for i in range(n):
        for j in range(i + 1, n):
            (xi, yi, _), (xj, yj, _) = obstacles[i], obstacles[j]
            if math.hypot(xi - xj, yi - yj) < radii[i][0] + radii[j][0]:
                sets.join(i, j)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(sets.root(i), []).append(i)
    return [groups[sets.root(i)] for i in range(n)]


def _forget_left_clusters(memory: SupervisorMemory, tests, radii, clusters, hysteresis: float) -> None:
    """Drop a cluster's direction once the robot is outside the influence of all its members."""
    for j in list(memory.cluster_direction):
        if j == memory.active:
            continue
        if all(tests[k][1] > radii[k][1] + hysteresis for k in clusters[j]):
            memory.cluster_direction.pop(j, None)


def _stuck_rule(
    memory: SupervisorMemory, goal_distance: float, dt: float, cluster: list[int], cfg: SupervisorConfig
) -> None:
    """Rule 7: flip the cluster's direction once after ``stuck_time`` without progress."""
    if goal_distance < memory.best_distance - cfg.stuck_progress:
        memory.best_distance = goal_distance
        memory.stalled_for = 0.0
        return
    memory.stalled_for += dt
    if memory.stalled_for >= cfg.stuck_time:
        _flip_once(memory, cluster)
        memory.stalled_for = 0.0


def _flip_once(memory: SupervisorMemory, cluster: list[int]) -> bool:
    """Reverse a cluster's direction unless it was reversed before; returns whether it was."""
    if memory.flipped.intersection(cluster):
        return False
    for j in cluster:
        memory.cluster_direction[j] = -memory.cluster_direction.get(j, CLOCKWISE)
        memory.flipped.add(j)
    return True
