"""Discrete gusts and continuous turbulence: formulas, spectra, the linear response, envs."""

import itertools

import gymnasium as gym
import numpy as np
import pytest
from scipy import signal
from scipy.linalg import solve_continuous_lyapunov

import nes_env  # noqa: F401
from nes_env.analysis.flutter import state_matrix
from nes_env.dynamics import derivative
from nes_env.gusts import (
    DrydenTurbulence,
    GustSchedule,
    OneMinusCosineGust,
    VonKarmanTurbulence,
)
from nes_env.integrate import simulate_batch
from nes_env.params import NO_NES, ParameterError, System, wing_preset
from nes_env.tasks.disturbance import Disturbance, response_gust


def test_one_minus_cosine_formula_and_peak():
    g = OneMinusCosineGust(amplitude=3.0, length=2.0, speed=16.0, start=0.5)
    t = np.linspace(0.0, 1.5, 3001)
    s = 16.0 * (t - 0.5)
    expected = np.where((s >= 0) & (s <= 4.0), 1.5 * (1 - np.cos(np.pi * s / 2.0)), 0.0)
    np.testing.assert_array_equal(g(t), expected)
    assert g(np.array([0.5 + 2.0 / 16.0]))[0] == pytest.approx(3.0, abs=1e-15)  # peak U_ds at s = H
    assert g.duration == pytest.approx(0.25)
    assert np.max(g(t)) == pytest.approx(3.0, rel=1e-6)
    both = GustSchedule([(0.5, 3.0, 2.0), (1.0, -1.0, 1.0)], 16.0)
    np.testing.assert_allclose(both(t), g(t) + OneMinusCosineGust(-1.0, 1.0, 16.0, 1.0)(t))
    with pytest.raises(ParameterError, match="gust_length"):
        OneMinusCosineGust(1.0, 0.0, 16.0)


