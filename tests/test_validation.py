"""The validation layer's refusals, and what must hold after them (nothing changed, nothing lost)."""

import json
import math
import os
import subprocess
import sys
import zipfile

import gymnasium as gym
import numpy as np
import pytest

from mca_gym import Scenario, load_scenarios, make_env_config, save_scenarios
from mca_gym.io import atomic_write_text, remove_stale_temporaries
from mca_gym.validation import Interval, action_array, integer, keys, real

GOOD = {"obstacles": [[5.0, 5.0, 0.5]], "start": [1.0, 5.0, 0.0], "goal": [9.0, 5.0]}


@pytest.mark.parametrize(
    "config, message",
    [
        ({"substeps": 2.0}, r"EnvConfig.substeps must be an integer, got 2.0"),
        ({"sensor": {"n_beams": "32"}}, r"SensorConfig.n_beams must be an integer"),
        ({"reward": {"goal": None}}, r"RewardConfig.goal must be a real number, got None"),
        ({"reward": {"collision": math.inf}}, r"RewardConfig.collision must be a finite number"),
        ({"generator": {"path_clearance": math.nan}}, r"GeneratorConfig.path_clearance must be a finite number"),
        ({"render": {"size": 0}}, r"RenderConfig.size must be an integer in \[16, 8192\], got 0"),
        ({"dt": 11.0}, r"v_max \* dt = 5.5 m in one step, beyond its lidar range"),
        ({"dt": 10**400}, r"too large for a float"),
        ({"robot": {"v_max": 1e-320}}, r"RobotConfig.v_max must lie in \[1e-06, 1e\+06\]"),
        ({2: 1}, r"config keys must be strings"),
        ({"generator": {"radius": (0.3, 2.5)}}, r"beyond sensor.radius_scale"),
        ({"generator": {"bounds": (0, 0, 1, 1)}}, r"leave no room for start and goal"),
        ({"generator": {"min_start_goal_distance": 20.0}}, r"exceeds the longest start-goal distance"),
        ({"generator": {"n_obstacles": (3.5, 8)}}, r"GeneratorConfig.n_obstacles\[0\] must be an integer"),
        ({"generator": {"bounds": "0 0 10 10"}}, r"GeneratorConfig.bounds must be a list of 4 numbers"),
        ({"density": ["dense"]}, r"density must be one of"),
    ],
)
def test_config_refusals_name_the_field_the_value_and_the_range(config, message):
    with pytest.raises(ValueError, match=message):
        make_env_config(config)
    with pytest.raises(ValueError, match=message):
        gym.make("MCA-LimitCycle-v0", config=config)


@pytest.mark.parametrize(
    ("check", "message"),
    [
        (lambda: real(1.0000001, "p", Interval(0.0, 1.0)), r"p must lie in \[0, 1\], got 1.0000001$"),
        (lambda: real(0.30000000000000004, "q", Interval(0.0, 0.3)), r"\[0, 0.3\], got 0.30000000000000004$"),
        (lambda: real(-1.0, "v", Interval(1e-6, 1e6)), r"\[1e-06, 1e\+06\], got -1$"),
        (lambda: integer(0, "n", Interval(1, 2**20)), r"n must be an integer in \[1, 1048576\], got 0$"),
    ],
)
def test_a_refused_value_never_prints_like_the_bound_it_breaks(check, message):
    with pytest.raises(ValueError, match=message):
        check()


def test_the_suggested_largest_dt_is_itself_accepted():
    config = {"dt": 2.0, "robot": {"v_max": 3.0}, "sensor": {"lidar_range": 5.0}}
    with pytest.raises(ValueError, match="use dt <= ") as refused:
        make_env_config(config)
    longest = float(str(refused.value).rsplit("use dt <= ", 1)[1].split()[0])
    assert make_env_config({**config, "dt": longest}).dt == longest  # printed in full, not rounded up


def test_generator_settings_that_draw_no_map_are_refused_at_make():
    for make in (gym.make, lambda *a, **k: gym.make_vec(*a, num_envs=2, **k)):
        with pytest.raises(ValueError, match="draw no feasible scenario"):
            make("MCA-LimitCycle-v0", config={"generator": {"path_clearance": 3.0}})
    fixed = gym.make("MCA-LimitCycle-v0", config={"generator": {"path_clearance": 3.0}}, scenario="report-one-obstacle")
    assert fixed.reset()[0].shape == (58,)  # a fixed scenario needs no generator


