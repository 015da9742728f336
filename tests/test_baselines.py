"""Scenario suites, passive baselines, the search and the evaluation protocol."""

import json

import numpy as np
import pytest

from baselines import resolve_policy
from baselines.configs import (
    PASSIVE_CONFIGS,
    all_config_names,
    load_config,
    named_config,
    passive_config,
    save_config,
    tuned_mass_damper,
)
from baselines.search import SuiteObjective, oracle_schedule, scenario_optimum, search_passive
from nes_env.analysis.flutter import flutter_speed
from nes_env.cli.evaluation import main as baselines_main
from nes_env.evaluation.evaluate import evaluate, passive_rollouts, policy_rollouts
from nes_env.evaluation.suites import SuiteError, load_suite
from nes_env.params import NO_NES, NESParams, System, wing_preset
from nes_env.tasks.config import EnvConfig
from nes_env.tasks.device import initial_settings


def test_shipped_suites_are_distinct_and_cover_the_regimes():
    train, v = load_suite("train")
    test, _ = load_suite("test")
    assert v == 3 and len(train) >= 20 and len(test) >= 20
    assert not {s.seed for s in train} & {s.seed for s in test}
    u_f = flutter_speed(System(wing_preset("subcritical"))).speed
    for suite in (train, test):
        speeds = [s.speed for s in suite]
        assert min(speeds) < u_f < max(speeds)  # bistable region and flutter
        amps = [s.gust_amplitude for s in suite]
        assert min(amps) <= 1.0 and max(amps) >= 3.5  # small to large gusts


def _make_suites():
    import importlib.util
    from pathlib import Path

    script = Path(__file__).parents[1] / "scripts" / "make_suites.py"
    spec = importlib.util.spec_from_file_location("make_suites", script)
    make = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make)
    return make


def test_suite_v2_keeps_train_and_test_and_adds_the_stress_suite():
    """v2 is what scripts/make_suites.py writes; its train and test are v1's bit for bit
    (their env keywords too); the stress suite leaves the training conditions."""
    from nes_env.evaluation.suites import DEFAULT_SUITE_FILE

    v2 = DEFAULT_SUITE_FILE.with_name("v2.json")
    assert json.loads(v2.read_text()) == _make_suites().suites_v2()
    v1 = DEFAULT_SUITE_FILE.with_name("v1.json")
    for name in ("train", "test"):
        old, new = load_suite(name, v1)[0], load_suite(name, v2)[0]
        assert old == new and [s.env_kwargs() for s in old] == [s.env_kwargs() for s in new]
        assert all(set(s.env_kwargs()) == {"wing", "cs"} for s in new)
    stress, version = load_suite("stress", v2)
    train = load_suite("train")[0]
    train_speeds = [s.speed for s in train]
    assert version == 2 and len(stress) == 24
    assert all(s.duration == 20.0 and s.turbulence is not None for s in stress)
    speeds = [s.speed for s in stress]
    assert min(speeds) < min(train_speeds) and max(speeds) > max(train_speeds)
    assert {s.turbulence["model"] for s in stress} == {"dryden", "von_karman"}
    assert {s.turbulence["intensity"] for s in stress} == {0.5, 1.0, 1.5}
    perturbed = [s for s in stress if s.wing_uncertainty > 0]
    assert len(perturbed) == 12 and all(s.sensor_noise > 0 for s in perturbed)
    assert perturbed[0].env_kwargs()["wing_uncertainty"] == 0.1
    assert not {s.seed for s in stress} & {s.seed for s in train + load_suite("test")[0]}


