"""Every kind of policy the evaluation protocol takes, resolved by name or file to one form
(:class:`~nes_env.envs.policy.ResolvedPolicy`):

- a passive NES (``NESParams``, a configuration name, a configuration ``.json``);
- a classical semi-active law (a name, a law ``.json``): :mod:`baselines.semi_active`;
- ``"mpc"``: model-predictive control with a perfect model, at its default settings
  (:mod:`baselines.mpc`; a yardstick: it knows the whole state);
- ``"clipped-optimal"`` (full state) and ``"clipped-optimal-sensors"`` (a Kalman filter on
  the accelerometers and the NES transducer): :mod:`baselines.clipped_optimal`;
- a training run folder (``train.py``'s, with ``config.json``): its best model, its
  observation normalisation, its env id and keywords, its memory (a frame stack, an LSTM),
  so it scores what ``results.md`` says; a model saved in it or in its ``checkpoints/`` or
  ``imitation/`` folder, with the normalisation it acted with; or an rl_zoo3 experiment
  folder (``logs/<algo>/<env>_<n>``), read the same way;
- a bare stable-baselines3 ``.zip`` (PPO, A2C, SAC, TD3, TQC, TRPO, CrossQ, RecurrentPPO:
  named from the zip's own metadata), assumed to act in the current semi-active task with
  its default keywords and without normalisation, fed a stack of observations if its input
  is one (said in :attr:`ResolvedPolicy.note`);
- a Python callable ``obs -> action`` (semi-active) or a :class:`DesignPolicy`.
"""

from __future__ import annotations

from pathlib import Path

from nes_env.envs import SEMI_ACTIVE_ID
from nes_env.envs.policy import DesignPolicy, ResolvedPolicy, as_policy
from nes_env.params import NESParams, ParameterError
from nes_env.sb3.models import (
    ALGORITHMS,
    RUN_CONFIG,
    actor_entries,
    load_model,
    load_normaliser,
    policy_from_model,
    read_run_config,
    run_policy_name,
)

from .configs import env_keywords, load_config, named_config

__all__ = ["CONTROLLERS", "REPORTED_CONTROLLERS", "DesignPolicy", "ResolvedPolicy",
           "baseline_names", "resolve_policy"]


def _run_folder(run_dir: Path, model_path: Path | None = None,
                normalisation: Path | None = None) -> ResolvedPolicy:
    """A train.py run folder: its best model (or ``model_path``), normalisation, env."""
    cfg = read_run_config(run_dir)  # a RunFolderError (a ValueError) names the file
    try:
        algo, env_id = str(cfg["algo"]), str(cfg["env_id"])
        env_kwargs = env_keywords(cfg.get("env_kwargs") or {})
        name = run_policy_name(algo, cfg.get("variant"))
        frame_stack = int(cfg.get("frame_stack") or 1)
    except (OSError, ValueError, TypeError, KeyError) as err:
        raise ValueError(f"{run_dir}/{RUN_CONFIG}: not a run configuration "
                         f"({type(err).__name__}: {err})") from None
    if model_path is None:
        model_path = run_dir / "best_model.zip"
    stats = normalisation or run_dir / ("best_vecnormalize.pkl" if model_path.name ==
                                        "best_model.zip" else "vecnormalize.pkl")
    if not model_path.exists():
        raise ParameterError("policy", str(run_dir), "a run folder with best_model.zip")
    model = load_model(model_path, algo)
    return policy_from_model(model, load_normaliser(stats), name, env_id, env_kwargs, "",
                             frame_stack)


# a run folder's subfolders of models saved during training: SB3's checkpoints
# (``model_<N>_steps.zip``) and the imitation's students (``round<r>.zip``)
SAVED_MODELS = ("checkpoints", "imitation")


def _saved_normaliser(path: Path) -> Path:
    """The observation normalisation a model saved during training acted with: its
    checkpoint's (``model_vecnormalize_<N>_steps.pkl``); an imitation round's, that of the
    step-0 checkpoint (the teaching changes no statistics)."""
    if path.parent.name == "imitation":
        return path.parent.parent / "checkpoints" / "model_vecnormalize_0_steps.pkl"
    return path.with_name(path.name.replace("model_", "model_vecnormalize_", 1)
                          .replace(".zip", ".pkl"))


def _stack_depth(model, path: Path) -> int:
    """How many of the default task's observations a bare model takes as its input (1, or
    the depth of the frame stack it was trained with)."""
    from nes_env.envs import semi_active_kwargs
    from nes_env.tasks.config import EnvConfig
    from nes_env.tasks.observation import observation_layout

    n_task = len(observation_layout(EnvConfig.from_kwargs(**semi_active_kwargs(
        SEMI_ACTIVE_ID))))
    n_model = actor_entries(model) if model.observation_space.shape else 0
    if n_model < n_task or n_model % n_task:
        raise ParameterError("policy", str(path), f"a model of {SEMI_ACTIVE_ID}'s "
                             f"{n_task}-entry observation (or a stack of them); it takes "
                             f"{n_model} entries: give its run or rl_zoo3 folder")
    return n_model // n_task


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


def _is_zoo_folder(folder: Path) -> bool:
    return folder.is_dir() and any((p / "args.yml").is_file() for p in folder.iterdir()
                                   if p.is_dir())


