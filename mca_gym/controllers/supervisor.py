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
   when the sensed map shows no way through. ``hold_direction=False`` (an ablation, the policy
   ``expert-afresh``) forgets every decided direction before each step, so the side is decided
   afresh from what is sensed then (and the single flips of rules 7-8 last one step).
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
   ``stuck_time``, the current cluster's direction is flipped, once. ``stuck_time=None`` (an
   ablation, the policy ``expert-no-stuck-flip``) never flips for lack of progress.

The rules are compiled (numba) and act on one world's row of an
:class:`mca_gym.controllers.memory.MemoryArrays`; :class:`mca_gym.controllers.mca.MCA` runs them for
any number of worlds. :func:`choose` runs rules 1-6 and decides a new cluster's direction itself
unless that takes the shortest-path query (``direction_rule="shortest-side"``), which runs in
Python between :func:`choose` and :func:`avoid`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

from mca_gym import validation as check
from mca_gym.controllers.attraction import AttractionConfig, lyapunov_attraction_law, pid_attraction_law, pid_gains
from mca_gym.controllers.direction import extent_direction
from mca_gym.controllers.limit_cycle import (
    CLOCKWISE,
    LimitCycleConfig,
    cycle_gains,
    frame_coordinates,
    limit_cycle_law,
    radii_of,
)
from mca_gym.controllers.memory import MemoryArrays
from mca_gym.controllers.mode import Mode
from mca_gym.disjoint_sets import join, root

_jit = njit(cache=True, error_model="numpy")

ATTRACTION, AVOID_CW, AVOID_CCW = int(Mode.ATTRACTION), int(Mode.AVOID_CW), int(Mode.AVOID_CCW)
PENDING = -2
"""What :func:`choose` returns when the new cluster's direction awaits the shortest-path query."""


@dataclass(frozen=True)
class SupervisorConfig:
    """Parameters of the MCA supervisor and its controllers."""

    attraction: AttractionConfig = field(default_factory=AttractionConfig)
    limit_cycle: LimitCycleConfig = field(default_factory=LimitCycleConfig)
    exit_hysteresis: float = 0.1
    """h [m]: an active obstacle is dropped beyond R_I + h (spec 4.5)."""
    switch_hysteresis: float = 0.02
    """Another obstacle replaces the active one only if its safety circle is this much nearer [m]."""
    stuck_time: float | None = 10.0
    """Avoidance without progress for this long flips the direction once [s] (rule 8); None: never."""
    stuck_progress: float = 0.25
    """Progress toward the goal that resets the stuck timer [m]."""
    lookahead: float = 0.3
    """Distance along the heading [m] checked for intrusion into safety discs (rules 3a, 7)."""
    direction_rule: str = "shortest-side"
    """Rule 4: ``"shortest-side"`` or ``"visible-extent"`` (the purely local rule)."""
    match_tolerance: float = 0.05
    """An observed obstacle within this distance [m] and radius of a remembered one is the same."""
    hold_direction: bool = True
    """Rule 4: keep a cluster's direction once decided (the spec); False decides it afresh every step."""

    def __post_init__(self) -> None:
        distances = ("exit_hysteresis", "switch_hysteresis", "stuck_progress", "lookahead", "match_tolerance")
        check.fields(self, {**dict.fromkeys(distances, check.NON_NEGATIVE), "stuck_time": check.SCALE})
        if self.direction_rule not in ("shortest-side", "visible-extent"):
            raise ValueError(
                "SupervisorConfig.direction_rule must be 'shortest-side' or 'visible-extent', "
                f"got {self.direction_rule!r}"
            )


class Rules(NamedTuple):
    """The supervisor's parameters as the compiled rules take them (:func:`rules_for`)."""

    dt: float
    """Control step [s]."""
    v_max: float
    """[m/s]"""
    w_max: float
    """[rad/s]"""
    pid: bool
    """Attraction by the PID variant (else the Lyapunov law)."""
    attraction: tuple[float, float, float]
    """l1, l2, eps of ``AttractionConfig``."""
    pid_gains: tuple[float, float, float, float, float, float]
    """``attraction.pid_gains``."""
    cycle: tuple[float, float, float]
    """``limit_cycle.cycle_gains``."""
    safety_margin: float
    influence_margin: float
    escape_rate: float
    exit_hysteresis: float
    switch_hysteresis: float
    stuck_time: float
    """[s]; infinite when rule 8 is off."""
    stuck_progress: float
    lookahead: float
    match_tolerance: float
    shortest_side: bool
    """Rule 4 by the shortest-path query (else the visible extent)."""


