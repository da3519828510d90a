"""Ray RLlib: an env creator every worker process can use, the project's episode metrics, a PPO preset.

    pip install torch==2.13.0 -e ".[rllib]"

    from mca_gym.rllib import ppo_config
    algo = ppo_config("MCA-LimitCycle-v0", num_env_runners=2, num_envs_per_env_runner=64).build_algo()
    result = algo.train()
    result["env_runners"]["success_rate"]

Or by hand, on the new API stack::

    import gymnasium as gym
    from ray.rllib.algorithms.ppo import PPOConfig
    from mca_gym.rllib import RLLIB_ENV, EpisodeOutcomes, register_env
    register_env()
    config = (
        PPOConfig()
        .environment(RLLIB_ENV, env_config={"env_id": "MCA-LimitCycle-v0"})
        .env_runners(num_env_runners=2, num_envs_per_env_runner=64,
                     gym_env_vectorize_mode=gym.VectorizeMode.VECTOR_ENTRY_POINT)
        .callbacks(EpisodeOutcomes)
    )

Why a creator: RLlib's env runners are separate processes that never import ``mca_gym``, so a
plain id string fails there (``NameNotFound``). :func:`register_env` puts :func:`env_creator`
in Ray's registry under ``RLLIB_ENV``; each runner unpickles it by reference, which imports
this module, which imports ``mca_gym`` and registers the ids. (The id
``"mca_gym:MCA-LimitCycle-v0"`` also works: Gymnasium imports the module before the lookup.)

RLlib calls the creator with ``num_envs`` in its config for its vector entry point; the creator
then returns the batched core, ``gym.make_vec(..., vectorization_mode="vector_entry_point")``
(Gymnasium's next-step autoreset, which RLlib's ``SingleAgentEnvRunner`` handles).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
from ray import tune
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

import mca_gym  # registers the ids in whichever process imports this module
from mca_gym import validation as check

OUTCOMES = ("is_success", "collision", "out_of_bounds")
"""Info keys of the final step that :class:`EpisodeOutcomes` turns into rates."""
RLLIB_ENV = "mca-gym"
"""The name :func:`register_env` gives :func:`env_creator` in Ray's registry (the id is in ``env_config``)."""
RATE_NAMES = {"is_success": "success_rate", "collision": "collision_rate", "out_of_bounds": "out_of_bounds_rate"}
"""The metric each outcome is logged as, under ``env_runners/``."""


def env_creator(env_config: Mapping[str, Any]) -> gym.Env | gym.vector.VectorEnv:
    """One env, or the batched core of ``num_envs`` worlds, from an RLlib env config.

    Keys: ``env_id`` (default ``"MCA-LimitCycle-v0"``), ``num_envs`` (set by RLlib for its vector
    entry point), and any ``gym.make`` kwargs of the id (``config``, ``density``, ``scenario``).
    RLlib's own keys of an ``EnvContext`` (``worker_index`` and the like) are attributes, not
    items, so they never reach ``gym.make``.

    Raises:
        ValueError: ``env_id`` is not an mca-gym id, or ``num_envs`` is not a positive integer.
    """
    kwargs = dict(env_config)
    env_id = kwargs.pop("env_id", "MCA-LimitCycle-v0")
    if env_id not in mca_gym.ENV_IDS:
        raise ValueError(f"env_id must be one of {list(mca_gym.ENV_IDS)}, got {env_id!r}")
    num_envs = kwargs.pop("num_envs", None)
    if num_envs is None:
        return gym.make(env_id, **kwargs)
    n = check.integer(num_envs, "num_envs", check.Interval(1, 1 << 20))
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


def register_env(name: str = RLLIB_ENV) -> str:
    """Register :func:`env_creator` with Ray Tune's registry under ``name`` (idempotent); returns ``name``."""
    tune.register_env(name, env_creator)
    return name


class EpisodeOutcomes(RLlibCallback):
    """Logs ``success_rate``, ``collision_rate`` and ``out_of_bounds_rate`` of finished episodes.

    Each is a mean over the env runners' recent episodes (RLlib's default window, reported
    under ``env_runners/``), read from the final step's info; a time-out counts as none of them.
    """

    def on_episode_end(self, *, episode: Any, metrics_logger: Any = None, **kwargs: Any) -> None:
        info = episode.get_infos(-1)
        for key in OUTCOMES:
            metrics_logger.log_value(RATE_NAMES[key], float(bool(info.get(key, False))), reduce="mean")


def ppo_config(
    env_id: str = "MCA-LimitCycle-v0",
    num_env_runners: int = 2,
    num_envs_per_env_runner: int = 64,
    env_kwargs: Mapping[str, Any] | None = None,
    seed: int = 0,
    train_batch_size: int = 8192,
    minibatch_size: int = 512,
    num_epochs: int = 10,
    lr: float = 3e-4,
    hidden: tuple[int, ...] = (64, 64),
) -> PPOConfig:
    """An RLlib ``PPOConfig`` (new API stack) on the batched core, with the project's outcome metrics.

    Each of ``num_env_runners`` processes steps ``num_envs_per_env_runner`` worlds of one
    ``MCAVectorEnv``; one CPU each, one torch thread each (on few cores, more threads slow
    torch down). The learner runs in the driver. The PPO defaults follow SB3's (gamma 0.99,
    GAE lambda 0.95, clip 0.2) with a larger batch to feed the vector env; ``hidden`` are the
    widths of the policy and value MLPs (tanh, as SB3's MlpPolicy).

    Raises:
        ValueError: a count or size out of range, or an env id or kwargs ``gym.make`` refuses.
    """
    runners = check.integer(num_env_runners, "num_env_runners", check.Interval(0, 4096))
    per_runner = check.integer(num_envs_per_env_runner, "num_envs_per_env_runner", check.Interval(1, 1 << 20))
    batch = check.integer(train_batch_size, "train_batch_size", check.Interval(1, 1 << 30))
    minibatch = check.integer(minibatch_size, "minibatch_size", check.Interval(1, batch))
    env_config = {"env_id": env_id, **dict(env_kwargs or {})}
    env_creator(env_config).close()  # refuse a bad id or kwargs here, not in a remote worker
    return (
        PPOConfig()
        .environment(register_env(), env_config=env_config)
        .env_runners(
            num_env_runners=runners,
            num_envs_per_env_runner=per_runner,
            gym_env_vectorize_mode=gym.VectorizeMode.VECTOR_ENTRY_POINT,
            num_cpus_per_env_runner=1,
            rollout_fragment_length="auto",
        )
        .training(
            train_batch_size_per_learner=batch,
            minibatch_size=minibatch,
            num_epochs=check.integer(num_epochs, "num_epochs", check.Interval(1, 1000)),
            lr=check.real(lr, "lr", check.POSITIVE),
            gamma=0.99,
            lambda_=0.95,
            clip_param=0.2,
        )
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=list(hidden), fcnet_activation="tanh"))
        .callbacks(EpisodeOutcomes)
        .python_environment(extra_python_environs_for_worker={"OMP_NUM_THREADS": "1"})
        .debugging(seed=check.integer(seed, "seed", check.NON_NEGATIVE))
    )
