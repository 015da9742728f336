"""The result tables the README and the docs quote equal their committed results files."""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("results_tables",
                                                  ROOT / "scripts" / "results_tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _scripts_module(name: str, monkeypatch):
    """A script of scripts/ loaded as a module (the folder on the path for its imports)."""
    monkeypatch.syspath_prepend(str(ROOT / "scripts"))
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_marked_table_equals_its_results_file():
    tables = _script()
    readme = (ROOT / "README.md").read_text()
    headline = list(tables.BLOCK.finditer(readme))
    assert headline, "the README's headline table is generated from a results file"
    for m in headline:
        for name in m["name"].split(","):  # a comparison names several files
            result = tables.load_result(name)
            meta = (result.get("aggregate") or result)["metadata"]
            assert meta["commit"] and meta["cpu_count"] and meta["packages"]["torch"]
            assert meta["wall_seconds"] is not None
            assert result["command"].startswith("python ")
    assert tables.stale_blocks() == []


def test_an_edited_number_is_caught(tmp_path):
    tables = _script()
    readme = (ROOT / "README.md").read_text()
    m = next(tables.BLOCK.finditer(readme))
    body = m["body"]
    digit = re.search(r"\d", body.split("\n", 2)[2])  # in the first row of numbers
    start = m.start("body") + len(body.split("\n", 2)[0]) + 1 + \
        len(body.split("\n", 2)[1]) + 1 + digit.start()
    edited = readme[:start] + str((int(readme[start]) + 1) % 10) + readme[start + 1:]
    page = tmp_path / "README.md"
    page.write_text(edited)
    tables.ROOT = tmp_path  # report the page relative to its folder
    assert tables.stale_blocks(pages=[page]) == [f"README.md: {m['name']} {m['suite']}"]
    assert tables.regenerate(edited) == readme


# a seeds report (train.py --seeds: an aggregate), named: the folder also holds other kinds of
# results file, and the order of a directory listing differs from one clone to another
SEEDS_REPORT = ROOT / "results" / "ppo-mpc-imitation-long-3seeds.json"


def test_a_marker_naming_a_missing_file_or_suite_is_one_clear_error(tmp_path):
    tables = _script()
    page = tmp_path / "page.md"
    page.write_text("<!-- results no-such-result test -->\n<!-- /results -->\n")
    with pytest.raises(ValueError, match="no-such-result"):
        tables.stale_blocks(pages=[page])
    name = SEEDS_REPORT.stem
    suites = json.loads((ROOT / "results" / f"{name}.json").read_text())["aggregate"]["suites"]
    assert "train" not in suites
    page.write_text(f"<!-- results {name} train -->\n<!-- /results -->\n")
    with pytest.raises(ValueError, match="suite"):
        tables.stale_blocks(pages=[page])


def test_a_comparison_puts_each_learned_policy_beside_the_shared_best_passive(tmp_path):
    tables = _script()
    result = json.loads(SEEDS_REPORT.read_text())
    agg = result["aggregate"]
    best = agg["best_passive"]
    for name, label in (("a", "speed only"), ("b", "with preview")):
        (tmp_path / f"{name}.json").write_text(json.dumps(
            {**result, "name": name, "label": label, "knows": f"knows {name}"}))
    row = agg["suites"]["stress"]["policies"][best]
    oracle = {"rms_theta": {"iqm": 0.001, "low": 0.0005, "high": 0.002},
              "return": {"iqm": -0.5, "low": -0.6, "high": -0.4},
              "failure_rate": {"rate": 0.0, "low": 0.0, "high": 0.1, "failures": 0, "n": 24},
              "improves_rms_theta": {"probability": 0.99, "low": 0.98, "high": 1.0},
              "improves_return": {"probability": 0.97, "low": 0.95, "high": 0.99}}
    (tmp_path / "o.json").write_text(json.dumps(
        {"name": "o", "label": "the oracle", "knows": "everything", "command": "python x",
         "suites": {"stress": {"oracle": oracle}}}))
    table = tables.compare_table(["a", "b", "o"], "stress", tmp_path)
    rows = [line for line in table.splitlines() if line.startswith("| ")][2:]
    assert [r.split(" | ")[0] for r in rows] == [
        f"| {best} (best passive)", f"| speed only, {len(agg['seeds'])} seeds",
        f"| with preview, {len(agg['seeds'])} seeds", "| the oracle"]
    # the learned rows' P(better) is the aggregate's P(RL better than the best passive)
    p = row["rl_improves_rms_theta"]
    assert f"{p['probability']:.2f} [{p['low']:.2f}, {p['high']:.2f}]" in rows[1]
    assert rows[0].endswith("| — | — |") and "0.99 [0.98, 1.00]" in rows[3]
    assert "knows a" in rows[1] and "everything" in rows[3]
    other = {**result, "aggregate": {**agg, "best_passive": "tmd-5pct"}}
    (tmp_path / "c.json").write_text(json.dumps(other))
    with pytest.raises(ValueError, match="best passive"):
        tables.compare_table(["a", "c"], "stress", tmp_path)


@pytest.mark.parametrize("script", ["oracle_schedule.py", "device_limits.py"])
@pytest.mark.parametrize(("argv", "name"), [
    (["--suites", "nope"], "nope"), (["--experiments", "no-such-folder"], "experiments")])
def test_the_oracle_scripts_refuse_bad_input_in_one_line(tmp_path, script, argv, name):
    import sys

    out = tmp_path / "oracle.json"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / script),
                           "--out", str(out), *argv], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2 and name in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not out.exists()


