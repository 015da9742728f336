"""How many threads the parallel kernels use, so that they degrade gracefully on a busy
machine.

A parallel step ends at a barrier: every thread must finish before the step returns. On a
machine whose cores are shared with other jobs a thread is often descheduled, and the
barrier then waits for it — a small batch, split across threads, can run a hundred times
slower than on one. So:

- a batch runs on ``threads_for(rows, steps)`` threads: one for small batches (less than
  :data:`STEPS_PER_THREAD` RK4 steps of work a thread, ~0.3 ms), never more threads than
  rows, at most the configured number;
- the number is the user's to set: :func:`set_num_threads` (or the environment variable
  ``NES_ENV_NUM_THREADS``, read once, when a kernel first asks), by default all of
  numba's (``NUMBA_NUM_THREADS``, the cores);
- waiting threads sleep instead of spinning: ``OMP_WAIT_POLICY=PASSIVE`` is set for
  numba's OpenMP layer unless the user set it (importing ``nes_env`` sets it before numba
  starts its threads);
- rows of uneven length (whole episodes, some ending early) are shared out as the threads
  get free, not dealt in advance: :func:`claim` takes the next row from a counter the
  threads share (numba's ``prange`` splits a loop into one fixed block a thread).
"""

from __future__ import annotations

import functools
import os
import threading

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before numba loads its OpenMP layer

import numba
from numba.core import cgutils, types
from numba.extending import intrinsic

from .params import ParameterError

__all__ = ["STEPS_PER_THREAD", "claim", "get_num_threads", "set_num_threads", "threads_for"]

# RK4 steps of work a thread must have before a batch is split across threads (128 env
# steps of 10 RK4 steps, ~0.3 ms): below this the barrier costs more than it saves on a
# busy machine (benchmarks/bench_envs.py).
STEPS_PER_THREAD = 1280

_num_threads: int | None = None
# the count this module last gave numba, per Python thread (numba's is thread-local): asking
# numba (``numba.get_num_threads``) costs ~4 µs a call from Python, a step of a small batch
# a few more; the count is only ever nes_env's to set before its own kernels
_numba_count = threading.local()


@functools.cache
def _from_environment() -> int | None:
    """``NES_ENV_NUM_THREADS``, read on the first call only: a lookup of a missing key in
    ``os.environ`` costs microseconds, and every batch step asks (as numba reads its own
    ``NUMBA_NUM_THREADS`` once, at start). A bad value raises on every call."""
    text = os.environ.get("NES_ENV_NUM_THREADS")
    if not text:
        return None
    try:
        n = int(text)
    except ValueError:
        raise ParameterError("NES_ENV_NUM_THREADS", text, "an integer ≥ 1") from None
    return max(1, min(n, numba.config.NUMBA_NUM_THREADS))


def set_num_threads(n: int | None) -> None:
    """Use at most ``n`` threads in the parallel kernels (None: all of numba's)."""
    global _num_threads
    if n is not None:
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n:
            raise ParameterError("num_threads", n, "an integer ≥ 1, or None")
        n = min(n, numba.config.NUMBA_NUM_THREADS)
    _num_threads = n


def get_num_threads() -> int:
    """The most threads a parallel kernel may use now."""
    if _num_threads is not None:
        return _num_threads
    return _from_environment() or numba.config.NUMBA_NUM_THREADS


def threads_for(rows: int, steps_per_row: int) -> int:
    """Threads for a batch of ``rows`` of ``steps_per_row`` RK4 steps each (and sets
    numba's count for the next parallel call)."""
    n = max(1, min(get_num_threads(), rows, rows * steps_per_row // STEPS_PER_THREAD))
    if getattr(_numba_count, "n", None) != n:
        numba.set_num_threads(n)
        _numba_count.n = n
    return n


@intrinsic
def claim(typingctx, counter):
    """``counter[0]``, incremented in the same atomic step, in a compiled kernel: the next
    row for the calling thread, each row claimed by exactly one thread. ``counter``: an
    int64 array, 0 before the parallel loop, passed in by the kernel's caller (numba takes
    an array the kernel made itself for the zeros it was made with, and reads it so). A
    loop ``for w in prange(threads)`` whose body claims rows until they run out balances
    rows of uneven cost (the first free thread takes the next row) where ``prange`` over
    the rows would fix each thread's block in advance. Which thread flies a row changes
    no number."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64):
        return None
    sig = types.int64(counter)

    def codegen(context, builder, signature, args):
        array_type = signature.args[0]
        array = context.make_array(array_type)(context, builder, args[0])
        first = cgutils.get_item_pointer(context, builder, array_type, array,
                                         [context.get_constant(types.intp, 0)])
        return builder.atomic_rmw("add", first, context.get_constant(types.int64, 1),
                                  "monotonic")

    return sig, codegen
