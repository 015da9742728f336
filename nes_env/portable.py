"""The same numbers on any x86-64 machine with AVX2: matrix kernels chosen by the project,
not by the CPU.

Two libraries under the project pick their matrix kernels by the CPU they run on, and the
kernels of one CPU kind round differently from another's:

- numpy's OpenBLAS (the turbulence filters' matrix products and factorisations): on an
  AVX-512 machine its SkylakeX kernels give rollouts in von Kármán turbulence that differ
  from an AVX2 machine's at 1e-9 after 300 steps; with ``OPENBLAS_CORETYPE=Haswell`` they
  equal the AVX2 machine's bit for bit (``tests/golden_rollouts.json``);
- torch's MKL (every matrix product of a policy's training): its AVX-512 sgemm gives a
  student after one imitation round that differs from the AVX2 kernels' in the last bits,
  and a different policy after a full run; ``MKL_CBWR=AVX2`` selects the AVX2 code path.

Importing :mod:`nes_env` (which ``python train.py``, ``nes-env`` and the scripts do before
anything else) sets both, unless the user set them, on a Linux x86-64 CPU with AVX2 and FMA.
OpenBLAS reads its variable when numpy (or scipy) loads and MKL at torch's first matrix
product, so they are set only if nes_env is imported before numpy, scipy and torch
(:data:`PINNED` says whether they are in effect) — the case of every command of the
project; Dask workers inherit them. A process that imported one of those first sets
``NES_ENV_PORTABLE=0`` instead, so that its children compute what it computes; the user
may set it to leave the kernels to the libraries, or set either variable themselves. Then
(and on another OS or CPU) the libraries choose as they do, and results are bit for bit
per CPU kind. The AVX2 kernels are slower than the
AVX-512 ones on large matrices; the project's are small (at most 64 × 64 layers).
"""

from __future__ import annotations

import os
import platform
import sys

__all__ = ["OPT_OUT", "PINNED", "PINS", "cpu_has_avx2", "cpu_kind"]

# what is set (unless already set): the kernels of an AVX2 machine in both libraries
PINS = {"OPENBLAS_CORETYPE": "Haswell", "MKL_CBWR": "AVX2"}


def _cpuinfo(cpuinfo: str) -> tuple[str | None, set[str]]:
    """(the first CPU's model name, its flags) from a Linux ``/proc/cpuinfo``; (None, {})
    where it cannot be read."""
    model, flags = None, set()
    try:
        with open(cpuinfo) as f:
            for line in f:
                if model is None and line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                elif line.startswith("flags"):
                    flags = set(line.split(":", 1)[1].split())
                    break
    except OSError:
        pass
    return model, flags


def cpu_has_avx2(cpuinfo: str = "/proc/cpuinfo") -> bool:
    """Whether this is a Linux x86-64 CPU with AVX2 and FMA (its flags in ``cpuinfo``)."""
    if platform.system() != "Linux" or platform.machine() not in ("x86_64", "AMD64"):
        return False
    return {"avx2", "fma"} <= _cpuinfo(cpuinfo)[1]


def cpu_kind(cpuinfo: str = "/proc/cpuinfo") -> dict:
    """What a results file records of the CPU that computed it: its model name, whether it
    has AVX-512, and whether this process's matrix kernels are pinned (:data:`PINNED`)."""
    model, flags = _cpuinfo(cpuinfo)
    return {"model": model, "avx512": "avx512f" in flags, "kernels_pinned": PINNED}


# the libraries that read the variables when they load: all pinned, or none (a process with
# numpy's OpenBLAS choosing by CPU and scipy's pinned computes what no machine kind does)
_READERS = ("numpy", "scipy", "torch")
# "0": leave the kernels to the libraries, in this process and its children
OPT_OUT = "NES_ENV_PORTABLE"


def _pin() -> bool:
    if os.environ.get(OPT_OUT) == "0" or not cpu_has_avx2():
        return False
    if any(k in os.environ for k in PINS):  # the user's, or inherited from a pinned parent
        return all(os.environ.get(k) == v for k, v in PINS.items())
    if any(m in sys.modules for m in _READERS):
        os.environ[OPT_OUT] = "0"  # too late here: children (Dask workers) compute as this does
        return False
    os.environ.update(PINS)
    return True


PINNED = _pin()  # True: this process computes what an AVX2 machine computes
