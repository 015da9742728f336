"""Shooting for periodic orbits: the batched flow of the system and the finite-difference
monodromy matrix, shared by the continuation of LCOs (:mod:`.continuation`) and of their
folds (:mod:`.fold_curves`).

An orbit is (x0, T): φ_T(x0) = x0 with the phase condition θ̇(0) = 0. The coordinates are the
active ones (without the NES: h, θ and their rates).
"""

from __future__ import annotations

import numpy as np

from ..integrate import advance_batch
from ..params import DivergenceBounds, System

__all__ = ["MIN_TURN_COS", "SHARP_TURN_DS", "SHOOTING_BOUNDS", "Flow", "ShootingError",
           "active_coords", "monodromy", "perturbed", "shooting_jacobian", "theta_dot_index"]


class ShootingError(RuntimeError):
    """A periodic orbit or fold could not be found (Newton did not converge)."""


def _coords(system: System) -> np.ndarray:
    return np.arange(6) if system.nes.active else np.array([0, 1, 3, 4])


def _theta_dot_index(system: System) -> int:
    return 4 if system.nes.active else 3


def active_coords(system: System) -> np.ndarray:
    """The state indices an orbit is solved in (the NES's only with an NES)."""
    return np.arange(6) if system.nes.active else np.array([0, 1, 3, 4])


def theta_dot_index(system: System) -> int:
    """Where θ̇ is among :func:`active_coords` (the phase condition θ̇(0) = 0)."""
    return 4 if system.nes.active else 3


class Flow:
    """Batched flows of the system for a set of start states and speeds."""

    def __init__(self, system: System, steps: int):
        self.system, self.steps, self.idx = system, steps, active_coords(system)

    def run(self, X0: np.ndarray, P: np.ndarray, T: float, record: bool = False):
        """End states (and records) of the start states X0 (active coordinates) with the
        packed parameter rows P, over T [s]."""
        Y = np.zeros((len(X0), 6))
        Y[:, self.idx] = X0
        res = advance_batch(Y, P, T / self.steps, self.steps, bounds=SHOOTING_BOUNDS,
                            record_every=1 if record else 0,
                            n_records=self.steps + 1 if record else 0)
        if res.diverged.any():
            raise FloatingPointError("a shooting trajectory diverged")
        return res.states[:, self.idx], res.records

    def __call__(self, X0: np.ndarray, speeds: np.ndarray, T: float, record: bool = False):
        return self.run(X0, np.array([self.system.pack(float(u)) for u in speeds]), T, record)

    def rhs(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The vector field at x (active coordinates) with packed parameters p."""
        from ..dynamics import derivative

        y = np.zeros(6)
        y[self.idx] = x
        out = np.empty(6)
        derivative(y, p, 0.0, out)
        return out[self.idx]


# only what cannot be integrated: a shooting guess far off diverges and Newton halves
SHOOTING_BOUNDS = DivergenceBounds(h=10.0, theta=100.0, y2=10.0, h_dot=1e4, theta_dot=1e5,
                                    y2_dot=1e4).as_array()


def perturbed(x0: np.ndarray) -> tuple[np.ndarray, float]:
    """Rows x0, x0 + ε e_1, …, x0 + ε e_n for the finite-difference monodromy, and ε."""
    eps = 1e-6 * max(1.0, float(np.max(np.abs(x0))))
    return np.vstack([x0, x0 + eps * np.eye(len(x0))]), eps


def monodromy(ends: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """(φ_T(x0), M = ∂φ_T/∂x0) from the end states of the rows of :func:`perturbed`."""
    return ends[0], (ends[1:] - ends[0]).T / eps


def shooting_jacobian(M: np.ndarray, f_end: np.ndarray, k: int) -> np.ndarray:
    """∂(φ_T(x0) − x0, θ̇(0)) / ∂(x0, T) = [[M − I, f(φ_T)], [e_θ̇ᵀ, 0]]."""
    n = len(f_end)
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = M - np.eye(n)
    A[:n, n] = f_end
    A[n, k] = 1.0
    return A


# a step whose secant turns more than ~25° from the tangent is refused (and halved): the
# corrector may have jumped onto a nearby leg of the branch. Below SHARP_TURN_DS such a
# turn is accepted: it is the branch's own corner (e.g. a fold next to a torus point,
# where the complex pair meets the real axis near 1), not a leg 1e-3 away.
MIN_TURN_COS = 0.9
SHARP_TURN_DS = 1e-3
