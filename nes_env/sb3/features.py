"""Fixed input scaling inside a policy: each observation entry standardised by constants.

The task's observations span decades: a suppressed wing's pitch is 1e-3 of its bound while
a gust's transient reaches it, and a network fed the raw entries must resolve the small
motions a planner reacts to at that scale. :class:`Standardized` divides
each entry by a scale after subtracting a centre, both buffers of the module: saved in the
model zip, loaded with it, not trained, and not moved by later training (unlike a
VecNormalize, whose running statistics follow the data). :func:`set_statistics` sets them,
e.g. from a teacher's data before imitation.

:class:`SymlogStandardized` feeds the network each standardised entry *and* its signed
logarithm at a resolution (``sign(z) log(1 + |z| / resolution)``, the symlog of DreamerV3,
Hafner et al. 2023): with the scale set by a gust's transient, a residual oscillation of
1e-3 of it is an input of 1e-3 to a tanh network, which is affine there and cannot switch
the device with the motion's phase; its logarithm is of order one.
"""

from __future__ import annotations

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

__all__ = ["Standardized", "SymlogStandardized", "set_statistics"]


class Standardized(BaseFeaturesExtractor):
    """Features (obs − centre) / scale of a flat Box observation (centre 0, scale 1 until
    :func:`set_statistics` sets them)."""

    def __init__(self, observation_space: spaces.Box):
        n = int(np.prod(observation_space.shape))
        super().__init__(observation_space, n)
        self.register_buffer("centre", th.zeros(n))
        self.register_buffer("scale", th.ones(n))

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return (th.flatten(observations, start_dim=1) - self.centre) / self.scale


class SymlogStandardized(Standardized):
    """Features [z, sign(z) log(1 + |z| / resolution)] of z = (obs − centre) / scale: the
    standardised entries and their signed logarithm (module doc), 2 n features."""

    def __init__(self, observation_space: spaces.Box, resolution: float = 1e-3):
        if not 0.0 < resolution <= 1.0:
            raise ValueError(f"resolution = {resolution!r} is invalid: expected a value "
                             "in (0, 1]")
        super().__init__(observation_space)
        self._features_dim = 2 * int(np.prod(observation_space.shape))
        self.resolution = float(resolution)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        z = super().forward(observations)
        return th.cat([z, th.sign(z) * th.log1p(z.abs() / self.resolution)], dim=1)


def set_statistics(policy, observations: np.ndarray, floor: float = 1e-6) -> None:
    """Centre and scale every :class:`Standardized` extractor of ``policy`` on the mean and
    standard deviation of ``observations`` (N, n_obs); a constant entry gets scale 1."""
    obs = np.asarray(observations, dtype=np.float64).reshape(len(observations), -1)
    centre = obs.mean(axis=0)
    scale = obs.std(axis=0)
    scale = np.where(scale > floor, scale, 1.0)
    found = False
    for module in policy.modules():
        if isinstance(module, Standardized):
            module.centre.copy_(th.as_tensor(centre, dtype=module.centre.dtype))
            module.scale.copy_(th.as_tensor(scale, dtype=module.scale.dtype))
            found = True
    if not found:
        raise ValueError("policy is invalid: it has no Standardized features extractor "
                         "(policy_kwargs features_extractor_class)")
