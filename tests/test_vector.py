"""Native vector env: reproduces single envs, autoreset conventions, SB3 adapter."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import nes_env  # noqa: F401  (registers the ids)
from nes_env.envs.vector import AirfoilNESVectorEnv
from nes_env.sb3.vec_env import SB3VecEnv
from nes_env.tasks.device import initial_settings


def compare_with_single_envs(n_envs, n_steps, seed, **kwargs):
    max_steps = kwargs.pop("max_episode_steps", 1000)
    venv = gym.make_vec("nes_env/AirfoilNES-v1", num_envs=n_envs, max_episode_steps=max_steps,
                        **kwargs)
    assert isinstance(venv, AirfoilNESVectorEnv)
    envs = [gym.make("nes_env/AirfoilNES-v1", max_episode_steps=max_steps, **kwargs)
            for _ in range(n_envs)]
    obs, info = venv.reset(seed=seed)
    for i, env in enumerate(envs):
        o, inf = env.reset(seed=seed + i)
        np.testing.assert_array_equal(obs[i], o)
        assert info["speed"][i] == inf["speed"]
    rng = np.random.default_rng(seed)
    n_done = 0
    for t in range(n_steps):
        actions = rng.uniform(-1, 1, size=venv.action_space.shape).astype(np.float32)
        obs, rewards, term, trunc, infos = venv.step(actions)
        for i, env in enumerate(envs):
            o, r, te, tr, inf = env.step(actions[i])
            assert (term[i], trunc[i]) == (te, tr), (t, i)
            assert rewards[i] == r
            if te or tr:
                n_done += 1
                np.testing.assert_array_equal(infos["final_obs"][i], o)
                assert infos["_final_obs"][i] and infos["_final_info"][i]
                assert infos["final_info"]["terminated_by"][i] == inf["terminated_by"]
                assert infos["final_info"]["reward_pitch"][i] == inf["reward_pitch"]
                o, inf = env.reset()
            else:
                for key in ("energy_wing", "power_nes", "nes_stiffness", "time"):
                    assert infos[key][i] == inf[key], key
            np.testing.assert_array_equal(obs[i], o)
    return n_done


def test_vector_env_reproduces_single_envs_across_autoresets():
    # short episodes force truncation-autoresets; large gusts above flutter force terminations
    n_done = compare_with_single_envs(6, 300, seed=11, max_episode_steps=120,
                                      speed_range=(17.5, 19.5), gust_amplitude_range=(1.0, 6.0))
    assert n_done >= 12


def test_vector_env_variants_match_too():
    compare_with_single_envs(3, 120, seed=5, tunable=("damping",), observe_nes=False,
                             wing="supercritical", max_episode_steps=50)


def test_vector_env_metadata_spaces_and_errors():
    venv = gym.make_vec("nes_env/AirfoilNES-v1", num_envs=4)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert venv.max_episode_steps == 1000  # the registered limit
    assert venv.single_observation_space.dtype == np.float32
    assert venv.observation_space.shape == (4, 10) and venv.action_space.shape == (4, 2)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros((4, 2)))
    obs, _ = venv.reset(seed=0)
    assert venv.observation_space.contains(obs)
    with pytest.raises(ValueError, match="actions"):
        venv.step(np.full((4, 2), 2.0))
    with pytest.raises(ValueError, match="actions"):
        venv.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="num_envs"):
        AirfoilNESVectorEnv(num_envs=0)
    obs_a, _ = venv.reset(seed=[5, 6, 7, 8])
    obs_b, _ = venv.reset(seed=5)
    np.testing.assert_array_equal(obs_a, obs_b)
    _, info = venv.reset(seed=0, options={"speed": 18.0})
    assert np.all(info["speed"] == 18.0)


def test_advance_flies_the_rows_step_flies_and_freezes_the_others():
    # windy rows cross several gust chunks; row 2 stops after 7 steps and keeps its state
    kwargs = {"turbulence": "dryden", "turbulence_intensity": 1.5,
              "gust_schedule": [(0.05, 1.0, 2.0)], "observe_gust": True}
    stepped, advanced = (AirfoilNESVectorEnv(num_envs=3, **kwargs) for _ in range(2))
    stepped.reset(seed=3)
    advanced.reset(seed=3)
    rows = advanced.task_batch
    rng = np.random.default_rng(0)
    running = np.ones(3, dtype=bool)
    for t in range(35):
        actions = rng.uniform(-1, 1, size=(3, 2)).astype(np.float32)
        obs, rewards, *_ , infos = stepped.step(actions)
        if t == 7:
            running[2] = False
            frozen = rows.states[2].copy(), rows.obs[2].copy()
        advanced.advance(actions, running)
        for i in np.nonzero(running)[0]:
            np.testing.assert_array_equal(rows.obs[i], obs[i])
            np.testing.assert_array_equal(rows.states[i], infos["state"][i])
            assert rows.rewards[i] == rewards[i]
            assert rows.info_column("gust_velocity")[i] == infos["gust_velocity"][i]
    np.testing.assert_array_equal(rows.states[2], frozen[0])
    np.testing.assert_array_equal(rows.obs[2], frozen[1])
    assert rows.status[2] == 0
    with pytest.raises(ValueError, match="stepping"):
        advanced.advance(np.zeros((3, 2)), np.ones(2, dtype=bool))
    with pytest.raises(ValueError, match="actions"):
        advanced.advance(np.full((3, 2), 2.0))
    with pytest.raises(RuntimeError, match="reset"):
        AirfoilNESVectorEnv(num_envs=1).advance(np.zeros((1, 2)))


def test_vector_render():
    venv = AirfoilNESVectorEnv(num_envs=2, render_mode="rgb_array")
    venv.reset(seed=0)
    frames = venv.render()
    assert len(frames) == 2 and frames[0].dtype == np.uint8


def test_sb3_adapter_conventions():
    venv = SB3VecEnv(gym.make_vec("nes_env/AirfoilNES-v1", num_envs=3, max_episode_steps=20))
    venv.seed(4)
    obs = venv.reset()
    single = gym.make("nes_env/AirfoilNES-v1", max_episode_steps=20)
    np.testing.assert_array_equal(obs[2], single.reset(seed=6)[0])
    assert venv.reset_infos[0]["speed"] > 0
    for _ in range(20):
        obs, rewards, dones, infos = venv.step(np.zeros((3, 2), dtype=np.float32))
        assert rewards.dtype == np.float32 and len(infos) == 3
    assert dones.all()
    for info in infos:
        assert info["terminal_observation"].shape == (10,)
        assert info["TimeLimit.truncated"] is True
    assert venv.get_attr("num_envs") == [3, 3, 3]
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * 3
    with pytest.raises(ValueError, match="autoreset_mode"):
        SB3VecEnv(gym.make_vec("CartPole-v1", num_envs=2, vectorization_mode="sync"))


def test_sb3_adapter_splits_infos_as_a_loop_over_sub_envs_would():
    venv = SB3VecEnv(gym.make_vec("nes_env/AirfoilNES-v1", num_envs=3))
    shared, some = np.ones(3, dtype=bool), np.array([False, True, False])
    infos = {"a": np.array([1.0, 2.0, 3.0]), "_a": shared, "b": np.arange(6.0).reshape(3, 2),
             "_b": shared, "c": np.array(["x", "", "z"], dtype=object), "_c": np.ones(3, bool),
             "d": np.array([7, 8, 9]), "_d": some, "e": [np.float32(0.5)] * 3,
             "final_obs": np.zeros((3, 2)), "_final_obs": some}
    expected = [{} for _ in range(3)]  # each sub-env's keys, values as Python scalars
    for key in ("a", "b", "c", "d", "e"):
        mask = infos.get(f"_{key}", np.ones(3, bool))
        for i in np.flatnonzero(mask):
            value = infos[key][i]
            expected[i][key] = value.item() if isinstance(value, np.generic) else value
    split = venv._split(infos)
    for got, want in zip(split, expected, strict=True):
        assert got.keys() == want.keys()
        for key, value in want.items():
            np.testing.assert_array_equal(got[key], value)
            assert type(got[key]) is type(value), key
    assert split[1]["d"] == 8 and "d" not in split[0] and split[2]["c"] == "z"
    assert venv._split({}) == [{}, {}, {}]


def test_sb3_trains_on_the_native_vector_env():
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import VecMonitor

    venv = VecMonitor(SB3VecEnv(gym.make_vec("nes_env/AirfoilNES-v1", num_envs=4,
                                             max_episode_steps=50)))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.set_logger(Logger(None, []))  # SB3's default makes /tmp/SB3-<date>
    model.learn(256)
    assert model.num_timesteps >= 256
    assert len(model.ep_info_buffer) > 0  # episodes finished and were monitored


def test_design_env_reward_equals_the_passive_semi_active_episode():
    """One design step = a full passive episode of AirfoilNES-v1 with the same NES."""
    design = gym.make("nes_env/AirfoilNESDesign-v0", response_duration=10.0).unwrapped
    _, cond = design.reset(seed=3)
    action = np.array([0.2, -0.6, 0.1, -0.3])
    nes = design.design_from_action(action)
    _, r_design, term, _, info = design.step(action)
    assert term
    env = gym.make("nes_env/AirfoilNES-v1", nes_mass_ratio=nes.mass_ratio,
                   nes_location=nes.location, nes_stiffness=nes.k_n2, nes_damping=nes.C_y2,
                   tunable=("damping",), change_weight=0.0, max_episode_steps=1000)
    env.reset(options={k: cond[k] for k in ("speed", "gust_amplitude",
                                                       "gust_length")})
    hold = np.array([initial_settings(env.unwrapped.config)[1]], dtype=np.float32)
    total, steps = 0.0, 0
    for _ in range(1000):
        _, r, term, trunc, _ = env.step(hold)
        total += r
        steps += 1
        if term or trunc:
            break
    assert r_design == pytest.approx(total / 1000 - 2.0 * nes.mass_ratio, rel=1e-4)
    assert info["terminated_by"] == ("" if steps == 1000 else info["terminated_by"])


@pytest.mark.parametrize("seed", [4, 6])
def test_next_step_mode_infos_equal_the_sync_env_when_rows_reset_apart(seed):
    """NEXT_STEP, rows resetting on different steps: every info key Gymnasium's sync vector
    env gives, values and masks, is the native env's (a row that does not reset keeps its
    speed and flutter speed)."""
    from gymnasium.vector import AutoresetMode

    kw = {"speed_range": (19.0, 20.5), "gust_amplitude_range": (3.0, 6.0),
          "pitch_limit": 0.3, "max_episode_steps": 150}  # episodes that end at their own step
    native = gym.make_vec("nes_env/AirfoilNES-v1", num_envs=3,
                          autoreset_mode=AutoresetMode.NEXT_STEP, **kw)
    sync = gym.make_vec("nes_env/AirfoilNES-v1", num_envs=3, vectorization_mode="sync", **kw)
    native.reset(seed=seed)
    sync.reset(seed=seed)
    rng = np.random.default_rng(seed)
    mixed = 0
    for _ in range(300):
        act = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        x, y = native.step(act), sync.step(act)
        for k in range(4):
            np.testing.assert_array_equal(x[k], y[k])
        for key, value in y[4].items():
            np.testing.assert_array_equal(x[4][key], value, err_msg=key)
        resets = y[4].get("_gust_amplitude")
        mixed += int(resets is not None and 0 < resets.sum() < 3)
    assert mixed > 0  # some steps reset some rows and not others
