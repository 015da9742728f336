"""Linear flutter analysis against the paper (Sect. 3, Figs. 3–4)."""

import numpy as np
import pytest

from nes_env.analysis.flutter import (
    eigenvalue_sweep,
    flutter_speed,
    flutter_speed_vs_location,
    state_matrix,
)
from nes_env.params import NO_NES, NESParams, System, wing_preset


def test_table1_wing_flutters_at_18_16():
    r = flutter_speed(System(wing_preset("table1"), NO_NES))
    assert r.speed == pytest.approx(18.16, abs=0.005)
    assert r.frequency == pytest.approx(18.66, abs=0.01)
    # refined to 1e-6 m/s: the critical eigenvalue sits on the imaginary axis
    below = np.linalg.eigvals(state_matrix(System(wing_preset("table1"), NO_NES), r.speed - 1e-6))
    above = np.linalg.eigvals(state_matrix(System(wing_preset("table1"), NO_NES), r.speed + 1e-6))
    assert below.real.max() < 0.0 < above.real.max()


def test_nonlinear_presets_share_the_linear_flutter_speed():
    speeds = {w: flutter_speed(System(wing_preset(w), NO_NES)).speed
              for w in ("table1", "subcritical", "supercritical")}
    assert max(speeds.values()) - min(speeds.values()) < 1e-9


def test_nes_zero_eigenvalue_is_not_a_flutter_crossing():
    s = System(wing_preset("table1"), NESParams(C_y2=0.5))
    lam = np.linalg.eigvals(state_matrix(s, 10.0))
    assert np.min(np.abs(lam)) < 1e-9  # the free NES mode (k_n0 = 0)
    assert flutter_speed(s).speed == pytest.approx(18.16, abs=0.3)


def test_flutter_trend_with_nes_location_follows_fig4():
    """d < 0 delays flutter, d > 0 advances it, by well under 1 %; more so for larger C_y2."""
    base = flutter_speed(System(wing_preset("table1"), NO_NES)).speed
    u = flutter_speed_vs_location(System(wing_preset("table1"), NESParams(C_y2=1.0)),
                                  np.array([-0.3, 0.3]), np.array([0.03, 0.05]))
    assert np.all(u[:, 0] > base) and np.all(u[:, 1] < base)
    assert np.all(np.abs(u / base - 1) < 0.02)
    assert u[1, 0] > u[0, 0] and u[1, 1] < u[0, 1]  # heavier NES: larger effect
    small = flutter_speed_vs_location(System(wing_preset("table1"), NESParams(C_y2=0.01)),
                                      np.array([-0.3, 0.3]), np.array([0.05]))
    assert np.all(np.abs(small - base) < np.abs(u[1] - base))


def test_tuned_linear_absorber_gives_an_extra_oscillatory_mode():
    s = System(wing_preset("table1"), NESParams(k_n2=0.0, k_n0=0.1 * 18.66**2, C_y2=0.1))
    lam = np.linalg.eigvals(state_matrix(s, 5.0))
    assert np.sum(lam.imag > 1e-6) == 3


def test_eigenvalue_sweep_tracks_modes_continuously():
    s = System(wing_preset("table1"), NO_NES)
    speeds = np.linspace(1.0, 30.0, 300)
    lam = eigenvalue_sweep(s, speeds)
    assert lam.shape == (300, 4)
    jumps = np.abs(np.diff(lam, axis=0)).max()
    assert jumps < 2.0  # no mode hops between neighbouring speeds
    assert np.any(lam[-1].real > 0) and np.all(lam[0].real < 0)


def test_results_draw_themselves_without_pyplot(tmp_path):
    """Computation returns a result that plots itself (a bare Figure: no backend chosen, no
    figure left in pyplot) and saves itself atomically."""
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    from nes_env.analysis.figures import BifurcationDiagram, eigenvalue_loci, flutter_map
    from nes_env.params import NES_TABLE2, NO_NES, System, wing_preset

    before = plt.get_fignums()
    loci = eigenvalue_loci(System(wing_preset("table1"), NO_NES), n=31)
    assert abs(loci.flutter.speed - 18.161796) < 1e-5 and loci.eigenvalues.shape[0] == 31
    fig = loci.plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    fmap = flutter_map(System(wing_preset("table1"), NES_TABLE2), n_locations=3,
                       mass_ratios=(0.05,), dampings=(1.0,))
    assert fmap.speeds.shape == (1, 1, 3) and len(fmap.plot().axes) == 1
    assert BifurcationDiagram([], with_nes=True).plot().axes[2].get_ylabel() == "RMS y2 [m]"
    path = loci.save(tmp_path / "fig3.png")
    assert path.read_bytes()[:4] == b"\x89PNG"
    assert plt.get_fignums() == before
