import os

import nes_env  # noqa: F401  (first, as every command imports it: nes_env.portable)

# isort: split
import numpy as np
import pytest

from nes_env.params import NESParams, System, wing_preset


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_auto_num_workers(config) -> int:
    """``-n auto``: one worker per core, at most 4 (each holds compiled kernels and torch;
    the slowest test file, training, bounds the time beyond that)."""
    return max(1, min(4, os.cpu_count() or 1))


@pytest.fixture
def subcritical_nes() -> System:
    """The paper's Sect. 5.3 wing with the Table 2 NES at d = −0.3 b."""
    return System(wing_preset("subcritical"), NESParams())


@pytest.fixture
def conservative() -> System:
    """Damping and aerodynamics switched off, every nonlinearity kept."""
    wing = wing_preset("subcritical", C_h=0.0, C_theta=0.0, rho=0.0, k_h1=40.0, k_h2=1e4)
    return System(wing, NESParams(C_y2=0.0, k_n0=50.0, location=0.8))


def jacobian(f, x, eps=1e-6):
    """Central-difference Jacobian of f at x."""
    cols = []
    for k in range(len(x)):
        dx = np.zeros_like(x)
        dx[k] = eps
        cols.append((f(x + dx) - f(x - dx)) / (2 * eps))
    return np.array(cols).T
