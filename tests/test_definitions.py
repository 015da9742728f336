"""The definitions the results rest on, each checked against a known answer: the structural
limits one by one, the evaluation's outcome classes, windows and paired statistics, the
seeding of every draw, the training configuration's resolution, and the command line's
failure path. Each test here fails on a plausible one-line bug in what it checks."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats

import nes_env  # noqa: F401
from nes_env.envs.vector import AirfoilNESVectorEnv
from nes_env.evaluation.evaluate import Evaluation
from nes_env.evaluation.metrics import (
    LCO_THRESHOLD,
    EpisodeResult,
    aggregate,
    episode_metrics,
    paired_difference,
)
from nes_env.integrate import final_window

# -- the structural limits, one by one --------------------------------------------------------
LIMITS = {  # the limit under test tight, the others out of reach
    "h": (0, "plunge_limit", dict(plunge_limit=0.004, pitch_limit=5.0, nes_stroke=1.5)),
    "theta": (1, "pitch_limit", dict(pitch_limit=0.05, plunge_limit=1.5, nes_stroke=1.5)),
    "y2": (2, "nes_stroke", dict(nes_stroke=0.01, pitch_limit=5.0, plunge_limit=1.5)),
}


@pytest.mark.parametrize("coordinate", sorted(LIMITS))
def test_each_structural_limit_ends_the_episode(coordinate):
    """Past its limit the episode terminates with terminated_by = structural_limit, the last
    valid state reported (within the limit, close to it), the observation inside its space,
    and the rest of the horizon charged at the failure cost."""
    index, name, kw = LIMITS[coordinate]
    env = gym.make("nes_env/AirfoilNES-v1", **kw)
    obs, _ = env.reset(seed=0, options={"speed": 19.5, "gust_amplitude": 1.0})
    for _ in range(1000):
        obs, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        if terminated or truncated:
            break
    assert terminated and not truncated, f"{coordinate} never reached {name}"
    k = round(info["time"] / 0.01)  # the step it ended at
    assert info["terminated_by"] == "structural_limit"
    state, limit = env.unwrapped.state, kw[name]
    assert np.all(np.isfinite(state)) and 0.5 * limit <= abs(state[index]) <= limit
    assert env.observation_space.contains(obs)
    assert info["reward_terminal"] == pytest.approx(-2.0 * (1000 - k))
    with pytest.raises(RuntimeError):
        env.step(np.zeros(2, np.float32))


def test_the_vector_env_ends_on_the_same_limits():
    for coordinate, (_, _, kw) in LIMITS.items():
        venv = AirfoilNESVectorEnv(num_envs=1, **kw)
        venv.reset(seed=0, options={"speed": 19.5, "gust_amplitude": 1.0})
        for _ in range(1000):
            _, _, term, _, info = venv.step(np.zeros((1, 2)))
            if term[0]:
                break
        assert term[0], coordinate
        assert info["final_info"]["terminated_by"][0] == "structural_limit"


# -- the evaluation's definitions on hand-made rollouts ---------------------------------------
@pytest.fixture(scope="module")
def template():
    """A real rollout whose states the tests replace."""
    from baselines import passive_config
    from nes_env.evaluation.rollouts import passive_rollouts
    from nes_env.evaluation.suites import load_suite

    scenarios, _ = load_suite("test")
    return passive_rollouts(passive_config("optimized-passive"), scenarios[:1])[0]


def _with_theta(template, theta: np.ndarray, status: int = 0):
    states = np.zeros((len(theta), 6))
    states[:, 1] = theta
    infos = np.zeros((len(theta), template.infos.shape[1]))
    return replace(template, states=states, infos=infos, status=status,
                   rewards=np.zeros(len(theta) - 1), total_reward=0.0)


def test_rms_and_peak_are_over_the_final_quarter(template):
    """0.5 rad for three quarters, then 0.1 sin: RMS 0.1/√2, peak 0.1 (the first three
    quarters do not count)."""
    n = 4000
    t = np.arange(n)
    theta = np.where(t < 3 * n // 4, 0.5, 0.1 * np.sin(2 * np.pi * t / 100))
    m = episode_metrics(_with_theta(template, theta)).metrics
    assert m["rms_theta"] == pytest.approx(0.1 / math.sqrt(2), rel=1e-6)
    assert m["peak_theta"] == pytest.approx(0.1, rel=1e-6)
    assert len(final_window(np.arange(100))) == 25
    np.testing.assert_array_equal(final_window(np.arange(8)), [6, 7])
    assert len(final_window(np.arange(1))) == 1


@pytest.mark.parametrize(("theta", "status", "outcome"), [
    (0.1 * np.sin(np.arange(4000) / 5), 0, "lco"),                          # sustained, large
    (0.1 * np.exp(-np.arange(4000) / 300) * np.sin(np.arange(4000) / 5), 0, "decayed"),
    (0.5 * LCO_THRESHOLD * np.sin(np.arange(4000) / 5), 0, "decayed"),      # small: not an LCO
    (0.1 * np.sin(np.arange(4000) / 5), 1, "diverged"),                     # a limit ended it
    (np.linspace(0, 1, 4000) * 0.1 * np.sin(np.arange(4000) / 5), 0, "lco"),  # growing
])
def test_outcome_classes(template, theta, status, outcome):
    """lco: final-quarter peak above the threshold *and* an envelope not decaying; decayed
    otherwise; diverged whenever the episode was ended by a limit."""
    assert episode_metrics(_with_theta(template, theta, status)).outcome == outcome


def _evaluation(policy: str, values, metric: str = "return", names=None) -> Evaluation:
    names = names or [f"s{i}" for i in range(len(values))]
    episodes = [EpisodeResult(n, i, 18.0, 1.0, 1000, "decayed", {metric: float(v)})
                for i, (n, v) in enumerate(zip(names, values, strict=True))]
    return Evaluation(policy, "test", 2, episodes)


def test_paired_difference_has_the_textbook_answer():
    """Differences 1…5: mean 3, 95 % half-width t(0.975, 4)·s/√5 = 1.963; the sign test
    is scipy's binomial test; 4 wins and 1 loss give its p value."""
    d = paired_difference(_evaluation("a", [1, 2, 3, 4, 5]), _evaluation("b", [0] * 5))
    assert d["mean_difference"] == pytest.approx(3.0)
    assert d["ci95"] == pytest.approx(1.963, abs=5e-4)
    assert d["ci95"] == pytest.approx(stats.t.ppf(0.975, 4) * np.std([1, 2, 3, 4, 5], ddof=1)
                                      / math.sqrt(5))
    assert (d["wins"], d["losses"], d["n"]) == (5, 0, 5)
    assert d["sign_test_p"] == pytest.approx(stats.binomtest(5, 5).pvalue)
    d = paired_difference(_evaluation("a", [1, 2, 3, 4, -5]), _evaluation("b", [0] * 5))
    assert (d["wins"], d["losses"]) == (4, 1)
    assert d["sign_test_p"] == pytest.approx(stats.binomtest(4, 5).pvalue)  # 0.375


