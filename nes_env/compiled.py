"""How the package compiles its kernels: one decorator, so every kernel is built alike.

- ``cache=True``: machine code is kept between processes (in the folder of
  :mod:`nes_env.kernel_cache`, keyed by the package's sources).
- ``error_model="numpy"``: a division by zero gives inf or NaN, as in numpy, instead of
  raising ZeroDivisionError. The Python model makes numba test every divisor and keep an
  exception path in every function that divides, which stops LLVM from inlining the
  equations of motion into the RK4 stages; the numbers are the same bit for bit (only the
  test goes). A kernel never divides by zero on a valid input (U > 0, the mass matrix's
  determinant ≥ m1 I_cg > 0, m2 tested before it divides); were it to, the state turns
  non-finite and the trajectory stops as ``diverged``, never a NaN to a caller.
- ``inline=True``: the function's machine code is inlined into each caller by LLVM
  (numba's ``forceinline``: LLVM's ``alwaysinline``; small helpers on the hot path: the
  right-hand side, the RK4 stages, the device's moves). The function is typed and
  compiled once per signature. numba's own inlining (``inline="always"``) instead types a
  fresh copy of the function's code at every call site, nested: the same machine code
  (the same speed, the same numbers), but the pair of RK4 steps with its eight
  right-hand sides took 26 s to compile, against 8 s now, and a first session 50–65 s
  against 30–50 s in the same runs (``benchmarks/bench_integrator.py --cold-cache``).
- ``forceinline`` is set on every kernel, False where not ``inline``: numba lets a
  kernel that leaves it unset inherit it from the caller it is first compiled for, which
  would inline a whole ``rk4_advance`` wherever a small helper happened to call it first.
"""

from __future__ import annotations

from numba import njit

__all__ = ["kernel"]


def kernel(function=None, *, parallel: bool = False, inline: bool = False):
    """``@kernel`` or ``@kernel(parallel=True, inline=True)``: numba's ``njit`` with the
    package's options."""
    options = {"cache": True, "error_model": "numpy"}
    if parallel:
        options["parallel"] = True
    options["forceinline"] = inline
    decorate = njit(**options)
    return decorate if function is None else decorate(function)