def rules_for(cfg: SupervisorConfig, dt: float, v_max: float, w_max: float, pid: bool) -> Rules:
    """The compiled rules' parameters for ``cfg``, a control step dt [s] and the speed limits."""
    a, lc = cfg.attraction, cfg.limit_cycle
    stuck_time = math.inf if cfg.stuck_time is None else cfg.stuck_time
    return Rules(
        float(dt), float(v_max), float(w_max), bool(pid), (a.l1, a.l2, a.eps), pid_gains(a), cycle_gains(lc),
        lc.safety_margin, lc.influence_margin, lc.escape_rate, cfg.exit_hysteresis, cfg.switch_hysteresis,
        stuck_time, cfg.stuck_progress, cfg.lookahead, cfg.match_tolerance, cfg.direction_rule == "shortest-side",
    )  # fmt: skip


@_jit
def _geometry(m: MemoryArrays, i: int, robot_radius: float, rules: Rules) -> None:
    """(R_c, R_I) of each remembered obstacle (spec 3.4) and the clusters; recomputed only when an obstacle is added."""
    n = m.count[i]
    if m.geometry[i] == n and m.geometry_radius[i] == robot_radius:
        return
    for j in range(n):
        m.radii[i, j, 0], m.radii[i, j, 1] = radii_of(
            m.obstacles[i, j, 2], robot_radius, rules.safety_margin, rules.influence_margin
        )
    parent = np.arange(n)
    for a in range(n):
        for b in range(a + 1, n):
            gap = math.hypot(m.obstacles[i, a, 0] - m.obstacles[i, b, 0], m.obstacles[i, a, 1] - m.obstacles[i, b, 1])
            if gap < m.radii[i, a, 0] + m.radii[i, b, 0]:
                join(parent, a, b)
    for a in range(n):
        m.cluster[i, a] = root(parent, a)
    m.geometry[i], m.geometry_radius[i] = n, robot_radius


@_jit
def heading_intrusion(rx: float, ry: float, c: float, s: float, r_c: float, lookahead: float) -> float:
    """Intrusion [m] of the next ``lookahead`` metres of heading (c, s) into a disc.

    The disc has radius r_c and centre (rx, ry) relative to the robot; the intrusion is r_c
    minus the closest approach (negative: no intrusion).
    """
    t = min(max(rx * c + ry * s, 0.0), lookahead)
    return r_c - math.hypot(rx - t * c, ry - t * s)


@_jit
def any_heading_intrusion(
    x: float, y: float, c: float, s: float, obstacles: np.ndarray, margin: float, lookahead: float
) -> bool:
    """Whether the next ``lookahead`` metres of heading (c, s) from (x, y) [m] enter a disc of ``obstacles``.

    ``obstacles``: (M, 3) x, y, r [m], each disc grown by ``margin`` [m]; :func:`heading_intrusion`
    of each in turn, the first positive one ends the search.
    """
    for i in range(len(obstacles)):
        ox, oy, r = obstacles[i, 0], obstacles[i, 1], obstacles[i, 2]
        if heading_intrusion(ox - x, oy - y, c, s, r + margin, lookahead) > 0.0:
            return True
    return False


@_jit
def _attract(m: MemoryArrays, i: int, gx: float, gy: float, rules: Rules) -> tuple[float, float]:
    """The attraction command toward (gx, gy) [m]; records V1."""
    x, y, theta = m.pose[i, 0], m.pose[i, 1], m.pose[i, 2]
    if rules.pid:
        v_max, w_max = rules.v_max, rules.w_max
        v, w, m.lyapunov[i] = pid_attraction_law(x, y, theta, gx, gy, m.pid[i], rules.dt, v_max, w_max, rules.pid_gains)
    else:
        l1, l2, eps = rules.attraction
        v, w, m.lyapunov[i] = lyapunov_attraction_law(x, y, theta, gx, gy, rules.v_max, rules.w_max, l1, l2, eps)
    return v, w


