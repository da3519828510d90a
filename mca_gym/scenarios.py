"""Scenarios: circular obstacles, a start pose and a goal, in an arena.

A scenario is plain data with a JSON form (DESIGN section 3)::

    {"obstacles": [[x, y, r], ...], "start": [x, y, theta], "goal": [x, y],
     "robot_radius": 0.2, "bounds": [xmin, ymin, xmax, ymax]}

in metres and radians. It is validated on construction: every problem raises a ``ValueError``
that says what is wrong. Random scenarios come from :func:`sample_scenario`, which draws only
from the generator it is given (the env passes its ``np_random``); they satisfy every rule of
the validation by construction, so they are built without it (``Scenario._generated``).
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mca_gym import scenario_draw
from mca_gym import validation as check
from mca_gym.config import GeneratorConfig
from mca_gym.io import atomic_write_json
from mca_gym.planning.shortest_path import shortest_path

DEFAULT_BOUNDS = (0.0, 0.0, 10.0, 10.0)
"""Default arena [xmin, ymin, xmax, ymax] [m]."""
DEFAULT_ROBOT_RADIUS = 0.2
"""Default robot disc radius [m]."""
_KEYS = ("obstacles", "start", "goal", "robot_radius", "bounds", "name")


@dataclass(frozen=True)
class Scenario:
    """One navigation problem. Immutable; validated in ``__post_init__``."""

    obstacles: tuple[tuple[float, float, float], ...]
    """Circles (x [m], y [m], r [m]); may touch or overlap."""
    start: tuple[float, float, float]
    """Robot start pose (x [m], y [m], theta [rad])."""
    goal: tuple[float, float]
    """Goal position (x [m], y [m])."""
    robot_radius: float = DEFAULT_ROBOT_RADIUS
    """Robot disc radius [m]."""
    bounds: tuple[float, float, float, float] = DEFAULT_BOUNDS
    """Arena [xmin, ymin, xmax, ymax] [m]; the robot centre leaving it ends the episode."""
    name: str = ""
    """Label (named scenarios carry their name)."""

    def __post_init__(self) -> None:
        _validate(self)

    @classmethod
    def _generated(
        cls,
        obstacles: np.ndarray,
        start: tuple[float, float, float],
        goal: tuple[float, float],
        cfg: GeneratorConfig,
    ) -> Scenario:
        """A scenario of :func:`sample_scenario`, built without ``_validate``: it satisfies every rule by construction.

        The rules ``_validate`` checks follow from the generator's: a valid ``GeneratorConfig``
        (finite, ordered bounds; radii in (0, MAX_COORDINATE]; coordinates that stay within
        MAX_COORDINATE, however the clusters chain), start and goal drawn ``edge_margin`` inside
        the bounds, and every obstacle kept ``robot_radius + start_goal_clearance`` from both (to
        rounding: with ``start_goal_clearance`` 0 the gap ``_validate`` computes could come out a
        unit in the last place below 0, a map the validation would refuse and this accepts).
        ``tests/test_scenarios.py`` validates thousands of generated scenarios through the public
        constructor and compares them field by field.
        """
        scenario = object.__new__(cls)
        scenario.__dict__["_obstacles"] = _frozen_obstacles(obstacles)  # the tuples' values: floats convert exactly
        for name, value in (
            ("obstacles", tuple(map(tuple, obstacles.tolist()))),
            ("start", start),
            ("goal", goal),
            ("robot_radius", cfg.robot_radius),
            ("bounds", cfg.bounds),
            ("name", ""),
        ):
            object.__setattr__(scenario, name, value)
        return scenario

    # -- conversions -------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Scenario:
        """Build from the JSON form; unknown keys and malformed entries raise ``ValueError``."""
        if not isinstance(data, Mapping):
            raise ValueError(f"scenario must be a dict, got {type(data).__name__}: {check.show(data)}")
        data = check.keys(data, "scenario", _KEYS)
        missing = [k for k in ("obstacles", "start", "goal") if k not in data]
        if missing:
            raise ValueError(f"scenario is missing required key(s) {missing}")
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (lists of floats)."""
        out: dict[str, Any] = {
            "obstacles": [list(o) for o in self.obstacles],
            "start": list(self.start),
            "goal": list(self.goal),
            "robot_radius": self.robot_radius,
            "bounds": list(self.bounds),
        }
        if self.name:
            out["name"] = self.name
        return out

    @property
    def obstacle_array(self) -> np.ndarray:
        """Obstacles as an (N, 3) float array [x, y, r] (a new array each call)."""
        return self._obstacles.copy()

    @functools.cached_property
    def _obstacles(self) -> np.ndarray:
        """``obstacles`` as an array, built once (read-only; not a field: equality and hashing ignore it)."""
        return _frozen_obstacles(self.obstacles)

    def shortest_path_length(self, margin: float = 0.0) -> float:
        """Exact optimal length [m] to the goal point, keeping ``robot_radius + margin`` from obstacles."""
        clearance = self.robot_radius + margin
        return shortest_path(self.start[:2], self.goal, self.obstacle_array, clearance, self.bounds).length

    def optimal_length(self, goal_radius: float) -> float:
        """Exact optimal length [m] to *reach* the goal (centre within ``goal_radius``), clearance = robot radius.

        When the goal disc is free space (always for generated scenarios), every point b on its
        rim satisfies d(start, goal) <= d(start, b) + goal_radius, with equality on the optimal
        path's final segment, so the optimum is the point-to-point length minus goal_radius
        (0 when the start lies within goal_radius of the goal). Otherwise the point-to-point length
        is returned (an upper bound of the optimum).
        """
        length = self.shortest_path_length()
        obs = self.obstacle_array
        gx, gy = self.goal
        surface = np.hypot(obs[:, 0] - gx, obs[:, 1] - gy) - obs[:, 2] - self.robot_radius
        goal_disc_free = not len(obs) or surface.min() >= goal_radius
        if not (goal_disc_free and np.isfinite(length)):
            return length
        return max(length - goal_radius, 0.0)  # 0 when the start already lies in the goal region


