"""The evaluation protocol's metrics: per episode, and their aggregates over a suite.

Per episode (states sampled every control interval):

- ``return``: sum of the per-step rewards (terminal penalty included);
- ``rms_theta``, ``peak_theta`` [rad], ``rms_h``, ``peak_h`` [m]: over the final quarter of
  the episode;
- ``outcome``: ``"diverged"`` (structural limit or non-finite: terminated), ``"lco"``
  (final-quarter pitch peak > 0.02 rad and its envelope not decaying), else ``"decayed"``;
- ``settle_time`` [s]: when the pitch envelope (max |θ| over 0.5 s) falls below 10 % of its
  initial value for good (None if it never does);
- the device's energy account [J/m per episode]: ``actuator_work_injected`` (work the device
  put into the structure), ``actuator_work_absorbed`` (work it took out), their difference
  ``actuator_work_net`` (> 0: the device was a net source of energy, as an active actuator),
  ``nes_dissipation`` (∫ C_y2 ẏ2² dt, the NES damper) and ``nes_dissipation_share`` (that
  over all structural damper dissipation, ∫ (C_y2 ẏ2² + C_h ḣ² + C_θ θ̇²) dt), all
  integrated by the RK4 kernel itself.

Aggregates: mean and 95 % confidence half-width (Student t) of each, outcome counts, and
the failure (divergence) rate with its exact Clopper–Pearson 95 % interval. Paired
comparisons of two policies on the same scenarios: :func:`paired_difference` (a metric:
t interval and sign test) and :func:`paired_failures` (structural failures: McNemar's
exact test).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from nes_env.integrate import final_window
from nes_env.tasks.episode import wing_flutter_speed

from .rollouts import Rollout

__all__ = ["METRICS", "EpisodeResult", "aggregate", "episode_metrics", "failure_rate",
           "paired_difference", "paired_failures"]

LCO_THRESHOLD = 0.02      # rad
ENVELOPE_WINDOW = 0.5     # s
SETTLE_FRACTION = 0.1
METRICS = ("return", "rms_theta", "peak_theta", "rms_h", "peak_h", "settle_time",
           "actuator_work_injected", "actuator_work_absorbed", "actuator_work_net",
           "nes_dissipation", "nes_dissipation_share")


@dataclass
class EpisodeResult:
    scenario: str
    seed: int
    speed: float
    gust_amplitude: float
    steps: int
    outcome: str
    metrics: dict[str, float | None]
    wing: dict[str, float] | None = None  # the wing drawn (wing_uncertainty), its bare U_f


def _envelope(x: np.ndarray, width: int) -> np.ndarray:
    """Running max |x| over the next ``width`` samples (a forward-looking envelope)."""
    a = np.abs(x)
    # zeros after the end leave each shortened window's max as it is (|x| ≥ 0)
    padded = np.concatenate([a, np.zeros(width - 1)])
    return np.lib.stride_tricks.sliding_window_view(padded, width).max(axis=1)


def _total(r: Rollout, name: str) -> float:
    """An info value summed over the episode's steps (row 0 is the start: not a step)."""
    return float(np.sum(r.info(name)[1:]))


