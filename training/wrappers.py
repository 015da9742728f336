"""Wrappers that change what an agent learns from, never what it is scored on.

:class:`LogCostReward` is for one-step (bandit) tasks such as the passive design: there the
best action of each observation maximises the reward itself, so any increasing transform of
the reward has the same best policy. The design reward is heavy-tailed — a design that lets
the wing reach its limit costs up to −2 per step, a good one −0.001 — so a critic fitted to
it learns to avoid failures but cannot tell good designs apart; its logarithm spreads them
out. The evaluation protocol scores the env's own reward.
"""

from __future__ import annotations

import math

import gymnasium as gym

__all__ = ["LogCostReward"]


class LogCostReward(gym.RewardWrapper):
    """reward → −log10(ε − reward) for a reward ≤ 0 (an increasing transform; ``floor`` ε
    bounds it above by −log10 ε). Only for one-step episodes, where it keeps the best
    action of every observation (refused otherwise)."""

    def __init__(self, env: gym.Env, floor: float = 1e-5):
        super().__init__(env)
        spec = getattr(env, "spec", None)
        if spec is not None and spec.max_episode_steps not in (None, 1):
            raise ValueError(f"env = {spec.id} is invalid: LogCostReward keeps the best policy "
                             "of one-step episodes only")
        if not 0.0 < floor < 1.0:
            raise ValueError(f"floor = {floor!r} is invalid: valid range (0, 1)")
        self.floor = float(floor)

    def reward(self, reward: float) -> float:
        return -math.log10(self.floor - min(0.0, float(reward)))
