"""Fly a policy through the scenarios of a suite: what the evaluation protocol measures.

Passive NES run as whole batched episodes (:func:`nes_env.tasks.passive.run_passive`);
active policies run in the native vector env of the semi-active task, one scenario per
sub-env. Both use the same compiled control step, so a passive NES scores the same either
way, and both keep every step's state, info values (reward terms, device, energy flows)
and reward.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from gymnasium.utils import seeding

from nes_env.envs import SEMI_ACTIVE_ID, semi_active_kwargs
from nes_env.envs.policy import act as policy_act
from nes_env.envs.vector import AirfoilNESVectorEnv
from nes_env.params import NESParams, System
from nes_env.tasks.config import EnvConfig
from nes_env.tasks.disturbance import response_gust
from nes_env.tasks.episode import (
    EpisodeStart,
    bare_flutter_speed,
    draw_condition,
    reset_gust_samples,
    start_episode,
)
from nes_env.tasks.passive import run_passive
from nes_env.tasks.step import INFO

from .suites import Scenario

__all__ = ["Rollout", "passive_rollouts", "policy_rollouts", "scenario_batches"]


@dataclass
class Rollout:
    """A scenario's episode at control-step samples: ``states`` (n + 1, 6), ``infos``
    (n + 1, INFO.size) (row 0: the start), ``rewards`` (n,), ``actions`` (n, k) or None
    (passive), the final kernel ``status`` and the episode's start and configuration."""

    scenario: Scenario
    states: np.ndarray
    infos: np.ndarray
    rewards: np.ndarray
    actions: np.ndarray | None
    total_reward: float
    status: int
    planned_steps: int
    start: EpisodeStart
    system: System
    config: EnvConfig

    @property
    def control_dt(self) -> float:
        return self.config.control_dt

    def info(self, name: str) -> np.ndarray:
        """One info value at every control step (n + 1,)."""
        return self.infos[:, INFO.slice(name).start]

    @property
    def settings(self) -> np.ndarray:
        """(n + 1, 2): k_n2 [N/m³] and C_y2 [N s/m] at each step (zero without an NES)."""
        if self.start.nes_mass_ratio == 0.0:
            return np.zeros((len(self.states), 2))
        return np.column_stack([self.info("nes_stiffness"), self.info("nes_damping")])


def _n_steps(scenario: Scenario, cfg: EnvConfig) -> int:
    return max(1, round(scenario.duration / cfg.control_dt))


def _config(scenario: Scenario, env_kwargs: dict) -> EnvConfig:
    kwargs = {**env_kwargs, **scenario.env_kwargs()}
    try:
        return _cached_config(tuple(sorted(kwargs.items())))
    except TypeError:  # a value that cannot be hashed (a list): build it anew
        return EnvConfig.from_kwargs(**kwargs)


def _scenario_draws(cfg: EnvConfig, scenario: Scenario):
    """The env's reset of a scenario, all from the generator seeded with its seed: its
    flight condition, its reset gust (:func:`~nes_env.tasks.episode.reset_gust_samples`,
    read-only) and the generator as the in-episode disturbance then draws from it (None
    where it draws nothing: no turbulence). The condition and the gust are made once a
    configuration and scenario (every design evaluated on a suite flies the same ones)."""
    drawn, reset_gust, state = _drawn(cfg, scenario.seed,
                                      tuple(sorted(scenario.options().items())))
    if state is None:
        return drawn, reset_gust, None
    rng = np.random.Generator(np.random.PCG64(0))
    rng.bit_generator.state = state
    return drawn, reset_gust, rng


@lru_cache(maxsize=1024)
def _drawn(cfg: EnvConfig, seed: int, options: tuple):
    """:func:`_scenario_draws` made (the generator as its state; ~4 kB a scenario)."""
    rng, _ = seeding.np_random(seed)
    drawn = draw_condition(cfg, rng, dict(options))
    reset_gust = reset_gust_samples(cfg, drawn) if cfg.reset_mode == "gust" else None
    if reset_gust is not None:
        reset_gust[0].flags.writeable = False  # shared by every call
    return drawn, reset_gust, rng.bit_generator.state if cfg.turbulence is not None else None


@lru_cache(maxsize=256)
def _cached_config(items: tuple) -> EnvConfig:
    """EnvConfig of the keyword items (validated once: the search asks again and again)."""
    return EnvConfig.from_kwargs(**dict(items))


def passive_rollouts(nes: NESParams | Sequence[NESParams], scenarios: Sequence[Scenario],
                     env_kwargs: dict | None = None) -> list[Rollout]:
    """Fly every scenario with a fixed NES (one for all, or one per scenario), all
    episodes in one batched kernel call."""
    env_kwargs = dict(env_kwargs or {})
    designs = [nes] * len(scenarios) if isinstance(nes, NESParams) else list(nes)
    starts, configs, gusts, n_steps = [], [], [], []
    for sc, design in zip(scenarios, designs, strict=True):
        cfg = _config(sc, env_kwargs)
        drawn, reset_gust, rng = _scenario_draws(cfg, sc)
        cond = replace(drawn, nes_mass_ratio=design.mass_ratio, nes_location=design.location)
        starts.append(start_episode(cfg, cond, nes=design, flutter=bare_flutter_speed(cfg),
                                    reset_gust=reset_gust))
        n_steps.append(_n_steps(sc, cfg))
        gusts.append(response_gust(cfg, sc.speed, rng, n_steps[-1]))
        configs.append(cfg)
    res = run_passive(configs, starts, gusts, n_steps)
    out = []
    for i, (sc, cfg, design) in enumerate(zip(scenarios, configs, designs, strict=True)):
        t = int(res.steps[i])
        # views into this call's own result arrays (nothing else holds them): no copies
        out.append(Rollout(sc, res.states[i, :t + 1], res.infos[i, :t + 1],
                           res.rewards[i, :t], None, float(res.returns[i]),
                           int(res.status[i]), n_steps[i], starts[i],
                           System(cfg.wing_params(), design, cfg.model), cfg))
    return out