# bad input to the comparison scripts: (script, argv, the name its one line gives)
REFUSALS = [
    ("near_mpc.py", ["--suite", "nope", "--experiments", "x"], "nope"),
    ("near_mpc.py", ["--mpc-from", "no-such-file.json", "--experiments", "x"], "mpc-from"),
    ("near_mpc.py", ["--experiments", "no-such-folder"], "experiments"),
    # earlier rows of another suite, or ratios to another MPC's scores
    ("near_mpc.py", ["--suite", "test-large", "--rows-from", "results/near-mpc.json",
                     "--experiments", "x"], "rows_from"),
    ("near_mpc.py", ["--suite", "test-large", "--mpc-from", "results/device-limits-large.json",
                     "--rows-from", "{other_mpc}", "--experiments", "x"], "rows_from"),
    ("near_mpc.py", ["--suite", "test-large", "--rows-from", "results/near-mpc-large.json",
                     "--experiments", "runs/ppo-semi-active-mpc-imitation-seeds0-4"],
     "rows_from"),  # rows of an experiment flown again
    ("near_mpc.py", ["--suite", "test-large", "--rows-from", "results/near-mpc-large.json",
                     "--reference", "nobody", "--experiments", "x"], "reference"),
    ("near_mpc.py", ["--suite", "test-large", "--rows-from", "results/near-mpc-large.json",
                     "--keep-rows", "nobody", "--experiments", "x"], "keep_rows"),
    ("near_mpc.py", ["--suite", "test-large", "--mpc-from", "results/device-limits-large.json",
                     "--rows-from", "results/near-mpc-dagger-large.json",
                     "results/near-mpc-dagger4-large.json", "--experiments", "x"],
     "rows_from"),  # an experiment in both files: its seeds would count twice
    ("near_mpc.py", ["--rounds", "3,x", "--experiments", "x"], "rounds"),
    ("near_mpc.py", ["--rounds", "2,2", "--experiments", "x"], "rounds"),
    ("near_mpc.py", ["--rounds", "50", "--experiments", "x"], "rounds"),
    ("near_mpc.py", ["--mpc-seeds", "0"], "mpc_seeds"),  # seed 0 is the yardstick itself
    ("near_mpc.py", ["--mpc-seeds", "1,1"], "mpc_seeds"),
    ("near_mpc.py", [], "experiments"),  # nothing to fly
    ("near_mpc.py", ["--mpc-samples", "128"], "mpc_samples"),  # the yardstick itself
    ("near_mpc.py", ["--mpc-samples", "10"], "mpc_samples"),  # fewer than the held corners
    ("near_mpc.py", ["--mpc-samples", "256,x"], "mpc_samples"),
    ("near_mpc.py", ["--mpc-objective", "pitch_weight"], "mpc_objective"),
    ("near_mpc.py", ["--mpc-objective", "speed=18"], "mpc_objective"),
    ("near_mpc.py", ["--mpc-objective", "pitch_weight=-1"], "mpc_objective"),
    ("near_mpc.py", ["--mpc-objective", "pitch_weight=3", "--mpc-objective", "pitch_weight=3.0"],
     "mpc_objective"),
    ("near_mpc.py", ["--rows-from", "results/near-mpc-reseeded.json", "--mpc-seeds", "5",
                     "--mpc-samples", "5000"], "mpc_samples"),
    ("near_mpc.py", ["--rows-from", "results/near-mpc-reseeded.json", "--mpc-seeds", "4"],
     "rows_from"),  # the re-seeded MPC read back and flown again
    ("episode_trace.py", ["--scenario", "test-99", "--policies", "mpc"], "scenario"),
    ("episode_trace.py", ["--scenario", "test-16"], "policies"),  # nothing to fly
    ("episode_trace.py", ["--scenario", "test-16", "--policies", "mpc", "--at", "0,11"], "at"),
    ("episode_trace.py", ["--scenario", "test-16", "--policies", "mpc", "--at", "x"], "at"),
    ("episode_trace.py", ["--scenario", "test-16", "--mpc-objective", "speed=1"],
     "mpc_objective"),
    ("episode_trace.py", ["--scenario", "test-16", "--policies", "no-such-folder"], "policy"),
    ("teacher_agreement.py", ["--policies", "no-such-folder"], "policies"),
    ("teacher_agreement.py", ["--policies", "{untaught}"], "policies"),  # nothing taught it
    ("teacher_agreement.py", ["--policies", "x", "--envs", "0"], "envs"),
    ("teacher_agreement.py", ["--policies", "x", "--steps", "40000"], "steps"),  # > 1M pairs
    ("teacher_agreement.py", ["--policies", "x", "--teacher-seeds", "7,7"], "teacher_seeds"),
    ("teacher_agreement.py", ["--policies", "x", "--teacher-seeds", "7"], "teacher_seeds"),
    ("teacher_agreement.py", ["--policies", "x", "--transient", "-1"], "transient"),
    ("sensor_targets.py", ["--suites", "nope", "--experiments", "x"], "nope"),
    ("sensor_targets.py", ["--full-state", "nobody", "--experiments", "x"], "full_state"),
    ("sensor_targets.py", ["--experiments", "no-such-folder"], "experiments"),
    # a results file as the full-state reference: a seeds report of a full-state agent,
    # with the suites asked for (a seeds report has test-large and stress, not test)
    ("sensor_targets.py", ["--full-state", "results/device-limits.json", "--experiments",
                           "x"], "full_state"),
    ("sensor_targets.py", ["--full-state", "results/ppo-sensors-memory-imitation-3seeds.json",
                           "--experiments", "x"], "full_state"),
    ("sensor_targets.py", ["--full-state", "results/ppo-mpc-imitation-long-3seeds.json",
                           "--experiments", "x"], "suite = 'test'"),
    ("sensor_targets.py", ["--full-state", "{old}", "--suites", "stress", "--experiments",
                           "x"], "suite = 'stress'")]  # scored on another suite version
# each script's first case runs as a user runs it (its own process: the one line, exit 2,
# nothing on stderr from its imports); the others through the same entry point in this
# process (2.5 s a process, ~100 s in all)
AS_A_USER = {script: (script, argv) for script, argv, _ in reversed(REFUSALS)}


@pytest.mark.timeout(120)
@pytest.mark.parametrize(("script", "argv", "name"), REFUSALS)
def test_the_comparison_scripts_refuse_bad_input_in_one_line(tmp_path, script, argv, name,
                                                             monkeypatch, capsys):
    from nes_env.cli.parsing import run_reporting

    doc = json.loads((ROOT / "results" / "ppo-mpc-imitation-long-3seeds.json").read_text())
    doc["aggregate"]["suites"]["stress"]["suite_version"] = 0
    (tmp_path / "old.json").write_text(json.dumps(doc))
    near = json.loads((ROOT / "results" / "near-mpc-large.json").read_text())
    near["rows"][0]["rms_theta"][0] *= 2.0  # the MPC's scores of another run
    (tmp_path / "other_mpc.json").write_text(json.dumps(near))
    (tmp_path / "untaught").mkdir()  # a run folder of PPO from scratch
    (tmp_path / "untaught" / "config.json").write_text(json.dumps({"algo": "ppo"}))
    full = [str(ROOT / a) if a.startswith("results/") else a.format(
        old=tmp_path / "old.json", other_mpc=tmp_path / "other_mpc.json",
        untaught=tmp_path / "untaught") for a in argv]
    out = tmp_path / "out.json"
    if AS_A_USER[script] == (script, argv):
        proc = subprocess.run([sys.executable, str(ROOT / "scripts" / script),
                               "--out", str(out), *full], capture_output=True, text=True,
                              timeout=120)
        code, stderr = proc.returncode, proc.stderr
    else:  # what the script's __main__ does
        module = _scripts_module(script[:-3], monkeypatch)
        monkeypatch.setattr(sys, "argv", [script, "--out", str(out), *full])
        try:
            code, _ = run_reporting(script, module.main)
        except SystemExit as exit_:  # argparse's own refusals
            code = exit_.code
        stderr = capsys.readouterr().err
    assert code == 2 and name in stderr
    assert len(stderr.strip().splitlines()) == 1 and not out.exists()


