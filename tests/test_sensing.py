"""Learned controllers out of the lab: the sensors observation (accelerometers), sensor noise,
observation delay and uncertain wings, in the single env, the vector env and the evaluation."""

import copy
import warnings
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import nes_env  # noqa: F401  (registers the ids)
from nes_env.envs.vector import AirfoilNESVectorEnv
from nes_env.evaluation.metrics import episode_metrics
from nes_env.evaluation.rollouts import passive_rollouts, policy_rollouts
from nes_env.evaluation.suites import load_suite
from nes_env.params import NES_TABLE2, WING_PRESETS, WingParams
from nes_env.tasks.config import EnvConfig
from nes_env.tasks.device import initial_settings
from nes_env.tasks.episode import UNCERTAIN_WING, bare_flutter_speed
from nes_env.tasks.observation import observation_layout

ID = "nes_env/AirfoilNES-v1"
OUT_OF_LAB = {"observation": "sensors", "sensor_noise": 0.02, "observation_delay": 3,
              "wing_uncertainty": 0.1}


def held(env):
    """The action that holds the initial settings (no change, no work)."""
    return initial_settings(env.unwrapped.config).astype(np.float32)


def fly(env, seed, n, action=None, options=None):
    """Observations (n + 1, n_obs) and states (n + 1, 6) of one episode under a fixed action
    (the held settings by default); stops at a termination."""
    obs, info = env.reset(seed=seed, options=options)
    a = held(env) if action is None else action
    observations, states = [obs], [env.unwrapped.state]
    for _ in range(n):
        obs, _, term, _, _ = env.step(a)
        observations.append(obs)
        states.append(env.unwrapped.state)
        if term:
            break
    return np.array(observations), np.array(states), info


def test_accelerometers_measure_the_second_derivative_of_the_chord_points():
    """The accelerations of the leading and trailing edges in the observation are the finite
    differences of the edges' vertical velocities ḣ + x θ̇ cos θ along the trajectory, with
    the sign of h (positive down)."""
    dt = 1e-3
    kwargs = {"observation": "sensors", "actuation": "ideal", "actuator_time_constant": 0.0,
              "control_dt": dt, "max_substep": dt}
    env = gym.make(ID, **kwargs).unwrapped
    obs, states, _ = fly(env, 3, 400, options={"speed": 18.4, "gust_amplitude": 3.0})
    assert len(states) == 401  # no termination
    names = [e.name for e in observation_layout(env.config)]
    assert names[:4] == ["acceleration_front", "acceleration_back", "y2", "y2_dot"]
    wing, cfg = env.config.wing_params(), env.config
    a_ref = cfg.plunge_limit * cfg.rate_reference ** 2
    for col, x in ((0, (-1.0 - wing.a) * wing.b), (1, (1.0 - wing.a) * wing.b)):
        v = states[:, 3] + x * states[:, 4] * np.cos(states[:, 1])
        fd = (v[2:] - v[:-2]) / (2 * dt) / a_ref
        measured = obs[1:-1, col].astype(np.float64)
        assert np.max(np.abs(measured)) > 0.02  # the wing moves
        assert np.max(np.abs(measured - fd)) < 2e-3 * np.max(np.abs(fd))
    # the transducer on the NES and the rest are as in the state observation
    ref = gym.make(ID, **{**kwargs, "observation": "state"}).unwrapped
    ref_obs, ref_states, _ = fly(ref, 3, 400, options={"speed": 18.4, "gust_amplitude": 3.0})
    np.testing.assert_array_equal(states, ref_states)
    np.testing.assert_array_equal(obs[:, 2:], ref_obs[:, 4:])


def test_state_observation_is_the_default_and_unchanged():
    env = gym.make(ID).unwrapped
    assert env.config.observation == "state" and env.config.sensor_noise == 0.0
    assert env.config.observation_delay == 0 and env.config.wing_uncertainty == 0.0
    assert [e.name for e in observation_layout(env.config)][:4] == ["h", "theta", "h_dot",
                                                                    "theta_dot"]
    assert not env._sensors


