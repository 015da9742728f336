"""The package as users get it: a wheel installed into a clean virtual environment and run
from an empty folder, with no checkout beside it."""

import os
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]

pytestmark = pytest.mark.slow  # builds a wheel and installs it with its dependencies


def _run(cmd, cwd, env=None, timeout=1200):
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          env=env)
    assert proc.returncode == 0, f"{cmd}\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    return proc.stdout


@pytest.mark.timeout(1800)  # pip installs torch and the training stack: minutes on a busy machine
def test_wheel_in_a_clean_venv_runs_from_an_empty_folder(tmp_path):
    dist = tmp_path / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w",
          str(dist), str(ROOT)], cwd=tmp_path)
    wheel = next(dist.glob("nes_env-*.whl"))
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = str(env_dir / "bin" / "python")
    # torch first (the local CPU build), then the wheel with what training needs; not
    # byte-compiled at install (a minute for torch alone: Python compiles what it imports)
    _run([py, "-m", "pip", "install", "-q", "--no-compile", "torch==2.13.0"], cwd=tmp_path)
    _run([py, "-m", "pip", "install", "-q", "--no-compile", f"{wheel}[train,logging]"],
         cwd=tmp_path)
    work = tmp_path / "empty"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    where = _run([py, "-c", "import nes_env, baselines, training; print(nes_env.__file__)"],
                 cwd=work, env=env)
    assert str(env_dir) in where  # the installed copy, not the checkout
    out = _run([str(env_dir / "bin" / "nes-env"), "flutter", "--json"], cwd=work, env=env)
    assert "flutter_speed" in out
    out = _run([py, "-m", "baselines", "compare", "--suite", "test", "--policies",
                "optimized-passive", "switched-stiffness"], cwd=work, env=env)
    assert "optimized-passive" in out and "switched-stiffness" in out
    _run([str(env_dir / "bin" / "nes-env-train"), "--quick", "--no-progress", "--run-dir",
          "run"], cwd=work, env=env)
    assert (work / "run" / "results.md").exists() and (work / "run" / "rollouts.rrd").exists()
