"""The semi-active NES device: settings, their response, and the energy every change takes.

The action commands the NES cubic stiffness k_n2 (log scale over ``stiffness_range``) and
damping C_y2 (linear over ``damping_range``) as normalised settings in [-1, 1]. The device
moves towards the command at once (``actuator_time_constant = 0``) or as a first-order
response, k ← k_cmd + (k − k_cmd) e^(−dt/τ) at every RK4 step.

Energy (y2 is continuous across a change, so the work of a change is the jump of the NES
potential): changing k_n2 from k to k' at deflection y2 takes W = ¼ (k' − k) y2⁴ [J/m] from
the device (W > 0: injected into the structure; W < 0: absorbed by the device). Damping
changes take no work (C_y2 ≥ 0: the damper only dissipates).

- ``actuation="ideal"``: any change, its work supplied for free (an active-equivalent upper
  bound; the injected work is reported).
- ``actuation="self-powered"``: a regenerative device. η = ``storage_efficiency`` of what it
  absorbs goes to an internal store (up to ``storage_capacity``; the rest is lost as heat);
  it stiffens only with energy in the store, and a stiffening beyond what the store holds
  is reduced to what it can pay for. The store starts empty and never goes negative, so
  over an episode the injected work never exceeds η × the absorbed work.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..compiled import kernel
from ..layout import Field, Layout
from ..params import P, ParameterError, check_value
from .config import CONST, EnvConfig

__all__ = ["DEVICE_INFO", "check_tunable_start", "command", "damping_of", "initial_settings",
           "move", "paid_stiffness", "physical_settings", "report", "setting_of_damping",
           "setting_of_stiffness", "settings_of", "settle", "stiffness_of", "tallied",
           "targets"]

# The device's values in a step's info (see nes_env.tasks.step.INFO).
DEVICE_INFO = Layout("device_info", [
    Field("nes_stiffness", "N/m³", "k_n2 at the end of the step"),
    Field("nes_damping", "N s/m", "C_y2 at the end of the step"),
    Field("actuator_work", "J/m", "net work of this step's setting changes, > 0 injected"),
    Field("actuator_work_injected", "J/m", "work the device put into the structure"),
    Field("actuator_work_absorbed", "J/m", "work the device took out of the structure (≥ 0)"),
    Field("energy_store", "J/m", "energy in the device's store at the end of the step"),
])
_D = DEVICE_INFO.at
_C = CONST.at
_KN2, _CY2 = P["k_n2"], P["C_y2"]


@kernel(inline=True)
def stiffness_of(setting, const):
    """k_n2 [N/m³] of a normalised stiffness setting (log scale over the range)."""
    lo, hi = const[_C.log_stiffness_low], const[_C.log_stiffness_high]
    return 10.0 ** (lo + 0.5 * (setting + 1.0) * (hi - lo))


@kernel(inline=True)
def damping_of(setting, const):
    """C_y2 [N s/m] of a normalised damping setting (linear over the range)."""
    lo, hi = const[_C.damping_low], const[_C.damping_high]
    return lo + 0.5 * (setting + 1.0) * (hi - lo)


@kernel(inline=True)
def setting_of_stiffness(k, const):
    """The normalised setting of k_n2 [N/m³], clipped to [-1, 1] (inverse of stiffness_of)."""
    lo, hi = const[_C.log_stiffness_low], const[_C.log_stiffness_high]
    if hi <= lo or k <= 0.0:
        return 0.0 if hi <= lo else -1.0
    return min(1.0, max(-1.0, 2.0 * (math.log10(k) - lo) / (hi - lo) - 1.0))


@kernel(inline=True)
def setting_of_damping(c, const):
    """The normalised setting of C_y2 [N s/m], clipped to [-1, 1] (inverse of damping_of)."""
    lo, hi = const[_C.damping_low], const[_C.damping_high]
    if hi <= lo:
        return 0.0
    return min(1.0, max(-1.0, 2.0 * (c - lo) / (hi - lo) - 1.0))


@kernel
def command(cmd, action, const):
    """Write the action into the commanded settings ``cmd`` (normalised, tunable ones in
    order); returns Σ (Δsetting/2)² of the command, the change the reward charges."""
    j = 0
    change = 0.0
    if const[_C.tune_stiffness] != 0.0:
        change += 0.25 * (action[j] - cmd[0]) ** 2
        cmd[0] = action[j]
        j += 1
    if const[_C.tune_damping] != 0.0:
        change += 0.25 * (action[j] - cmd[1]) ** 2
        cmd[1] = action[j]
    return change


@kernel
def targets(p, cmd, const):
    """The physical (k_n2, C_y2) the device is commanded to; a setting that is not tunable
    keeps its value."""
    k = stiffness_of(cmd[0], const) if const[_C.tune_stiffness] != 0.0 else p[_KN2]
    c = damping_of(cmd[1], const) if const[_C.tune_damping] != 0.0 else p[_CY2]
    return k, c


@kernel(inline=True)
def paid_stiffness(k_old, store, k_new, y2, const):
    """The stiffness change k_old → k_new at deflection y2 [m] and its payment, on values:
    (stiffness reached, store after [J/m], work [J/m] (> 0 injected), whether it is k_new).
    Self-powered, a stiffening beyond what the store holds is reduced to what it can pay
    for. The one statement of the device's energy rule: :func:`move` and the lagged control
    interval (which keeps the settings in registers over its RK4 steps) both call it."""
    y4 = y2 * y2 * y2 * y2
    work = 0.25 * (k_new - k_old) * y4
    reached = True
    if const[_C.self_powered] != 0.0:
        if work > 0.0:
            if work > store:  # stiffen only as far as the store can pay
                k_new = k_old + 4.0 * store / y4
                work = 0.25 * (k_new - k_old) * y4
                store = 0.0
                reached = False
            else:
                store -= work
        elif work < 0.0:
            store = min(const[_C.storage_capacity], store - const[_C.storage_efficiency] * work)
    return k_new, store, work, reached


@kernel(inline=True)
def tallied(net, injected, absorbed, work):
    """The device's work tallies [J/m] (net, injected, absorbed ≥ 0) after a change that
    took ``work`` (> 0: injected into the structure)."""
    if work > 0.0:
        return net + work, injected + work, absorbed
    return net + work, injected, absorbed - work


@kernel
def move(p, store, k_new, c_new, y2, const, info):
    """Set the NES to (k_new, c_new) at deflection y2 [m], paying for the work; returns
    whether the stiffness reached ``k_new`` (False: the store could not pay for it all).

    ``store`` (1,) is the device's energy store [J/m]; ``info``: the DEVICE_INFO block,
    whose work entries accumulate."""
    k, store[0], work, reached = paid_stiffness(p[_KN2], store[0], k_new, y2, const)
    p[_KN2] = k
    p[_CY2] = c_new
    info[_D.actuator_work], info[_D.actuator_work_injected], info[_D.actuator_work_absorbed] = \
        tallied(info[_D.actuator_work], info[_D.actuator_work_injected],
                info[_D.actuator_work_absorbed], work)
    return reached


@kernel
def settle(p, settings, cmd, at_command, const):
    """The normalised settings the device is at after a step: the command itself where it
    was reached exactly (``at_command``), else those of its physical values."""
    if const[_C.tune_stiffness] != 0.0:
        settings[0] = cmd[0] if at_command else setting_of_stiffness(p[_KN2], const)
    if const[_C.tune_damping] != 0.0:
        settings[1] = cmd[1] if at_command else setting_of_damping(p[_CY2], const)


@kernel
def report(p, store, info):
    """The device's settings and store at the end of a step into its info block."""
    info[_D.nes_stiffness] = p[_KN2]
    info[_D.nes_damping] = p[_CY2]
    info[_D.energy_store] = store[0]


