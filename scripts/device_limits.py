"""How good could the device be? Model-predictive control and the per-episode optimum beside
every policy, with the fraction of the achievable improvement each one captures.

Run::

    python scripts/device_limits.py --out results/device-limits.json [--suites test,stress]
        [--experiments runs/ppo-semi-active-seeds0-4]

For each suite it flies the best passive NES, the classical laws (switched stiffness,
groundhook, clipped-optimal control from the full state, from the sensors, and from the
sensors with noise 0.01 and a step of delay), model-predictive control with a perfect
model (``baselines.mpc``, causal) and each seed of the given ``train.py --seeds``
experiments, then the clairvoyant per-episode optimum (``baselines.oracle``) started from
every one of their command sequences — so no policy flown here can beat it, and the
script exits 1 if one does on any scenario. Per
policy: IQM RMS θ and return with stratified bootstrap intervals, the failure rate
(Clopper–Pearson), P(better than the best passive NES) and the share of the achievable
improvement it captures, (J_policy − J_passive) / (J_oracle − J_passive), on the suite's
mean return and on its IQM RMS θ; and each run's scores per scenario (``episodes``), which
``near_mpc.py --mpc-from`` reuses instead of flying the MPC again. ``python
scripts/results_tables.py write`` renders the file where a page has ``<!--
results-limits NAME SUITE -->``. About 20 minutes on 2 quiet
cores for test and stress (the MPC's 128 candidates × 30 steps per control step dominate).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from knows import BEST_PASSIVE, KNOWS, NOISY_LABEL
from results_file import begin_results, end_results

from baselines import resolve_policy
from baselines.clipped_optimal import ClippedOptimal
from baselines.mpc import MPCController, mpc_placement
from baselines.oracle import captured, episode_optimum
from nes_env.cli.parsing import run_reporting
from nes_env.evaluation.evaluate import evaluate, evaluation_of
from nes_env.evaluation.metrics import failure_rate
from nes_env.evaluation.statistics import improvement_probability, iqm_interval
from nes_env.evaluation.suites import load_suite
from nes_env.files import check_output
from nes_env.params import ParameterError
from training.aggregate import score_matrices
from training.seeds import load_experiment, seed_dir

LAWS = ("switched-stiffness", "groundhook", "clipped-optimal", "clipped-optimal-sensors")
# the sensor law again with noisy, late measurements: sensor noise σ 0.01, one step of delay
NOISY = {"sensor_noise": 0.01, "observation_delay": 1}


def noisy_sensor_law() -> ClippedOptimal:
    """Clipped-optimal control from the sensors, its filter's gains and its prediction over
    the delay made for noise σ 0.01 and one step of delay (:data:`NOISY`)."""
    return ClippedOptimal({**mpc_placement(), "observation": "sensors", **NOISY},
                          name=NOISY_LABEL)


def experiment_seeds(folder) -> list[int]:
    loaded = load_experiment(Path(folder))
    if loaded is None:
        raise ParameterError("experiments", folder, "an experiment folder of train.py "
                             "--seeds (experiment.json missing)")
    cfg, seeds, _ = loaded
    if cfg.env != "semi-active":
        raise ParameterError("experiments", folder, "an experiment of the semi-active task")
    return seeds


def _row(label: str, knows: str, evals: list, names: list[str], passive: dict,
         oracle: dict) -> dict:
    m = score_matrices(evals, names)
    fails = m["failed"]
    mean_return = float(m["return"].mean())
    row = {"label": label, "knows": knows, "runs": len(evals),
           "rms_theta": iqm_interval(m["rms_theta"]), "return": iqm_interval(m["return"]),
           "mean_return": mean_return,
           "failure_rate": {**failure_rate(int(fails.sum()), fails.size),
                            "interval": "Clopper-Pearson"},
           "improves_rms_theta": improvement_probability(m["rms_theta"],
                                                         passive["rms_theta"], True),
           "improves_return": improvement_probability(m["return"], passive["return"], False)}
    row["captured_return"] = captured(mean_return, float(passive["return"].mean()),
                                      float(oracle["return"].mean()))
    # on RMS θ the oracle's is the smallest: the same share with the signs turned
    iqm = row["rms_theta"]["iqm"]
    row["captured_rms_theta"] = captured(-iqm, -iqm_interval(passive["rms_theta"])["iqm"],
                                         -iqm_interval(oracle["rms_theta"])["iqm"])
    # per run (seed), per scenario: what near_mpc.py --mpc-from reads back
    row["episodes"] = {"rms_theta": m["rms_theta"].tolist(), "return": m["return"].tolist(),
                       "failed": m["failed"].astype(bool).tolist()}
    return row


def suite_limits(suite: str, experiments: list[str]) -> dict:
    scenarios, version = load_suite(suite)
    names = [sc.name for sc in scenarios]
    flown: dict[str, list] = {}  # label → evaluations (one per seed), with rollouts
    t0 = time.perf_counter()
    flown[BEST_PASSIVE] = [evaluate(resolve_policy(BEST_PASSIVE), suite, keep_rollouts=True)]
    for law in LAWS:
        flown[law] = [evaluate(resolve_policy(law), suite, keep_rollouts=True)]
    # the law knows its sensors' noise and delay (its filter's gains, its prediction over
    # the delay); the evaluation applies them (noise is a condition of the flight)
    flown[NOISY_LABEL] = [evaluate(noisy_sensor_law(), suite, env_kwargs=NOISY,
                                   keep_rollouts=True)]
    t_mpc = time.perf_counter()
    mpc = MPCController()
    flown["mpc"] = [evaluate(mpc, suite, keep_rollouts=True)]
    t_mpc = time.perf_counter() - t_mpc
    for folder in experiments:
        flown[Path(folder).name] = [
            evaluate(resolve_policy(seed_dir(Path(folder), s)), suite, keep_rollouts=True)
            for s in experiment_seeds(folder)]
    # every flown policy's commands start the oracle (a passive NES: its held settings)
    starts = {f"{label}-{k}": [r.actions for r in ev.rollouts]
              for label, evs in flown.items() if label != BEST_PASSIVE
              for k, ev in enumerate(evs)}
    t_oracle = time.perf_counter()
    optima = episode_optimum(scenarios, starts, env_kwargs=mpc.env_kwargs)
    t_oracle = time.perf_counter() - t_oracle
    oracle = evaluation_of([o.rollout for o in optima], "oracle", suite, version,
                           kind="semi-active")
    passive_m = score_matrices(flown[BEST_PASSIVE], names)
    oracle_m = score_matrices([oracle], names)
    rows = [_row(label, KNOWS.get(label, "what its run's env observes (a learned agent), "
                                         "seeds as runs"), evs, names, passive_m, oracle_m)
            for label, evs in flown.items()]
    rows.append(_row("oracle", KNOWS["oracle"], [oracle], names, passive_m, oracle_m))
    beaten = {label: int(sum(e.metrics["return"] > o.total_reward + 1e-9
                             for ev in evs for e, o in zip(ev.episodes, optima, strict=True)))
              for label, evs in flown.items()}
    return {"suite_version": version, "episodes": len(scenarios),
            "mpc_seconds": round(t_mpc, 1), "oracle_seconds": round(t_oracle, 1),
            "seconds": round(time.perf_counter() - t0, 1), "rows": rows,
            "beaten_by": beaten,
            "scenarios": [{"scenario": o.scenario.name, "oracle_return": o.total_reward,
                           "oracle_start": o.start,
                           "mpc_return": e.metrics["return"],
                           "passive_return": p.metrics["return"]}
                          for o, e, p in zip(optima, flown["mpc"][0].episodes,
                                             flown[BEST_PASSIVE][0].episodes, strict=True)]}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="the results file (JSON)")
    p.add_argument("--suites", default="test,stress")
    p.add_argument("--experiments", nargs="*", default=[],
                   help="train.py --seeds experiment folders of the semi-active task")
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args()
    out = check_output(args.out, overwrite=args.overwrite, name="out", suffix=".json")
    suites = [s for s in args.suites.split(",") if s]
    for suite in suites:  # bad input: one line, before any flight
        load_suite(suite)
    for folder in args.experiments:
        experiment_seeds(folder)
    head, t0, metadata = begin_results("device_limits.py", out)
    doc = {**head, "suites": {}}
    for suite in suites:
        s = doc["suites"][suite] = suite_limits(suite, args.experiments)
        for row in s["rows"]:
            print(f"{suite} {row['label']:>28s}: IQM RMS θ {row['rms_theta']['iqm']:.4f}, "
                  f"mean return {row['mean_return']:9.3f}, failures "
                  f"{row['failure_rate']['failures']}/{row['failure_rate']['n']}, captured "
                  f"{row['captured_return']}", flush=True)
        print(f"{suite}: MPC {s['mpc_seconds']} s, oracle {s['oracle_seconds']} s; beaten "
              f"by: {s['beaten_by']}", flush=True)
    end_results(doc, out, t0, metadata, args.overwrite)
    return 0 if not any(v for s in doc["suites"].values() for v in s["beaten_by"].values()) \
        else 1


if __name__ == "__main__":
    code, rc = run_reporting("device_limits.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
