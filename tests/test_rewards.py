"""The reward terms: the proximity term's formula, zero in the registered ids, one in both loops."""

import gymnasium as gym
import numpy as np
import pytest

import mca_gym  # noqa: F401
from mca_gym.config import RewardConfig
from mca_gym.rewards import TERMS, proximity_factor, task_terms, weights_of

SHAPED = {"config": {"reward": {"proximity": -0.5, "proximity_distance": 0.4}}}


def _clearance(env) -> float:
    """Gap [m] from the robot's disc to the nearest obstacle surface, from the scenario's geometry."""
    x, y, _ = env.unwrapped.pose
    scenario = env.unwrapped.scenario
    gaps = [np.hypot(x - ox, y - oy) - r for ox, oy, r in scenario.obstacle_array.tolist()]
    return min(gaps) - scenario.robot_radius


def test_proximity_factor_is_zero_far_one_at_contact_and_linear_between():
    assert proximity_factor(0.5, 0.2) == 0.0 and proximity_factor(0.2, 0.2) == 0.0
    assert proximity_factor(0.0, 0.2) == 1.0 and proximity_factor(0.05, 0.2) == pytest.approx(0.75)
    assert proximity_factor(-0.1, 0.2) == pytest.approx(1.5)  # overlapping: larger still
    assert proximity_factor(np.inf, 0.2) == 0.0  # no obstacle in the map


def test_terms_are_the_weights_times_the_facts_of_the_step():
    weights = RewardConfig(progress=2.0, time=-0.05, collision=-7.0, goal=9.0, proximity=-0.3, proximity_distance=0.4)
    terms = task_terms(weights_of(weights), 3.0, 2.5, True, False, 0.1)
    assert tuple(terms) == TERMS
    assert terms == {"progress": 2.0 * 0.5, "time": -0.05, "collision": -7.0, "goal": 0.0, "proximity": -0.3 * 0.75}
    assert task_terms(weights_of(weights), 3.0, 3.5, False, True, 1.0) == {
        "progress": -1.0, "time": -0.05, "collision": 0.0, "goal": 9.0, "proximity": -0.0,
    }  # fmt: skip


def test_registered_ids_have_no_proximity_term():
    env = gym.make("MCA-LimitCycle-Dense-v0")
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    for _ in range(300):
        _, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        assert info["reward_terms"]["proximity"] == 0.0
        if terminated or truncated:
            env.reset()


def test_proximity_term_follows_the_clearance_in_the_single_and_the_vector_env():
    n, seed = 8, 40
    singles = [gym.make("MCA-LimitCycle-v0", **SHAPED) for _ in range(n)]
    vec = gym.make_vec("MCA-LimitCycle-v0", num_envs=n, **SHAPED)
    for i, env in enumerate(singles):
        env.reset(seed=seed + i)
    vec.reset(seed=seed)
    rng = np.random.default_rng(1)
    pending, shaped = np.zeros(n, dtype=bool), 0
    for _ in range(400):
        actions = rng.uniform(-1.0, 1.0, (n, 2)).astype(np.float32)
        actions[:, 0] = np.abs(actions[:, 0])
        _, rewards, _, _, info_v = vec.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:  # next-step autoreset: the vector env resets this sub-env now
                env.reset()
                pending[i] = False
                continue
            _, reward, terminated, truncated, info = env.step(actions[i])
            term = info["reward_terms"]["proximity"]
            assert term == pytest.approx(-0.5 * max(0.0, 1.0 - _clearance(env) / 0.4), abs=1e-9)
            assert info_v["reward_terms"]["proximity"][i] == term and rewards[i] == pytest.approx(reward, abs=1e-9)
            assert reward == pytest.approx(sum(info["reward_terms"].values()))
            shaped += term < 0.0
            pending[i] = terminated or truncated
    assert shaped > 50  # the term was exercised
