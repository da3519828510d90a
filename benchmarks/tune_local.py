"""Gain grid of the reactive classics (``dwa``, ``apf``) on held-apart seeds, never on the suite.

    python -m benchmarks.tune_local --policy dwa      # seeds 50,000-50,199, default generator
    python -m benchmarks.tune_local --policy apf --episodes 200 --density dense

Selection rule, fixed before any run: the highest success rate; among configurations within one
episode of it, the lowest mean path ratio. The suite (seeds 0-199) and the confirmation sets
(30,000 and 40,000 on) are never used here. Prints one row per configuration and the choice.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time

import gymnasium as gym
from mca_gym.baselines.apf import APFConfig, APFPolicy
from mca_gym.baselines.dwa import DWAConfig, DWAPolicy

import mca_gym  # noqa: F401
from mca_gym.evaluation import run_episodes
from mca_gym.metrics import summarize

GRIDS = {
    "dwa": (
        DWAConfig,
        DWAPolicy,
        {"heading": [0.5, 1.0, 2.0], "clearance": [0.2, 0.5, 1.0], "velocity": [0.2, 0.5, 1.0]},
    ),
    "apf": (APFConfig, APFPolicy, {"k_rep": [0.02, 0.05, 0.1, 0.2], "rho0": [0.5, 0.8, 1.2], "k_w": [1.0, 2.0, 4.0]}),
}
"""Policy -> (config class, policy class, grid of the main gains)."""
TUNING_SEED = 50_000


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", choices=sorted(GRIDS), required=True, help="planner whose gains are searched")
    parser.add_argument("--episodes", type=int, default=200, help="held-apart episodes per configuration")
    parser.add_argument("--density", default="default", help="generator preset of the episodes")
    parser.add_argument("--num-envs", type=int, default=50, help="worlds stepped at once")
    args = parser.parse_args()
    config_cls, policy_cls, grid = GRIDS[args.policy]
    envs = gym.make_vec("MCA-LimitCycle-v0", num_envs=args.num_envs, density=args.density, autoreset_mode="Disabled")
    seeds = range(TUNING_SEED, TUNING_SEED + args.episodes)
    rows = []
    for values in itertools.product(*grid.values()):
        gains = dict(zip(grid, values, strict=True))
        began = time.perf_counter()
        records = run_episodes(envs, policy_cls(envs, config_cls(**gains)), seeds)
        row = summarize([r.metrics for r in records])
        rows.append({**gains, "success_pct": row["success_pct"], "collision_pct": row["collision_pct"],
                     "timeout_pct": row["timeout_pct"], "path_ratio_mean": row["path_ratio_mean"],
                     "steering_reversals_mean": row["steering_reversals_mean"],
                     "seconds": round(time.perf_counter() - began, 1)})  # fmt: skip
        print(json.dumps(rows[-1]), flush=True)
    best = max(r["success_pct"] for r in rows)
    near = [r for r in rows if r["success_pct"] >= best - 100.0 / args.episodes]
    choice = min(near, key=lambda r: r["path_ratio_mean"])
    print("chosen:", json.dumps(choice))


if __name__ == "__main__":
    main()
