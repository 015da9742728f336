"""Bad input gets one line naming the parameter (exit 2 on the command line), before any
long computation; every input has a bounded cost; nothing a user wrote is lost."""

import json
import math
import os
import tempfile

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import nes_env  # noqa: F401  (registers the ids)
from nes_env.cli import main as cli_main
from nes_env.cli.evaluation import main as baselines_main
from nes_env.cli.train import main as train_main
from nes_env.envs.airfoil_nes import AirfoilNESEnv
from nes_env.envs.design import AirfoilNESDesignEnv
from nes_env.envs.vector import AirfoilNESVectorEnv
from nes_env.tasks.config import OPTIONAL, PAIRS, RANGES


def one_line_error(main, argv, capsys, name=None, code=2):
    """``main(argv)`` fails with exit ``code`` and exactly one line on stderr (no
    traceback), naming ``name`` if given."""
    try:
        rc = main(argv)
    except SystemExit as stop:  # argparse's own errors
        rc = stop.code
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == code, (argv, rc, err)
    assert len(err) == 1 and "Traceback" not in err[0], err
    if name is not None:
        assert name in err[0], err
    return err[0]


# -- the nes-env command ---------------------------------------------------------------------
@pytest.mark.parametrize(("argv", "name"), [
    (["simulate", "--speed", "18", "--duration", "1e9"], "--duration"),
    (["simulate", "--speed", "18", "--dt", "1e-12"], "--dt"),
    (["simulate", "--speed", "18", "--duration", "3000", "--dt", "1e-5"], "--duration"),
    (["simulate", "--speed", "0"], "--speed"),
    (["simulate", "--speed", "18", "--theta0", "nan"], "--theta0"),
    (["simulate", "--speed", "18", "--record", "x.txt"], "--record"),
    (["simulate", "--speed", "18", "--cs", "1e300"], "--cs"),
    (["simulate", "--speed", "18", "--nes-damping", "-1"], "--nes-damping"),
    (["simulate", "--speed", "18", "--nes-location", "5"], "--nes-location"),
    (["bifurcation", "--speeds", "12:22:0.2", "--window", "1e9"], "--window"),
    (["bifurcation", "--speeds", "12:22:0.2", "--settle", "inf"], "--settle"),
    (["bifurcation", "--speeds", "12:22:0.2", "--amplitudes", "nan"], "--amplitudes"),
    (["bifurcation", "--speeds", "22:12:0.2"], "--speeds"),
    (["bifurcation", "--speeds", "1:100:0.001"], "--speeds"),
    (["bifurcation", "--speeds", "1:100:0.1", "--amplitudes", "0.1,0.2,0.3",
      "--settle", "600"], "--speeds"),
    (["fold", "--parameter", "mass_ratio"], "--parameter"),
    (["fold", "--range", "nan:1"], "--range"),
    (["fold", "--range", "1:0"], "--range"),
    (["fold", "--range", "0:0"], "--range"),
    (["fold", "--parameter", "C_h", "--range", "-5:1"], "--range"),
    (["fold", "--max-points", "0"], "--max-points"),
    (["fold", "--ds", "-1"], "--ds"),
    (["fold", "--ds", "inf"], "--ds"),
    (["fold", "--ds", "1e300"], "--ds"),
    (["figures", "--out", "figs", "--settle", "-1"], "--settle"),
    (["flutter", "--nes-stiffness", "abc"], "--nes-stiffness"),
    # refused before any work: the same output twice, a format matplotlib cannot write
    (["flutter", "--eigen-plot", "p.png", "--location-plot", "p.png"], "--location-plot"),
    (["flutter", "--eigen-plot", "x.txt"], "--eigen-plot"),
    (["bifurcation", "--speeds", "17:18:0.5", "--out", "x.txt"], "--out"),
    # ranges of what a continuation may sweep, and values that only looked valid
    (["fold", "--parameter", "cs", "--range=-2000:0"], "--range"),
    (["fold", "--parameter", "C_theta", "--range=0:1e308"], "--range"),
    (["bifurcation", "--speeds", "17:18:0.5", "--window", "1e-320"], "--window"),
    (["bifurcation", "--speeds", "17:18:0.5", "--settle", "1e-320"], "--settle"),
    (["flutter", "--nes-mass-ratio", "1e-320"], "--nes-mass-ratio"),
    (["flutter", "--nes-mass-ratio", "0", "--nes-location", "5"], "--nes-location"),
    # an empty value is never "not given"
    (["bifurcation", "--speeds", "17:18:0.5", "--amplitudes="], "--amplitudes"),
    (["bifurcation", "--speeds", "17:18:0.5", "--out="], "--out"),
    (["evaluate", "--policy", "no-nes", "--env-kwargs="], "--env-kwargs"),
    (["evaluate", "--policy", "no-nes", "--env-id="], "--env-id"),
    (["compare", "--out="], "--out"),
    (["compare", "--policies"], "--policies"),
    (["compare", "--policies", "no-nes", "no-nes"], "--policies"),
    (["train", "--resume", ""], "--resume"),
    (["train", "--run-dir="], "--run-dir"),
])
def test_cli_bad_values_one_line(argv, name, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    one_line_error(cli_main, argv, capsys, name)


@pytest.mark.parametrize("option", ["--eigen-plot", "--location-plot"])
def test_cli_unwritable_outputs_fail_first(option, capsys, tmp_path):
    (tmp_path / "file").write_text("mine")
    one_line_error(cli_main, ["flutter", option, str(tmp_path / "file" / "x.png")], capsys,
                   option)
    readonly = tmp_path / "ro"
    readonly.mkdir()
    readonly.chmod(0o500)
    try:
        if os.access(readonly, os.W_OK):  # root ignores permissions: nothing to test
            pytest.skip("running as root: a read-only folder is writable")
        one_line_error(cli_main, ["flutter", option, str(readonly / "x.png")], capsys, option)
    finally:
        readonly.chmod(0o700)
    assert (tmp_path / "file").read_text() == "mine"


def test_cli_outputs_under_a_file_or_unwritable_fail_first(capsys, tmp_path, monkeypatch):
    """A folder output under a regular file, or one that cannot be made: one line, nothing
    computed (figures would take minutes first)."""
    (tmp_path / "file").write_text("mine")
    one_line_error(cli_main, ["figures", "--out", str(tmp_path / "file" / "x")], capsys,
                   "--out")
    one_line_error(cli_main, ["figures", "--out", str(tmp_path / "file")], capsys, "--out")

    def read_only(*args, **kwargs):
        raise OSError(30, "Read-only file system")

    monkeypatch.setattr("tempfile.mkstemp", read_only)
    one_line_error(cli_main, ["figures", "--out", str(tmp_path / "new")], capsys, "--out")
    one_line_error(cli_main, ["flutter", "--eigen-plot", str(tmp_path / "a.png")], capsys,
                   "--eigen-plot")
    assert (tmp_path / "file").read_text() == "mine" and not (tmp_path / "new").exists()


def test_output_into_a_closed_pipe_ends_quietly(tmp_path):
    """`nes-env ... | head -n 1`: no BrokenPipeError traceback, whatever the command prints."""
    import subprocess
    import sys

    script = ("import sys\nfrom nes_env.cli.parsing import quiet_pipe\n"
              "@quiet_pipe\ndef main():\n    for i in range(200000):\n        print(i)\n"
              "    return 0\nsys.exit(main())\n")
    done = subprocess.run(f"{sys.executable} -c '{script}' | head -n 1", shell=True,
                          capture_output=True, text=True, timeout=120)
    assert done.stdout == "0\n" and "Traceback" not in done.stderr, done.stderr


def test_unreachable_dask_scheduler_one_line(capsys):
    one_line_error(baselines_main, ["search", "--dask", "tcp://127.0.0.1:1", "--maxiter", "1"],
                   capsys, "--dask")


def test_a_law_file_with_bad_gains_is_refused_naming_file_and_gain(tmp_path):
    from baselines import resolve_policy
    from baselines.configs import CONFIG_DIR

    doc = json.loads((CONFIG_DIR / "groundhook.json").read_text())
    for bad in (float("nan"), 1e308, -1.0):
        path = tmp_path / "law.json"
        path.write_text(json.dumps({**doc, "gains": {**doc["gains"], "damping_high": bad}}))
        with pytest.raises(ValueError, match=r"law\.json: damping_high = .* is invalid"):
            resolve_policy(str(path))
    path.write_bytes(bytes(range(256)) * 40)  # a binary file: said in a short line
    with pytest.raises(ValueError) as err:
        resolve_policy(str(path))
    assert len(str(err.value)) < 200 and "not UTF-8" in str(err.value)


@pytest.mark.parametrize("schedule", [0, "", {}, 1.5])
def test_a_gust_schedule_that_is_not_a_list_is_refused(schedule):
    with pytest.raises(ValueError, match="gust_schedule"):
        AirfoilNESEnv(gust_schedule=schedule)


def test_vector_env_bad_seeds_and_actions_one_line():
    venv = AirfoilNESVectorEnv(num_envs=64)
    for seed in (1.5, "3", -1, [0] * 63, [0.5] * 64, True):
        with pytest.raises(ValueError, match="seed") as err:
            venv.reset(seed=seed)
        assert "\n" not in str(err.value)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="actions") as err:
        venv.step(np.full((64, 2), 3.0))
    assert "\n" not in str(err.value) and len(str(err.value)) < 300
    with pytest.raises(ValueError, match="num_envs"):
        AirfoilNESVectorEnv(num_envs=10**6)
    with pytest.raises(ValueError, match="render_mode"):
        AirfoilNESEnv(render_mode=1)


