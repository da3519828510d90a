"""Per-episode randomisation of the generator (``EnvConfig.randomization``), and how both envs draw a map.

:func:`draw_scenario` is the one way an env turns its ``np_random`` into an episode's random
scenario: the episode's generator (:func:`episode_generator`: the configured one, varied by the
randomisation's draws, if any), then the map (:func:`mca_gym.scenarios.sample_scenario`).
:func:`check_generation` is what both envs check at make.
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any

import numpy as np

from mca_gym.config import DENSITIES, RANDOMIZATION_OFF, EnvConfig, GeneratorConfig, Randomization
from mca_gym.scenarios import Scenario, check_generator, sample_scenario


def draw_scenario(rng: np.random.Generator, config: EnvConfig) -> Scenario:
    """An episode's random scenario, as both envs draw it: its generator (randomised or not), then the map."""
    return sample_scenario(rng, episode_generator(rng, config))


def check_generation(config: EnvConfig) -> None:
    """At make: the generator draws a scenario, and the randomisation's extremes could work.

    Raises:
        ValueError: as :func:`check_generator` and :func:`check_randomization` say.
    """
    check_generator(config.generator)
    check_randomization(config)


def episode_generator(rng: np.random.Generator, config: EnvConfig) -> GeneratorConfig:
    """The generator of one episode: ``config.generator`` varied by ``config.randomization``.

    The draws come from ``rng`` in ``Randomization``'s documented order; with the randomisation
    off, the generator itself, and no draw.
    """
    spread = config.randomization
    if not spread.active:
        return config.generator
    dense = spread.dense_probability > 0.0 and bool(rng.random() < spread.dense_probability)
    varied = [None if bounds == off else float(rng.uniform(*bounds)) for bounds, off in _ranges(spread)]
    return _varied(config.generator, dense, *varied)


_OFF = {
    name: getattr(RANDOMIZATION_OFF, name) for name in ("robot_radius", "radius_factor", "arena", "start_goal_distance")
}
"""Each ``Randomization`` range, in the order drawn, at the value that keeps the generator's own setting."""


def _ranges(spread: Randomization) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    return [(getattr(spread, name), off) for name, off in _OFF.items()]


def _varied(
    base: GeneratorConfig,
    dense: bool,
    robot_radius: float | None,
    factor: float | None,
    arena: float | None,
    distance: float | None,
) -> GeneratorConfig:
    """``base`` with the dense preset (if ``dense``) and each drawn value that is not None."""
    changes: dict[str, Any] = dict(DENSITIES["dense"]) if dense else {}
    if robot_radius is not None:
        changes["robot_radius"] = robot_radius
    if factor is not None:
        changes["radius"] = (base.radius[0] * factor, base.radius[1] * factor)
    if arena is not None:
        x0, y0 = base.bounds[0], base.bounds[1]
        changes["bounds"] = (x0, y0, x0 + arena, y0 + arena)
    if distance is not None:
        changes["min_start_goal_distance"] = distance
    return dataclasses.replace(base, **changes)


def check_randomization(config: EnvConfig) -> None:
    """Refuse a randomisation whose extremes could not work, at make.

    Every corner of its ranges must make a valid generator, and the hardest corner (dense, the
    largest robot and obstacles, the smallest arena, the farthest start and goal) must draw a
    scenario.

    Raises:
        ValueError: naming the corner and what is wrong with it.
    """
    spread = config.randomization
    if not spread.active:
        return
    options = [(False, True) if spread.dense_probability > 0.0 else (False,)]
    options += [(None,) if bounds == off else bounds for bounds, off in _ranges(spread)]
    for corner in itertools.product(*options):
        try:
            _varied(config.generator, *corner)
        except ValueError as err:
            raise ValueError(
                f"Randomization corner (dense, robot radius, radius factor, arena, start-goal distance) = {corner} "
                f"makes no valid generator: {err}"
            ) from None
    hardest = [max(o, key=lambda v: -1 if v is None else v) for o in options]
    if spread.arena != _OFF["arena"]:
        hardest[3] = spread.arena[0]  # the smallest arena is the hardest
    try:
        check_generator(_varied(config.generator, *hardest))
    except ValueError as err:
        raise ValueError(f"Randomization's hardest corner {tuple(hardest)}: {err}") from None
