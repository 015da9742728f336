"""Statistics over training seeds, as Agarwal et al. (NeurIPS 2021) recommend for RL results.

Scores are matrices (runs × scenarios): one row per training seed of a learned policy, a
single row for a deterministic baseline. The uncertainty has two sources — which seeds were
trained, and which scenarios were drawn — so every interval here is a stratified bootstrap
over both (``rliable``'s ``StratifiedBootstrap`` with ``task_bootstrap=True``: scenarios
resampled, then seeds within each), percentile 95 %, drawn from numpy's global generator
seeded for the call and restored after it, so that the same scores give the same interval
on any machine and a caller's own draws are not disturbed. The resamples are rliable's,
index for index, but drawn here in a plain loop: rliable's own (through ``arch``, and
scipy's checked ``trim_mean``) spent ~0.4 ms a resample on bookkeeping, most of a seeds
report; the IQM and the probability of improvement then take 250 resamples an array.
``tests/test_statistics.py`` checks the intervals against rliable's to the bit.

- :func:`iqm_interval`: the interquartile mean (mean of the middle 50 % of all runs ×
  scenarios) and its interval — robust to the few diverged episodes that dominate a mean;
- :func:`improvement_probability`: P(X better than Y) on a scenario drawn at random, X and
  Y each from a random seed (ties count half), and its interval;
- :func:`performance_profile`: the fraction of runs × scenarios whose score is below each
  threshold (lower is better, as for RMS pitch), with a band.

Nothing here imports rliable: it is needed only by that test and by
``benchmarks/bench_statistics.py`` (the ``test`` extra). :func:`bootstrap_generator` is the
seeded global generator, for a caller that draws rliable's own intervals to compare.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from contextlib import contextmanager

import numpy as np

__all__ = ["BOOTSTRAP_REPS", "BOOTSTRAP_SEED", "bootstrap_generator",
           "improvement_probability", "iqm",
           "iqm_interval", "mean_interval", "performance_profile",
           "probability_of_improvement"]

BOOTSTRAP_REPS = 2000
BOOTSTRAP_SEED = 0


def _scores(x) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 2 or a.size == 0 or not np.all(np.isfinite(a)):
        raise ValueError(f"scores must be a finite (runs, scenarios) matrix, got shape "
                         f"{a.shape}")
    return a


@contextmanager
def bootstrap_generator():
    """numpy's global generator seeded with :data:`BOOTSTRAP_SEED`, then restored:
    rliable's stratified bootstrap draws its indices from it (its ``random_state`` only
    reaches arch's own draws)."""
    state = np.random.get_state()
    np.random.seed(BOOTSTRAP_SEED)
    try:
        with warnings.catch_warnings():  # arch asks for a Generator; rliable hands a RandomState
            warnings.simplefilter("ignore", FutureWarning)
            yield
    finally:
        np.random.set_state(state)


def _replicates(data: np.ndarray, func, reps: int, batched=None) -> np.ndarray:
    """(reps, k) values of ``func`` on rliable's stratified bootstrap resamples of ``data``
    (runs, scenarios, ...) with ``task_bootstrap=True``: the indices its
    ``StratifiedBootstrap.update_indices`` draws, in its order, from numpy's global
    generator — a run for every cell, then the scenarios — without arch's per-resample
    overhead (``tests/test_statistics.py`` checks the intervals equal rliable's).
    ``batched``: ``func`` over a leading axis of resamples, the same values resample by
    resample; then the resamples are drawn first (the same draws in the same order) and
    evaluated _BATCH at a time, not one numpy call per resample."""
    shape = data.shape
    rest = np.ogrid[tuple(slice(x) for x in (0, *shape[1:]))][2:]
    task_shape = (1, shape[1], *([1] * (len(shape) - 2)))
    draws = []
    out = []
    for _ in range(reps):
        # rliable's np.random.choice(n, size, replace=True), which draws exactly
        # randint(0, n, size) (numpy's legacy choice calls it), without its checks
        runs = np.random.randint(0, shape[0], shape)
        tasks = np.random.randint(0, shape[1], task_shape)
        if batched is None:
            out.append(np.atleast_1d(func(data[(runs, tasks, *rest)])))
        else:
            draws.append((runs, tasks))
    for start in range(0, len(draws), _BATCH):
        chunk = draws[start:start + _BATCH]
        runs = np.stack([r for r, _ in chunk])
        tasks = np.stack([t for _, t in chunk])
        out.extend(np.asarray(batched(data[(runs, tasks, *rest)])).reshape(len(chunk), -1))
    return np.array(out, dtype=np.float64)


# resamples evaluated at once by a batched statistic (bounds its arrays: for 3 × 3 seeds of
# 144 scenarios, 250 resamples compare in ~2.6 MB)
_BATCH = 250


def _percentile_interval(values: np.ndarray, size: float = 0.95) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    """arch's two-sided percentile interval of each column of bootstrap ``values``."""
    alpha = (1.0 - size) / 2
    lower, upper = np.zeros(values.shape[1]), np.zeros(values.shape[1])
    for i in range(values.shape[1]):
        lower[i], upper[i] = np.percentile(values[:, i], [100 * alpha, 100 * (1.0 - alpha)])
    return lower, upper


