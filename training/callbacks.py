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
           "SuiteEvalCallback", "TaughtFineTuning", "appending_monitor"]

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


class TaughtFineTuning(BaseCallback):
    """PPO fine-tuning of a taught actor that keeps what it was taught (training.imitation).

    - **Critic warm-up**: for the first ``critic_warmup`` rollouts of the run (counted from
      step 0, so a resumed run goes on where it was) the actor's parameters and the
      exploration noise are frozen and PPO's updates fit the critic alone. PPO's critic
      starts untrained; its advantages in the first updates are noise that pulls a taught
      actor away from its teacher (measured: the train-suite return fell on every seed).
    - **Cloning steps**: after each update that moved the actor, ``cloning_steps``
      minibatches of ``batch_size`` teacher pairs, Adam at PPO's current learning rate on
      :func:`~training.imitation.cloning_loss` (an auxiliary phase, as phasic policy
      gradient's), the minibatches drawn by a generator seeded from ``seed``.

    PPO's own loss and optimiser are SB3's, untouched; the mean cloning loss of each phase
    is logged as ``train/cloning_loss``.
    """

    def __init__(self, critic_warmup: int, cloning_steps: int, observations: np.ndarray,
                 actions: np.ndarray, batch_size: int, seed: int):
        super().__init__()
        self.critic_warmup = int(critic_warmup)
        self.cloning_steps = int(cloning_steps)
        self.observations, self.actions = observations, actions
        self.batch_size = int(batch_size)
        self.seed = int(seed)

    def _on_training_start(self) -> None:
        import torch as th

        from .imitation import actor_parameters

        policy = self.model.policy
        self._actor = [*actor_parameters(policy), policy.log_std]
        self._cloned_at = self.model._n_updates  # a resumed run: its last update was cloned
        self._X = th.as_tensor(self.observations)
        self._Y = th.as_tensor(self.actions)
        self._generator = th.Generator().manual_seed(self.seed)
        self._optimizer = th.optim.Adam(actor_parameters(policy),
                                        lr=self.model.lr_schedule(1.0))

    def _rollouts(self) -> int:
        return self.model.num_timesteps // (self.model.n_steps * self.model.n_envs)

    def _on_rollout_start(self) -> None:
        self._clone()

    def _on_rollout_end(self) -> None:  # just before PPO's update of this rollout
        frozen = self._rollouts() <= self.critic_warmup
        for p in self._actor:
            p.requires_grad_(not frozen)

    def _on_training_end(self) -> None:
        self._clone()
        for p in self._actor:
            p.requires_grad_(True)

    def _on_step(self) -> bool:
        return True

    def _clone(self) -> None:
        """The cloning phase, once after each update that moved the actor."""
        if (self.cloning_steps == 0 or self.model._n_updates == self._cloned_at
                or self._rollouts() <= self.critic_warmup):
            return
        import torch as th

        from .imitation import cloning_loss

        self._cloned_at = self.model._n_updates
        policy = self.model.policy
        for group in self._optimizer.param_groups:
            group["lr"] = policy.optimizer.param_groups[0]["lr"]
        policy.set_training_mode(True)
        total = 0.0
        for _ in range(self.cloning_steps):
            idx = th.randint(len(self._X), (self.batch_size,), generator=self._generator)
            loss = cloning_loss(policy, self._X[idx], self._Y[idx])
            self._optimizer.zero_grad()
            loss.backward()
            self._optimizer.step()
            total += float(loss.detach())
        policy.set_training_mode(False)
        self.logger.record("train/cloning_loss", total / self.cloning_steps)

