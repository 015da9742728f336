"""Train an RL agent that tunes (or designs) the NES, then compare it with every baseline.

``python train.py`` calls :func:`main`. A run lives in its own folder (never overwritten
without ``--overwrite``): ``config.json`` (the resolved configuration), ``progress.csv``
(SB3 training curves with the env's reward terms and NES settings), ``monitor.csv``,
``evaluations.csv`` (train-suite evaluations), ``checkpoints/``, ``model.zip``,
``best_model.zip`` (best on the train suite), ``vecnormalize.pkl`` when normalising,
``results.json``, ``results.md``, ``learning_curve.png``, ``comparison.png``,
``timeseries.png`` and ``rollouts.rrd``.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from nes_env.params import ParameterError

from .config import ALGOS, ENV_IDS, RunConfig, build_config, resolve_env_kwargs

__all__ = ["build_parser", "main", "train"]


def _algo_class(name: str):
    from stable_baselines3 import PPO, SAC, TD3

    return {"ppo": PPO, "sac": SAC, "td3": TD3}[name]


def make_vec_env(cfg: RunConfig, run_dir: Path):
    """The training VecEnv: the native vector env through the SB3 adapter (semi-active),
    or a DummyVecEnv of design envs; monitored, seeded, optionally normalised."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

    import nes_env  # noqa: F401  (registers the ids)
    from nes_env.envs.design import AirfoilNESDesignEnv
    from nes_env.envs.sb3 import SB3VecEnv

    env_kwargs = resolve_env_kwargs(cfg.env_kwargs)
    if cfg.env == "semi-active":
        venv = SB3VecEnv(gym.make_vec(cfg.env_id, num_envs=cfg.n_envs, **env_kwargs))
    else:
        venv = DummyVecEnv([lambda: AirfoilNESDesignEnv(**env_kwargs)] * cfg.n_envs)
    venv = VecMonitor(venv, filename=str(run_dir / "monitor.csv"))
    venv.seed(cfg.seed)
    if cfg.normalize:
        venv = VecNormalize(venv, gamma=float(cfg.algo_kwargs.get("gamma", 0.99)),
                            **cfg.normalize)
    return venv


def policy_function(model, venv):
    """Deterministic actions for a batch of raw observations (normalised if the run does)."""
    from stable_baselines3.common.vec_env import VecNormalize

    norm = venv if isinstance(venv, VecNormalize) and venv.norm_obs else None

    def act(obs):
        return model.predict(norm.normalize_obs(obs) if norm else obs, deterministic=True)[0]

    return act


def _evaluate(cfg: RunConfig, model, venv, suite: str, name: str, keep: bool = False):
    from baselines.evaluate import DesignPolicy, evaluate

    act = policy_function(model, venv)
    policy = DesignPolicy(act, name) if cfg.env == "design" else act
    return evaluate(policy, suite, env_kwargs=resolve_env_kwargs(cfg.env_kwargs),
                    env_id=cfg.env_id, name=name, keep_rollouts=keep)


def _new_model(cfg: RunConfig, venv):
    kwargs = dict(cfg.algo_kwargs)
    if cfg.action_noise:
        from stable_baselines3.common.noise import NormalActionNoise

        k = venv.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(k),
                                                   float(cfg.action_noise["sigma"]) * np.ones(k))
    if cfg.algo == "ppo" and "n_steps" in kwargs:
        kwargs["n_steps"] = int(kwargs["n_steps"])
    return _algo_class(cfg.algo)(cfg.policy, venv, seed=cfg.seed, device=cfg.device, verbose=0,
                                 **kwargs)


def latest_checkpoint(run_dir: Path) -> tuple[Path, int] | None:
    best = None
    for p in (run_dir / "checkpoints").glob("model_*_steps.zip"):
        m = re.fullmatch(r"model_(\d+)_steps\.zip", p.name)
        if m and (best is None or int(m.group(1)) > best[1]):
            best = (p, int(m.group(1)))
    return best


