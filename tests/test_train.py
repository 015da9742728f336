"""train.py end to end (--quick), reload, resume and run-folder safety."""

import json
from pathlib import Path

import numpy as np
import pytest

from baselines import resolve_policy
from nes_env.cli.train import main
from training.rundir import latest_checkpoint

ROOT = Path(__file__).resolve().parents[1]

OUTPUTS = ("config.json", "progress.csv", "monitor.csv", "evaluations.csv", "model.zip",
           "best_model.zip", "vecnormalize.pkl", "results.json", "results.md",
           "evaluations_test.json", "evaluations_stress.json",
           "learning_curve.png", "comparison.png", "timeseries.png", "rollouts.rrd",
           "imitation.csv", "imitation/round0.zip", "imitation/round1.zip",
           "imitation/pairs.npz")  # the default
# recipe is taught by the MPC first (--quick: cloning and one DAgger round)


pytestmark = pytest.mark.slow  # every test here trains (still run in CI)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("runs") / "ppo-quick"
    assert main(["--quick", "--no-progress", "--run-dir", str(run_dir)]) == 0
    return run_dir


def test_quick_run_writes_every_output(quick_run):
    from training.rundir import MARKER, is_checkpoint, run_outputs

    for name in OUTPUTS:
        assert list(quick_run.glob(name)), name
    assert list((quick_run / "checkpoints").glob("model_*_steps.zip"))
    # every file the run wrote is one --overwrite knows to remove (none forgotten)
    written = {p for p in quick_run.rglob("*") if p.is_file() and p.name != MARKER}
    known = set(run_outputs(quick_run)) | {p for p in written if is_checkpoint(p)}
    assert written == known, sorted(str(p.relative_to(quick_run)) for p in written - known)
    assert {p.name for p in run_outputs(quick_run)} >= {"evaluations_test.json",
                                                        "evaluations_stress.json"}
    results = json.loads((quick_run / "results.json").read_text())
    assert results["config"]["algo"] == "ppo" and results["config"]["quick"] is True
    assert results["config"]["variant"] == "mpc-imitation-long-pitch30-cosine-rk5"  # the default
    assert set(results["baselines"]) >= {"no-nes", "paper-5pct-front", "tmd-5pct",
                                         "optimized-passive"}
    assert results["improvement_over_best_passive"]["n"] == 24
    stress = results["stress"]  # the same comparisons, against the same best passive NES
    assert stress["improvement_over_best_passive"]["n"] == 24
    assert stress["improvement_over_best_passive"]["against"] == results["best_passive"]
    assert set(stress["vs_semi_active_laws"]) == set(results["vs_semi_active_laws"])
    assert results["wall_seconds"] > 0
    table = (quick_run / "results.md").read_text()
    assert "| rl-ppo-mpc-imitation-long-pitch30-cosine-rk5 |" in table
    assert "best passive baseline" in table
    assert "## The stress suite" in table and "paired over 24 stress episodes" in table
    progress = (quick_run / "progress.csv").read_text().splitlines()[0]
    assert "env/reward_pitch" in progress and "env/nes_stiffness" in progress
    with np.load(quick_run / "imitation" / "pairs.npz") as pairs:  # every pair taught
        n = len(pairs["observations"])
        assert n == 2 * 4 * 25 and pairs["actions"].shape == (n, 2)  # --quick: 2 rounds
        assert pairs["since_reset"].shape == (n,) and pairs["since_reset"].max() > 0


def test_saved_model_reloads_with_the_same_deterministic_actions(quick_run):
    from stable_baselines3 import PPO

    from nes_env.evaluation.evaluate import evaluate

    obs = np.random.default_rng(0).uniform(-1, 1, size=(16, 10)).astype(np.float32)
    a = PPO.load(quick_run / "best_model.zip", device="cpu").predict(obs, deterministic=True)[0]
    b = PPO.load(quick_run / "best_model.zip", device="cpu").predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(a, b)
    # the reloaded model scores exactly what the run reported (no observation normalisation)
    results = json.loads((quick_run / "results.json").read_text())
    from training.config import resolve_env_kwargs

    env_kwargs = resolve_env_kwargs(results["config"]["env_kwargs"])
    ev = evaluate(resolve_policy(str(quick_run / "best_model.zip")), "test", env_kwargs=env_kwargs)
    assert ev.aggregate["return"]["mean"] == pytest.approx(results["rl"]["return"]["mean"],
                                                           rel=1e-12)


