"""The result tables the README and the docs quote, generated from committed results files.

A results file ``results/<name>.json`` is an experiment's report over seeds
(``aggregate.json`` of ``python train.py --seeds ...``: the commit, the machine's CPU
count, the package versions and the wall time are in its ``metadata``) with the command
that produced it. A Markdown page marks where a table of it goes::

    <!-- results NAME SUITE [per-seed] -->
    ... (generated: do not edit) ...
    <!-- /results -->

where the device's limits are set beside every policy (``scripts/device_limits.py``: MPC,
the per-episode optimum, the share of the achievable improvement each policy captures)::

    <!-- results-limits NAME SUITE -->
    ...
    <!-- /results -->

where a flight envelope is shown (``scripts/flight_envelope.py``: each policy's envelope
speed, the gusts it suppresses at each speed, the linear-spring designs)::

    <!-- results-envelope NAME all -->
    ...
    <!-- /results -->

where learned policies are set beside model-predictive control scenario by scenario
(``scripts/near_mpc.py``: how many scenarios each seed holds within 2× of the MPC's RMS θ)::

    <!-- results-near-mpc NAME SUITE -->
    ...
    <!-- /results -->

where the students of one taught experiment are set beside the MPC after each imitation
round (``scripts/near_mpc.py --rounds``: the ablation of the number of rounds)::

    <!-- results-rounds NAME SUITE -->
    ...
    <!-- /results -->

where the yardstick is set against itself (``scripts/near_mpc.py --mpc-seeds``: the MPC
flown with other sampling seeds; every seed's scenarios within 2× of the MPC's seed 0 and
of the median of its seeds)::

    <!-- results-reseeded NAME SUITE -->
    ...
    <!-- /results -->

where the yardstick is set against wider planners (``scripts/near_mpc.py
--mpc-samples``: the MPC planning with more candidates a step) or aimed ones
(``--mpc-objective``: its plans scored by a reweighted reward), and every seed against
those too::

    <!-- results-wider NAME SUITE -->
    ...
    <!-- /results -->

where the experiments of a near-MPC file are set against its reference along the speeds
(per band of 1 m/s: the IQM RMS θ and P(lower than the reference))::

    <!-- results-speeds NAME SUITE -->
    ...
    <!-- /results -->

where each seed's scenarios within 2× of the MPC are counted per quartile of the MPC's
own RMS θ (``by_amplitude``: where the bar is missed)::

    <!-- results-amplitude NAME SUITE -->
    ...
    <!-- /results -->

where the wings lost are set beside the MPC's (``scripts/near_mpc.py``, whose rows record
each scenario's control steps flown): each policy's failures, those on scenarios the MPC
holds, when in the episode the wing was lost, and (rows flown since it is recorded) how
long the device's store was empty::

    <!-- results-lost NAME SUITE -->
    ...
    <!-- /results -->

where each policy's wings lost on the stress suite are counted as flown and with one of its
conditions taken away at a time (``scripts/stress_conditions.py``)::

    <!-- results-conditions NAME stress -->
    ...
    <!-- /results -->

where sensor agents are judged against their targets (``scripts/sensor_targets.py``: each
one's IQM RMS θ and failures against the full-state agent's and clipped-optimal control's
on the same sensors, suite by suite)::

    <!-- results-targets NAME all -->
    ...
    <!-- /results -->

where taught students are set against their teachers' labels
(``scripts/teacher_agreement.py``: each student's squared error against its teacher on its
own states beside the labels' noise, in the reset's transient and after it)::

    <!-- results-agreement NAME all -->
    ...
    <!-- /results -->

and where several experiments are compared on one suite — each one's learned policy beside
the best passive NES they share, and an oracle's row (``scripts/oracle_schedule.py``), each
with what it knows when it acts::

    <!-- results-compare NAME,NAME,... SUITE -->
    ...
    <!-- /results -->

Run:

- ``python scripts/results_tables.py add EXPERIMENT_DIR --name NAME --command "..."
  [--label "..." --knows "..."]``: copy an experiment's report into ``results/NAME.json``
  (refused if it exists, unless ``--overwrite``); the label names its policy in a
  comparison, ``--knows`` says what the policy observes when it acts;
- ``python scripts/results_tables.py write``: regenerate every marked table in README.md and
  docs/*.md from its results file, and each results file's performance profile as
  ``docs/figures/<name>-profile.png``;
- ``python scripts/results_tables.py check``: exit 1, naming the page and the table, if a
  marked table differs from its results file (``tests/test_results.py`` runs this check).
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))  # its sibling knows.py, however it is loaded

from knows import BEST_PASSIVE, KNOWS, knows_text  # noqa: E402
from near_mpc import return_improvement  # noqa: E402

from nes_env.cli.parsing import run_reporting  # noqa: E402
from nes_env.files import check_output, write_text  # noqa: E402
from nes_env.params import ParameterError  # noqa: E402
from nes_env.tasks.config import DEFAULT_HORIZON, EnvConfig  # noqa: E402
from training.aggregate import (  # noqa: E402
    headline_table,
    interval_text,
    probability_text,
    profile_plot,
    rate_text,
    seed_table,
)

RESULTS = ROOT / "results"
PAGES = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))
BLOCK = re.compile(r"(?P<open><!-- results(?P<compare>-compare)?(?P<limits>-limits)?"
                   r"(?P<envelope>-envelope)?(?P<near>-near-mpc)?(?P<rounds>-rounds)?(?P<floor>-reseeded)?"
                   r"(?P<wider>-wider)?(?P<speeds>-speeds)?(?P<amplitude>-amplitude)?"
                   r"(?P<lost>-lost)?(?P<conditions>-conditions)?"
                   r"(?P<targets>-targets)?(?P<agreement>-agreement)? "
                   r"(?P<name>[\w.,-]+) "
                   r"(?P<suite>[\w-]+)(?P<seeds> per-seed)? -->\n)(?P<body>.*?)"
                   r"(?P<close><!-- /results -->)", re.S)


def load_result(name: str, folder: Path = RESULTS) -> dict:
    path = folder / f"{name}.json"
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ParameterError("results", name, f"a results file ({path} is missing)") from None


def _suite_of(result: dict, name: str, suite: str) -> dict:
    suites = result["aggregate"]["suites"] if "aggregate" in result else result["suites"]
    if suite not in suites:
        raise ParameterError("suite", suite, f"a suite of results/{name}.json: "
                             + ", ".join(suites))
    return suites[suite]


def _cells(row: dict, improves: tuple) -> str:
    return (f"{interval_text(row['rms_theta'], '{:.4f}')} | "
            f"{interval_text(row['return'], '{:.2f}')} | {rate_text(row['failure_rate'])} | "
            f"{probability_text(improves[0])} | {probability_text(improves[1])}")


def compare_table(names: list[str], suite: str, folder: Path = RESULTS) -> str:
    """Each experiment's learned policy, the best passive NES they share and any oracle, on
    one suite: IQM RMS θ and return, the failure rate, P(better than the best passive)."""
    lines = ["| policy | knows when it acts | IQM RMS θ [rad] | IQM return | failure rate | "
             "P(better than best passive): RMS θ | P(better than best passive): return |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    passive, sources = None, []
    for name in names:
        result = load_result(name, folder)
        s = _suite_of(result, name, suite)
        meta = (result.get("aggregate") or result).get("metadata") or {}
        sources.append(f"`results/{name}.json` (`{result['command']}`, commit "
                       f"{meta.get('commit')}, {meta.get('cpu_count')} CPUs)")
        if "aggregate" not in result:  # an oracle's file
            row = s["oracle"]
            lines.append(f"| {result['label']} | {knows_text(result['knows'])} | "
                         f"{_cells(row, (row['improves_rms_theta'], row['improves_return']))} |")
            continue
        agg = result["aggregate"]
        best = agg["best_passive"]
        if passive not in (None, best):
            raise ParameterError("results", name, f"an experiment judged against the same "
                                 f"best passive NES ({passive}, not {best})")
        policies = s["policies"]
        vs = policies[best]
        label = result.get("label", name)
        improves = (vs["rl_improves_rms_theta"], vs["rl_improves_return"])
        knows = knows_text(result.get("knows", ""))
        lines.append(f"| {label}, {len(agg['seeds'])} seeds | {knows} | "
                     f"{_cells(policies['rl'], improves)} |")
        if passive is None:
            passive = best
            lines.insert(2, f"| {best} (best passive) | {KNOWS[BEST_PASSIVE]} | "
                            f"{_cells(vs, (None, None))} |")
    return ("\n".join(lines) + "\n\n_Generated from " + ", ".join(sources)
            + " by `python scripts/results_tables.py write`._\n")


def _with_source(lines: list[str], name: str, result: dict, detail: str) -> str:
    """A table's lines and the line saying which file, command and commit it comes from."""
    meta = result["metadata"]
    return ("\n".join(lines) + f"\n\n_Generated from `results/{name}.json` "
            f"(`{result['command']}`, commit {meta.get('commit')}, {meta.get('cpu_count')} "
            f"CPUs; {detail}) by `python scripts/results_tables.py write`._\n")


