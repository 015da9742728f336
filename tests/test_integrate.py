"""Compiled RK4 against DOP853, energy conservation and order, limits, divergence, batches."""

import numpy as np
import pytest

from nes_env.dynamics import energies
from nes_env.integrate import (
    advance_batch,
    gust_samples,
    initial_state,
    rk4_advance,
    rk4_advance_pair,
    simulate,
    simulate_batch,
)
from nes_env.params import NO_NES, DivergenceBounds, NESParams, ParameterError, System, wing_preset


def test_rk4_matches_dop853_on_the_subcritical_wing_with_nes(subcritical_nes):
    y0 = initial_state(theta0=0.02, h0=0.002)
    rk4 = simulate(subcritical_nes, 18.4, y0, 10.0, dt=1e-3)
    ref = simulate(subcritical_nes, 18.4, y0, 10.0, dt=1e-3, integrator="dop853", rtol=1e-10,
                   atol=1e-13)
    assert rk4.t.shape == ref.t.shape == (10001,)
    assert not rk4.diverged and not ref.diverged
    assert np.max(np.abs(rk4.y2)) > 1e-4  # the NES is really excited
    assert np.max(np.abs(rk4.theta - ref.theta)) < 1e-7


def _energy_drift(system, dt):
    traj = simulate(system, 10.0, [0.02, 0.3, 0.03, 0.0, 0.5, 0.0], 10.0, dt=dt)
    E = energies(traj.states, system.pack(10.0)).sum(axis=1)
    return np.max(np.abs(E - E[0])) / E[0]


def test_energy_is_conserved_to_fourth_order_without_losses(conservative):
    drift_1ms = _energy_drift(conservative, 1e-3)
    drift_half = _energy_drift(conservative, 5e-4)
    assert drift_1ms < 1e-5
    assert drift_1ms / drift_half >= 16.0


def test_massless_nes_limit_is_the_two_dof_wing():
    wing = wing_preset("subcritical")
    y0 = [0.0, 0.05, 0.0, 0.0, 0.0, 0.0]
    bare = simulate(System(wing, NO_NES), 17.5, y0, 5.0)
    errors = []
    for mu in (1e-4, 1e-6):
        # Scale the NES spring and damper with its mass: same NES dynamics, vanishing reaction.
        tiny = NESParams(mass_ratio=mu, k_n2=1.5e5 * mu / 0.05, C_y2=0.5 * mu / 0.05)
        traj = simulate(System(wing, tiny), 17.5, y0, 5.0)
        err = np.max(np.abs(traj.theta - bare.theta))
        assert err < 50 * mu * np.max(np.abs(bare.theta))
        errors.append(err)
    assert errors[1] < 0.03 * errors[0]  # the difference vanishes linearly with m2


def test_supercritical_wing_escapes_and_stops_cleanly():
    """k_θ1 = 90 makes the pitch restoring moment change sign at θ = −0.076 rad."""
    system = System(wing_preset("supercritical"), NESParams())
    for integrator in ("rk4", "dop853"):
        traj = simulate(system, 18.0, initial_state(theta0=-0.2), 5.0, integrator=integrator)
        assert traj.diverged and traj.t_end < 5.0
        assert np.all(np.isfinite(traj.states))
        assert np.all(np.abs(traj.states) <= DivergenceBounds().as_array())
    # tight bounds trip earlier
    early = simulate(system, 18.0, initial_state(theta0=-0.2), 5.0,
                     bounds=DivergenceBounds(theta=1.0))
    assert early.diverged and early.t_end < traj.t_end and np.max(np.abs(early.theta)) <= 1.0


def test_non_finite_state_is_flagged_not_returned():
    # absurd bounds so only non-finite values can stop it: a huge gust blows the state up
    system = System(wing_preset("supercritical"), NO_NES)
    inf = DivergenceBounds(h=1e308, theta=1e308, y2=1e308, h_dot=1e308, theta_dot=1e308,
                           y2_dot=1e308)
    traj = simulate(system, 20.0, initial_state(theta0=-0.5), 30.0, bounds=inf)
    assert traj.diverged
    assert np.all(np.isfinite(traj.states))


