"""Compare two policies episode by episode on the same suite, from ``train.evaluate``'s episodes.csv.

    python -m train.compare out/expert/episodes.csv out/ppo/episodes.csv
    python -m train.compare out/eval/episodes.csv --policy-a expert --policy-b ppo --metrics path_ratio switches

Episode i of A is paired with episode i of B; the two must be the same scenarios (same env id,
``--seed`` and ``--episodes``; the optimal lengths are checked). Success: how many pairs only A,
only B or both reach the goal, and McNemar's exact test on the pairs where they differ
(``mca_gym.stats.sign_test``). Each metric: over the pairs where both reach the goal, the mean of
B - A with its 95% bootstrap interval over pairs, the median, and how often B is below A
(``mca_gym.stats.paired_difference``). For the path ratio, pairs that differ by more than
``--route-gap`` are counted apart, with their scenario indices: there the two took different
routes (the other side of an obstacle), not the same route driven differently. ``train.evaluate
--policy A B --seed S+i --episodes 1 --out DIR`` draws episode i of a suite seeded from S.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import tyro

from mca_gym import stats
from mca_gym.cli import run

OUTCOMES = ("success", "collision", "out_of_bounds", "timeout")


@dataclass
class Args:
    """Compare two policies episode by episode on one suite."""

    files: Annotated[tuple[Path, ...], tyro.conf.Positional]
    """One episodes.csv holding both policies, or two (A's, then B's)."""
    policy_a: str | None = None
    """Policy column value of A (needed when its file holds more than one policy)."""
    policy_b: str | None = None
    """Policy column value of B (needed when its file holds more than one policy)."""
    metrics: tuple[str, ...] = ("path_ratio",)
    """episodes.csv columns compared over the pairs where both reach the goal."""
    route_gap: float = 0.05
    """Path-ratio difference above which a pair counts as two different routes."""
    reps: int = 2000
    """Bootstrap resamples of the pairs per interval."""
    seed: int = 0
    """Seed of the bootstrap."""
    out: Path | None = None
    """Also write the report here (markdown)."""


def read_episodes(path: Path, policy: str | None) -> list[dict[str, str]]:
    """The rows of one policy in an episodes.csv, in scenario order.

    Raises:
        FileNotFoundError: no such file.
        ValueError: the policy is not in the file, or the file holds several and none was named.
    """
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    names = sorted({r["policy"] for r in rows})
    if policy is None:
        if len(names) != 1:
            raise ValueError(f"{path} holds {len(names)} policies {names}; name one with --policy-a / --policy-b")
        policy = names[0]
    if policy not in names:
        raise ValueError(f"{path} has no rows of policy {policy!r}; it holds {names}")
    return sorted((r for r in rows if r["policy"] == policy), key=lambda r: int(r["scenario_index"]))


def pair(a: list[dict[str, str]], b: list[dict[str, str]]) -> None:
    """Check that A and B ran the same scenarios, episode for episode.

    Raises:
        ValueError: their episode counts, indices or optimal lengths differ.
    """
    if [r["scenario_index"] for r in a] != [r["scenario_index"] for r in b]:
        raise ValueError(f"A has {len(a)} episodes and B {len(b)}, not the same indices: evaluate both on one suite")
    for ra, rb in zip(a, b, strict=True):
        la, lb = float(ra["optimal_length"]), float(rb["optimal_length"])
        if not math.isclose(la, lb, rel_tol=1e-9, abs_tol=1e-9):
            raise ValueError(
                f"episode {ra['scenario_index']} is not the same scenario (optimal length {la} against {lb}): "
                "evaluate both with the same --env-id, --seed and --episodes"
            )


def compare(a: list[dict[str, str]], b: list[dict[str, str]], args: Args) -> dict[str, Any]:
    """Paired outcomes and metric differences (B - A) of two policies' episodes of one suite."""
    pair(a, b)
    won_a = np.array([r["success"] == "True" for r in a])
    won_b = np.array([r["success"] == "True" for r in b])
    only_a, only_b = stats.discordant(won_a, won_b)
    result: dict[str, Any] = {
        "episodes": len(a),
        "outcomes": {o: [sum(r[o] == "True" for r in a), sum(r[o] == "True" for r in b)] for o in OUTCOMES},
        "success": {"both": int((won_a & won_b).sum()), "only_a": only_a, "only_b": only_b},
        "success_p": stats.sign_test(only_a, only_b),
        "metrics": {},
    }
    both = np.flatnonzero(won_a & won_b)
    for name in args.metrics:
        if name not in a[0]:
            raise ValueError(f"episodes.csv has no column {name!r}; columns: {sorted(a[0])}")
        if both.size == 0:
            result["metrics"][name] = None
            continue
        x, y = _column(a, both, name, "A"), _column(b, both, name, "B")
        row = stats.paired_difference(x, y, args.reps, 0.95, args.seed)
        if name == "path_ratio":
            d, index = y - x, np.array([int(a[i]["scenario_index"]) for i in both])
            longer, shorter = d > args.route_gap, d < -args.route_gap
            row["routes"] = {
                "b_longer": [int(longer.sum()), float(d[longer].sum())],
                "b_shorter": [int(shorter.sum()), float(d[shorter].sum())],
                "same_route": _same_route(x, y, args.route_gap),
                "episodes": {"b_longer": index[longer].tolist(), "b_shorter": index[shorter].tolist()},
            }
        result["metrics"][name] = row
    return result