def test_noise_perturbs_measured_entries_only_and_never_the_physics():
    """Same seed, same actions: the noisy env flies the very same trajectory (the noise has
    its own child stream, so even the turbulence is the same) and differs only in the
    measured entries, by noise of the documented standard deviation."""
    kwargs = {"turbulence": "dryden", "sensor_noise": 0.01}
    noisy = gym.make(ID, **kwargs).unwrapped
    clean = gym.make(ID, **{**kwargs, "sensor_noise": 0.0}).unwrapped
    o_n, s_n, _ = fly(noisy, 5, 300)
    o_c, s_c, _ = fly(clean, 5, 300)
    np.testing.assert_array_equal(s_n, s_c)
    measured = np.array([e.measured for e in observation_layout(noisy.config)])
    names = [e.name for e in observation_layout(noisy.config)]
    assert names[-3:] == ["stiffness_setting", "damping_setting", "energy_store"]
    assert not measured[-3:].any() and measured[:-3].all()
    np.testing.assert_array_equal(o_n[:, ~measured], o_c[:, ~measured])
    err = (o_n - o_c)[:, measured].astype(np.float64)
    assert abs(err.std() / 0.01 - 1.0) < 0.1 and abs(err.mean()) < 2e-3
    assert noisy.observation_space.contains(o_n[-1])
    # reproducible from the seed; a new draw in every episode
    again, _, _ = fly(noisy, 5, 300)
    np.testing.assert_array_equal(again, o_n)
    other, _, _ = fly(noisy, None, 5)
    assert not np.array_equal(other, o_n[:6])


@pytest.mark.parametrize("delay", [1, 4])
def test_the_agent_gets_the_measurement_of_delay_steps_ago(delay):
    late = gym.make(ID, observation_delay=delay).unwrapped
    now = gym.make(ID).unwrapped
    o_late, s_late, _ = fly(late, 2, 50)
    o_now, s_now, _ = fly(now, 2, 50)
    np.testing.assert_array_equal(s_late, s_now)
    for t in range(len(o_late)):
        np.testing.assert_array_equal(o_late[t], o_now[max(0, t - delay)])


