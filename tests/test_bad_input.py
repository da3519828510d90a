import math

import gymnasium as gym
import numpy as np
import pytest

from mca_gym import Scenario, load_scenarios, make_env_config
from mca_gym.envs import MCALimitCycleEnv

GOOD = {"obstacles": [[5.0, 5.0, 0.5]], "start": [1.0, 5.0, 0.0], "goal": [9.0, 5.0]}


@pytest.fixture
def env():
    e = gym.make("MCA-LimitCycle-v0")
    e.reset(seed=0)
    return e


@pytest.mark.parametrize(
    "action, message",
    [
        (np.array([np.nan, 0.0]), "finite"),
        (np.array([0.0, np.inf]), "finite"),
        (np.array([0.0, -np.inf]), "finite"),
        (np.zeros(3), "shape"),
        (np.zeros((1, 2)), "shape"),
        ("fast", "real numbers"),
        (None, "real numbers"),
        (np.array([1 + 2j, 0.0]), "real numbers"),
        ([10**400, 0.0], "real numbers"),
        (np.array([True, False]), "real numbers"),
    ],
)
def test_bad_actions_raise_value_error_naming_the_action(env, action, message):
    with pytest.raises(ValueError, match=message):
        env.unwrapped.step(action)


def test_out_of_range_action_is_clipped(env):
    env.unwrapped.step(np.array([5.0, -5.0]))
    info = env.unwrapped.step(np.array([5.0, -5.0]))[-1]
    assert info["path_length"] > 0.0


def test_step_before_reset_is_a_clear_error():
    with pytest.raises(RuntimeError, match="reset"):
        MCALimitCycleEnv().step(np.zeros(2))


@pytest.mark.parametrize(
    "change, message",
    [
        ({"start": [5.2, 5.0, 0.0]}, "start .* inside obstacle 0"),
        ({"goal": [5.0, 5.6]}, "goal .* inside obstacle 0"),
        ({"obstacles": [[5.0, 5.0, 0.0]]}, "radius 0.0"),
        ({"obstacles": [[5.0, 5.0, -1.0]]}, "radius -1.0"),
        ({"obstacles": [[5.0, math.nan, 0.5]]}, "finite"),
        ({"start": [1.0, 5.0, math.nan]}, "finite"),
        ({"goal": [math.inf, 5.0]}, "finite"),
        ({"goal": [12.0, 5.0]}, "outside the bounds"),
        ({"start": [-1.0, 5.0, 0.0]}, "outside the bounds"),
        ({"bounds": [0, 0, -1, 10]}, "xmin < xmax"),
        ({"robot_radius": -0.2}, "robot_radius"),
        ({"obstacles": [[5.0, 5.0]]}, r"obstacles\[0\]"),
        ({"start": [1.0, 5.0]}, "start"),
        ({"obstacles": "none"}, "obstacles must be a list"),
        ({"goal": ["a", 5.0]}, "goal"),
        ({"colour": "red"}, "unknown scenario key"),
    ],
)
def test_malformed_scenarios_raise_clear_errors(env, change, message):
    with pytest.raises(ValueError, match=message):
        env.reset(options={"scenario": {**GOOD, **change}})


def test_missing_scenario_key():
    with pytest.raises(ValueError, match="missing required key"):
        Scenario.from_dict({"obstacles": [], "start": [1, 1, 0]})


def test_unknown_scenario_name(env):
    with pytest.raises(ValueError, match="unknown scenario name 'nope'"):
        env.reset(options={"scenario": "nope"})


def test_unknown_reset_option(env):
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"scenaro": GOOD})


@pytest.mark.parametrize(
    "config, message",
    [
        ({"robt": {}}, r"unknown config key\(s\) \['robt'\]"),
        ({"robot": {"vmax": 1.0}}, r"robot.vmax"),
        ({"robot": {"v_max": -1.0}}, r"RobotConfig.v_max must lie in \[1e-06, 1e\+06\], got -1"),
        ({"dt": 0.0}, r"dt must lie in \[1e-06, 1e\+06\]"),
        ({"density": "sparse"}, "density must be one of"),
        ({"generator": {"radius": [1.0, 0.5]}}, r"radius must be \(lo, hi\) with lo <= hi"),
        ({"sensor": 5}, "expected a mapping"),
    ],
)
def test_bad_config_raises(config, message):
    with pytest.raises(ValueError, match=message):
        make_env_config(config)


def test_bad_config_through_gym_make():
    with pytest.raises(ValueError, match="unknown config key"):
        gym.make("MCA-LimitCycle-v0", config={"reward": {"colision": -1.0}})


def test_obstacle_too_large_for_observation(env):
    with pytest.raises(ValueError, match="radius_scale"):
        env.reset(
            options={"scenario": {**GOOD, "obstacles": [[5.0, 5.0, 2.5]], "start": [1.0, 1.0, 0.0], "goal": [9.0, 9.0]}}
        )


def test_bad_render_mode():
    with pytest.raises(ValueError, match="render_mode"):
        MCALimitCycleEnv(render_mode="window")


def test_scenario_file_errors(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_scenarios(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_scenarios(bad)
    wrong = tmp_path / "wrong.json"
    wrong.write_text('[{"obstacles": [], "start": [1, 1, 0], "goal": [20, 1]}]')
    with pytest.raises(ValueError, match="scenario 0: goal"):
        load_scenarios(wrong)
