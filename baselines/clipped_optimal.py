"""Clipped-optimal control of the NES from what the wing measures (Dyke, Spencer, Sain &
Carlson 1996): the classical semi-active benchmark from measured outputs.

The law has three parts, each the textbook one:

1. **A linear model at the flight speed** (:func:`linear_model`): the motion linearised
   about rest (:func:`nes_env.dynamics.linear_matrices`, aerodynamics included) with the
   NES's own spring and damper taken out, so that the device's force on the sink, u (as the
   spring force on the sink mass: ``-k_n2 y2³ - C_y2 ẏ2`` [N/m]), is the model's input;
   the gust enters as the plunge rate does (α = θ + (ḣ + w_g)/U + …). Discretised over a
   control step (zero-order hold).
2. **An LQR for the desired force** (``control.dlqr``): the task's reward weights on
   (h/L_h)² and (θ/L_θ)², ``rate_weight`` times them on (ḣ/(L_h ω_r))² and
   (θ̇/(L_θ ω_r))², and ``force_weight`` on (u/F_ref)², F_ref the largest force the device
   makes at full stroke (k_max L_y³ + c_max L_y ω_r). The desired force is u_d = −K x̂.
3. **Clipping to what the device can do.** At the sink's present y2 and ẏ2 (its transducer
   measures them) the device can make the forces ``-k y2³ - c ẏ2`` with (k, c) inside its
   ranges: an interval. u_d is clipped into it and the settings chosen that give it, as
   near the present settings as can be (damping first, then stiffness). So the law
   commands settings, as every policy does, through the same self-powered store and
   actuator.

The state is measured (``observation="state"``: the full-state reference law) or estimated
(``observation="sensors"``: the two edge accelerometers and the NES transducer) by a
steady-state Kalman filter (``control.dlqe``) of the same model: the accelerometers' rows
are ḧ + x θ̈ at each station (x the station aft of the elastic axis), the task's sensor
noise (at least ``min_noise``) is the measurement noise, and gusts of ``gust_sigma`` [m/s]
the process noise. Gains are scheduled over speed: computed on ``speeds`` and the nearest
used, the speed read from the observed U/U_f. The filter's state is one per row of the
batch it is called on; :meth:`ClippedOptimal.reset` forgets it (the evaluation resets it
before each batch of episodes).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from nes_env.envs import SEMI_ACTIVE_ID, semi_active_kwargs
from nes_env.params import ParameterError, check_value
from nes_env.tasks.config import EnvConfig
from nes_env.tasks.episode import bare_flutter_speed
from nes_env.tasks.observation import observation_layout

from .mpc import mpc_placement

__all__ = ["FORCE_WEIGHT", "STROKE_WEIGHT", "ClippedOptimal", "linear_model",
           "sensor_model"]

STROKE_WEIGHT = 1e-3  # on (y2/L_y)² and (ẏ2/(L_y ω_r))², against the pitch weight's 1
MODEL_NOISE = 1e-4    # process noise on each state per step, as a fraction of its limit
# The LQR's weight on (u/F_ref)²: the best mean return on the train suite of a half-decade
# grid, full state and sensors together (scripts/tune_clipped_optimal.py). A weight of 1
# asks for forces the NES cannot make at small strokes and chatters between its limits.
FORCE_WEIGHT = 1e7
SPEEDS = tuple(np.round(np.arange(15.0, 23.01, 0.25), 2))  # m/s: the gains' schedule


def linear_model(config: EnvConfig, speed: float) -> tuple[np.ndarray, np.ndarray,
                                                           np.ndarray]:
    """(A, B, G) of ẋ = A x + B u + G w_g at ``speed`` [m/s]: x = (h, θ, y2, ḣ, θ̇, ẏ2)
    [m, rad, m, m/s, rad/s, m/s], u the device's force on the sink [N/m] (the NES's spring
    and damper taken out of the model), w_g the gust velocity [m/s]."""
    from nes_env.dynamics import linear_matrices

    system = config.system()
    bare = replace(system, nes=replace(system.nes, k_n2=0.0, C_y2=0.0, k_n0=0.0))
    M, C, K = linear_matrices(bare, speed)
    Minv = np.linalg.inv(M)
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3:, :3] = -Minv @ K
    A[3:, 3:] = -Minv @ C
    B = np.zeros((6, 1))
    B[3:, 0] = Minv[:, 2]  # the force acts in the sink's equation
    aero_plunge_rate = C[:, 0] - np.array([bare.wing.C_h, 0.0, 0.0])
    G = np.zeros((6, 1))
    G[3:, 0] = -Minv @ aero_plunge_rate  # w_g enters as ḣ does
    return A, B, G


def sensor_model(config: EnvConfig, A: np.ndarray, B: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(C, D) of the scaled measurements z = C x + D u of ``observation="sensors"``: the
    front and back accelerations / A_ref (ḧ + x θ̈, positive down) and y2 / L_y,
    ẏ2 / (L_y ω_r)."""
    const = config.const_array()
    from nes_env.tasks.config import CONST

    at = CONST.at
    stations = np.array([[1.0, const[at.station_front], 0.0],
                         [1.0, const[at.station_back], 0.0]]) / const[at.acceleration_reference]
    C = np.zeros((4, 6))
    D = np.zeros((4, 1))
    C[:2] = stations @ A[3:]
    D[:2] = stations @ B[3:]
    C[2, 2] = 1.0 / config.nes_stroke
    C[3, 5] = 1.0 / (config.nes_stroke * config.rate_reference)
    return C, D


