"""Per-step info and per-episode metrics (DESIGN section 6), computed here for every policy.

The env owns the physical counts of an episode (:class:`EpisodeTracker`, or its batched form
:class:`BatchTracker`; :func:`track_step` is the one step of both); the evaluation loop owns the
acting policy's controller counts (:class:`ControllerTracker`); :func:`episode_metrics` turns
both into the numbers below, so a PPO agent, the MCA expert and a random policy are scored by the
same code in every loop:

=====================  ==========================================================================
success                goal reached before the time limit, no collision, never left the arena
collision              the robot disc touched an obstacle
path_length            sum over steps of the distance travelled by the robot centre [m]
path_ratio             path_length / optimal length (clearance = robot radius), successes only
switches               steps at which the active controller differs from the previous step's
obstacles_avoided      distinct obstacles that were ever the avoided one of an avoidance mode
steering_reversals     sign changes of w among steps with abs(w) > 0.1 w_max
min_clearance          min over the episode of (distance to nearest obstacle surface - robot radius) [m]
time_to_goal           simulated seconds until success
barn                   BARN score: S OT / clip(AT, 2 OT, 8 OT), OT = optimal length / v_max, AT the
                       time to goal (BARN Challenge run.py since 2023; 2022 clipped at 4 OT); max 0.5
sct                    success weighted by completion time (Yokoyama et al., IROS 2021): S T* / max(C, T*),
                       C the time to goal, T* the fastest time along the optimal path from rest under
                       v_max and a_max, turning ignored (a lower bound of their RRT*-Unicycle time)
=====================  ==========================================================================
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from mca_gym.controllers.mode import Mode

STEERING_THRESHOLD = 0.1
"""Fraction of w_max above which w counts for steering reversals."""


@dataclass(frozen=True)
class EpisodeMetrics:
    """Outcome of one episode (DESIGN section 6)."""

    success: bool
    collision: bool
    out_of_bounds: bool
    timeout: bool
    steps: int
    path_length: float
    optimal_length: float
    path_ratio: float
    switches: int
    obstacles_avoided: int
    switches_per_obstacle: float
    steering_reversals: int
    min_clearance: float
    time_to_goal: float
    barn: float = math.nan
    sct: float = math.nan

    def to_dict(self) -> dict[str, float | int | bool | None]:
        """JSON-ready dict; undefined values (NaN) become None."""
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(self).items()}


def episode_metrics(
    *,
    success: bool,
    collision: bool,
    out_of_bounds: bool,
    truncated: bool,
    steps: int,
    path_length: float,
    min_clearance: float,
    steering_reversals: int,
    dt: float,
    optimal_length: float = math.nan,
    switches: int = 0,
    obstacles_avoided: int = 0,
    v_max: float = math.nan,
    a_max: float = math.nan,
) -> EpisodeMetrics:
    """The one place where an episode's counts become DESIGN section 6 metrics.

    ``truncated`` marks a time-limit end; ``optimal_length`` [m] is the exact reference (NaN:
    unknown, so no path ratio); ``switches`` and ``obstacles_avoided`` come from the acting
    policy's controller facts (0 for a policy without modes); ``v_max`` [m/s] and ``a_max``
    [m/s^2] are the robot's limits, for the BARN score and SCT.
    """
    failed = collision or out_of_bounds
    ratio = path_length / optimal_length if success and optimal_length > 0 else math.nan
    barn, sct = time_scores(bool(success), float(steps) * dt, optimal_length, v_max, a_max)
    return EpisodeMetrics(
        success=bool(success),
        collision=bool(collision),
        out_of_bounds=bool(out_of_bounds),
        timeout=bool(truncated and not (success or failed)),
        steps=int(steps),
        path_length=float(path_length),
        optimal_length=float(optimal_length),
        path_ratio=float(ratio),
        switches=int(switches),
        obstacles_avoided=int(obstacles_avoided),
        switches_per_obstacle=int(switches) / max(1, int(obstacles_avoided)),
        steering_reversals=int(steering_reversals),
        min_clearance=float(min_clearance),
        time_to_goal=float(steps) * dt if success else math.nan,
        barn=barn,
        sct=sct,
    )


def time_scores(success: bool, time: float, optimal_length: float, v_max: float, a_max: float) -> tuple[float, float]:
    """(BARN score, SCT) of one episode that took ``time`` [s]; NaN where the optimum is unknown or 0.

    BARN: OT = L* / v_max, score = S OT / clip(time, 2 OT, 8 OT). SCT: T* is the time to cover
    L* from rest at acceleration a_max up to v_max (L* / v_max + v_max / (2 a_max), or
    sqrt(2 L* / a_max) on a short path), score = S T* / max(time, T*).
    """
    if not (optimal_length > 0 and math.isfinite(optimal_length) and v_max > 0 and a_max > 0):
        return math.nan, math.nan
    if not success:
        return 0.0, 0.0
    ot = optimal_length / v_max
    ramp = v_max * v_max / (2.0 * a_max)  # distance to reach v_max from rest [m]
    fastest = ot + v_max / (2.0 * a_max) if optimal_length >= ramp else math.sqrt(2.0 * optimal_length / a_max)
    return ot / min(max(time, 2.0 * ot), 8.0 * ot), fastest / max(time, fastest)


@njit(cache=True)
def track_step(
    steps: int, path_length: float, reversals: int, last_sign: int, travelled: float, w: float, w_threshold: float
) -> tuple[int, float, int, int]:
    """One control step of the counts: (steps, path length [m], steering reversals, last steering sign) after it.

    ``travelled``: distance [m] the centre moved; ``w``: applied angular speed [rad/s]; a step
    steers when abs(w) > ``w_threshold`` [rad/s], and a reversal is a steering step whose sign
    differs from the last steering step's.
    """
    if abs(w) > w_threshold:
        sign = 1 if w > 0 else -1
        if last_sign != 0 and sign != last_sign:
            reversals += 1
        last_sign = sign
    return steps + 1, path_length + travelled, reversals, last_sign


class EpisodeTracker:
    """Accumulates one episode's physical counts step by step (owned by the env).

    :class:`BatchTracker` is the same bookkeeping over N worlds in arrays; both step with
    :func:`track_step`.
    """

    def __init__(
        self, dt: float, w_max: float, robot_radius: float, v_max: float = math.nan, a_max: float = math.nan
    ) -> None:
        self.dt = dt
        self.v_max, self.a_max = v_max, a_max
        self.robot_radius = robot_radius
        self._w_threshold = STEERING_THRESHOLD * w_max
        self.steps = 0
        self.path_length = 0.0
        self.min_clearance = math.inf
        self.steering_reversals = 0
        self.success = self.collision = self.out_of_bounds = False
        self._last_sign = 0

    def observe_clearance(self, surface_distance: float) -> float:
        """Fold in the distance [m] from the centre to the nearest obstacle surface; returns clearance [m]."""
        clearance = surface_distance - self.robot_radius
        self.min_clearance = min(self.min_clearance, clearance)
        return clearance

    def step(self, travelled: float, w: float) -> None:
        """Record one control step: distance travelled [m] and applied angular speed [rad/s]."""
        self.steps, self.path_length, self.steering_reversals, self._last_sign = track_step(
            self.steps, self.path_length, self.steering_reversals, self._last_sign, travelled, w, self._w_threshold
        )

    def metrics(
        self, optimal_length: float = math.nan, truncated: bool = False, controller: ControllerTracker | None = None
    ) -> EpisodeMetrics:
        """Summary of the episode so far; ``controller``: the acting policy's mode counts."""
        return episode_metrics(
            success=self.success,
            collision=self.collision,
            out_of_bounds=self.out_of_bounds,
            truncated=truncated,
            steps=self.steps,
            path_length=self.path_length,
            min_clearance=self.min_clearance,
            steering_reversals=self.steering_reversals,
            dt=self.dt,
            optimal_length=optimal_length,
            switches=0 if controller is None else controller.switches,
            obstacles_avoided=0 if controller is None else len(controller.avoided),
            v_max=self.v_max,
            a_max=self.a_max,
        )


