"""The evaluation protocol's cost: a passive NES on the test suite (batched kernel vs the
vector env with the settings held), and the classical laws on test and stress.

Run by hand: ``python benchmarks/bench_baselines.py [--baseline-tree DIR] [--laws]``. The
batched evaluation is timed again and again, as a search evaluates designs on one suite
(its reset draws and gusts made once), and as a first call (made anew each time). Both
passive paths score the same episodes (the tests check they agree); the reference is
measured in the same run, and so is the floor: the same episodes' RK4 steps alone, on one
thread, divided by the evaluation's threads (what no passive fast path can go below
without changing the numbers), flown as the kernel flies them, two episodes side by side
(``rk4_advance_pair``), and one ``advance`` call an episode. ``--laws`` times
``evaluate`` of each classical law per control step of its suite, against the passive
evaluation of the same suite. ``--baseline-tree``
also times the batched passive evaluation (and, with ``--laws``, each law's) in another
checkout, in alternating fresh interpreters.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from alternating import alternating, run_snippet

from baselines.configs import passive_config
from nes_env.evaluation import rollouts
from nes_env.evaluation.evaluate import passive_rollouts, policy_rollouts
from nes_env.evaluation.suites import load_suite
from nes_env.integrate import advance, rk4_advance_pair
from nes_env.params import DivergenceBounds
from nes_env.tasks import passive
from nes_env.tasks.config import EnvConfig
from nes_env.tasks.device import initial_settings
from nes_env.threads import threads_for


def best_of(fn, repeat=10):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def kernel_share(evaluation) -> tuple[float, float]:
    """(seconds of the fastest of ten calls of ``evaluation``, of them in ``run_held``,
    the batched episodes' compiled call): the rest is the Python around it (the resets,
    the results)."""
    original = passive.run_held
    spent = []

    def timed(*args):
        t0 = time.perf_counter()
        out = original(*args)
        spent.append(time.perf_counter() - t0)
        return out

    passive.run_held = timed
    try:
        totals = []
        for _ in range(10):
            spent.clear()
            t0 = time.perf_counter()
            evaluation()
            totals.append((time.perf_counter() - t0, sum(spent)))
    finally:
        passive.run_held = original
    return min(totals)


def rk4_floor(rollouts) -> tuple:
    """(a call that integrates each passive episode's RK4 steps alone, from its start with
    its parameters, one ``advance`` call an episode on this thread; the same two episodes
    at a time, side by side, the longest first, as the batched kernel flies them; the
    number of RK4 steps): what the batched evaluation cannot go below on one thread."""
    if any(r.config.turbulence is not None or r.config.gust_schedule for r in rollouts):
        raise SystemExit("the RK4 floor is timed on suites flown in calm air only")
    jobs = [(r.states[0].copy(), r.system.pack(r.start.speed), r.config.dt,
             (len(r.states) - 1) * r.config.substeps) for r in rollouts]

    def run():
        for y, p, dt, n in jobs:
            advance(y.copy(), p, dt, n)

    longest = sorted(jobs, key=lambda job: -job[3])
    pairs = list(zip(longest[0::2], longest[1::2], strict=False))  # odd: one left
    none, bounds = np.empty(0), DivergenceBounds().as_array()

    def run_pairs():
        for (y, p, dt, n), (z, q, _, m) in pairs:  # n >= m: y goes on alone after z ends
            y = y.copy()
            rk4_advance_pair(y, p, none, bounds, none, z.copy(), q, none, bounds, none, dt, m)
            advance(y, p, dt, n - m)
        if len(longest) % 2:
            y, p, dt, n = longest[-1]
            advance(y.copy(), p, dt, n)

    run()
    run_pairs()
    return run, run_pairs, sum(n for *_, n in jobs)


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
for _ in range(10):
    t0 = time.perf_counter()
    passive_rollouts(nes, scenarios)
    times.append(time.perf_counter() - t0)
print(1e3 * min(times))
"""

