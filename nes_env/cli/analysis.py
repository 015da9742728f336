"""The analysis commands of ``nes-env``: ``flutter``, ``simulate``, ``normal-form``,
``bifurcation``, ``fold``, ``figures`` and ``replay``.

Every command takes the same wing/NES options. Bad values exit with status 2 and one line
naming the option; a shooting computation that does not converge exits with status 1 and
one line; never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..analysis.continuation import ShootingError
from ..files import check_output_folder
from ..params import (
    MODELS,
    NES_KEYWORDS,
    WING_PRESETS,
    DivergenceBounds,
    NESParams,
    ParameterError,
    System,
    wing_preset,
)
from ..tasks.config import MIN_NES_MASS_RATIO, RANGES, Range
from .parsing import (
    OneLineParser,
    distinct_outputs,
    figure_path,
    integer,
    option_name,
    output_path,
    parse_amplitudes,
    parse_speeds,
    quiet_pipe,
    ranged,
    real,
    run_command,
)

__all__ = ["add_system_options", "build_parser", "main", "system_from_args"]

# Wing fields that can be overridden from the command line (option = field with '-').
_WING_OVERRIDES = ("cs", "k_h1", "k_h2", "k_theta1", "k_theta2")


def _mass_ratio(text: str) -> float:
    """m2/m1: 0 (no NES) or in [MIN_NES_MASS_RATIO, 1] (a lighter sink is unresolvable)."""
    value = ranged("nes_mass_ratio")(text)
    if 0.0 < value < MIN_NES_MASS_RATIO:
        raise argparse.ArgumentTypeError(f"{text} is invalid: valid range 0 (no NES) or "
                                         f"[{MIN_NES_MASS_RATIO:g}, 1]")
    return value


def add_system_options(parser: argparse.ArgumentParser) -> None:
    """The wing/NES options shared by every command."""
    g = parser.add_argument_group("wing and NES")
    g.add_argument("--wing", choices=sorted(WING_PRESETS), default="subcritical",
                   help="wing preset (default: subcritical, Sect. 5.3)")
    d = NESParams()
    g.add_argument("--nes-mass-ratio", type=_mass_ratio, default=d.mass_ratio,
                   help=f"m2/m1: 0 removes the NES, else in [{MIN_NES_MASS_RATIO:g}, 1] "
                        f"(default {d.mass_ratio})")
    g.add_argument("--nes-location", type=real(), default=d.location,
                   help="d from the elastic axis, positive aft [semichords], on the chord "
                        f"[−1−a, 1−a] (default {d.location})")
    g.add_argument("--nes-stiffness", type=ranged("nes_stiffness"), default=d.k_n2,
                   help=f"cubic stiffness k_n2 [N/m^3] in [0, 1e9] (default {d.k_n2:g})")
    g.add_argument("--nes-damping", type=ranged("nes_damping"), default=d.C_y2,
                   help=f"damping C_y2 [N s/m] in [0, 1e3] (default {d.C_y2})")
    g.add_argument("--nes-linear-stiffness", type=real(0.0, 1e9), default=d.k_n0,
                   help="linear stiffness k_n0 [N/m] in [0, 1e9]; with --nes-stiffness 0 a "
                        "linear tuned-mass damper (default 0)")
    for name in _WING_OVERRIDES:
        r = RANGES[name]
        g.add_argument(option_name(name), type=ranged(name), default=None,
                       help=f"override the preset's {name} in [{r.low:g}, {r.high:g}] "
                            f"{r.unit} (see README glossary)")
    g.add_argument("--model", choices=MODELS, default="exact",
                   help="exact trigonometry (Eqs. 1-3) or small-angle form (Eqs. 10-12)")


def add_figure_options(parser: argparse.ArgumentParser, out_help: str) -> None:
    """--out PNG, --overwrite and --json, as the analysis commands take them."""
    parser.add_argument("--out", metavar="PNG", help=out_help)
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def system_from_args(args: argparse.Namespace) -> System:
    overrides = {n: getattr(args, n) for n in _WING_OVERRIDES if getattr(args, n) is not None}
    nes = NESParams.from_keywords(**{k: getattr(args, k) for k in NES_KEYWORDS.values()})
    wing = wing_preset(args.wing, **overrides)
    lo, hi = wing.nes_location_range
    if not lo - 1e-9 <= nes.location <= hi + 1e-9:  # typed, so refused even without a mass
        raise ParameterError("nes_location", nes.location, f"[{lo:.4f}, {hi:.4f}] (the "
                             "chord, from the elastic axis)", "semichords")
    return System(wing, nes, args.model)


def _cmd_flutter(args: argparse.Namespace) -> dict:
    from ..analysis.flutter import flutter_speed

    system = system_from_args(args)
    paths = {opt: figure_path(opt, getattr(args, opt), args.overwrite)
             for opt in ("eigen_plot", "location_plot")}
    distinct_outputs(**paths)
    result = flutter_speed(system).as_dict()
    if paths["eigen_plot"]:
        from ..analysis.figures import plot_eigenvalues

        result["eigen_plot"] = str(plot_eigenvalues(system, paths["eigen_plot"],
                                                    overwrite=args.overwrite))
    if paths["location_plot"]:
        from ..analysis.figures import plot_flutter_vs_location

        result["location_plot"] = str(plot_flutter_vs_location(system, paths["location_plot"],
                                                               overwrite=args.overwrite))
    if not args.json:
        print(f"flutter speed      U_f = {result['flutter_speed']:.6f} m/s")
        print(f"flutter frequency  ω_f = {result['flutter_frequency']:.6f} rad/s")
        for key in ("eigen_plot", "location_plot"):
            if key in result:
                print(f"wrote {result[key]}")
    return result


def _cmd_simulate(args: argparse.Namespace) -> dict:
    from ..integrate import initial_state, simulate

    system = system_from_args(args)
    record = output_path("record", args.record, args.overwrite)
    if record is not None and record.suffix != ".rrd":
        raise ParameterError("record", args.record, "a file name ending in .rrd")
    y0 = initial_state(args.h0, args.theta0, args.y20, args.h_dot0, args.theta_dot0,
                       args.y2_dot0)
    traj = simulate(system, args.speed, y0, args.duration, dt=args.dt, integrator=args.integrator)
    result = traj.summary()
    if record is not None:
        from ..recording import RrdRecorder
        from ..recording.episode import episode_from_trajectory

        with RrdRecorder(record, overwrite=args.overwrite) as rec:
            start = {k: getattr(args, k) for k in ("h0", "theta0", "y20", "h_dot0",
                                                   "theta_dot0", "y2_dot0") if getattr(args, k)}
            command = "nes-env simulate " + " ".join(f"--{k.replace('_', '-')} {v:g}"
                                                     for k, v in start.items())
            rec.record(episode_from_trajectory(system, traj, meta={
                "command": command.strip(), "integrator": args.integrator,
                "dt": args.dt, "duration": args.duration, **start}))
        result["record"] = str(record)
    if not args.json:
        units = {"rms_h": "m", "rms_theta": "rad", "amp_h": "m", "amp_theta": "rad", "t_end": "s"}
        for k, v in result.items():
            print(f"{k:10s} {v:.6g} {units.get(k, '')}" if isinstance(v, float)
                  else f"{k:10s} {v}")
    return result


def _cmd_replay(args: argparse.Namespace) -> dict | None:
    import os
    import subprocess

    from ..recording import summarize

    path = Path(args.path)
    if not path.is_file():
        raise ParameterError("path", args.path, "an existing .rrd file")
    if not args.summary:
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ValueError("no display to open the viewer on: use --summary (headless)")
        subprocess.Popen([sys.executable, "-m", "rerun", str(path)])
        args.json = False
        return None
    rows = summarize(path)
    if not args.json:
        print(f"{'recording':34s} {'episode':>7s} {'seed':>6s} {'speed':>7s} {'steps':>6s} "
              f"{'return':>10s} {'RMS θ':>8s} {'RMS h':>9s}  termination   (RMS: final "
              "quarter)")
        for r in rows:
            def fmt(v, width, spec=""):
                return format(v, f"{width}{spec}") if v is not None else "-".rjust(width)
            print(f"{r['recording_id']:34s} {fmt(r['episode'], 7)} {fmt(r['seed'], 6)} "
                  f"{fmt(r['speed'], 7, '.3f')} {fmt(r['length'], 6)} "
                  f"{fmt(r['return'], 10, '.3f')} {r['rms_theta']:8.5f} {r['rms_h']:9.6f}  "
                  f"{r['termination'] or '-'}")
    return {"recordings": rows}


def _cmd_normal_form(args: argparse.Namespace) -> dict:
    from ..analysis.normal_form import hopf_normal_form, l1_polynomial

    system = system_from_args(args)
    nf = hopf_normal_form(system)
    result = {"flutter_speed": nf.flutter_speed, "frequency": nf.frequency, "l1": nf.l1,
              "dre_du": nf.dre_du, "type": nf.type, "coefficients": l1_polynomial(system),
              "with_nes": nf.with_nes}
    if nf.with_nes:
        result["zero_mode_forcing"] = nf.zero_mode_forcing
        result["note"] = ("NES without linear stiffness: l1 of the oscillatory pair with the "
                          "zero (free NES) mode projected out; zero_mode_forcing is the "
                          "dropped quadratic forcing of that mode")
    if not args.json:
        print(f"flutter speed U_f = {nf.flutter_speed:.6f} m/s, ω = {nf.frequency:.4f} rad/s")
        print(f"l1 = {nf.l1:.6g} ({nf.type}), d Re λ / dU = {nf.dre_du:.6g} 1/(m/s · s)")
        for k, v in result["coefficients"].items():
            print(f"  {k:16s} {v: .6g}")
        if nf.with_nes:
            print(result["note"])
    return result


_POSITIONAL = ("path",)  # arguments given without an option name
# The second parameters a fold of cycles can be continued in (wing and NES fields), each
# with the range a continuation may sweep it over (the env keywords' where they have one).
FOLD_RANGES = {
    "cs": RANGES["cs"], "k_h1": RANGES["k_h1"], "k_h2": RANGES["k_h2"],
    "k_theta1": RANGES["k_theta1"], "k_theta2": RANGES["k_theta2"],
    "C_h": Range(0.0, 1e4, "kg/s"), "C_theta": Range(0.0, 1e3, "kg m²/s"),
    "k_n2": RANGES["nes_stiffness"], "C_y2": RANGES["nes_damping"],
    "k_n0": Range(0.0, 1e9, "N/m"),
}
FOLD_PARAMETERS = tuple(FOLD_RANGES)
# A sweep flies every speed up and down for each amplitude: at most this much simulated time.
MAX_SWEEP_SECONDS = 1e6


# A closed-loop diagram steps the policy every control step: at most this much simulated
# time (start branch and sweeps together; 12–22 m/s in 0.1 m/s steps is 1.8e4 s).
MAX_CLOSED_LOOP_SECONDS = 2e5


def _system_options_given(args: argparse.Namespace) -> list[str]:
    """The wing/NES options set to something other than their defaults."""
    parser = argparse.ArgumentParser()
    add_system_options(parser)
    defaults = vars(parser.parse_args([]))
    return [k for k, v in defaults.items() if getattr(args, k) != v]


def _cmd_closed_loop(args: argparse.Namespace, speeds, out) -> dict:
    """``bifurcation --policy``: the diagram with the policy in the loop."""

    given = _system_options_given(args)
    if given:
        raise ParameterError(given[0], getattr(args, given[0]), "its default with --policy "
                             "(the policy's task fixes the wing and the NES: its run's "
                             "config.json, its law's file)")
    if args.continuation:
        raise ParameterError("continuation", True, "off with --policy (continuation is for "
                             "the passive wing; the closed loop is swept)")
    amplitudes = parse_amplitudes(args.amplitudes or "0.01,0.3")
    settle = 20.0 if args.settle is None else args.settle
    flown = 3 * len(speeds) * len(amplitudes) * (settle + args.window)
    if flown > MAX_CLOSED_LOOP_SECONDS:
        raise ParameterError("speeds", args.speeds, f"a closed-loop diagram of at most "
                             f"{MAX_CLOSED_LOOP_SECONDS:g} simulated seconds (speeds × "
                             f"amplitudes × 3 × (settle + window) = {flown:g} s): fewer speeds "
                             f"or amplitudes, or shorter windows")
    from baselines import resolve_policy

    from ..evaluation.closed_loop import closed_loop_sweep

    diagram = closed_loop_sweep(resolve_policy(args.policy), speeds, amplitudes=amplitudes,
                                settle=settle,
                                window=args.window)
    result = diagram.as_dict()
    if out is not None:
        result["figure"] = str(diagram.save(out, overwrite=args.overwrite))
    if not args.json:
        _print_points(diagram.points)
        s = result["summary"]

        def f(v, unit=""):
            return "none in the grid" if v is None else f"{v:g}{unit}"
        print(f"flutter onset (a small disturbance does not decay): {f(s['flutter_onset'])} "
              f"m/s, never decays from {f(s['stable_above'])} m/s; a large one grows from "
              f"{f(s['large_grows_from'])} m/s; bistable from {f(s['bistable_from'])} m/s "
              f"(width {f(s['bistable_width'], ' m/s')}); device work per cycle on the "
              f"oscillating points: injected {f(s['injected_per_cycle'], ' J/m')}, absorbed "
              f"{f(s['absorbed_per_cycle'], ' J/m')}")
    return result


def _print_points(points) -> None:
    print(f"{'branch':12s} {'U [m/s]':>8s} {'kind':>10s} {'stable':>6s} {'RMS θ':>9s} "
          f"{'RMS h':>9s} {'amp θ':>9s}")
    for p in points:
        def f(v):
            return "-" if v is None else f"{v:9.5f}"
        print(f"{p.branch:12s} {p.speed:8.3f} {p.kind:>10s} {p.stable!s:>6s} "
              f"{f(p.rms_theta)} {f(p.rms_h)} {f(p.amp_theta)}")


def _cmd_bifurcation(args: argparse.Namespace) -> dict:
    from ..analysis.bifurcation import sweep
    from ..analysis.figures import plot_bifurcation

    speeds = parse_speeds(args.speeds)
    out = figure_path("out", args.out, args.overwrite)
    if args.policy is not None:
        return _cmd_closed_loop(args, speeds, out)
    system = system_from_args(args)
    amplitudes = parse_amplitudes(args.amplitudes or "0.01")
    args.settle = 60.0 if args.settle is None else args.settle
    flown = 2 * len(speeds) * len(amplitudes) * (args.settle + args.window)
    if flown > MAX_SWEEP_SECONDS:
        raise ParameterError("speeds", args.speeds, f"a sweep of at most {MAX_SWEEP_SECONDS:g} "
                             f"simulated seconds (speeds × amplitudes × 2 × (settle + window) "
                             f"= {flown:g} s): fewer speeds or amplitudes, or shorter windows")
    points = sweep(system, speeds, amplitudes=amplitudes, settle=args.settle,
                   window=args.window)
    changes = []
    if args.continuation:
        from ..analysis.continuation import diagram_branch

        branch, changes = diagram_branch(system, u_min=float(speeds[0]),
                                         u_max=float(speeds[-1]))
        points += branch
    result = {"points": [p.as_dict() for p in points]}
    if args.continuation:
        result["stability_changes"] = [
            {"speed": c.speed, "kind": c.kind, "amp_theta": c.orbit.amp_theta,
             "period": c.orbit.period} for c in changes]
    if out is not None:
        title = (f"{args.wing} wing, NES {100 * args.nes_mass_ratio:g} % at d = "
                 f"{args.nes_location:g} b" if system.nes.active else f"{args.wing} wing, no NES")
        result["figure"] = str(plot_bifurcation(points, out, title=title,
                                                with_nes=system.nes.active, changes=changes,
                                                overwrite=args.overwrite))
    if not args.json:
        _print_points(points)
        for c in changes:
            print(f"stability change: {c.kind:15s} at U = {c.speed:.5f} m/s "
                  f"(θ amplitude {c.orbit.amp_theta:.4f} rad, period {c.orbit.period:.4f} s)")
        if out is not None:
            print(f"wrote {out}")
    return result


def _cmd_fold(args: argparse.Namespace) -> dict:
    from ..analysis.continuation import continue_orbits, folds
    from ..analysis.fold_curves import continue_fold, with_parameter

    system = system_from_args(args)
    out = figure_path("out", args.out, args.overwrite)
    try:
        p_lo, p_hi = (float(v) for v in args.range.split(":"))
    except ValueError:
        raise ParameterError("range", args.range, "LOW:HIGH") from None
    valid = FOLD_RANGES[args.parameter]
    if not (math.isfinite(p_lo) and math.isfinite(p_hi) and p_lo < p_hi
            and valid.low <= p_lo and p_hi <= valid.high):
        raise ParameterError("range", args.range, f"LOW:HIGH with {valid.low:g} ≤ LOW < HIGH "
                             f"≤ {valid.high:g} ({args.parameter}'s range, {valid.unit})")
    if args.parameter in ("k_n2", "C_y2", "k_n0") and not system.nes.active:
        raise ParameterError("parameter", args.parameter, "a wing field without an NES "
                             "(--nes-mass-ratio 0)")
    for value in (p_lo, p_hi):
        try:
            with_parameter(system, args.parameter, value)
        except ParameterError as err:
            raise ParameterError("range", args.range, f"values where {err.name} is valid: "
                                 f"{err.valid}") from None
    orbits = continue_orbits(system, u_min=1.0, u_max=60.0)
    speeds = [orbits[i].speed for i in folds(orbits)]
    if not -len(speeds) <= args.fold < len(speeds):
        raise ParameterError("fold", args.fold, f"{-len(speeds)}..{len(speeds) - 1}: the "
                             f"branch folds at U = {[round(u, 3) for u in speeds]} m/s")
    up, down = (continue_fold(system, orbits, args.parameter, p_lo, p_hi, ds=args.ds,
                              direction=d, max_points=args.max_points, fold=args.fold)
                for d in (1, -1))
    points = down[::-1][:-1] + up  # in order along the curve (which may turn at a cusp)
    result = {"parameter": args.parameter, "fold": args.fold, "folds": speeds,
              "points": [{"speed": p.speed, "parameter": p.parameter, "period": p.period,
                          "amp_theta": p.amp_theta} for p in points]}
    if out is not None:
        from ..plotting import save_figure, subplots

        fig, ax = subplots(figsize=(5.5, 4), constrained_layout=True)
        ax.plot([p.parameter for p in points], [p.speed for p in points], "k-")
        ax.set_xlabel(args.parameter)
        ax.set_ylabel("fold speed U [m/s]")
        result["figure"] = str(save_figure(fig, out, overwrite=args.overwrite, dpi=120,
                                           title="fold of cycles"))
    if not args.json:
        for p in points:
            print(f"{args.parameter} = {p.parameter:10.5g}   U_fold = {p.speed:8.4f} m/s   "
                  f"θ amplitude {p.amp_theta:.4f} rad")
    return result


def _cmd_figures(args: argparse.Namespace) -> dict:
    from ..analysis.figures import paper_figures

    out = check_output_folder(args.out, overwrite=args.overwrite, name="out")
    paths = paper_figures(out, settle=args.settle, overwrite=args.overwrite)
    if not args.json:
        for p in paths:
            print(f"wrote {p}")
    return {"figures": [str(p) for p in paths]}


def build_parser(prog: str = "nes-env") -> argparse.ArgumentParser:
    parser = OneLineParser(prog=prog, description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    p = sub.add_parser("flutter", help="linear flutter speed and frequency")
    add_system_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--eigen-plot", metavar="PNG", help="save Fig. 3 (eigenvalues vs U)")
    p.add_argument("--location-plot", metavar="PNG",
                   help="save Fig. 4 (U_f vs NES location for 1/3/5 %% mass, 3 dampings)")
    p.add_argument("--overwrite", action="store_true", help="replace existing output files")
    p.set_defaults(run=_cmd_flutter)

    p = sub.add_parser("simulate", help="integrate one response")
    add_system_options(p)
    p.add_argument("--speed", type=ranged("speed_range"), required=True,
                   help="flight speed U [m/s] in [1, 100]")
    bounds = DivergenceBounds().as_array()  # an initial state inside the kernel's bounds
    for name, unit, bound in zip(("h0", "theta0", "y20", "h_dot0", "theta_dot0", "y2_dot0"),
                                 ("m", "rad", "m", "m/s", "rad/s", "m/s"), bounds, strict=True):
        p.add_argument(option_name(name), type=real(-bound, bound, unit=unit), default=0.0,
                       help=f"initial {name[:-1]} [{unit}] in [{-bound:g}, {bound:g}] "
                            "(default 0)")
    p.add_argument("--duration", type=real(0.0, 3600.0, low_open=True, unit="s"),
                   default=10.0, help="simulated time [s] in (0, 3600] (default 10)")
    p.add_argument("--dt", type=real(1e-5, 0.05, unit="s"), default=1e-3,
                   help="RK4 step / output step [s] in [1e-5, 0.05]; at most 2e6 steps")
    p.add_argument("--integrator", choices=("rk4", "dop853"), default="rk4")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--record", metavar="RRD", help="record the response to a rerun .rrd file")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --record file")
    p.set_defaults(run=_cmd_simulate)

    p = sub.add_parser("normal-form", help="Hopf normal form at the flutter point (l1, type)")
    add_system_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=_cmd_normal_form)

    p = sub.add_parser("bifurcation", help="bifurcation diagram: sweeps up/down, continuation")
    add_system_options(p)
    p.add_argument("--speeds", required=True, metavar="START:STOP:STEP", help="speeds [m/s]")
    p.add_argument("--amplitudes", default=None,
                   help="initial pitch amplitudes θ0 [rad] of the sweep chains (default 0.01; "
                        "with --policy 0.01,0.3)")
    p.add_argument("--settle", type=real(0.01, 600.0, unit="s"), default=None,
                   help="settling time per speed [s] in [0.01, 600] (default 60; with --policy "
                        "20)")
    p.add_argument("--policy", default=None, metavar="POLICY",
                   help="the closed loop: a train.py run folder, an rl_zoo3 experiment folder, "
                        "a model .zip, or a named passive NES or semi-active law (as "
                        "`python -m baselines evaluate --policy` takes it)")
    p.add_argument("--window", type=real(0.1, 600.0, unit="s"), default=10.0,
                   help="measured window per speed [s] in [0.1, 600] (default 10)")
    p.add_argument("--continuation", action="store_true",
                   help="also continue the LCO branch from the Hopf point (shooting)")
    add_figure_options(p, "save the diagram")
    p.set_defaults(run=_cmd_bifurcation)

    p = sub.add_parser("fold", help="continue the fold of cycles in (U, a second parameter)")
    add_system_options(p)
    p.add_argument("--parameter", default="cs", choices=FOLD_PARAMETERS,
                   help="the second parameter: a wing or NES field (default cs)")
    p.add_argument("--range", default="0:0.3", metavar="LOW:HIGH",
                   help="range of the second parameter, LOW < HIGH (default 0:0.3)")
    p.add_argument("--fold", type=integer(-100, 100), default=0,
                   help="which fold along the branch from U_f: 0 the first (default), "
                        "-1 the last")
    p.add_argument("--max-points", type=integer(1, 1000), default=60,
                   help="points each way, in [1, 1000] (default 60)")
    p.add_argument("--ds", type=real(0.0, 1.0, low_open=True), default=0.05,
                   help="arclength step in (x0, T, U, parameter), in (0, 1] (default 0.05)")
    add_figure_options(p, "save the fold curve")
    p.set_defaults(run=_cmd_fold)

    p = sub.add_parser("figures", help="reproduce the paper's Figs. 3-7 and 10-13 as PNG")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--settle", type=real(0.01, 600.0, unit="s"), default=60.0,
                   help="settling time per speed [s] in [0.01, 600]")
    p.add_argument("--overwrite", action="store_true", help="write into a non-empty folder")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=_cmd_figures)

    p = sub.add_parser("replay", help="open a recorded .rrd in the rerun viewer, or summarise it")
    p.add_argument("path", help="a .rrd file written by nes-env")
    p.add_argument("--summary", action="store_true",
                   help="list the recordings with RMS pitch/plunge (headless)")
    p.add_argument("--json", action="store_true", help="with --summary: print JSON")
    p.set_defaults(run=_cmd_replay)
    return parser


@quiet_pipe
def main(argv: Sequence[str] | None = None, prog: str = "nes-env") -> int:
    """Run one analysis command (``argv`` starts with its name)."""
    code, result, args = run_command(build_parser(prog), argv, prog, failures=(
        ShootingError, FloatingPointError, np.linalg.LinAlgError), positional=_POSITIONAL)
    if code is not None:
        return code
    if args.json and result is not None:
        print(json.dumps(result))
    return 0
