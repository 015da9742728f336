"""The report over training seeds: each seed's best model and the baselines on large suites,
with the statistics an RL reviewer asks for.

:func:`aggregate_runs` evaluates every finished run folder's best model (as ``python -m
baselines evaluate --policy RUN_DIR`` does) and the baselines it is compared with — the
runs' best passive NES (chosen on the test suite by the runs' own reports), the
switched-stiffness and groundhook laws, clipped-optimal control from the full state and
from the sensors, and no NES — on ``test-large`` and ``stress``, and
writes ``aggregate.json``, ``aggregate.md`` and ``performance_profile.png`` (each
atomically). Per suite:

- a row per policy: interquartile mean of RMS θ and of the return over seeds × scenarios
  with stratified bootstrap 95 % intervals (:mod:`nes_env.evaluation.statistics`,
  ``rliable``), the failure rate with its interval (a baseline: exact Clopper–Pearson; the
  learned policy: the mean over seeds with the bootstrap interval, since its seeds fly the
  same scenarios), and the probability that the learned policy improves on it;
- a row per seed: its means, failures (Clopper–Pearson), and paired tests against the best
  passive NES, the switched-stiffness law and full-state clipped-optimal control (t
  interval and sign test on RMS θ and return, McNemar's exact test on failures);
- the performance profile of RMS θ (fraction of runs × scenarios below each threshold).

:func:`headline_table` renders the per-policy rows as the README shows them.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from nes_env.evaluation.evaluate import Evaluation
from nes_env.evaluation.metrics import failure_rate, paired_difference, paired_failures
from nes_env.evaluation.statistics import (
    improvement_probability,
    iqm_interval,
    mean_interval,
    performance_profile,
)
from nes_env.files import write_text
from nes_env.plotting import save_figure, subplots
from nes_env.portable import cpu_kind

from .report import baseline_evaluation

__all__ = [
    "AGGREGATE_SUITES",
    "COMPARED_LAWS",
    "aggregate_markdown",
    "aggregate_runs",
    "headline_table",
    "interval_text",
    "probability_text",
    "profile_plot",
    "rate_text",
    "run_metadata",
    "score_matrices",
    "seed_table",
]

AGGREGATE_SUITES = ("test-large", "stress")
COMPARED_LAWS = ("switched-stiffness", "groundhook", "clipped-optimal",
                 "clipped-optimal-sensors", "no-nes")
RL = "rl"  # the learned policy's key in the tables
# the paired per-seed comparisons, by their key in a seed's row
SEED_COMPARISONS = {"vs_best_passive": "best passive", "vs_switched_stiffness":
                    "switched stiffness", "vs_clipped_optimal": "clipped-optimal"}
PROFILE_THRESHOLDS = np.geomspace(1e-4, 1.0, 41)  # RMS θ [rad]


def _matrix(evals: Sequence[Evaluation], names: Sequence[str], value) -> np.ndarray:
    """(runs, scenarios) of ``value(episode)``, scenarios in the order ``names``."""
    rows = []
    for ev in evals:
        by = {e.scenario: value(e) for e in ev.episodes}
        rows.append([by[n] for n in names])
    return np.array(rows, dtype=float)


def score_matrices(evals: Sequence[Evaluation], names: Sequence[str]) -> dict[str, np.ndarray]:
    """RMS θ, return and failure (1.0 if diverged) as (runs, scenarios) matrices."""
    return {"rms_theta": _matrix(evals, names, lambda e: e.metrics["rms_theta"]),
            "return": _matrix(evals, names, lambda e: e.metrics["return"]),
            "failed": _matrix(evals, names, lambda e: float(e.outcome == "diverged"))}


def _policy_row(scores: dict[str, np.ndarray], rl: dict[str, np.ndarray] | None
                ) -> dict[str, Any]:
    """A policy's row from its score matrices; ``rl``: the agent's, None for the agent."""
    fails = scores["failed"]
    row: dict[str, Any] = {"runs": fails.shape[0], "scenarios": fails.shape[1],
                           "rms_theta": iqm_interval(scores["rms_theta"]),
                           "return": iqm_interval(scores["return"])}
    if rl is None:
        mean = mean_interval(fails)
        row["failure_rate"] = {"rate": mean["mean"], "low": mean["low"],
                               "high": mean["high"], "failures": int(fails.sum()),
                               "n": int(fails.size), "interval": "stratified bootstrap"}
    else:
        row["failure_rate"] = {**failure_rate(int(fails.sum()), fails.size),
                               "interval": "Clopper-Pearson"}
        row["rl_improves_rms_theta"] = improvement_probability(rl["rms_theta"],
                                                               scores["rms_theta"], True)
        row["rl_improves_return"] = improvement_probability(rl["return"], scores["return"],
                                                            False)
    return row


def _seed_row(seed: int, ev: Evaluation, against: dict[str, Evaluation]) -> dict[str, Any]:
    a = ev.aggregate
    row = {"seed": seed, "return_mean": a["return"]["mean"], "return_ci95": a["return"]["ci95"],
           "rms_theta_mean": a["rms_theta"]["mean"],
           "failure_rate": failure_rate(a["n_diverged"], a["n"])}
    for label, base in against.items():
        row[label] = {"return": paired_difference(ev, base, "return"),
                      "rms_theta": paired_difference(ev, base, "rms_theta"),
                      "failures": paired_failures(ev, base)}
    return row


def run_metadata(wall_seconds: float | None = None) -> dict[str, Any]:
    """What produced a result: the commit, the machine's CPUs, the package versions. Take
    it when the computation starts (its code is the commit checked out then) and set
    ``wall_seconds`` at its end."""
    from importlib import metadata

    import nes_env

    def version(name: str) -> str | None:
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return None

    root = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = bool(subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                     "--untracked-files=no"], capture_output=True, text=True,
                                    timeout=10).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "", False
    return {"commit": (commit + ("+changes" if dirty else "")) or None,
            "cpu_count": os.cpu_count(), "machine": platform.machine(),
            "cpu": cpu_kind(),  # numbers are bit for bit per CPU kind (nes_env.portable)
            "python": platform.python_version(),
            # nes-env from the code itself (an editable install's metadata can lag behind)
            "packages": {"nes-env": nes_env.__version__,
                         **{n: version(n) for n in ("numpy", "scipy", "numba", "torch",
                                                    "stable-baselines3", "gymnasium",
                                                    "rliable")}},
            "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "wall_seconds": None if wall_seconds is None else round(wall_seconds, 1)}


def aggregate_runs(run_dirs: Sequence[Path], out_dir: Path, *,
                   suites: Sequence[str] = AGGREGATE_SUITES, train_seconds: float | None = None,
                   progress: bool = False) -> dict[str, Any]:
    """Evaluate the runs and the baselines on ``suites``; write the outputs into
    ``out_dir``; return aggregate.json's dict."""
    from tqdm.auto import tqdm

    from baselines import resolve_policy
    from nes_env.evaluation.evaluate import evaluate

    t0 = time.perf_counter()
    runs = []
    for d in run_dirs:
        results = json.loads((Path(d) / "results.json").read_text())
        runs.append((Path(d), results))
    if not runs:
        raise ValueError("no finished run to aggregate")
    # each run's report chose it on the test suite, independently of its agent: they agree
    best_passive = Counter(r["best_passive"] for _, r in runs).most_common(1)[0][0]
    seeds = [int(r["config"]["seed"]) for _, r in runs]
    names = [best_passive, *COMPARED_LAWS]
    bar = tqdm(total=len(suites) * (len(runs) + len(names)), desc="aggregating seeds",
               disable=not progress)
    out: dict[str, Any] = {
        "config": {k: v for k, v in runs[0][1]["config"].items() if k != "seed"},
        "seeds": seeds, "runs": [str(d) for d, _ in runs], "best_passive": best_passive,
        "suites": {}}
    for suite in suites:
        rl = []
        for d, _ in runs:
            rl.append(evaluate(resolve_policy(d), suite))
            bar.update()
        base = {}
        for name in names:
            base[name] = baseline_evaluation(name, suite)
            bar.update()
        scenarios = [e.scenario for e in rl[0].episodes]
        scores = {RL: score_matrices(rl, scenarios),
                  **{n: score_matrices([ev], scenarios) for n, ev in base.items()}}
        policies = {name: _policy_row(sc, None if name == RL else scores[RL])
                    for name, sc in scores.items()}
        against = {"vs_best_passive": base[best_passive],
                   "vs_switched_stiffness": base["switched-stiffness"],
                   "vs_clipped_optimal": base["clipped-optimal"]}
        profile = performance_profile({n: sc["rms_theta"] for n, sc in scores.items()},
                                      PROFILE_THRESHOLDS)
        out["suites"][suite] = {
            "suite_version": rl[0].suite_version, "episodes": len(scenarios),
            "policies": policies,
            "per_seed": [_seed_row(s, ev, against) for s, ev in zip(seeds, rl, strict=True)],
            "profile": profile}
    bar.close()
    out["metadata"] = run_metadata(train_seconds)
    out["metadata"]["aggregate_seconds"] = round(time.perf_counter() - t0, 1)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_text(out_dir / "aggregate.json", json.dumps(out, indent=1) + "\n", overwrite=True)
    write_text(out_dir / "aggregate.md", aggregate_markdown(out), overwrite=True)
    profile_plot(out, out_dir / "performance_profile.png")
    return out