@_jit
def choose(
    m: MemoryArrays,
    i: int,
    gx: float,
    gy: float,
    robot_radius: float,
    rules: Rules,
    enters: np.ndarray,
    dist: np.ndarray,
) -> tuple[int, float, float]:
    """Rules 2-6 in world i toward the goal (gx, gy) [m]: which obstacle is avoided, and in attraction the command.

    Returns (chosen obstacle, v, w): -1 and the attraction command; the obstacle, its cluster's
    direction settled, and (0, 0) (:func:`avoid` gives the command); or ``PENDING`` (the new
    cluster's direction awaits :func:`mca_gym.controllers.direction.shortest_side`, then
    :func:`settle` and :func:`avoid`). ``enters``, ``dist``: scratch rows of at least M entries.
    """
    _geometry(m, i, robot_radius, rules)
    n, x, y, theta = m.count[i], m.pose[i, 0], m.pose[i, 1], m.pose[i, 2]
    radii, cluster, direction = m.radii[i], m.cluster[i], m.direction[i]
    goal_distance = math.hypot(gx - x, gy - y)
    ux, uy = ((gx - x) / goal_distance, (gy - y) / goal_distance) if goal_distance > 0 else (1.0, 0.0)
    for j in range(n):  # rule 2: the goal segment enters the R_c disc of j
        rx, ry = m.obstacles[i, j, 0] - x, m.obstacles[i, j, 1] - y
        t = rx * ux + ry * uy
        d_perp = abs(rx * uy - ry * ux)
        enters[j] = 0.0 < t < goal_distance and d_perp < radii[j, 0]
        dist[j] = math.hypot(rx, ry)
    previous = m.active[i]
    active = previous
    if active >= 0:  # rule 6: leave the cluster at its tangent point, or beyond R_I + h
        obstructs = False
        for j in range(n):
            obstructs |= cluster[j] == cluster[active] and enters[j]
        if not obstructs or dist[active] > radii[active, 1] + rules.exit_hysteresis:
            active = -1

    # rule 3a: the next ``lookahead`` metres along the heading would intrude into a safety disc
    c, s = math.cos(theta), math.sin(theta)
    chosen, deepest, previous_depth = -1, 0.0, -math.inf
    for j in range(n):
        if dist[j] <= radii[j, 1]:
            rx, ry = m.obstacles[i, j, 0] - x, m.obstacles[i, j, 1] - y
            d = heading_intrusion(rx, ry, c, s, radii[j, 0], rules.lookahead)
            if d > 0.0:
                if chosen < 0 or d > deepest:
                    chosen, deepest = j, d
                if j == previous:
                    previous_depth = d
    if chosen >= 0:
        if previous >= 0 and previous_depth >= deepest - rules.switch_hysteresis:
            chosen = previous
    elif active >= 0:  # inside a cluster, members take over only through rule 3a
        chosen = active
    else:  # rule 3b: the goal line is obstructed; the nearest safety circle
        nearest = 0.0
        for j in range(n):
            if enters[j] and dist[j] <= radii[j, 1] and (chosen < 0 or dist[j] - radii[j, 0] < nearest):
                chosen, nearest = j, dist[j] - radii[j, 0]

    for j in range(n):  # a cluster's direction is dropped once the robot is outside all its members' influence
        if direction[j] != 0 and j != previous:
            outside = True
            for k in range(n):
                if cluster[k] == cluster[j] and not dist[k] > radii[k, 1] + rules.exit_hysteresis:
                    outside = False
            if outside:
                direction[j] = 0
    if chosen < 0:
        m.active[i] = -1
        m.stalled_for[i] = 0.0
        v, w = _attract(m, i, gx, gy, rules)
        m.mode[i] = ATTRACTION
        m.best_distance[i] = min(m.best_distance[i], goal_distance)
        return -1, v, w

    if chosen != previous:
        m.r_c[i] = radii[chosen, 0]
    m.active[i] = chosen
    decided = 0
    for j in range(n):  # rule 4: a cluster keeps its direction when it grows by newly seen members
        if decided == 0 and cluster[j] == cluster[chosen]:
            decided = direction[j]
    if decided == 0 and rules.shortest_side:
        return PENDING, 0.0, 0.0
    settle(m, i, extent(m, i, gx, gy) if decided == 0 else decided)
    return chosen, 0.0, 0.0


