"""``nes_env/AirfoilNESDesign-v0``: choose a passive NES design for a flight condition, once.
A thin Gymnasium shell over :mod:`nes_env.tasks` (the response is :func:`~nes_env.tasks.
passive.run_passive`)."""

from __future__ import annotations

import inspect
from dataclasses import fields
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces, utils

from ..params import NESParams, ParameterError, System
from ..tasks.config import RANGES, EnvConfig, Range, check_range
from ..tasks.design import DESIGN_VARIABLES, KEYWORD, DesignSpace, design_variables
from ..tasks.disturbance import response_gust
from ..tasks.episode import bare_flutter_speed, draw_condition, start_episode
from ..tasks.passive import run_passive
from ..tasks.step import INFO, termination_reason
from .common import (
    EpisodePickle,
    check_render_mode,
    checked_action,
    human_window,
    show_frame,
    task_parameters,
    warn_no_render_mode,
    with_keyword_table,
)

__all__ = ["CONDITIONS", "DESIGN_ONLY_KEYWORDS", "DEVICE_KEYWORDS", "GUST_PREVIEW", "SPEED_ONLY",
           "AirfoilNESDesignEnv", "condition_entries"]

_FEATURE_CLIP = 10.0
# The design env's own keywords (not EnvConfig's).
DESIGN_ONLY_KEYWORDS = ("design", "centered", "condition_observed", "mass_ratio_range",
                        "location_range", "response_duration", "mass_penalty")
# What of the flight condition the designer may be told before the encounter: the speed
# (air data: it is known before any gust arrives) and the coming gust's peak and gradient
# (only with gust preview, e.g. a forward-looking lidar).
CONDITIONS = ("speed", "gust")
SPEED_ONLY = ("speed",)
GUST_PREVIEW = ("speed", "gust")
# Keywords of the semi-active device and its observation: meaningless for a passive design.
DEVICE_KEYWORDS = ("tunable", "actuation", "actuator_time_constant", "storage_efficiency",
                   "storage_capacity", "observe_nes", "observe_gust", "observation",
                   "sensor_noise", "observation_delay", "change_weight", "work_weight")


def condition_entries(condition_observed) -> tuple[str, ...]:
    """The observed parts of the flight condition, in canonical order (speed, gust)."""
    try:
        items = None if isinstance(condition_observed, str) else tuple(condition_observed)
    except TypeError:
        items = None
    if items is None or len(set(items)) != len(items) or any(c not in CONDITIONS
                                                             for c in items):
        raise ParameterError("condition_observed", condition_observed,
                             f"distinct entries of {CONDITIONS}")
    return tuple(c for c in CONDITIONS if c in items)