def test_the_episode_trace_shows_what_a_self_powered_device_can_pay_for(tmp_path):
    """One scenario flown by a passive NES and by the switched-stiffness law: the trace's
    RMS θ is the evaluation's, its instants the control steps asked for; the passive NES
    holds its settings and stores nothing, the law harvests (its store fills) to stiffen."""
    import sys

    from baselines import resolve_policy
    from nes_env.evaluation.evaluate import evaluate

    out = tmp_path / "trace.json"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "episode_trace.py"),
                           "--scenario", "test-05", "--policies", "optimized-passive",
                           "switched-stiffness", "--at", "0,0.5,2.5", "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    passive, law = doc["policies"]["optimized-passive"], doc["policies"]["switched-stiffness"]
    by_name = {p: {e.scenario: e for e in evaluate(resolve_policy(p), "test").episodes}["test-05"]
               for p in ("optimized-passive", "switched-stiffness")}
    assert passive["rms_theta"] == pytest.approx(by_name["optimized-passive"].metrics["rms_theta"],
                                                 rel=1e-12)
    assert law["rms_theta"] == pytest.approx(by_name["switched-stiffness"].metrics["rms_theta"],
                                             rel=1e-12)
    assert [r["t"] for r in law["trace"]] == pytest.approx([0.0, 0.5, 2.5])
    assert len(law["rms_theta_per_second"]) == 10
    assert {r["k_n2"] for r in passive["trace"]} == {passive["trace"][0]["k_n2"]}
    assert all(r["store"] == 0.0 and r["command"] is None for r in passive["trace"])
    assert max(r["store"] for r in law["trace"]) > 0.0 and law["trace"][0]["command"]
    assert out.read_text() and not proc.stderr.strip()


def test_the_teacher_agreement_splits_the_students_error_from_the_labels_noise(monkeypatch):
    agreement = _scripts_module("teacher_agreement", monkeypatch).agreement
    rng = np.random.default_rng(0)
    steps, rows = 400, 8
    first = rng.uniform(-1, 1, (steps, rows, 2))
    second = first + rng.normal(0.0, 0.1, first.shape)  # the labels' noise: var 0.01 / 2
    student = first + np.where(np.arange(steps)[:, None, None] < 100, 0.5, 0.05)
    since = np.tile((np.arange(steps) % 200)[:, None] * 0.01, (1, rows))  # resets at 2 s
    out = agreement({"student": student, "first": first, "second": second,
                     "since_reset": since}, transient=1.0)
    assert [out[p]["pairs"] for p in ("all", "transient", "settled")] == [3200, 1600, 1600]
    # the first transient (100 steps off by 0.5) and the second (off by 0.05), half each
    assert out["transient"]["student_error"]["mean"] == pytest.approx((0.25 + 0.0025) / 2)
    assert out["settled"]["student_error"]["mean"] == pytest.approx(0.0025)
    noise = out["all"]["label_noise"]
    assert noise["low"] < 0.005 < noise["high"] and noise["mean"] == pytest.approx(0.005,
                                                                                    rel=0.05)
    assert out["settled"]["ratio"] == pytest.approx(0.5, rel=0.1)


def test_near_mpc_flies_each_seeds_student_after_each_round_asked_for(tmp_path,
                                                                      monkeypatch):
    near = _scripts_module("near_mpc", monkeypatch)
    exp = tmp_path / "exp"
    csv = "round,flown_by,pairs,loss,disagreement,failures,seconds\n" + "".join(
        f"{r},x,{1000 * (r + 1)},0.1,,0,{10.0 + r}\n" for r in range(6))
    for seed in (0, 1):
        (exp / f"seed{seed}" / "imitation").mkdir(parents=True)
        (exp / f"seed{seed}" / "imitation.csv").write_text(csv)
        for r in (2, 5):
            (exp / f"seed{seed}" / "imitation" / f"round{r}.zip").write_bytes(b"")
    runs = {s: exp / f"seed{s}" for s in (0, 1)}
    assert near.planned_flights({exp: runs}, None) == [
        ("exp", 0, exp / "seed0", {}), ("exp", 1, exp / "seed1", {})]
    flights = near.planned_flights({exp: runs}, near.parse_rounds("5,2"))
    assert [(name, seed, t["round"]) for name, seed, _, t in flights] == [
        ("exp@round5", 0, 5), ("exp@round5", 1, 5), ("exp@round2", 0, 2), ("exp@round2", 1, 2)]
    assert flights[2][3] == near.teaching(exp / "seed0", 2)
    assert flights[0][2] == exp / "seed0" / "imitation" / "round5.zip"
    # what the teaching had done by then: labels so far, the seconds of rounds 0..r
    assert near.teaching(exp / "seed0", 2) == {"round": 2, "pairs": 3000,
                                               "teaching_seconds": 33.0}
    with pytest.raises(near.ParameterError, match=r"rounds = 3 .*round3.zip is missing"):
        near.planned_flights({exp: runs}, [2, 3])
    (exp / "seed1" / "imitation.csv").write_text(csv.split("3,x")[0])  # rounds 0-2 only
    (exp / "seed1" / "imitation" / "round3.zip").write_bytes(b"")
    with pytest.raises(near.ParameterError, match=r"rounds = 5 .*imitation.csv"):
        near.planned_flights({exp: runs}, [5])


def test_near_mpc_takes_a_single_run_as_an_experiment_of_its_seed(tmp_path, monkeypatch):
    near = _scripts_module("near_mpc", monkeypatch)
    from training.config import build_config

    run = tmp_path / "one"
    run.mkdir()
    cfg = build_config(algo=None, env="semi-active", seed=3, device="cpu", timesteps=None,
                       n_envs=None, quick=True, variant=None)
    (run / "config.json").write_text(json.dumps(cfg.as_dict()))
    assert near.seed_runs(run) == {3: run}
    (run / "config.json").write_text(json.dumps({**cfg.as_dict(), "env": "design"}))
    with pytest.raises(near.ParameterError, match=r"experiments = .*semi-active"):
        near.seed_runs(run)
    (run / "config.json").write_text("{")
    with pytest.raises(near.ParameterError, match=r"readable config\.json"):
        near.seed_runs(run)
    with pytest.raises(near.ParameterError, match=r"experiment\.json missing"):
        near.seed_runs(tmp_path)  # neither a run nor an experiment


def test_near_mpc_rows_say_how_long_the_store_was_empty(monkeypatch):
    from types import SimpleNamespace

    near = _scripts_module("near_mpc", monkeypatch)
    assert near.empty_store(np.array([1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 1.0])) == (5 / 8, 3)
    assert near.empty_store(np.array([0.0, 0.0])) == (1.0, 2)
    assert near.empty_store(np.array([1e-9, 3.0])) == (0.0, 0)
    store = np.array([9.0, 0.0, 0.0, 1.0, 0.0])  # row 0 is the start, not a step
    rollout = SimpleNamespace(info=lambda name: {"energy_store": store}[name])
    episode = SimpleNamespace(metrics={"rms_theta": 0.01, "return": -1.0}, outcome="lco",
                              steps=4)
    m = near._metrics(SimpleNamespace(episodes=[episode], rollouts=[rollout],
                                      kind="semi-active"))
    assert m["store_empty"] == [0.75] and m["empty_spell"] == [2]
    passive = near._metrics(SimpleNamespace(episodes=[episode], rollouts=[rollout],
                                            kind="passive"))
    assert "store_empty" not in passive  # a passive NES has no store to speak of


