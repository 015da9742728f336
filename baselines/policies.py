"""Every kind of policy the evaluation protocol takes, resolved to one form.

- a passive NES (``NESParams``, a configuration name, a configuration ``.json``);
- a classical semi-active law (a name, a law ``.json``): :mod:`baselines.semi_active`;
- a training run folder (``train.py``'s, with ``config.json``): its best model, its
  observation normalisation, its env id and keywords, so it scores what ``results.md``
  says; or an rl_zoo3 experiment folder (``logs/<algo>/<env>_<n>``), read the same way;
- a bare stable-baselines3 ``.zip`` (PPO, A2C, SAC, TD3, TQC, TRPO, CrossQ: named from the
  zip's own metadata), assumed to act in the current semi-active task with its default
  keywords and without normalisation (said in :attr:`ResolvedPolicy.note`);
- a Python callable ``obs -> action`` (semi-active) or a :class:`DesignPolicy`.
"""

from __future__ import annotations

import json
import pickle
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nes_env.envs import DESIGN_ID, DESIGN_VERSIONS, SEMI_ACTIVE_ID
from nes_env.params import NESParams, ParameterError

from .configs import env_keywords, load_config, named_config
from .suites import OUT_OF_LAB

__all__ = ["ALGORITHMS", "DesignPolicy", "ResolvedPolicy", "algorithm_of", "load_model",
           "policy_from_model", "resolve_policy"]

# name → (module, class): the algorithms rl_zoo3 trains that act on a Box action space.
ALGORITHMS = {"ppo": ("stable_baselines3", "PPO"), "a2c": ("stable_baselines3", "A2C"),
              "sac": ("stable_baselines3", "SAC"), "td3": ("stable_baselines3", "TD3"),
              "tqc": ("sb3_contrib", "TQC"), "trpo": ("sb3_contrib", "TRPO"),
              "crossq": ("sb3_contrib", "CrossQ")}


class DesignPolicy:
    """A policy for ``nes_env/AirfoilNESDesign-v0``: flight-condition observations (N, 6) →
    NES design actions (N, 4). Evaluated by flying each scenario with its chosen NES."""

    def __init__(self, fn: Callable[[np.ndarray], np.ndarray], name: str = "design-policy"):
        self.fn = fn
        self.__name__ = name

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.fn(obs)


@dataclass
class ResolvedPolicy:
    """A policy ready to evaluate: ``kind`` "passive" (``policy`` an NESParams), "design"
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
        spread and sensor noise it may have been trained with (a run is judged in the
        conditions of the suite or the caller, as every other policy; its observation and
        delay, its own sensor chain, stay)."""
        own = {k: v for k, v in self.env_kwargs.items() if k not in OUT_OF_LAB}
        return {**own, **(env_kwargs or {})}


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
    for key, algo in (("tqc", "tqc"), ("crossq", "crossq"), (".sac.", "sac"), (".td3.", "td3")):
        if key in module:
            return algo
    if module.endswith("common.policies"):
        return "ppo" if "clip_range" in data else "trpo" if "cg_max_steps" in data else "a2c"
    raise ValueError(f"policy = {str(path)!r} is invalid: a model of an algorithm this "
                     f"evaluation does not run ({module}); valid: "
                     + ", ".join(a.upper() for a in ALGORITHMS))


def load_model(path: str | Path, algo: str | None = None):
    """A saved model, by the algorithm named in its metadata (or ``algo``), on the CPU."""
    import importlib

    algo = algo or algorithm_of(path)
    if algo not in ALGORITHMS:
        raise ParameterError("algo", algo, "one of " + ", ".join(ALGORITHMS))
    module, cls = ALGORITHMS[algo]
    try:
        algorithm = getattr(importlib.import_module(module), cls)
    except ImportError:
        raise ValueError(f"policy = {str(path)!r} needs {module} (pip install "
                         f"\"nes-env[train]\")") from None
    try:
        return algorithm.load(path, device="cpu")
    except Exception as err:  # a truncated or foreign file: one line
        raise ValueError(f"policy = {str(path)!r} is invalid: {cls} could not load it "
                         f"({type(err).__name__}: {str(err)[:200]})") from None


def _normaliser(path: Path):
    """The observation normalisation of a run (a pickled VecNormalize), or None."""
    if not path.exists():
        return None
    try:
        with path.open("rb") as f:
            norm = pickle.load(f)
    except Exception as err:
        raise ValueError(f"{path}: not a VecNormalize file ({type(err).__name__})") from None
    return norm if getattr(norm, "norm_obs", False) else None


def _acting(model, norm, name: str):
    from .acting import deterministic_actor

    forward = deterministic_actor(model)  # = model.predict(..., deterministic=True)[0]

    def act(obs):
        obs = np.asarray(obs, dtype=np.float32)
        return forward(norm.normalize_obs(obs) if norm is not None else obs)

    act.__name__ = name
    return act


def policy_from_model(model, norm, name: str, env_id: str, env_kwargs: dict,
                      note: str = "") -> ResolvedPolicy:
    """A loaded SB3 ``model`` acting deterministically in ``env_id`` with ``env_kwargs``,
    its observations normalised by ``norm`` (a VecNormalize, or None): what a run folder
    resolves to, and what training evaluates its current model as."""
    act = _acting(model, norm, name)
    if env_id in DESIGN_VERSIONS:
        return ResolvedPolicy(name, "design", DesignPolicy(act, name), env_id, env_kwargs, note)
    return ResolvedPolicy(name, "semi-active", act, env_id, env_kwargs, note)


