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
