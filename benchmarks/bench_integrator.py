"""Speed of one 10 ms control interval: compiled RK4 (10 steps of 1 ms) vs scipy solve_ivp,
and of one right-hand side against the minimal compiled one.

Run by hand: ``python benchmarks/bench_integrator.py [--baseline-tree DIR]``. Prints

- one control interval through ``advance`` (the call from Python included, and that call
  alone: a compiled function of the same arguments doing nothing, and ``advance`` taking no
  step), through ``simulate()``, and by ``solve_ivp`` (RK45, default tolerances) on the
  same state;
- the cost of one right-hand side inside the kernel (1000-step calls: the call amortised),
  against a minimal compiled RK4 of the same equations written out with the parameters as
  constants and nothing else (no bounds test, no flush, no ledger): the floor;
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
from nes_env.integrate import advance, simulate
from nes_env.params import P, System, wing_preset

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


def minimal_rk4(p: np.ndarray):
    """A compiled RK4 of Eqs. 1–3 (exact model) with every parameter a constant of the
    code: the least a right-hand side can cost with this arithmetic."""
    m1, I_e, b, a, e = (float(p[P[k]]) for k in ("m1", "I_e", "b", "a", "e"))
    kh0, kh1, kh2 = (float(p[P[k]]) for k in ("k_h0", "k_h1", "k_h2"))
    kt0, kt1, kt2 = (float(p[P[k]]) for k in ("k_theta0", "k_theta1", "k_theta2"))
    ch, ct, rho, cs, cla, U = (float(p[P[k]]) for k in ("C_h", "C_theta", "rho", "cs",
                                                         "cl_alpha", "U"))
    m2, d, kn0, kn2, cy2 = (float(p[P[k]]) for k in ("m2", "d", "k_n0", "k_n2", "C_y2"))

    @njit(inline="always", error_model="numpy")
    def rhs(h, th, y2, hd, td, yd):
        c, s = math.cos(th), math.sin(th)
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

    @njit(error_model="numpy")
    def run(y, dt, n):
        h, th, y2, hd, td, yd = y[0], y[1], y[2], y[3], y[4], y[5]
        k, hdt = dt / 6.0, 0.5 * dt
        for _ in range(n):
            a1 = rhs(h, th, y2, hd, td, yd)
            b = (h + hdt * hd, th + hdt * td, y2 + hdt * yd,
                 hd + hdt * a1[0], td + hdt * a1[1], yd + hdt * a1[2])
            a2 = rhs(b[0], b[1], b[2], b[3], b[4], b[5])
            c = (h + hdt * b[3], th + hdt * b[4], y2 + hdt * b[5],
                 hd + hdt * a2[0], td + hdt * a2[1], yd + hdt * a2[2])
            a3 = rhs(c[0], c[1], c[2], c[3], c[4], c[5])
            e = (h + dt * c[3], th + dt * c[4], y2 + dt * c[5],
                 hd + dt * a3[0], td + dt * a3[1], yd + dt * a3[2])
            a4 = rhs(e[0], e[1], e[2], e[3], e[4], e[5])
            h, th, y2, hd, td, yd = (
                h + k * (hd + 2.0 * b[3] + 2.0 * c[3] + e[3]),
                th + k * (td + 2.0 * b[4] + 2.0 * c[4] + e[4]),
                y2 + k * (yd + 2.0 * b[5] + 2.0 * c[5] + e[5]),
                hd + k * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0]),
                td + k * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1]),
                yd + k * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2]))
        y[0], y[1], y[2], y[3], y[4], y[5] = h, th, y2, hd, td, yd

    return run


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
    floor = minimal_rk4(p)
    floor(y, 1e-4, 10)

    def kernel():
        y[:] = STATE
        advance(y, p, 1e-3, 10)

    def kernel_long():
        y[:] = STATE
        advance(y, p, 1e-4, 1000)

    def minimal_long():
        y[:] = STATE
        floor(y, 1e-4, 1000)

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
    t_zero = best(no_steps, 20000)
    t_rhs = best(kernel_long, 500) / 4000
    t_floor = best(minimal_long, 500) / 4000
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
    print(f"  compiled RK4 via simulate()       {t_wrapper * 1e6:9.2f} us")
    print(f"  solve_ivp RK45 (default tol)      {t_scipy * 1e6:9.2f} us")
    print(f"  ratio solve_ivp / kernel          {t_scipy / t_kernel:9.1f} x")
    print(f"  ratio solve_ivp / simulate()      {t_scipy / t_wrapper:9.1f} x")
    print("one right-hand side inside the kernel (1000-step calls)")
    print(f"  the kernel's                      {t_rhs * 1e9:9.1f} ns")
    print(f"  minimal compiled RK4 (the floor)  {t_floor * 1e9:9.1f} ns")
    print(f"  ratio kernel / floor              {t_rhs / t_floor:9.2f}")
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
