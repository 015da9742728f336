"""How near model-predictive control does a learned policy come, scenario by scenario?

Run::

    python scripts/near_mpc.py --out results/near-mpc.json [--suite test]
        --experiments runs/ppo-semi-active-mpc-imitation-seeds0-2 [runs/...]

Flies model-predictive control with a perfect model (``baselines.mpc``, its default
settings: the yardstick of the device), the strongest classical law (clipped-optimal control
from the full state), the best passive NES and every seed of the given ``train.py --seeds``
experiments (or of a single ``train.py`` run folder) on each scenario of the suite, and
compares each one's RMS θ (final quarter of
the episode) with the MPC's on the same scenario: the ratio, how many scenarios are within
2× of it, the median and the worst ratio, per seed. ``--mpc-from
results/device-limits-large.json`` takes the MPC's scores from a ``device_limits.py`` run
of the same suite instead of flying it again (half an hour of MPC on ``test-large``).
``--rows-from results/near-mpc-large.json`` sets the learned rows of an earlier run of this
script (same suite and version, same MPC scores) beside the new ones without flying them
again (their MPC is then this run's, unless ``--mpc-from`` is given); ``--keep-rows NAME
...`` keeps only those experiments of them. With more than one
experiment, each is summarised over its seeds × scenarios (IQM RMS θ with its stratified
bootstrap interval) and set against the ``--reference`` experiment (default: the first
``--rows-from`` file's, else the first named; P(lower RMS θ), rliable's probability of
improvement, with its interval): what one ingredient of a recipe bought. ``--rounds
3,6,10`` flies each seed's student after those imitation rounds (``seedN/imitation/
round<K>.zip``, saved by every taught run) instead of its best model, each round an
experiment of its own (``EXPERIMENT@roundK``): how much each DAgger round bought, from one
run (a run of R rounds is every shorter one's prefix, bit for bit). ``--mpc-seeds 1,2,3``
flies the MPC again with those sampling seeds (its plans are random draws: 128 candidates a
step), each against the yardstick's seed 0 as a learned row is, together an experiment
(``mpc-reseeded``): how near the yardstick comes to itself, the noise floor of the 2× bar;
with re-seeded rows, flown or read back by ``--rows-from``, the file also sets every seed
against the median of the MPC's seeds (``reseeded``). ``--mpc-samples 256`` flies the MPC
with that many candidates a step instead (seed 0), an experiment of its own
(``mpc-samples256``): how much better a teacher that plans twice as wide is, beside the
yardstick's own spread over its seeds. ``--mpc-objective pitch_weight=30`` flies the MPC
scoring its plans by the reward with those weights (``MPCController(objective=...)``; the
env keeps the task's reward), an experiment of its own (``mpc-pitch30``; given again, one
more each): a planner aimed at the residual pitch rather than the task's return;
``prediction_substeps=5`` among them predicts with 5 RK4 steps a control interval
(``mpc-pitch30-rk5``: a cheaper teacher's labels). Wider
and aimed planners are each set against the yardstick and every flown seed against them
(``wider``). With experiments, the file also counts each seed's scenarios within 2× per
quartile of the yardstick's RMS θ (``by_amplitude``): where the bar is missed.
Each flown row of a semi-active policy also records, per scenario, how long the device's
self-powered store was empty (the share of the steps flown, and the longest spell): when it
is, the device cannot stiffen until it harvests again.
``python scripts/results_tables.py write`` renders the file where a page has ``<!--
results-near-mpc NAME SUITE -->``. About
15 minutes on 2 quiet cores for the 24 test episodes (the MPC dominates).
"""

from __future__ import annotations

import argparse
import inspect
import itertools
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import nes_env  # noqa: F401  (first: the matrix kernels of an AVX2 machine)

# isort: split
import numpy as np
from device_limits import KNOWS, experiment_seeds
from results_file import begin_results, end_results
from scipy.stats import trim_mean

