"""One episode's data, in physical units, ready to be written as a rerun recording.

What a recording holds of a step is what the env computed: the step's info values (the
blocks of :data:`nes_env.tasks.step.INFO`: reward terms, device, energy flows, flight),
written as they are, never recomputed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..dynamics import energies, nes_power
from ..params import P, System
from ..tasks.step import INFO

__all__ = ["EpisodeData", "episode_from_rollout", "episode_from_trajectory"]


@dataclass
class EpisodeData:
    """Time series of one episode (row 0 = the episode's first state).

    time [s] (n,); states (n, 6) = h [m], θ [rad], y2 [m] and rates; info: {name: (n,)}
    for any of the INFO names (row 0: the start, reward terms zero); actions (n − 1, k) or
    None; events: (step, level, text); meta: episode, seed, speed, ... (static values).
    """

    recording_id: str
    system: System
    time: np.ndarray
    states: np.ndarray
    info: dict[str, np.ndarray]
    speed: float
    actions: np.ndarray | None = None
    events: list[tuple[int, str, str]] = field(default_factory=list)
    meta: dict = field(default_factory=dict)

    @property
    def length(self) -> int:
        """Number of control steps."""
        return len(self.time) - 1

    @property
    def reward(self) -> np.ndarray:
        """The reward of each row (row 0 zero): the sum of the recorded reward terms."""
        terms = [v for k, v in self.info.items() if k.startswith("reward_")]
        return np.sum(terms, axis=0) if terms else np.zeros(len(self.time))

    @property
    def total_return(self) -> float:
        return float(np.cumsum(self.reward)[-1])


def info_columns(rows: np.ndarray) -> dict[str, np.ndarray]:
    """{name: column} of info rows (n, INFO.size)."""
    rows = np.asarray(rows, dtype=np.float64)
    return {name: rows[:, INFO.slice(name).start].copy() for name in INFO.names}


def episode_from_trajectory(system: System, trajectory, recording_id: str = "simulate",
                            meta: dict | None = None) -> EpisodeData:
    """EpisodeData of a simulated response (``nes-env simulate --record``): no reward, no
    device; the energies and the power into the NES of each recorded state."""
    states = trajectory.states
    p = system.pack(trajectory.speed)
    n = len(states)
    e, pw = energies(states, p), nes_power(states, p)
    info = {"energy_wing": e[:, 0], "energy_nes": e[:, 1], "power_nes": pw,
            "gust_velocity": np.zeros(n)}
    if system.nes.active:
        info.update(nes_stiffness=np.full(n, p[P["k_n2"]]), nes_damping=np.full(n, p[P["C_y2"]]))
    events = [(0, "INFO", f"start: U = {trajectory.speed:g} m/s")]
    if trajectory.diverged:
        events.append((n - 1, "ERROR", f"diverged at t = {trajectory.t_end:.4f} s"))
    return EpisodeData(
        recording_id=recording_id, system=system, time=trajectory.t, states=states, info=info,
        speed=trajectory.speed, events=events,
        meta={"episode": 0, "speed": trajectory.speed,
              "termination": "diverged" if trajectory.diverged else "", **(meta or {})})


def episode_events(start, n: int, reason: str, truncated: bool) -> list[tuple[int, str, str]]:
    """The events of an env episode: the reset gust, and how the episode ended."""
    events = [(0, "INFO", f"gust passed: U_ds = {start.gust_amplitude:.3f} m/s, "
                          f"H = {start.gust_length:.3f} m, {start.gust_duration:.3f} s"
                          + (" (the gust broke the wing)" if start.gust_diverged else ""))]
    if reason:
        events.append((n - 1, "ERROR" if reason == "diverged" else "WARN",
                       f"terminated: {reason}"))
    elif truncated:
        events.append((n - 1, "INFO", "truncated: time limit"))
    return events


def episode_meta(start, reason: str, meta: dict) -> dict:
    return {**meta, "speed": start.speed, "flutter_speed": start.flutter_speed,
            "gust_amplitude": start.gust_amplitude, "gust_length": start.gust_length,
            "nes_mass_ratio": start.nes_mass_ratio, "nes_location": start.nes_location,
            **{f"wing_{k}": v for k, v in (start.wing or {}).items()},
            "termination": reason}


def episode_from_steps(recording_id: str, system: System, start, control_dt: float,
                       states, info_rows, actions, reason: str, truncated: bool,
                       meta: dict) -> EpisodeData:
    """EpisodeData of an env episode from its per-step states (n, 6), info rows
    (n, INFO.size) and actions (n − 1, k) or None."""
    states = np.asarray(states, dtype=np.float64)
    n = len(states)
    return EpisodeData(
        recording_id=recording_id, system=system, time=np.arange(n) * control_dt,
        states=states, info=info_columns(info_rows), speed=start.speed,
        actions=None if actions is None or n < 2
        else np.asarray(actions, dtype=np.float64).reshape(n - 1, -1),
        events=episode_events(start, n, reason, truncated),
        meta=episode_meta(start, reason, meta))


def task_settings(config) -> dict:
    """What of a task's configuration a recording shows beside its episode: the wing
    preset, the device and the disturbance (turbulence only where there is some)."""
    out = {"wing": config.wing, "actuation": config.actuation}
    if config.actuation == "self-powered":
        out.update(storage_efficiency=config.storage_efficiency,
                   storage_capacity=config.storage_capacity)
    out["actuator_time_constant"] = config.actuator_time_constant
    if config.turbulence:
        out.update(turbulence=config.turbulence,
                   turbulence_intensity=config.turbulence_intensity,
                   turbulence_scale=config.turbulence_scale)
    if config.sensor_noise:
        out["sensor_noise"] = config.sensor_noise
    return out


def episode_from_rollout(rollout, recording_id: str, meta: dict | None = None) -> EpisodeData:
    """EpisodeData of an evaluation rollout (``python -m baselines evaluate --record``)."""
    from ..tasks.step import termination_reason

    sc = rollout.scenario
    reason = termination_reason(rollout.status)
    meta = {"scenario": sc.name, "seed": sc.seed, **task_settings(rollout.config),
            **(meta or {})}
    return episode_from_steps(recording_id, rollout.system, rollout.start, rollout.control_dt,
                              rollout.states, rollout.infos, rollout.actions, reason, False,
                              meta)
