"""What every command of the command line shares: one-line argument errors, typed and
bounded option values, output paths checked before any computation, and the one place
that turns an exception into one line and an exit code (2: bad input, 1: a valid
computation that failed)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from ..files import check_output
from ..params import ParameterError, check_value
from ..tasks.config import RANGES

__all__ = ["OneLineParser", "distinct_outputs", "figure_path", "integer", "option_name",
           "output_path", "parse_amplitudes", "parse_speeds", "quiet_pipe", "ranged", "real",
           "run_command", "run_reporting"]


class OneLineParser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2, no usage dump)."""

    def error(self, message: str) -> None:
        self.exit(2, f"{self.prog}: error: {message}\n")

    def parse_or_code(self, argv):
        """The parsed arguments, or the exit code argparse chose (0 after --help, 2 after
        its one-line error) — so a command's ``main`` returns a code instead of exiting."""
        try:
            return self.parse_args(argv)
        except SystemExit as stop:
            return int(stop.code or 0)

    def parse_known_args(self, args=None, namespace=None):
        # argparse drops a value "--" given as --option=-- and passes the option no value at
        # all (not even through its type): refuse it here
        for a in (sys.argv[1:] if args is None else args):
            if isinstance(a, str) and a.startswith("--") and a.endswith("=--"):
                self.error(f"argument {a.split('=')[0]}: expected a value, got '--'")
        parsed, rest = super().parse_known_args(args, namespace)
        # an empty value is never "not given": --run-dir= or --resume '' is refused, not
        # taken as the default (which for --resume would start a full run)
        for action in self._actions:
            value = getattr(parsed, action.dest, None)
            empty = value == "" or (isinstance(value, list) and "" in value)
            if action.option_strings and empty and action.default != value:
                self.error(f"argument {action.option_strings[0]}: expected a value, got ''")
        return parsed, rest


def real(low: float = -math.inf, high: float = math.inf, *, low_open: bool = False,
         unit: str = ""):
    """An argparse type: a finite number in the interval (one line naming it otherwise)."""
    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        try:
            return check_value("value", x, low=low, high=high, low_open=low_open, unit=unit)
        except ParameterError as err:
            raise argparse.ArgumentTypeError(f"{text} is invalid: valid range {err.valid}"
                                             + (f" {unit}" if unit else "")) from None
    return parse


def integer(low: int, high: int):
    """An argparse type: an integer in [low, high]."""
    def parse(text: str) -> int:
        try:
            k = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not low <= k <= high:
            raise argparse.ArgumentTypeError(f"{k} is invalid: valid range [{low}, {high}]")
        return k
    return parse


def ranged(name: str):
    """The argparse type of a keyword with a range in RANGES."""
    r = RANGES[name]
    return real(r.low, r.high, low_open=r.low_open, unit=r.unit)


def option_name(parameter: str) -> str:
    """The command-line option that sets a parameter (``nes_location`` → ``--nes-location``)."""
    return "--" + parameter.replace("_", "-")


def output_path(option: str, path: str | None, overwrite: bool,
                suffix: str | tuple[str, ...] | None = None) -> Path | None:
    """A new, writable output file, checked before any computation (None if not asked for);
    an existing one only with ``--overwrite`` (nothing lost silently)."""
    if path is None:
        return None
    return check_output(path, overwrite=overwrite, name=option, suffix=suffix)


def figure_path(option: str, path: str | None, overwrite: bool) -> Path | None:
    """:func:`output_path` for a figure: a format matplotlib writes (.png, .pdf, .svg, ...),
    checked before the figure is computed."""
    from ..plotting import figure_suffixes

    return output_path(option, path, overwrite, figure_suffixes())


def distinct_outputs(**paths: Path | None) -> None:
    """Refuse two output options naming one file (the second would replace the first)."""
    seen: dict[Path, str] = {}
    for option, path in paths.items():
        if path is None:
            continue
        key = path.resolve()
        if key in seen:
            raise ParameterError(option, str(path), f"a path other than --"
                                 f"{seen[key].replace('_', '-')}'s")
        seen[key] = option


