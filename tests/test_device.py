"""The semi-active NES device: the work of every setting change, the energy balance with
switching, the self-powered store, the first-order response, and the v0/v1 ids."""

import gymnasium as gym
import numpy as np
import pytest

import nes_env
from nes_env.envs.vector import AirfoilNESVectorEnv
from nes_env.tasks.config import CONST, EnvConfig
from nes_env.tasks.device import damping_of, stiffness_of
from nes_env.tasks.episode import FlightCondition, start_episode, start_workspace
from nes_env.tasks.observation import observation_layout
from nes_env.tasks.step import (
    INFO,
    INFO_BLOCKS,
    WORKSPACE,
    control_interval_pair,
    step_one,
    step_one_pair,
    step_recorded,
    step_recorded_pair,
    step_reward,
    step_reward_pair,
)

CALM = FlightCondition(speed=18.0, gust_amplitude=0.0, gust_length=1.0, nes_mass_ratio=0.05,
                       nes_location=-0.3, unit_start=(0.0, 0.0))


def device_at(y2, **kwargs):
    """A workspace at rest but for the NES deflected by y2 [m], and its constants."""
    cfg = EnvConfig(**kwargs)
    ws = start_workspace(cfg, start_episode(cfg, CALM))
    ws[WORKSPACE.slice("state")] = [0.0, 0.0, y2, 0.0, 0.0, 0.0]
    return cfg, ws, cfg.const_array(1000)


def step(cfg, ws, const, action):
    obs = np.zeros(len(observation_layout(cfg)), dtype=np.float32)
    step_one(ws, np.asarray(action, dtype=np.float64), 1, const, np.empty(0), obs)
    return INFO.unpack(ws[WORKSPACE.slice("info")]), obs


@pytest.mark.parametrize("y2", [0.05, -0.12, 0.0])
def test_a_switch_costs_exactly_the_jump_of_the_nes_potential(y2):
    cfg, ws, const = device_at(y2, actuation="ideal", actuator_time_constant=0.0)
    k0 = ws[WORKSPACE.slice("params")][nes_env.params.P["k_n2"]]
    info, _ = step(cfg, ws, const, [1.0, 0.3])  # stiffen to the top of the range
    k1 = stiffness_of(1.0, const)
    assert info["nes_stiffness"] == k1 and info["nes_damping"] == damping_of(0.3, const)
    expected = 0.25 * (k1 - k0) * y2 * y2 * y2 * y2
    assert info["actuator_work"] == pytest.approx(expected, rel=1e-15, abs=0.0)
    assert info["actuator_work_injected"] == pytest.approx(max(expected, 0.0), rel=1e-15)
    assert info["actuator_work_absorbed"] == 0.0
    info, _ = step(cfg, ws, const, [1.0, -1.0])  # a damping change alone takes no work
    assert info["actuator_work"] == 0.0
    y = ws[WORKSPACE.slice("state")][2]
    info, _ = step(cfg, ws, const, [-1.0, -1.0])  # softening: the device absorbs
    assert info["actuator_work_absorbed"] == pytest.approx(
        0.25 * (k1 - stiffness_of(-1.0, const)) * y ** 4, rel=1e-15, abs=0.0)


def test_self_powered_device_stiffens_only_with_stored_energy():
    cfg, ws, const = device_at(0.1, actuation="self-powered", actuator_time_constant=0.0,
                               storage_efficiency=0.8)
    k0 = ws[WORKSPACE.slice("params")][nes_env.params.P["k_n2"]]
    info, obs = step(cfg, ws, const, [1.0, 0.0])  # empty store: no stiffening at all
    assert info["nes_stiffness"] == k0 and info["actuator_work"] == 0.0
    assert info["energy_store"] == 0.0 and obs[-1] == 0.0
    y = ws[WORKSPACE.slice("state")][2]  # where the next step starts
    info, obs = step(cfg, ws, const, [-1.0, 0.0])  # soften: 80 % of the work is stored
    absorbed = 0.25 * (k0 - stiffness_of(-1.0, const)) * y ** 4
    assert info["actuator_work_absorbed"] == pytest.approx(absorbed, rel=1e-14)
    assert info["energy_store"] == pytest.approx(0.8 * absorbed, rel=1e-14)
    assert obs[-1] == pytest.approx(0.8 * absorbed / cfg.storage_capacity, rel=1e-6)
    store = info["energy_store"]
    info, _ = step(cfg, ws, const, [1.0, 0.0])  # stiffen: only as far as the store pays
    assert info["actuator_work_injected"] == pytest.approx(store, rel=1e-12)
    assert info["energy_store"] == 0.0
    assert stiffness_of(-1.0, const) < info["nes_stiffness"] < stiffness_of(1.0, const)