from baselines import resolve_policy
from baselines.mpc import OBJECTIVE_KEYS, MPCController, held_grid
from nes_env.cli.parsing import run_reporting
from nes_env.evaluation.evaluate import evaluate
from nes_env.evaluation.statistics import improvement_probability, iqm_interval
from nes_env.evaluation.suites import load_suite
from nes_env.files import check_output
from nes_env.params import ParameterError
from nes_env.sb3.models import RUN_CONFIG, RunFolderError
from nes_env.tasks.config import EnvConfig
from training.config import RunConfig
from training.seeds import load_experiment, seed_dir

WITHIN = 2.0  # the bar: RMS θ at most this multiple of the MPC's on the same scenario
REFERENCES = ("optimized-passive", "clipped-optimal")
SCORES = ("rms_theta", "return", "failed")  # what a row is judged by, scenario by scenario
KEPT = ("steps", "store_empty", "empty_spell")  # what else a row records per scenario
PREDICTION = "prediction_substeps"  # the planner keyword --mpc-objective takes beside weights
RESEEDED = "mpc-reseeded"  # the MPC flown with other sampling seeds (--mpc-seeds)
WIDER = "mpc-samples"  # mpc-samples<N>: the MPC planning with N candidates (--mpc-samples)
# the yardstick's candidates a step: MPCController's default
YARDSTICK_SAMPLES = inspect.signature(MPCController).parameters["samples"].default


def empty_store(store: np.ndarray) -> tuple[float, int]:
    """(share of the steps flown, longest run of consecutive steps) with the self-powered
    device's store empty [J/m, one value per step]: it cannot stiffen then, only soften
    and set its damping, until it harvests again."""
    empty = np.asarray(store) <= 0.0
    if not empty.any():
        return 0.0, 0
    edges = np.diff(np.concatenate([[0], empty.astype(np.int8), [0]]))
    runs = np.nonzero(edges == -1)[0] - np.nonzero(edges == 1)[0]
    return float(empty.mean()), int(runs.max())


def _metrics(ev) -> dict:
    """Per scenario: RMS θ, return, whether the wing was lost, and the control steps flown
    (a lost wing's: when it was lost); with the flights kept (``keep_rollouts``), how long
    the device's store was empty (:func:`empty_store`)."""
    m = {"rms_theta": [e.metrics["rms_theta"] for e in ev.episodes],
         "return": [e.metrics["return"] for e in ev.episodes],
         "failed": [e.outcome == "diverged" for e in ev.episodes],
         "steps": [int(e.steps) for e in ev.episodes]}
    if getattr(ev, "rollouts", None) is not None and ev.kind != "passive":  # (no store)
        spells = [empty_store(r.info("energy_store")[1:]) for r in ev.rollouts]
        m["store_empty"] = [share for share, _ in spells]
        m["empty_spell"] = [longest for _, longest in spells]
    return m


def mpc_from(path: Path, suite: str, version: str) -> dict:
    """The MPC's scores per scenario from a ``device_limits.py`` results file: the same
    controller (its default settings) on the same suite version, flown once for both."""
    try:
        doc = json.loads(Path(path).read_text())
        row = next(r for r in doc["suites"][suite]["rows"] if r["label"] == "mpc")
        if doc["suites"][suite]["suite_version"] != version:
            raise KeyError("suite_version")
        episodes = row["episodes"]
        return {key: episodes[key][0] for key in SCORES}
    except (OSError, ValueError, KeyError, StopIteration, TypeError):
        raise ParameterError("mpc_from", str(path), f"a device_limits.py results file with "
                             f"the MPC's per-scenario scores on {suite} version "
                             f"{version}") from None


def rows_from(path: Path, suite: str, version: str) -> tuple[dict, list[dict]]:
    """(the MPC's scores, the learned rows) of an earlier near_mpc.py file of this suite."""
    try:
        doc = json.loads(Path(path).read_text())
        if doc["suite"] != suite or doc["suite_version"] != version:
            raise KeyError("suite")
        mpc = next(r for r in doc["rows"] if r["label"] == "mpc")
        return ({key: mpc[key] for key in (*SCORES, *KEPT)  # (in files written since
                 if key in mpc},                           # they are kept)
                [r for r in doc["rows"] if "experiment" in r])
    except (OSError, ValueError, KeyError, StopIteration, TypeError):
        raise ParameterError("rows_from", str(path), f"a near_mpc.py results file of {suite} "
                             f"version {version}") from None


