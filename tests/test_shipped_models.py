"""The shipped PPO models load by name and act on their tasks."""

import gymnasium as gym
import pytest

pytest.importorskip("stable_baselines3")

from mca_gym import baselines  # noqa: E402
from mca_gym.evaluation import run_episode  # noqa: E402


@pytest.mark.parametrize("name", ["ppo", "ppo-supervisor"])
def test_shipped_model_loads_and_acts(name):
    env = gym.make(baselines.env_id_for(name, "MCA-LimitCycle-v0"))
    policy = baselines.make_policy(name, env)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs, deterministic=True)
    assert env.action_space.contains(action)
    record = run_episode(env, policy, seed=1)
    assert record.metrics.steps > 0


def test_a_model_on_the_wrong_task_is_a_clear_error():
    from mca_gym.baselines.ppo import SHIPPED, load_ppo

    with pytest.raises(ValueError, match="evaluate it on the task it was trained on"):
        load_ppo(SHIPPED["ppo"], env=gym.make("MCA-LimitCycle-Supervisor-v0"))


@pytest.mark.parametrize("name", ["ppo", "ppo-supervisor"])
def test_shipped_models_carry_their_normalisation_inside_the_policy(name):
    """Plain PPO.load is the whole model: no statistics beside it or in it; a normalised run's are in its policy."""
    import yaml
    from mca_gym.baselines.normalized import NormalizedFlatten
    from mca_gym.baselines.ppo import SHIPPED, read_manifest
    from stable_baselines3 import PPO

    zip_path = SHIPPED[name]
    config = yaml.safe_load(zip_path.with_name(zip_path.stem + "_config.yaml").read_text())
    manifest, statistics = read_manifest(zip_path)
    assert not manifest["normalized"] and statistics is None
    assert not list(zip_path.parent.glob("*.pkl"))
    trained_normalised = bool(config["hyperparams"].get("normalize", False))
    extractor = PPO.load(zip_path, device="cpu").policy.features_extractor
    assert isinstance(extractor, NormalizedFlatten) == trained_normalised
    assert config["env_id"] == baselines.env_id_for(name, "MCA-LimitCycle-v0")


@pytest.mark.parametrize("name", ["ppo", "ppo-supervisor"])
def test_plain_ppo_load_acts_on_the_envs_own_observations(name):
    """The actions of plain ``PPO.load`` are those of ``load_ppo`` (the evaluation's policy) on raw observations."""
    import gymnasium as gym
    import numpy as np
    from mca_gym.baselines.ppo import SHIPPED, load_ppo
    from stable_baselines3 import PPO

    env_id = baselines.env_id_for(name, "MCA-LimitCycle-v0")
    envs = gym.make_vec(env_id, num_envs=8)
    obs, _ = envs.reset(seed=3)
    plain, ours = PPO.load(SHIPPED[name], device="cpu"), load_ppo(SHIPPED[name], env=envs)
    for _ in range(50):
        action = plain.predict(obs, deterministic=True)[0]
        assert np.array_equal(action, ours.predict(obs)[0])
        obs = envs.step(action)[0]


@pytest.fixture
def one_torch_thread():
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # train.evaluate's default
    yield
    torch.set_num_threads(threads)


@pytest.mark.parametrize("name", ["ppo", "ppo-supervisor"])
def test_an_observation_gets_the_same_action_alone_or_in_any_batch(name, one_torch_thread):
    import numpy as np
    from mca_gym.baselines.ensemble import EnsemblePolicy
    from mca_gym.baselines.ppo import MIN_ROWS, padded

    envs = gym.make_vec(baselines.env_id_for(name, "MCA-LimitCycle-v0"), num_envs=24)
    policy = baselines.make_policy(name, envs)
    envs.reset(seed=7)
    for _ in range(25):
        obs, *_ = envs.step(envs.action_space.sample())
    whole = policy.predict(obs, deterministic=True)[0]
    for size in (1, 2, 3, 5, 8, 13):
        for lo in range(0, 24 - size, 5):
            np.testing.assert_array_equal(
                policy.predict(obs[lo : lo + size], deterministic=True)[0], whole[lo : lo + size]
            )
    alone = policy.predict(obs[4], deterministic=True)[0]
    assert np.shape(alone) == np.shape(whole[4]) and np.array_equal(alone, whole[4])
    ensemble = EnsemblePolicy([policy] * 3)  # its forward passes are padded too
    np.testing.assert_array_equal(ensemble.predict(obs[:2])[0], ensemble.predict(obs)[0][:2])
    batch, n = padded(obs[:3])
    assert n == 3 and batch.shape == (MIN_ROWS, obs.shape[1]) and (batch[3:] == obs[2]).all()
    assert padded(obs)[0].shape == obs.shape


