"""The policy zoo by name, behind one ``predict`` contract.

``make_policy(name, env)`` returns an object with SB3's ``predict(observation, state,
episode_start, deterministic)``. Names: ``expert`` (limit-cycle MCA, Lyapunov attraction),
``expert-pid`` (same, PID attraction), ``expert-local`` (same, with the purely local side rule
``direction_rule="visible-extent"`` instead of the shortest path through the sensed map),
``expert-afresh`` (same, deciding each cluster's side afresh at every step, ``hold_direction=False``),
``expert-no-stuck-flip`` (same, without rule 8's flip after ``stuck_time`` without progress,
``stuck_time=None``), ``expert-margin:M`` (the expert with the safety margin M_s = M [m] instead of
0.2 m; each variant above but ``expert-pid`` takes a margin alike, e.g. ``expert-no-stuck-flip-margin:M``),
``glc`` (gLC* plan on the known map, followed by the reactive controllers), ``glc-expert-margin``
(the same, planning with the expert's safety margin M_s = 0.2 m instead of the teaching code's
0.14 m), ``glc-closed-gaps`` (``glc-expert-margin`` planning round every pair of obstacles whose
surfaces are less than 2 (R_R + M_s) + :data:`GAP_CLOSING` apart), ``ppo`` and
``ppo-supervisor`` (the shipped PPO models of ``baselines/models``; ``ppo:PATH`` and
``ppo-supervisor:PATH`` load a model zip of one's own; ``ppo-margin:M`` is the shipped ``ppo``
reading its robot's radius M [m] larger, :class:`~mca_gym.baselines.ppo.RadiusMargin`, and
``ppo-margin:M:PATH`` a flat model zip of one's own doing so; ``ppo-ensemble:A,B,C`` and
``ppo-supervisor-ensemble:A,B,...`` combine several, ``baselines.ensemble``), ``random`` (uniform actions, seeded),
and the reactive classics ``dwa`` (Dynamic Window Approach, ``baselines.dwa``) and ``apf``
(potential fields with virtual-obstacle escape, ``baselines.apf``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
from mca_gym.baselines.ppo import SHIPPED, RadiusMargin, load_ppo  # torch and SB3 load only with a model

from mca_gym.controllers.limit_cycle import LimitCycleConfig
from mca_gym.controllers.supervisor import SupervisorConfig
from mca_gym.policies import ExpertPolicy


class RandomPolicy:
    """Uniform random actions, drawn per episode from a generator of its own (never the global one).

    Each env's generator is seeded, when its episode starts, from ``seed`` and the bytes of the
    episode's first observation, so an episode gets the same actions whichever batch it runs in
    (one env, a vector env of any size) and whichever slot it lands in.
    """

    def __init__(self, action_space: Any, seed: int = 0) -> None:
        self.action_space = action_space
        self.seed = seed

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(np.asarray(observation, dtype=np.float32))
        n = obs.shape[0]
        starts = np.ones(n, bool) if episode_start is None else np.asarray(episode_start, bool).reshape(n)
        if state is None or len(state) != n:
            state, starts = [None] * n, np.ones(n, bool)
        low, high = self.action_space.low, self.action_space.high
        actions = np.empty((n, 2), dtype=np.float32)
        for i in range(n):
            if starts[i] or state[i] is None:
                state[i] = np.random.default_rng([self.seed, *obs[i].view(np.uint32).tolist()])
            actions[i] = state[i].uniform(low, high)
        return (actions if np.ndim(observation) == 2 else actions[0]), state


EXPERT_VARIANTS: dict[str, dict[str, Any]] = {
    "expert": {},
    "expert-local": {"direction_rule": "visible-extent"},
    "expert-afresh": {"hold_direction": False},
    "expert-no-stuck-flip": {"stuck_time": None},
    "expert-steady": {"stuck_time": None, "exit_hysteresis": 0.2, "lookahead": 0.15},
    "expert-wide-influence": {"influence_margin": 0.4},
}
"""The MCA expert and its ablations, as the fields each one changes of ``SupervisorConfig`` or of its
``LimitCycleConfig``; each runs at another safety margin too, as ``NAME-margin:M`` (:data:`EXPERT_MARGINS`)."""

LIMIT_CYCLE_FIELDS = frozenset(f.name for f in dataclasses.fields(LimitCycleConfig))
"""Fields of an expert variant that belong to its avoidance controller (``SupervisorConfig.limit_cycle``)."""


def expert_config(fields: dict[str, Any], safety_margin: float | None = None) -> SupervisorConfig:
    """The expert's config with a variant's ``fields`` (:data:`EXPERT_VARIANTS`) and M_s = ``safety_margin`` [m].

    ``safety_margin`` None keeps the variant's (or the expert's 0.2 m); fields of ``LimitCycleConfig``
    go to ``limit_cycle``, the others to ``SupervisorConfig``.
    """
    cycle = {k: v for k, v in fields.items() if k in LIMIT_CYCLE_FIELDS}
    if safety_margin is not None:
        cycle["safety_margin"] = safety_margin
    rules = {k: v for k, v in fields.items() if k not in LIMIT_CYCLE_FIELDS}
    return SupervisorConfig(**rules, limit_cycle=LimitCycleConfig(**cycle))


def _expert(fields: dict[str, Any], safety_margin: float | None = None) -> Callable[[Any], Any]:
    """Factory of the expert variant with ``fields`` (:func:`expert_config`)."""
    return lambda env: ExpertPolicy.for_env(env, config=expert_config(fields, safety_margin))


POLICIES: dict[str, Callable[[Any], Any]] = {
    **{name: _expert(fields) for name, fields in EXPERT_VARIANTS.items()},
    "expert-pid": lambda env: ExpertPolicy.for_env(env, attraction="pid"),
    "random": lambda env: RandomPolicy(getattr(env, "single_action_space", env.action_space), seed=0),
    "glc": lambda env: _glc(env),
    "glc-expert-margin": lambda env: _glc(env, expert_margin=True),
    "glc-closed-gaps": lambda env: _glc(env, expert_margin=True, gap_closing=GAP_CLOSING),
    "ppo": lambda env: _shipped_ppo("ppo", env),
    "ppo-supervisor": lambda env: _shipped_ppo("ppo-supervisor", env),
    "dwa": lambda env: _local("dwa", env),
    "apf": lambda env: _local("apf", env),
}
"""Factories ``env -> policy``; later modules add entries with :func:`register_policy`."""


GAP_CLOSING = 0.4
"""Width [m] that ``glc-closed-gaps`` adds to the narrowest gap gLC* could thread, 2 (R_R + M_s):
narrower gaps between two obstacle surfaces are closed."""


def _glc(env: Any, expert_margin: bool = False, gap_closing: float | None = None) -> Any:
    """gLC*'s policy; with ``expert_margin``, planning with the expert's M_s (``LimitCycleConfig.safety_margin``)."""
    from mca_gym.baselines.glc import GLCPolicy  # the planner's follower reads the map: built on demand

    from mca_gym.planning.config import GLCConfig

    config = GLCConfig(safety_margin=LimitCycleConfig().safety_margin) if expert_margin else None
    return GLCPolicy(env, config, gap_closing=gap_closing)


def _local(name: str, env: Any) -> Any:
    from mca_gym.baselines.apf import APFPolicy
    from mca_gym.baselines.dwa import DWAPolicy

    return {"dwa": DWAPolicy, "apf": APFPolicy}[name](env)


def _shipped_ppo(name: str, env: Any) -> Any:
    return load_ppo(SHIPPED[name], env=env)  # needs the train extra (torch, SB3)


ENSEMBLES = {"ppo-ensemble", "ppo-supervisor-ensemble"}
"""Prefixes of ensembles of one's own model zips, flat or supervisor: ``ppo-ensemble:A.zip,B.zip,C.zip``."""

