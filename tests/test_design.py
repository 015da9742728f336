"""The passive-design task: the centred action (v1), the scheduled NES, v0's mapping."""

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