def test_cli_full_disk_leaves_no_truncated_output(capsys, tmp_path, monkeypatch):
    """A write that fails half-way (a full disk) leaves nothing at the output path, and
    says so in one line (exit 2), not a traceback."""
    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("matplotlib.figure.Figure.savefig", full)
    out = tmp_path / "fig3.png"
    line = one_line_error(cli_main, ["flutter", "--eigen-plot", str(out)], capsys)
    assert "No space left on device" in line
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("content", [b"", b"hello, not a recording\n", None, "truncated",
                                     "foreign"])
def test_replay_of_bad_files_one_line(content, capsys, tmp_path):
    path = tmp_path / "x.rrd"
    if content is None:
        path.mkdir()
    elif content == "truncated":
        from nes_env import System
        from nes_env.integrate import initial_state, simulate
        from nes_env.recording import RrdRecorder
        from nes_env.recording.episode import episode_from_trajectory

        full = tmp_path / "full.rrd"
        with RrdRecorder(full) as rec:
            rec.record(episode_from_trajectory(System(), simulate(System(), 18.0,
                                                                  initial_state(theta0=0.1),
                                                                  1.0)))
        path.write_bytes(full.read_bytes()[:2000])
    elif content == "foreign":
        import rerun as rr

        rec = rr.RecordingStream("someone_else")
        rec.save(str(path))
        rec.log("x", rr.Scalars(1.0))
        rec.disconnect()
    else:
        path.write_bytes(content)
    one_line_error(cli_main, ["replay", str(path), "--summary"], capsys)


