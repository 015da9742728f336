"""Train an RL agent that tunes the NES (stable-baselines3) and compare it with the passive
baselines on the seeded test suite. ``python train.py --help`` lists the options."""

import sys

from training.run import main

if __name__ == "__main__":
    sys.exit(main())
