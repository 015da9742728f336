"""The flight envelope: how an episode's end is judged, the envelope speed, the gusts a
sweep flies, and scripts/flight_envelope.py end to end on a small grid."""

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from nes_env.evaluation.envelope import at_speed, envelope_speed, strongest_gusts, suppression
from nes_env.evaluation.suites import load_suite

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "scripts"))


def _episode(theta, status=0, dt=0.01):
    n = len(theta) - 1
    states = np.zeros((n + 1, 6))
    states[:, 1] = theta
    return SimpleNamespace(states=states, status=status, rewards=np.zeros(n), planned_steps=n,
                           control_dt=dt)


def test_an_episode_end_is_judged_by_its_last_windows():
    t = np.arange(1001) * 0.01
    wave = np.sin(2 * np.pi * 5 * t)
    assert suppression(_episode(0.1 * np.exp(-t) * wave))[0] == "suppressed"  # decays
    assert suppression(_episode(0.01 * wave))[0] == "suppressed"  # an LCO below 0.02 rad
    kind, peak = suppression(_episode(0.05 * wave))
    assert kind == "lco" and peak == pytest.approx(0.05, rel=1e-3)
    assert suppression(_episode(0.001 * np.exp(0.3 * t) * wave))[0] == "growing"
    assert suppression(_episode(0.01 * wave, status=1))[0] == "failed"
    short = _episode(0.01 * wave)
    short.rewards = short.rewards[:-5]  # ended early: a structural limit
    assert suppression(short)[0] == "failed"
    with pytest.raises(ValueError, match="window"):
        suppression(_episode(0.01 * wave), window=6.0)


def test_the_envelope_is_the_contiguous_range_from_the_lowest_speed():
    speeds = [17.0, 17.5, 18.0, 18.5]
    assert envelope_speed(speeds, [True, True, False, True]) == 17.5
    assert envelope_speed(speeds, [True] * 4) == 18.5
    assert envelope_speed(speeds, [False, True, True, True]) is None


def test_a_sweep_flies_each_distinct_reset_gust_once_at_each_speed():
    scenarios, _ = load_suite("test")
    gusts = strongest_gusts(scenarios, 100)
    # the test suite's reset gusts: U_ds of 1 to 4 m/s, gradients 1.5 and 2.5 m, calm air
    assert len(gusts) == 8 and gusts[0].gust_amplitude == 4.0 and gusts[0].gust_length == 1.5
    assert len({(g.gust_amplitude, g.gust_length) for g in gusts}) == 8
    flown = at_speed(gusts[:2], 21.5, duration=5.0)
    assert [s.speed for s in flown] == [21.5, 21.5] and flown[0].duration == 5.0
    assert flown[0].seed == gusts[0].seed and flown[0].name == f"{gusts[0].name}@21.5"
    stress, _ = load_suite("stress")  # turbulence: the seed draws it, so each one counts
    assert len(strongest_gusts(stress, 100)) == len(stress)


def test_the_spring_oracle_picks_per_episode_and_is_never_below_the_springless_one():
    from flight_envelope import best_per_episode, spring_candidates

    def optimum(ret, tag):
        return SimpleNamespace(total_reward=ret, rollout=tag)

    optima = {0.0: [optimum(-1.0, "a0"), optimum(-5.0, "b0"), optimum(-2.0, "c0")],
              20.0: [optimum(-3.0, "a1"), optimum(-4.0, "b1"), optimum(-2.0, "c1")],
              35.7: [optimum(-9.0, "a2"), optimum(-0.5, "b2"), optimum(-7.0, "c2")]}
    ks, rollouts = best_per_episode(optima)
    assert ks == [0.0, 35.7, 0.0] and rollouts == ["a0", "b2", "c0"]  # a tie: the first
    row = {"per_speed": [{"speed": 18.0, "k_n0": 0.0}, {"speed": 18.5, "k_n0": 20.0}]}
    designs = [{"k_n0": 0.0, "flutter_speed": 18.7}, {"k_n0": 35.7, "flutter_speed": 20.25},
               {"k_n0": 140.0, "flutter_speed": None}]
    assert spring_candidates(row, designs) == {18.0: [35.7], 18.5: [20.0, 35.7]}


def test_the_optima_start_from_every_policy_and_every_planner_that_reached_the_speed():
    from flight_envelope import starts_at

    starts = {"clipped-optimal": {17.0: ["c17"], 18.0: ["c18"]}}
    climbed = {"mpc": {17.0: ["m17"]}, "mpc-pitch30": {17.0: ["a17"], 18.0: ["a18"]}}
    assert starts_at(18.0, starts, climbed) == {"clipped-optimal": ["c18"],
                                                "mpc-pitch30": ["a18"]}
    assert starts_at(17.0, starts, climbed) == {"clipped-optimal": ["c17"], "mpc": ["m17"],
                                                "mpc-pitch30": ["a17"]}


