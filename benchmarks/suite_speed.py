"""Wall time of the evaluation suite with one world against many (``train.evaluate --num-envs``), paired.

    python -m benchmarks.suite_speed                          # the expert, 200 episodes, N = 1 and 50
    python -m benchmarks.suite_speed --policy glc --episodes 50 --num-envs 1 16

Two measurements per N, each in ``--rounds`` rounds of (N = first, N = second, ...) back to back;
the ratios are the medians of the rounds' ratios, so a slow spell of a shared machine lands on
both sides of one ratio:

* **suite**: ``train.evaluate.evaluate`` on the seeded suite (no named scenarios) in this
  process, after one untimed run has loaded the compiled kernels: the suite itself;
* **command**: the whole ``python -m mca_gym.train.evaluate ... --no-named`` in a fresh process,
  so the interpreter's start, the imports and the loading of the compiled kernels (about a
  second here, whatever N) count too.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

from mca_gym.train.evaluate import Args, evaluate


def suite_seconds(policy: str, episodes: int, num_envs: int) -> float:
    """Wall seconds of one ``evaluate`` of ``policy`` on the suite's first ``episodes`` seeds, N worlds at once."""
    args = Args(policy=(policy,), episodes=episodes, named=False, progress=False, num_envs=num_envs)
    start = time.perf_counter()
    evaluate(args)
    return time.perf_counter() - start


def command_seconds(policy: str, episodes: int, num_envs: int) -> float:
    """Wall seconds of the whole evaluation command in a fresh process."""
    command = [sys.executable, "-m", "mca_gym.train.evaluate", "--policy", policy, "--episodes", str(episodes)]
    command += ["--num-envs", str(num_envs), "--no-named", "--no-progress"]
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", default="expert", help="registered policy name (baselines.POLICIES)")
    parser.add_argument("--episodes", type=int, default=200, help="episodes of the seeded suite (seeds 0..)")
    parser.add_argument(
        "--num-envs", type=int, nargs="+", default=[1, 50], help="worlds at once; the first is the reference"
    )
    parser.add_argument("--rounds", type=int, default=3, help="paired measurements of every N")
    args = parser.parse_args()
    suite_seconds(args.policy, min(args.episodes, 8), max(args.num_envs))  # load the kernels, untimed
    rows = {}
    for name, measure in (("suite", suite_seconds), ("command", command_seconds)):
        rounds = [[measure(args.policy, args.episodes, n) for n in args.num_envs] for _ in range(args.rounds)]
        rows[name] = rounds
    print(f"{args.policy}, {args.episodes} episodes of the seeded suite; {args.rounds} rounds, medians")
    first = args.num_envs[0]
    print(f"| N | suite [s] | x N = {first} | whole command [s] | x N = {first} |")
    print("|---|---|---|---|---|")
    for k, n in enumerate(args.num_envs):
        cells = []
        for name in ("suite", "command"):
            seconds = [r[k] for r in rows[name]]
            ratios = [r[0] / r[k] for r in rows[name]]
            spread = f"({min(ratios):.2f}-{max(ratios):.2f})"
            cells.append(f"{statistics.median(seconds):.2f} | {statistics.median(ratios):.2f} {spread}")
        print(f"| {n} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
