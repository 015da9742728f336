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

__all__ = ["NOISE_BLOCK", "SensorModel", "draws_used", "measure_row", "noise_generator",
           "packed_sensors", "sense_row"]

NOISE_BLOCK = 64  # control steps of noise drawn at once per env (few generator calls; the
# same numbers whatever the block: one generator, drawn in order)


def noise_generator(rng: np.random.Generator) -> np.random.Generator:
    """A new child generator of ``rng`` for one episode's sensor noise."""
    try:
        return rng.spawn(1)[0]
    except (TypeError, ValueError):  # a bit generator without a seed sequence
        return np.random.default_rng(int(rng.integers(2**63)))


# The sensor chain's constants (one vector) and each row's state (one float64 row; the
# single env packs both at the end of its workspace). Float32 noise and measurements are
# held as float64 exactly, so the numbers are those of float32 arrays.
_SIGMA, _N_OBS, _N_NOISE, _SIZE, _TABLE = 0, 1, 2, 3, 4  # const: σ, counts, then the table
_USED, _HEAD, _NOISE = 0, 1, 2  # row: draws used, the buffer's newest slot, then the data


@kernel(inline=True)
def measure_row(i, x, chain, rows):
    """Row ``i``'s exact observation ``x`` → its measurement, in place: the next draws of
    its noise block on the measured entries, clipped to the observation's bounds."""
    sigma = chain[_SIGMA]
    if sigma == 0.0:
        return
    n_obs, n_noise = int(chain[_N_OBS]), int(chain[_N_NOISE])
    u = int(rows[i, _USED])
    base = _NOISE + u * n_noise
    k = 0
    for j in range(x.shape[0]):
        if chain[_TABLE + j] != 0.0:  # measured
            x[j] = min(chain[_TABLE + 2 * n_obs + j],
                       max(chain[_TABLE + n_obs + j], x[j] + sigma * rows[i, base + k]))
            k += 1
    rows[i, _USED] = u + 1


@kernel(inline=True)
def sense_row(i, x, chain, rows):
    """Measure row ``i``'s ``x`` and replace it by the measurement of ``delay`` steps ago
    (a ring buffer of ``delay + 1`` measurements after the noise block)."""
    measure_row(i, x, chain, rows)
    size = int(chain[_SIZE])
    if size > 1:
        n_obs = int(chain[_N_OBS])
        start = _NOISE + NOISE_BLOCK * int(chain[_N_NOISE])
        h = (int(rows[i, _HEAD]) + 1) % size
        for j in range(n_obs):
            rows[i, start + h * n_obs + j] = x[j]
        rows[i, _HEAD] = h
        oldest = start + ((h + 1) % size) * n_obs
        for j in range(n_obs):
            x[j] = rows[i, oldest + j]


@kernel(inline=True)
def packed_sensors(within):
    """The chain's constants and the one row that :meth:`SensorModel.bind` holds in
    ``within``."""
    n_chain = _TABLE + 3 * int(within[_N_OBS])
    return within[:n_chain], within[n_chain:].reshape((1, within.shape[0] - n_chain))


@kernel(inline=True)
def draws_used(rows, i):
    """How many draws of its noise block row ``i`` has used."""
    return int(rows[i, _USED])


@kernel
def _sense_rows(index, obs, chain, rows):
    for r in range(index.shape[0]):
        sense_row(index[r], obs[index[r]], chain, rows)


@kernel
def _measure_one(i, x, chain, rows):
    measure_row(i, x, chain, rows)


def _chain_and_row(config: EnvConfig) -> tuple[np.ndarray, int]:
    """The sensor chain's constants (σ, counts, then the table of measured entries and
    bounds) and the length of a row's state (draws used, the buffer's head, the noise block,
    the ring buffer)."""
    entries = observation_layout(config)
    n_obs = len(entries)
    measured = np.array([e.measured for e in entries])
    n_noise = int(measured.sum()) if config.sensor_noise > 0.0 else 0
    size = int(config.observation_delay) + 1
    chain = np.concatenate([[float(config.sensor_noise), n_obs, n_noise, size], measured,
                            *observation_bounds(config)]).astype(np.float64)
    return chain, _NOISE + NOISE_BLOCK * n_noise + size * n_obs


