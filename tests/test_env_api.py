import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mca_gym


def test_gymnasium_check_env_without_warnings(spec):
    env = spec.make().unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    assert [str(w.message) for w in caught] == []


def test_gymnasium_check_env_render(spec):
    env = spec.make(render_mode="rgb_array").unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught] == []


def test_sb3_check_env(spec):
    sb3_env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_env_checker.check_env(spec.make().unwrapped, warn=True)
    assert [str(w.message) for w in caught] == []


def test_make_with_passive_checker(spec):
    env = gym.make(spec.id, disable_env_checker=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        obs, info = env.reset(seed=1)
        for _ in range(50):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert env.observation_space.contains(obs)
            if terminated or truncated:
                obs, info = env.reset()
    assert [str(w.message) for w in caught] == []
    env.close()


@pytest.mark.parametrize("env_id", ["MCA-LimitCycle-v0", "MCA-LimitCycle-Supervisor-v0"])
def test_info_keys_and_types_stable(env_id):
    env = gym.make(env_id)
    _, info0 = env.reset(seed=0)
    types = {k: type(v) for k, v in info0.items()}
    keys = {"is_success", "collision", "out_of_bounds", "distance_to_goal", "path_length", "min_clearance"}
    # the flat task's controller facts belong to the policy; the supervisor task's action is the mode
    controller = {"mode", "switches", "lyapunov", "avoided"} if "Supervisor" in env_id else set()
    assert set(info0) == keys | controller | {"reward_terms"}
    for _ in range(30):
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert {k: type(v) for k, v in info.items()} == types
        assert reward == pytest.approx(sum(info["reward_terms"].values()))
        if terminated or truncated:
            break


def test_registration_is_idempotent():
    before = len(gym.registry)
    mca_gym.register_envs()
    mca_gym.register_envs()
    assert len(gym.registry) == before


def test_make_with_module_prefix_without_import():
    code = "import gymnasium as gym; e = gym.make('mca_gym:MCA-LimitCycle-v0'); e.reset(seed=0); print(e.spec.id)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "MCA-LimitCycle-v0"


def test_env_package_does_not_import_training_stack():
    code = (
        "import sys, mca_gym, mca_gym.render, mca_gym.envs; "
        "print('torch' in sys.modules, 'stable_baselines3' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_pickle_round_trip(spec):
    env = spec.make()
    env.reset(seed=3)
    clone = pickle.loads(pickle.dumps(env))
    env.action_space.seed(0)
    a = env.action_space.sample()
    obs1, r1, *_ = env.step(a)
    obs2, r2, *_ = clone.step(a)
    np.testing.assert_array_equal(obs1, obs2)
    assert r1 == r2


def test_render_rgb_array_shape_and_dtype():
    env = gym.make("MCA-LimitCycle-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    assert frame.shape == (512, 512, 3) and frame.dtype == np.uint8
    assert frame.std() > 0  # something is drawn
    env.close()
    env.close()


def test_frames_draw_the_lidar_border_and_start_when_asked():
    frames = {}
    for lidar in (True, False):
        env = gym.make("MCA-LimitCycle-v0", render_mode="rgb_array", config={"render": {"lidar": lidar}})
        env.reset(seed=0)
        env.step(np.zeros(2, np.float32))
        frames[lidar] = env.render()
    assert frames[True].shape == frames[False].shape
    assert (frames[True] != frames[False]).any(axis=-1).sum() > 500  # the beams
    assert frames[False][0, :, :].max() < 100 and frames[False][:, 0, :].max() < 100  # the dark arena border


def test_render_human_headless():
    env = gym.make("MCA-LimitCycle-v0", render_mode="human", scenario="report-two-obstacles")
    env.reset()
    env.step(np.array([1.0, 0.0], dtype=np.float32))
    assert env.render() is None
    env.close()


def test_named_scenario_by_option_and_by_dict():
    env = gym.make("MCA-LimitCycle-v0")
    env.reset(options={"scenario": "report-one-obstacle"})
    assert env.unwrapped.scenario.name == "report-one-obstacle"
    custom = {"obstacles": [[5.0, 5.0, 0.5]], "start": [1.0, 5.0, 0.0], "goal": [9.0, 5.0]}
    obs, _ = env.reset(options={"scenario": custom})
    assert env.unwrapped.scenario.obstacles == ((5.0, 5.0, 0.5),)
    decoded = mca_gym.observation_layout(env).decode(obs)
    np.testing.assert_allclose(decoded["goal"], [8.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(decoded["obstacles"][0], [4.0, 0.0, 0.5], atol=1e-5)