# -- python -m baselines ---------------------------------------------------------------------
def test_baselines_bad_input_one_line(capsys, tmp_path):
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps({"name": "x", "provenance": {},
                               "nes": {"mass_ratio": "0.05", "location": 0.0, "k_n2": 1e5,
                                       "C_y2": 0.5, "k_n0": 0.0}}))
    (tmp_path / "file").write_text("mine")
    cases = [
        (["evaluate", "--policy", "no-nes", "--suite-file", str(tmp_path)], "folder"),
        (["evaluate", "--policy", str(cfg)], "mass_ratio"),
        (["evaluate", "--policy", "no-nes", "--env-kwargs", '{"tunable": 5}'], "tunable"),
        (["evaluate", "--policy", "no-nes", "--env-kwargs", '{"nes_from": "x"}'], "nes_from"),
        (["evaluate", "--policy", "no-nes", "--env-kwargs", "[1]"], "--env-kwargs"),
        (["evaluate", "--policy", "no-nes", "--json", str(tmp_path / "file" / "x.json")],
         "--json"),
        (["evaluate", "--policy", str(tmp_path / "missing.zip")], "--policy"),
        (["evaluate", "--policy", str(tmp_path)], "--policy"),
        (["search", "--maxiter", "-1"], "--maxiter"),
        (["search", "--popsize", "1e9"], "--popsize"),
        (["compare", "--out", str(tmp_path / "file")], "--out"),
    ]
    for argv, name in cases:
        one_line_error(baselines_main, argv, capsys, name)
    assert (tmp_path / "file").read_text() == "mine"


