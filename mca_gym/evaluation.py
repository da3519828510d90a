"""Run any ``predict`` policy on the env and collect DESIGN section 6 metrics (numpy only).

One loop for every policy: the expert, gLC*, PPO, random. A policy whose state exposes
``modes`` (and optionally ``lyapunov``, ``avoided``) has them forwarded to the env before each
step through ``report_controller``, so switch counts come from the env's metrics module too.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from mca_gym.metrics import EpisodeMetrics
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
    """Wall-clock seconds of the whole episode (policy and env)."""
    trajectory: np.ndarray
    """(T + 1, 2) robot centre positions [m]."""
    modes: np.ndarray = field(default_factory=lambda: np.empty(0, int))
    lyapunov: np.ndarray = field(default_factory=lambda: np.empty(0))
    v: np.ndarray = field(default_factory=lambda: np.empty(0))
    """Applied forward speed per step [m/s]."""
    w: np.ndarray = field(default_factory=lambda: np.empty(0))
    """Applied angular speed per step [rad/s]."""


def run_episode(env: Any, policy: Policy, seed: int | None = None, options: dict | None = None) -> EpisodeRecord:
    """One episode of ``policy`` on a (wrapped) single env; the time limit comes from the env."""
    base = env.unwrapped
    start = time.perf_counter()
    obs, info = env.reset(seed=seed, options=options)
    state, episode_start = None, np.ones(1, dtype=bool)
    modes, lyap, vs, ws = [], [], [], []
    layout = base.layout
    while True:
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        episode_start = np.zeros(1, dtype=bool)
        report = _controller_report(state)
        if report is not None:
            base.report_controller(*report)
        obs, _, terminated, truncated, info = env.step(action)
        decoded = layout.decode(obs)
        modes.append(info["mode"])
        lyap.append(info["lyapunov"])
        vs.append(float(decoded["v"]))
        ws.append(float(decoded["w"]))
        if terminated or truncated:
            break
    return EpisodeRecord(
        metrics=base.episode_metrics(truncated=bool(truncated) and not terminated),
        scenario=base.scenario,
        wall_time=time.perf_counter() - start,
        trajectory=np.array(base.trajectory),
        modes=np.array(modes),
        lyapunov=np.array(lyap),
        v=np.array(vs),
        w=np.array(ws),
    )


def _controller_report(state: Any) -> tuple[int, float | None, int | None] | None:
    modes = getattr(state, "modes", None)
    if modes is None:
        return None
    lyapunov = getattr(state, "lyapunov", None)
    avoided = getattr(state, "avoided", None)
    return (
        int(modes[0]),
        None if lyapunov is None else float(lyapunov[0]),
        None if avoided is None else avoided[0],
    )