def interval_text(d: dict, fmt: str) -> str:
    """An IQM with its interval, as the tables print it."""
    return f"{fmt.format(d['iqm'])} [{fmt.format(d['low'])}, {fmt.format(d['high'])}]"


def rate_text(d: dict) -> str:
    """A failure rate, its interval and its count, as the tables print it."""
    return (f"{100 * d['rate']:.1f} % [{100 * d['low']:.1f}, {100 * d['high']:.1f}] "
            f"({d['failures']}/{d['n']})")


def probability_text(d: dict | None) -> str:
    """A probability of improvement with its interval ("—" for none)."""
    if d is None:
        return "—"
    return f"{d['probability']:.2f} [{d['low']:.2f}, {d['high']:.2f}]"


def headline_table(agg: dict, suite: str) -> str:
    """The per-policy rows of one suite as a Markdown table (what the README shows)."""
    s = agg["suites"][suite]
    n_seeds = len(agg["seeds"])
    lines = ["| policy | IQM RMS θ [rad] | IQM return | failure rate | P(RL better): RMS θ | "
             "P(RL better): return |", "| --- | --- | --- | --- | --- | --- |"]
    for name, row in s["policies"].items():
        label = (f"**RL, {n_seeds} seeds**" if name == RL else
                 f"{name} (best passive)" if name == agg["best_passive"] else name)
        lines.append(f"| {label} | {interval_text(row['rms_theta'], '{:.4f}')} | "
                     f"{interval_text(row['return'], '{:.2f}')} | "
                     f"{rate_text(row['failure_rate'])} | "
                     f"{probability_text(row.get('rl_improves_rms_theta'))} | "
                     f"{probability_text(row.get('rl_improves_return'))} |")
    return "\n".join(lines) + "\n"


