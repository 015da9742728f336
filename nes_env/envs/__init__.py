"""Gymnasium environments of the airfoil–NES system, and their registration.

Each id's semantics is fixed by its registered keyword arguments: ``AirfoilNES-v0`` keeps
the original instantaneous, freely powered device (its numbers are reproduced exactly);
``AirfoilNES-v1`` is the self-powered device with a first-order response (the class
defaults).
"""

from __future__ import annotations

import gymnasium as gym

SEMI_ACTIVE_ID = "nes_env/AirfoilNES-v1"
DESIGN_ID = "nes_env/AirfoilNESDesign-v0"
# The registered keyword arguments of each version of the semi-active task.
SEMI_ACTIVE_VERSIONS = {
    "nes_env/AirfoilNES-v0": {"actuation": "ideal", "actuator_time_constant": 0.0},
    "nes_env/AirfoilNES-v1": {},
}
ENV_IDS = (*SEMI_ACTIVE_VERSIONS, DESIGN_ID)


def register_envs() -> None:
    """Register the env ids (idempotent: safe to call, or import, any number of times)."""
    for env_id, kwargs in SEMI_ACTIVE_VERSIONS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="nes_env.envs.airfoil_nes:AirfoilNESEnv",
                vector_entry_point="nes_env.envs.vector:AirfoilNESVectorEnv",
                max_episode_steps=1000,
                kwargs=dict(kwargs),
            )
    if DESIGN_ID not in gym.registry:
        gym.register(id=DESIGN_ID, entry_point="nes_env.envs.design:AirfoilNESDesignEnv")


def semi_active_kwargs(env_id: str, **overrides) -> dict:
    """The keyword arguments that ``gym.make(env_id, **overrides)`` builds an env with."""
    if env_id not in SEMI_ACTIVE_VERSIONS:
        raise ValueError(f"env_id = {env_id!r} is invalid: valid values "
                         + ", ".join(SEMI_ACTIVE_VERSIONS))
    return {**SEMI_ACTIVE_VERSIONS[env_id], **overrides}


__all__ = ["DESIGN_ID", "ENV_IDS", "SEMI_ACTIVE_ID", "SEMI_ACTIVE_VERSIONS", "register_envs",
           "semi_active_kwargs"]
