"""Typed, frozen configuration of the environment, with units.

The dataclass defaults are the single source of truth. Override from plain dicts with
:func:`from_dict`, which rejects unknown keys with the path of the offending key::

    cfg = from_dict(EnvConfig, {"sensor": {"n_beams": 64}, "reward": {"collision": -20.0}})
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from mca_gym import validation as check
from mca_gym.controllers.limit_cycle import LimitCycleConfig
from mca_gym.validation import Interval

T = TypeVar("T")

_COUNT = Interval(0, 4096)
"""Obstacle and beam counts [-]."""

MAX_EPISODE_STEPS = 600
"""Time limit of the registered ids [steps] (60 s at dt = 0.1 s), per sub-env in a vector env."""


@dataclass(frozen=True)
class RobotConfig:
    """Unicycle limits, applied identically to every policy."""

    v_max: float = 0.5
    """Maximum forward speed [m/s]; the command range is [0, v_max] (no reversing)."""
    w_max: float = 2.0
    """Maximum angular speed magnitude [rad/s]."""
    a_max: float = 1.0
    """Maximum linear acceleration [m/s^2] (the teaching code's declared limit)."""
    alpha_max: float = 4.0
    """Maximum angular acceleration [rad/s^2]."""

    def __post_init__(self) -> None:
        check.fields(self, dict.fromkeys(("v_max", "w_max", "a_max", "alpha_max"), check.SCALE))


@dataclass(frozen=True)
class SensorConfig:
    """Observation builder settings (see ``mca_gym.sensors``)."""

    n_obstacles: int = 5
    """Number k of nearest obstacle slots, sorted by surface distance, zero-padded."""
    n_beams: int = 32
    """Number of lidar beams, evenly spaced counter-clockwise from the heading."""
    lidar_range: float = 5.0
    """Lidar maximum range [m]."""
    obstacle_range: float | None = None
    """Surface distance [m] within which an obstacle fills a slot; None: ``lidar_range``. A range
    beyond the arena's diagonal shows the policy the whole map (k slots permitting)."""
    goal_range: float = 15.0
    """Goal distance normalisation [m]; farther goals read 1.0 (bearing stays exact)."""
    radius_scale: float = 2.0
    """Largest representable obstacle or robot radius [m] (normalisation)."""
    gap_range: float | None = None
    """Per obstacle slot, one more entry: the surface gap [m] from that obstacle to the nearest other
    one within the slot range, / ``gap_range``, clipped to [-1, 1] (negative: the two overlap; 1: a
    gap of at least ``gap_range``, or no other); None: no such entries."""

    def __post_init__(self) -> None:
        ranges = dict.fromkeys(
            ("lidar_range", "obstacle_range", "goal_range", "radius_scale", "gap_range"), check.SCALE
        )
        check.fields(self, {**ranges, "n_obstacles": _COUNT, "n_beams": _COUNT})

    @property
    def slot_range(self) -> float:
        """Surface distance [m] within which an obstacle fills a slot: ``obstacle_range``, else ``lidar_range``."""
        return self.lidar_range if self.obstacle_range is None else self.obstacle_range

    @property
    def position_scale(self) -> float:
        """Normalisation of obstacle centre coordinates [m]: a centre is at most this far."""
        return self.slot_range + self.radius_scale


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the named reward terms (``info["reward_terms"]``)."""

    progress: float = 1.0
    """Per metre of goal distance gained in a step [1/m]."""
    time: float = -0.01
    """Added every step."""
    collision: float = -10.0
    """Added once on touching an obstacle or leaving the arena."""
    goal: float = 10.0
    """Added once on reaching the goal."""
    switch: float = -0.25
    """Added whenever the active controller changes (supervisor task only)."""
    proximity: float = 0.0
    """Per step, times max(0, 1 - clearance / ``proximity_distance``): clearance [m] is the gap from the
    robot's disc to the nearest obstacle surface (0 by default: the shipped tasks have no such term)."""
    proximity_distance: float = 0.2
    """Clearance [m] from which ``proximity`` applies (the limit cycles' default safety margin)."""
    narrow_gap: float = 0.0
    """Per step, times how far the robot's centre is into a narrow gap (``mca_gym.rewards.narrow_gap_factor``:
    1 on the segment between the two centres, 0 from a detour of ``narrow_gap_distance`` on); 0 by
    default: the shipped tasks have no such term."""
    narrow_gap_width: float = 0.8
    """A pair of obstacles makes a narrow gap when their surfaces are less than 2 R_R + this [m] apart
    (touching and overlapping pairs too). 0.8 m = 2 x 0.2 m (the expert's safety margin) + 0.4 m:
    the gaps the ``glc-closed-gaps`` teacher goes round."""
    narrow_gap_distance: float = 0.5
    """Detour [m] from which ``narrow_gap`` applies: how much longer the way from one centre of the pair
    to the other through the robot's centre is than the straight one."""

    def __post_init__(self) -> None:
        # weights: any finite value, of either sign
        check.fields(
            self, {name: check.SCALE for name in ("proximity_distance", "narrow_gap_width", "narrow_gap_distance")}
        )


@dataclass(frozen=True)
class GeneratorConfig:
    """Seeded random scenario generator (``mca_gym.scenarios.sample_scenario``)."""

    bounds: tuple[float, float, float, float] = (0.0, 0.0, 10.0, 10.0)
    """Arena [xmin, ymin, xmax, ymax] in [m]."""
    n_obstacles: tuple[int, int] = (3, 8)
    """Inclusive range of the number of obstacles."""
    radius: tuple[float, float] = (0.3, 1.0)
    """Range of obstacle radii [m]."""
    min_start_goal_distance: float = 6.0
    """Minimum straight-line start-goal distance [m]."""
    edge_margin: float = 0.5
    """Start and goal keep this distance from the arena edges [m]."""
    path_clearance: float = 0.3
    """A path keeping this much from every obstacle surface, beyond the robot radius, must exist [m].
    Above the default safety margin of the limit cycles (0.2 m), so a gap the generator counts as
    open is one a reactive method with that margin can use."""
    start_goal_clearance: float = 0.4
    """Free space around start and goal, beyond the robot radius [m]."""
    cluster_probability: float = 0.0
    """Probability that an obstacle is placed touching or overlapping an earlier one."""
    trap_probability: float = 0.0
    """Probability that the obstructing obstacle is a trap instead: a cup of 5-10 overlapping discs
    of its radius r on an arc of radius 2r-3r spanning 180-240 degrees, open toward the start, so
    the straight line to the goal ends in its pocket (``mca_gym.scenario_draw.TRAP_*``). Needs
    ``obstruct``; the cup counts as one of the ``n_obstacles``."""
    obstruct: bool = True
    """Require at least one obstacle to obstruct the straight start-goal segment."""
    robot_radius: float = 0.2
    """Robot disc radius of generated scenarios [m]."""
    max_tries: int = 1000
    """Rejection-sampling budget before giving up with an error."""

    def __post_init__(self) -> None:
        distances = ("min_start_goal_distance", "edge_margin", "path_clearance", "start_goal_clearance")
        check.fields(
            self,
            {
                **dict.fromkeys(distances, check.NON_NEGATIVE),
                "bounds": check.COORDINATE,
                "n_obstacles": _COUNT,
                "radius": Interval(0.0, check.MAX_COORDINATE, low_open=True),
                "cluster_probability": check.PROBABILITY,
                "trap_probability": check.PROBABILITY,
                "robot_radius": Interval(0.0, check.MAX_COORDINATE, low_open=True),
                "max_tries": Interval(1, 10_000_000),
            },
        )
        lo, hi = self.n_obstacles
        if lo > hi:
            raise ValueError(f"GeneratorConfig.n_obstacles must be (lo, hi) with lo <= hi, got {self.n_obstacles}")
        if self.radius[0] > self.radius[1]:
            raise ValueError(f"GeneratorConfig.radius must be (lo, hi) with lo <= hi, got {self.radius}")
        if self.obstruct and hi == 0:
            raise ValueError("GeneratorConfig.obstruct=True needs at least one obstacle; set n_obstacles hi >= 1")
        if self.trap_probability > 0 and not (self.obstruct and lo >= 1):
            raise ValueError(
                f"GeneratorConfig.trap_probability = {self.trap_probability} makes the obstructing obstacle a trap; "
                "it needs obstruct=True and n_obstacles lo >= 1"
            )
        x0, y0, x1, y1 = self.bounds
        m = self.edge_margin
        if not (x1 - x0 > 2 * m and y1 - y0 > 2 * m):
            raise ValueError(
                f"GeneratorConfig.bounds {list(self.bounds)} leave no room for start and goal {m} m inside "
                "the edges (edge_margin); widen the arena or lower edge_margin"
            )
        # a cluster obstacle lies at most 2 r_max from the one it touches, and chains start inside the arena
        # (a trap's discs reach 4.5 r_max from the start-goal segment: offset 0.5 r, arc 3 r, own radius r)
        chain = 2 * hi + (5 if self.trap_probability > 0 else 0)
        farthest = max(abs(b) for b in self.bounds) + chain * self.radius[1]
        if farthest > check.MAX_COORDINATE:
            raise ValueError(
                f"GeneratorConfig could place obstacles {farthest:g} m from the origin (bounds {list(self.bounds)}, "
                f"{hi} obstacles of radius up to {self.radius[1]} m), beyond the {check.MAX_COORDINATE:g} m a "
                "scenario allows; shrink the arena, the obstacle count or the radii"
            )
        if math.hypot(x1 - x0 - 2 * m, y1 - y0 - 2 * m) < self.min_start_goal_distance:
            raise ValueError(
                f"GeneratorConfig.min_start_goal_distance = {self.min_start_goal_distance} m exceeds the longest "
                f"start-goal distance the arena allows ({math.hypot(x1 - x0 - 2 * m, y1 - y0 - 2 * m):.3f} m)"
            )


@dataclass(frozen=True)
class Randomization:
    """Per-episode variation of the generator (domain randomisation), all off by default.

    Before each random scenario the env draws, from its own ``np_random`` and in this order,
    whether the episode takes the dense preset's obstacle count and clusters, the robot radius,
    a factor on the obstacle radii, the square arena's side and the minimum start-goal distance
    (``mca_gym.randomization.episode_generator``). A range (0, 0), or a factor range (1, 1), keeps the
    generator's own value and draws nothing; with everything off no draw is made, so default
    episodes are unchanged.
    """

    dense_probability: float = 0.0
    """Probability that an episode takes the dense preset's ``n_obstacles`` and ``cluster_probability``."""
    robot_radius: tuple[float, float] = (0.0, 0.0)
    """Range of the robot radius [m]."""
    radius_factor: tuple[float, float] = (1.0, 1.0)
    """Range of a factor on both ends of the generator's obstacle radius range."""
    arena: tuple[float, float] = (0.0, 0.0)
    """Range of the side [m] of the square arena, from the generator's lower-left corner."""
    start_goal_distance: tuple[float, float] = (0.0, 0.0)
    """Range of the minimum start-goal distance [m]."""

    def __post_init__(self) -> None:
        positive_or_off = Interval(0.0, check.MAX_COORDINATE)
        check.fields(
            self,
            {
                "dense_probability": check.PROBABILITY,
                "robot_radius": positive_or_off,
                "radius_factor": Interval(0.0, 1e3, low_open=True),
                "arena": positive_or_off,
                "start_goal_distance": positive_or_off,
            },
        )
        for name in ("robot_radius", "radius_factor", "arena", "start_goal_distance"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ValueError(f"Randomization.{name} must be (lo, hi) with lo <= hi, got {(lo, hi)}")
        if self.robot_radius != type(self).robot_radius and self.robot_radius[0] <= 0.0:
            raise ValueError(
                f"Randomization.robot_radius must be (0, 0) or a range of positive radii, got {self.robot_radius}"
            )

    @property
    def active(self) -> bool:
        """Whether any setting varies (else the generator is used as it is, drawing nothing)."""
        return self != RANDOMIZATION_OFF


RANDOMIZATION_OFF = Randomization()
"""Every setting at the value that keeps the generator's own (the default)."""


DENSITIES: dict[str, dict[str, Any]] = {
    "default": {},
    "dense": {"n_obstacles": (8, 12), "cluster_probability": 0.5},
}
"""Named generator presets, selected by ``EnvConfig.density``."""


_AVOIDANCE = LimitCycleConfig()


@dataclass(frozen=True)
class RenderConfig:
    """Drawing settings; the margins only decide which circles are drawn (the expert's by default)."""

    size: int = 512
    """Image side [px] (square)."""
    safety_margin: float = _AVOIDANCE.safety_margin
    """M_s [m]: limit-cycle radius R_c = r + R_R + M_s (limit_cycle_mca.md section 3.4)."""
    influence_margin: float = _AVOIDANCE.influence_margin
    """xi [m]: influence radius R_I = R_c + xi."""
    lidar: bool = True
    """Draw the lidar beams of the last observation (to their hit points)."""

    def __post_init__(self) -> None:
        margins = dict.fromkeys(("safety_margin", "influence_margin"), check.NON_NEGATIVE)
        check.fields(self, {"size": Interval(16, 8192), **margins})

    @property
    def margins(self) -> LimitCycleConfig:
        """The margins as the limit-cycle config that ``circle_radii`` takes."""
        return LimitCycleConfig(safety_margin=self.safety_margin, influence_margin=self.influence_margin)


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines an episode's dynamics, observation and reward."""

    dt: float = 0.1
    """Control step [s] (the report's fixed step)."""
    substeps: int = 1
    """pymunk steps per control step. Each follows the chord of the exact unicycle arc and is
    swept for collisions; at dt = 0.1 s one chord lies within v w dt^2 / 8 = 1.25 mm of the arc
    and is 0.17% shorter at full turn rate, so more substeps buy nothing measurable."""
    goal_radius: float = 0.2
    """Success when the robot centre is this close to the goal [m]."""
    density: str = "default"
    """Generator preset name, see ``DENSITIES``."""
    robot: RobotConfig = field(default_factory=RobotConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    generator: GeneratorConfig = field(default_factory=GeneratorConfig)
    randomization: Randomization = field(default_factory=Randomization)
    render: RenderConfig = field(default_factory=RenderConfig)

    def __post_init__(self) -> None:
        check.fields(self, {"dt": check.SCALE, "goal_radius": check.SCALE, "substeps": Interval(1, 10_000)})
        if not isinstance(self.density, str) or self.density not in DENSITIES:
            raise ValueError(f"EnvConfig.density must be one of {sorted(DENSITIES)}, got {self.density!r}")
        reach = self.robot.v_max * self.dt
        if reach > self.sensor.lidar_range:
            longest = self.sensor.lidar_range / self.robot.v_max
            raise ValueError(
                f"EnvConfig.dt = {self.dt} s lets the robot drive v_max * dt = {reach:g} m in one step, beyond "
                f"its lidar range of {self.sensor.lidar_range} m; use dt <= {check.number_text(longest)} s"
            )
        largest = max(
            self.generator.robot_radius,
            self.randomization.robot_radius[1],
            self.generator.radius[1] * self.randomization.radius_factor[1],
        )
        if largest > self.sensor.radius_scale:
            raise ValueError(
                f"the generator draws radii up to {largest} m, beyond sensor.radius_scale = "
                f"{self.sensor.radius_scale} m, which the observation could not represent; raise sensor.radius_scale"
            )


def make_env_config(config: EnvConfig | Mapping[str, Any] | None = None, **overrides: Any) -> EnvConfig:
    """Resolve an env config from a dataclass, a nested dict, or None, plus flat overrides.

    The density preset fills generator fields the user did not set explicitly.
    """
    if config is None:
        data: dict[str, Any] = {}
    elif isinstance(config, EnvConfig):
        data = _to_nested_dict(config)
    elif isinstance(config, Mapping):
        data = {k: v for k, v in config.items()}
    else:
        raise ValueError(f"config must be an EnvConfig, a dict or None, got {type(config).__name__}: {config!r}")
    data.update(overrides)
    density = data.get("density", EnvConfig.density)
    if not isinstance(density, str) or density not in DENSITIES:
        raise ValueError(f"density must be one of {sorted(DENSITIES)}, got {density!r}")
    generator = data.get("generator", {})
    if isinstance(generator, Mapping):  # an explicit GeneratorConfig instance is taken as is
        data["generator"] = {**DENSITIES[density], **generator}
    return from_dict(EnvConfig, data)


def from_dict(cls: type[T], data: Mapping[str, Any] | T, path: str = "") -> T:
    """Build dataclass ``cls`` from a (nested) mapping, rejecting unknown keys.

    Raises:
        ValueError: a key is not a field of ``cls``; the message names the full key path
            and lists the valid keys.
    """
    if isinstance(data, cls):
        return data
    if not isinstance(data, Mapping):
        raise ValueError(f"{path or cls.__name__}: expected a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    bad = [k for k in data if not isinstance(k, str)]
    if bad:
        raise ValueError(f"{path or cls.__name__}: config keys must be strings among {sorted(fields)}, got {bad!r}")
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"{path}." if path else ""
        raise ValueError(
            f"unknown config key(s) {[where + k for k in unknown]} for {cls.__name__}; valid keys: {sorted(fields)}"
        )
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for name, value in data.items():
        hint = hints[name]
        if dataclasses.is_dataclass(hint):
            value = from_dict(hint, value, f"{path}.{name}" if path else name)  # type: ignore[arg-type]
        kwargs[name] = value  # types and ranges are checked by the dataclass (mca_gym.validation)
    return cls(**kwargs)


def _to_nested_dict(obj: Any) -> dict[str, Any]:
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
