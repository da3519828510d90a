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
from collections.abc import Callable, Sequence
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
    episode_return: float = 0.0
    """Sum of the env's rewards over the episode (SB3's ``evaluate_policy`` return)."""


def has_controller_facts(records: Sequence[EpisodeRecord]) -> bool:
    """Whether a policy's episodes carry its controllers' modes; without them its switch counts are undefined, not 0."""
    return any(bool(np.any(r.modes != int(Mode.UNKNOWN))) for r in records)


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


class _Tape:
    """The per-step series of N worlds in (T, N) arrays, written once per step; an episode is a column's slice.

    Rows older than every running episode's first step are dropped when the tape fills, so its
    size follows the longest running episode, not the whole run.
    """

    FIELDS = ("x", "y", "v", "w", "mode", "lyapunov", "avoided")

    def __init__(self, n: int, capacity: int = 256) -> None:
        self.steps = 0
        """Steps written so far (the index the next one gets)."""
        self._first = 0  # the step held in row 0
        self._data = {k: np.empty((capacity, n), dtype=int if k in ("mode", "avoided") else float) for k in self.FIELDS}

    def write(self, oldest: int, **rows: np.ndarray) -> None:
        """Append one step's (N,) rows of every field; ``oldest``: the first step any running episode needs."""
        row = self.steps - self._first
        capacity = len(self._data["x"])
        if row == capacity:  # full: drop what no running episode needs, then grow if that is not enough
            drop = max(oldest - self._first, 0)
            grow = capacity if drop < capacity // 2 else 0
            for k, a in self._data.items():
                kept = a[drop:]
                self._data[k] = np.concatenate([kept, np.empty((grow + drop, a.shape[1]), a.dtype)])
            self._first += drop
            row -= drop
        for k in self.FIELDS:
            self._data[k][row] = rows[k]
        self.steps += 1

    def series(self, i: int, first: int) -> dict[str, np.ndarray]:
        """World i's rows from step ``first`` to the last written, one 1-D array per field."""
        lo, hi = first - self._first, self.steps - self._first
        return {k: a[lo:hi, i].copy() for k, a in self._data.items()}


@dataclass
class _Episode:
    """A running episode: where and at which tape step it began, and its share of the wall time."""

    start: tuple[float, float]
    first: int
    wall_time: float = 0.0
    episode_return: float = 0.0

    def record(
        self,
        tape: _Tape,
        i: int,
        has_modes: bool,
        metrics_of: Callable[[ControllerTracker], EpisodeMetrics],
        scenario: Scenario,
    ) -> EpisodeRecord:
        """World i's finished episode, its record.

        Its series, its controller counts (fed the series' modes when the policy has them) and
        ``metrics_of`` those counts (the env's metrics).
        """
        series = tape.series(i, self.first)
        controller = ControllerTracker()
        if has_modes:
            for mode, avoided in zip(series["mode"].tolist(), series["avoided"].tolist(), strict=True):
                controller.step(mode, avoided)
        trajectory = np.concatenate([np.array([self.start], dtype=float), np.stack([series["x"], series["y"]], 1)])
        return EpisodeRecord(
            metrics=metrics_of(controller),
            scenario=scenario,
            wall_time=self.wall_time,
            trajectory=trajectory,
            modes=series["mode"],
            lyapunov=series["lyapunov"],
            v=series["v"],
            w=series["w"],
            episode_return=self.episode_return,
        )


def _tape_rows(poses: np.ndarray, decoded: dict[str, np.ndarray], distance: Any, facts: Any, n: int) -> dict:
    """One step's rows of the tape: positions [m], applied (v, w), and the acting controller's facts.

    Without facts (a policy without modes): mode -1, no avoided obstacle, and V1 = d^2 / 2 of
    the goal distance d [m].
    """
    rows = {"x": poses[:, 0], "y": poses[:, 1], "v": decoded["v"], "w": decoded["w"]}
    if facts is None:
        distance = np.asarray(distance, dtype=float).reshape(n)
        return rows | {"mode": np.full(n, int(Mode.UNKNOWN)), "lyapunov": 0.5 * distance * distance, "avoided": -1}
    modes, lyapunov, avoided = facts
    return rows | {"mode": modes, "lyapunov": lyapunov, "avoided": avoided}


def run_episode(env: Any, policy: Policy, seed: int | None = None, options: dict | None = None) -> EpisodeRecord:
    """One episode of ``policy`` on a (wrapped) single env; the time limit comes from the env."""
    base = env.unwrapped
    start = time.perf_counter()
    obs, info = env.reset(seed=seed, options=options)
    tape, episode = _Tape(1), _Episode(tuple(base.pose[:2]), 0)
    state, episode_start = None, np.ones(1, dtype=bool)
    layout = base.layout
    while True:
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        episode_start = np.zeros(1, dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        episode.episode_return += float(reward)
        decoded = {k: np.reshape(v, 1) for k, v in layout.speeds(obs).items()}
        facts = controller_facts(state, info, 1)
        tape.write(0, **_tape_rows(np.asarray(base.pose)[None], decoded, info["distance_to_goal"], facts, 1))
        if terminated or truncated:
            break
    episode.wall_time = time.perf_counter() - start
    timeout = bool(truncated) and not terminated
    return episode.record(
        tape, 0, facts is not None, lambda c: base.episode_metrics(truncated=timeout, controller=c), base.scenario
    )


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
    tape = _Tape(n)
    episodes = {i: _Episode(tuple(vec_env.poses[i, :2]), 0) for i in range(n) if slot[i] >= 0}
    state, starts = None, np.ones(n, dtype=bool)
    layout = vec_env.layout
    while episodes:
        t0 = time.perf_counter()
        actions, state = policy.predict(obs, state=state, episode_start=starts, deterministic=True)
        obs, reward, terminated, truncated, info = vec_env.step(actions)
        facts = controller_facts(state, info, n)
        oldest = min(e.first for e in episodes.values())
        tape.write(oldest, **_tape_rows(vec_env.poses, layout.speeds(obs), info["distance_to_goal"], facts, n))
        share = (time.perf_counter() - t0) / len(episodes)
        rewards = np.asarray(reward, dtype=float).tolist()
        for i, episode in episodes.items():
            episode.wall_time += share
            episode.episode_return += rewards[i]
        ended = terminated | truncated  # sub-envs past the last episode idle on, and are reset too
        for i in np.flatnonzero(ended).tolist():
            episode = episodes.pop(i, None)
            if episode is None:
                continue
            timeout = bool(truncated[i]) and not terminated[i]
            records[slot[i]] = episode.record(
                tape, i, facts is not None,
                lambda c, i=i, timeout=timeout: vec_env.episode_metrics(i, truncated=timeout, controller=c),
                vec_env.scenarios[i],
            )  # fmt: skip
            if progress is not None:
                progress.update(1)
        starts = ended
        if ended.any():
            obs, _ = assign(ended)
            poses = vec_env.poses
            episodes.update(
                {i: _Episode(tuple(poses[i, :2]), tape.steps) for i in np.flatnonzero(ended) if slot[i] >= 0}
            )
    return records  # type: ignore[return-value]
