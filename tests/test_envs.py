"""Gymnasium environments: API conformance, determinism, physics of resets, fuzzing."""

import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import nes_env
from nes_env.analysis.flutter import flutter_speed
from nes_env.dynamics import energies, nes_power
from nes_env.envs import register_envs
from nes_env.envs.airfoil_nes import AirfoilNESEnv
from nes_env.params import NESParams, System, wing_preset
from nes_env.tasks.observation import observation_layout

IDS = nes_env.ENV_IDS
# Warnings that check_env may raise and that are accepted (documented in the README).
WARNING_WHITELIST: tuple[str, ...] = ()


def no_unexpected_warnings(record):
    msgs = [str(w.message) for w in record]
    return [m for m in msgs if not any(ok in m for ok in WARNING_WHITELIST)]


def test_registration_is_idempotent():
    register_envs()
    register_envs()
    assert all(i in gym.registry for i in IDS)
    assert gym.spec("nes_env/AirfoilNES-v1").max_episode_steps == 1000


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_check_env(env_id):
    env = gym.make(env_id, render_mode="rgb_array").unwrapped  # (v0: Gymnasium's "out of
    # date" notice comes from gym.make, not from the checker)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        gym_check_env(env)
    assert no_unexpected_warnings(record) == []


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_check_env(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        sb3_check_env(env, warn=True)
    assert no_unexpected_warnings(record) == []


def rollout(env, seed, n_steps):
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(n_steps):
        obs, r, term, trunc, _ = env.step(env.action_space.sample())
        out.append(np.append(obs, [r, term, trunc]))
        if term or trunc:
            obs, _ = env.reset()
            out.append(obs)
    return out


@pytest.mark.parametrize("env_id", IDS)
def test_two_envs_same_seed_are_identical(env_id):
    a = rollout(gym.make(env_id), 7, 50)
    b = rollout(gym.make(env_id), 7, 50)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    c = rollout(gym.make(env_id), 8, 50)
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=False))


@pytest.mark.parametrize("env_id", IDS)
def test_pickling(env_id):
    env = gym.make(env_id, wing="table1", speed_range=(15.0, 16.0)).unwrapped
    clone = pickle.loads(pickle.dumps(env))
    assert clone.config == env.config
    assert all(np.array_equal(x, y) for x, y in zip(rollout(env, 3, 5), rollout(clone, 3, 5),
                                                     strict=True))


@pytest.mark.parametrize("env_id", IDS)
def test_render_rgb_array(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    env.action_space.seed(0)
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    for _ in range(20 if env_id.endswith("NES-v0") else 1):
        env.step(env.action_space.sample())
    assert not np.array_equal(first, env.render())
    plain = gym.make(env_id)
    plain.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert plain.render() is None  # no render_mode: a warning, no frame


@pytest.mark.parametrize("env_id", IDS)
def test_render_human_headless(env_id, monkeypatch):
    """render_mode="human" shows frames in a pygame window (SDL's dummy video driver here),
    from reset and step on its own (Gymnasium's convention); render() returns None."""
    pygame = pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = gym.make(env_id, render_mode="human")
    env.unwrapped._window.fps = 10_000  # no real-time pacing in a test
    env.reset(seed=0)
    shown = pygame.surfarray.array3d(pygame.display.get_surface()).swapaxes(0, 1)
    assert shown.shape == (360, 480, 3) and shown.std() > 0
    env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert env.render() is None
    env.close()
    assert not pygame.display.get_init()


def test_render_human_without_pygame_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)  # import pygame → ImportError
    with pytest.raises(gym.error.DependencyNotInstalled, match=r"nes-env\[render\]"):
        gym.make("nes_env/AirfoilNES-v1", render_mode="human")


