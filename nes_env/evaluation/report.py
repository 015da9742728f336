"""Tables and charts comparing evaluations: markdown, JSON and a PNG bar chart."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from nes_env.files import write_text
from nes_env.plotting import save_figure, subplots

from .evaluate import Evaluation

__all__ = ["comparison_chart", "markdown_table", "write_json"]

_COLUMNS = (("return", "return", "{:.1f}"), ("rms_theta", "RMS θ [rad]", "{:.4f}"),
            ("peak_theta", "peak θ [rad]", "{:.4f}"), ("rms_h", "RMS h [m]", "{:.5f}"),
            ("actuator_work_injected", "injected [J/m]", "{:.3g}"),
            ("actuator_work_absorbed", "absorbed [J/m]", "{:.3g}"),
            ("actuator_work_net", "net actuator work [J/m]", "{:+.3g}"),
            ("nes_dissipation", "NES damper [J/m]", "{:.3g}"))


def _cell(agg: dict, key: str, fmt: str) -> str:
    a = agg[key]
    if a["mean"] is None:
        return "—"
    text = f"{fmt.format(a['mean'])} ± {fmt.replace('+', '').format(a['ci95'])}"
    return text + (f" (n={a['n']})" if a["n"] != agg["n"] else "")


def markdown_table(evaluations: Sequence[Evaluation]) -> str:
    """One row per policy: mean ± 95 % CI of each metric, outcome counts."""
    ev0 = evaluations[0]
    head = ["policy", *(title for _, title, _ in _COLUMNS), "decayed / LCO / diverged"]
    lines = [f"Suite `{ev0.suite}` (v{ev0.suite_version}, {ev0.aggregate['n']} episodes); "
             "mean ± 95 % confidence half-width; actuator work and NES damper dissipation "
             "per episode (injected: by the device into the structure).", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for ev in evaluations:
        a = ev.aggregate
        cells = [_cell(a, key, fmt) for key, _, fmt in _COLUMNS]
        lines.append(f"| {ev.policy} | " + " | ".join(cells)
                     + f" | {a['n_decayed']} / {a['n_lco']} / {a['n_diverged']} |")
    return "\n".join(lines) + "\n"


def write_json(path: str | Path, evaluations: Sequence[Evaluation], *,
               overwrite: bool = False) -> Path:
    """Every evaluation's episodes and aggregates as JSON, written atomically."""
    return write_text(path, json.dumps([ev.as_dict() for ev in evaluations], indent=1) + "\n",
                      overwrite=overwrite)


def comparison_chart(path: str | Path, evaluations: Sequence[Evaluation], *,
                     overwrite: bool = False) -> Path:
    """Bars of mean return, RMS pitch and net actuator work with 95 % CI error bars, one bar
    per policy."""
    names = [ev.policy for ev in evaluations]
    fig, axes = subplots(1, 3, figsize=(max(11, 1.5 * len(names) + 5), 4.2),
                             constrained_layout=True)
    for ax, key, label in zip(axes, ("return", "rms_theta", "actuator_work_net"),
                              ("return (higher is better)", "RMS θ, final quarter [rad]",
                               "net actuator work [J/m] (> 0: injected)"), strict=True):
        mean = [ev.aggregate[key]["mean"] for ev in evaluations]
        ci = [ev.aggregate[key]["ci95"] for ev in evaluations]
        x = np.arange(len(names))
        ax.bar(x, mean, yerr=ci, capsize=3, color="tab:blue")
        ax.set_xticks(x, names, rotation=40, ha="right")
        ax.set_title(label)
    return save_figure(fig, path, overwrite=overwrite)
