"""Agents with memory: a frame stack and an LSTM flown as batch policies act as SB3 acts in
training, bit for bit; train.py trains and reports them; the protocol, the recordings and
the closed-loop diagram fly them with each row's memory."""

import json

import gymnasium as gym
import numpy as np
import pytest

import nes_env  # noqa: F401  (registers the ids)
from baselines import resolve_policy
from nes_env.evaluation.closed_loop import closed_loop_sweep
from nes_env.evaluation.evaluate import evaluate
from nes_env.params import ParameterError
from nes_env.sb3.memory import FrameStackActor, RecurrentActor
from nes_env.sb3.models import algorithm_of, policy_from_model
from nes_env.sb3.vec_env import SB3VecEnv
from train import main

SENSORS = {"observation": "sensors"}


def _venv(n=3, **kwargs):
    return SB3VecEnv(gym.make_vec("nes_env/AirfoilNES-v1", num_envs=n, **{**SENSORS, **kwargs}))


def test_a_frame_stack_policy_acts_as_the_model_on_vec_frame_stack():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecFrameStack

    venv = VecFrameStack(_venv(), 4)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=16, seed=1, device="cpu")
    resolved = policy_from_model(model, None, "stack", "nes_env/AirfoilNES-v1", SENSORS,
                                 frame_stack=4)
    actor = resolved.policy
    assert isinstance(actor, FrameStackActor) and actor.stateful and actor.n_obs == 8
    venv.seed(3)
    stacked = venv.reset()
    actor.reset()
    for _ in range(12):  # the newest observation is the stack's last block
        want = model.predict(stacked, deterministic=True)[0]
        got = actor(stacked[:, -8:])
        np.testing.assert_array_equal(got, want)
        stacked, *_ = venv.step(want)
    assert np.any(stacked[:, :8] != 0.0)  # the stack filled past its zeros


def test_a_recurrent_policy_acts_as_predict_with_its_carried_state():
    from sb3_contrib import RecurrentPPO

    venv = _venv()
    model = RecurrentPPO("MlpLstmPolicy", venv, n_steps=16, batch_size=16, seed=1,
                         device="cpu", policy_kwargs={"lstm_hidden_size": 8})
    actor = policy_from_model(model, None, "lstm", "nes_env/AirfoilNES-v1", SENSORS).policy
    assert isinstance(actor, RecurrentActor) and actor.stateful
    venv.seed(3)
    obs = venv.reset()
    state, starts = None, np.ones(3, dtype=bool)
    for _ in range(12):
        want, state = model.predict(obs, state, starts, deterministic=True)
        np.testing.assert_array_equal(actor(obs), want)
        starts[:] = False
        obs, *_ = venv.step(want)
    actor.reset()  # forgotten: the first action again from the zero state
    first = model.predict(obs, None, np.ones(3, dtype=bool), deterministic=True)[0]
    np.testing.assert_array_equal(actor(obs), first)
    with pytest.raises(ParameterError, match="frame_stack"):
        policy_from_model(model, None, "lstm", "nes_env/AirfoilNES-v1", SENSORS, frame_stack=2)


def _recurrent_run(tmp_path):
    """A run folder as train.py writes it, around a small RecurrentPPO."""
    from sb3_contrib import RecurrentPPO

    from training.config import build_config

    cfg = build_config(algo="ppo_lstm", env="semi-active", seed=0, device="cpu",
                       timesteps=None, n_envs=None, quick=True, variant="sensors")
    model = RecurrentPPO("MlpLstmPolicy", _venv(2, **cfg.env_kwargs), n_steps=16,
                         batch_size=16, seed=2, device="cpu",
                         policy_kwargs={"lstm_hidden_size": 8, "log_std_init": -1.0})
    run = tmp_path / "lstm"
    run.mkdir()
    (run / "config.json").write_text(json.dumps(cfg.as_dict()))
    model.save(run / "best_model.zip")
    return run, model


def test_the_protocol_and_the_closed_loop_diagram_fly_a_recurrent_run(tmp_path):
    run, model = _recurrent_run(tmp_path)
    assert algorithm_of(run / "best_model.zip") == "ppo_lstm"
    resolved = resolve_policy(run)
    assert resolved.name == "rl-ppo_lstm-sensors" and isinstance(resolved.policy, RecurrentActor)
    ev = evaluate(resolved, "test", keep_rollouts=True)
    # the evaluation's episodes are those of the single env with predict's carried state
    for k in (0, 13):
        sc = ev.rollouts[k].scenario
        env = gym.make("nes_env/AirfoilNES-v1", **ev.env_kwargs,
                       max_episode_steps=ev.rollouts[k].planned_steps)
        obs, _ = env.reset(seed=sc.seed, options=sc.options())
        state, start, total, done = None, np.ones(1, dtype=bool), 0.0, False
        while not done:
            a, state = model.predict(obs[None], state, start, deterministic=True)
            start[:] = False
            obs, r, term, trunc, _ = env.step(a[0])
            total, done = total + r, term or trunc
        assert total == pytest.approx(ev.rollouts[k].total_reward, rel=1e-9, abs=1e-9)
    diagram = closed_loop_sweep(resolved, [17.0, 18.0], settle=0.5, window=0.2)
    state = resolved.policy._state[0]  # one LSTM state per row of the sweep, carried
    assert state.shape[1] == 4 and bool((state != 0).all())
    again = closed_loop_sweep(resolve_policy(run), [17.0, 18.0], settle=0.5, window=0.2)
    assert again.as_dict() == diagram.as_dict() and len(diagram.points) == 12
    alone = tmp_path / "alone"  # out of its folder, a sensor model cannot act in the default
    alone.mkdir()
    (run / "best_model.zip").rename(alone / "m.zip")
    with pytest.raises(ParameterError, match="give its run or rl_zoo3 folder"):
        resolve_policy(alone / "m.zip")