@pytest.mark.parametrize("model", [DrydenTurbulence, VonKarmanTurbulence])
def test_turbulence_variance(model):
    turb = model(intensity=1.3, scale=10.0, speed=18.0)
    assert turb.variance() == pytest.approx(1.3**2, rel=0.01)  # the filter's exact variance
    w = turb.stream(0.02, np.random.default_rng(1)).next(500_000)  # 10 000 s
    assert np.var(w) == pytest.approx(1.3**2, rel=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("model", [DrydenTurbulence, VonKarmanTurbulence])
def test_turbulence_spectrum_matches_the_analytic_psd(model):
    turb = model(intensity=1.0, scale=10.0, speed=18.0)
    # Two sampling rates, each far above its band (aliasing < 1 %), with ~250 Welch segments
    # each: 0.1-2 Hz from 80 000 s at 50 Hz, 2-20 Hz from 4 000 s at 500 Hz.
    for fs, (f_lo, f_hi), n, seed in ((50.0, (0.1, 2.0), 4_000_000, 2),
                                      (500.0, (2.0, 20.0), 2_000_000, 3)):
        w = turb.stream(1.0 / fs, np.random.default_rng(seed)).next(n)
        f, pxx = signal.welch(w, fs=fs, nperseg=2**14)
        analytic = 2 * np.pi * turb.psd(2 * np.pi * f)  # one-sided, per Hz
        edges = np.geomspace(f_lo, f_hi, 11)
        for lo, hi in itertools.pairwise(edges):
            band = (f >= lo) & (f < hi)
            ratio = pxx[band].mean() / analytic[band].mean()
            assert abs(ratio - 1) < 0.10, (lo, hi, ratio)


def test_von_karman_fit_follows_the_exact_spectrum():
    turb = VonKarmanTurbulence(1.0, 100.0, 20.0)
    omega = np.geomspace(1e-3, 1e4, 500) * 20.0 / 100.0
    np.testing.assert_allclose(turb.filter_psd(omega), turb.psd(omega), rtol=0.036)


def test_turbulence_is_deterministic_given_the_seed():
    t = DrydenTurbulence(1.0, 20.0, 18.0)
    a = t.stream(1e-3, np.random.default_rng(5)).next(1000)
    s = t.stream(1e-3, np.random.default_rng(5))
    b = np.concatenate([s.next(300), s.next(700)])  # chunking does not change the numbers
    np.testing.assert_array_equal(a, b)

@pytest.mark.slow
def test_linear_response_rms_matches_the_lyapunov_prediction():
    """Table 1 wing at 15 m/s (below U_f) in light Dryden turbulence: simulated RMS of h, θ
    vs the covariance of the linear state-space model driven by the shaping filter."""
    system = System(wing_preset("table1"), NO_NES)
    U, dt = 15.0, 2e-3
    turb = DrydenTurbulence(intensity=0.2, scale=10.0, speed=U)
    # gust input vector of the first-order model: dY/dt = B Y + E w_g (exactly linear at c_s = 0)
    p = system.pack(U)
    out1, out0 = np.empty(6), np.empty(6)
    derivative(np.zeros(6), p, 1.0, out1)
    derivative(np.zeros(6), p, 0.0, out0)
    E = (out1 - out0)[[0, 1, 3, 4]]
    Bw = state_matrix(system, U)
    Af, bf, cf = turb.state_space()
    n, m = Bw.shape[0], Af.shape[0]
    A = np.block([[Bw, np.outer(E, cf)], [np.zeros((m, n)), Af]])
    G = np.concatenate([np.zeros(n), bf])
    P = solve_continuous_lyapunov(A, -np.outer(G, G))
    rms_pred = np.sqrt(np.diag(P)[:2])  # h, θ
    runs, duration, settle = 8, 520.0, 20.0
    n_steps = round(duration / dt)
    gust = np.array([turb.stream(dt / 2, np.random.default_rng(100 + k)).next(2 * n_steps + 1)
                     for k in range(runs)])
    res = simulate_batch(np.tile(p, (runs, 1)), np.zeros(6), duration, dt=dt, gust=gust,
                         record_every=5)
    tail = res.records[:, round(settle / (5 * dt)):, :]
    rms_sim = np.sqrt(np.mean(tail[:, :, [0, 1]] ** 2, axis=(0, 1)))
    assert not res.diverged.any()
    np.testing.assert_allclose(rms_sim, rms_pred, rtol=0.05)


def test_env_turbulence_and_scheduled_gusts():
    env = gym.make("nes_env/AirfoilNES-v1", turbulence="von_karman", turbulence_intensity=1.0,
                   gust_schedule=[(0.5, 2.0, 1.5)], observe_gust=True, speed_range=(15.0, 15.5))
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs) and obs.shape == (11,)
    w = [info["gust_velocity"]]
    nominal_nes = np.zeros(2, dtype=np.float32)  # random actions may hit the NES stroke limit
    for _ in range(200):
        obs, _, term, _, info = env.step(nominal_nes)
        assert not term
        w.append(info["gust_velocity"])
        assert env.observation_space.contains(obs)
        assert obs[6] == pytest.approx(np.clip(info["gust_velocity"] / info["speed"], -1, 1),
                                       rel=1e-5)
    w = np.array(w)
    assert 0.05 < np.std(w) < 4.0
    calm = gym.make("nes_env/AirfoilNES-v1", gust_schedule=[(0.5, 2.0, 1.5)])
    _, info = calm.reset(seed=3)
    ws = []
    for _ in range(100):
        ws.append(calm.step(np.zeros(2, dtype=np.float32))[4]["gust_velocity"])
    assert max(ws) == pytest.approx(2.0, abs=0.02)  # the scheduled gust's peak
    assert ws[40] == 0.0 and ws[99] == 0.0  # before and after it


def test_vector_env_with_turbulence_reproduces_single_envs():
    from test_vector import compare_with_single_envs

    compare_with_single_envs(3, 150, seed=9, turbulence="dryden", turbulence_intensity=1.5,
                             gust_schedule=[(0.3, 1.0, 2.0)], observe_gust=True,
                             max_episode_steps=60)


def test_response_gust_equals_the_env_samples():
    env = gym.make("nes_env/AirfoilNES-v1", turbulence="dryden").unwrapped
    cfg = env.config
    d = Disturbance(cfg, 18.0, np.random.default_rng(4))
    full = response_gust(cfg, 18.0, np.random.default_rng(4), 25)  # across chunks of steps
    assert full.shape == (2 * cfg.substeps * 25 + 1,)
    for k in range(25):
        np.testing.assert_array_equal(full[2 * cfg.substeps * k:2 * cfg.substeps * (k + 1) + 1],
                                      d.samples(k))


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"turbulence": "kolmogorov"}, "turbulence"), ({"turbulence_intensity": -1.0},
                                                    "turbulence_intensity"),
    ({"turbulence_scale": 0.0}, "turbulence_scale"), ({"gust_schedule": [(1.0, 2.0)]},
                                                       "gust_schedule"),
    ({"gust_schedule": [(-1.0, 2.0, 1.0)]}, "gust_schedule")])
def test_bad_disturbance_arguments(kwargs, name):
    from nes_env.envs.airfoil_nes import AirfoilNESEnv

    with pytest.raises(ValueError, match=name):
        AirfoilNESEnv(**kwargs)
