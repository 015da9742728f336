"""A student fitted to the pooled pairs of taught runs (``imitation.pairs_from``): the
sources checked in one line before any fit, the pool in the sources' order with each
round 0's flights for the input scaling, the fit reproducible, the variant's keys."""

import hashlib
import json

import numpy as np
import pytest

import nes_env  # noqa: F401  (registers the ids)
from nes_env.params import ParameterError
from training.config import build_config, resolve_env_kwargs
from training.imitation import PAIRS_FILE, Imitation, actor_parameters, distil, pooled_pairs

DISTILLED = "mpc-distilled-wide"


def _config(variant=DISTILLED, seed=0, quick=False, pairs_from=None):
    return build_config(algo=None, env="semi-active", seed=seed, device="cpu", timesteps=None,
                        n_envs=None, quick=quick, variant=variant, pairs_from=pairs_from)


def _taught_run(folder, seed, n=60, width=10, variant=None, rows=None):
    """A taught run folder as train.py leaves it, for the checks: its configuration (the
    default recipe's, or ``variant``'s) and ``n`` kept pairs of ``width`` inputs."""
    cfg = _config(variant or "mpc-imitation-long-pitch30-cosine", seed=seed)
    if rows is not None:  # a teaching of `rows` rows × 10 steps a round
        cfg.imitation = {**cfg.imitation, "envs": rows, "steps": 10}
    folder.mkdir(parents=True, exist_ok=True)  # (an experiment's seed folder is made)
    cfg.write(folder, overwrite=True)
    (folder / "imitation").mkdir()
    rng = np.random.default_rng(seed)
    np.savez(folder / PAIRS_FILE,
             observations=rng.normal(seed, 1.0, (n, width)).astype(np.float32),
             actions=rng.uniform(-1, 1, (n, 2)).astype(np.float32),
             since_reset=np.tile(np.arange(10) * 0.01, n // 10 + 1)[:n])
    return folder


def _pool(spec, load=True):
    cfg = _config()
    return pooled_pairs(spec, cfg.env_id, resolve_env_kwargs(cfg.env_kwargs), cfg.frame_stack,
                        load=load)


def test_the_variant_fits_a_wide_student_to_the_default_experiments_pairs():
    cfg = _config()
    spec = Imitation.from_dict(cfg.imitation)
    assert spec.pairs_from == ("runs/ppo-semi-active-mpc-imitation-long-pitch30-cosine-seeds0-2",)
    assert spec.lr_schedule == "cosine" and cfg.n_timesteps == 0
    assert cfg.algo_kwargs["policy_kwargs"]["net_arch"]["pi"] == [256, 256]
    default = _config("mpc-imitation-long-pitch30-cosine")  # the default's fit but the width
    assert (spec.epochs, spec.batch_size, spec.learning_rate) == (
        default.imitation["epochs"], default.imitation["batch_size"],
        default.imitation["learning_rate"])
    assert cfg.env_kwargs == default.env_kwargs  # the sources' task: checked when pooled
    mine = _config(pairs_from=["a", "b"])  # --pairs-from names other sources
    assert mine.imitation["pairs_from"] == ["a", "b"]
    assert _config(quick=True).imitation["epochs"] == 2  # a smoke run: a short fit
    assert _config("mpc-imitation-long-pitch30-cosine").imitation["pairs_from"] is None


def test_the_narrow_distilled_variant_differs_only_in_the_actors_width():
    wide, narrow = _config(), _config("mpc-distilled")
    assert narrow.imitation == wide.imitation and narrow.env_kwargs == wide.env_kwargs
    width = {k: v for k, v in wide.algo_kwargs.items() if k != "policy_kwargs"}
    assert {k: v for k, v in narrow.algo_kwargs.items() if k != "policy_kwargs"} == width
    default = _config("mpc-imitation-long-pitch30-cosine")  # the taught students' actor
    assert narrow.algo_kwargs["policy_kwargs"] == default.algo_kwargs["policy_kwargs"]
    assert wide.algo_kwargs["policy_kwargs"]["net_arch"] == {"pi": [256, 256], "vf": [64, 64]}


@pytest.mark.parametrize("bad, match", [
    ({"pairs_from": []}, r"^imitation\.pairs_from = \[\] .*list of 1 to 64"),
    ({"pairs_from": [3]}, r"^imitation\.pairs_from .*taught run or experiment folders"),
    ({"pairs_from": ["a"], "rounds": 6}, r"^imitation\.rounds = 6 .*no teacher flies"),
    ({"pairs_from": ["a"], "teacher_kwargs": {"samples": 8}},
     r"^imitation\.teacher_kwargs .*not given with pairs_from"),
    ({"pairs_from": ["a"], "edge_envs": 2, "edge_speed_range": [19.5, 20.0]},
     r"^imitation\.edge_envs = 2 "),
    ({"dagger_rounds": 2}, r"^imitation\.dagger_rounds = 2 .*0 unless pairs_from"),
    ({"pairs_from": ["a"], "dagger_rounds": 51}, r"^imitation\.dagger_rounds = 51 .*\[0, 50\]"),
    ({"pairs_from": ["a"], "dagger_rounds": 2, "rounds": 6},
     r"^imitation\.rounds = 6 .*imitation\.dagger_rounds"),
    ({"pairs_from": ["a"], "dagger_rounds": 2, "teacher_kwargs": {"samples": 3}},
     r"^imitation\.teacher_kwargs .*keywords the MPC accepts"),
    ({"pairs_from": ["a"], "dagger_rounds": 50, "envs": 1024, "steps": 1000},
     r"^imitation = .dagger_rounds × envs .* at most 4000000"),
])
def test_bad_pairs_from_settings_are_one_line(bad, match):
    with pytest.raises(ParameterError, match=match):
        Imitation.from_dict(bad)


def test_the_dagger_variant_pools_the_defaults_seeds_and_flies_the_defaults_teacher():
    cfg, wide = _config("mpc-distilled-wide-dagger"), _config()
    default = _config("mpc-imitation-long-pitch30-cosine-rk5")  # the default run
    spec = Imitation.from_dict(cfg.imitation)
    default_experiment = "runs/ppo-semi-active-mpc-imitation-long-pitch30-cosine-rk5-seeds0-2"
    assert spec.pairs_from == (default_experiment,)
    assert spec.dagger_rounds == 2 and cfg.n_timesteps == 0
    taught = Imitation.from_dict(default.imitation)  # its rounds' flight and teacher
    assert (spec.envs, spec.steps, spec.label_every, spec.teacher_kwargs) == (
        taught.envs, taught.steps, taught.label_every, taught.teacher_kwargs)
    # the wide student's fit
    assert {k: v for k, v in cfg.imitation.items() if k in ("epochs", "batch_size",
            "learning_rate", "lr_schedule", "inputs")} == {
        k: v for k, v in wide.imitation.items() if k in ("epochs", "batch_size",
            "learning_rate", "lr_schedule", "inputs")}
    assert cfg.algo_kwargs["policy_kwargs"] == wide.algo_kwargs["policy_kwargs"]
    assert cfg.env_kwargs == default.env_kwargs
    quick = Imitation.from_dict(_config("mpc-distilled-wide-dagger", quick=True).imitation)
    assert (quick.dagger_rounds, quick.envs, quick.steps, quick.epochs) == (1, 4, 25, 2)
    assert dict(quick.teacher_kwargs)["prediction_substeps"] == 5  # its teacher's, small


@pytest.mark.parametrize("imitation", [{"rounds": 2}, {"pairs_from": ["a"]},
                                       {"pairs_from": ["a"], "dagger_rounds": 2}])
def test_quick_leaves_a_bad_count_to_be_refused_by_name(imitation):
    from training.imitation import quick_imitation

    with pytest.raises(ParameterError, match=r"^imitation\.cloning_steps = 'x' "):
        Imitation.from_dict(quick_imitation({**imitation, "cloning_steps": "x"}))


@pytest.mark.parametrize("variant, rounds", [("mpc-distilled-wide-dagger4", 4),
                                             ("mpc-distilled-wide-dagger6", 6)])
def test_the_longer_dagger_variants_differ_only_in_their_rounds(variant, rounds):
    two, more = _config("mpc-distilled-wide-dagger"), _config(variant)
    assert {k: v for k, v in more.imitation.items() if k != "dagger_rounds"} == {
        k: v for k, v in two.imitation.items() if k != "dagger_rounds"}
    assert (two.imitation["dagger_rounds"], more.imitation["dagger_rounds"]) == (2, rounds)
    assert more.algo_kwargs == two.algo_kwargs and more.env_kwargs == two.env_kwargs


def test_a_pooled_student_flies_its_dagger_rounds_and_reproduces(tmp_path):
    """After the pooled fit the pooled student flies each round (from the first), its
    teacher labels, the pairs join the pool's and all are fitted again; the input scaling
    stays the pool's; the flights are drawn apart from a source of the same seed; the same
    seed gives the same student."""
    import gymnasium as gym
    import torch as th
    from stable_baselines3 import PPO

    from nes_env.sb3.features import Standardized
    from nes_env.sb3.vec_env import SB3VecEnv
    from training.imitation import POOLED_SEED_OFFSET, Pool, imitate

    env = "nes_env/AirfoilNES-v1"
    small = {"epochs": 2, "batch_size": 8, "lr_schedule": "cosine"}
    teacher = {"samples": 12, "horizon": 0.05}

    def model(seed=0):
        th.set_num_threads(1)  # as train.py builds its models (pinned first)
        return PPO("MlpPolicy", SB3VecEnv(gym.make_vec(env, num_envs=2)), seed=seed,
                   device="cpu", n_steps=16, batch_size=16,
                   policy_kwargs={"features_extractor_class": Standardized,
                                  "net_arch": {"pi": [32, 32], "vf": [8]}})

    source = imitate(model(1), Imitation.from_dict({"rounds": 2, "envs": 3, "steps": 12,
                                                    **small, "teacher_kwargs": teacher}),
                     env, {}, seed=0)  # a taught run of seed 0: 72 pairs, round 0's 36
    pool = Pool(source.observations, source.actions, source.since_reset, np.arange(36), [])
    spec = Imitation.from_dict({"pairs_from": ["a"], "dagger_rounds": 2, "envs": 3,
                                "steps": 12, **small, "teacher_kwargs": teacher})

    def taught(seed):
        student, rows = model(seed), []
        fitted = distil(student, spec, pool, seed, rows.append)
        centre = student.policy.features_extractor.centre.numpy().copy()
        out = imitate(student, spec, env, {}, seed, rows.append, pooled=fitted)
        assert np.array_equal(student.policy.features_extractor.centre.numpy(), centre)
        return student, rows, out

    student, rows, out = taught(0)
    assert out.rows == rows and [(r["round"], r["flown_by"], r["pairs"]) for r in rows] == [
        (0, "pooled", 72), (1, "student", 108), (2, "student", 144)]
    assert rows[1]["disagreement"] is not None  # the pooled student flew round 1
    assert np.array_equal(out.observations[:72], pool.observations)
    assert np.array_equal(out.actions[:72], pool.actions)
    resets = gym.make_vec(env, num_envs=3, vectorization_mode="vector_entry_point")
    first = resets.reset(seed=POOLED_SEED_OFFSET)[0]
    assert np.array_equal(out.observations[72:75], first)  # not the source's own resets
    assert not np.array_equal(first, source.observations[:3])
    again, again_rows, _ = taught(0)
    assert [r["loss"] for r in again_rows] == [r["loss"] for r in rows]
    weights = [np.concatenate([p.detach().numpy().ravel() for p in actor_parameters(m.policy)])
               for m in (student, again)]
    assert np.array_equal(*weights)


def test_pairs_from_is_refused_for_a_variant_that_flies_its_teacher():
    with pytest.raises(ParameterError, match=r"^pairs_from = 'a b' .*mpc-distilled-wide"):
        _config("mpc-imitation-long-pitch30-cosine", pairs_from=["a", "b"])
    with pytest.raises(ParameterError, match=r"^pairs_from = 'a' "):
        _config("damping-only", pairs_from=["a"])  # no imitation at all


def test_the_pool_is_the_sources_pairs_in_order_with_their_teachers_flights(tmp_path):
    from training.seeds import prepare_experiment, seed_dir

    experiment = tmp_path / "exp"
    prepare_experiment(_config("mpc-imitation-long-pitch30-cosine"), [0, 1], experiment,
                       overwrite=False)
    for s in (0, 1):
        _taught_run(seed_dir(experiment, s), s, n=50, rows=2)  # round 0: 2 × 10 pairs
    lone = _taught_run(tmp_path / "lone", 7, n=30, rows=3)  # round 0: 30 pairs (all)
    spec = Imitation.from_dict({"pairs_from": [str(experiment), str(lone)]})
    assert _pool(spec, load=False) == [seed_dir(experiment, 0), seed_dir(experiment, 1), lone]
    pool = _pool(spec)
    parts = [np.load(run / PAIRS_FILE) for run in (seed_dir(experiment, 0),
                                                  seed_dir(experiment, 1), lone)]
    assert np.array_equal(pool.observations, np.concatenate([p["observations"] for p in parts]))
    assert np.array_equal(pool.actions, np.concatenate([p["actions"] for p in parts]))
    assert np.array_equal(pool.since_reset, np.concatenate([p["since_reset"] for p in parts]))
    assert np.array_equal(pool.first_flights, np.r_[0:20, 50:70, 100:130])
    assert [s["pairs"] for s in pool.sources] == [50, 50, 30]
    assert pool.sources[2]["sha256"] == hashlib.sha256((lone / PAIRS_FILE).read_bytes()
                                                       ).hexdigest()
    json.dumps(pool.sources)  # what sources.json records


def test_each_bad_source_is_named_in_one_line(tmp_path):
    good = _taught_run(tmp_path / "good", 0)

    def refused(folder, why):
        spec = Imitation.from_dict({"pairs_from": [str(good), str(folder)]})
        with pytest.raises(ParameterError, match=rf"^imitation\.pairs_from = '{folder}' .*{why}"):
            _pool(spec, load=False)

    refused(tmp_path / "missing", "a train.py run folder with a readable config.json")
    untaught = tmp_path / "untaught"
    untaught.mkdir()
    _config("damping-only").write(untaught)
    refused(untaught, "a run taught by its teacher")
    distilled = tmp_path / "distilled"
    distilled.mkdir()
    _config(pairs_from=[str(good)]).write(distilled)
    refused(distilled, "a run taught by its teacher")
    elsewhere = _taught_run(tmp_path / "elsewhere", 1, variant="mpc-imitation-long-speeds")
    refused(elsewhere, "a run of this task")
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    _config("mpc-imitation-long-pitch30-cosine").write(unfinished)
    refused(unfinished, r"a finished teaching with its pairs \(imitation/pairs\.npz")
    wider = _taught_run(tmp_path / "wider", 2, width=11)
    refused(wider, "pairs of the same inputs as the other sources")
    twice = Imitation.from_dict({"pairs_from": [str(good), str(good)]})
    with pytest.raises(ParameterError, match=r"^imitation\.pairs_from .*one is named twice"):
        _pool(twice, load=False)


def test_the_fit_to_the_pool_is_reproducible_and_scaled_by_the_teachers_flights(tmp_path):
    import gymnasium as gym
    from stable_baselines3 import PPO

    from nes_env.sb3.features import Standardized
    from nes_env.sb3.vec_env import SB3VecEnv

    runs = [_taught_run(tmp_path / f"s{s}", s, n=80, rows=2) for s in (0, 1)]
    spec = Imitation.from_dict({"pairs_from": [str(r) for r in runs], "epochs": 2,
                                "batch_size": 16, "lr_schedule": "cosine"})
    pool = _pool(spec)

    def fitted(seed):
        venv = SB3VecEnv(gym.make_vec("nes_env/AirfoilNES-v1", num_envs=1))
        model = PPO("MlpPolicy", venv, seed=seed, device="cpu", n_steps=16, batch_size=16,
                    policy_kwargs={"features_extractor_class": Standardized,
                                   "net_arch": {"pi": [32, 32], "vf": [8]}})
        rows = []
        distil(model, spec, pool, seed, rows.append)
        return model, rows

    model, rows = fitted(0)
    (row,) = rows
    assert row["flown_by"] == "pooled" and row["pairs"] == 160 and row["round"] == 0
    centre = model.policy.features_extractor.centre.numpy()  # round 0's of each source
    assert np.allclose(centre, pool.observations[np.r_[0:20, 80:100]].mean(0), atol=1e-5)
    again, again_rows = fitted(0)
    assert again_rows[0]["loss"] == row["loss"]
    def actor(m):
        return np.concatenate([p.detach().numpy().ravel() for p in actor_parameters(m.policy)])

    assert np.array_equal(actor(again), actor(model))  # the same command, the same student
    assert not np.array_equal(actor(fitted(1)[0]), actor(model))  # another seed: another
