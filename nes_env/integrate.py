"""Time integration: compiled fixed-step RK4 (one trajectory or a batch) and a DOP853 reference.

All paths integrate :func:`nes_env.dynamics.accelerations`. A trajectory whose state becomes
non-finite or leaves :class:`~nes_env.params.DivergenceBounds` stops at its last valid state
and is flagged ``diverged``: no returned array ever holds a NaN.

Gusts: the RK4 kernels take the gust velocity w_g [m/s] sampled at half steps
(``2 n_steps + 1`` values, t = 0, dt/2, dt, ...), which is exactly what classical RK4 evaluates,
so a smooth gust is integrated to fourth order.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import prange
from scipy.integrate import solve_ivp

from .compiled import kernel
from .dynamics import accelerations_and_loads, derivative, frozen, power_terms
from .params import N_PARAMS, DivergenceBounds, ParameterError, System, check_value
from .threads import threads_for

__all__ = [
    "LEDGER_AERO_WORK",
    "LEDGER_NES_DISSIPATION",
    "LEDGER_SIZE",
    "LEDGER_STRUCTURAL_DISSIPATION",
    "NON_FINITE",
    "OUT_OF_BOUNDS",
    "BatchResult",
    "Trajectory",
    "advance",
    "advance_batch",
    "bounds_tuple",
    "final_window",
    "gust_at_step",
    "gust_samples",
    "initial_state",
    "ledger_sum",
    "pair_steps_taken",
    "pair_tallies",
    "rk4_advance",
    "rk4_advance_pair",
    "rk4_step",
    "rk4_step_pair",
    "simulate",
    "simulate_batch",
]

# Values this small are flushed to zero: a decayed response otherwise reaches subnormal
# floats, where arithmetic is ~20x slower (docs/model.md, Numerics).
_TINY = 1e-200
_HUGE = float(np.finfo(np.float64).max)

# Why a trajectory stopped (kernel status codes).
OUT_OF_BOUNDS = 1
NON_FINITE = 2


@kernel(inline=True)
def _rates(y, p, w):
    """Accelerations and loads (:func:`~nes_env.dynamics.accelerations_and_loads`) at the
    state tuple ``y`` with w_g = ``w``."""
    return accelerations_and_loads(y[0], y[1], y[2], y[3], y[4], y[5], p, w)


@kernel(inline=True)
def _stage(y, rate, acc, f):
    """The state of the next RK4 stage: ``y`` + f × (the rates of ``rate``, ``acc``)."""
    return (y[0] + f * rate[3], y[1] + f * rate[4], y[2] + f * rate[5],
            y[3] + f * acc[0], y[4] + f * acc[1], y[5] + f * acc[2])


@kernel(inline=True)
def _combined(y, b, c, e, a1, a2, a3, a4, dt, p):
    """The RK4 step from its four stages, and the step's aerodynamic work and damper
    dissipations [J/m] integrated with the same stages (RK4 on the augmented system)."""
    k = dt / 6.0
    new = (y[0] + k * (y[3] + 2.0 * b[3] + 2.0 * c[3] + e[3]),
           y[1] + k * (y[4] + 2.0 * b[4] + 2.0 * c[4] + e[4]),
           y[2] + k * (y[5] + 2.0 * b[5] + 2.0 * c[5] + e[5]),
           y[3] + k * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0]),
           y[4] + k * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1]),
           y[5] + k * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2]))
    p1 = power_terms(y[3], y[4], y[5], a1[3], a1[4], p)
    p2 = power_terms(b[3], b[4], b[5], a2[3], a2[4], p)
    p3 = power_terms(c[3], c[4], c[5], a3[3], a3[4], p)
    p4 = power_terms(e[3], e[4], e[5], a4[3], a4[4], p)
    work = (k * (p1[0] + 2.0 * p2[0] + 2.0 * p3[0] + p4[0]),
            k * (p1[1] + 2.0 * p2[1] + 2.0 * p3[1] + p4[1]),
            k * (p1[2] + 2.0 * p2[2] + 2.0 * p3[2] + p4[2]))
    return new, work


@kernel(inline=True)
def _rk4_core(y, p, dt, w0, wm, w1):
    """One classical RK4 step of the state (w0, wm, w1: w_g at t, t + dt/2, t + dt):
    (new state, the step's work, :func:`_combined`). The work costs a few products a
    stage; computing it always keeps one inlined copy of the stages (half the compile
    time)."""
    hdt = 0.5 * dt
    a1 = _rates(y, p, w0)
    b = _stage(y, y, a1, hdt)
    a2 = _rates(b, p, wm)
    c = _stage(y, b, a2, hdt)
    a3 = _rates(c, p, wm)
    e = _stage(y, c, a3, dt)
    a4 = _rates(e, p, w1)
    return _combined(y, b, c, e, a1, a2, a3, a4, dt, p)


@kernel(inline=True)
def _rk4_core_pair(y, p, wy, z, q, wz, dt):
    """:func:`_rk4_core` of two independent trajectories (``wy``, ``wz``: their w_g at
    t, t + dt/2, t + dt), written stage by stage side by side: the same operations on
    each, so the same numbers, but two independent chains of dependent arithmetic for the
    core to overlap (one trajectory's stage waits on the one before: its sin, cos and
    division latencies are the right-hand side's cost). Returns (y's step, its work, z's
    step, its work)."""
    hdt = 0.5 * dt
    a1, b1 = _rates(y, p, wy[0]), _rates(z, q, wz[0])
    by, bz = _stage(y, y, a1, hdt), _stage(z, z, b1, hdt)
    a2, b2 = _rates(by, p, wy[1]), _rates(bz, q, wz[1])
    cy, cz = _stage(y, by, a2, hdt), _stage(z, bz, b2, hdt)
    a3, b3 = _rates(cy, p, wy[1]), _rates(cz, q, wz[1])
    ey, ez = _stage(y, cy, a3, dt), _stage(z, cz, b3, dt)
    a4, b4 = _rates(ey, p, wy[2]), _rates(ez, q, wz[2])
    new_y, work_y = _combined(y, by, cy, ey, a1, a2, a3, a4, dt, p)
    new_z, work_z = _combined(z, bz, cz, ez, b1, b2, b3, b4, dt, q)
    return new_y, work_y, new_z, work_z


# Entries of the energy ledger that :func:`rk4_advance` can accumulate [J/m].
LEDGER_AERO_WORK, LEDGER_STRUCTURAL_DISSIPATION, LEDGER_NES_DISSIPATION = 0, 1, 2
LEDGER_SIZE = 3


@kernel(inline=True)
def bounds_tuple(bounds):
    """The six state bounds as a tuple for :func:`rk4_step` (an infinite bound as the
    largest float, so that a state of inf is never within it)."""
    return (min(bounds[0], _HUGE), min(bounds[1], _HUGE), min(bounds[2], _HUGE),
            min(bounds[3], _HUGE), min(bounds[4], _HUGE), min(bounds[5], _HUGE))


@kernel(inline=True)
def rk4_step(state, q, dt, w0, wm, w1, bnd):
    """One RK4 step of ``state`` (a 6-tuple) with the parameters ``q`` (:func:`~nes_env.
    dynamics.frozen`) and w_g = w0, wm, w1 at t, t + dt/2, t + dt: (new state, status,
    the step's work (LEDGER_SIZE,) [J/m]).

    A step whose state would leave the bounds ``bnd`` (:func:`bounds_tuple`) or turn
    non-finite is not taken: the state comes back unchanged with status OUT_OF_BOUNDS or
    NON_FINITE (and its work is not to be counted). Values below 1e-200 are flushed to zero
    (subnormal floats are ~20x slower). The caller sums the work of the steps taken in
    registers (:func:`ledger_sum`) and writes it once: a sum kept in an array is stored
    and reloaded at every step."""
    new, work = _rk4_core(state, q, dt, w0, wm, w1)
    new, status = _accepted(state, new, bnd)
    return new, status, work


@kernel(inline=True)
def _accepted(state, new, bnd):
    """(the state after a step to ``new`` from ``state``, status) by :func:`rk4_step`'s
    rules: not taken beyond the bounds or non-finite; tiny values flushed to zero."""
    if not (abs(new[0]) <= bnd[0] and abs(new[1]) <= bnd[1] and abs(new[2]) <= bnd[2]
            and abs(new[3]) <= bnd[3] and abs(new[4]) <= bnd[4]
            and abs(new[5]) <= bnd[5]):  # false for a NaN too: then say which it was
        status = OUT_OF_BOUNDS
        for j in range(6):
            if not math.isfinite(new[j]):
                status = NON_FINITE
        return state, status
    if abs(new[0]) < _TINY and abs(new[1]) < _TINY and abs(new[3]) < _TINY \
            and abs(new[4]) < _TINY:
        new = (0.0, 0.0, new[2], 0.0, 0.0, new[5])
    return new, 0


@kernel(inline=True)
def rk4_step_pair(y, p, wy, bnd_y, z, q, wz, bnd_z, dt):
    """:func:`rk4_step` of two independent trajectories at once (:func:`_rk4_core_pair`:
    the same numbers as two calls, 1.1–1.4x faster; ``wy``, ``wz``: their w_g at t,
    t + dt/2, t + dt). Returns (y's state, status, work, z's state, status, work)."""
    new_y, work_y, new_z, work_z = _rk4_core_pair(y, p, wy, z, q, wz, dt)
    new_y, status_y = _accepted(y, new_y, bnd_y)
    new_z, status_z = _accepted(z, new_z, bnd_z)
    return new_y, status_y, work_y, new_z, status_z, work_z


@kernel(inline=True)
def gust_at_step(gust, j):
    """w_g [m/s] at the start, middle and end of RK4 step ``j`` from its half-step samples
    (zero without samples)."""
    if gust.shape[0] == 0:
        return 0.0, 0.0, 0.0
    return gust[2 * j], gust[2 * j + 1], gust[2 * j + 2]


@kernel(inline=True)
def pair_tallies(ty, st_y, work_y, tz, st_z, work_z):
    """Two trajectories' ledger sums after a step side by side (:func:`rk4_step_pair`):
    each adds its step's work if the step was taken (status 0)."""
    if st_y == 0:
        ty = ledger_sum(ty, work_y)
    if st_z == 0:
        tz = ledger_sum(tz, work_z)
    return ty, tz


@kernel(inline=True)
def pair_steps_taken(done, status, n_steps):
    """The steps a trajectory of a pair took when the loop stopped after ``done`` steps
    both took: one more if it took the step at which the other stopped."""
    return done + (1 if status == 0 and done < n_steps else 0)


@kernel(inline=True)
def ledger_sum(total, work):
    """``total`` + ``work``, entry by entry (3-tuples): a step's work added to the ledger's
    running sum, in step order (the same sums as adding it to the array at every step)."""
    return (total[0] + work[0], total[1] + work[1], total[2] + work[2])


@kernel
def rk4_advance(y, p, dt, n_steps, gust, bounds, record, record_every, ledger):
    """Advance state ``y`` (6,) in place by up to ``n_steps`` RK4 steps: the compiled kernel
    every integrator, env and analysis calls (its step: :func:`rk4_step`).

    ``gust``: empty, or 2 n_steps + 1 half-step samples of w_g. ``record``: rows receive the
    state every ``record_every`` steps (row 0 = initial state; rows after a divergence hold
    the last valid state). ``ledger``: empty, or (LEDGER_SIZE,) to which the aerodynamic
    work and the structural and NES damper dissipation of the accepted steps are added.
    Returns (steps taken, status): status 0 = ran all steps, OUT_OF_BOUNDS or NON_FINITE =
    stopped before the step that would have been so.
    """
    state = (y[0], y[1], y[2], y[3], y[4], y[5])
    q = frozen(p)
    bnd = bounds_tuple(bounds)
    n_rec = record.shape[0]
    if n_rec > 0:
        for j in range(6):
            record[0, j] = state[j]
    has_gust = gust.shape[0] > 0
    has_ledger = ledger.shape[0] > 0
    total = (ledger[0], ledger[1], ledger[2]) if has_ledger else (0.0, 0.0, 0.0)
    w0 = wm = w1 = 0.0
    done = 0
    status = 0
    for step in range(n_steps):
        if has_gust:
            w0 = gust[2 * step]
            wm = gust[2 * step + 1]
            w1 = gust[2 * step + 2]
        state, status, work = rk4_step(state, q, dt, w0, wm, w1, bnd)
        if status != 0:
            break
        if has_ledger:
            total = ledger_sum(total, work)
        done = step + 1
        if n_rec > 0 and record_every > 0 and done % record_every == 0:
            row = done // record_every
            if row < n_rec:
                for j in range(6):
                    record[row, j] = state[j]
    if n_rec > 0 and status != 0:
        first = done // record_every + 1 if record_every > 0 else n_rec
        for row in range(first, n_rec):
            for j in range(6):
                record[row, j] = state[j]
    for j in range(6):
        y[j] = state[j]
    if has_ledger:
        for j in range(LEDGER_SIZE):
            ledger[j] = total[j]
    return done, status


@kernel
def rk4_advance_pair(y, p, gust_y, bounds_y, ledger_y, z, q, gust_z, bounds_z, ledger_z,
                     dt, n_steps):
    """:func:`rk4_advance` of two independent trajectories (no record), their RK4 steps
    taken side by side (:func:`rk4_step_pair`): the same numbers as two calls, 1.1–1.4x
    faster (docs/benchmarks.md). Each has its own parameters, gust samples, bounds and
    ledger (empty: none); when one stops, the other goes on alone. Returns (y's steps
    taken, status, z's steps taken, status)."""
    sy = (y[0], y[1], y[2], y[3], y[4], y[5])
    sz = (z[0], z[1], z[2], z[3], z[4], z[5])
    py, pz = frozen(p), frozen(q)
    by, bz = bounds_tuple(bounds_y), bounds_tuple(bounds_z)
    on_y, on_z = ledger_y.shape[0] > 0, ledger_z.shape[0] > 0
    ty = (ledger_y[0], ledger_y[1], ledger_y[2]) if on_y else (0.0, 0.0, 0.0)
    tz = (ledger_z[0], ledger_z[1], ledger_z[2]) if on_z else (0.0, 0.0, 0.0)
    done, st_y, st_z = 0, 0, 0
    for step in range(n_steps):
        sy, st_y, work_y, sz, st_z, work_z = rk4_step_pair(
            sy, py, gust_at_step(gust_y, step), by, sz, pz, gust_at_step(gust_z, step), bz,
            dt)
        ty, tz = pair_tallies(ty, st_y, work_y, tz, st_z, work_z)
        if st_y != 0 or st_z != 0:
            break
        done += 1
    done_y = pair_steps_taken(done, st_y, n_steps)
    done_z = pair_steps_taken(done, st_z, n_steps)
    for j in range(6):
        y[j] = sy[j]
        z[j] = sz[j]
    if on_y:
        ledger_y[0], ledger_y[1], ledger_y[2] = ty
    if on_z:
        ledger_z[0], ledger_z[1], ledger_z[2] = tz
    no_record = np.empty((0, 6))  # here, not in the inlined helper (compiled.py)
    if st_y == 0 and done_y < n_steps:  # z stopped: y goes on alone
        done_y, st_y = _survivor(y, p, gust_y, bounds_y, ledger_y, dt, done_y, n_steps,
                                 no_record)
    elif st_z == 0 and done_z < n_steps:
        done_z, st_z = _survivor(z, q, gust_z, bounds_z, ledger_z, dt, done_z, n_steps,
                                 no_record)
    return done_y, st_y, done_z, st_z


@kernel(inline=True)
def _survivor(y, p, gust, bounds, ledger, dt, done, n_steps, no_record):
    """The trajectory of a pair that goes on alone after ``done`` of its ``n_steps`` steps
    (:func:`rk4_advance` on the rest of its gust samples). Returns (steps taken in all,
    status)."""
    rest = gust[2 * done:] if gust.shape[0] > 0 else gust
    more, status = rk4_advance(y, p, dt, n_steps - done, rest, bounds, no_record, 0, ledger)
    return done + more, status


@kernel(inline=True)
def _advance_row(Y, Pm, dt, n_steps, gust, bounds, active, records, record_every, done,
                 status, i, no_ledger):
    """Row ``i`` of :func:`_advance_batch` alone."""
    if active[i]:
        n, st = rk4_advance(Y[i], Pm[i], dt, n_steps, gust[i], bounds[i], records[i],
                            record_every, no_ledger)
        done[i] = n
        status[i] = st
        if st != 0:
            active[i] = False
    else:
        done[i] = 0
        status[i] = 0


@kernel(parallel=True)
def _advance_batch(Y, Pm, dt, n_steps, gust, bounds, active, records, record_every, done,
                   status):
    """Advance every active row of ``Y`` in parallel; clears ``active`` where it diverges.
    Without records, rows 2k and 2k + 1 take their steps side by side
    (:func:`rk4_advance_pair`: the same numbers, 1.1–1.4x faster)."""
    no_ledger = np.empty(0)  # a global array would be frozen read-only by numba
    n = Y.shape[0]
    if records.shape[1] > 0:
        for i in prange(n):
            _advance_row(Y, Pm, dt, n_steps, gust, bounds, active, records, record_every,
                         done, status, i, no_ledger)
        return
    for k in prange((n + 1) // 2):
        i, j = 2 * k, 2 * k + 1
        if j < n and active[i] and active[j]:
            done[i], status[i], done[j], status[j] = rk4_advance_pair(
                Y[i], Pm[i], gust[i], bounds[i], no_ledger, Y[j], Pm[j], gust[j], bounds[j],
                no_ledger, dt, n_steps)
            active[i] = status[i] == 0
            active[j] = status[j] == 0
        else:
            _advance_row(Y, Pm, dt, n_steps, gust, bounds, active, records, record_every,
                         done, status, i, no_ledger)
            if j < n:
                _advance_row(Y, Pm, dt, n_steps, gust, bounds, active, records,
                             record_every, done, status, j, no_ledger)


_NO_LEDGER = np.empty(0)
_DEFAULT_BOUNDS = DivergenceBounds().as_array()


@kernel
def advance(y, p, dt, n_steps, gust=None, bounds=None):
    """Advance one state ``y`` (6,) float64 in place by ``n_steps`` RK4 steps of ``dt`` [s].

    The thin hot-path call for environments, compiled itself (no Python layer; each
    argument left out is compiled away): no validation beyond what the kernel needs (``p``
    from :meth:`System.pack`, ``gust`` as 2 n_steps + 1 half-step samples of w_g [m/s] or
    None for calm air, ``bounds`` (6,) or None for the defaults). Returns (steps taken,
    status): 0, OUT_OF_BOUNDS or NON_FINITE.
    """
    none = np.empty(0)  # no gust samples, no ledger
    if gust is None:
        if bounds is None:
            return rk4_advance(y, p, dt, n_steps, none, _default_bounds(), np.empty((0, 6)),
                               0, none)
        return rk4_advance(y, p, dt, n_steps, none, bounds, np.empty((0, 6)), 0, none)
    if bounds is None:
        return rk4_advance(y, p, dt, n_steps, gust, _default_bounds(), np.empty((0, 6)), 0,
                           none)
    return rk4_advance(y, p, dt, n_steps, gust, bounds, np.empty((0, 6)), 0, none)


@kernel
def _default_bounds():
    """A writable copy of the default bounds: the same array type as a caller's, so
    rk4_advance compiles once (the global itself is a read-only constant to numba). A
    kernel of its own, not inlined: numba's helpers for an allocation, compiled first for
    an inlined caller, would be inlined too (compiled.py)."""
    out = np.empty(6)
    out[:] = _DEFAULT_BOUNDS
    return out


def initial_state(h0: float = 0.0, theta0: float = 0.0, y20: float = 0.0, h_dot0: float = 0.0,
                  theta_dot0: float = 0.0, y2_dot0: float = 0.0) -> np.ndarray:
    """State vector (h [m], θ [rad], y2 [m], ḣ [m/s], θ̇ [rad/s], ẏ2 [m/s])."""
    y = np.array([h0, theta0, y20, h_dot0, theta_dot0, y2_dot0], dtype=np.float64)
    for name, v in zip(("h0", "theta0", "y20", "h_dot0", "theta_dot0", "y2_dot0"), y, strict=True):
        check_value(name, v)
    return y


def gust_samples(gust: Callable[[np.ndarray], np.ndarray] | None, n_steps: int, dt: float,
                 t0: float = 0.0) -> np.ndarray:
    """Gust velocity w_g(t) [m/s] at the RK4 half steps t0 + k dt/2, k = 0 … 2 n_steps."""
    if gust is None:
        return np.empty(0)
    t = t0 + 0.5 * dt * np.arange(2 * n_steps + 1)
    w = np.asarray(gust(t), dtype=np.float64)
    if w.shape != t.shape or not np.all(np.isfinite(w)):
        raise ParameterError("gust", "callable", "a function returning finite w_g for an array t")
    return w


@dataclass(frozen=True)
class Trajectory:
    """A simulated response: times ``t`` [s] and states (n, 6) up to the end or divergence."""

    t: np.ndarray
    states: np.ndarray
    diverged: bool
    speed: float

    @property
    def t_end(self) -> float:
        return float(self.t[-1])

    @property
    def h(self) -> np.ndarray:
        return self.states[:, 0]

    @property
    def theta(self) -> np.ndarray:
        return self.states[:, 1]

    @property
    def y2(self) -> np.ndarray:
        return self.states[:, 2]

    def summary(self, window: float = 0.25) -> dict[str, float | bool]:
        """RMS and amplitude (max |·|) of h [m] and θ [rad] over the last ``window`` fraction."""
        tail = final_window(self.states, window)
        return {
            "rms_h": float(np.sqrt(np.mean(tail[:, 0] ** 2))),
            "rms_theta": float(np.sqrt(np.mean(tail[:, 1] ** 2))),
            "amp_h": float(np.max(np.abs(tail[:, 0]))),
            "amp_theta": float(np.max(np.abs(tail[:, 1]))),
            "diverged": bool(self.diverged),
            "t_end": self.t_end,
        }


def final_window(samples: np.ndarray, fraction: float = 0.25) -> np.ndarray:
    """The last ``fraction`` of a response's samples (at least one): where every RMS and
    amplitude of the project is measured (simulate, the evaluation, recordings)."""
    n = len(samples)
    return samples[max(0, n - max(1, round(fraction * n))):]


# Steps one simulate / simulate_batch call may take (a record of 2e6 states is 96 MB).
MAX_STEPS = 2_000_000


def _steps(duration: float, dt: float) -> int:
    check_value("duration", duration, low=0.0, low_open=True, high=3600.0, unit="s")
    check_value("dt", dt, low=1e-5, high=0.05, unit="s")
    n = round(duration / dt)
    if n < 1:
        raise ParameterError("duration", duration, f"at least one step of dt = {dt:g}", "s")
    if n > MAX_STEPS:
        raise ParameterError("duration", duration, f"at most {MAX_STEPS:g} steps of dt = "
                             f"{dt:g} s (duration / dt)", "s")
    return n


def simulate(system: System, speed: float, y0: np.ndarray, duration: float, *,
             dt: float = 1e-3, integrator: str = "rk4",
             gust: Callable[[np.ndarray], np.ndarray] | None = None,
             bounds: DivergenceBounds | None = None, record_every: int = 1,
             rtol: float = 1e-10, atol: float = 1e-12) -> Trajectory:
    """Integrate one response for ``duration`` seconds from state ``y0``.

    ``integrator="rk4"`` runs the compiled fixed-step kernel with step ``dt``;
    ``"dop853"`` runs scipy's adaptive DOP853 at ``rtol``/``atol`` (the reference), with
    output every ``record_every * dt``. ``gust(t)`` gives w_g [m/s] for an array of times.
    """
    p = system.pack(speed)
    y = np.array(y0, dtype=np.float64).reshape(6)
    if not np.all(np.isfinite(y)):
        raise ParameterError("y0", y0, "finite values")
    if not system.nes.active:
        y[2] = y[5] = 0.0
    n_steps = _steps(duration, dt)
    if int(record_every) < 1:
        raise ParameterError("record_every", record_every, "[1, ∞)")
    record_every = int(record_every)
    bnd = (bounds or DivergenceBounds()).as_array()
    if np.any(np.abs(y) > bnd):
        raise ParameterError("y0", y.tolist(), "within the divergence bounds")
    if integrator == "rk4":
        n_rec = n_steps // record_every + 1
        record = np.empty((n_rec, 6))
        done, status = rk4_advance(y, p, dt, n_steps, gust_samples(gust, n_steps, dt), bnd,
                                   record, record_every, _NO_LEDGER)
        n_valid = done // record_every + 1
        t = np.arange(n_valid) * dt * record_every
        return Trajectory(t, record[:n_valid].copy(), status != 0, float(speed))
    if integrator == "dop853":
        return _simulate_scipy(p, y, n_steps * dt, dt * record_every, gust, bnd, "DOP853",
                               rtol, atol, float(speed))
    raise ParameterError("integrator", integrator, "one of rk4, dop853")


def _simulate_scipy(p, y0, duration, dt_out, gust, bnd, method, rtol, atol, speed):
    out = np.empty(6)

    def rhs(t, y):
        derivative(y, p, 0.0 if gust is None else float(gust(np.array([t]))[0]), out)
        return out.copy()

    def escaped(t, y):
        return 1.0 - float(np.max(np.abs(y) / bnd)) if np.all(np.isfinite(y)) else -1.0

    escaped.terminal = True
    t_eval = np.arange(round(duration / dt_out) + 1) * dt_out
    t_eval = t_eval[t_eval <= duration]
    sol = solve_ivp(rhs, (0.0, t_eval[-1]), y0, method=method, t_eval=t_eval, rtol=rtol,
                    atol=atol, events=escaped)
    states = sol.y.T
    finite = np.all(np.isfinite(states), axis=1) & np.all(np.abs(states) <= bnd, axis=1)
    n_valid = np.argmin(finite) if not finite.all() else len(finite)
    diverged = sol.status == 1 or n_valid < len(t_eval) or not sol.success
    n_valid = max(n_valid, 1)
    return Trajectory(sol.t[:n_valid].copy(), states[:n_valid].copy(), bool(diverged), speed)


@dataclass(frozen=True)
class BatchResult:
    """Final states (N, 6), steps taken (N,), divergence flags (N,), optional records and
    the kernel status of this call (N,): 0, OUT_OF_BOUNDS or NON_FINITE."""

    states: np.ndarray
    steps: np.ndarray
    diverged: np.ndarray
    records: np.ndarray | None
    dt: float
    status: np.ndarray


def _rows(x: np.ndarray, n: int, width: int, name: str) -> np.ndarray:
    a = np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=np.float64), (n, width)))
    if not np.all(np.isfinite(a)):
        raise ParameterError(name, "array", "finite values")
    return a.copy()