def test_first_order_response_reaches_the_command_with_the_time_constant():
    tau = 0.02
    cfg, ws, const = device_at(0.0, actuation="ideal", actuator_time_constant=tau,
                               max_substep=1e-3)
    c0 = ws[WORKSPACE.slice("params")][nes_env.params.P["C_y2"]]
    info, _ = step(cfg, ws, const, [0.0, 1.0])
    c_cmd = damping_of(1.0, const)
    # after one control step (10 RK4 steps of 1 ms, each moving by 1 − e^(−dt/τ))
    assert info["nes_damping"] == pytest.approx(c_cmd + (c0 - c_cmd) * np.exp(-0.01 / tau),
                                                rel=1e-12)


def energy_error(kwargs, seed, n_steps=300):
    """|E_end − E_start − Σ (aero_work − dissipations + actuator_work)| over an episode of
    random switching, and the energy scale."""
    env = gym.make("nes_env/AirfoilNES-v1", **kwargs).unwrapped
    _, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    e0 = info["energy_wing"] + info["energy_nes"]
    flows = 0.0
    for _ in range(n_steps):
        _, _, term, _, info = env.step(env.action_space.sample())
        flows += (info["aero_work"] - info["structural_dissipation"] - info["nes_dissipation"]
                  + info["actuator_work"])
        if term:
            break
    e1 = info["energy_wing"] + info["energy_nes"]
    return abs(e1 - e0 - flows), max(e0, e1)


RESOLVED = {"stiffness_range": (1e3, 2e5)}  # the NES stays resolved by 1 ms RK4 steps


@pytest.mark.parametrize("kwargs", [
    {"actuation": "ideal", "actuator_time_constant": 0.0, **RESOLVED},
    {"actuation": "ideal", "actuator_time_constant": 0.02, **RESOLVED},
    {"actuation": "self-powered"},
    {"actuation": "self-powered", "gust_schedule": [(0.5, 3.0, 1.5)]},
    {"actuation": "ideal", "wing": "supercritical", "speed_range": (18.5, 19.0), **RESOLVED},
    {"actuation": "self-powered", "nes_linear_stiffness": 35.0},  # a held linear spring too
])
def test_energy_balance_with_switching_converges_at_fourth_order(kwargs):
    """ΔE = aero (and gust) work − structural and NES damper dissipation + actuator work,
    to integration accuracy over 3 s of random switching: below 1e-6 of the energy at 1 ms
    RK4 steps, and 10–16 times smaller at 0.5 ms (fourth order)."""
    coarse, scale = energy_error({**kwargs, "max_substep": 1e-3}, seed=2)
    fine, _ = energy_error({**kwargs, "max_substep": 5e-4}, seed=2)
    assert coarse < 1e-6 * scale
    assert fine < coarse / 9


def test_energy_balance_holds_in_turbulence():
    """The gust's work is in aero_work: the balance holds in turbulence too, to ~1e-4 of the
    energy (the gust velocity is continuous but rough, which limits RK4's accuracy; no
    order either: the turbulence sampled at half steps changes with the step)."""
    for seed in (3, 7):
        error, scale = energy_error({"turbulence": "von_karman", "turbulence_intensity": 1.5},
                                    seed=seed)
        assert error < 1e-3 * scale


@pytest.mark.parametrize("wing,speeds", [("subcritical", (17.0, 19.5)),
                                         ("supercritical", (18.0, 19.0)),
                                         ("table1", (15.0, 18.0))])
