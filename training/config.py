"""Run configuration: hyperparameter files in rl-baselines3-zoo format plus command-line
overrides.

``training/hyperparams/<algo>.yml`` holds one entry per env id that rl_zoo3 loads as it is
(``python -m rl_zoo3.train --algo ppo --env nes_env/AirfoilNES-v1 --gym-packages nes_env
-conf training/hyperparams/ppo.yml``): the zoo's keys (``n_envs``, ``n_timesteps``,
``policy``, ``normalize``, ``policy_kwargs``, ``env_kwargs``, ``noise_type``,
``noise_std``) and the algorithm's keywords. ``train.py``'s own options sit under a
top-level ``train.py`` key, which the zoo ignores: per env id ``eval_freq``,
``checkpoint_freq``, the ``quick`` overrides, named ``variants`` (overrides of the entry,
e.g. ``damping-only``) and the ``default_variant`` the command line trains when none is
named (its best recipe; ``--variant none`` trains the entry as it is, as the zoo does). The
resolved configuration is what a run records in its folder, so a run is described by a
file, not by edited code.
"""

from __future__ import annotations

import copy
import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from nes_env.envs import DESIGN_ID, SEMI_ACTIVE_ID
from nes_env.files import write_text
from nes_env.params import ParameterError, check_count
from nes_env.sb3.models import RUN_CONFIG, RunFolderError, read_run_config

__all__ = ["ALGOS", "DEFAULT_ALGO", "ENV_IDS", "MAX_FRAME_STACK", "MAX_N_ENVS",
           "MAX_TORCH_THREADS", "NO_VARIANT", "TRAIN_SECTION", "RunConfig",
           "build_config", "command_line_variant", "load_hyperparams", "resolve_env_kwargs"]

ALGOS = ("ppo", "ppo_lstm", "sac", "td3", "tqc")  # ppo_lstm: RecurrentPPO (the zoo's name)
ENV_IDS = {"semi-active": SEMI_ACTIVE_ID, "design": DESIGN_ID}
DEFAULT_ALGO = {"semi-active": "ppo", "design": "sac"}
HYPERPARAMS_DIR = Path(__file__).with_name("hyperparams")  # shipped with the package
# Training envs at most: each holds an SB3 rollout or replay row per step; 4096 already
# fill several GB with PPO's n_steps of 256 (a bounded cost, refused up front).
MAX_N_ENVS = 4096
MAX_TORCH_THREADS = 256
TRAIN_SECTION = "train.py"  # train.py's own options (the zoo reads only env-id entries)
NO_VARIANT = "none"  # --variant none: the entry as it is (what rl_zoo3 trains)
_ZOO_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "env_kwargs", "noise_type",
             "noise_std", "env_wrapper", "frame_stack")
MAX_FRAME_STACK = 256
_TRAIN_KEYS = ("eval_freq", "checkpoint_freq", "quick", "variants", "privileged_critic",
               "imitation", "default_variant")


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
    variant: str | None = None
    env_wrapper: str | None = None  # "module.Class" applied to each env (the zoo's key)
    # the agent's memory: its last frame_stack observations (VecFrameStack, the zoo's key)
    frame_stack: int = 1
    # an asymmetric actor-critic: the critic also sees the exact state (train.py's key, PPO)
    privileged_critic: bool = False
    # torch's intra-op threads while training: fixed, so a run's numbers do not depend on the
    # machine's load or on OMP_NUM_THREADS (torch's float32 reductions depend on the count)
    torch_threads: int = 1
    # imitation of a planning teacher before RL (training.imitation; train.py's key, PPO)
    imitation: dict | None = None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> RunConfig:
        """A run's configuration as its config.json holds it (unknown keys refused), its
        imitation's keys filled with their defaults: a folder written before a key existed
        records the same teaching without it."""
        if not isinstance(d, dict):
            raise ValueError("not a JSON object")
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown key {unknown[0]!r}")
        if isinstance(d.get("imitation"), dict):
            from .imitation import Imitation

            d = {**d, "imitation": Imitation.from_dict(d["imitation"]).as_dict()}
        return cls(**d)

    @classmethod
    def read(cls, folder: str | Path) -> RunConfig:
        """The configuration a run folder records; :class:`RunFolderError` (a ValueError
        naming the file) if it has none or it is not a run's."""
        raw = read_run_config(folder)
        try:
            return cls.from_dict(raw)
        except (ValueError, TypeError) as err:
            raise RunFolderError(Path(folder), f"not a run configuration "
                                 f"({type(err).__name__}: {err})") from None

    def write(self, folder: str | Path, overwrite: bool = False) -> None:
        """Record the configuration in a run folder (atomically; an existing file only
        with ``overwrite``)."""
        write_text(Path(folder) / RUN_CONFIG, json.dumps(self.as_dict(), indent=1) + "\n",
                   overwrite=overwrite)


