"""The batch engine of the semi-active task: N rows in one packed workspace, stepped together.

:class:`TaskBatch` holds the rows (layout :data:`~nes_env.tasks.step.WORKSPACE`), their
observations, step counts, rewards and statuses, the gust samples of the next step and the
sensor chain, and advances every row that is stepping with one parallel compiled call
(:func:`~nes_env.tasks.step.env_step_batch`). The native vector env and the closed-loop
bifurcation diagram both fly their rows through it, so a change to how the task steps a
batch is made here once.
"""

from __future__ import annotations

import numpy as np

from ..params import P
from ..threads import threads_for
from .config import EnvConfig
from .episode import EpisodeStart, start_workspace
from .observation import observation_layout
from .sensing import SensorModel
from .step import INFO, WORKSPACE, env_start, env_step_batch

__all__ = ["TaskBatch"]

_U = WORKSPACE.slice("params").start + P["U"]
_RATIO = WORKSPACE.slice("speed_ratio").start


class TaskBatch:
    """``n`` rows of the task configured by ``config``; the terminal cost counts to its
    ``horizon_steps`` (default 1000). ``windy``: the rows fly through a disturbance, whose
    half-step samples the caller writes into :attr:`gusts` before each :meth:`step`."""

    def __init__(self, config: EnvConfig, n: int, windy: bool = False):
        self.config, self.n = config, n
        self.const = config.const_array()
        self.substeps = config.substeps
        self.WS = np.zeros((n, WORKSPACE.size))
        self.states = self.WS[:, WORKSPACE.slice("state")]  # views into the rows
        self.info = self.WS[:, WORKSPACE.slice("info")]
        self.obs = np.zeros((n, len(observation_layout(config))), dtype=np.float32)
        self.steps = np.zeros(n, dtype=np.int64)
        self.rewards = np.zeros(n)
        self.status = np.zeros(n, dtype=np.int64)
        self.gusts = np.zeros((n, 2 * self.substeps + 1 if windy else 0))
        self.sensors = SensorModel(config, n)

    def start(self, i: int, start: EpisodeStart, gust: float,
              rng: np.random.Generator) -> None:
        """Row ``i`` at the start of an episode (state, parameters, device, empty store),
        observed with the gust velocity ``gust`` [m/s] now; its sensor noise from ``rng``."""
        start_workspace(self.config, start, self.WS[i])
        self.steps[i] = 0
        self.observe_start(i, gust, rng)

    def observe_start(self, i: int, gust: float, rng: np.random.Generator) -> None:
        """Row ``i``'s first observation and info from its workspace as it is now."""
        env_start(self.WS[i], gust, self.const, self.obs[i])
        if self.sensors:
            self.sensors.start(i, self.obs[i], rng)

    def step(self, actions: np.ndarray, stepping: np.ndarray) -> None:
        """One control step of the rows marked ``stepping`` (the others keep their state and
        get status 0): observations, rewards, statuses and infos in place."""
        threads_for(self.n, self.substeps)
        env_step_batch(self.WS, actions, self.steps, self.const, self.gusts, self.obs,
                       self.rewards, self.status, stepping)
        if self.sensors:
            self.sensors.step(np.nonzero(stepping)[0], self.obs)

    def set_speeds(self, speeds: np.ndarray, flutter_speed: float) -> None:
        """Every row's flight speed U [m/s] (and the observed U / U_f)."""
        self.WS[:, _U] = speeds
        self.WS[:, _RATIO] = speeds / flutter_speed

    def info_column(self, name: str) -> np.ndarray:
        """The rows' values of one INFO entry after the last step (a view)."""
        return self.info[:, INFO.slice(name).start]
