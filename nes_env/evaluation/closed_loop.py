"""The bifurcation diagram of the closed loop: the wing with a controller in it.

Two kinds of branch, flown through the semi-active task's compiled control step
(:class:`nes_env.tasks.batch.TaskBatch`, calm air) with the policy evaluated once per
control step on the whole batch's observations:

- ``"start"``: every speed from rest with θ = θ0, for each initial amplitude θ0 — all
  speeds in one batch. A small θ0 that does not decay is flutter; a large θ0 that stays
  on a sustained oscillation where the small one decays is the bistable band (a large gust
  leaves the wing on its LCO there).
- ``"up"`` / ``"down"``: the sweeps of the passive diagram (:mod:`nes_env.analysis.
  bifurcation`): one chain per direction and θ0, starting at rest with θ = θ0 at its first
  speed, each further speed from the previous speed's final state — the wing's, and the
  device's settings and store — which is what reveals hysteresis.

A passive NES is flown in the same task with its settings held exactly (nothing tunable: no
change, no work); a classical law or a trained agent acts as in its evaluation (its env id
and keywords, its observation normalisation).

At each speed the response settles for ``settle`` seconds, then ``window`` seconds are
measured at the control steps: amplitudes and RMS of h, θ, y2 and the passive diagram's
class; ``diverged`` here means a structural limit of the task was reached (|θ| >
pitch_limit, ...: the task's failure), after which a chain restarts from θ0 with the device
as at the start. A decayed chain is re-seeded with θ = ``reseed`` at the next speed (the
device keeps its state). Over the window the device's injected and absorbed work is
counted per oscillation cycle (θ's upward zero crossings).

:func:`summarize` answers an aeroelastician's questions of a diagram: where flutter starts
with the controller in the loop (the lowest speed at which a small disturbance does not
decay, and the speed from which it never decays again), from where a large disturbance is
no longer recovered, how wide the bistable band below the onset is (where some branch — a
large start, or the down sweep from the flutter branch — stays on a sustained oscillation:
a large gust leaves the wing on its LCO there), and what the oscillations cost the device
per cycle.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np
from gymnasium.utils import seeding

from nes_env.analysis.bifurcation import SweepPoint, classify_window, sweep_chains
from nes_env.analysis.figures import BifurcationDiagram
from nes_env.envs import SEMI_ACTIVE_ID, semi_active_kwargs
from nes_env.envs.policy import act as policy_act
from nes_env.envs.policy import as_policy
from nes_env.params import ParameterError
from nes_env.sb3.acting import one_torch_thread
from nes_env.tasks.batch import TaskBatch
from nes_env.tasks.config import EnvConfig
from nes_env.tasks.episode import FlightCondition, start_episode, start_workspace

__all__ = ["ClosedLoopDiagram", "ClosedLoopPoint", "closed_loop_sweep", "summarize"]

@dataclass
class ClosedLoopPoint(SweepPoint):
    """A diagram point with what the device did over the window."""

    cycles: int = 0                              # θ's upward zero crossings in the window
    injected_per_cycle: float | None = None      # J/m, by the device into the structure
    absorbed_per_cycle: float | None = None      # J/m, by the device from the structure


@dataclass
class ClosedLoopDiagram:
    policy: str
    points: list[ClosedLoopPoint]
    settle: float
    window: float
    env_id: str
    env_kwargs: dict

    def plot(self):
        """The diagram as a Figure (:class:`~nes_env.analysis.figures.BifurcationDiagram`)."""
        return self._drawing().plot()

    def save(self, path, *, overwrite: bool = False):
        """Draw the diagram to ``path`` (written atomically)."""
        return self._drawing().save(path, overwrite=overwrite)

    def _drawing(self) -> BifurcationDiagram:
        return BifurcationDiagram(self.points, title=f"closed loop: {self.policy}",
                                  with_nes=True)

    def as_dict(self) -> dict:
        return {"policy": self.policy, "settle": self.settle, "window": self.window,
                "env_id": self.env_id, "env_kwargs": self.env_kwargs,
                "summary": summarize(self.points),
                "points": [asdict(p) for p in self.points]}


def _task(policy, env_kwargs: dict | None):
    """(name, EnvConfig, batch action function, physical NES or None, env id, keywords)."""
    resolved = as_policy(policy)
    if resolved.kind == "design":
        raise ParameterError("policy", resolved.name, "a passive NES, a semi-active law or a "
                             "semi-active agent (a design policy chooses one passive NES per "
                             "flight condition: evaluate the NES it picks)")
    if resolved.kind == "passive":
        nes = resolved.policy
        kwargs = {"nes_mass_ratio": nes.mass_ratio, "nes_location": nes.location,
                  **(env_kwargs or {})}
        env_id = SEMI_ACTIVE_ID
        config = replace(EnvConfig.from_kwargs(**semi_active_kwargs(env_id, **kwargs)),
                         tunable=())
        return resolved.name, config, None, nes, env_id, kwargs
    kwargs = resolved.task_keywords(env_kwargs)
    env_id = resolved.env_id
    config = EnvConfig.from_kwargs(**semi_active_kwargs(env_id, **kwargs))
    return resolved.name, config, resolved.policy, None, env_id, kwargs


class _Loop:
    """Rows of the semi-active task flown with the policy in the loop, calm air (the
    task's batch engine, :class:`~nes_env.tasks.batch.TaskBatch`)."""

    def __init__(self, config: EnvConfig, act, nes, n: int, speed0: float):
        self.config, self.act, self.n = config, act, n
        if getattr(act, "stateful", False):  # a planner, a filter: these rows start afresh
            act.reset()
        self.k = len(config.tunable)
        self.batch = TaskBatch(config, n)
        self.rng = seeding.np_random(0)[0]  # the sensors' noise, if the task has any
        condition = FlightCondition(
            speed=speed0, gust_amplitude=0.0, gust_length=1.0,
            nes_mass_ratio=nes.mass_ratio if nes else config.nes_mass_ratio,
            nes_location=nes.location if nes else config.nes_location, unit_start=(0.0, 0.0))
        self.start = start_episode(config, condition, nes=nes)
        self.flutter = self.start.flutter_speed
        self.no_action = np.zeros((n, 0))

    def restart(self, i: int, theta: float, device_too: bool) -> None:
        """Row ``i`` at rest but θ = ``theta``; the device at its start too, or as it is."""
        if device_too:
            start_workspace(self.config, self.start, self.batch.WS[i])
        self.batch.states[i] = 0.0
        self.batch.states[i, 1] = theta
        self.batch.observe_start(i, 0.0, self.rng)

    def fly(self, speeds: np.ndarray, n_settle: int, n_window: int):
        """Every row at its speed for ``n_settle`` then ``n_window`` control steps: whether it
        stayed within the limits, the window's (h, θ, y2) and the device's injected and
        absorbed work over it."""
        batch, n = self.batch, self.n
        batch.set_speeds(speeds, self.flutter)
        alive = np.ones(n, dtype=bool)
        injected, absorbed = np.zeros(n), np.zeros(n)
        step_injected = batch.info_column("actuator_work_injected")
        step_absorbed = batch.info_column("actuator_work_absorbed")
        records = np.zeros((n, n_window + 1, 3))
        for t in range(n_settle + n_window):
            actions = self.no_action if self.act is None else np.asarray(
                policy_act(self.act, batch.obs, batch), dtype=np.float64).reshape(n, self.k)
            batch.step(actions, alive)
            alive &= batch.status == 0
            r = t - n_settle + 1  # the window's row this step ends on (0: its start)
            if r >= 0:
                records[:, r] = batch.states[:, :3]
            if r >= 1:
                injected += step_injected * alive
                absorbed += step_absorbed * alive
            if not alive.any():
                break
        return alive, records, injected, absorbed


def closed_loop_sweep(policy, speeds, *, amplitudes=(0.01, 0.3), directions=("up", "down"),
                      settle: float = 20.0, window: float = 10.0, reseed: float = 1e-3,
                      env_kwargs: dict | None = None) -> ClosedLoopDiagram:
    """The brute-force diagram of the wing with ``policy`` (anything the evaluation takes,
    but a design policy) in the loop, over ``speeds`` [m/s] (see the module docstring)."""
    with one_torch_thread():  # a few rows a forward pass: one thread is fastest
        return _sweep(policy, speeds, amplitudes, directions, settle, window, reseed,
                      env_kwargs)


def _sweep(policy, speeds, amplitudes, directions, settle, window, reseed, env_kwargs
           ) -> ClosedLoopDiagram:
    name, config, act, nes, env_id, kwargs = _task(policy, env_kwargs)
    speeds = np.round(np.asarray(speeds, dtype=float), 9)  # 12:22:0.1 gives 19.5, not 19.49…
    n_settle = max(1, round(settle / config.control_dt))
    n_window = max(4, round(window / config.control_dt))
    points: list[ClosedLoopPoint] = []

    # every speed from rest at each amplitude, all in one batch
    grid = [(float(u), float(a)) for a in amplitudes for u in speeds]
    loop = _Loop(config, act, nes, len(grid), float(speeds[0]))
    for i, (_, a) in enumerate(grid):
        loop.restart(i, a, True)
    result = loop.fly(np.array([u for u, _ in grid]), n_settle, n_window)
    for i, (u, a) in enumerate(grid):
        points.append(_point(u, "start", a, *(r[i] for r in result)))

    # the sweeps: each speed from the previous one's final state, wing and device
    chains, rows, theta0 = sweep_chains(speeds, amplitudes, directions)
    if not chains:
        return ClosedLoopDiagram(name, points, settle, window, env_id, kwargs)
    loop = _Loop(config, act, nes, len(chains), float(speeds[0]))
    for i, a in enumerate(theta0):
        loop.restart(i, a, True)
    swept: list[ClosedLoopPoint] = []
    for j in range(rows.shape[1]):
        result = loop.fly(rows[:, j], n_settle, n_window)
        for i, (direction, a) in enumerate(chains):
            swept.append(_point(rows[i, j], direction, a, *(r[i] for r in result)))
            if not result[0][i]:
                loop.restart(i, a, True)
            elif swept[-1].kind == "decayed":
                loop.restart(i, reseed, False)
    order = {d: k for k, d in enumerate(directions)}
    points += sorted(swept, key=lambda p: (order[p.branch], p.theta0, p.speed))
    return ClosedLoopDiagram(name, points, settle, window, env_id, kwargs)


def _point(speed, direction, theta0, alive, rec, injected, absorbed) -> ClosedLoopPoint:
    if not alive:
        return ClosedLoopPoint(float(speed), direction, False, "diverged", *([None] * 6),
                               theta0=theta0)
    kind, half, rms = classify_window(rec)
    theta = rec[:, 1]
    cycles = int(np.sum((theta[:-1] < 0.0) & (theta[1:] >= 0.0)))
    per = (lambda w: float(w / cycles)) if cycles else (lambda w: None)
    return ClosedLoopPoint(float(speed), direction, True, kind, *map(float, half),
                           *map(float, rms), theta0=theta0, cycles=cycles,
                           injected_per_cycle=per(injected), absorbed_per_cycle=per(absorbed))


def summarize(points: list[ClosedLoopPoint]) -> dict:
    """What an aeroelastician asks of a diagram (see the module docstring): ``flutter_onset``,
    the lowest speed at which a small disturbance (the smallest θ0) does not decay;
    ``stable_above``, the lowest speed from which it never decays again (they differ when
    the loop lets small oscillations grow at some speeds and not at others);
    ``large_grows_from``, the lowest speed at which the largest θ0 does not decay;
    ``bistable_from`` and ``bistable_width``, the band below the onset where some branch (a
    large start, or the down sweep from the flutter branch) does not decay; the device's
    mean injected and absorbed work per cycle over the oscillating points [J/m]."""
    small, large = min(p.theta0 for p in points), max(p.theta0 for p in points)
    branch = "start" if any(p.branch == "start" for p in points) else "up"

    def growing(theta0):
        return {p.speed: p.kind != "decayed" for p in points
                if p.branch == branch and p.theta0 == theta0}

    grows = growing(small)
    onset = min((u for u, g in grows.items() if g), default=None)
    never = None
    for u in sorted(grows, reverse=True):
        if not grows[u]:
            break
        never = u
    large_from = min((u for u, g in growing(large).items() if g), default=None)
    top = onset if onset is not None else np.inf
    below = [p.speed for p in points if p.kind != "decayed" and p.speed < top]
    low = min(below) if below else None
    moving = [p for p in points if p.kind in ("lco", "modulated") and p.cycles]

    def mean(name):
        values = [getattr(p, name) for p in moving]
        return float(np.mean(values)) if values else None

    return {"flutter_onset": onset, "stable_above": never, "large_grows_from": large_from,
            "bistable_from": low,
            "bistable_width": (round(top - low, 9) if low is not None else 0.0)
            if onset is not None else None,
            "injected_per_cycle": mean("injected_per_cycle"),
            "absorbed_per_cycle": mean("absorbed_per_cycle"),
            "oscillating_points": len(moving)}