# one law's evaluation on one suite [µs per control step] in a checkout
LAW_TIMING = """
import time
from baselines import resolve_policy
from nes_env.evaluation.evaluate import evaluate
from nes_env.evaluation.suites import load_suite
policy = resolve_policy({law!r})
evaluate(policy, "test")  # compile / load caches, design the gains met on test
scenarios, _ = load_suite({suite!r})
steps = sum(round(s.duration / 0.01) for s in scenarios)
times = []
for _ in range(2):
    t0 = time.perf_counter()
    evaluate(policy, {suite!r})
    times.append(time.perf_counter() - t0)
print(1e6 * min(times) / steps)
"""
LAWS = ("groundhook", "switched-stiffness", "clipped-optimal", "clipped-optimal-sensors")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-tree", default=None,
                        help="another checkout to time the batched evaluation in")
    parser.add_argument("--laws", action="store_true",
                        help="also time the classical laws' evaluation on test and stress")
    args = parser.parse_args()
    nes = passive_config("paper-5pct-front")
    scenarios, _ = load_suite("test")
    env_kwargs = {"nes_mass_ratio": nes.mass_ratio, "nes_location": nes.location,
                  "nes_stiffness": nes.k_n2, "nes_damping": nes.C_y2, "change_weight": 0.0}
    hold = initial_settings(EnvConfig(**env_kwargs)).astype(np.float32)
    passive_rollouts(nes, scenarios[:2])          # compile / load caches
    policy_rollouts(lambda obs: hold, scenarios[:1], env_kwargs)
    t_batch = best_of(lambda: passive_rollouts(nes, scenarios))

    def first_evaluation():  # the suite's reset draws and gusts made anew (a first call)
        rollouts._drawn.cache_clear()
        passive_rollouts(nes, scenarios)

    t_first = best_of(first_evaluation)
    t_loop = best_of(lambda: policy_rollouts(lambda obs: hold, scenarios, env_kwargs))
    t_whole, t_kernel = kernel_share(lambda: passive_rollouts(nes, scenarios))
    floor, floor_pairs, rk4_steps = rk4_floor(passive_rollouts(nes, scenarios))
    t_floor = best_of(floor)
    t_pairs = best_of(floor_pairs)
    threads = threads_for(len(scenarios), rk4_steps // len(scenarios))
    steps = sum(round(s.duration / 0.01) for s in scenarios)
    print(f"paper-5pct-front on the test suite ({len(scenarios)} episodes, {steps} control steps)")
    print(f"  batched kernel (passive_rollouts)      {t_batch * 1e3:8.1f} ms (again: the "
          f"suite's reset draws kept; a first call {t_first * 1e3:.1f} ms)")
    print(f"  vector env, held (policy_rollouts)     {t_loop * 1e3:8.1f} ms")
    print(f"  ratio                                  {t_loop / t_batch:8.1f} x")
    print(f"    of which the kernel call (run_held)  {t_kernel * 1e3:8.1f} ms; the resets and the "
          f"Python around it {(t_whole - t_kernel) * 1e3:.1f} ms")
    print(f"  its {rk4_steps} RK4 steps alone, 1 thread (no device, reward, energy, info or "
          f"Python around them):")
    print(f"    two episodes side by side            {t_pairs * 1e3:8.1f} ms (rk4_advance_pair, "
          f"as the kernel flies them)")
    print(f"    one episode at a time                {t_floor * 1e3:8.1f} ms (advance)")
    print(f"  batched / the pairs' floor on {threads} threads "
          f"{t_batch / (t_pairs / threads):6.2f} x")
    if args.baseline_tree:
        here, there = alternating(args.baseline_tree, TIMING, 5)
        print(f"batched: {here:.1f} ms here, {there:.1f} ms in {args.baseline_tree} (median of "
              f"alternating rounds): ratio {here / there:.3f}")
    if args.laws:
        laws(args.baseline_tree)


def laws(baseline_tree: str | None) -> None:
    """Each classical law's evaluation, µs per control step of the suite, against the
    passive evaluation's (batched kernel) of the same suite, measured here now."""
    nes = passive_config("optimized-passive")
    print("classical laws (evaluate, µs per control step; reference: the passive NES "
          "evaluation of the same suite)")
    for suite in ("test", "stress"):
        scenarios, _ = load_suite(suite)
        steps = sum(round(s.duration / 0.01) for s in scenarios)
        passive_rollouts(nes, scenarios)
        t_passive = best_of(lambda sc=scenarios: passive_rollouts(nes, sc)) * 1e6 / steps
        print(f"  {suite}: passive {t_passive:6.2f} µs per step")
        for law in LAWS:
            snippet = LAW_TIMING.format(law=law, suite=suite)
            if baseline_tree:
                here, there = alternating(baseline_tree, snippet, 2)
                print(f"    {law:24s} {here:8.1f} µs  ({here / t_passive:5.1f}x passive); "
                      f"{there:8.1f} µs in {baseline_tree}: ratio {here / there:.3f}")
            else:
                here = run_snippet(".", snippet)
                print(f"    {law:24s} {here:8.1f} µs  ({here / t_passive:5.1f}x passive)")


if __name__ == "__main__":
    main()