def _share(x) -> str:
    return "–" if x is None else f"{x:.2f}"


def limits_table(name: str, suite: str, folder: Path = RESULTS) -> str:
    """A device-limits file's rows on one suite (scripts/device_limits.py)."""
    result = load_result(name, folder)
    s = _suite_of(result, name, suite)
    lines = ["| policy | knows when it acts | IQM RMS θ [rad] | IQM return | failure rate | "
             "P(better than best passive): RMS θ | P(better than best passive): return | "
             "share captured: mean return | share captured: IQM RMS θ |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for row in s["rows"]:
        label = row["label"] + (f", {row['runs']} seeds" if row["runs"] > 1 else "")
        lines.append(f"| {label} | {knows_text(row['knows'])} | "
                     f"{_cells(row, (row['improves_rms_theta'], row['improves_return']))} | "
                     f"{_share(row['captured_return'])} | {_share(row['captured_rms_theta'])} |")
    return _with_source(lines, name, result, f"MPC {s['mpc_seconds']} s, oracle "
                        f"{s['oracle_seconds']} s for the {s['episodes']} episodes")


ENVELOPE_SPEEDS = (18.0, 18.5, 19.0, 19.5, 20.0, 21.0)  # the columns of the envelope table


def _at(row: dict, speed: float) -> str:
    p = next((p for p in row["per_speed"] if p["speed"] == speed), None)
    return "–" if p is None else f"{p['suppressed']}/{p['n']}"


def envelope_table(name: str, folder: Path = RESULTS) -> str:
    """A flight-envelope file (scripts/flight_envelope.py): each policy's envelope speed and
    the gusts it suppresses at each speed; then the linear-spring designs."""
    result = load_result(name, folder)
    lines = ["| policy | knows when it acts | envelope speed [m/s] | "
             + " | ".join(f"{u:g} m/s" for u in ENVELOPE_SPEEDS) + " |",
             "| --- | --- | --- | " + " | ".join("---" for _ in ENVELOPE_SPEEDS) + " |"]
    for row in result["rows"]:
        speed = row["envelope_speed"]
        speed = f"below {result['speeds'][0]:g}" if speed is None else f"{speed:g}"
        lines.append(f"| {row['label']} | {knows_text(row['knows'])} | {speed} | "
                     + " | ".join(_at(row, u) for u in ENVELOPE_SPEEDS) + " |")
    lines += ["", "| linear spring k_n0 [N/m] | k_n0 / (m2 ω_f²) | linear flutter speed [m/s] | "
              "envelope speed [m/s] |", "| --- | --- | --- | --- |"]
    for d in result["linear_designs"]:
        u_f = "none below 100" if d["flutter_speed"] is None else f"{d['flutter_speed']:.2f}"
        env = (f"below {result['speeds'][0]:g}" if d["envelope_speed"] is None
               else f"{d['envelope_speed']:g}")
        lines.append(f"| {d['k_n0']:.1f} | {d['tuning_ratio'] ** 2:.2f} | {u_f} | {env} |")
    took = ", ".join(f"{k} {v:g} s" for k, v in result["seconds"].items())
    return _with_source(lines, name, result, f"{len(result['gusts'])} gusts of the "
                        f"{result['suite']} suite, {result['duration']:g} s episodes; {took}")


def envelope_plot(result: dict, path: Path) -> Path:
    """The share of the gusts each policy suppresses at each speed."""
    from nes_env.plotting import save_figure, subplots

    fig, ax = subplots(figsize=(7.5, 4.2), constrained_layout=True)
    for row in result["rows"]:
        u = [p["speed"] for p in row["per_speed"]]
        share = [p["suppressed"] / p["n"] for p in row["per_speed"]]
        seed = "seed" in row
        ax.plot(u, share, marker="" if seed else "o", ms=3, lw=0.8 if seed else 1.6,
                alpha=0.6 if seed else 1.0,
                label=None if seed and row["seed"] else
                (f"RL ({row['experiment']})" if seed else row["label"][:40]))
    ax.set_xlabel("flight speed U [m/s]")
    ax.set_ylabel("share of the reset gusts suppressed")
    ax.set_title(f"flight envelope: {len(result['gusts'])} gusts of the {result['suite']} "
                 f"suite, LCO below {result['lco_amplitude']:g} rad")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, path, overwrite=True)


