import hashlib
import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import mca_gym


def _rollout(env_id, seed, steps=200):
    env = gym.make(env_id)
    env.action_space.seed(seed + 1000)
    records = [env.reset(seed=seed)]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        records.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            records.append(env.reset())
    return records


def test_same_seed_same_rollout_bit_for_bit(spec):
    a, b = _rollout(spec.id, 7), _rollout(spec.id, 7)
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        assert data_equivalence(ra, rb, exact=True)


def test_different_seeds_give_different_scenarios(spec):
    env = gym.make(spec.id)
    scenarios = set()
    for seed in range(20):
        env.reset(seed=seed)
        scenarios.add(env.unwrapped.scenario)
    assert len(scenarios) == 20


def test_same_seed_same_scenario_across_envs():
    s1 = gym.make("MCA-LimitCycle-v0")
    s2 = gym.make("MCA-LimitCycle-v0")
    s1.reset(seed=123)
    s2.reset(seed=123)
    assert s1.unwrapped.scenario == s2.unwrapped.scenario


def test_generator_uses_only_the_given_rng():
    rng_state = np.random.get_state()
    g1 = mca_gym.sample_scenario(np.random.default_rng(5))
    np.random.seed(0)  # a global draw must not change anything
    np.random.random(10)
    g2 = mca_gym.sample_scenario(np.random.default_rng(5))
    np.random.set_state(rng_state)
    assert g1 == g2


SUITE_DIGESTS = {"MCA-LimitCycle-v0": "ed6d4f2da2f3918e", "MCA-LimitCycle-Dense-v0": "403142d84ba7057a"}
"""The benchmark suites' scenarios (seeds 0-199), rounded to 1e-9 m / rad: the maps every published
number was measured on. A change to the generator that moves them fails here, so it is a decision
(re-run the benchmark), not an accident; on another platform a failure says its suite differs."""


@pytest.mark.parametrize("env_id", sorted(SUITE_DIGESTS))
def test_suite_scenarios_are_the_published_ones(env_id):
    env = gym.make(env_id)
    digest = hashlib.sha256()
    for seed in range(200):
        env.reset(seed=seed)
        s = env.unwrapped.scenario
        rows = [*s.obstacles, s.start, s.goal]
        digest.update(json.dumps([[round(v, 9) for v in row] for row in rows]).encode())
    assert digest.hexdigest()[:16] == SUITE_DIGESTS[env_id]
