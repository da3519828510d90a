"""Score policies on one seeded suite and the report's named scenarios (DESIGN section 6).

    python -m train.evaluate                                   # every shipped policy; 200 episodes
    python -m train.evaluate --policy expert --episodes 50 --out out/eval
    python -m train.evaluate --scenarios my_maps.json --episodes-json out/episodes.json --save-trajectories

Episode i of the suite is ``env.reset(seed=seed + i)``: the same scenario for every policy
(``ppo-supervisor`` runs on the supervisor variant of the id, which draws the same scenarios).
The suite runs ``--num-envs`` episodes at a time on the batched core (``mca_gym.vector``); the
named scenarios run on ``gym.make`` (pymunk).
Metrics come from ``mca_gym.metrics``; the table goes to stdout, and with ``--out`` also to
``summary.md``, ``summary.json``, ``summary.csv``, ``episodes.csv`` and figures.
"""

from __future__ import annotations

import csv
import io
import math
import re
import sys
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
from mca_gym.train.cli import checked_env, parse_env_kwargs
from tqdm import tqdm

import mca_gym  # noqa: F401  (registers the env ids)
from mca_gym import baselines
from mca_gym.cli import run
from mca_gym.evaluation import EpisodeRecord, has_controller_facts, run_episode, run_episodes
from mca_gym.io import atomic_write_json, atomic_write_text
from mca_gym.metrics import summarize
from mca_gym.scenarios import NAMED_SCENARIOS, Scenario, load_scenarios

DEFAULT_POLICIES = ("expert", "expert-pid", "expert-local", "glc", "ppo", "ppo-supervisor", "dwa", "apf", "random")
COLUMNS = [
    ("success_pct", "success %", "{:.1f}"),
    ("collision_pct", "collision %", "{:.1f}"),
    ("out_of_bounds_pct", "out %", "{:.1f}"),
    ("timeout_pct", "timeout %", "{:.1f}"),
    ("path_ratio_mean", "path ratio", "{:.3f}"),
    ("path_ratio_p95", "ratio p95", "{:.3f}"),
    ("spl", "SPL", "{:.3f}"),
    ("barn_mean", "BARN", "{:.3f}"),
    ("sct_mean", "SCT", "{:.3f}"),
    ("switches_mean", "switches", "{:.2f}"),
    ("switches_per_obstacle_mean", "sw/obstacle", "{:.2f}"),
    ("steering_reversals_mean", "steer rev", "{:.2f}"),
    ("min_clearance_min", "min clear [m]", "{:.3f}"),
    ("min_clearance_mean", "mean clear [m]", "{:.3f}"),
    ("time_to_goal_mean", "time to goal [s]", "{:.1f}"),
    ("wall_time_per_episode", "wall [s/ep]", "{:.3f}"),
]


@dataclass
class Args:
    """Evaluate policies on the default suite and the named report scenarios."""

    policy: tuple[str, ...] = DEFAULT_POLICIES
    """Registered policy names (``baselines.POLICIES``), ``ppo:PATH`` / ``ppo-supervisor:PATH`` for a
    model zip of your own (a train.ppo run's model.zip or checkpoint), ``ppo-ensemble:A,B,C`` /
    ``ppo-supervisor-ensemble:A,B,...`` for several zips voting as one (``baselines.ensemble``),
    ``expert-margin:M`` for the expert with a safety margin of M [m] (``NAME-margin:M`` for its variant
    ``NAME``, e.g. ``expert-no-stuck-flip-margin:M``), or ``ppo-margin:M[:PATH]`` for
    a flat model reading its robot's radius M [m] larger (``baselines.ppo.RadiusMargin``)."""
    env_id: str = "MCA-LimitCycle-v0"
    """Registered env id of the suite."""
    episodes: int = 200
    """Number of seeded episodes in the suite (ignored with --scenarios)."""
    seed: int = 0
    """Seed of the first episode; episode i uses seed + i."""
    scenarios: Path | None = None
    """JSON list of scenario dicts (DESIGN format) or names, run in order instead of seeded episodes."""
    named: bool = True
    """Also run the named report scenarios."""
    episodes_json: Path | None = None
    """Write one record per episode (JSON) here."""
    save_trajectories: bool = False
    """Include the [x, y] trajectory in each episode record."""
    out: Path | None = None
    """Folder for summary.md/.json/.csv, episodes.csv and figures."""
    figures: bool = True
    """With --out: draw distributions and a few episodes of each policy on the same maps."""
    progress: bool = True
    """Show a progress bar."""
    env_kwargs: str = "{}"
    """Extra gym.make kwargs as a JSON object, e.g. '{"density": "dense"}' or '{"config": {...}}'."""
    video: Path | None = None
    """Folder for one mp4 per policy of its first --video-episodes episodes of the suite."""
    video_episodes: int = 3
    """Episodes in each policy's video."""
    num_envs: int = 16
    """Worlds stepped at once (``mca_gym.vector``); the per-episode records are the same for any value."""
    torch_threads: int = 1
    """CPU threads of torch for the PPO policies (``benchmarks.policy_threads`` times 1 against 2)."""