# -- train.py --------------------------------------------------------------------------------
def test_train_overwrite_never_removes_what_it_did_not_write(capsys, tmp_path):
    """--overwrite on a folder train.py did not make is refused, and nothing in it is
    touched (the thesis survives); nor the current or home folder."""
    thesis = tmp_path / "x" / "thesis"
    thesis.mkdir(parents=True)
    (thesis / "a.tex").write_text("hi")
    one_line_error(train_main, ["--quick", "--run-dir", str(tmp_path / "x"), "--overwrite"],
                   capsys, "--run-dir")
    assert (thesis / "a.tex").read_text() == "hi"
    one_line_error(train_main, ["--quick", "--run-dir", ".", "--overwrite"], capsys,
                   "--run-dir")


@pytest.mark.parametrize(("argv", "name"), [
    (["--seed", "-1"], "--seed"),
    (["--device", "foo"], "--device"),
    (["--device", "cuda"], "--device"),
    (["--timesteps", "0"], "--timesteps"),
    (["--n-envs", "0"], "--n-envs"),
    (["--n-envs", "100000"], "--n-envs"),
    (["--variant", "nope"], "--variant"),
])
def test_train_bad_options_one_line(argv, name, capsys, tmp_path):
    import torch

    if argv == ["--device", "cuda"] and torch.cuda.is_available():
        pytest.skip("this machine has a GPU")
    one_line_error(train_main, ["--quick", "--run-dir", str(tmp_path / "r"), *argv], capsys,
                   name)
    assert not (tmp_path / "r").exists()