def parse_speeds(text: str):
    """``START:STOP:STEP`` [m/s] as the speeds of a diagram, or a ParameterError naming
    ``speeds``."""
    try:
        start, stop, step = (float(v) for v in text.split(":"))
    except ValueError:
        raise ParameterError("speeds", text, "START:STOP:STEP in m/s") from None
    valid = "START:STOP:STEP with 1 ≤ START < STOP ≤ 100 m/s, STEP > 0, ≤ 1000 speeds"
    if not all(math.isfinite(v) for v in (start, stop, step)) or not (
            1.0 <= start < stop <= 100.0 and step > 0) or (stop - start) / step > 999:
        raise ParameterError("speeds", text, valid)
    return np.arange(start, stop + 0.5 * step, step)


def parse_amplitudes(text: str) -> list[float]:
    """Comma-separated initial pitch amplitudes [rad], or a ParameterError."""
    valid = "1 to 10 comma-separated θ0 in (0, 3] rad"
    try:
        values = [float(a) for a in text.split(",")]
    except ValueError:
        raise ParameterError("amplitudes", text, valid) from None
    if not 1 <= len(values) <= 10 or not all(math.isfinite(v) and 0 < v <= 3 for v in values):
        raise ParameterError("amplitudes", text, valid)
    return values


def run_reporting(prog: str, fn, *, failures: tuple = (), positional: tuple = ()):
    """Call ``fn()``; return (None, its result), or (exit code, None) after one line on
    stderr: 2 for bad input (a ParameterError names its option; other bad values, files
    that cannot be read or written), 1 for a valid computation that failed (``failures``)."""
    try:
        return None, fn()
    except ParameterError as err:
        where = err.name if err.name in positional else option_name(err.name)
        print(f"{prog}: error: {where}: {err}", file=sys.stderr)
    except failures as err:
        print(f"{prog}: failed: {type(err).__name__}: {_one_line(err)}", file=sys.stderr)
        return 1, None
    except BrokenPipeError:  # the reader went away: quiet_pipe ends the command
        raise
    except (ValueError, OSError) as err:  # bad values; files that cannot be read or written
        print(f"{prog}: error: {_one_line(err)}", file=sys.stderr)
    return 2, None


def run_command(parser: OneLineParser, argv, prog: str, *, failures: tuple = (),
                positional: tuple = ()):
    """Parse ``argv`` (a subcommand that sets ``run``) and run it through
    :func:`run_reporting`: (exit code or None, the result, the parsed arguments)."""
    args = parser.parse_or_code(argv)
    if isinstance(args, int):
        return args, None, None
    code, result = run_reporting(f"{prog} {args.command}", lambda: args.run(args),
                                 failures=failures, positional=positional)
    return code, result, args


def _one_line(err: BaseException, limit: int = 300) -> str:
    """An error's message on one line of at most ``limit`` characters."""
    text = " ".join(str(err).split()) or type(err).__name__
    if isinstance(err, OSError) and err.filename is not None and str(err.filename) not in text:
        text = f"{err.filename}: {text}"
    return text if len(text) <= limit else text[:limit - 1] + "…"


def quiet_pipe(main):
    """``main`` (a command's) ending quietly when its output goes into a closed pipe
    (``nes-env replay --summary | head -n 1``): no BrokenPipeError traceback, exit 141 as
    a shell reports SIGPIPE."""
    import functools
    import os

    @functools.wraps(main)
    def run(*args, **kwargs):
        try:
            code = main(*args, **kwargs)
            sys.stdout.flush()
            return code
        except BrokenPipeError:
            devnull = os.open(os.devnull, os.O_WRONLY)  # Python's advice: no flush at exit
            os.dup2(devnull, sys.stdout.fileno())
            return 141

    return run
