"""``python -m baselines evaluate | compare | search``: a thin caller of ``nes-env``'s
evaluation commands (:mod:`nes_env.cli.evaluation`)."""

import sys

from nes_env.cli.evaluation import main

if __name__ == "__main__":
    sys.exit(main(prog="python -m baselines"))
