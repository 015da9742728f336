"""Saved stable-baselines3 models as policies: which algorithm saved a zip, loading it on
the CPU with its observation normalisation, and acting deterministically in a task.

The algorithms are those rl_zoo3 trains that act on a Box action space (:data:`ALGORITHMS`);
training (``train.py``) and the evaluation both take them from here.
"""

from __future__ import annotations

import importlib
import json
import pickle
import zipfile
from pathlib import Path

import numpy as np

from ..envs import DESIGN_VERSIONS
from ..envs.policy import DesignPolicy, ResolvedPolicy
from ..params import ParameterError
from .acting import deterministic_actor
from .memory import FrameStackActor, RecurrentActor, is_recurrent

__all__ = ["ALGORITHMS", "RUN_CONFIG", "RunFolderError", "actor_entries", "algorithm_class",
           "algorithm_of", "load_model", "load_normaliser", "policy_from_model",
           "read_run_config", "run_policy_name"]

# name → (module, class): the algorithms rl_zoo3 trains that act on a Box action space.
ALGORITHMS = {"ppo": ("stable_baselines3", "PPO"), "a2c": ("stable_baselines3", "A2C"),
              "sac": ("stable_baselines3", "SAC"), "td3": ("stable_baselines3", "TD3"),
              "tqc": ("sb3_contrib", "TQC"), "trpo": ("sb3_contrib", "TRPO"),
              "crossq": ("sb3_contrib", "CrossQ"),
              "ppo_lstm": ("sb3_contrib", "RecurrentPPO")}  # the zoo's name for it


RUN_CONFIG = "config.json"  # a train.py run folder's resolved configuration


class RunFolderError(ValueError):
    """A folder whose ``config.json`` cannot be read as a run's: ``missing`` when it has
    none; ``why`` says what is wrong (for the caller's one line)."""

    def __init__(self, folder: Path, why: str, missing: bool = False):
        super().__init__(f"{folder}/{RUN_CONFIG}: {why}")
        self.why, self.missing = why, missing


def read_run_config(folder: str | Path) -> dict:
    """The configuration a ``train.py`` run folder records, as its file holds it (a JSON
    object; ``training.config.RunConfig.read`` checks its keys). The one reader of the
    file, so every caller refuses a bad folder alike."""
    folder = Path(folder)
    try:
        cfg = json.loads((folder / RUN_CONFIG).read_text())
    except FileNotFoundError:
        raise RunFolderError(folder, "missing", missing=True) from None
    except (OSError, ValueError) as err:
        raise RunFolderError(folder, f"unreadable ({type(err).__name__}: {err})") from None
    if not isinstance(cfg, dict):
        raise RunFolderError(folder, "not a JSON object")
    return cfg


def run_policy_name(algo: str, variant: str | None = None) -> str:
    """The name a trained agent is reported under: ``rl-<algo>[-<variant>]``."""
    return f"rl-{algo}" + (f"-{variant}" if variant else "")


def algorithm_class(name: str):
    """The stable-baselines3 (or sb3-contrib) class of an algorithm name in ALGORITHMS."""
    if name not in ALGORITHMS:
        raise ParameterError("algo", name, "one of " + ", ".join(ALGORITHMS))
    module, cls = ALGORITHMS[name]
    return getattr(importlib.import_module(module), cls)


def algorithm_of(path: str | Path) -> str:
    """The algorithm a stable-baselines3 zip was saved by, from its metadata (the policy
    class's module; PPO, A2C and TRPO share one and differ by their hyperparameters)."""
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
        module = str(data["policy_class"].get("__module__", ""))
    except (OSError, KeyError, ValueError, AttributeError, zipfile.BadZipFile) as err:
        raise ValueError(f"policy = {str(path)!r} is invalid: not a stable-baselines3 model "
                         f"file ({type(err).__name__}: {err})") from None
    for key, algo in (("recurrent", "ppo_lstm"), ("tqc", "tqc"), ("crossq", "crossq"),
                      (".sac.", "sac"), (".td3.", "td3")):
        if key in module:
            return algo
    if module.endswith("common.policies"):
        return "ppo" if "clip_range" in data else "trpo" if "cg_max_steps" in data else "a2c"
    raise ValueError(f"policy = {str(path)!r} is invalid: a model of an algorithm this "
                     f"evaluation does not run ({module}); valid: "
                     + ", ".join(a.upper() for a in ALGORITHMS))