def test_self_powered_store_never_goes_negative_nor_pays_more_than_it_stored(wing, speeds):
    """≥ 1e5 random-action steps over three wings: the store stays in [0, capacity], the
    injected work never exceeds η × the absorbed work, and the vector env is bit for bit
    the single env."""
    eta, n_envs, n_steps = 0.6, 12, 3000
    kw = {"wing": wing, "speed_range": speeds, "storage_efficiency": eta,
          "gust_amplitude_range": (1.0, 4.0)}
    venv = AirfoilNESVectorEnv(num_envs=n_envs, max_episode_steps=400, **kw)
    venv.reset(seed=10)
    rng = np.random.default_rng(0)
    injected = absorbed = 0.0
    single = gym.make("nes_env/AirfoilNES-v1", max_episode_steps=400, **kw)
    s_obs, _ = single.reset(seed=10)
    for _ in range(n_steps):
        actions = rng.uniform(-1, 1, size=(n_envs, 2)).astype(np.float32)
        obs, _, term, trunc, infos = venv.step(actions)
        src = {k: np.where(term | trunc, infos["final_info"][k], infos[k])
               if "final_info" in infos else infos[k]
               for k in ("energy_store", "actuator_work_injected", "actuator_work_absorbed")}
        assert np.all(src["energy_store"] >= 0.0)
        assert np.all(src["energy_store"] <= venv.config.storage_capacity)
        injected += src["actuator_work_injected"].sum()
        absorbed += src["actuator_work_absorbed"].sum()
        assert injected <= eta * absorbed * (1 + 1e-12) + 1e-15
        s_obs, _, s_term, s_trunc, _ = single.step(actions[0])
        first = infos["final_obs"][0] if (term[0] or trunc[0]) else obs[0]
        assert np.array_equal(s_obs, first)
        if s_term or s_trunc:
            s_obs, _ = single.reset()
            assert np.array_equal(s_obs, obs[0])
    assert n_envs * n_steps >= 3.6e4 and absorbed > 0.0 and injected > 0.0


@pytest.mark.parametrize("kwargs,windy", [
    ({"actuation": "self-powered", "storage_efficiency": 0.6}, False),  # lagged, self-powered
    ({"actuation": "self-powered", "actuator_time_constant": 0.0}, False),
    ({"actuation": "ideal", "actuator_time_constant": 0.02, "work_weight": 1e3}, True),
    ({"actuation": "self-powered", "tunable": ["damping"]}, False),
])
def test_a_planners_step_is_the_envs_step_bit_for_bit(kwargs, windy):
    """step_reward (what the planner flies) = step_one in reward and status, and in the
    workspace's state, parameters, settings, command, store, reward terms and device work,
    over 300 random and held commands; self-powered, the store empties on a stiffening (its
    limit binds) and fills again. step_recorded (what a passive episode flies) = step_one
    in the whole workspace, every info value included (the pairs: the test after)."""
    cfg = EnvConfig(**kwargs)
    ws = start_workspace(cfg, start_episode(cfg, CALM))
    ws[WORKSPACE.slice("state")] = [0.01, 0.05, 0.03, 0.0, 0.0, 0.0]  # wing and NES moving
    const = cfg.const_array(1000)
    mirror, recorded = ws.copy(), ws.copy()
    obs = np.zeros(len(observation_layout(cfg)), dtype=np.float32)
    n = 2 * int(const[CONST.at.substeps]) + 1
    info0 = WORKSPACE.slice("info").start
    dev = INFO.slice("actuator_work").start
    compared = np.r_[np.arange(info0), info0 + np.arange(*INFO_BLOCKS["reward"].indices(
        INFO.size)), info0 + np.arange(dev, dev + 3)]
    rng = np.random.default_rng(4)
    k = len(cfg.tunable)
    emptied = 0
    for t in range(300):
        action = rng.uniform(-1, 1, k) if t % 5 else np.ones(k)
        if t % 7 == 6:  # held: the device settles, the interval is one RK4 call
            action = ws[WORKSPACE.slice("command")][-k:].copy() if k == 1 else \
                ws[WORKSPACE.slice("command")].copy()
        gust = 0.5 * np.sin(0.01 * (t * n + np.arange(n))) if windy else np.empty(0)
        store_before = ws[WORKSPACE.at.store]
        r1, s1 = step_one(ws, action, t + 1, const, gust, obs)
        r2, s2 = step_reward(mirror, action, t + 1, const, gust)
        r3, s3, w_end = step_recorded(recorded, action, t + 1, const, gust)
        assert (r1, s1) == (r2, s2) == (r3, s3)
        np.testing.assert_array_equal(ws[compared], mirror[compared])
        np.testing.assert_array_equal(ws, recorded)
        assert w_end == ws[WORKSPACE.slice("info")][INFO.slice("gust_velocity").start]
        emptied += int(store_before > 0.0 and ws[WORKSPACE.at.store] == 0.0)
        if s1 != 0:
            break
    assert t == 299
    if cfg.actuation == "self-powered" and "stiffness" in cfg.tunable:
        assert emptied > 0