def _interval(data: np.ndarray, func, reps: int, batched=None) -> tuple[float, float, float]:
    with bootstrap_generator():
        low, high = _percentile_interval(_replicates(data, func, reps, batched))
    return float(np.atleast_1d(func(data))[0]), float(low[0]), float(high[0])


def _trim_mean(a: np.ndarray) -> float:
    """The 25 % trimmed mean of every entry: scipy's ``trim_mean(a, 0.25, axis=None)`` (what
    rliable's ``aggregate_iqm`` calls), the same operations without its per-call checks."""
    return _trim_means(np.ravel(a)[None])[0]


def _trim_means(a: np.ndarray) -> np.ndarray:
    """:func:`_trim_mean` of each of B resamples ``a`` (B, ...): each row partitioned and
    its middle half summed alone, as one resample's (the same values)."""
    a = a.reshape(a.shape[0], -1)
    low = int(0.25 * a.shape[1])
    high = a.shape[1] - low
    return np.mean(np.partition(a, (low, high - 1), axis=1)[:, low:high], axis=1)


def iqm(scores) -> float:
    """The interquartile mean of every entry (rliable's ``aggregate_iqm``)."""
    return float(_trim_mean(_scores(scores)))


def iqm_interval(scores, reps: int = BOOTSTRAP_REPS) -> dict[str, float]:
    """IQM of a (runs, scenarios) matrix and its stratified bootstrap 95 % interval."""
    point, low, high = _interval(_scores(scores), _trim_mean, reps, _trim_means)
    return {"iqm": point, "low": low, "high": high}


def mean_interval(scores, reps: int = BOOTSTRAP_REPS) -> dict[str, float]:
    """The mean of a (runs, scenarios) matrix (e.g. failure indicators) and its stratified
    bootstrap 95 % interval."""
    point, low, high = _interval(_scores(scores), np.mean, reps)
    return {"mean": point, "low": low, "high": high}


def probability_of_improvement(x: np.ndarray, y: np.ndarray, lower_is_better: bool = True
                               ) -> float:
    """rliable's ``probability_of_improvement`` (the Mann–Whitney U of each scenario over
    its runs, averaged over scenarios), vectorised: it is called thousands of times in a
    bootstrap, where scipy's test per scenario costs minutes. x: (n, m), y: (k, m)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return float(_improvement(x[None], y[None], lower_is_better)[0])


def _improvement(x: np.ndarray, y: np.ndarray, lower_is_better: bool) -> np.ndarray:
    """:func:`probability_of_improvement` of each of B pairs, x: (B, n, m), y: (B, k, m).
    A scenario's share is a mean of 0, ½ and 1 (exact in any order of summation); the
    scenarios' mean runs over a contiguous row, as for one pair: the same values."""
    if lower_is_better:
        x, y = -x, -y
    dx = x[:, :, None, :] - y[:, None, :, :]  # (B, n, k, m)
    per_scenario = np.mean((dx > 0) + 0.5 * (dx == 0), axis=(1, 2))
    return np.mean(np.ascontiguousarray(per_scenario), axis=1)


def improvement_probability(x, y, lower_is_better: bool = True, reps: int = BOOTSTRAP_REPS
                            ) -> dict[str, float]:
    """P(X improves on Y) with its interval. ``y`` may have one row (a deterministic
    baseline); the two are resampled by the same scenarios (they flew the same ones)."""
    x, y = _scores(x), _scores(y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"x and y must score the same scenarios: {x.shape} vs {y.shape}")
    n = x.shape[0]
    # one (runs, scenarios, 2) array: a bootstrap resamples scenarios of both together;
    # the baseline's rows are copies when it has fewer runs (it is deterministic)
    stacked = np.stack([x, np.resize(y, x.shape) if y.shape[0] != n else y], axis=-1)

    def func(d):
        return probability_of_improvement(d[..., 0], d[..., 1], lower_is_better)

    def batched(d):  # (resamples, runs, scenarios, 2)
        return _improvement(d[..., 0], d[..., 1], lower_is_better)

    point, low, high = _interval(stacked, func, reps, batched)
    return {"probability": point, "low": low, "high": high}


def performance_profile(scores: dict[str, np.ndarray], thresholds: Sequence[float],
                        reps: int = 2000) -> dict[str, dict[str, list[float]]]:
    """For each policy the fraction of its runs × scenarios with a score below each
    threshold (lower is better), with the stratified bootstrap band (rliable's
    ``create_performance_profile`` on the negated scores)."""
    taus = np.asarray(thresholds, dtype=float)
    negated_taus = -taus

    def fractions(d):  # rliable's score_distributions: P(−score > −τ) at every τ
        return np.mean(d.reshape(-1)[None, :] > negated_taus[:, None], axis=1)

    point, band = {}, {}
    with bootstrap_generator():
        for k, v in scores.items():
            negated = -_scores(v)
            point[k] = fractions(negated)
            band[k] = _percentile_interval(_replicates(negated, fractions, reps))
    return {k: {"threshold": taus.tolist(), "fraction": point[k].tolist(),
                "low": band[k][0].tolist(), "high": band[k][1].tolist()} for k in scores}