def test_suite_v3_is_v2_bit_for_bit_plus_test_large_over_the_test_box():
    """v3 (the default) is what make_suites.py writes: v2's suites unchanged, and 144 test-large
    episodes inside the test suite's box of conditions, each stratum drawn once, sharing no
    speed, gust or seed with the train suite."""
    from nes_env.evaluation.suites import DEFAULT_SUITE_FILE

    doc = json.loads(DEFAULT_SUITE_FILE.read_text())
    assert DEFAULT_SUITE_FILE.name == "v3.json" and doc == _make_suites().suites_v3()
    v2 = DEFAULT_SUITE_FILE.with_name("v2.json")
    for name in ("train", "test", "stress"):
        assert load_suite(name)[0] == load_suite(name, v2)[0]
    large, version = load_suite("test-large")
    test, train = load_suite("test")[0], load_suite("train")[0]
    assert version == 3 and len(large) == 144 >= 120
    for key in ("speed", "gust_amplitude", "gust_length"):
        values = np.array([getattr(s, key) for s in large])
        low, high = min(getattr(s, key) for s in test), max(getattr(s, key) for s in test)
        assert low <= values.min() and values.max() <= high
        # a Latin hypercube: each of 144 equal strata holds one value, but for rounding to
        # 1e-3 across a boundary (independent draws would fill about 91)
        strata = np.floor((values - low) / (high - low) * 144 - 1e-9).clip(0, 143)
        assert len(np.unique(strata)) >= 136
    assert not {s.speed for s in large} & {s.speed for s in train}
    assert not ({(s.gust_amplitude, s.gust_length) for s in large}
                & {(s.gust_amplitude, s.gust_length) for s in train})
    seeds = {s.seed for s in large}
    assert len(seeds) == 144 and not seeds & {s.seed for s in train + test}
    assert all(s.duration == 10.0 and s.turbulence is None and s.wing == "subcritical"
               for s in large)


def _write_suite(tmp_path, scenario_patch=None, drop=None):
    scenario = {"name": "a", "wing": "subcritical", "cs": 0.0, "speed": 18.0,
                "gust_amplitude": 1.0, "gust_length": 2.0, "turbulence": None,
                "duration": 2.0, "seed": 1}
    scenario.update(scenario_patch or {})
    if drop:
        scenario.pop(drop)
    path = tmp_path / "suite.json"
    path.write_text(json.dumps({"version": 1, "suites": {"x": [scenario]}}))
    return path


@pytest.mark.parametrize(
    ("patch", "drop", "field"),
    [({"speed": -3.0}, None, "speed"), ({"wing": "glider"}, None, "wing"),
     ({"seed": 1.5}, None, "seed"), ({}, "gust_length", "gust_length"),
     ({"speeed": 1.0}, None, "speeed"), ({"duration": "long"}, None, "duration"),
     ({"turbulence": {"kind": "dryden"}}, None, "turbulence"),
     ({"sensor_noise": 2.0}, None, "sensor_noise"),
     ({"wing_uncertainty": "some"}, None, "wing_uncertainty")],
)
def test_bad_suite_file_names_the_field(tmp_path, patch, drop, field):
    path = _write_suite(tmp_path, patch, drop)
    with pytest.raises(SuiteError, match=f"'{field}'"):
        load_suite("x", path)


def test_bad_suite_file_structure(tmp_path):
    path = _write_suite(tmp_path)
    with pytest.raises(SuiteError, match="no suite 'y'"):
        load_suite("y", path)
    path.write_text("{not json")
    with pytest.raises(SuiteError, match="not valid JSON"):
        load_suite("x", path)
    assert baselines_main(["evaluate", "--policy", "no-nes", "--suite", "x",
                           "--suite-file", str(path)]) == 2


def test_evaluation_is_deterministic():
    a = evaluate(resolve_policy("paper-5pct-front"), "test").as_dict()
    b = evaluate(resolve_policy("paper-5pct-front"), "test").as_dict()
    assert a == b

    def hold(obs):
        return np.array([0.3, -0.2], dtype=np.float32)

    c = evaluate(hold, "test").as_dict()
    d = evaluate(hold, "test").as_dict()
    assert c == d and c["policy"] == "hold"


def test_passive_batch_matches_the_environment_episode():
    """The batched passive path scores exactly like the env holding the same NES."""
    nes = NESParams(mass_ratio=0.05, location=0.6, k_n2=3e4, C_y2=0.8)
    scenarios, _ = load_suite("test")
    scenarios = scenarios[::5]
    batch = passive_rollouts(nes, scenarios)
    env_kwargs = {"nes_mass_ratio": nes.mass_ratio, "nes_location": nes.location,
                  "nes_stiffness": nes.k_n2, "nes_damping": nes.C_y2, "change_weight": 0.0}
    hold = initial_settings(EnvConfig(**env_kwargs)).astype(np.float32)
    env = policy_rollouts(lambda obs: hold, scenarios, env_kwargs)
    exact = 0
    for b, e in zip(batch, env, strict=True):
        # The env holds C_y2 through a float32 action (a relative difference ~1e-8); near a
        # structural limit the response is sensitive enough for that to shift a step.
        assert b.status == e.status and abs(len(b.states) - len(e.states)) <= 1
        n = min(len(b.states), len(e.states), 150)
        np.testing.assert_allclose(b.states[:n], e.states[:n], rtol=1e-4, atol=1e-6)
        assert b.total_reward == pytest.approx(e.total_reward, rel=1e-3)
        exact += len(b.states) == len(e.states)
    assert exact >= len(batch) - 1