MARGIN = "expert-margin"
"""Prefix of the expert with another safety margin: ``expert-margin:0.15`` runs the limit cycles at
M_s = 0.15 m (``LimitCycleConfig.safety_margin``; the expert's is 0.2 m), so closer to every obstacle."""

EXPERT_MARGINS = {f"{name}-margin": fields for name, fields in EXPERT_VARIANTS.items()}
"""Prefixes of the expert's variants at another safety margin (:data:`MARGIN` is the first), with their fields."""

PPO_MARGIN = "ppo-margin"
"""Prefix of a flat PPO policy with a radius margin: ``ppo-margin:0.025`` is the shipped ``ppo`` acting as
if its robot's radius were 0.025 m larger than the observation says
(:class:`~mca_gym.baselines.ppo.RadiusMargin`); ``ppo-margin:0.025:runs/x/model.zip`` is that model zip
doing so."""

MARGINS = {**dict.fromkeys(EXPERT_MARGINS, "the safety margin"), PPO_MARGIN: "the radius margin"}
"""Prefixes whose argument is a margin [m], with what it is."""

SUPERVISOR_POLICIES = {"ppo-supervisor", "ppo-supervisor-ensemble"}
"""Policies that pick a controller (Discrete(3)) and so run on the supervisor variant of an id."""