def test_stress_conditions_take_one_condition_away_at_a_time(monkeypatch):
    sc = _scripts_module("stress_conditions", monkeypatch)
    from nes_env.evaluation.suites import load_suite

    scenarios = [s for s in load_suite("stress")[0] if s.speed >= 19.5]
    noisy = next(s for s in scenarios if s.sensor_noise and s.wing_uncertainty)
    assert noisy.turbulence is not None
    for fields in sc.CONDITIONS.values():
        (flown,) = sc.conditioned([noisy], fields)
        assert flown.name == noisy.name and flown.speed == noisy.speed  # the same flight
        assert flown.duration == noisy.duration and flown.seed == noisy.seed
        assert (flown.turbulence is None) == ("turbulence" in fields)
        assert (flown.sensor_noise == 0.0) == ("sensor_noise" in fields)
        assert (flown.wing_uncertainty == 0.0) == ("wing_uncertainty" in fields)
    assert sc.CONDITIONS["as flown"] == {}
    with pytest.raises(sc.ParameterError, match="policy = 'no-such-law'"):
        sc.planned_policies(["clipped-optimal", "no-such-law"])


def test_near_mpc_keeps_the_named_experiments_of_earlier_files(monkeypatch):
    """--keep-rows: only the named experiments of the --rows-from files, each from the first
    file that has it; without it, files sharing an experiment are refused."""
    nm = _scripts_module("near_mpc", monkeypatch)
    files = [ROOT / "results" / f for f in ("near-mpc-dagger-large.json",
                                            "near-mpc-reseeded-large.json")]
    earlier = [nm.rows_from(f, "test-large", 3) for f in files]
    first = next(iter(nm._experiments(earlier[0][1])))
    kept = nm.kept_rows(earlier, [first, "mpc-reseeded"])
    assert [{r["experiment"] for r in rows} for _, rows in kept] == [{first}, {"mpc-reseeded"}]
    assert all(kept[k][0] is earlier[k][0] for k in range(2))  # their MPC scores kept
    assert nm.kept_rows(earlier, None) is earlier  # nothing shared: all rows
    with pytest.raises(nm.ParameterError, match=r"^rows_from = "):
        nm.kept_rows([earlier[0], earlier[0]], None)
    with pytest.raises(nm.ParameterError, match=r"^keep_rows = 'x' .* valid range an "):
        nm.kept_rows(earlier, ["x"])


def test_stress_conditions_read_earlier_rows_of_the_same_flights(monkeypatch, tmp_path):
    """--rows-from: a file of the same scenarios and conditions gives its rows; another
    suite version, other scenarios or a file that is not one are refused in one line, and
    so (before any flight, exit 2) is a policy the file already has."""
    sc = _scripts_module("stress_conditions", monkeypatch)
    earlier = ROOT / "results" / "stress-conditions.json"
    doc = json.loads(earlier.read_text())
    rows = sc.earlier_rows([str(earlier)], doc["scenarios"], doc["suite_version"])
    assert [r["label"] for r in rows] == [r["label"] for r in doc["rows"]]
    for bad in ([str(earlier)], doc["scenarios"][1:], doc["suite_version"]), \
               ([str(earlier)], doc["scenarios"], 99), ([str(ROOT / "README.md")], [], 3):
        with pytest.raises(sc.ParameterError, match=r"^rows_from = "):
            sc.earlier_rows(*bad)
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "stress_conditions.py"),
                          "--out", str(tmp_path / "c.json"), "--min-speed", "19.5",
                          "--rows-from", str(earlier), "--policies", "clipped-optimal"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 2 and "policies = 'clipped-optimal'" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and not (tmp_path / "c.json").exists()


def test_stress_conditions_say_when_each_flight_ended(tmp_path):
    """Each row records the seconds flown per condition: a lost wing ends early, a held one
    flies the scenario's 20 s."""
    out = tmp_path / "c.json"
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "stress_conditions.py"),
                           "--out", str(out), "--min-speed", "20", "--policies",
                           "optimized-passive"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    (row,) = json.loads(out.read_text())["rows"]
    for condition, failed in row["failed"].items():
        flown = row["flown_s"][condition]
        assert len(flown) == len(failed) == 6
        assert all((s < 20.0) == f for s, f in zip(flown, failed, strict=True))
    assert any(any(f) for f in row["failed"].values())  # the passive NES loses some


def test_the_conditions_table_counts_the_wings_lost_under_each(tmp_path):
    tables = _script()
    doc = {"suite": "stress", "scenarios": ["a", "b"], "min_speed": 19.5,
           "conditions": {"as flown": {}, "calm air": {"turbulence": None}},
           "rows": [{"label": "mpc", "failed": {"as flown": [False, True],
                                                "calm air": [False, False]}},
                    {"label": "student", "failed": {"as flown": [True, True],
                                                    "calm air": [True, False]}}],
           "command": "stress_conditions.py", "metadata": {"commit": "x", "cpu_count": 2}}
    (tmp_path / "cond.json").write_text(json.dumps(doc))
    table = tables.conditions_table("cond", "stress", tmp_path)
    assert "| policy | wings lost: as flown | wings lost: calm air |" in table
    assert "| mpc | 1/2 | 0/2 |" in table and "| student | 2/2 | 1/2 |" in table
    assert "the 2 scenarios at or above 19.5 m/s" in table and "brackets" not in table
    with pytest.raises(tables.ParameterError, match="suite"):
        tables.conditions_table("cond", "test", tmp_path)
    # a row that says when each flight ended: how many of its losses came after 10 s
    doc["rows"].append({"label": "timed", "failed": {"as flown": [True, True],
                                                     "calm air": [True, False]},
                        "flown_s": {"as flown": [4.5, 10.01], "calm air": [19.99, 20.0]}})
    (tmp_path / "cond.json").write_text(json.dumps(doc))
    table = tables.conditions_table("cond", "stress", tmp_path)
    assert "| timed | 2/2 (1) | 1/2 (1) |" in table and "| mpc | 1/2 | 0/2 |" in table
    assert "how many after a training episode's 10 s" in table


def test_the_agreement_table_sets_each_students_error_beside_its_labels_noise(tmp_path):
    tables = _script()

    def phase(student, noise):
        return {"pairs": 10, "student_error": {"mean": student, "low": student / 2,
                                               "high": student * 2},
                "label_noise": {"mean": noise, "low": 0.0, "high": noise * 2},
                "ratio": None if noise == 0 else student / noise}

    doc = {"envs": 4, "steps": 300, "transient": 2.0, "teacher_seeds": [7, 8],
           "rows": [{"label": "exp/seed0", "teacher_kwargs": {"objective": {"pitch_weight": 30.0}},
                     "transient": phase(0.08, 0.016), "settled": phase(0.015, 0.0004)},
                    {"label": "exp/seed0@round1", "teacher_kwargs": {"samples": 16},
                     "transient": phase(0.2, 0.0), "settled": phase(0.06, 0.002)}],
           "command": "teacher_agreement.py", "metadata": {"commit": "x", "cpu_count": 2}}
    (tmp_path / "agree.json").write_text(json.dumps(doc))
    page = "<!-- results-agreement agree all -->\n<!-- /results -->"
    table = tables.regenerate(page, tmp_path)
    assert ("| exp/seed0 | the reward with pitch_weight 30 | 0.0800 [0.0400, 0.1600] | "
            "0.0160 [0.0000, 0.0320] | 5× | 0.0150 [0.0075, 0.0300] | "
            "0.0004 [0.0000, 0.0008] | 38× |") in table
    assert "| exp/seed0@round1 | the task's return, samples 16 |" in table
    assert "| 0.2000 [0.1000, 0.4000] | 0.0000 [0.0000, 0.0000] | – |" in table  # no noise
    assert "4 episodes × 300 steps a student, the first 2 s after a reset" in table