def test_pairs_are_made_by_scenario_name_not_by_position():
    a = _evaluation("a", [10, 20, 30], names=["x", "y", "z"])
    b = _evaluation("b", [3, 1, 2], names=["z", "x", "y"])  # another order
    d = paired_difference(a, b)
    assert d["mean_difference"] == pytest.approx(np.mean([10 - 1, 20 - 2, 30 - 3]))
    c = _evaluation("c", [1, 2], names=["x", "w"])  # only x is shared
    assert paired_difference(a, c)["n"] == 1


def test_aggregate_is_a_95_percent_t_interval():
    episodes = _evaluation("a", [1, 2, 3, 4, 5]).episodes
    agg = aggregate(episodes)["return"]
    assert agg["mean"] == 3.0 and agg["ci95"] == pytest.approx(1.963, abs=5e-4)


# -- seeding of every draw ---------------------------------------------------------------------
def test_random_starts_come_from_the_env_generator_only():
    """reset_mode=random_state: the same seed the same start, single and vector alike,
    another seed another start, and numpy's global generator is neither used nor moved."""
    kw = {"reset_mode": "random_state", "initial_pitch_range": 0.2,
          "initial_plunge_range": 0.05}
    single = gym.make("nes_env/AirfoilNES-v1", **kw)
    vector = AirfoilNESVectorEnv(num_envs=2, **kw)
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    single.reset(seed=7)
    a = single.unwrapped.state
    vector.reset(seed=7)
    np.testing.assert_array_equal(np.random.get_state()[1], before)
    np.testing.assert_array_equal(vector._states[0], a)
    assert a[1] != 0.0 and a[0] != 0.0
    np.random.seed(999)  # the global generator has no say
    single.reset(seed=7)
    np.testing.assert_array_equal(single.unwrapped.state, a)
    single.reset(seed=8)
    assert not np.array_equal(single.unwrapped.state, a)
    assert not np.array_equal(vector._states[1], a)  # sub-env 1 is seeded 8


# -- the training configuration's resolution ---------------------------------------------------
def _shipped_entries():
    """(algo, env, the zoo entry, train.py's options) of every shipped hyperparameter entry."""
    from training.config import ALGOS, ENV_IDS, load_hyperparams

    for algo in ALGOS:
        for env in ENV_IDS:
            try:
                entry, options, _ = load_hyperparams(algo, ENV_IDS[env])
            except ValueError:
                continue
            yield algo, env, entry, options


