"""The env's numbers on any x86-64 machine with AVX2: numpy's matrix kernels chosen by the
project, not by the CPU.

numpy's OpenBLAS (the turbulence filters' matrix products and factorisations) picks its
kernels by the CPU it runs on, and an AVX-512 machine's SkylakeX kernels give rollouts in
von Kármán turbulence that differ from an AVX2 machine's at 1e-9 after 300 steps. With
``OPENBLAS_CORETYPE=Haswell`` they equal the AVX2 machine's bit for bit
(``tests/golden_rollouts.json``); on an AVX2 machine the Haswell kernels are those OpenBLAS
chooses anyway, so nothing computed there changes.

torch's MKL is left alone. It too chooses its code path by CPU (an AVX-512 machine taught
another student than the AVX2 reference machine), but no ``MKL_CBWR`` setting reproduces
another machine's default: on the AVX2 reference machine (AMD EPYC) every value, ``AUTO``
and ``AVX2`` included, changes the policy's orthogonal initialisation from MKL's default
path (measured), and with it every trained number on record. So training is bit for bit
per CPU kind (:func:`cpu_kind`, recorded in every results file), and an evaluation of a
given policy, the env's rollouts and the passive and classical baselines on any machine
with AVX2.

Importing :mod:`nes_env` (which ``python train.py``, ``nes-env`` and the scripts do before
anything else) sets the variable, unless the user set it, on a Linux x86-64 CPU with AVX2
and FMA. OpenBLAS reads it when numpy (or scipy) loads, so it is set only if nes_env is
imported before them (:data:`PINNED` says whether it is in effect) — the case of every
command of the project; Dask workers inherit it. A process that imported one of them first
(torch imports numpy) sets ``NES_ENV_PORTABLE=0`` instead, so that its children compute
what it computes; the user may set it to leave the kernels to OpenBLAS, or set the
variable themselves. Then (and on another OS or CPU) OpenBLAS chooses as it does, and the
env's results are bit for bit per CPU kind.
"""

from __future__ import annotations

import os
import platform
import sys

__all__ = ["OPT_OUT", "PINNED", "PINS", "cpu_has_avx2", "cpu_kind"]

# what is set (unless already set): numpy's OpenBLAS kernels of an AVX2 machine. Not
# MKL_CBWR: any value of it changes the AVX2 reference machine's own training (module doc).
PINS = {"OPENBLAS_CORETYPE": "Haswell"}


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


# the libraries that load OpenBLAS (torch imports numpy): all pinned, or none (a process with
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


PINNED = _pin()  # True: this process's env computes what an AVX2 machine's computes