def _split(name: str) -> tuple[str, str | None]:
    """``"ppo:runs/x/model.zip"`` -> ("ppo", "runs/x/model.zip"); a plain name has no path.

    An ensemble's path is its comma-separated list of model zips.
    """
    base, sep, path = name.partition(":")
    return (base, path) if sep and (base in SHIPPED or base in ENSEMBLES or base in MARGINS) else (name, None)


def _margin_spec(name: str, base: str, path: str | None) -> tuple[float, str | None]:
    """The checked margin [m] of a margin's name, and the model zip of ``ppo-margin:M:PATH``.

    ``expert-margin:0.15`` -> ``(0.15, None)``; ``ppo-margin:0.02:runs/x/model.zip`` -> ``(0.02, "runs/x/model.zip")``.

    Raises:
        ValueError: the margin is not a finite number of metres >= 0, or ``ppo-margin:M:`` names no zip.
    """
    text, sep, model = (path or "").partition(":") if base == PPO_MARGIN else (path or "", "", "")
    if sep and not model:
        raise ValueError(f"policy {name!r} names no model zip; write {base}:M:PATH, or {base}:M for the shipped ppo")
    try:
        margin = float(text)
    except ValueError:
        margin = float("nan")
    if not np.isfinite(margin) or margin < 0:
        raise ValueError(f"policy {name!r}: {MARGINS[base]} must be a number of metres >= 0, e.g. {base}:0.025")
    return margin, (model or None)


def is_policy(name: str) -> bool:
    """A registered name, ``ppo:PATH`` (a model zip of one's own), an ensemble of zips, or a margin's name."""
    base, path = _split(name)
    if base in ENSEMBLES:
        return bool(path)
    if base in MARGINS:
        try:
            _margin_spec(name, base, path)
        except ValueError:
            return False
        return True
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
    """Build the named policy for ``env``; ``ppo:PATH`` loads a model zip, ``expert-margin:M`` sets M_s [m]."""
    base, path = _split(name)
    if base in ENSEMBLES:
        from mca_gym.baselines.ensemble import load_ensemble

        if not path:
            raise ValueError(f"policy {name!r} names no models; write {base}:A.zip,B.zip,C.zip")
        return load_ensemble(path.split(","), env=env)
    if base in EXPERT_MARGINS:
        return _expert(EXPERT_MARGINS[base], _margin_spec(name, base, path)[0])(env)
    if base == PPO_MARGIN:
        import mca_gym

        margin, model = _margin_spec(name, base, path)
        inner = load_ppo(model, env=env) if model else _shipped_ppo("ppo", env)
        return RadiusMargin(inner, mca_gym.observation_layout(env), margin)
    if path:
        return load_ppo(path, env=env)
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; available: {sorted(POLICIES)}")
    return POLICIES[name](env)


__all__ = [
    "ENSEMBLES",
    "EXPERT_MARGINS",
    "EXPERT_VARIANTS",
    "LIMIT_CYCLE_FIELDS",
    "MARGIN",
    "PPO_MARGIN",
    "POLICIES",
    "SUPERVISOR_POLICIES",
    "RandomPolicy",
    "env_id_for",
    "expert_config",
    "is_policy",
    "make_policy",
    "register_policy",
]
