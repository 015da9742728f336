"""Every keyword of the airfoil–NES tasks, validated once, and their packed constants.

:class:`EnvConfig` holds the model, disturbance, device, observation and reward parameters
(MuJoCo v5 style: typed keyword arguments with defaults, stored once). Each numeric keyword
has a physically meaningful range (:data:`RANGES`), so no input can make a reset or a step
hang or exhaust memory. :data:`CONST` is the layout of the float64 vector the compiled
kernels read (:meth:`EnvConfig.const_array`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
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

__all__ = ["ACTUATION", "AIR", "CONST", "DEFAULT_HORIZON", "FLIGHT_CONDITIONS", "GROUPS",
           "LIGHT_TURBULENCE", "MIN_NES_MASS_RATIO", "MODERATE_TURBULENCE", "OBSERVATIONS",
           "OUT_OF_LAB", "RANGES", "RESET_MODES", "TUNABLE", "TURBULENCE", "EnvConfig", "Range",
           "check_range", "keyword", "keyword_rows", "keyword_table"]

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


MAX_SCHEDULED_GUSTS = 100
# Below this mass ratio (but 0) the NES's own frequency is far beyond what a 1 ms RK4 step
# resolves: a keyword of 1e-320 would only end in overflow warnings.
MIN_NES_MASS_RATIO = 1e-6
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


GROUPS = ("wing", "nes", "device", "observation", "uncertainty", "integration", "reset",
          "limits and reward", "disturbance")


def keyword(default, group: str, doc: str, unit: str = "", valid: Range | None = None):
    """A field of :class:`EnvConfig`: its default, group, one-line doc, unit and (numeric
    keywords) valid range, declared once. The env signatures, their docstring tables, the
    docs' keyword table and :data:`RANGES` are all generated from these."""
    assert group in GROUPS, group
    return field(default=default, metadata={"group": group, "doc": doc, "unit": unit,
                                            "valid": valid})


