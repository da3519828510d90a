"""The policy zoo by name, behind one ``predict`` contract.

``make_policy(name, env)`` returns an object with SB3's ``predict(observation, state,
episode_start, deterministic)``. Names: ``expert`` (limit-cycle MCA, Lyapunov attraction),
``expert-pid`` (same, PID attraction), ``glc`` (gLC* plan on the known map, followed by the
reactive controllers), ``ppo`` and ``ppo-supervisor`` (the shipped PPO models of
``baselines/models``; ``ppo:PATH`` and ``ppo-supervisor:PATH`` load a model zip of one's own),
``random`` (uniform actions, seeded), and the reactive classics ``dwa`` (Dynamic Window
Approach, ``baselines.dwa``) and ``apf`` (potential fields with virtual-obstacle escape,
``baselines.apf``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from baselines.ppo import SHIPPED, load_ppo  # torch and SB3 are imported only when a model loads
from mca_gym.policies import ExpertPolicy


class RandomPolicy:
    """Uniform random actions from a seeded generator (its own, never the global one)."""

    def __init__(self, action_space: Any, seed: int = 0) -> None:
        self.action_space = action_space
        self.rng = np.random.default_rng(seed)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation)
        shape = (obs.shape[0], 2) if obs.ndim == 2 else (2,)
        low, high = self.action_space.low, self.action_space.high
        return self.rng.uniform(low, high, shape).astype(np.float32), state


POLICIES: dict[str, Callable[[Any], Any]] = {
    "expert": lambda env: ExpertPolicy.for_env(env),
    "expert-pid": lambda env: ExpertPolicy.for_env(env, attraction="pid"),
    "random": lambda env: RandomPolicy(getattr(env, "single_action_space", env.action_space), seed=0),
    "glc": lambda env: _glc(env),
    "ppo": lambda env: _shipped_ppo("ppo", env),
    "ppo-supervisor": lambda env: _shipped_ppo("ppo-supervisor", env),
    "dwa": lambda env: _local("dwa", env),
    "apf": lambda env: _local("apf", env),
}
"""Factories ``env -> policy``; later modules add entries with :func:`register_policy`."""


def _glc(env: Any) -> Any:
    from baselines.glc import GLCPolicy  # the planner's follower reads the map: built on demand

    return GLCPolicy(env)


def _local(name: str, env: Any) -> Any:
    from baselines.apf import APFPolicy
    from baselines.dwa import DWAPolicy

    return {"dwa": DWAPolicy, "apf": APFPolicy}[name](env)


def _shipped_ppo(name: str, env: Any) -> Any:
    return load_ppo(SHIPPED[name], env=env)  # needs the train extra (torch, SB3)


SUPERVISOR_POLICIES = {"ppo-supervisor"}
"""Policies that pick a controller (Discrete(3)) and so run on the supervisor variant of an id."""


def _split(name: str) -> tuple[str, str | None]:
    """``"ppo:runs/x/model.zip"`` -> ("ppo", "runs/x/model.zip"); a plain name has no path."""
    base, sep, path = name.partition(":")
    return (base, path) if sep and base in SHIPPED else (name, None)


def is_policy(name: str) -> bool:
    """A registered name, or ``ppo:PATH`` / ``ppo-supervisor:PATH`` (a model zip of one's own)."""
    base, path = _split(name)
    return base in POLICIES and (path is None or bool(path))


def env_id_for(policy: str, env_id: str) -> str:
    """The id a policy runs on: the supervisor variant of ``env_id`` for controller-picking policies.

    Both variants draw the same scenarios from the same seeds, so the suites match.
    """
    policy = _split(policy)[0]
    if policy in SUPERVISOR_POLICIES and "-Supervisor" not in env_id:
        return env_id.replace("MCA-LimitCycle", "MCA-LimitCycle-Supervisor", 1)
    return env_id


def register_policy(name: str, factory: Callable[[Any], Any]) -> None:
    """Add a policy factory; a name may be registered once."""
    if name in POLICIES:
        raise ValueError(f"policy {name!r} is already registered")
    POLICIES[name] = factory


def make_policy(name: str, env: Any) -> Any:
    """Build the named policy for ``env``; ``ppo:PATH`` loads the PPO model zip at PATH."""
    base, path = _split(name)
    if path:
        return load_ppo(path, env=env)
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; available: {sorted(POLICIES)}")
    return POLICIES[name](env)


__all__ = [
    "POLICIES",
    "SUPERVISOR_POLICIES",
    "RandomPolicy",
    "env_id_for",
    "is_policy",
    "make_policy",
    "register_policy",
]
