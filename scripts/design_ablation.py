"""What made the design agent work: the same SAC budget with the first release's action
mapping (AirfoilNESDesign-v0: each variable over its whole range) and with v1's (centred on
the best passive design), with and without learning from the log cost, and the scheduled
NES with and without it. All with gust preview (the designer told the coming gust, as v0
and v1 are), so that the numbers docs/results.md quotes stay reproducible.

Run: ``python scripts/design_ablation.py [--out DIR]`` (about 13 minutes on 2 cores: five
trainings of 20k–30k steps); prints one line per variant of its test-suite result.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from nes_env.cli.parsing import run_reporting
from training.config import build_config
from training.run import train
from training.rundir import prepare_run_folder

PREVIEW_ID = "nes_env/AirfoilNESDesign-v1"
PLACEMENT = ("nes_mass_ratio", "nes_location", "nes_stiffness", "nes_damping")


def variants():
    # each entry's hyperparameters, flown in v1 (the same env as v2 but told the coming gust)
    def config(variant=None):
        return dataclasses.replace(build_config(
            algo="sac", env="design", seed=0, device="cpu", timesteps=None, n_envs=None,
            quick=False, variant=variant), env_id=PREVIEW_ID)

    design = config()
    plain = {k: v for k, v in design.env_kwargs.items() if k not in PLACEMENT}
    yield "v0 mapping (whole ranges)", dataclasses.replace(
        design, env_id="nes_env/AirfoilNESDesign-v0", env_kwargs=plain)
    yield "v1 mapping (centred on the best passive design)", design
    yield "v1 mapping, log cost", dataclasses.replace(
        design, env_wrapper="training.wrappers.LogCostReward")
    sched = config("scheduled")
    yield "scheduled NES, raw reward", dataclasses.replace(sched, env_wrapper=None)
    yield "scheduled NES, log cost", sched


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=None, help="keep the runs in this folder")
    args = p.parse_args()
    root = Path(args.out or tempfile.mkdtemp(prefix="design-ablation-"))
    rows = []
    for k, (label, cfg) in enumerate(variants()):
        run_dir = root / f"run{k}"
        prepare_run_folder(run_dir, overwrite=True)
        res = train(cfg, run_dir, progress=False)["rl"]
        rows.append((label, res))
        print(f"{label:52s} return {res['return']['mean']:8.1f} ± {res['return']['ci95']:6.1f}  "
              f"RMS θ {res['rms_theta']['mean']:.4f}  diverged {res['n_diverged']}", flush=True)
    print(f"runs in {root}")
    return 0


if __name__ == "__main__":
    code, rc = run_reporting("design_ablation.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