def kept_rows(earlier: list[tuple[dict, list[dict]]], keep: list[str] | None
              ) -> list[tuple[dict, list[dict]]]:
    """The ``--rows-from`` files' (MPC scores, learned rows), of the experiments ``keep``
    only (``--keep-rows``; None: all); an experiment in two files is refused (its seeds
    would count twice)."""
    names = [e for _, learned in earlier for e in _experiments(learned)]
    if len(set(names)) != len(names) and keep is None:
        twice = next(e for e in names if names.count(e) > 1)
        raise ParameterError("rows_from", twice, "files without an experiment in common "
                             "(--keep-rows picks)")
    if keep is None:
        return earlier
    for name in keep:
        if name not in names:
            raise ParameterError("keep_rows", name, "an experiment of the --rows-from files: "
                                 + (", ".join(dict.fromkeys(names)) or "none given"))
    out, seen = [], set()
    for mpc, learned in earlier:  # each kept experiment from the first file that has it
        rows = [r for r in learned if r["experiment"] in set(keep) - seen]
        seen |= {r["experiment"] for r in rows}
        out.append((mpc, rows))
    return out


def _experiments(rows: list[dict]) -> dict[str, list[dict]]:
    """The rows of each experiment (its seeds), in the order they come."""
    groups: dict[str, list[dict]] = {}
    for row in rows:
        if "experiment" in row:
            groups.setdefault(row["experiment"], []).append(row)
    return groups


def experiment_scores(rows: list[dict], key: str = "rms_theta") -> dict[str, np.ndarray]:
    """Each experiment's RMS θ (or another per-scenario score, ``key``), (seeds, scenarios)."""
    return {name: np.array([r[key] for r in seeds])
            for name, seeds in _experiments(rows).items()}


def return_improvement(rows: list[dict], name: str, reference: str) -> dict:
    """P(a seed of experiment ``name`` scores a higher return than one of ``reference`` on
    a scenario), with its bootstrap interval: the task's own objective beside the RMS θ
    the summaries compare."""
    returns = experiment_scores(rows, "return")
    return improvement_probability(returns[name], returns[reference], lower_is_better=False)


def experiment_summaries(rows: list[dict], reference: str | None = None) -> list[dict]:
    """Each experiment over its seeds × scenarios, the reference first (default: the first
    experiment), every other one set against it."""
    groups = _experiments(rows)
    if len(groups) < 2:
        return []
    reference = reference or next(iter(groups))
    scores = experiment_scores(rows)
    out = []
    for name in [reference, *(g for g in groups if g != reference)]:
        seeds = groups[name]
        entry = {"experiment": name, "seeds": [r["seed"] for r in seeds],
                 "within": [r["within"] for r in seeds], "n": seeds[0]["n"],
                 "failures": sum(r["failures"] for r in seeds),
                 "rms_theta": iqm_interval(scores[name])}
        if "round" in seeds[0]:  # a round's students: what the teaching had cost by then
            entry.update(round=seeds[0]["round"], pairs=seeds[0]["pairs"],
                         teaching_seconds=[r["teaching_seconds"] for r in seeds])
        if name != reference:
            entry["vs_first"] = {"experiment": reference, **improvement_probability(
                scores[name], scores[reference])}
        out.append(entry)
    return out


def speed_bands(speeds) -> list[tuple[float, float]]:
    """Bands of 1 m/s over the scenarios' speeds [m/s], each holding at least one (the last
    closed above)."""
    edges = np.arange(np.floor(min(speeds)), np.ceil(max(speeds)) + 1.0)
    if len(edges) < 2:
        edges = np.array([edges[0], edges[0] + 1.0])
    bands = [(float(lo), float(hi)) for lo, hi in itertools.pairwise(edges)]
    return [(lo, hi) for lo, hi in bands if any(_in(u, lo, hi, bands) for u in speeds)]


