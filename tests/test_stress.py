"""The stress sets of ``benchmarks.stress``: each makes a valid env whose maps carry its change."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("tqdm")  # the train extra (train.evaluate's progress bar)

from mca_gym.benchmarks.stress import STRESS_SETS, run_set, table  # noqa: E402

import mca_gym  # noqa: F401, E402


def _maps(name: str, n: int = 20) -> list:
    env = gym.make("MCA-LimitCycle-v0", **STRESS_SETS[name].env_kwargs)
    scenarios = []
    for seed in range(n):
        env.reset(seed=seed)
        scenarios.append(env.unwrapped.scenario)
    return scenarios


def test_crowded_maps_have_more_obstacles_than_training_draws() -> None:
    assert min(len(s.obstacles) for s in _maps("crowded")) >= 13


def test_large_obstacle_maps_draw_radii_beyond_training() -> None:
    radii = np.concatenate([np.asarray(s.obstacles)[:, 2] for s in _maps("large-obstacles")])
    assert radii.min() >= 1.0 and radii.max() > 1.3  # the training draws stop at 1.3 m


def test_large_robot_maps_carry_the_radius() -> None:
    assert {s.robot_radius for s in _maps("large-robot")} == {0.45}


def test_tight_gap_maps_are_dense_with_the_narrower_guarantee() -> None:
    env = gym.make("MCA-LimitCycle-v0", **STRESS_SETS["tight-gaps"].env_kwargs)
    assert env.unwrapped.config.generator.path_clearance == 0.1  # the generator's default is 0.3 m
    assert min(len(s.obstacles) for s in _maps("tight-gaps")) >= 8


@pytest.mark.parametrize("name", sorted(STRESS_SETS))
def test_flat_and_supervisor_ids_draw_the_same_maps(name: str) -> None:
    supervisor = gym.make("MCA-LimitCycle-Supervisor-v0", **STRESS_SETS[name].env_kwargs)
    for seed, flat in enumerate(_maps(name, 5)):
        supervisor.reset(seed=seed)
        assert supervisor.unwrapped.scenario == flat


@pytest.mark.parametrize("name", sorted(STRESS_SETS))
def test_every_set_is_a_valid_config(name: str) -> None:
    env = gym.make("MCA-LimitCycle-Supervisor-v0", **STRESS_SETS[name].env_kwargs)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_table_pairs_each_policy_with_the_expert() -> None:
    result = run_set("large-robot", ["random"], episodes=3, seed=0, num_envs=3)
    assert list(result["suite"]) == ["expert", "random"]  # the expert runs first, once
    text = table(result)
    expert_row, random_row = text.splitlines()[2:]
    assert expert_row.startswith("| expert |") and expert_row.endswith("| - |")
    won = [r.metrics.success for r in result["records"]["expert"]]
    lost = [r.metrics.success for r in result["records"]["random"]]
    only_expert = sum(a and not b for a, b in zip(won, lost, strict=True))
    assert f"| {only_expert} / " in random_row
    assert "| - |" in random_row  # the random policy has no controllers: no switch count
