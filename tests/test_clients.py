"""Clients nobody here wrote, used as their users use them: rl_zoo3 with the project's
hyperparameter files, sb3-contrib algorithms, Gymnasium's vector wrappers."""

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium.vector import AutoresetMode

import nes_env  # noqa: F401  (registers the ids)
from baselines.configs import named_config
from baselines.evaluate import evaluate
from baselines.policies import algorithm_of

HYPERPARAMS = Path(__file__).parents[1] / "training" / "hyperparams"


def _zoo(*args, cwd):
    proc = subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True,
                          timeout=600, cwd=cwd)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


@pytest.mark.slow
@pytest.mark.parametrize("algo,params", [
    ("ppo", ["n_envs:2", "n_steps:64", "batch_size:64", "n_epochs:1"]),
    ("tqc", ["n_envs:1", "learning_starts:64", "batch_size:32"]),
])
def test_rl_zoo3_trains_and_enjoys_with_the_project_files(tmp_path, algo, params):
    """The hyperparameter files load in rl_zoo3 as they are; the zoo's run is then
    evaluated through the protocol from its experiment folder (env keywords and
    normalisation read from it)."""
    logs = tmp_path / "logs"
    _zoo("rl_zoo3.train", "--algo", algo, "--env", "nes_env/AirfoilNES-v1", "--gym-packages",
         "nes_env", "-conf", str(HYPERPARAMS / f"{algo}.yml"), "-n", "256", "--eval-freq",
         "-1", "-f", str(logs), "--seed", "0", "--vec-env", "dummy", "--verbose", "0",
         "-params", *params, cwd=tmp_path)
    _zoo("rl_zoo3.enjoy", "--algo", algo, "--env", "nes_env/AirfoilNES-v1", "--gym-packages",
         "nes_env", "-f", str(logs), "--exp-id", "1", "-n", "150", "--no-render",
         "--deterministic", cwd=tmp_path)
    folder = logs / algo / "nes_env-AirfoilNES-v1_1"
    model = folder / "nes_env-AirfoilNES-v1.zip"
    assert algorithm_of(model) == algo
    ev = evaluate(folder, "test")
    assert ev.kind == "semi-active" and ev.aggregate["n"] == 24 and ev.note == ""
    bare = evaluate(model, "test")  # no run folder beside it: says what it assumes
    assert "assumed" in bare.note


def test_hyperparameter_files_place_the_nes_where_the_best_passive_design_is():
    """The zoo cannot expand a configuration name, so the files spell the placement out:
    it must stay equal to the shipped optimized-passive configuration."""
    nes = named_config("optimized-passive")["nes"]
    for path in HYPERPARAMS.glob("*.yml"):
        doc = yaml.safe_load(path.read_text())
        kw = doc["nes_env/AirfoilNES-v1"]["env_kwargs"]
        assert (kw["nes_mass_ratio"], kw["nes_location"], kw["nes_stiffness"],
                kw["nes_damping"]) == (nes.mass_ratio, nes.location, nes.k_n2, nes.C_y2), path
        for env_id, entry in doc.items():  # zoo entries hold only zoo and algorithm keys
            if env_id != "train.py":
                assert not {"eval_freq", "checkpoint_freq", "quick", "variants",
                            "nes_from"} & set(entry), (path, env_id)


@pytest.mark.parametrize("wrapper", ["NormalizeObservation", "FlattenObservation",
                                     "DtypeObservation", "RecordEpisodeStatistics",
                                     "NormalizeReward", "ClipReward"])
def test_gymnasium_vector_wrappers_run_on_the_native_vector_env(wrapper):
    from gymnasium.wrappers import vector as vw

    venv = gym.make_vec("nes_env/AirfoilNES-v1", num_envs=3, max_episode_steps=40,
                        autoreset_mode=AutoresetMode.NEXT_STEP)
    args = {"DtypeObservation": (np.float64,), "ClipReward": (-1.0, 0.0)}.get(wrapper, ())
    env = getattr(vw, wrapper)(venv, *args)
    env.reset(seed=0)
    for _ in range(90):
        obs = env.step(np.zeros((3, 2), dtype=np.float32))[0]
    assert np.all(np.isfinite(obs)) and obs.shape[0] == 3


def test_native_next_step_mode_is_bit_for_bit_the_sync_vector_env():
    kw = {"speed_range": (18.5, 19.5), "gust_amplitude_range": (3.0, 5.0),
          "actuation": "ideal", "max_episode_steps": 60}
    native = gym.make_vec("nes_env/AirfoilNES-v1", num_envs=3,
                          autoreset_mode=AutoresetMode.NEXT_STEP, **kw)
    sync = gym.make_vec("nes_env/AirfoilNES-v1", num_envs=3, vectorization_mode="sync", **kw)
    assert native.metadata["autoreset_mode"] == sync.metadata["autoreset_mode"]
    a, _ = native.reset(seed=3)
    b, _ = sync.reset(seed=3)
    np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(250):
        act = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        x, y = native.step(act), sync.step(act)
        for k in range(4):
            np.testing.assert_array_equal(x[k], y[k])
        for key in ("reward_pitch", "actuator_work", "energy_store", "speed"):
            np.testing.assert_array_equal(x[4][key], y[4][key])
        ends += int((x[2] | x[3]).sum())
    assert ends >= 6  # terminations and truncations both happened and reset alike