def _in(u: float, lo: float, hi: float, bands) -> bool:
    return lo <= u < hi or (hi == bands[-1][1] and u == hi)


def speed_summary(rows: list[dict], speeds, summaries: list[dict]) -> dict | None:
    """Each experiment along the speeds: per band of 1 m/s, the IQM RMS θ over its seeds ×
    the band's scenarios and P(lower RMS θ than the reference) there (an ingredient may
    help at one end of the envelope and cost at the other). ``summaries``: the rows'
    :func:`experiment_summaries`, the reference first. None with fewer than two
    experiments."""
    if not summaries:
        return None
    bands = speed_bands(speeds)
    masks = [np.array([_in(u, lo, hi, bands) for u in speeds]) for lo, hi in bands]
    scores = experiment_scores(rows)
    first = summaries[0]["experiment"]
    out = []
    for e in summaries:
        name = e["experiment"]
        out.append({"experiment": name,
                    "iqm": [float(trim_mean(scores[name][:, m].ravel(), 0.25)) for m in masks],
                    "vs_first": None if name == first else [
                        improvement_probability(scores[name][:, m], scores[first][:, m])
                        for m in masks]})
    return {"reference": first, "bands": [list(b) for b in bands],
            "scenarios": [int(m.sum()) for m in masks], "experiments": out}


def reseeded_summary(rows: list[dict], scenarios: list[str]) -> dict | None:
    """How far the yardstick is from itself (``--mpc-seeds``), and each flown seed against
    the MPC's median over its sampling seeds rather than its seed 0 alone: per seed, the
    scenarios within 2× of that median (a re-seeded MPC's row against the median of the
    *other* seeds), the worst ratio and its scenario; and the scenarios on which the MPC's
    seeds are more than 2× apart (max / min). None without re-seeded rows."""
    mpc = [r for r in rows if r["label"] == "mpc"]
    again = [r for r in rows if r.get("experiment") == RESEEDED]
    if not again:
        return None
    M = np.array([r["rms_theta"] for r in mpc + again])  # (MPC seeds, scenarios)
    M = np.maximum(M, 1e-12)
    spread = M.max(axis=0) / M.min(axis=0)
    own = {id(row): 1 + i for i, row in enumerate(again)}  # a re-seeded row's line of M
    groups: dict[str, list] = {}
    for row in rows:
        if "experiment" not in row:
            continue
        others = np.delete(M, own[id(row)], axis=0) if id(row) in own else M
        median = np.median(others, axis=0)
        ratio = np.asarray(row["rms_theta"]) / median
        worst = int(np.argmax(ratio))
        groups.setdefault(row["experiment"], []).append(
            {"seed": row["seed"], "within_seed0": row["within"],
             "within_median": int(np.sum(ratio <= WITHIN)),
             "worst_ratio": float(ratio[worst]), "worst": scenarios[worst]})
    return {"mpc_seeds": [0, *(r["seed"] for r in again)],
            "spread_over_2": int(np.sum(spread > WITHIN)),
            "worst_spread": float(spread.max()), "worst_spread_at": scenarios[
                int(np.argmax(spread))],
            "experiments": [{"experiment": name, "seeds": seeds}
                            for name, seeds in groups.items()]}


def _aimed(row: dict) -> bool:
    """A row of an ``--mpc-objective`` planner (reweighed, or predicting more coarsely)."""
    return "objective" in row or PREDICTION in row


