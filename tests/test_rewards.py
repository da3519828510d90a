"""The reward terms: the shaping terms' formulas, zero in the registered ids, one in both loops."""

import gymnasium as gym
import numpy as np
import pytest

import mca_gym  # noqa: F401
from mca_gym.config import RewardConfig
from mca_gym.rewards import TERMS, narrow_gap_factor, proximity_factor, task_terms, weights_of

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
    weights = RewardConfig(
        progress=2.0, time=-0.05, collision=-7.0, goal=9.0, proximity=-0.3, proximity_distance=0.4, narrow_gap=-0.2
    )
    terms = task_terms(weights_of(weights), 3.0, 2.5, True, False, 0.1, 0.5)
    assert tuple(terms) == TERMS
    assert terms == {
        "progress": 2.0 * 0.5, "time": -0.05, "collision": -7.0, "goal": 0.0, "proximity": -0.3 * 0.75,
        "narrow_gap": -0.2 * 0.5,
    }  # fmt: skip
    assert task_terms(weights_of(weights), 3.0, 3.5, False, True, 1.0, 0.0) == {
        "progress": -1.0, "time": -0.05, "collision": 0.0, "goal": 9.0, "proximity": -0.0, "narrow_gap": -0.0,
    }  # fmt: skip


def _factor(x, y, obstacles, robot_radius=0.2, width=0.8, distance=0.5, valid=None):
    obstacles = np.asarray(obstacles, dtype=float)
    valid = np.ones(len(obstacles), bool) if valid is None else np.asarray(valid)
    centres, radii = np.ascontiguousarray(obstacles[:, :2]), np.ascontiguousarray(obstacles[:, 2])
    return narrow_gap_factor(x, y, centres, radii, valid, robot_radius, width, distance)


def test_narrow_gap_factor_is_one_in_the_gap_and_falls_with_the_detour():
    pair = [(0.0, 0.0, 1.0), (2.6, 0.0, 1.0)]  # surfaces 0.6 m apart, narrower than 2 x 0.2 + 0.8
    assert _factor(1.3, 0.0, pair) == 1.0  # on the segment between the centres
    for h in (0.3, 0.6, 0.8):  # off the gap's middle, along its axis: detour 2 sqrt(1.3^2 + h^2) - 2.6
        detour = 2.0 * np.hypot(1.3, h) - 2.6
        assert _factor(1.3, h, pair) == pytest.approx(max(0.0, 1.0 - detour / 0.5))
        assert _factor(1.3, -h, pair) == _factor(1.3, h, pair)  # either side alike
    assert _factor(1.3, 2.0, pair) == 0.0  # far off: no term
    assert _factor(-1.5, 0.0, pair) == 0.0  # beyond one of the pair on its centre line: detour 3 m
    assert _factor(1.3, 0.0, pair, width=0.2) == 0.0  # the same gap counts as wide at a smaller width
    assert _factor(1.3, 0.0, pair, robot_radius=0.05, width=0.4) == 0.0  # robot size counts: 0.6 >= 0.1 + 0.4
    assert _factor(1.3, 0.0, pair, robot_radius=0.05, width=0.6) == 1.0


def test_narrow_gap_factor_takes_the_nearest_narrow_pair_and_counts_overlaps():
    overlap = [(0.0, 0.0, 1.0), (1.8, 0.0, 1.0)]  # overlapping by 0.2 m: the crease beside them counts
    assert _factor(0.9, 0.5, overlap) == pytest.approx(1.0 - (2.0 * np.hypot(0.9, 0.5) - 1.8) / 0.5)
    three = [(0.0, 0.0, 1.0), (2.6, 0.0, 1.0), (0.0, 2.6, 1.0)]  # two narrow pairs share the first
    assert _factor(1.3, 0.1, three) == _factor(1.3, 0.1, three[:2])  # the pair it is in
    assert _factor(0.1, 1.3, three) == _factor(0.1, 1.3, [three[0], three[2]])
    assert _factor(1.3, 0.0, three, valid=[True, False, True]) == 0.0  # a padded slot is no obstacle
    wide = [(0.0, 0.0, 1.0), (4.0, 0.0, 1.0)]  # 2 m apart: no narrow gap anywhere
    assert _factor(2.0, 0.0, wide) == 0.0 and _factor(2.0, 0.0, [(0.0, 0.0, 1.0)]) == 0.0


def test_registered_ids_have_no_shaping_terms():
    env = gym.make("MCA-LimitCycle-Dense-v0")
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    for _ in range(300):
        _, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        assert info["reward_terms"]["proximity"] == 0.0 and info["reward_terms"]["narrow_gap"] == 0.0
        if terminated or truncated:
            env.reset()


def _lockstep(env_id: str, kwargs: dict, seed: int, rng_seed: int, n: int = 8, steps: int = 400):
    """n single envs and a vector env of n, made with ``kwargs``, stepped with the same forward actions.

    Yields, for every single-env step: (the single env, its index, reward, info, the vector env's
    rewards and info of that step).
    """
    singles = [gym.make(env_id, **kwargs) for _ in range(n)]
    vec = gym.make_vec(env_id, num_envs=n, **kwargs)
    for i, env in enumerate(singles):
        env.reset(seed=seed + i)
    vec.reset(seed=seed)
    rng = np.random.default_rng(rng_seed)
    pending = np.zeros(n, dtype=bool)
    for _ in range(steps):
        actions = rng.uniform(-1.0, 1.0, (n, 2)).astype(np.float32)
        actions[:, 0] = np.abs(actions[:, 0])
        _, rewards, _, _, info_v = vec.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:  # next-step autoreset: the vector env resets this sub-env now
                env.reset()
                pending[i] = False
                continue
            _, reward, terminated, truncated, info = env.step(actions[i])
            yield env, i, reward, info, rewards, info_v
            pending[i] = terminated or truncated


def test_proximity_term_follows_the_clearance_in_the_single_and_the_vector_env():
    shaped = 0
    for env, i, reward, info, rewards, info_v in _lockstep("MCA-LimitCycle-v0", SHAPED, 40, 1):
        term = info["reward_terms"]["proximity"]
        assert term == pytest.approx(-0.5 * max(0.0, 1.0 - _clearance(env) / 0.4), abs=1e-9)
        assert info_v["reward_terms"]["proximity"][i] == term and rewards[i] == pytest.approx(reward, abs=1e-9)
        assert reward == pytest.approx(sum(info["reward_terms"].values()))
        shaped += term < 0.0
    assert shaped > 50  # the term was exercised


def test_narrow_gap_term_follows_the_geometry_in_the_single_and_the_vector_env():
    kwargs = {"config": {"reward": {"narrow_gap": -0.2, "narrow_gap_width": 3.0, "narrow_gap_distance": 1.5}}}
    shaped = 0
    for env, i, reward, info, rewards, info_v in _lockstep("MCA-LimitCycle-Dense-v0", kwargs, 60, 2):
        scenario, (x, y, _) = env.unwrapped.scenario, env.unwrapped.pose
        expected = _factor(x, y, scenario.obstacle_array, scenario.robot_radius, 3.0, 1.5)
        term = info["reward_terms"]["narrow_gap"]
        assert term == -0.2 * expected
        assert info_v["reward_terms"]["narrow_gap"][i] == term and rewards[i] == reward  # bit for bit
        shaped += term < 0.0
    assert shaped > 50  # the term was exercised
