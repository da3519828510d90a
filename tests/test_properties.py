"""Property-based tests over every public entry point: only the documented exceptions, and nothing changed.

Each input is drawn from a mix of plausible and hostile values (wrong types, huge integers,
NaN and inf, complex numbers, nested junk, non-string keys). Every entry point must either
accept it or raise ``ValueError``; after a rejection the env must run exactly as a twin that never
saw the input. The budget per test is ``MCA_HYPOTHESIS_EXAMPLES`` (small by default; the large
run is ``MCA_HYPOTHESIS_EXAMPLES=10000 python -m pytest tests/test_properties.py``). Failing
examples are kept in ``tests/hypothesis_examples`` and replayed first.
"""

import math
import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.database import DirectoryBasedExampleDatabase

from mca_gym import Scenario, load_scenarios, make_env_config, save_scenarios
from mca_gym.config import EnvConfig

settings.register_profile(
    "mca",
    max_examples=int(os.environ.get("MCA_HYPOTHESIS_EXAMPLES", "40")),
    deadline=None,
    database=DirectoryBasedExampleDatabase(str(Path(__file__).parent / "hypothesis_examples")),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.load_profile("mca")

ENV_ID = "MCA-LimitCycle-v0"
GOOD = {"obstacles": [[5.0, 5.0, 0.5]], "start": [1.0, 5.0, 0.0], "goal": [9.0, 5.0]}

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-20, 20),
    st.integers(-(10**6), 10**6),
    st.integers(10**300, 10**400),
    st.complex_numbers(allow_nan=False, max_magnitude=10),
    st.booleans(),
)
scalars = st.one_of(numbers, st.none(), st.text(max_size=5), st.binary(max_size=5))
junk = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5),
        st.tuples(inner, inner),
        st.dictionaries(st.one_of(st.text(max_size=8), st.integers(), st.none()), inner, max_size=4),
    ),
    max_leaves=12,
)
points = st.lists(st.one_of(st.floats(-1, 11), numbers), min_size=0, max_size=4)
scenario_dicts = st.fixed_dictionaries(
    {},
    optional={
        "obstacles": st.one_of(st.lists(points, max_size=4), junk),
        "start": st.one_of(points, junk),
        "goal": st.one_of(points, junk),
        "robot_radius": st.one_of(st.floats(0.01, 3), numbers, junk),
        "bounds": st.one_of(st.just([0.0, 0.0, 10.0, 10.0]), points, junk),
        "name": st.one_of(st.text(max_size=5), junk),
        "nme": junk,
    },
)
scenarios = st.one_of(scenario_dicts, st.builds(lambda d: {**GOOD, **d}, scenario_dicts), junk, st.text(max_size=20))
config_fields = {
    "dt": numbers,
    "substeps": numbers,
    "goal_radius": numbers,
    "density": st.one_of(st.sampled_from(["default", "dense", "sparse"]), junk),
    "robot": st.dictionaries(st.sampled_from(["v_max", "w_max", "a_max", "alpha_max", "vmax"]), numbers, max_size=3),
    "sensor": st.dictionaries(
        st.sampled_from(["n_obstacles", "n_beams", "lidar_range", "goal_range", "radius_scale"]), numbers, max_size=3
    ),
    "reward": st.dictionaries(
        st.sampled_from(["progress", "time", "collision", "goal", "switch"]), scalars, max_size=3
    ),
    "generator": st.dictionaries(
        st.sampled_from(["bounds", "n_obstacles", "radius", "path_clearance", "edge_margin", "max_tries", "obstruct"]),
        st.one_of(numbers, points, junk),
        max_size=3,
    ),
    "render": st.dictionaries(st.sampled_from(["size", "safety_margin"]), numbers, max_size=2),
}
configs = st.one_of(st.fixed_dictionaries({}, optional=config_fields), junk)
actions = st.one_of(
    st.lists(numbers, min_size=0, max_size=3),
    st.builds(np.array, st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=3)),
    st.builds(
        lambda a, dt: np.asarray(a).astype(dt),
        st.lists(st.floats(-2, 2), min_size=2, max_size=2),
        st.sampled_from([np.float32, np.float64, np.int64, np.bool_, np.complex128]),
    ),  # fmt: skip
    junk,
)


def rollout(env, steps=8, seed=None):
    """A short good episode: the observations and rewards of fixed actions after ``reset(seed)``."""
    out = [env.reset(seed=seed)[0]] if seed is not None else []
    for k in range(steps):
        obs, reward, terminated, truncated, _ = env.step(np.array([0.5, 0.3 * math.sin(k)], np.float32))
        out += [obs, np.float64(reward)]
        if terminated or truncated:
            break
    return out


def same(a, b):
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def refused(call):
    """Run ``call``; True if it raised ValueError (any other exception fails the test)."""
    try:
        call()
    except ValueError as err:
        assert str(err), "a ValueError must say what is wrong"
        return True
    return False


@given(configs)
@example({"substeps": 2.0})
@example({"reward": {"goal": None}})
@example({"generator": {"path_clearance": math.nan}})
@example({"sensor": {"n_obstacles": 0}})
@example({"dt": 10**400})
@example({1: 2})
@example({"robot": {"v_max": 2.225073858507203e-309}})  # subnormal: 1 / v_max overflowed in the observation
@example({"generator": {"path_clearance": 3.0}})  # no map can be drawn: refused at make, not at the first reset
def test_configs_are_accepted_whole_or_refused(config):
    if refused(lambda: make_env_config(config)):
        assert refused(lambda: gym.make(ENV_ID, config=config))
        return
    if refused(lambda: gym.make(ENV_ID, config=config)):  # settings the generator cannot draw a map with
        return
    env = gym.make(ENV_ID, config=config)  # an accepted config runs
    env.reset(seed=0)
    assert np.all(np.isfinite(rollout(env, steps=3)[0]))


