"""The planner's predictions and the model-predictive controller built on them."""

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import nes_env  # noqa: F401  (registers the ids)
from baselines import resolve_policy
from baselines.mpc import MPCController, mpc_placement
from nes_env.envs.vector import AirfoilNESVectorEnv
from nes_env.evaluation.evaluate import evaluate, passive_rollouts, policy_rollouts
from nes_env.evaluation.metrics import episode_metrics
from nes_env.evaluation.suites import load_suite
from nes_env.params import ParameterError
from nes_env.tasks.config import CONST
from nes_env.tasks.planning import sequence_returns
from nes_env.tasks.step import INFO, WORKSPACE


def _scenario(name: str, duration: float):
    scenarios, _ = load_suite("test")
    return replace(next(s for s in scenarios if s.name == name), duration=duration)


TURBULENT = {**mpc_placement(), "turbulence": "dryden"}


def _turbulent_rows(steps: int):
    """Three rows of the MPC's task in Dryden turbulence, ``steps`` steps into a flight."""
    venv = AirfoilNESVectorEnv(num_envs=3, **TURBULENT)
    venv.reset(seed=[1, 2, 3])
    for _ in range(steps):
        venv.step(np.full((3, 2), 0.3, dtype=np.float32))
    return venv.task_batch


def test_a_prediction_is_the_env_flying_that_sequence_bit_for_bit():
    """sequence_returns from a vector env's rows = the env stepped with those actions, and
    the rows it predicted from are left as they were."""
    batch = _turbulent_rows(5)
    rng = np.random.default_rng(0)
    seqs = rng.uniform(-1, 1, size=(3, 4, 7, 2)).astype(np.float32).astype(np.float64)
    before = batch.WS.copy()
    # the env's own gust is not the persistence forecast: predict in calm air and fly a
    # copy of the rows with the gust switched off
    ret, ended = sequence_returns(batch.WS, batch.steps, batch.const, seqs)
    np.testing.assert_array_equal(batch.WS, before)
    assert (ended == 7).all()
    for k in range(4):
        calm = AirfoilNESVectorEnv(num_envs=3, **mpc_placement())
        calm.reset(seed=[1, 2, 3])
        calm.task_batch.WS[:] = before
        calm.task_batch.steps[:] = batch.steps
        total = np.zeros(3)
        for t in range(7):
            _, r, *_ = calm.step(seqs[:, k, t].astype(np.float32))
            total += r
        np.testing.assert_array_equal(ret[:, k], total)


def test_a_prediction_ends_at_a_failure_and_charges_it():
    venv = AirfoilNESVectorEnv(num_envs=1, **mpc_placement())
    venv.reset(seed=0)
    batch = venv.task_batch
    batch.states[0, 1] = 0.99 * venv.config.pitch_limit
    batch.states[0, 4] = 50.0  # pitching out of its limit within a step
    ret, ended = sequence_returns(batch.WS, batch.steps, batch.const, np.zeros((1, 1, 5, 2)))
    assert ended[0, 0] == 1
    assert ret[0, 0] < -venv.config.failure_step_cost * 900


@pytest.mark.parametrize("bad", [np.full((1, 2, 3, 2), 1.5), np.full((1, 2, 3, 2), np.nan)])
def test_a_prediction_refuses_actions_outside_the_box(bad):
    venv = AirfoilNESVectorEnv(num_envs=1, **mpc_placement())
    venv.reset(seed=0)
    b = venv.task_batch
    with pytest.raises(ValueError, match="actions"):
        sequence_returns(b.WS, b.steps, b.const, bad)


@pytest.mark.parametrize(("key", "value"), [("gust_now", np.zeros(3)),
                                            ("gusts", np.zeros((1, 7)))])
def test_a_prediction_refuses_gusts_of_the_wrong_shape(key, value):
    venv = AirfoilNESVectorEnv(num_envs=1, **mpc_placement())
    venv.reset(seed=0)
    b = venv.task_batch
    with pytest.raises(ValueError, match=f"^{key} is invalid: its shape"):
        sequence_returns(b.WS, b.steps, b.const, np.zeros((1, 2, 3, 2)), **{key: value})


