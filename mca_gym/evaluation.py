"""Run any ``predict`` policy on the env and collect DESIGN section 6 metrics (numpy only).

One loop for every policy (the expert, gLC*, PPO, random) on a single env
(:func:`run_episode`) or N worlds at once (:func:`run_episodes` on ``mca_gym.vector``): the same
per-episode records either way. The env reports physics (path, clearance, outcome); the acting
policy reports its controller facts: a policy whose ``state`` has ``modes`` (and ``lyapunov``,
``avoided``; see ``mca_gym.policies``) has them handed, with the env's step results, to
``mca_gym.metrics``. On the supervisor task the action is the mode, so ``info["mode"]`` and
``info["avoided"]`` are used there. A policy without modes counts no switches, and its V(t) is
the attraction function V1 = d^2 / 2 of the centre's goal distance d.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from mca_gym.controllers.mode import Mode
from mca_gym.metrics import ControllerTracker, EpisodeMetrics
from mca_gym.scenarios import Scenario


class Policy(Protocol):
    """SB3's ``predict`` contract."""

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]: ...


@dataclass
class EpisodeRecord:
    """Metrics plus the time series the report's figures need."""

    metrics: EpisodeMetrics
    scenario: Scenario
    """The scenario the episode ran on."""
    wall_time: float
    """Wall-clock seconds of the episode (policy and env); in a batch, each step's time is shared
    equally among the episodes running in it."""
    trajectory: np.ndarray
    """(T + 1, 2) robot centre positions [m]."""
    modes: np.ndarray = field(default_factory=lambda: np.empty(0, int))
    """Mode that acted at each step (``Mode``; -1 without modes)."""
    lyapunov: np.ndarray = field(default_factory=lambda: np.empty(0))
    """V of the acting controller at each step."""
    v: np.ndarray = field(default_factory=lambda: np.empty(0))
    """Applied forward speed per step [m/s]."""
    w: np.ndarray = field(default_factory=lambda: np.empty(0))
    """Applied angular speed per step [rad/s]."""


