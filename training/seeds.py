"""Several training seeds of one configuration, run as tasks on Dask distributed.

``python train.py --seeds 0:5`` makes an experiment folder (default
``runs/<algo>-<env>[-<variant>]-seeds<first>-<last>``) holding ``experiment.json`` (the
configuration and the seeds) and one ordinary run folder per seed (``seed0/``, ...), trains
the seeds as tasks on a Dask cluster — a ``LocalCluster`` of single-threaded worker
processes, as many as the cores (``--workers``), or the cluster of ``--scheduler
tcp://HOST:PORT`` — and then writes the report over seeds (:mod:`training.aggregate`) into
the experiment folder.

A task is :func:`training.run.train_run` in a worker: its outputs are each written whole,
``results.json`` last, so a seed folder with ``results.json`` is a finished run and one
without it is continued (from its last checkpoint) by ``--resume EXPERIMENT_DIR``. A failed
task is reported with its seed and its error; the other seeds finish and are aggregated.
The workers write into the folders named here, so the workers of a remote cluster need the
same file system (and the package installed). Each training pins torch's threads (the
run's ``torch_threads``), so a seed gives the same numbers in a worker as alone.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from nes_env.files import write_text
from nes_env.params import ParameterError
from nes_env.sb3.models import RunFolderError

from .config import RunConfig
from .rundir import (
    EXPERIMENT_FILE,
    latest_checkpoint,
    prepare_run_folder,
    read_experiment,
    seed_dir,
)

__all__ = ["EXPERIMENT_FILE", "MAX_SEEDS", "SeedFailure", "extend_experiment",
           "load_experiment", "parse_seeds", "prepare_experiment", "run_seeds", "seed_dir"]

MAX_SEEDS = 100  # a bounded cost: each seed is a full training run


class SeedFailure(Exception):
    """Some seeds failed; the message names each with its error."""


def parse_seeds(text: str) -> list[int]:
    """``"0:5"`` (0, 1, 2, 3, 4: a half-open range) or ``"0,3,7"``."""
    valid = (f"FIRST:STOP (a half-open range) or a comma-separated list of distinct "
             f"integers in [0, 2^32), at most {MAX_SEEDS}")
    try:
        if ":" in text:
            first, stop = (int(p) for p in text.split(":"))
            seeds = list(range(first, stop))
        else:
            seeds = [int(p) for p in text.split(",")]
    except ValueError:
        raise ParameterError("seeds", text, valid) from None
    if (not seeds or len(seeds) > MAX_SEEDS or len(set(seeds)) != len(seeds)
            or not all(0 <= s < 2**32 for s in seeds)):
        raise ParameterError("seeds", text, valid)
    return seeds


def prepare_experiment(cfg: RunConfig, seeds: Sequence[int], experiment: Path,
                       overwrite: bool, suites: Sequence[str] | None = None) -> None:
    """Make the experiment folder and a run folder per seed, each with its config.json;
    ``suites``: what the report over seeds evaluates (default
    :data:`training.aggregate.AGGREGATE_SUITES`)."""
    from .aggregate import AGGREGATE_SUITES

    prepare_run_folder(experiment, overwrite)
    _write_experiment(cfg, seeds, experiment, list(suites or AGGREGATE_SUITES))
    for seed in seeds:
        _prepare_seed(cfg, seed, experiment, overwrite)


def _write_experiment(cfg: RunConfig, seeds: Sequence[int], experiment: Path,
                      suites: Sequence[str]) -> None:
    doc = {"seeds": list(seeds), "aggregate_suites": list(suites),
           "config": {**cfg.as_dict(), "seed": None}}
    write_text(experiment / EXPERIMENT_FILE, json.dumps(doc, indent=1) + "\n", overwrite=True)


def _prepare_seed(cfg: RunConfig, seed: int, experiment: Path, overwrite: bool) -> None:
    d = seed_dir(experiment, seed)
    prepare_run_folder(d, overwrite)
    replace(cfg, seed=seed).write(d, overwrite=True)


def _same_run(cfg: RunConfig, seed: int, run_dir: Path) -> bool:
    """Whether ``run_dir`` holds a run of this configuration and seed (trained on its own,
    then moved in): where the hyperparameter file was read from does not count, nor an
    imitation key an older version left out (both read by :meth:`RunConfig.from_dict`)."""
    try:
        found = RunConfig.read(run_dir).as_dict()
    except RunFolderError:
        return False
    wanted = RunConfig.from_dict(replace(cfg, seed=seed).as_dict()).as_dict()
    return all(found[k] == wanted[k] for k in wanted if k != "hyperparams_file")


def extend_experiment(experiment: Path, wanted: Sequence[int]) -> list[int]:
    """Add the seeds of ``wanted`` an experiment folder lacks (each a run folder with the
    experiment's configuration) and return all its seeds, ascending. ``wanted`` keeps every
    seed the experiment has: more seeds, never fewer (a finished seed is never dropped)."""
    cfg, seeds, suites = load_experiment(experiment)
    dropped = sorted(set(seeds) - set(wanted))
    if dropped:
        raise ParameterError("seeds", ",".join(map(str, wanted)), f"every seed the "
                             f"experiment has ({', '.join(map(str, seeds))}) and more; it "
                             f"would drop {', '.join(map(str, dropped))}")
    for seed in sorted(set(wanted) - set(seeds)):
        if not _same_run(cfg, seed, seed_dir(experiment, seed)):
            _prepare_seed(cfg, seed, experiment, overwrite=False)
    everything = sorted(set(seeds) | set(wanted))
    _write_experiment(cfg, everything, experiment, suites)
    return everything


def load_experiment(experiment: Path) -> tuple[RunConfig, list[int], list[str]] | None:
    """(the configuration, the seeds, the report's suites) of an experiment folder, or None
    if it is not one."""
    try:
        doc = read_experiment(experiment)
        if doc is None:
            return None
        seeds = [int(s) for s in doc["seeds"]]
        suites = [str(s) for s in doc["aggregate_suites"]]
        cfg = RunConfig.from_dict({**doc["config"], "seed": seeds[0]})
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ParameterError("resume", str(experiment), f"an experiment folder with a "
                             f"readable {EXPERIMENT_FILE} ({type(err).__name__}: {err})"
                             ) from None
    return cfg, seeds, suites


def _train_task(cfg_dict: dict, run_dir: str) -> dict:
    """One seed in a worker: train (or continue) and write its run folder."""
    from .run import train_run

    d = Path(run_dir)
    cfg = RunConfig.from_dict(cfg_dict)
    results = train_run(cfg, d, resume=latest_checkpoint(d) is not None, progress=False)
    return {"seed": cfg.seed, "wall_seconds": results["wall_seconds"]}


def _client(scheduler: str | None, workers: int):
    """A Dask client: on the scheduler at ``scheduler``, else on a new LocalCluster of
    ``workers`` single-threaded processes (each kernel and torch on one thread: the seeds
    share the cores instead of fighting over them)."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return Client(scheduler, timeout=10), None
        except (OSError, TimeoutError, ValueError) as err:
            raise ParameterError("scheduler", scheduler, f"the address of a running Dask "
                                 f"scheduler (none answered within 10 s: "
                                 f"{type(err).__name__})") from None
    import dask

    # Dask's nanny gives its workers OMP/MKL/OPENBLAS_NUM_THREADS=1 (kept) and
    # MALLOC_TRIM_THRESHOLD_=65536 (dropped: it turns off glibc's adaptive mmap threshold,
    # and training then runs 30 % slower, measured 4.7k against 3.2k env-steps/s)
    environ = {k: v for k, v in dask.config.get("distributed.nanny.pre-spawn-environ").items()
               if k != "MALLOC_TRIM_THRESHOLD_"}
    with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", env={"NES_ENV_NUM_THREADS": "1"})
    return Client(cluster), cluster


def run_seeds(cfg: RunConfig, seeds: Sequence[int], experiment: Path, *,
              scheduler: str | None = None, workers: int | None = None,
              suites: Sequence[str] | None = None, progress: bool = True) -> dict:
    """Train every unfinished seed as a Dask task, then aggregate the finished ones (on
    ``suites``, default :data:`training.aggregate.AGGREGATE_SUITES`). Returns
    aggregate.json's dict; raises :class:`SeedFailure` (after aggregating the others) when
    a seed failed."""
    from distributed import as_completed

    from .aggregate import AGGREGATE_SUITES, aggregate_runs

    t0 = time.perf_counter()
    todo = [s for s in seeds if not (seed_dir(experiment, s) / "results.json").exists()]
    failures: dict[int, str] = {}
    if todo:
        n = workers or min(len(todo), os.cpu_count() or 1)
        client, cluster = _client(scheduler, n)
        try:
            futures = {client.submit(_train_task, replace(cfg, seed=s).as_dict(),
                                     str(seed_dir(experiment, s)), pure=False,
                                     key=f"nes-env-train-seed{s}-{time.time_ns()}"): s
                       for s in todo}
            for future in as_completed(futures):
                seed = futures[future]
                if future.status == "error":
                    err = future.exception()
                    failures[seed] = f"{type(err).__name__}: {err}"
                    print(f"train.py: seed {seed} failed: {failures[seed]}", file=sys.stderr)
                elif progress:
                    print(f"seed {seed} trained in {future.result()['wall_seconds']:.0f} s")
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    train_seconds = time.perf_counter() - t0
    finished = [seed_dir(experiment, s) for s in seeds
                if (seed_dir(experiment, s) / "results.json").exists()]
    agg = aggregate_runs(finished, experiment, suites=suites or AGGREGATE_SUITES,
                         train_seconds=train_seconds, progress=progress) if finished else {}
    if failures:
        lines = "; ".join(f"seed {s}: {e}" for s, e in sorted(failures.items()))
        raise SeedFailure(f"{len(failures)} of {len(seeds)} seeds failed ({lines}); "
                          f"{len(finished)} aggregated; continue with: python train.py "
                          f"--resume {experiment}")
    return agg
