"""The equations of motion: linearisation, energies, NES power, model variants."""

import numpy as np
import pytest
from conftest import jacobian

from nes_env.analysis.flutter import state_matrix
from nes_env.dynamics import accelerations, aero_load, derivative, energies, nes_power
from nes_env.integrate import simulate
from nes_env.params import NO_NES, NESParams, System, wing_preset


def rhs(system, speed, w_gust=0.0):
    p = system.pack(speed)

    def f(y):
        out = np.empty(6)
        derivative(y, p, w_gust, out)
        return out

    return f


@pytest.mark.parametrize("nes", [NESParams(), NESParams(mass_ratio=0.03, location=0.3, k_n0=40.0)])
@pytest.mark.parametrize("speed", [5.0, 18.16, 25.0])
def test_state_matrix_is_the_jacobian_of_the_equations_of_motion(nes, speed):
    system = System(wing_preset("subcritical", cs=0.7), nes)
    J = jacobian(rhs(system, speed), np.zeros(6))
    # atol covers the O(eps²) central-difference error of the stiff cubic NES spring
    np.testing.assert_allclose(state_matrix(system, speed), J, rtol=1e-7, atol=1e-5)


def test_state_matrix_without_nes_is_the_wing_block():
    system = System(wing_preset("table1"), NO_NES)
    J = jacobian(rhs(system, 12.0), np.zeros(6))
    idx = [0, 1, 3, 4]
    np.testing.assert_allclose(state_matrix(system, 12.0), J[np.ix_(idx, idx)], atol=1e-6)


def test_mass_matrix_form_is_satisfied(subcritical_nes):
    """The reduced 2x2 solve reproduces M(θ) q̈ = f of the Lagrangian (docs/model.md)."""
    s = subcritical_nes
    p = s.pack(17.0)
    y = np.array([0.01, 0.4, -0.02, 0.3, -2.0, 0.5])
    acc = np.array(accelerations(*y, p, 0.0))
    w, m2, d = s.wing, s.m2, s.d
    c, sn = np.cos(y[1]), np.sin(y[1])
    S = w.m1 * w.e + m2 * d
    M = np.array([[w.m1 + m2, S * c, m2], [S * c, w.I_e + m2 * d * d, m2 * d * c],
                  [m2, m2 * d * c, m2]])
    alpha = y[1] + y[3] / 17.0 + (0.5 - w.a) * w.b * y[4] / 17.0
    L = w.rho * 17.0**2 * w.b * w.cl_alpha * (alpha - w.cs * alpha**3)
    f = np.array([
        -L + S * y[4] ** 2 * sn - w.k_h0 * y[0] - w.C_h * y[3],
        (0.5 + w.a) * w.b * L - (w.k_theta0 + w.k_theta1 * y[1] + w.k_theta2 * y[1] ** 2) * y[1]
        - w.C_theta * y[4],
        m2 * d * y[4] ** 2 * sn - s.nes.k_n2 * y[2] ** 3 - s.nes.C_y2 * y[5],
    ])
    np.testing.assert_allclose(M @ acc, f, rtol=1e-12, atol=1e-12)


def test_upward_gust_raises_lift_and_pushes_the_wing_up(subcritical_nes):
    p = subcritical_nes.pack(15.0)
    assert accelerations(0, 0, 0, 0, 0, 0, p, 0.0) == (0.0, 0.0, 0.0)
    lift, moment = aero_load(0.0, 0.0, 0.0, p, 1.0)
    assert lift == pytest.approx(1.225 * 15.0**2 * 0.135 * 2 * np.pi / 15.0)  # α_eff = w_g/U
    assert moment == pytest.approx((0.5 - 0.6847) * 0.135 * lift)
    assert accelerations(0, 0, 0, 0, 0, 0, p, 1.0)[0] < 0.0  # h positive down: lifted up
    # a downward plunge rate raises α_eff exactly as an upward gust of the same speed
    assert aero_load(0.0, 1.0, 0.0, p, 0.0) == (lift, moment)


def test_small_angle_and_exact_agree_for_small_motions(subcritical_nes):
    y0 = [0.0, 1e-3, 0.0, 0.0, 0.0, 0.0]
    exact = simulate(subcritical_nes, 17.0, y0, 3.0)
    small = simulate(subcritical_nes.replace(model="small-angle"), 17.0, y0, 3.0)
    scale = np.max(np.abs(exact.theta))
    assert np.max(np.abs(exact.theta - small.theta)) < 1e-5 * scale
    big = [0.0, 0.5, 0.0, 0.0, 0.0, 0.0]
    diff = simulate(subcritical_nes, 17.0, big, 1.0).theta - simulate(
        subcritical_nes.replace(model="small-angle"), 17.0, big, 1.0).theta
    assert np.max(np.abs(diff)) > 1e-3  # the models do differ at large angles


def test_power_into_nes_is_the_rate_of_nes_energy_plus_dissipation(subcritical_nes):
    """P_in = dE_nes/dt + C_y2 ẏ2², and in the conservative limit dE_wing/dt = −P_in."""
    s = subcritical_nes
    traj = simulate(s, 18.0, [0.0, 0.2, 0.01, 0.0, 0.0, 0.0], 0.5, dt=1e-4)
    p = s.pack(18.0)
    E = energies(traj.states, p)
    P = nes_power(traj.states, p)
    dE_nes = np.gradient(E[:, 1], traj.t, edge_order=2)
    expected = dE_nes + s.nes.C_y2 * traj.states[:, 5] ** 2
    np.testing.assert_allclose(P[2:-2], expected[2:-2], atol=1e-3 * np.max(np.abs(P)))


def test_energy_exchange_balances_without_losses(conservative):
    traj = simulate(conservative, 10.0, [0.02, 0.3, 0.03, 0.0, 0.5, 0.0], 0.5, dt=1e-4)
    p = conservative.pack(10.0)
    E = energies(traj.states, p)
    P = nes_power(traj.states, p)
    dE_wing = np.gradient(E[:, 0], traj.t, edge_order=2)
    np.testing.assert_allclose(dE_wing[2:-2], -P[2:-2], atol=1e-3 * np.max(np.abs(P)))
    assert np.max(np.abs(P)) > 1e-3  # energy really flows


def test_no_nes_has_zero_nes_energy_and_power():
    s = System(wing_preset("table1"), NO_NES)
    traj = simulate(s, 12.0, [0.01, 0.05, 0.3, 0.0, 0.0, 0.2], 0.2)
    assert np.all(traj.y2 == 0.0)  # the NES state is cleared, not integrated
    p = s.pack(12.0)
    assert np.all(energies(traj.states, p)[:, 1] == 0.0)
    assert np.all(nes_power(traj.states, p) == 0.0)