def _column(rows: list[dict[str, str]], picks: np.ndarray, name: str, side: str) -> np.ndarray:
    """Column ``name`` of the rows ``picks`` as floats.

    Raises:
        ValueError: a value is empty or not a number (the metric is undefined for that episode).
    """
    values = []
    for i in picks:
        try:
            values.append(float(rows[i][name]))
        except ValueError:
            raise ValueError(
                f"{side}'s {name} is {rows[i][name]!r} in episode {rows[i]['scenario_index']}, where both reached "
                "the goal: compare a metric defined on every successful episode"
            ) from None
    return np.array(values)


def _same_route(x: np.ndarray, y: np.ndarray, gap: float) -> list[float] | None:
    """[pairs, mean A, mean B] over the pairs within ``gap`` of each other."""
    keep = np.abs(y - x) <= gap
    return [int(keep.sum()), float(x[keep].mean()), float(y[keep].mean())] if keep.any() else None


def markdown(result: dict[str, Any], name_a: str, name_b: str, gap: float) -> str:
    """The comparison as a short markdown report."""
    s = result["success"]
    lines = [
        f"A = {name_a}, B = {name_b}: {result['episodes']} paired episodes",
        "",
        "| outcome | A | B |",
        "|---|---|---|",
        *(f"| {o} | {na} | {nb} |" for o, (na, nb) in result["outcomes"].items()),
        "",
        f"Success in both {s['both']}, only A {s['only_a']}, only B {s['only_b']}; "
        f"McNemar's exact p = {result['success_p']:.3g}.",
        "",
        "| metric (both succeed) | pairs | A | B | B - A mean [95% CI] | median | B below A |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, m in result["metrics"].items():
        if m is None:
            lines.append(f"| {name} | 0 | - | - | - | - | - |")
            continue
        lines.append(
            f"| {name} | {m['pairs']} | {m['mean_a']:.4f} | {m['mean_b']:.4f} | {m['mean']:+.4f} "
            f"[{m['ci_low']:+.4f}, {m['ci_high']:+.4f}] | {m['median']:+.4f} | {100 * m['below']:.1f}% |"
        )
    routes = (result["metrics"].get("path_ratio") or {}).get("routes")
    if routes:
        (nl, sl), (ns, ss), same = routes["b_longer"], routes["b_shorter"], routes["same_route"]
        lines += [
            "",
            f"Path ratio, pairs more than {gap} apart (different routes): B longer in {nl} (sum {sl:+.3f}), "
            f"B shorter in {ns} (sum {ss:+.3f})."
            + (f" The other {same[0]} pairs: A {same[1]:.4f}, B {same[2]:.4f}." if same else ""),
        ]
        for side, label in (("b_longer", "B longer"), ("b_shorter", "B shorter")):
            if routes["episodes"][side]:
                lines.append(f"{label}, scenario indices: {', '.join(map(str, routes['episodes'][side]))}.")
    return "\n".join(lines) + "\n"


def main(args: Args) -> dict[str, Any]:
    """Read, pair, compare, print (and with --out write) the report."""
    if len(args.files) not in (1, 2):
        raise ValueError(f"give one episodes.csv holding both policies, or two; got {len(args.files)} files")
    if not (args.route_gap > 0 and math.isfinite(args.route_gap)):
        raise ValueError(f"--route-gap must be a positive path-ratio difference, got {args.route_gap}")
    file_a, file_b = args.files[0], args.files[-1]
    if len(args.files) == 1 and (args.policy_a is None or args.policy_b is None):
        raise ValueError("with one file, name both policies: --policy-a NAME --policy-b NAME")
    a, b = read_episodes(file_a, args.policy_a), read_episodes(file_b, args.policy_b)
    result = compare(a, b, args)
    report = markdown(result, a[0]["policy"], b[0]["policy"], args.route_gap)
    print(report, end="")
    if args.out is not None:
        from mca_gym.io import atomic_write_text

        atomic_write_text(args.out, report)
    return result


def cli() -> None:
    """Console-script entry point."""
    run(main, Args)


if __name__ == "__main__":
    cli()
