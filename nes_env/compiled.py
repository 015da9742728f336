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
- ``inline=True``: numba inlines the function into each caller (small helpers on the hot
  path: the right-hand side, the device's moves).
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
    if inline:
        options["inline"] = "always"
    decorate = njit(**options)
    return decorate if function is None else decorate(function)
