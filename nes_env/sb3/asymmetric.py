"""An asymmetric actor–critic: the critic sees the full state in training, the actor only
what the wing measures.

The critic exists only in training, so it may know what no sensor gives; a better value
estimate makes a better policy gradient while the policy — the only part that flies —
still acts on the sensors (Pinto et al. 2018, "asymmetric actor critic").
:class:`PrivilegedState` appends the wing's and the sink's exact state, scaled, to every
observation of an SB3 VecEnv of the semi-active task (and to each terminal observation,
for the value bootstrap at a time limit); :class:`AsymmetricPolicy` is PPO's
``MlpPolicy`` whose actor network reads only the first ``actor_inputs`` entries. The
evaluation flies the actor alone: the model's input padded with zeros where the
privileged entries were, which its actor never reads (:func:`actor_inputs` says how many
it reads).
"""

from __future__ import annotations

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import MlpExtractor
from stable_baselines3.common.vec_env import VecEnvWrapper
from torch import nn

__all__ = ["N_PRIVILEGED", "AsymmetricPolicy", "PrivilegedState", "actor_inputs"]

N_PRIVILEGED = 6  # h, θ, y2 and their rates
PRIVILEGED_CLIP = 5.0


def _native(venv):
    """The native vector env under SB3 wrappers and the adapter (its rows hold the exact
    states)."""
    while not hasattr(venv, "task_batch"):
        if not hasattr(venv, "venv"):
            raise ValueError("privileged_critic is invalid: valid only for the semi-active "
                             "task trained through its native vector env")
        venv = venv.venv
    return venv


class PrivilegedState(VecEnvWrapper):
    """Each observation with the exact state (h, θ, y2, ḣ, θ̇, ẏ2) appended, scaled by the
    structural limits and the rate reference as the state observation is, clipped to ±5."""

    def __init__(self, venv):
        native = _native(venv)
        self.batch = native.task_batch
        self.scale = native.config.state_scale()
        low = np.concatenate([venv.observation_space.low,
                              np.full(N_PRIVILEGED, -PRIVILEGED_CLIP, np.float32)])
        high = np.concatenate([venv.observation_space.high,
                               np.full(N_PRIVILEGED, PRIVILEGED_CLIP, np.float32)])
        super().__init__(venv, observation_space=spaces.Box(low, high, dtype=np.float32))

    def _privileged(self, states) -> np.ndarray:
        return np.clip(np.asarray(states) / self.scale, -PRIVILEGED_CLIP,
                       PRIVILEGED_CLIP).astype(np.float32)

    def _with_state(self, obs):
        return np.concatenate([obs, self._privileged(self.batch.states)], axis=-1)

    def reset(self):
        return self._with_state(self.venv.reset())

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        for info in infos:  # a finished episode's last observation, with its last state
            if "terminal_observation" in info:
                info["terminal_observation"] = np.concatenate([
                    info["terminal_observation"], self._privileged(info["state"])])
        return self._with_state(obs), rewards, dones, infos


class _AsymmetricMlp(nn.Module):
    """MlpExtractor's two networks, the policy's on the first ``n_actor`` features only."""

    def __init__(self, n_actor: int, n_all: int, net_arch, activation_fn, device):
        super().__init__()
        pi = MlpExtractor(n_actor, net_arch, activation_fn, device)
        vf = MlpExtractor(n_all, net_arch, activation_fn, device)
        self.n_actor = n_actor
        self.policy_net, self.value_net = pi.policy_net, vf.value_net
        self.latent_dim_pi, self.latent_dim_vf = pi.latent_dim_pi, vf.latent_dim_vf

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self.policy_net(features[..., :self.n_actor])

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        return self.value_net(features)


class AsymmetricPolicy(ActorCriticPolicy):
    """``MlpPolicy`` whose actor reads the first ``actor_inputs`` observation entries and
    whose critic reads them all (the privileged state appended by PrivilegedState)."""

    def __init__(self, *args, actor_inputs: int, **kwargs):
        self.actor_inputs = int(actor_inputs)
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = _AsymmetricMlp(self.actor_inputs, self.features_dim,
                                            self.net_arch, self.activation_fn, self.device)

    def _get_constructor_parameters(self) -> dict:
        return {**super()._get_constructor_parameters(), "actor_inputs": self.actor_inputs}


def actor_inputs(policy) -> int | None:
    """How many of the model's input entries its actor reads (None: all, not asymmetric)."""
    return getattr(policy, "actor_inputs", None)
