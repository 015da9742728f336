"""The closed-loop bifurcation diagram: the passive diagram reproduced, the policy batched,
the summary's definitions, and the command's refusals."""

import json

import numpy as np
import pytest

from baselines import resolve_policy
from baselines.configs import named_config
from nes_env.analysis.bifurcation import sweep
from nes_env.cli import main as cli_main
from nes_env.evaluation.closed_loop import ClosedLoopPoint, closed_loop_sweep, summarize
from nes_env.params import System
from nes_env.tasks.config import EnvConfig


def test_a_passive_nes_in_the_loop_is_the_passive_diagram():
    """With nothing tunable the task's step is the wing's RK4: the start branch at each speed
    is the passive sweep's first point at the task's dt, measured at the control steps."""
    nes = named_config("optimized-passive")["nes"]
    config = EnvConfig()
    system = System(config.wing_params(), nes, config.model)
    diagram = closed_loop_sweep(resolve_policy("optimized-passive"), [17.0, 19.5],
                                amplitudes=(0.01,),
                                directions=(), settle=5.0, window=5.0)
    for point in diagram.points:
        ref = sweep(system, [point.speed], amplitudes=(0.01,), directions=("up",), settle=5.0,
                    window=5.0, dt=config.dt, record_every=config.substeps)[0]
        assert point.kind == ref.kind
        assert point.rms_theta == pytest.approx(ref.rms_theta, rel=1e-9, abs=1e-15)
        assert point.amp_h == pytest.approx(ref.amp_h, rel=1e-9, abs=1e-15)
        assert point.injected_per_cycle in (0.0, None)
    assert [p.kind for p in diagram.points] == ["decayed", "transient"]  # growing at 19.5


def test_the_policy_sees_every_row_in_one_call_and_its_work_is_counted():
    calls = []

    def stiffen_when_moving(obs):  # a batch policy: stiff while θ moves, soft otherwise
        calls.append(obs.shape)
        return np.where(np.abs(obs[:, [3]]) > 0.01, 1.0, -1.0) * np.ones((len(obs), 2))

    speeds = [17.0, 18.0, 19.0]
    diagram = closed_loop_sweep(stiffen_when_moving, speeds, amplitudes=(0.01, 0.3),
                                settle=2.0, window=2.0)
    assert calls[0] == (6, calls[0][1])  # the start branch: 3 speeds × 2 amplitudes at once
    assert calls[-1][0] == 4             # the sweeps: up and down × 2 amplitudes
    assert {p.branch for p in diagram.points} == {"start", "up", "down"}
    assert len(diagram.points) == 3 * 2 * 3
    up = [p.speed for p in diagram.points if p.branch == "up" and p.theta0 == 0.01]
    assert up == speeds
    moving = [p for p in diagram.points if p.cycles and p.absorbed_per_cycle is not None]
    assert moving and all(p.absorbed_per_cycle >= 0 and p.injected_per_cycle >= 0
                          for p in moving)
    # the self-powered device can only give back part of what it took
    assert sum(p.injected_per_cycle * p.cycles for p in moving) <= sum(
        p.absorbed_per_cycle * p.cycles for p in moving)
    json.dumps(diagram.as_dict())


def test_a_policy_flies_the_loop_without_the_noise_and_spread_it_was_trained_with():
    """The evaluation's rule: a run's training wing spread, sensor noise and turbulence
    stay behind; its observation and delay come along."""
    from nes_env.envs.policy import ResolvedPolicy

    policy = ResolvedPolicy("held", "semi-active", lambda obs: np.zeros((len(obs), 2)),
                            env_kwargs={"sensor_noise": 0.05, "wing_uncertainty": 0.1,
                                        "observation_delay": 2, "turbulence": "dryden",
                                        "turbulence_scale": 20.0})
    diagram = closed_loop_sweep(policy, [18.0], amplitudes=(0.01,), directions=(),
                                settle=0.5, window=0.5)
    assert diagram.env_kwargs == {"observation_delay": 2}


def _p(speed, branch, theta0, kind):
    return ClosedLoopPoint(speed, branch, kind != "diverged", kind, *([0.1] * 6),
                           theta0=theta0, cycles=10, injected_per_cycle=0.0,
                           absorbed_per_cycle=1e-3)


def test_summary_onset_is_where_small_disturbances_stop_decaying():
    kinds_small = {16: "decayed", 17: "lco", 18: "decayed", 19: "transient", 20: "diverged"}
    kinds_large = {16: "decayed", 17: "lco", 18: "diverged", 19: "diverged", 20: "diverged"}
    points = [_p(u, "start", 0.01, k) for u, k in kinds_small.items()]
    points += [_p(u, "start", 0.3, k) for u, k in kinds_large.items()]
    s = summarize(points)
    assert s["flutter_onset"] == 17 and s["stable_above"] == 19  # 18 decays again
    assert s["large_grows_from"] == 17
    assert s["bistable_from"] is None and s["bistable_width"] == 0.0  # nothing below 17
    assert s["oscillating_points"] == 2 and s["absorbed_per_cycle"] == 1e-3
    points[1] = _p(17, "start", 0.01, "decayed")
    s = summarize(points)
    assert s["flutter_onset"] == 19 and s["bistable_from"] == 17 and s["bistable_width"] == 2
    calm = summarize([_p(u, "start", 0.01, "decayed") for u in (16, 17)])
    assert calm["flutter_onset"] is None and calm["bistable_from"] is None


def test_a_design_policy_is_refused():
    from nes_env.envs.policy import DesignPolicy

    with pytest.raises(ValueError, match="policy"):
        closed_loop_sweep(DesignPolicy(lambda obs: np.zeros((len(obs), 4)), "d"), [18.0])


@pytest.mark.parametrize("extra", [["--wing", "supercritical"], ["--continuation"],
                                   ["--nes-stiffness", "1e4"], ["--policy", "nothing"],
                                   ["--speeds", "12:22:0.1", "--settle", "600"]])
def test_the_command_refuses_what_the_closed_loop_cannot_honour(extra, capsys):
    argv = ["bifurcation", "--policy", "switched-stiffness", "--speeds", "17:18:0.5", *extra]
    assert cli_main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]


def test_the_command_prints_the_summary_as_json(capsys, tmp_path):
    out = tmp_path / "diagram.png"
    assert cli_main(["bifurcation", "--policy", "switched-stiffness", "--speeds", "18:19:1",
                     "--settle", "2", "--window", "2", "--json", "--out", str(out)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result["summary"]) >= {"flutter_onset", "bistable_from", "bistable_width",
                                      "injected_per_cycle", "absorbed_per_cycle"}
    assert result["policy"] == "switched-stiffness" and out.is_file()


@pytest.mark.parametrize("algo", ["ppo", "a2c", "sac", "td3", "tqc", "crossq"])
def test_the_lean_forward_pass_acts_as_predict_bit_for_bit(algo):
    import gymnasium as gym

    from nes_env.sb3.acting import deterministic_actor
    from nes_env.sb3.models import ALGORITHMS

    module, cls = ALGORITHMS[algo]
    model = getattr(__import__(module), cls)("MlpPolicy", gym.make("Pendulum-v1"), seed=3,
                                             device="cpu")
    act = deterministic_actor(model)
    obs = np.random.default_rng(1).normal(scale=3.0, size=(64, 3)).astype(np.float32)
    assert np.array_equal(act(obs), model.predict(obs, deterministic=True)[0])
    assert np.array_equal(act(obs[0]), model.predict(obs[0], deterministic=True)[0])
