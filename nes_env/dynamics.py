"""Equations of motion of the airfoil–NES system, written once.

State ``Y = (h, θ, y2, ḣ, θ̇, ẏ2)`` (Eq. 15): plunge h [m] positive down, pitch θ [rad]
positive nose-up, NES displacement y2 [m] relative to the wing, and their rates.
Every integrator (compiled RK4, scipy DOP853, batched kernels) and every analysis calls
:func:`accelerations`, which reads the packed parameter vector of
:meth:`nes_env.params.System.pack`.

From the Lagrangian of the paper's Appendix, with S = m1 e + m2 d, c = cos θ, s = sin θ::

    [m1+m2   S c        m2    ] [ḧ ]   [−L + S θ̇² s − k_h(h) h − C_h ḣ      ]
    [S c     I_e+m2 d²  m2 d c] [θ̈ ] = [ M − k_θ(θ) θ − C_θ θ̇                ]
    [m2      m2 d c     m2    ] [ÿ2]   [ m2 d θ̇² s − k_n0 y2 − k_n2 y2³ − C_y2 ẏ2]

The paper's Eq. 3 prints ``−2 m2 d θ̇² sin θ``; its own Lagrangian gives the factor 1 used
here (the centripetal term of the NES mass). Eq. 13's ``h/U`` in α_eff is ``ḣ/U``. Lift
opposes positive (downward) plunge. Eliminating ÿ2 with the third row leaves a 2×2 system
whose determinant is at least ``m1 I_cg > 0`` and which, with m2 = 0, is exactly the 2-DOF
wing — so no special case breaks the NES-free limit.

The gust velocity ``w_g`` [m/s] (upward positive) enters as ``w_g / U`` in α_eff: an upward
gust raises the effective angle of attack and the lift.
"""

from __future__ import annotations

import math

import numpy as np

from .compiled import kernel
from .params import N_PARAMS, P, System

__all__ = [
    "accelerations",
    "accelerations_and_loads",
    "derivative",
    "energies",
    "energies_one",
    "frozen",
    "linear_matrices",
    "nes_potential",
    "nes_power",
    "nes_power_one",
    "power_terms",
    "station_accelerations",
]

_M1, _IE, _B, _A, _E = P["m1"], P["I_e"], P["b"], P["a"], P["e"]
_KH0, _KH1, _KH2 = P["k_h0"], P["k_h1"], P["k_h2"]
_KT0, _KT1, _KT2 = P["k_theta0"], P["k_theta1"], P["k_theta2"]
_CH, _CT, _RHO, _CS, _CLA, _U = P["C_h"], P["C_theta"], P["rho"], P["cs"], P["cl_alpha"], P["U"]
_M2, _D, _KN0, _KN2, _CY2, _EXACT = P["m2"], P["d"], P["k_n0"], P["k_n2"], P["C_y2"], P["exact"]


@kernel(inline=True)
def frozen(p):
    """The parameter vector as a tuple, read once: the kernels' loops then hold the values
    in registers (an array could be written by any store in the loop, so LLVM would reload
    it and redo every product of parameters at each right-hand side). Same numbers."""
    return (p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12],
            p[13], p[14], p[15], p[16], p[17], p[18], p[19], p[20], p[21], p[22])


@kernel(inline=True)
def with_nes_settings(q, k_n2, c_y2):
    """The frozen parameters ``q`` with the NES's k_n2 and C_y2 replaced: a device that
    moves at every RK4 step keeps its settings in registers, not in the parameter array."""
    return (q[0], q[1], q[2], q[3], q[4], q[5], q[6], q[7], q[8], q[9], q[10], q[11], q[12],
            q[13], q[14], q[15], q[16], q[17], q[18], q[19], k_n2, c_y2, q[22])


if N_PARAMS != 23:  # frozen lists every entry
    raise ImportError(f"dynamics.frozen reads 23 parameters, System.pack has {N_PARAMS}")