def resolve_scenario(spec: Scenario | Mapping[str, Any] | str) -> Scenario:
    """A scenario from an instance, its dict form, or a name in ``NAMED_SCENARIOS``."""
    if isinstance(spec, Scenario):
        return spec
    if isinstance(spec, str):
        if spec not in NAMED_SCENARIOS:
            raise ValueError(f"unknown scenario name {spec!r}; named scenarios: {sorted(NAMED_SCENARIOS)}")
        return NAMED_SCENARIOS[spec]
    if isinstance(spec, Mapping):
        return Scenario.from_dict(spec)
    raise ValueError(f"scenario must be a Scenario, a dict or a name, got {type(spec).__name__}")


def load_scenarios(path: str | Path) -> list[Scenario]:
    """Read a JSON list of scenario dicts (or names).

    Raises:
        ValueError: the path is missing, a folder or unreadable, the file is not JSON or not a
            list, or an entry is not a valid scenario; the message names the path and the entry.
    """
    where = str(path)
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ValueError(f"scenario file {where!r} does not exist") from None
    except IsADirectoryError:
        raise ValueError(f"scenario file {where!r} is a folder; pass the path of a .json file") from None
    except OSError as err:
        raise ValueError(f"scenario file {where!r} cannot be read: {err.strerror or err}") from None
    except UnicodeDecodeError:
        raise ValueError(f"scenario file {where!r} is not UTF-8 text") from None
    except json.JSONDecodeError as err:
        raise ValueError(f"scenario file {where!r} is not valid JSON: {err}") from None
    except RecursionError:
        raise ValueError(f"scenario file {where!r} nests lists or objects too deeply to be a scenario list") from None
    if not isinstance(data, list):
        raise ValueError(f"scenario file {where!r} must hold a JSON list of scenarios, got {type(data).__name__}")
    return _resolve_all(data, where)


