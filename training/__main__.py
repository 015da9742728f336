"""``python -m training``: the same command as ``python train.py``."""

import sys

from nes_env.cli.train import main

sys.exit(main(prog="python -m training"))