@pytest.mark.parametrize(("key", "value"), [("horizon", 0.0), ("samples", 3), ("samples", 2.5),
                                            ("method", "ilqr"), ("noise", -1.0),
                                            ("iterations", 0), ("seed", -1),
                                            ("objective", {"speed": 18.0}),
                                            ("objective", {"pitch_weight": -1.0}),
                                            ("objective", {}), ("objective", [1.0]),
                                            ("prediction_substeps", 0),
                                            ("prediction_substeps", 11),
                                            ("prediction_substeps", 2.5)])
def test_bad_mpc_settings_name_the_parameter(key, value):
    with pytest.raises(ParameterError, match=key):
        MPCController(**{key: value})


def test_an_objective_weighs_the_plans_and_leaves_the_task_reward():
    """objective={"pitch_weight": 10} plans as the MPC of a task with that weight does, the
    same commands bit for bit, while the env it is flown in keeps the task's reward."""
    sc = _scenario("test-11", 0.3)
    settings = {"samples": 16, "horizon": 0.1}
    weighted = MPCController(**settings, objective={"pitch_weight": 10.0})
    kwargs = {**mpc_placement(), "pitch_weight": 10.0}
    task = MPCController(**settings, env_kwargs=kwargs)
    assert weighted.planning.failure_step_cost == task.config.failure_step_cost == 11.0
    assert (weighted.__name__, task.__name__) == ("mpc-pitch10", "mpc")  # never the yardstick
    flown = policy_rollouts(weighted, [sc], weighted.env_kwargs)[0]
    as_task = policy_rollouts(task, [sc], kwargs)[0]
    np.testing.assert_array_equal(flown.actions, as_task.actions)
    np.testing.assert_allclose(10.0 * flown.info("reward_pitch"), as_task.info("reward_pitch"))
    plain = policy_rollouts(MPCController(**settings), [sc], weighted.env_kwargs)[0]
    assert not np.array_equal(plain.actions, flown.actions)  # it changed the plans


def test_a_coarser_prediction_is_the_coarser_task_and_near_the_exact_one():
    """prediction_substeps=5 scores the plans as the task of 2 ms RK4 steps does, bit for
    bit (its step, steps an interval and actuator decay), within 1 % of the exact
    prediction's returns, and names itself so it is never the yardstick."""
    batch = _turbulent_rows(20)
    cands = np.random.default_rng(0).uniform(-1, 1, size=(3, 16, 30, 2))
    coarse = MPCController(samples=16, prediction_substeps=5, objective={"pitch_weight": 30})
    exact = MPCController(samples=16, objective={"pitch_weight": 30})
    coarse_task = AirfoilNESVectorEnv(num_envs=1, **TURBULENT, max_substep=0.002,
                                      pitch_weight=30.0).task_batch.const
    assert coarse_task[CONST.at.substeps] == 5 and batch.const[CONST.at.substeps] == 10
    gust = batch.info[:, INFO.slice("gust_velocity").start]
    J = coarse._objectives(batch, cands, gust)
    np.testing.assert_array_equal(J, sequence_returns(batch.WS, batch.steps, coarse_task,
                                                      cands, gust)[0])
    J_exact = exact._objectives(batch, cands, gust)
    assert not np.array_equal(J, J_exact)
    np.testing.assert_allclose(J, J_exact, rtol=0.01)
    assert (coarse.__name__, exact.__name__) == ("mpc-pitch30-rk5", "mpc-pitch30")
    assert MPCController(prediction_substeps=5).__name__ == "mpc-rk5"
    assert MPCController(prediction_substeps=10)._planned is None  # the task's own step


def test_the_mpc_plans_a_damping_only_device():
    kwargs = {**mpc_placement(), "tunable": ("damping",)}
    mpc = MPCController(samples=8, horizon=0.05, env_kwargs=kwargs)
    r = policy_rollouts(mpc, [_scenario("test-05", 0.1)], kwargs)[0]
    assert r.actions.shape == (10, 1)
    # it starts from the device's own damping command, not its stiffness one
    venv = AirfoilNESVectorEnv(num_envs=1, **kwargs)
    venv.reset(seed=0)
    mpc.reset()
    start = mpc._warm_start(venv.task_batch)
    command = venv.task_batch.WS[0, WORKSPACE.slice("command")]
    np.testing.assert_array_equal(start[0, 0], command[1:])


