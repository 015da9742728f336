"""The flight envelope: the highest speed at which each policy suppresses flutter, from a
sweep of speeds flown with the suites' strongest reset gusts.

Run::

    python scripts/flight_envelope.py --out results/flight-envelope.json
        [--speeds 17:26:0.5] [--suite test] [--gusts 8] [--duration 10]
        [--experiments runs/ppo-semi-active-seeds0-4] [--yardsticks]
        [--mpc-objective pitch_weight=30]

At every speed of the grid it flies the ``--gusts`` strongest reset gusts of ``--suite``
(each scenario's seed, gust and wing, at the sweep's speed) with: the best passive NES; the
same NES with a linear spring k_n0 as a design variable (a grid of k_n0 = m2 ω² around the
bare wing's flutter frequency; per speed the k_n0 that suppresses most, each design's
linear flutter speed beside it); the switched-stiffness law; clipped-optimal control (full
state, sensors); each seed of the given ``train.py --seeds`` experiments; and with
``--yardsticks`` model-predictive control with a perfect model and the clairvoyant
per-episode optimum, started from every other policy's commands, and the per-episode
optimum of a device that can also hold a linear spring (``nes_linear_stiffness``): per
episode the best of none, the linear-spring row's k_n0 at the speed and the k_n0 of the
highest linear flutter speed, each searched from every policy's and the spring-less
optimum's commands, so it is never below the spring-less optimum (all three flown upward
from the lowest speed until the first speed they lose: minutes each). An episode suppresses flutter
if it ends without a structural failure, not growing, and with a pitch peak over its last
3 s below ``--lco-amplitude`` (``nes_env.evaluation.envelope``); a policy's envelope speed
is the highest speed up to which it suppresses every gust at every speed. ``python
scripts/results_tables.py write`` renders the table where a page has ``<!--
results-envelope NAME all -->`` and draws ``docs/figures/NAME.png``.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from device_limits import BEST_PASSIVE, KNOWS, experiment_seeds
from near_mpc import aimed_mpc, parse_objectives
from results_file import begin_results, end_results

from baselines import resolve_policy
from baselines.mpc import MPCController, mpc_placement
from baselines.oracle import episode_optimum
from nes_env.analysis.flutter import flutter_speed
from nes_env.cli.parsing import run_reporting
from nes_env.envs import SEMI_ACTIVE_ID, semi_active_kwargs
from nes_env.evaluation.envelope import (
    at_speed,
    envelope_speed,
    strongest_gusts,
    suppression,
)
from nes_env.evaluation.evaluate import fly
from nes_env.evaluation.suites import load_suite
from nes_env.files import check_output
from nes_env.params import ParameterError, System, check_count, check_value
from nes_env.tasks.config import EnvConfig
from training.seeds import seed_dir

LAWS = ("switched-stiffness", "clipped-optimal", "clipped-optimal-sensors")
LINEAR = "optimized-passive + linear spring k_n0 (a design variable, best per speed)"
LINEAR_KNOWS = "the speed, before the flight (k_n0 chosen per speed, then held)"
ORACLE_LINEAR = ("oracle + linear spring k_n0 (per episode the best of none, the passive "
                 "row's and the highest-flutter-speed spring)")
ORACLE_LINEAR_KNOWS = ("the whole episode before it starts (an oracle), on a device that "
                       "also holds a linear spring chosen for the episode")
# k_n0 = m2 (r ω_f)² for these r: the linear spring tuned below, at and above the bare wing's
# flutter frequency ω_f (r = 0: the cubic NES as it is)
TUNING_RATIOS = (0.0, 0.5, 0.7, 0.85, 1.0, 1.15, 1.3, 1.6, 2.0)
MAX_SPEEDS = 200


def parse_speeds(text: str) -> list[float]:
    """'LOW:HIGH:STEP' (inclusive) or 'U1,U2,...' [m/s], ascending."""
    try:
        if ":" in text:
            low, high, step = (float(x) for x in text.split(":"))
            check_value("speeds step", step, low=1e-3, high=100.0, unit="m/s")
            n = round((high - low) / step) + 1
            speeds = [round(low + k * step, 6) for k in range(n)]
        else:
            speeds = [float(x) for x in text.split(",") if x]
    except ValueError:
        raise ParameterError("speeds", text, "LOW:HIGH:STEP or U1,U2,... in m/s") from None
    if not speeds or len(speeds) > MAX_SPEEDS or speeds != sorted(set(speeds)) \
            or speeds[0] < 1.0 or speeds[-1] > 200.0:
        raise ParameterError("speeds", text, f"1 to {MAX_SPEEDS} ascending speeds in "
                             "[1, 200] m/s")
    return speeds


class Sweep:
    """The gusts, the speeds and the judgement of one envelope."""

    def __init__(self, gusts, speeds, duration, window, lco_amplitude):
        self.gusts, self.speeds, self.duration = gusts, speeds, duration
        self.window, self.lco_amplitude = window, lco_amplitude

    def judge(self, rollouts) -> dict:
        kinds, peaks = zip(*(suppression(r, self.window, self.lco_amplitude)
                             for r in rollouts), strict=True)
        return {"kinds": list(kinds), "peaks": [round(p, 6) for p in peaks],
                "suppressed": sum(k == "suppressed" for k in kinds), "n": len(kinds)}

    def fly_all(self, policy, env_kwargs=None) -> tuple[list[dict], dict]:
        """Every speed in one batch: (per-speed verdicts, speed → the episodes' actions)."""
        scenarios = [sc for u in self.speeds for sc in at_speed(self.gusts, u, self.duration)]
        rollouts = fly(policy, scenarios, env_kwargs=env_kwargs)
        n, out, actions = len(self.gusts), [], {}
        for k, u in enumerate(self.speeds):
            part = rollouts[k * n:(k + 1) * n]
            out.append({"speed": u, **self.judge(part)})
            actions[u] = [r.actions for r in part]
        return out, actions

    @staticmethod
    def envelope_speed(per_speed: list[dict]) -> float | None:
        """The highest speed up to which every gust is suppressed at every speed."""
        return envelope_speed([p["speed"] for p in per_speed],
                              [p["suppressed"] == p["n"] for p in per_speed])

    def row(self, label: str, knows: str, per_speed: list[dict], **extra) -> dict:
        return {"label": label, "knows": knows, "per_speed": per_speed,
                "envelope_speed": self.envelope_speed(per_speed), **extra}


def linear_designs(sweep: Sweep) -> tuple[dict, list[dict]]:
    """The best passive NES with each k_n0 of the grid: (the per-speed best row, the
    designs with their linear flutter speeds and envelopes)."""
    nes = resolve_policy(BEST_PASSIVE).policy
    cfg = EnvConfig.from_kwargs(**semi_active_kwargs(SEMI_ACTIVE_ID, **mpc_placement()))
    wing, model = cfg.wing_params(), cfg.model
    bare = flutter_speed(System(wing, replace(nes, mass_ratio=0.0), model))
    m2 = System(wing, nes, model).m2
    designs, flown = [], []
    for r in TUNING_RATIOS:
        k_n0 = m2 * (r * bare.frequency) ** 2
        design = replace(nes, k_n0=k_n0)
        try:
            u_f = flutter_speed(System(wing, design, model)).speed
        except ValueError:  # no flutter below 100 m/s
            u_f = None
        per_speed, _ = sweep.fly_all(design)
        flown.append(per_speed)
        designs.append({"tuning_ratio": r, "k_n0": k_n0, "flutter_speed": u_f,
                        "envelope_speed": sweep.envelope_speed(per_speed)})
    best = []
    for j in range(len(sweep.speeds)):  # per speed: most suppressed, then the lowest peaks
        k = min(range(len(flown)), key=lambda i: (-flown[i][j]["suppressed"],
                                                 sum(flown[i][j]["peaks"])))
        best.append({**flown[k][j], "k_n0": designs[k]["k_n0"]})
    return sweep.row(LINEAR, LINEAR_KNOWS, best), designs


def spring_candidates(row: dict, designs: list[dict]) -> dict[float, list[float]]:
    """speed → the linear springs k_n0 > 0 [N/m] the oracle's device may hold there besides
    none: the linear-spring row's at that speed and the design with the highest linear
    flutter speed."""
    highest = max((d for d in designs if d["flutter_speed"] is not None),
                  key=lambda d: d["flutter_speed"])["k_n0"]
    return {p["speed"]: sorted({k for k in (p["k_n0"], highest) if k > 0.0})
            for p in row["per_speed"]}


def best_per_episode(optima: dict[float, list]) -> tuple[list[float], list]:
    """k_n0 → one ``EpisodeOptimum`` per episode: per episode the spring whose optimum has the
    highest return (the first on a tie) and its rollout, so the row is at least as good as
    each candidate's, the spring-less oracle's included."""
    springs = list(optima)
    ks = [max(springs, key=lambda k: optima[k][j].total_reward)
          for j in range(len(optima[springs[0]]))]
    return ks, [optima[k][j].rollout for j, k in enumerate(ks)]


def starts_at(speed: float, starts: dict, climbed: dict) -> dict:
    """The commands the optima start from at ``speed``: every policy flown at every speed
    (``starts``: name → speed → its episodes' actions) and every planner that climbed to
    it (``climbed``, the same; a planner stops at the first speed it loses)."""
    begin = {name: acts[speed] for name, acts in starts.items()}
    begin.update((name, acts[speed]) for name, acts in climbed.items() if speed in acts)
    return begin


def climb(sweep: Sweep, fly_at) -> list[dict]:
    """``fly_at(speed)`` → rollouts, upward from the lowest speed until the first speed not
    every gust is suppressed at (that one included)."""
    out = []
    for u in sweep.speeds:
        out.append({"speed": u, **sweep.judge(fly_at(u))})
        if out[-1]["suppressed"] < out[-1]["n"]:
            break
    return out


def envelope(args) -> dict:
    scenarios, version = load_suite(args.suite)
    gusts = strongest_gusts(scenarios, args.gusts)
    speeds = parse_speeds(args.speeds)
    sweep = Sweep(gusts, speeds, args.duration, args.window, args.lco_amplitude)
    t0 = time.perf_counter()
    rows, starts = [], {}
    per_speed, _ = sweep.fly_all(resolve_policy(BEST_PASSIVE))
    rows.append(sweep.row(BEST_PASSIVE, KNOWS[BEST_PASSIVE], per_speed))
    linear, designs = linear_designs(sweep)
    rows.append(linear)
    for law in LAWS:
        per_speed, starts[law] = sweep.fly_all(resolve_policy(law))
        rows.append(sweep.row(law, KNOWS[law], per_speed))
    for folder in args.experiments:
        for s in experiment_seeds(folder):
            label = f"{Path(folder).name} seed {s}"
            per_speed, starts[label] = sweep.fly_all(resolve_policy(seed_dir(Path(folder), s)))
            rows.append(sweep.row(label, "what its run's env observes (a learned agent)",
                                  per_speed, seed=s, experiment=Path(folder).name))
    seconds = {"cheap": round(time.perf_counter() - t0, 1)}
    planners = [*([MPCController()] if args.yardsticks else []),
                *map(aimed_mpc, args.objectives)]
    climbed = {}  # planner → speed → its episodes' actions, where it was flown
    for planner in planners:
        t1 = time.perf_counter()
        name = planner.__name__
        climbed[name] = {}

        def fly_planner(u, planner=planner, actions=climbed[name]):
            rollouts = fly(planner, at_speed(gusts, u, args.duration))
            actions[u] = [r.actions for r in rollouts]
            return rollouts

        rows.append(sweep.row(name, KNOWS["mpc"], climb(sweep, fly_planner),
                              **({"objective": planner.objective} if planner.objective else {})))
        seconds[name] = round(time.perf_counter() - t1, 1)
    if args.yardsticks:
        mpc = planners[0]
        t1 = time.perf_counter()
        oracle_optima = {}

        def fly_oracle(u):
            oracle_optima[u] = episode_optimum(at_speed(gusts, u, args.duration),
                                               starts_at(u, starts, climbed),
                                               env_kwargs=mpc.env_kwargs)
            return [o.rollout for o in oracle_optima[u]]

        rows.append(sweep.row("oracle", KNOWS["oracle"], climb(sweep, fly_oracle)))
        seconds["oracle"] = round(time.perf_counter() - t1, 1)
        t1 = time.perf_counter()
        springs = spring_candidates(linear, designs)
        chosen = {}

        def fly_oracle_linear(u):  # per episode the best spring of the speed's candidates
            flights = at_speed(gusts, u, args.duration)
            begin = starts_at(u, starts, climbed)
            if u not in oracle_optima:  # k_n0 = 0 is the oracle above
                fly_oracle(u)
            begin["oracle"] = [o.rollout.actions for o in oracle_optima[u]]
            optima = {0.0: oracle_optima[u]}
            for k_n0 in springs[u]:
                optima[k_n0] = episode_optimum(flights, begin, env_kwargs={
                    **mpc.env_kwargs, "nes_linear_stiffness": k_n0})
            chosen[u], best = best_per_episode(optima)
            return best

        row = sweep.row(ORACLE_LINEAR, ORACLE_LINEAR_KNOWS, climb(sweep, fly_oracle_linear))
        for p in row["per_speed"]:
            p["k_n0"] = chosen[p["speed"]]
            p["k_n0_candidates"] = [0.0, *springs[p["speed"]]]
        rows.append(row)
        seconds["oracle_linear"] = round(time.perf_counter() - t1, 1)
    seconds["all"] = round(time.perf_counter() - t0, 1)
    return {"suite": args.suite, "suite_version": version,
            "gusts": [{"scenario": g.name, "gust_amplitude": g.gust_amplitude,
                       "gust_length": g.gust_length, "seed": g.seed} for g in gusts],
            "speeds": speeds, "duration": args.duration, "window": args.window,
            "lco_amplitude": args.lco_amplitude, "rows": rows, "linear_designs": designs,
            "seconds": seconds}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="the results file (JSON)")
    p.add_argument("--speeds", default="17:26:0.5", help="LOW:HIGH:STEP or U1,U2,... [m/s]")
    p.add_argument("--suite", default="test", help="whose reset gusts are flown")
    p.add_argument("--gusts", type=int, default=8, help="the strongest N distinct reset gusts")
    p.add_argument("--duration", type=float, default=10.0, help="episode length [s]")
    p.add_argument("--window", type=float, default=3.0,
                   help="the end window judged, and the one before it [s]")
    p.add_argument("--lco-amplitude", type=float, default=0.02,
                   help="the largest pitch peak of a suppressed episode's end [rad]")
    p.add_argument("--experiments", nargs="*", default=[],
                   help="train.py --seeds experiment folders of the semi-active task")
    p.add_argument("--yardsticks", action="store_true",
                   help="also MPC and the per-episode optimum (minutes per speed)")
    p.add_argument("--mpc-objective", action="append", dest="mpc_objective",
                   help="comma-separated KEY=VALUE reward weights (e.g. pitch_weight=30): the "
                        "MPC scoring its plans by them, flown as MPC is; again for another")
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args(argv)
    out = check_output(args.out, overwrite=args.overwrite, name="out", suffix=".json")
    # bad input: one line, before any flight
    scenarios, _ = load_suite(args.suite)
    check_count("gusts", args.gusts, 1, len(scenarios))
    parse_speeds(args.speeds)
    check_value("duration", args.duration, low=1.0, high=120.0, unit="s")
    check_value("window", args.window, low=0.05, high=args.duration / 2, unit="s")
    check_value("lco_amplitude", args.lco_amplitude, low=1e-4, high=1.0, unit="rad")
    for folder in args.experiments:
        experiment_seeds(folder)
    args.objectives = parse_objectives(args.mpc_objective)
    head, t0, metadata = begin_results("flight_envelope.py", out, argv)
    doc = {**head, **envelope(args)}
    for row in doc["rows"]:
        lost = next((f"{p['speed']:g} m/s ({p['suppressed']}/{p['n']})"
                     for p in row["per_speed"] if p["suppressed"] < p["n"]), "none")
        print(f"{row['label'][:60]:>60s}: envelope {row['envelope_speed']} m/s, first lost "
              f"{lost}", flush=True)
    print(f"seconds: {doc['seconds']}")
    end_results(doc, out, t0, metadata, args.overwrite)
    return 0


if __name__ == "__main__":
    code, rc = run_reporting("flight_envelope.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
