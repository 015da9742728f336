"""Episodes with the NES settings held (passive designs), many at once, in one compiled call.

:func:`run_passive` is the one implementation of "fly a passive NES through an episode":
the design env, the evaluation of passive baselines and the passive search all call it. It
runs the same control step as the envs (:func:`nes_env.tasks.step.step_one`, with nothing
tunable), so a passive NES scores exactly what an env episode holding it would, with every
info value of every step.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from ..threads import threads_for
from .config import EnvConfig
from .episode import EpisodeStart, start_workspace
from .observation import observation_layout
from .step import INFO, WORKSPACE, env_start, run_held

__all__ = ["HeldEpisodes", "interleaved", "run_passive"]


@dataclass
class HeldEpisodes:
    """N episodes: ``states`` (N, n + 1, 6) and ``infos`` (N, n + 1, INFO.size) at every
    control step (row 0: the start; rows after an episode's end repeat its last state),
    ``rewards`` (N, n), ``returns`` (N,) summed in step order, ``status`` (N,) and
    ``steps`` (N,) taken."""

    states: np.ndarray
    infos: np.ndarray
    rewards: np.ndarray
    returns: np.ndarray
    status: np.ndarray
    steps: np.ndarray


def interleaved(n: int, threads: int) -> np.ndarray:
    """Rows 0 … n−1 dealt round-robin to ``threads`` contiguous blocks (0, T, 2T, …, 1,
    T+1, …): a parallel loop gives each thread one block, and a suite is ordered by speed,
    so the fast-diverging episodes (short) and the held ones (long) are shared out instead
    of landing on one thread. Any order gives the same numbers (rows are independent)."""
    return np.concatenate([np.arange(t, n, max(1, threads)) for t in range(max(1, threads))])


@lru_cache(maxsize=256)
def _held(config: EnvConfig) -> EnvConfig:
    """The configuration with nothing tunable: every setting held exactly as given."""
    return replace(config, tunable=())


def run_passive(configs: Sequence[EnvConfig], starts: Sequence[EpisodeStart],
                gusts: Sequence[np.ndarray], n_steps: Sequence[int]) -> HeldEpisodes:
    """Fly each start for up to its ``n_steps`` control steps with its NES held as in its
    ``params``; ``gusts[i]``: the episode's half-step w_g samples (empty in calm air).
    An episode whose reset gust already broke the wing ends at its first step."""
    n = len(starts)
    n_steps = np.asarray(n_steps, dtype=np.int64)
    passive = [_held(c) for c in configs]
    # the terminal cost counts to each episode's end
    consts = np.array([c.const_array(int(k)) for c, k in zip(passive, n_steps, strict=True)])
    WS = np.zeros((n, WORKSPACE.size))
    n_obs = max(len(observation_layout(c)) for c in passive)
    obs = np.zeros(n_obs, dtype=np.float32)
    G = np.zeros((n, max(g.size for g in gusts)))  # calm rows beside windy ones: zeros
    for i, (cfg, start, g) in enumerate(zip(passive, starts, gusts, strict=True)):
        start_workspace(cfg, start, WS[i])
        if g.size:
            G[i, :g.size] = g
        env_start(WS[i], float(g[0]) if g.size else 0.0, consts[i], obs)
    n_max = int(n_steps.max())
    states = np.zeros((n, n_max + 1, 6))
    infos = np.zeros((n, n_max + 1, INFO.size))
    rewards = np.zeros((n, n_max))
    returns = np.zeros(n)
    status = np.zeros(n, dtype=np.int64)
    steps = np.zeros(n, dtype=np.int64)
    first = np.array([1 if s.gust_diverged else 0 for s in starts], dtype=np.int64)
    threads = threads_for(n, int(n_steps.max()) * max(c.substeps for c in passive))
    run_held(WS, consts, G, n_steps, first, n_obs, states, infos, rewards, returns, status,
             steps, interleaved(n, threads))
    return HeldEpisodes(states, infos, rewards, returns, status, steps)