def test_optimized_passive_beats_every_paper_configuration_on_train():
    cfg = load_config("baselines/configs/optimized-passive.json")
    assert cfg["provenance"]["suite"] == "train" and cfg["nes"].mass_ratio == 0.05
    scenarios, _ = load_suite("train")
    objective = SuiteObjective(tuple(scenarios), 0.05, cfg["provenance"]["mass_penalty"])
    best = objective.score(cfg["nes"])
    assert best == pytest.approx(cfg["provenance"]["objective"], rel=1e-9)
    for name, nes in PASSIVE_CONFIGS.items():
        if name.startswith("paper-"):
            assert best >= objective.score(nes), name


def test_search_runs_and_never_loses_to_its_seeds(tmp_path):
    r = search_passive("train", maxiter=2, popsize=4, seed=1)
    scenarios, _ = load_suite("train")
    objective = SuiteObjective(tuple(scenarios), 0.05, 2.0)
    assert r.objective == pytest.approx(objective.score(r.nes))
    assert r.objective >= max(objective.score(c) for n, c in PASSIVE_CONFIGS.items()
                              if n.startswith("paper-5pct"))
    assert r.provenance["budget"]["evaluations"] == r.evaluations


def test_the_per_scenario_optimum_is_never_worse_than_its_starts_and_replays():
    """The oracle schedule's search: the placement held, at least as good as the placement's
    own settings and as any start given (a learned schedule's choice), and its return is
    what flying its design gives."""
    best = resolve_policy("optimized-passive").policy
    scenarios, _ = load_suite("test")
    sc = scenarios[5]
    start = NESParams(mass_ratio=best.mass_ratio, location=best.location, k_n2=2.5e5,
                      C_y2=0.33)
    nes, value = scenario_optimum(sc, best, starts=[start], maxiter=2, popsize=3)
    assert (nes.mass_ratio, nes.location) == (best.mass_ratio, best.location)
    flown = [r.total_reward for r in passive_rollouts([best, start, nes], [sc] * 3)]
    assert value == flown[2] and value >= max(flown[:2])
    assert oracle_schedule([sc], best, starts=[[start]], maxiter=2, popsize=3) == [nes]


def test_search_through_a_process_pool():
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        r = search_passive("train", maxiter=1, popsize=3, seed=2, executor=pool)
    assert np.isfinite(r.objective)


def test_config_round_trip_and_no_silent_overwrite(tmp_path):
    nes = NESParams(mass_ratio=0.04, location=0.1, k_n2=2e4, C_y2=0.3, k_n0=5.0)
    path = save_config(tmp_path / "c.json", "mine", nes, {"suite": "train", "seed": 3})
    loaded = load_config(path)
    assert loaded == {"kind": "passive", "name": "mine", "nes": nes,
                      "provenance": {"suite": "train", "seed": 3}}
    with pytest.raises(FileExistsError):
        save_config(path, "other", NO_NES, {})
    assert load_config(path)["name"] == "mine"
    assert evaluate(resolve_policy(str(path)), "test").policy == "mine"


def test_tuned_mass_damper_follows_den_hartog():
    tmd = tuned_mass_damper(0.05)
    fl = flutter_speed(System(wing_preset("subcritical"), NO_NES))
    m2 = 0.05 * 2.049
    assert np.sqrt(tmd.k_n0 / m2) == pytest.approx(fl.frequency / 1.05)
    zeta = tmd.C_y2 / (2 * m2 * np.sqrt(tmd.k_n0 / m2))
    assert zeta == pytest.approx(np.sqrt(3 * 0.05 / (8 * 1.05**3)))
    assert tmd.k_n2 == 0.0 and tmd.location in wing_preset("subcritical").nes_location_range


def test_every_named_config_resolves():
    for name in all_config_names():
        cfg = named_config(name)
        if cfg["kind"] == "passive":
            assert isinstance(passive_config(name), NESParams)
        else:
            assert cfg["kind"] == "law" and cfg["env_id"] == "nes_env/AirfoilNES-v1"
            with pytest.raises(ValueError, match="passive NES configuration"):
                passive_config(name)
    assert {"groundhook", "switched-stiffness"} <= set(all_config_names())
    with pytest.raises(ValueError, match="policy"):
        passive_config("nope")


