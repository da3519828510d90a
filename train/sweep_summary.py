"""The summary of a ``train.sweep``: per-trial rows, rliable statistics per grid point, a performance profile."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from mca_gym import stats
from mca_gym.io import atomic_write_json, atomic_write_text


def summarize(out: Path, trials: list[str], env_id: str, eval_episodes: int, reps: int) -> dict[str, Any]:
    """``out/summary.json``, ``summary.md`` and ``profile.png`` from the result.json of each trial named.

    ``reps``: stratified-bootstrap resamples per interval.

    Raises:
        RuntimeError: a trial has no result yet.
    """
    rows = []
    for name in trials:
        path = out / "trials" / name / "result.json"
        if not path.is_file():
            raise RuntimeError(f"trial {name} has no result ({path}); run the sweep again to finish it")
        rows.append(json.loads(path.read_text()))
    supervisor = "Supervisor" in env_id
    names = ["success", "path_ratio"] + (["switches"] if supervisor else [])
    points: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        points.setdefault(json.dumps(row["overrides"], sort_keys=True), []).append(row)
    aggregates = {
        key: {
            "overrides": group[0]["overrides"],
            "seeds": [r["seed"] for r in group],
            **{name: _score_summary([r[name] for r in group], reps) for name in names},
        }
        for key, group in points.items()
    }
    summary = {"env_id": env_id, "eval_episodes": eval_episodes, "trials": rows, "aggregates": aggregates}
    atomic_write_json(out / "summary.json", summary)
    atomic_write_text(out / "summary.md", _markdown(summary, names))
    _profile(points, out / "profile.png", reps)
    return summary


def _score_summary(values: list[float | None], reps: int) -> dict[str, Any]:
    """``stats.summary`` of the runs where the score is defined (path ratio needs a success), and their count."""
    defined = [v for v in values if v is not None]
    if not defined:
        return {"iqm": None, "ci_low": None, "ci_high": None, "runs": values, "defined": 0}
    return {**stats.summary(defined, reps), "runs": values, "defined": len(defined)}


def _markdown(summary: dict[str, Any], names: list[str]) -> str:
    head = "| overrides | seeds | " + " | ".join(f"{n} IQM [95% CI]" for n in names) + " | per seed (success) |"
    lines = [
        f"# Sweep on {summary['env_id']}: suite of {summary['eval_episodes']} episodes per trial",
        "",
        "IQM over training seeds, 95% stratified-bootstrap interval (rliable; `mca_gym.stats`). A run's path "
        "ratio is its mean over successful episodes; runs without one are left out of that column.",
        "",
        head,
        "|" + "---|" * (3 + len(names)),
    ]
    for agg in summary["aggregates"].values():
        cells = [
            "-" if agg[n]["iqm"] is None else f"{agg[n]['iqm']:.3f} [{agg[n]['ci_low']:.3f}, {agg[n]['ci_high']:.3f}]"
            for n in names
        ]
        per_seed = ", ".join(f"{s}: {v:.3f}" for s, v in zip(agg["seeds"], agg["success"]["runs"], strict=True))
        lines.append(
            f"| {json.dumps(agg['overrides']) or '{}'} | {len(agg['seeds'])} | "
            + " | ".join(cells)
            + f" | {per_seed} |"
        )
    return "\n".join(lines) + "\n"


def _profile(points: dict[str, list[dict[str, Any]]], path: Path, reps: int) -> None:
    """Performance profile of suite success: fraction of runs above tau, per grid point, with bands."""
    import numpy as np

    from mca_gym.figures import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5))
    taus = np.linspace(0.0, 1.0, 101)
    for key, group in points.items():
        fraction, low, high = stats.performance_profile([r["success"] for r in group], taus, reps)
        (line,) = ax.plot(taus, fraction, label=key if key != "{}" else "recipe")
        ax.fill_between(taus, low, high, color=line.get_color(), alpha=0.2)
    ax.set_xlabel("suite success rate tau")
    ax.set_ylabel("fraction of runs > tau")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)