def test_spawned_process_with_module_prefixed_id():
    code = ("import gymnasium as gym\n"
            "env = gym.make('nes_env:nes_env/AirfoilNES-v1')\n"
            "obs, info = env.reset(seed=1)\n"
            "print(env.step(env.action_space.sample())[1])\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    float(proc.stdout.strip().splitlines()[-1])
    venv = gym.make_vec("nes_env:nes_env/AirfoilNES-v1", num_envs=2, vectorization_mode="async",
                        vector_kwargs={"context": "spawn"})
    try:
        obs, _ = venv.reset(seed=1)
        single = gym.make("nes_env/AirfoilNES-v1")
        np.testing.assert_array_equal(obs[1], single.reset(seed=2)[0])
    finally:
        venv.close()


def test_reset_info_and_options():
    env = gym.make("nes_env/AirfoilNES-v1")
    obs, info = env.reset(seed=0, options={"speed": 18.0, "gust_amplitude": 2.0,
                                           "gust_length": 1.5, "nes_mass_ratio": 0.03,
                                           "nes_location": 0.3})
    assert info["speed"] == 18.0 and info["gust_amplitude"] == 2.0 and info["gust_length"] == 1.5
    assert (info["nes_mass_ratio"], info["nes_location"]) == (0.03, 0.3)
    expected = flutter_speed(System(wing_preset("subcritical"),
                                    NESParams(mass_ratio=0.03, location=0.3))).speed
    assert info["flutter_speed"] == pytest.approx(expected, rel=1e-12)
    assert info["gust_duration"] == pytest.approx(2 * 1.5 / 18.0)
    names = [e.name for e in observation_layout(env.unwrapped.config)]
    assert obs[names.index("speed_ratio")] == pytest.approx(18.0 / info["flutter_speed"])
    # the same options give the same episode whatever the seed
    obs2, _ = env.reset(seed=99, options={"speed": 18.0, "gust_amplitude": 2.0,
                                          "gust_length": 1.5, "nes_mass_ratio": 0.03,
                                          "nes_location": 0.3})
    np.testing.assert_array_equal(obs, obs2)
    # options last one episode
    _, info3 = env.reset()
    assert info3["nes_mass_ratio"] == 0.05
    with pytest.raises(ValueError, match="wind"):
        env.reset(options={"wind": 3.0})
    with pytest.raises(ValueError, match="speed"):
        env.reset(options={"speed": -1.0})


def test_gust_reset_is_physical():
    env = gym.make("nes_env/AirfoilNES-v1").unwrapped
    env.reset(seed=0, options={"gust_amplitude": 0.0})
    assert np.all(env.state == 0.0)  # no gust: the wing is still at rest
    _, info = env.reset(seed=0, options={"gust_amplitude": 2.0, "speed": 17.0})
    assert info["energy_wing"] > 0.0 and np.any(env.state != 0.0)
    _, info_big = env.reset(seed=0, options={"gust_amplitude": 4.0, "speed": 17.0})
    assert info_big["energy_wing"] > info["energy_wing"]
    env_rs = gym.make("nes_env/AirfoilNES-v1", reset_mode="random_state",
                      initial_pitch_range=0.05).unwrapped
    for seed in range(5):
        env_rs.reset(seed=seed)
        s = env_rs.state
        assert abs(s[1]) <= 0.05 and abs(s[0]) <= 0.01 and np.all(s[2:] == 0.0)


def test_wing_overrides_follow_the_cli_names():
    env = gym.make("nes_env/AirfoilNES-v1", wing="table1", k_theta2=50.0, cs=0.2).unwrapped
    wing = env.config.wing_params()
    assert (wing.k_theta2, wing.cs, wing.k_theta1) == (50.0, 0.2, 0.0)
    with pytest.raises(ValueError, match="k_theta1"):
        AirfoilNESEnv(k_theta1=np.nan)


def test_info_diagnostics_match_the_dynamics():
    env = gym.make("nes_env/AirfoilNES-v1", actuator_time_constant=0.0).unwrapped
    env.reset(seed=4)
    _, r, _, _, info = env.step(np.array([0.2, -0.4], dtype=np.float32))
    p = env._p
    e_wing, e_nes = energies(env.state, p)
    assert info["energy_wing"] == pytest.approx(e_wing)
    assert info["energy_nes"] == pytest.approx(e_nes)
    assert info["power_nes"] == pytest.approx(nes_power(env.state, p))
    assert info["nes_stiffness"] == pytest.approx(10 ** (3 + 0.6 * 3))
    assert info["nes_damping"] == pytest.approx(0.01 + 0.3 * 1.99)
    terms = sum(info[k] for k in ("reward_pitch", "reward_plunge", "reward_change",
                                  "reward_work", "reward_terminal"))
    assert r == pytest.approx(terms)
    assert info["reward_pitch"] == pytest.approx(-(env.state[1] / 1.0) ** 2)  # / pitch_limit
    assert info["reward_plunge"] == pytest.approx(-(env.state[0] / 0.2) ** 2)  # / plunge_limit


def test_step_never_truncates_and_time_limit_does():
    env = gym.make("nes_env/AirfoilNES-v1", speed_range=(12.0, 12.5),
                   gust_amplitude_range=(0.1, 0.2))
    env.reset(seed=0)
    env.action_space.seed(0)
    for k in range(1000):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        assert not term
        assert trunc == (k == 999)
    raw = env.unwrapped
    for _ in range(200):
        assert raw.step(raw.action_space.sample())[3] is False


def test_supercritical_wing_escaping_terminates_cleanly():
    env = gym.make("nes_env/AirfoilNES-v1", wing="supercritical")
    obs, info = env.reset(seed=0, options={"gust_amplitude": -4.0, "speed": 18.5})
    env.action_space.seed(0)
    for step in range(1, 1001):  # noqa: B007 (used after the loop)
        obs, r, term, _, info = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        assert env.observation_space.contains(obs)
        if term:
            break
    assert term and info["terminated_by"] in ("structural_limit", "diverged")
    # the rest of the 1000-step horizon is charged at the failure cost (w_pitch + w_plunge)
    assert info["reward_terminal"] == -2.0 * (1000 - step)


@pytest.mark.parametrize("action", [[np.nan, 0.0], [1.5, 0.0], [0.0], [[0.0, 0.0]], "a"])
def test_invalid_actions_raise(action):
    env = gym.make("nes_env/AirfoilNES-v1").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array(action) if not isinstance(action, str) else action)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"wing": "glider"}, "wing"), ({"nes_mass_ratio": -0.1}, "nes_mass_ratio"),
        ({"nes_location": 5.0}, "nes_location"), ({"cs": np.inf}, "cs"),
        ({"control_dt": 0.0}, "control_dt"), ({"speed_range": (19.0, 17.0)}, "speed_range"),
        ({"speed_range": (0.0, 17.0)}, "speed_range"), ({"gust_length_range": (-1, 2)},
                                                        "gust_length_range"),
        ({"pitch_limit": -1.0}, "pitch_limit"), ({"tunable": ("mass",)}, "tunable"),
        ({"tunable": ()}, "tunable"), ({"nes_stiffness": 1e7}, "nes_stiffness"),
        ({"reset_mode": "teleport"}, "reset_mode"), ({"max_substep": 0.1}, "max_substep"),
        ({"render_mode": "ansi"}, "render_mode"), ({"bogus": 1}, "bogus"),
        ({"stiffness_range": (0.0, 1e4)}, "stiffness_range"),
    ],
)
def test_invalid_keyword_arguments_raise(kwargs, name):
    with pytest.raises(ValueError, match=name):
        AirfoilNESEnv(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"mass_ratio_range": (0.0, 2.0)}, "mass_ratio_range"),
     ({"location_range": (-3.0, 0.0)}, "location_range"),
     ({"response_duration": 0.0}, "response_duration"), ({"mass_penalty": -1}, "mass_penalty")],
)
def test_invalid_design_keyword_arguments_raise(kwargs, name):
    with pytest.raises(ValueError, match=name):
        gym.make("nes_env/AirfoilNESDesign-v0", **kwargs)