@dataclass(frozen=True)
class EnvConfig:
    """Model, device, disturbance, observation and reward parameters of the airfoil–NES tasks.

    Lengths in m, angles in rad, speeds in m/s, times in s, energies in J per metre span;
    NES location in semichords from the elastic axis; ``*_range`` pairs are (low, high) of
    a uniform draw at reset (``stiffness_range`` and ``damping_range``: what the action
    spans). Every field's range, unit and meaning: :func:`keyword_rows`.
    """

    wing: str = keyword("subcritical", "wing", "wing preset: " + ", ".join(WING_PRESETS))
    cs: float = keyword(0.0, "wing", "aerodynamic nonlinearity c_s of the lift slope",
                        "1/rad²", Range(-1e3, 1e3))
    k_h1: float | None = keyword(None, "wing", "quadratic plunge stiffness (None: the preset's)",
                                 "N/m²", Range(-1e7, 1e7))
    k_h2: float | None = keyword(None, "wing", "cubic plunge stiffness (None: the preset's)",
                                 "N/m³", Range(-1e9, 1e9))
    k_theta1: float | None = keyword(None, "wing", "quadratic pitch stiffness (None: the "
                                     "preset's)", "N m/rad²", Range(-1e5, 1e5))
    k_theta2: float | None = keyword(None, "wing", "cubic pitch stiffness (None: the preset's)",
                                     "N m/rad³", Range(-1e5, 1e5))
    nes_mass_ratio: float = keyword(0.05, "nes", "NES mass over the wing's, m2/m1 (0: no NES)",
                                    "", Range(0.0, 1.0))
    nes_location: float = keyword(-0.3, "nes", "NES location d from the elastic axis, positive "
                                  "aft, on the chord", "semichords")
    nes_stiffness: float = keyword(1.5e5, "nes", "initial cubic stiffness k_n2", "N/m³",
                                   Range(0.0, 1e9))
    nes_damping: float = keyword(0.5, "nes", "initial damping C_y2", "N s/m", Range(0.0, 1e3))
    nes_linear_stiffness: float = keyword(
        0.0, "nes", "linear stiffness k_n0 of the NES spring, held (a design value the device "
        "does not retune; 0: the purely cubic NES)", "N/m", Range(0.0, 1e6))
    model: str = keyword("exact", "wing", "exact trigonometry or the small-angle form")
    tunable: tuple[str, ...] = keyword(TUNABLE, "device", "the settings the action sets, of "
                                       "('stiffness', 'damping')")
    stiffness_range: tuple[float, float] = keyword(
        (1e3, 1e6), "device", "k_n2 the action spans (log scale)", "N/m³",
        Range(0.0, 1e9, low_open=True))
    damping_range: tuple[float, float] = keyword((0.01, 2.0), "device", "C_y2 the action spans",
                                                 "N s/m", Range(0.0, 1e3))
    actuation: str = keyword("self-powered", "device", "'self-powered' (stiffening paid from "
                             "the store) or 'ideal' (free work)")
    actuator_time_constant: float = keyword(
        MR_TIME_CONSTANT, "device", "first-order response of the device to a command (0: at "
        "once); default 1/190 s, an MR damper's current driver", "s", Range(0.0, 10.0))
    storage_efficiency: float = keyword(0.8, "device", "share η of the absorbed work that "
                                        "reaches the store", "", Range(0.0, 1.0))
    storage_capacity: float = keyword(0.5, "device", "the store's capacity", "J/m",
                                      Range(0.0, 1e6, low_open=True))
    observe_nes: bool = keyword(True, "observation", "observe y2 and ẏ2")
    observe_gust: bool = keyword(False, "observation", "observe the gust angle w_g/U now")
    observation: str = keyword("state", "observation", "'state' or 'sensors' (edge "
                               "accelerometers instead of h, θ and their rates)")
    sensor_noise: float = keyword(0.0, "observation", "Gaussian noise σ on every measured "
                                  "entry, in the scaled units", "", Range(0.0, 1.0))
    observation_delay: int = keyword(0, "observation", "observations are this many control "
                                     "steps old", "control steps", Range(0, 100))
    wing_uncertainty: float = keyword(0.0, "uncertainty", "relative spread u: 11 structural "
                                      "parameters drawn ~ U(1 − u, 1 + u) at reset", "",
                                      Range(0.0, 0.3))
    control_dt: float = keyword(0.01, "integration", "control interval", "s", Range(1e-4, 1.0))
    max_substep: float = keyword(1e-3, "integration", "largest RK4 step", "s",
                                 Range(1e-4, 1e-2))
    speed_range: tuple[float, float] = keyword((17.5, 19.0), "reset", "flight speed U drawn "
                                               "at reset", "m/s", Range(1.0, 100.0))
    gust_amplitude_range: tuple[float, float] = keyword(
        (0.5, 4.0), "reset", "1-cosine gust peak U_ds drawn at reset", "m/s",
        Range(-20.0, 20.0))
    gust_length_range: tuple[float, float] = keyword(
        (1.0, 3.0), "reset", "1-cosine gust gradient H drawn at reset", "m", Range(0.05, 50.0))
    reset_mode: str = keyword("gust", "reset", "'gust' (through a 1-cosine gust from rest) or "
                              "'random_state'")
    initial_pitch_range: float = keyword(0.1, "reset", "random_state: θ0 ~ U(±this)", "rad",
                                         Range(0.0, 10.0))
    initial_plunge_range: float = keyword(0.01, "reset", "random_state: h0 ~ U(±this)", "m",
                                          Range(0.0, 2.0))
    pitch_limit: float = keyword(1.0, "limits and reward", "structural limit on |θ|", "rad",
                                 Range(0.0, 10.0, low_open=True))
    plunge_limit: float = keyword(0.2, "limits and reward", "structural limit on |h|", "m",
                                  Range(0.0, 2.0, low_open=True))
    nes_stroke: float = keyword(0.25, "limits and reward", "structural limit on |y2|", "m",
                                Range(0.0, 2.0, low_open=True))
    pitch_weight: float = keyword(1.0, "limits and reward", "weight of (θ/pitch_limit)²", "",
                                  Range(0.0, 1e6))
    plunge_weight: float = keyword(1.0, "limits and reward", "weight of (h/plunge_limit)²", "",
                                   Range(0.0, 1e6))
    change_weight: float = keyword(0.01, "limits and reward", "weight of Σ (Δcommand/2)²", "",
                                   Range(0.0, 1e6))
    work_weight: float = keyword(0.0, "limits and reward", "weight of the actuator work "
                                 "injected", "per J/m", Range(0.0, 1e9))
    failure_cost: float | None = keyword(None, "limits and reward", "cost of each horizon "
                                         "step lost to a termination (None: pitch_weight + "
                                         "plunge_weight)", "", Range(0.0, 1e6))
    horizon_steps: int | None = keyword(None, "limits and reward", "the step the terminal cost "
                                        "counts to (None: 1000, the registered time limit)",
                                        "", Range(1, 10**6))
    rate_reference: float = keyword(20.0, "limits and reward", "rate scale ω_r of the "
                                    "observation", "rad/s", Range(0.0, 1e4, low_open=True))
    turbulence: str | None = keyword(None, "disturbance", "None, 'dryden' or 'von_karman' "
                                     "during the episode")
    turbulence_intensity: float = keyword(LIGHT_TURBULENCE, "disturbance", "turbulence σ_w",
                                          "m/s", Range(0.0, 10.0))
    turbulence_scale: float = keyword(50.0, "disturbance", "turbulence length scale L", "m",
                                      Range(1.0, 1e4))
    gust_schedule: tuple = keyword((), "disturbance", "further 1-cosine gusts during the "
                                   "episode: ((start s, U_ds m/s, H m), ...), at most 100")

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
        if 0.0 < self.nes_mass_ratio < MIN_NES_MASS_RATIO:  # a stiff, unresolvable sink
            raise ParameterError("nes_mass_ratio", self.nes_mass_ratio,
                                 f"0 (no NES) or in [{MIN_NES_MASS_RATIO:g}, 1]")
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
        """The preset with c_s and any polynomial stiffness overridden (None keeps the preset;
        cached: both are frozen)."""
        return _wing_params(self)

    def nes_params(self, mass_ratio: float | None = None,
                   location: float | None = None) -> NESParams:
        return NESParams.from_keywords(
            nes_mass_ratio=self.nes_mass_ratio if mass_ratio is None else mass_ratio,
            nes_location=self.nes_location if location is None else location,
            nes_stiffness=self.nes_stiffness, nes_damping=self.nes_damping,
            nes_linear_stiffness=self.nes_linear_stiffness)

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

    def state_scale(self) -> np.ndarray:
        """What the state observation divides (h, θ, y2, ḣ, θ̇, ẏ2) by: the structural
        limits, and for the rates the limits times the rate reference ω_r (``observe``)."""
        limits = np.array([self.plunge_limit, self.pitch_limit, self.nes_stroke])
        return np.concatenate([limits, limits * self.rate_reference])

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
        """The step the terminal cost counts to: ``horizon_steps`` if given, else
        ``episode_limit`` (the passive episodes of a given length), else DEFAULT_HORIZON."""
        if self.horizon_steps is not None:
            return int(self.horizon_steps)
        return int(episode_limit) if episode_limit is not None else DEFAULT_HORIZON

    def const_array(self, episode_limit: int | None = None) -> np.ndarray:
        """The float64 vector the step kernels read (layout :data:`CONST`), for episodes
        limited to ``episode_limit`` steps (None: unknown); a new copy of a cached one."""
        return _const_array(self, episode_limit).copy()

    def _pack_const(self, episode_limit: int | None) -> np.ndarray:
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


