"""Agents with memory, flown as batch policies: a stack of past observations (SB3's
``VecFrameStack``, the zoo's ``frame_stack`` key) and an LSTM policy (sb3-contrib's
``RecurrentPPO``, the zoo's ``ppo_lstm``).

A memoryless policy of accelerations cannot recover the phase of the motion; either memory
can. The memory is the agent's, not the env's: the env's observation and its contract are
unchanged, and the evaluation protocol, the recordings and the closed-loop diagram fly
these like any other *stateful* policy (``stateful = True``: ``reset()`` before a batch of
episodes, then one call per control step with every row's observation). Each keeps one
row of memory per row of the batch:

- :class:`FrameStackActor`: the last ``n_stack`` observations, oldest first, zeros before
  the episode's first one — what ``VecFrameStack`` hands the model in training;
- :class:`RecurrentActor`: the LSTM's hidden and cell states, zero at the start, carried
  from call to call — what ``RecurrentPPO.predict`` returns as its state, in one lean
  forward pass (the tests check both against SB3 bit for bit).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["FrameStackActor", "RecurrentActor", "is_recurrent"]


def is_recurrent(model) -> bool:
    """Whether a loaded SB3 model's policy has an LSTM (sb3-contrib's recurrent policies)."""
    return hasattr(model.policy, "lstm_actor")


def _rows(obs: np.ndarray, n_obs: int) -> tuple[np.ndarray, bool]:
    """(N, n_obs) float32 rows of a batch or of one observation; whether it was one."""
    obs = np.asarray(obs, dtype=np.float32)
    single = obs.ndim == 1
    return obs.reshape(-1, n_obs), single


class FrameStackActor:
    """A memoryless ``forward`` (stacked observations → actions) fed the last ``n_stack``
    observations of each row, as ``VecFrameStack`` stacks them for a 1-D observation
    (concatenated, oldest first; zeros before the first). ``normalise``: the observation
    normalisation applied to each observation before it is stacked (or None)."""

    stateful = True

    def __init__(self, forward: Callable[[np.ndarray], np.ndarray], n_stack: int,
                 n_obs: int, name: str = "frame-stack", normalise: Callable | None = None):
        if n_stack < 1:
            raise ValueError(f"n_stack = {n_stack!r} is invalid: valid range >= 1")
        self.forward, self.n_stack, self.n_obs = forward, int(n_stack), int(n_obs)
        self.normalise = normalise
        self.__name__ = name
        self.reset()

    def reset(self) -> None:
        """Forget every row's history (a new batch of episodes)."""
        self._stack: np.ndarray | None = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        rows, single = _rows(obs, self.n_obs)
        if self.normalise is not None:
            rows = np.asarray(self.normalise(rows), dtype=np.float32)
        n = rows.shape[0]
        if self._stack is None or self._stack.shape[0] != n:
            self._stack = np.zeros((n, self.n_stack * self.n_obs), dtype=np.float32)
        stack = self._stack
        stack[:, :-self.n_obs] = stack[:, self.n_obs:]  # shift out the oldest
        stack[:, -self.n_obs:] = rows
        actions = np.asarray(self.forward(stack))  # read at once: no copy needed
        return actions[0] if single else actions


class RecurrentActor:
    """The deterministic action of a recurrent SB3 model (``RecurrentPPO``) for a batch of
    observations, each row's LSTM state carried between calls (zero after ``reset()``):
    ``model.predict(obs, state, episode_start=0, deterministic=True)`` in one lean pass.
    ``normalise``: the observation normalisation applied first (or None)."""

    stateful = True

    def __init__(self, model, normalise: Callable | None = None, name: str = "recurrent"):
        policy = model.policy
        policy.set_training_mode(False)
        self.policy, self.normalise = policy, normalise
        self.n_obs = int(np.prod(policy.observation_space.shape))
        self.__name__ = name
        self.reset()

    def reset(self) -> None:
        """Forget every row's LSTM state (a new batch of episodes)."""
        self._state = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        import torch as th
        from stable_baselines3.common.policies import ActorCriticPolicy

        policy = self.policy
        rows, single = _rows(obs, self.n_obs)
        if self.normalise is not None:
            rows = np.asarray(self.normalise(rows), dtype=np.float32)
        n = rows.shape[0]
        shape = (policy.lstm_hidden_state_shape[0], n, policy.lstm_hidden_state_shape[2])
        if self._state is None or self._state[0].shape[1] != n:
            self._state = (th.zeros(shape), th.zeros(shape))
        with th.no_grad():
            x = th.as_tensor(rows)
            # the parent of the actor-critic base, as RecurrentActorCriticPolicy does
            features = super(ActorCriticPolicy, policy).extract_features(
                x, policy.pi_features_extractor)
            # one step of every row's sequence: what _process_sequence does with no resets
            out, self._state = policy.lstm_actor(features.reshape(1, n, -1), self._state)
            latent = policy.mlp_extractor.forward_actor(th.flatten(out.transpose(0, 1), 0, 1))
            actions = policy.action_net(latent).cpu().numpy()
        space = policy.action_space
        actions = actions.reshape((-1, *space.shape))
        actions = policy.unscale_action(actions) if policy.squash_output else \
            np.clip(actions, space.low, space.high)
        return actions[0] if single else actions