def wider_summary(rows: list[dict], scenarios: list[str]) -> dict | None:
    """How much lower a wider planner (``--mpc-samples``) or an aimed one
    (``--mpc-objective``) holds pitch than the yardstick, and every flown seed against it:
    per planner, its candidates a step and objective (None: the task's return), its IQM RMS
    θ and failures beside the yardstick's, the scenarios where the yardstick is more than
    2× above it, and per seed of each experiment the scenarios within 2× of it (beside
    those within 2× of the yardstick). None without such rows."""
    mpc = next(r for r in rows if r["label"] == "mpc")
    wider = [r for r in rows if str(r.get("experiment", "")).startswith(WIDER) or _aimed(r)]
    if not wider:
        return None
    planners = []
    for w in wider:
        floor = np.maximum(np.asarray(w["rms_theta"]), 1e-12)
        groups = {name: [{"seed": r["seed"], "within_yardstick": r["within"],
                          "within_wider": int(np.sum(np.asarray(r["rms_theta"]) / floor
                                                     <= WITHIN))} for r in seeds]
                  for name, seeds in _experiments(rows).items() if name != w["experiment"]}
        planners.append({"experiment": w["experiment"],
                         "samples": (YARDSTICK_SAMPLES if _aimed(w) else
                                     int(w["experiment"].removeprefix(WIDER))),
                         "objective": w.get("objective"),
                         **({PREDICTION: w[PREDICTION]} if PREDICTION in w else {}),
                         "rms_theta_iqm": w["rms_theta_iqm"], "failures": w["failures"],
                         "yardstick_over_2": int(np.sum(np.asarray(mpc["rms_theta"]) / floor
                                                        > WITHIN)),
                         "experiments": [{"experiment": name, "seeds": seeds}
                                         for name, seeds in groups.items()]})
    return {"yardstick_samples": YARDSTICK_SAMPLES, "yardstick_iqm": mpc["rms_theta_iqm"],
            "yardstick_failures": mpc["failures"], "n": len(scenarios), "planners": planners}


def amplitude_summary(rows: list[dict]) -> dict | None:
    """Where the 2× bar is missed: the scenarios in quartiles of the yardstick's own RMS θ
    (its quiet flights, where a ratio of two small numbers is most easily above 2, first),
    and per seed of each experiment (re-seeded and wider MPCs included) the scenarios within
    2× of the yardstick in each. None without experiments."""
    groups = _experiments(rows)
    if not groups:
        return None
    mpc = np.asarray(next(r for r in rows if r["label"] == "mpc")["rms_theta"])
    edges = np.quantile(mpc, [0.25, 0.5, 0.75])
    quartile = np.searchsorted(edges, mpc, side="left")  # 0 … 3, each closed above
    masks = [quartile == q for q in range(4)]
    return {"edges": edges.tolist(), "scenarios": [int(m.sum()) for m in masks],
            "experiments": [{"experiment": name, "seeds": [r["seed"] for r in seeds],
                             "within": [[int(np.sum(np.asarray(r["ratio"])[m] <= WITHIN))
                                         for m in masks] for r in seeds]}
                            for name, seeds in groups.items()]}


def summary(label: str, knows: str, m: dict, mpc: dict) -> dict:
    """One flown policy (one seed, one law) against the MPC, scenario by scenario."""
    ratio = np.asarray(m["rms_theta"]) / np.maximum(np.asarray(mpc["rms_theta"]), 1e-12)
    worst = int(np.argmax(ratio))
    return {"label": label, "knows": knows, **m, "ratio": ratio.tolist(),
            "within": int(np.sum(ratio <= WITHIN)), "n": len(ratio),
            "median_ratio": float(np.median(ratio)), "worst_ratio": float(ratio[worst]),
            "worst_index": worst, "failures": int(np.sum(m["failed"])),
            "rms_theta_iqm": float(trim_mean(m["rms_theta"], 0.25))}  # IQM, as rliable's


def distinct_integers(name: str, text: str, low: int, high: int) -> list[int]:
    """Distinct comma-separated integers in [low, high], or one line naming ``name``."""
    try:
        values = [int(part) for part in text.split(",")]
    except ValueError:
        values = []
    if not values or len(set(values)) != len(values) or not all(
            low <= v <= high for v in values):
        raise ParameterError(name, text, f"distinct comma-separated integers in "
                             f"[{low}, {high}]")
    return values


def parse_seeds(text: str | None) -> list[int]:
    """``--mpc-seeds``: distinct sampling seeds in [1, 999] (0 is the yardstick's own)."""
    return [] if text is None else distinct_integers("mpc_seeds", text, 1, 999)