def load_hyperparams(algo: str, env_id: str, directory: Path | None = None
                     ) -> tuple[dict, dict, Path]:
    """(the zoo entry of ``env_id``, train.py's options for it, the file)."""
    import yaml

    path = (directory or HYPERPARAMS_DIR) / f"{algo}.yml"
    if not path.exists():
        raise ParameterError("algo", algo, f"one with a hyperparameter file ({path} missing)")
    doc = yaml.safe_load(path.read_text()) or {}
    if env_id not in doc:
        ids = [k for k in doc if k != TRAIN_SECTION]
        raise ParameterError("env", env_id, f"an env id of {path}: {', '.join(ids)}")
    options = (doc.get(TRAIN_SECTION) or {}).get(env_id) or {}
    return copy.deepcopy(doc[env_id]), copy.deepcopy(options), path


def command_line_variant(variant: str | None, algo: str | None, env: str,
                         hyperparams_dir: Path | None = None) -> str | None:
    """The variant the command line trains: the one named, the entry itself for
    ``none``, or, when none is named, the entry's ``default_variant`` (the recipe the
    project found best for it, e.g. PPO taught by the MPC; None where it has none)."""
    if variant == NO_VARIANT:
        return None
    if variant is not None or env not in ENV_IDS:
        return variant  # build_config checks it
    _, options, _ = load_hyperparams(algo or DEFAULT_ALGO[env], ENV_IDS[env], hyperparams_dir)
    return options.get("default_variant")


def resolve_env_kwargs(env_kwargs: dict) -> dict:
    """The env keywords of a run (lists as tuples; an old ``nes_from`` expanded)."""
    from baselines.configs import env_keywords

    return env_keywords(env_kwargs)


def _merge(entry: dict, override: dict) -> dict:
    """The entry with an override applied; ``env_kwargs`` are merged key by key."""
    out = {**entry, **{k: v for k, v in override.items() if k != "env_kwargs"}}
    if "env_kwargs" in override:
        out["env_kwargs"] = {**(entry.get("env_kwargs") or {}), **override["env_kwargs"]}
    return out