if (_KN2, _CY2) != (20, 21):  # with_nes_settings replaces these two
    raise ImportError(f"dynamics.with_nes_settings replaces entries 20 and 21, k_n2 and C_y2 "
                      f"are at {_KN2} and {_CY2}")


@kernel(inline=True)
def _trig(theta, p):
    """(cos θ, sin θ), exact or small-angle (Eqs. 10–12: 1 − θ²/2, θ)."""
    if p[_EXACT] != 0.0:
        return math.cos(theta), math.sin(theta)
    return 1.0 - 0.5 * theta * theta, theta


@kernel(inline=True)
def aero_load(theta, h_dot, theta_dot, p, w_gust):
    """Quasi-steady lift L [N/m] and moment about the elastic axis M [N m/m] (Eq. 13)."""
    U = p[_U]
    b = p[_B]
    a = p[_A]
    alpha = theta + (h_dot + w_gust) / U + (0.5 - a) * b * theta_dot / U
    q = p[_RHO] * U * U * b * p[_CLA] * (alpha - p[_CS] * alpha * alpha * alpha)
    return q, q * b * (0.5 + a)


@kernel(inline=True)
def nes_spring_force(y2, y2_dot, p):
    """Force of the NES spring and damper on the NES mass, upward of y2 reversed [N]."""
    return p[_KN0] * y2 + p[_KN2] * y2 * y2 * y2 + p[_CY2] * y2_dot


@kernel(inline=True)
def nes_potential(y2, k_n0, k_n2):
    """Potential energy of the NES spring [J/m]: ½ k_n0 y2² + ¼ k_n2 y2⁴."""
    y2sq = y2 * y2
    return 0.5 * k_n0 * y2sq + 0.25 * k_n2 * y2sq * y2sq


@kernel(inline=True)
def accelerations_and_loads(h, theta, y2, h_dot, theta_dot, y2_dot, p, w_gust):
    """(ḧ [m/s²], θ̈ [rad/s²], ÿ2 [m/s²], L [N/m], M [N m/m]) from Eqs. 1–3 (or 10–12
    with p[exact] = 0): the accelerations and the aerodynamic loads they come from."""
    m1 = p[_M1]
    e = p[_E]
    m2 = p[_M2]
    d = p[_D]
    c, s = _trig(theta, p)
    lift, moment = aero_load(theta, h_dot, theta_dot, p, w_gust)
    S = m1 * e + m2 * d
    f1 = (-lift + S * theta_dot * theta_dot * s
          - (p[_KH0] + (p[_KH1] + p[_KH2] * h) * h) * h - p[_CH] * h_dot)
    f2 = (moment - (p[_KT0] + (p[_KT1] + p[_KT2] * theta) * theta) * theta
          - p[_CT] * theta_dot)
    f3 = 0.0
    if m2 > 0.0:
        f3 = m2 * d * theta_dot * theta_dot * s - nes_spring_force(y2, y2_dot, p)
    # Rows 1 and 2 after eliminating ÿ2 with row 3.
    a11 = m1
    a12 = m1 * e * c
    a22 = p[_IE] + m2 * d * d * (1.0 - c * c)
    r1 = f1 - f3
    r2 = f2 - d * c * f3
    det = a11 * a22 - a12 * a12
    h_ddot = (r1 * a22 - a12 * r2) / det
    theta_ddot = (a11 * r2 - a12 * r1) / det
    y2_ddot = 0.0
    if m2 > 0.0:
        y2_ddot = f3 / m2 - h_ddot - d * c * theta_ddot
    return h_ddot, theta_ddot, y2_ddot, lift, moment


@kernel
def accelerations(h, theta, y2, h_dot, theta_dot, y2_dot, p, w_gust):
    """(ḧ [m/s²], θ̈ [rad/s²], ÿ2 [m/s²]) from Eqs. 1–3 (or 10–12 with p[exact] = 0)."""
    a = accelerations_and_loads(h, theta, y2, h_dot, theta_dot, y2_dot, p, w_gust)
    return a[0], a[1], a[2]