@pytest.mark.parametrize("kwargs,windy", [
    ({"actuation": "self-powered", "storage_efficiency": 0.6}, False),  # lagged, self-powered
    ({"actuation": "self-powered", "actuator_time_constant": 0.0}, False),
    ({"actuation": "ideal", "actuator_time_constant": 0.02, "work_weight": 1e3}, True),
    ({"actuation": "self-powered", "tunable": ["damping"]}, False),
])
def test_two_workspaces_side_by_side_are_each_alone(kwargs, windy):
    """step_recorded_pair, step_one_pair and step_reward_pair (two workspaces' intervals
    side by side: both devices moving, neither, or one of them) = step_recorded, step_one
    and step_reward of each, bit for bit, over 200 steps with actions, gusts and step
    counts of their own; then the second leaves the bounds in the middle of an interval
    while the first flies on alone."""
    cfg = EnvConfig(**kwargs)
    const = cfg.const_array(1000)
    n_sub = int(const[CONST.at.substeps])
    n = 2 * n_sub + 1
    first = start_workspace(cfg, start_episode(cfg, CALM))
    first[WORKSPACE.slice("state")] = [0.01, 0.05, 0.03, 0.0, 0.0, 0.0]
    second = first.copy()
    second[WORKSPACE.slice("state")] = [-0.005, 0.02, -0.01, 0.1, 0.0, 0.0]
    alone = {kind: [first.copy(), second.copy()] for kind in ("recorded", "one", "reward")}
    paired = {kind: [first.copy(), second.copy()] for kind in ("recorded", "one", "reward")}
    n_obs = len(observation_layout(cfg))
    obs = [np.zeros(n_obs, dtype=np.float32) for _ in range(4)]
    rng = np.random.default_rng(7)
    k = len(cfg.tunable)
    command = WORKSPACE.slice("command")

    def held(ws):
        return ws[command][-k:].copy()

    def one_step(t, actions, gusts):
        steps = (t + 1, t + 3)
        a, b = alone["recorded"]
        ra, sa, wa = step_recorded(a, actions[0], steps[0], const, gusts[0])
        rb, sb, wb = step_recorded(b, actions[1], steps[1], const, gusts[1])
        a, b = paired["recorded"]
        assert step_recorded_pair(a, const, gusts[0], actions[0], steps[0], b, const,
                                  gusts[1], actions[1], steps[1]) == (ra, sa, wa, rb, sb, wb)
        a, b = alone["one"]
        expected = (*step_one(a, actions[0], steps[0], const, gusts[0], obs[0]),
                    *step_one(b, actions[1], steps[1], const, gusts[1], obs[1]))
        a, b = paired["one"]
        assert step_one_pair(a, const, gusts[0], actions[0], steps[0], obs[2], b, const,
                             gusts[1], actions[1], steps[1], obs[3]) == expected
        np.testing.assert_array_equal(obs[0], obs[2])
        np.testing.assert_array_equal(obs[1], obs[3])
        a, b = alone["reward"]
        expected = (*step_reward(a, actions[0], steps[0], const, gusts[0]),
                    *step_reward(b, actions[1], steps[1], const, gusts[1]))
        a, b = paired["reward"]
        assert step_reward_pair(a, const, gusts[0], actions[0], steps[0], b, const,
                                gusts[1], actions[1], steps[1]) == expected
        for kind in alone:
            for m in range(2):
                np.testing.assert_array_equal(alone[kind][m], paired[kind][m])
        return sa, sb

    for t in range(200):
        a_now, b_now = alone["recorded"]
        action_a = rng.uniform(-1, 1, k) if t % 5 else held(a_now)
        action_b = (action_a.copy() if t % 3 == 0 else held(b_now) if t % 7 == 6
                    else rng.uniform(-1, 1, k))
        gust = 0.5 * np.sin(0.01 * (t * n + np.arange(n))) if windy else np.empty(0)
        assert one_step(t, (action_a, action_b), (gust, -gust)) == (0, 0)
    # the second wing 0.1 rad short of the pitch bound, pitching at 25 rad/s: it leaves
    # the bounds 4 ms into the next interval
    bound = const[CONST.at.bounds + 1]  # θ's
    for kind in alone:
        for ws in (alone[kind][1], paired[kind][1]):
            ws[WORKSPACE.slice("state")] = [0.0, bound - 0.1, 0.0, 0.0, 25.0, 0.0]
    probe_a, probe_b = alone["recorded"][0].copy(), alone["recorded"][1].copy()
    actions = (rng.uniform(-1, 1, k), rng.uniform(-1, 1, k))
    gusts = (np.zeros(n), np.zeros(n)) if windy else (np.empty(0), np.empty(0))
    *_, done_a, st_a, _, done_b, st_b = control_interval_pair(
        probe_a, const, gusts[0], actions[0], probe_b, const, gusts[1], actions[1], True)
    assert (done_a, st_a) == (n_sub, 0) and 0 < done_b < n_sub and st_b != 0
    status_a, status_b = one_step(200, actions, gusts)
    assert status_a == 0 and status_b != 0


