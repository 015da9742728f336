"""Write ``nes_env/evaluation/suites/v3.json``: v1's ``train`` and ``test`` suites bit for
bit, v2's ``stress`` suite that asks what an aeroelastician asks of a controller out of the
lab, and v3's ``test-large``, the test suite's conditions drawn 144 times for statistical power.

Run: ``python scripts/make_suites.py [--out PATH] [--overwrite]`` (the shipped file is
what it writes; ``tests/test_baselines.py`` checks that it still does; ``--version 2`` writes
v2.json as shipped).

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
V3 = V2.with_name("v3.json")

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

# test-large: the test suite's box, drawn as a Latin hypercube
TEST_LARGE_SIZE = 144
TEST_LARGE_BOX = {"speed": (17.4, 19.2), "gust_amplitude": (1.0, 4.0), "gust_length": (1.5, 2.5)}
TEST_LARGE_DRAW_SEED = 20261216
TEST_LARGE_FIRST_SEED = 7000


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


def test_large_suite() -> list[dict]:
    """144 scenarios over the test suite's box of conditions (Latin hypercube, fixed draw)."""
    import numpy as np

    rng = np.random.default_rng(TEST_LARGE_DRAW_SEED)
    n = TEST_LARGE_SIZE
    columns = {}
    for key, (low, high) in TEST_LARGE_BOX.items():
        unit = (rng.permutation(n) + rng.random(n)) / n   # one draw in each of n strata
        columns[key] = np.round(low + (high - low) * unit, 3)
    # like the test suite, no speed and no gust of the train suite (a coincidence moves 1 mm/s)
    train = json.loads(V1.read_text())["suites"]["train"]
    train_speeds = {s["speed"] for s in train}
    train_gusts = {(s["gust_amplitude"], s["gust_length"]) for s in train}
    for i in range(n):
        while float(columns["speed"][i]) in train_speeds:
            columns["speed"][i] = round(float(columns["speed"][i]) + 0.001, 3)
        if (float(columns["gust_amplitude"][i]), float(columns["gust_length"][i])) in train_gusts:
            columns["gust_length"][i] = round(float(columns["gust_length"][i]) + 0.001, 3)
    return [{"name": f"test-large-{i:03d}", "wing": "subcritical", "cs": 0.0,
             "speed": float(columns["speed"][i]),
             "gust_amplitude": float(columns["gust_amplitude"][i]),
             "gust_length": float(columns["gust_length"][i]),
             "turbulence": None, "duration": 10.0, "seed": TEST_LARGE_FIRST_SEED + i}
            for i in range(n)]


def suites_v3() -> dict:
    v2 = suites_v2()
    return {
        "version": 3,
        "description": v2["description"] + " Version 3 adds the test-large suite: 144 "
        "episodes of 10 s over the test suite's conditions (speed 17.4–19.2 m/s, gust peak "
        "1–4 m/s, gradient 1.5–2.5 m) drawn as a Latin hypercube, seeds 7000–7143; train, "
        "test and stress are v2's, unchanged.",
        "suites": {**v2["suites"], "test-large": test_large_suite()},
    }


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
    parser.add_argument("--version", type=int, choices=(2, 3), default=3)
    parser.add_argument("--out", type=Path, default=None, help="default: the shipped file")
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args()
    doc, shipped = (suites_v3(), V3) if args.version == 3 else (suites_v2(), V2)
    args.out = args.out or shipped
    write_text(args.out, json.dumps(doc, indent=1, ensure_ascii=False) + "\n",
               overwrite=args.overwrite)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    code, rc = run_reporting("make_suites.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
