"""The nes-env command line: JSON contracts, errors, figures and file safety."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from nes_env.cli import main


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "nes_env", *args], capture_output=True,
                          text=True, timeout=300)


def test_flutter_json(capsys):
    assert main(["flutter", "--wing", "table1", "--nes-mass-ratio", "0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"flutter_speed", "flutter_frequency"}
    assert out["flutter_speed"] == pytest.approx(18.16, abs=0.005)


def test_flutter_text(capsys):
    assert main(["flutter"]) == 0
    text = capsys.readouterr().out
    assert "m/s" in text and "rad/s" in text


def test_simulate_json(capsys):
    assert main(["simulate", "--speed", "18.4", "--theta0", "0.01", "--duration", "2",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"rms_h", "rms_theta", "amp_theta", "amp_h", "diverged", "t_end"}
    assert out["t_end"] == pytest.approx(2.0) and out["diverged"] is False
    assert 0 < out["rms_theta"] < out["amp_theta"]


def test_simulate_reports_divergence(capsys):
    assert main(["simulate", "--wing", "supercritical", "--speed", "18", "--theta0", "-0.2",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["diverged"] is True and out["t_end"] < 10.0


def test_integrators_agree(capsys):
    results = []
    for integ in ("rk4", "dop853"):
        main(["simulate", "--speed", "17", "--theta0", "0.05", "--duration", "1",
              "--integrator", integ, "--json"])
        results.append(json.loads(capsys.readouterr().out))
    assert results[0]["rms_theta"] == pytest.approx(results[1]["rms_theta"], rel=1e-6)


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["flutter", "--nes-location", "3"], "--nes-location"),
        (["flutter", "--nes-mass-ratio", "-0.1"], "--nes-mass-ratio"),
        (["flutter", "--nes-damping", "-1"], "--nes-damping"),
        (["flutter", "--nes-stiffness", "nan"], "--nes-stiffness"),
        (["simulate", "--speed", "0"], "--speed"),
        (["simulate", "--speed", "10", "--duration", "-2"], "--duration"),
        (["simulate", "--speed", "10", "--theta0", "inf"], "--theta0"),
        (["flutter", "--wing", "glider"], "--wing"),
        (["flutter", "--cs", "abc"], "--cs"),
    ],
)
def test_bad_values_exit_with_one_line_naming_the_option(args, option):
    proc = run_cli(*args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and option in lines[0]
    assert "Traceback" not in proc.stderr


def test_figures_are_written_and_never_overwritten(tmp_path, capsys):
    fig3, fig4 = tmp_path / "fig3.png", tmp_path / "fig4.png"
    assert main(["flutter", "--nes-mass-ratio", "0", "--eigen-plot", str(fig3),
                 "--location-plot", str(fig4), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["eigen_plot"] == str(fig3)
    assert fig3.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and fig4.stat().st_size > 10_000
    fig3.write_bytes(b"user data")
    assert main(["flutter", "--eigen-plot", str(fig3)]) == 2
    assert "--eigen-plot" in capsys.readouterr().err
    assert fig3.read_bytes() == b"user data"
    assert main(["flutter", "--eigen-plot", str(fig3), "--overwrite"]) == 0
    assert fig3.read_bytes()[:4] == b"\x89PNG"


def test_console_script_entry_point():
    from importlib.metadata import entry_points

    (ep,) = [e for e in entry_points(group="console_scripts") if e.name == "nes-env"]
    assert ep.value == "nes_env.cli:main"


def test_simulate_record_without_json_writes_the_file_and_exits_0(tmp_path, capsys):
    """The README's own command: a valid file, exit 0, the path printed (it used to crash
    formatting the path as a number)."""
    out = tmp_path / "response.rrd"
    assert main(["simulate", "--speed", "18.4", "--theta0", "0.05", "--duration", "1",
                 "--record", str(out)]) == 0
    printed = capsys.readouterr().out
    assert out.exists() and str(out) in printed and "rms_theta" in printed


# -- one command line, a dispatch table, thin callers -----------------------------------------
def test_one_command_lists_every_subcommand(capsys):
    from nes_env.cli import COMMANDS

    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in ("flutter", "simulate", "normal-form", "bifurcation", "fold", "figures",
                 "replay", "evaluate", "compare", "search", "train"):
        assert name in COMMANDS and f"  {name}" in out
    assert main([]) == 2  # the usage, on stderr
    capsys.readouterr()
    assert main(["nope"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown command 'nope'" in err


def test_version_is_written_once(capsys):
    from importlib.metadata import version

    import nes_env

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"nes-env {nes_env.__version__}"
    assert version("nes-env") == nes_env.__version__


def test_evaluate_is_a_subcommand(capsys, tmp_path):
    out = tmp_path / "e.json"
    assert main(["evaluate", "--policy", "no-nes", "--suite", "test", "--json", str(out)]) == 0
    assert json.loads(out.read_text())[0]["policy"] == "no-nes"
    assert main(["evaluate", "--policy", "nope"]) == 2
    assert capsys.readouterr().err.startswith("nes-env evaluate: error")


@pytest.mark.parametrize("argv", [
    [sys.executable, "-m", "baselines", "evaluate", "--help"],
    [sys.executable, "train.py", "--help"],
    [sys.executable, "-m", "training", "--help"],
    [sys.executable, "-m", "nes_env", "train", "--help"],
    [sys.executable, "-m", "nes_env", "compare", "--help"],
])
def test_thin_callers_reach_the_same_commands(argv):
    done = subprocess.run(argv, capture_output=True, text=True, timeout=120,
                          cwd=Path(__file__).resolve().parents[1])
    assert done.returncode == 0, done.stderr
    assert "usage:" in done.stdout


def test_train_through_nes_env_names_itself_in_errors(capsys):
    assert main(["train", "--seed", "-1"]) == 2
    assert capsys.readouterr().err.startswith("nes-env train: error: argument --seed")