def controller_facts(state: Any, info: dict[str, Any], n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(modes, lyapunov, avoided), each (n,), of the step just taken; None for a policy without modes."""
    if "mode" in info:  # the supervisor task: the action is the mode, the env ran the controller
        return (
            np.asarray(info["mode"]).reshape(n),
            np.asarray(info["lyapunov"], dtype=float).reshape(n),
            np.asarray(info["avoided"]).reshape(n),
        )
    modes = getattr(state, "modes", None)
    if modes is None:
        return None
    lyapunov = getattr(state, "lyapunov", None)
    avoided = getattr(state, "avoided", None)
    return (
        np.asarray(modes).reshape(n),
        np.full(n, np.nan) if lyapunov is None else np.asarray(lyapunov, dtype=float).reshape(n),
        np.full(n, -1) if avoided is None else np.asarray(avoided).reshape(n),
    )


class _Episode:
    """The series of one running episode."""

    def __init__(self, start: tuple[float, float]) -> None:
        self.controller = ControllerTracker()
        self.trajectory = [start]
        self.modes: list[int] = []
        self.lyapunov: list[float] = []
        self.v: list[float] = []
        self.w: list[float] = []
        self.wall_time = 0.0

    def add(self, position: Sequence[float], v: float, w: float, distance: float, facts: Any, i: int) -> None:
        self.trajectory.append((float(position[0]), float(position[1])))
        self.v.append(v)
        self.w.append(w)
        if facts is None:
            self.modes.append(Mode.UNKNOWN)
            self.lyapunov.append(0.5 * distance * distance)
            return
        modes, lyapunov, avoided = facts
        self.controller.step(int(modes[i]), int(avoided[i]))
        self.modes.append(int(modes[i]))
        self.lyapunov.append(float(lyapunov[i]))

    def record(self, metrics: EpisodeMetrics, scenario: Scenario) -> EpisodeRecord:
        return EpisodeRecord(
            metrics=metrics,
            scenario=scenario,
            wall_time=self.wall_time,
            trajectory=np.array(self.trajectory),
            modes=np.array(self.modes, dtype=int),
            lyapunov=np.array(self.lyapunov),
            v=np.array(self.v),
            w=np.array(self.w),
        )


def run_episode(env: Any, policy: Policy, seed: int | None = None, options: dict | None = None) -> EpisodeRecord:
    """One episode of ``policy`` on a (wrapped) single env; the time limit comes from the env."""
    base = env.unwrapped
    start = time.perf_counter()
    obs, info = env.reset(seed=seed, options=options)
    episode = _Episode(base.pose[:2])
    state, episode_start = None, np.ones(1, dtype=bool)
    layout = base.layout
    while True:
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        episode_start = np.zeros(1, dtype=bool)
        obs, _, terminated, truncated, info = env.step(action)
        decoded = layout.decode(obs)
        facts = controller_facts(state, info, 1)
        episode.add(base.pose, float(decoded["v"]), float(decoded["w"]), info["distance_to_goal"], facts, 0)
        if terminated or truncated:
            break
    episode.wall_time = time.perf_counter() - start
    metrics = base.episode_metrics(truncated=bool(truncated) and not terminated, controller=episode.controller)
    return episode.record(metrics, base.scenario)


def run_episodes(
    vec_env: Any,
    policy: Policy,
    seeds: Sequence[int],
    scenarios: Sequence[Scenario | None] | None = None,
    progress: Any = None,
) -> list[EpisodeRecord]:
    """Episodes ``seeds[j]`` (on ``scenarios[j]`` if given) of ``policy``, N at a time on an ``MCAVectorEnv``.

    Episode j is the episode of ``gym.make(id).reset(seed=seeds[j], options={"scenario": ...})``;
    records come back in the order of ``seeds``. Each sub-env is reset by hand when its episode
    ends (``reset_mask``): make ``vec_env`` with ``autoreset_mode="Disabled"``. ``progress``:
    an object with ``update(k)`` (a tqdm bar), told of every finished episode.
    """
    n, total = vec_env.num_envs, len(seeds)
    if not str(vec_env.metadata.get("autoreset_mode")).endswith("DISABLED"):
        raise ValueError(
            "run_episodes resets each sub-env by hand when its episode ends (its final pose is part of the "
            'record); make the vector env with autoreset_mode="Disabled"'
        )
    if scenarios is not None and len(scenarios) != total:
        raise ValueError(f"got {len(scenarios)} scenarios for {total} seeds")
    records: list[EpisodeRecord | None] = [None] * total
    slot = np.full(n, -1)  # episode index running in each sub-env
    next_episode = 0

    def assign(mask: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        nonlocal next_episode
        seed_list: list[int | None] = [None] * n
        given: list[Scenario | None] = [None] * n
        for i in np.flatnonzero(mask):
            if next_episode < total:
                slot[i] = next_episode
                seed_list[i] = int(seeds[next_episode])
                given[i] = None if scenarios is None else scenarios[next_episode]
                next_episode += 1
            else:
                slot[i] = -1
        return vec_env.reset(seed=seed_list, options={"reset_mask": mask, "scenarios": given})

    obs, _ = assign(np.ones(n, dtype=bool))
    episodes = {i: _Episode(tuple(vec_env.poses[i, :2])) for i in range(n) if slot[i] >= 0}
    state, starts = None, np.ones(n, dtype=bool)
    layout = vec_env.layout
    while episodes:
        t0 = time.perf_counter()
        actions, state = policy.predict(obs, state=state, episode_start=starts, deterministic=True)
        obs, _, terminated, truncated, info = vec_env.step(actions)
        decoded = layout.decode(obs)
        facts = controller_facts(state, info, n)
        poses = vec_env.poses
        ended = np.zeros(n, dtype=bool)
        share = (time.perf_counter() - t0) / len(episodes)
        for i, episode in episodes.items():
            episode.add(poses[i], float(decoded["v"][i]), float(decoded["w"][i]), info["distance_to_goal"][i], facts, i)
            episode.wall_time += share
            if terminated[i] or truncated[i]:
                timeout = bool(truncated[i]) and not terminated[i]
                metrics = vec_env.episode_metrics(i, truncated=timeout, controller=episode.controller)
                records[slot[i]] = episode.record(metrics, vec_env.scenarios[i])
                ended[i] = True
                if progress is not None:
                    progress.update(1)
        ended |= terminated | truncated  # sub-envs past the last episode idle on, and are reset too
        starts = ended
        if ended.any():
            for i in np.flatnonzero(ended):
                episodes.pop(int(i), None)
            obs, _ = assign(ended)
            episodes.update(
                {int(i): _Episode(tuple(vec_env.poses[i, :2])) for i in np.flatnonzero(ended) if slot[i] >= 0}
            )
    return records  # type: ignore[return-value]
