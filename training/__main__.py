"""``python -m training``: the same command as ``python train.py``."""

import sys

from .run import main

sys.exit(main())
