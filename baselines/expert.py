"""The report's figures for the MCA expert on one scenario, by one command.

    python -m baselines.expert --scenario report-two-obstacles --figures out/
    python -m baselines.expert --scenario report-one-obstacle --attraction pid --figures out/

Writes ``{scenario}_{attraction}.png`` (path with obstacles, limit-cycle and influence circles;
Lyapunov function, linear speed, angular speed and controller indicator over time) and prints
the episode's metrics.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import gymnasium as gym

import mca_gym  # noqa: F401  (registers the env ids)
from mca_gym.cli import run
from mca_gym.evaluation import run_episode
from mca_gym.figures import episode_figure
from mca_gym.io import json_safe
from mca_gym.policies import ExpertPolicy


@dataclass
class Args:
    """Run the MCA expert on one scenario and draw the report's figures."""

    scenario: str = "report-two-obstacles"
    """A named scenario (see mca_gym.NAMED_SCENARIOS) or a path to a scenario JSON dict."""
    attraction: Literal["lyapunov", "pid"] = "lyapunov"
    """Attraction controller: u = -K M^-1 e, or the report's PID variant."""
    figures: Path = Path("out")
    """Output folder of the PNG."""
    env_id: str = "MCA-LimitCycle-v0"
    """Env id (its config sets dt, limits and observation)."""


def main(args: Args) -> Path:
    """Run one episode and write its figure; returns the PNG path."""
    spec: str | dict = args.scenario
    if args.scenario.endswith(".json"):
        spec = json.loads(Path(args.scenario).read_text())
    env = gym.make(args.env_id, scenario=spec)
    record = run_episode(env, ExpertPolicy.for_env(env, attraction=args.attraction))
    scenario = env.unwrapped.scenario
    name = scenario.name or Path(args.scenario).stem
    m = record.metrics
    title = (
        f"{name}: MCA ({args.attraction}), {m.switches} switches, "
        f"path {m.path_length:.2f} m (optimum {m.optimal_length:.2f} m)"
    )
    path = episode_figure(
        scenario, record, args.figures / f"{name}_{args.attraction}.png", title, env.unwrapped.config.dt
    )
    print(json.dumps(json_safe(m.to_dict()), indent=2))
    print(f"wrote {path}")
    return path


if __name__ == "__main__":
    run(main, Args)
