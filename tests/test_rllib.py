"""RLlib integration (``mca_gym.rllib``): runs where the ``rllib`` extra is installed, skipped elsewhere."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("ray.rllib", reason="the rllib extra (ray[rllib]) is not installed")

import ray  # noqa: E402
from ray.rllib.utils.metrics.metrics_logger import MetricsLogger  # noqa: E402

from mca_gym import rllib  # noqa: E402
from mca_gym.vector import MCAVectorEnv  # noqa: E402


def test_creator_gives_one_env_or_the_batched_core():
    env = rllib.env_creator({"env_id": "MCA-LimitCycle-Dense-v0"})
    assert isinstance(env, gym.Env) and env.unwrapped.config.density == "dense"
    envs = rllib.env_creator({"num_envs": 3, "density": "dense"})
    assert isinstance(envs, MCAVectorEnv) and envs.num_envs == 3
    obs, _ = envs.reset(seed=5)
    single, _ = gym.make("MCA-LimitCycle-Dense-v0").reset(seed=6)
    np.testing.assert_allclose(obs[1], single, atol=1e-5)  # sub-env i runs seed + i


@pytest.mark.parametrize(
    "config, match",
    [({"env_id": "CartPole-v1"}, "env_id must be one of"), ({"num_envs": 0}, "num_envs")],
)
def test_creator_refuses_bad_config(config, match):
    with pytest.raises(ValueError, match=match):
        rllib.env_creator(config)


class _Episode:
    def __init__(self, info):
        self.info = info

    def get_infos(self, index):
        assert index == -1
        return self.info


def test_episode_outcomes_are_rates_of_the_final_infos():
    logger = MetricsLogger()
    callback = rllib.EpisodeOutcomes()
    for info in ({"is_success": True}, {"collision": True}, {"is_success": False}, {"out_of_bounds": True}):
        callback.on_episode_end(episode=_Episode(info), metrics_logger=logger, env_index=0)
    rates = {key: logger.peek(key) for key in rllib.RATE_NAMES.values()}
    assert rates == {"success_rate": 0.25, "collision_rate": 0.25, "out_of_bounds_rate": 0.25}


def test_ppo_config_refuses_bad_sizes_before_ray_starts():
    with pytest.raises(ValueError, match="minibatch_size"):
        rllib.ppo_config(train_batch_size=256, minibatch_size=512)
    with pytest.raises(ValueError, match="density"):
        rllib.ppo_config(env_kwargs={"density": "nonsense"})


def test_one_ppo_iteration_on_a_remote_env_runner_with_the_batched_core():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        config = rllib.ppo_config(
            num_env_runners=1, num_envs_per_env_runner=4, train_batch_size=256, minibatch_size=64, num_epochs=1
        )
        algo = config.build_algo()
        result = algo.train()
        kinds = algo.env_runner_group.foreach_env_runner(
            lambda r: type(r.env.unwrapped).__name__, local_env_runner=False
        )
        algo.stop()
    finally:
        ray.shutdown()
    assert kinds == ["MCAVectorEnv"]  # the runner process registered the ids and built the batched core
    assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 256
