"""train.py end to end (--quick), reload, resume and run-folder safety."""

import json

import numpy as np
import pytest

from training.run import latest_checkpoint, main

OUTPUTS = ("config.json", "progress.csv", "monitor.csv", "evaluations.csv", "model.zip",
           "best_model.zip", "vecnormalize.pkl", "results.json", "results.md",
           "learning_curve.png", "comparison.png", "timeseries.png", "rollouts.rrd")


pytestmark = pytest.mark.slow  # every test here trains (still run in CI)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("runs") / "ppo-quick"
    assert main(["--quick", "--no-progress", "--run-dir", str(run_dir)]) == 0
    return run_dir


def test_quick_run_writes_every_output(quick_run):
    for name in OUTPUTS:
        assert (quick_run / name).exists(), name
    assert list((quick_run / "checkpoints").glob("model_*_steps.zip"))
    results = json.loads((quick_run / "results.json").read_text())
    assert results["config"]["algo"] == "ppo" and results["config"]["quick"] is True
    assert set(results["baselines"]) >= {"no-nes", "paper-5pct-front", "tmd-5pct",
                                         "optimized-passive"}
    assert results["improvement_over_best_passive"]["n"] == 24
    assert results["wall_seconds"] > 0
    table = (quick_run / "results.md").read_text()
    assert "| rl-ppo |" in table and "best passive baseline" in table
    progress = (quick_run / "progress.csv").read_text().splitlines()[0]
    assert "env/reward_pitch" in progress and "env/nes_stiffness" in progress


def test_saved_model_reloads_with_the_same_deterministic_actions(quick_run):
    from stable_baselines3 import PPO

    from baselines.evaluate import evaluate

    obs = np.random.default_rng(0).uniform(-1, 1, size=(16, 10)).astype(np.float32)
    a = PPO.load(quick_run / "best_model.zip", device="cpu").predict(obs, deterministic=True)[0]
    b = PPO.load(quick_run / "best_model.zip", device="cpu").predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(a, b)
    # the reloaded model scores exactly what the run reported (no observation normalisation)
    results = json.loads((quick_run / "results.json").read_text())
    from training.config import resolve_env_kwargs

    env_kwargs = resolve_env_kwargs(results["config"]["env_kwargs"])
    ev = evaluate(str(quick_run / "best_model.zip"), "test", env_kwargs=env_kwargs)
    assert ev.aggregate["return"]["mean"] == pytest.approx(results["rl"]["return"]["mean"],
                                                           rel=1e-12)


def test_second_run_into_the_same_folder_is_refused(quick_run, capsys):
    before = (quick_run / "results.json").read_text()
    assert main(["--quick", "--no-progress", "--run-dir", str(quick_run)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (quick_run / "results.json").read_text() == before


def test_resume_continues_from_the_checkpoint_step(tmp_path):
    run_dir = tmp_path / "resume"
    assert main(["--quick", "--no-progress", "--timesteps", "8192", "--run-dir",
                 str(run_dir)]) == 0
    _, steps = latest_checkpoint(run_dir)
    assert steps == 8192
    cfg = json.loads((run_dir / "config.json").read_text())
    cfg["n_timesteps"] = 16384  # as if the run had been interrupted half-way
    (run_dir / "config.json").write_text(json.dumps(cfg))
    assert main(["--resume", str(run_dir), "--no-progress"]) == 0
    results = json.loads((run_dir / "results.json").read_text())
    assert results["resumed_from_step"] == 8192
    from stable_baselines3 import PPO

    assert PPO.load(run_dir / "model.zip", device="cpu").num_timesteps == 16384
    assert latest_checkpoint(run_dir)[1] == 16384


def test_design_env_trains_with_sac(tmp_path):
    run_dir = tmp_path / "design"
    assert main(["--env", "design", "--quick", "--no-progress", "--run-dir", str(run_dir)]) == 0
    results = json.loads((run_dir / "results.json").read_text())
    assert results["config"]["algo"] == "sac" and results["config"]["env"] == "design"
    assert (run_dir / "best_model.zip").exists()


def test_bad_arguments(tmp_path, capsys):
    assert main(["--quick", "--timesteps", "0", "--run-dir", str(tmp_path / "x")]) == 2
    assert "timesteps" in capsys.readouterr().err
    assert main(["--resume", str(tmp_path / "missing")]) == 2