def _run_folder(run_dir: Path, model_path: Path | None = None) -> ResolvedPolicy:
    """A train.py run folder: its best model (or ``model_path``), normalisation, env."""
    try:
        cfg = json.loads((run_dir / "config.json").read_text())
        algo, env_id = str(cfg["algo"]), str(cfg["env_id"])
        env_kwargs = env_keywords(cfg.get("env_kwargs") or {})
        name = f"rl-{algo}" + (f"-{cfg['variant']}" if cfg.get("variant") else "")
    except (OSError, ValueError, TypeError, KeyError) as err:
        raise ValueError(f"{run_dir}/config.json: not a run configuration "
                         f"({type(err).__name__}: {err})") from None
    if model_path is None:
        model_path = run_dir / "best_model.zip"
    stats = run_dir / ("best_vecnormalize.pkl" if model_path.name == "best_model.zip"
                       else "vecnormalize.pkl")
    if not model_path.exists():
        raise ParameterError("policy", str(run_dir), "a run folder with best_model.zip")
    model = load_model(model_path, algo)
    return policy_from_model(model, _normaliser(stats), name, env_id, env_kwargs, "")


def _zoo_yaml(path: Path) -> dict:
    """An rl_zoo3 ``config.yml`` / ``args.yml`` (OrderedDicts written as pairs), safely."""
    import yaml

    class _Loader(yaml.SafeLoader):
        pass

    def ordered(loader, node):
        return dict(tuple(pair) for pair in loader.construct_sequence(node.value[0], deep=True))

    _Loader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict",
                            ordered)
    return yaml.load(path.read_text(), Loader=_Loader) or {}


def _zoo_folder(folder: Path) -> ResolvedPolicy:
    """An rl_zoo3 experiment folder (``logs/<algo>/<env>_<n>``): its model (the best one if
    the zoo kept it), normalisation, env id and keywords."""
    try:
        sub = next(p for p in folder.iterdir() if (p / "args.yml").is_file())
        args = _zoo_yaml(sub / "args.yml")
        config = _zoo_yaml(sub / "config.yml") if (sub / "config.yml").exists() else {}
        algo, env_id = str(args["algo"]), str(args["env"])
    except (StopIteration, OSError, KeyError, ValueError) as err:
        raise ValueError(f"{folder}: not an rl_zoo3 experiment folder "
                         f"({type(err).__name__}: {err})") from None
    env_kwargs = env_keywords({**(config.get("env_kwargs") or {}),
                               **(args.get("env_kwargs") or {})})
    model_path = folder / "best_model.zip"
    if not model_path.exists():
        model_path = folder / f"{sub.name}.zip"
    model = load_model(model_path, algo if algo in ALGORITHMS else None)
    return policy_from_model(model, _normaliser(sub / "vecnormalize.pkl"), f"zoo-{algo}",
                             env_id, env_kwargs)


def resolve_policy(policy) -> ResolvedPolicy:
    """Any policy the evaluation takes (see the module docstring), resolved."""
    if isinstance(policy, ResolvedPolicy):
        return policy
    if isinstance(policy, NESParams):
        return ResolvedPolicy(getattr(policy, "__name__", "custom-nes"), "passive", policy)
    if isinstance(policy, DesignPolicy):
        return ResolvedPolicy(policy.__name__, "design", policy, DESIGN_ID)
    if callable(policy) and not isinstance(policy, str | Path):
        from .semi_active import SemiActiveLaw

        if isinstance(policy, SemiActiveLaw):
            return ResolvedPolicy(policy.law, "semi-active", policy, policy.env_id,
                                  dict(policy.env_kwargs))
        return ResolvedPolicy(getattr(policy, "__name__", "callable"), "semi-active", policy)
    path = Path(str(policy))
    if path.is_dir():
        if (path / "config.json").exists():
            return _run_folder(path)
        if any((p / "args.yml").is_file() for p in path.iterdir() if p.is_dir()):
            return _zoo_folder(path)
        raise ParameterError("policy", str(policy), "a train.py run folder (with config.json) "
                             "or an rl_zoo3 experiment folder")
    if path.suffix == ".zip":
        if not path.is_file():
            raise ParameterError("policy", str(policy), "an existing model file")
        if (path.parent / "config.json").exists():  # a model inside its run folder
            return _run_folder(path.parent, path)
        note = (f"{path.name}: no run folder beside it, so it is assumed to act in "
                f"{SEMI_ACTIVE_ID} with its default keywords and no observation normalisation")
        return policy_from_model(load_model(path), None, path.stem, SEMI_ACTIVE_ID, {}, note)
    cfg = load_config(path) if path.suffix == ".json" else named_config(str(policy))
    if cfg["kind"] == "law":
        from .semi_active import law_from_config

        law = law_from_config(cfg)
        return ResolvedPolicy(cfg["name"], "semi-active", law, law.env_id,
                              dict(law.env_kwargs))
    return ResolvedPolicy(cfg["name"], "passive", cfg["nes"])
