"""Run configuration: hyperparameter files (rl-baselines3-zoo style) plus command-line overrides.

``training/hyperparams/<algo>.yml`` maps env ids to algorithm keyword arguments plus the zoo's own
keys: ``n_envs``, ``n_timesteps``, ``policy``, ``normalize``, ``policy_kwargs``,
``env_kwargs`` (and ``eval_freq``, ``checkpoint_freq``, ``action_noise``, ``quick``). The
resolved configuration is what a run records in its folder, so a run is described by a
file, not by edited code.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from nes_env.envs import DESIGN_ID, SEMI_ACTIVE_ID
from nes_env.params import ParameterError

__all__ = ["ALGOS", "DEFAULT_ALGO", "ENV_IDS", "RunConfig", "load_hyperparams",
           "resolve_env_kwargs"]

ALGOS = ("ppo", "sac", "td3")
ENV_IDS = {"semi-active": SEMI_ACTIVE_ID, "design": DESIGN_ID}
DEFAULT_ALGO = {"semi-active": "ppo", "design": "sac"}
HYPERPARAMS_DIR = Path(__file__).with_name("hyperparams")  # shipped with the package
_ZOO_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "env_kwargs", "eval_freq",
             "checkpoint_freq", "action_noise", "quick")


@dataclass
class RunConfig:
    algo: str
    env: str                      # "semi-active" | "design"
    env_id: str
    seed: int
    device: str
    n_envs: int
    n_timesteps: int
    policy: str
    normalize: dict | None
    env_kwargs: dict
    eval_freq: int
    checkpoint_freq: int
    algo_kwargs: dict = field(default_factory=dict)
    action_noise: dict | None = None
    quick: bool = False
    hyperparams_file: str = ""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> RunConfig:
        return cls(**d)


def load_hyperparams(algo: str, env_id: str, directory: Path | None = None) -> tuple[dict, Path]:
    import yaml

    path = (directory or HYPERPARAMS_DIR) / f"{algo}.yml"
    if not path.exists():
        raise ParameterError("algo", algo, f"one with a hyperparameter file ({path} missing)")
    doc = yaml.safe_load(path.read_text()) or {}
    if env_id not in doc:
        raise ParameterError("env", env_id, f"an env id of {path}: {', '.join(doc)}")
    return copy.deepcopy(doc[env_id]), path


def resolve_env_kwargs(env_kwargs: dict) -> dict:
    """Expand ``nes_from: <config>`` into the NES mass ratio, location, stiffness, damping."""
    kwargs = dict(env_kwargs)
    name = kwargs.pop("nes_from", None)
    if name is not None:
        from baselines.configs import passive_config

        nes = passive_config(name)
        if nes.k_n0 != 0.0 or nes.k_n2 == 0.0:
            raise ParameterError("nes_from", name, "a cubic NES configuration (not a TMD)")
        kwargs.setdefault("nes_mass_ratio", nes.mass_ratio)
        kwargs.setdefault("nes_location", nes.location)
        kwargs.setdefault("nes_stiffness", nes.k_n2)
        kwargs.setdefault("nes_damping", nes.C_y2)
    for key in ("speed_range", "gust_amplitude_range", "gust_length_range", "stiffness_range",
                "damping_range", "mass_ratio_range", "location_range"):
        if isinstance(kwargs.get(key), list):
            kwargs[key] = tuple(kwargs[key])
    return kwargs


def build_config(*, algo: str | None, env: str, seed: int, device: str, timesteps: int | None,
                 n_envs: int | None, quick: bool, hyperparams_dir: Path | None = None
                 ) -> RunConfig:
    if env not in ENV_IDS:
        raise ParameterError("env", env, "one of " + ", ".join(ENV_IDS))
    algo = algo or DEFAULT_ALGO[env]
    if algo not in ALGOS:
        raise ParameterError("algo", algo, "one of " + ", ".join(ALGOS))
    hp, path = load_hyperparams(algo, ENV_IDS[env], hyperparams_dir)
    quick_over = hp.pop("quick", {}) or {}
    if quick:
        hp.update(quick_over)
    if timesteps is not None:
        if timesteps < 1:
            raise ParameterError("timesteps", timesteps, "[1, ∞)")
        hp["n_timesteps"] = timesteps
    if n_envs is not None:
        if n_envs < 1:
            raise ParameterError("n_envs", n_envs, "[1, ∞)")
        hp["n_envs"] = n_envs
    zoo = {k: hp.pop(k) for k in _ZOO_KEYS if k in hp}
    return RunConfig(
        algo=algo, env=env, env_id=ENV_IDS[env], seed=int(seed), device=device,
        n_envs=int(zoo.get("n_envs", 1)), n_timesteps=int(float(zoo["n_timesteps"])),
        policy=str(zoo.get("policy", "MlpPolicy")), normalize=zoo.get("normalize"),
        env_kwargs=dict(zoo.get("env_kwargs") or {}),
        eval_freq=int(float(zoo.get("eval_freq", 10_000))),
        checkpoint_freq=int(float(zoo.get("checkpoint_freq", 50_000))),
        algo_kwargs=hp, action_noise=zoo.get("action_noise"), quick=quick,
        hyperparams_file=str(path))