@given(scenarios)
@example({**GOOD, "start": [10**400, 5, 0]})
@example({**GOOD, 3: 1})
@example({**GOOD, "goal": [1e300, 5.0]})
def test_scenarios_are_accepted_or_refused(spec):
    try:
        scenario = Scenario.from_dict(spec) if isinstance(spec, dict) else None
    except ValueError:
        return
    if scenario is not None:
        assert Scenario.from_dict(scenario.to_dict()) == scenario  # accepted ones round-trip exactly


@pytest.fixture(scope="module")
def twins():
    """Two envs with the same history; the first one sees the hostile inputs."""
    return gym.make(ENV_ID), gym.make(ENV_ID)


@given(options=st.one_of(st.fixed_dictionaries({}, optional={"scenario": scenarios}), junk), seed=junk)
@example(options={"scenario": {**GOOD, "obstacles": [[5.0, 5.0, 3.0]], "goal": [9.5, 9.5]}}, seed=None)
@example(options=[1], seed=None)
@example(options={1: 2}, seed=None)
@example(options=None, seed=-1)
def test_a_refused_reset_changes_nothing(twins, options, seed):
    hostile, twin = twins
    for env in twins:
        env.reset(seed=3)
        env.step(np.array([0.2, 0.1], np.float32))
    if refused(lambda: hostile.reset(seed=seed, options=options)):
        assert same(rollout(hostile), rollout(twin))  # the episode goes on as if nothing was asked
        assert same(rollout(hostile, seed=7), rollout(twin, seed=7))


@given(action=actions)
@example(action=np.array([1 + 2j, 0]))
@example(action=[10**400, 0.0])
@example(action=np.array([True, False]))
def test_a_refused_action_steps_nothing(twins, action):
    hostile, twin = twins
    for env in twins:
        env.reset(seed=5)
    if refused(lambda: hostile.step(action)):
        assert same(rollout(hostile), rollout(twin))


@given(config=configs, options=junk)
def test_a_first_reset_refused_leaves_a_working_env(config, options):
    try:
        env = gym.make(ENV_ID, config=config)
    except ValueError:
        return
    if refused(lambda: env.reset(options=options)):
        with pytest.raises(RuntimeError, match="reset"):
            env.unwrapped.step(np.zeros(2, np.float32))  # never reset: a clear error, not a half state
    assert same(rollout(env, seed=1), rollout(gym.make(ENV_ID, config=config), seed=1))


@pytest.fixture(scope="module")
def vector_twins():
    return gym.make_vec(ENV_ID, num_envs=3), gym.make_vec(ENV_ID, num_envs=3)


def vector_rollout(env, steps=6):
    out = []
    for k in range(steps):
        obs, reward, terminated, truncated, _ = env.step(np.full((3, 2), [0.5, 0.2 * k], np.float32))
        out += [obs, reward, terminated, truncated]
    return out


@given(
    options=st.one_of(
        st.fixed_dictionaries(
            {}, optional={"scenarios": st.one_of(st.lists(scenarios, min_size=3, max_size=3), junk), "reset_mask": junk}
        ),
        junk,
    ),
    seed=junk,
    action=st.one_of(actions, st.builds(np.array, st.lists(st.lists(numbers, min_size=2, max_size=2), max_size=4))),
)
def test_the_vector_env_refuses_without_changing_a_world(vector_twins, options, seed, action):
    hostile, twin = vector_twins
    for env in vector_twins:
        env.reset(seed=11)
    if refused(lambda: hostile.reset(seed=seed, options=options)):
        assert same(vector_rollout(hostile), vector_rollout(twin))
    for env in vector_twins:
        env.reset(seed=12)
    if refused(lambda: hostile.step(action)):
        assert same(vector_rollout(hostile), vector_rollout(twin))


@given(st.one_of(st.binary(max_size=200), st.text(max_size=200), junk.map(repr)))
@example(b"[" * 100_000 + b"]" * 100_000)
@example(b"\xff\xfe")
def test_scenario_files_load_or_are_refused(tmp_path_factory, content):
    path = tmp_path_factory.mktemp("files") / "s.json"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    try:
        loaded = load_scenarios(path)
    except ValueError:
        return
    assert save_scenarios(path, loaded) and load_scenarios(path) == loaded


@given(st.integers(0, 2_000_000), st.integers(0, 255))
def test_damaged_model_files_are_refused(tmp_path_factory, position, value):
    """A byte changed or a file cut short: load_ppo loads it or raises ValueError, nothing else."""
    pytest.importorskip("stable_baselines3")
    from mca_gym.baselines.ppo import SHIPPED, load_ppo

    data = bytearray(SHIPPED["ppo"].read_bytes())
    path = tmp_path_factory.mktemp("models") / "m.zip"
    if value % 2:
        data = data[: position % len(data)]
    else:
        data[position % len(data)] = value
    path.write_bytes(bytes(data))
    try:
        load_ppo(path)
    except ValueError as err:
        assert str(path) in str(err)


def test_the_default_config_is_the_dataclass_defaults():
    assert make_env_config() == EnvConfig()
