"""Golden rollouts: every registered id, the vector env, the passive evaluation and the
kernels compute the numbers they computed when tests/golden_rollouts.json was written, bit
for bit (scripts/golden_rollouts.py; on a CPU with other SIMD features, to 1e-9)."""

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import golden_rollouts  # noqa: E402


def test_every_case_reproduces_its_golden_numbers():
    golden = json.loads(golden_rollouts.GOLDEN.read_text())
    assert set(golden["cases"]) == set(golden_rollouts.cases()), "a case was added or removed"
    fingerprints = golden_rollouts.fingerprints_for(golden, golden_rollouts.cpu_features())
    assert golden_rollouts.compare(golden, golden_rollouts.compute(), fingerprints) == []


def test_the_script_checks_in_a_process_that_imported_nes_env_first():
    """The script's own process pins the matrix kernels (nes_env.portable): on any x86-64
    CPU with AVX2 it computes the AVX2 writer's numbers, bit for bit."""
    import subprocess

    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "golden_rollouts.py"),
                          "check"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "cases agree bit for bit" in out.stdout


def test_a_changed_number_is_caught():
    golden = json.loads(golden_rollouts.GOLDEN.read_text())
    now = {name: dict(case) for name, case in golden["cases"].items()}
    name = "passive evaluation"
    now[name] = {"sha256": "0" * 64, "sums": {k: (v[0] * (1 + 1e-6), v[1])
                                              for k, v in golden["cases"][name]["sums"].items()}}
    writer = golden_rollouts.fingerprints_for(golden, golden["cpu_features"])
    for fingerprints in (writer, None):
        problems = golden_rollouts.compare(golden, now, fingerprints)
        assert len(problems) >= 1 and all(p.startswith(name) for p in problems)
    # another CPU kind's fingerprints are added only when its sums agree with the writer's
    other = ["SSE3"]
    assert golden_rollouts.add_cpu(golden, now, other) != []
    assert golden_rollouts.fingerprints_for(golden, other) is None
    same = {name: dict(case) for name, case in golden["cases"].items()}
    same[name] = {**same[name], "sha256": "1" * 64}  # other bits, the same sums
    assert golden_rollouts.add_cpu(golden, same, other) == []
    assert golden_rollouts.fingerprints_for(golden, other)[name] == "1" * 64
    assert golden_rollouts.compare(golden, same, golden_rollouts.fingerprints_for(
        golden, other)) == []
    assert golden_rollouts.add_cpu(golden, same, golden["cpu_features"]) != []


def test_training_starts_as_recorded_on_a_cpu_kind_the_file_knows():
    """The default run's initial policy and a smoke-sized imitation's student, bit for bit
    per CPU kind (torch's MKL chooses its path by CPU: scripts/golden_training.py)."""
    import golden_training
    import pytest

    golden = json.loads(golden_training.GOLDEN.read_text())
    problems = golden_training.compare(golden, golden_training.compute(),
                                       golden_training.kind())
    if problems is None:
        pytest.skip(f"no training fingerprints of this CPU kind ({golden_training.kind()})")
    assert problems == []


def test_a_changed_training_start_is_caught():
    import golden_training

    golden = {"kinds": {"k": {"initial policy": "a", "student": "b"}}}
    assert golden_training.compare(golden, {"initial policy": "a", "student": "b"}, "k") == []
    assert golden_training.compare(golden, {"initial policy": "a", "student": "c"}, "k") == [
        "student: not bit for bit"]
    assert golden_training.compare(golden, {"initial policy": "a"}, "k") == [
        "student: not computed"]
    assert golden_training.compare(golden, {}, "other kind") is None