def build_config(*, algo: str | None, env: str, seed: int, device: str, timesteps: int | None,
                 n_envs: int | None, quick: bool, variant: str | None = None,
                 hyperparams_dir: Path | None = None, torch_threads: int = 1,
                 pairs_from: list | None = None) -> RunConfig:
    """The run a command line asks for, checked. ``pairs_from`` (train.py's --pairs-from):
    the taught runs whose pairs a distilling variant (its ``imitation.pairs_from``) pools,
    instead of those it names."""
    if env not in ENV_IDS:
        raise ParameterError("env", env, "one of " + ", ".join(ENV_IDS))
    algo = algo or DEFAULT_ALGO[env]
    if algo not in ALGOS:
        raise ParameterError("algo", algo, "one of " + ", ".join(ALGOS))
    check_count("seed", seed, 0, 2**32 - 1)
    check_count("torch_threads", torch_threads, 1, MAX_TORCH_THREADS)
    hp, options, path = load_hyperparams(algo, ENV_IDS[env], hyperparams_dir)
    variants = options.get("variants") or {}
    if variant is not None:
        if variant not in variants:  # (NO_VARIANT is the command line's: never a variant)
            raise ParameterError("variant", variant, "one of " + (", ".join(variants) or
                                                                "(none for this env)"))
        hp = _merge(hp, variants[variant])
    if quick:
        hp = _merge(hp, options.get("quick") or {})
    if timesteps is not None:
        hp["n_timesteps"] = check_count("timesteps", timesteps)
    if n_envs is not None:
        hp["n_envs"] = check_count("n_envs", n_envs, 1, MAX_N_ENVS)
    quick_train = (options.get("quick") or {}) if quick else {}
    privileged = hp.get("privileged_critic", False)
    if privileged not in (True, False) or (privileged and (algo != "ppo" or env != "semi-active")):
        raise ParameterError("privileged_critic", privileged, "false, or true for PPO on the "
                             "semi-active env")
    imitation = hp.get("imitation")
    if pairs_from is not None and not (isinstance(imitation, dict) and "pairs_from" in imitation):
        raise ParameterError("pairs_from", " ".join(map(str, pairs_from)), "given only with "
                             "a variant that pools taught runs' pairs (imitation.pairs_from, "
                             "e.g. mpc-distilled-wide)")
    if imitation is not None:
        if algo != "ppo" or env != "semi-active":  # a Gaussian-mean actor of the task
            raise ParameterError("algo", f"{algo} on the {env} env", "ppo on the semi-active "
                                 "env for a run with imitation")
        if privileged:  # the student is the actor of the env's observation alone
            raise ParameterError("privileged_critic", privileged, "false for a run with "
                                 "imitation")
        from .imitation import Imitation, quick_imitation

        if pairs_from is not None:
            imitation = {**imitation, "pairs_from": list(pairs_from)}
        if quick:
            imitation = quick_imitation(imitation)
        imitation = Imitation.from_dict(imitation).as_dict()
    zoo = {k: hp.pop(k) for k in _ZOO_KEYS if k in hp}
    own = {k: hp.pop(k) for k in _TRAIN_KEYS if k in hp}  # a variant's own, e.g. eval_freq
    options = {**options, **own}
    noise = None
    if zoo.get("noise_type"):
        noise = {"type": str(zoo["noise_type"]), "sigma": float(zoo["noise_std"])}
    return RunConfig(
        algo=algo, env=env, env_id=ENV_IDS[env], seed=int(seed), device=device,
        n_envs=int(zoo.get("n_envs", 1)), n_timesteps=int(float(zoo["n_timesteps"])),
        policy=str(zoo.get("policy", "MlpPolicy")), normalize=_normalize(zoo.get("normalize")),
        env_kwargs=dict(zoo.get("env_kwargs") or {}),
        eval_freq=int(float(quick_train.get("eval_freq", options.get("eval_freq", 10_000)))),
        checkpoint_freq=int(float(quick_train.get("checkpoint_freq",
                                                  options.get("checkpoint_freq", 50_000)))),
        algo_kwargs=hp, action_noise=noise, quick=quick, hyperparams_file=str(path),
        variant=variant, env_wrapper=zoo.get("env_wrapper"), torch_threads=int(torch_threads),
        frame_stack=check_count("frame_stack", zoo.get("frame_stack") or 1, 1, MAX_FRAME_STACK),
        privileged_critic=bool(privileged), imitation=imitation)


def _normalize(value) -> dict | None:
    """The zoo's ``normalize``: a bool, a dict or a "dict(...)" string, as VecNormalize
    keywords (None: no normalisation)."""
    if value is None or value is False:
        return None
    if value is True:
        return {}
    if isinstance(value, str):  # the zoo's own spelling, e.g. "dict(norm_obs=False)"
        import ast

        tree = ast.parse(value, mode="eval").body
        if not (isinstance(tree, ast.Call) and getattr(tree.func, "id", "") == "dict"):
            raise ParameterError("normalize", value, "a bool, a mapping or 'dict(...)'")
        return {kw.arg: ast.literal_eval(kw.value) for kw in tree.keywords}
    return dict(value)
