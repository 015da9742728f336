"""The statistics of results over seeds and of failures, against known answers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from scipy import stats

from nes_env.evaluation.metrics import failure_rate, paired_failures
from nes_env.evaluation.statistics import (
    improvement_probability,
    iqm,
    iqm_interval,
    mean_interval,
    performance_profile,
    probability_of_improvement,
)

rliable_metrics = pytest.importorskip("rliable.metrics")


def test_probability_of_improvement_is_rliables_with_ties():
    rng = np.random.default_rng(3)
    for shape_y in ((3, 30), (1, 30), (5, 30)):
        x = np.round(rng.normal(size=(5, 30)), 1)  # rounded: ties on purpose
        y = np.round(rng.normal(0.2, size=shape_y), 1)
        assert probability_of_improvement(x, y, lower_is_better=False) == pytest.approx(
            rliable_metrics.probability_of_improvement(x, y), abs=1e-12)
        # lower is better: the same as higher is better on the negated scores
        assert probability_of_improvement(x, y) == pytest.approx(
            rliable_metrics.probability_of_improvement(-x, -y), abs=1e-12)


@pytest.mark.parametrize("runs, baseline_runs, scenarios, reps", [
    (3, 3, 144, 600), (5, 1, 24, 251), (1, 1, 9, 7), (2, 2, 300, 1)])
def test_the_batched_bootstrap_is_the_loop_resample_for_resample(runs, baseline_runs,
                                                                scenarios, reps):
    """improvement_probability and iqm_interval evaluate their resamples 250 at a time: the
    same draws and the same values, to the bit, as one resample a call (scores with ties
    and without)."""
    from nes_env.evaluation import statistics as st

    rng = np.random.default_rng(runs * scenarios + reps)
    for x, y in ((rng.integers(0, 4, (runs, scenarios)).astype(float),
                  rng.integers(0, 4, (baseline_runs, scenarios)).astype(float)),
                 (rng.normal(size=(runs, scenarios)),
                  rng.normal(0.1, size=(baseline_runs, scenarios)))):
        stacked = np.stack([x, np.resize(y, x.shape)], axis=-1)
        for lower in (True, False):
            def one(d, lower=lower):
                return st.probability_of_improvement(d[..., 0], d[..., 1], lower)

            def many(d, lower=lower):
                return st._improvement(d[..., 0], d[..., 1], lower)

            with st.bootstrap_generator():
                loop = st._replicates(stacked, one, reps)
            with st.bootstrap_generator():
                batched = st._replicates(stacked, one, reps, many)
            assert loop.shape == batched.shape == (reps, 1)
            assert np.array_equal(loop, batched)
        with st.bootstrap_generator():  # the IQM's resamples, one by one and in chunks
            loop = st._replicates(x, st._trim_mean, reps)
        with st.bootstrap_generator():
            batched = st._replicates(x, st._trim_mean, reps, st._trim_means)
        assert np.array_equal(loop, batched)


def test_improvement_probability_limits_and_interval():
    rng = np.random.default_rng(0)
    base = rng.random((1, 40))
    better = improvement_probability(base * 0.5, base)        # RMS halved everywhere
    assert better["probability"] == better["low"] == better["high"] == 1.0
    same = improvement_probability(np.repeat(base, 4, axis=0), base)
    assert same["probability"] == 0.5
    mixed = improvement_probability(rng.random((5, 40)), base)
    assert mixed["low"] <= mixed["probability"] <= mixed["high"]
    assert 0.0 < mixed["low"] and mixed["high"] < 1.0
    with pytest.raises(ValueError, match="same scenarios"):
        improvement_probability(rng.random((5, 40)), rng.random((1, 39)))


def test_iqm_and_its_interval_are_reproducible_and_robust():
    rng = np.random.default_rng(1)
    scores = rng.normal(size=(5, 144))
    assert iqm(scores) == pytest.approx(stats.trim_mean(scores, 0.25, axis=None))
    a, b = iqm_interval(scores), iqm_interval(scores)
    assert a == b  # a fixed generator: the same interval on any machine
    assert a["low"] < a["iqm"] < a["high"]
    # an outlier moves the mean a lot, the IQM hardly
    spoiled = scores.copy()
    spoiled[0, 0] = 1e4
    assert abs(iqm(spoiled) - iqm(scores)) < 0.01 < abs(spoiled.mean() - scores.mean())
    # more scenarios: a narrower interval
    wide = iqm_interval(scores[:, :24])
    assert wide["high"] - wide["low"] > a["high"] - a["low"]
    m = mean_interval((scores > 1.5).astype(float))
    assert m["mean"] == pytest.approx(np.mean(scores > 1.5)) and m["low"] <= m["mean"]
    with pytest.raises(ValueError, match="finite"):
        iqm_interval(np.array([[np.nan, 1.0]]))


def test_performance_profile_counts_scores_below_each_threshold():
    rng = np.random.default_rng(2)
    scores = {"a": rng.random((3, 50)), "b": rng.random((1, 50)) * 0.5}
    taus = [0.1, 0.25, 0.5, 0.9]
    profile = performance_profile(scores, taus, reps=200)
    for name, s in scores.items():
        assert profile[name]["fraction"] == pytest.approx([np.mean(s < t) for t in taus])
        assert np.all(np.diff(profile[name]["fraction"]) >= 0)
        assert all(lo <= f <= hi for lo, f, hi in zip(profile[name]["low"],
                                                      profile[name]["fraction"],
                                                      profile[name]["high"], strict=True))
    assert profile["b"]["fraction"][2] == 1.0
    state = np.random.get_state()[1].copy()
    performance_profile(scores, taus, reps=50)
    iqm_interval(scores["a"], reps=50)
    assert np.array_equal(np.random.get_state()[1], state)  # the global generator untouched


def test_the_intervals_are_rliables_bit_for_bit():
    """The bootstrap is rliable's stratified one (task_bootstrap) drawn without arch's
    per-resample overhead: the same intervals to the last bit, from rliable itself."""
    from rliable import library as rly

    from nes_env.evaluation.statistics import bootstrap_generator

    rng = np.random.default_rng(5)
    for shape in ((1, 24), (3, 24), (5, 7)):
        x = rng.random(shape) ** 2
        x[0, :3] = x[0, 0]  # ties
        y = rng.random((1, shape[1]))
        with bootstrap_generator():
            _, ci = rly.get_interval_estimates(
                {"x": x}, lambda d: np.array([rliable_metrics.aggregate_iqm(d)]),
                task_bootstrap=True, reps=300, random_state=np.random.RandomState(0))
        ours = iqm_interval(x, reps=300)
        assert (ours["iqm"], ours["low"], ours["high"]) == (
            stats.trim_mean(x, 0.25, axis=None), ci["x"][0, 0], ci["x"][1, 0])
        stacked = np.stack([x, np.resize(y, x.shape)], axis=-1)
        with bootstrap_generator():
            _, ci = rly.get_interval_estimates(
                {"x": stacked}, lambda d: np.array([probability_of_improvement(
                    d[..., 0], d[..., 1])]), task_bootstrap=True, reps=200,
                random_state=np.random.RandomState(0))
        p = improvement_probability(x, y, reps=200)
        assert (p["low"], p["high"]) == (ci["x"][0, 0], ci["x"][1, 0])
        taus = np.linspace(0.0, 1.0, 9)
        with bootstrap_generator():
            point, band = rly.create_performance_profile({"x": -x, "y": -y}, -taus,
                                                         task_bootstrap=True, reps=150)
        profile = performance_profile({"x": x, "y": y}, taus, reps=150)
        for k in ("x", "y"):
            assert profile[k]["fraction"] == point[k].tolist()
            assert (profile[k]["low"], profile[k]["high"]) == (band[k][0].tolist(),
                                                             band[k][1].tolist())


def test_clopper_pearson_failure_rates():
    for n in (24, 144):  # no failure: the upper bound solves (1 - p)^n = 0.025
        r = failure_rate(0, n)
        assert r["rate"] == 0.0 and r["low"] == 0.0
        assert r["high"] == pytest.approx(1 - 0.025 ** (1 / n), rel=1e-9)
    assert failure_rate(0, 24)["high"] > 0.14 > 0.03 > failure_rate(0, 144)["high"]
    r = failure_rate(3, 24)
    assert r["low"] == pytest.approx(stats.beta.ppf(0.025, 3, 22), rel=1e-9)
    assert r["high"] == pytest.approx(stats.beta.ppf(0.975, 4, 21), rel=1e-9)
    assert failure_rate(0, 0)["rate"] is None


@dataclass
class _Ep:
    scenario: str
    outcome: str


@dataclass
class _Ev:
    policy: str
    episodes: list


def test_mcnemar_exact_on_discordant_pairs():
    names = [f"s{i}" for i in range(30)]
    a = _Ev("a", [_Ep(n, "decayed") for n in names])
    b = _Ev("b", [_Ep(n, "diverged" if i < 12 else "lco") for i, n in enumerate(names)])
    d = paired_failures(a, b)
    assert (d["only_a_failed"], d["only_b_failed"], d["both_failed"], d["n"]) == (0, 12, 0, 30)
    assert d["mcnemar_p"] == pytest.approx(2 * 0.5 ** 12)
    # failures both policies share say nothing: the same p with them added
    both = _Ev("a", [_Ep(n, "diverged" if i >= 25 else "decayed") for i, n in enumerate(names)])
    b2 = _Ev("b", [_Ep(n, "diverged" if i < 12 or i >= 25 else "lco")
                   for i, n in enumerate(names)])
    d2 = paired_failures(both, b2)
    assert d2["both_failed"] == 5 and d2["mcnemar_p"] == d["mcnemar_p"]
    assert paired_failures(a, a)["mcnemar_p"] == 1.0
