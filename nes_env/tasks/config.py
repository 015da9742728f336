"""Every keyword of the airfoil–NES tasks, validated once, and their packed constants.

:class:`EnvConfig` holds the model, disturbance, device, observation and reward parameters
(MuJoCo v5 style: typed keyword arguments with defaults, stored once). Each numeric keyword
has a physically meaningful range (:data:`RANGES`), so no input can make a reset or a step
hang or exhaust memory. :data:`CONST` is the layout of the float64 vector the compiled
kernels read (:meth:`EnvConfig.const_array`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from ..layout import Field, Layout
from ..params import (
    WING_PRESETS,
    DivergenceBounds,
    NESParams,
    ParameterError,
    System,
    WingParams,
    check_value,
    wing_preset,
)

__all__ = ["ACTUATION", "CONST", "DEFAULT_HORIZON", "LIGHT_TURBULENCE", "MODERATE_TURBULENCE",
           "OBSERVATIONS", "OUT_OF_LAB", "RANGES", "RESET_MODES", "TUNABLE", "TURBULENCE", "EnvConfig",
           "Range", "check_range"]

TUNABLE = ("stiffness", "damping")
TURBULENCE = (None, "dryden", "von_karman")
ACTUATION = ("ideal", "self-powered")
OBSERVATIONS = ("state", "sensors")
LIGHT_TURBULENCE = 0.5     # σ_w [m/s], light turbulence at low altitude (default)
MODERATE_TURBULENCE = 1.5  # σ_w [m/s], moderate turbulence
RESET_MODES = ("gust", "random_state")
# First-order response of the current driver of an MR damper, 1/η with η = 190 1/s
# (Spencer, Dyke, Sain & Carlson 1997): the default time constant of the device [s].
MR_TIME_CONSTANT = 1.0 / 190.0


class Range(NamedTuple):
    """Valid values of a numeric keyword: [low, high] (``low_open``: (low, high])."""

    low: float
    high: float
    unit: str = ""
    low_open: bool = False

    def check(self, name: str, value: object) -> float:
        return check_value(name, value, low=self.low, high=self.high, low_open=self.low_open,
                           unit=self.unit)


# Every numeric keyword's range (for a pair ``*_range``: the range of both ends). Bounded
# so that every reset and step has a bounded cost: e.g. the gust pre-roll lasts 2H/U ≤ 100 s
# and takes at most 1e6 RK4 steps.
RANGES: dict[str, Range] = {
    "cs": Range(-1e3, 1e3, "1/rad²"),
    "k_h1": Range(-1e7, 1e7, "N/m²"), "k_h2": Range(-1e9, 1e9, "N/m³"),
    "k_theta1": Range(-1e5, 1e5, "N m/rad²"), "k_theta2": Range(-1e5, 1e5, "N m/rad³"),
    "nes_mass_ratio": Range(0.0, 1.0), "nes_stiffness": Range(0.0, 1e9, "N/m³"),
    "nes_damping": Range(0.0, 1e3, "N s/m"),
    "stiffness_range": Range(0.0, 1e9, "N/m³", low_open=True),
    "damping_range": Range(0.0, 1e3, "N s/m"),
    "actuator_time_constant": Range(0.0, 10.0, "s"),
    "storage_efficiency": Range(0.0, 1.0),
    "storage_capacity": Range(0.0, 1e6, "J/m", low_open=True),
    "control_dt": Range(1e-4, 1.0, "s"),
    "max_substep": Range(1e-4, 1e-2, "s"),
    "speed_range": Range(1.0, 100.0, "m/s"),
    "gust_amplitude_range": Range(-20.0, 20.0, "m/s"),
    "gust_length_range": Range(0.05, 50.0, "m"),
    "initial_pitch_range": Range(0.0, 10.0, "rad"),
    "initial_plunge_range": Range(0.0, 2.0, "m"),
    "pitch_limit": Range(0.0, 10.0, "rad", low_open=True),
    "plunge_limit": Range(0.0, 2.0, "m", low_open=True),
    "nes_stroke": Range(0.0, 2.0, "m", low_open=True),
    "pitch_weight": Range(0.0, 1e6), "plunge_weight": Range(0.0, 1e6),
    "change_weight": Range(0.0, 1e6), "work_weight": Range(0.0, 1e9, "per J/m"),
    "failure_cost": Range(0.0, 1e6),
    "horizon_steps": Range(1, 10**6),
    "rate_reference": Range(0.0, 1e4, "rad/s", low_open=True),
    "turbulence_intensity": Range(0.0, 10.0, "m/s"),
    "turbulence_scale": Range(1.0, 1e4, "m"),
    "gust_start": Range(0.0, 3600.0, "s"),
    "sensor_noise": Range(0.0, 1.0),  # in the scaled observation units
    "observation_delay": Range(0, 100, "control steps"),
    "wing_uncertainty": Range(0.0, 0.3),  # relative
    "response_duration": Range(0.0, 600.0, "s", low_open=True),
    "mass_penalty": Range(0.0, 1e6),
}
# Conditions a controller is flown in, not part of it: a trained run is judged without the
# ones it was trained with; a suite's scenario may set them (0 when absent: the v1 scenarios).
OUT_OF_LAB = {"wing_uncertainty": RANGES["wing_uncertainty"],
              "sensor_noise": RANGES["sensor_noise"]}
MAX_SCHEDULED_GUSTS = 100
# Keywords that are (low, high) pairs: both ends in the keyword's range, low ≤ high.
PAIRS = ("stiffness_range", "damping_range", "speed_range", "gust_amplitude_range",
         "gust_length_range")
# Keywords for which None is a value: "the preset's" (wing) or "the default" (reward).
OPTIONAL = ("k_h1", "k_h2", "k_theta1", "k_theta2", "failure_cost", "horizon_steps")
DEFAULT_HORIZON = 1000  # steps: the registered time limit of the semi-active task (10 s)


def check_range(name: str, value, valid: Range | None = None) -> tuple[float, float]:
    """A (low, high) pair with both ends in ``valid`` (default ``RANGES[name]``), low ≤ high."""
    valid = valid or RANGES[name]
    if isinstance(value, str | bytes) or not hasattr(value, "__len__") or len(value) != 2:
        raise ParameterError(name, value, "a pair (low, high) in " + _interval(valid),
                             valid.unit)
    lo, hi = (valid.check(name, v) for v in value)
    if hi < lo:
        raise ParameterError(name, value, "a pair (low, high) with low ≤ high", valid.unit)
    return lo, hi


def _interval(r: Range) -> str:
    return f"{'(' if r.low_open else '['}{r.low:g}, {r.high:g}]"


def _flag(name: str, value) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise ParameterError(name, value, "True or False")
    return bool(value)


def _choice(name: str, value, choices) -> None:
    if not any(value == c and type(value) is type(c) for c in choices):
        raise ParameterError(name, value, "one of " + ", ".join(map(repr, choices)))


@dataclass(frozen=True)
class EnvConfig:
    """Model, device, disturbance, observation and reward parameters of the airfoil–NES tasks.

    Lengths in m, angles in rad, speeds in m/s, times in s, energies in J per metre span;
    NES location in semichords from the elastic axis; ``*_range`` pairs are (low, high) of
    a uniform draw at reset (``stiffness_range`` and ``damping_range``: what the action
    spans). Ranges of every numeric value: :data:`RANGES`.
    """

    wing: str = "subcritical"
    cs: float = 0.0
    k_h1: float | None = None
    k_h2: float | None = None
    k_theta1: float | None = None
    k_theta2: float | None = None
    nes_mass_ratio: float = 0.05
    nes_location: float = -0.3
    nes_stiffness: float = 1.5e5
    nes_damping: float = 0.5
    model: str = "exact"
    tunable: tuple[str, ...] = TUNABLE
    stiffness_range: tuple[float, float] = (1e3, 1e6)
    damping_range: tuple[float, float] = (0.01, 2.0)
    actuation: str = "self-powered"
    actuator_time_constant: float = MR_TIME_CONSTANT
    storage_efficiency: float = 0.8
    storage_capacity: float = 0.5
    observe_nes: bool = True
    observe_gust: bool = False
    observation: str = "state"
    sensor_noise: float = 0.0
    observation_delay: int = 0
    wing_uncertainty: float = 0.0
    control_dt: float = 0.01
    max_substep: float = 1e-3
    speed_range: tuple[float, float] = (17.5, 19.0)
    gust_amplitude_range: tuple[float, float] = (0.5, 4.0)
    gust_length_range: tuple[float, float] = (1.0, 3.0)
    reset_mode: str = "gust"
    initial_pitch_range: float = 0.1
    initial_plunge_range: float = 0.01
    pitch_limit: float = 1.0
    plunge_limit: float = 0.2
    nes_stroke: float = 0.25
    pitch_weight: float = 1.0
    plunge_weight: float = 1.0
    change_weight: float = 0.01
    work_weight: float = 0.0
    failure_cost: float | None = None
    horizon_steps: int | None = None
    rate_reference: float = 20.0
    turbulence: str | None = None
    turbulence_intensity: float = LIGHT_TURBULENCE
    turbulence_scale: float = 50.0
    gust_schedule: tuple = ()

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        _choice("wing", self.wing, tuple(WING_PRESETS))
        _choice("model", self.model, ("exact", "small-angle"))
        _choice("reset_mode", self.reset_mode, RESET_MODES)
        _choice("actuation", self.actuation, ACTUATION)
        _choice("turbulence", self.turbulence, TURBULENCE)
        _choice("observation", self.observation, OBSERVATIONS)
        if isinstance(self.observation_delay, bool) or not isinstance(self.observation_delay,
                                                                      int | np.integer):
            raise ParameterError("observation_delay", self.observation_delay,
                                 "an integer number of control steps in [0, 100]")
        set_(self, "tunable", _tunable(self.tunable))
        for name in ("observe_nes", "observe_gust"):
            set_(self, name, _flag(name, getattr(self, name)))
        for name in PAIRS:
            set_(self, name, check_range(name, getattr(self, name)))
        if self.horizon_steps is not None and (isinstance(self.horizon_steps, bool) or
                                               not isinstance(self.horizon_steps,
                                                              int | np.integer)):
            raise ParameterError("horizon_steps", self.horizon_steps,
                                 "an integer in [1, 1e+06]")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in RANGES and f.name not in PAIRS and not (
                    value is None and f.name in OPTIONAL):
                value = RANGES[f.name].check(f.name, value)
                set_(self, f.name, int(value) if f.name in ("horizon_steps", "observation_delay")
                     else value)
        set_(self, "nes_location", check_value("nes_location", self.nes_location,
                                               unit="semichords"))
        for name, limit in (("initial_pitch_range", "pitch_limit"),
                            ("initial_plunge_range", "plunge_limit")):
            if self.reset_mode == "random_state" and getattr(self, name) >= getattr(self, limit):
                raise ParameterError(name, getattr(self, name),
                                     f"[0, {limit} = {getattr(self, limit):g}) (a random "
                                     "start inside the structural limits)")
        set_(self, "gust_schedule", _schedule(self.gust_schedule))
        self.system()  # validates the wing, NES, model and NES location
        self._check_uncertain_wing()

    def _check_uncertain_wing(self) -> None:
        """Every wing ``wing_uncertainty`` can draw has a positive-definite mass matrix:
        I_e (1 − u) > m1 (1 + u) e² (the springs stay positive since u < 1)."""
        u, wing = self.wing_uncertainty, self.wing_params()
        if wing.I_e * (1.0 - u) <= wing.m1 * (1.0 + u) * wing.e ** 2:
            limit = (wing.I_e - wing.m1 * wing.e ** 2) / (wing.I_e + wing.m1 * wing.e ** 2)
            raise ParameterError("wing_uncertainty", u, f"[0, {limit:.4g}) for this wing "
                                 "(I_e (1 − u) > m1 (1 + u) e²)")

    # -- derived -------------------------------------------------------------------------
    def wing_params(self) -> WingParams:
        """The preset with c_s and any polynomial stiffness overridden (None keeps the preset)."""
        overrides = {n: getattr(self, n) for n in ("k_h1", "k_h2", "k_theta1", "k_theta2")
                     if getattr(self, n) is not None}
        return wing_preset(self.wing, cs=self.cs, **overrides)

    def nes_params(self, mass_ratio: float | None = None,
                   location: float | None = None) -> NESParams:
        return NESParams.from_keywords(
            nes_mass_ratio=self.nes_mass_ratio if mass_ratio is None else mass_ratio,
            nes_location=self.nes_location if location is None else location,
            nes_stiffness=self.nes_stiffness, nes_damping=self.nes_damping)

    def system(self, mass_ratio: float | None = None, location: float | None = None) -> System:
        """The wing, the NES (at another placement if given) and the model (cached)."""
        return _system(self, mass_ratio, location)

    @property
    def substeps(self) -> int:
        """RK4 steps per control interval (each ≤ max_substep)."""
        return max(1, math.ceil(self.control_dt / self.max_substep - 1e-9))

    @property
    def dt(self) -> float:
        """RK4 step [s]."""
        return self.control_dt / self.substeps

    def bounds(self) -> np.ndarray:
        """Kernel bounds: the structural limits on h, θ, y2; generous rate bounds."""
        b = DivergenceBounds(h=self.plunge_limit, theta=self.pitch_limit, y2=self.nes_stroke)
        return b.as_array()

    @property
    def failure_step_cost(self) -> float:
        """Cost of each horizon step lost to a termination (default: the largest motion cost)."""
        if self.failure_cost is not None:
            return float(self.failure_cost)
        return self.pitch_weight + self.plunge_weight

    @property
    def self_powered(self) -> bool:
        return self.actuation == "self-powered"

    @property
    def observe_store(self) -> bool:
        """The device's energy store is observed where there is one (self-powered)."""
        return self.self_powered

    def horizon(self, episode_limit: int | None = None) -> int:
        """The step the terminal cost counts to: ``horizon_steps`` if given, else the
        episode's time limit, else DEFAULT_HORIZON."""
        if self.horizon_steps is not None:
            return int(self.horizon_steps)
        return int(episode_limit) if episode_limit is not None else DEFAULT_HORIZON

    def const_array(self, episode_limit: int | None = None) -> np.ndarray:
        """The float64 vector the step kernels read (layout :data:`CONST`), for episodes
        limited to ``episode_limit`` steps (None: unknown)."""
        lk_lo, lk_hi = np.log10(self.stiffness_range)
        tau = self.actuator_time_constant
        wing = self.wing_params()
        return CONST.pack(
            tune_stiffness="stiffness" in self.tunable, tune_damping="damping" in self.tunable,
            log_stiffness_low=lk_lo, log_stiffness_high=lk_hi,
            damping_low=self.damping_range[0], damping_high=self.damping_range[1],
            plunge_limit=self.plunge_limit, pitch_limit=self.pitch_limit,
            nes_stroke=self.nes_stroke, rate_reference=self.rate_reference,
            pitch_weight=self.pitch_weight, plunge_weight=self.plunge_weight,
            change_weight=self.change_weight, work_weight=self.work_weight,
            failure_step_cost=self.failure_step_cost,
            horizon_steps=self.horizon(episode_limit),
            observe_nes=self.observe_nes, observe_gust=self.observe_gust,
            observe_store=self.observe_store, observe_sensors=self.observation == "sensors",
            station_front=(-1.0 - wing.a) * wing.b, station_back=(1.0 - wing.a) * wing.b,
            acceleration_reference=self.plunge_limit * self.rate_reference ** 2,
            self_powered=self.self_powered,
            storage_efficiency=self.storage_efficiency,
            storage_capacity=self.storage_capacity,
            actuator_decay=math.exp(-self.dt / tau) if tau > 0.0 else 0.0,
            bounds=self.bounds(), dt=self.dt, substeps=self.substeps)

    @classmethod
    def from_kwargs(cls, **kwargs) -> EnvConfig:
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(kwargs) - names)
        if unknown:
            raise ParameterError(unknown[0], kwargs[unknown[0]], "a keyword of EnvConfig: "
                                 + ", ".join(sorted(names)))
        return cls(**kwargs)


