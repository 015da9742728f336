"""The ``nes-env`` command line: ``flutter``, ``simulate``, ``normal-form``,
``bifurcation``, ``fold``, ``figures`` and ``replay``.

Every command takes the same wing/NES options. Bad values exit with status 2 and one line
naming the option; a shooting computation that does not converge exits with status 1 and
one line; never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from .analysis.continuation import ShootingError
from .files import check_output
from .params import (
    MODELS,
    NES_KEYWORDS,
    WING_PRESETS,
    NESParams,
    ParameterError,
    System,
    wing_preset,
)

__all__ = ["build_parser", "main", "system_from_args"]

# Wing fields that can be overridden from the command line (option = field with '-').
_WING_OVERRIDES = ("cs", "k_h1", "k_h2", "k_theta1", "k_theta2")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage dump
        self.exit(2, f"{self.prog}: error: {message}\n")


def option_name(parameter: str) -> str:
    """The command-line option that sets a parameter (``nes_location`` → ``--nes-location``)."""
    return "--" + parameter.replace("_", "-")


def add_system_options(parser: argparse.ArgumentParser) -> None:
    """The wing/NES options shared by every command."""
    g = parser.add_argument_group("wing and NES")
    g.add_argument("--wing", choices=sorted(WING_PRESETS), default="subcritical",
                   help="wing preset (default: subcritical, Sect. 5.3)")
    d = NESParams()
    g.add_argument("--nes-mass-ratio", type=float, default=d.mass_ratio,
                   help=f"m2/m1; 0 removes the NES (default {d.mass_ratio})")
    g.add_argument("--nes-location", type=float, default=d.location,
                   help="d from the elastic axis, positive aft [semichords] "
                        f"(default {d.location})")
    g.add_argument("--nes-stiffness", type=float, default=d.k_n2,
                   help=f"cubic stiffness k_n2 [N/m^3] (default {d.k_n2:g})")
    g.add_argument("--nes-damping", type=float, default=d.C_y2,
                   help=f"damping C_y2 [N s/m] (default {d.C_y2})")
    g.add_argument("--nes-linear-stiffness", type=float, default=d.k_n0,
                   help="linear stiffness k_n0 [N/m]; with --nes-stiffness 0 a linear tuned-mass "
                        "damper (default 0)")
    for name in _WING_OVERRIDES:
        g.add_argument(option_name(name), type=float, default=None,
                       help=f"override the preset's {name} (see README glossary)")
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
    return System(wing_preset(args.wing, **overrides), nes, args.model)


def _output_path(option: str, path: str | None, overwrite: bool,
                 suffix: str | None = None) -> Path | None:
    """A new, writable output file, checked before any computation; an existing one only
    with ``--overwrite`` (nothing lost silently)."""
    if path is None:
        return None
    return check_output(path, overwrite=overwrite, name=option, suffix=suffix)


def _cmd_flutter(args: argparse.Namespace) -> dict:
    from .analysis.flutter import flutter_speed

    system = system_from_args(args)
    paths = {opt: _output_path(opt, getattr(args, opt), args.overwrite)
             for opt in ("eigen_plot", "location_plot")}
    result = flutter_speed(system).as_dict()
    if paths["eigen_plot"]:
        from .analysis.figures import plot_eigenvalues

        result["eigen_plot"] = str(plot_eigenvalues(system, paths["eigen_plot"],
                                                    overwrite=args.overwrite))
    if paths["location_plot"]:
        from .analysis.figures import plot_flutter_vs_location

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
    from .integrate import initial_state, simulate

    system = system_from_args(args)
    record = _output_path("record", args.record, args.overwrite)
    if record is not None and record.suffix != ".rrd":
        raise ParameterError("record", args.record, "a file name ending in .rrd")
    y0 = initial_state(args.h0, args.theta0, args.y20, args.h_dot0, args.theta_dot0,
                       args.y2_dot0)
    traj = simulate(system, args.speed, y0, args.duration, dt=args.dt, integrator=args.integrator)
    result = traj.summary()
    if record is not None:
        from .recording import RrdRecorder
        from .recording.episode import episode_from_trajectory

        with RrdRecorder(record, overwrite=args.overwrite) as rec:
            rec.record(episode_from_trajectory(system, traj, meta={"integrator": args.integrator}))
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

    from .recording import summarize

    path = Path(args.path)
    if not path.exists():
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
    from .analysis.normal_form import hopf_normal_form, l1_polynomial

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


def _parse_speeds(text: str):
    import numpy as np

    try:
        start, stop, step = (float(v) for v in text.split(":"))
    except ValueError:
        raise ParameterError("speeds", text, "START:STOP:STEP in m/s") from None
    if not (0 < start < stop and step > 0) or (stop - start) / step > 10_000:
        raise ParameterError("speeds", text, "0 < START < STOP, STEP > 0, ≤ 10000 speeds")
    return np.arange(start, stop + 0.5 * step, step)


def _cmd_bifurcation(args: argparse.Namespace) -> dict:
    from .analysis.bifurcation import sweep
    from .analysis.figures import plot_bifurcation

    system = system_from_args(args)
    speeds = _parse_speeds(args.speeds)
    out = _output_path("out", args.out, args.overwrite)
    try:
        amplitudes = [float(a) for a in args.amplitudes.split(",")]
    except ValueError:
        raise ParameterError("amplitudes", args.amplitudes, "comma-separated θ0 [rad]") from None
    for name in ("settle", "window"):
        if not getattr(args, name) > 0:
            raise ParameterError(name, getattr(args, name), "(0, ∞) s")
    points = sweep(system, speeds, amplitudes=amplitudes, settle=args.settle,
                   window=args.window)
    changes = []
    if args.continuation:
        from .analysis.continuation import diagram_branch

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
        print(f"{'branch':12s} {'U [m/s]':>8s} {'kind':>10s} {'stable':>6s} {'RMS θ':>9s} "
              f"{'RMS h':>9s} {'amp θ':>9s}")
        for p in points:
            def f(v):
                return "-" if v is None else f"{v:9.5f}"
            print(f"{p.branch:12s} {p.speed:8.3f} {p.kind:>10s} {p.stable!s:>6s} "
                  f"{f(p.rms_theta)} {f(p.rms_h)} {f(p.amp_theta)}")
        for c in changes:
            print(f"stability change: {c.kind:15s} at U = {c.speed:.5f} m/s "
                  f"(θ amplitude {c.orbit.amp_theta:.4f} rad, period {c.orbit.period:.4f} s)")
        if out is not None:
            print(f"wrote {out}")
    return result


def _cmd_fold(args: argparse.Namespace) -> dict:
    from .analysis.continuation import continue_orbits, folds
    from .analysis.fold_curves import continue_fold, with_parameter

    system = system_from_args(args)
    out = _output_path("out", args.out, args.overwrite)
    try:
        p_lo, p_hi = (float(v) for v in args.range.split(":"))
    except ValueError:
        raise ParameterError("range", args.range, "LOW:HIGH") from None
    try:
        with_parameter(system, args.parameter, 0.0)
    except ValueError:
        raise ParameterError("parameter", args.parameter,
                             "a WingParams or NESParams field (cs, k_theta2, C_y2, ...)") from None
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
        from .analysis.figures import _pyplot, _save

        plt = _pyplot()
        fig, ax = plt.subplots(figsize=(5.5, 4), constrained_layout=True)
        ax.plot([p.parameter for p in points], [p.speed for p in points], "k-")
        ax.set_xlabel(args.parameter)
        ax.set_ylabel("fold speed U [m/s]")
        result["figure"] = str(_save(fig, out, "fold of cycles", args.overwrite))
    if not args.json:
        for p in points:
            print(f"{args.parameter} = {p.parameter:10.5g}   U_fold = {p.speed:8.4f} m/s   "
                  f"θ amplitude {p.amp_theta:.4f} rad")
    return result


def _cmd_figures(args: argparse.Namespace) -> dict:
    from .analysis.figures import paper_figures

    out = Path(args.out)
    if out.exists() and any(out.iterdir()) and not args.overwrite:
        raise ParameterError("out", args.out, "an empty or new folder (or --overwrite)")
    paths = paper_figures(out, settle=args.settle, overwrite=args.overwrite)
    if not args.json:
        for p in paths:
            print(f"wrote {p}")
    return {"figures": [str(p) for p in paths]}


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="nes-env", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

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
    p.add_argument("--speed", type=float, required=True, help="flight speed U [m/s]")
    for name, unit in (("h0", "m"), ("theta0", "rad"), ("y20", "m"), ("h_dot0", "m/s"),
                       ("theta_dot0", "rad/s"), ("y2_dot0", "m/s")):
        p.add_argument(option_name(name), type=float, default=0.0,
                       help=f"initial {name[:-1]} [{unit}] (default 0)")
    p.add_argument("--duration", type=float, default=10.0, help="simulated time [s] (default 10)")
    p.add_argument("--dt", type=float, default=1e-3, help="RK4 step / output step [s]")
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
    p.add_argument("--amplitudes", default="0.01",
                   help="initial pitch amplitudes θ0 [rad] of the sweep chains (default 0.01)")
    p.add_argument("--settle", type=float, default=60.0, help="settling time per speed [s]")
    p.add_argument("--window", type=float, default=10.0, help="measured window per speed [s]")
    p.add_argument("--continuation", action="store_true",
                   help="also continue the LCO branch from the Hopf point (shooting)")
    add_figure_options(p, "save the diagram")
    p.set_defaults(run=_cmd_bifurcation)

    p = sub.add_parser("fold", help="continue the fold of cycles in (U, a second parameter)")
    add_system_options(p)
    p.add_argument("--parameter", default="cs",
                   help="the second parameter: a wing or NES field (default cs)")
    p.add_argument("--range", default="0:0.3", metavar="LOW:HIGH",
                   help="range of the second parameter (default 0:0.3)")
    p.add_argument("--fold", type=int, default=0,
                   help="which fold along the branch from U_f: 0 the first (default), "
                        "-1 the last")
    p.add_argument("--max-points", type=int, default=60, help="points each way (default 60)")
    p.add_argument("--ds", type=float, default=0.05,
                   help="arclength step in (x0, T, U, parameter) (default 0.05)")
    add_figure_options(p, "save the fold curve")
    p.set_defaults(run=_cmd_fold)

    p = sub.add_parser("figures", help="reproduce the paper's Figs. 3-7 and 10-13 as PNG")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--settle", type=float, default=60.0, help="settling time per speed [s]")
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


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result = args.run(args)
    except ParameterError as err:
        print(f"nes-env {args.command}: error: {option_name(err.name)}: {err}", file=sys.stderr)
        return 2
    except ValueError as err:
        print(f"nes-env {args.command}: error: {err}", file=sys.stderr)
        return 2
    except (FileExistsError, FileNotFoundError) as err:
        print(f"nes-env {args.command}: error: {err}", file=sys.stderr)
        return 2
    except ShootingError as err:  # valid input, but the computation did not converge
        print(f"nes-env {args.command}: failed: {err}", file=sys.stderr)
        return 1
    if args.json and result is not None:
        print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
