"""Brute-force bifurcation diagrams with hysteresis, through the batched compiled kernel.

A diagram is a set of *chains*: one per sweep direction ("up": increasing speed, "down":
decreasing) and initial amplitude θ0. A chain starts at rest with θ = θ0 at its first speed
and each further speed starts from the previous speed's final state, which is what reveals
hysteresis. All chains advance together, one speed at a time, in one parallel kernel call.
At each speed the response settles for ``settle`` seconds, then ``window`` seconds are
measured: RMS (about zero) and amplitude (half peak-to-peak) of h, θ, y2, and a class:
``decayed`` (θ amplitude below 1e-4 rad, or still shrinking), ``lco`` (the amplitude of
four sub-windows varies by < 5 %), ``modulated`` (it varies more, up and down, as in the
paper's Fig. 9), ``transient`` (still growing: the settle time was too short, e.g. just
above U_f where growth is slow), ``diverged``.
A chain that decayed is re-seeded with θ = ``reseed`` at the next speed (a rest state would
never leave the equilibrium, and a decayed state would sit at subnormal floats); a chain
that diverged restarts from its θ0.

``executor`` (any ``concurrent.futures.Executor``: a process pool, or
``distributed.Client(...).get_executor()`` for a Dask cluster) runs groups of chains on
its workers; by default everything runs in-process in one batch.
"""

from __future__ import annotations

from concurrent.futures import Executor
from dataclasses import asdict, dataclass

import numpy as np

from ..integrate import advance_batch
from ..params import System

__all__ = ["SweepPoint", "classify_window", "run_chains", "sweep", "sweep_chains"]


@dataclass
class SweepPoint:
    speed: float
    branch: str            # "up" | "down" | "continuation"
    stable: bool
    kind: str              # "decayed" | "lco" | "modulated" | "transient" | "diverged"
    amp_h: float           # half peak-to-peak [m]
    amp_theta: float       # [rad]
    amp_y2: float          # [m]
    rms_h: float           # RMS about zero [m]
    rms_theta: float       # [rad]
    rms_y2: float          # [m]
    theta0: float | None = None  # the chain's initial amplitude [rad]
    instability: str | None = None  # continued orbits: "fold" | "period-doubling" | "torus"

    @classmethod
    def from_orbit(cls, orbit) -> SweepPoint:
        """A continued periodic orbit (:class:`~nes_env.analysis.continuation.Orbit`) as a
        diagram point on the ``continuation`` branch."""
        return cls(orbit.speed, "continuation", orbit.stable, "lco", orbit.amp_h,
                   orbit.amp_theta, orbit.amp_y2, orbit.rms_h, orbit.rms_theta, orbit.rms_y2,
                   instability=orbit.instability)

    def as_dict(self) -> dict:
        return asdict(self)


def classify_window(rec: np.ndarray) -> tuple[str, np.ndarray, np.ndarray]:
    """The class of a measured window ``rec`` (n, 3: h, θ, y2) and its half peak-to-peak
    amplitudes and RMS values (see the module docstring)."""
    half = (rec.max(axis=0) - rec.min(axis=0)) / 2
    rms = np.sqrt(np.mean(rec**2, axis=0))
    parts = np.array_split(rec[:, 1], 4)
    amps = np.array([(p.max() - p.min()) / 2 for p in parts])
    steady = amps.max() <= 1.05 * amps.min()
    monotone = np.all(np.diff(amps) < 0) or np.all(np.diff(amps) > 0)
    if half[1] < 1e-4 or (not steady and np.all(np.diff(amps) < 0)):
        return "decayed", half, rms
    if steady:
        return "lco", half, rms
    return ("transient" if monotone else "modulated"), half, rms


def run_chains(system: System, speed_rows: np.ndarray, theta0: np.ndarray, *, settle: float,
               window: float, dt: float, record_every: int, reseed: float) -> list[list[dict]]:
    """Advance chains (rows) through their speed sequences (speed_rows: chains × speeds)."""
    n_chain, n_speed = speed_rows.shape
    Y = np.zeros((n_chain, 6))
    Y[:, 1] = theta0
    n_settle = max(1, round(settle / dt))
    n_window = max(record_every, round(window / dt))
    n_rec = n_window // record_every + 1
    out: list[list[dict]] = [[] for _ in range(n_chain)]
    for j in range(n_speed):
        P = np.array([system.pack(float(u)) for u in speed_rows[:, j]])
        res = advance_batch(Y, P, dt, n_settle)
        diverged = res.diverged.copy()
        active = ~diverged
        res = advance_batch(Y, P, dt, n_window, active=active, record_every=record_every,
                            n_records=n_rec)
        diverged |= res.diverged
        for i in range(n_chain):
            rec = res.records[i][:, [0, 1, 2]]
            if diverged[i]:
                kind, half, rms = "diverged", np.full(3, np.nan), np.full(3, np.nan)
            else:
                kind, half, rms = classify_window(rec)
            out[i].append({"speed": float(speed_rows[i, j]), "kind": kind,
                           "half": half.tolist(), "rms": rms.tolist()})
            if diverged[i]:
                Y[i] = 0.0
                Y[i, 1] = theta0[i]
            elif kind == "decayed":
                Y[i] = 0.0
                Y[i, 1] = reseed
    return out


def sweep_chains(speeds: np.ndarray, amplitudes, directions
                 ) -> tuple[list[tuple[str, float]], np.ndarray, np.ndarray]:
    """The chains of a diagram: (direction, θ0) for each, their speed sequences (chains ×
    speeds: ``speeds`` up, reversed down) and their θ0."""
    chains = [(d, float(a)) for d in directions for a in amplitudes]
    rows = np.array([speeds if d == "up" else speeds[::-1] for d, _ in chains])
    return chains, rows, np.array([a for _, a in chains], dtype=float)


def sweep(system: System, speeds, *, amplitudes=(0.01,), directions=("up", "down"),
          settle: float = 60.0, window: float = 10.0, dt: float = 2e-3, record_every: int = 5,
          reseed: float = 1e-3, executor: Executor | None = None) -> list[SweepPoint]:
    """The brute-force diagram over ``speeds`` [m/s] (see the module docstring)."""
    chains, rows, theta0 = sweep_chains(np.asarray(speeds, dtype=float), amplitudes,
                                        directions)
    kw = {"settle": settle, "window": window, "dt": dt, "record_every": record_every,
          "reseed": reseed}
    if executor is None:
        results = run_chains(system, rows, theta0, **kw)
    else:
        futures = [executor.submit(run_chains, system, rows[i:i + 1], theta0[i:i + 1], **kw)
                   for i in range(len(chains))]
        results = [f.result()[0] for f in futures]
    points = []
    for (direction, a), chain in zip(chains, results, strict=True):
        for r in chain:
            h, rm = r["half"], r["rms"]
            nan = r["kind"] == "diverged"
            points.append(SweepPoint(
                r["speed"], direction, not nan, r["kind"],
                *(None if nan else float(v) for v in h),
                *(None if nan else float(v) for v in rm), theta0=float(a)))
    return points