class ControllerTracker:
    """Switches and avoided obstacles of one episode, from the acting policy's controller facts.

    Fed by the evaluation loop (``mca_gym.evaluation``) from the policy's ``state`` (or, on the
    supervisor task, from the env's ``info["mode"]``, which is its action): the env itself never
    depends on who drives it.
    """

    def __init__(self) -> None:
        self.steps = 0
        self.mode = Mode.UNKNOWN
        self.switches = 0
        self.avoided: set[int] = set()

    def step(self, mode: int, avoided: int | None = None) -> bool:
        """Record the mode that acted in one step; returns whether it differs from the previous step's."""
        mode = self.mode if mode == self.mode else Mode(int(mode))  # Mode() refuses an id that is no mode
        self.steps += 1
        switched = self.steps > 1 and mode != Mode.UNKNOWN and self.mode != Mode.UNKNOWN and mode != self.mode
        self.switches += switched
        self.mode = mode
        if avoided is not None and avoided >= 0 and mode.is_avoidance:
            self.avoided.add(int(avoided))
        return switched


def summarize(episodes: list[EpisodeMetrics], wall_times: list[float] | None = None) -> dict[str, float]:
    """Benchmark row of one policy (DESIGN section 6): rates in %, means over episodes.

    path_ratio statistics are over successes; SPL (success weighted by path length) is
    mean_i S_i L*_i / max(L_i, L*_i) over all episodes.
    """
    n = len(episodes)
    if n == 0:
        raise ValueError("summarize needs at least one episode")
    ratios = [m.path_ratio for m in episodes if m.success and math.isfinite(m.path_ratio)]
    times = [m.time_to_goal for m in episodes if m.success]
    spl = sum(
        m.optimal_length / max(m.path_length, m.optimal_length)
        for m in episodes
        if m.success and math.isfinite(m.optimal_length) and m.optimal_length > 0
    )
    clearances = [m.min_clearance for m in episodes if math.isfinite(m.min_clearance)]

    def mean(values: list[float]) -> float:
        return sum(values) / len(values) if values else math.nan

    def percentile(values: list[float], q: float) -> float:
        if not values:
            return math.nan
        ordered = sorted(values)
        pos = (len(ordered) - 1) * q / 100.0
        lo, hi = math.floor(pos), math.ceil(pos)
        return ordered[lo] + (ordered[hi] - ordered[lo]) * (pos - lo)

    return {
        "episodes": n,
        "success_pct": 100.0 * sum(m.success for m in episodes) / n,
        "collision_pct": 100.0 * sum(m.collision for m in episodes) / n,
        "out_of_bounds_pct": 100.0 * sum(m.out_of_bounds for m in episodes) / n,
        "timeout_pct": 100.0 * sum(m.timeout for m in episodes) / n,
        "path_ratio_mean": mean(ratios),
        "path_ratio_p95": percentile(ratios, 95.0),
        "spl": spl / n,
        "path_length_mean": mean([m.path_length for m in episodes]),
        "switches_mean": mean([float(m.switches) for m in episodes]),
        "switches_per_obstacle_mean": mean([m.switches_per_obstacle for m in episodes]),
        "steering_reversals_mean": mean([float(m.steering_reversals) for m in episodes]),
        "min_clearance_mean": mean(clearances),
        "min_clearance_min": min(clearances) if clearances else math.nan,
        "time_to_goal_mean": mean(times),
        "barn_mean": mean([m.barn for m in episodes if math.isfinite(m.barn)]),
        "sct_mean": mean([m.sct for m in episodes if math.isfinite(m.sct)]),
        "wall_time_per_episode": mean(wall_times) if wall_times else math.nan,
    }