def test_batch_kernel_reproduces_single_trajectories(subcritical_nes):
    speeds = [12.0, 18.0, 18.4, 20.0]
    systems = [subcritical_nes,
               subcritical_nes.replace(nes=NESParams(mass_ratio=0.03, location=0.3)),
               subcritical_nes.replace(nes=NO_NES), System(wing_preset("supercritical"))]
    P = np.array([s.pack(u) for s, u in zip(systems, speeds, strict=True)])
    Y0 = np.array([[0.0, 0.05, 0.0, 0.0, 0.0, 0.0], [0.01, 0.0, 0.0, 0.0, 0.0, 0.0],
                   [0.0, 0.1, 0.0, 0.0, 0.0, 0.0], [0.0, -0.3, 0.0, 0.0, 0.0, 0.0]])
    batch = simulate_batch(P, Y0, 3.0, record_every=10)
    assert batch.records.shape == (4, 301, 6)
    assert list(batch.diverged) == [False, False, False, True]
    assert np.all(np.isfinite(batch.records))
    for i, (s, u) in enumerate(zip(systems, speeds, strict=True)):
        single = simulate(s, u, Y0[i], 3.0, record_every=10)
        n = len(single.t)
        np.testing.assert_array_equal(batch.records[i, :n], single.states)
        np.testing.assert_array_equal(batch.states[i], single.states[-1])
        if single.diverged:  # rows after divergence hold the last valid state
            assert np.all(batch.records[i, n:] == single.states[-1])


def test_advance_batch_in_place_matches_one_long_run(subcritical_nes):
    p = subcritical_nes.pack(18.4)
    Y = np.array([[0.0, 0.05, 0.0, 0.0, 0.0, 0.0]] * 3)
    active = np.ones(3, dtype=bool)
    for _ in range(50):
        advance_batch(Y, p, 1e-3, 10, active=active)
    single = simulate(subcritical_nes, 18.4, Y[0] * 0 + [0.0, 0.05, 0, 0, 0, 0], 0.5)
    np.testing.assert_array_equal(Y[1], single.states[-1])
    assert active.all()


def test_two_trajectories_side_by_side_are_two_trajectories_alone(subcritical_nes):
    """rk4_advance_pair (the steps of two trajectories interleaved) gives each exactly what
    rk4_advance gives it alone: its steps, status, state and ledger, whether it stops
    first, second or not at all, in calm air or gusts, with or without a ledger; and so
    does the batch kernel that pairs its rows (odd rows, rows switched off among them)."""
    rng = np.random.default_rng(7)
    systems = [subcritical_nes.pack(18.4), System(wing_preset("supercritical")).pack(19.5),
               subcritical_nes.replace(nes=NO_NES).pack(17.0)]
    no_record = np.empty((0, 6))
    scale = np.array([0.02, 0.2, 0.02, 0.1, 1.0, 0.1])
    outcomes = set()
    for _ in range(150):
        n = int(rng.integers(0, 300))
        rows = []
        for _ in range(2):
            rows.append((rng.normal(0.0, scale), systems[rng.integers(3)],
                         rng.normal(0.0, 2.0, 2 * n + 1) if rng.random() < 0.5 else np.empty(0),
                         DivergenceBounds().as_array() * rng.uniform(0.05, 1.0),
                         rng.normal(size=3) if rng.random() < 0.7 else np.empty(0)))
        alone = []
        for y, p, gust, bounds, ledger in rows:
            y, ledger = y.copy(), ledger.copy()
            alone.append((*rk4_advance(y, p, 1e-3, n, gust, bounds, no_record, 0, ledger),
                          y, ledger))
        (y, p, gy, by, ly), (z, q, gz, bz, lz) = [(r[0].copy(), r[1], r[2], r[3], r[4].copy())
                                                  for r in rows]
        done_y, st_y, done_z, st_z = rk4_advance_pair(y, p, gy, by, ly, z, q, gz, bz, lz,
                                                      1e-3, n)
        for mine, (done, status, state, ledger) in zip(
                ((done_y, st_y, y, ly), (done_z, st_z, z, lz)), alone, strict=True):
            assert mine[:2] == (done, status)
            np.testing.assert_array_equal(mine[2], state)
            np.testing.assert_array_equal(mine[3], ledger)
        outcomes.add((st_y != 0, st_z != 0, done_y < done_z))
    assert {(True, False, True), (False, True, False), (False, False, False)} <= outcomes

    P = np.array([systems[k % 3] for k in range(7)])
    Y0 = rng.normal(0.0, scale, (7, 6))
    gust = rng.normal(0.0, 1.0, (7, 2 * 400 + 1))
    active = np.array([True, True, False, True, True, True, True])
    paired = advance_batch(Y0.copy(), P, 1e-3, 400, gust=gust, active=active.copy())
    assert paired.diverged.any() and not paired.diverged.all()
    for i in range(7):
        y = Y0[i].copy()
        if active[i]:
            done, status = rk4_advance(y, P[i], 1e-3, 400, gust[i],
                                       DivergenceBounds().as_array(), no_record, 0,
                                       np.empty(0))
            assert (paired.steps[i], paired.status[i]) == (done, status)
        np.testing.assert_array_equal(paired.states[i], y)


