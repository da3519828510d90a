"""mca-gym: limit-cycle Multi-Controller Architecture navigation as a Gymnasium environment.

Importing the package registers its env ids (Gymnasium 1.x does not load entry points)::

    import gymnasium as gym
    import mca_gym

    env = gym.make("MCA-LimitCycle-v0")
"""

from __future__ import annotations

from typing import Any

from gymnasium.envs.registration import register, registry

from mca_gym.config import MAX_EPISODE_STEPS, EnvConfig, make_env_config
from mca_gym.scenarios import NAMED_SCENARIOS, Scenario, load_scenarios, sample_scenario, save_scenarios
from mca_gym.sensors import ObservationLayout

__version__ = "0.1.0"

ENV_IDS = {
    "MCA-LimitCycle-v0": ("MCALimitCycleEnv", {}),
    "MCA-LimitCycle-Dense-v0": ("MCALimitCycleEnv", {"density": "dense"}),
    "MCA-LimitCycle-Supervisor-v0": ("MCALimitCycleSupervisorEnv", {}),
    "MCA-LimitCycle-Supervisor-Dense-v0": ("MCALimitCycleSupervisorEnv", {"density": "dense"}),
}
"""Registered ids: env class in ``mca_gym.envs`` and kwargs; variants differ only in kwargs."""

_VECTOR_ENTRY_POINTS = {
    "MCALimitCycleEnv": "mca_gym.vector:MCAVectorEnv",
    "MCALimitCycleSupervisorEnv": "mca_gym.vector_supervisor:MCASupervisorVectorEnv",
}
"""The batched core of each env class: what ``gym.make_vec(id, num_envs=N)`` returns."""


def register_envs() -> None:
    """Register every id once (idempotent: a second import or call is a no-op)."""
    for env_id, (cls, kwargs) in ENV_IDS.items():
        if env_id not in registry:
            register(
                id=env_id,
                entry_point=f"mca_gym.envs:{cls}",
                vector_entry_point=_VECTOR_ENTRY_POINTS[cls],
                max_episode_steps=MAX_EPISODE_STEPS,
                kwargs=kwargs,
                # Gymnasium's passive checker keeps its first reset's output: when that reset is
                # refused (bad options), every later step fails inside the checker. The full
                # check_env runs in the test suite instead; gym.make(id, disable_env_checker=False)
                # still adds it.
                disable_env_checker=True,
            )


def make_sb3_vec_env(env_id: str, n_envs: int, seed: int = 0, env_kwargs: dict[str, Any] | None = None) -> Any:
    """An SB3 ``VecEnv`` over the batched core (needs stable-baselines3: the ``train`` extra).

    Same-step autoreset with ``terminal_observation``, Monitor-style ``episode`` infos and
    ``is_success``, so SB3 logs episode return, length and success rate. Sub-env i's first
    episode is ``gym.make(env_id).reset(seed=seed + i)``'s. See ``mca_gym.sb3``.
    """
    from mca_gym.sb3 import make_sb3_vec_env as make

    return make(env_id, n_envs, seed, env_kwargs)


def observation_layout(env: Any) -> ObservationLayout:
    """The observation layout of an env (wrapped or not): field slices and an SI-unit decoder."""
    return env.unwrapped.layout


register_envs()

__all__ = [
    "ENV_IDS",
    "MAX_EPISODE_STEPS",
    "NAMED_SCENARIOS",
    "EnvConfig",
    "ObservationLayout",
    "Scenario",
    "__version__",
    "load_scenarios",
    "make_env_config",
    "make_sb3_vec_env",
    "observation_layout",
    "register_envs",
    "sample_scenario",
    "save_scenarios",
]