def test_the_near_mpc_table_counts_each_policys_scenarios_within_the_bar(tmp_path,
                                                                         monkeypatch):
    tables = _script()
    near = _scripts_module("near_mpc", monkeypatch)  # (it imports device_limits)
    mpc = {"rms_theta": [0.001, 0.002, 0.004], "return": [-1, -1, -1],
           "failed": [False] * 3}
    student = {"rms_theta": [0.0015, 0.005, 0.004], "return": [-1, -2, -1],
               "failed": [False, False, True]}
    row = near.summary("s", "knows", student, mpc)
    assert row["within"] == 2 and row["worst_index"] == 1 and row["failures"] == 1
    assert row["worst_ratio"] == pytest.approx(2.5) and row["median_ratio"] == 1.5
    doc = {"name": "n", "command": "python scripts/near_mpc.py", "suite": "test",
           "within": 2.0, "scenarios": ["a", "b", "c"], "mpc_seconds": 1.0,
           "rows": [near.summary("mpc", "k", mpc, mpc), row],
           "metadata": {"commit": "abc", "cpu_count": 2}}
    (tmp_path / "n.json").write_text(json.dumps(doc))
    table = tables.near_mpc_table("n", "test", tmp_path)
    assert "| s | knows | " in table and "| 2/3 | 1.50 | 2.50 (b) |" in table
    with pytest.raises(ValueError, match="suite"):
        tables.near_mpc_table("n", "stress", tmp_path)
    # the MPC's scores read back from a device_limits.py file of the same suite version
    limits = {"suites": {"test": {"suite_version": "v1", "rows": [
        {"label": "oracle", "episodes": {}},
        {"label": "mpc", "episodes": {k: [v] for k, v in mpc.items()}}]}}}
    (tmp_path / "limits.json").write_text(json.dumps(limits))
    assert near.mpc_from(tmp_path / "limits.json", "test", "v1") == mpc
    for suite, version in (("test", "v2"), ("stress", "v1")):
        with pytest.raises(ValueError, match="mpc_from"):
            near.mpc_from(tmp_path / "limits.json", suite, version)
    # two experiments: each over its seeds × scenarios, the second against the first
    learned = [{**near.summary(f"{e} seed {s}", "k", {**student, "rms_theta": [
        f * x for x in mpc["rms_theta"]]}, mpc), "experiment": e, "seed": s}
        for e, f in (("long", 2.0), ("wide", 1.0)) for s in (0, 1)]
    summaries = near.experiment_summaries(learned)
    assert [e["experiment"] for e in summaries] == ["long", "wide"]
    assert summaries[0]["within"] == [3, 3] and "vs_first" not in summaries[0]
    assert summaries[1]["vs_first"]["probability"] == 1.0  # lower on every scenario
    assert summaries[1]["rms_theta"]["iqm"] == pytest.approx(0.5 * summaries[0][
        "rms_theta"]["iqm"])
    assert near.experiment_summaries(learned[:2]) == []  # one experiment: nothing to set
    against_wide = near.experiment_summaries(learned, "wide")
    assert [e["experiment"] for e in against_wide] == ["wide", "long"]
    assert against_wide[1]["vs_first"]["probability"] == 0.0
    (tmp_path / "n.json").write_text(json.dumps({**doc, "rows": doc["rows"] + learned,
                                                 "experiments": summaries}))
    table = tables.near_mpc_table("n", "test", tmp_path)
    assert "| wide | 2 | " in table and "| 3, 3 of 3 | 1.00 [1.00, 1.00] |" in table
    # earlier rows read back, refused for another suite or version
    (tmp_path / "near.json").write_text(json.dumps({**doc, "suite_version": "v1",
                                                    "rows": doc["rows"] + learned}))
    their_mpc, rows = near.rows_from(tmp_path / "near.json", "test", "v1")
    assert their_mpc == mpc and rows == learned
    for suite, version in (("test", "v2"), ("stress", "v1")):
        with pytest.raises(ValueError, match="rows_from"):
            near.rows_from(tmp_path / "near.json", suite, version)
    # a round's students: the summary keeps what the teaching had cost, the table sorts
    # the rounds and sets each against the reference round
    # (round 2's students scoring a higher return on every scenario than round 5's)
    taught = [{**row, "experiment": f"x@round{r}", "round": r, "pairs": 1000 * (r + 1),
               "teaching_seconds": 60.0 * (r + 1) + row["seed"],
               "return": [x + (1.0 if r == 2 else 0.0) - 10.0 for x in row["return"]]}
              for r, row in ((5, learned[0]), (5, learned[1]), (2, learned[2]), (2, learned[3]))]
    per_round = near.experiment_summaries(taught, "x@round5")
    assert per_round[1]["round"] == 2 and per_round[1]["teaching_seconds"] == [180.0, 181.0]
    assert per_round[0]["failures"] == 2 and per_round[1]["pairs"] == 3000
    (tmp_path / "r.json").write_text(json.dumps({**doc, "rows": doc["rows"] + taught,
                                                 "experiments": per_round}))
    table = tables.rounds_table("r", "test", tmp_path).splitlines()
    assert "P(lower RMS θ than after 5 rounds)" in table[0]
    assert table[2].startswith("| 2 | 3,000 | 3, 3 | ") and table[3].startswith("| 5 | 6,000 |")
    assert "| P(higher return) |" in table[0]
    assert near.return_improvement(taught, "x@round2", "x@round5")["probability"] == 1.0
    assert table[2].endswith("| 1.00 [1.00, 1.00] | 1.00 [1.00, 1.00] |")
    assert table[3].endswith("| — | — |")
    with pytest.raises(ValueError, match="rounds"):
        tables.rounds_table("n", "test", tmp_path)  # no rounds in it
    # the rounds of two recipes: each row names its recipe, a round's rows side by side
    other = [{**row, "experiment": "y@round2"} for row in taught[2:]]
    (tmp_path / "r2.json").write_text(json.dumps({
        **doc, "rows": doc["rows"] + taught + other,
        "experiments": near.experiment_summaries(taught + other, "x@round5")}))
    table = tables.rounds_table("r2", "test", tmp_path).splitlines()
    assert table[0].startswith("| recipe | DAgger rounds") and "than x@round5) |" in table[0]
    assert [line.split(" | ")[0:2] for line in table[2:5]] == [["| x", "2"], ["| y", "2"],
                                                                 ["| x", "5"]]
    # the MPC re-seeded: its seeds' spread, and every seed against the median of the MPC's
    # seeds (a re-seeded row against the median of the others)
    assert near.reseeded_summary(doc["rows"] + learned, doc["scenarios"]) is None
    again = [{**near.summary(f"mpc-reseeded seed {s}", "k", {**mpc, "rms_theta": [
        f * x for x in mpc["rms_theta"]]}, mpc), "experiment": near.RESEEDED, "seed": s}
        for s, f in ((1, 3.0), (2, 1.0))]  # 3x the first on every scenario, then the same
    floor = near.reseeded_summary(doc["rows"] + learned + again, doc["scenarios"])
    assert floor["mpc_seeds"] == [0, 1, 2] and floor["spread_over_2"] == 3
    assert floor["worst_spread"] == pytest.approx(3.0)
    by_name = {e["experiment"]: e["seeds"] for e in floor["experiments"]}
    # the median of the MPC's seeds is 1x the first: long (2x) is within, as against seed 0
    assert [r["within_median"] for r in by_name["long"]] == [3, 3]
    assert by_name["long"][0]["worst_ratio"] == pytest.approx(2.0)
    # seed 1 against the median of seeds 0 and 2 (1x): 3x, outside on every scenario
    assert [r["within_median"] for r in by_name[near.RESEEDED]] == [0, 3]
    assert [r["within_seed0"] for r in by_name[near.RESEEDED]] == [0, 3]
    (tmp_path / "f.json").write_text(json.dumps({
        **doc, "rows": doc["rows"] + learned + again, "reseeded": floor,
        "experiments": near.experiment_summaries(learned + again)}))
    table = tables.reseeded_table("f", "test", tmp_path).splitlines()
    assert table[0].startswith("_The MPC's sampling seeds 0, 1, 2 are more than 2× apart on "
                               "3 of 3 scenarios, at most 3.0×")
    # seed 2 against the median of seeds 0 and 1 (1x and 3x: 2x): half of it
    assert "| mpc-reseeded | 0, 3 of 3 | 0, 3 of 3 | 3.0 (a), 0.5 (a) | " in table[-3]
    with pytest.raises(ValueError, match="mpc-seeds"):
        tables.reseeded_table("n", "test", tmp_path)  # not re-seeded