@lru_cache(maxsize=512)
def _system(config: EnvConfig, mass_ratio: float | None, location: float | None) -> System:
    return System(config.wing_params(), config.nes_params(mass_ratio, location), config.model)


def _tunable(tunable) -> tuple[str, ...]:
    """The tunable settings in canonical order (stiffness before damping)."""
    try:
        items = tuple(tunable) if not isinstance(tunable, str) else None
    except TypeError:
        items = None
    if items is None or len(set(items)) != len(items) or any(t not in TUNABLE for t in items):
        raise ParameterError("tunable", tunable, f"distinct entries of {TUNABLE}")
    return tuple(t for t in TUNABLE if t in items)


def _schedule(schedule) -> tuple[tuple[float, float, float], ...]:
    valid = ("a list of at most 100 (start [s], U_ds [m/s], H [m]) in "
             f"{_interval(RANGES['gust_start'])} × {_interval(RANGES['gust_amplitude_range'])} × "
             f"{_interval(RANGES['gust_length_range'])}")
    try:
        entries = [tuple(g) for g in (schedule or ())]
    except TypeError:
        raise ParameterError("gust_schedule", schedule, valid) from None
    if len(entries) > MAX_SCHEDULED_GUSTS or any(len(g) != 3 for g in entries):
        raise ParameterError("gust_schedule", schedule, valid)
    out = []
    for start, amp, length in entries:
        try:
            out.append((RANGES["gust_start"].check("gust_schedule", start),
                        RANGES["gust_amplitude_range"].check("gust_schedule", amp),
                        RANGES["gust_length_range"].check("gust_schedule", length)))
        except ParameterError:
            raise ParameterError("gust_schedule", schedule, valid) from None
    return tuple(out)