def test_the_flat_ppo_gives_the_same_records_for_any_number_of_worlds(one_torch_thread):
    from mca_gym.evaluation import run_episodes

    seeds = list(range(300, 306))
    by_size = {}
    for n in (1, 6):
        envs = gym.make_vec("MCA-LimitCycle-v0", num_envs=n, autoreset_mode="Disabled")
        records = run_episodes(envs, baselines.make_policy("ppo", envs), seeds)
        by_size[n] = [(repr(r.metrics), r.trajectory.tolist(), r.v.tolist(), r.w.tolist()) for r in records]
    assert by_size[1] == by_size[6]  # bit for bit


def test_a_radius_margin_of_zero_is_the_shipped_flat_policy(one_torch_thread):
    from mca_gym.baselines.ppo import SHIPPED

    from mca_gym.evaluation import run_episodes

    seeds = list(range(310, 314))
    records = {}
    for name in ("ppo", "ppo-margin:0", "ppo-margin:0.05", f"ppo-margin:0.05:{SHIPPED['ppo']}"):
        envs = gym.make_vec("MCA-LimitCycle-Dense-v0", num_envs=4, autoreset_mode="Disabled")
        records[name] = [
            (repr(r.metrics), r.trajectory.tolist())
            for r in run_episodes(envs, baselines.make_policy(name, envs), seeds)
        ]
    assert records["ppo-margin:0"] == records["ppo"]  # bit for bit
    assert records["ppo-margin:0.05"] != records["ppo"]  # the policy reads the radius and acts on it
    assert records[f"ppo-margin:0.05:{SHIPPED['ppo']}"] == records["ppo-margin:0.05"]  # a zip of one's own


def test_a_radius_margin_raises_the_observed_robot_radius_and_nothing_else():
    import numpy as np
    from mca_gym.baselines.ppo import RadiusMargin

    import mca_gym

    class Seen:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            self.observation = observation
            return np.zeros((len(observation), 2), np.float32), state

    envs = gym.make_vec("MCA-LimitCycle-v0", num_envs=3, config={"generator": {"robot_radius": 0.3}})
    obs, _ = envs.reset(seed=5)
    layout, inner = mca_gym.observation_layout(envs), Seen()
    before = obs.copy()
    RadiusMargin(inner, layout, 0.05).predict(obs)
    np.testing.assert_array_equal(obs, before)  # the caller's array is left alone
    seen = layout.decode(inner.observation)
    np.testing.assert_allclose(seen["robot_radius"], 0.35, atol=1e-6)
    entry = layout.slices["robot_radius"].start
    np.testing.assert_array_equal(np.delete(inner.observation, entry, axis=1), np.delete(obs, entry, axis=1))
    RadiusMargin(inner, layout, 5.0).predict(obs)  # beyond the observation's scale: its bound, not more
    assert (inner.observation[:, entry] == 1.0).all()
    for bad in (-0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="radius margin"):
            RadiusMargin(inner, layout, bad)


def test_a_bad_radius_margin_is_refused_by_name():
    envs = gym.make_vec("MCA-LimitCycle-v0", num_envs=2)
    assert baselines.is_policy("ppo-margin:0.025") and baselines.is_policy("ppo-margin:0")
    assert baselines.is_policy("ppo-margin:0.025:runs/x/model.zip")
    for bad in (
        "ppo-margin",
        "ppo-margin:",
        "ppo-margin:-0.1",
        "ppo-margin:nan",
        "ppo-margin:wide",
        "ppo-margin:0.02:",
    ):
        assert not baselines.is_policy(bad)
    with pytest.raises(ValueError, match="names no model zip"):
        baselines.make_policy("ppo-margin:0.02:", envs)
    with pytest.raises(ValueError, match="the radius margin must be a number of metres >= 0"):
        baselines.make_policy("ppo-margin:-0.1", envs)