def parse_samples(text: str | None) -> list[int]:
    """``--mpc-samples``: distinct candidate counts other than the yardstick's, each at least
    the held corners and centre of the action box, the last plan and one random draw."""
    low = len(held_grid(2)) + 2
    counts = [] if text is None else distinct_integers("mpc_samples", text, low, 4096)
    if YARDSTICK_SAMPLES in counts:
        raise ParameterError("mpc_samples", text, f"candidate counts other than the "
                             f"yardstick's {YARDSTICK_SAMPLES} (it is flown as the MPC row)")
    return counts


def parse_objective(text: str | None) -> dict | None:
    """``--mpc-objective``: comma-separated KEY=VALUE reward weights, and optionally the
    planner's ``prediction_substeps`` (checked by the controller, before any flight); None
    when not given."""
    if text is None:
        return None
    valid = ("comma-separated KEY=VALUE reward weights of " + ", ".join(OBJECTIVE_KEYS)
             + " and optionally prediction_substeps, e.g. pitch_weight=30")
    out = {}
    try:
        for part in text.split(","):
            key, _, value = part.partition("=")
            key = key.strip()
            number = float(value)
            if key == PREDICTION:
                if not number.is_integer():
                    raise ValueError(value)
                number = int(number)
            out[key] = number
        aimed_mpc(out)  # the controller's own checks (keys and ranges)
    except ValueError:
        raise ParameterError("mpc_objective", text, valid) from None
    return out


def aimed_mpc(objective: dict) -> MPCController:
    """The MPC of an ``--mpc-objective``: its reward weights (None: the task's return) and
    its ``prediction_substeps`` where given (seed 0)."""
    weights = {k: v for k, v in objective.items() if k != PREDICTION}
    return MPCController(objective=weights or None,
                         prediction_substeps=objective.get(PREDICTION))


def parse_objectives(texts: list[str] | None) -> list[dict]:
    """Every ``--mpc-objective`` (:func:`parse_objective`), their experiments distinct."""
    objectives = [parse_objective(t) for t in texts or []]
    names = [aimed_mpc(o).__name__ for o in objectives]  # each experiment: its planner's name
    if len(set(names)) != len(names) or "mpc" in names:
        raise ParameterError("mpc_objective", ", ".join(texts), "distinct objectives, "
                             "none the yardstick's")
    return objectives


def mpc_variants(seeds: list[int], samples: list[int], objectives: list[dict] = ()
                 ) -> list[tuple[str, int, MPCController]]:
    """(experiment, seed, controller) of every flight of the MPC other than the yardstick:
    re-seeded (``--mpc-seeds``: one experiment), wider (``--mpc-samples``) and aimed
    (``--mpc-objective``: one each), built before any flight."""
    return [*((RESEEDED, s, MPCController(seed=s)) for s in seeds),
            *((f"{WIDER}{n}", 0, MPCController(samples=n)) for n in samples),
            *((c.__name__, 0, c) for c in map(aimed_mpc, objectives))]


def parse_rounds(text: str | None) -> list[int] | None:
    """``--rounds``: distinct imitation rounds in [0, 49] (the imitation's largest count)."""
    return None if text is None else distinct_integers("rounds", text, 0, 49)


def experiment_name(folder, r: int | None) -> str:
    """An experiment's name in the rows: its folder's, with ``@round<r>`` for a round."""
    return Path(folder).name if r is None else f"{Path(folder).name}@round{r}"


def seed_runs(folder) -> dict[int, Path]:
    """The run folder of each seed of ``folder``: a ``train.py --seeds`` experiment's, or a
    single ``train.py`` run's own (an experiment of one seed: its configuration's)."""
    folder = Path(folder)
    if (folder / RUN_CONFIG).is_file() and load_experiment(folder) is None:
        try:
            cfg = RunConfig.read(folder)
        except RunFolderError as err:
            raise ParameterError("experiments", str(folder), f"a train.py run folder with a "
                                 f"readable config.json ({err.why})") from None
        if cfg.env != "semi-active":
            raise ParameterError("experiments", str(folder), "a run of the semi-active task")
        return {cfg.seed: folder}
    return {s: seed_dir(folder, s) for s in experiment_seeds(folder)}


