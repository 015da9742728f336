"""The closed-loop bifurcation diagrams of a trained agent, the best passive NES and the
classical semi-active laws, superposed, with the summary the README quotes.

Run: ``python scripts/closed_loop_diagrams.py --run RUN_DIR --out docs/figures/closed_loop.png``
(RUN_DIR: a ``train.py`` run of the semi-active task, e.g. the default run). Each diagram
is ``nes-env bifurcation --policy P --speeds 12:22:0.1`` (from rest at θ0 = 0.01 and 0.3 rad
at every speed, and swept up and down; 20 s settle, 10 s window); prints per policy where
flutter starts (and from where it never decays), from where a large disturbance grows, the
bistable band below the onset, the device's work per cycle and the time
each diagram took.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from baselines import resolve_policy
from nes_env.cli.parsing import parse_speeds, run_reporting
from nes_env.evaluation.closed_loop import closed_loop_sweep, summarize
from nes_env.files import check_output, write_text
from nes_env.plotting import save_figure, subplots

BASELINES = ("optimized-passive", "groundhook", "switched-stiffness")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", required=True, help="a train.py run folder (semi-active task)")
    p.add_argument("--out", required=True, help="the figure (PNG)")
    p.add_argument("--json", default=None, help="also write every diagram as JSON")
    p.add_argument("--speeds", default="12:22:0.1", metavar="START:STOP:STEP")
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args()
    out = check_output(args.out, overwrite=args.overwrite, name="out", suffix=".png")
    if args.json:
        check_output(args.json, overwrite=args.overwrite, name="json")
    speeds = parse_speeds(args.speeds)
    diagrams, seconds = {}, {}
    for policy in (args.run, *BASELINES):
        t0 = time.perf_counter()
        d = closed_loop_sweep(resolve_policy(policy), speeds)
        seconds[d.policy] = time.perf_counter() - t0
        diagrams[d.policy] = d

    fig, axes = subplots(1, len(diagrams), figsize=(4.2 * len(diagrams), 3.6),
                             sharey=True, constrained_layout=True)
    for ax, (name, d) in zip(axes, diagrams.items(), strict=True):
        for branch, theta0, marker, color, label in (
                ("start", 0.01, "o", "0.4", "from rest, θ0 = 0.01"),
                ("start", 0.3, "s", "tab:orange", "from rest, θ0 = 0.3"),
                ("up", 0.01, "^", "tab:red", "sweep up"),
                ("down", 0.01, "v", "tab:blue", "sweep down")):
            pts = [q for q in d.points if q.branch == branch and q.theta0 == theta0]
            ok = [q for q in pts if q.kind != "diverged"]
            ax.plot([q.speed for q in ok], [q.rms_theta for q in ok], marker, ms=3.5,
                    mfc="none", color=color, ls="none", label=label)
            limit = [q.speed for q in pts if q.kind == "diverged"]
            ax.plot(limit, [0.33] * len(limit), marker, ms=3.5, color=color, ls="none")
        summary = summarize(d.points)
        if summary["flutter_onset"] is not None:
            ax.axvline(summary["flutter_onset"], color="k", ls="--", lw=0.8)
        if summary["bistable_width"]:
            ax.axvspan(summary["bistable_from"], summary["flutter_onset"],
                       color="tab:orange", alpha=0.12)
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("U [m/s]")
    axes[0].set_ylabel("RMS θ [rad]  (filled, at 0.33: limit reached)")
    axes[0].legend(fontsize=7, loc="upper left")
    save_figure(fig, out, overwrite=args.overwrite)

    print(f"{'policy':20s} {'onset':>6s} {'stable>':>7s} {'large':>6s} {'bistable':>8s} "
          f"{'width':>6s} {'injected/cycle':>15s} {'absorbed/cycle':>15s} {'time [s]':>9s}")
    for name, d in diagrams.items():
        s = summarize(d.points)

        def f(v, spec):
            return "-" if v is None else format(v, spec)
        print(f"{name:20s} {f(s['flutter_onset'], '6.1f')} {f(s['stable_above'], '7.1f')} "
              f"{f(s['large_grows_from'], '6.1f')} {f(s['bistable_from'], '8.1f')} "
              f"{f(s['bistable_width'], '6.1f')} {f(s['injected_per_cycle'], '15.3g')} "
              f"{f(s['absorbed_per_cycle'], '15.3g')} {seconds[name]:9.1f}")
    if args.json:
        write_text(args.json, json.dumps({n: {**d.as_dict(), "seconds": seconds[n]}
                                          for n, d in diagrams.items()}, indent=1) + "\n",
                   overwrite=args.overwrite)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    code, rc = run_reporting("closed_loop_diagrams.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
