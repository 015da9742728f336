"""Sensor noise and delay: what turns the exact observation into the one the agent gets.

Every *measured* entry of the observation (:func:`~nes_env.tasks.observation.
observation_layout`: all but the device's own settings and store) gets Gaussian noise of
standard deviation ``sensor_noise`` in its scaled units — a fraction of the sensor's
reference scale (L_h, L_θ, L_h ω_r, A_ref, L_y, U_f, ...) — and is clipped to the
observation's bounds. The agent gets the measurement made ``observation_delay`` control
steps ago (the first measurement of the episode until then), as from a sensor chain with a
transport delay.

The noise is drawn from a child of the env's generator spawned at each reset
(``Generator.spawn``, which does not consume the generator's stream): it is reproducible
from the env's seed, and a noisy episode flies through the same reset gust and turbulence
as a noise-free one with the same seed, so clean and noisy controllers are compared on the
same scenarios. One :class:`SensorModel` serves the single env (one row) and the vector env
(a row per sub-env); with neither noise nor delay the envs skip it.
"""

from __future__ import annotations

import numpy as np

from ..compiled import kernel
from .config import EnvConfig
from .observation import observation_bounds, observation_layout

__all__ = ["NOISE_BLOCK", "SensorModel", "noise_generator"]

NOISE_BLOCK = 16  # control steps of noise drawn at once per env (few generator calls)


def noise_generator(rng: np.random.Generator) -> np.random.Generator:
    """A new child generator of ``rng`` for one episode's sensor noise."""
    try:
        return rng.spawn(1)[0]
    except (TypeError, ValueError):  # a bit generator without a seed sequence
        return np.random.default_rng(int(rng.integers(2**63)))


@kernel
def _measure_row(i, x, sigma, noise, used, measured, low, high):
    """Row ``i``'s exact observation ``x`` → its measurement, in place: the next draws of
    its noise block on the measured entries, clipped to the bounds."""
    if sigma == 0.0:
        return
    u = used[i]
    k = 0
    for j in range(x.shape[0]):
        if measured[j]:
            x[j] = min(high[j], max(low[j], x[j] + sigma * noise[i, u, k]))
            k += 1
    used[i] = u + 1


@kernel
def _sense_rows(rows, obs, sigma, noise, used, measured, low, high, buffer, head):
    """Measure ``obs[i]`` for each i in ``rows`` and replace it by the measurement of
    ``buffer.shape[1] − 1`` steps ago (ring buffer; ``head[i]``: the newest)."""
    size = buffer.shape[1]
    for r in range(rows.shape[0]):
        i = rows[r]
        x = obs[i]
        _measure_row(i, x, sigma, noise, used, measured, low, high)
        if size > 1:
            h = (head[i] + 1) % size
            buffer[i, h] = x
            head[i] = h
            x[:] = buffer[i, (h + 1) % size]  # the oldest kept


class SensorModel:
    """Noise and delay of the observations of ``n_rows`` envs, applied to many rows at once
    (the vector env) or to one (the single env) by one compiled kernel. Each row draws its
    noise in blocks of ``NOISE_BLOCK`` steps from its own generator, so the rows never share
    numbers and a row draws the same whichever env it is in."""

    def __init__(self, config: EnvConfig, n_rows: int = 1):
        entries = observation_layout(config)
        self.measured = np.array([e.measured for e in entries])
        self.noise = float(config.sensor_noise)
        self.delay = int(config.observation_delay)
        self.low, self.high = observation_bounds(config)
        # ring buffer of the last delay + 1 measurements of each row; _head: the newest
        self._buffer = np.zeros((n_rows, self.delay + 1, len(entries)), dtype=np.float32)
        self._head = np.zeros(n_rows, dtype=np.int64)
        self._rngs: list[np.random.Generator | None] = [None] * n_rows
        n_noise = int(self.measured.sum()) if self.noise > 0.0 else 0
        self._noise = np.zeros((n_rows, NOISE_BLOCK, n_noise), dtype=np.float32)
        self._used = np.zeros(n_rows, dtype=np.int64)  # draws of the block already used

    def __bool__(self) -> bool:
        """Whether it changes anything (noise or delay)."""
        return self.noise > 0.0 or self.delay > 0

    def _draw(self, i: int) -> None:
        self._noise[i] = self._rngs[i].standard_normal(self._noise.shape[1:],
                                                       dtype=np.float32)
        self._used[i] = 0

    def start(self, i: int, obs: np.ndarray, rng: np.random.Generator) -> None:
        """Row ``i`` starts an episode with the exact observation ``obs`` (n_obs,), replaced
        in place by what the agent gets; its noise comes from a new child of ``rng``."""
        if self.noise > 0.0:
            self._rngs[i] = noise_generator(rng)
            self._draw(i)
        _measure_row(i, obs, self.noise, self._noise, self._used, self.measured, self.low,
                     self.high)
        self._buffer[i] = obs
        self._head[i] = 0

    def step(self, rows: np.ndarray, obs: np.ndarray) -> None:
        """``rows`` (int64) measured their exact observations ``obs[rows]`` this step
        (``obs``: (n_rows, n_obs)); replaced in place by what the agents get: the
        measurements of ``delay`` steps ago."""
        if self.noise > 0.0:
            if rows.shape[0] == 1:  # the single env: no array operations
                if self._used[rows[0]] == NOISE_BLOCK:
                    self._draw(int(rows[0]))
            else:
                for i in rows[self._used[rows] == NOISE_BLOCK]:
                    self._draw(int(i))
        _sense_rows(rows, obs, self.noise, self._noise, self._used, self.measured, self.low,
                    self.high, self._buffer, self._head)
