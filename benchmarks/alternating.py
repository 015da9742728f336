"""Time the same snippet in this checkout and in another one, in alternating fresh
interpreters (so neither warms the other's caches), for the ``--baseline-tree`` option of
the benchmarks: how much a change bought or cost, measured in the same run.

A snippet is Python source that prints one number last (a rate or a time); it runs with the
tree's root first on ``sys.path`` and as its working directory. Make a tree of an older
commit with ``git worktree add DIR <commit>``.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys

__all__ = ["alternating", "run_snippet"]

_HEAD = "import sys, warnings\nsys.path.insert(0, {tree!r})\nwarnings.filterwarnings('ignore')\n"


def run_snippet(tree: str, snippet: str) -> float:
    """The number ``snippet`` prints last, run once in a fresh interpreter in ``tree``."""
    root = os.path.abspath(tree)
    out = subprocess.run([sys.executable, "-c", _HEAD.format(tree=root) + snippet],
                         capture_output=True, text=True, check=True, cwd=root)
    return float(out.stdout.strip().splitlines()[-1])


def alternating(tree: str, snippet: str, rounds: int) -> tuple[float, float]:
    """(median here, median in ``tree``) of the number ``snippet`` prints, over ``rounds``
    alternating runs."""
    here, there = [], []
    for _ in range(rounds):
        for target, values in ((os.getcwd(), here), (tree, there)):
            values.append(run_snippet(target, snippet))
    return statistics.median(here), statistics.median(there)