class AirfoilNESDesignEnv(gym.Env, EpisodePickle):
    """
    ## Description
    Passive NES design as a one-step (contextual bandit) problem. `reset` draws a flight
    condition — speed and 1-cosine gust, as in `nes_env/AirfoilNES-v1` — and shows what
    of it the designer may know beforehand (`condition_observed`: by default the speed
    only, which air data gives before the encounter; with `"gust"` also the coming gust's
    peak and gradient, which only gust preview — a sensor that sees the gust ahead of the
    wing — can give); the action chooses the NES (its mass ratio, location, cubic stiffness and damping, or the
    subset `design`); `step` flies the wing through the gust and a `response_duration`
    response with that fixed NES, returns one reward and ends the episode. The NES never
    changes: it is passive and needs no power. With `design=("stiffness", "damping")` and
    the placement of a good passive NES it is the **scheduled NES**: settings tuned to the
    observed flight condition, held through it (v2: scheduled on the speed; v1 and v0
    observe the gust too: gust preview).

    ## Action Space
    `Box(-1, 1, (k,), float32)`, one entry per variable of `design` in this order (stiffness
    mapped in log10):

    | Num | Action | Min | Max | Unit |
    |-----|--------|-----|-----|------|
    | 0 | NES mass ratio m2/m1 (`mass_ratio_range`) | 0.0 | 0.1 | - |
    | 1 | NES location d (`location_range`, default: the whole chord) | −1−a | 1−a | semichords from the elastic axis |
    | 2 | NES cubic stiffness k_n2 (`stiffness_range`, log scale) | 1e3 | 1e6 | N/m³ |
    | 3 | NES damping C_y2 (`damping_range`) | 0.01 | 2 | N s/m |

    `centered=True` (v1): a = 0 is the reference design — the `nes_mass_ratio`,
    `nes_location`, `nes_stiffness`, `nes_damping` keywords — and a = ±1 the ends of each
    range, linearly on either side; a policy that starts near zero starts at the reference.
    `centered=False` (v0): each variable linearly over its whole range. Variables not in
    `design` are held at the reference values.

    ## Observation Space
    `Box(low, high, float32)`, the entries of `condition_observed` first (in this order),
    then the wing's features; (4,) by default (v2), (6,) with gust preview (v1, v0):

    | Num | Observation | Min | Max |
    |-----|-------------|-----|-----|
    | 0 | U / U_f0 (U_f0: flutter speed of the wing without NES; `"speed"`) | 0 | 3 |
    | (1) | gust peak U_ds / max \\|gust_amplitude_range\\| (`"gust"`: preview) | -1 | 1 |
    | (2) | gust gradient H / max(gust_length_range) (`"gust"`: preview) | 0 | 1 |
    | 1 (3) | wing feature k_θ1 / 100 N m/rad² (clipped) | -10 | 10 |
    | 2 (4) | wing feature k_θ2 / 100 N m/rad³ (clipped) | -10 | 10 |
    | 3 (5) | wing feature c_s (clipped) | -10 | 10 |

    The wing's features are known by design; the speed is air data, known before the
    encounter. Without `"gust"` the observation does not depend on the gust the response
    then meets (the gust is still drawn at `reset` and shown in `info`, for a log, not for
    the policy).

    ## Rewards
    The per-control-step rewards of `AirfoilNES-v1` (pitch and plunge terms, and on
    termination the failure cost of the rest of the response; no setting changes) summed
    over the response and divided by its number of control steps — the same number a
    passive episode of `AirfoilNES` would return, per step — minus the payload penalty
    `mass_penalty · m2/m1` (default 2.0: a 5 % NES costs 0.1). The terminal cost counts to
    the end of the response (or to `horizon_steps` if given). `info` holds each term, the
    design in physical units, the response's RMS pitch and plunge, the NES damper
    dissipation and `terminated_by`.

    ## Starting State
    As `AirfoilNES-v1` (gust or random-state reset, `options` fix `speed`, `gust_amplitude`,
    `gust_length`); the gust is flown with the chosen NES, inside `step`.

    ## Episode End
    Always terminated after the one step; a second step raises `RuntimeError` until `reset`.

    ## Arguments
    `design` (all four variables), `centered` (True), `condition_observed` (("speed",);
    ("speed", "gust") for gust preview), `mass_ratio_range` ((0, 0.1)),
    `location_range` (None: the chord), `response_duration` (10 s, in (0, 600]),
    `mass_penalty` (2.0), `render_mode` (None, "rgb_array", or "human": a pygame window, the
    `render` extra), the reference design `nes_mass_ratio`, `nes_location`,
    `nes_stiffness`, `nes_damping` (with `centered=False` a keyword of a variable the action
    chooses is refused: it would be ignored), and the wing, reset, limit, reward and
    disturbance keywords of `AirfoilNES-v1` (the device keywords — `tunable`, `actuation`,
    ... — are refused: the NES is passive). Every keyword, the task's generated from
    :class:`~nes_env.tasks.config.EnvConfig`:

    ## Version History
    * v2: observes only what is known before the encounter (`condition_observed=("speed",)`):
      the scheduled NES is scheduled on the speed, not on the coming gust.
    * v1: the action is centred on the reference design (`centered=True`); `design` chooses
      which variables the action sets (the scheduled NES: stiffness and damping). The
      observation includes the coming gust's peak and gradient (gust preview,
      `condition_observed=("speed", "gust")`; kept registered for its numbers).
    * v0: each variable mapped over its whole range, all four chosen (`centered=False`);
      gust preview, as v1.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 1}

    def __init__(self, *, design=DESIGN_VARIABLES, centered: bool = True,
                 condition_observed=SPEED_ONLY, mass_ratio_range=(0.0, 0.1),
                 location_range=None,
                 response_duration: float = 10.0, mass_penalty: float = 2.0,
                 render_mode: str | None = None, **kwargs: Any):
        utils.EzPickle.__init__(self, design=design, centered=centered,
                                condition_observed=condition_observed,
                                mass_ratio_range=mass_ratio_range,
                                location_range=location_range,
                                response_duration=response_duration, mass_penalty=mass_penalty,
                                render_mode=render_mode, **kwargs)
        refused = sorted(set(kwargs) & set(DEVICE_KEYWORDS))
        if refused:
            raise ParameterError(refused[0], kwargs[refused[0]],
                                 "not a keyword of the design env (the NES is passive)")
        if not isinstance(centered, bool | np.bool_):
            raise ParameterError("centered", centered, "True or False")
        variables = design_variables(design)
        self.condition_observed = condition_entries(condition_observed)
        if not centered:  # a keyword of a chosen variable would be ignored: refuse it
            unused = sorted(k for v, k in KEYWORD.items() if v in variables and k in kwargs)
            if unused:
                raise ParameterError(unused[0], kwargs[unused[0]], "not given for a variable "
                                     "the action chooses over its whole range "
                                     "(centered=False)")
        self.config = EnvConfig.from_kwargs(**kwargs)
        wing = self.config.wing_params()
        chord = wing.nes_location_range
        mass_ratio_range = check_range("mass_ratio_range", mass_ratio_range,
                                       RANGES["nes_mass_ratio"])
        location_range = chord if location_range is None else check_range(
            "location_range", location_range, Range(chord[0], chord[1], "semichords"))
        self.space = DesignSpace(
            variables, {"mass_ratio": mass_ratio_range, "location": location_range,
                        "stiffness": self.config.stiffness_range,
                        "damping": self.config.damping_range},
            self.config.nes_params(), bool(centered))
        self.mass_ratio_range, self.location_range = mass_ratio_range, location_range
        self.response_duration = RANGES["response_duration"].check("response_duration",
                                                                   response_duration)
        self.mass_penalty = RANGES["mass_penalty"].check("mass_penalty", mass_penalty)
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self._window = human_window(self, "nes-env: AirfoilNESDesign")
        self.action_space = spaces.Box(-1.0, 1.0, (len(variables),), np.float32)
        bounds = {"speed": ([0.0], [3.0]), "gust": ([-1.0, 0.0], [1.0, 1.0])}
        low = [v for c in self.condition_observed for v in bounds[c][0]] + [-_FEATURE_CLIP] * 3
        high = [v for c in self.condition_observed for v in bounds[c][1]] + [_FEATURE_CLIP] * 3
        low, high = np.array(low, dtype=np.float32), np.array(high, dtype=np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._features = np.clip([wing.k_theta1 / 100.0, wing.k_theta2 / 100.0, wing.cs],
                                 -_FEATURE_CLIP, _FEATURE_CLIP)
        self._u_f0 = bare_flutter_speed(self.config)
        self._n_ctrl = max(1, round(self.response_duration / self.config.control_dt))
        self._condition = None
        self._last = None

    def design_from_action(self, action: np.ndarray) -> NESParams:
        """The physical NES an action (one entry per chosen variable) chooses."""
        return self.space.nes(action)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        c = draw_condition(self.config, self.np_random, options)
        self._condition = c
        self._last = None
        obs = np.array([*self._condition_features(c), *self._features], dtype=np.float32)
        self._obs = obs.copy()
        info = {"speed": c.speed, "flutter_speed": self._u_f0,
                "gust_amplitude": c.gust_amplitude, "gust_length": c.gust_length}
        if self._window is not None:
            self.render()
        return obs, info

    def _condition_features(self, c) -> list[float]:
        """The observed part of the flight condition ``c`` (``condition_observed``)."""
        out = []
        if "speed" in self.condition_observed:
            out.append(min(3.0, c.speed / self._u_f0))
        if "gust" in self.condition_observed:  # gust preview
            amp = max(abs(v) for v in self.config.gust_amplitude_range) or 1.0
            out += [np.clip(c.gust_amplitude / amp, -1, 1),
                    np.clip(c.gust_length / self.config.gust_length_range[1], 0, 1)]
        return out

    def step(self, action):
        if self._condition is None:
            raise RuntimeError("call reset() before step()")
        if self._last is not None:
            raise RuntimeError("the episode has terminated: call reset() before step()")
        nes = self.design_from_action(checked_action(action, self.action_space.shape))
        start = start_episode(self.config, self._condition, nes=nes, flutter=self._u_f0)
        n = self._n_ctrl
        gust = response_gust(self.config, start.speed, self.np_random, n)
        res = run_passive([self.config], [start], [gust], [n])
        steps, status = int(res.steps[0]), int(res.status[0])
        self._start = start
        self._response = (res.states[0, :steps + 1].copy(), res.infos[0, :steps + 1].copy())
        mass_cost = -self.mass_penalty * nes.mass_ratio
        reward = float(res.returns[0]) / n + mass_cost
        valid = res.states[0, :steps + (0 if status else 1)]
        totals = {k: float(np.cumsum(res.infos[0, 1:steps + 1, INFO.slice(k).start])[-1])
                  for k in ("reward_pitch", "reward_plunge", "reward_terminal",
                            "nes_dissipation")}
        self._last = (nes, res.states[0, steps].copy())
        info = {
            "reward_pitch": totals["reward_pitch"] / n,
            "reward_plunge": totals["reward_plunge"] / n,
            "reward_terminal": totals["reward_terminal"] / n,
            "reward_mass": mass_cost,
            "nes_mass_ratio": nes.mass_ratio, "nes_location": nes.location,
            "nes_stiffness": nes.k_n2, "nes_damping": nes.C_y2,
            "rms_theta": float(np.sqrt(np.mean(valid[:, 1] ** 2))),
            "rms_h": float(np.sqrt(np.mean(valid[:, 0] ** 2))),
            "nes_dissipation": totals["nes_dissipation"],
            "response_time": (len(valid) - 1) * self.config.control_dt,
            "speed": self._condition.speed, "gust_amplitude": self._condition.gust_amplitude,
            "gust_length": self._condition.gust_length,
            "terminated_by": termination_reason(status),
        }
        if self._window is not None:
            self.render()
        return self._obs.copy(), reward, True, False, info

    def render(self):
        if self.render_mode is None:
            return warn_no_render_mode()
        if self._condition is None:
            raise RuntimeError("call reset() before render()")
        from .rendering import render_section

        if self._last is None:
            system = self.config.system(mass_ratio=0.0)
            return show_frame(self, render_section(system, np.zeros(6), "choose an NES"))
        nes, state = self._last
        system = System(self.config.wing_params(), nes, self.config.model)
        return show_frame(self, render_section(system, state, f"m2/m1 = {nes.mass_ratio:.3f} "
                                                              f"d = {nes.location:.2f} b"))

    def close(self):
        if self._window is not None:
            self._window.close()

    # -- the last episode's response (for recording) --------------------------------------
    def _stepped(self):
        if self._last is None:
            raise RuntimeError("no design flown yet: call reset() and step() first")

    @property
    def episode_start(self):
        """The :class:`~nes_env.tasks.episode.EpisodeStart` of the last design's response."""
        self._stepped()
        return self._start

    @property
    def episode_system(self):
        """The System (wing and chosen NES) of the last design's response."""
        self._stepped()
        return System(self.config.wing_params(), self._last[0], self.config.model)

    @property
    def last_response(self) -> tuple[np.ndarray, np.ndarray]:
        """(states (n + 1, 6), info rows (n + 1, INFO.size)) of the last design's response,
        one row per control step."""
        self._stepped()
        return self._response


