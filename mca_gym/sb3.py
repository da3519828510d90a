"""An SB3 ``VecEnv`` over the batched core; imports stable-baselines3 (the ``train`` extra).

Use :func:`mca_gym.make_sb3_vec_env`, which imports this module only when called, so
``import mca_gym`` stays free of training dependencies.

SB3's conventions: same-step autoreset (the observation returned with ``done`` is the next
episode's first, the terminal one is ``info["terminal_observation"]``), ``TimeLimit.truncated``
in the info of a time-limit end, and Monitor's ``info["episode"] = {"r", "l", "t"}`` when an
episode ends, so SB3 logs ``rollout/ep_rew_mean``, ``ep_len_mean`` and ``success_rate``. Infos
of steps that end no episode are empty (the single env's keys come with the ending step).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from mca_gym import validation
from mca_gym.vector import MCAVectorEnv

_ENDING_KEYS = ("is_success", "collision", "out_of_bounds", "distance_to_goal", "path_length", "min_clearance")


class MCASB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` over an :class:`mca_gym.vector.MCAVectorEnv` in same-step autoreset mode."""

    def __init__(self, venv: MCAVectorEnv) -> None:
        if str(venv.metadata["autoreset_mode"]).split(".")[-1] != "SAME_STEP":
            raise ValueError("MCASB3VecEnv needs a vector env made with autoreset_mode='SameStep'")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """SB3's ``seed``: sub-env i's next reset takes ``seed + i`` (None: SB3 draws one).

        Raises:
            ValueError: the seed is neither None nor an integer >= 0 (numpy's integers included).
        """
        return super().seed(validation.seed(seed))

    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        obs, _ = self.venv.reset(seed=seeds)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, reward, terminated, truncated, info = self.venv.step(self._actions)
        done = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done.any():
            final, episode = info["final_info"], info["final_info"]["episode"]
            for i in np.flatnonzero(done):
                entry = {key: final[key][i].item() for key in _ENDING_KEYS}
                entry["terminal_observation"] = info["final_obs"][i]
                entry["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                entry["episode"] = {"r": float(episode["r"][i]), "l": int(episode["l"][i]), "t": float(episode["t"][i])}
                infos[i] = entry
        return obs, reward.astype(np.float32), done, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """``scenario`` per sub-env, or an attribute of the vector env (``config``, ``layout``, ...)."""
        index = self._get_indices(indices)
        if attr_name == "scenario":
            scenarios = self.venv.scenarios
            return [scenarios[i] for i in index]
        value = getattr(self.venv, attr_name)
        return [value for _ in index]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise ValueError("the batched core's worlds share one config; make a new env to change it")

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        raise ValueError(f"the batched core has no per-world methods ({method_name!r}); use get_attr")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: Any = None) -> list[bool]:
        """No sub-env is a wrapped gym.Env; Monitor's statistics come in the infos instead."""
        return [False for _ in self._get_indices(indices)]

    def _get_indices(self, indices: None | int | Iterable[int]) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return list(indices)


def make_sb3_vec_env(env_id: str, n_envs: int, seed: int = 0, env_kwargs: dict[str, Any] | None = None) -> MCASB3VecEnv:
    """SB3 ``VecEnv`` of ``n_envs`` worlds of ``env_id``; sub-env i's first episode is ``reset(seed=seed + i)``.

    Raises:
        ValueError: a seed that is not an integer >= 0, before any world is built; an id without a
            batched core; or what ``gym.make_vec`` refuses (``n_envs``, the env's options).
    """
    validation.seed(seed)
    venv = gym.make_vec(env_id, num_envs=n_envs, autoreset_mode="SameStep", **(env_kwargs or {}))
    if not isinstance(venv, MCAVectorEnv):
        raise ValueError(f"{env_id} is not an mca-gym id with a batched core")
    sb3 = MCASB3VecEnv(venv)
    sb3.seed(seed)
    return sb3
