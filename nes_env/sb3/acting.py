"""The deterministic action of a stable-baselines3 model, in one lean forward pass.

``model.predict`` costs ~0.2 ms a call whatever the batch (checks, a tensor conversion, a
distribution object built and thrown away); a closed-loop diagram calls it 3e5 times in a
row. :func:`deterministic_actor` computes the same actions — the mean of the Gaussian
(PPO, A2C, TRPO) or its squashed mean (SAC, TQC, CrossQ), TD3's actor — from the
networks directly, and falls back to the policy's own ``_predict`` for anything else
(state-dependent exploration, image or dict observations). ``tests/test_closed_loop.py``
checks it gives ``predict``'s actions bit for bit.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

import numpy as np

__all__ = ["deterministic_actor", "one_torch_thread"]


@contextlib.contextmanager
def one_torch_thread() -> Iterator[None]:
    """Torch on one thread for the block: a forward pass over a few rows is 2–4× faster so
    (measured on 2 cores: waking a second thread for 4 × 64 products costs more than it
    saves), and it leaves the other cores to the compiled kernels."""
    try:
        import torch as th
    except ImportError:  # no model, nothing to do
        yield
        return
    before = th.get_num_threads()
    th.set_num_threads(1)
    try:
        yield
    finally:
        th.set_num_threads(before)


def _forward(policy) -> Callable:
    """The torch function obs → action in the policy's output range (before unscaling)."""
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy

    if isinstance(policy, ActorCriticPolicy) and isinstance(policy.action_dist,
                                                            DiagGaussianDistribution):
        def gaussian_mean(obs):
            x = policy.extract_features(obs, policy.pi_features_extractor)
            return policy.action_net(policy.mlp_extractor.forward_actor(x))
        return gaussian_mean
    actor = getattr(policy, "actor", None)
    if actor is not None and hasattr(actor, "latent_pi") and hasattr(actor, "mu") \
            and not getattr(actor, "use_sde", False):
        import torch as th

        def squashed_mean(obs):  # SAC-type actors: tanh of the Gaussian's mean
            x = actor.extract_features(obs, actor.features_extractor)
            return th.tanh(actor.mu(actor.latent_pi(x)))
        return squashed_mean
    return lambda obs: policy._predict(obs, deterministic=True)


def deterministic_actor(model) -> Callable[[np.ndarray], np.ndarray]:
    """A batch function (N, n_obs) float32 → (N, n_act) actions equal to
    ``model.predict(obs, deterministic=True)[0]`` for a Box observation and action space."""
    import torch as th

    policy = model.policy
    policy.set_training_mode(False)
    forward = _forward(policy)
    low, high = policy.action_space.low, policy.action_space.high

    def act(obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        with th.no_grad():
            a = forward(th.as_tensor(obs.reshape((-1, *policy.observation_space.shape))))
        a = a.cpu().numpy().reshape((-1, *policy.action_space.shape))
        a = policy.unscale_action(a) if policy.squash_output else np.clip(a, low, high)
        return a[0] if obs.shape == policy.observation_space.shape else a

    return act