def evaluate(args: Args) -> dict[str, Any]:
    """Run the benchmark; returns {"suite": {policy: row}, "named": [...], "records": {...}, "without_modes": [...]}.

    ``without_modes``: the policies whose episodes carry no controller modes (flat actions), for
    which the switch counts are undefined rather than 0.
    """
    unknown = [p for p in args.policy if not baselines.is_policy(p)]
    if unknown:
        raise SystemExit(
            f"unknown policy {unknown}; available: {sorted(baselines.POLICIES)}, or ppo:PATH / "
            "ppo-supervisor:PATH for a model zip written by train.ppo, ppo-ensemble:A,B,C / "
            "ppo-supervisor-ensemble:A,B,... for several, or expert-margin:M (NAME-margin:M for an expert "
            "variant NAME) / ppo-margin:M[:PATH] "
            "with a margin M >= 0 [m]"
        )
    if args.torch_threads < 1:
        raise SystemExit(f"--torch-threads must be >= 1, got {args.torch_threads}")
    if args.num_envs < 1:
        raise SystemExit(f"--num-envs must be >= 1, got {args.num_envs}")
    if args.video is not None and args.video_episodes < 1:
        raise SystemExit(f"--video-episodes must be >= 1, got {args.video_episodes}")
    if args.video is not None:
        try:
            import moviepy  # noqa: F401
        except ImportError:
            raise SystemExit('--video needs moviepy: pip install -e ".[train]"') from None
    if args.episodes < 1 or args.seed < 0:
        raise SystemExit(f"--episodes must be >= 1 and --seed >= 0, got {args.episodes} and {args.seed}")
    env_kwargs = parse_env_kwargs(args.env_kwargs)
    fixed: list[Scenario] | None = load_scenarios(args.scenarios) if args.scenarios else None
    n = len(fixed) if fixed is not None else args.episodes
    records: dict[str, list[EpisodeRecord]] = {}
    suite: dict[str, dict[str, float]] = {}
    seeds = [args.seed + i for i in range(n)]
    built = {}
    for name in args.policy:  # every model loads and is checked against its task before any episode runs
        env_id = baselines.env_id_for(name, args.env_id)
        envs = checked_env(
            env_id, args.env_kwargs, make=gym.make_vec, num_envs=min(args.num_envs, n), autoreset_mode="Disabled"
        )
        built[name] = envs, baselines.make_policy(name, envs)
    bar = tqdm(total=n * len(args.policy), desc="episodes", disable=not args.progress, leave=False)
    for name, (envs, policy) in built.items():
        _set_torch_threads(args.torch_threads)
        records[name] = run_episodes(envs, policy, seeds, fixed, progress=bar)
        suite[name] = summarize([r.metrics for r in records[name]], [r.wall_time for r in records[name]])
    bar.close()
    named = []
    if args.named:
        for scenario_name in NAMED_SCENARIOS:
            for name in args.policy:
                named_env = gym.make(baselines.env_id_for(name, args.env_id), scenario=scenario_name, **env_kwargs)
                m = run_episode(named_env, baselines.make_policy(name, named_env)).metrics
                named.append({"scenario": scenario_name, "policy": name, **m.to_dict()})
    without_modes = [name for name, recs in records.items() if not has_controller_facts(recs)]
    return {"suite": suite, "named": named, "records": records, "without_modes": without_modes}


SWITCH_COLUMNS = ("switches_mean", "switches_per_obstacle_mean")
"""Columns undefined for a policy without controllers: shown as "-"."""


