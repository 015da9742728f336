"""Train an RL agent that tunes (or designs) the NES, then compare it with every baseline.

:func:`train` trains and reports one run; the ``train`` command (``python train.py``,
``nes-env train``: :mod:`nes_env.cli.train`) parses its options. A run lives in its own
folder (:mod:`training.rundir`;
never replaced without ``--overwrite``, and then only a folder train.py made):
``config.json`` (the resolved configuration), ``progress.csv`` (SB3 training curves with the
env's reward terms, device and NES settings), ``monitor.csv``, ``evaluations.csv``
(train-suite evaluations), ``checkpoints/``, ``model.zip``, ``best_model.zip`` (best on the
train suite), ``vecnormalize.pkl`` when normalising, ``results.json``, ``results.md``,
``learning_curve.png``, ``comparison.png``, ``timeseries.png`` and ``rollouts.rrd``.
Every output is written whole (temporary file, then rename).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from nes_env.files import atomic_output, write_text
from nes_env.params import ParameterError
from nes_env.sb3.models import RUN_CONFIG, algorithm_class, policy_from_model

from .config import RunConfig, resolve_env_kwargs
from .imitation import PAIRS_FILE
from .rundir import latest_checkpoint

SOURCES_FILE = "imitation/sources.json"  # a distilled run's pooled runs and their pairs' digests

__all__ = ["Interrupted", "agent_view", "make_vec_env", "normaliser_of", "pin_torch_threads",
           "train", "train_run"]


class Interrupted(Exception):
    """Training stopped by the user; the message says what was saved and how to resume."""


def pin_torch_threads(n: int) -> None:
    """Run torch on exactly ``n`` intra-op threads and one inter-op thread.

    torch's float32 reductions (matrix products, sums in the losses) split their work by
    its thread count, which by default follows ``OMP_NUM_THREADS`` or the cores: two runs
    of the same command on differently loaded machines then differ at 1e-8 after one
    update and in policy after millions of steps. A fixed count removes that; the env's
    compiled kernels need nothing (each row of a batch is computed alone, whatever the
    number of threads). The inter-op count can only be set before torch first uses it; a
    process that already did keeps its own (it is not used by the small MLPs trained here).
    """
    import torch

    torch.set_num_threads(int(n))  # kept so by callbacks.PinnedTorchThreads
    if torch.get_num_interop_threads() != 1:
        try:
            torch.set_num_interop_threads(1)
        except RuntimeError:
            pass


def make_vec_env(cfg: RunConfig, run_dir: Path, resume: bool = False):
    """The training VecEnv: the native vector env through the SB3 adapter (semi-active),
    or a DummyVecEnv of design envs; monitored, seeded, optionally normalised."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import nes_env  # noqa: F401  (registers the ids)
    from nes_env.sb3.vec_env import SB3VecEnv

    from .callbacks import appending_monitor

    env_kwargs = resolve_env_kwargs(cfg.env_kwargs)
    wrapper = _wrapper_class(cfg.env_wrapper)
    if cfg.env == "semi-active":
        if wrapper is not None:
            raise ParameterError("env_wrapper", cfg.env_wrapper, "none for the semi-active env "
                                 "(trained through the native vector env)")
        venv = SB3VecEnv(gym.make_vec(cfg.env_id, num_envs=cfg.n_envs, **env_kwargs))
    else:
        def make():
            env = gym.make(cfg.env_id, **env_kwargs).unwrapped
            return wrapper(env) if wrapper is not None else env

        venv = DummyVecEnv([make] * cfg.n_envs)
    venv = appending_monitor(venv, run_dir / "monitor.csv", resume)
    venv.seed(cfg.seed)
    if cfg.normalize is not None:
        venv = VecNormalize(venv, gamma=float(cfg.algo_kwargs.get("gamma", 0.99)),
                            **cfg.normalize)
    return agent_view(cfg, venv)


def agent_view(cfg: RunConfig, venv):
    """What the model is fed, above the normalisation (the zoo's order): the last
    ``frame_stack`` observations (VecFrameStack), then, for an asymmetric actor-critic, the
    exact state appended for its critic (PrivilegedState)."""
    if cfg.frame_stack > 1:
        from stable_baselines3.common.vec_env import VecFrameStack

        if cfg.env != "semi-active":
            raise ParameterError("frame_stack", cfg.frame_stack, "1 for the design env (its "
                                 "episodes are one step long: there is nothing to remember)")
        venv = VecFrameStack(venv, cfg.frame_stack)
    if cfg.privileged_critic:
        from nes_env.sb3.asymmetric import PrivilegedState

        venv = PrivilegedState(venv)
    return venv


