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
from .step import INFO, WORKSPACE, run_held, start_recorded

__all__ = ["HeldEpisodes", "run_passive"]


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
    G = np.zeros((n, max(g.size for g in gusts)))  # calm rows beside windy ones: zeros
    for i, (cfg, start, g) in enumerate(zip(passive, starts, gusts, strict=True)):
        start_workspace(cfg, start, WS[i])
        if g.size:
            G[i, :g.size] = g
        start_recorded(WS[i], float(g[0]) if g.size else 0.0)
    n_max = int(n_steps.max())
    # every entry is written by the kernel, in its threads (no zeros to write here first)
    states = np.empty((n, n_max + 1, 6))
    infos = np.empty((n, n_max + 1, INFO.size))
    rewards = np.empty((n, n_max))
    returns = np.empty(n)
    status = np.empty(n, dtype=np.int64)
    steps = np.empty(n, dtype=np.int64)
    first = np.array([1 if s.gust_diverged else 0 for s in starts], dtype=np.int64)
    threads = threads_for(n, int(n_steps.max()) * max(c.substeps for c in passive))
    # the longest planned episodes first: the last rows claimed are then the short ones
    order = np.argsort(-n_steps, kind="stable")
    run_held(WS, consts, G, n_steps, first, states, infos, rewards, returns, status, steps,
             order, threads, np.zeros(1, dtype=np.int64))
    return HeldEpisodes(states, infos, rewards, returns, status, steps)