@pytest.mark.slow
def test_the_envelope_script_writes_a_file_the_results_tables_render(tmp_path):
    from results_tables import envelope_plot, envelope_table

    out = tmp_path / "flight-envelope.json"
    cmd = [sys.executable, str(ROOT / "scripts" / "flight_envelope.py"), "--out", str(out),
           "--speeds", "15,24", "--gusts", "1", "--duration", "4", "--window", "1",
           "--mpc-objective", "pitch_weight=30"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads(out.read_text())
    by = {r["label"]: r for r in doc["rows"]}
    # below the linear flutter speed the strongest gust dies out, at 24 m/s it breaks the wing
    passive = by["optimized-passive"]["per_speed"]
    assert [p["kinds"] for p in passive] == [["suppressed"], ["failed"]]
    assert by["optimized-passive"]["envelope_speed"] == 15.0
    # the aimed planner is its own row, named by its objective, flown upward as MPC is
    aimed = by["mpc-pitch30"]
    assert aimed["objective"] == {"pitch_weight": 30.0} and "mpc" not in by
    assert aimed["per_speed"][0]["speed"] == 15.0 and aimed["envelope_speed"] is not None
    assert "mpc-pitch30" in doc["seconds"]
    linear = doc["linear_designs"]
    assert linear[0]["k_n0"] == 0.0 and len(linear) > 5
    # a linear spring tuned near the flutter frequency raises the linear flutter speed
    assert max(d["flutter_speed"] for d in linear) > linear[0]["flutter_speed"] + 0.5
    table = envelope_table(out.stem, tmp_path)
    assert "| optimized-passive |" in table and "linear flutter speed" in table
    assert envelope_plot(doc, tmp_path / "envelope.png").exists()
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert again.returncode == 2 and "does not exist yet" in again.stderr  # not overwritten


ENVELOPE_REFUSALS = [
    (["--speeds", "20:17:0.5"], "--speeds"),
    (["--speeds", "17,abc"], "--speeds"),
    (["--gusts", "0"], "--gusts"),
    (["--window", "9", "--duration", "10"], "--window"),
    (["--lco-amplitude", "-1"], "--lco-amplitude"),
    (["--experiments", "no-such-folder"], "--experiments"),
    (["--mpc-objective", "pitch_weight=-1"], "--mpc-objective"),
    (["--mpc-objective", "speed=3"], "--mpc-objective"),
    (["--mpc-objective", "pitch_weight=3", "--mpc-objective", "pitch_weight=3.0"],
     "--mpc-objective"),
]


@pytest.mark.timeout(120)
@pytest.mark.parametrize("argv,name", ENVELOPE_REFUSALS)
def test_bad_input_to_the_envelope_script_is_one_line(tmp_path, argv, name, capsys):
    """The first case in its own process, as a user runs it; the others through the same
    entry point here (a process costs 2.5 s)."""
    from nes_env.cli.parsing import run_reporting

    out = tmp_path / "e.json"
    if argv == ENVELOPE_REFUSALS[0][0]:
        proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "flight_envelope.py"),
                               "--out", str(out), *argv],
                              capture_output=True, text=True, timeout=120)
        code, stderr = proc.returncode, proc.stderr
    else:  # what the script's __main__ does
        import flight_envelope

        try:
            code, _ = run_reporting("flight_envelope.py", lambda: flight_envelope.main(
                ["--out", str(out), *argv]))
        except SystemExit as exit_:  # argparse's own refusals
            code = exit_.code
        stderr = capsys.readouterr().err
    assert code == 2, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and name in lines[0], stderr
    assert not out.exists()


def test_the_device_hardly_moves_the_linear_flutter_speed_and_a_linear_spring_does():
    """The figures docs/yardsticks.md quotes: at the best passive placement the bare wing
    flutters at 18.16 m/s; with the 5 % NES the linear flutter speed is 18.17–18.81 m/s over
    the damper's whole range (the cubic spring has no stiffness at y2 = 0, so k_n2 does not
    enter), and a held linear spring tuned to the flutter frequency raises it to 20.25 m/s."""
    from dataclasses import replace

    from baselines import resolve_policy
    from baselines.mpc import mpc_placement
    from nes_env.analysis.flutter import flutter_speed
    from nes_env.envs import SEMI_ACTIVE_ID, semi_active_kwargs
    from nes_env.params import System
    from nes_env.tasks.config import EnvConfig

    nes = resolve_policy("optimized-passive").policy
    cfg = EnvConfig.from_kwargs(**semi_active_kwargs(SEMI_ACTIVE_ID, **mpc_placement()))
    wing, model = cfg.wing_params(), cfg.model

    def u_f(**change):
        return flutter_speed(System(wing, replace(nes, **change), model)).speed

    bare = flutter_speed(System(wing, replace(nes, mass_ratio=0.0), model))
    assert bare.speed == pytest.approx(18.16, abs=0.01)
    lo, hi = cfg.damping_range
    speeds = [u_f(C_y2=c) for c in np.linspace(lo, hi, 21)]
    assert min(speeds) == pytest.approx(18.17, abs=0.01)
    assert max(speeds) == pytest.approx(18.81, abs=0.01)
    assert u_f(k_n2=1e3) == u_f(k_n2=1e6)  # the cubic coefficient is not in the linearisation
    tuned = System(wing, nes, model).m2 * bare.frequency ** 2  # k_n0 = m2 ω_f²
    assert u_f(k_n0=tuned) == pytest.approx(20.25, abs=0.01)
