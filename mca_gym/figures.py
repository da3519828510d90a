"""Matplotlib figures (Agg, imported lazily): the report's episode figures and benchmark plots.

* :func:`episode_figure`: path among the obstacles with their limit-cycle (R_c) and influence
  (R_I) circles, the Lyapunov function of the active controller, linear speed, angular speed
  and the controller indicator over time (the report's Figures 2-6).
* :func:`distribution_figure`: per-policy distributions of a metric (path ratio, switches).
* :func:`trajectories_figure`: several policies' paths on the same map.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mca_gym.controllers.limit_cycle import LimitCycleConfig, circle_radii
from mca_gym.controllers.mode import Mode
from mca_gym.scenarios import Scenario

_MODE_COLOURS = {-1: "0.3", 0: "tab:blue", 1: "tab:orange", 2: "tab:green"}


def pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend (never a GUI backend), imported on first use."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def draw_scenario(ax: Any, scenario: Scenario, margins: LimitCycleConfig | None = None) -> None:
    """Obstacles, their R_c (dashed) and R_I (dotted) circles, start and goal, on ``ax``."""
    plt = pyplot()
    margins = margins or LimitCycleConfig()
    for x, y, r in scenario.obstacles:
        r_c, r_i = circle_radii(r, scenario.robot_radius, margins)
        ax.add_patch(plt.Circle((x, y), r, color="0.35", zorder=2))
        ax.add_patch(plt.Circle((x, y), r_c, fill=False, ls="--", lw=0.7, color="tab:purple", zorder=2))
        ax.add_patch(plt.Circle((x, y), r_i, fill=False, ls=":", lw=0.7, color="0.5", zorder=2))
    ax.plot(*scenario.start[:2], "ko", ms=5, zorder=3)
    ax.plot(*scenario.goal, "*", color="tab:red", ms=12, zorder=3)
    x0, y0, x1, y1 = scenario.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def episode_figure(scenario: Scenario, record: Any, path: str | Path, title: str = "", dt: float = 0.1) -> Path:
    """The report's five panels for one :class:`mca_gym.evaluation.EpisodeRecord`; writes a PNG."""
    plt = pyplot()
    fig = plt.figure(figsize=(12, 7.5))
    grid = fig.add_gridspec(4, 2, width_ratios=(1.3, 1.0))
    ax_path = fig.add_subplot(grid[:, 0])
    draw_scenario(ax_path, scenario)
    traj, modes = record.trajectory, record.modes
    for k in range(len(modes)):
        ax_path.plot(traj[k : k + 2, 0], traj[k : k + 2, 1], color=_MODE_COLOURS.get(int(modes[k]), "0.3"), lw=2)
    handles = [
        plt.Line2D([], [], color=c, lw=2, label=Mode(m).label) for m, c in _MODE_COLOURS.items() if m in set(modes)
    ]
    ax_path.legend(handles=handles, loc="best", fontsize=8)
    ax_path.set_title(title or scenario.name or "episode")
    t = dt * np.arange(1, len(modes) + 1)
    panels = [
        (record.lyapunov, "Lyapunov V", "V of the active controller"),
        (record.v, "v [m/s]", "linear speed"),
        (record.w, "w [rad/s]", "angular speed"),
        (modes, "mode", "controller indicator"),
    ]
    for row, (values, label, name) in enumerate(panels):
        ax = fig.add_subplot(grid[row, 1])
        if name == "controller indicator":
            ax.step(t, values, where="post", color="k")
            ax.set_yticks([int(m) for m in Mode], [m.label for m in Mode], fontsize=7)
        else:
            ax.plot(t, values, color="k", lw=1)
        ax.set_ylabel(label)
        ax.set_title(name, fontsize=9)
        if row == len(panels) - 1:
            ax.set_xlabel("time [s]")
    fig.tight_layout()
    return save_figure(fig, path)


def distribution_figure(values: dict[str, list[float]], xlabel: str, path: str | Path) -> Path:
    """Box plot of one metric per policy; NaNs (e.g. ratios of failures) are left out."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 0.6 + 0.5 * max(1, len(values))))
    names = list(values)
    data = [[v for v in values[n] if np.isfinite(v)] or [np.nan] for n in names]
    ax.boxplot(data, orientation="horizontal", tick_labels=names, showfliers=True)
    ax.set_xlabel(xlabel)
    fig.tight_layout()
    return save_figure(fig, path)


def trajectories_figure(
    scenario: Scenario, trajectories: dict[str, np.ndarray], path: str | Path, title: str = ""
) -> Path:
    """Paths of several policies on one map."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 6))
    draw_paths(ax, scenario, trajectories, title)
    fig.tight_layout()
    return save_figure(fig, path)


def episodes_figure(episodes: list[tuple[Scenario, np.ndarray, str]]) -> Any:
    """One panel per (scenario, path (T, 2) [m], title): a few episodes side by side; returns the figure."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(episodes), figsize=(4 * len(episodes), 4), squeeze=False)
    for ax, (scenario, path, title) in zip(axes[0], episodes, strict=True):
        draw_paths(ax, scenario, {"": path}, title)
    fig.tight_layout()
    return fig


def draw_paths(ax: Any, scenario: Scenario, trajectories: dict[str, np.ndarray], title: str = "") -> None:
    """A map with paths (T, 2) [m] on it; named paths get a legend."""
    draw_scenario(ax, scenario)
    for name, traj in trajectories.items():
        ax.plot(traj[:, 0], traj[:, 1], lw=1.8, label=name or None)
    if any(trajectories):
        ax.legend(fontsize=8, loc="best")
    ax.set_title(title)


def save_figure(fig: Any, path: str | Path) -> Path:
    """Write a PNG atomically (render to memory, then replace)."""
    import io as _io

    from mca_gym.io import atomic_write_bytes

    buffer = _io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    pyplot().close(fig)
    return atomic_write_bytes(path, buffer.getvalue())