def test_the_critic_is_told_the_exact_state_and_the_actor_never_reads_it():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from nes_env.sb3.asymmetric import N_PRIVILEGED, AsymmetricPolicy, PrivilegedState

    inner = _venv(3, max_episode_steps=5)
    venv = PrivilegedState(VecMonitor(inner))
    assert venv.observation_space.shape == (8 + N_PRIVILEGED,)
    venv.seed(2)
    obs = venv.reset()
    batch = inner.venv.task_batch
    np.testing.assert_allclose(obs[:, 8:] * venv.scale, batch.states, rtol=1e-6, atol=1e-9)
    for _ in range(5):  # to the time limit: the terminal observation has the last state
        obs, _, dones, infos = venv.step(np.zeros((3, 2), dtype=np.float32))
    assert dones.all() and all(i["terminal_observation"].shape == (14,) for i in infos)
    np.testing.assert_allclose(infos[0]["terminal_observation"][8:] * venv.scale,
                               infos[0]["state"], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(obs[:, 8:] * venv.scale, batch.states, rtol=1e-6, atol=1e-9)
    model = PPO(AsymmetricPolicy, venv, n_steps=16, batch_size=16, seed=1, device="cpu",
                policy_kwargs={"actor_inputs": 8})
    told = obs.copy()
    told[:, 8:] = np.random.default_rng(0).normal(size=(3, N_PRIVILEGED))
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0],
                                  model.predict(told, deterministic=True)[0])
    import torch as th

    with th.no_grad():  # the critic does read them
        v = [model.policy.predict_values(th.as_tensor(o)).numpy() for o in (obs, told)]
    assert not np.allclose(v[0], v[1])
    actor = policy_from_model(model, None, "asym", "nes_env/AirfoilNES-v1", SENSORS).policy
    np.testing.assert_array_equal(actor(obs[:, :8]),  # flown on the sensors alone
                                  model.predict(obs, deterministic=True)[0])


def test_the_privileged_state_is_scaled_as_the_state_observation_is():
    import gymnasium as gym

    env = gym.make("nes_env/AirfoilNES-v1").unwrapped
    obs, _ = env.reset(seed=4)
    env.action_space.seed(4)  # the same actions every run
    for _ in range(20):  # away from rest, the rates inside their clip
        obs, *_ = env.step(env.action_space.sample())
    state = env.state
    scale = env.config.state_scale()
    order = [0, 1, 3, 4, 2, 5]  # the observation's order: h, θ, ḣ, θ̇, y2, ẏ2
    np.testing.assert_allclose(obs[:6], (state / scale)[order], rtol=1e-6, atol=1e-7)
    assert np.all(np.abs(obs[:6]) < 5.0)


@pytest.mark.slow
def test_train_py_trains_and_reports_a_stacked_asymmetric_agent(tmp_path):
    run = tmp_path / "stack"
    assert main(["--variant", "sensors-asymmetric", "--quick", "--timesteps", "4096",
                 "--no-progress", "--run-dir", str(run)]) == 0
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["frame_stack"] == 8 and cfg["env_kwargs"]["observation"] == "sensors"
    assert cfg["privileged_critic"] is True
    results = json.loads((run / "results.json").read_text())
    resolved = resolve_policy(run)
    assert isinstance(resolved.policy, FrameStackActor) and resolved.policy.n_stack == 8
    assert resolved.policy.n_obs == 8  # the sensors: the critic's entries are not flown
    ev = evaluate(resolved, "test")
    assert ev.aggregate["return"]["mean"] == results["rl"]["return"]["mean"]
    assert ev.aggregate["rms_theta"]["mean"] == results["rl"]["rms_theta"]["mean"]


def test_memory_and_a_privileged_critic_are_refused_where_they_mean_nothing(tmp_path,
                                                                          capsys):
    from training.config import build_config

    assert build_config(algo="ppo", env="semi-active", seed=0, device="cpu", timesteps=None,
                        n_envs=None, quick=True, variant="sensors-memory").frame_stack == 8
    assert main(["--env", "design", "--algo", "ppo_lstm", "--quick", "--run-dir",
                 str(tmp_path / "d")]) == 2
    assert "ppo_lstm.yml" in capsys.readouterr().err
    import yaml

    from training import config as training_config

    folder = tmp_path / "hp"
    folder.mkdir()
    doc = yaml.safe_load((training_config.HYPERPARAMS_DIR / "sac.yml").read_text())
    doc["nes_env/AirfoilNES-v1"]["privileged_critic"] = True
    (folder / "sac.yml").write_text(yaml.safe_dump(doc))
    with pytest.raises(ParameterError, match="privileged_critic"):
        build_config(algo="sac", env="semi-active", seed=0, device="cpu", timesteps=None,
                     n_envs=None, quick=True, hyperparams_dir=folder)
