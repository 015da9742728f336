"""``nes_env/AirfoilNES-v1`` (and ``-v0``): semi-active tuning of a nonlinear energy sink on a
fluttering wing. A thin Gymnasium shell over :mod:`nes_env.tasks`."""

from __future__ import annotations

import inspect
from dataclasses import fields
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces, utils

from ..params import ParameterError
from ..tasks.config import EnvConfig
from ..tasks.device import check_tunable_start
from ..tasks.disturbance import Disturbance
from ..tasks.episode import sample_episode, start_workspace
from ..tasks.observation import observation_bounds
from ..tasks.sensing import NOISE_BLOCK, SensorModel
from ..tasks.step import (
    INFO,
    INVALID_ACTION,
    STATUS,
    WORKSPACE,
    env_start,
    env_step,
    env_step_sensed,
)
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

__all__ = ["AirfoilNESEnv", "semi_active_spaces"]

_WRITE_INFO = INFO.dict_writer()  # a step's kernel values into its info dict
_FLOAT32 = np.dtype(np.float32)


def semi_active_spaces(config: EnvConfig) -> tuple[spaces.Box, spaces.Box]:
    """(action space, observation space) of one semi-active env."""
    return (spaces.Box(-1.0, 1.0, (len(config.tunable),), np.float32),
            spaces.Box(*observation_bounds(config), dtype=np.float32))