def test_v0_is_the_ideal_instantaneous_device_and_v1_the_self_powered_one():
    v0 = gym.make("nes_env/AirfoilNES-v0").unwrapped.config
    v1 = gym.make("nes_env/AirfoilNES-v1").unwrapped.config
    assert (v0.actuation, v0.actuator_time_constant) == ("ideal", 0.0)
    assert v1.actuation == "self-powered" and v1.actuator_time_constant == pytest.approx(1 / 190)
    assert v1.storage_efficiency == 0.8
    assert gym.make("nes_env/AirfoilNES-v1").observation_space.shape == (10,)
    assert gym.make("nes_env/AirfoilNES-v0").observation_space.shape == (9,)


def test_a_held_linear_spring_raises_the_linear_flutter_speed_the_agent_is_told():
    """``nes_linear_stiffness`` adds k_n0 y2 to the NES spring (held: the device pays only for
    changing k_n2): tuned near the bare wing's flutter frequency it raises the linear flutter
    speed, which the observation's U / U_f reports; 0 keeps the purely cubic NES bit for bit."""
    from nes_env.analysis.flutter import flutter_speed

    cubic = EnvConfig.from_kwargs(nes_mass_ratio=0.05, nes_location=1.68)
    linear = EnvConfig.from_kwargs(nes_mass_ratio=0.05, nes_location=1.68,
                                   nes_linear_stiffness=35.0)
    u_cubic, u_linear = flutter_speed(cubic.system()).speed, flutter_speed(linear.system()).speed
    assert u_linear > u_cubic + 1.0
    ratio = {}
    for name, kw in (("cubic", {}), ("zero", {"nes_linear_stiffness": 0.0}),
                     ("linear", {"nes_linear_stiffness": 35.0})):
        env = gym.make("nes_env/AirfoilNES-v1", nes_mass_ratio=0.05, nes_location=1.68, **kw)
        obs, _ = env.reset(seed=4, options={"speed": 18.0})
        ratio[name] = obs
    np.testing.assert_array_equal(ratio["cubic"], ratio["zero"])
    names = [e.name for e in observation_layout(EnvConfig.from_kwargs())]
    k = names.index("speed_ratio")
    assert ratio["cubic"][k] == pytest.approx(18.0 / u_cubic, rel=1e-6)
    assert ratio["linear"][k] == pytest.approx(18.0 / u_linear, rel=1e-6)
