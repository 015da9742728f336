"""What acts in the airfoil–NES tasks, in one form every layer above the envs shares.

A policy is one of three kinds:

- ``"passive"``: an :class:`~nes_env.params.NESParams` held fixed (nothing tunable);
- ``"design"``: a :class:`DesignPolicy`, flight-condition observations → NES designs;
- ``"semi-active"``: a batch callable ``obs (N, n_obs) → actions (N, k)`` acting in a
  semi-active env id with its keyword arguments; or a *model-based* one (attribute
  ``uses_model = True``, e.g. the model-predictive controller), which plans with the task's
  own rows and is called ``policy.act(obs, batch)`` with the
  :class:`~nes_env.tasks.batch.TaskBatch` it acts in (:func:`act` dispatches). A policy
  with ``stateful = True`` keeps state between calls (a plan, a filter's estimate) and is
  ``reset()`` before each batch of episodes.

:class:`ResolvedPolicy` carries the kind, the env it acts in and what was assumed to get
there. :func:`as_policy` turns policy *objects* into one; names and files (a passive
configuration, a law's JSON, a training run, a model zip) are resolved a layer up, by
:func:`baselines.resolve_policy`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..params import NESParams, ParameterError
from ..tasks.config import FLIGHT_CONDITIONS
from . import DESIGN_ID, SEMI_ACTIVE_ID

__all__ = ["DesignPolicy", "ResolvedPolicy", "act", "as_policy"]


class DesignPolicy:
    """A policy for ``nes_env/AirfoilNESDesign-v*``: flight-condition observations (N, n) →
    NES design actions (N, 4). Evaluated by flying each scenario with its chosen NES."""

    def __init__(self, fn: Callable[[np.ndarray], np.ndarray], name: str = "design-policy"):
        self.fn = fn
        self.__name__ = name

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.fn(obs)


@dataclass
class ResolvedPolicy:
    """A policy ready to fly: ``kind`` "passive" (``policy`` an NESParams), "design"
    (a DesignPolicy) or "semi-active" (a batch callable acting in ``env_id`` with
    ``env_kwargs``); ``note``: what was assumed to get here (empty if nothing)."""

    name: str
    kind: str
    policy: object
    env_id: str = SEMI_ACTIVE_ID
    env_kwargs: dict = field(default_factory=dict)
    note: str = ""

    def task_keywords(self, env_kwargs: dict | None = None) -> dict:
        """The keywords it acts with, updated by ``env_kwargs``: its own, less the wing
        spread, sensor noise and turbulence it may have been trained with (a run is judged
        in the conditions of the suite or the caller, as every other policy: calm air where
        a scenario has none; its observation and delay, its own sensor chain, stay)."""
        own = {k: v for k, v in self.env_kwargs.items() if k not in FLIGHT_CONDITIONS}
        return {**own, **(env_kwargs or {})}


def act(policy, obs: np.ndarray, batch) -> np.ndarray:
    """A semi-active policy's actions for the batch's observations: ``policy(obs)``, or
    ``policy.act(obs, batch)`` for a model-based policy (which reads the rows of ``batch``,
    a :class:`~nes_env.tasks.batch.TaskBatch`, and must not change them)."""
    if getattr(policy, "uses_model", False):
        return policy.act(obs, batch)
    return policy(obs)


def as_policy(policy) -> ResolvedPolicy:
    """A policy object as a :class:`ResolvedPolicy`: one already resolved, an NESParams, a
    DesignPolicy, or a callable ``obs → action`` (one that carries ``env_id`` and
    ``env_kwargs`` attributes, as a classical law does, acts in that task; any other in the
    current semi-active task with its defaults)."""
    if isinstance(policy, ResolvedPolicy):
        return policy
    if isinstance(policy, NESParams):
        return ResolvedPolicy(getattr(policy, "__name__", "custom-nes"), "passive", policy)
    if isinstance(policy, DesignPolicy):
        return ResolvedPolicy(policy.__name__, "design", policy, DESIGN_ID)
    if callable(policy) and not isinstance(policy, str | Path):
        name = getattr(policy, "__name__", "callable")
        if hasattr(policy, "env_id") and hasattr(policy, "env_kwargs"):
            return ResolvedPolicy(name, "semi-active", policy, policy.env_id,
                                  dict(policy.env_kwargs))
        return ResolvedPolicy(name, "semi-active", policy)
    raise ParameterError("policy", policy, "a policy object (NESParams, DesignPolicy, a "
                         "callable, a ResolvedPolicy); names and files are resolved by "
                         "baselines.resolve_policy")
