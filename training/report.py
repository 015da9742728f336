"""What a training run reports: RL vs every baseline, the improvement, and the plots."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy import stats

from baselines.evaluate import Evaluation
from baselines.report import markdown_table

__all__ = ["learning_curve", "paired_difference", "results_markdown", "timeseries_plot"]


def paired_difference(a: Evaluation, b: Evaluation, metric: str = "return") -> dict:
    """Mean and 95 % CI (Student t) of a − b over the same scenarios (paired)."""
    da = {e.scenario: e.metrics[metric] for e in a.episodes}
    diffs = np.array([da[e.scenario] - e.metrics[metric] for e in b.episodes
                      if da.get(e.scenario) is not None and e.metrics[metric] is not None])
    n = len(diffs)
    half = float(stats.t.ppf(0.975, n - 1) * diffs.std(ddof=1) / math.sqrt(n)) if n > 1 else 0.0
    base = float(np.mean([e.metrics[metric] for e in b.episodes]))
    return {"against": b.policy, "metric": metric, "mean_difference": float(diffs.mean()),
            "ci95": half, "n": n, "relative": float(diffs.mean() / abs(base)) if base else None,
            "wins": int(np.sum(diffs > 0)), "losses": int(np.sum(diffs < 0))}


def results_markdown(rl: Evaluation, baselines: Sequence[Evaluation], improvement: dict,
                     vs_none: dict, header: str) -> str:
    lines = [header, "", markdown_table([rl, *baselines])]
    for name, d in (("the best passive baseline", improvement), ("no NES", vs_none)):
        lines.append(f"- RL − {name} (`{d['against']}`), paired over {d['n']} test episodes: "
                     f"return {d['mean_difference']:+.2f} ± {d['ci95']:.2f} "
                     f"({100 * d['relative']:+.1f} % of its return's magnitude), "
                     f"RL better in {d['wins']}, worse in {d['losses']}.")
    return "\n".join(lines) + "\n"


def learning_curve(run_dir: Path, path: Path) -> Path:
    """Episode return during training (monitor) and the train-suite evaluations."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.2), constrained_layout=True)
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
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def timeseries_plot(rl: Evaluation, best: Evaluation, path: Path) -> tuple[Path, str]:
    """θ(t), h(t) and the NES settings of RL vs the best passive baseline on the scenario
    where their returns differ most."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ret_b = {e.scenario: e.metrics["return"] for e in best.episodes}
    k = int(np.argmax([abs(e.metrics["return"] - ret_b[e.scenario]) for e in rl.episodes]))
    r_rl, r_b = rl.rollouts[k], best.rollouts[k]
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True, constrained_layout=True)
    for r, label in ((r_b, best.policy), (r_rl, rl.policy)):
        t = np.arange(len(r.states)) * r.control_dt
        axes[0].plot(t, r.states[:, 1], label=label)
        axes[1].plot(t, r.states[:, 0])
        axes[2].semilogy(t, np.maximum(r.settings[:, 0], 1e-9))
        axes[3].plot(t, r.settings[:, 1])
    axes[0].set_ylabel("θ [rad]")
    axes[1].set_ylabel("h [m]")
    axes[2].set_ylabel("k_n2 [N/m³]")
    axes[3].set_ylabel("C_y2 [N s/m]")
    axes[3].set_xlabel("t [s]")
    axes[0].legend()
    sc = r_rl.scenario
    axes[0].set_title(f"{sc.name}: U = {sc.speed} m/s, gust {sc.gust_amplitude} m/s / "
                      f"{sc.gust_length} m")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path, sc.name
