"""``nes_env/AirfoilNESDesign-v0``: choose a passive NES design for a flight condition, once.
A thin Gymnasium shell over :mod:`nes_env.tasks` (the response is :func:`~nes_env.tasks.
passive.run_passive`)."""

from __future__ import annotations

import inspect
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces, utils

from ..params import NESParams, ParameterError, System
from ..tasks.config import RANGES, EnvConfig, Range, check_range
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
    warn_no_render_mode,
)

__all__ = ["DESIGN_ONLY_KEYWORDS", "DEVICE_KEYWORDS", "AirfoilNESDesignEnv",
           "design_from_action"]

_FEATURE_CLIP = 10.0
# The design env's own keywords (not EnvConfig's).
DESIGN_ONLY_KEYWORDS = ("mass_ratio_range", "location_range", "response_duration",
                        "mass_penalty")
# Keywords of the semi-active device and its observation: meaningless for a passive design.
DEVICE_KEYWORDS = ("tunable", "actuation", "actuator_time_constant", "storage_efficiency",
                   "storage_capacity", "observe_nes", "observe_gust", "change_weight",
                   "work_weight", "nes_mass_ratio", "nes_location", "nes_stiffness",
                   "nes_damping")


def design_from_action(action: np.ndarray, mass_ratio_range, location_range,
                       config: EnvConfig) -> NESParams:
    """The physical NES an action in [-1, 1]⁴ chooses (each entry mapped linearly onto its
    range; the stiffness in log10)."""
    u = 0.5 * (np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0) + 1.0)
    lo_m, hi_m = mass_ratio_range
    lo_d, hi_d = location_range
    lk_lo, lk_hi = np.log10(config.stiffness_range)
    c_lo, c_hi = config.damping_range
    return NESParams(mass_ratio=float(np.clip(lo_m + u[0] * (hi_m - lo_m), lo_m, hi_m)),
                     location=float(np.clip(lo_d + u[1] * (hi_d - lo_d), lo_d, hi_d)),
                     k_n2=float(10.0 ** (lk_lo + u[2] * (lk_hi - lk_lo))),
                     C_y2=float(c_lo + u[3] * (c_hi - c_lo)))


