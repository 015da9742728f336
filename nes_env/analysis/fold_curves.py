"""Fold-of-cycle continuation: the saddle-node of LCOs followed in the plane of U and a
second wing or NES parameter (c_s, k_θ2, C_y2, ...).

The unknowns are (x0, T, U, p): the shooting equations of :mod:`.continuation` plus a
bordering scalar g that vanishes exactly where the shooting Jacobian is singular, solved by
Newton and pseudo-arclength steps, every finite-difference column in one batched kernel
call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import System
from .continuation import Orbit, folds
from .shooting import (
    MIN_TURN_COS,
    SHARP_TURN_DS,
    Flow,
    ShootingError,
    active_coords,
    monodromy,
    perturbed,
    shooting_jacobian,
    theta_dot_index,
)

__all__ = ["FoldPoint", "continue_fold", "with_parameter"]


def with_parameter(system: System, name: str, value: float) -> System:
    """``system`` with one wing or NES field set (``cs``, ``k_theta2``, ``mass_ratio``, ...)."""
    from dataclasses import fields, replace

    if name in {f.name for f in fields(system.wing)}:
        return replace(system, wing=replace(system.wing, **{name: float(value)}))
    if name in {f.name for f in fields(system.nes)}:
        return replace(system, nes=replace(system.nes, **{name: float(value)}))
    raise ValueError(f"parameter = {name!r} is invalid: valid a WingParams or NESParams field")


@dataclass
class FoldPoint:
    """A saddle-node of cycles: speed U [m/s], second parameter value, orbit start, period."""

    speed: float
    parameter: float
    x0: np.ndarray
    period: float
    amp_theta: float


class _FoldSystem:
    """Residual of the fold-of-cycle system at points Z = (x0, T, U, p), many at once:
    φ_T(x0) − x0 = 0, θ̇(0) = 0 and g = 0, where g is the bordering scalar of the shooting
    Jacobian A = [[M − I, f(φ_T)], [e_θ̇ᵀ, 0]]: [[A, b], [cᵀ, 0]] (v, g) = (0, 1); g = 0
    exactly where A is singular (the orbit branch turns in U)."""

    def __init__(self, system: System, name: str, steps: int):
        self.system, self.name, self.steps = system, name, steps
        self.k = theta_dot_index(system)
        self.n = len(active_coords(system))
        self.b = self.c = None

    def _shoot(self, Z: np.ndarray):
        """(φ, M, f_end, A) for each row of Z (m, n + 3), batched per distinct period."""
        n, m = self.n, len(Z)
        flow = Flow(self.system, self.steps)
        out = [None] * m
        for T in np.unique(Z[:, n]):
            rows = np.nonzero(Z[:, n] == T)[0]
            packed = [with_parameter(self.system, self.name, Z[r, n + 2]).pack(Z[r, n + 1])
                      for r in rows]
            starts, steps = zip(*(perturbed(Z[r, :n]) for r in rows), strict=True)
            ends, _ = flow.run(np.vstack(starts), np.repeat(packed, n + 1, axis=0), T)
            for q, r in enumerate(rows):
                phi, M = monodromy(ends[q * (n + 1):(q + 1) * (n + 1)], steps[q])
                f_end = flow.rhs(phi, packed[q])
                out[r] = (phi, M, f_end, shooting_jacobian(M, f_end, self.k))
        return out

    def set_border(self, A: np.ndarray) -> None:
        U, _, Vt = np.linalg.svd(A)
        self.b, self.c = U[:, -1], Vt[-1]

    def g(self, A: np.ndarray) -> float:
        n1 = A.shape[0]
        Bm = np.zeros((n1 + 1, n1 + 1))
        Bm[:n1, :n1] = A
        Bm[:n1, n1] = self.b
        Bm[n1, :n1] = self.c
        rhs = np.zeros(n1 + 1)
        rhs[n1] = 1.0
        return float(np.linalg.solve(Bm, rhs)[n1])

    def residuals(self, Z: np.ndarray) -> np.ndarray:
        """R(Z) (m, n + 2) for each row of Z."""
        n = self.n
        out = []
        for z, (phi, _, _, A) in zip(Z, self._shoot(Z), strict=True):
            out.append(np.concatenate([phi - z[:n], [z[self.k]], [self.g(A)]]))
        return np.array(out)

    def jacobian(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """R(z) and its finite-difference Jacobian (n + 2, n + 3), in one batched shoot."""
        h = np.array([1e-7 * max(1.0, abs(v)) for v in z])
        Z = np.vstack([z, z + np.diag(h)])
        R = self.residuals(Z)
        return R[0], ((R[1:] - R[0]).T / h)


def continue_fold(system: System, orbits: list[Orbit], parameter: str, p_min: float,
                  p_max: float, *, ds: float = 0.05, max_points: int = 60, steps: int = 400,
                  direction: int = 1, fold: int = 0) -> list[FoldPoint]:
    """Continue a fold of cycles found on ``orbits`` (from :func:`continue_orbits`) in
    the (U, ``parameter``) plane while the parameter stays in [p_min, p_max].

    ``fold`` picks which, in order along the branch from the Hopf point (0 the first, −1
    the last: with the 5 % NES the first is the small-amplitude fold at 19.9 m/s, the last
    the low-speed fold at 11.3 m/s that bounds the bistable range). The fold is first
    located exactly (Newton on φ_T(x0) = x0, θ̇(0) = 0, g = 0 in (x0, T, U) at the current
    parameter value), then followed by pseudo-arclength steps in (x0, T, U, p), towards
    increasing (``direction=1``) or decreasing (−1) parameter. Returns the fold points
    (speed, parameter value, orbit, θ amplitude).
    """
    idx = folds(orbits)
    if not idx:
        raise ValueError("orbits is invalid: no fold on this branch")
    if not -len(idx) <= fold < len(idx):
        at = ", ".join(f"{orbits[i].speed:.3f}" for i in idx)
        raise ValueError(f"fold = {fold} is invalid: valid {-len(idx)}..{len(idx) - 1} "
                         f"(the branch folds at U = {at} m/s)")
    o = orbits[idx[fold]]
    current = getattr(system.wing, parameter, None)
    if current is None:
        current = getattr(system.nes, parameter)
    fs = _FoldSystem(system, parameter, steps)
    n = fs.n
    z = np.concatenate([o.x0, [o.period, o.speed, float(current)]])
    fs.set_border(fs._shoot(z[None, :])[0][3])
    # locate the fold at the current parameter value: drop the p column
    for _ in range(20):
        R, J = fs.jacobian(z)
        if np.linalg.norm(R) < 1e-9:
            break
        dz = np.linalg.lstsq(J[:, :n + 2], -R, rcond=None)[0]
        z[:n + 2] += dz
    else:
        raise ShootingError("could not locate the fold of cycles")
    points = [_fold_point(fs, z)]
    R, J = fs.jacobian(z)
    tangent = np.linalg.svd(J)[2][-1]
    if tangent[n + 2] * direction < 0:
        tangent = -tangent
    while len(points) < max_points:
        pred = z + ds * tangent
        y = pred.copy()
        ok = False
        for _ in range(10):
            try:
                R, J = fs.jacobian(y)
            except FloatingPointError:
                break
            F = np.concatenate([R, [tangent @ (y - pred)]])
            if np.linalg.norm(F) < 1e-9:
                ok = True
                break
            try:
                y = y + np.linalg.solve(np.vstack([J, tangent]), -F)
            except np.linalg.LinAlgError:
                break
        if ok:
            secant = (y - z) / np.linalg.norm(y - z)
            ok = secant @ tangent >= MIN_TURN_COS or ds <= SHARP_TURN_DS  # same leg
        if not ok:
            ds *= 0.5
            if ds < 1e-4:
                break
            continue
        tangent = secant
        z = y
        fs.set_border(fs._shoot(z[None, :])[0][3])
        points.append(_fold_point(fs, z))
        if not p_min <= z[n + 2] <= p_max:
            break
    return points


def _fold_point(fs: _FoldSystem, z: np.ndarray) -> FoldPoint:
    n = fs.n
    system = with_parameter(fs.system, fs.name, z[n + 2])
    flow = Flow(system, fs.steps)
    _, rec = flow(z[None, :n], np.array([z[n + 1]]), z[n], record=True)
    th = rec[0][:, 1]
    return FoldPoint(float(z[n + 1]), float(z[n + 2]), z[:n].copy(), float(z[n]),
                     float((th.max() - th.min()) / 2))