def test_a_plan_made_steps_ago_is_shifted_by_the_steps_flown_since():
    """Between plans the planner's warm start and ``planned`` read the last plan that many
    steps on (its last command held to the horizon); a row reset since holds its command."""
    mpc = MPCController(samples=12, horizon=0.05)
    venv = AirfoilNESVectorEnv(num_envs=2, max_episode_steps=6, **mpc.env_kwargs)
    obs, _ = venv.reset(seed=0)
    mpc.act(obs, venv.task_batch)
    plan = mpc._plan.copy()
    for d in (1, 2, 3):
        obs, *_ = venv.step(mpc.planned(venv.task_batch))
        shifted = mpc._warm_start(venv.task_batch)
        ahead = np.minimum(np.arange(mpc.horizon_steps) + d, mpc.horizon_steps - 1)
        np.testing.assert_array_equal(shifted, plan[:, ahead])
        np.testing.assert_array_equal(mpc.planned(venv.task_batch),
                                      plan[:, min(d, mpc.horizon_steps - 1)].astype(np.float32))
    for _ in range(3):  # the episodes end at 6 steps and begin anew
        obs, *_ = venv.step(mpc.planned(venv.task_batch))
    command = venv.task_batch.WS[:, WORKSPACE.slice("command")]
    np.testing.assert_array_equal(mpc.planned(venv.task_batch), command.astype(np.float32))


def test_the_mpc_is_not_a_function_of_the_observation_alone():
    with pytest.raises(TypeError, match="model"):
        MPCController()(np.zeros((1, 16)))


def test_the_mpc_suppresses_an_lco_the_best_passive_nes_lets_grow():
    """test-19 (18.8 m/s, past the bare wing's flutter speed): the best passive NES diverges
    there; the perfect-model controller holds the wing, with the task's own self-powered
    device (no work from outside the store: the ledger says so), deterministically."""
    sc = _scenario("test-19", 3.0)
    mpc = MPCController(samples=24, horizon=0.2)
    first = policy_rollouts(mpc, [sc], mpc.env_kwargs, mpc.env_id)[0]
    again = policy_rollouts(mpc, [sc], mpc.env_kwargs, mpc.env_id)[0]
    np.testing.assert_array_equal(first.actions, again.actions)  # same seed, same plans
    passive = passive_rollouts(resolve_policy("optimized-passive").policy, [sc])[0]
    m_mpc, m_passive = episode_metrics(first), episode_metrics(passive)
    assert m_mpc.outcome != "structural_limit"
    assert m_mpc.metrics["rms_theta"] < 0.5 * m_passive.metrics["rms_theta"]
    assert first.total_reward > passive.total_reward
    assert first.info("actuator_work_injected").sum() <= first.info("actuator_work_absorbed"
                                                                     ).sum() + 1e-12


def test_replaying_the_mpc_commands_in_the_single_env_reproduces_its_return():
    sc = _scenario("test-05", 1.0)
    mpc = MPCController(samples=16, horizon=0.1)
    r = policy_rollouts(mpc, [sc], mpc.env_kwargs, mpc.env_id)[0]
    env = gym.make(mpc.env_id, max_episode_steps=len(r.actions),
                   horizon_steps=len(r.actions), **mpc.env_kwargs)
    env.reset(seed=sc.seed, options=sc.options())
    total = 0.0
    for a in r.actions:
        total += env.step(a.astype(np.float32))[1]
    assert total == pytest.approx(r.total_reward, abs=1e-9)


def test_the_mpc_is_resolved_by_name_and_flies_the_protocol(tmp_path):
    resolved = resolve_policy("mpc")
    assert resolved.kind == "semi-active" and resolved.env_kwargs == mpc_placement()
    suite = tmp_path / "one.json"
    sc = _scenario("test-05", 0.3)
    import json

    suite.write_text(json.dumps({"version": 3, "suites": {"tiny": [sc.as_dict()]}}))
    ev = evaluate(resolve_policy("mpc"), "tiny", suite_path=suite)
    assert ev.episodes[0].outcome != "structural_limit"


def test_captured_share_closed_forms():
    from baselines.oracle import captured

    assert captured(-5.0, -10.0, -2.0) == pytest.approx(5 / 8)
    assert captured(-10.0, -10.0, -2.0) == 0.0 and captured(-2.0, -10.0, -2.0) == 1.0
    assert captured(-1.0, -10.0, -10.0) is None  # nothing to capture