class AirfoilNESDesignEnv(gym.Env, EpisodePickle):
    """
    ## Description
    Passive NES design as a one-step (contextual bandit) problem. `reset` draws a flight
    condition — speed and 1-cosine gust, as in `nes_env/AirfoilNES-v1` — and shows it; the
    action chooses the NES mass ratio, location, cubic stiffness and damping; `step` flies the
    wing through the gust and a `response_duration` response with that fixed NES, returns
    one reward and ends the episode. The NES never changes: it is passive and needs no power.

    ## Action Space
    `Box(-1, 1, (4,), float32)`, each mapped linearly (stiffness: in log10) onto its range:

    | Num | Action | Min | Max | Unit |
    |-----|--------|-----|-----|------|
    | 0 | NES mass ratio m2/m1 (`mass_ratio_range`) | 0.0 | 0.1 | - |
    | 1 | NES location d (`location_range`, default: the whole chord) | −1−a | 1−a | semichords from the elastic axis |
    | 2 | NES cubic stiffness k_n2 (`stiffness_range`, log scale) | 1e3 | 1e6 | N/m³ |
    | 3 | NES damping C_y2 (`damping_range`) | 0.01 | 2 | N s/m |

    ## Observation Space
    `Box(low, high, float32)`:

    | Num | Observation | Min | Max |
    |-----|-------------|-----|-----|
    | 0 | U / U_f0 (U_f0: flutter speed of the wing without NES) | 0 | 3 |
    | 1 | gust peak U_ds / max \\|gust_amplitude_range\\| | -1 | 1 |
    | 2 | gust gradient H / max(gust_length_range) | 0 | 1 |
    | 3 | wing feature k_θ1 / 100 N m/rad² (clipped) | -10 | 10 |
    | 4 | wing feature k_θ2 / 100 N m/rad³ (clipped) | -10 | 10 |
    | 5 | wing feature c_s (clipped) | -10 | 10 |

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
    `mass_ratio_range` ((0, 0.1)), `location_range` (None: the chord), `response_duration`
    (10 s, in (0, 600]), `mass_penalty` (2.0), `render_mode` (None, "rgb_array", or
    "human": a pygame window, the `render` extra), and the wing, reset, limit, reward and
    disturbance keywords of `AirfoilNES-v1` (the device keywords — `tunable`, `actuation`,
    ..., `nes_*` — are refused: the action chooses the NES).

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 1}

    def __init__(self, *, mass_ratio_range=(0.0, 0.1), location_range=None,
                 response_duration: float = 10.0, mass_penalty: float = 2.0,
                 render_mode: str | None = None, **kwargs: Any):
        utils.EzPickle.__init__(self, mass_ratio_range=mass_ratio_range,
                                location_range=location_range,
                                response_duration=response_duration, mass_penalty=mass_penalty,
                                render_mode=render_mode, **kwargs)
        refused = sorted(set(kwargs) & set(DEVICE_KEYWORDS))
        if refused:
            raise ParameterError(refused[0], kwargs[refused[0]],
                                 "not a keyword of the design env (the action chooses the NES)")
        self.config = EnvConfig.from_kwargs(**kwargs)
        wing = self.config.wing_params()
        chord = wing.nes_location_range
        self.mass_ratio_range = check_range("mass_ratio_range", mass_ratio_range,
                                            RANGES["nes_mass_ratio"])
        self.location_range = chord if location_range is None else check_range(
            "location_range", location_range, Range(chord[0], chord[1], "semichords"))
        self.response_duration = RANGES["response_duration"].check("response_duration",
                                                                   response_duration)
        self.mass_penalty = RANGES["mass_penalty"].check("mass_penalty", mass_penalty)
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self._window = human_window(self, "nes-env: AirfoilNESDesign-v0")
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        high = np.array([3.0, 1.0, 1.0] + [_FEATURE_CLIP] * 3, dtype=np.float32)
        low = np.array([0.0, -1.0, 0.0] + [-_FEATURE_CLIP] * 3, dtype=np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._features = np.clip([wing.k_theta1 / 100.0, wing.k_theta2 / 100.0, wing.cs],
                                 -_FEATURE_CLIP, _FEATURE_CLIP)
        self._u_f0 = bare_flutter_speed(self.config)
        self._n_ctrl = max(1, round(self.response_duration / self.config.control_dt))
        self._condition = None
        self._last = None

    def design_from_action(self, action: np.ndarray) -> NESParams:
        """The physical NES an action in [-1, 1]⁴ chooses."""
        return design_from_action(action, self.mass_ratio_range, self.location_range,
                                  self.config)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        c = draw_condition(self.config, self.np_random, options)
        self._condition = c
        self._last = None
        amp = max(abs(v) for v in self.config.gust_amplitude_range) or 1.0
        obs = np.array([min(3.0, c.speed / self._u_f0), np.clip(c.gust_amplitude / amp, -1, 1),
                        np.clip(c.gust_length / self.config.gust_length_range[1], 0, 1),
                        *self._features], dtype=np.float32)
        self._obs = obs.copy()
        info = {"speed": c.speed, "flutter_speed": self._u_f0,
                "gust_amplitude": c.gust_amplitude, "gust_length": c.gust_length}
        if self._window is not None:
            self.render()
        return obs, info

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
    """The design keywords and the task keywords it takes, for ``help()``."""
    from .airfoil_nes import AirfoilNESEnv

    own = inspect.signature(AirfoilNESDesignEnv.__init__).parameters
    task = inspect.signature(AirfoilNESEnv.__init__).parameters
    params = [p for name, p in own.items() if name != "kwargs"]
    params += [p for name, p in task.items() if name not in ("self", "render_mode")
               and name not in DEVICE_KEYWORDS]
    return inspect.Signature(params)


AirfoilNESDesignEnv.__init__.__signature__ = _design_signature()
