"""Atmospheric disturbances: discrete 1-cosine gusts and continuous vertical turbulence.

The gust velocity w_g [m/s] is vertical, positive up, and enters the aerodynamics through
α_eff as w_g / U (see :mod:`nes_env.dynamics`): an upward gust raises the lift.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .compiled import kernel
from .params import check_value

__all__ = ["TURBULENCE_MODELS", "DrydenTurbulence", "GustSchedule", "OneMinusCosineGust",
           "Turbulence", "TurbulenceStream", "VonKarmanTurbulence"]


class OneMinusCosineGust:
    """Discrete 1-cosine gust, the certification form (e.g. EASA CS-25.341).

    ``w(s) = (U_ds / 2) (1 − cos(π s / H))`` for ``0 ≤ s ≤ 2H`` and 0 elsewhere, where
    ``s = U (t − t0)`` is the distance flown into the gust, ``H`` the gust gradient
    (half-length) [m] and ``U_ds`` the peak (design) gust velocity [m/s]. Frozen gust
    convected at the flight speed ``U`` [m/s], so it lasts ``2H / U`` seconds.
    """

    def __init__(self, amplitude: float, length: float, speed: float, start: float = 0.0):
        check_value("gust_amplitude", amplitude, unit="m/s")
        check_value("gust_length", length, low=0.0, low_open=True, unit="m")
        check_value("speed", speed, low=0.0, low_open=True, unit="m/s")
        check_value("gust_start", start, low=0.0, unit="s")
        self.amplitude = float(amplitude)
        self.length = float(length)
        self.speed = float(speed)
        self.start = float(start)

    @property
    def duration(self) -> float:
        """Time the wing spends in the gust [s]: 2H / U."""
        return 2.0 * self.length / self.speed

    def __call__(self, t: np.ndarray) -> np.ndarray:
        s = self.speed * (np.asarray(t, dtype=np.float64) - self.start)
        inside = (s >= 0.0) & (s <= 2.0 * self.length)
        return np.where(inside, 0.5 * self.amplitude * (1.0 - np.cos(np.pi * s / self.length)),
                        0.0)


class GustSchedule:
    """Any number of 1-cosine gusts at chosen times: ``[(start [s], U_ds [m/s], H [m]), ...]``
    flown at speed U [m/s]; their velocities add."""

    def __init__(self, gusts, speed: float):
        self.gusts = [OneMinusCosineGust(amp, length, speed, start)
                      for start, amp, length in gusts]

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        out = np.zeros_like(t)
        for g in self.gusts:
            out = out + g(t)
        return out


# Rational fit of the von Kármán vertical spectrum: corner frequencies in units of U/L of
# 5 real zeros and 6 real poles; |H|² matches (1 + 8/3 (1.339 x)²) / (1 + (1.339 x)²)^(11/6),
# x = L ω / U, within 3.5 % for 1e-3 ≤ x ≤ 1e4 (least-squares fit in log |H|²; beyond, the
# filter rolls off as ω⁻² instead of ω^(−5/3)).
_VK_ZEROS = (0.378626, 6.77062, 51.7116, 396.17, 3135.57)
_VK_POLES = (0.468988, 1.2351, 9.49574, 72.596, 556.55, 4540.52)


@kernel
def _filter_run(x, Phi, Lq, C, noise, out):
    """Advance the discrete shaping filter: x ← Φ x + Lq ξ_k, out_k = C x (k = 0 … n−1)."""
    n_state = x.shape[0]
    tmp = np.empty(n_state)
    for k in range(noise.shape[0]):
        for i in range(n_state):
            acc = 0.0
            for j in range(n_state):
                acc += Phi[i, j] * x[j]
            for j in range(n_state):
                acc += Lq[i, j] * noise[k, j]
            tmp[i] = acc
        y = 0.0
        for i in range(n_state):
            x[i] = tmp[i]
            y += C[i] * tmp[i]
        out[k] = y


class Turbulence:
    """Continuous vertical turbulence, frozen and convected at U: white noise through a
    rational shaping filter, discretised exactly.

    The filter ``H(s)`` (zeros, poles in rad/s) is scaled so that the one-sided output
    spectrum |H(jω)|²/π equals the analytic Φ_w(ω) at ω → 0. Sampling with period Δ uses
    the exact discretisation of the linear SDE: x_{k+1} = e^{AΔ} x_k + w_k, w_k ~ N(0, Q),
    Q = P − e^{AΔ} P e^{AᵀΔ} with P the stationary covariance (continuous Lyapunov
    equation), so the samples have exactly the continuous process's statistics; the first
    state is drawn from N(0, P) (stationary from the start).
    """

    name = "turbulence"

    def __init__(self, intensity: float, scale: float, speed: float):
        check_value("turbulence_intensity", intensity, low=0.0, unit="m/s")
        check_value("turbulence_scale", scale, low=0.0, low_open=True, unit="m")
        check_value("speed", speed, low=0.0, low_open=True, unit="m/s")
        self.sigma, self.scale, self.speed = float(intensity), float(scale), float(speed)
        zeros, poles = self._corners()
        self._zeros, self._poles = np.asarray(zeros), np.asarray(poles)

    def _corners(self):  # corner frequencies [rad/s] of zeros and poles
        raise NotImplementedError

    def psd(self, omega: np.ndarray) -> np.ndarray:
        """Analytic one-sided PSD Φ_w(ω) [(m/s)² / (rad/s)], ∫₀^∞ Φ dω = σ²."""
        raise NotImplementedError

    def filter_psd(self, omega: np.ndarray) -> np.ndarray:
        """One-sided PSD of the shaping filter's output, |H(jω)|² / π."""
        s = 1j * np.asarray(omega, dtype=np.float64)
        shape = np.ones_like(s)
        for z in self._zeros:
            shape = shape * (1 + s / z)
        for p in self._poles:
            shape = shape / (1 + s / p)
        return self.psd(np.zeros(1))[0] * np.abs(shape) ** 2

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C) of the continuous filter driven by unit white noise, output w_g.

        Realised as a cascade of first-order sections (every corner is real), a lower-
        triangular A with the poles on its diagonal: well conditioned, unlike the companion
        form, whose coefficients span twelve decades for the von Kármán fit. Everything
        scales with r = U/L: A = r Â, B = r B̂, C = (σ/√r) Ĉ for the normalised filter
        (r = 1, σ = 1), whose realisation is computed once per model (cached)."""
        r = self.speed / self.scale
        A_hat, B_hat, C_hat, _ = _cascade(type(self).__name__, self._unit_corners())
        return r * A_hat, r * B_hat, (self.sigma / np.sqrt(r)) * C_hat

    def _unit_corners(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Corner frequencies of zeros and poles in units of U/L (the normalised filter)."""
        raise NotImplementedError

    def discrete(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(Φ, chol Q, C, chol P) of the exact discretisation with period ``dt`` [s].

        The stationary covariance is speed-independent up to the factor r (P = r P̂, P̂ of
        the normalised filter, cached), so a reset at a new speed costs one small expm."""
        r = self.speed / self.scale
        model, corners = type(self).__name__, self._unit_corners()
        P_hat = _cascade(model, corners)[3]
        _, _, C = self.state_space()
        P = r * P_hat
        Phi = _expm_unit(model, corners, r * dt)
        Q = P - Phi @ P @ Phi.T
        return Phi, _factor(Q), C, np.sqrt(r) * _factor_cached(model, corners)

    def variance(self) -> float:
        """Stationary variance of the generated signal [(m/s)²] (≈ σ²)."""
        r = self.speed / self.scale
        *_, P_hat = _cascade(type(self).__name__, self._unit_corners())
        _, _, C = self.state_space()
        return float(C @ (r * P_hat) @ C)

    def stream(self, dt: float, rng: np.random.Generator) -> TurbulenceStream:
        return TurbulenceStream(self, dt, rng)


@lru_cache(maxsize=32)
def _cascade(model: str, corners: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                   np.ndarray]:
    """(Â, B̂, Ĉ, P̂) of the normalised filter Π(1 + s/z_k) / Π(1 + s/p_k) (unit gain at
    s = 0, r = 1) as a cascade of first-order sections, and its stationary covariance
    under unit white noise (Â P̂ + P̂ Âᵀ + B̂ B̂ᵀ = 0). Section 1 is 1/(1 + s/p₁); section k
    adds the zero z_{k−1} and the pole p_k: (p/z)(1 + (z − p)/(s + p))."""
    from scipy.linalg import solve_continuous_lyapunov

    zeros, poles = (np.asarray(c, dtype=np.float64) for c in corners)
    n = len(poles)
    if len(zeros) != n - 1:
        raise ValueError(f"{model}: a cascade needs one zero fewer than poles")
    A = np.zeros((n, n))
    B = np.zeros(n)
    A[0, 0], B[0] = -poles[0], poles[0]
    c = np.zeros(n)
    c[0] = 1.0  # output of section 1
    for k in range(1, n):
        p, z = poles[k], zeros[k - 1]
        A[k] += c            # input of section k: the previous output
        A[k, k] = -p
        e = np.zeros(n)
        e[k] = 1.0
        c = (p / z) * (c + (z - p) * e)
    P = solve_continuous_lyapunov(A, -np.outer(B, B))
    # gain: |H(0)|² / π must be the spectrum's Φ(0) = σ² L/(π U); at r = σ = 1 that is 1/π,
    # so the unit-gain cascade needs the factor 1 (H(0) = 1 by construction)
    for m in (A, B, c, P):
        m.flags.writeable = False
    return A, B, c, P


@lru_cache(maxsize=32)
def _eigen(model: str, corners: tuple):
    """How to exponentiate Â for any x, computed once: ("distinct", λ, V, V⁻¹) with
    e^{Â x} = V diag(e^{λ x}) V⁻¹; ("repeated", λ, N) when every pole is the same
    (Â = λ I + N, N nilpotent: the Dryden filter's double pole); else None."""
    A_hat = _cascade(model, corners)[0]
    diag = np.diag(A_hat)
    if np.all(diag == diag[0]):
        return ("repeated", float(diag[0]), A_hat - diag[0] * np.eye(len(diag)))
    if len(set(np.round(diag, 12))) == len(diag):
        lam, V = np.linalg.eig(A_hat)
        return ("distinct", lam, V, np.linalg.inv(V))
    return None


def _expm_unit(model: str, corners: tuple, x: float) -> np.ndarray:
    """e^{Â x} in microseconds (see :func:`_eigen`), scipy's expm otherwise."""
    how = _eigen(model, corners)
    if how is None:
        from scipy.linalg import expm

        return expm(_cascade(model, corners)[0] * x)
    if how[0] == "repeated":
        _, lam, N = how
        out, term = np.eye(len(N)), np.eye(len(N))
        for k in range(1, len(N)):  # N^n = 0: the series ends
            term = term @ N * (x / k)
            out = out + term
        return np.exp(lam * x) * out
    _, lam, V, V_inv = how
    return np.real((V * np.exp(lam * x)) @ V_inv)


@lru_cache(maxsize=32)
def _factor_cached(model: str, corners: tuple) -> np.ndarray:
    """A factor of P̂ (the normalised stationary covariance), computed once."""
    out = _psd_cholesky(_cascade(model, corners)[3])
    out.flags.writeable = False
    return out


def _factor(M: np.ndarray) -> np.ndarray:
    """A factor L with L Lᵀ = M: Cholesky where M is positive definite (fast), else the
    eigen-based factor of a semi-definite M."""
    try:
        return np.linalg.cholesky(0.5 * (M + M.T))
    except np.linalg.LinAlgError:
        return _psd_cholesky(M)


def _psd_cholesky(M: np.ndarray) -> np.ndarray:
    """A factor L with L Lᵀ = M for a symmetric positive semi-definite M (eigen-based)."""
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    return V * np.sqrt(np.clip(w, 0.0, None))


class DrydenTurbulence(Turbulence):
    """Dryden vertical turbulence (MIL-F-8785C, MIL-HDBK-1797):
    Φ_w(ω) = σ² L/(π U) (1 + 3 (Lω/U)²) / (1 + (Lω/U)²)², exactly the rational filter
    H(s) ∝ (1 + √3 (L/U) s) / (1 + (L/U) s)²."""

    name = "dryden"

    def _corners(self):
        r = self.speed / self.scale
        return (r / np.sqrt(3.0),), (r, r)

    def _unit_corners(self):
        return (1.0 / np.sqrt(3.0),), (1.0, 1.0)

    def psd(self, omega):
        x = self.scale * np.asarray(omega, dtype=np.float64) / self.speed
        return (self.sigma**2 * self.scale / (np.pi * self.speed)
                * (1 + 3 * x**2) / (1 + x**2) ** 2)


class VonKarmanTurbulence(Turbulence):
    """von Kármán vertical turbulence (MIL-F-8785C, MIL-HDBK-1797):
    Φ_w(ω) = σ² L/(π U) (1 + 8/3 (1.339 Lω/U)²) / (1 + (1.339 Lω/U)²)^(11/6), realised by a
    documented rational fit (5 zeros, 6 poles; within 3.5 % for 1e-3 ≤ Lω/U ≤ 1e4)."""

    name = "von_karman"

    def _corners(self):
        r = self.speed / self.scale
        return tuple(z * r for z in _VK_ZEROS), tuple(p * r for p in _VK_POLES)

    def _unit_corners(self):
        return _VK_ZEROS, _VK_POLES

    def psd(self, omega):
        x = 1.339 * self.scale * np.asarray(omega, dtype=np.float64) / self.speed
        return (self.sigma**2 * self.scale / (np.pi * self.speed)
                * (1 + 8.0 / 3.0 * x**2) / (1 + x**2) ** (11.0 / 6.0))


TURBULENCE_MODELS = {"dryden": DrydenTurbulence, "von_karman": VonKarmanTurbulence}


class TurbulenceStream:
    """Successive samples w_g(t0 + kΔ) [m/s] of one turbulence realisation, drawn from
    ``rng`` only (deterministic given its seed, whatever the chunk sizes asked for)."""

    def __init__(self, model: Turbulence, dt: float, rng: np.random.Generator):
        self.model, self.dt, self.rng = model, float(dt), rng
        self._Phi, self._Lq, self._C, Lp = model.discrete(dt)
        self._x = Lp @ rng.standard_normal(len(self._C))
        self.value = float(self._C @ self._x)  # the current sample (k = 0)

    def next(self, n: int) -> np.ndarray:
        """The next ``n`` samples (after the current one); the last becomes current."""
        noise = self.rng.standard_normal((n, len(self._C)))
        out = np.empty(n)
        _filter_run(self._x, self._Phi, self._Lq, self._C, noise, out)
        if n:
            self.value = float(out[-1])
        return out