def test_the_sensor_targets_judge_each_agent_against_both_references(tmp_path, monkeypatch):
    import numpy as np

    tables = _script()
    targets = _scripts_module("sensor_targets", monkeypatch)
    rng = np.random.default_rng(0)
    scores = {"rms_theta": rng.uniform(1.0, 2.0, (5, 40)), "failed": np.zeros((5, 40))}
    full = targets.summary(scores)  # as the device-limits files hold it
    law = {"rms_theta": 2.0 * scores["rms_theta"][:1], "failed": np.zeros((1, 40))}
    near = {"rms_theta": 1.1 * scores["rms_theta"][:3], "failed": np.zeros((3, 40))}
    verdict = targets.judge(near, full, law, "the law")
    assert verdict["ratio_to_full_state"] == pytest.approx(1.1, rel=0.05)
    assert verdict["within_15pct_of_full_state"] and verdict["no_more_failures"]
    assert verdict["20pct_below_law"] and verdict["agent_below_law"]["probability"] > 0.9
    far = {"rms_theta": 1.5 * scores["rms_theta"][:3], "failed": np.eye(3, 40)}
    verdict_far = targets.judge(far, full, law, "the law")
    assert not verdict_far["within_15pct_of_full_state"]
    assert not verdict_far["no_more_failures"] and verdict_far["20pct_below_law"]
    doc = {"name": "t", "command": "python scripts/sensor_targets.py", "full_state": "fs",
           "within_full_state": 1.15, "below_law": 0.8, "metadata": {"commit": "abc",
                                                                      "cpu_count": 2},
           "suites": {"test": {"experiments": {
               "near": {"seeds": [0, 1, 2], "sensor_noise": 0.0, **verdict},
               "far": {"seeds": [0, 1, 2], "sensor_noise": 0.01, **verdict_far}}}}}
    (tmp_path / "t.json").write_text(json.dumps(doc))
    rows = tables.targets_table("t", tmp_path).splitlines()
    assert "within 15 %" in rows[0] and "20 % lower" in rows[0]
    assert rows[2].startswith("| test | near, 3 seeds |") and "| yes, yes |" in rows[2]
    assert "far, noise σ 0.01, 3 seeds" in rows[3] and "| **no**, **no** |" in rows[3]
    assert "3/120" in rows[3] and "the law:" in rows[3]


def test_near_mpc_rows_say_when_a_wing_was_lost(monkeypatch):
    from types import SimpleNamespace

    near = _scripts_module("near_mpc", monkeypatch)
    episodes = [SimpleNamespace(metrics={"rms_theta": 0.01, "return": -1.0}, outcome="lco",
                                steps=2000),
                SimpleNamespace(metrics={"rms_theta": 0.4, "return": -3e3}, outcome="diverged",
                                steps=np.int64(414))]
    m = near._metrics(SimpleNamespace(episodes=episodes))
    assert m["failed"] == [False, True] and m["steps"] == [2000, 414]
    assert all(type(s) is int for s in m["steps"])  # JSON-ready
    row = near.summary("s", "knows", m, {"rms_theta": [0.01, 0.02]})
    assert row["steps"] == [2000, 414] and row["failures"] == 1


def test_the_lost_wings_table_says_when_and_where_the_mpc_held(tmp_path):
    tables = _script()
    rows = [{"label": "mpc", "failed": [False, True, False], "steps": [2000, 900, 2000],
             "n": 3},
            {"label": "student", "failed": [True, True, True], "steps": [1212, 300, 2000],
             "n": 3},
            {"label": "read back without steps", "failed": [False] * 3, "n": 3}]
    doc = {"suite": "stress", "scenarios": ["a", "b", "c"], "rows": rows, "control_dt": 0.01,
           "mpc_seconds": 1.0, "command": "near_mpc.py", "metadata": {"commit": "x",
                                                                       "cpu_count": 2}}
    (tmp_path / "lost.json").write_text(json.dumps(doc))
    table = tables.lost_table("lost", "stress", tmp_path)
    assert "| mpc | 1/3 | 0 | 9.0 – 9.0 – 9.0 | 0 |" in table
    assert "| student | 3/3 | 2 | 3.0 – 12.1 – 20.0 | 2 |" in table
    assert "read back" not in table  # a row without its steps is left out, not guessed
    with pytest.raises(tables.ParameterError, match="suite"):
        tables.lost_table("lost", "test", tmp_path)
    assert "store empty" not in table  # no row recorded it
    rows[0].update(store_empty=[0.1, 0.5, 0.2], empty_spell=[100, 250, 30])
    (tmp_path / "lost.json").write_text(json.dumps(doc))
    table = tables.lost_table("lost", "stress", tmp_path)
    assert "| mpc | 1/3 | 0 | 9.0 – 9.0 – 9.0 | 0 | 20% | 1.0 |" in table
    assert "| student | 3/3 | 2 | 3.0 – 12.1 – 20.0 | 2 | — | — |" in table
    del doc["control_dt"]
    (tmp_path / "lost.json").write_text(json.dumps(doc))
    with pytest.raises(tables.ParameterError, match="steps flown"):
        tables.lost_table("lost", "stress", tmp_path)