# -- the packed constants the compiled kernels read ------------------------------------------
CONST = Layout("const", [
    Field("tune_stiffness", doc="1 if the action sets k_n2"),
    Field("tune_damping", doc="1 if the action sets C_y2"),
    Field("log_stiffness_low", "log10 N/m³"), Field("log_stiffness_high", "log10 N/m³"),
    Field("damping_low", "N s/m"), Field("damping_high", "N s/m"),
    Field("plunge_limit", "m"), Field("pitch_limit", "rad"), Field("nes_stroke", "m"),
    Field("rate_reference", "rad/s"),
    Field("pitch_weight"), Field("plunge_weight"), Field("change_weight"),
    Field("work_weight", "per J/m"),
    Field("failure_step_cost", doc="cost of each step of the horizon lost to a termination"),
    Field("horizon_steps", doc="the steps the terminal cost counts to"),
    Field("observe_nes"), Field("observe_gust"), Field("observe_store"),
    Field("observe_sensors", doc="1: accelerometers at two chord stations, not the state"),
    Field("station_front", "m", "the front accelerometer, aft of the elastic axis"),
    Field("station_back", "m", "the back accelerometer, aft of the elastic axis"),
    Field("acceleration_reference", "m/s²", "the accelerations' scale"),
    Field("self_powered", doc="1: stiffening is paid from the device's store"),
    Field("storage_efficiency", doc="share of the absorbed work that reaches the store"),
    Field("storage_capacity", "J/m"),
    Field("actuator_decay", doc="exp(−dt/τ) per RK4 step; 0: settings change at once"),
    Field("bounds", "m, rad, m, m/s, rad/s, m/s", "termination bounds of the state", size=6),
    Field("dt", "s", "RK4 step"),
    Field("substeps", doc="RK4 steps per control step"),
])
