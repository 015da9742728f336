"""The clipped-optimal law's one gain, its LQR force weight, chosen on the train suite.

Run: ``python scripts/tune_clipped_optimal.py`` (about 2 minutes on 2 cores). Flies the
full-state and the sensor law (``baselines.clipped_optimal``) at each force weight of a
half-decade grid on the train suite and prints the mean return, the IQM RMS θ and the
failures; the best mean return of the two, summed, is the default
(``baselines.clipped_optimal.FORCE_WEIGHT``), which the script checks.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import nes_env  # noqa: F401  (first: the matrix kernels of an AVX2 machine)

# isort: split
import numpy as np

from baselines.clipped_optimal import FORCE_WEIGHT, ClippedOptimal
from baselines.mpc import mpc_placement
from nes_env.evaluation.evaluate import evaluate

GRID = 10.0 ** np.arange(5.0, 9.01, 0.5)


def main() -> int:
    totals = {}
    for weight in GRID:
        total = 0.0
        for extra in ({}, {"observation": "sensors"}):
            ev = evaluate(ClippedOptimal({**mpc_placement(), **extra}, force_weight=weight),
                          "train")
            rms = np.sort([e.metrics["rms_theta"] for e in ev.episodes])
            q = len(rms) // 4
            fails = sum(e.outcome == "diverged" for e in ev.episodes)
            total += ev.aggregate["return"]["mean"]
            print(f"force_weight {weight:8.2g} {extra.get('observation', 'state'):8s} mean "
                  f"return {ev.aggregate['return']['mean']:9.3f}, IQM RMS θ "
                  f"{rms[q:len(rms) - q].mean():.4f}, failures {fails}/{len(rms)}", flush=True)
        totals[float(weight)] = total
    best = max(totals, key=totals.get)
    print(f"best on the train suite: force_weight = {best:g} (default {FORCE_WEIGHT:g})")
    return 0 if np.isclose(best, FORCE_WEIGHT) else 1


if __name__ == "__main__":
    sys.exit(main())
