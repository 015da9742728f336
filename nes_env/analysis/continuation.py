"""Periodic orbits (LCOs): shooting with Newton, pseudo-arclength continuation in U, Floquet
multipliers and fold detection.

An orbit is (x0, T): φ_T(x0) = x0 with the phase condition θ̇(0) = 0 (x0 on the section
where the pitch rate vanishes). Flows are integrated by the batched compiled RK4 kernel with
``steps`` steps per period (dt = T/steps); the monodromy matrix M = ∂φ_T/∂x0 and ∂φ_T/∂U are
finite differences computed in the same batched call. The Floquet multipliers are the
eigenvalues of M; the orbit is stable when all but the trivial one (≈ 1) lie inside the unit
circle. Continuation starts from the normal-form prediction near the Hopf point and follows
the branch with pseudo-arclength steps; a sign change of dU/ds marks a fold (saddle-node of
cycles), where the branch turns back and its stability changes; :func:`stability_changes`
locates every change of stability (fold, torus, period doubling) along the branch.
Folds continued in a second parameter: :mod:`.fold_curves`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..params import System
from .normal_form import NormalForm, hopf_normal_form
from .shooting import (
    MIN_TURN_COS,
    SHARP_TURN_DS,
    Flow,
    ShootingError,
    monodromy,
    perturbed,
    shooting_jacobian,
    theta_dot_index,
)

__all__ = ["Orbit", "ShootingError", "StabilityChange", "continue_branch", "continue_orbits",
           "diagram_branch", "folds", "orbit_from_normal_form", "solve_orbit",
           "stability_changes"]


@dataclass
class Orbit:
    """A periodic orbit at speed U [m/s]: start x0 (active coordinates), period T [s],
    Floquet multipliers, stability, amplitudes (half peak-to-peak) and RMS (about zero) of
    h [m], θ [rad] and y2 [m]. ``instability`` says how an unstable orbit leaves, from its
    largest non-trivial multiplier: ``"fold"`` (real, > 1: a saddle-node branch),
    ``"period-doubling"`` (real, < −1: the attractor nearby is subharmonic, period 2, 4, …
    or irregular) or
    ``"torus"`` (a complex pair: a modulated, quasi-periodic response, Figs. 8–9); ``None``
    when stable."""

    speed: float
    x0: np.ndarray
    period: float
    multipliers: np.ndarray = field(repr=False)
    stable: bool
    amp_h: float
    amp_theta: float
    amp_y2: float
    rms_h: float
    rms_theta: float
    rms_y2: float
    instability: str | None = None


def _residual_and_jacobian(flow: Flow, x0, T, U, with_u: bool):
    n = len(x0)
    X, eps = perturbed(x0)
    du = 1e-5
    speeds = [U] * (n + 1)
    if with_u:
        X = np.vstack([X, x0])
        speeds.append(U + du)
    ends, _ = flow(X, np.array(speeds), T)
    phi, M = monodromy(ends[:n + 1], eps)
    dphi_du = (ends[n + 1] - phi) / du if with_u else None
    return phi - x0, M, flow.rhs(phi, flow.system.pack(U)), dphi_du


def _stability(M: np.ndarray, f0: np.ndarray, nes_active: bool):
    """Floquet multipliers, stability and the kind of instability. The trivial multiplier
    (1, along the flow f(x0)) is found by its eigenvector, not by its value, so a genuine
    multiplier near 1 (at a fold, or the nearly free NES mode near the Hopf point) is never
    mistaken for it. With an NES, multipliers within 1e-4 of the unit circle count as
    neutral (the free mode's finite-difference noise)."""
    mult, vecs = np.linalg.eig(M)
    along = np.abs(np.conj(vecs).T @ f0) / (np.linalg.norm(vecs, axis=0) * np.linalg.norm(f0))
    others = np.delete(mult, int(np.argmax(along)))
    worst = others[int(np.argmax(np.abs(others)))]
    if abs(worst) < 1.0 + (1e-4 if nes_active else 0.0):
        return mult, True, None
    if abs(worst.imag) > 1e-9 * abs(worst):
        return mult, False, "torus"
    return mult, False, "fold" if worst.real > 0 else "period-doubling"


def _finish(flow: Flow, x0, T, U, M) -> Orbit:
    _, rec = flow(x0[None, :], np.array([U]), T, record=True)
    r = rec[0]
    half = (r.max(axis=0) - r.min(axis=0)) / 2
    rms = np.sqrt(np.mean(r[:-1] ** 2, axis=0))  # over one period, about zero
    mult, stable, how = _stability(M, flow.rhs(x0, flow.system.pack(U)),
                                   flow.system.nes.active)
    return Orbit(float(U), x0.copy(), float(T), mult, stable, float(half[0]), float(half[1]),
                 float(half[2]), float(rms[0]), float(rms[1]), float(rms[2]), how)


def solve_orbit(system: System, speed: float, x0: np.ndarray, period: float, *,
                steps: int = 400, tol: float = 1e-9, max_iter: int = 20) -> Orbit:
    """Newton on (x0, T) at fixed speed: φ_T(x0) = x0, θ̇(0) = 0 (damped: a step that
    diverges or does not reduce the residual is halved)."""
    flow = Flow(system, steps)
    k = theta_dot_index(system)
    x, T = np.array(x0, dtype=float), float(period)
    n = len(x)

    def residual(x, T):
        r, M, f_end, _ = _residual_and_jacobian(flow, x, T, speed, False)
        return np.concatenate([r, [x[k]]]), M, f_end

    F, M, f_end = residual(x, T)
    for _ in range(max_iter):
        if np.linalg.norm(F) < tol * max(1.0, np.linalg.norm(x)):
            return _finish(flow, x, T, speed, M)
        dx = np.linalg.lstsq(shooting_jacobian(M, f_end, k), -F, rcond=None)[0]
        step = 1.0
        for _ in range(8):
            try:
                if T + step * dx[n] <= 0.0:
                    raise FloatingPointError("non-positive period")
                trial = residual(x + step * dx[:n], T + step * dx[n])
                if np.linalg.norm(trial[0]) < np.linalg.norm(F):
                    break
            except FloatingPointError:
                pass
            step *= 0.5
        else:
            break
        x, T = x + step * dx[:n], T + step * dx[n]
        F, M, f_end = trial
    raise ShootingError(f"shooting did not converge at U = {speed} m/s")


def orbit_from_normal_form(nf: NormalForm, system: System, speed: float):
    """The normal form's cycle near U_f (to second order) as a shooting start: the point of
    maximum pitch (where θ̇ = 0) and the period."""
    cycle = nf.cycle(speed)
    if cycle is None:
        raise ValueError(f"speed = {speed} is invalid: no {nf.type} cycle on that side of U_f")
    x, period = cycle
    x0 = x[int(np.argmax(x[:, 1]))].copy()
    x0[theta_dot_index(system)] = 0.0
    return x0, period


def _orbits_near_hopf(system: System, nf: NormalForm, delta: float, steps: int):
    """Two orbits on the Hopf branch, at U_f ± δ and ± 2δ, from the normal-form cycle.

    The normal form is only asymptotic, and where l1 is small (the Sect. 5.3 wing with the
    5 % NES) its amplitude is 30 % off already at δ = 0.02 m/s, so δ is halved until both
    shootings
    converge to orbits within 20 % of the predicted θ amplitude (the wing alone needs no
    halving at the default δ)."""
    side = -1.0 if nf.type == "subcritical" else 1.0
    for _ in range(8):
        pair = []
        for u in (nf.flutter_speed + side * delta, nf.flutter_speed + 2 * side * delta):
            try:
                orbit = solve_orbit(system, u, *orbit_from_normal_form(nf, system, u),
                                    steps=steps)
            except (ShootingError, FloatingPointError):
                break
            if abs(orbit.amp_theta / nf.amplitude(u)["theta"] - 1.0) > 0.2:
                break
            pair.append(orbit)
        if len(pair) == 2:
            return pair
        delta /= 2
    raise ShootingError(f"no LCO found near the Hopf point U_f = {nf.flutter_speed:.4f} m/s")


def _vec(o: Orbit) -> np.ndarray:
    return np.concatenate([o.x0, [o.period, o.speed]])


def continue_branch(system: System, first: Orbit, second: Orbit, *, u_min: float,
                    u_max: float, ds: float = 0.02, ds_max: float = 0.1, max_points: int = 300,
                    steps: int = 400) -> list[Orbit]:
    """Pseudo-arclength continuation in U of the branch through two nearby orbits, in the
    direction from ``first`` to ``second``, while U stays in [u_min, u_max].

    Predictor along the secant tangent, Newton corrector on the shooting equations plus the
    arclength condition; a corrector that fails, jumps far (more than 10 ds), makes U or T
    non-positive, turns the secant by more than ~25° (a jump onto another leg of the
    branch) or collapses onto the equilibrium halves the step. Stops out of the speed
    range, or where the amplitude falls to a quarter of the start's (back at a Hopf
    point). Returns [first, second, ...]."""
    flow = Flow(system, steps)
    k = theta_dot_index(system)
    n = len(first.x0)
    orbits = [first, second]
    tangent = _vec(second) - _vec(first)
    tangent /= np.linalg.norm(tangent)
    X = _vec(second)
    smallest = 0.25 * min(np.linalg.norm(first.x0), np.linalg.norm(second.x0))
    while len(orbits) < max_points:
        pred = X + ds * tangent
        Y, M = _correct(flow, k, pred, tangent, ds)
        if Y is not None:
            secant = (Y - X) / np.linalg.norm(Y - X)
            if (np.linalg.norm(Y[:n]) < 0.5 * np.linalg.norm(X[:n])  # onto the equilibrium
                    or (secant @ tangent < MIN_TURN_COS and ds > SHARP_TURN_DS)):
                Y = None
        if Y is None:
            ds *= 0.5
            if ds < 1e-5:
                break
            continue
        tangent, X = secant, Y
        orbits.append(_finish(flow, Y[:n], Y[n], Y[n + 1], M))
        if not u_min <= Y[n + 1] <= u_max or np.linalg.norm(Y[:n]) < smallest:
            break  # out of the speed range, or back at a Hopf point (zero amplitude)
        ds = min(ds * 1.3, ds_max)
    return orbits


def _correct(flow: Flow, k: int, pred: np.ndarray, tangent: np.ndarray, ds: float):
    """Newton from the predictor onto the branch: (Y, monodromy) or (None, None)."""
    n = len(pred) - 2
    Y = pred.copy()
    for _ in range(12):
        x, T, U = Y[:n], Y[n], Y[n + 1]
        if T <= 0.0 or U <= 0.0 or np.linalg.norm(Y - pred) > 10.0 * ds:
            return None, None
        try:
            r, M, f_end, dphi_du = _residual_and_jacobian(flow, x, T, U, True)
        except FloatingPointError:
            return None, None
        F = np.concatenate([r, [x[k]], [tangent @ (Y - pred)]])
        if np.linalg.norm(F) < 1e-9 * max(1.0, np.linalg.norm(x)):
            return Y, M
        J = np.zeros((n + 2, n + 2))
        J[:n + 1, :n + 1] = shooting_jacobian(M, f_end, k)
        J[:n, n + 1] = dphi_du
        J[n + 1] = tangent
        try:
            Y = Y + np.linalg.solve(J, -F)
        except np.linalg.LinAlgError:
            return None, None
    return None, None


def continue_orbits(system: System, *, u_min: float, u_max: float, delta: float = 0.05,
                    ds: float = 0.02, ds_max: float = 0.1, max_points: int = 300,
                    steps: int = 400, normal_form: NormalForm | None = None) -> list[Orbit]:
    """The LCO branch born at the Hopf point, by pseudo-arclength continuation in U.

    Starts ``delta`` m/s from U_f (less when the normal form is not accurate enough there,
    see :func:`_orbits_near_hopf`) on the side where the normal form puts the cycle and
    follows the branch (through folds) while U stays in [u_min, u_max]. Each returned
    orbit carries its Floquet multipliers and stability; ``fold`` marks are where dU/ds
    changes sign (see :func:`folds`). With an NES the state has all six coordinates: the
    NES's free mode (no linear stiffness) is neutral only at zero amplitude, so the orbits
    are isolated and shooting is regular once the cycle has a finite amplitude.
    """
    nf = normal_form or hopf_normal_form(system)
    first, second = _orbits_near_hopf(system, nf, delta, steps)
    return continue_branch(system, first, second, u_min=u_min, u_max=u_max, ds=ds,
                           ds_max=ds_max, max_points=max_points, steps=steps)


def folds(orbits: list[Orbit]) -> list[int]:
    """Indices where the branch turns in U (saddle-node of cycles between i−1 and i+1)."""
    u = np.array([o.speed for o in orbits])
    du = np.diff(u)
    return [i + 1 for i in range(len(du) - 1) if du[i] * du[i + 1] < 0]


@dataclass
class StabilityChange:
    """A point of a continued branch where its stability changes: ``kind`` is how the
    orbit on the unstable side loses it (``"fold"``, ``"period-doubling"``, ``"torus"``,
    see :class:`Orbit`), ``orbit`` the orbit located there, ``index`` the position on the
    branch (between orbits index − 1 and index)."""

    kind: str
    orbit: Orbit
    index: int

    @property
    def speed(self) -> float:
        return self.orbit.speed


def stability_changes(system: System, orbits: list[Orbit], *, steps: int = 400,
                      tol: float = 1e-5) -> list[StabilityChange]:
    """Locate every change of stability along a branch from :func:`continue_orbits`.

    Between two consecutive orbits of different stability, the point is found by bisection
    along their secant, each trial point corrected onto the branch (Newton with the
    secant as arclength direction), until the speeds of the bracketing orbits differ by
    less than ``tol`` m/s (or 40 halvings). The default continuation steps place a change
    only to within a step (up to a few 0.01 m/s)."""
    flow = Flow(system, steps)
    k = theta_dot_index(system)
    n = len(orbits[0].x0)
    out = []
    for i in range(1, len(orbits)):
        lo, hi = orbits[i - 1], orbits[i]
        if lo.stable == hi.stable:
            continue
        kind = (hi if lo.stable else lo).instability
        a, b = _vec(lo), _vec(hi)
        for _ in range(40):
            if abs(a[n + 1] - b[n + 1]) < tol:
                break
            secant = b - a
            step = np.linalg.norm(secant)
            pred = a + 0.5 * secant
            Y, M = _correct(flow, k, pred, secant / step, step)
            if Y is None:
                break
            mid = _finish(flow, Y[:n], Y[n], Y[n + 1], M)
            if mid.stable == lo.stable:
                a = Y
            else:
                b = Y
        Y = b if lo.stable else a  # the unstable side, which carries the kind
        x, T, U = Y[:n], Y[n], Y[n + 1]
        _, M, _, _ = _residual_and_jacobian(flow, x, T, U, False)
        out.append(StabilityChange(kind, _finish(flow, x, T, U, M), i))
    return out


def diagram_branch(system: System, *, u_min: float, u_max: float, max_points: int = 300):
    """The Hopf branch of a bifurcation diagram: its orbits as ``continuation`` points
    (:class:`~nes_env.analysis.bifurcation.SweepPoint`) and its located stability changes."""
    from .bifurcation import SweepPoint

    orbits = continue_orbits(system, u_min=u_min, u_max=u_max, max_points=max_points)
    return [SweepPoint.from_orbit(o) for o in orbits], stability_changes(system, orbits)
