"""The start of an episode: the flight condition drawn at reset and the gust it is flown in.

:func:`draw_condition` draws an episode's flight condition from a generator;
:func:`start_episode` flies the wing through the reset gust; :func:`start_workspace` packs
the result into a workspace row of :mod:`nes_env.tasks.step`. The single env, the vector
env, the design env and the evaluation all call them, so a sub-env of the vector env seeded
with s reproduces the single env seeded with s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from ..analysis.flutter import flutter_speed
from ..gusts import OneMinusCosineGust
from ..integrate import advance, gust_samples
from ..params import NO_NES, NESParams, P, ParameterError, System, WingParams, check_value
from .config import CONST, RANGES, EnvConfig
from .device import initial_physical_settings, initial_settings
from .step import WORKSPACE

__all__ = ["OPTION_KEYS", "UNCERTAIN_WING", "EpisodeStart", "FlightCondition",
           "bare_flutter_speed", "draw_condition", "episode_wing", "reset_gust_samples",
           "sample_episode", "start_episode", "start_workspace", "wing_flutter_speed"]

OPTION_KEYS = ("speed", "gust_amplitude", "gust_length", "nes_mass_ratio", "nes_location")
# The wing's structural parameters that ``wing_uncertainty`` spreads, each by an independent
# factor U(1 − u, 1 + u) drawn at every reset: masses, springs, damping, c_s. (The NES mass
# m2 stays as designed, mass_ratio × the nominal m1.)
UNCERTAIN_WING = ("m1", "I_e", "k_h0", "k_h1", "k_h2", "k_theta0", "k_theta1", "k_theta2",
                  "C_h", "C_theta", "cs")
_OPTION_RANGES = {"speed": RANGES["speed_range"], "gust_amplitude": RANGES["gust_amplitude_range"],
                  "gust_length": RANGES["gust_length_range"],
                  "nes_mass_ratio": RANGES["nes_mass_ratio"]}


@lru_cache(maxsize=1024)  # every policy evaluated on a suite flies the same drawn wings
def _flutter_speed(system: System) -> float:
    return flutter_speed(system).speed


def bare_flutter_speed(config: EnvConfig) -> float:
    """U_f [m/s] of the configured wing without NES."""
    return _flutter_speed(config.system(mass_ratio=0.0))


@dataclass(frozen=True)
class EpisodeStart:
    """An episode's flight condition and the state the wing is in when it starts."""

    speed: float
    gust_amplitude: float
    gust_length: float
    nes_mass_ratio: float
    nes_location: float
    flutter_speed: float
    params: np.ndarray
    state: np.ndarray
    gust_duration: float
    gust_diverged: bool
    wing: dict[str, float] | None = None  # the drawn wing (wing_uncertainty > 0), else None

    def info(self) -> dict[str, float | bool]:
        wing = {f"wing_{k}": v for k, v in self.wing.items()} if self.wing else {}
        return {
            "speed": self.speed,
            "flutter_speed": self.flutter_speed,
            "speed_ratio": self.speed / self.flutter_speed,
            "gust_amplitude": self.gust_amplitude,
            "gust_length": self.gust_length,
            "gust_duration": self.gust_duration,
            "gust_diverged": self.gust_diverged,
            "nes_mass_ratio": self.nes_mass_ratio,
            "nes_location": self.nes_location,
            **wing,
        }


@dataclass(frozen=True)
class FlightCondition:
    """What ``reset`` draws: speed [m/s], gust peak [m/s] and gradient [m], NES placement,
    the uniform numbers in [-1, 1] for a random initial (h, θ) and the factors of the
    :data:`UNCERTAIN_WING` parameters (empty: the nominal wing)."""

    speed: float
    gust_amplitude: float
    gust_length: float
    nes_mass_ratio: float
    nes_location: float
    unit_start: tuple[float, float]
    wing_factors: tuple[float, ...] = ()


def _option(options: dict, key: str, default: float) -> float:
    if key not in options:
        return default
    valid = _OPTION_RANGES.get(key)
    if valid is None:  # the NES location: checked against the chord by System
        return check_value(key, options[key], unit="semichords")
    return valid.check(key, options[key])


def draw_condition(config: EnvConfig, rng: np.random.Generator,
                   options: dict | None = None) -> FlightCondition:
    """Draw speed and gust from ``rng``; ``options`` fix any of them, or the NES placement.

    The draws are made in the same order whatever the options, so fixing one quantity does
    not shift the others; the wing's factors (``wing_uncertainty`` > 0 only) come last, so
    a nominal wing draws exactly what it always did.
    """
    if options is not None and not isinstance(options, dict):
        raise ParameterError("options", options, "a dict of reset options ("
                             + ", ".join(OPTION_KEYS) + ") or None")
    options = dict(options or {})
    unknown = sorted(set(options) - set(OPTION_KEYS))
    if unknown:
        raise ParameterError(unknown[0], options[unknown[0]],
                             "a reset option: " + ", ".join(OPTION_KEYS))
    speed = rng.uniform(*config.speed_range)
    amplitude = rng.uniform(*config.gust_amplitude_range)
    length = rng.uniform(*config.gust_length_range)
    unit_start = rng.uniform(-1.0, 1.0, size=2)
    u = config.wing_uncertainty
    factors = rng.uniform(1.0 - u, 1.0 + u, size=len(UNCERTAIN_WING)) if u > 0.0 else ()
    return FlightCondition(
        speed=_option(options, "speed", float(speed)),
        gust_amplitude=_option(options, "gust_amplitude", float(amplitude)),
        gust_length=_option(options, "gust_length", float(length)),
        nes_mass_ratio=_option(options, "nes_mass_ratio", config.nes_mass_ratio),
        nes_location=_option(options, "nes_location", config.nes_location),
        unit_start=(float(unit_start[0]), float(unit_start[1])),
        wing_factors=tuple(float(f) for f in factors))


