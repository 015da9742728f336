"""Control from what a wing can measure: do the sensor agents with memory meet their targets?

Run::

    python scripts/sensor_targets.py --out results/sensor-targets.json
        --experiments runs/ppo-semi-active-sensors-memory-imitation-seeds0-2 [runs/...]

Flies every seed of each ``train.py --seeds`` experiment whose agent acts on the sensors
(``observation: sensors``) on the ``test`` and ``stress`` suites and on ``test-large``, and
sets it beside two references:

- the full-state agent of the same recipe (``--full-state``, default the five seeds of
  ``mpc-imitation``, two DAgger rounds), as the device's limits files scored it
  (``scripts/device_limits.py``: ``results/device-limits.json`` for test and stress,
  ``results/device-limits-large.json`` for test-large), or, given a results file of a
  full-state agent's ``train.py --seeds`` (e.g. ``results/ppo-mpc-imitation-long-3seeds.json``,
  the default recipe's), as its report scored it on the suites it has: the sensor agent's
  IQM RMS θ should be within 15 % of its IQM, with no higher failure rate;
- clipped-optimal control on the same sensors (a Kalman filter of the accelerometers and
  the NES transducer, an LQR force clipped to the device), flown here on the same
  scenarios: the sensor agent's IQM RMS θ should be at least 20 % lower. A run trained
  with sensor noise is flown, as the device's limits fly the noisy law, with noise σ 0.01
  (and its own delay, one step) on every suite, and set beside that law; a noiseless one
  beside the noiseless law.

Per experiment and suite: the IQM RMS θ and failures of each (stratified bootstrap 95 %
intervals; failures with Clopper–Pearson), the ratios of IQMs, P(the agent's RMS θ is
lower than the law's on a random episode, a random seed), and whether each target is met.
``python scripts/results_tables.py write`` renders it where a page has ``<!--
results-targets NAME all -->``. A few minutes on 2 cores (no planner is flown).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import nes_env  # noqa: F401  (first: the matrix kernels of an AVX2 machine)

# isort: split
import numpy as np
from device_limits import NOISY, NOISY_LABEL, noisy_sensor_law
from results_file import begin_results, end_results

from baselines import resolve_policy
from nes_env.cli.parsing import run_reporting
from nes_env.evaluation.evaluate import evaluate
from nes_env.evaluation.metrics import failure_rate
from nes_env.evaluation.statistics import improvement_probability, iqm_interval
from nes_env.evaluation.suites import load_suite
from nes_env.files import check_output
from nes_env.params import ParameterError
from training.aggregate import score_matrices
from training.seeds import load_experiment, seed_dir

ROOT = Path(__file__).resolve().parents[1]
# the suite → the device-limits file that scored the full-state agent on it
LIMITS = {"test": ROOT / "results" / "device-limits.json",
          "stress": ROOT / "results" / "device-limits.json",
          "test-large": ROOT / "results" / "device-limits-large.json"}
FULL_STATE = "ppo-semi-active-mpc-imitation-seeds0-4"
WITHIN_FULL = 1.15  # the agent's IQM RMS θ at most this multiple of the full-state agent's
BELOW_LAW = 0.80    # and at most this multiple of the law's on the same sensors


def sensor_experiment(folder) -> tuple[list[int], bool]:
    """The seeds of a sensor agent's experiment and whether it was trained with noise (then
    with the noisy law's one step of delay)."""
    loaded = load_experiment(Path(folder))
    if loaded is None:
        raise ParameterError("experiments", folder, "an experiment folder of train.py "
                             "--seeds (experiment.json missing)")
    cfg, seeds, _ = loaded
    if cfg.env != "semi-active" or cfg.env_kwargs.get("observation") != "sensors":
        raise ParameterError("experiments", folder, "an experiment of the semi-active task "
                             "acting on the sensors (observation: sensors)")
    noisy = float(cfg.env_kwargs.get("sensor_noise") or 0.0) > 0.0
    delay = int(cfg.env_kwargs.get("observation_delay") or 0)
    if noisy and delay != NOISY["observation_delay"]:
        raise ParameterError("experiments", folder, "a noisy sensor agent with the law's "
                             f"delay of {NOISY['observation_delay']} step (it has {delay})")
    return seeds, noisy


def full_state_row(suite: str, full_state: str) -> dict:
    """The full-state agent's row of the device-limits file of ``suite``: its runs, IQM RMS
    θ with its interval and its failure rate."""
    path = LIMITS[suite]
    try:
        doc = json.loads(path.read_text())["suites"][suite]
    except (OSError, ValueError, KeyError):
        raise ParameterError("suite", suite, f"a suite of {path.name} "
                             "(scripts/device_limits.py)") from None
    rows = {r["label"]: r for r in doc["rows"]}
    if full_state not in rows:
        raise ParameterError("full_state", full_state, f"a learned row of {path.name}: "
                             + ", ".join(r["label"] for r in doc["rows"] if r["runs"] > 1))
    row = rows[full_state]
    return {"runs": row["runs"], "rms_theta": row["rms_theta"],
            "failure_rate": row["failure_rate"], "suite_version": doc["suite_version"]}


