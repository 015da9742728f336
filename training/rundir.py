"""A training run's folder: made by train.py, recognised by its marker, never anything else.

A run folder holds a marker file (:data:`MARKER`); ``--overwrite`` replaces only a folder
that has it, and then removes only the outputs train.py writes (:data:`OUTPUTS`, the
``checkpoints/`` it saved) — a file a user put there stays, and a folder without the marker
(a thesis, the current directory, the home directory) is refused.
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

from nes_env.files import OutputError, check_output, write_text

__all__ = ["MARKER", "OUTPUTS", "clear_run", "is_checkpoint", "is_run_folder",
           "latest_checkpoint", "prepare_run_folder", "run_outputs"]

MARKER = ".nes-env-run"
# What a run writes, as names and patterns (a test checks that every file a run leaves in
# its folder matches one, so an output cannot be forgotten here).
OUTPUTS = ("config.json", "progress.csv", "monitor.csv", "evaluations.csv", "model.zip",
           "best_model.zip", "vecnormalize.pkl", "best_vecnormalize.pkl", "results.json",
           "results.md", "evaluations_*.json", "learning_curve.png", "comparison.png",
           "timeseries.png", "rollouts.rrd", "imitation.csv",
           # the imitation's student after each round and its pairs (training.run._imitate),
           # a distilled run's sources
           "imitation/round[0-9]*.zip", "imitation/pairs.npz", "imitation/sources.json",
           # an experiment over seeds (training.seeds): its file and the report over seeds
           "experiment.json", "aggregate.json", "aggregate.md", "performance_profile.png")
_SEED_FOLDER = re.compile(r"seed\d+")
EXPERIMENT_FILE = "experiment.json"  # what makes a folder an experiment over seeds


def seed_dir(experiment: Path, seed: int) -> Path:
    """The run folder of one seed of an experiment folder."""
    return experiment / f"seed{seed}"


def read_experiment(folder: Path) -> dict | None:
    """An experiment folder's file as written (:mod:`training.seeds`), or None if the
    folder is not one; OSError or ValueError if the file cannot be read."""
    path = Path(folder) / EXPERIMENT_FILE
    if not path.is_file():
        return None
    return json.loads(path.read_text())
_CHECKPOINT = re.compile(r"model_(?:replay_buffer_|vecnormalize_)?\d+_steps\.(?:zip|pkl)")


def is_run_folder(path: Path) -> bool:
    return (path / MARKER).is_file()


def _protected(path: Path) -> bool:
    resolved = path.resolve()
    return resolved in (Path.cwd().resolve(), Path.home().resolve(), Path("/").resolve())


def run_outputs(run_dir: Path) -> list[Path]:
    """The files of ``run_dir`` that train.py writes (:data:`OUTPUTS`; checkpoints aside)."""
    return sorted({p for pattern in OUTPUTS for p in run_dir.glob(pattern) if p.is_file()})


def is_checkpoint(path: Path) -> bool:
    return path.is_file() and _CHECKPOINT.fullmatch(path.name) is not None


def clear_run(run_dir: Path) -> None:
    """Remove what train.py wrote into a run folder (outputs, its checkpoints, the seed run
    folders of an experiment); nothing else."""
    for path in run_outputs(run_dir):
        path.unlink()
    for sub in run_dir.iterdir():
        if sub.is_dir() and _SEED_FOLDER.fullmatch(sub.name) and is_run_folder(sub):
            clear_run(sub)
            (sub / MARKER).unlink()
            if not any(sub.iterdir()):
                sub.rmdir()
    ckpt = run_dir / "checkpoints"
    if ckpt.is_dir():
        for p in ckpt.iterdir():
            if is_checkpoint(p):
                p.unlink()
    for sub in (ckpt, run_dir / "imitation"):  # emptied of what train.py wrote
        if sub.is_dir() and not any(sub.iterdir()):
            sub.rmdir()


def prepare_run_folder(run_dir: Path, overwrite: bool) -> None:
    """Make a new run folder (or, with ``overwrite``, clear an old run's outputs) and mark
    it; refuses anything else with an OutputError naming ``--run-dir``."""
    if run_dir.exists() and not run_dir.is_dir():
        raise OutputError("run_dir", run_dir, "a folder path (this is a file)")
    if run_dir.is_dir() and any(run_dir.iterdir()):
        if not overwrite:
            raise OutputError("run_dir", run_dir, "a new or empty folder (pass --overwrite to "
                              f"replace an earlier run, or --resume {run_dir} to continue it)")
        if _protected(run_dir) or not is_run_folder(run_dir):
            raise OutputError("run_dir", run_dir, "a folder train.py made (it has no "
                              f"{MARKER} marker: nothing in it is removed)")
        clear_run(run_dir)
    check_output(run_dir / MARKER, overwrite=True, name="run_dir")
    run_dir.mkdir(parents=True, exist_ok=True)
    write_text(run_dir / MARKER, json.dumps({"made_by": "nes-env train.py",
                                             "time": time.strftime("%Y-%m-%dT%H:%M:%S")})
               + "\n", overwrite=True)


def latest_checkpoint(run_dir: Path) -> tuple[Path, int] | None:
    """The newest ``checkpoints/model_<steps>_steps.zip`` and its step count, or None."""
    best = None
    for p in (run_dir / "checkpoints").glob("model_*_steps.zip"):
        m = re.fullmatch(r"model_(\d+)_steps\.zip", p.name)
        if m and (best is None or int(m.group(1)) > best[1]):
            best = (p, int(m.group(1)))
    return best