@pytest.mark.parametrize("turbulent", [False, True])
def test_the_episode_optimum_beats_its_starts_and_replays_in_the_single_env(turbulent):
    """Never worse than any start (a causal policy's commands among them); its commands,
    replayed through gym.make, give its return to 1e-9 — also when it foresaw turbulence."""
    from baselines.oracle import episode_optimum

    kwargs = {**mpc_placement(), **({"turbulence": "dryden"} if turbulent else {})}
    scenarios = [_scenario("test-19", 0.6), _scenario("test-05", 0.6)]
    mpc = MPCController(samples=16, horizon=0.1, env_kwargs=kwargs)
    flown = policy_rollouts(mpc, scenarios, kwargs)
    optima = episode_optimum(scenarios, {"mpc": [r.actions for r in flown]},
                             env_kwargs=kwargs, sweeps=1, window=0.1, samples=8)
    for o, r in zip(optima, flown, strict=True):
        assert o.total_reward >= max(o.start_returns.values()) - 1e-12
        assert o.total_reward >= r.total_reward - 1e-12
        assert o.start_returns["mpc"] == pytest.approx(r.total_reward, abs=1e-12)
        env = gym.make(mpc.env_id, max_episode_steps=len(o.actions),
                       horizon_steps=len(o.actions), **kwargs)
        env.reset(seed=o.scenario.seed, options=o.scenario.options())
        total = 0.0
        for a in o.actions:
            _, reward, terminated, _, _ = env.step(a)
            total += reward
            if terminated:
                break
        assert total == pytest.approx(o.total_reward, abs=1e-9)


def test_the_mpc_flies_the_closed_loop_diagram_and_is_recorded(tmp_path):
    from nes_env.evaluation.closed_loop import closed_loop_sweep
    from nes_env.recording.reader import load_episode

    mpc = MPCController(samples=12, horizon=0.05)
    diagram = closed_loop_sweep(mpc, [18.0, 19.0], amplitudes=(0.05,), directions=("up",),
                                settle=0.3, window=0.2)
    assert len(diagram.points) == 4 and diagram.policy == "mpc"
    assert all(p.kind != "diverged" for p in diagram.points)
    suite = tmp_path / "one.json"
    import json

    suite.write_text(json.dumps({"version": 3, "suites": {
        "tiny": [_scenario("test-19", 0.2).as_dict()]}}))
    ev = evaluate(mpc, "tiny", suite_path=suite, keep_rollouts=True)
    path = ev.record(tmp_path / "mpc.rrd")
    episode = load_episode(path)
    assert "mpc" in episode["name"]
    assert any(k.startswith("action") for k in episode["series"])  # its commands recorded


def test_a_report_scores_every_policy_on_the_yardstick_of_its_suite(tmp_path):
    """achievable_shares: (J − J_passive) / (J_oracle − J_passive) on mean returns, from the
    device-limits file; None when the file's suite is another version or other scenarios."""
    import json

    from nes_env.evaluation.evaluate import Evaluation
    from nes_env.evaluation.metrics import EpisodeResult
    from training.report import achievable_shares

    def ev(name, returns, version=3, names=("a", "b")):
        eps = [EpisodeResult(n, 0, 18.0, 1.0, 1000, "decayed", {"return": r})
               for n, r in zip(names, returns, strict=True)]
        return Evaluation(name, "test", version, eps)

    path = tmp_path / "limits.json"
    path.write_text(json.dumps({"suites": {"test": {"suite_version": 3, "scenarios": [
        {"scenario": "a", "oracle_return": -1.0, "passive_return": -11.0},
        {"scenario": "b", "oracle_return": -3.0, "passive_return": -13.0}]}}}))
    shares = achievable_shares([ev("rl", [-6.0, -8.0]), ev("law", [-11.0, -13.0])], "test",
                               path)
    assert shares == {"rl": pytest.approx(0.5), "law": 0.0}
    assert achievable_shares([ev("rl", [-6.0, -8.0], version=2)], "test", path) is None
    assert achievable_shares([ev("rl", [-6.0, -8.0], names=("a", "c"))], "test", path) is None
    assert achievable_shares([ev("rl", [-6.0, -8.0])], "stress", path) is None
    assert achievable_shares([ev("rl", [-6.0, -8.0])], "test", tmp_path / "none") is None