def planned_flights(seeds: dict, rounds: list[int] | None) -> list[tuple]:
    """(experiment name, seed, policy, what its teaching had done by then) of every learned
    flight, each checked to exist: a seed's run folder ({}), or with ``rounds`` its student
    after each round and that round's row of its ``imitation.csv`` (:func:`teaching`).
    ``seeds``: each experiment folder's {seed: run folder} (:func:`seed_runs`)."""
    flights = []
    for folder, runs in seeds.items():
        for r in rounds or [None]:
            name = experiment_name(folder, r)
            for s, run in runs.items():
                if r is None:
                    flights.append((name, s, run, {}))
                    continue
                policy = run / "imitation" / f"round{r}.zip"
                if not policy.is_file():
                    raise ParameterError("rounds", r, f"rounds whose students were saved "
                                         f"({policy} is missing)")
                flights.append((name, s, policy, teaching(run, r)))
    return flights


def teaching(run: Path, r: int) -> dict:
    """What a run's imitation had done by the end of round ``r`` (its ``imitation.csv``):
    the labels so far and the seconds of all rounds up to it (as that run ran them)."""
    import csv

    try:
        rows = list(csv.DictReader((run / "imitation.csv").open()))
        done = [row for row in rows if int(row["round"]) <= r]
        if len(done) != r + 1:
            raise KeyError("round")
        return {"round": r, "pairs": int(done[-1]["pairs"]),
                "teaching_seconds": round(sum(float(row["seconds"]) for row in done), 1)}
    except (OSError, KeyError, ValueError) as err:
        raise ParameterError("rounds", r, f"rounds in {run}/imitation.csv "
                             f"({type(err).__name__})") from None


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="the results file (JSON)")
    p.add_argument("--suite", default="test")
    p.add_argument("--experiments", nargs="*", default=[],
                   help="train.py --seeds experiment folders of the semi-active task (or "
                        "a train.py run folder: an experiment of its one seed)")
    p.add_argument("--mpc-from", type=Path, default=None,
                   help="a device_limits.py results file with this suite: its MPC's scores "
                        "per scenario, instead of flying the MPC again")
    p.add_argument("--rows-from", type=Path, nargs="+", default=[],
                   help="earlier near_mpc.py results files of this suite: their learned rows "
                        "set beside the new ones, not flown again")
    p.add_argument("--keep-rows", nargs="+", default=None, metavar="EXPERIMENT",
                   help="of the --rows-from files' experiments, only these (default: all)")
    p.add_argument("--reference", default=None,
                   help="the experiment the others are set against (default: the first)")
    p.add_argument("--rounds", default=None,
                   help="comma-separated imitation rounds (0 = cloning): each seed's student "
                        "after each of them instead of its best model")
    p.add_argument("--mpc-seeds", default=None,
                   help="comma-separated sampling seeds (1-999): the MPC flown again with "
                        "each, against its seed 0 (the yardstick's own spread)")
    p.add_argument("--mpc-samples", default=None,
                   help=f"comma-separated candidate counts (not {YARDSTICK_SAMPLES}): the MPC "
                        "flown with each (seed 0), each an experiment against the yardstick")
    p.add_argument("--mpc-objective", action="append", default=None,
                   help="comma-separated KEY=VALUE reward weights (e.g. pitch_weight=30): "
                        "the MPC flown scoring its plans by them (seed 0), an experiment "
                        "against the yardstick; again for another")
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args()
    out = check_output(args.out, overwrite=args.overwrite, name="out", suffix=".json")
    scenarios, version = load_suite(args.suite)  # bad input: one line, before any flight
    rounds = parse_rounds(args.rounds)
    variants = mpc_variants(parse_seeds(args.mpc_seeds), parse_samples(args.mpc_samples),
                            parse_objectives(args.mpc_objective))
    if not args.experiments and not variants:
        raise ParameterError("experiments", "none", "at least one experiment folder (or "
                             "--mpc-seeds, --mpc-samples, --mpc-objective)")
    flown = {experiment_name(folder, r) for folder in args.experiments for r in rounds or [None]}
    flown |= {name for name, _, _ in variants}
    known = None if args.mpc_from is None else mpc_from(args.mpc_from, args.suite, version)
    earlier = kept_rows([rows_from(path, args.suite, version) for path in args.rows_from],
                        args.keep_rows)
    if known is None and earlier:
        known = earlier[0][0]
    for path, (their_mpc, learned) in zip(args.rows_from, earlier, strict=True):
        if any(their_mpc[k] != known[k] for k in SCORES):  # ratios to another MPC's scores
            raise ParameterError("rows_from", str(path), "a file whose MPC scores are "
                                 "those of --mpc-from (or of the first --rows-from file)")
        if flown & {row["experiment"] for row in learned}:
            raise ParameterError("rows_from", str(path), "a file without the experiments "
                                 "flown now (--experiments)")
    named = [*(row["experiment"] for _, learned in earlier for row in learned), *(
        experiment_name(folder, r) for folder in args.experiments for r in rounds or [None]),
        *(name for name, _, _ in variants)]
    if args.reference is not None and args.reference not in named:
        raise ParameterError("reference", args.reference, "one of the experiments: "
                             + ", ".join(dict.fromkeys(named)))
    flights = planned_flights({folder: seed_runs(folder) for folder in args.experiments},
                              rounds)
    head, t0, metadata = begin_results("near_mpc.py", out)
    t_mpc = time.perf_counter()
    if known is None:
        mpc = _metrics(evaluate(MPCController(), args.suite, keep_rollouts=True))
    else:
        mpc = known
        head["mpc_from"] = str(args.mpc_from or args.rows_from[0])
    t_mpc = time.perf_counter() - t_mpc
    rows = [summary("mpc", KNOWS["mpc"], mpc, mpc)]
    rows += [summary(name, KNOWS[name], _metrics(evaluate(resolve_policy(name), args.suite,
                                                          keep_rollouts=True)), mpc)
             for name in REFERENCES]
    rows += [row for _, learned in earlier for row in learned]  # first: the reference
    for name, s, policy, taught in flights:
        ev = evaluate(resolve_policy(policy), args.suite, keep_rollouts=True)
        rows.append({**summary(f"{name} seed {s}", "what its run's env observes (a learned "
                               "agent)", _metrics(ev), mpc), "experiment": name, "seed": s,
                     **taught})
    for name, s, controller in variants:  # after the learned rows: the reference stays theirs
        ev = evaluate(controller, args.suite, keep_rollouts=True)
        aim = {} if not controller.objective else {"objective": controller.objective}
        if controller.prediction_substeps is not None:
            aim[PREDICTION] = controller.prediction_substeps
        rows.append({**summary(f"{name} seed {s}", KNOWS["mpc"], _metrics(ev), mpc),
                     "experiment": name, "seed": s, **aim})
    doc = {**head, "suite": args.suite, "suite_version": version, "within": WITHIN,
           "scenarios": [sc.name for sc in scenarios], "mpc_seconds": round(t_mpc, 1),
           "control_dt": EnvConfig().control_dt,  # the suites' control step [s]
           "rows": rows, "experiments": experiment_summaries(rows, args.reference)}
    floor = reseeded_summary(rows, doc["scenarios"])  # re-seeded now or read back
    if floor is not None:
        doc["reseeded"] = floor
    wider = wider_summary(rows, doc["scenarios"])  # flown now or read back
    along = speed_summary(rows, [sc.speed for sc in scenarios], doc["experiments"])
    if along is not None:
        doc["by_speed"] = along
    if wider is not None:
        doc["wider"] = wider
    quiet = amplitude_summary(rows)
    if quiet is not None:
        doc["by_amplitude"] = quiet
    for row in rows:
        print(f"{row['label']:>48s}: within {WITHIN:g}x of MPC on {row['within']}/{row['n']}, "
              f"median ratio {row['median_ratio']:.2f}, worst {row['worst_ratio']:.2f} "
              f"({doc['scenarios'][row['worst_index']]}), failures {row['failures']}",
              flush=True)
    end_results(doc, out, t0, metadata, args.overwrite)
    return 0


if __name__ == "__main__":
    code, rc = run_reporting("near_mpc.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
