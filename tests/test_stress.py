"""The stress sets of ``benchmarks.stress``: each makes a valid env whose maps carry its change."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("tqdm")  # the train extra (train.evaluate's progress bar)

from mca_gym.benchmarks.stress import STRESS_SETS, run_set, set_kwargs, table  # noqa: E402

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


def test_trap_maps_open_a_cup_toward_the_start() -> None:
    for s in _maps("traps"):
        obs = np.asarray(s.obstacles)
        assert np.count_nonzero(obs[:, 2] == obs[0, 2]) >= 5  # the cup: 5-10 discs of one radius
        centre = obs[: np.count_nonzero(obs[:, 2] == obs[0, 2]), :2].mean(axis=0)
        to_goal, to_cup = np.subtract(s.goal, s.start[:2]), centre - s.start[:2]
        assert 0 < to_cup @ to_goal < to_goal @ to_goal  # between start and goal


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


def test_more_kwargs_add_to_a_set_and_never_change_what_it_fixes() -> None:
    sensor = {"config": {"sensor": {"gap_range": 2.0}}}
    merged = set_kwargs("tight-gaps", sensor)
    assert merged["config"]["sensor"] == {"gap_range": 2.0}
    assert merged["config"]["generator"] == STRESS_SETS["tight-gaps"].env_kwargs["config"]["generator"]
    assert "sensor" not in STRESS_SETS["tight-gaps"].env_kwargs["config"]  # the set itself is untouched
    assert set_kwargs("crowded") == STRESS_SETS["crowded"].env_kwargs
    with pytest.raises(ValueError, match="config.generator.robot_radius"):
        set_kwargs("large-robot", {"config": {"generator": {"robot_radius": 0.3}}})
    with pytest.raises(ValueError, match="config.density"):
        set_kwargs("tight-gaps", {"config": {"density": "default"}})
    plain, seen = (
        gym.make("MCA-LimitCycle-v0", **kwargs) for kwargs in (set_kwargs("crowded"), set_kwargs("crowded", sensor))
    )
    for seed in range(3):  # the sensor draws nothing: the same maps
        plain.reset(seed=seed)
        seen.reset(seed=seed)
        assert plain.unwrapped.scenario == seen.unwrapped.scenario
    assert seen.observation_space.shape[0] == plain.observation_space.shape[0] + 5  # one gap entry per slot
    result = run_set("crowded", ["random"], episodes=2, seed=0, num_envs=2, extra=sensor)
    assert [len(result["records"][name]) for name in ("expert", "random")] == [2, 2]
