"""Aggregate statistics over training runs, as rliable (Agarwal et al., NeurIPS 2021) defines them.

A score matrix is (runs, tasks): one score per training seed and evaluation task (a suite).
Each function is pure numpy; the bootstrap draws from an explicit ``seed``.

* :func:`iqm`: the interquartile mean, the mean of the middle 50% of all scores (rliable's
  ``scipy.stats.trim_mean(scores, 0.25, axis=None)``): robust to an outlying run, and less
  noisy than the median with few runs.
* :func:`stratified_bootstrap_ci`: percentile confidence interval of a statistic, resampling
  runs with replacement within each task (rliable's ``StratifiedBootstrap``).
* :func:`performance_profile`: the fraction of scores above each threshold tau (rliable's
  score distribution), with stratified-bootstrap bands.
* :func:`wilson_interval`: the 95% interval of one policy's success rate over n episodes
  (Wilson's score interval), for a suite's rows.
* :func:`paired_difference` and :func:`sign_test`: two policies on the same episodes, compared
  pair by pair (``python -m train.compare``): the mean difference with a bootstrap interval over
  episodes, and the exact sign test (McNemar's exact test on the discordant outcomes).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from mca_gym import validation as check


def _matrix(scores: np.ndarray | list) -> np.ndarray:
    """(runs, tasks) float array; a 1-D list of run scores is one task."""
    m = np.asarray(scores, dtype=float)
    if m.ndim == 1:
        m = m[:, None]
    if m.ndim != 2 or m.size == 0:
        raise ValueError(f"scores must be a non-empty (runs, tasks) array or a list of run scores, got shape {m.shape}")
    if not np.isfinite(m).all():
        raise ValueError("scores must be finite (drop or impute runs with missing scores first)")
    return m


def iqm(scores: np.ndarray | list) -> float:
    """Interquartile mean of all scores: the 25%-trimmed mean, as ``scipy.stats.trim_mean(x, 0.25)``."""
    flat = np.sort(_matrix(scores).reshape(-1))
    cut = int(0.25 * len(flat))  # scipy trims int(proportion * n) from each end
    return float(flat[cut : len(flat) - cut].mean())


def stratified_bootstrap_ci(
    scores: np.ndarray | list,
    statistic: Callable[[np.ndarray], float] = iqm,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile interval (low, high) of ``statistic`` over ``reps`` stratified bootstrap resamples.

    Each resample draws, for every task independently, as many runs as there are, with
    replacement. With one run there is nothing to resample: the interval is the point.
    """
    m = _matrix(scores)
    reps = check.integer(reps, "reps", check.Interval(1, 10_000_000))
    confidence = check.real(confidence, "confidence", check.Interval(0.0, 1.0, low_open=True, high_open=True))
    rng = np.random.default_rng(seed)
    runs, tasks = m.shape
    picks = rng.integers(0, runs, size=(reps, runs, tasks))
    samples = np.take_along_axis(np.broadcast_to(m, (reps, runs, tasks)), picks, axis=1)
    values = np.array([statistic(s) for s in samples])
    tail = 100.0 * (1.0 - confidence) / 2.0
    low, high = np.percentile(values, [tail, 100.0 - tail])
    return float(low), float(high)


def performance_profile(
    scores: np.ndarray | list, taus: np.ndarray, reps: int = 2000, confidence: float = 0.95, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(fraction of scores > tau, band low, band high) for each tau: rliable's run-score distribution."""
    m = _matrix(scores)
    taus = np.asarray(taus, dtype=float)
    bands = [stratified_bootstrap_ci(m, lambda s, t=t: float(np.mean(s > t)), reps, confidence, seed) for t in taus]
    fraction = np.array([np.mean(m > t) for t in taus])
    return fraction, np.array([b[0] for b in bands]), np.array([b[1] for b in bands])


def summary(scores: np.ndarray | list, reps: int = 2000, seed: int = 0) -> dict[str, float | list[float]]:
    """IQM with its 95% stratified-bootstrap interval, the mean, the spread and every run's score."""
    m = _matrix(scores)
    low, high = stratified_bootstrap_ci(m, iqm, reps, 0.95, seed)
    return {
        "iqm": iqm(m),
        "ci_low": low,
        "ci_high": high,
        "mean": float(m.mean()),
        "min": float(m.min()),
        "max": float(m.max()),
        "runs": m.mean(axis=1).tolist(),
    }


def wilson_interval(successes: int, episodes: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval (low, high) of a success rate; z = 1.96 gives 95%.

    Unlike the normal approximation it stays within [0, 1] and is not empty at 0 or n successes.
    """
    n = check.integer(episodes, "episodes", check.Interval(1, math.inf))
    k = check.integer(successes, "successes", check.Interval(0, n))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    low = 0.0 if k == 0 else max(0.0, centre - half)  # exact ends where rounding would miss them
    high = 1.0 if k == n else min(1.0, centre + half)
    return low, high


def paired_difference(
    a: np.ndarray | list, b: np.ndarray | list, reps: int = 2000, confidence: float = 0.95, seed: int = 0
) -> dict[str, float]:
    """Episode-by-episode ``b - a`` of one metric over pairs of the same scenarios.

    Returns the mean difference with its percentile bootstrap interval (pairs resampled with
    replacement; one pair gives the point), the median difference, and the fractions of pairs
    where ``b`` is below, equal to and above ``a``.

    Raises:
        ValueError: the arrays are empty, of different lengths, or not finite.
    """
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.ndim != 1 or x.shape != y.shape or x.size == 0:
        raise ValueError(f"a and b must be non-empty 1-D arrays of one length (the pairs), got {x.shape} and {y.shape}")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise ValueError("paired values must be finite (keep only the pairs where both are defined)")
    d = y - x
    low, high = stratified_bootstrap_ci(d, lambda s: float(s.mean()), reps, confidence, seed)  # one task: the pairs
    return {
        "pairs": int(d.size),
        "mean_a": float(x.mean()),
        "mean_b": float(y.mean()),
        "mean": float(d.mean()),
        "ci_low": float(low),
        "ci_high": float(high),
        "median": float(np.median(d)),
        "below": float(np.mean(d < 0)),
        "equal": float(np.mean(d == 0)),
        "above": float(np.mean(d > 0)),
    }


def sign_test(wins: int, losses: int) -> float:
    """Exact two-sided p-value that ``wins`` and ``losses`` come from a fair coin (ties left out).

    On success flags of paired episodes, wins and losses are the discordant pairs (one policy
    succeeds, the other fails): this is McNemar's exact test. No discordant pair gives 1.
    """
    w = check.integer(wins, "wins", check.Interval(0, math.inf))
    n = w + check.integer(losses, "losses", check.Interval(0, math.inf))
    tail = sum(math.comb(n, i) for i in range(min(w, n - w) + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def discordant(won_a: np.ndarray | list, won_b: np.ndarray | list) -> tuple[int, int]:
    """(pairs only A wins, pairs only B wins) of two policies' success flags on the same episodes.

    Their :func:`sign_test` is McNemar's exact test.

    Raises:
        ValueError: the two lists differ in length (not the same episodes).
    """
    a, b = np.asarray(won_a, dtype=bool), np.asarray(won_b, dtype=bool)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"success flags of the same episodes needed, got {a.shape} and {b.shape}")
    return int((a & ~b).sum()), int((b & ~a).sum())