def _design_signature() -> inspect.Signature:
    """The design keywords and the task keywords it takes (EnvConfig's fields but the
    device's), for ``help()``."""
    own = inspect.signature(AirfoilNESDesignEnv.__init__).parameters
    params = [p for name, p in own.items() if name not in ("kwargs", "render_mode")]
    return inspect.Signature([*params, *task_parameters(exclude=DEVICE_KEYWORDS),
                              own["render_mode"]])


AirfoilNESDesignEnv.__init__.__signature__ = _design_signature()
# The design env's own keywords, first in its keyword table (the task's follow, generated).
_OWN_ROWS = "".join(f"| `{name}` | `{kind}` | `{default}` | {doc} |\n" for name, kind, default, doc in (
    ("design", "tuple[str, ...]", "all four", "the variables the action chooses, of "
     "('mass_ratio', 'location', 'stiffness', 'damping')"),
    ("centered", "bool", "True", "the action centred on the reference design (the nes_* "
     "keywords); False: over the whole ranges (v0)"),
    ("condition_observed", "tuple[str, ...]", "('speed',)", "what of the flight condition "
     "is observed, of ('speed', 'gust'); 'gust' (the coming gust's peak and gradient) is "
     "gust preview"),
    ("mass_ratio_range", "tuple[float, float]", "(0.0, 0.1)", "m2/m1 the action spans"),
    ("location_range", "tuple[float, float] or None", "None", "d the action spans "
     "[semichords] (None: the chord)"),
    ("response_duration", "float", "10.0", "the response flown after the gust ([s], valid "
     "(0, 600])"),
    ("mass_penalty", "float", "2.0", "payload penalty per unit m2/m1 (valid [0, 1e+06])"),
))
AirfoilNESDesignEnv.__doc__ = with_keyword_table(
    AirfoilNESDesignEnv.__doc__,
    [f.name for f in fields(EnvConfig) if f.name not in DEVICE_KEYWORDS], _OWN_ROWS)
