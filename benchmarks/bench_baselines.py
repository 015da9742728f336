"""Evaluating one passive NES on the test suite: batched kernel vs a loop of single envs.

Run by hand: ``python benchmarks/bench_baselines.py [--baseline-tree DIR]``. Both paths
score the same episodes (the tests check they agree); the reference is measured in the same
run. ``--baseline-tree`` also times the batched evaluation in another checkout, in
alternating fresh interpreters.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from alternating import alternating

from baselines.configs import passive_config
from nes_env.evaluation.evaluate import passive_rollouts, policy_rollouts
from nes_env.evaluation.suites import load_suite
from nes_env.tasks.config import EnvConfig
from nes_env.tasks.device import initial_settings


def best_of(fn, repeat=3):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


# the batched evaluation [ms] in a checkout (for --baseline-tree)
TIMING = """
import time
from baselines.configs import passive_config
from nes_env.evaluation.evaluate import passive_rollouts
from nes_env.evaluation.suites import load_suite
nes = passive_config("paper-5pct-front")
scenarios, _ = load_suite("test")
passive_rollouts(nes, scenarios[:2])
times = []
for _ in range(5):
    t0 = time.perf_counter()
    passive_rollouts(nes, scenarios)
    times.append(time.perf_counter() - t0)
print(1e3 * min(times))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-tree", default=None,
                        help="another checkout to time the batched evaluation in")
    args = parser.parse_args()
    nes = passive_config("paper-5pct-front")
    scenarios, _ = load_suite("test")
    env_kwargs = {"nes_mass_ratio": nes.mass_ratio, "nes_location": nes.location,
                  "nes_stiffness": nes.k_n2, "nes_damping": nes.C_y2, "change_weight": 0.0}
    hold = initial_settings(EnvConfig(**env_kwargs)).astype(np.float32)
    passive_rollouts(nes, scenarios[:2])          # compile / load caches
    policy_rollouts(lambda obs: hold, scenarios[:1], env_kwargs)
    t_batch = best_of(lambda: passive_rollouts(nes, scenarios))
    t_loop = best_of(lambda: policy_rollouts(lambda obs: hold, scenarios, env_kwargs))
    steps = sum(round(s.duration / 0.01) for s in scenarios)
    print(f"paper-5pct-front on the test suite ({len(scenarios)} episodes, {steps} control steps)")
    print(f"  batched kernel (passive_rollouts)      {t_batch * 1e3:8.1f} ms")
    print(f"  loop of single envs (policy_rollouts)  {t_loop * 1e3:8.1f} ms")
    print(f"  ratio                                  {t_loop / t_batch:8.1f} x")
    if args.baseline_tree:
        here, there = alternating(args.baseline_tree, TIMING, 5)
        print(f"batched: {here:.1f} ms here, {there:.1f} ms in {args.baseline_tree} (median of "
              f"alternating rounds): ratio {here / there:.3f}")


if __name__ == "__main__":
    main()
