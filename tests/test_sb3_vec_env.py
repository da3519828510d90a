"""mca_gym.make_sb3_vec_env: SB3's VecEnv conventions over the batched core, step for step as gym.make envs."""

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import mca_gym  # noqa: E402

STAND_STILL = np.array([-1.0, 0.0], dtype=np.float32)  # v = 0: the episode can only end by the time limit


def _actions(env_id: str, space: gym.Space, rng: np.random.Generator, n: int) -> np.ndarray:
    """Random actions; on the flat id sub-env 0 stands still, so its episodes end by truncation."""
    if isinstance(space, gym.spaces.Discrete):
        return rng.integers(space.n, size=n)
    actions = rng.uniform(-1.0, 1.0, size=(n, 2)).astype(np.float32)
    actions[:, 0] = np.maximum(actions[:, 0], 0.0)  # forward-biased, so episodes end by contact or the goal
    actions[0] = STAND_STILL
    return actions


@pytest.mark.parametrize(("env_id", "steps"), [("MCA-LimitCycle-v0", 650), ("MCA-LimitCycle-Supervisor-v0", 300)])
def test_steps_resets_and_ending_infos_are_those_of_gym_make_envs(env_id, steps):
    n, seed = 3, 11
    venv = mca_gym.make_sb3_vec_env(env_id, n, seed=seed)
    singles = [gym.make(env_id) for _ in range(n)]
    expected = np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(singles)])
    np.testing.assert_allclose(venv.reset(), expected, atol=1e-5)
    rng = np.random.default_rng(0)
    returns, lengths = np.zeros(n), np.zeros(n, dtype=int)
    endings = {"terminated": 0, "truncated": 0}
    for _ in range(steps):
        actions = _actions(env_id, venv.action_space, rng, n)
        obs, reward, done, infos = venv.step(actions)
        assert reward.dtype == np.float32 and done.dtype == bool
        for i, env in enumerate(singles):
            single_obs, r, terminated, truncated, info = env.step(actions[i])
            returns[i] += r
            lengths[i] += 1
            assert reward[i] == pytest.approx(r, abs=1e-5)
            assert bool(done[i]) == (terminated or truncated)
            if not done[i]:
                assert infos[i] == {}
                np.testing.assert_allclose(obs[i], single_obs, atol=1e-5)
                continue
            endings["truncated" if truncated and not terminated else "terminated"] += 1
            np.testing.assert_allclose(infos[i]["terminal_observation"], single_obs, atol=1e-5)
            assert infos[i]["TimeLimit.truncated"] == (truncated and not terminated)
            assert infos[i]["is_success"] == info["is_success"]
            assert infos[i]["episode"]["l"] == lengths[i]
            assert infos[i]["episode"]["r"] == pytest.approx(returns[i], abs=1e-4)
            next_obs, _ = env.reset()  # same-step reset: the returned observation is the next episode's first
            np.testing.assert_allclose(obs[i], next_obs, atol=1e-5)
            returns[i], lengths[i] = 0.0, 0
    venv.close()
    assert endings["terminated"] >= n
    if env_id == "MCA-LimitCycle-v0":
        assert endings["truncated"] == 1  # sub-env 0 stood still for the 600-step limit


def test_get_attr_gives_each_worlds_scenario_and_shared_attributes():
    venv = mca_gym.make_sb3_vec_env("MCA-LimitCycle-v0", 2, seed=3)
    venv.reset()
    first = gym.make("MCA-LimitCycle-v0")
    first.reset(seed=3)
    scenarios = venv.get_attr("scenario")
    assert len(scenarios) == 2 and scenarios[0] == first.unwrapped.scenario
    assert venv.get_attr("config", indices=1)[0] is venv.venv.config
    with pytest.raises(ValueError, match="share one config"):
        venv.set_attr("config", None)
    venv.close()


@pytest.mark.parametrize("seed", [-1, 1.5, "0"])
def test_a_bad_seed_is_refused_before_a_world_is_built(seed):
    with pytest.raises(ValueError, match="seed"):
        mca_gym.make_sb3_vec_env("MCA-LimitCycle-v0", 2, seed=seed)
    venv = mca_gym.make_sb3_vec_env("MCA-LimitCycle-v0", 2)
    with pytest.raises(ValueError, match="seed"):
        venv.seed(seed)
    venv.close()
