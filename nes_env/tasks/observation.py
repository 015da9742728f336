"""The observation of the semi-active task: its entries, their bounds, and the kernel.

:func:`observation_layout` lists the entries an :class:`~nes_env.tasks.config.EnvConfig`
observes (name, bounds, what it scales); :func:`observe` writes them, in the same order,
from the compiled step. The docstring table of ``AirfoilNES`` is this list.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .config import CONST, EnvConfig

__all__ = ["RATE_CLIP", "SPEED_RATIO_MAX", "ObservationEntry", "observation_bounds",
           "observation_layout", "observe"]

# Clip for the scaled rates (positions are within ±1 by the structural limits).
RATE_CLIP = 5.0
SPEED_RATIO_MAX = 3.0
_C = CONST.at


class ObservationEntry(NamedTuple):
    name: str
    low: float
    high: float
    doc: str


def observation_layout(config: EnvConfig) -> list[ObservationEntry]:
    """The observed entries, in order, for a configuration."""
    rc = RATE_CLIP
    out = [ObservationEntry("h", -1.0, 1.0, "h / L_h (plunge, positive down)"),
           ObservationEntry("theta", -1.0, 1.0, "θ / L_θ (pitch, nose-up)"),
           ObservationEntry("h_dot", -rc, rc, "ḣ / (L_h ω_r), clipped"),
           ObservationEntry("theta_dot", -rc, rc, "θ̇ / (L_θ ω_r), clipped")]
    if config.observe_nes:
        out += [ObservationEntry("y2", -1.0, 1.0, "y2 / L_y (NES relative displacement)"),
                ObservationEntry("y2_dot", -rc, rc, "ẏ2 / (L_y ω_r), clipped")]
    if config.observe_gust:
        out.append(ObservationEntry("gust_angle", -1.0, 1.0, "w_g / U, the gust angle, clipped"))
    out += [ObservationEntry("speed_ratio", 0.0, SPEED_RATIO_MAX,
                             "U / U_f (flight speed over this NES's linear flutter speed)"),
            ObservationEntry("stiffness_setting", -1.0, 1.0,
                             "NES stiffness setting now (normalised, as the action)"),
            ObservationEntry("damping_setting", -1.0, 1.0,
                             "NES damping setting now (normalised, as the action)")]
    if config.observe_store:
        out.append(ObservationEntry("energy_store", 0.0, 1.0,
                                    "energy in the device's store / storage_capacity"))
    return out


def observation_bounds(config: EnvConfig) -> tuple[np.ndarray, np.ndarray]:
    """Finite float32 (low, high) of the observation."""
    entries = observation_layout(config)
    return (np.array([e.low for e in entries], dtype=np.float32),
            np.array([e.high for e in entries], dtype=np.float32))


@njit(cache=True)
def observe(y, settings, store, speed_ratio, gust_angle, const, obs):
    """The scaled float32 observation into ``obs`` (order of :func:`observation_layout`).
    ``gust_angle`` = w_g / U [rad]; ``store`` [J/m]."""
    rate = const[_C.rate_reference]
    h_lim, th_lim, y_lim = const[_C.plunge_limit], const[_C.pitch_limit], const[_C.nes_stroke]
    obs[0] = y[0] / h_lim
    obs[1] = y[1] / th_lim
    obs[2] = min(RATE_CLIP, max(-RATE_CLIP, y[3] / (h_lim * rate)))
    obs[3] = min(RATE_CLIP, max(-RATE_CLIP, y[4] / (th_lim * rate)))
    j = 4
    if const[_C.observe_nes] != 0.0:
        obs[4] = y[2] / y_lim
        obs[5] = min(RATE_CLIP, max(-RATE_CLIP, y[5] / (y_lim * rate)))
        j = 6
    if const[_C.observe_gust] != 0.0:
        obs[j] = min(1.0, max(-1.0, gust_angle))
        j += 1
    obs[j] = min(SPEED_RATIO_MAX, speed_ratio)
    obs[j + 1] = settings[0]
    obs[j + 2] = settings[1]
    if const[_C.observe_store] != 0.0:
        obs[j + 3] = min(1.0, max(0.0, store / const[_C.storage_capacity]))