def _entries():
    for algo, env, entry, options in _shipped_entries():
        for variant in [None, *(options.get("variants") or {})]:
            for quick in (False, True):
                yield algo, env, entry, options, variant, quick


def test_every_variant_changes_only_its_own_keywords():
    """For every shipped entry × variant × quick, the resolved env keywords are the entry's
    updated by the variant's (never replaced by them: every variant trains at the placement
    it is compared at)."""
    from training.config import build_config

    checked = 0
    for algo, env, entry, options, variant, quick in _entries():
        cfg = build_config(algo=algo, env=env, seed=0, device="cpu", timesteps=None,
                           n_envs=None, quick=quick, variant=variant)
        expected = dict(entry.get("env_kwargs") or {})
        if variant is not None:
            expected.update(options["variants"][variant].get("env_kwargs") or {})
        if quick:
            expected.update((options.get("quick") or {}).get("env_kwargs") or {})
        assert cfg.env_kwargs == expected, (algo, env, variant, quick)
        checked += 1
    assert checked >= 16


def test_the_command_line_trains_each_entrys_default_variant(tmp_path):
    """`python train.py` trains an entry's default_variant (its best recipe), `--variant
    none` the entry as it is (what rl_zoo3 trains); every default names a variant of its
    entry, and no variant takes the reserved name."""
    from nes_env.cli.train import _new_config, build_parser
    from training.config import NO_VARIANT, command_line_variant

    defaults = {}
    for algo, env, _, options in _shipped_entries():
        variants = options.get("variants") or {}
        assert NO_VARIANT not in variants, (algo, env)
        if options.get("default_variant") is not None:
            assert options["default_variant"] in variants, (algo, env)
            defaults[algo, env] = options["default_variant"]
        assert command_line_variant(None, algo, env) == options.get("default_variant")
    default = "mpc-imitation-long-pitch30-cosine-rk5"
    assert defaults == {("ppo", "semi-active"): default}
    assert command_line_variant(None, None, "semi-active") == default
    assert command_line_variant(None, None, "design") is None

    def config(*argv):
        cfg, run_dir = _new_config(build_parser().parse_args([*argv, "--run-dir",
                                                              str(tmp_path / str(len(argv)))]))
        assert json.loads((run_dir / "config.json").read_text())["variant"] == cfg.variant
        return cfg

    taught = config()
    assert taught.variant == default and taught.imitation["rounds"] == 6
    scratch = config("--variant", "none")
    assert scratch.variant is None and scratch.imitation is None
    assert scratch.n_timesteps == 6_000_000
    assert config("--variant", "sensors", "--quick").variant == "sensors"


# -- the command line's failure path -----------------------------------------------------------
@pytest.mark.parametrize("error", ["ShootingError", "FloatingPointError", "LinAlgError"])
def test_every_failure_the_cli_claims_exits_1_in_one_line(error, monkeypatch, capsys):
    """A valid computation that fails (no convergence, an overflow, a singular matrix)
    ends in one line and exit 1 — for each type the command line says it reports so."""
    from nes_env.analysis.continuation import ShootingError
    from nes_env.cli import analysis, main

    kind = {"ShootingError": ShootingError, "FloatingPointError": FloatingPointError,
            "LinAlgError": np.linalg.LinAlgError}[error]

    def fails(args):
        raise kind("it did not work")

    monkeypatch.setattr(analysis, "_cmd_normal_form", fails)
    assert main(["normal-form"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"failed: {kind.__name__}: it did not work" in err


def test_every_hyperparameter_file_sets_the_same_task_for_an_env_id():
    """An env id's entry sets the same task in every algorithm's file (the design entries
    all centre on the optimized-passive reference design), so the algorithms are compared
    on one task and an untrained design policy flies the reference, not the paper's NES."""
    import yaml

    from baselines.configs import placement_kwargs
    from training.config import HYPERPARAMS_DIR, TRAIN_SECTION

    tasks: dict[str, dict] = {}
    for path in sorted(HYPERPARAMS_DIR.glob("*.yml")):
        for env_id, entry in yaml.safe_load(path.read_text()).items():
            if env_id == TRAIN_SECTION:
                continue
            kwargs = entry.get("env_kwargs") or {}
            assert tasks.setdefault(env_id, kwargs) == kwargs, (path.name, env_id)
    reference = placement_kwargs("optimized-passive")
    for env_id, kwargs in tasks.items():
        assert {k: kwargs[k] for k in reference} == reference, env_id
