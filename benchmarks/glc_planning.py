"""gLC* planning time and path quality.

    python -m benchmarks.glc_planning            # report map x 20, 100 random 8-obstacle maps

Reports (after one untimed plan, which loads the compiled kernels) the median and max planning
time, the nodes expanded, the maps without a plan, and the plan length over the exact shortest
path with the same clearance (R_R + M_s).
"""

from __future__ import annotations

import argparse
import statistics

import gymnasium as gym
import numpy as np

import mca_gym  # noqa: F401
from mca_gym import NAMED_SCENARIOS, sample_scenario
from mca_gym.config import GeneratorConfig
from mca_gym.planning.glc import GLCConfig, glc_star
from mca_gym.planning.shortest_path import shortest_path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maps", type=int, default=100, help="random maps")
    parser.add_argument("--obstacles", type=int, default=8, help="obstacles per random map")
    parser.add_argument("--no-shortcuts", action="store_true", help="the teaching code's tree only")
    parser.add_argument("--suite", type=int, default=200, help="also plan the first N episodes of the default suite")
    args = parser.parse_args()
    cfg = GLCConfig(shortcuts=not args.no_shortcuts)

    report = NAMED_SCENARIOS["glc-five-obstacles"]
    glc_star(report, cfg)  # untimed: the compiled kernels load on first use
    runs = [glc_star(report, cfg) for _ in range(20)]
    exact = shortest_path(
        report.start[:2], report.goal, report.obstacle_array, report.robot_radius + cfg.safety_margin, report.bounds
    )
    times = [p.planning_time for p in runs]
    plan = runs[0]
    print(
        f"glc-five-obstacles: planning median {statistics.median(times):.3f} s, max {max(times):.3f} s, "
        f"{plan.nodes_expanded} nodes; length {plan.length:.3f} m vs exact {exact.length:.3f} m "
        f"(ratio {plan.length / exact.length:.4f})"
    )

    if args.maps:
        random_maps(args, cfg)
    if args.suite:
        env = gym.make("MCA-LimitCycle-v0")
        plans = []
        for seed in range(args.suite):
            env.reset(seed=seed)  # the evaluation suite's scenario of episode `seed`
            plans.append(glc_star(env.unwrapped.scenario, cfg))
        times = [p.planning_time for p in plans]
        print(
            f"default suite, {args.suite} episodes: planning median {statistics.median(times):.3f} s, "
            f"max {max(times):.3f} s; no plan on {sum(not p.feasible for p in plans)}"
        )


def random_maps(args: argparse.Namespace, cfg: GLCConfig) -> None:
    """Planning time and length ratio over seeded random maps with a fixed obstacle count."""
    gen = GeneratorConfig(n_obstacles=(args.obstacles, args.obstacles))
    times, nodes, ratios, failed = [], [], [], []
    for seed in range(args.maps):
        s = sample_scenario(np.random.default_rng(seed), gen)
        p = glc_star(s, cfg)
        times.append(p.planning_time)
        nodes.append(p.nodes_expanded)
        if not p.feasible:
            failed.append(seed)
            continue
        ref = shortest_path(s.start[:2], s.goal, s.obstacle_array, s.robot_radius + cfg.safety_margin, s.bounds)
        ratios.append(p.length / ref.length)
    print(
        f"{args.maps} random maps, {args.obstacles} obstacles: planning median {statistics.median(times):.3f} s, "
        f"max {max(times):.3f} s; nodes median {statistics.median(nodes):.0f}, max {max(nodes)}"
    )
    if ratios:
        print(
            f"  no plan on {len(failed)} maps {failed}; length / exact (same clearance): mean {np.mean(ratios):.4f}, "
            f"p95 {np.percentile(ratios, 95):.4f}, max {max(ratios):.4f}"
        )


if __name__ == "__main__":
    main()
