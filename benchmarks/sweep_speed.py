"""Wall time of one sweep on Ray Tune against the same trials one after another, in one run.

    pip install torch==2.13.0 -e ".[train,sweep]"
    python -m benchmarks.sweep_speed                         # 4 seeds x 100k steps, 200 suite episodes
    python -m benchmarks.sweep_speed --seeds 0 1 --total-timesteps 20000

Both go through ``train.sweep`` with the same flags into fresh folders: ``--backend tune`` (one
CPU per trial, as many at once as the machine has CPUs) and ``--backend sequential``. Each
trial trains and evaluates the same way in both, so the ratio is the speed-up of running the
trials concurrently, Ray's start-up included. The tune sweep runs first, then the sequential one.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed_sweep(backend: str, out: Path, args: argparse.Namespace) -> float:
    """Wall seconds of ``python -m mca_gym.train.sweep --backend BACKEND`` (a fresh process)."""
    command = [
        sys.executable, "-m", "mca_gym.train.sweep", "--backend", backend, "--out", str(out),
        "--seeds", *map(str, args.seeds), "--total-timesteps", str(args.total_timesteps),
        "--eval-episodes", str(args.eval_episodes), "--env-id", args.env_id,
    ]  # fmt: skip
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env-id", default="MCA-LimitCycle-v0", help="registered env id")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3], help="training seeds")
    parser.add_argument("--total-timesteps", type=int, default=100_000, help="env steps per trial")
    parser.add_argument("--eval-episodes", type=int, default=200, help="suite episodes per trial")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="sweep_speed_") as tmp:
        tune_s = timed_sweep("tune", Path(tmp) / "tune", args)
        sequential_s = timed_sweep("sequential", Path(tmp) / "sequential", args)
        same = [
            json.loads((Path(tmp) / kind / "summary.json").read_text())["aggregates"] for kind in ("tune", "sequential")
        ]
    print(f"{len(args.seeds)} trials x {args.total_timesteps} steps, {args.eval_episodes} suite episodes each")
    print(f"  tune:       {tune_s:7.1f} s")
    print(f"  sequential: {sequential_s:7.1f} s")
    print(f"  speed-up:   {sequential_s / tune_s:.2f}x")
    print(f"  same scores in both: {same[0] == same[1]}")


if __name__ == "__main__":
    main()
