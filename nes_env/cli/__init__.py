"""The ``nes-env`` command line, the top layer of the project: one command, a dispatch table.

    nes-env COMMAND [OPTIONS]      (also: python -m nes_env COMMAND ...)

Each command's module parses its own options and reports bad input in one line (exit 2),
a valid computation that failed in one line (exit 1), never a traceback. ``python -m
baselines evaluate|compare|search`` and ``python train.py`` are thin callers of the same
commands.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

__all__ = ["COMMANDS", "main"]


def _analysis(argv: list[str], prog: str) -> int:
    from .analysis import main as run

    return run(argv, prog)


def _evaluation(argv: list[str], prog: str) -> int:
    from .evaluation import main as run

    return run(argv, prog)


def _train(argv: list[str], prog: str) -> int:
    from .train import main as run

    return run(argv[1:], f"{prog} train")


# name → (runner taking the arguments from the command's name on, help line)
COMMANDS: dict[str, tuple[Callable[[list[str], str], int], str]] = {
    "flutter": (_analysis, "linear flutter speed and frequency"),
    "simulate": (_analysis, "integrate one response"),
    "normal-form": (_analysis, "Hopf normal form at the flutter point (l1, type)"),
    "bifurcation": (_analysis, "bifurcation diagram: sweeps up/down, continuation, closed loop"),
    "fold": (_analysis, "continue the fold of cycles in (U, a second parameter)"),
    "figures": (_analysis, "reproduce the paper's Figs. 3-7 and 10-13 as PNG"),
    "replay": (_analysis, "open a recorded .rrd in the rerun viewer, or summarise it"),
    "evaluate": (_evaluation, "evaluate one policy on a suite"),
    "compare": (_evaluation, "evaluate every baseline and print the table"),
    "search": (_evaluation, "search the best passive NES (or a semi-active law's gains)"),
    "train": (_train, "train an RL agent and compare it with every baseline"),
}


def _usage(prog: str) -> str:
    width = max(map(len, COMMANDS))
    rows = "\n".join(f"  {name:{width}s}  {help_}" for name, (_, help_) in COMMANDS.items())
    return (f"usage: {prog} COMMAND [OPTIONS]\n\nPitch-plunge airfoil with a nonlinear energy "
            f"sink: analysis, evaluation and training.\n\ncommands:\n{rows}\n\n"
            f"'{prog} COMMAND --help' lists a command's options.\n")


def main(argv: Sequence[str] | None = None, prog: str = "nes-env") -> int:
    """Run ``nes-env COMMAND ...``; the exit code."""
    from .parsing import quiet_pipe

    return quiet_pipe(_dispatch)(argv, prog)


def _dispatch(argv: Sequence[str] | None, prog: str) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage(prog), end="", file=sys.stdout if argv else sys.stderr)
        return 0 if argv else 2
    if argv[0] == "--version":
        from .. import __version__

        print(f"{prog} {__version__}")
        return 0
    if argv[0] not in COMMANDS:
        print(f"{prog}: error: unknown command {argv[0]!r}: valid " + ", ".join(COMMANDS),
              file=sys.stderr)
        return 2
    runner, _ = COMMANDS[argv[0]]
    return runner(argv, prog)