def test_a_saved_model_flies_with_its_run_folders_task(quick_run):
    """A student saved after an imitation round, or a checkpoint, resolves through its run
    folder (the run's env keywords, no note of assumptions), not as a bare zip: the last
    round is the taught model of the step-0 checkpoint, action for action and score for
    score; the round before is another model."""
    from nes_env.evaluation.evaluate import evaluate

    last = resolve_policy(str(quick_run / "imitation" / "round1.zip"))
    first = resolve_policy(str(quick_run / "imitation" / "round0.zip"))
    taught = resolve_policy(str(quick_run / "checkpoints" / "model_0_steps.zip"))
    run = resolve_policy(str(quick_run))
    assert not last.note and not taught.note and last.env_kwargs == run.env_kwargs
    obs = np.random.default_rng(1).uniform(-1, 1, size=(32, 10)).astype(np.float32)
    np.testing.assert_array_equal(last.policy(obs), taught.policy(obs))
    assert not np.array_equal(first.policy(obs), last.policy(obs))
    scores = [evaluate(p, "test").aggregate["return"]["mean"] for p in (last, taught)]
    assert scores[0] == scores[1]


def test_second_run_into_the_same_folder_is_refused(quick_run, capsys):
    before = (quick_run / "results.json").read_text()
    assert main(["--quick", "--no-progress", "--run-dir", str(quick_run)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (quick_run / "results.json").read_text() == before


def _rows(path):
    return [line for line in path.read_text().splitlines() if line and not line.startswith("#")]


def test_resume_continues_from_the_checkpoint_and_keeps_the_curves(tmp_path, capsys):
    run_dir = tmp_path / "resume"
    assert main(["--quick", "--no-progress", "--timesteps", "8192", "--run-dir",
                 str(run_dir)]) == 0
    _, steps = latest_checkpoint(run_dir)
    assert steps == 8192
    progress, monitor = _rows(run_dir / "progress.csv"), _rows(run_dir / "monitor.csv")
    assert len(progress) > 1 and len(monitor) > 1
    # options that would change the run are refused alongside --resume, in one line
    assert main(["--resume", str(run_dir), "--algo", "sac"]) == 2
    assert "--algo" in capsys.readouterr().err
    # --timesteps with --resume: the new total (recorded in config.json)
    assert main(["--resume", str(run_dir), "--timesteps", "16384", "--no-progress"]) == 0
    assert json.loads((run_dir / "config.json").read_text())["n_timesteps"] == 16384
    results = json.loads((run_dir / "results.json").read_text())
    assert results["resumed_from_step"] == 8192
    from stable_baselines3 import PPO

    assert PPO.load(run_dir / "model.zip", device="cpu").num_timesteps == 16384
    assert latest_checkpoint(run_dir)[1] == 16384
    # the learning curve is whole: the earlier rows are kept, the new ones appended
    after_p, after_m = _rows(run_dir / "progress.csv"), _rows(run_dir / "monitor.csv")
    assert after_p[:len(progress)] == progress and len(after_p) > len(progress)
    assert after_m[:len(monitor)] == monitor and len(after_m) > len(monitor)
    steps_col = after_p[0].split(",").index("time/total_timesteps")
    totals = [float(r.split(",")[steps_col]) for r in after_p[1:]]
    assert totals == sorted(totals) and totals[-1] == 16384
    # resuming a finished run trains nothing more and keeps the curves
    assert main(["--resume", str(run_dir), "--no-progress"]) == 0
    assert _rows(run_dir / "progress.csv") == after_p


def test_an_interrupt_saves_a_checkpoint_and_says_how_to_resume(tmp_path, capsys,
                                                                monkeypatch):
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    calls = {"n": 0}
    real_learn = PPO.learn

    def learn(self, *args, **kwargs):
        callback = kwargs["callback"]

        class Stop(BaseCallback):
            def _on_step(inner):
                calls["n"] += 1
                if calls["n"] > 300:
                    raise KeyboardInterrupt
                return True

        kwargs["callback"] = [*callback.callbacks, Stop()]
        return real_learn(self, *args, **kwargs)

    monkeypatch.setattr(PPO, "learn", learn)
    run_dir = tmp_path / "stopped"
    assert main(["--quick", "--no-progress", "--run-dir", str(run_dir)]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--resume" in err[0] and "Traceback" not in err[0]
    ckpt, steps = latest_checkpoint(run_dir)
    assert ckpt.exists() and 0 < steps < 16384
    monkeypatch.undo()
    assert main(["--resume", str(run_dir), "--no-progress"]) == 0
    assert (run_dir / "results.md").exists()


def test_a_run_folder_evaluates_to_what_its_results_say(quick_run):
    """`python -m baselines evaluate --policy RUN_DIR` reads the run's env keywords and
    normalisation and scores exactly what results.md reports."""
    from nes_env.cli.evaluation import main as baselines_main
    from nes_env.evaluation.evaluate import evaluate

    results = json.loads((quick_run / "results.json").read_text())
    ev = evaluate(resolve_policy(quick_run), "test")
    assert ev.aggregate["return"]["mean"] == results["rl"]["return"]["mean"]
    assert ev.aggregate["rms_theta"]["mean"] == results["rl"]["rms_theta"]["mean"]
    assert ev.note == ""
    assert baselines_main(["evaluate", "--policy", str(quick_run), "--suite", "test"]) == 0


def test_design_env_and_the_scheduled_nes_train_with_sac(tmp_path):
    from nes_env.evaluation.evaluate import evaluate

    run_dir = tmp_path / "design"
    assert main(["--env", "design", "--quick", "--no-progress", "--run-dir", str(run_dir)]) == 0
    results = json.loads((run_dir / "results.json").read_text())
    assert results["config"]["algo"] == "sac" and results["config"]["env"] == "design"
    assert results["config"]["env_id"] == "nes_env/AirfoilNESDesign-v2"
    assert (run_dir / "best_model.zip").exists()
    sched = tmp_path / "scheduled"
    assert main(["--env", "design", "--variant", "scheduled", "--quick", "--no-progress",
                 "--run-dir", str(sched)]) == 0
    cfg = json.loads((sched / "config.json").read_text())
    assert cfg["env_wrapper"] == "training.wrappers.LogCostReward"
    assert cfg["env_kwargs"]["design"] == ["stiffness", "damping"]
    ev = evaluate(resolve_policy(sched), "test", keep_rollouts=True)
    assert ev.kind == "design"
    # the placement is held: every scenario flew the optimized-passive mass and location
    for r in ev.rollouts:
        assert (r.system.nes.mass_ratio, r.system.nes.location) == (
            cfg["env_kwargs"]["nes_mass_ratio"], cfg["env_kwargs"]["nes_location"])


def test_bad_arguments(tmp_path, capsys):
    assert main(["--quick", "--timesteps", "0", "--run-dir", str(tmp_path / "x")]) == 2
    assert "timesteps" in capsys.readouterr().err
    assert main(["--resume", str(tmp_path / "missing")]) == 2
    capsys.readouterr()
    for argv, name in ((["--seeds", "3:3"], "seeds"), (["--seeds", "0,0"], "seeds"),
                       (["--seeds", "0:200"], "seeds"), (["--seeds", "a:b"], "seeds"),
                       (["--seeds", "0:2", "--seed", "4"], "seed"),
                       (["--workers", "2"], "workers"), (["--scheduler", "tcp://x:1"],
                                                         "scheduler"),
                       (["--seeds", "0:2", "--workers", "2", "--scheduler", "tcp://x:1"],
                        "workers"),
                       (["--seeds", "0:2", "--torch-threads", "0"], "torch-threads")):
        assert main(["--quick", "--run-dir", str(tmp_path / "y"), *argv]) == 2, argv
        err = capsys.readouterr().err
        assert name in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "y").exists()  # refused before anything was made


def _pooled_teaching(variant: str, source, run_dir):
    """``variant --quick --pairs-from source``'s teaching in ``run_dir``, as train.py runs
    it: (config, run folder, model, (inputs, labels) taught)."""
    from nes_env.cli.train import _config_of, build_parser
    from training.run import _imitate, _new_model, make_vec_env

    args = build_parser().parse_args(["--variant", variant, "--quick",
                                      "--pairs-from", str(source)])
    cfg = _config_of(args, 0)
    run_dir.mkdir()
    cfg.write(run_dir)
    model = _new_model(cfg, make_vec_env(cfg, run_dir))
    return cfg, run_dir, model, _imitate(cfg, run_dir, model, progress=False)


def test_a_distilled_run_fits_its_student_to_the_pairs_of_the_runs_it_names(
        quick_run, tmp_path, capsys):
    """``--variant mpc-distilled-wide --pairs-from RUN``: no teacher flies; the student is
    fitted to the named run's kept pairs, recorded with their digest, and the run is
    taught as any other (its pairs kept, a checkpoint at step 0). A source that is not a
    taught run is refused in one line before any folder is made."""
    import hashlib

    cfg, run_dir, model, (obs, labels) = _pooled_teaching("mpc-distilled-wide", quick_run,
                                                          tmp_path / "distilled")
    assert cfg.imitation["pairs_from"] == [str(quick_run)] and cfg.imitation["epochs"] == 2
    with np.load(quick_run / "imitation" / "pairs.npz") as source:
        assert np.array_equal(obs, source["observations"])
        assert np.array_equal(labels, source["actions"])
    (record,) = json.loads((run_dir / "imitation" / "sources.json").read_text())
    assert record["pairs"] == len(obs) and record["sha256"] == hashlib.sha256(
        (quick_run / "imitation" / "pairs.npz").read_bytes()).hexdigest()
    assert (run_dir / "imitation.csv").read_text().splitlines()[1].startswith("0,pooled,")
    assert (run_dir / "imitation" / "round0.zip").is_file()
    assert latest_checkpoint(run_dir)[1] == 0  # a resume starts from the fitted student
    width = model.policy.mlp_extractor.policy_net[0].out_features
    assert width == 256
    for bad in (tmp_path / "nothing", run_dir):  # not a run; a distilled run (not taught)
        assert main(["--variant", "mpc-distilled-wide", "--quick", "--pairs-from", str(bad),
                     "--run-dir", str(tmp_path / "z")]) == 2
        err = capsys.readouterr().err
        assert "imitation.pairs_from" in err and len(err.strip().splitlines()) == 1
        assert ("a run taught by its teacher" in err) == (bad == run_dir)
    assert not (tmp_path / "z").exists()


def test_a_distilled_run_with_dagger_rounds_flies_them_after_its_pooled_fit(
        quick_run, tmp_path):
    """``--variant mpc-distilled-wide-dagger``: the pooled fit (round 0), then a DAgger
    round the pooled student flies (``--quick``: one of 4 rows × 25 steps), its pairs kept
    after the pool's, a student saved after each."""
    cfg, run_dir, _, (obs, labels) = _pooled_teaching("mpc-distilled-wide-dagger", quick_run,
                                                      tmp_path / "dagger")
    assert cfg.imitation["dagger_rounds"] == 1 and cfg.imitation["envs"] == 4
    with np.load(quick_run / "imitation" / "pairs.npz") as source:
        n = len(source["observations"])
        assert np.array_equal(obs[:n], source["observations"])
        assert np.array_equal(labels[:n], source["actions"])
    assert len(obs) == n + 4 * 25
    lines = (run_dir / "imitation.csv").read_text().splitlines()[1:]
    assert [line.split(",")[:3] for line in lines] == [["0", "pooled", str(n)],
                                                      ["1", "student", str(n + 100)]]
    assert (run_dir / "imitation" / "round1.zip").is_file()


def _without_times(results: dict) -> dict:
    return {k: v for k, v in results.items()
            if k not in ("train_seconds", "report_seconds", "wall_seconds")}


@pytest.mark.timeout(1200)  # three trainings and four reports: ~7 min on 2 busy cores
def test_seeds_on_a_local_cluster_reproduce_a_lone_run_and_survive_a_failed_seed(
        quick_run, tmp_path, capsys):
    """Three --quick seeds as tasks on a LocalCluster of two single-threaded workers (their
    OMP_NUM_THREADS=1, two trainings at once on this machine) while the lone run of the
    fixture trained in this process with the default threads: seed 0 gives the same
    results.json bit for bit. Seed 2's folder is spoiled (its checkpoints folder is a
    file): it fails with its seed named, the others finish and are aggregated; --resume
    of the experiment then aggregates again without training what is finished."""
    from training.config import build_config
    from training.seeds import SeedFailure, prepare_experiment, run_seeds, seed_dir

    experiment = tmp_path / "seeds"
    cfg = build_config(algo=None, env="semi-active", seed=0, device="cpu", timesteps=None,
                       n_envs=None, quick=True,
                       variant="mpc-imitation-long-pitch30-cosine-rk5")  # the default
    prepare_experiment(cfg, [0, 1, 2], experiment, overwrite=False, suites=("test",))
    assert json.loads((experiment / "experiment.json").read_text())["aggregate_suites"] == \
        ["test"]
    (seed_dir(experiment, 2) / "checkpoints").write_text("not a folder")
    with pytest.raises(SeedFailure, match=r"1 of 3 seeds failed \(seed 2: "):
        run_seeds(cfg, [0, 1, 2], experiment, workers=2, suites=("test",), progress=False)
    assert "seed 2 failed" in capsys.readouterr().err
    lone = json.loads((quick_run / "results.json").read_text())
    seed0 = json.loads((seed_dir(experiment, 0) / "results.json").read_text())
    assert _without_times(seed0) == _without_times(lone)
    assert (seed_dir(experiment, 1) / "results.json").exists()
    assert not (seed_dir(experiment, 2) / "results.json").exists()
    agg = json.loads((experiment / "aggregate.json").read_text())
    assert agg["seeds"] == [0, 1] and agg["best_passive"] == lone["best_passive"]
    test = agg["suites"]["test"]
    assert [r["seed"] for r in test["per_seed"]] == [0, 1] and test["episodes"] == 24
    rl = test["policies"]["rl"]
    assert rl["runs"] == 2 and rl["rms_theta"]["low"] <= rl["rms_theta"]["iqm"] \
        <= rl["rms_theta"]["high"]
    assert set(test["policies"]) == {"rl", lone["best_passive"], "switched-stiffness",
                                     "groundhook", "clipped-optimal",
                                     "clipped-optimal-sensors", "no-nes"}
    assert {"vs_best_passive", "vs_switched_stiffness", "vs_clipped_optimal"} <= set(
        test["per_seed"][0])
    # a per-seed row is that seed's own evaluation on the suite
    assert test["per_seed"][0]["return_mean"] == pytest.approx(lone["rl"]["return"]["mean"],
                                                               abs=0, rel=0)
    assert agg["metadata"]["cpu_count"] and agg["metadata"]["packages"]["rliable"]
    assert (experiment / "performance_profile.png").stat().st_size > 0
    assert "| **RL, 2 seeds** |" in (experiment / "aggregate.md").read_text()
    # resuming trains what is unfinished: drop the spoiled seed (training it anew costs a
    # minute) and nothing is trained, the report is written again
    doc = json.loads((experiment / "experiment.json").read_text())
    doc["seeds"] = [0, 1]
    (experiment / "experiment.json").write_text(json.dumps(doc))
    before = (seed_dir(experiment, 0) / "results.json").read_text()
    assert main(["--resume", str(experiment), "--no-progress"]) == 0
    assert (seed_dir(experiment, 0) / "results.json").read_text() == before
    out = json.loads((experiment / "aggregate.json").read_text())
    assert set(out["suites"]) == {"test"} and out["seeds"] == [0, 1]
    assert out["suites"] == agg["suites"]  # the same numbers, bootstrap intervals included


def test_a_run_without_run_dir_writes_the_folder_the_readme_names():
    from nes_env.cli.train import _default_folder
    from training.config import build_config, command_line_variant

    cfg = build_config(algo=None, env="semi-active", seed=0, device="cpu", timesteps=None,
                       n_envs=None, quick=False, variant=command_line_variant(
                           None, None, "semi-active"))  # what `python train.py` trains
    folder = _default_folder(cfg, "seed0", False)
    assert folder == "runs/ppo-semi-active-mpc-imitation-long-pitch30-cosine-rk5-seed0"
    assert f"`{folder}/`" in (ROOT / "README.md").read_text()
    assert _default_folder(cfg, "seeds0-4", False) == \
        "runs/ppo-semi-active-mpc-imitation-long-pitch30-cosine-rk5-seeds0-4"
    plain = build_config(algo="sac", env="semi-active", seed=3, device="cpu", timesteps=None,
                         n_envs=None, quick=True, variant=None)
    assert _default_folder(plain, "seed3", True) == "runs/sac-semi-active-seed3-quick"


@pytest.mark.parametrize("algo", ["sac", "tqc"])
def test_the_off_policy_utd1_variant_is_the_entry_but_for_its_gradient_steps(algo):
    """--variant utd1: one gradient step per env step of the 16 envs, every other setting
    the semi-active entry's (one ingredient: the update ratio)."""
    from dataclasses import replace

    from training.config import build_config

    entry, utd1 = (build_config(algo=algo, env="semi-active", seed=0, device="cpu",
                                timesteps=None, n_envs=None, quick=False, variant=v)
                   for v in (None, "utd1"))
    assert entry.algo_kwargs["gradient_steps"] == 1 and entry.n_envs == 16
    assert utd1.algo_kwargs["gradient_steps"] == utd1.n_envs == 16
    assert replace(utd1, variant=None, algo_kwargs={**utd1.algo_kwargs, "gradient_steps": 1}) \
        == entry


def test_an_experiment_grows_by_more_seeds_and_never_drops_one(tmp_path, monkeypatch, capsys):
    """--resume EXPERIMENT --seeds 0:3 adds seed 2 (its folder and config.json, the
    experiment's configuration) and trains what is unfinished; a list without a seed the
    experiment has is refused in one line, and nothing changes."""
    import nes_env.cli.train as cli
    from training.config import build_config
    from training.seeds import prepare_experiment, seed_dir

    cfg = build_config(algo=None, env="semi-active", seed=0, device="cpu", timesteps=None,
                       n_envs=None, quick=True, variant="mpc-imitation")
    experiment = tmp_path / "seeds"
    prepare_experiment(cfg, [0, 1], experiment, overwrite=False, suites=("test",))
    (seed_dir(experiment, 0) / "results.json").write_text('{"finished": true}')
    trained = []
    monkeypatch.setattr(cli, "run_seeds", lambda cfg, seeds, exp, **kw: trained.append(
        (list(seeds), kw["suites"])))
    assert cli.main(["--resume", str(experiment), "--seeds", "0:3", "--no-progress"]) == 0
    assert trained == [([0, 1, 2], ["test"])]
    doc = json.loads((experiment / "experiment.json").read_text())
    assert doc["seeds"] == [0, 1, 2] and doc["aggregate_suites"] == ["test"]
    first, added = (json.loads((seed_dir(experiment, s) / "config.json").read_text())
                    for s in (0, 2))
    assert added["seed"] == 2 and {**added, "seed": 0} == first
    assert (seed_dir(experiment, 0) / "results.json").read_text() == '{"finished": true}'
    before = (experiment / "experiment.json").read_text()
    capsys.readouterr()
    assert cli.main(["--resume", str(experiment), "--seeds", "1:4", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--seeds" in err[0] and "drop 0" in err[0]
    assert (experiment / "experiment.json").read_text() == before and len(trained) == 1
    assert not seed_dir(experiment, 3).exists()
    assert cli.main(["--resume", str(seed_dir(experiment, 0)), "--seeds", "0:2"]) == 2
    assert "experiment folder" in capsys.readouterr().err
    # a seed trained on its own and moved in is kept as it is; a foreign folder is refused
    alone = tmp_path / "alone"
    prepare_experiment(cfg, [3], alone, overwrite=False, suites=("test",))
    (seed_dir(alone, 3) / "results.json").write_text('{"seed": 3}')
    seed_dir(alone, 3).rename(seed_dir(experiment, 3))
    seed_dir(experiment, 4).mkdir()
    (seed_dir(experiment, 4) / "notes.txt").write_text("mine")
    assert cli.main(["--resume", str(experiment), "--seeds", "0:5", "--no-progress"]) == 2
    assert "seed4" in capsys.readouterr().err
    assert (seed_dir(experiment, 4) / "notes.txt").read_text() == "mine"
    assert cli.main(["--resume", str(experiment), "--seeds", "0:4", "--no-progress"]) == 0
    assert trained[-1][0] == [0, 1, 2, 3]
    assert (seed_dir(experiment, 3) / "results.json").read_text() == '{"seed": 3}'
