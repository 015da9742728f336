"""What a training run reports: RL vs every baseline, the paired differences, the plots.

:func:`report` evaluates the run's best model (as ``python -m baselines evaluate --policy
RUN_DIR`` does) and every named baseline — passive NES and classical semi-active laws — on
the test and the stress suites, and writes ``results.md``, ``results.json``,
``evaluations_{test,stress}.json``, the plots and ``rollouts.rrd``, each atomically.
"""

from __future__ import annotations

import csv
import json
import time
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np
from gymnasium.error import DependencyNotInstalled

from nes_env.evaluation.evaluate import Evaluation
from nes_env.evaluation.metrics import paired_difference
from nes_env.evaluation.report import markdown_table
from nes_env.files import write_text
from nes_env.plotting import save_figure, subplots

__all__ = ["REPORT_SUITES", "YARDSTICK", "achievable_shares", "baseline_evaluation",
           "learning_curve", "report", "results_markdown", "timeseries_plot"]

# The device's limits on the report suites (scripts/device_limits.py): each scenario's
# per-episode optimum and best passive return, the scale of achievable_shares.
YARDSTICK = Path(__file__).resolve().parents[1] / "results" / "device-limits.json"


def achievable_shares(evals: Sequence[Evaluation], suite: str, path: Path = YARDSTICK
                      ) -> dict[str, float | None] | None:
    """Each evaluation's share of the achievable improvement on ``suite``: (J − J_passive) /
    (J_oracle − J_passive) on the mean return, J_passive that of the best passive NES and
    J_oracle that of the per-episode optimum in ``path``; None if the file is absent or
    holds another version of the suite or other scenarios."""
    from baselines.oracle import captured

    try:
        limits = json.loads(Path(path).read_text())["suites"][suite]
    except (OSError, KeyError, ValueError):
        return None
    rows = limits["scenarios"]
    names = [r["scenario"] for r in rows]
    if any(e.suite_version != limits["suite_version"] or [x.scenario for x in e.episodes]
           != names for e in evals):
        return None
    passive = float(np.mean([r["passive_return"] for r in rows]))
    oracle = float(np.mean([r["oracle_return"] for r in rows]))
    return {e.policy: captured(float(np.mean([x.metrics["return"] for x in e.episodes])),
                               passive, oracle) for e in evals}


def _paired_line(d: dict, label: str, suite: str = "test") -> str:
    better = "RL better" if d["metric"] == "return" else "RL higher"
    rel = f" ({100 * d['relative']:+.1f} % of its magnitude)" if d["relative"] is not None \
        else ""
    return (f"- RL − {label} (`{d['against']}`), {d['metric']}, paired over {d['n']} {suite} "
            f"episodes: {d['mean_difference']:+.4g} ± {d['ci95']:.4g}{rel}, {better} in "
            f"{d['wins']}, lower in {d['losses']} (sign test p = {d['sign_test_p']:.2g}).")


def results_markdown(rl: Evaluation, baselines: Sequence[Evaluation],
                     comparisons: Sequence[tuple[str, dict]], header: str,
                     shares: dict | None = None) -> str:
    lines = [header, "", markdown_table([rl, *baselines])]
    if rl.note:
        lines.append(f"Note: {rl.note}.")
    lines += [_paired_line(d, label, rl.suite) for label, d in comparisons]
    if shares:
        text = ", ".join(f"{name} {'–' if v is None else f'{v:.2f}'}"
                         for name, v in shares.items() if name != "no-nes")
        lines.append(f"- Share of the achievable improvement (mean return; 0: the best "
                     f"passive NES, 1: the per-episode optimum of `{YARDSTICK.name}`, "
                     f"scripts/device_limits.py): {text}.")
    return "\n".join(lines) + "\n"


