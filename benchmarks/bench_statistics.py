"""The seeds report's bootstrap: this project's loop against rliable's own, same intervals.

Run by hand: ``python benchmarks/bench_statistics.py``. Times the IQM interval, the
probability of improvement and the performance profile of a 5-seed × 24-scenario score
matrix (2000 resamples, as the report draws) with :mod:`nes_env.evaluation.statistics`
and with rliable's ``get_interval_estimates`` / ``create_performance_profile`` (the
reference, measured in the same run), and checks the intervals are equal.
"""

from __future__ import annotations

import time

import numpy as np
from rliable import library as rly
from rliable import metrics

from nes_env.evaluation.statistics import (
    BOOTSTRAP_REPS,
    bootstrap_generator,
    improvement_probability,
    iqm_interval,
    performance_profile,
    probability_of_improvement,
)


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def main() -> None:
    rng = np.random.default_rng(0)
    x, y = rng.random((5, 24)) ** 2, rng.random((1, 24))
    taus = np.linspace(0.0, 1.0, 50)
    reps = BOOTSTRAP_REPS

    def rliable_iqm():
        with bootstrap_generator():
            return rly.get_interval_estimates(
                {"x": x}, lambda d: np.array([metrics.aggregate_iqm(d)]), task_bootstrap=True,
                reps=reps, random_state=np.random.RandomState(0))[1]["x"][:, 0].tolist()

    def rliable_poi():
        stacked = np.stack([x, np.resize(y, x.shape)], axis=-1)
        with bootstrap_generator():
            return rly.get_interval_estimates(
                {"x": stacked}, lambda d: np.array([probability_of_improvement(
                    d[..., 0], d[..., 1])]), task_bootstrap=True, reps=reps,
                random_state=np.random.RandomState(0))[1]["x"][:, 0].tolist()

    def rliable_profile():
        with bootstrap_generator():
            band = rly.create_performance_profile({"x": -x, "y": -y}, -taus,
                                                  task_bootstrap=True, reps=reps)[1]
        return [band[k][0].tolist() + band[k][1].tolist() for k in ("x", "y")]

    def ours_profile():
        p = performance_profile({"x": x, "y": y}, taus, reps=reps)
        return [p[k]["low"] + p[k]["high"] for k in ("x", "y")]

    cases = [
        ("IQM interval", lambda: [v for k, v in iqm_interval(x, reps).items() if k != "iqm"],
         rliable_iqm),
        ("P(improvement) interval", lambda: [v for k, v in improvement_probability(
            x, y, reps=reps).items() if k != "probability"], rliable_poi),
        ("performance profile (50 thresholds, 2 policies)", ours_profile, rliable_profile),
    ]
    print(f"5 seeds × 24 scenarios, {reps} stratified resamples")
    for name, ours, theirs in cases:
        ours(), theirs()  # imports, caches
        t_ours, a = timed(ours)
        t_theirs, b = timed(theirs)
        print(f"  {name:48s} {t_ours:7.3f} s here, {t_theirs:7.3f} s rliable "
              f"({t_ours / t_theirs:5.2f}x); equal: {a == b}")


if __name__ == "__main__":
    main()