@kernel
def station_accelerations(x_front, x_back, y, p, w_gust):
    """Vertical accelerations [m/s², positive down] of two chord points ``x_front``,
    ``x_back`` [m aft of the elastic axis]: what accelerometers there measure. A point at x
    is at h + x sin θ, so its acceleration is ḧ + x (θ̈ cos θ − θ̇² sin θ)."""
    h_ddot, theta_ddot, _ = accelerations(y[0], y[1], y[2], y[3], y[4], y[5], p, w_gust)
    c, s = _trig(y[1], p)
    rotation = theta_ddot * c - y[4] * y[4] * s
    return h_ddot + x_front * rotation, h_ddot + x_back * rotation


@kernel(inline=True)
def power_terms(h_dot, theta_dot, y2_dot, lift, moment, p):
    """(aerodynamic power on the wing [W/m], structural damping dissipation [W/m], NES
    damper dissipation [W/m]) at one state: −L ḣ + M θ̇ (h positive down, lift up;
    the gust acts through L), C_h ḣ² + C_θ θ̇², C_y2 ẏ2². With the actuator work these
    are every flow into or out of E_wing + E_nes."""
    return (moment * theta_dot - lift * h_dot,
            p[_CH] * h_dot * h_dot + p[_CT] * theta_dot * theta_dot,
            p[_CY2] * y2_dot * y2_dot)


@kernel
def derivative(y, p, w_gust, out):
    """dY/dt into ``out`` (the first-order form used by scipy and the analyses)."""
    acc = accelerations(y[0], y[1], y[2], y[3], y[4], y[5], p, w_gust)
    out[0] = y[3]
    out[1] = y[4]
    out[2] = y[5]
    out[3] = acc[0]
    out[4] = acc[1]
    out[5] = acc[2]


@kernel(inline=True)
def energies_one(y, p):
    """(E_wing, E_nes) [J/m] of one state; see :func:`energies`."""
    h, theta, y2, hd, td, yd = y[0], y[1], y[2], y[3], y[4], y[5]
    c, _ = _trig(theta, p)
    m1, e, m2, d = p[_M1], p[_E], p[_M2], p[_D]
    kinetic_wing = 0.5 * m1 * hd * hd + 0.5 * p[_IE] * td * td + m1 * e * hd * td * c
    potential_wing = (0.5 * p[_KH0] * h * h + p[_KH1] * h**3 / 3.0 + 0.25 * p[_KH2] * h**4
                      + 0.5 * p[_KT0] * theta**2 + p[_KT1] * theta**3 / 3.0
                      + 0.25 * p[_KT2] * theta**4)
    e_nes = 0.0
    if m2 > 0.0:
        vz = hd + yd + d * td * c
        e_nes = (0.5 * m2 * (vz * vz + d * d * td * td * (1.0 - c * c))
                 + 0.5 * p[_KN0] * y2 * y2 + 0.25 * p[_KN2] * y2**4)
    return kinetic_wing + potential_wing, e_nes


@kernel
def _energies_many(Y, Pm, out):
    for i in range(Y.shape[0]):
        out[i, 0], out[i, 1] = energies_one(Y[i], Pm[i])


@kernel(inline=True)
def nes_power_one(y, p, w_gust):
    """Power from the wing into the NES [W/m] at one state; see :func:`nes_power`."""
    theta, y2, hd, td, yd = y[1], y[2], y[3], y[4], y[5]
    m2, d = p[_M2], p[_D]
    if m2 <= 0.0:
        return 0.0
    c, s = _trig(theta, p)
    theta_ddot = accelerations_and_loads(y[0], theta, y2, hd, td, yd, p, w_gust)[1]
    # Vertical spring/damper force at the attachment point, plus the chordwise constraint
    # force doing work on the NES mass as the section rotates.
    return (-(hd + d * td * c) * nes_spring_force(y2, yd, p)
            + m2 * d * d * td * s * (theta_ddot * s + td * td * c))