def test_near_mpc_flies_the_mpc_reseeded_and_wider_as_experiments_of_their_own(monkeypatch):
    near = _scripts_module("near_mpc", monkeypatch)
    from baselines.mpc import MPCController

    assert near.YARDSTICK_SAMPLES == MPCController().samples  # the MPC row's own count
    flights = near.mpc_variants(near.parse_seeds("2,1"), near.parse_samples("256,64"))
    assert [(name, s) for name, s, _ in flights] == [
        ("mpc-reseeded", 2), ("mpc-reseeded", 1), ("mpc-samples256", 0), ("mpc-samples64", 0)]
    assert [(c.samples, c.seed) for _, _, c in flights] == [(128, 2), (128, 1), (256, 0),
                                                            (64, 0)]
    assert near.mpc_variants([], []) == []
    ((name, seed, aimed),) = near.mpc_variants([], [], near.parse_objectives(["pitch_weight=30"]))
    assert (name, seed, aimed.objective, aimed.samples) == ("mpc-pitch30", 0,
                                                            {"pitch_weight": 30.0}, 128)
    from baselines.mpc import aimed_name  # the experiment's name is its planner's

    assert aimed_name({"pitch_weight": 30.0, "change_weight": 0.001}) == \
        "mpc-pitch30-change0.001"
    assert near.parse_objective(None) is None and near.parse_objectives(None) == []
    assert [n for n, _, _ in near.mpc_variants([], [], near.parse_objectives(
        ["pitch_weight=10", "pitch_weight=30"]))] == ["mpc-pitch10", "mpc-pitch30"]
    # a coarser prediction: its own experiment, with or without weights
    flights = near.mpc_variants([], [], near.parse_objectives(
        ["pitch_weight=30,prediction_substeps=5", "prediction_substeps=4"]))
    assert [(n, c.objective, c.prediction_substeps) for n, _, c in flights] == [
        ("mpc-pitch30-rk5", {"pitch_weight": 30.0}, 5), ("mpc-rk4", {}, 4)]
    for bad in (["prediction_substeps=10"], ["prediction_substeps=2.5"],
                ["prediction_substeps=0"], ["pitch_weight=30", "pitch_weight=30.0"]):
        with pytest.raises(near.ParameterError, match="mpc_objective"):
            near.parse_objectives(bad)
    # a wider MPC is set against the median of the yardstick's seeds, as a learned row is
    mpc = {"rms_theta": [1.0, 1.0], "return": [-1.0, -1.0], "failed": [False, False]}
    rows = [near.summary("mpc", "k", mpc, mpc)] + [
        {**near.summary(f"{name} seed {s}", "k", {**mpc, "rms_theta": [f, f]}, mpc),
         "experiment": name, "seed": s}
        for name, s, f in (("mpc-reseeded", 1, 3.0), ("mpc-reseeded", 2, 3.0),
                           ("mpc-samples256", 0, 1.5))]
    floor = near.reseeded_summary(rows, ["a", "b"])
    wider = next(e for e in floor["experiments"] if e["experiment"] == "mpc-samples256")
    assert wider["seeds"][0]["worst_ratio"] == pytest.approx(0.5)  # 1.5 against median 3


def test_a_wider_planner_is_summarised_and_every_seed_set_against_it(monkeypatch, tmp_path):
    """--mpc-samples: the wider MPC's IQM beside the yardstick's, the scenarios where the
    yardstick is more than 2x above it, and each seed within 2x of it; the table shows
    both, and a file without a wider planner is refused."""
    near = _scripts_module("near_mpc", monkeypatch)
    tables = _script()
    mpc = {"rms_theta": [0.002, 0.004, 0.001], "return": [-1.0] * 3, "failed": [False] * 3}

    def row(name, seed, theta):
        return {**near.summary(f"{name} seed {seed}", "k", {**mpc, "rms_theta": theta}, mpc),
                "experiment": name, "seed": seed}

    rows = [near.summary("mpc", "k", mpc, mpc), row("student", 0, [0.003, 0.004, 0.005]),
            row("student", 1, [0.002, 0.009, 0.001]), row("mpc-samples256", 0,
                                                          [0.001, 0.004, 0.0004])]
    wider = near.wider_summary(rows, ["a", "b", "c"])
    (planner,) = wider["planners"]
    assert planner["samples"] == 256 and planner["yardstick_over_2"] == 1  # c: 2.5x
    (student,) = planner["experiments"]  # the planner itself is not set against itself
    assert [(r["within_yardstick"], r["within_wider"]) for r in student["seeds"]] == [
        (2, 1), (2, 1)]
    assert near.wider_summary(rows[:3], ["a", "b", "c"]) is None
    doc = {"name": "w", "command": "python scripts/near_mpc.py", "suite": "test",
           "within": 2.0, "scenarios": ["a", "b", "c"], "mpc_seconds": 1.0, "rows": rows,
           "wider": wider, "metadata": {"commit": "abc", "cpu_count": 2}}
    (tmp_path / "w.json").write_text(json.dumps(doc))
    table = tables.wider_table("w", "test", tmp_path)
    assert "| mpc (the yardstick) | 128 | the task's return | 0.0023 | 0/3 | — |" in table
    assert "| mpc-samples256 | 256 | the task's return | 0.0018 | 0/3 | 1 of 3 |" in table
    assert "| student | 2, 2 of 3 | 1, 1 of 3 |" in table
    two = {**doc, "rows": [*rows, row("mpc-samples512", 0, [0.002, 0.004, 0.001])]}
    two["wider"] = near.wider_summary(two["rows"], ["a", "b", "c"])
    (tmp_path / "w.json").write_text(json.dumps(two))
    table = tables.wider_table("w", "test", tmp_path)
    assert "| student | 2, 2 of 3 | 1, 1 of 3 | 2, 2 of 3 |" in table
    assert "| mpc-samples512 | 512 | " in table and "| mpc-samples512 | 2" not in table
    # an aimed planner (--mpc-objective): the yardstick's candidates, its objective named
    aimed = {**row("mpc-pitch30", 0, [0.0005, 0.001, 0.0004]), "objective": {"pitch_weight": 30.0}}
    three = {**doc, "rows": [*rows, aimed]}
    three["wider"] = near.wider_summary(three["rows"], ["a", "b", "c"])
    planner = three["wider"]["planners"][-1]
    assert (planner["samples"], planner["objective"], planner["yardstick_over_2"]) == (
        128, {"pitch_weight": 30.0}, 3)
    (tmp_path / "w.json").write_text(json.dumps(three))
    table = tables.wider_table("w", "test", tmp_path)
    assert ("| mpc-pitch30 | 128 | the reward with pitch_weight 30 | 0.0006 | 0/3 | 3 of 3 |"
            in table)
    assert "| student | 2, 2 of 3 | 1, 1 of 3 | 0, 0 of 3 |" in table
    del doc["wider"]
    (tmp_path / "w.json").write_text(json.dumps(doc))
    with pytest.raises(tables.ParameterError, match="--mpc-samples"):
        tables.wider_table("w", "test", tmp_path)