def advance_batch(states: np.ndarray, params: np.ndarray, dt: float, n_steps: int, *,
                  gust: np.ndarray | None = None, bounds: np.ndarray | None = None,
                  active: np.ndarray | None = None, record_every: int = 0,
                  n_records: int = 0) -> BatchResult:
    """Advance N independent trajectories in place by ``n_steps`` RK4 steps, in parallel.

    ``states`` (N, 6) and ``params`` (N, N_PARAMS, rows of :meth:`System.pack`) are per
    trajectory; ``gust`` (N, 2 n_steps + 1) half-step samples of w_g [m/s] or None;
    ``bounds`` (6,) or (N, 6); ``active`` (N,) bool, updated in place: rows that diverge are
    switched off and keep their last valid state. This is the kernel behind the vector env
    and the bifurcation sweeps.
    """
    n = states.shape[0]
    if states.shape != (n, 6) or states.dtype != np.float64 or not states.flags.c_contiguous:
        raise ParameterError("states", f"array {states.shape} {states.dtype}",
                             "C-contiguous float64 of shape (N, 6)")
    Pm = _rows(params, n, N_PARAMS, "params")
    bnd = _rows(DivergenceBounds().as_array() if bounds is None else bounds, n, 6, "bounds")
    g = np.zeros((n, 0)) if gust is None else _rows(gust, n, 2 * n_steps + 1, "gust")
    act = np.ones(n, dtype=np.bool_) if active is None else active
    records = np.zeros((n, n_records, 6))
    done = np.zeros(n, dtype=np.int64)
    status = np.zeros(n, dtype=np.int64)
    threads_for(n, int(n_steps))
    _advance_batch(states, Pm, float(dt), int(n_steps), g, bnd, act, records,
                   int(record_every), done, status)
    return BatchResult(states, done, ~act, records if n_records else None, float(dt), status)


def simulate_batch(params: np.ndarray, y0: np.ndarray, duration: float, *, dt: float = 1e-3,
                   record_every: int = 0, bounds: np.ndarray | None = None,
                   gust: np.ndarray | None = None) -> BatchResult:
    """Integrate N trajectories from ``y0`` (N, 6) with per-row ``params`` for ``duration`` s.

    With ``record_every = k > 0`` the states every k steps are returned in ``records``
    (N, n_steps // k + 1, 6).
    """
    n_steps = _steps(duration, dt)
    Pm = np.atleast_2d(np.asarray(params, dtype=np.float64))
    Y = _rows(y0, max(Pm.shape[0], np.atleast_2d(y0).shape[0]), 6, "y0")
    n_rec = n_steps // record_every + 1 if record_every > 0 else 0
    return advance_batch(Y, Pm, dt, n_steps, gust=gust, bounds=bounds,
                         record_every=record_every, n_records=n_rec)