@kernel
def _nes_power_many(Y, Pm, w_gust, out):
    for i in range(Y.shape[0]):
        out[i] = nes_power_one(Y[i], Pm[i], w_gust[i])


def _param_rows(p: np.ndarray, n: int) -> np.ndarray:
    """Parameters per state row: p is one vector (N_PARAMS,) or one per row (n, N_PARAMS)."""
    p = np.asarray(p, dtype=np.float64)
    return np.ascontiguousarray(np.broadcast_to(p, (n, p.shape[-1])))


def energies(states: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Mechanical energy [J per metre span] of wing and NES: array (..., 2) = (E_wing, E_nes).

    E_wing: kinetic energy of the section plus the potential of the plunge and pitch springs.
    E_nes: kinetic energy of the NES mass in the fixed frame plus the potential of its spring.
    Their sum is conserved when damping and aerodynamics are switched off. ``p``: one
    parameter vector, or one per state (for NES settings that change in time).
    """
    Y = np.ascontiguousarray(states, dtype=np.float64).reshape(-1, 6)
    out = np.empty((Y.shape[0], 2))
    _energies_many(Y, _param_rows(p, Y.shape[0]), out)
    return out.reshape((*np.shape(states)[:-1], 2))


def nes_power(states: np.ndarray, p: np.ndarray, w_gust: np.ndarray | float = 0.0) -> np.ndarray:
    """Power flowing from the wing into the NES [W per metre span], shape ``states.shape[:-1]``.

    P_in = d E_nes / dt + C_y2 ẏ2²: what the NES stores plus what its damper dissipates.
    """
    Y = np.ascontiguousarray(states, dtype=np.float64).reshape(-1, 6)
    w = np.broadcast_to(np.asarray(w_gust, dtype=np.float64), (Y.shape[0],)).copy()
    out = np.empty(Y.shape[0])
    _nes_power_many(Y, _param_rows(p, Y.shape[0]), w, out)
    return out.reshape(np.shape(states)[:-1])


def linear_matrices(system: System, speed: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, damping and stiffness matrices of the motion linearised about rest (Eq. 14).

    ``M q̈ + C q̇ + K q = 0`` with q = (h, θ, y2); C and K include the aerodynamic terms
    derived from Eq. 13 (the extracted Eq. 14 has sign errors and a missing moment row):
    L ≈ ρU²bC_lα (θ + ḣ/U + (½ − a) b θ̇/U) and M_aero = (½ + a) b L.
    Without an NES the y2 row and column are dropped (2×2).
    The tests check these against the Jacobian of :func:`accelerations`.
    """
    w = system.wing
    m2, d = system.m2, system.d
    S = w.m1 * w.e + m2 * d
    q = w.rho * speed**2 * w.b * w.cl_alpha          # lift per radian [N/m /rad]
    arm = (0.5 + w.a) * w.b                          # moment arm of the lift [m]
    ka = np.array([[0.0, q], [0.0, -arm * q]])        # −aero force per displacement
    lag = (0.5 - w.a) * w.b                          # θ̇ lever in α_eff [m]
    ca = np.array([[q / speed, q * lag / speed], [-arm * q / speed, -arm * q * lag / speed]])
    M = np.array([[w.m1 + m2, S, m2], [S, w.I_e + m2 * d * d, m2 * d], [m2, m2 * d, m2]])
    C = np.diag([w.C_h, w.C_theta, system.nes.C_y2])
    K = np.diag([w.k_h0, w.k_theta0, system.nes.k_n0])
    C[:2, :2] += ca
    K[:2, :2] += ka
    if not system.nes.active:
        return M[:2, :2], C[:2, :2], K[:2, :2]
    return M, C, K