def test_vector_env_and_copies_reproduce_the_single_env_out_of_the_lab():
    """Sub-env i seeded s gets the single env's noisy, delayed observations and uncertain
    wing, across autoresets; a deep copy made mid-episode continues as the original."""
    n, steps = 3, 40
    venv = AirfoilNESVectorEnv(num_envs=n, max_episode_steps=15, **OUT_OF_LAB)
    single = gym.make(ID, max_episode_steps=15, **OUT_OF_LAB)
    obs_v, info_v = venv.reset(seed=11)
    a = np.tile(held(single), (n, 1))
    v_stream = [obs_v.copy()]
    for _ in range(steps):
        obs_v, *_ = venv.step(a)
        v_stream.append(obs_v.copy())
    v_stream = np.array(v_stream)
    for i in range(n):
        obs, info = single.reset(seed=11 + i)
        assert info["wing_k_h0"] == info_v["wing_k_h0"][i]
        stream = [obs]
        for _ in range(steps):
            obs, _, term, trunc, _ = single.step(a[i])
            if term or trunc:
                obs, _ = single.reset()
            stream.append(obs)
        np.testing.assert_array_equal(np.array(stream), v_stream[:, i])
    env = gym.make(ID, **OUT_OF_LAB).unwrapped
    env.reset(seed=4)
    for _ in range(5):
        env.step(held(env))
    twin = copy.deepcopy(env)
    for _ in range(10):
        o1 = env.step(held(env))[0]
        o2 = twin.step(held(twin))[0]
        np.testing.assert_array_equal(o1, o2)


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
@pytest.mark.parametrize("vector", [False, True])
def test_a_copy_out_of_the_lab_draws_the_originals_noise_past_its_block(how, vector):
    """A copy made mid-episode (copy.deepcopy, or pickled: what a planner or a checkpoint
    does) keeps getting the original's noise when its block of draws is used up and the
    next is drawn: the block lives in the rows its kernel reads, in the copy as well."""
    import pickle

    from nes_env.tasks.sensing import NOISE_BLOCK

    if vector:
        env = AirfoilNESVectorEnv(num_envs=2, **OUT_OF_LAB)
        env.reset(seed=4)
        a = np.tile(held(gym.make(ID, **OUT_OF_LAB)), (2, 1))
    else:
        env = gym.make(ID, **OUT_OF_LAB).unwrapped
        env.reset(seed=4)
        a = held(env)
    for _ in range(NOISE_BLOCK // 2):
        env.step(a)
    twin = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    for _ in range(2 * NOISE_BLOCK + 1):  # two blocks drawn after the copy
        np.testing.assert_array_equal(env.step(a)[0], twin.step(a)[0])


def test_the_single_env_draws_the_vector_envs_noise_across_many_blocks():
    """Past many refills of the noise block (the single env's in its packed workspace, the
    vector env's in its rows), sub-env 0 and the single env of the same seed still get the
    same observations."""
    from nes_env.tasks.sensing import NOISE_BLOCK

    steps = 5 * NOISE_BLOCK + 7
    venv = AirfoilNESVectorEnv(num_envs=1, max_episode_steps=steps + 1, **OUT_OF_LAB)
    single = gym.make(ID, max_episode_steps=steps + 1, **OUT_OF_LAB)
    obs_v, _ = venv.reset(seed=21)
    obs, _ = single.reset(seed=21)
    a = held(single)
    for _ in range(steps):
        np.testing.assert_array_equal(obs, obs_v[0])
        obs_v, *_ = venv.step(a[None])
        obs, _, term, trunc, _ = single.step(a)
        if term or trunc:
            obs, _ = single.reset()
    np.testing.assert_array_equal(obs, obs_v[0])


def test_a_packed_sensor_model_is_one_rows_vector_and_refuses_another():
    """The single env's sensors live at the end of its workspace (one array to its step
    kernel); a vector of the wrong size or type is refused in one line."""
    from nes_env.tasks.sensing import SensorModel
    from nes_env.tasks.step import WORKSPACE

    env = gym.make(ID, **OUT_OF_LAB).unwrapped
    assert env._ws.shape == (WORKSPACE.size + SensorModel.packed_size(env.config),)
    env.reset(seed=2)
    tail = env._ws[WORKSPACE.size:].copy()
    env.step(held(env))
    assert not np.array_equal(env._ws[WORKSPACE.size:], tail)  # the kernel wrote there
    size = SensorModel.packed_size(env.config)
    for bad in (np.zeros(size - 1), np.zeros(size, dtype=np.float32)):
        with pytest.raises(ValueError, match=r"^within = .* is invalid: valid range one row"):
            SensorModel(env.config, within=bad)
    with pytest.raises(ValueError, match=r"^within = "):
        SensorModel(env.config, n_rows=2, within=np.zeros(size))


def test_uncertain_wings_are_drawn_at_reset_and_reported():
    u = 0.1
    env = gym.make(ID, wing_uncertainty=u).unwrapped
    nominal = gym.make(ID).unwrapped
    _, info = env.reset(seed=8)
    _, info0 = nominal.reset(seed=8)
    wing = env.config.wing_params()
    for name in UNCERTAIN_WING:
        value, ref = info[f"wing_{name}"], getattr(wing, name)
        assert (1 - u) * abs(ref) <= abs(value) <= (1 + u) * abs(ref)
    assert info["wing_k_h0"] != wing.k_h0 and "wing_k_h0" not in info0
    for key in ("speed", "gust_amplitude", "gust_length", "flutter_speed"):
        assert info[key] == info0[key]  # the wing is drawn last; U_f is the nominal one
    assert not np.array_equal(env.state, nominal.state)  # the drawn wing flew the gust
    _, again = env.reset(seed=8)
    assert again == info
    _, other = env.reset()
    assert other["wing_k_h0"] != info["wing_k_h0"]


def test_every_wing_the_spread_can_draw_is_a_valid_wing(monkeypatch):
    for bad in (0.31, -0.1):
        with pytest.raises(ValueError, match="wing_uncertainty"):
            EnvConfig(wing_uncertainty=bad)
    # a wing whose centre of gravity lies far aft: I_e (1 − u) > m1 (1 + u) e² fails first
    monkeypatch.setitem(WING_PRESETS, "table1", WingParams(e=0.15))
    EnvConfig(wing="table1", wing_uncertainty=0.05)
    with pytest.raises(ValueError, match=r"wing_uncertainty = 0.2 is invalid.*0.09"):
        EnvConfig(wing="table1", wing_uncertainty=0.2)
    for bad in ({"observation": "camera"}, {"observation_delay": 1.5},
                {"observation_delay": 101}, {"observation_delay": True},
                {"sensor_noise": -0.1}, {"sensor_noise": float("nan")}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            EnvConfig(**bad)


def test_the_evaluation_flies_every_policy_on_the_same_drawn_wings():
    """The scenario's seed draws its wing: a passive NES and an active policy meet the same
    wing, reported per episode with its own bare flutter speed."""
    scenarios = [replace(sc, wing_uncertainty=0.2) for sc in load_suite("test")[0][:3]]
    kwargs = {"nes_mass_ratio": NES_TABLE2.mass_ratio, "nes_location": NES_TABLE2.location}
    passive = passive_rollouts(NES_TABLE2, scenarios, kwargs)
    hold = initial_settings(EnvConfig(**kwargs)).astype(np.float32)
    active = policy_rollouts(lambda obs: hold, scenarios, kwargs)
    speeds = set()
    for p, a in zip(passive, active, strict=True):
        assert p.start.wing == a.start.wing
        e = episode_metrics(p)
        assert e.wing["k_h0"] == p.start.wing["k_h0"]
        speeds.add(e.wing["bare_flutter_speed"])
    assert len(speeds) == 3 and bare_flutter_speed(EnvConfig()) not in speeds


def test_a_run_trained_out_of_the_lab_is_judged_in_the_suites_conditions():
    """A policy's own wing spread, sensor noise and turbulence (its training conditions) do
    not follow it into an evaluation; the suite's, or the caller's, do."""
    from nes_env.envs.policy import ResolvedPolicy
    from nes_env.evaluation.evaluate import evaluate

    hold = initial_settings(EnvConfig()).astype(np.float32)
    policy = ResolvedPolicy("held", "semi-active", lambda obs: np.tile(hold, (len(obs), 1)),
                            env_kwargs={"wing_uncertainty": 0.2, "sensor_noise": 0.05,
                                        "turbulence": "dryden", "turbulence_intensity": 1.5})
    clean = evaluate(policy, "test", keep_rollouts=True)
    assert all(e.wing is None for e in clean.episodes)
    # calm air, as the suite says: only the reset's 1-cosine gust, over before the end
    assert all(r.info("gust_velocity")[-100:].max() == 0.0 for r in clean.rollouts)
    held = ResolvedPolicy("held", "semi-active", policy.policy)
    assert [e.metrics for e in clean.episodes] == [
        e.metrics for e in evaluate(held, "test").episodes]
    spread = evaluate(policy, "test", env_kwargs={"wing_uncertainty": 0.2})
    assert all(e.wing is not None for e in spread.episodes)
    stress = evaluate(policy, "stress")
    assert sum(e.wing is not None for e in stress.episodes) == 12


@pytest.mark.parametrize("kwargs", [OUT_OF_LAB, {"observation": "sensors",
                                                 "observe_nes": False}])
def test_checkers_pass_out_of_the_lab(kwargs):
    env = gym.make(ID, render_mode="rgb_array", **kwargs).unwrapped
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        gym_check_env(env)
        sb3_check_env(gym.make(ID, **kwargs), warn=True)
    assert [str(w.message) for w in record] == []


def test_classical_laws_read_only_what_the_sensors_give():
    """Switched stiffness needs only the NES transducer and runs on the sensors; groundhook
    needs the wing's velocity, which accelerometers do not give: refused in one line."""
    from baselines.configs import named_config
    from baselines.semi_active import SemiActiveLaw

    sensors = {"observation": "sensors"}
    law = SemiActiveLaw("switched-stiffness", named_config("switched-stiffness")["gains"],
                        sensors)
    env = gym.make(ID, **sensors)
    obs, _ = env.reset(seed=1)
    assert env.action_space.contains(law(obs)[0])
    with pytest.raises(ValueError, match=r"h_dot.*groundhook"):
        SemiActiveLaw("groundhook", named_config("groundhook")["gains"], sensors)