@_jit
def extent(m: MemoryArrays, i: int, gx: float, gy: float) -> int:
    """Rule 4, ``visible-extent`` (``direction.extent_direction``), for the active obstacle's cluster."""
    n, cluster = m.count[i], m.cluster[i]
    take = cluster[:n] == cluster[m.active[i]]
    return extent_direction(m.pose[i, 0], m.pose[i, 1], gx, gy, m.obstacles[i, :n], m.radii[i, :n, 0].copy(), take)


@_jit
def settle(m: MemoryArrays, i: int, s: int) -> None:
    """Rule 4: the members of the active obstacle's cluster without a direction take s."""
    chosen, cluster, direction = m.active[i], m.cluster[i], m.direction[i]
    for j in range(m.count[i]):
        if cluster[j] == cluster[chosen] and direction[j] == 0:
            direction[j] = s


@_jit
def _flip_once(m: MemoryArrays, i: int, label: int) -> bool:
    """Reverse the direction of the cluster ``label`` unless it was reversed before; returns whether it was."""
    n, cluster = m.count[i], m.cluster[i]
    for j in range(n):
        if cluster[j] == label and m.flipped[i, j]:
            return False
    for j in range(n):
        if cluster[j] == label:
            m.direction[i, j] = -(m.direction[i, j] if m.direction[i, j] != 0 else CLOCKWISE)
            m.flipped[i, j] = True
    return True


@_jit
def _side_blocked(m: MemoryArrays, i: int, clearance: float, lookahead: float) -> bool:
    """Rule 7: would the heading come within ``clearance`` of an unexplained return within ``lookahead``?"""
    x, y, theta = m.pose[i, 0], m.pose[i, 1], m.pose[i, 2]
    c, s = math.cos(theta), math.sin(theta)
    first, found = math.inf, False
    for p in range(m.n_points[i]):
        rx, ry = m.points[i, p, 0] - x, m.points[i, p, 1] - y
        t = rx * c + ry * s
        d_perp_sq = (rx * rx + ry * ry) - t * t
        if t > 0.0 and d_perp_sq < clearance * clearance:
            first, found = min(first, t - math.sqrt(clearance * clearance - d_perp_sq)), True
    return found and first <= lookahead


@_jit
def avoid(m: MemoryArrays, i: int, gx: float, gy: float, rules: Rules) -> tuple[float, float]:
    """Rules 5, 7 and 8 around the active obstacle, then its limit-cycle command (v [m/s], w [rad/s])."""
    chosen, n, x, y, theta = m.active[i], m.count[i], m.pose[i, 0], m.pose[i, 1], m.pose[i, 2]
    radii, label = m.radii[i], m.cluster[i, m.active[i]]
    goal_distance = math.hypot(gx - x, gy - y)
    if goal_distance < m.best_distance[i] - rules.stuck_progress:  # rule 8
        m.best_distance[i], m.stalled_for[i] = goal_distance, 0.0
    else:
        m.stalled_for[i] += rules.dt
        if m.stalled_for[i] >= rules.stuck_time:
            _flip_once(m, i, label)
            m.stalled_for[i] = 0.0
    if _side_blocked(m, i, rules.safety_margin, rules.lookahead) and _flip_once(m, i, label):  # rule 7
        m.r_c[i] = radii[chosen, 0]

    ox, oy = m.obstacles[i, chosen, 0], m.obstacles[i, chosen, 1]
    x_prime, _ = frame_coordinates(x, y, ox, oy, gx, gy)
    crowded = False
    for j in range(n):
        if j != chosen:
            crowded |= math.hypot(m.obstacles[i, j, 0] - x, m.obstacles[i, j, 1] - y) - radii[j, 0] < rules.lookahead
    if x_prime > 0.0 and not crowded:  # rule 5: escape phase, unless another safety disc is near
        m.r_c[i] += rules.escape_rate * rules.dt
    s = m.direction[i, chosen]
    v, w, m.lyapunov[i] = limit_cycle_law(x, y, theta, ox, oy, m.r_c[i], s, rules.v_max, rules.w_max, rules.cycle)
    m.mode[i] = AVOID_CW if s == CLOCKWISE else AVOID_CCW
    return v, w
