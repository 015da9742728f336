"""The clairvoyant per-episode optimum: the best command sequence for one known episode.

Knowing a scenario's whole disturbance realisation (its reset gust and, in a windy task,
every later gust sample: :meth:`~nes_env.envs.vector.AirfoilNESVectorEnv.future_gusts`), the
oracle optimises the device's entire command sequence for that episode. No causal policy
can score more on it, so it puts a scale on every policy: the fraction of the achievable
improvement over the best passive NES a policy captures,
``(J_passive − J_policy) / (J_passive − J_oracle)`` (:func:`captured`).

The optimiser: every start sequence given (the best passive NES's held settings, the nine
held corners and centre of the action box, and whatever the caller passes — the MPC's, a
learned agent's, a law's commands) is flown over the whole episode and the best kept; then
``sweeps`` passes of windowed random search over the episode, front to back: each window of
``window`` seconds is perturbed ``samples`` times (the rest of the sequence kept), every
candidate flown from the window's start *to the end of the episode*, and the best taken only
if it raises the episode's return. So the result is never worse than any start — a policy
whose commands were a start cannot beat it — and each accepted change is an improvement of
the whole episode, not of a horizon.

Every candidate is flown by the task's own compiled step from the env's own rows
(:func:`nes_env.tasks.planning.fly_sequences` / ``sequence_returns``), and its commands are
float32, as an env receives them: replaying :attr:`EpisodeOptimum.actions` through
``gym.make`` reproduces :attr:`EpisodeOptimum.total_reward` (tests).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from nes_env.envs import SEMI_ACTIVE_ID
from nes_env.evaluation.rollouts import Rollout, scenario_batches
from nes_env.evaluation.suites import Scenario
from nes_env.params import check_count, check_value
from nes_env.tasks.device import initial_settings
from nes_env.tasks.observation import observation_layout
from nes_env.tasks.planning import fly_sequences, sequence_returns
from nes_env.tasks.step import WORKSPACE

from .mpc import held_grid, mpc_placement

__all__ = ["EpisodeOptimum", "captured", "episode_optimum"]

_STATE, _INFO = WORKSPACE.slice("state"), WORKSPACE.slice("info")


@dataclass
class EpisodeOptimum:
    """A scenario's best command sequence found: ``actions`` (n, k) float32, its return,
    the start it grew from, the return of every start, and the episode (a Rollout)."""

    scenario: Scenario
    actions: np.ndarray
    total_reward: float
    start: str
    start_returns: dict[str, float]
    rollout: Rollout
    seconds: float


def captured(j_policy: float, j_passive: float, j_oracle: float) -> float | None:
    """The fraction of the achievable improvement a policy captures: (J_passive − J_policy)
    / (J_passive − J_oracle) with J the cost (minus the return); None where the oracle does
    not improve on the passive NES (nothing to capture)."""
    gap = j_oracle - j_passive  # returns: the oracle's is the larger
    if not gap > 1e-12:
        return None
    return float((j_policy - j_passive) / gap)


def _padded(actions: np.ndarray, n: int, k: int) -> np.ndarray:
    """A start sequence as (n, k) float32: an episode that ended early holds its last
    command for the rest."""
    a = np.asarray(actions, dtype=np.float32).reshape(-1, k)[:n]
    if len(a) < n:
        a = np.concatenate([a, np.repeat(a[-1:], n - len(a), axis=0)])
    return np.clip(a, -1.0, 1.0)


def episode_optimum(scenarios: Sequence[Scenario],
                    starts: Mapping[str, Sequence[np.ndarray]] | None = None, *,
                    env_kwargs: dict | None = None, env_id: str = SEMI_ACTIVE_ID,
                    sweeps: int = 2, window: float = 0.25, samples: int = 32,
                    noise: float = 0.4, seed: int = 0) -> list[EpisodeOptimum]:
    """The clairvoyant optimum of each scenario (module doc) in the semi-active task
    ``env_id`` with ``env_kwargs`` (default: the best passive placement, as the MPC).

    ``starts``: name → one command sequence (n_i, k) per scenario (e.g. a policy's
    ``Rollout.actions``); ``sweeps`` passes of ``samples`` perturbations (spread ``noise``)
    per ``window`` [s]; ``seed``: the search's generator. All scenarios of a group are
    searched in the same parallel calls."""
    sweeps = check_count("sweeps", sweeps, 0, 100)
    samples = check_count("samples", samples, 1, 4096)
    noise = check_value("noise", noise, low=1e-3, high=2.0)
    env_kwargs = dict(mpc_placement() if env_kwargs is None else env_kwargs)
    starts = dict(starts or {})
    for name, seqs in starts.items():
        if len(seqs) != len(scenarios):
            raise ValueError(f"starts is invalid: {name!r} has {len(seqs)} sequences: valid "
                             f"one per scenario ({len(scenarios)})")
    rng = np.random.default_rng(check_count("seed", seed, 0, 2**32 - 1))
    out: list[EpisodeOptimum | None] = [None] * len(scenarios)
    for idx, venv, cfg, n_ctrl, _ in scenario_batches(scenarios, env_kwargs, env_id):
        t0 = time.perf_counter()
        check_value("window", window, low=cfg.control_dt, high=n_ctrl * cfg.control_dt,
                    unit="s")
        batch, n, k = venv.task_batch, len(idx), len(cfg.tunable)
        WS0, const, n_obs = batch.WS.copy(), batch.const, len(observation_layout(cfg))
        gusts = None
        if venv.future_gusts(0, 1).size:
            gusts = np.array([venv.future_gusts(j, n_ctrl) for j in range(n)])
        held = {"held-start": np.repeat(initial_settings(cfg)[None], n_ctrl, axis=0)}
        held.update({f"held-{'/'.join(f'{v:+g}' for v in c)}": np.repeat(c[None], n_ctrl, 0)
                     for c in held_grid(k)})
        named = {name: [_padded(a, n_ctrl, k) for _ in idx] for name, a in held.items()}
        named.update({name: [_padded(seqs[i], n_ctrl, k) for i in idx]
                      for name, seqs in starts.items()})
        names = list(named)
        cand = np.stack([np.stack(named[m]) for m in names], axis=1)  # (n, S, N, k)
        flat = cand.astype(np.float64)
        start_J, _ = sequence_returns(WS0, batch.steps, const, flat, gusts=gusts)
        best_start = np.argmax(start_J, axis=1)
        best = cand[np.arange(n), best_start].copy()  # (n, N, k) float32
        per = 2 * cfg.substeps
        W = max(1, round(window / cfg.control_dt))
        for _ in range(sweeps):
            for t0_ in range(0, n_ctrl, W):
                trail, rewards, *_ = fly_sequences(WS0, batch.steps, const, best, n_obs,
                                                   gusts)
                tail_J = rewards[:, t0_:].sum(axis=1)
                stop = min(n_ctrl, t0_ + W)
                rest = np.repeat(best[:, None, t0_:], samples, axis=1)
                # spreads from ``noise`` down to a tenth of it: coarse and fine steps
                scale = noise * np.geomspace(1.0, 0.1, samples)[None, :, None, None]
                eps = rng.standard_normal((n, samples, stop - t0_, k)) * scale
                rest[:, :, :stop - t0_] = np.clip(rest[:, :, :stop - t0_] + eps, -1.0, 1.0)
                rest = rest.astype(np.float32)
                g = None if gusts is None else gusts[:, t0_ * per:]
                J, _ = sequence_returns(trail[:, t0_], batch.steps + t0_, const,
                                        rest.astype(np.float64), gusts=g)
                pick = np.argmax(J, axis=1)
                better = J[np.arange(n), pick] > tail_J
                best[better, t0_:] = rest[better, pick[better]]
        trail, rewards, status, taken = fly_sequences(WS0, batch.steps, const, best, n_obs,
                                                      gusts)
        seconds = time.perf_counter() - t0
        for j, i in enumerate(idx):
            t = int(taken[j])
            start = venv.episode_start(j)
            rollout = Rollout(scenarios[i], trail[j, :t + 1, _STATE].copy(),
                              trail[j, :t + 1, _INFO].copy(), rewards[j, :t].copy(),
                              best[j, :t].copy(), float(np.cumsum(rewards[j, :t])[-1]),
                              int(status[j]), n_ctrl, start,
                              cfg.system(start.nes_mass_ratio, start.nes_location), cfg)
            out[i] = EpisodeOptimum(scenarios[i], best[j].copy(), rollout.total_reward,
                                    names[best_start[j]],
                                    {m: float(start_J[j, s]) for s, m in enumerate(names)},
                                    rollout, seconds)
    return out  # type: ignore[return-value]