# -- Python side ---------------------------------------------------------------------------
def initial_settings(config: EnvConfig) -> np.ndarray:
    """The constructor's NES stiffness and damping as normalised settings in [-1, 1]."""
    return _initial_settings(config).copy()


@lru_cache(maxsize=256)
def _initial_settings(config: EnvConfig) -> np.ndarray:
    lk_lo, lk_hi = np.log10(config.stiffness_range)
    k = np.log10(config.nes_stiffness) if config.nes_stiffness > 0 else -np.inf
    s_k = 2.0 * (k - lk_lo) / (lk_hi - lk_lo) - 1.0 if lk_hi > lk_lo else 0.0
    c_lo, c_hi = config.damping_range
    s_c = 2.0 * (config.nes_damping - c_lo) / (c_hi - c_lo) - 1.0 if c_hi > c_lo else 0.0
    out = np.clip(np.array([s_k, s_c]), -1.0, 1.0)
    out.flags.writeable = False
    return out


@lru_cache(maxsize=256)
def initial_physical_settings(config: EnvConfig) -> tuple[float, float]:
    """(k_n2 [N/m³], C_y2 [N s/m]) the initial settings map to through the action mapping
    (what a tunable setting starts at)."""
    const = config.const_array()
    s = _initial_settings(config)
    return float(stiffness_of(s[0], const)), float(damping_of(s[1], const))