def test_fuzz_random_parameters_and_actions():
    rng = np.random.default_rng(2024)
    for trial in range(12):
        wing = ["table1", "subcritical", "supercritical"][trial % 3]
        kwargs = {
            "wing": wing, "cs": float(rng.uniform(0, 2)),
            "nes_mass_ratio": float(rng.choice([0.0, rng.uniform(0.001, 0.2)])),
            "nes_location": float(rng.uniform(-0.3, 1.6)),
            "speed_range": tuple(sorted(rng.uniform(5, 30, 2))),
            "gust_amplitude_range": (-6.0, 6.0),
            "control_dt": float(rng.choice([0.005, 0.01, 0.02])),
            "tunable": [("stiffness",), ("damping",), ("stiffness", "damping")][trial % 3],
            "observe_nes": bool(trial % 2),
            "reset_mode": ["gust", "random_state"][trial % 2],
        }
        env = gym.make("nes_env/AirfoilNES-v1", max_episode_steps=150, **kwargs)
        env.action_space.seed(trial)
        for episode in range(3):
            obs, info = env.reset(seed=trial * 10 + episode)
            assert env.observation_space.contains(obs), (kwargs, obs)
            for _ in range(150):
                obs, r, term, trunc, info = env.step(env.action_space.sample())
                assert env.observation_space.contains(obs), (kwargs, obs)
                assert np.isfinite(r) and all(np.isfinite(v) for v in info.values()
                                              if isinstance(v, float))
                if term or trunc:
                    break
    design = gym.make("nes_env/AirfoilNESDesign-v0", wing="supercritical",
                      gust_amplitude_range=(-6.0, 6.0), response_duration=2.0)
    design.action_space.seed(0)
    for seed in range(10):
        obs, _ = design.reset(seed=seed)
        obs, r, term, _, info = design.step(design.action_space.sample())
        assert term and np.isfinite(r) and design.observation_space.contains(obs)


def test_step_info_holds_every_value_once_in_its_order():
    from nes_env.tasks.step import INFO

    env = gym.make("nes_env/AirfoilNES-v1", observation="sensors", observation_delay=1)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert list(info) == [*INFO.names, "time", "speed", "flutter_speed", "terminated_by"]
    assert info["time"] == pytest.approx(0.01) and info["terminated_by"] == ""
    assert info["energy_wing"] == env.unwrapped._info[INFO.slice("energy_wing")][0]
    # every key from its own slot of the kernel's vector
    assert [info[name] for name in INFO.names] == env.unwrapped._info.tolist()


def test_layout_dict_writer_stores_each_value_under_its_name():
    from nes_env.layout import Field, Layout

    layout = Layout("probe", [Field("a"), Field("b"), Field("c")])
    d = {"c": None, "first": 1, "a": None, "b": None}
    layout.dict_writer()(d, [0.5, -1.0, 2.0])
    assert d == {"c": 2.0, "first": 1, "a": 0.5, "b": -1.0}
    assert list(d) == ["c", "first", "a", "b"]  # keys in place: the template's order kept
    with pytest.raises(ValueError, match=r"too many values|not enough values"):
        layout.dict_writer()(d, [0.5, -1.0])
    with pytest.raises(ValueError, match="fields of size 1"):
        Layout("vector", [Field("x", size=2)]).dict_writer()
