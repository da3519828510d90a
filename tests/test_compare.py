"""Paired comparison of two policies' episodes (``train.compare``, ``mca_gym.stats``)."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from scipy.stats import binomtest

from mca_gym import stats

pytest.importorskip("tyro")

from mca_gym.train import compare  # noqa: E402

FIELDS = [
    "policy",
    "scenario_index",
    "success",
    "collision",
    "out_of_bounds",
    "timeout",
    "optimal_length",
    "path_ratio",
    "switches",
]


def _write(path, policy, successes, ratios, optimal=None, switches=None):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for i, (ok, r) in enumerate(zip(successes, ratios, strict=True)):
            w.writerow(
                {
                    "policy": policy,
                    "scenario_index": i,
                    "success": ok,
                    "collision": not ok,
                    "out_of_bounds": False,
                    "timeout": False,
                    "optimal_length": (optimal or [5.0 + i] * len(ratios))[i],
                    "path_ratio": r if ok else "",
                    "switches": (switches or [0] * len(ratios))[i],
                }
            )
    return path


@pytest.mark.parametrize(("wins", "losses"), [(0, 0), (0, 5), (3, 10), (7, 7), (12, 1), (40, 25)])
def test_sign_test_is_the_exact_binomial_test(wins, losses):
    expected = 1.0 if wins + losses == 0 else binomtest(wins, wins + losses).pvalue
    assert stats.sign_test(wins, losses) == pytest.approx(expected)


def test_paired_difference_counts_pairs_and_holds_the_mean():
    a = np.random.default_rng(0).normal(1.1, 0.05, size=300)
    b = a - 0.01 + np.random.default_rng(1).normal(0, 0.002, size=300)
    d = stats.paired_difference(a, b, reps=500, seed=2)
    assert d["pairs"] == 300 and d["mean"] == pytest.approx(np.mean(b - a))
    assert d["ci_low"] < d["mean"] < d["ci_high"] < 0  # a clear, consistent improvement
    assert d["below"] + d["equal"] + d["above"] == pytest.approx(1.0)
    assert d == stats.paired_difference(a, b, reps=500, seed=2)


@pytest.mark.parametrize(("a", "b"), [([], []), ([1.0, 2.0], [1.0]), ([1.0, np.nan], [1.0, 2.0])])
def test_paired_difference_refuses_what_is_not_pairs(a, b):
    with pytest.raises(ValueError, match="pairs|finite"):
        stats.paired_difference(a, b)


def test_compare_pairs_outcomes_and_routes(tmp_path):
    ratios_a = [1.05, 1.10, 1.08, 1.20, 1.07]
    ratios_b = [1.04, 1.30, 1.07, 1.20, 1.00]  # pair 1 a longer route, pair 4 a shorter one
    fa = _write(tmp_path / "a.csv", "expert", [True, True, True, True, True], ratios_a, switches=[1, 2, 3, 4, 5])
    fb = _write(tmp_path / "b.csv", "ppo", [True, True, True, False, True], ratios_b, switches=[1, 1, 1, 1, 1])
    result = compare.main(compare.Args(files=(fa, fb), metrics=("path_ratio", "switches"), reps=200))
    assert result["success"] == {"both": 4, "only_a": 1, "only_b": 0}
    assert result["outcomes"]["collision"] == [0, 1]
    ratio = result["metrics"]["path_ratio"]
    kept = [0, 1, 2, 4]  # the pairs where both succeed
    assert ratio["pairs"] == 4
    assert ratio["mean"] == pytest.approx(np.mean([ratios_b[i] - ratios_a[i] for i in kept]))
    assert ratio["routes"]["b_longer"] == [1, pytest.approx(0.20)]
    assert ratio["routes"]["b_shorter"] == [1, pytest.approx(-0.07)]
    assert ratio["routes"]["same_route"] == [2, pytest.approx(1.065), pytest.approx(1.055)]
    assert ratio["routes"]["episodes"] == {"b_longer": [1], "b_shorter": [4]}  # scenario indices
    assert result["metrics"]["switches"]["mean"] == pytest.approx(np.mean([0, -1, -2, -4]))


def test_compare_reads_two_policies_from_one_file(tmp_path, capsys):
    one = tmp_path / "both.csv"
    _write(tmp_path / "a.csv", "expert", [True] * 3, [1.1, 1.1, 1.1])
    _write(tmp_path / "b.csv", "ppo", [True] * 3, [1.0, 1.2, 1.1])
    lines = (tmp_path / "a.csv").read_text().splitlines() + (tmp_path / "b.csv").read_text().splitlines()[1:]
    one.write_text("\n".join(lines) + "\n")
    out = tmp_path / "report.md"
    result = compare.main(compare.Args(files=(one,), policy_a="expert", policy_b="ppo", reps=100, out=out))
    assert result["metrics"]["path_ratio"]["median"] == pytest.approx(0.0)
    assert out.read_text() == capsys.readouterr().out
    assert "B longer, scenario indices: 1." in out.read_text() and "B shorter, scenario indices: 0." in out.read_text()
    with pytest.raises(ValueError, match="holds 2 policies"):
        compare.read_episodes(one, None)
    with pytest.raises(ValueError, match="no rows of policy 'dwa'"):
        compare.read_episodes(one, "dwa")


def test_compare_refuses_different_suites(tmp_path):
    fa = _write(tmp_path / "a.csv", "expert", [True] * 3, [1.1] * 3)
    fb = _write(tmp_path / "b.csv", "ppo", [True] * 3, [1.1] * 3, optimal=[5.0, 6.5, 7.0])
    with pytest.raises(ValueError, match="episode 1 is not the same scenario"):
        compare.main(compare.Args(files=(fa, fb)))
    fc = _write(tmp_path / "c.csv", "ppo", [True] * 2, [1.1] * 2)
    with pytest.raises(ValueError, match="not the same indices"):
        compare.main(compare.Args(files=(fa, fc)))
    with pytest.raises(ValueError, match="route-gap"):
        compare.main(compare.Args(files=(fa, fa), route_gap=0.0))
    with pytest.raises(ValueError, match="no column 'speed'"):
        compare.main(compare.Args(files=(fa, fa), metrics=("speed",)))
    text = fa.read_text().splitlines()
    text[2] = text[2].replace(",1.1,0", ",,0")  # episode 1 succeeded without a path ratio
    fa.write_text("\n".join(text) + "\n")
    same = _write(tmp_path / "d.csv", "ppo", [True] * 3, [1.1] * 3)
    with pytest.raises(ValueError, match="A's path_ratio is '' in episode 1"):
        compare.main(compare.Args(files=(fa, same)))
