"""Train an RL agent that tunes the NES (stable-baselines3) and compare it with the passive
baselines on the seeded test suite: a thin caller of ``nes-env train``
(:mod:`nes_env.cli.train`). ``python train.py --help`` lists the options."""

import sys

from nes_env.cli.train import main

if __name__ == "__main__":
    sys.exit(main())