@lru_cache(maxsize=1024)
def _system_with(config: EnvConfig, nes: NESParams) -> System:
    """The configured wing and model with a given NES (cached: the search asks often)."""
    return System(config.wing_params(), nes, config.model)


def start_episode(config: EnvConfig, condition: FlightCondition, nes: NESParams | None = None,
                  flutter: float | None = None,
                  reset_gust: tuple[np.ndarray, int, float] | None = None) -> EpisodeStart:
    """Fly the wing through the condition's gust and return the state the episode starts in.

    ``reset_mode="gust"``: the wing starts at rest and is driven through a 1-cosine gust
    with the NES at its initial settings, or the physical ``nes`` (passive designs); the
    episode starts when the gust has passed. ``"random_state"``: h0 ~ U(±initial_plunge_range),
    θ0 ~ U(±initial_pitch_range), all else at rest. ``flutter``: the U_f [m/s] to report;
    by default that of the NES at this placement with the constructor's settings (cached),
    on the nominal wing: what the controller is told, whatever wing the episode draws.
    ``reset_gust``: :func:`reset_gust_samples` of this config and condition, made before
    (an evaluation flies each scenario's reset gust with many designs).
    """
    if nes is None:
        system = config.system(condition.nes_mass_ratio, condition.nes_location)
    else:
        system = _system_with(config, nes)
    p = system.pack(condition.speed)
    wing = None
    if condition.wing_factors:
        for name, factor in zip(UNCERTAIN_WING, condition.wing_factors, strict=True):
            p[P[name]] *= factor
        wing = {name: float(p[P[name]]) for name in UNCERTAIN_WING}
    if nes is None:  # a tunable setting starts where its action maps the initial value;
        # a setting that is not tunable is used exactly as given
        k0, c0 = initial_physical_settings(config)
        if "stiffness" in config.tunable:
            p[P["k_n2"]] = k0
        if "damping" in config.tunable:
            p[P["C_y2"]] = c0
    state = np.zeros(6)
    duration, diverged = 0.0, False
    if config.reset_mode == "gust":
        if reset_gust is None:
            reset_gust = reset_gust_samples(config, condition)
        samples, n, duration = reset_gust
        if not samples.flags.writeable:  # the kernel's one array type (a read-only one
            samples = samples.copy()     # would compile it again)
        _, status = advance(state, p, config.dt, n, samples,
                            config.const_array()[CONST.slice("bounds")])
        diverged = status != 0
    else:
        state[0] = config.initial_plunge_range * condition.unit_start[0]
        state[1] = config.initial_pitch_range * condition.unit_start[1]
    return EpisodeStart(speed=condition.speed, gust_amplitude=condition.gust_amplitude,
                        gust_length=condition.gust_length,
                        nes_mass_ratio=system.nes.mass_ratio, nes_location=system.nes.location,
                        flutter_speed=flutter if flutter is not None else _flutter_speed(
                            config.system(system.nes.mass_ratio, system.nes.location)),
                        params=p, state=state,
                        gust_duration=duration, gust_diverged=bool(diverged), wing=wing)


def reset_gust_samples(config: EnvConfig, condition: FlightCondition
                       ) -> tuple[np.ndarray, int, float]:
    """The reset gust of :func:`start_episode` (reset mode "gust"): its half-step w_g samples
    [m/s], its RK4 steps and its duration [s]."""
    gust = OneMinusCosineGust(condition.gust_amplitude, condition.gust_length,
                              condition.speed)
    n = max(1, math.ceil(gust.duration / config.dt - 1e-9))
    return gust_samples(gust, n, config.dt), n, gust.duration


def episode_wing(config: EnvConfig, start: EpisodeStart) -> WingParams:
    """The wing an episode flies: the configured one, or the one ``wing_uncertainty`` drew."""
    wing = config.wing_params()
    return replace(wing, **start.wing) if start.wing else wing


def wing_flutter_speed(config: EnvConfig, start: EpisodeStart) -> float:
    """U_f [m/s] of the episode's wing without NES: the nominal :func:`bare_flutter_speed`,
    or that of the wing drawn by ``wing_uncertainty`` (~0.1 s the first time a wing is
    seen, then remembered)."""
    if not start.wing:
        return bare_flutter_speed(config)
    return _flutter_speed(System(episode_wing(config, start), NO_NES, config.model))


def sample_episode(config: EnvConfig, rng: np.random.Generator,
                   options: dict | None = None) -> EpisodeStart:
    """:func:`draw_condition` then :func:`start_episode`: what every env's reset does."""
    return start_episode(config, draw_condition(config, rng, options))


def start_workspace(config: EnvConfig, start: EpisodeStart, out: np.ndarray | None = None
                    ) -> np.ndarray:
    """The workspace row (layout :data:`~nes_env.tasks.step.WORKSPACE`) an episode starts
    from: its state and parameters, the initial settings as the settings and the command,
    an empty store. ``out``: write into this row instead of a new one."""
    s = initial_settings(config)
    ws = np.zeros(WORKSPACE.size) if out is None else out
    ws[:] = 0.0
    return WORKSPACE.pack(ws, state=start.state, params=start.params, settings=s, command=s,
                          store=0.0, speed_ratio=start.speed / start.flutter_speed)