# Every numeric keyword's range (for a pair ``*_range``: the range of both ends): the
# EnvConfig fields' own, and the design env's and the gust schedule's entries. Bounded so that
# every reset and step has a bounded cost: e.g. the gust pre-roll lasts 2H/U ≤ 100 s and takes
# at most 1e6 RK4 steps.
RANGES: dict[str, Range] = {
    **{f.name: f.metadata["valid"]._replace(unit=f.metadata["unit"])
       for f in fields(EnvConfig) if f.metadata["valid"]},
    "gust_start": Range(0.0, 3600.0, "s"),
    "response_duration": Range(0.0, 600.0, "s", low_open=True),
    "mass_penalty": Range(0.0, 1e6),
}
# Conditions a controller is flown in, not part of it: a trained run is judged without the
# ones it was trained with; a suite's scenario may set them (0 when absent: the v1 scenarios).
OUT_OF_LAB = {"wing_uncertainty": RANGES["wing_uncertainty"],
              "sensor_noise": RANGES["sensor_noise"]}
# The air a controller is flown in: a suite's scenario (or the caller) sets it, calm when it
# does not; a trained run is never flown in the turbulence it was trained in unless asked.
AIR = ("turbulence", "turbulence_intensity", "turbulence_scale")
# Both: the keywords of the conditions a flight is flown in, not of its controller (a
# trained run's own are dropped when it is judged: ResolvedPolicy.task_keywords).
FLIGHT_CONDITIONS = (*OUT_OF_LAB, *AIR)


def keyword_rows(names=None) -> list[dict]:
    """One row per EnvConfig field (or those in ``names``): name, type, default, group, unit,
    valid range and doc, in declaration order — what the env docstrings and the docs'
    keyword table are generated from."""
    rows = []
    for f in fields(EnvConfig):
        if names is not None and f.name not in names:
            continue
        valid = f.metadata["valid"]
        rows.append({"name": f.name, "type": str(f.type).replace(" | ", " or "),
                     "default": f.default,
                     "group": f.metadata["group"], "unit": f.metadata["unit"],
                     "valid": _interval(valid) if valid else "", "doc": f.metadata["doc"]})
    return rows


def keyword_table(names=None) -> str:
    """The Markdown table of the keywords (MuJoCo v5's ``| Parameter | Type | Default |
    Description |``), with units and ranges."""
    lines = ["| Parameter | Type | Default | Description |", "|---|---|---|---|"]
    for r in keyword_rows(names):
        extra = ", ".join(x for x in (r["unit"] and f"[{r['unit']}]",
                                      r["valid"] and f"valid {r['valid']}") if x)
        doc = r["doc"] + (f" ({extra})" if extra else "")
        lines.append(f"| `{r['name']}` | `{r['type']}` | `{r['default']!r}` | "
                     f"{doc.replace('|', '/')} |")
    return "\n".join(lines) + "\n"


@lru_cache(maxsize=512)
def _wing_params(config: EnvConfig) -> WingParams:
    overrides = {n: getattr(config, n) for n in ("k_h1", "k_h2", "k_theta1", "k_theta2")
                 if getattr(config, n) is not None}
    return wing_preset(config.wing, cs=config.cs, **overrides)


@lru_cache(maxsize=512)
def _const_array(config: EnvConfig, episode_limit: int | None) -> np.ndarray:
    out = config._pack_const(episode_limit)
    out.flags.writeable = False
    return out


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
    if schedule is None:
        schedule = ()
    if not isinstance(schedule, list | tuple):  # 0, "" or {} are not "no gusts"
        raise ParameterError("gust_schedule", schedule, valid)
    try:
        entries = [tuple(g) for g in schedule]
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