def save_scenarios(path: str | Path, scenarios: Sequence[Scenario | Mapping[str, Any] | str]) -> Path:
    """Atomically write scenarios (instances, dicts or names, each validated first) as a JSON list."""
    if isinstance(scenarios, str | bytes | Mapping) or not isinstance(scenarios, Sequence):
        raise ValueError(f"scenarios must be a list of scenarios, got {type(scenarios).__name__}")
    return atomic_write_json(path, [s.to_dict() for s in _resolve_all(scenarios, str(path))])


def _frozen_obstacles(values: Any) -> np.ndarray:
    """Circles as a read-only (N, 3) float array [x, y, r]."""
    array = np.array(values, dtype=float).reshape(-1, 3)
    array.flags.writeable = False
    return array


def _resolve_all(items: Sequence[Any], where: str) -> list[Scenario]:
    scenarios = []
    for i, item in enumerate(items):
        try:
            scenarios.append(resolve_scenario(item))
        except ValueError as err:
            raise ValueError(f"{where}: scenario {i}: {err}") from None
    return scenarios


# -- random generation ---------------------------------------------------------------------------


def sample_scenario(rng: np.random.Generator, cfg: GeneratorConfig | None = None) -> Scenario:
    """Draw a feasible scenario using ``rng`` only.

    Guarantees, by rejection sampling:

    * start and goal at least ``min_start_goal_distance`` apart, ``edge_margin`` inside the arena,
      with ``start_goal_clearance`` of free space beyond the robot disc;
    * (``obstruct``) the first obstacle is centred on the middle of the start-goal segment, at
      most r/2 off it, so the robot disc cannot drive straight through (by construction: the
      offset is below r + R_R);
    * a collision-free path exists that keeps ``path_clearance`` from every obstacle surface
      beyond the robot radius: the exact tangent-graph shortest path among the obstacles
      inflated by ``robot_radius + path_clearance`` is finite (decided without the search by
      ``mca_gym.connectivity.connected``). This is a proof, not a heuristic.

    With ``cluster_probability`` > 0, obstacles are placed touching or overlapping earlier ones,
    forming the clusters where reactive methods struggle. With ``trap_probability`` > 0, the
    obstructing obstacle may be a trap instead: a cup of overlapping discs centred where it would
    be, open toward the start (``GeneratorConfig.trap_probability``).

    Raises:
        RuntimeError: no feasible scenario within ``max_tries`` (the settings are too tight).
    """
    cfg = cfg or GeneratorConfig()
    inflation = cfg.robot_radius + cfg.path_clearance
    tries = cfg.max_tries
    while tries > 0:  # the loop itself is compiled (mca_gym.scenario_draw), drawing from rng
        outcome, used, ends, obstacles = scenario_draw.draw(rng, cfg, tries)
        tries -= used
        if outcome == scenario_draw.EXHAUSTED:
            break
        start, goal = ends[:2], ends[3:]
        if outcome == scenario_draw.FOUND or shortest_path(start, goal, obstacles, inflation, cfg.bounds).feasible:
            x, y, theta, gx, gy = ends.tolist()
            return Scenario._generated(obstacles, (x, y, theta), (gx, gy), cfg)
    raise RuntimeError(
        f"sample_scenario found no feasible scenario in {cfg.max_tries} tries; loosen the "
        "generator settings (fewer or smaller obstacles, smaller path_clearance or start-goal distance)"
    )


@functools.lru_cache(maxsize=64)
def check_generator(cfg: GeneratorConfig) -> GeneratorConfig:
    """``cfg`` if it can draw a scenario (one draw from a fixed seed, cached per config); the envs call it at make.

    Raises:
        ValueError: no feasible scenario within ``max_tries`` tries; the settings could not work.
    """
    try:
        sample_scenario(np.random.default_rng(0), cfg)
    except RuntimeError:
        raise ValueError(
            f"the generator settings draw no feasible scenario in {cfg.max_tries} tries ({cfg}); loosen them "
            "(fewer or smaller obstacles, smaller path_clearance, start_goal_clearance or start-goal distance)"
        ) from None
    return cfg


# -- validation ------------------------------------------------------------------------------------