def _discrete(A, B, G, dt):
    """Zero-order-hold discretisation of (A, [B G]) over ``dt``."""
    from scipy.linalg import expm

    n, m = A.shape[0], B.shape[1] + G.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n] = A
    big[:n, n:] = np.hstack([B, G])
    E = expm(big * dt)
    Ad, BG = E[:n, :n], E[:n, n:]
    return Ad, BG[:, :B.shape[1]], BG[:, B.shape[1]:]


class _LazyGains:
    """The gains of each scheduled speed, designed the first time that speed is flown (a
    suite meets a few of the grid's speeds; the design of all of them would dominate)."""

    def __init__(self, design, speeds):
        self._design, self._speeds, self._done = design, speeds, {}

    def __getitem__(self, j: int) -> dict:
        if j not in self._done:
            self._done[j] = self._design(float(self._speeds[j]))
        return self._done[j]


class ClippedOptimal:
    """Clipped-optimal control (module doc) as a batch policy ``obs (N, n_obs) → actions
    (N, 2)`` of the semi-active task with ``env_kwargs`` (default: the best passive
    placement, full state; ``{"observation": "sensors", ...}`` for the sensor law)."""

    stateful = True  # its filters: reset() before a batch of episodes

    def __init__(self, env_kwargs: dict | None = None, *, env_id: str = SEMI_ACTIVE_ID,
                 force_weight: float = FORCE_WEIGHT, rate_weight: float = 0.01,
                 gust_sigma: float = 0.5, min_noise: float = 1e-3,
                 speeds=SPEEDS, name: str | None = None):
        self.env_id = env_id
        self.env_kwargs = dict(mpc_placement() if env_kwargs is None else env_kwargs)
        c = self.config = EnvConfig.from_kwargs(**semi_active_kwargs(env_id,
                                                                     **self.env_kwargs))
        if c.tunable != ("stiffness", "damping") or not c.observe_nes:
            raise ParameterError("env_kwargs", self.env_kwargs, "both settings tunable and "
                                 "the NES observed (tunable, observe_nes)")
        self.force_weight = check_value("force_weight", force_weight, low=1e-9, high=1e9)
        self.rate_weight = check_value("rate_weight", rate_weight, low=0.0, high=1e6)
        self.gust_sigma = check_value("gust_sigma", gust_sigma, low=1e-6, high=100.0,
                                      unit="m/s")
        self.min_noise = check_value("min_noise", min_noise, low=1e-9, high=1.0)
        self.speeds = np.asarray(speeds, dtype=float)
        if self.speeds.ndim != 1 or not len(self.speeds) or np.any(self.speeds <= 0):
            raise ParameterError("speeds", speeds, "a list of speeds > 0 m/s")
        self.sensors = c.observation == "sensors"
        names = [e.name for e in observation_layout(c)]
        self._col = {k: names.index(k) for k in names}
        if self.sensors:  # the measured outputs the filter reads, in its model's order
            self._sensor_cols = [self._col[k] for k in ("acceleration_front",
                                                        "acceleration_back", "y2", "y2_dot")]
        self.flutter = bare_flutter_speed(c)
        self.k_range, self.c_range = c.stiffness_range, c.damping_range
        self._log_k_range = np.log10(self.k_range)
        self._scale = {"h": c.plunge_limit, "theta": c.pitch_limit,  # observation units
                       "h_dot": c.plunge_limit * c.rate_reference,
                       "theta_dot": c.pitch_limit * c.rate_reference, "y2": c.nes_stroke,
                       "y2_dot": c.nes_stroke * c.rate_reference}
        if not self.sensors:  # the state (h, θ, y2, ḣ, θ̇, ẏ2) read from the observation
            state = ("h", "theta", "y2", "h_dot", "theta_dot", "y2_dot")
            self._state_cols = [self._col[k] for k in state]
            self._state_scales = np.array([self._scale[k] for k in state])
        self.f_ref = self.k_range[1] * c.nes_stroke ** 3 + self.c_range[1] * c.nes_stroke \
            * c.rate_reference
        self._gains = _LazyGains(self._design, self.speeds)  # each designed when first used
        self.__name__ = name or ("clipped-optimal-sensors" if self.sensors
                                 else "clipped-optimal")
        self.reset()

    def _design(self, speed: float) -> dict:
        import control

        c = self.config
        A, B, G = linear_model(c, speed)
        Ad, Bd, Gd = _discrete(A, B, G, c.control_dt)
        h2, t2 = 1.0 / c.plunge_limit ** 2, 1.0 / c.pitch_limit ** 2
        r2 = 1.0 / c.rate_reference ** 2
        # a little weight on the sink's stroke: without a linear spring its rigid mode sits
        # on the unit circle, and the Riccati equation needs it seen
        y2 = STROKE_WEIGHT / c.nes_stroke ** 2
        Q = np.diag([c.plunge_weight * h2, c.pitch_weight * t2, y2,
                     self.rate_weight * c.plunge_weight * h2 * r2,
                     self.rate_weight * c.pitch_weight * t2 * r2, y2 * r2])
        R = np.array([[self.force_weight / self.f_ref ** 2]])
        K, _, _ = control.dlqr(Ad, Bd, Q, R)
        out = {"Ad": Ad, "Bd": Bd, "K": np.asarray(K)}
        if self.sensors:
            Cm, Dm = sensor_model(c, A, B)
            noise = max(c.sensor_noise, self.min_noise)
            # the gust, and a little noise on every state (the model's own error, and what
            # keeps the sink's rigid mode, on the unit circle, seen by the Riccati equation)
            Gn = np.hstack([Gd, np.diag(MODEL_NOISE * np.array([c.plunge_limit,
                                                                 c.pitch_limit,
                                                                 c.nes_stroke] * 2))])
            QN = np.diag([self.gust_sigma ** 2] + [1.0] * 6)
            L, _, _ = control.dlqe(Ad, Gn, Cm, QN, noise ** 2 * np.eye(Cm.shape[0]))
            out.update(C=Cm, D=Dm, L=np.asarray(L))
        return out

    def reset(self) -> None:
        """Forget the filters' states (a new batch of episodes)."""
        self._x: np.ndarray | None = None      # a priori estimates at the measurement time
        self._forces: np.ndarray | None = None  # forces commanded since then (delay)
        self._ratios: np.ndarray | None = None  # the U/U_f the speed groups were found for

    def _measured(self, obs: np.ndarray, name: str) -> np.ndarray:
        return obs[:, self._col[name]] * self._scale[name]

    def _settings(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The device's present (k_n2, C_y2) from its normalised settings in the observation."""
        s_k = obs[:, self._col["stiffness_setting"]]
        s_c = obs[:, self._col["damping_setting"]]
        lk = self._log_k_range
        k = 10.0 ** (lk[0] + 0.5 * (s_k + 1.0) * (lk[1] - lk[0]))
        c = self.c_range[0] + 0.5 * (s_c + 1.0) * (self.c_range[1] - self.c_range[0])
        return k, c

    def _groups(self, ratio: np.ndarray) -> list:
        """The rows of each scheduled speed flown now (the observed U/U_f ``ratio``), with
        its gains: found again only when the ratios change (a new batch, sensor noise)."""
        if self._ratios is None or not np.array_equal(ratio, self._ratios):
            which = np.abs(self.speeds[None, :] - (ratio * self.flutter)[:, None]).argmin(
                axis=1)
            self._row_groups = [(np.nonzero(which == j)[0], self._gains[j])
                                for j in np.unique(which)]
            self._ratios = ratio.copy()
        return self._row_groups

    def _estimate(self, obs: np.ndarray, groups: list, u_now: np.ndarray) -> np.ndarray:
        """The state now: measured, or the filter's update at the measurement's time carried
        forward over the observation delay with the forces commanded since."""
        n, delay = obs.shape[0], self.config.observation_delay
        if not self.sensors:
            return obs[:, self._state_cols] * self._state_scales
        if self._x is None or self._x.shape[0] != n:
            self._x = np.zeros((n, 6))
            self._forces = np.zeros((n, delay))
        z = obs[:, self._sensor_cols]
        x = np.zeros((n, 6))
        for rows, g in groups:
            innov = z[rows] - self._x[rows] @ g["C"].T - u_now[rows, None] @ g["D"].T
            x[rows] = self._x[rows] + innov @ g["L"].T
        self._updated = x.copy()  # at the measurement's time: the next prior grows from it
        for t in range(delay):
            for rows, g in groups:
                x[rows] = x[rows] @ g["Ad"].T + self._forces[rows, t, None] @ g["Bd"].T
        return x

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        from nes_env.tasks.device import settings_of

        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        y2, y2_dot = self._measured(obs, "y2"), self._measured(obs, "y2_dot")
        k_now, c_now = self._settings(obs)
        u_meas = -k_now * y2 ** 3 - c_now * y2_dot  # the force as the measurement saw it
        groups = self._groups(obs[:, self._col["speed_ratio"]])
        x = self._estimate(obs, groups, u_meas)
        u_d = np.zeros(obs.shape[0])
        for rows, g in groups:
            u_d[rows] = -(x[rows] @ g["K"].T)[:, 0]
        if self.sensors and self.config.observation_delay:  # the sink as it is now
            y2, y2_dot = x[:, 2], x[:, 5]
        k_cmd, c_cmd = self._clip(u_d, y2, y2_dot, k_now, c_now)
        if self.sensors:  # the prior of the next measurement, from the force made then
            u_made = -k_cmd * y2 ** 3 - c_cmd * y2_dot
            if self._forces.shape[1]:
                first = self._forces[:, 0].copy()
                self._forces = np.column_stack([self._forces[:, 1:], u_made])
                u_made = first
            for rows, g in groups:
                self._x[rows] = self._updated[rows] @ g["Ad"].T + u_made[rows, None] @ g["Bd"].T
        s_k, s_c = settings_of(self.config, k_cmd, c_cmd)
        return np.column_stack([s_k, s_c]).astype(np.float32)

    def _clip(self, u_d, y2, y2_dot, k_now, c_now):
        """The settings nearest the present ones whose force −k y2³ − c ẏ2 is u_d clipped to
        what the device can make now."""
        (k_lo, k_hi), (c_lo, c_hi) = self.k_range, self.c_range
        y3 = y2 ** 3
        corners = np.stack([-k * y3 - c * y2_dot for k in (k_lo, k_hi) for c in (c_lo, c_hi)])
        u = np.clip(u_d, corners.min(axis=0), corners.max(axis=0))
        with np.errstate(divide="ignore", invalid="ignore"):
            c = np.where(np.abs(y2_dot) > 1e-12, (-u - k_now * y3) / y2_dot, c_now)
        c = np.clip(c, c_lo, c_hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.where(np.abs(y3) > 1e-18, (-u - c * y2_dot) / y3, k_now)
        return np.clip(k, k_lo, k_hi), c