def _near_mpc_result(name: str, suite: str, folder: Path) -> dict:
    """A near_mpc.py results file, refused (one line) if it is of another suite."""
    result = load_result(name, folder)
    if result["suite"] != suite:
        raise ParameterError("suite", suite, f"the suite of results/{name}.json: "
                             f"{result['suite']}")
    return result


def _near_mpc_source(lines: list[str], name: str, result: dict) -> str:
    """The table and its source line: the file, and where its MPC's scores came from."""
    mpc = (f"the MPC's scores from `{result['mpc_from']}`" if result.get("mpc_from")
           else f"MPC {result['mpc_seconds']:g} s")
    return _with_source(lines, name, result, f"{mpc} for the {len(result['scenarios'])} "
                        "episodes")


def near_mpc_table(name: str, suite: str, folder: Path = RESULTS) -> str:
    """A near-MPC file (scripts/near_mpc.py): each policy's RMS θ against the MPC's on the
    same scenarios."""
    result = _near_mpc_result(name, suite, folder)
    k = f"{result['within']:g}"
    lines = [f"| policy | knows when it acts | IQM RMS θ [rad] | failures | scenarios within "
             f"{k}× of MPC's RMS θ | median ratio to MPC | worst ratio (scenario) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for row in result["rows"]:
        worst = result["scenarios"][row["worst_index"]]
        lines.append(f"| {row['label']} | {knows_text(row['knows'])} | "
                     f"{row['rms_theta_iqm']:.4f} | "
                     f"{row['failures']}/{row['n']} | {row['within']}/{row['n']} | "
                     f"{row['median_ratio']:.2f} | {row['worst_ratio']:.2f} ({worst}) |")
    experiments = result.get("experiments") or []
    if experiments:  # each recipe over its seeds × scenarios, against the first one
        first = experiments[0]["experiment"]
        lines += ["", f"| experiment | seeds | IQM RMS θ [rad], seeds × scenarios | scenarios "
                  f"within {k}× of MPC's RMS θ, per seed | P(lower RMS θ than {first}) |",
                  "| --- | --- | --- | --- | --- |"]
        for e in experiments:
            vs = probability_text(e.get("vs_first"))
            lines.append(f"| {e['experiment']} | {len(e['seeds'])} | "
                         f"{interval_text(e['rms_theta'], '{:.4f}')} | "
                         f"{', '.join(str(w) for w in e['within'])} of {e['n']} | {vs} |")
    return _near_mpc_source(lines, name, result)


def rounds_table(name: str, suite: str, folder: Path = RESULTS) -> str:
    """A near-MPC file of imitation rounds (``near_mpc.py --rounds``): after each round, the
    students over seeds × scenarios against the MPC, and against the reference round. With
    the rounds of several recipes, each row names its recipe and rows of a round sit
    together."""
    result = _near_mpc_result(name, suite, folder)
    rounds = [e for e in result.get("experiments") or [] if "round" in e]
    if not rounds:
        raise ParameterError("name", name, "a near_mpc.py --rounds results file")
    def recipe(e: dict) -> str:  # the experiment a round's students come from
        return e["experiment"].split("@")[0]

    several = len({recipe(e) for e in rounds}) > 1
    rounds.sort(key=lambda e: (e["round"], recipe(e)))
    k = f"{result['within']:g}"
    reference = next(e for e in result["experiments"] if "vs_first" not in e)
    against = (f"{reference['experiment']}" if several
               else f"after {reference['round']} rounds")
    lines = [f"| {'recipe | ' if several else ''}DAgger rounds (0: the first fit alone) | labels | "
             f"teaching, as run [min] per seed | "
             f"IQM RMS θ [rad], seeds × scenarios | failures | scenarios within {k}× of MPC's "
             f"RMS θ, per seed | P(lower RMS θ than {against}) | P(higher return) |",
             "| --- " * (9 if several else 8) + "|"]
    for e in rounds:
        minutes = ", ".join(f"{t / 60:.0f}" for t in e["teaching_seconds"])
        returns = (None if e is reference else
                   return_improvement(result["rows"], e["experiment"], reference["experiment"]))
        lines.append(f"| {recipe(e) + ' | ' if several else ''}{e['round']} | "
                     f"{e['pairs']:,} | {minutes} | "
                     f"{interval_text(e['rms_theta'], '{:.4f}')} | "
                     f"{e['failures']}/{len(e['seeds']) * e['n']} | "
                     f"{', '.join(str(w) for w in e['within'])} of {e['n']} | "
                     f"{probability_text(e.get('vs_first'))} | {probability_text(returns)} |")
    return _near_mpc_source(lines, name, result)


def reseeded_table(name: str, suite: str, folder: Path = RESULTS) -> str:
    """A near-MPC file with the MPC re-seeded (``near_mpc.py --mpc-seeds``): how far apart
    the MPC's own seeds are, and every experiment's seeds against its seed 0 and against
    the median of its seeds."""
    result = _near_mpc_result(name, suite, folder)
    floor = result.get("reseeded")
    if not floor:
        raise ParameterError("name", name, "a near_mpc.py --mpc-seeds results file")
    k, n = f"{result['within']:g}", len(result["scenarios"])
    versus = {e["experiment"]: e for e in result.get("experiments") or []}
    reference = next((e["experiment"] for e in versus.values() if "vs_first" not in e), None)
    seeds = ", ".join(str(s) for s in floor["mpc_seeds"])
    lines = [f"_The MPC's sampling seeds {seeds} are more than {k}× apart on "
             f"{floor['spread_over_2']} of {n} scenarios, at most "
             f"{floor['worst_spread']:.1f}× ({floor['worst_spread_at']})._", "",
             f"| experiment | scenarios within {k}× of the MPC (seed 0), per seed | within "
             f"{k}× of the median of the MPC's seeds, per seed | worst ratio to that median "
             f"(scenario), per seed | P(lower RMS θ than {reference}) |",
             "| --- | --- | --- | --- | --- |"]
    for e in floor["experiments"]:
        rows = e["seeds"]
        lines.append(
            f"| {e['experiment']} | {', '.join(str(r['within_seed0']) for r in rows)} of {n} "
            f"| {', '.join(str(r['within_median']) for r in rows)} of {n} | "
            + ", ".join(f"{r['worst_ratio']:.1f} ({r['worst']})" for r in rows)
            + f" | {probability_text(versus.get(e['experiment'], {}).get('vs_first'))} |")
    return _near_mpc_source(lines, name, result)


def wider_table(name: str, suite: str, folder: Path = RESULTS) -> str:
    """A near-MPC file with wider or aimed planners (``near_mpc.py --mpc-samples``,
    ``--mpc-objective``): how much lower each holds pitch than the yardstick, and every
    experiment's seeds within 2× of each."""
    result = _near_mpc_result(name, suite, folder)
    wider = result.get("wider")
    if not wider:
        raise ParameterError("name", name, "a near_mpc.py --mpc-samples or --mpc-objective "
                             "results file")
    k, n = f"{result['within']:g}", wider["n"]
    planners = wider["planners"]
    lines = [f"| planner | candidates a step | plans scored by | IQM RMS θ [rad] | failures | "
             f"scenarios where the yardstick is more than {k}× above it |",
             "| --- | --- | --- | --- | --- | --- |",
             f"| mpc (the yardstick) | {wider['yardstick_samples']} | the task's return | "
             f"{wider['yardstick_iqm']:.4f} | {wider['yardstick_failures']}/{n} | — |"]
    lines += [f"| {p['experiment']} | {p['samples']} | {_scored_by(p.get('objective'))} | "
              f"{p['rms_theta_iqm']:.4f} | {p['failures']}/{n} | "
              f"{p['yardstick_over_2']} of {n} |" for p in planners]
    wide = {p["experiment"] for p in planners}  # in the first table, not set against each other
    names = [e["experiment"] for e in planners[0]["experiments"] if e["experiment"] not in wide]
    lines += ["", f"| experiment | within {k}× of the yardstick, per seed | "
              + " | ".join(f"within {k}× of {p['experiment']}, per seed" for p in planners)
              + " |", "| --- | --- | " + " | ".join("---" for _ in planners) + " |"]
    for experiment in names:
        per = [{e["experiment"]: e["seeds"] for e in p["experiments"]}.get(experiment, [])
               for p in planners]
        first = ", ".join(str(r["within_yardstick"]) for r in per[0])
        lines.append(f"| {experiment} | {first} of {n} | " + " | ".join(
            ", ".join(str(r["within_wider"]) for r in seeds) + f" of {n}" for seeds in per)
            + " |")
    return _near_mpc_source(lines, name, result)


def _scored_by(objective: dict | None) -> str:
    """What an MPC's plans are scored by: the task's return, or its reward reweighted."""
    if not objective:
        return "the task's return"
    return "the reward with " + ", ".join(f"{k} {v:g}" for k, v in objective.items())


def speeds_table(name: str, suite: str, folder: Path = RESULTS) -> str:
    """A near-MPC file's experiments along the speeds (``by_speed``): per band, the IQM RMS
    θ over seeds × the band's scenarios and P(lower than the reference) there."""
    result = _near_mpc_result(name, suite, folder)
    along = result.get("by_speed")
    if not along:
        raise ParameterError("name", name, "a near_mpc.py results file of two experiments "
                             "or more")
    heads = [f"{lo:g}–{hi:g} m/s ({n} scenario{'s' if n != 1 else ''})"
             for (lo, hi), n in zip(along["bands"], along["scenarios"], strict=True)]
    lines = [f"_IQM RMS θ [rad] over seeds × the band's scenarios; P(lower RMS θ than "
             f"{along['reference']}) there._", "",
             "| experiment | " + " | ".join(heads) + " |",
             "| --- | " + " | ".join("---" for _ in heads) + " |"]
    for e in along["experiments"]:
        versus = e["vs_first"] or [None] * len(heads)
        lines.append(f"| {e['experiment']} | " + " | ".join(
            f"{iqm:.2g}; {probability_text(v)}" for iqm, v in zip(e["iqm"], versus,
                                                                   strict=True)) + " |")
    return _near_mpc_source(lines, name, result)


def amplitude_table(name: str, suite: str, folder: Path = RESULTS) -> str:
    """A near-MPC file's scenarios within 2× of the yardstick per quartile of its own RMS θ
    (``by_amplitude``): each experiment's seeds, the re-seeded and wider MPCs among them."""
    result = _near_mpc_result(name, suite, folder)
    quiet = result.get("by_amplitude")
    if not quiet:
        raise ParameterError("name", name, "a near_mpc.py results file with experiments "
                             "(by_amplitude)")
    bounds = [0.0, *quiet["edges"], None]
    heads = [f"MPC's RMS θ {lo:.2g}–{hi:.2g} rad ({n})" if hi is not None else
             f"above {lo:.2g} rad ({n})"
             for lo, hi, n in zip(bounds[:-1], bounds[1:], quiet["scenarios"], strict=True)]
    lines = [f"_Scenarios within {result['within']:g}× of the MPC, per seed, in each quartile "
             "of the MPC's own RMS θ (their number in brackets)._", "",
             "| experiment | " + " | ".join(heads) + " |",
             "| --- | " + " | ".join("---" for _ in heads) + " |"]
    for e in quiet["experiments"]:
        per = zip(*e["within"], strict=True)  # quartile by quartile, the seeds' counts
        lines.append(f"| {e['experiment']} | " + " | ".join(
            " / ".join(str(c) for c in counts) for counts in per) + " |")
    return _near_mpc_source(lines, name, result)


def lost_table(name: str, suite: str, folder: Path = RESULTS) -> str:
    """A near-MPC file whose rows record the steps flown: each policy's lost wings, those on
    scenarios the MPC holds, and when they were lost (seconds into the episode)."""
    result = _near_mpc_result(name, suite, folder)
    rows = [r for r in result["rows"] if "steps" in r]
    if not rows or "control_dt" not in result:
        raise ParameterError("name", name, "a near_mpc.py results file with the steps flown")
    dt = result["control_dt"]
    trained = DEFAULT_HORIZON * dt  # [s] a training episode: lost later is beyond it
    mpc = next(r for r in result["rows"] if r["label"] == "mpc")
    store = any("empty_spell" in r for r in rows)  # flown since the store is recorded
    lines = ["| policy | wings lost | of them where the MPC holds | lost at [s], earliest – "
             f"median – latest | lost after {trained:g} s |"
             + (" store empty, share of the steps flown (median) | longest spell of an empty "
                "store [s] (median) |" if store else ""),
             "| --- | --- | --- | --- | --- |" + (" --- | --- |" if store else "")]
    for row in rows:
        at = sorted(dt * n for n, lost in zip(row["steps"], row["failed"], strict=True) if lost)
        where = sum(lost and not held for lost, held in zip(row["failed"], mpc["failed"],
                                                              strict=True))
        when = (f"{at[0]:.1f} – {statistics.median(at):.1f} – {at[-1]:.1f}" if at else "—")
        line = (f"| {row['label']} | {len(at)}/{row['n']} | {where} | {when} | "
                f"{sum(t > trained for t in at)} |")
        if store:  # a passive NES has no store; a row read back from before: not recorded
            line += (f" {statistics.median(row['store_empty']):.0%} | "
                     f"{dt * statistics.median(row['empty_spell']):.1f} |"
                     if "empty_spell" in row else " — | — |")
        lines.append(line)
    return _near_mpc_source(lines, name, result)


def conditions_table(name: str, suite: str, folder: Path = RESULTS) -> str:
    """A stress-conditions file (scripts/stress_conditions.py): the wings each policy lost on
    the suite's scenarios as flown and with each condition taken away."""
    result = _near_mpc_result(name, suite, folder)
    names = list(result["conditions"])
    n = len(result["scenarios"])
    lines = ["| policy | " + " | ".join(f"wings lost: {c}" for c in names) + " |",
             "| --- |" + " --- |" * len(names)]
    for row in result["rows"]:
        lines.append(f"| {row['label']} | "
                     + " | ".join(_lost(row, c, n) for c in names) + " |")
    detail = f"the {n} scenarios at or above {result['min_speed']:g} m/s"
    if any("flown_s" in row for row in result["rows"]):
        detail += (f"; in brackets, of those lost, how many after a training episode's "
                   f"{TRAINING_EPISODE_S:g} s")
    return _with_source(lines, name, result, detail)


# a training episode's length [s]: the registered time limit at the default control step
TRAINING_EPISODE_S = DEFAULT_HORIZON * EnvConfig().control_dt


def _lost(row: dict, condition: str, n: int) -> str:
    """"lost/n", and how many of them after a training episode's length where the row
    says when each flight ended (rows of files made before it did not)."""
    failed = row["failed"][condition]
    text = f"{sum(failed)}/{n}"
    if "flown_s" in row:
        late = sum(f and s > TRAINING_EPISODE_S for f, s in zip(failed, row["flown_s"][condition],
                                                                strict=True))
        text += f" ({late})"
    return text


def _met(ok: bool) -> str:
    return "yes" if ok else "**no**"


def targets_table(name: str, folder: Path = RESULTS) -> str:
    """A sensor-targets file (scripts/sensor_targets.py): each sensor agent, suite by suite,
    against the full-state agent and clipped-optimal control on the same sensors."""
    result = load_result(name, folder)
    within = f"{round(100 * (result['within_full_state'] - 1)):d} %"
    below = f"{round(100 * (1 - result['below_law'])):d} %"
    lines = [f"| suite | sensor agent | IQM RMS θ [rad] | failures | × the full-state agent's "
             f"IQM | its failures | within {within}, no more failures | law on the same "
             f"sensors: IQM RMS θ | × the law's IQM | P(agent lower than the law) | "
             f"{below} lower |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for suite, s in result["suites"].items():
        for exp, e in s["experiments"].items():
            a, f, w = e["agent"], e["full_state"], e["law"]
            noise = f", noise σ {e['sensor_noise']:g}" if e["sensor_noise"] else ""
            lines.append(
                f"| {suite} | {exp}{noise}, {a['runs']} seeds | "
                f"{interval_text(a['rms_theta'], '{:.4f}')} | {rate_text(a['failure_rate'])} | "
                f"{e['ratio_to_full_state']:.2f} | {rate_text(f['failure_rate'])} | "
                f"{_met(e['within_15pct_of_full_state'])}, {_met(e['no_more_failures'])} | "
                f"{w['label']}: {interval_text(w['rms_theta'], '{:.4f}')} | "
                f"{e['ratio_to_law']:.2f} | {probability_text(e['agent_below_law'])} | "
                f"{_met(e['20pct_below_law'])} |")
    return _with_source(lines, name, result, f"the full-state agent: {result['full_state']}")


def _error_cells(phase: dict) -> str:
    """A phase of a teacher-agreement row: the student's error, the labels' noise (each with
    its interval over the episodes) and their ratio."""
    ratio = "–" if phase["ratio"] is None else f"{phase['ratio']:.0f}×"
    cells = [f"{d['mean']:.4f} [{d['low']:.4f}, {d['high']:.4f}]"
             for d in (phase["student_error"], phase["label_noise"])]
    return " | ".join([*cells, ratio])


def agreement_table(name: str, folder: Path = RESULTS) -> str:
    """A teacher-agreement file (scripts/teacher_agreement.py): per student, its squared error
    against its teacher on its own states and the labels' noise, in the reset's transient
    and in the settled motion after it."""
    result = load_result(name, folder)
    lines = ["| student | its teacher's plans scored by | transient: student's error | "
             "transient: labels' noise | ratio | settled: student's error | settled: labels' "
             "noise | ratio |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for row in result["rows"]:
        kwargs = dict(row["teacher_kwargs"])
        teacher = ", ".join([_scored_by(kwargs.pop("objective", None)),
                             *(f"{k} {v:g}" for k, v in kwargs.items())])
        lines.append(f"| {row['label']} | {teacher} | {_error_cells(row['transient'])} | "
                     f"{_error_cells(row['settled'])} |")
    return _with_source(lines, name, result, f"{result['envs']} episodes × {result['steps']} "
                        f"steps a student, the first {result['transient']:g} s after a reset "
                        f"its transient; teachers' seeds {result['teacher_seeds']}")


def render(match: re.Match, folder: Path = RESULTS) -> str:
    """The table a marker asks for, from its results file(s)."""
    if match["agreement"]:
        return agreement_table(match["name"], folder)
    if match["targets"]:
        return targets_table(match["name"], folder)
    if match["near"]:
        return near_mpc_table(match["name"], match["suite"], folder)
    if match["lost"]:
        return lost_table(match["name"], match["suite"], folder)
    if match["conditions"]:
        return conditions_table(match["name"], match["suite"], folder)
    if match["floor"]:
        return reseeded_table(match["name"], match["suite"], folder)
    if match["wider"]:
        return wider_table(match["name"], match["suite"], folder)
    if match["speeds"]:
        return speeds_table(match["name"], match["suite"], folder)
    if match["amplitude"]:
        return amplitude_table(match["name"], match["suite"], folder)
    if match["rounds"]:
        return rounds_table(match["name"], match["suite"], folder)
    if match["envelope"]:
        return envelope_table(match["name"], folder)
    if match["limits"]:
        return limits_table(match["name"], match["suite"], folder)
    if match["compare"]:
        return compare_table(match["name"].split(","), match["suite"], folder)
    result = load_result(match["name"], folder)
    agg = result["aggregate"]
    if match["suite"] not in agg["suites"]:
        raise ParameterError("suite", match["suite"], f"a suite of results/{match['name']}.json: "
                             + ", ".join(agg["suites"]))
    table = seed_table if match["seeds"] else headline_table
    m = agg["metadata"]
    source = (f"_Generated from `results/{match['name']}.json` (`{result['command']}`, "
              f"commit {m['commit']}, {m['cpu_count']} CPUs) by `python "
              f"scripts/results_tables.py write`._\n")
    return table(agg, match["suite"]) + "\n" + source


def regenerate(text: str, folder: Path = RESULTS) -> str:
    return BLOCK.sub(lambda m: m["open"] + render(m, folder) + m["close"], text)


def stale_blocks(pages=PAGES, folder: Path = RESULTS) -> list[str]:
    """'page: NAME SUITE' for every marked table that differs from its results file."""
    out = []
    for page in pages:
        text = page.read_text()
        for m in BLOCK.finditer(text):
            if m["body"] != render(m, folder):
                out.append(f"{page.relative_to(ROOT)}: {m['name']} {m['suite']}"
                           + (" (compare)" if m["compare"] else "")
                           + (" (limits)" if m["limits"] else "")
                           + (" (envelope)" if m["envelope"] else "")
                           + (" (near MPC)" if m["near"] else "")
                           + (" (targets)" if m["targets"] else "")
                           + (" per-seed" if m["seeds"] else ""))
    return out


def _add(args) -> int:
    source = Path(args.experiment) / "aggregate.json"
    try:
        aggregate = json.loads(source.read_text())
    except FileNotFoundError:
        raise ParameterError("experiment", args.experiment, "an experiment folder with "
                             "aggregate.json (python train.py --seeds ...)") from None
    out = RESULTS / f"{args.name}.json"
    check_output(out, overwrite=args.overwrite, name="name")
    doc = {"name": args.name, "command": args.command,
           **{k: v for k, v in (("label", args.label), ("knows", args.knows)) if v},
           "aggregate": aggregate}
    write_text(out, json.dumps(doc, indent=1) + "\n", overwrite=args.overwrite)
    print(f"wrote {out.relative_to(ROOT)}")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="action", required=True)
    add = sub.add_parser("add", help="copy an experiment's aggregate.json into results/")
    add.add_argument("experiment")
    add.add_argument("--name", required=True, type=str)
    add.add_argument("--command", required=True, help="the command that produced it")
    add.add_argument("--label", default=None, help="its policy's name in a comparison")
    add.add_argument("--knows", default=None, help="what its policy observes when it acts")
    add.add_argument("--overwrite", action="store_true")
    sub.add_parser("write", help="regenerate the marked tables of README.md and docs/*.md")
    sub.add_parser("check", help="exit 1 if a marked table differs from its results file")
    args = p.parse_args(argv)
    if args.action == "add":
        if not re.fullmatch(r"[\w.-]+", args.name):
            raise ParameterError("name", args.name, "letters, digits, '.', '_' or '-'")
        return _add(args)
    if args.action == "write":
        for path in sorted(RESULTS.glob("*.json")):
            result = load_result(path.stem)
            if "linear_designs" in result:  # a flight envelope: its figure
                figure = envelope_plot(result, ROOT / "docs" / "figures" / f"{path.stem}.png")
                print(f"wrote {figure.relative_to(ROOT)}")
            if "aggregate" not in result:
                continue  # an oracle's, a device-limits or an envelope file: no profile
            figure = ROOT / "docs" / "figures" / f"{path.stem}-profile.png"
            profile_plot(load_result(path.stem)["aggregate"], figure)
            print(f"wrote {figure.relative_to(ROOT)}")
        for page in PAGES:
            text = page.read_text()
            new = regenerate(text)
            if new != text:
                write_text(page, new, overwrite=True)
                print(f"wrote {page.relative_to(ROOT)}")
        return 0
    stale = stale_blocks()
    for line in stale:
        print(f"stale: {line}", file=sys.stderr)
    return 1 if stale else 0


if __name__ == "__main__":
    code, rc = run_reporting("results_tables.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