def test_an_env_without_obstacle_slots_observes_and_the_expert_refuses_it():
    env = gym.make("MCA-LimitCycle-v0", config={"sensor": {"n_obstacles": 0}})
    obs, _ = env.reset(seed=0)
    assert obs.shape == (6 + 32,) and np.all(np.isfinite(env.step(np.zeros(2, np.float32))[0]))
    from mca_gym.baselines import make_policy

    with pytest.raises(ValueError, match="n_obstacles = 0"):
        make_policy("expert", env)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"start": [10**400, 5.0, 0.0]}, r"start \(\[x, y, theta\]\)\[0\] = .* too large for a float"),
        ({"goal": [2e6, 5.0]}, r"goal \(\[x, y\]\)\[0\] must lie in \[-1e\+06, 1e\+06\]"),
        ({"obstacles": [[5.0, 5.0, True]]}, r"must be a real number, got True"),
        ({"name": 3}, r"name must be a string"),
        ({7: 1}, r"scenario keys must be strings"),
        ({"obstacles": "[[5, 5, 1]]"}, r"obstacles must be a list"),
    ],
)
def test_scenario_refusals(change, message):
    with pytest.raises(ValueError, match=message):
        Scenario.from_dict({**GOOD, **change})


def test_refused_options_and_seeds():
    env = gym.make("MCA-LimitCycle-v0")
    for options, message in (([("scenario", GOOD)], "must be a dict"), ({None: 1}, "keys must be strings")):
        with pytest.raises(ValueError, match=message):
            env.reset(options=options)
    for seed in (-1, 1.5, "0", True):
        with pytest.raises(ValueError, match="seed must be an integer"):
            env.reset(seed=seed)
    assert env.reset(seed=np.int64(3))[0].shape == (58,)  # numpy integers are seeds


def test_a_reset_the_generator_gives_up_on_leaves_the_rng_as_it_was():
    """A draw that fails must not advance the generator: the next reset is a twin's.

    With 4 tries per reset, the check at make draws a map and about 1 reset in 7 draws none.
    """
    config = {"generator": {"max_tries": 4}}
    env, twin = gym.make("MCA-LimitCycle-v0", config=config), gym.make("MCA-LimitCycle-v0", config=config)
    for first in range(1000, 1100):  # a seed the generator draws a map for
        try:
            env.reset(seed=first)
        except RuntimeError:
            continue
        twin.reset(seed=first)
        break
    failed = 0
    for seed in [None, *range(40)]:
        try:
            env.reset(seed=seed)
        except RuntimeError:
            failed += 1
            twin_state = twin.unwrapped.np_random.bit_generator.state
            assert env.unwrapped.np_random.bit_generator.state == twin_state
            continue
        twin.reset(seed=seed)
    assert failed > 0
    vec, vec_twin = (gym.make_vec("MCA-LimitCycle-v0", num_envs=4, config=config) for _ in range(2))
    for seed in range(100, 200):
        try:
            vec.reset(seed=seed)
        except RuntimeError:
            continue
        vec_twin.reset(seed=seed)
        break
    for seed in range(40):
        try:
            vec.reset(seed=seed)
        except RuntimeError:
            assert all(
                a.bit_generator.state == b.bit_generator.state
                for a, b in zip(vec.unwrapped._rngs, vec_twin.unwrapped._rngs, strict=True)
            )
            break
        vec_twin.reset(seed=seed)
    else:
        pytest.fail("no vector reset failed")


def test_optimal_length_is_zero_when_the_start_is_in_the_goal_region():
    scenario = Scenario.from_dict({"obstacles": [], "start": [5.0, 5.0, 0.0], "goal": [5.05, 5.0]})
    assert scenario.optimal_length(0.2) == 0.0


def test_scenario_files_refuse_folders_and_save_dicts_and_names(tmp_path):
    with pytest.raises(ValueError, match="is a folder"):
        load_scenarios(tmp_path)
    path = save_scenarios(tmp_path / "s.json", [GOOD, "report-one-obstacle"])
    loaded = load_scenarios(path)
    assert loaded[0] == Scenario.from_dict(GOOD) and loaded[1].name == "report-one-obstacle"
    with pytest.raises(ValueError, match="scenario 0: scenario is missing required key"):
        save_scenarios(tmp_path / "t.json", [{"obstacles": []}])
    assert not (tmp_path / "t.json").exists()


def test_temporaries_of_killed_writers_are_cleaned_on_the_next_write(tmp_path):
    target = tmp_path / "f.json"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".f.json.{int(dead.stdout)}.abc123.tmp"
    alive = tmp_path / f".f.json.{os.getppid()}.def456.tmp"  # a running writer's file is kept
    other = tmp_path / f".g.json.{int(dead.stdout)}.ghi789.tmp"
    for p in (stale, alive, other):
        p.write_text("partial")
    atomic_write_text(target, "whole")
    assert target.read_text() == "whole" and not stale.exists() and alive.exists() and other.exists()
    assert remove_stale_temporaries(tmp_path, every_file=True) == [other]