def test_compare_cli_writes_table_json_and_chart(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert baselines_main(["compare", "--suite", "test", "--policies", "no-nes", "tmd-5pct",
                           "--out", str(out)]) == 0
    table = (out / "results.md").read_text()
    assert "| no-nes |" in table and "| tmd-5pct |" in table
    data = json.loads((out / "results.json").read_text())
    assert [d["policy"] for d in data] == ["no-nes", "tmd-5pct"]
    assert len(data[0]["episodes"]) == 24
    assert (out / "comparison.png").read_bytes()[:4] == b"\x89PNG"
    assert baselines_main(["compare", "--policies", "no-nes", "--out", str(out)]) == 2
    assert "--overwrite" in capsys.readouterr().err


def test_evaluate_a_saved_sb3_model(tmp_path):
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger

    import nes_env  # noqa: F401

    model = PPO("MlpPolicy", gym.make("nes_env/AirfoilNES-v1", max_episode_steps=50),
                n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.set_logger(Logger(None, []))  # SB3's default makes /tmp/SB3-<date>
    model.learn(64)
    path = tmp_path / "model.zip"
    model.save(path)
    a = evaluate(resolve_policy(str(path)), "test")
    b = evaluate(resolve_policy(str(path)), "test")
    assert a.as_dict() == b.as_dict() and a.policy == "model"
    assert baselines_main(["evaluate", "--policy", str(tmp_path / "missing.zip")]) == 2
    assert a.env_id == "nes_env/AirfoilNES-v1" and a.as_dict()["env_kwargs"] == {}
    # a normalisation beside a bare zip is used (and said); or one given explicitly
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    norm = VecNormalize(DummyVecEnv([lambda: gym.make("nes_env/AirfoilNES-v1")]))
    norm.obs_rms.mean[:] = 0.5
    norm.save(str(tmp_path / "vecnormalize.pkl"))
    beside = resolve_policy(str(path))
    assert "vecnormalize.pkl" in beside.note
    obs = np.zeros((3, 10), dtype=np.float32)
    (tmp_path / "vecnormalize.pkl").rename(tmp_path / "stats.pkl")
    plain, given = (resolve_policy(str(path)),
                    resolve_policy(str(path), normalisation=tmp_path / "stats.pkl"))
    assert "no observation normalisation" in plain.note and "stats.pkl" in given.note
    assert not np.array_equal(plain.policy(obs), given.policy(obs))
    with pytest.raises(ValueError, match="normalization"):
        resolve_policy(str(path), normalisation=tmp_path / "nothing.pkl")
    with pytest.raises(ValueError, match="normalization"):
        resolve_policy("optimized-passive", normalisation=tmp_path / "stats.pkl")


def test_turbulent_scenarios_score_the_same_both_ways(tmp_path):
    path = _write_suite(tmp_path, {"turbulence": {"model": "dryden", "intensity": 1.0,
                                                  "scale": 30.0}, "duration": 3.0})
    scenarios, _ = load_suite("x", path)
    nes = NESParams(mass_ratio=0.05, location=1.0, k_n2=5e4, C_y2=0.6)
    batch = passive_rollouts(nes, scenarios)
    env_kwargs = {"nes_mass_ratio": nes.mass_ratio, "nes_location": nes.location,
                  "nes_stiffness": nes.k_n2, "nes_damping": nes.C_y2, "change_weight": 0.0}
    hold = initial_settings(EnvConfig(**env_kwargs)).astype(np.float32)
    env = policy_rollouts(lambda obs: hold, scenarios, env_kwargs)
    assert batch[0].status == env[0].status
    np.testing.assert_allclose(batch[0].states, env[0].states, rtol=1e-4, atol=1e-7)
    calm = passive_rollouts(nes, load_suite("x", _write_suite(tmp_path, {"duration": 3.0}))[0])
    assert np.max(np.abs(batch[0].states - calm[0].states)) > 1e-4  # turbulence acted


@pytest.mark.parametrize("turbulent", [False, True])
def test_an_evaluation_again_flies_what_its_first_drew(tmp_path, turbulent):
    """A scenario's reset draws and reset gust are made once (rollouts._drawn) and reused
    by every later evaluation, with any design: the same rollouts, bit for bit, as drawn
    anew from the seed, the turbulence drawn on from the generator's state after them."""
    from dataclasses import replace

    from gymnasium.utils import seeding

    from nes_env.evaluation import rollouts
    from nes_env.tasks.disturbance import response_gust
    from nes_env.tasks.episode import bare_flutter_speed, draw_condition, start_episode
    from nes_env.tasks.passive import run_passive

    extra = {"turbulence": {"model": "dryden", "intensity": 1.0, "scale": 30.0}} \
        if turbulent else {}
    scenarios, _ = load_suite("x", _write_suite(tmp_path, {**extra, "duration": 2.0}))
    first_design = NESParams(mass_ratio=0.05, location=1.0, k_n2=5e4, C_y2=0.6)
    design = NESParams(mass_ratio=0.03, location=-0.2, k_n2=2e4, C_y2=0.3)
    rollouts._drawn.cache_clear()
    first = passive_rollouts(first_design, scenarios)  # the draws made
    kept = passive_rollouts(design, scenarios)  # ... and reused
    assert rollouts._drawn.cache_info().hits == len(scenarios)
    for sc, r in zip(scenarios, kept, strict=True):  # against the reset drawn anew
        cfg = rollouts._config(sc, {})
        rng, _ = seeding.np_random(sc.seed)
        cond = replace(draw_condition(cfg, rng, sc.options()),
                       nes_mass_ratio=design.mass_ratio, nes_location=design.location)
        start = start_episode(cfg, cond, nes=design, flutter=bare_flutter_speed(cfg))
        n = rollouts._n_steps(sc, cfg)
        anew = run_passive([cfg], [start], [response_gust(cfg, sc.speed, rng, n)], [n])
        np.testing.assert_array_equal(r.start.state, start.state)
        np.testing.assert_array_equal(r.states, anew.states[0, :len(r.states)])
        np.testing.assert_array_equal(r.infos, anew.infos[0, :len(r.infos)])
        assert r.total_reward == anew.returns[0]
    assert not np.array_equal(first[0].states, kept[0].states)


@pytest.mark.parametrize("law", ["groundhook", "switched-stiffness"])
def test_semi_active_laws_run_through_the_protocol_and_respect_the_store(law):
    """The shipped laws act in the self-powered task at the optimized-passive placement,
    were tuned on the train suite (provenance), and never inject more than the store holds."""
    cfg = named_config(law)
    assert cfg["provenance"]["suite"] == "train" and cfg["env_id"] == "nes_env/AirfoilNES-v1"
    placement = named_config("optimized-passive")["nes"]
    assert cfg["env_kwargs"]["nes_location"] == placement.location
    ev = evaluate(resolve_policy(law), "test", keep_rollouts=True)
    assert ev.kind == "semi-active" and ev.aggregate["n"] == 24
    for r, e in zip(ev.rollouts, ev.episodes, strict=True):
        assert np.all(r.info("energy_store") >= 0.0)
        assert e.metrics["actuator_work_injected"] <= 0.8 * e.metrics["actuator_work_absorbed"] \
            + 1e-15
    # the gains keep the classical form, and the tuned law scores on train what was saved
    low, high = {"groundhook": ("damping_low", "damping_high"),
                 "switched-stiffness": ("log_stiffness_low", "log_stiffness_high")}[law]
    assert cfg["gains"][high] >= cfg["gains"][low]
    train = evaluate(resolve_policy(law), "train")
    per_step = np.mean([e.metrics["return"] / 1000 for e in train.episodes])
    assert per_step == pytest.approx(cfg["provenance"]["objective"], rel=1e-9)


def test_a_law_with_a_gain_per_row_refuses_a_batch_of_another_size():
    from baselines.semi_active import SemiActiveLaw

    cfg = named_config("groundhook")
    gains = {k: np.full(3, v) for k, v in cfg["gains"].items()}
    law = SemiActiveLaw("groundhook", gains, cfg["env_kwargs"])
    obs = np.zeros((3, 10), dtype=np.float32)
    assert law(obs).shape == (3, 2) and law(obs).dtype == np.float32
    with pytest.raises(ValueError, match="damping_low"):
        law(obs[:2])


def test_a_law_never_does_worse_than_the_passive_point_it_starts_from():
    """The search's initial population holds the passive settings, so on its objective a
    tuned law is at least as good as holding them (a short search, checked here)."""
    from baselines.configs import placement_kwargs
    from baselines.semi_active import search_law

    kw = placement_kwargs("optimized-passive")
    res = search_law("switched-stiffness", "train", env_kwargs=kw, maxiter=1, popsize=3)
    hold = evaluate(passive_config("optimized-passive"), "train")
    passive = np.mean([e.metrics["return"] / 1000 for e in hold.episodes])
    assert res.objective >= passive - 1e-5
