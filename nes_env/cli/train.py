"""The ``train`` command: ``python train.py``, ``nes-env train`` and ``nes-env-train``.

Parses and checks the options (one line and exit 2 for bad input, before anything is
trained), resolves the run's configuration and folder, and calls
:func:`training.run.train`. Ctrl-C saves a checkpoint and ends with exit 130.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from training.config import ALGOS, ENV_IDS, MAX_N_ENVS, RunConfig, build_config
from training.run import Interrupted, train
from training.rundir import latest_checkpoint, prepare_run_folder

from ..files import check_output, write_text
from ..params import ParameterError
from .parsing import OneLineParser, integer, quiet_pipe, run_reporting

__all__ = ["build_parser", "main"]


def build_parser(prog: str = "train.py") -> argparse.ArgumentParser:
    p = OneLineParser(prog=prog, description="Train an RL agent that tunes (or designs) the "
                      "NES, then compare it with every baseline.")
    p.add_argument("--algo", choices=ALGOS, default=None,
                   help="default: ppo for the semi-active env, sac for the design env")
    p.add_argument("--env", choices=sorted(ENV_IDS), default="semi-active",
                   help="semi-active (nes_env/AirfoilNES-v1) or design (AirfoilNESDesign-v0)")
    p.add_argument("--variant", default=None,
                   help="a named variant of the entry (hyperparameter file, train.py "
                        "section), e.g. damping-only, ideal")
    p.add_argument("--timesteps", type=integer(1, 10**11), default=None,
                   help="override n_timesteps (with --resume: the new total to train to)")
    p.add_argument("--n-envs", type=integer(1, MAX_N_ENVS), default=None,
                   help=f"override n_envs, in [1, {MAX_N_ENVS}]")
    p.add_argument("--seed", type=integer(0, 2**32 - 1), default=0,
                   help="an integer in [0, 2^32) (default 0)")
    p.add_argument("--device", default="cpu", help="torch device: cpu (default) or cuda[:N]")
    p.add_argument("--run-dir", default=None,
                   help="default: runs/<algo>-<env>[-<variant>]-seed<seed>")
    p.add_argument("--resume", metavar="RUN_DIR", default=None,
                   help="continue an interrupted run from its last checkpoint (or write its "
                        "report); only --timesteps, --no-progress may be given with it")
    p.add_argument("--quick", action="store_true", help="end-to-end smoke run (< 2 min)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an earlier run in --run-dir (only a folder train.py made)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def _check_device(device: str) -> str:
    """A torch device that exists here (no silent fallback to the CPU)."""
    import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise ParameterError("device", device, "cpu or cuda[:N]") from None
    if dev.type == "cuda" and (not torch.cuda.is_available() or
                               (dev.index or 0) >= torch.cuda.device_count()):
        raise ParameterError("device", device, "a device this machine has (no CUDA GPU here: "
                             "use --device cpu)")
    if dev.type not in ("cpu", "cuda"):
        raise ParameterError("device", device, "cpu or cuda[:N]")
    return device


_RESUME_FIXED = ("algo", "variant", "n_envs", "run_dir", "quick", "overwrite")


def _resumed_config(args) -> tuple[RunConfig, Path]:
    run_dir = Path(args.resume)
    given = [k for k in _RESUME_FIXED if getattr(args, k) not in (None, False)]
    if args.env != "semi-active" or args.seed != 0 or args.device != "cpu":
        given += [k for k, d in (("env", "semi-active"), ("seed", 0), ("device", "cpu"))
                  if getattr(args, k) != d]
    if given:
        raise ParameterError(given[0].replace("_", "-"), getattr(args, given[0]),
                             "not given with --resume (a resumed run keeps its configuration; "
                             "only --timesteps, --no-progress)")
    try:
        cfg = RunConfig.from_dict(json.loads((run_dir / "config.json").read_text()))
    except FileNotFoundError:
        raise ParameterError("resume", args.resume, "a run folder with config.json") from None
    except (OSError, ValueError, TypeError) as err:
        raise ParameterError("resume", args.resume, f"a run folder with a readable "
                             f"config.json ({type(err).__name__}: {err})") from None
    if args.timesteps is not None:
        found = latest_checkpoint(run_dir)
        done = found[1] if found else 0
        if args.timesteps < done:
            raise ParameterError("timesteps", args.timesteps,
                                 f"at least the {done} steps already trained")
        cfg.n_timesteps = int(args.timesteps)
        write_text(run_dir / "config.json", json.dumps(cfg.as_dict(), indent=1) + "\n",
                   overwrite=True)
    _check_device(cfg.device)
    return cfg, run_dir


def _new_config(args) -> tuple[RunConfig, Path]:
    _check_device(args.device)
    cfg = build_config(algo=args.algo, env=args.env, seed=args.seed, device=args.device,
                       timesteps=args.timesteps, n_envs=args.n_envs, quick=args.quick,
                       variant=args.variant)
    variant = f"-{cfg.variant}" if cfg.variant else ""
    default = f"runs/{cfg.algo}-{cfg.env}{variant}-seed{cfg.seed}" + ("-quick" if args.quick
                                                                        else "")
    run_dir = Path(args.run_dir or default)
    prepare_run_folder(run_dir, args.overwrite)
    write_text(run_dir / "config.json", json.dumps(cfg.as_dict(), indent=1) + "\n")
    return cfg, run_dir


@quiet_pipe
def main(argv: Sequence[str] | None = None, prog: str = "train.py") -> int:
    """Train one run (see ``--help``); the exit code."""
    args = build_parser(prog).parse_or_code(argv)
    if isinstance(args, int):
        return args

    def run():
        cfg, run_dir = _resumed_config(args) if args.resume else _new_config(args)
        check_output(run_dir / "results.json", overwrite=True, name="run_dir")
        t0 = time.perf_counter()
        results = train(cfg, run_dir, resume=bool(args.resume), progress=not args.no_progress)
        return run_dir, results, time.perf_counter() - t0

    try:
        code, done = run_reporting(prog, run)
    except Interrupted as stop:
        print(f"{prog}: {stop}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print(f"{prog}: interrupted before training started; nothing to resume",
              file=sys.stderr)
        return 130
    if code is not None:
        return code
    run_dir, results, wall = done
    results["wall_seconds"] = round(wall, 1)
    write_text(run_dir / "results.json", json.dumps(results, indent=1) + "\n", overwrite=True)
    print((run_dir / "results.md").read_text())
    print(f"wall time {wall:.0f} s; outputs in {run_dir}/")
    return 0
