import gymnasium as gym
import numpy as np
import pytest

import mca_gym
from mca_gym.evaluation import run_episode


@pytest.fixture
def env():
    e = gym.make("MCA-LimitCycle-Supervisor-v0")
    e.reset(seed=0)
    return e


@pytest.mark.parametrize("action", [3, -1, 1.5, np.nan, "cw", [0, 1]])
def test_bad_controller_ids_raise(env, action):
    with pytest.raises(ValueError, match="action"):
        env.unwrapped.step(action)


def test_mode_and_switch_penalty_come_from_the_chosen_controller(env):
    modes = [0, 0, 1, 1, 2, 0]
    infos = [env.step(m)[-1] for m in modes]
    assert [i["mode"] for i in infos] == modes
    assert infos[-1]["switches"] == 3
    penalties = [i["reward_terms"]["switch"] for i in infos]
    weight = env.unwrapped.config.reward.switch
    assert weight < 0 and penalties == [0.0, 0.0, weight, 0.0, weight, weight]


def test_the_previous_controller_is_observed_one_hot():
    env = gym.make("MCA-LimitCycle-Supervisor-v0")
    layout = mca_gym.observation_layout(env)
    flat = gym.make("MCA-LimitCycle-v0")
    assert env.observation_space.shape == (mca_gym.observation_layout(flat).size + 3,) == (layout.size,)
    assert "previous_mode" not in mca_gym.observation_layout(flat).decode(flat.reset(seed=0)[0])
    obs, _ = env.reset(seed=0)
    assert not obs[layout.slices["previous_mode"]].any() and layout.decode(obs)["previous_mode"] == -1
    flat_obs, _ = flat.reset(seed=0)
    np.testing.assert_array_equal(obs[: flat_obs.size], flat_obs)  # same sensing, same scenario
    for mode in (2, 2, 0, 1):
        obs, *_ = env.step(mode)
        np.testing.assert_array_equal(obs[layout.slices["previous_mode"]], np.eye(3)[mode])
        assert layout.decode(obs)["previous_mode"] == mode


def _expert_modes_episode(env, seed):
    """Drive ``env`` with the expert's mode choices (read from the supervisor observation)."""
    from mca_gym.policies import ExpertPolicy

    expert = ExpertPolicy.for_env(env)
    obs, _ = env.reset(seed=seed)
    state, start = None, np.ones(1, dtype=bool)
    while True:
        _, state = expert.predict(obs, state, start)
        start[:] = False
        obs, _, terminated, truncated, info = env.step(int(state.modes[0]))
        if terminated or truncated:
            return info, np.array(env.unwrapped.trajectory)


@pytest.mark.parametrize("seed", [3, 11, 42])
def test_the_experts_modes_drive_the_experts_path(seed):
    """Avoidance turns around the MCA supervisor's obstacle with its escape radius, so the expert's
    mode choices as actions reproduce the expert's own (v, w) path on the flat task."""
    from mca_gym.policies import ExpertPolicy

    supervised, path = _expert_modes_episode(gym.make("MCA-LimitCycle-Supervisor-v0"), seed)
    reference = run_episode(gym.make("MCA-LimitCycle-v0"), ExpertPolicy(), seed=seed)
    assert supervised["is_success"] and reference.metrics.success
    assert supervised["switches"] == reference.metrics.switches > 0
    # the flat task's float32 action rounds (v, w) by ~1e-7: the paths agree to far below a millimetre
    assert path.shape == reference.trajectory.shape
    np.testing.assert_allclose(path, reference.trajectory, atol=1e-4)


def test_avoidance_controller_orbits_the_nearest_obstacle():
    env = gym.make("MCA-LimitCycle-Supervisor-v0")
    env.reset(options={"scenario": {"obstacles": [[5.0, 5.0, 0.5]], "start": [3.6, 5.0, 1.57], "goal": [9.0, 5.0]}})
    radii = []
    for _ in range(150):
        *_, info = env.step(1)
        x, y, _ = env.unwrapped.pose
        radii.append(np.hypot(x - 5.0, y - 5.0))
    assert not info["collision"]
    assert np.mean(radii[-50:]) == pytest.approx(0.5 + 0.2 + 0.2, abs=0.05)  # R_c = r + R_R + M_s


class _AttractionOnly:
    """Always picks the attraction controller."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.int64(0), state


def test_attraction_only_reaches_a_free_goal():
    env = gym.make("MCA-LimitCycle-Supervisor-v0", scenario={"obstacles": [], "start": [1, 5, 0], "goal": [8, 5]})
    record = run_episode(env, _AttractionOnly())
    assert record.metrics.success and record.metrics.switches == 0