class BatchTracker:
    """Per-episode physical counts of N worlds (the arrays of ``EpisodeTracker``)."""

    def __init__(self, n: int, w_max: float) -> None:
        self.w_threshold = STEERING_THRESHOLD * w_max
        """|w| [rad/s] above which a step steers (:func:`track_step`)."""
        self.steps = np.zeros(n, dtype=np.int64)
        self.path_length = np.zeros(n)
        self.min_clearance = np.full(n, math.inf)
        self.steering_reversals = np.zeros(n, dtype=np.int64)
        self.last_sign = np.zeros(n, dtype=np.int64)
        self.success = np.zeros(n, dtype=bool)
        self.collision = np.zeros(n, dtype=bool)
        self.out_of_bounds = np.zeros(n, dtype=bool)

    def restart(self, mask: np.ndarray) -> None:
        """Start new episodes in the worlds of ``mask``."""
        self.steps[mask] = 0
        self.path_length[mask] = 0.0
        self.min_clearance[mask] = math.inf
        self.steering_reversals[mask] = 0
        self.last_sign[mask] = 0
        self.success[mask] = self.collision[mask] = self.out_of_bounds[mask] = False

    def observe_clearance(self, mask: np.ndarray, surface: np.ndarray, robot_radius: np.ndarray) -> np.ndarray:
        """Fold in the nearest obstacle surface distance [m] of the worlds of ``mask``; returns the clearances [m]."""
        clearance = surface - robot_radius
        self.min_clearance = np.where(mask, np.minimum(self.min_clearance, clearance), self.min_clearance)
        return clearance