def episode_metrics(r: Rollout) -> EpisodeResult:
    s = r.states
    n = len(s)
    tail = final_window(s)
    width = max(2, round(ENVELOPE_WINDOW / r.control_dt))
    env = _envelope(s[:, 1], width)
    settle = None
    if env[0] > 0.0:
        above = np.nonzero(env >= SETTLE_FRACTION * env[0])[0]
        last = int(above[-1]) if above.size else -1
        if last + 1 < n - width:  # the envelope stayed below for a full window before the end
            settle = (last + 1) * r.control_dt
    peak_theta = float(np.max(np.abs(tail[:, 1])))
    if r.status != 0:
        outcome = "diverged"
    else:
        m = max(2, len(tail) // 2)
        late, early = np.max(np.abs(tail[-m:, 1])), np.max(np.abs(tail[:m, 1]))
        outcome = "lco" if peak_theta > LCO_THRESHOLD and late >= 0.8 * early else "decayed"
    d_nes, d_struct = _total(r, "nes_dissipation"), _total(r, "structural_dissipation")
    injected, absorbed = _total(r, "actuator_work_injected"), _total(r, "actuator_work_absorbed")
    metrics = {
        "return": r.total_reward,
        "rms_theta": float(np.sqrt(np.mean(tail[:, 1] ** 2))), "peak_theta": peak_theta,
        "rms_h": float(np.sqrt(np.mean(tail[:, 0] ** 2))),
        "peak_h": float(np.max(np.abs(tail[:, 0]))),
        "settle_time": settle,
        "actuator_work_injected": injected, "actuator_work_absorbed": absorbed,
        "actuator_work_net": injected - absorbed,
        "nes_dissipation": d_nes,
        "nes_dissipation_share": d_nes / (d_nes + d_struct) if d_nes + d_struct > 0 else 0.0,
    }
    wing = None
    if r.start.wing:
        wing = {**r.start.wing, "bare_flutter_speed": wing_flutter_speed(r.config, r.start)}
    return EpisodeResult(r.scenario.name, r.scenario.seed, r.scenario.speed,
                         r.scenario.gust_amplitude, n - 1, outcome, metrics, wing)


def aggregate(episodes: Sequence[EpisodeResult]) -> dict[str, Any]:
    """Mean and 95 % CI half-width (Student t) of each metric; outcome counts."""
    out: dict[str, Any] = {"n": len(episodes)}
    for name in METRICS:
        vals = np.array([e.metrics[name] for e in episodes if e.metrics.get(name) is not None],
                        dtype=float)
        if vals.size == 0:
            out[name] = {"mean": None, "ci95": None, "n": 0}
            continue
        half = float(stats.t.ppf(0.975, vals.size - 1) * vals.std(ddof=1) / math.sqrt(vals.size)) \
            if vals.size > 1 else 0.0
        out[name] = {"mean": float(vals.mean()), "ci95": half, "n": int(vals.size)}
    for outcome in ("decayed", "lco", "diverged"):
        out[f"n_{outcome}"] = sum(e.outcome == outcome for e in episodes)
    out["failure_rate"] = failure_rate(out["n_diverged"], len(episodes))
    return out


def failure_rate(failures: int, n: int) -> dict[str, Any]:
    """``failures`` of ``n`` episodes as a rate with its exact (Clopper–Pearson) 95 %
    interval: after 0 of 24 the rate may still be 14 %, after 0 of 144 2.5 %."""
    if n == 0:
        return {"rate": None, "low": None, "high": None, "failures": 0, "n": 0}
    ci = stats.binomtest(int(failures), int(n)).proportion_ci(0.95, method="exact")
    return {"rate": failures / n, "low": float(ci.low), "high": float(ci.high),
            "failures": int(failures), "n": int(n)}


def paired_failures(a, b) -> dict[str, Any]:
    """Structural failures of ``a`` and ``b`` (two Evaluations) paired by scenario: how
    many episodes only one of them failed, and McNemar's exact two-sided p value (the
    binomial test on those discordant pairs; the episodes both or neither failed carry no
    information on which fails less)."""
    fa = {e.scenario: e.outcome == "diverged" for e in a.episodes}
    pairs = [(fa[e.scenario], e.outcome == "diverged") for e in b.episodes if e.scenario in fa]
    only_a = sum(x and not y for x, y in pairs)
    only_b = sum(y and not x for x, y in pairs)
    discordant = only_a + only_b
    p = float(stats.binomtest(only_a, discordant).pvalue) if discordant else 1.0
    return {"against": b.policy, "n": len(pairs), "only_a_failed": only_a,
            "only_b_failed": only_b, "both_failed": sum(x and y for x, y in pairs),
            "mcnemar_p": p}


def paired_difference(a, b, metric: str = "return") -> dict:
    """``a`` − ``b`` (two Evaluations) over the scenarios both flew, paired by scenario name:
    the mean difference and its 95 % CI half-width (Student t), how often a is higher
    (``wins``) or lower (``losses``), and the two-sided sign test's p value on those."""
    da = {e.scenario: e.metrics[metric] for e in a.episodes}
    diffs = np.array([da[e.scenario] - e.metrics[metric] for e in b.episodes
                      if da.get(e.scenario) is not None and e.metrics[metric] is not None])
    n = len(diffs)
    half = float(stats.t.ppf(0.975, n - 1) * diffs.std(ddof=1) / math.sqrt(n)) if n > 1 else 0.0
    base = float(np.mean([e.metrics[metric] for e in b.episodes]))
    wins, losses = int(np.sum(diffs > 0)), int(np.sum(diffs < 0))
    # the sign test asks only how often a beats b: robust to the heavy tails (a structural
    # failure costs a hundred times a decayed episode) that widen the t interval
    sign_p = float(stats.binomtest(wins, wins + losses).pvalue) if wins + losses else 1.0
    return {"against": b.policy, "metric": metric, "mean_difference": float(diffs.mean()),
            "ci95": half, "n": n, "relative": float(diffs.mean() / abs(base)) if base else None,
            "wins": wins, "losses": losses, "sign_test_p": sign_p}