def markdown_table(suite: dict[str, dict[str, float]], without_modes: Collection[str] = ()) -> str:
    """The benchmark table, one row per policy; "-" in the switch columns of ``without_modes``."""
    head = "| policy | episodes | " + " | ".join(label for _, label, _ in COLUMNS) + " |"
    rule = "|" + "---|" * (len(COLUMNS) + 2)
    rows = [head, rule]
    for name, row in suite.items():
        cells = [
            "-" if name in without_modes and key in SWITCH_COLUMNS else _fmt(fmt, row[key]) for key, _, fmt in COLUMNS
        ]
        rows.append(f"| {name} | {int(row['episodes'])} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def named_table(named: list[dict[str, Any]], without_modes: Collection[str] = ()) -> str:
    """The named report scenarios, one row per (scenario, policy); "-" for the switches of ``without_modes``."""
    rows = [
        "| scenario | policy | success | path length [m] | optimal [m] | ratio | switches | min clear [m] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in named:
        rows.append(
            f"| {r['scenario']} | {r['policy']} | {r['success']} | {_fmt('{:.2f}', r['path_length'])} | "
            f"{_fmt('{:.2f}', r['optimal_length'])} | {_fmt('{:.3f}', r['path_ratio'])} | "
            f"{'-' if r['policy'] in without_modes else r['switches']} | "
            f"{_fmt('{:.3f}', r['min_clearance'])} |"
        )
    return "\n".join(rows)


def main(args: Args) -> None:
    """Evaluate, print, and write the requested files."""
    result = evaluate(args)
    suite_name = (
        str(args.scenarios) if args.scenarios else f"{args.env_id}, seeds {args.seed}..{args.seed + args.episodes - 1}"
    )
    text = f"## Suite: {suite_name}\n\n{markdown_table(result['suite'], result['without_modes'])}\n"
    if result["named"]:
        text += f"\n## Named report scenarios\n\n{named_table(result['named'], result['without_modes'])}\n"
    print(text)
    episode_rows = _episode_rows(result["records"], args.save_trajectories)
    if args.episodes_json:
        atomic_write_json(args.episodes_json, episode_rows)
    if args.out:
        atomic_write_text(args.out / "summary.md", text)
        atomic_write_json(args.out / "summary.json", {"suite": result["suite"], "named": result["named"]})
        atomic_write_text(args.out / "summary.csv", _csv([{"policy": k, **v} for k, v in result["suite"].items()]))
        atomic_write_text(
            args.out / "episodes.csv", _csv([{k: v for k, v in r.items() if k != "trajectory"} for r in episode_rows])
        )
        if args.figures:
            _figures(result, args)
    if args.video:
        for path in record_videos(args):
            print(f"video: {path}")


def record_videos(args: Args) -> list[Path]:
    """``args.video/<policy>.mp4``: the first ``args.video_episodes`` episodes of the suite, one after another."""
    from mca_gym.video import episode_frames, write_mp4

    env_kwargs = parse_env_kwargs(args.env_kwargs)
    fixed = load_scenarios(args.scenarios) if args.scenarios else None
    count = min(args.video_episodes, len(fixed) if fixed is not None else args.episodes)
    paths = []
    for name in args.policy:
        env = gym.make(baselines.env_id_for(name, args.env_id), render_mode="rgb_array", **env_kwargs)
        policy = baselines.make_policy(name, env)
        _set_torch_threads(args.torch_threads)
        frames = []
        for i in range(count):
            options = None if fixed is None else {"scenario": fixed[i]}
            frames += episode_frames(env, policy, seed=args.seed + i, options=options)
        fps = env.metadata.get("render_fps", 10)
        env.close()
        paths.append(write_mp4(frames, args.video / f"{re.sub(r'[^A-Za-z0-9_.-]+', '_', name)}.mp4", fps))
    return paths


def _episode_rows(records: dict[str, list[EpisodeRecord]], trajectories: bool) -> list[dict[str, Any]]:
    rows = []
    for name, recs in records.items():
        for i, r in enumerate(recs):
            row = {"policy": name, "scenario_index": i, **r.metrics.to_dict(), "wall_time": r.wall_time}
            if trajectories:
                row["trajectory"] = r.trajectory.round(4).tolist()
            rows.append(row)
    return rows


def _figures(result: dict[str, Any], args: Args) -> None:
    from mca_gym.figures import distribution_figure, trajectories_figure

    records = result["records"]
    distribution_figure(
        {k: [r.metrics.path_ratio for r in v] for k, v in records.items()},
        "path ratio (successes)",
        args.out / "path_ratio.png",
    )
    distribution_figure(
        {k: [float(r.metrics.switches) for r in v] for k, v in records.items()},
        "controller switches per episode",
        args.out / "switches.png",
    )
    first = next(iter(records.values()))
    for i in range(min(3, len(first))):
        trajectories = {k: v[i].trajectory for k, v in records.items()}
        title = first[i].scenario.name or f"suite episode {i}"
        trajectories_figure(first[i].scenario, trajectories, args.out / f"episode_{i}.png", title)


def _set_torch_threads(threads: int) -> None:
    """Cap torch's threads once a policy has loaded it; scripted policies never import torch."""
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(threads)


def _fmt(fmt: str, value: Any) -> str:
    return "-" if value is None or (isinstance(value, float) and not math.isfinite(value)) else fmt.format(value)


def _csv(rows: list[dict[str, Any]]) -> str:
    buffer = io.StringIO()
    if rows:
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return buffer.getvalue()


def cli() -> None:
    """Console-script entry point."""
    run(main, Args)


if __name__ == "__main__":
    cli()
