"""rliable-style aggregates (``mca_gym.stats``) against their definitions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import trim_mean

from mca_gym import stats


@pytest.mark.parametrize("n", [1, 3, 4, 7, 10, 33])
def test_iqm_is_scipys_quarter_trimmed_mean(n):
    scores = np.random.default_rng(n).uniform(size=n)
    assert stats.iqm(scores) == pytest.approx(trim_mean(scores, 0.25))


def test_iqm_ignores_one_outlying_run():
    assert stats.iqm([0.9, 0.91, 0.92, 0.0]) == pytest.approx(np.mean([0.9, 0.91]))


def test_iqm_pools_a_score_matrix():
    matrix = np.array([[0.1, 0.5], [0.2, 0.6], [0.3, 0.7], [0.4, 0.8]])
    assert stats.iqm(matrix) == pytest.approx(trim_mean(matrix.reshape(-1), 0.25))


def test_bootstrap_interval_holds_the_statistic_and_is_seeded():
    scores = np.random.default_rng(0).normal(0.8, 0.05, size=10)
    low, high = stats.stratified_bootstrap_ci(scores, reps=500, seed=3)
    assert low <= stats.iqm(scores) <= high and low < high
    assert (low, high) == stats.stratified_bootstrap_ci(scores, reps=500, seed=3)


def test_bootstrap_resamples_runs_within_each_task():
    """Each task keeps its own runs: a resample of a task whose runs are all equal is that value."""
    matrix = np.column_stack([np.full(5, 0.2), np.full(5, 0.9)])
    low, high = stats.stratified_bootstrap_ci(matrix, statistic=lambda s: float(s[:, 1].mean()), reps=200)
    assert low == high == pytest.approx(0.9)


def test_interval_of_one_run_is_the_point():
    assert stats.stratified_bootstrap_ci([0.7], reps=50) == (pytest.approx(0.7), pytest.approx(0.7))


def test_performance_profile_falls_with_tau_and_bands_hold_it():
    scores = [0.2, 0.5, 0.9, 0.95]
    taus = np.linspace(0, 1, 11)
    fraction, low, high = stats.performance_profile(scores, taus, reps=300)
    assert np.all(np.diff(fraction) <= 0)
    assert fraction[0] == 1.0 and fraction[-1] == 0.0
    assert np.all(low <= fraction + 1e-12) and np.all(fraction <= high + 1e-12)


@pytest.mark.parametrize("bad", [[], [[np.nan, 1.0]], np.zeros((2, 2, 2))])
def test_bad_scores_are_refused(bad):
    with pytest.raises(ValueError, match="scores"):
        stats.iqm(bad)


def test_summary_lists_every_run():
    out = stats.summary([0.5, 0.7, 0.9], reps=100)
    assert out["runs"] == [0.5, 0.7, 0.9] and out["min"] == 0.5 and out["max"] == 0.9
    assert out["ci_low"] <= out["iqm"] <= out["ci_high"]


@pytest.mark.parametrize("k, n", [(199, 200), (0, 10), (10, 10), (976, 1000), (3, 7)])
def test_wilson_bounds_are_where_the_score_test_rejects(k, n):
    """Wilson's interval inverts the score test: each bound p solves (k/n - p)^2 = z^2 p (1 - p) / n."""
    z = 1.959964
    low, high = stats.wilson_interval(k, n)
    assert low <= k / n <= high
    for p in (low, high):
        assert (k / n - p) ** 2 == pytest.approx(z * z * p * (1 - p) / n, abs=1e-12)
    assert stats.wilson_interval(0, 10)[1] == pytest.approx(0.2775, abs=1e-4)  # the textbook value


def test_wilson_refuses_impossible_counts():
    with pytest.raises(ValueError, match="successes"):
        stats.wilson_interval(11, 10)


def test_discordant_counts_the_pairs_only_one_policy_wins():
    assert stats.discordant([True, True, False, False, True], [True, False, True, False, False]) == (2, 1)
    with pytest.raises(ValueError, match="same episodes"):
        stats.discordant([True], [True, False])
