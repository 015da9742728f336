"""Which of the stress suite's conditions loses the wing? Each policy flown on the suite as
it is, and again with one condition taken away at a time.

Run::

    python scripts/stress_conditions.py --out results/stress-conditions.json
        --policies mpc clipped-optimal runs/EXPERIMENT [...] [--min-speed 19.5]
        [--rows-from results/EARLIER.json ...]

The ``stress`` suite flies the training envelope's kind of flight with more at once:
turbulence in every scenario, a spread wing and noisy sensors in half of them, speeds
outside training and 20 s episodes. This flies each policy (a name the evaluation knows, a
``train.py`` run folder, or every seed of a ``train.py --seeds`` experiment) on the suite's
scenarios at or above ``--min-speed`` [m/s], as they are and then: in calm air, with the
nominal wing, with exact sensors, and with all three taken away (the speed, the gust and
the episode's length are left as they are). Per policy and condition: which scenarios lost
the wing, and when (the seconds flown, ``flown_s``: a training episode is 10 s, the stress
suite's 20). ``python scripts/results_tables.py write`` renders it where a page has ``<!--
results-conditions NAME stress -->``. The MPC costs about 25 s of 2 cores per 20 s flight
and condition (12 scenarios × 5 conditions: about half an hour); the learned policies and
the laws, seconds. ``--rows-from`` sets the rows of earlier files of the same scenarios
beside the new ones, not flown again (the MPC's, say).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import nes_env  # noqa: F401  (first: the matrix kernels of an AVX2 machine)

# isort: split
from near_mpc import seed_runs
from results_file import begin_results, end_results

from baselines import resolve_policy
from nes_env.cli.parsing import run_reporting
from nes_env.evaluation.evaluate import fly
from nes_env.evaluation.suites import load_suite
from nes_env.files import check_output
from nes_env.params import ParameterError

SUITE = "stress"
# each condition: the scenario fields it sets (none: the scenario as the suite has it)
CONDITIONS = {
    "as flown": {},
    "calm air": {"turbulence": None},
    "nominal wing": {"wing_uncertainty": 0.0},
    "exact sensors": {"sensor_noise": 0.0},
    "calm, nominal, exact": {"turbulence": None, "wing_uncertainty": 0.0, "sensor_noise": 0.0},
}


def conditioned(scenarios, fields: dict) -> list:
    """The scenarios with ``fields`` set (the same names: a row reads across conditions)."""
    return [dataclasses.replace(s, **fields) for s in scenarios]


def planned_policies(names: list[str]) -> list[tuple[str, object]]:
    """(label, resolved policy) for every name: a law, a passive configuration or the MPC by
    its name, a run folder's agent, or each seed of an experiment ("EXPERIMENT seed S"),
    all resolved before any flight (a bad name: one line)."""
    planned = []
    for name in names:
        folder = Path(name)
        if folder.is_dir():
            planned += [(f"{folder.name} seed {s}", resolve_policy(run))
                        for s, run in seed_runs(folder).items()]
        else:
            planned.append((name, resolve_policy(name)))
    return planned


def earlier_rows(paths: list[str], scenarios: list[str], version) -> list[dict]:
    """The rows of earlier files of this script, each checked to hold the same scenarios of
    the same suite version and the same conditions (else one line naming the file)."""
    rows = []
    for path in paths:
        try:
            doc = json.loads(Path(path).read_text())
            same = (doc["suite"], doc["suite_version"], doc["scenarios"], doc["conditions"]) \
                == (SUITE, version, scenarios, _as_json(CONDITIONS))
            found = list(doc["rows"])
        except (OSError, ValueError, KeyError, TypeError):
            raise ParameterError("rows_from", path, "a stress_conditions.py results "
                                 "file") from None
        if not same:
            raise ParameterError("rows_from", path, f"a file of the same {len(scenarios)} "
                                 f"scenarios of {SUITE} (version {version}) and conditions")
        rows += found
    return rows


def _as_json(value):
    """``value`` as a JSON file holds it once read back (tuples as lists, None as null)."""
    return json.loads(json.dumps(value))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="the results file (JSON)")
    p.add_argument("--policies", nargs="+", required=True)
    p.add_argument("--min-speed", type=float, default=0.0,
                   help="fly only the scenarios at or above this speed [m/s]")
    p.add_argument("--rows-from", nargs="+", default=[],
                   help="earlier results files of the same scenarios: their rows set beside "
                        "the new ones, not flown again")
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args()
    out = check_output(args.out, overwrite=args.overwrite, name="out", suffix=".json")
    scenarios, version = load_suite(SUITE)
    chosen = [s for s in scenarios if s.speed >= args.min_speed]
    if not chosen:
        raise ParameterError("min_speed", args.min_speed, f"at most the suite's highest "
                             f"speed, {max(s.speed for s in scenarios):g} m/s")
    rows = earlier_rows(args.rows_from, [s.name for s in chosen], version)
    planned = planned_policies(args.policies)  # bad input: one line, before any flight
    twice = sorted({r["label"] for r in rows} & {label for label, _ in planned})
    if twice:
        raise ParameterError("policies", twice[0], "a policy not already in --rows-from")
    head, t0, metadata = begin_results("stress_conditions.py", out)
    for label, resolved in planned:
        failed, flown = {}, {}
        for condition, fields in CONDITIONS.items():
            flights = fly(resolved, conditioned(chosen, fields))
            failed[condition] = [r.status != 0 for r in flights]
            flown[condition] = [round(len(r.rewards) * r.control_dt, 6) for r in flights]
        rows.append({"label": label, "failed": failed, "flown_s": flown})
        print(f"{label:>56s}: lost " + ", ".join(
            f"{sum(v)} {k}" for k, v in failed.items()), flush=True)
    doc = {**head, "suite": SUITE, "suite_version": version, "min_speed": args.min_speed,
           "scenarios": [s.name for s in chosen], "conditions": CONDITIONS, "rows": rows}
    end_results(doc, out, t0, metadata, args.overwrite)
    return 0


if __name__ == "__main__":
    code, rc = run_reporting("stress_conditions.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