class AirfoilNESEnv(gym.Env, EpisodePickle):
    """
    ## Description
    A rigid pitch–plunge airfoil on nonlinear springs with nonlinear quasi-steady
    aerodynamics (Bichiou, Hajj & Nayfeh 2016), carrying a nonlinear energy sink (NES): a
    small mass on a cubic spring and a damper at a fixed chordwise location. Each episode
    the wing flies at a speed drawn around its flutter speed U_f and is hit by a discrete
    1-cosine gust; near U_f the paper's subcritical wing is bistable, so a large enough gust
    throws it into a large limit-cycle oscillation. The agent retunes the NES every control
    interval (semi-active control): its cubic stiffness and/or damping.

    The NES is a device with its own energy account: changing k_n2 while the NES is
    deflected by y2 takes W = ¼ Δk_n2 y2⁴ [J/m] from it. In `v1` it is **self-powered**
    (a regenerative device: it stores η = `storage_efficiency` of the work it absorbs when
    it softens, and may stiffen only with stored energy) and responds to a command with
    the time constant `actuator_time_constant`; in `v0` every change is instantaneous and
    its work free (`actuation="ideal"`: an active-equivalent upper bound). Damping changes
    are free in both (the damper only dissipates).

    ## Action Space
    `Box(-1, 1, (k,), float32)`, k = number of `tunable` settings, in this order:

    | Num | Action | Physical value | Min | Max |
    |-----|--------|----------------|-----|-----|
    | 0 | NES cubic stiffness k_n2 (if tunable) | 10^(log k_lo + (a+1)/2 (log k_hi − log k_lo)) N/m³ | 1e3 | 1e6 |
    | 1 | NES damping C_y2 (if tunable) | c_lo + (a+1)/2 (c_hi − c_lo) N s/m | 0.01 | 2 |

    (bounds from `stiffness_range`, `damping_range`). The action is the *command*; the
    device follows it (first-order, `actuator_time_constant`) and, self-powered, stiffens
    only as far as its store pays for. A setting that is not tunable stays exactly at its
    keyword value. A non-finite action, one outside [-1, 1], of the wrong shape or not real
    raises `ValueError`.

    ## Observation Space
    `Box(low, high, float32)` with finite bounds; L_h, L_θ, L_y = `plunge_limit`,
    `pitch_limit`, `nes_stroke`; ω_r = `rate_reference` (20 rad/s):

    | Num | Observation | Min | Max | Unit before scaling |
    |-----|-------------|-----|-----|---------------------|
    | 0 | h / L_h (plunge, positive down) | -1 | 1 | m |
    | 1 | θ / L_θ (pitch, nose-up) | -1 | 1 | rad |
    | 2 | ḣ / (L_h ω_r), clipped | -5 | 5 | m/s |
    | 3 | θ̇ / (L_θ ω_r), clipped | -5 | 5 | rad/s |
    | 4 | y2 / L_y (NES relative displacement; omitted if `observe_nes=False`) | -1 | 1 | m |
    | 5 | ẏ2 / (L_y ω_r), clipped (omitted if `observe_nes=False`) | -5 | 5 | m/s |
    | (6) | w_g / U, the gust angle now, clipped (only if `observe_gust=True`) | -1 | 1 | rad |
    | next | U / U_f (flight speed over this NES's linear flutter speed) | 0 | 3 | - |
    | next | NES stiffness setting now (normalised as the action) | -1 | 1 | - |
    | next | NES damping setting now (normalised as the action) | -1 | 1 | - |
    | last | energy in the store / `storage_capacity` (only if self-powered) | 0 | 1 | J/m |

    With `observation="sensors"` (what is measured on a real section) entries 0–3 are
    replaced by two accelerometers, A_ref = L_h ω_r² (80 m/s²), z̈ positive down:

    | Num | Observation | Min | Max | Unit before scaling |
    |-----|-------------|-----|-----|---------------------|
    | 0 | z̈ at the leading edge (x = −(1 + a) b aft of the elastic axis) / A_ref, clipped | -5 | 5 | m/s² |
    | 1 | z̈ at the trailing edge (x = (1 − a) b) / A_ref, clipped | -5 | 5 | m/s² |

    and the rest follows as above (y2, ẏ2 from a displacement transducer on the NES). A
    point x aft of the elastic axis is at h + x sin θ: z̈ = ḧ + x (θ̈ cos θ − θ̇² sin θ).
    `sensor_noise` σ adds Gaussian noise N(0, σ²) to every measured entry (all but the
    settings and the store, which the device knows), in the scaled units above, i.e. σ
    times each sensor's reference scale (L_h, L_θ, L_h ω_r, L_θ ω_r, A_ref, L_y, L_y ω_r,
    U_f), then clips to the bounds; the noise comes from a child of `self.np_random`
    spawned at each reset, so it never changes the wing's trajectory or the turbulence.
    `observation_delay` d: each observation is the one measured d control steps earlier
    (the episode's first until then).

    ## Rewards
    Computed in one place (:func:`nes_env.tasks.reward.reward_terms`), each term in `info`:
    `reward_pitch = −pitch_weight (θ/pitch_limit)²`, `reward_plunge = −plunge_weight
    (h/plunge_limit)²` (state at the end of the control interval; each within [−weight, 0]
    while the wing is within its limits), `reward_change = −change_weight Σ (Δcommand/2)²`,
    `reward_work = −work_weight × actuator_work_injected` (default weight 0), and on
    termination `reward_terminal = −failure_cost · (horizon − steps taken)`: the rest of the
    episode is charged at the failure cost, by default the largest motion cost
    pitch_weight + plunge_weight, so ending early never pays. The horizon is a parameter of
    the task, `horizon_steps` (default: the registered time limit, 1000 steps); a
    `TimeLimit` only truncates.

    `info` also holds the device — `nes_stiffness` [N/m³], `nes_damping` [N s/m],
    `actuator_work` (net work of this step's changes, > 0 injected), `actuator_work_injected`,
    `actuator_work_absorbed`, `energy_store` [J/m] — and the energy flows — `energy_wing`,
    `energy_nes` [J/m], `power_nes` (wing → NES) [W/m], `aero_work`,
    `structural_dissipation`, `nes_dissipation` [J/m] over the step, `gust_velocity` [m/s]
    — with `time` [s], `speed`, `flutter_speed` [m/s] and `terminated_by`. Over a step,
    Δ(energy_wing + energy_nes) = aero_work − structural_dissipation − nes_dissipation +
    actuator_work, to integration accuracy.

    ## Starting State
    `reset` draws (from `self.np_random` only) the speed U ~ U(speed_range), the gust peak
    U_ds ~ U(gust_amplitude_range) and gradient H ~ U(gust_length_range); the wing starts at
    rest and flies through the 1-cosine gust w = (U_ds/2)(1 − cos(π U t / H)), 0 ≤ U t ≤ 2H,
    with the NES at its initial settings; the episode starts when the gust has passed. The
    device's store starts empty. `reset_mode="random_state"` instead draws
    h0 ~ U(±initial_plunge_range), θ0 ~ U(±initial_pitch_range), the rest at rest.
    `options` may fix `speed` [1, 100] m/s, `gust_amplitude` [−20, 20] m/s, `gust_length`
    [0.05, 50] m, `nes_mass_ratio`, `nes_location` for the episode. With
    `wing_uncertainty` u > 0, each of the wing's m1, I_e, k_h0, k_h1, k_h2, k_θ0, k_θ1, k_θ2,
    C_h, C_θ, c_s is then multiplied by its own factor ~ U(1 − u, 1 + u) (after the other
    draws, which are therefore unchanged); the drawn values are in the reset info
    (`wing_k_h0`, ...), while `flutter_speed` and the observed U/U_f stay the nominal
    wing's (what the controller knows). During the episode (not
    during the reset gust) the wing flies through `turbulence` ("dryden" or "von_karman",
    σ_w = `turbulence_intensity`, L = `turbulence_scale`; None by default) and any
    `gust_schedule` of 1-cosine gusts [(start s, U_ds m/s, H m), ...]; the turbulence is
    drawn from `self.np_random` after the reset draws.

    ## Episode End
    Terminated when |h| > plunge_limit (0.2 m), |θ| > pitch_limit (1 rad), |y2| > nes_stroke
    (0.25 m) (`terminated_by="structural_limit"`) or the state becomes non-finite
    (`"diverged"`, e.g. the supercritical wing escaping its potential well); the state
    returned is the last valid one, never NaN. Stepping a terminated episode raises
    `RuntimeError` until `reset`. Truncation only by the registered `max_episode_steps`
    (1000 steps = 10 s).

    ## Arguments
    `gym.make("nes_env/AirfoilNES-v1", **kwargs)` (after `import nes_env`, or with the id
    `"nes_env:nes_env/AirfoilNES-v1"`). A value outside its range raises `ValueError` naming
    it; `render_mode`: None, "rgb_array", or "human" (a pygame window in real time, the
    `render` extra). The terminal cost counts to `horizon_steps` (default 1000, the registered
    time limit), in the single env, the vector env and Gymnasium's sync vector env alike:
    with `gym.make(..., max_episode_steps=T)` for a task of T steps, pass `horizon_steps=T`
    too (an env cannot see the `TimeLimit` around it). Every keyword, generated from
    :class:`~nes_env.tasks.config.EnvConfig`:

    ## Version History
    * nes-env 0.2.0 (both versions): the terminal cost counts to `horizon_steps` (default
      1000, the registered limit), no longer to a custom `max_episode_steps` the env found
      by walking the call stack; the registered numbers are unchanged.
    * v1: the device is self-powered (`actuation="self-powered"`, η = 0.8, store of
      0.5 J/m, observed) and responds with τ = 1/190 s; actuator work and energy flows in
      `info`; a `reward_work` term (weight 0).
    * v0: every change instantaneous and its work free (`actuation="ideal"`,
      `actuator_time_constant=0`); reproduces its original numbers.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 100}

    def __init__(self, *, render_mode: str | None = None, **keywords: Any):
        # the signature (every EnvConfig field with its default) is generated below
        known = _KEYWORDS
        unknown = sorted(set(keywords) - known)
        if "autoreset_mode" in unknown:  # given to make_vec(..., vectorization_mode="sync")
            raise ParameterError("autoreset_mode", keywords["autoreset_mode"], "a keyword of "
                                 "the native vector env only: for Gymnasium's sync or async "
                                 "vector env pass vector_kwargs={'autoreset_mode': ...}")
        if unknown:  # one line naming it, as for every bad value (not a TypeError)
            name = unknown[0]
            raise ParameterError(name, keywords[name], "a keyword of AirfoilNES: "
                                 + ", ".join(sorted([*known, "render_mode"])))
        utils.EzPickle.__init__(self, render_mode=render_mode, **keywords)
        self.config = EnvConfig(**keywords)
        check_tunable_start(self.config)
        self.tunable = self.config.tunable
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.config.control_dt)}
        self.action_space, self.observation_space = semi_active_spaces(self.config)
        self._const = self.config.const_array()
        self._no_gust = np.empty(0)
        # one packed workspace (tasks.step.WORKSPACE), then the sensors' constants and state
        self._ws = np.zeros(WORKSPACE.size + SensorModel.packed_size(self.config))
        self._sensors = SensorModel(self.config, within=self._ws[WORKSPACE.size:])
        self._sensing = bool(self._sensors)
        self._bind_views()
        self._shape = self.action_space.shape
        self._obs_shape = self.observation_space.shape
        self._control_dt = self.config.control_dt
        self._started = False
        self._terminated = False
        self._window = human_window(self, f"nes-env: AirfoilNES ({self.config.actuation})")

    def _bind_views(self) -> None:
        self._y = self._ws[WORKSPACE.slice("state")]
        self._p = self._ws[WORKSPACE.slice("params")]
        self._info = self._ws[WORKSPACE.slice("info")]
        self._sensors.bind(self._ws[WORKSPACE.size:])

    # -- Gymnasium API -----------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._start = sample_episode(self.config, self.np_random, options)
        start_workspace(self.config, self._start, self._ws[:WORKSPACE.size])  # not the sensors
        self._steps = 0
        self._started, self._terminated = True, False
        self._disturbance = Disturbance(self.config, self._start.speed, self.np_random)
        self._windy = bool(self._disturbance)
        self._info_template = {**dict.fromkeys(INFO.names), "time": 0.0,
                               "speed": self._start.speed,
                               "flutter_speed": self._start.flutter_speed, "terminated_by": ""}
        obs = np.empty(self._obs_shape, dtype=np.float32)
        env_start(self._ws, self._disturbance.value(0), self._const, obs)
        if self._sensing:
            self._sensors.start(0, obs, self.np_random)
        if self._window is not None:
            self.render()
        return obs, {**self._start.info(), **self._step_info(0)}

    def step(self, action):
        if self._terminated or not self._started:
            raise RuntimeError("call reset() before step()" if not self._started else
                               "the episode has terminated: call reset() before step()")
        if type(action) is not np.ndarray or action.dtype.char not in "fd" \
                or action.shape != self._shape:
            action = checked_action(action, self._shape)
        obs = np.empty(self._obs_shape, _FLOAT32)  # (positional: no keyword parsing)
        gust = self._disturbance.samples(self._steps) if self._windy else self._no_gust
        self._steps += 1
        if self._sensing:  # noise and delay in the same compiled call
            reward, status, used = env_step_sensed(self._ws, action, self._steps, self._const,
                                                   gust, obs)
            if used == NOISE_BLOCK:
                self._sensors.refill(0)
        else:
            reward, status = env_step(self._ws, action, self._steps, self._const, gust, obs)
        if status == INVALID_ACTION:
            self._steps -= 1
            checked_action(action, self._shape)  # raises, naming the action
        self._terminated = status != 0
        if self._window is not None:
            self.render()
        return obs, float(reward), self._terminated, False, self._step_info(status)

    def _step_info(self, status: int) -> dict[str, Any]:
        # a copy of the episode's template (every key in place: no resizing), the kernel's
        # values stored by one unpacking assignment
        info = self._info_template.copy()
        _WRITE_INFO(info, self._info.tolist())
        info["time"] = self._steps * self._control_dt
        info["terminated_by"] = STATUS[status]
        return info

    def render(self):
        if self.render_mode is None:
            return warn_no_render_mode()
        from .rendering import render_section

        if not self._started:
            raise RuntimeError("call reset() before render()")
        system = self.config.system(self._start.nes_mass_ratio, self._start.nes_location)
        caption = (f"U = {self._start.speed:.2f} m/s  U/U_f = "
                   f"{self._start.speed / self._start.flutter_speed:.3f}  "
                   f"t = {self._steps * self.config.control_dt:.2f} s")
        return show_frame(self, render_section(system, self._y, caption))

    def close(self):
        if self._window is not None:
            self._window.close()

    # -- accessors ---------------------------------------------------------------------
    @property
    def episode_start(self):
        """The :class:`~nes_env.tasks.episode.EpisodeStart` of the current episode."""
        if not self._started:
            raise RuntimeError("call reset() first")
        return self._start

    @property
    def episode_system(self):
        """The :class:`~nes_env.params.System` flown in the current episode."""
        start = self.episode_start
        return self.config.system(start.nes_mass_ratio, start.nes_location)

    @property
    def state(self) -> np.ndarray:
        """Physical state (h [m], θ [rad], y2 [m], ḣ, θ̇, ẏ2) — a copy."""
        if not self._started:
            raise RuntimeError("call reset() first")
        return self._y.copy()


_KEYWORDS = frozenset(f.name for f in fields(EnvConfig))
AirfoilNESEnv.__init__.__signature__ = inspect.Signature([
    inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD), *task_parameters(),
    inspect.Parameter("render_mode", inspect.Parameter.KEYWORD_ONLY, default=None,
                      annotation="str | None")])
AirfoilNESEnv.__doc__ = with_keyword_table(AirfoilNESEnv.__doc__)