def learning_curve(run_dir: Path, path: Path) -> Path:
    """Episode return during training (monitor) and the train-suite evaluations."""
    fig, ax = subplots(figsize=(8, 4.2), constrained_layout=True)
    progress = run_dir / "progress.csv"
    if progress.exists():
        with progress.open() as f:
            rows = [r for r in csv.DictReader(f) if r.get("rollout/ep_rew_mean")]
        if rows:
            ax.plot([float(r["time/total_timesteps"]) for r in rows],
                    [float(r["rollout/ep_rew_mean"]) for r in rows], label="training episodes")
    evals = run_dir / "evaluations.csv"
    if evals.exists():
        with evals.open() as f:
            rows = list(csv.DictReader(f))
        if rows:
            ax.errorbar([float(r["timesteps"]) for r in rows],
                        [float(r["mean_return"]) for r in rows],
                        yerr=[float(r["ci95"]) for r in rows], fmt="o-", capsize=3,
                        label="train suite (deterministic)")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode return")
    ax.legend()
    return save_figure(fig, path, overwrite=True)


def timeseries_plot(rl: Evaluation, best: Evaluation, path: Path) -> tuple[Path, str]:
    """θ(t), the NES settings, the device's cumulative work and its store, for RL and the
    best passive baseline, on the scenario where their returns differ most."""
    ret_b = {e.scenario: e.metrics["return"] for e in best.episodes}
    k = int(np.argmax([abs(e.metrics["return"] - ret_b[e.scenario]) for e in rl.episodes]))
    r_rl, r_b = rl.rollouts[k], best.rollouts[k]
    fig, axes = subplots(5, 1, figsize=(9, 11), sharex=True, constrained_layout=True)
    for r, label in ((r_b, best.policy), (r_rl, rl.policy)):
        t = np.arange(len(r.states)) * r.control_dt
        axes[0].plot(t, r.states[:, 1], label=label)
        axes[1].semilogy(t, np.maximum(r.settings[:, 0], 1e-9))
        axes[2].plot(t, r.settings[:, 1])
        axes[3].plot(t, np.cumsum(r.info("actuator_work_injected")), label=f"{label} injected")
        axes[3].plot(t, np.cumsum(r.info("actuator_work_absorbed")), "--",
                     label=f"{label} absorbed")
        axes[4].plot(t, r.info("energy_store"))
    axes[0].set_ylabel("θ [rad]")
    axes[1].set_ylabel("k_n2 [N/m³]")
    axes[2].set_ylabel("C_y2 [N s/m]")
    axes[3].set_ylabel("actuator work [J/m]\n(cumulative)")
    axes[4].set_ylabel("energy store [J/m]")
    axes[4].set_xlabel("t [s]")
    axes[0].legend()
    axes[3].legend(fontsize=8)
    sc = r_rl.scenario
    axes[0].set_title(f"{sc.name}: U = {sc.speed} m/s, gust {sc.gust_amplitude} m/s / "
                      f"{sc.gust_length} m")
    return save_figure(fig, path, overwrite=True), sc.name


# The suites a run is reported on: the test suite (the run's headline) and the stress suite
# (longer episodes, speeds outside training, turbulence, perturbed wings, noisy sensors).
REPORT_SUITES = ("test", "stress")


def _suite_evaluations(run_dir: Path, cfg, suite: str, bar) -> tuple[Evaluation, list]:
    """The run's best model and every named baseline on one suite."""
    from baselines import baseline_names, resolve_policy
    from nes_env.evaluation.evaluate import evaluate

    # named rl-<algo>[-<variant>] from the run's config.json
    rl = evaluate(resolve_policy(run_dir), suite, keep_rollouts=suite == "test")
    bar.update()
    evals = []
    for name in baseline_names():
        evals.append(baseline_evaluation(name, suite))
        bar.update()
    return rl, evals


@lru_cache(maxsize=64)
def baseline_evaluation(name: str, suite: str) -> Evaluation:
    """A named baseline on a suite (with rollouts on the test suite, for the plots).

    The same in every run of a process — baselines are fixed files flown on fixed
    scenarios — so the runs of one process (several seeds in one worker, a test session)
    evaluate each baseline once. Callers read it and do not change it.
    """
    from baselines import resolve_policy
    from nes_env.evaluation.evaluate import evaluate

    return evaluate(resolve_policy(name), suite, keep_rollouts=suite == "test")


