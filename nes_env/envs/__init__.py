"""Gymnasium environments of the airfoil–NES system, and their registration.

Each id's semantics is fixed by its registered keyword arguments: ``AirfoilNES-v0`` keeps
the original instantaneous, freely powered device (its numbers are reproduced exactly);
``AirfoilNES-v1`` is the self-powered device with a first-order response (the class
defaults). ``AirfoilNESDesign-v0`` maps its action over the whole design ranges;
``AirfoilNESDesign-v1`` around a reference design; both observe the coming gust (gust
preview). ``AirfoilNESDesign-v2`` observes only what is known before the encounter, the
speed (the class defaults).
"""

from __future__ import annotations

import gymnasium as gym

from ..tasks.config import DEFAULT_HORIZON

SEMI_ACTIVE_ID = "nes_env/AirfoilNES-v1"
DESIGN_ID = "nes_env/AirfoilNESDesign-v2"
# The registered keyword arguments of each version of the semi-active task.
SEMI_ACTIVE_VERSIONS = {
    "nes_env/AirfoilNES-v0": {"actuation": "ideal", "actuator_time_constant": 0.0},
    "nes_env/AirfoilNES-v1": {},
}
# ... and of the passive-design task: v0 maps an action over the whole ranges, v1 around the
# reference design (the env's nes_* keywords); both are told the coming gust (preview); v2
# only the speed.
_PREVIEW = ("speed", "gust")
DESIGN_VERSIONS = {
    "nes_env/AirfoilNESDesign-v0": {"centered": False, "condition_observed": _PREVIEW},
    "nes_env/AirfoilNESDesign-v1": {"condition_observed": _PREVIEW},
    "nes_env/AirfoilNESDesign-v2": {},
}
ENV_IDS = (*SEMI_ACTIVE_VERSIONS, *DESIGN_VERSIONS)


def register_envs() -> None:
    """Register the env ids (idempotent: safe to call, or import, any number of times)."""
    for env_id, kwargs in SEMI_ACTIVE_VERSIONS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="nes_env.envs.airfoil_nes:AirfoilNESEnv",
                vector_entry_point="nes_env.envs.vector:AirfoilNESVectorEnv",
                max_episode_steps=DEFAULT_HORIZON,  # = the env's default horizon
                kwargs=dict(kwargs),
            )
    for env_id, kwargs in DESIGN_VERSIONS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="nes_env.envs.design:AirfoilNESDesignEnv",
                         kwargs=dict(kwargs))


def design_kwargs(env_id: str, **overrides) -> dict:
    """The keyword arguments that ``gym.make(env_id, **overrides)`` builds a design env with."""
    if env_id not in DESIGN_VERSIONS:
        raise ValueError(f"env_id = {env_id!r} is invalid: valid values "
                         + ", ".join(DESIGN_VERSIONS))
    return {**DESIGN_VERSIONS[env_id], **overrides}


def semi_active_kwargs(env_id: str, **overrides) -> dict:
    """The keyword arguments that ``gym.make(env_id, **overrides)`` builds an env with."""
    if env_id not in SEMI_ACTIVE_VERSIONS:
        raise ValueError(f"env_id = {env_id!r} is invalid: valid values "
                         + ", ".join(SEMI_ACTIVE_VERSIONS))
    return {**SEMI_ACTIVE_VERSIONS[env_id], **overrides}


__all__ = ["DESIGN_ID", "DESIGN_VERSIONS", "ENV_IDS", "SEMI_ACTIVE_ID", "SEMI_ACTIVE_VERSIONS",
           "design_kwargs", "register_envs", "semi_active_kwargs"]
