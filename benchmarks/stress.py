"""Policies on maps beyond the shipped models' training distribution, each paired with the expert.

    python -m benchmarks.stress                                    # expert, ppo, ppo-supervisor; 1,000 maps a set
    python -m benchmarks.stress --sets crowded large-robot --policy expert glc dwa --episodes 200

Each set is ``MCA-LimitCycle-v0`` with one generator setting pushed past the range the shipped
models' recipes train on (``ppo-broad`` in ``train/hyperparams/ppo.yml``: 3-12 obstacles, radii
0.21-1.3 m, robot radius 0.1-0.35 m, a path with 0.3 m of clearance). The sets are fixed here,
so a number is comparable across versions; they are reported and never used to choose.

Episode i of a set is ``reset(seed=seed + i)`` under the set's generator, the same map for every
policy (``ppo-supervisor`` on the supervisor id, which draws the same maps). Per set and policy:
success with its 95% Wilson interval, the failures by kind, the path ratio over the exact optimum
(successes), switches per episode ("-" for a policy without controllers), and against the expert
the episodes only one of the two finishes, with McNemar's exact p (``mca_gym.stats.sign_test``).
A model trained with other sensor settings is run with them by ``--env-kwargs``; the sensors draw
nothing, so the maps stay the same.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from typing import Any

from mca_gym.train.evaluate import Args, evaluate

from mca_gym import stats


@dataclass(frozen=True)
class StressSet:
    """One map family beyond the training distribution: what it changes, as ``gym.make`` kwargs."""

    description: str
    env_kwargs: dict[str, Any]


STRESS_SETS: dict[str, StressSet] = {
    "crowded": StressSet(
        "13-16 obstacles, half of them placed against another, in the 10 m arena (training: at most 12)",
        {"config": {"generator": {"n_obstacles": [13, 16], "cluster_probability": 0.5}}},
    ),
    "large-obstacles": StressSet(
        "3-6 obstacles of radius 1.0-1.6 m (training: at most 1.3 m)",
        {"config": {"generator": {"radius": [1.0, 1.6], "n_obstacles": [3, 6]}}},
    ),
    "large-robot": StressSet(
        "robot radius 0.45 m on the default maps (training: 0.1-0.35 m)",
        {"config": {"generator": {"robot_radius": 0.45}}},
    ),
    "tight-gaps": StressSet(
        "dense maps whose guaranteed path keeps only 0.1 m beyond the robot radius from every obstacle "
        "(the generator's 0.3 m; the limit cycles' safety margin is 0.2 m)",
        {"config": {"density": "dense", "generator": {"path_clearance": 0.1}}},
    ),
    "traps": StressSet(
        "the obstructing obstacle replaced by a cup of 5-10 overlapping discs open toward the start, the straight "
        "line to the goal ending in its pocket (training: single discs and chance clusters)",
        {"config": {"generator": {"trap_probability": 1.0}}},
    ),
}
"""Name -> the set's generator change; the env id is ``MCA-LimitCycle-v0``."""

REFERENCE = "expert"
"""The policy every other is paired with."""


def set_kwargs(name: str, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Set ``name``'s ``gym.make`` kwargs with ``extra`` merged in, mapping by mapping.

    ``extra`` may add what a set leaves alone (the sensor settings a model was trained with, say);
    a ValueError names any value it would change that the set fixes, so no set loses its change.
    """
    return _merged(STRESS_SETS[name].env_kwargs, extra or {}, name, "")


def _merged(base: dict[str, Any], extra: dict[str, Any], name: str, path: str) -> dict[str, Any]:
    merged = dict(base)
    for key, value in extra.items():
        if isinstance(merged.get(key), dict) and isinstance(value, dict):
            merged[key] = _merged(merged[key], value, name, f"{path}{key}.")
        elif key in merged:
            raise ValueError(
                f"--env-kwargs sets {path}{key} = {value!r}, which stress set {name!r} fixes to {merged[key]!r}; "
                "leave it out (the set's change is what the benchmark measures)"
            )
        else:
            merged[key] = value
    return merged


def run_set(
    name: str, policies: list[str], episodes: int, seed: int, num_envs: int, extra: dict[str, Any] | None = None
) -> dict[str, Any]:
    """``train.evaluate`` of ``policies`` (the expert first) on ``episodes`` maps of set ``name``.

    ``extra``: more ``gym.make`` kwargs for every policy's env (:func:`set_kwargs`).
    """
    ordered = [REFERENCE] + [p for p in policies if p != REFERENCE]
    args = Args(
        policy=tuple(ordered),
        episodes=episodes,
        seed=seed,
        named=False,
        progress=False,
        num_envs=num_envs,
        env_kwargs=json.dumps(set_kwargs(name, extra)),
    )
    return evaluate(args)


def table(result: dict[str, Any]) -> str:
    """One markdown row per policy: success [CI], failures, path ratio, switches, pairing with the expert."""
    rows = [
        "| policy | success % [95% CI] | collision % | out % | timeout % | path ratio | switches "
        "| only expert / only it (p) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    reference = [r.metrics.success for r in result["records"][REFERENCE]]
    for name, row in result["suite"].items():
        won = [r.metrics.success for r in result["records"][name]]
        n = len(won)
        low, high = stats.wilson_interval(sum(won), n)
        paired = "-"
        if name != REFERENCE:
            only_ref, only_it = stats.discordant(reference, won)
            paired = f"{only_ref} / {only_it} ({stats.sign_test(only_ref, only_it):.2g})"
        switches = "-" if name in result["without_modes"] else f"{row['switches_mean']:.2f}"
        rows.append(
            f"| {name} | {row['success_pct']:.1f} [{100 * low:.1f}, {100 * high:.1f}] | {row['collision_pct']:.1f} | "
            f"{row['out_of_bounds_pct']:.1f} | {row['timeout_pct']:.1f} | {row['path_ratio_mean']:.3f} | "
            f"{switches} | {paired} |"
        )
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sets", nargs="+", default=list(STRESS_SETS), choices=list(STRESS_SETS), help="stress sets")
    parser.add_argument(
        "--policy", nargs="+", default=["ppo", "ppo-supervisor"], help="policies besides the expert (registered names)"
    )
    parser.add_argument("--episodes", type=int, default=1000, help="maps per set (seeds --seed ..)")
    parser.add_argument("--seed", type=int, default=0, help="seed of each set's first map")
    parser.add_argument("--num-envs", type=int, default=50, help="worlds stepped at once (train.evaluate --num-envs)")
    parser.add_argument(
        "--env-kwargs",
        type=json.loads,
        default={},
        help="JSON of more gym.make kwargs for every policy, merged into each set's (a model's sensor settings, "
        'e.g. \'{"config": {"sensor": {"gap_range": 2.0}}}\'); refused where it changes what a set fixes',
    )
    args = parser.parse_args()
    if not isinstance(args.env_kwargs, dict):
        parser.error(f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")
    for name in args.sets:  # every merge checked before any episode runs
        try:
            set_kwargs(name, args.env_kwargs)
        except ValueError as error:
            parser.error(str(error))
    for name in args.sets:
        result = run_set(name, args.policy, args.episodes, args.seed, args.num_envs, args.env_kwargs)
        print(f"## {name}: {STRESS_SETS[name].description}; seeds {args.seed}..{args.seed + args.episodes - 1}\n")
        print(table(result) + "\n", flush=True)


if __name__ == "__main__":
    main()
