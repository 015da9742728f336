"""Training callbacks: env reward terms and NES settings in the logs, suite evaluation."""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

__all__ = ["EnvTermsLogger", "SuiteEvalCallback"]

_TERMS = ("reward_pitch", "reward_plunge", "reward_change", "reward_terminal",
          "nes_stiffness", "nes_damping", "energy_nes", "power_nes", "nes_mass_ratio",
          "nes_location")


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