def test_the_clipped_optimal_model_is_the_linearised_kernel():
    """linear_model's A, B, G and sensor_model's C, D are the Jacobians of the compiled
    accelerations and observation at rest (NES spring and damper out, the force as input)."""
    from dataclasses import replace as dc_replace

    from baselines.clipped_optimal import linear_model, sensor_model
    from nes_env.dynamics import accelerations, station_accelerations
    from nes_env.tasks.config import EnvConfig

    cfg = EnvConfig.from_kwargs(**mpc_placement(), observation="sensors")
    U = 18.5
    A, B, G = linear_model(cfg, U)
    sys_ = cfg.system()
    bare = dc_replace(sys_, nes=dc_replace(sys_.nes, k_n2=0.0, C_y2=0.0, k_n0=0.0))
    p = bare.pack(U)

    def f(x, w=0.0):
        return np.array([*x[3:], *accelerations(*x, p, w)])

    eps = 1e-7
    J = np.column_stack([(f(eps * e) - f(-eps * e)) / (2 * eps) for e in np.eye(6)])
    np.testing.assert_allclose(A, J, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(G[:, 0], (f(np.zeros(6), eps) - f(np.zeros(6), -eps))
                               / (2 * eps), rtol=1e-5, atol=1e-8)
    # the force: a damper of 1 N s/m on a sink moving at ẏ2 = 1 makes u = −1
    p_c = dc_replace(bare, nes=dc_replace(bare.nes, C_y2=1.0)).pack(U)
    x = np.array([0, 0, 0, 0, 0, 1e-6])
    du = (np.array(accelerations(*x, p_c, 0.0)) - np.array(accelerations(*x, p, 0.0))) / -1e-6
    np.testing.assert_allclose(B[3:, 0], du, rtol=1e-5)
    C, D = sensor_model(cfg, A, B)
    from nes_env.tasks.config import CONST

    const = cfg.const_array()
    x = 1e-6 * np.array([1.0, -2.0, 3.0, 0.5, -1.0, 2.0])
    front, back = station_accelerations(const[CONST.at.station_front],
                                        const[CONST.at.station_back], x, p, 0.0)
    a_ref = const[CONST.at.acceleration_reference]
    np.testing.assert_allclose((C @ x)[:2], np.array([front, back]) / a_ref, rtol=1e-4)
    assert D[0, 0] != 0.0 and D[1, 0] != 0.0


@pytest.mark.parametrize("observation", ["state", "sensors"])
def test_clipped_optimal_control_holds_the_wing_the_best_passive_nes_loses(observation):
    """test-19, past the bare wing's flutter speed: the best passive NES diverges; the law
    (full state, or its Kalman filter on the accelerometers and the NES transducer) holds
    the wing through the same self-powered device, and is reset between batches."""
    sc = _scenario("test-19", 4.0)
    law = resolve_policy(f"clipped-optimal{'-sensors' if observation == 'sensors' else ''}")
    assert law.env_kwargs.get("observation", "state") == observation
    first = policy_rollouts(law.policy, [sc], law.env_kwargs)[0]
    again = policy_rollouts(law.policy, [sc], law.env_kwargs)[0]
    np.testing.assert_array_equal(first.actions, again.actions)
    passive = passive_rollouts(resolve_policy("optimized-passive").policy, [sc])[0]
    assert episode_metrics(passive).outcome == "diverged"
    assert episode_metrics(first).outcome != "diverged"
    assert first.total_reward > passive.total_reward


@pytest.mark.parametrize(("key", "value"), [("force_weight", 0.0), ("gust_sigma", -1.0),
                                            ("speeds", []), ("env_kwargs",
                                                             {"tunable": ["damping"]})])
def test_bad_clipped_optimal_settings_name_the_parameter(key, value):
    from baselines.clipped_optimal import ClippedOptimal

    kwargs = {key: value}
    if key == "env_kwargs":
        kwargs = {"env_kwargs": {**mpc_placement(), **value}}
    with pytest.raises(ParameterError, match=key.split("_")[0]):
        ClippedOptimal(**kwargs)
