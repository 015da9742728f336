"""Speed of one 10 ms control interval: compiled RK4 (10 steps of 1 ms) vs scipy solve_ivp,
and of one right-hand side against the minimal compiled one.

Run by hand: ``python benchmarks/bench_integrator.py [--baseline-tree DIR]``. Prints

- one control interval through ``advance`` (the call from Python included, and that call
  alone: a compiled function of the same arguments doing nothing, and ``advance`` taking no
  step), through ``simulate()``, and by ``solve_ivp`` (RK45, default tolerances) on the
  same state; and the same interval as a compiled caller pays for it (the batch kernels,
  the planner, the passive episodes: ``advance`` called from a compiled loop of 1000
  intervals, each from the same state, so no dispatch), against the goal of ≤ 1.4 µs
  (≤ 35 ns a right-hand side);
- the cost of one right-hand side inside the kernel (1000-step calls: the call amortised),
  against a minimal compiled RK4 of the same equations written out with the parameters as
  constants and nothing else (no bounds test, no flush, no ledger): the floor; and the
  kernel's in the small-angle model (no sin and cos), beside the cost of one sin and cos
  pair alone: what the trigonometry takes of a right-hand side; and the floor flying two
  trajectories interleaved stage by stage, in both models: what independent work in one
  loop (a batched kernel's rows) could buy, beside the kernel's own pair
  (``rk4_advance_pair``, what the batch kernel and the passive episodes fly);
- the first call after import in a fresh interpreter (warm numba cache);
- with ``--baseline-tree``, the interval and the right-hand side in another checkout, in
  alternating fresh interpreters;
- with ``--cold-cache``, the compile time with an empty numba cache of one env step, one
  vector env step and one passive evaluation (here, and in the baseline tree if given).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import timeit

import numpy as np
from alternating import alternating
from numba import njit
from scipy.integrate import solve_ivp

from nes_env.dynamics import derivative
from nes_env.integrate import advance, rk4_advance_pair, simulate
from nes_env.params import DivergenceBounds, P, System, wing_preset

SPEED = 18.4
STATE = np.array([0.003, 0.05, 0.002, 0.01, 0.2, 0.0])
FIRST_CALL = """
import time
t0 = time.perf_counter()
import numpy as np
from nes_env.integrate import advance
from nes_env.params import System
p = System().pack(18.4)
advance(np.array([0.0, 0.05, 0.0, 0.0, 0.0, 0.0]), p, 1e-3, 10)
print(time.perf_counter() - t0)
"""
# compile time [s] of what a first session runs, with an empty cache (for --cold-cache)
COLD = """
import time
t0 = time.perf_counter()
import numpy as np, gymnasium as gym, nes_env
env = gym.make("nes_env/AirfoilNES-v1"); env.reset(seed=0)
env.step(np.zeros(2, dtype=np.float32))
venv = gym.make_vec("nes_env/AirfoilNES-v1", num_envs=4, vectorization_mode="vector_entry_point")
venv.reset(seed=0); venv.step(np.zeros((4, 2), dtype=np.float32))
from nes_env.evaluation.evaluate import passive_rollouts
from nes_env.evaluation.suites import load_suite
from nes_env.params import NESParams
passive_rollouts(NESParams(), load_suite("test")[0][:2])
print(time.perf_counter() - t0)
"""
# the interval [us] and one right-hand side [ns] of a checkout (for --baseline-tree)
TIMING = """
import timeit
import numpy as np
from nes_env.integrate import advance
from nes_env.params import System, wing_preset
p = System(wing_preset("subcritical")).pack(18.4)
S = np.array([0.003, 0.05, 0.002, 0.01, 0.2, 0.0]); y = S.copy()
advance(y, p, 1e-3, 10)
def interval():
    y[:] = S; advance(y, p, 1e-3, 10)
def long():
    y[:] = S; advance(y, p, 1e-4, 1000)
which = {which!r}
if which == "interval":
    print(1e6 * min(timeit.repeat(interval, number=20000, repeat=5)) / 20000)
else:
    print(1e9 * min(timeit.repeat(long, number=500, repeat=5)) / 500 / 4000)