def test_experiments_are_set_against_the_reference_along_the_speeds(monkeypatch, tmp_path):
    """by_speed: bands of 1 m/s over the scenarios' speeds (the top one closed), per band
    the IQM RMS θ over seeds × its scenarios and P(lower than the reference) there; the
    table shows them, and a file of one experiment has none."""
    near = _scripts_module("near_mpc", monkeypatch)
    tables = _script()
    speeds = [17.2, 17.8, 18.5, 19.5]
    assert near.speed_bands(speeds) == [(17.0, 18.0), (18.0, 19.0), (19.0, 20.0)]
    assert near.speed_bands([16.5, 20.0]) == [(16.0, 17.0), (19.0, 20.0)]  # 20 in the top one
    mpc = {"rms_theta": [1.0] * 4, "return": [-1.0] * 4, "failed": [False] * 4}

    def row(name, seed, theta):
        return {**near.summary(f"{name} seed {seed}", "k", {**mpc, "rms_theta": theta}, mpc),
                "experiment": name, "seed": seed}

    rows = [near.summary("mpc", "k", mpc, mpc), row("ref", 0, [1.0, 1.0, 2.0, 4.0]),
            row("ref", 1, [1.0, 1.0, 2.0, 4.0]), row("edge", 0, [2.0, 2.0, 2.0, 1.0]),
            row("edge", 1, [2.0, 2.0, 2.0, 1.0])]
    along = near.speed_summary(rows, speeds, near.experiment_summaries(rows, "ref"))
    assert along["bands"] == [[17.0, 18.0], [18.0, 19.0], [19.0, 20.0]]
    assert along["scenarios"] == [2, 1, 1] and along["reference"] == "ref"
    ref, edge = along["experiments"]
    assert ref["iqm"] == [1.0, 2.0, 4.0] and ref["vs_first"] is None
    assert edge["iqm"] == [2.0, 2.0, 1.0]
    assert [v["probability"] for v in edge["vs_first"]] == [0.0, 0.5, 1.0]  # ties count half
    assert near.speed_summary(rows[:3], speeds, near.experiment_summaries(rows[:3])) is None
    doc = {"name": "s", "command": "python scripts/near_mpc.py", "suite": "test",
           "within": 2.0, "scenarios": list("abcd"), "mpc_seconds": 1.0, "rows": rows,
           "by_speed": along, "metadata": {"commit": "abc", "cpu_count": 2}}
    (tmp_path / "s.json").write_text(json.dumps(doc))
    table = tables.speeds_table("s", "test", tmp_path)
    assert "| experiment | 17–18 m/s (2 scenarios) | 18–19 m/s (1 scenario) |" in table
    assert "| ref | 1; — | 2; — | 4; — |" in table
    assert "| edge | 2; 0.00 [0.00, 0.00] | 2; 0.50 [0.50, 0.50] | 1; 1.00 [1.00, 1.00] |" \
        in table
    del doc["by_speed"]
    (tmp_path / "s.json").write_text(json.dumps(doc))
    with pytest.raises(tables.ParameterError, match="two experiments"):
        tables.speeds_table("s", "test", tmp_path)


def test_the_scenarios_within_2x_are_counted_per_quartile_of_the_mpcs_own_pitch(
        monkeypatch, tmp_path):
    """by_amplitude: quartiles of the yardstick's RMS θ (edges closed above), per seed of
    each experiment the scenarios within 2× in each; the table shows them, and a file
    without experiments has none."""
    near = _scripts_module("near_mpc", monkeypatch)
    tables = _script()
    mpc = {"rms_theta": [4.0, 1.0, 3.0, 2.0, 8.0, 6.0, 5.0, 7.0], "return": [-1.0] * 8,
           "failed": [False] * 8}

    def row(name, seed, factor):
        theta = [t * f for t, f in zip(mpc["rms_theta"], factor, strict=True)]
        return {**near.summary(f"{name} seed {seed}", "k", {**mpc, "rms_theta": theta}, mpc),
                "experiment": name, "seed": seed}

    quiet_miss = [3.0 if t <= 2.0 else 1.0 for t in mpc["rms_theta"]]  # misses the two lowest
    rows = [near.summary("mpc", "k", mpc, mpc), near.summary("passive", "k", mpc, mpc),
            row("student", 0, quiet_miss), row("student", 1, [1.0] * 8),
            row("mpc-reseeded", 1, [2.0] * 4 + [2.5] * 4)]
    quiet = near.amplitude_summary(rows)
    assert quiet["edges"] == [2.75, 4.5, 6.25] and quiet["scenarios"] == [2, 2, 2, 2]
    assert [e["experiment"] for e in quiet["experiments"]] == ["student", "mpc-reseeded"]
    assert quiet["experiments"][0]["within"] == [[0, 2, 2, 2], [2, 2, 2, 2]]
    # a ratio of exactly 2 is within (the MPC's 4, 1, 3, 2: the lower half), 2.5 is not
    assert quiet["experiments"][1]["within"] == [[2, 2, 0, 0]]
    assert near.amplitude_summary(rows[:2]) is None
    five = {**mpc, "rms_theta": [1.0, 2.0, 3.0, 4.0, 5.0], "return": [-1.0] * 5,
            "failed": [False] * 5}  # quartile edges 2, 3, 4 on scenarios: each closed above
    on_edges = near.amplitude_summary([near.summary("mpc", "k", five, five), {
        **near.summary("s seed 0", "k", five, five), "experiment": "s", "seed": 0}])
    assert on_edges["scenarios"] == [2, 1, 1, 1]
    doc = {"name": "q", "command": "python scripts/near_mpc.py", "suite": "test",
           "within": 2.0, "scenarios": list("abcdefgh"), "mpc_seconds": 1.0, "rows": rows,
           "by_amplitude": quiet, "metadata": {"commit": "abc", "cpu_count": 2}}
    (tmp_path / "q.json").write_text(json.dumps(doc))
    table = tables.amplitude_table("q", "test", tmp_path)
    assert ("| experiment | MPC's RMS θ 0–2.8 rad (2) | MPC's RMS θ 2.8–4.5 rad (2) | "
            "MPC's RMS θ 4.5–6.2 rad (2) | above 6.2 rad (2) |") in table
    assert "| student | 0 / 2 | 2 / 2 | 2 / 2 | 2 / 2 |" in table
    assert "| mpc-reseeded | 2 | 2 | 0 | 0 |" in table
    del doc["by_amplitude"]
    (tmp_path / "q.json").write_text(json.dumps(doc))
    with pytest.raises(tables.ParameterError, match="by_amplitude"):
        tables.amplitude_table("q", "test", tmp_path)


def test_a_superseded_knows_text_is_shown_as_its_current_one(monkeypatch):
    """A results file that stored the MPC's older description (it did not say the MPC acts
    on the gust's velocity now) is rendered with the current one; other texts as stored."""
    knows = _scripts_module("knows", monkeypatch)
    old = "the whole state now, a perfect model; not the future disturbance"
    assert knows.knows_text(old) == knows.KNOWS["mpc"] != old
    assert "gust's velocity now" in knows.KNOWS["mpc"]
    assert knows.knows_text("what it observes") == "what it observes"
    rendered = "\n".join(path.read_text() for path in (ROOT / "docs").glob("*.md"))
    assert old + " |" not in rendered and knows.KNOWS["mpc"] + " |" in rendered


@pytest.mark.parametrize(("argv", "name"), [
    (["--runs", "no-such-folder"], "--runs"),
    (["--runs", "optimized-passive"], "--runs"),  # a passive NES: nothing acts
    (["--runs", "x", "--steps", "0"], "--steps")])
def test_the_acting_benchmark_refuses_bad_input_in_one_line(argv, name):
    """benchmarks/bench_acting.py (run by hand): bad input gets one line and exit 2, before
    any timing."""
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_acting.py"), *argv],
                          capture_output=True, text=True, timeout=120, cwd=ROOT / "benchmarks")
    assert proc.returncode == 2 and name in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
