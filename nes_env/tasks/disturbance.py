"""The in-episode vertical gust velocity of one env: scheduled 1-cosine gusts plus turbulence.

Samples are produced at the RK4 half steps (what the kernel reads), in chunks of
``CHUNK_STEPS`` control steps, from the env's own generator: the single env and each
sub-env of the vector env use this same class, so they draw the same numbers.
"""

from __future__ import annotations

import numpy as np

from ..compiled import kernel
from ..gusts import TURBULENCE_MODELS, GustSchedule

__all__ = ["CHUNK_STEPS", "Disturbance", "gather_gusts", "response_gust", "window_length"]

CHUNK_STEPS = 10  # a small first chunk keeps a turbulent reset cheap


def window_length(per_step: int) -> int:
    """Half-step samples in a window of CHUNK_STEPS control steps of ``per_step`` = 2 n_sub
    half-steps each: its last sample is the next chunk's first."""
    return CHUNK_STEPS * per_step + 1


class Disturbance:
    """Gust velocity w_g [m/s] over an episode flown at ``speed`` [m/s] (None if calm).

    The turbulence is drawn ``CHUNK_STEPS`` control steps at a time, when an episode first
    enters a chunk; the samples of a whole chunk (turbulence plus scheduled gusts) are
    summed once (:meth:`window`) and each step's are a slice of them."""

    def __init__(self, config, speed: float, rng: np.random.Generator):
        self.per_step = 2 * config.substeps
        self.half_dt = 0.5 * config.dt
        self.schedule = GustSchedule(config.gust_schedule, speed) if config.gust_schedule \
            else None
        self.stream = None
        if config.turbulence is not None:
            model = TURBULENCE_MODELS[config.turbulence](config.turbulence_intensity,
                                                         config.turbulence_scale, speed)
            self.stream = model.stream(self.half_dt, rng)
        self._turb = np.array([self.stream.value]) if self.stream is not None else None
        self._base = 0  # global sample index of _turb[0]
        self._chunk = -1  # the chunk _window holds
        self._window = np.empty(0)

    def __bool__(self) -> bool:
        return self.schedule is not None or self.stream is not None

    def _between(self, lo: int, hi: int) -> np.ndarray:
        """Samples lo … hi − 1 (global half-step indices; lo never before an earlier call's)."""
        w = np.zeros(hi - lo)
        if self.stream is not None:
            if lo > self._base:  # drop what earlier steps consumed (keeps memory small)
                self._turb = self._turb[lo - self._base:]
                self._base = lo
            chunk = CHUNK_STEPS * self.per_step
            missing = hi - self._base - len(self._turb)
            if missing > 0:  # whole chunks, drawn one after another as they are entered
                self._turb = np.concatenate([self._turb, *(
                    self.stream.next(chunk) for _ in range(-(-missing // chunk)))])
            w += self._turb[lo - self._base:hi - self._base]
        if self.schedule is not None:
            w += self.schedule(np.arange(lo, hi) * self.half_dt)
        return w

    def window(self, chunk: int) -> np.ndarray:
        """The CHUNK_STEPS · 2 n_sub + 1 half-step samples of control steps
        ``chunk · CHUNK_STEPS`` … ``(chunk + 1) · CHUNK_STEPS − 1`` (read only)."""
        if chunk != self._chunk:
            n = CHUNK_STEPS * self.per_step
            self._window = self._between(chunk * n, chunk * n + window_length(self.per_step))
            self._window.flags.writeable = False
            self._chunk = chunk
        return self._window

    def samples(self, step: int) -> np.ndarray:
        """The 2 n_sub + 1 half-step samples of control step ``step`` (0 = the first)."""
        chunk, k = divmod(step, CHUNK_STEPS)
        lo = k * self.per_step
        return self.window(chunk)[lo:lo + self.per_step + 1].copy()

    def ahead(self, first: int, n_steps: int) -> np.ndarray:
        """The half-step samples of control steps ``first`` … ``first + n_steps − 1`` in one
        array (2 n_sub n_steps + 1; each step's last sample is the next one's first)."""
        return self._between(first * self.per_step, (first + n_steps) * self.per_step + 1)

    def value(self, step: int) -> float:
        """w_g at the end of control step ``step`` − 1 (at the start of ``step``)."""
        return float(self.samples(step)[0]) if self else 0.0


@kernel
def gather_gusts(windows, window_chunk, steps, stepping, gusts):
    """Each stepping row's 2 n_sub + 1 half-step samples of its control step ``steps[i]``,
    copied into ``gusts[i]`` from ``windows[i]``, the row's :meth:`Disturbance.window` of
    chunk ``window_chunk[i]``. Returns how many stepping rows hold another chunk's window
    (not filled: the caller refreshes their windows and calls again)."""
    per_step = gusts.shape[1] - 1
    stale = 0
    for i in range(steps.shape[0]):
        if not stepping[i]:
            continue
        chunk = steps[i] // CHUNK_STEPS
        if chunk != window_chunk[i]:
            stale += 1
            continue
        lo = (steps[i] - chunk * CHUNK_STEPS) * per_step
        for j in range(per_step + 1):
            gusts[i, j] = windows[i, lo + j]
    return stale


def response_gust(config, speed: float, rng: np.random.Generator, n_steps: int) -> np.ndarray:
    """Half-step samples (2 n_sub n_steps + 1) of a whole passive response of ``n_steps``
    control steps — the same numbers an env episode with this generator would use — or an
    empty array in calm air."""
    d = Disturbance(config, speed, rng)
    return d.ahead(0, n_steps) if d else np.empty(0)