def test_model_files_missing_their_statistics_are_refused(tmp_path):
    pytest.importorskip("stable_baselines3")
    from mca_gym.baselines.ppo import SHIPPED, STATISTICS, load_ppo

    broken = tmp_path / "m.zip"  # a manifest that promises statistics the zip lacks
    with zipfile.ZipFile(SHIPPED["ppo"]) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            if item.filename not in (STATISTICS, "mca_gym.json"):
                dst.writestr(item, src.read(item))
        dst.writestr("mca_gym.json", json.dumps({"format": 1, "num_timesteps": 1, "normalized": True}))
    with pytest.raises(ValueError, match="normalised observations but holds no vecnormalize.pkl"):
        load_ppo(broken)
    plain = tmp_path / "plain.zip"
    with zipfile.ZipFile(SHIPPED["ppo-supervisor"]) as src, zipfile.ZipFile(plain, "w") as dst:
        for item in src.infolist():
            if item.filename != "mca_gym.json":
                dst.writestr(item, src.read(item))
    with pytest.warns(UserWarning, match="no mca-gym manifest"):
        assert load_ppo(plain).normalizer is None
    broken.write_bytes(b"PK\x03\x04" + b"\0" * 64)
    with pytest.raises(ValueError, match="not a readable model zip"):
        load_ppo(broken)


def test_the_helpers():
    assert real(np.float32(0.5), "x", Interval(0, 1)) == 0.5
    with pytest.raises(ValueError, match=r"x must lie in \(0, 1\], got 0"):
        real(0, "x", Interval(0, 1, low_open=True))
    with pytest.raises(ValueError, match="row\\(s\\) \\[1\\] hold NaN"):
        action_array([[0, 0], [np.nan, 0]], (2, 2), "(num_envs, (v, w))")
    assert keys(None, "options", ["a"]) == {}


def test_a_model_refuses_an_env_whose_observation_means_other_things(tmp_path):
    """Same 58 floats, another sensor: a model saved from one env refuses the other, naming the field."""
    pytest.importorskip("stable_baselines3")
    from mca_gym.baselines import make_policy
    from mca_gym.baselines.ppo import check_observation, load_ppo, observation_config, read_manifest, save_ppo
    from stable_baselines3 import PPO

    import mca_gym

    far = {"config": {"sensor": {"obstacle_range": 16.0}}}
    venv = mca_gym.make_sb3_vec_env("MCA-LimitCycle-v0", 2, env_kwargs=far)
    path = save_ppo(PPO("MlpPolicy", venv, n_steps=8, batch_size=8, device="cpu"), tmp_path / "far.zip")
    venv.close()
    manifest, _ = read_manifest(path)
    assert manifest["observation"]["sensor"]["obstacle_range"] == 16.0
    assert manifest["observation"] == observation_config(gym.make("MCA-LimitCycle-v0", **far))
    assert manifest["observation"] == observation_config(gym.make_vec("MCA-LimitCycle-v0", num_envs=3, **far))
    plain = gym.make("MCA-LimitCycle-v0")
    assert plain.observation_space == gym.make("MCA-LimitCycle-v0", **far).observation_space  # the same floats
    for load in (lambda env: load_ppo(path, env=env), lambda env: make_policy(f"ppo:{path}", env)):
        with pytest.raises(ValueError, match=r"sensor\.obstacle_range 16\.0 \(the env: None\).*--env-kwargs"):
            load(plain)
        with pytest.raises(ValueError, match="obstacle_range"):
            load(gym.make_vec("MCA-LimitCycle-v0", num_envs=2))
        assert load(gym.make("MCA-LimitCycle-v0", **far)) is not None
        assert load(gym.make_vec("MCA-LimitCycle-v0", num_envs=2, **far)) is not None
    assert load_ppo(path).model is not None  # no env, nothing to check
    for shipped in ("ppo", "ppo-supervisor"):  # their records: the registered ids' defaults
        env_id = "MCA-LimitCycle-Supervisor-v0" if shipped == "ppo-supervisor" else "MCA-LimitCycle-v0"
        assert make_policy(shipped, gym.make(env_id)) is not None
        with pytest.raises(ValueError, match=r"sensor\.obstacle_range None \(the env: 16\.0\)"):
            make_policy(shipped, gym.make(env_id, **far))
    older = {"sensor": {k: v for k, v in manifest["observation"]["sensor"].items() if k != "obstacle_range"}}
    check_observation(path, older, plain)  # saved before the field: its default, what the env has
    with pytest.raises(ValueError, match=r"sensor\.obstacle_range None \(the env: 16\.0\)"):
        check_observation(path, older, gym.make("MCA-LimitCycle-v0", **far))
    for broken in ("sensor", {"sensor": [1, 2]}):
        with pytest.raises(ValueError, match="broken observation record"):
            check_observation(path, broken, plain)
    slow = gym.make("MCA-LimitCycle-v0", config={**far["config"], "robot": {"v_max": 0.4}})
    with pytest.raises(ValueError, match=r"robot\.v_max 0\.5 \(the env: 0\.4\)"):
        load_ppo(path, env=slow)
