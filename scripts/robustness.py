"""What each out-of-the-lab ingredient costs a trained agent, and what training with them buys.

Run: ``python scripts/robustness.py --run full=RUN_DIR --run robust=RUN_DIR2 [...]
[--out robustness.md]`` (run folders of ``train.py`` and ``train.py --variant robust``,
``sensors``, ``randomized``). Every agent is evaluated, with its own observation and delay,
on the test suite as it is; with sensor noise σ = 0.01 on every test scenario; with one
more control step of observation delay; on test scenarios flown by wings spread by ±10 %
(drawn from each scenario's seed, the same wings for every agent); and on the stress suite.
Prints, per condition, each agent's mean return, RMS θ and failures, and the paired
difference of every agent from the first (95 % t interval, wins, sign test).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from baselines import resolve_policy
from nes_env.cli.parsing import run_reporting
from nes_env.evaluation.evaluate import evaluate
from nes_env.evaluation.metrics import paired_difference
from nes_env.evaluation.suites import DEFAULT_SUITE_FILE
from nes_env.files import check_output, write_text
from nes_env.params import ParameterError

NOISE, SPREAD = 0.01, 0.1


def _derived_suites(folder: Path) -> Path:
    """A suite file with the test suite as it is, with noisy sensors, and on spread wings."""
    doc = json.loads(DEFAULT_SUITE_FILE.read_text())
    test = doc["suites"]["test"]
    doc["suites"] = {"test": test, "stress": doc["suites"]["stress"],
                     "test-noisy": [{**s, "sensor_noise": NOISE} for s in test],
                     "test-spread": [{**s, "wing_uncertainty": SPREAD} for s in test]}
    path = folder / "robustness-suites.json"
    path.write_text(json.dumps(doc))
    return path


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", action="append", required=True, metavar="NAME=RUN_DIR",
                   help="an agent to evaluate (the first is the reference of the differences)")
    p.add_argument("--out", default=None, help="also write the table (Markdown)")
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args()
    if args.out:
        check_output(args.out, overwrite=args.overwrite, name="out")
    agents = {}
    for item in args.run:
        name, sep, folder = item.partition("=")
        if not sep or not name or not folder:
            raise ParameterError("run", item, "NAME=RUN_DIR")
        agents[name] = resolve_policy(folder)
    conditions = {"test": ("test", {}), "+ sensor noise 0.01": ("test-noisy", {}),
                  "+ 1 step more delay": ("test", "delay"),
                  "+ wings spread ±10 %": ("test-spread", {}), "stress": ("stress", {})}
    lines = ["| condition | agent | return | RMS θ [rad] | diverged | Δ RMS θ vs first "
             "(95 % CI, lower in) |", "|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        suites = _derived_suites(Path(tmp))
        for label, (suite, extra) in conditions.items():
            evals = {}
            for name, agent in agents.items():
                kwargs = {}
                if extra == "delay":
                    kwargs = {"observation_delay":
                              int(agent.env_kwargs.get("observation_delay", 0)) + 1}
                evals[name] = evaluate(agent, suite, suite_path=suites, env_kwargs=kwargs,
                                       name=name)
            first = next(iter(evals.values()))
            for name, e in evals.items():
                agg = e.aggregate
                d = "" if e is first else (lambda q: f"{q['mean_difference']:+.4f} ± "
                                           f"{q['ci95']:.4f}, {q['losses']}/{q['n']} (sign "
                                           f"p = {q['sign_test_p']:.2g})")(
                    paired_difference(e, first, "rms_theta"))
                lines.append(f"| {label} | {name} | {agg['return']['mean']:.1f} ± "
                             f"{agg['return']['ci95']:.1f} | {agg['rms_theta']['mean']:.4f} | "
                             f"{agg['n_diverged']} | {d} |")
                print(lines[-1], flush=True)
    table = "\n".join(lines) + "\n"
    if args.out:
        write_text(args.out, table, overwrite=args.overwrite)
    return 0


if __name__ == "__main__":
    code, rc = run_reporting("robustness.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
