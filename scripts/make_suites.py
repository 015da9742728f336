"""Write ``nes_env/evaluation/suites/v2.json``: v1's ``train`` and ``test`` suites bit for
bit, and a ``stress`` suite that asks what an aeroelastician asks of a controller out of the lab.

Run: ``python scripts/make_suites.py [--out PATH] [--overwrite]`` (the shipped file is
what it writes; ``tests/test_baselines.py`` checks that it still does).

The stress suite: 24 episodes of 20 s (twice the training episodes) at speeds outside the
training range on both sides — 16.5 and 17.0 m/s, deep in the bistable band below the
bare wing's U_f = 18.27 m/s, and 19.5 and 20.0 m/s, beyond flutter — in Dryden or von
Kármán turbulence of light (σ_w = 0.5 m/s) to moderate (1.5 m/s) intensity (L = 50 m)
after a 1-cosine gust of 1–4 m/s; half of them on a perturbed wing (every structural
parameter spread by ±10 %, drawn from the scenario's seed) seen through noisy sensors
(σ = 0.01 of each sensor's reference scale).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nes_env.cli.parsing import run_reporting  # noqa: E402
from nes_env.files import write_text  # noqa: E402

V1 = ROOT / "nes_env" / "evaluation" / "suites" / "v1.json"
V2 = ROOT / "nes_env" / "evaluation" / "suites" / "v2.json"

STRESS_SPEEDS = (16.5, 17.0, 19.5, 20.0)              # m/s, outside 17.2–19.2 on both sides
# (model, σ_w [m/s], perturbed wing and noisy sensors) for each speed
CONDITIONS = (("dryden", 0.5, False), ("von_karman", 0.5, True), ("dryden", 1.0, True),
              ("von_karman", 1.0, False), ("dryden", 1.5, True), ("von_karman", 1.5, False))
GUSTS = ((1.0, 1.0), (2.0, 2.0), (3.0, 1.5), (4.0, 2.5))  # (U_ds m/s, H m), cycled
TURBULENCE_SCALE = 50.0   # m
DURATION = 20.0           # s
WING_UNCERTAINTY = 0.1
SENSOR_NOISE = 0.01
FIRST_SEED = 3000


def stress_suite() -> list[dict]:
    out = []
    for i, (speed, (model, sigma, perturbed)) in enumerate(
            (s, c) for s in STRESS_SPEEDS for c in CONDITIONS):
        amplitude, length = GUSTS[i % len(GUSTS)]
        scenario = {
            "name": f"stress-{i:02d}", "wing": "subcritical", "cs": 0.0, "speed": speed,
            "gust_amplitude": amplitude, "gust_length": length,
            "turbulence": {"model": model, "intensity": sigma, "scale": TURBULENCE_SCALE},
            "duration": DURATION, "seed": FIRST_SEED + i}
        if perturbed:
            scenario.update(wing_uncertainty=WING_UNCERTAINTY, sensor_noise=SENSOR_NOISE)
        out.append(scenario)
    return out


def suites_v2() -> dict:
    v1 = json.loads(V1.read_text())
    return {
        "version": 2,
        "description": v1["description"] + " Version 2 adds the stress suite: 20 s "
        "episodes at 16.5, 17.0, 19.5 and 20.0 m/s (outside the training speeds on both "
        "sides) in Dryden or von Kármán turbulence of σ_w = 0.5–1.5 m/s after a 1-cosine "
        "gust, half of them on a wing spread by ±10 % (drawn from the seed) seen through "
        "sensors with noise 0.01; train and test are v1's, unchanged.",
        "suites": {"train": v1["suites"]["train"], "test": v1["suites"]["test"],
                   "stress": stress_suite()},
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=V2)
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args()
    write_text(args.out, json.dumps(suites_v2(), indent=1, ensure_ascii=False) + "\n",
               overwrite=args.overwrite)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    code, rc = run_reporting("make_suites.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