def train(cfg: RunConfig, run_dir: Path, *, resume: bool = False, progress: bool = True) -> dict:
    """Train (or resume), then evaluate and write every output. Returns results.json's dict."""
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    from .callbacks import EnvTermsLogger, SuiteEvalCallback

    t0 = time.perf_counter()
    venv = make_vec_env(cfg, run_dir)
    cls = _algo_class(cfg.algo)
    start_steps = 0
    if resume:
        found = latest_checkpoint(run_dir)
        if found is None:
            raise ParameterError("resume", str(run_dir), "a run folder with a checkpoint")
        ckpt, start_steps = found
        vec_stats = run_dir / "checkpoints" / f"model_vecnormalize_{start_steps}_steps.pkl"
        if isinstance(venv, VecNormalize) and vec_stats.exists():
            venv = VecNormalize.load(str(vec_stats), venv.venv)
        model = cls.load(ckpt, env=venv, device=cfg.device)
        buffer = run_dir / "checkpoints" / f"model_replay_buffer_{start_steps}_steps.pkl"
        if buffer.exists() and hasattr(model, "load_replay_buffer"):
            model.load_replay_buffer(buffer)
        start_steps = model.num_timesteps
    else:
        model = _new_model(cfg, venv)
    model.set_logger(configure(str(run_dir), ["csv"]))

    def save_stats(path: Path) -> None:
        if isinstance(venv, VecNormalize):
            venv.save(str(path))

    evaluator = SuiteEvalCallback(
        lambda m: _evaluate(cfg, m, venv, "train", "rl"), run_dir, cfg.eval_freq, save_stats)
    callbacks = CallbackList([
        EnvTermsLogger(), evaluator,
        CheckpointCallback(max(1, cfg.checkpoint_freq // cfg.n_envs), str(run_dir / "checkpoints"),
                           name_prefix="model", save_replay_buffer=cfg.algo != "ppo",
                           save_vecnormalize=True)])
    remaining = cfg.n_timesteps - model.num_timesteps
    if remaining > 0:
        model.learn(remaining, callback=callbacks, progress_bar=progress,
                    reset_num_timesteps=not resume)
    model.save(run_dir / "model.zip")
    save_stats(run_dir / "vecnormalize.pkl")
    if not (run_dir / "best_model.zip").exists():
        evaluator.init_callback(model)
        evaluator.run_eval()
    train_seconds = time.perf_counter() - t0
    return report(cfg, run_dir, venv, start_steps, train_seconds, progress)


def report(cfg: RunConfig, run_dir: Path, venv, start_steps: int, train_seconds: float,
           progress: bool) -> dict:
    """Evaluate the best model and every baseline on the test suite; write the outputs."""
    from tqdm.auto import tqdm

    from baselines.configs import all_config_names
    from baselines.evaluate import evaluate, record_evaluations
    from baselines.report import comparison_chart, write_json
    from .report import learning_curve, paired_difference, results_markdown, timeseries_plot

    t0 = time.perf_counter()
    best = _algo_class(cfg.algo).load(run_dir / "best_model.zip", device=cfg.device)
    stats_path = run_dir / "best_vecnormalize.pkl"
    if stats_path.exists():
        from stable_baselines3.common.vec_env import VecNormalize

        venv = VecNormalize.load(str(stats_path), venv.venv)
    names = all_config_names()
    evals = []
    bar = tqdm(total=len(names) + 1, desc="evaluating on the test suite", disable=not progress)
    rl = _evaluate(cfg, best, venv, "test", f"rl-{cfg.algo}", keep=True)
    bar.update()
    for name in names:
        evals.append(evaluate(name, "test", keep_rollouts=True))
        bar.update()
    bar.close()
    passive = [e for e in evals if e.policy != "no-nes"]
    best_passive = max(passive, key=lambda e: e.aggregate["return"]["mean"])
    none = next(e for e in evals if e.policy == "no-nes")
    improvement = paired_difference(rl, best_passive)
    vs_none = paired_difference(rl, none)
    header = (f"# {cfg.algo.upper()} on `{cfg.env_id}` (seed {cfg.seed}, "
              f"{cfg.n_timesteps} steps, {cfg.n_envs} envs) vs the passive baselines")
    (run_dir / "results.md").write_text(results_markdown(rl, evals, improvement, vs_none,
                                                         header))
    write_json(run_dir / "evaluations_test.json", [rl, *evals])
    learning_curve(run_dir, run_dir / "learning_curve.png")
    comparison_chart(run_dir / "comparison.png", [rl, *evals])
    _, scenario = timeseries_plot(rl, best_passive, run_dir / "timeseries.png")
    record_evaluations(run_dir / "rollouts.rrd", [rl, best_passive], overwrite=True)
    results = {
        "config": cfg.as_dict(), "policy_evaluated": "best_model.zip",
        "resumed_from_step": start_steps,
        "train_seconds": round(train_seconds, 1),
        "report_seconds": round(time.perf_counter() - t0, 1),
        "rl": rl.aggregate, "best_passive": best_passive.policy,
        "improvement_over_best_passive": improvement, "improvement_over_no_nes": vs_none,
        "baselines": {e.policy: e.aggregate for e in evals},
        "timeseries_scenario": scenario,
    }
    (run_dir / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    return results


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="train.py", description=__doc__.splitlines()[0])
    p.add_argument("--algo", choices=ALGOS, default=None,
                   help="default: ppo for the semi-active env, sac for the design env")
    p.add_argument("--env", choices=sorted(ENV_IDS), default="semi-active",
                   help="semi-active (nes_env/AirfoilNES-v0) or design (AirfoilNESDesign-v0)")
    p.add_argument("--timesteps", type=int, default=None, help="override n_timesteps")
    p.add_argument("--n-envs", type=int, default=None, help="override n_envs")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="cpu", help="torch device (default cpu)")
    p.add_argument("--run-dir", default=None, help="default: runs/<algo>-<env>-seed<seed>")
    p.add_argument("--resume", metavar="RUN_DIR", default=None,
                   help="continue an interrupted run from its last checkpoint")
    p.add_argument("--quick", action="store_true", help="end-to-end smoke run (< 2 min)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing run folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.resume:
            run_dir = Path(args.resume)
            cfg_path = run_dir / "config.json"
            if not cfg_path.exists():
                raise ParameterError("resume", args.resume, "a run folder with config.json")
            cfg = RunConfig.from_dict(json.loads(cfg_path.read_text()))
            resume = True
        else:
            cfg = build_config(algo=args.algo, env=args.env, seed=args.seed, device=args.device,
                               timesteps=args.timesteps, n_envs=args.n_envs, quick=args.quick)
            default = f"runs/{cfg.algo}-{cfg.env}-seed{cfg.seed}" + ("-quick" if args.quick else "")
            run_dir = Path(args.run_dir or default)
            if run_dir.exists() and any(run_dir.iterdir()):
                if not args.overwrite:
                    raise FileExistsError(f"{run_dir} exists: pass --overwrite to replace it, "
                                          f"or --resume {run_dir} to continue it")
                shutil.rmtree(run_dir)
            run_dir.mkdir(parents=True, exist_ok=True)
            (run_dir / "config.json").write_text(json.dumps(cfg.as_dict(), indent=1) + "\n")
            resume = False
        t0 = time.perf_counter()
        results = train(cfg, run_dir, resume=resume, progress=not args.no_progress)
    except (ParameterError, FileExistsError) as err:
        print(f"train.py: error: {err}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - t0
    results["wall_seconds"] = round(wall, 1)
    (run_dir / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    print((run_dir / "results.md").read_text())
    print(f"wall time {wall:.0f} s; outputs in {run_dir}/")
    return 0
