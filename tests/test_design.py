"""The passive-design task: the centred action (v1), the scheduled NES, v0's mapping, what
the designer is told (v2: the speed; gust preview only when asked)."""

import gymnasium as gym
import numpy as np
import pytest

import nes_env  # noqa: F401  (registers the ids)
from baselines.configs import named_config
from nes_env.envs.design import AirfoilNESDesignEnv
from nes_env.evaluation.rollouts import passive_rollouts
from nes_env.evaluation.suites import load_suite
from training.wrappers import LogCostReward

BEST = named_config("optimized-passive")["nes"]
PLACEMENT = {"nes_mass_ratio": BEST.mass_ratio, "nes_location": BEST.location,
             "nes_stiffness": BEST.k_n2, "nes_damping": BEST.C_y2}


def test_v1_action_zero_is_the_reference_design_exactly():
    env = gym.make("nes_env/AirfoilNESDesign-v1", **PLACEMENT).unwrapped
    assert env.design_from_action(np.zeros(4)) == BEST
    assert env.action_space.shape == (4,)
    # the ends of the action still reach the ends of every range
    lo = env.design_from_action(-np.ones(4))
    hi = env.design_from_action(np.ones(4))
    assert (lo.mass_ratio, hi.mass_ratio) == (0.0, 0.1)
    assert lo.k_n2 == pytest.approx(1e3) and hi.k_n2 == pytest.approx(1e6)
    assert lo.C_y2 == pytest.approx(0.01) and hi.C_y2 == pytest.approx(2.0)
    for nes in (lo, hi, BEST):
        np.testing.assert_allclose(env.design_from_action(env.space.action(nes)).k_n2,
                                   nes.k_n2, rtol=1e-6)


def test_a_design_at_the_reference_scores_the_passive_baseline():
    """A policy that answers 0 flies optimized-passive: the same return per scenario."""
    scenarios, _ = load_suite("test")
    env = gym.make("nes_env/AirfoilNESDesign-v1", **PLACEMENT).unwrapped
    base = passive_rollouts(BEST, scenarios[:6])
    for sc, b in zip(scenarios[:6], base, strict=True):
        env.reset(seed=sc.seed, options=sc.options())
        _, r, *_ = env.step(np.zeros(4, dtype=np.float32))
        assert r == pytest.approx(b.total_reward / 1000 - 2.0 * BEST.mass_ratio, rel=1e-12)


def test_the_scheduled_nes_chooses_stiffness_and_damping_only():
    env = gym.make("nes_env/AirfoilNESDesign-v1", design=("damping", "stiffness"),
                   **PLACEMENT).unwrapped
    assert env.action_space.shape == (2,)
    nes = env.design_from_action(np.array([0.5, -0.5]))
    assert (nes.mass_ratio, nes.location) == (BEST.mass_ratio, BEST.location)
    assert nes.k_n2 > BEST.k_n2 and nes.C_y2 < BEST.C_y2  # order: stiffness, damping


def test_v0_maps_over_the_whole_ranges_and_refuses_ignored_keywords():
    env = gym.make("nes_env/AirfoilNESDesign-v0").unwrapped
    nes = env.design_from_action(np.zeros(4))
    lo, hi = env.location_range
    assert nes.mass_ratio == 0.05 and nes.location == pytest.approx(0.5 * (lo + hi))
    assert nes.k_n2 == pytest.approx(10 ** 4.5) and nes.C_y2 == pytest.approx(1.005)
    with pytest.raises(ValueError, match="nes_stiffness"):
        gym.make("nes_env/AirfoilNESDesign-v0", nes_stiffness=1e5)
    with pytest.raises(ValueError, match="design"):
        AirfoilNESDesignEnv(design=("stiffness", "mass"))
    with pytest.raises(ValueError, match="centered"):
        AirfoilNESDesignEnv(centered="yes")


def test_log_cost_reward_keeps_the_order_and_is_for_one_step_tasks_only():
    env = LogCostReward(gym.make("nes_env/AirfoilNESDesign-v1"))
    rewards = [-2.0, -0.5, -0.1, -0.003, -1e-4, 0.0]
    transformed = [env.reward(r) for r in rewards]
    assert transformed == sorted(transformed) and len(set(transformed)) == len(transformed)
    with pytest.raises(ValueError, match="one-step"):
        LogCostReward(gym.make("nes_env/AirfoilNES-v1"))


def test_v2_observes_the_speed_and_not_the_coming_gust():
    """What a designer without gust preview is told at reset cannot depend on the gust the
    response then meets: only the speed (air data) and the wing's features."""
    env = gym.make("nes_env/AirfoilNESDesign-v2").unwrapped
    assert env.condition_observed == ("speed",) and env.observation_space.shape == (4,)
    scenarios, _ = load_suite("test")
    for sc in scenarios[:6]:
        seen = set()
        for amplitude, length, seed in ((0.5, 1.0, 1), (4.5, 2.5, 2), (-3.0, 1.7, sc.seed)):
            obs, info = env.reset(seed=seed, options={"speed": sc.speed,
                                                      "gust_amplitude": amplitude,
                                                      "gust_length": length})
            assert info["gust_amplitude"] == amplitude  # the gust is flown, not observed
            seen.add(obs.tobytes())
        assert len(seen) == 1
    # and the speed is what it observes
    a, _ = env.reset(seed=0, options={"speed": 17.5})
    b, _ = env.reset(seed=0, options={"speed": 19.0})
    assert a[0] < b[0]


def test_gust_preview_is_v1_bit_for_bit():
    """v2 told the gust (the `preview` variant) is the v1 env: the same observations,
    rewards and info, so v1's numbers stay reproducible under either name."""
    from nes_env.envs.design import GUST_PREVIEW

    v1 = gym.make("nes_env/AirfoilNESDesign-v1", **PLACEMENT).unwrapped
    v2 = gym.make("nes_env/AirfoilNESDesign-v2", condition_observed=list(GUST_PREVIEW),
                  **PLACEMENT).unwrapped
    assert v2.observation_space == v1.observation_space
    rng = np.random.default_rng(5)
    for seed in range(4):
        o1, i1 = v1.reset(seed=seed)
        o2, i2 = v2.reset(seed=seed)
        assert o1.tobytes() == o2.tobytes() and i1 == i2
        action = rng.uniform(-0.5, 0.5, 4).astype(np.float32)
        s1, s2 = v1.step(action), v2.step(action)
        assert s1[1] == s2[1] and s1[4] == s2[4]
    # without preview it sees the same speed and wing entries
    v2s = gym.make("nes_env/AirfoilNESDesign-v2", **PLACEMENT).unwrapped
    np.testing.assert_array_equal(v2s.reset(seed=9)[0], v1.reset(seed=9)[0][[0, 3, 4, 5]])


@pytest.mark.parametrize("value", ["speed", ("gust", "gust"), ("mach",), 3])
def test_condition_observed_is_checked(value):
    with pytest.raises(ValueError, match="condition_observed"):
        AirfoilNESDesignEnv(condition_observed=value)
