"""How long a trained agent takes to act, against the env it controls, on a quiet and on a
busy machine.

Run by hand: ``python benchmarks/bench_acting.py --runs RUN_DIR [RUN_DIR ...]`` (``train.py``
run folders, e.g. ``runs/<experiment>/seed0``). For each run: its deterministic action
through the lean forward pass (``nes_env.sb3.acting``, what the evaluation and the
closed-loop diagrams fly; torch on one thread) for one observation, as a deployed
controller acts each 10 ms step, and for the 24 rows of a test-suite evaluation; and, as
the reference measured in the same run, one control step of the single env the run was
trained in. Prints µs per call and the ratio to the first run: what a wider actor costs a
step (the issue's "as fast to run as today's agent": one forward pass per step). Busy: one
busy-looping process per core.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import gymnasium as gym
import numpy as np
from bench_envs import busy_machine

from baselines import resolve_policy
from nes_env.cli.parsing import run_reporting
from nes_env.params import ParameterError, check_count
from nes_env.sb3.acting import one_torch_thread


def _per_call(fn, n: int, rounds: int = 5) -> float:
    """Median over ``rounds`` of the µs per call of ``fn()`` over ``n`` calls."""
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        times.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(times)


def timings(resolved, n: int) -> dict[str, float]:
    """µs per call of a resolved run's action (one row, 24 rows) and of its env's step."""
    env = gym.make(resolved.env_id, **resolved.task_keywords()).unwrapped
    obs, _ = env.reset(seed=0)
    act = resolved.policy
    batch = np.tile(obs, (24, 1))
    held = np.zeros(env.action_space.shape, dtype=np.float32)

    def step():
        if env.step(held)[2]:
            env.reset()

    with one_torch_thread():
        act(obs), act(batch)  # warm-up
        return {"act, 1 row": _per_call(lambda: act(obs), n),
                "act, 24 rows": _per_call(lambda: act(batch), n // 4),
                "env step": _per_call(step, n)}


def _resolved(run: str):
    """A ``--runs`` entry's policy, or its one-line refusal naming ``--runs``."""
    try:
        resolved = resolve_policy(run)
    except ParameterError as err:
        raise ParameterError("runs", run, err.valid) from None
    if resolved.kind != "semi-active":
        raise ParameterError("runs", run, "a train.py run folder of the semi-active task")
    return resolved


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="+", required=True, help="train.py run folders")
    parser.add_argument("--steps", type=int, default=4000, help="calls timed per round")
    args = parser.parse_args()
    steps = check_count("steps", args.steps, 4, 100_000)  # bad input first, one line
    resolved = {run: _resolved(run) for run in args.runs}
    quiet = {run: timings(r, steps) for run, r in resolved.items()}
    with busy_machine():
        busy = {run: timings(r, steps) for run, r in resolved.items()}
    first = args.runs[0]
    print(f"{'run':60s} {'what':14s} {'quiet µs':>9s} {'busy µs':>9s}  quiet / first run  "
          f"/ env step")
    for run in args.runs:
        for key in quiet[run]:
            q, b = quiet[run][key], busy[run][key]
            print(f"{run[-60:]:60s} {key:14s} {q:9.1f} {b:9.1f}  {q / quiet[first][key]:17.2f}"
                  f"  {q / quiet[run]['env step']:8.2f}")
    return 0


if __name__ == "__main__":
    code, rc = run_reporting("bench_acting.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