def normaliser_of(venv):
    """The VecNormalize of a training VecEnv (below its frame stack), or None."""
    from stable_baselines3.common.vec_env import unwrap_vec_normalize

    return unwrap_vec_normalize(venv)


def _wrapper_class(name: str | None):
    """The env wrapper a hyperparameter entry names ("module.Class", as rl_zoo3 does)."""
    if name is None:
        return None
    import importlib

    module, _, cls = str(name).rpartition(".")
    try:
        return getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError, ValueError):
        raise ParameterError("env_wrapper", name, "a class as module.Class") from None


def _evaluate(cfg: RunConfig, model, venv, suite: str, name: str, keep: bool = False):
    from nes_env.evaluation.evaluate import evaluate

    norm = normaliser_of(venv)
    norm = norm if norm is not None and norm.norm_obs else None
    policy = policy_from_model(model, norm, name, cfg.env_id,
                               resolve_env_kwargs(cfg.env_kwargs), frame_stack=cfg.frame_stack)
    return evaluate(policy, suite, keep_rollouts=keep)


def _new_model(cfg: RunConfig, venv):
    kwargs = dict(cfg.algo_kwargs)
    if cfg.action_noise:
        from stable_baselines3.common.noise import NormalActionNoise

        k = venv.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(k),
                                                   float(cfg.action_noise["sigma"]) * np.ones(k))
    if cfg.algo in ("ppo", "ppo_lstm") and "n_steps" in kwargs:
        kwargs["n_steps"] = int(kwargs["n_steps"])
    policy = cfg.policy
    if cfg.imitation and cfg.imitation["inputs"] != "raw":
        # the student's input scaling, fixed from the teacher's data
        from nes_env.sb3.features import Standardized, SymlogStandardized

        extractor = {"standardized": Standardized,
                     "symlog": SymlogStandardized}[cfg.imitation["inputs"]]
        kwargs["policy_kwargs"] = {**(kwargs.get("policy_kwargs") or {}),
                                   "features_extractor_class": extractor}
    if cfg.privileged_critic:  # the actor reads what the env observes, the critic all
        from nes_env.sb3.asymmetric import N_PRIVILEGED, AsymmetricPolicy

        policy = AsymmetricPolicy
        kwargs["policy_kwargs"] = {**(kwargs.get("policy_kwargs") or {}), "actor_inputs":
                                   venv.observation_space.shape[0] - N_PRIVILEGED}
    return algorithm_class(cfg.algo)(policy, venv, seed=cfg.seed, device=cfg.device,
                                     verbose=0, **kwargs)


def _load_checkpoint(cfg: RunConfig, run_dir: Path, venv):
    """The newest checkpoint with its normalisation and replay buffer; (model, venv)."""
    from stable_baselines3.common.vec_env import VecNormalize

    found = latest_checkpoint(run_dir)
    if found is None:
        raise ParameterError("resume", str(run_dir), "a run folder with a checkpoint")
    ckpt, steps = found
    ck = run_dir / "checkpoints"
    try:
        stats = ck / f"model_vecnormalize_{steps}_steps.pkl"
        norm = normaliser_of(venv)
        if norm is not None and stats.exists():
            venv = agent_view(cfg, VecNormalize.load(str(stats), norm.venv))
        model = algorithm_class(cfg.algo).load(ckpt, env=venv, device=cfg.device)
        buffer = ck / f"model_replay_buffer_{steps}_steps.pkl"
        if buffer.exists() and hasattr(model, "load_replay_buffer"):
            model.load_replay_buffer(buffer)
    except Exception as err:  # a truncated or foreign checkpoint: one line
        raise ParameterError("resume", str(ckpt), f"a readable checkpoint "
                             f"({type(err).__name__}: {str(err)[:160]})") from None
    return model, venv


