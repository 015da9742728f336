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
    exact = golden["cpu_features"] == golden_rollouts.cpu_features()
    assert golden_rollouts.compare(golden, golden_rollouts.compute(), exact) == []


def test_a_changed_number_is_caught():
    golden = json.loads(golden_rollouts.GOLDEN.read_text())
    now = {name: dict(case) for name, case in golden["cases"].items()}
    name = "passive evaluation"
    now[name] = {"sha256": "0" * 64, "sums": {k: (v[0] * (1 + 1e-6), v[1])
                                              for k, v in golden["cases"][name]["sums"].items()}}
    for exact in (True, False):
        problems = golden_rollouts.compare(golden, now, exact)
        assert len(problems) >= 1 and all(p.startswith(name) for p in problems)