def seed_table(agg: dict, suite: str) -> str:
    """The per-seed rows of one suite as a Markdown table."""
    s = agg["suites"][suite]
    keys = [k for k in SEED_COMPARISONS if k in s["per_seed"][0]]  # older files: fewer
    head = "".join(f" vs {SEED_COMPARISONS[k]}: Δ RMS θ (sign p) | failures only RL / only "
                   f"it (McNemar p) |" for k in keys)
    lines = ["| seed | mean return | mean RMS θ [rad] | failures |" + head,
             "| --- | --- | --- | --- |" + " --- | --- |" * len(keys)]
    for r in s["per_seed"]:
        cells = [str(r["seed"]), f"{r['return_mean']:.2f} ± {r['return_ci95']:.2f}",
                 f"{r['rms_theta_mean']:.4f}", rate_text(r["failure_rate"])]
        for key in keys:
            d, f = r[key]["rms_theta"], r[key]["failures"]
            cells += [f"{d['mean_difference']:+.4f} ± {d['ci95']:.4f} ({d['sign_test_p']:.2g})",
                      f"{f['only_a_failed']} / {f['only_b_failed']} ({f['mcnemar_p']:.2g})"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def aggregate_markdown(agg: dict) -> str:
    cfg = agg["config"]
    device = cfg["env_id"] + (f", variant {cfg['variant']}" if cfg.get("variant") else "")
    parts = [f"# {cfg['algo'].upper()} on `{device}` over seeds {agg['seeds']} "
             f"({cfg['n_timesteps']} steps each)", "",
             "Interquartile means over seeds × scenarios with stratified bootstrap 95 % "
             "intervals (rliable; scenarios and seeds resampled); failure rate: the share of "
             "episodes that reached a structural limit (a baseline: Clopper–Pearson exact "
             "interval; RL: mean over seeds, bootstrap interval); P(RL better): the "
             "probability that a random seed of the agent does better than the policy on a "
             "random scenario (ties count half)."]
    for suite, s in agg["suites"].items():
        parts += ["", f"## The {suite} suite (v{s['suite_version']}, {s['episodes']} episodes)",
                  "", headline_table(agg, suite), "Per seed, paired by scenario (Δ: RL − the "
                  "policy, mean ± 95 % half-width):", "", seed_table(agg, suite)]
    m = agg["metadata"]
    parts += ["", f"Commit {m['commit']}, {m['cpu_count']} CPUs, "
              f"aggregated in {m['aggregate_seconds']} s."]
    return "\n".join(parts) + "\n"


def profile_plot(agg: dict, path: Path) -> Path:
    """The performance profile of RMS θ on each suite: one curve per policy, with its band."""
    suites = list(agg["suites"])
    fig, axes = subplots(1, len(suites), figsize=(5.5 * len(suites), 4.2),
                         constrained_layout=True, squeeze=False)
    for ax, suite in zip(axes[0], suites, strict=True):
        for name, p in agg["suites"][suite]["profile"].items():
            label = f"RL ({len(agg['seeds'])} seeds)" if name == RL else name
            line, = ax.semilogx(p["threshold"], p["fraction"], label=label)
            ax.fill_between(p["threshold"], p["low"], p["high"], color=line.get_color(),
                            alpha=0.2)
        ax.set_xlabel("RMS θ threshold τ [rad]")
        ax.set_ylabel("fraction of episodes with RMS θ < τ")
        ax.set_title(f"{suite} suite")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=8)
    return save_figure(fig, path, overwrite=True)
