"""nes-env: a pitch–plunge airfoil with a nonlinear energy sink (Bichiou, Hajj & Nayfeh 2016)."""

from . import portable  # noqa: F401  (matrix kernels of an AVX2 machine: before numpy loads)

# isort: split
from . import kernel_cache

kernel_cache.configure()  # before any kernel is defined: a cache that follows every edit

from . import threads  # noqa: F401  (sleeping, not spinning, OpenMP threads: first)
from .envs import ENV_IDS, register_envs
from .params import (
    NES_TABLE2,
    NO_NES,
    DivergenceBounds,
    NESParams,
    System,
    WingParams,
    wing_preset,
)
from .threads import get_num_threads, set_num_threads

__version__ = "0.3.0"  # the one place the version is written

register_envs()

__all__ = ["ENV_IDS", "NES_TABLE2", "NO_NES", "DivergenceBounds", "NESParams", "System",
           "WingParams", "__version__", "get_num_threads", "register_envs", "set_num_threads",
           "wing_preset"]