"""


def best(fn, number):
    return min(timeit.repeat(fn, number=number, repeat=5)) / number


@njit(error_model="numpy")
def _intervals(y, start, p, n):
    """``n`` control intervals of 10 RK4 steps of 1 ms, each an ``advance`` call from
    ``start``, in compiled code (what a batch kernel pays an interval: no dispatch)."""
    for _ in range(n):
        for j in range(6):
            y[j] = start[j]
        advance(y, p, 1e-3, 10)


@njit(error_model="numpy")
def _sin_cos_sum(angles):
    total = 0.0
    for x in angles:
        total += math.sin(x) + math.cos(x)  # one sincos call (LLVM pairs them)
    return total


def minimal_rk4(p: np.ndarray, exact: bool = True):
    """A compiled RK4 of Eqs. 1–3 (or 10–12: ``exact=False``) with every parameter a
    constant of the code: the least a right-hand side can cost with this arithmetic.
    Returns (one trajectory ``run(y, dt, n)``, two trajectories ``run_two(Y, dt, n)``
    flown interleaved stage by stage: what filling the core with independent work buys)."""
    m1, I_e, b, a, e = (float(p[P[k]]) for k in ("m1", "I_e", "b", "a", "e"))
    kh0, kh1, kh2 = (float(p[P[k]]) for k in ("k_h0", "k_h1", "k_h2"))
    kt0, kt1, kt2 = (float(p[P[k]]) for k in ("k_theta0", "k_theta1", "k_theta2"))
    ch, ct, rho, cs, cla, U = (float(p[P[k]]) for k in ("C_h", "C_theta", "rho", "cs",
                                                         "cl_alpha", "U"))
    m2, d, kn0, kn2, cy2 = (float(p[P[k]]) for k in ("m2", "d", "k_n0", "k_n2", "C_y2"))

    @njit(inline="always", error_model="numpy")
    def rhs(y):
        h, th, y2, hd, td, yd = y
        c, s = (math.cos(th), math.sin(th)) if exact else (1.0 - 0.5 * th * th, th)
        alpha = th + hd / U + (0.5 - a) * b * td / U
        q = rho * U * U * b * cla * (alpha - cs * alpha * alpha * alpha)
        S = m1 * e + m2 * d
        f1 = -q + S * td * td * s - (kh0 + (kh1 + kh2 * h) * h) * h - ch * hd
        f2 = q * b * (0.5 + a) - (kt0 + (kt1 + kt2 * th) * th) * th - ct * td
        f3 = m2 * d * td * td * s - (kn0 * y2 + kn2 * y2 * y2 * y2 + cy2 * yd)
        a12 = m1 * e * c
        a22 = I_e + m2 * d * d * (1.0 - c * c)
        r1, r2 = f1 - f3, f2 - d * c * f3
        det = m1 * a22 - a12 * a12
        hdd = (r1 * a22 - a12 * r2) / det
        tdd = (m1 * r2 - a12 * r1) / det
        return hdd, tdd, f3 / m2 - hdd - d * c * tdd

    @njit(inline="always", error_model="numpy")
    def stage(y, rate, acc, f):  # y + f (rate, acc): the state of the next stage
        return (y[0] + f * rate[3], y[1] + f * rate[4], y[2] + f * rate[5],
                y[3] + f * acc[0], y[4] + f * acc[1], y[5] + f * acc[2])

    @njit(inline="always", error_model="numpy")
    def combined(y, b, c, e, a1, a2, a3, a4, k):
        return (y[0] + k * (y[3] + 2.0 * b[3] + 2.0 * c[3] + e[3]),
                y[1] + k * (y[4] + 2.0 * b[4] + 2.0 * c[4] + e[4]),
                y[2] + k * (y[5] + 2.0 * b[5] + 2.0 * c[5] + e[5]),
                y[3] + k * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0]),
                y[4] + k * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1]),
                y[5] + k * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2]))

    @njit(error_model="numpy")
    def run(y, dt, n):
        x = (y[0], y[1], y[2], y[3], y[4], y[5])
        k, hdt = dt / 6.0, 0.5 * dt
        for _ in range(n):
            a1 = rhs(x)
            b = stage(x, x, a1, hdt)
            a2 = rhs(b)
            c = stage(x, b, a2, hdt)
            a3 = rhs(c)
            e = stage(x, c, a3, dt)
            x = combined(x, b, c, e, a1, a2, a3, rhs(e), k)
        y[0], y[1], y[2], y[3], y[4], y[5] = x

    @njit(error_model="numpy")
    def run_two(Y, dt, n):
        x = (Y[0, 0], Y[0, 1], Y[0, 2], Y[0, 3], Y[0, 4], Y[0, 5])
        z = (Y[1, 0], Y[1, 1], Y[1, 2], Y[1, 3], Y[1, 4], Y[1, 5])
        k, hdt = dt / 6.0, 0.5 * dt
        for _ in range(n):
            a1, b1 = rhs(x), rhs(z)
            bx, bz = stage(x, x, a1, hdt), stage(z, z, b1, hdt)
            a2, b2 = rhs(bx), rhs(bz)
            cx, cz = stage(x, bx, a2, hdt), stage(z, bz, b2, hdt)
            a3, b3 = rhs(cx), rhs(cz)
            ex, ez = stage(x, cx, a3, dt), stage(z, cz, b3, dt)
            a4, b4 = rhs(ex), rhs(ez)
            x = combined(x, bx, cx, ex, a1, a2, a3, a4, k)
            z = combined(z, bz, cz, ez, b1, b2, b3, b4, k)
        for j in range(6):
            Y[0, j], Y[1, j] = x[j], z[j]

    return run, run_two


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-tree", default=None,
                        help="another checkout to time the interval and right-hand side of")
    parser.add_argument("--cold-cache", action="store_true",
                        help="also time compiling with an empty numba cache (~1 min a tree)")
    args = parser.parse_args()
    system = System(wing_preset("subcritical"))
    p = system.pack(SPEED)
    y = STATE.copy()
    advance(y, p, 1e-3, 10)  # compile / load cache
    floor, floor_two = minimal_rk4(p)
    floor(y, 1e-4, 10)
    small_floor, small_floor_two = minimal_rk4(p, exact=False)
    pair = np.array([STATE, 1.01 * STATE])
    for f in (floor_two, small_floor_two):
        f(pair, 1e-4, 10)
    small_floor(y, 1e-4, 10)

    def kernel():
        y[:] = STATE
        advance(y, p, 1e-3, 10)

    _intervals(y, STATE, p, 1)

    p_small = p.copy()
    p_small[P["exact"]] = 0.0

    def long(run, *params):  # 1000 RK4 steps of one trajectory (the call amortised)
        y[:] = STATE
        run(y, *params, 1e-4, 1000)

    def minimal_pair_long(f):
        pair[:] = (STATE, 1.01 * STATE)
        f(pair, 1e-4, 1000)

    no_gust, bounds, no_ledger = np.empty(0), DivergenceBounds().as_array(), np.empty(0)

    def kernel_pair_long():  # the kernel's two trajectories side by side
        pair[:] = (STATE, 1.01 * STATE)
        rk4_advance_pair(pair[0], p, no_gust, bounds, no_ledger, pair[1], p, no_gust, bounds,
                         no_ledger, 1e-4, 1000)

    kernel_pair_long()

    angles = np.random.default_rng(0).uniform(-0.3, 0.3, 100_000)
    _sin_cos_sum(angles)

    def wrapper():
        simulate(system, SPEED, STATE, 0.01, dt=1e-3)

    out = np.empty(6)

    def rhs(t, x):
        derivative(x, p, 0.0, out)
        return out.copy()

    def scipy_rk45():
        solve_ivp(rhs, (0.0, 0.01), STATE, method="RK45")

    @njit
    def call_only(y, p, dt, n_steps, gust=None, bounds=None):  # advance's arguments, no work
        return 0, 0

    call_only(y, p, 1e-3, 10)

    def dispatch():
        y[:] = STATE
        call_only(y, p, 1e-3, 10)

    def no_steps():
        y[:] = STATE
        advance(y, p, 1e-3, 0)

    t_kernel = best(kernel, 20000)
    t_call = best(dispatch, 20000)
    t_compiled = best(lambda: _intervals(y, STATE, p, 1000), 50) / 1000
    t_zero = best(no_steps, 20000)
    t_rhs = best(lambda: long(advance, p), 500) / 4000
    t_floor = best(lambda: long(floor), 500) / 4000
    t_small = best(lambda: long(advance, p_small), 500) / 4000
    t_floor_two = best(lambda: minimal_pair_long(floor_two), 250) / 8000
    t_kernel_two = best(kernel_pair_long, 250) / 8000
    t_small_floor = best(lambda: long(small_floor), 500) / 4000
    t_small_floor_two = best(lambda: minimal_pair_long(small_floor_two), 250) / 8000
    t_trig = best(lambda: _sin_cos_sum(angles), 20) / angles.size
    t_wrapper = best(wrapper, 2000)
    t_scipy = best(scipy_rk45, 200)
    first = [float(subprocess.run([sys.executable, "-c", FIRST_CALL], capture_output=True,
                                  text=True, check=True).stdout) for _ in range(3)]
    print("one 10 ms control interval, subcritical wing + Table 2 NES, U = 18.4 m/s")
    print(f"  compiled RK4 kernel (advance)     {t_kernel * 1e6:9.2f} us")
    print(f"    of which the call from Python:  {t_call * 1e6:9.2f} us (a compiled function of "
          f"the same arguments that does nothing: numba's dispatch)")
    print(f"    advance with no step:           {t_zero * 1e6:9.2f} us (the call, the "
          f"defaults, the tuple returned)")
    print(f"    the 10 steps themselves:        {(t_kernel - t_zero) * 1e6:9.2f} us")
    print(f"  the interval from compiled code   {t_compiled * 1e6:9.2f} us ("
          f"{t_compiled * 1e9 / 40:.1f} ns a right-hand side; the goal: <= 1.4 us, "
          f"{t_compiled / 1.4e-6:.2f} x of it)")
    print(f"  compiled RK4 via simulate()       {t_wrapper * 1e6:9.2f} us")
    print(f"  solve_ivp RK45 (default tol)      {t_scipy * 1e6:9.2f} us")
    print(f"  ratio solve_ivp / kernel          {t_scipy / t_kernel:9.1f} x")
    print(f"  ratio solve_ivp / simulate()      {t_scipy / t_wrapper:9.1f} x")
    print("one right-hand side inside the kernel (1000-step calls)")
    print(f"  the kernel's                      {t_rhs * 1e9:9.1f} ns")
    print(f"  minimal compiled RK4 (the floor)  {t_floor * 1e9:9.1f} ns")
    print(f"  ratio kernel / floor              {t_rhs / t_floor:9.2f}")
    print(f"  the kernel's, small-angle model   {t_small * 1e9:9.1f} ns (no sin, cos)")
    print(f"  one sin and cos pair alone        {t_trig * 1e9:9.1f} ns (libm's sincos, "
          f"{t_trig / t_rhs:.0%} of a right-hand side)")
    print("the floor with two trajectories flown interleaved stage by stage, per trajectory")
    print(f"  exact model                       {t_floor_two * 1e9:9.1f} ns ("
          f"{t_floor / t_floor_two:.2f}x one trajectory's {t_floor * 1e9:.1f})")
    print(f"  small-angle model                 {t_small_floor_two * 1e9:9.1f} ns ("
          f"{t_small_floor / t_small_floor_two:.2f}x one trajectory's "
          f"{t_small_floor * 1e9:.1f})")
    print(f"  the kernel's (rk4_advance_pair)   {t_kernel_two * 1e9:9.1f} ns ("
          f"{t_rhs / t_kernel_two:.2f}x one trajectory's {t_rhs * 1e9:.1f}; "
          f"{t_kernel_two / t_floor_two:.2f}x the floor's pair)")
    print(f"first call after import (warm cache), 3 fresh interpreters: "
          f"{', '.join(f'{t:.2f}' for t in first)} s")
    if args.baseline_tree:
        for which, unit in (("interval", "us"), ("rhs", "ns")):
            here, there = alternating(args.baseline_tree, TIMING.format(which=which), 3)
            print(f"{which}: {here:.2f} {unit} here, {there:.2f} {unit} in "
                  f"{args.baseline_tree} (median of alternating rounds): ratio "
                  f"{here / there:.3f}")
    if args.cold_cache:
        for tree in [os.getcwd()] + ([args.baseline_tree] if args.baseline_tree else []):
            with tempfile.TemporaryDirectory() as cache:
                root = os.path.abspath(tree)
                out = subprocess.run([sys.executable, "-c", f"import sys; sys.path.insert(0, "
                                      f"{root!r})\n" + COLD], capture_output=True, text=True,
                                     check=True, cwd=root, env={**os.environ,
                                                                "NUMBA_CACHE_DIR": cache})
            print(f"compile time, empty cache ({tree}): "
                  f"{float(out.stdout.strip().splitlines()[-1]):.1f} s")


if __name__ == "__main__":
    main()