def full_state_reference(suite: str, full_state: str) -> dict:
    """The full-state agent on ``suite``: its row of the device-limits file, or, for a
    results file of ``train.py --seeds`` (``results/*.json``), its seeds as that run's
    report scored them (the same evaluation, the same scenarios)."""
    if not full_state.endswith(".json"):
        return {**full_state_row(suite, full_state), "source": LIMITS[suite].name}
    valid = ("a learned row of the device-limits files, or a results file of train.py "
             "--seeds of a full-state agent of the semi-active task")
    try:
        agg = json.loads(Path(full_state).read_text())["aggregate"]
        cfg = agg["config"]
    except (OSError, ValueError, KeyError, TypeError):
        raise ParameterError("full_state", full_state, valid) from None
    if cfg.get("env") != "semi-active" or (cfg.get("env_kwargs") or {}).get(
            "observation", "state") != "state":
        raise ParameterError("full_state", full_state, valid)
    if suite not in agg["suites"]:
        raise ParameterError("suite", suite, f"a suite of {Path(full_state).name}: "
                             + ", ".join(agg["suites"]))
    s = agg["suites"][suite]
    rl = s["policies"]["rl"]
    return {"runs": rl["runs"], "rms_theta": rl["rms_theta"],
            "failure_rate": rl["failure_rate"], "suite_version": s["suite_version"],
            "source": Path(full_state).name}


def summary(m: dict) -> dict:
    """Runs, IQM RMS θ (interval) and failure rate (Clopper–Pearson) of score matrices."""
    fails = np.asarray(m["failed"], dtype=bool)
    return {"runs": int(m["rms_theta"].shape[0]), "rms_theta": iqm_interval(m["rms_theta"]),
            "failure_rate": {**failure_rate(int(fails.sum()), fails.size),
                             "interval": "Clopper-Pearson"}}


def judge(agent: dict, full: dict, law: dict, law_label: str) -> dict:
    """The agent's and the law's scores (runs × scenarios, the same scenarios) against the
    full-state agent's row (:func:`full_state_row`)."""
    a, f, w = summary(agent), full, summary(law)
    to_full = a["rms_theta"]["iqm"] / f["rms_theta"]["iqm"]
    to_law = a["rms_theta"]["iqm"] / w["rms_theta"]["iqm"]
    return {"agent": a, "full_state": f, "law": {**w, "label": law_label},
            "ratio_to_full_state": to_full, "ratio_to_law": to_law,
            "agent_below_law": improvement_probability(agent["rms_theta"], law["rms_theta"],
                                                       True),
            "within_15pct_of_full_state": bool(to_full <= WITHIN_FULL),
            "no_more_failures": bool(a["failure_rate"]["rate"] <= f["failure_rate"]["rate"]),
            "20pct_below_law": bool(to_law <= BELOW_LAW)}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="the results file (JSON)")
    p.add_argument("--experiments", nargs="+", required=True,
                   help="train.py --seeds experiment folders of sensor agents")
    p.add_argument("--full-state", default=FULL_STATE,
                   help="the full-state agent: its row in the device-limits files, or a "
                   "results file of its train.py --seeds (results/*.json)")
    p.add_argument("--suites", default="test,stress,test-large")
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args()
    out = check_output(args.out, overwrite=args.overwrite, name="out", suffix=".json")
    suites = args.suites.split(",")
    for suite in suites:  # bad input: one line, before any flight
        if suite not in LIMITS:
            raise ParameterError("suites", suite, "a comma-separated list of "
                                 + ", ".join(LIMITS))
        version = load_suite(suite)[1]
        full = full_state_reference(suite, args.full_state)
        if full["suite_version"] != version:
            raise ParameterError("suite", suite, f"a suite scored at version {version} in "
                                 f"{full['source']}, as the shipped suites")
    experiments = {folder: sensor_experiment(folder) for folder in args.experiments}
    head, t0, metadata = begin_results("sensor_targets.py", out)
    doc = {**head, "full_state": args.full_state, "within_full_state": WITHIN_FULL,
           "below_law": BELOW_LAW, "suites": {}}
    for suite in suites:
        scenarios, version = load_suite(suite)
        names = [sc.name for sc in scenarios]
        full = full_state_reference(suite, args.full_state)  # its version checked above
        # the laws on the same sensors, flown in the conditions the device's limits fly them
        laws = {False: ("clipped-optimal-sensors",
                        evaluate(resolve_policy("clipped-optimal-sensors"), suite)),
                True: (NOISY_LABEL, evaluate(noisy_sensor_law(), suite, env_kwargs=NOISY))}
        doc["suites"][suite] = {"suite_version": version, "episodes": len(names),
                                "experiments": {}}
        for folder, (seeds, noisy) in experiments.items():
            # the noise is a condition of the flight, as for the law (a scenario's own noise
            # comes first); the delay is the run's own sensor chain
            noise = NOISY["sensor_noise"] if noisy else 0.0
            evals = [evaluate(resolve_policy(seed_dir(Path(folder), s)), suite,
                              env_kwargs={"sensor_noise": noise} if noisy else None)
                     for s in seeds]
            law_label, law = laws[noisy]
            verdict = judge(score_matrices(evals, names), full,
                            score_matrices([law], names), law_label)
            doc["suites"][suite]["experiments"][Path(folder).name] = {
                "seeds": seeds, "sensor_noise": noise, **verdict}
            a = verdict["agent"]
            print(f"{suite:>10s} {Path(folder).name}: IQM RMS θ {a['rms_theta']['iqm']:.4f}, "
                  f"{verdict['ratio_to_full_state']:.2f}× the full-state agent's, "
                  f"{verdict['ratio_to_law']:.2f}× {law_label}'s; failures "
                  f"{a['failure_rate']['failures']}/{a['failure_rate']['n']} against "
                  f"{verdict['full_state']['failure_rate']['failures']}/"
                  f"{verdict['full_state']['failure_rate']['n']}", flush=True)
    end_results(doc, out, t0, metadata, args.overwrite)
    return 0


if __name__ == "__main__":
    code, rc = run_reporting("sensor_targets.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