def scenario_batches(scenarios: Sequence[Scenario], env_kwargs: dict | None = None,
                     env_id: str = SEMI_ACTIVE_ID):
    """The scenarios in the semi-active task ``env_id``, reset side by side in native vector
    envs: yields (indices into ``scenarios``, the vector env after its reset, its config,
    the scenarios' control steps, the reset's (obs, info)) for each group of one wing and
    duration. Sub-env j of a group is seeded and reset with its scenario's seed and
    options (so it reproduces the single env); the terminal cost counts to the duration."""
    env_kwargs = dict(env_kwargs or {})
    groups: dict[tuple, list[int]] = {}
    for i, sc in enumerate(scenarios):
        key = (repr(sorted(sc.env_kwargs().items())), sc.duration)
        groups.setdefault(key, []).append(i)
    for idx in groups.values():
        kwargs = semi_active_kwargs(env_id, **{**env_kwargs, **scenarios[idx[0]].env_kwargs()})
        cfg = EnvConfig.from_kwargs(**kwargs)
        n_ctrl = _n_steps(scenarios[idx[0]], cfg)
        # a task of n_ctrl steps: the terminal cost counts to them (unless set)
        venv = AirfoilNESVectorEnv(num_envs=len(idx), max_episode_steps=n_ctrl, **{
            **kwargs, "horizon_steps": kwargs.get("horizon_steps") or n_ctrl})
        reset = venv.reset(seed=[scenarios[i].seed for i in idx],
                           options=[scenarios[i].options() for i in idx])
        yield idx, venv, venv.config, n_ctrl, reset


def policy_rollouts(policy: Callable[[np.ndarray], np.ndarray], scenarios: Sequence[Scenario],
                    env_kwargs: dict | None = None, env_id: str = SEMI_ACTIVE_ID
                    ) -> list[Rollout]:
    """Run an active policy in the semi-active task ``env_id`` on every scenario at once.

    The scenarios of one wing and duration run side by side in the native vector env
    (:func:`scenario_batches`: seed and reset options from each scenario; NES placement and
    every other setting from ``env_kwargs`` and the id's registered keywords), so ``policy``
    receives a batch of observations (N, n_obs) and returns actions broadcastable to (N, k).
    Each episode ends at its first termination or after its duration; sub-env i reproduces
    the single env. A model-based policy (``uses_model``) plans with the vector env's rows
    (:func:`nes_env.envs.policy.act`); a ``stateful`` one (a planner, a filter) is reset
    before each group.
    """
    out: list[Rollout | None] = [None] * len(scenarios)
    for idx, venv, cfg, n_ctrl, _ in scenario_batches(scenarios, env_kwargs, env_id):
        if getattr(policy, "stateful", False):  # a planner, a filter: start afresh
            policy.reset()
        n, batch = len(idx), venv.task_batch
        starts = [venv.episode_start(j) for j in range(n)]
        # (steps + 1, n, ...) records, filled a whole batch at a time from the rows the
        # vector env flies (advance: no autoreset; a finished episode's row is not stepped)
        states = np.zeros((n_ctrl + 1, n, 6))
        infos = np.zeros((n_ctrl + 1, n, INFO.size))
        rewards = np.zeros((n_ctrl, n))
        actions = np.zeros((n_ctrl, n, venv.single_action_space.shape[0]))
        states[0], infos[0] = batch.states, batch.info
        status = np.zeros(n, dtype=np.int64)
        length = np.full(n, n_ctrl)
        running = np.ones(n, dtype=bool)
        shape = venv.action_space.shape
        for t in range(1, n_ctrl + 1):
            act = np.asarray(policy_act(policy, batch.obs.copy(), batch), dtype=np.float32)
            if act.shape != shape:
                act = np.broadcast_to(act, shape)
            venv.advance(act, running)
            states[t], infos[t], rewards[t - 1], actions[t - 1] = (
                batch.states, batch.info, batch.rewards, act)
            if batch.status.any():  # a row that did not step has status 0
                ended = running & (batch.status != 0)
                status[ended] = batch.status[ended]
                length[ended] = t
                running &= ~ended
                if not running.any():
                    break
        for j, i in enumerate(idx):
            t = int(length[j])
            ret = float(np.cumsum(rewards[:t, j])[-1])  # summed in step order
            out[i] = Rollout(scenarios[i], states[:t + 1, j].copy(), infos[:t + 1, j].copy(),
                             rewards[:t, j].copy(), actions[:t, j].copy(), ret,
                             int(status[j]), n_ctrl, starts[j],
                             cfg.system(starts[j].nes_mass_ratio, starts[j].nes_location), cfg)
    return out  # type: ignore[return-value]