def test_gust_is_integrated_to_fourth_order(subcritical_nes):
    def gust(t):  # 1-cosine gust of 2 m/s over 0.2 s
        return np.where(t < 0.2, 1.0 - np.cos(2 * np.pi * t / 0.2), 0.0)

    rk4 = simulate(subcritical_nes, 15.0, np.zeros(6), 1.0, gust=gust)
    ref = simulate(subcritical_nes, 15.0, np.zeros(6), 1.0, gust=gust, integrator="dop853")
    assert np.max(np.abs(rk4.h)) > 1e-3  # the gust moves the wing
    assert rk4.h[50] < 0.0  # upward gust: lift pulls the wing up (h positive down)
    assert np.max(np.abs(rk4.theta - ref.theta)) < 1e-8
    w = gust_samples(gust, 10, 1e-3)
    assert w.shape == (21,) and w[1] == pytest.approx(gust(np.array([5e-4]))[0])
    P = np.array([subcritical_nes.pack(15.0)])
    batch = simulate_batch(P, np.zeros((1, 6)), 1.0, gust=gust_samples(gust, 1000, 1e-3)[None])
    np.testing.assert_array_equal(batch.states[0], rk4.states[-1])


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"duration": -1.0}, "duration"), ({"dt": 0.0}, "dt"), ({"integrator": "euler"}, "integrator"),
     ({"speed": 0.0}, "speed"), ({"y0": [0, np.nan, 0, 0, 0, 0]}, "y0"),
     ({"y0": [0, 20.0, 0, 0, 0, 0]}, "y0"), ({"record_every": 0}, "record_every")],
)
def test_bad_simulation_arguments(subcritical_nes, kwargs, name):
    args = {"speed": 15.0, "y0": np.zeros(6), "duration": 1.0, **kwargs}
    with pytest.raises(ParameterError, match=name):
        simulate(subcritical_nes, args.pop("speed"), args.pop("y0"), args.pop("duration"), **args)


def test_advance_is_the_same_kernel(subcritical_nes):
    from nes_env.integrate import advance

    p = subcritical_nes.pack(18.4)
    y = np.array([0.0, 0.05, 0.0, 0.0, 0.0, 0.0])
    for _ in range(30):
        assert advance(y, p, 1e-3, 10) == (10, False)
    np.testing.assert_array_equal(y, simulate(subcritical_nes, 18.4, [0, 0.05, 0, 0, 0, 0],
                                              0.3).states[-1])


def test_a_kernel_is_inlined_by_llvm_only_where_it_says_so():
    """``kernel(inline=True)`` is LLVM's alwaysinline (numba's forceinline), typed once; a
    plain kernel is compiled as a function of its own even when first compiled for an
    inlined caller: numba lets a kernel that leaves the flag unset inherit it from there.
    (Kernels loaded from numba's cache keep their callees out of ``overloads``.)"""
    import sys

    import gymnasium as gym
    from numba.core.registry import CPUDispatcher

    from nes_env.evaluation.evaluate import passive_rollouts
    from nes_env.evaluation.suites import load_suite

    env = gym.make("nes_env/AirfoilNES-v1")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    passive_rollouts(NESParams(), load_suite("test")[0][:2])
    kernels = compiled = 0
    for module_name, module in list(sys.modules.items()):
        if not module_name.startswith("nes_env."):
            continue
        for name, f in vars(module).items():
            if not isinstance(f, CPUDispatcher) or f.__module__ != module_name:
                continue
            assert "forceinline" in f.targetoptions, name
            kernels += 1
            assert f.targetoptions.get("inline", "never") == "never", name
            for result in f.overloads.values():
                assert result.fndesc.inline == f.targetoptions["forceinline"], name
                compiled += 1
    assert kernels > 60 and compiled > 0
