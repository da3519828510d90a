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
def test_shipped_statistics_are_there_exactly_when_the_model_was_trained_normalised(name):
    """Statistics in a model trained on raw observations would garble its inputs; missing ones, too."""
    import yaml
    from mca_gym.baselines.ppo import SHIPPED, read_manifest

    zip_path = SHIPPED[name]
    config = yaml.safe_load(zip_path.with_name(zip_path.stem + "_config.yaml").read_text())
    manifest, statistics = read_manifest(zip_path)
    normalised = bool(config["hyperparams"].get("normalize", False))
    assert manifest["normalized"] == normalised == (statistics is not None)
    assert not list(zip_path.parent.glob("*.pkl"))
    assert config["env_id"] == baselines.env_id_for(name, "MCA-LimitCycle-v0")