def test_train_resume_of_a_corrupt_run_one_line(capsys, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text("{not json")
    one_line_error(train_main, ["--resume", str(run)], capsys, "--resume")
    (run / "config.json").write_text(json.dumps({"algo": "ppo", "bogus": 1}))
    one_line_error(train_main, ["--resume", str(run)], capsys, "--resume")
    one_line_error(train_main, ["--resume", str(run), "--algo", "sac"], capsys, "--algo")
    (run / "config.json").write_text("[1, 2]")
    one_line_error(train_main, ["--resume", str(run)], capsys, "--resume")


@pytest.mark.parametrize("content, why", [(None, "missing"), ("{not json", "unreadable"),
                                          ("[1, 2]", "not a JSON object")])
def test_every_reader_of_a_run_folder_refuses_a_bad_config_alike(tmp_path, content, why):
    """One reader of config.json: the run's configuration, the evaluation's policy and the
    seeds' check of a moved-in run refuse a bad file with the same reason."""
    from baselines.policies import _run_folder
    from nes_env.sb3.models import RunFolderError
    from training.config import RunConfig
    from training.seeds import _same_run

    run = tmp_path / "run"
    run.mkdir()
    if content is not None:
        (run / "config.json").write_text(content)
    for read in (RunConfig.read, _run_folder):
        with pytest.raises(RunFolderError) as err:
            read(run)
        assert str(err.value).startswith(f"{run}/config.json: {why}")
        assert "\n" not in str(err.value) and err.value.missing == (content is None)
    cfg = RunConfig(algo="ppo", env="semi-active", env_id="x", seed=0, device="cpu", n_envs=1,
                    n_timesteps=1, policy="MlpPolicy", normalize=None, env_kwargs={},
                    eval_freq=1, checkpoint_freq=1)
    assert not _same_run(cfg, 0, run)
    cfg.write(run, overwrite=True)
    assert RunConfig.read(run) == cfg and _same_run(cfg, 0, run)
    # a taught run recorded before an imitation key existed is the same run; another
    # teaching is not
    from dataclasses import replace

    from training.imitation import Imitation

    taught = replace(cfg, imitation=Imitation.from_dict({"rounds": 3}).as_dict())
    older = {k: v for k, v in taught.imitation.items()
             if k not in ("edge_episode_steps", "edge_env_kwargs")}
    replace(taught, imitation=older).write(run, overwrite=True)
    assert _same_run(taught, 0, run)
    assert not _same_run(replace(taught, imitation={**taught.imitation, "rounds": 4}), 0, run)


# -- the environments ------------------------------------------------------------------------
BAD_ENV_VALUES = [
    ("observe_nes", "no"), ("observe_gust", 1), ("horizon_steps", 1.5), ("horizon_steps", 0),
    ("nes_damping", "0.5"), ("cs", "1e300"), ("cs", 1e300), ("failure_cost", 1e306),
    ("pitch_weight", 1e308), ("control_dt", 1e-12), ("max_substep", 0.1),
    ("speed_range", (1e-4, 1.0)), ("gust_length_range", (1.0, 1e6)),
    ("initial_pitch_range", 50.0), ("tunable", 5), ("tunable", "damping"),
    ("actuation", "magic"), ("storage_efficiency", 1.5), ("actuator_time_constant", -1.0),
    ("storage_capacity", 0.0), ("gust_schedule", [(0, 1)]), ("turbulence", "hurricane"),
    ("nes_location", 1.7), ("bogus", 1),
]


@pytest.mark.parametrize(("name", "value"), BAD_ENV_VALUES)
def test_env_keywords_are_checked_with_one_line(name, value):
    for make in (lambda: AirfoilNESEnv(**{name: value}),
                 lambda: AirfoilNESVectorEnv(num_envs=2, **{name: value})):
        with pytest.raises(ValueError, match=name) as err:
            make()
        assert "\n" not in str(err.value)


def test_a_random_start_must_lie_inside_the_limits():
    """reset_mode="random_state" with initial_pitch_range=5 would start outside the
    observation space: refused."""
    with pytest.raises(ValueError, match="initial_pitch_range"):
        AirfoilNESEnv(reset_mode="random_state", initial_pitch_range=5.0)
    env = AirfoilNESEnv(reset_mode="random_state", initial_pitch_range=0.9)
    for seed in range(20):
        assert env.observation_space.contains(env.reset(seed=seed)[0])


def test_vector_and_design_counts_and_ranges():
    with pytest.raises(ValueError, match="num_envs"):
        AirfoilNESVectorEnv(num_envs=1.5)
    with pytest.raises(ValueError, match="max_episode_steps"):
        AirfoilNESVectorEnv(num_envs=2, max_episode_steps=0)
    with pytest.raises(ValueError, match="response_duration"):
        AirfoilNESDesignEnv(response_duration=1e9)
    with pytest.raises(ValueError, match="tunable"):
        AirfoilNESDesignEnv(tunable=("damping",))


@pytest.mark.parametrize("options", ["abc", {"gust_length": 1e6}, {"speed": 1e-4},
                                     {"gust_amplitude": math.nan}, {"wind": 1}])
def test_reset_options_are_checked(options):
    env = gym.make("nes_env/AirfoilNES-v1")
    with pytest.raises(ValueError) as err:
        env.reset(seed=0, options=options)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("action", [np.zeros(2, np.float16), np.zeros(2, complex),
                                    np.array([0.1, "a"], dtype=object), np.array(["a", "b"]),
                                    np.array([np.nan, 0.0]), np.array([2.0, 0.0]),
                                    [0.0, 0.0, 0.0], "abc"])
def test_bad_actions_raise_a_value_error(action):
    env = gym.make("nes_env/AirfoilNES-v1").unwrapped
    env.reset(seed=0)
    if isinstance(action, np.ndarray) and action.dtype == np.float16:
        env.step(action)  # a real dtype: converted, not refused
        return
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_stepping_a_finished_episode_raises():
    env = gym.make("nes_env/AirfoilNES-v1", actuation="ideal",
                   speed_range=(19.0, 19.5), gust_amplitude_range=(4.0, 4.0)).unwrapped
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(2000):
        if env.step(rng.uniform(-1, 1, 2).astype(np.float32))[2]:
            break
    else:
        pytest.fail("no termination")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, np.float32))
    design = gym.make("nes_env/AirfoilNESDesign-v0").unwrapped
    design.reset(seed=0)
    design.step(np.zeros(4, np.float32))
    with pytest.raises(RuntimeError, match="reset"):
        design.step(np.zeros(4, np.float32))