def _validate(s: Scenario) -> None:
    """Check and normalise the fields of a scenario in place (floats, tuples), then its geometry."""
    obstacles = s.obstacles
    if isinstance(obstacles, str | bytes | Mapping) or not isinstance(obstacles, Sequence | np.ndarray):
        raise ValueError(f"obstacles must be a list of [x, y, r], got {check.show(obstacles)}")
    fields = {
        "obstacles": tuple(
            check.reals(o, 3, f"obstacles[{i}] ([x, y, r])", check.COORDINATE) for i, o in enumerate(obstacles)
        ),
        "start": check.reals(s.start, 3, "start ([x, y, theta])", check.COORDINATE),
        "goal": check.reals(s.goal, 2, "goal ([x, y])", check.COORDINATE),
        "robot_radius": check.real(s.robot_radius, "robot_radius [m]", _RADIUS),
        "bounds": check.reals(s.bounds, 4, "bounds ([xmin, ymin, xmax, ymax])", check.COORDINATE),
    }
    if not isinstance(s.name, str):
        raise ValueError(f"name must be a string, got {check.show(s.name)}")
    for key, value in fields.items():
        object.__setattr__(s, key, value)
    x0, y0, x1, y1 = s.bounds
    if not (x0 < x1 and y0 < y1):
        raise ValueError(f"bounds must be [xmin, ymin, xmax, ymax] with xmin < xmax, ymin < ymax; got {list(s.bounds)}")
    for label, values in (("start", s.start), ("goal", s.goal)):
        if not (x0 <= values[0] <= x1 and y0 <= values[1] <= y1):
            raise ValueError(f"{label} {list(values[:2])} lies outside the bounds {list(s.bounds)}")
    for i, (x, y, r) in enumerate(s.obstacles):
        if r not in _RADIUS:
            raise ValueError(f"obstacle {i} has radius {r}: radii must lie in {_RADIUS} [m]")
        for label, p in (("start", s.start), ("goal", s.goal)):
            gap = math.hypot(p[0] - x, p[1] - y) - r - s.robot_radius
            if gap < 0:
                raise ValueError(
                    f"{label} {list(p[:2])} is inside obstacle {i} ({[x, y, r]}) inflated by the robot "
                    f"radius {s.robot_radius} m (overlap {-gap:.3f} m); move it or shrink the obstacle"
                )


_RADIUS = check.Interval(0.0, check.MAX_COORDINATE, low_open=True)


# -- named scenarios (limit_cycle_mca.md section 6) -----------------------------------------------

_PART_I = {
    "robot_radius": 0.8,
    "bounds": (0.0, 15.0, 25.0, 25.0),
    "start": (5.0, 20.0, math.radians(45.0)),
    "goal": (15.0, 22.0),
}

NAMED_SCENARIOS: dict[str, Scenario] = {
    # Teaching code Part I with one obstacle: R_R = R_O = 0.8 m, margin 0.5 m (R_I = 2.1 m, R_c = 1.8 m).
    "report-one-obstacle": Scenario(obstacles=((12.0, 20.0, 0.8),), name="report-one-obstacle", **_PART_I),
    # Part I with two obstacles, the report's Figure 2 setting.
    "report-two-obstacles": Scenario(
        obstacles=((12.0, 20.1, 0.8), (14.0, 19.3, 0.8)), name="report-two-obstacles", **_PART_I
    ),
    # Part II gLC* map (report Figure 16). The robot radius of that code was not found; 0.1 m makes
    # R_c = r + R_R + 0.14 span 0.34-0.54 m, the 0.3-0.6 m scale its mu interval [4, 12] implies.
    "glc-five-obstacles": Scenario(
        obstacles=((2.0, 2.0, 0.2), (4.1, 2.9, 0.2), (3.0, 2.7, 0.2), (3.7, 1.75, 0.3), (5.0, 2.4, 0.1)),
        start=(0.5, 1.5, math.radians(45.0)),
        goal=(5.0, 3.6),
        robot_radius=0.1,
        bounds=(0.0, -0.5, 8.0, 5.0),
        name="glc-five-obstacles",
    ),
}
"""Scenarios of the report and its teaching code, by name."""