class SensorModel:
    """Noise and delay of the observations of ``n_rows`` envs, applied to many rows at once
    (the vector env) or to one (the single env, inside its step kernel) by the same
    compiled code. Each row draws its noise in blocks of ``NOISE_BLOCK`` steps from its own
    generator, so the rows never share numbers and a row draws the same whichever env it is
    in. ``within``: a float64 vector of :meth:`packed_size` entries that holds the chain's
    constants and the one row instead (the single env's workspace ends with it, so its step
    kernel takes one array, not three: :func:`packed_sensors` reads it back)."""

    def __init__(self, config: EnvConfig, n_rows: int = 1, within: np.ndarray | None = None):
        self.noise = float(config.sensor_noise)
        self.delay = int(config.observation_delay)
        chain, row = _chain_and_row(config)
        self._rngs: list[np.random.Generator | None] = [None] * n_rows
        if within is None:
            self._chain, self._rows = chain, np.zeros((n_rows, row))
            self._bind_views()
            return
        if n_rows != 1 or within.dtype != np.float64 or within.shape != (chain.size + row,):
            raise ValueError(f"within = {within.dtype} {within.shape} is invalid: valid range "
                             f"one row's float64 vector of shape ({chain.size + row},)")
        within[:chain.size], within[chain.size:] = chain, 0.0
        self.bind(within)

    @staticmethod
    def packed_size(config: EnvConfig) -> int:
        """The entries of a ``within`` vector: the chain's constants, then one row."""
        chain, row = _chain_and_row(config)
        return chain.size + row

    def bind(self, within: np.ndarray) -> None:
        """Hold the chain and the row in ``within`` (a packed model's vector, or its copy:
        a copied env binds its copy of the workspace's end again)."""
        self._chain, self._rows = packed_sensors(within)  # views of it, as the kernel's
        self._bind_views()

    def _bind_views(self) -> None:
        # each row's noise block and its ring buffer of the last delay + 1 measurements
        n_rows, n_noise, n_obs = len(self._rows), int(self._chain[_N_NOISE]), \
            int(self._chain[_N_OBS])
        end = _NOISE + NOISE_BLOCK * n_noise
        self._noise = self._rows[:, _NOISE:end].reshape(n_rows, NOISE_BLOCK, n_noise)
        self._buffer = self._rows[:, end:].reshape(n_rows, -1, n_obs)

    def __getstate__(self) -> dict:
        # the views are not copied: a copy (pickle, copy.deepcopy) would hold them apart
        # from its rows, and its next noise block would go where its kernel never reads
        return {k: v for k, v in self.__dict__.items()
                if k not in ("_noise", "_buffer")}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_views()

    def __bool__(self) -> bool:
        """Whether it changes anything (noise or delay)."""
        return self.noise > 0.0 or self.delay > 0

    def _draw(self, i: int) -> None:
        self._noise[i] = self._rngs[i].standard_normal(self._noise.shape[1:],
                                                       dtype=np.float32)
        self._rows[i, _USED] = 0

    def refill(self, i: int) -> None:
        """Row ``i`` draws its next noise block (its step kernel reported this one used up:
        drawing it now or at the next step gives the same numbers, from the row's own
        generator)."""
        self._draw(i)

    def start(self, i: int, obs: np.ndarray, rng: np.random.Generator) -> None:
        """Row ``i`` starts an episode with the exact observation ``obs`` (n_obs,), replaced
        in place by what the agent gets; its noise comes from a new child of ``rng``."""
        if self.noise > 0.0:
            self._rngs[i] = noise_generator(rng)
            self._draw(i)
        _measure_one(i, obs, self._chain, self._rows)
        self._buffer[i] = obs
        self._rows[i, _HEAD] = 0

    def step(self, rows: np.ndarray, obs: np.ndarray) -> None:
        """``rows`` (int64) measured their exact observations ``obs[rows]`` this step
        (``obs``: (n_rows, n_obs)); replaced in place by what the agents get: the
        measurements of ``delay`` steps ago."""
        if self.noise > 0.0:
            for i in rows[self._rows[rows, _USED] == NOISE_BLOCK]:
                self._draw(int(i))
        _sense_rows(rows, obs, self._chain, self._rows)