def _comparisons(rl: Evaluation, evals: Sequence[Evaluation], best_passive: str
                 ) -> list[tuple[str, dict]]:
    """RL against the best passive NES (return and RMS θ), no NES, and each law."""
    by_name = {e.policy: e for e in evals}
    out = [("the best passive baseline", paired_difference(rl, by_name[best_passive])),
           ("the best passive baseline",
            paired_difference(rl, by_name[best_passive], "rms_theta")),
           ("no NES", paired_difference(rl, by_name["no-nes"]))]
    out += [(f"the {e.policy} law", paired_difference(rl, e)) for e in evals
            if e.kind == "semi-active"]
    return out


def _summary(rl: Evaluation, evals: Sequence[Evaluation], comparisons: list) -> dict:
    laws = [e for e in evals if e.kind == "semi-active"]
    return {"rl": rl.aggregate,
            "improvement_over_best_passive": comparisons[0][1],
            "rms_theta_vs_best_passive": comparisons[1][1],
            "improvement_over_no_nes": comparisons[2][1],
            "vs_semi_active_laws": {e.policy: d for (_, d), e in zip(comparisons[3:], laws,
                                                                     strict=True)},
            "baselines": {e.policy: e.aggregate for e in evals}}


def report(cfg, run_dir: Path, start_steps: int, train_seconds: float, progress: bool) -> dict:
    """Evaluate the best model and every baseline on the test and the stress suites; write
    the outputs. The best passive baseline is chosen on the test suite and compared with
    on both (choosing it on the stress suite would pick with hindsight)."""
    from tqdm.auto import tqdm

    from baselines import baseline_names
    from nes_env.evaluation.evaluate import record_evaluations
    from nes_env.evaluation.report import comparison_chart, write_json

    t0 = time.perf_counter()
    bar = tqdm(total=len(REPORT_SUITES) * (len(baseline_names()) + 1),
               desc="evaluating on the test and stress suites", disable=not progress)
    suites = {suite: _suite_evaluations(run_dir, cfg, suite, bar) for suite in REPORT_SUITES}
    bar.close()
    rl, evals = suites["test"]
    passive = [e for e in evals if e.kind == "passive" and e.policy != "no-nes"]
    best_passive = max(passive, key=lambda e: e.aggregate["return"]["mean"])
    device = f"{cfg.env_id}" + (f", variant {cfg.variant}" if cfg.variant else "")
    header = (f"# {cfg.algo.upper()} on `{device}` (seed {cfg.seed}, {cfg.n_timesteps} steps, "
              f"{cfg.n_envs} envs) vs the passive NES and the classical semi-active laws")
    sections, summaries = [header], {}
    for suite, (rl_s, evals_s) in suites.items():
        comparisons = _comparisons(rl_s, evals_s, best_passive.policy)
        shares = achievable_shares([rl_s, *evals_s], suite)
        summaries[suite] = {**_summary(rl_s, evals_s, comparisons),
                            "achievable_share": shares}
        sections.append(results_markdown(rl_s, evals_s, comparisons, f"## The {suite} suite",
                                         shares))
        write_json(run_dir / f"evaluations_{suite}.json", [rl_s, *evals_s], overwrite=True)
    write_text(run_dir / "results.md", "\n".join(sections), overwrite=True)
    learning_curve(run_dir, run_dir / "learning_curve.png")
    comparison_chart(run_dir / "comparison.png", [rl, *evals], overwrite=True)
    _, scenario = timeseries_plot(rl, best_passive, run_dir / "timeseries.png")
    try:
        record_evaluations(run_dir / "rollouts.rrd", [rl, best_passive], overwrite=True)
    except DependencyNotInstalled as err:  # the logging extra is optional
        print(f"train.py: rollouts.rrd not written: {err}")
    return {
        "config": cfg.as_dict(), "policy_evaluated": "best_model.zip",
        "resumed_from_step": start_steps,
        "train_seconds": round(train_seconds, 1),
        "report_seconds": round(time.perf_counter() - t0, 1),
        **summaries["test"], "best_passive": best_passive.policy,
        "stress": summaries["stress"],
        "timeseries_scenario": scenario,
    }
