"""Training callbacks and logs: env reward terms and NES settings in the logs, suite
evaluation, and logs that a resumed run appends to instead of truncating."""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import CSVOutputFormat

from nes_env.tasks.step import INFO

__all__ = ["AppendingCSVOutputFormat", "EnvTermsLogger", "PinnedTorchThreads",
           "SuiteEvalCallback", "appending_monitor"]

# Every value of a step's info (reward terms, device, energy flows), averaged per rollout.
_TERMS = (*INFO.names, "nes_mass_ratio", "nes_location")


class AppendingCSVOutputFormat(CSVOutputFormat):
    """SB3's progress.csv writer that keeps the rows already in the file (a resumed run):
    its columns are read from the header, new rows are appended."""

    def __init__(self, filename: str):
        path = Path(filename)
        if not path.exists() or path.stat().st_size == 0:
            super().__init__(filename)
            return
        self.file = path.open("r+")
        header = self.file.readline().rstrip("\n")
        self.keys = header.split(",") if header else []
        self.separator = ","
        self.quotechar = '"'
        self.file.seek(0, 2)


def appending_monitor(venv, filename: Path, resume: bool):
    """VecMonitor writing ``filename``; a resumed run appends to the episodes already there."""
    from stable_baselines3.common.monitor import ResultsWriter
    from stable_baselines3.common.vec_env import VecMonitor

    monitor = VecMonitor(venv)
    keep = resume and filename.exists() and filename.stat().st_size > 0
    monitor.results_writer = ResultsWriter(str(filename), header={"t_start": monitor.t_start},
                                           override_existing=not keep)
    return monitor


class PinnedTorchThreads(BaseCallback):
    """Keeps torch on the run's thread count through training.

    numba's OpenMP layer and torch share one OpenMP runtime: a parallel env kernel that
    runs on two threads sets the count torch then uses for its next forward pass and
    update. Pinning it back after every env step (before the policy acts again) and before
    every update keeps a run's numbers independent of how many threads the env used.
    """

    def __init__(self, n: int):
        super().__init__()
        self.n = int(n)

    def _pin(self) -> None:
        import torch

        if torch.get_num_threads() != self.n:
            torch.set_num_threads(self.n)

    def _on_training_start(self) -> None:
        self._pin()

    def _on_step(self) -> bool:
        self._pin()
        return True

    def _on_rollout_end(self) -> None:
        self._pin()


class EnvTermsLogger(BaseCallback):
    """Averages the env's reward terms and the NES settings the agent chose over each
    rollout and records them (``env/...``) into the SB3 logger, hence into progress.csv."""

    def __init__(self):
        super().__init__()
        self._sums: dict[str, float] = {}
        self._count = 0

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            for key in _TERMS:
                if key in info:
                    self._sums[key] = self._sums.get(key, 0.0) + float(info[key])
            self._count += 1
        return True

    def _on_rollout_end(self) -> None:
        if self._count:
            for key, total in self._sums.items():
                self.logger.record(f"env/{key}", total / self._count)
        self._sums, self._count = {}, 0


class SuiteEvalCallback(BaseCallback):
    """Every ``eval_freq`` steps: evaluate the current policy on a suite (default train),
    append to ``evaluations.csv`` and keep the best model (``best_model.zip``)."""

    def __init__(self, evaluate_fn: Callable, run_dir: Path, eval_freq: int,
                 save_extra: Callable[[Path], None] | None = None):
        super().__init__()
        self.evaluate_fn = evaluate_fn
        self.run_dir = Path(run_dir)
        self.eval_freq = max(1, int(eval_freq))
        self.save_extra = save_extra
        self.best = -np.inf
        self._last = 0
        self.csv_path = self.run_dir / "evaluations.csv"
        if self.csv_path.exists():  # resumed run: keep its best
            with self.csv_path.open() as f:
                rows = list(csv.DictReader(f))
            if rows:
                self.best = max(float(r["mean_return"]) for r in rows)

    def _on_training_start(self) -> None:
        self._last = self.num_timesteps

    def _on_step(self) -> bool:
        if self.num_timesteps - self._last >= self.eval_freq:
            self._last = self.num_timesteps
            self.run_eval()
        return True

    def run_eval(self) -> float:
        ev = self.evaluate_fn(self.model)
        mean = float(ev.aggregate["return"]["mean"])
        new = not self.csv_path.exists()
        with self.csv_path.open("a", newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(["timesteps", "mean_return", "ci95", "rms_theta", "n_diverged"])
            w.writerow([self.num_timesteps, mean, ev.aggregate["return"]["ci95"],
                        ev.aggregate["rms_theta"]["mean"], ev.aggregate["n_diverged"]])
        self.logger.record("eval/train_suite_return", mean)
        if mean > self.best:
            self.best = mean
            self.model.save(self.run_dir / "best_model.zip")
            if self.save_extra is not None:
                self.save_extra(self.run_dir / "best_vecnormalize.pkl")
        return mean