def train(cfg: RunConfig, run_dir: Path, *, resume: bool = False, progress: bool = True) -> dict:
    """Train (or resume), then evaluate and write every output. Returns results.json's dict."""
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.logger import Logger

    from .callbacks import (
        AppendingCSVOutputFormat,
        EnvTermsLogger,
        PinnedTorchThreads,
        SuiteEvalCallback,
    )
    from .report import report

    t0 = time.perf_counter()
    pin_torch_threads(cfg.torch_threads)
    if not (run_dir / RUN_CONFIG).exists():  # what the run folder is (the report reads it)
        cfg.write(run_dir)
    venv = make_vec_env(cfg, run_dir, resume)
    start_steps = 0
    pairs = None  # the teacher's (inputs, labels), for a fine-tuning that keeps them near
    if resume:
        model, venv = _load_checkpoint(cfg, run_dir, venv)
        start_steps = model.num_timesteps
    else:
        model = _new_model(cfg, venv)
        if cfg.imitation:
            pairs = _imitate(cfg, run_dir, model, progress)
    model.set_logger(Logger(str(run_dir), [AppendingCSVOutputFormat(
        str(run_dir / "progress.csv"))]))

    def save_stats(path: Path) -> None:
        norm = normaliser_of(venv)
        if norm is not None:
            with atomic_output(path, overwrite=True) as tmp:
                norm.save(str(tmp))

    evaluator = SuiteEvalCallback(
        lambda m: _evaluate(cfg, m, venv, "train", "rl"), run_dir, cfg.eval_freq, save_stats)
    checkpoints = CheckpointCallback(max(1, cfg.checkpoint_freq // cfg.n_envs),
                                     str(run_dir / "checkpoints"), name_prefix="model",
                                     save_replay_buffer=cfg.algo not in ("ppo", "a2c"),
                                     save_vecnormalize=True)
    if cfg.imitation and not resume:  # the taught model is the first candidate for best
        evaluator.init_callback(model)
        evaluator.run_eval()
    remaining = cfg.n_timesteps - model.num_timesteps
    if remaining > 0:
        callbacks = [PinnedTorchThreads(cfg.torch_threads), EnvTermsLogger(), evaluator,
                     checkpoints, *_fine_tuning(cfg, run_dir, pairs)]
        try:
            model.learn(remaining, callback=CallbackList(callbacks),
                        progress_bar=progress, reset_num_timesteps=not resume)
        except KeyboardInterrupt:
            _save_checkpoint(run_dir, model, checkpoints.save_replay_buffer)
            raise Interrupted(f"interrupted at step {model.num_timesteps:,}: saved "
                              f"{run_dir}/checkpoints/model_{model.num_timesteps}_steps.zip; "
                              f"continue with: python train.py --resume {run_dir}") from None
    with atomic_output(run_dir / "model.zip", overwrite=True) as tmp:
        model.save(tmp)
    save_stats(run_dir / "vecnormalize.pkl")
    if not (run_dir / "best_model.zip").exists():
        evaluator.init_callback(model)
        evaluator.run_eval()
    train_seconds = time.perf_counter() - t0
    try:
        return report(cfg, run_dir, start_steps, train_seconds, progress)
    except KeyboardInterrupt:
        raise Interrupted(f"interrupted while evaluating: the trained model is saved in "
                          f"{run_dir}; write the report with: python train.py --resume "
                          f"{run_dir}") from None


def _fine_tuning(cfg: RunConfig, run_dir: Path, pairs) -> list:
    """The TaughtFineTuning callback of a taught run whose ``imitation`` asks for a critic
    warm-up or cloning steps (none otherwise); a resumed run reads the pairs back."""
    spec = cfg.imitation or {}
    warmup, steps = spec.get("critic_warmup", 0), spec.get("cloning_steps", 0)
    if not (warmup or steps):
        return []
    from .callbacks import TaughtFineTuning

    if pairs is None and steps:
        try:
            with np.load(run_dir / PAIRS_FILE) as f:
                pairs = (f["observations"], f["actions"])
        except (OSError, KeyError, ValueError) as err:
            raise ParameterError("resume", str(run_dir / PAIRS_FILE), "the teacher's pairs "
                                 f"of a run with cloning steps ({type(err).__name__})") from None
    obs, actions = pairs if pairs is not None else (np.empty((0, 1)), np.empty((0, 1)))
    return [TaughtFineTuning(warmup, steps, obs, actions, spec["batch_size"], cfg.seed)]


def _imitate(cfg: RunConfig, run_dir: Path, model, progress: bool):
    """Teach the new model its teacher's actions (:mod:`training.imitation`), write
    ``imitation.csv`` (a row per round), the student after each round
    (``imitation/round<r>.zip``: the rounds' ablation from one run, since a run of R rounds
    is every shorter one's prefix bit for bit), every pair taught with its time since reset
    (``imitation/pairs.npz``) and a checkpoint at step 0, so that an interrupted run
    resumes with the taught model, not a new one. With ``pairs_from`` no teacher flies: the
    student is fitted to the pooled pairs of those runs (:func:`training.imitation.distil`),
    which ``imitation/sources.json`` names with their SHA-256, then flies ``dagger_rounds``
    rounds labelled by the teacher. Returns (inputs, labels) taught."""
    from .imitation import Imitation, distil, imitate, pooled_pairs

    rows = []
    (run_dir / "imitation").mkdir(exist_ok=True)

    def log(row: dict) -> None:
        rows.append(row)
        header = ",".join(row)
        lines = [",".join("" if v is None else str(v) for v in r.values()) for r in rows]
        write_text(run_dir / "imitation.csv", "\n".join([header, *lines]) + "\n",
                   overwrite=True)
        with atomic_output(run_dir / "imitation" / f"round{row['round']}.zip",
                           overwrite=True) as tmp:
            model.save(tmp)
        if progress:
            print(f"imitation round {row['round']} ({row['flown_by']} flew): "
                  f"{row['pairs']:,} pairs, loss {row['loss']:.4g}, {row['seconds']} s",
                  flush=True)

    spec = Imitation.from_dict(cfg.imitation)
    env_kwargs = resolve_env_kwargs(cfg.env_kwargs)
    if spec.pairs_from is not None:  # no teacher: the pairs of taught runs, pooled
        pool = pooled_pairs(spec, cfg.env_id, env_kwargs, cfg.frame_stack)
        fed = model.observation_space.shape[0]
        if pool.observations.shape[1] != fed:
            raise ParameterError("imitation.pairs_from", list(spec.pairs_from),
                                 f"taught runs of this run's inputs ({fed} entries; theirs "
                                 f"{pool.observations.shape[1]})")
        write_text(run_dir / SOURCES_FILE, json.dumps(pool.sources, indent=1) + "\n",
                   overwrite=True)
        taught = distil(model, spec, pool, cfg.seed, log, cfg.torch_threads)
        if spec.dagger_rounds:  # the pooled student flies, its teacher labels
            taught = imitate(model, spec, cfg.env_id, env_kwargs, cfg.seed, log,
                             cfg.torch_threads, cfg.frame_stack, pooled=taught)
    else:
        taught = imitate(model, spec, cfg.env_id, env_kwargs, cfg.seed, log,
                         cfg.torch_threads, cfg.frame_stack)
    pin_torch_threads(cfg.torch_threads)
    with atomic_output(run_dir / PAIRS_FILE, overwrite=True) as tmp:
        np.savez(tmp, observations=taught.observations, actions=taught.actions,
                 since_reset=taught.since_reset)
    _save_checkpoint(run_dir, model, False)
    return taught.observations, taught.actions


def train_run(cfg: RunConfig, run_dir: Path, *, resume: bool = False, progress: bool = True
              ) -> dict:
    """:func:`train`, then ``results.json`` with the wall time, written last: a run folder
    with it is a finished run."""
    t0 = time.perf_counter()
    results = train(cfg, run_dir, resume=resume, progress=progress)
    results["wall_seconds"] = round(time.perf_counter() - t0, 1)
    write_text(run_dir / "results.json", json.dumps(results, indent=1) + "\n", overwrite=True)
    return results


def _save_checkpoint(run_dir: Path, model, save_replay_buffer: bool) -> None:
    """What the checkpoint callback saves, now: the model, its normalisation, its buffer
    (named as the callback names them, so --resume finds them)."""
    ck = run_dir / "checkpoints"
    ck.mkdir(exist_ok=True)
    n = model.num_timesteps
    with atomic_output(ck / f"model_{n}_steps.zip", overwrite=True) as tmp:
        model.save(tmp)
    if save_replay_buffer and getattr(model, "replay_buffer", None) is not None:
        with atomic_output(ck / f"model_replay_buffer_{n}_steps.pkl", overwrite=True) as tmp:
            model.save_replay_buffer(tmp)
    if model.get_vec_normalize_env() is not None:
        with atomic_output(ck / f"model_vecnormalize_{n}_steps.pkl", overwrite=True) as tmp:
            model.get_vec_normalize_env().save(str(tmp))