def physical_settings(config: EnvConfig, settings: np.ndarray) -> tuple[float, float]:
    """(k_n2 [N/m³], C_y2 [N s/m]) of normalised settings (tunable ones by the action
    mapping, the others exactly as configured)."""
    const = config.const_array()
    s = np.asarray(settings, dtype=np.float64)
    k = float(stiffness_of(s[0], const)) if "stiffness" in config.tunable \
        else config.nes_stiffness
    c = float(damping_of(s[1], const)) if "damping" in config.tunable else config.nes_damping
    return k, c


def settings_of(config: EnvConfig, stiffness, damping) -> tuple[np.ndarray, np.ndarray]:
    """Normalised settings (clipped to [-1, 1]) of physical k_n2 [N/m³] and C_y2 [N s/m]
    (arrays): the action that commands them."""
    lk_lo, lk_hi, c_lo, c_hi = _setting_spans(config)
    with np.errstate(divide="ignore"):
        s_k = (2.0 * (np.log10(stiffness) - lk_lo) / (lk_hi - lk_lo) - 1.0 if lk_hi > lk_lo
               else np.zeros_like(np.asarray(stiffness, dtype=np.float64)))
    s_c = (2.0 * (np.asarray(damping, dtype=np.float64) - c_lo) / (c_hi - c_lo) - 1.0
           if c_hi > c_lo else np.zeros_like(np.asarray(damping, dtype=np.float64)))
    return np.clip(s_k, -1.0, 1.0), np.clip(s_c, -1.0, 1.0)


@lru_cache(maxsize=64)
def _setting_spans(config: EnvConfig) -> tuple[float, float, float, float]:
    """log10 of the stiffness range and the damping range (a classical law asks each step)."""
    lk_lo, lk_hi = np.log10(config.stiffness_range)
    return float(lk_lo), float(lk_hi), float(config.damping_range[0]), \
        float(config.damping_range[1])


def check_tunable_start(config: EnvConfig) -> None:
    """A tunable setting must start inside the range its action spans."""
    if "stiffness" in config.tunable:
        lo, hi = config.stiffness_range
        check_value("nes_stiffness", config.nes_stiffness, low=lo, high=hi, unit="N/m³")
    if "damping" in config.tunable:
        lo, hi = config.damping_range
        check_value("nes_damping", config.nes_damping, low=lo, high=hi, unit="N s/m")
    if not config.tunable:
        raise ParameterError("tunable", config.tunable, "non-empty, distinct entries of "
                             "('stiffness', 'damping')")
