"""The docs' pictures of the rerun viewer, as a user sees it in a browser.

Run: ``python scripts/viewer_figures.py`` (about 2 minutes; Debian's ``chromium`` and the
``playwright`` package, see ``scripts/viewer_screenshot.py``). Writes

- ``docs/figures/viewer_simulate.png``: the recording of ``nes-env simulate --speed 18.8
  --theta0 0.05 --duration 10 --record sim.rrd``;
- ``docs/figures/viewer_compare.png``: the comparison recording of one test scenario
  (test-19, 18.8 m/s) as an evaluation of two policies writes it — here the best passive
  NES and the switched-stiffness law, as ``train.py``'s report puts its agent beside the
  best passive NES.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from viewer_screenshot import find_chromium, screenshot  # noqa: E402

from baselines import resolve_policy  # noqa: E402
from nes_env.cli import main as cli_main  # noqa: E402
from nes_env.cli.parsing import run_reporting  # noqa: E402
from nes_env.evaluation.evaluate import evaluate  # noqa: E402
from nes_env.params import ParameterError  # noqa: E402
from nes_env.recording import RrdRecorder  # noqa: E402
from nes_env.recording.episode import episode_from_rollout  # noqa: E402

FIGURES = ROOT / "docs" / "figures"
SCENARIO = "test-19"
POLICIES = ("optimized-passive", "switched-stiffness")


def compare_recording(path: Path) -> Path:
    """The comparison recording of SCENARIO alone (what record_evaluations writes for it)."""
    evals = [evaluate(resolve_policy(name), "test", keep_rollouts=True) for name in POLICIES]
    k = next(i for i, e in enumerate(evals[0].episodes) if e.scenario == SCENARIO)
    episodes = {ev.policy: episode_from_rollout(ev.rollouts[k], f"{ev.policy}-{SCENARIO}",
                                                {"episode": k, "policy": ev.policy})
                for ev in evals}
    r = evals[0].rollouts[k]
    with RrdRecorder(path, overwrite=True) as rec:
        rec.record_comparison(f"compare-{SCENARIO}-seed-{r.scenario.seed}",
                              f"{' vs '.join(episodes)} · {SCENARIO} · seed {r.scenario.seed}"
                              f" · U = {r.start.speed:g} m/s", episodes)
    return path


def main() -> int:
    chromium = find_chromium()
    if chromium is None:
        raise ParameterError("chromium", None, "a Chromium executable (apt-get install "
                             "chromium)")
    with tempfile.TemporaryDirectory() as tmp:
        sim = Path(tmp) / "sim.rrd"
        cli_main(["simulate", "--speed", "18.8", "--theta0", "0.05", "--duration", "10",
                  "--record", str(sim)])
        shots = {"viewer_simulate.png": sim,
                 "viewer_compare.png": compare_recording(Path(tmp) / "compare.rrd")}
        failed = 0
        for name, recording in shots.items():
            errors = screenshot(recording, FIGURES / name, chromium=chromium, overwrite=True)
            for e in errors:
                print(f"{name}: console error: {e}", file=sys.stderr)
            failed += bool(errors)
            print(f"wrote docs/figures/{name}")
    return 1 if failed else 0


if __name__ == "__main__":
    code, rc = run_reporting("viewer_figures.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
