"""nes_env.portable: numpy's OpenBLAS kernels of an AVX2 machine, pinned when nes_env is
imported first, left to OpenBLAS otherwise (never half pinned, never the user's choice
overridden); torch's MKL never touched."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import nes_env.portable
from nes_env.portable import OPT_OUT, PINS, cpu_has_avx2, cpu_kind

ROOT = Path(__file__).resolve().parents[1]
PROBE = ("import os, sys; {first}import nes_env; "
         "print(nes_env.portable.PINNED, os.environ.get('OPENBLAS_CORETYPE'), "
         "os.environ.get('MKL_CBWR'), os.environ.get('NES_ENV_PORTABLE'))")


def _probe(first: str = "", **env) -> str:
    clean = {k: v for k, v in os.environ.items() if k not in (*PINS, OPT_OUT)}
    out = subprocess.run([sys.executable, "-c", PROBE.format(first=first)], cwd=ROOT,
                         env={**clean, **env}, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_the_cpu_flags_are_read_from_cpuinfo(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nflags\t\t: fpu sse2 avx fma avx2 avx512f\n")
    assert cpu_has_avx2(str(info)) is (sys.platform == "linux" and os.uname().machine in
                                        ("x86_64", "AMD64"))
    info.write_text("processor\t: 0\nflags\t\t: fpu sse2 avx\n")
    assert cpu_has_avx2(str(info)) is False
    assert cpu_has_avx2(str(tmp_path / "missing")) is False
    # what a results file records of the CPU: its model, AVX-512 or not, the pin
    info.write_text("processor\t: 0\nmodel name\t: Some CPU 9000\nflags\t\t: fma avx2 "
                    "avx512f\n\nprocessor\t: 1\nmodel name\t: Another\n")
    assert cpu_kind(str(info)) == {"model": "Some CPU 9000", "avx512": True,
                                   "kernels_pinned": nes_env.portable.PINNED}
    assert cpu_kind(str(tmp_path / "missing"))["model"] is None


def test_results_files_record_the_cpu_kind():
    from training.aggregate import run_metadata

    assert run_metadata()["cpu"] == cpu_kind()


@pytest.mark.skipif(not cpu_has_avx2(), reason="a Linux x86-64 CPU with AVX2 and FMA")
def test_importing_nes_env_first_pins_numpys_openblas_and_leaves_mkl():
    # MKL_CBWR is never set: any value of it changes the reference machine's training
    assert PINS == {"OPENBLAS_CORETYPE": "Haswell"}
    assert _probe() == "True Haswell None None"
    # a child started from a pinned process (a Dask worker) computes as it does, whatever
    # it imports first
    assert _probe("import numpy; ", **PINS) == "True Haswell None None"


@pytest.mark.skipif(not cpu_has_avx2(), reason="a Linux x86-64 CPU with AVX2 and FMA")
@pytest.mark.parametrize("first", ["import numpy; ", "import scipy; ", "import torch; "])
def test_a_library_loaded_before_nes_env_leaves_every_kernel_to_the_libraries(first):
    # not half pinned; and its children told to compute as it does
    assert _probe(first) == "False None None 0"


@pytest.mark.skipif(not cpu_has_avx2(), reason="a Linux x86-64 CPU with AVX2 and FMA")
def test_the_users_own_setting_is_kept():
    assert _probe(OPENBLAS_CORETYPE="SkylakeX") == "False SkylakeX None None"
    assert _probe(MKL_CBWR="AUTO") == "True Haswell AUTO None"  # MKL's is the user's alone
    assert _probe(NES_ENV_PORTABLE="0") == "False None None 0"


READERS = ("numpy", "scipy", "torch", "gymnasium", "stable_baselines3", "matplotlib")
PROJECT = ("nes_env", "baselines", "training")


def _first_imports(path: Path) -> tuple[int | None, int | None]:
    """The line of a file's first top-level import of a library that loads numpy, and of
    its first import of the project (which pins the kernels)."""
    import ast

    reader = project = None
    for node in ast.parse(path.read_text()).body:
        names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                 [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level
                 else [])
        for name in names:
            top = name.split(".")[0]
            local = path.with_name(f"{top}.py")
            if local.exists() and local != path:  # a sibling module: what it imports first
                r, p = _first_imports(local)
                top = "numpy" if r is not None and (p is None or r < p) else (
                    "nes_env" if p is not None else top)
            if top in READERS and reader is None:
                reader = node.lineno
            if top in PROJECT and project is None:
                project = node.lineno
    return reader, project


@pytest.mark.parametrize("path", [*sorted((ROOT / "scripts").glob("*.py")), ROOT / "train.py"],
                         ids=lambda p: p.name)
def test_every_command_imports_the_project_before_numpy(path):
    """A script that loaded numpy first would compute with its CPU's own kernels, and its
    results would be another machine kind's than train.py's."""
    reader, project = _first_imports(path)
    assert reader is None or (project is not None and project < reader), path.name