def _zoo_folder(folder: Path, model_path: Path | None = None,
                normalisation: Path | None = None) -> ResolvedPolicy:
    """An rl_zoo3 experiment folder (``logs/<algo>/<env>_<n>``): its model (the best one if
    the zoo kept it, or ``model_path``), normalisation, env id and keywords."""
    try:
        sub = next(p for p in folder.iterdir() if (p / "args.yml").is_file())
        args = _zoo_yaml(sub / "args.yml")
        config = _zoo_yaml(sub / "config.yml") if (sub / "config.yml").exists() else {}
        algo, env_id = str(args["algo"]), str(args["env"])
        frame_stack = int(config.get("frame_stack") or 1)
    except (StopIteration, OSError, KeyError, ValueError) as err:
        raise ValueError(f"{folder}: not an rl_zoo3 experiment folder "
                         f"({type(err).__name__}: {err})") from None
    env_kwargs = env_keywords({**(config.get("env_kwargs") or {}),
                               **(args.get("env_kwargs") or {})})
    if model_path is None:
        model_path = folder / "best_model.zip"
        if not model_path.exists():
            model_path = folder / f"{sub.name}.zip"
    model = load_model(model_path, algo if algo in ALGORITHMS else None)
    norm = load_normaliser(normalisation or sub / "vecnormalize.pkl")
    return policy_from_model(model, norm, f"zoo-{algo}", env_id, env_kwargs,
                             frame_stack=frame_stack)


def _mpc():
    from .mpc import MPCController

    return MPCController()


def _clipped_optimal(observation: str):
    def make():
        from .clipped_optimal import ClippedOptimal
        from .mpc import mpc_placement

        extra = {"observation": "sensors"} if observation == "sensors" else {}
        return ClippedOptimal({**mpc_placement(), **extra})
    return make


# Controllers resolved by name (built on demand: their gains are designed at construction)
CONTROLLERS = {"mpc": _mpc, "clipped-optimal": _clipped_optimal("state"),
               "clipped-optimal-sensors": _clipped_optimal("sensors")}


# The controllers every report and comparison flies beside the named configurations (the
# MPC, a yardstick of minutes per suite, is flown by scripts/device_limits.py)
REPORTED_CONTROLLERS = ("clipped-optimal", "clipped-optimal-sensors")


def baseline_names() -> list[str]:
    """Every baseline a report compares with: the named configurations (passive NES, the
    laws) and the reported controllers."""
    from .configs import all_config_names

    return [*all_config_names(), *REPORTED_CONTROLLERS]


def _no_normalisation(normalisation) -> None:
    if normalisation is not None:
        raise ParameterError("normalization", str(normalisation), "given only with a model "
                             "(a run folder, an rl_zoo3 folder, a .zip)")


def resolve_policy(policy, normalisation: str | Path | None = None) -> ResolvedPolicy:
    """Any policy the evaluation takes (see the module docstring), resolved.
    ``normalisation``: a VecNormalize file for a model's observations (instead of the one
    its run or experiment folder holds)."""
    if isinstance(policy, ResolvedPolicy | NESParams | DesignPolicy) or (
            callable(policy) and not isinstance(policy, str | Path)):
        _no_normalisation(normalisation)
        return as_policy(policy)
    if str(policy) in CONTROLLERS:
        _no_normalisation(normalisation)
        return as_policy(CONTROLLERS[str(policy)]())
    path = Path(str(policy))
    norm_path = None
    if normalisation is not None:
        norm_path = Path(normalisation)
        if not norm_path.is_file():
            raise ParameterError("normalization", str(normalisation), "an existing "
                                 "VecNormalize file (vecnormalize.pkl)")
    if path.is_dir():
        if (path / RUN_CONFIG).exists():
            return _run_folder(path, normalisation=norm_path)
        if _is_zoo_folder(path):
            return _zoo_folder(path, normalisation=norm_path)
        raise ParameterError("policy", str(policy), "a train.py run folder (with config.json) "
                             "or an rl_zoo3 experiment folder")
    if path.suffix == ".zip":
        if not path.is_file():
            raise ParameterError("policy", str(policy), "an existing model file")
        if (path.parent / RUN_CONFIG).exists():  # a model inside its run folder
            return _run_folder(path.parent, path, norm_path)
        run = path.parent.parent
        if path.parent.name in SAVED_MODELS and (run / RUN_CONFIG).exists():
            return _run_folder(run, path, norm_path or _saved_normaliser(path))
        if _is_zoo_folder(path.parent):  # a model inside its rl_zoo3 experiment folder
            return _zoo_folder(path.parent, path, norm_path)
        beside = path.parent / "vecnormalize.pkl"
        norm_path = norm_path or (beside if beside.is_file() else None)
        said = (f"the observation normalisation of {norm_path}" if norm_path else
                "no observation normalisation")
        note = (f"{path.name}: no run or rl_zoo3 folder around it, so it is assumed to act in "
                f"{SEMI_ACTIVE_ID} with its default keywords and {said}")
        norm = load_normaliser(norm_path) if norm_path else None
        model = load_model(path)
        frame_stack = _stack_depth(model, path)
        if frame_stack > 1:
            note += (f"; its input is {frame_stack} of the task's observations, so it is fed "
                     f"the last {frame_stack} (a frame stack, as VecFrameStack)")
        return policy_from_model(model, norm, path.stem, SEMI_ACTIVE_ID, {}, note,
                                 frame_stack)
    _no_normalisation(normalisation)
    cfg = load_config(path) if path.suffix == ".json" else named_config(str(policy))
    if cfg["kind"] == "law":
        from .semi_active import law_from_config

        try:
            law = law_from_config(cfg)
        except ParameterError as err:  # a gain of the file: name both
            raise ValueError(f"{policy}: {err}") from None
        return ResolvedPolicy(cfg["name"], "semi-active", law, law.env_id,
                              dict(law.env_kwargs))
    return ResolvedPolicy(cfg["name"], "passive", cfg["nes"])
