"""The observation of the semi-active task: its entries, their bounds, and the kernel.

:func:`observation_layout` lists the entries an :class:`~nes_env.tasks.config.EnvConfig`
observes (name, bounds, what it scales, whether a sensor measures it); :func:`observe`
writes them, in the same order, from the compiled step. The docstring table of
``AirfoilNES`` is this list. Two sets of sensors (keyword ``observation``):

- ``"state"``: the wing's exact state h, θ, ḣ, θ̇ (what a simulation knows);
- ``"sensors"``: what is measured on a real section instead of h, θ and their rates — the
  vertical accelerations at the leading and trailing edges (two accelerometers), scaled by
  A_ref = L_h ω_r².

Both add the NES relative displacement and velocity (a displacement transducer on the
device), the flight speed, the device's settings and its store. Noise and delay on the
measured entries are :mod:`nes_env.tasks.sensing`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..compiled import kernel
from ..dynamics import station_accelerations
from ..params import P
from .config import CONST, EnvConfig

__all__ = ["RATE_CLIP", "SPEED_RATIO_MAX", "ObservationEntry", "observation_bounds",
           "observation_layout", "observe"]

# Clip for the scaled rates (positions are within ±1 by the structural limits).
RATE_CLIP = 5.0
SPEED_RATIO_MAX = 3.0
_C = CONST.at
_U = P["U"]


class ObservationEntry(NamedTuple):
    name: str
    low: float
    high: float
    doc: str
    measured: bool = True  # False: the device's own state (its settings, its store), exact


def observation_layout(config: EnvConfig) -> list[ObservationEntry]:
    """The observed entries, in order, for a configuration."""
    rc = RATE_CLIP
    if config.observation == "sensors":
        out = [ObservationEntry("acceleration_front", -rc, rc,
                                "z̈ at the leading edge / A_ref (positive down), clipped"),
               ObservationEntry("acceleration_back", -rc, rc,
                                "z̈ at the trailing edge / A_ref (positive down), clipped")]
    else:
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
                             "NES stiffness setting now (normalised, as the action)", False),
            ObservationEntry("damping_setting", -1.0, 1.0,
                             "NES damping setting now (normalised, as the action)", False)]
    if config.observe_store:
        out.append(ObservationEntry("energy_store", 0.0, 1.0,
                                    "energy in the device's store / storage_capacity", False))
    return out


def observation_bounds(config: EnvConfig) -> tuple[np.ndarray, np.ndarray]:
    """Finite float32 (low, high) of the observation."""
    entries = observation_layout(config)
    return (np.array([e.low for e in entries], dtype=np.float32),
            np.array([e.high for e in entries], dtype=np.float32))


@kernel
def _clip_rate(x):
    return min(RATE_CLIP, max(-RATE_CLIP, x))


@kernel
def observe(y, p, settings, store, speed_ratio, w_gust, const, obs):
    """The scaled float32 observation into ``obs`` (order of :func:`observation_layout`)
    of state ``y`` with parameters ``p`` in the gust ``w_gust`` [m/s]; ``store`` [J/m]."""
    rate = const[_C.rate_reference]
    h_lim, th_lim, y_lim = const[_C.plunge_limit], const[_C.pitch_limit], const[_C.nes_stroke]
    if const[_C.observe_sensors] != 0.0:
        front, back = station_accelerations(const[_C.station_front], const[_C.station_back],
                                            y, p, w_gust)
        a_ref = const[_C.acceleration_reference]
        obs[0] = _clip_rate(front / a_ref)
        obs[1] = _clip_rate(back / a_ref)
        j = 2
    else:
        obs[0] = y[0] / h_lim
        obs[1] = y[1] / th_lim
        obs[2] = _clip_rate(y[3] / (h_lim * rate))
        obs[3] = _clip_rate(y[4] / (th_lim * rate))
        j = 4
    if const[_C.observe_nes] != 0.0:
        obs[j] = y[2] / y_lim
        obs[j + 1] = _clip_rate(y[5] / (y_lim * rate))
        j += 2
    if const[_C.observe_gust] != 0.0:
        obs[j] = min(1.0, max(-1.0, w_gust / p[_U]))
        j += 1
    obs[j] = min(SPEED_RATIO_MAX, speed_ratio)
    obs[j + 1] = settings[0]
    obs[j + 2] = settings[1]
    if const[_C.observe_store] != 0.0:
        obs[j + 3] = min(1.0, max(0.0, store / const[_C.storage_capacity]))
