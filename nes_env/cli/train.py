"""The ``train`` command: ``python train.py``, ``nes-env train`` and ``nes-env-train``.

Parses and checks the options (one line and exit 2 for bad input, before anything is
trained), resolves the run's configuration and folder, and calls
:func:`training.run.train`. Ctrl-C saves a checkpoint and ends with exit 130.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from training.config import (
    ALGOS,
    ENV_IDS,
    MAX_N_ENVS,
    MAX_TORCH_THREADS,
    NO_VARIANT,
    RunConfig,
    build_config,
    command_line_variant,
    resolve_env_kwargs,
)
from training.imitation import Imitation, pooled_pairs
from training.run import Interrupted, train_run
from training.rundir import latest_checkpoint, prepare_run_folder
from training.seeds import (
    SeedFailure,
    extend_experiment,
    load_experiment,
    parse_seeds,
    prepare_experiment,
    run_seeds,
)

from ..files import check_output
from ..params import ParameterError
from ..sb3.models import RunFolderError
from .parsing import OneLineParser, integer, quiet_pipe, run_reporting

__all__ = ["build_parser", "main"]


def build_parser(prog: str = "train.py") -> argparse.ArgumentParser:
    p = OneLineParser(prog=prog, description="Train an RL agent that tunes (or designs) the "
                      "NES, then compare it with every baseline.")
    p.add_argument("--algo", choices=ALGOS, default=None,
                   help="default: ppo for the semi-active env, sac for the design env")
    p.add_argument("--env", choices=sorted(ENV_IDS), default="semi-active",
                   help=f"semi-active ({ENV_IDS['semi-active']}) or design "
                        f"({ENV_IDS['design']}: told the speed; --variant preview: the "
                        "coming gust too)")
    p.add_argument("--variant", default=None,
                   help="a named variant of the entry (hyperparameter file, train.py "
                        "section), e.g. damping-only, ideal; default: the entry's "
                        "default_variant (PPO on the semi-active env: "
                        f"{command_line_variant(None, None, 'semi-active')}, taught by the "
                        "MPC); "
                        f"{NO_VARIANT}: the entry as it is (PPO from scratch, 6M steps, as "
                        "rl_zoo3 trains it)")
    p.add_argument("--timesteps", type=integer(1, 10**11), default=None,
                   help="override n_timesteps (with --resume: the new total to train to)")
    p.add_argument("--n-envs", type=integer(1, MAX_N_ENVS), default=None,
                   help=f"override n_envs, in [1, {MAX_N_ENVS}]")
    p.add_argument("--seed", type=integer(0, 2**32 - 1), default=0,
                   help="an integer in [0, 2^32) (default 0)")
    p.add_argument("--seeds", default=None, metavar="FIRST:STOP|A,B,...",
                   help="train several seeds (e.g. 0:5 = seeds 0 to 4) as Dask tasks, each in "
                        "its own run folder, then report over seeds (IQM, bootstrap CIs)")
    p.add_argument("--workers", type=integer(1, 1024), default=None,
                   help="with --seeds: local worker processes (default: one per core, at "
                        "most one per seed)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="with --seeds: run on this Dask cluster instead of a local one (its "
                        "workers must share this file system)")
    p.add_argument("--torch-threads", type=integer(1, MAX_TORCH_THREADS), default=1,
                   help="torch's threads while training (default 1: the same numbers on any "
                        "machine and load; recorded in config.json)")
    p.add_argument("--device", default="cpu", help="torch device: cpu (default) or cuda[:N]")
    p.add_argument("--run-dir", default=None,
                   help="default: runs/<algo>-<env>[-<variant>]-seed<seed>")
    p.add_argument("--resume", metavar="RUN_DIR", default=None,
                   help="continue an interrupted run from its last checkpoint (or write its "
                        "report); only --timesteps, --no-progress may be given with it (with "
                        "an experiment folder: --seeds adds seeds, --workers, --scheduler)")
    p.add_argument("--pairs-from", nargs="+", default=None, metavar="FOLDER",
                   help="with a variant that pools taught runs' pairs (e.g. "
                        "mpc-distilled-wide): the taught run or experiment folders whose "
                        "kept pairs its student is fitted to, instead of those it names")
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


_RESUME_FIXED = ("algo", "variant", "n_envs", "run_dir", "quick", "overwrite", "seeds",
                 "pairs_from")


def _refuse_fixed_options(args, allowed: str = "--timesteps, --no-progress",
                          also: tuple[str, ...] = ()) -> None:
    """A resumed run keeps its configuration: refuse an option that would change it
    (``also``: the fixed options this resume may take)."""
    given = [k for k in _RESUME_FIXED if k not in also and getattr(args, k) not in (None, False)]
    defaults = (("env", "semi-active"), ("seed", 0), ("device", "cpu"), ("torch_threads", 1))
    given += [k for k, d in defaults if getattr(args, k) != d]
    if given:
        raise ParameterError(given[0].replace("_", "-"), getattr(args, given[0]),
                             f"not given with --resume (a resumed run keeps its "
                             f"configuration; only {allowed})")


def _resumed_config(args) -> tuple[RunConfig, Path]:
    run_dir = Path(args.resume)
    _refuse_fixed_options(args)
    for name in ("workers", "scheduler"):
        if getattr(args, name) is not None:
            raise ParameterError(name, getattr(args, name), "given only with --seeds (or "
                                 "--resume of an experiment folder)")
    try:
        cfg = RunConfig.read(run_dir)
    except RunFolderError as err:
        raise ParameterError("resume", args.resume, "a run folder with config.json"
                             if err.missing else f"a run folder with a readable "
                             f"config.json ({err.why})") from None
    if args.timesteps is not None:
        found = latest_checkpoint(run_dir)
        done = found[1] if found else 0
        if args.timesteps < done:
            raise ParameterError("timesteps", args.timesteps,
                                 f"at least the {done} steps already trained")
        cfg.n_timesteps = int(args.timesteps)
        cfg.write(run_dir, overwrite=True)
    _check_device(cfg.device)
    return cfg, run_dir


def _config_of(args, seed: int) -> RunConfig:
    """The configuration the options ask for (the entry's default variant unless one is
    named), checked before anything is made."""
    _check_device(args.device)
    cfg = build_config(algo=args.algo, env=args.env, seed=seed, device=args.device,
                       timesteps=args.timesteps, n_envs=args.n_envs, quick=args.quick,
                       variant=command_line_variant(args.variant, args.algo, args.env),
                       torch_threads=args.torch_threads, pairs_from=args.pairs_from)
    if cfg.imitation and cfg.imitation["pairs_from"] is not None:  # the sources, now
        spec = Imitation.from_dict(cfg.imitation)
        pooled_pairs(spec, cfg.env_id, resolve_env_kwargs(cfg.env_kwargs), cfg.frame_stack,
                     load=False)
    return cfg


def _default_folder(cfg: RunConfig, seeds: str, quick: bool) -> str:
    """runs/ALGO-ENV[-VARIANT]-SEEDS[-quick]: the folder a run writes when none is named."""
    variant = f"-{cfg.variant}" if cfg.variant else ""
    return f"runs/{cfg.algo}-{cfg.env}{variant}-{seeds}" + ("-quick" if quick else "")


def _new_config(args) -> tuple[RunConfig, Path]:
    cfg = _config_of(args, args.seed)
    run_dir = Path(args.run_dir or _default_folder(cfg, f"seed{cfg.seed}", args.quick))
    prepare_run_folder(run_dir, args.overwrite)
    cfg.write(run_dir)
    return cfg, run_dir


def _check_seed_options(args) -> list[int] | None:
    """The seeds of --seeds (None without it); --workers and --scheduler only with it."""
    if args.seeds is None:
        for name in ("workers", "scheduler"):
            if getattr(args, name) is not None and not args.resume:
                raise ParameterError(name, getattr(args, name), "given only with --seeds "
                                     "(or --resume of an experiment folder)")
        return None
    if args.seed != 0:
        raise ParameterError("seed", args.seed, "not given with --seeds (the seeds are "
                             "--seeds')")
    _check_stats_extra()
    if args.workers is not None and args.scheduler is not None:
        raise ParameterError("workers", args.workers, "not given with --scheduler (the "
                             "cluster has its own workers)")
    return parse_seeds(args.seeds)


def _check_stats_extra() -> None:
    """The report over seeds needs rliable and Dask: say so before anything is trained."""
    for module, extra in (("rliable.library", "stats"), ("distributed", "stats")):
        try:
            __import__(module)
        except ImportError as err:
            raise ParameterError("seeds", "", f"the '{extra}' extra installed (pip install "
                                 f"'nes-env[{extra}]'; {type(err).__name__}: {err})") from None


def _new_experiment(args, seeds: list[int]) -> tuple[RunConfig, Path]:
    cfg = _config_of(args, seeds[0])
    span = f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else f"{seeds[0]}"
    experiment = Path(args.run_dir or _default_folder(cfg, f"seeds{span}", args.quick))
    prepare_experiment(cfg, seeds, experiment, args.overwrite)
    return cfg, experiment


def _experiment(args, prog: str):
    """Train (or continue) an experiment over seeds and report over them."""
    if args.resume:
        experiment = Path(args.resume)
        loaded = load_experiment(experiment)
        if loaded is None:  # --seeds with --resume of one run
            raise ParameterError("seeds", args.seeds, "given with --resume only of an "
                                 "experiment folder (experiment.json), not of a single run")
        cfg, seeds, suites = loaded
        _check_stats_extra()
        _refuse_fixed_options(args, "--seeds (more of them), --workers, --scheduler, "
                              "--no-progress", also=("seeds",))
        if args.timesteps is not None:
            raise ParameterError("timesteps", args.timesteps, "not given with --resume of an "
                                 "experiment (each seed keeps its configuration)")
        if args.seeds is not None:  # more seeds of the same experiment
            seeds = extend_experiment(experiment, parse_seeds(args.seeds))
    else:
        seeds, suites = _check_seed_options(args), None
        cfg, experiment = _new_experiment(args, seeds)
    check_output(experiment / "aggregate.json", overwrite=True, name="run_dir")
    t0 = time.perf_counter()
    try:
        run_seeds(cfg, seeds, experiment, scheduler=args.scheduler, workers=args.workers,
                  suites=suites, progress=not args.no_progress)
    except SeedFailure as failed:
        print(f"{prog}: {failed}", file=sys.stderr)
        return experiment, 1, time.perf_counter() - t0
    except KeyboardInterrupt:
        raise Interrupted(f"interrupted: the finished seeds and every checkpoint are kept in "
                          f"{experiment}; continue with: python train.py --resume "
                          f"{experiment}") from None
    return experiment, 0, time.perf_counter() - t0


@quiet_pipe
def main(argv: Sequence[str] | None = None, prog: str = "train.py") -> int:
    """Train one run, or an experiment over seeds (see ``--help``); the exit code."""
    args = build_parser(prog).parse_or_code(argv)
    if isinstance(args, int):
        return args

    def run():
        if _check_seed_options(args) is not None or (
                args.resume and load_experiment(Path(args.resume)) is not None):
            return ("experiment", *_experiment(args, prog))
        cfg, run_dir = _resumed_config(args) if args.resume else _new_config(args)
        check_output(run_dir / "results.json", overwrite=True, name="run_dir")
        t0 = time.perf_counter()
        train_run(cfg, run_dir, resume=bool(args.resume), progress=not args.no_progress)
        return "run", run_dir, 0, time.perf_counter() - t0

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
    kind, run_dir, rc, wall = done
    report = run_dir / ("results.md" if kind == "run" else "aggregate.md")
    if report.exists():
        print(report.read_text())
    print(f"wall time {wall:.0f} s; outputs in {run_dir}/")
    return rc