def load_model(path: str | Path, algo: str | None = None):
    """A saved model, by the algorithm named in its metadata (or ``algo``), on the CPU."""
    algo = algo or algorithm_of(path)
    if algo not in ALGORITHMS:
        raise ParameterError("algo", algo, "one of " + ", ".join(ALGORITHMS))
    module, cls = ALGORITHMS[algo]
    try:
        algorithm = algorithm_class(algo)
    except ImportError:
        raise ValueError(f"policy = {str(path)!r} needs {module} (pip install "
                         f"\"nes-env[train]\")") from None
    try:
        return algorithm.load(path, device="cpu")
    except Exception as err:  # a truncated or foreign file: one line
        raise ValueError(f"policy = {str(path)!r} is invalid: {cls} could not load it "
                         f"({type(err).__name__}: {str(err)[:200]})") from None


def load_normaliser(path: Path):
    """The observation normalisation of a run (a pickled VecNormalize), or None."""
    if not path.exists():
        return None
    try:
        with path.open("rb") as f:
            norm = pickle.load(f)
    except Exception as err:
        raise ValueError(f"{path}: not a VecNormalize file ({type(err).__name__})") from None
    return norm if getattr(norm, "norm_obs", False) else None


def actor_entries(model) -> int:
    """How many entries of its input a model's actor reads: all of them, or the first
    ``actor_inputs`` of an asymmetric actor-critic (the rest are the critic's)."""
    n = int(np.prod(model.observation_space.shape))
    return int(getattr(model.policy, "actor_inputs", None) or n)


def _acting(model, norm, name: str, frame_stack: int = 1):
    """The deterministic batch policy of a model: memoryless, on stacked observations
    (``frame_stack`` > 1, as VecFrameStack fed it in training) or recurrent (an LSTM)."""
    normalise = norm.normalize_obs if norm is not None else None
    if is_recurrent(model):
        if frame_stack != 1:
            raise ParameterError("frame_stack", frame_stack, "1 for a recurrent policy (its "
                                 "LSTM is its memory)")
        return RecurrentActor(model, normalise, name)
    forward = deterministic_actor(model)  # = model.predict(..., deterministic=True)[0]
    n_input = actor_entries(model)
    privileged = int(np.prod(model.observation_space.shape)) - n_input
    if privileged:  # an asymmetric actor-critic: the actor never reads the critic's entries
        actor_forward = forward

        def forward(obs):
            obs = np.asarray(obs, dtype=np.float32)
            pad = np.zeros((*obs.shape[:-1], privileged), dtype=np.float32)
            return actor_forward(np.concatenate([obs, pad], axis=-1))

    def act(obs):
        obs = np.asarray(obs, dtype=np.float32)
        return forward(normalise(obs) if normalise is not None else obs)

    act.__name__ = name
    if frame_stack == 1:
        return act
    if n_input % frame_stack:
        raise ParameterError("frame_stack", frame_stack, f"a divisor of the model's "
                             f"observation size {n_input}")
    # each observation normalised before it is stacked (VecNormalize sits below VecFrameStack)
    return FrameStackActor(forward, frame_stack, n_input // frame_stack, name, normalise)


def policy_from_model(model, norm, name: str, env_id: str, env_kwargs: dict,
                      note: str = "", frame_stack: int = 1) -> ResolvedPolicy:
    """A loaded SB3 ``model`` acting deterministically in ``env_id`` with ``env_kwargs``,
    its observations normalised by ``norm`` (a VecNormalize, or None) and stacked
    ``frame_stack`` deep if it was trained so: what a run folder resolves to, and what
    training evaluates its current model as. A recurrent model (an LSTM) or a stacked one is
    a stateful policy (:mod:`nes_env.sb3.memory`)."""
    act = _acting(model, norm, name, frame_stack)
    if env_id in DESIGN_VERSIONS:
        return ResolvedPolicy(name, "design", DesignPolicy(act, name), env_id, env_kwargs, note)
    return ResolvedPolicy(name, "semi-active", act, env_id, env_kwargs, note)