def test_terminal_cost_counts_to_the_episode_limit():
    """With gym.make(..., max_episode_steps=100, horizon_steps=100) a termination at step k
    costs failure_cost × (100 − k), not × (1000 − k)."""
    for limit in (100, 1000, 250):
        env = gym.make("nes_env/AirfoilNES-v1", max_episode_steps=limit, horizon_steps=limit,
                       pitch_limit=0.08, speed_range=(19.0, 19.5),
                       gust_amplitude_range=(1.5, 1.5))
        env.reset(seed=1)
        term = trunc = False
        while not (term or trunc):
            _, _, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
        k = round(info["time"] / 0.01)  # the step it ended at
        assert term and k < 100  # it did terminate, early
        assert info["reward_terminal"] == pytest.approx(-2.0 * (limit - k))
    venv = AirfoilNESVectorEnv(num_envs=1, max_episode_steps=100, horizon_steps=100)
    from nes_env.tasks.config import CONST

    assert venv._const[CONST.at.horizon_steps] == 100


# -- property-based: random bad values through every keyword and option -------------------
def _outside(r):
    below = st.floats(max_value=r.low, exclude_max=not r.low_open, allow_nan=False,
                      allow_infinity=True)
    above = st.floats(min_value=r.high, exclude_min=True, allow_nan=False)
    return st.one_of(below.filter(lambda x: x < r.low or (r.low_open and x == r.low)),
                     above, st.just(math.nan), st.text(max_size=5), st.booleans(),
                     st.none(), st.lists(st.integers(), max_size=3))


NUMERIC = [n for n in RANGES if n not in PAIRS and n not in (
    "gust_start", "response_duration", "mass_penalty")]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(NUMERIC), data=st.data())
def test_property_every_env_keyword_refuses_bad_values_in_one_line(name, data):
    value = data.draw(_outside(RANGES[name]))
    if value is None and name in OPTIONAL:
        return  # None is a value here: the preset's, or the default
    with pytest.raises(ValueError, match=name) as err:
        AirfoilNESEnv(**{name: value})
    assert "\n" not in str(err.value) and "Traceback" not in str(err.value)


CLI_REAL_OPTIONS = [(["simulate", "--speed", "18"], "--duration"),
                    (["simulate", "--speed", "18"], "--dt"),
                    (["simulate"], "--speed"),
                    (["simulate", "--speed", "18"], "--theta0"),
                    (["flutter"], "--nes-mass-ratio"), (["flutter"], "--nes-damping"),
                    (["flutter"], "--cs"), (["flutter"], "--k-theta2"),
                    (["bifurcation", "--speeds", "15:16:0.5"], "--settle"),
                    (["bifurcation", "--speeds", "15:16:0.5"], "--window"),
                    (["fold"], "--ds"), (["fold"], "--max-points"),
                    (["figures", "--out", os.path.join(tempfile.mkdtemp(), "f")], "--settle")]


@settings(max_examples=120, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(case=st.sampled_from(CLI_REAL_OPTIONS),
       value=st.one_of(st.sampled_from(["nan", "inf", "-inf", "1e999", "abc", "", "1,2",
                                        "0x1f", "--"]),
                       st.floats(min_value=1e7, allow_infinity=False).map(repr),
                       st.floats(max_value=-1e7, allow_infinity=False).map(repr),
                       st.text(alphabet="abcxyz_:", min_size=1, max_size=5)))
def test_property_cli_options_refuse_bad_values_in_one_line(case, value, capsys):
    """Random bad values for the numeric options: exit 2 with one line naming the option,
    never a traceback."""
    argv, option = case
    try:
        rc = cli_main([*argv, f"{option}={value}"])
    except SystemExit as stop:
        rc = stop.code
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "Traceback" not in err[0], err
    assert option in err[0] or option.replace("--", "").replace("-", "_") in err[0], err


def test_autoreset_mode_for_a_sync_vector_env_says_the_spelling():
    from gymnasium.vector import AutoresetMode

    with pytest.raises(ValueError, match="vector_kwargs") as err:
        gym.make_vec("nes_env/AirfoilNES-v1", num_envs=2, vectorization_mode="sync",
                     autoreset_mode=AutoresetMode.SAME_STEP)
    assert "\n" not in str(err.value)
    venv = gym.make_vec("nes_env/AirfoilNES-v1", num_envs=2, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP})
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
