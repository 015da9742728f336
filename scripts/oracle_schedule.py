"""The oracle schedule: the best (k_n2, C_y2) of each scenario at the best passive NES's
placement, found knowing the scenario's gust and turbulence — the upper bound of every
schedule at that placement (the scheduled NES told the speed, or given gust preview).

Run (after the scheduled NES's experiments, whose choices seed each scenario's search, so
that the oracle is never worse than any of them, and are checked against it)::

    python scripts/oracle_schedule.py --out results/oracle-schedule.json \\
        --experiments runs/sac-design-scheduled-seeds0-4 \\
                      runs/sac-design-scheduled-preview-seeds0-4

About 4 minutes on 2 quiet cores for test-large and stress (differential evolution per
scenario, 20 designs × 26 generations, each generation one batch of the compiled kernel).
The file holds each suite's oracle row on the scale of the report over seeds (interquartile
mean with stratified bootstrap intervals, the failure rate, the probability of improving on
the best passive NES), each scenario's design, and how often a learned schedule beat it
(must be 0); ``python scripts/results_tables.py`` renders it beside the experiments.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from results_file import begin_results, end_results

from baselines import resolve_policy
from baselines.search import oracle_schedule
from nes_env.cli.parsing import run_reporting
from nes_env.evaluation.evaluate import evaluate, evaluation_of
from nes_env.evaluation.metrics import failure_rate
from nes_env.evaluation.rollouts import passive_rollouts
from nes_env.evaluation.statistics import improvement_probability, iqm_interval
from nes_env.evaluation.suites import load_suite
from nes_env.files import check_output
from nes_env.params import ParameterError
from training.aggregate import AGGREGATE_SUITES, score_matrices
from training.report import baseline_evaluation
from training.seeds import load_experiment, seed_dir

BEST_PASSIVE = "optimized-passive"  # the placement, and what the schedules are judged against
LABEL = "oracle schedule (k_n2, C_y2 best for each scenario)"
KNOWS = "the scenario's gust and turbulence before it starts (an oracle)"


def checked_experiment(folder) -> list[int]:
    """The seeds of a design experiment folder (one clear line if it is not one)."""
    loaded = load_experiment(Path(folder))
    if loaded is None:
        raise ParameterError("experiments", folder, "an experiment folder of train.py "
                             "--seeds (experiment.json missing)")
    cfg, seeds, _ = loaded
    if cfg.env != "design":
        raise ParameterError("experiments", folder, "an experiment of the design task "
                             "(train.py --env design)")
    return seeds


def learned_schedules(experiments, suite: str) -> dict[str, list]:
    """{experiment name: [(seed, its Evaluation on the suite (with rollouts))]} — evaluated
    as the report over seeds evaluates them."""
    out = {}
    for folder in experiments:
        seeds = checked_experiment(folder)
        out[Path(folder).name] = [
            (seed, evaluate(resolve_policy(seed_dir(Path(folder), seed)), suite,
                            keep_rollouts=True)) for seed in seeds]
    return out


def suite_oracle(suite: str, experiments) -> dict:
    scenarios, version = load_suite(suite)
    best = baseline_evaluation(BEST_PASSIVE, suite)
    placement = resolve_policy(BEST_PASSIVE).policy
    learned = learned_schedules(experiments, suite)
    starts = [[ev.rollouts[i].system.nes for runs in learned.values() for _, ev in runs]
              for i in range(len(scenarios))]
    t0 = time.perf_counter()
    designs = oracle_schedule(scenarios, placement, starts=starts)
    rollouts = passive_rollouts(designs, scenarios)
    oracle = evaluation_of(rollouts, "oracle-schedule", suite, version, kind="passive")
    names = [sc.name for sc in scenarios]
    mine, theirs = score_matrices([oracle], names), score_matrices([best], names)
    fails = mine["failed"]
    # (seed, scenario) pairs where a learned schedule scored more than the oracle
    beaten = {name: int(sum(e.metrics["return"] > o.metrics["return"] + 1e-9
                            for _, ev in runs for e, o in zip(ev.episodes, oracle.episodes,
                                                              strict=True)))
              for name, runs in learned.items()}
    return {
        "suite_version": version, "episodes": len(scenarios),
        "search_seconds": round(time.perf_counter() - t0, 1),
        "oracle": {"rms_theta": iqm_interval(mine["rms_theta"]),
                   "return": iqm_interval(mine["return"]),
                   "failure_rate": {**failure_rate(int(fails.sum()), fails.size),
                                    "interval": "Clopper-Pearson"},
                   "improves_rms_theta": improvement_probability(mine["rms_theta"],
                                                                 theirs["rms_theta"], True),
                   "improves_return": improvement_probability(mine["return"],
                                                              theirs["return"], False)},
        "beaten_by_learned": beaten,
        "designs": [{"scenario": sc.name, "k_n2": d.k_n2, "C_y2": d.C_y2,
                     "return": r.total_reward}
                    for sc, d, r in zip(scenarios, designs, rollouts, strict=True)],
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="the results file (JSON)")
    p.add_argument("--experiments", nargs="*", default=[],
                   help="train.py --env design --seeds experiment folders")
    p.add_argument("--suites", default=",".join(AGGREGATE_SUITES))
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args()
    out = check_output(args.out, overwrite=args.overwrite, name="out", suffix=".json")
    suites = [s for s in args.suites.split(",") if s]
    for suite in suites:  # bad input: one line, before any search
        load_suite(suite)
    for folder in args.experiments:
        checked_experiment(folder)
    head, t0, metadata = begin_results("oracle_schedule.py", out)
    doc = {**head, "label": LABEL, "knows": KNOWS,
           "placement": BEST_PASSIVE, "suites": {}}
    for suite in suites:
        doc["suites"][suite] = suite_oracle(suite, args.experiments)
        s = doc["suites"][suite]
        print(f"{suite}: IQM RMS θ {s['oracle']['rms_theta']['iqm']:.4f}, IQM return "
              f"{s['oracle']['return']['iqm']:.3f}, failures "
              f"{s['oracle']['failure_rate']['failures']}/{s['episodes']}, beaten by a "
              f"learned schedule: {s['beaten_by_learned']} ({s['search_seconds']} s)",
              flush=True)
    end_results(doc, out, t0, metadata, args.overwrite)
    return 0 if not any(v for s in doc["suites"].values()
                        for v in s["beaten_by_learned"].values()) else 1


if __name__ == "__main__":
    code, rc = run_reporting("oracle_schedule.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
