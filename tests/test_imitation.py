"""Imitation of the MPC before RL: the student's fixed input scaling, the DAgger rounds
(reproducible, the student flying from round 1), and train.py's checks of the variant."""

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import nes_env  # noqa: F401  (registers the ids)
from nes_env.params import ParameterError
from nes_env.sb3.features import Standardized, SymlogStandardized, set_statistics
from nes_env.sb3.vec_env import SB3VecEnv
from training.config import build_config, command_line_variant
from training.imitation import MAX_PAIRS, Imitation, fit_rates, imitate

ROOT = Path(__file__).resolve().parents[1]

ENV = "nes_env/AirfoilNES-v1"
# a small teacher: the test checks the mechanics, not the teacher's quality
SMALL = {"rounds": 2, "envs": 3, "steps": 12, "epochs": 3, "batch_size": 8,
         "teacher_kwargs": {"samples": 12, "horizon": 0.05}}


def variant_configs(*variants):
    """The full (not --quick) configs of PPO on the semi-active task for these variants."""
    return tuple(build_config(algo=None, env="semi-active", seed=0, device="cpu",
                              timesteps=None, n_envs=None, quick=False, variant=v)
                 for v in variants)


def _model(seed=0):
    from stable_baselines3 import PPO

    venv = SB3VecEnv(gym.make_vec(ENV, num_envs=2))
    return PPO("MlpPolicy", venv, n_steps=16, batch_size=16, seed=seed, device="cpu",
               policy_kwargs={"features_extractor_class": Standardized})


def _weights(model):
    return np.concatenate([p.detach().numpy().ravel() for p in model.policy.parameters()])


def test_the_input_scaling_is_set_from_data_and_saved_with_the_model(tmp_path):
    from stable_baselines3 import PPO

    from nes_env.sb3.acting import deterministic_actor

    model = _model()
    obs = np.random.default_rng(0).normal(2.0, 3.0, (500, 10)).astype(np.float32)
    obs[:, 9] = 0.5  # a constant entry keeps scale 1
    set_statistics(model.policy, obs)
    ext = model.policy.features_extractor
    assert np.allclose(ext.centre.numpy(), obs.mean(0), atol=1e-5)
    assert np.allclose(ext.scale.numpy()[:9], obs.std(0)[:9], rtol=1e-5)
    assert ext.scale.numpy()[9] == 1.0
    model.save(tmp_path / "m.zip")
    back = PPO.load(tmp_path / "m.zip", device="cpu")
    assert np.array_equal(back.policy.features_extractor.scale.numpy(), ext.scale.numpy())
    probe = obs[:7]
    assert np.array_equal(deterministic_actor(back)(probe),
                          back.predict(probe, deterministic=True)[0])
    assert np.array_equal(deterministic_actor(back)(probe), deterministic_actor(model)(probe))


def test_a_policy_without_the_scaling_is_refused():
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", SB3VecEnv(gym.make_vec(ENV, num_envs=2)), n_steps=16,
                batch_size=16, device="cpu")
    with pytest.raises(ValueError, match="Standardized"):
        set_statistics(model.policy, np.zeros((4, 10)))


def test_dagger_rounds_teach_the_student_and_reproduce_bit_for_bit():
    import torch as th

    spec = Imitation.from_dict(SMALL)
    rows = []
    # the models are built on one thread, as train.py builds them (pinned first): PPO's
    # orthogonal initialisation differs at 1e-7 between thread counts
    before_threads = th.get_num_threads()
    th.set_num_threads(1)
    first = _model()
    before = _weights(first)
    out = imitate(first, spec, ENV, {}, seed=5, log=rows.append)
    assert out.rows == rows and [r["flown_by"] for r in rows] == ["teacher", "student"]
    assert [r["pairs"] for r in rows] == [36, 72]
    assert rows[0]["disagreement"] is None and rows[1]["disagreement"] >= 0.0
    assert all(np.isfinite(r["loss"]) for r in rows)
    assert not np.array_equal(_weights(first), before)  # the actor was fitted
    assert first.policy.features_extractor.scale.numpy().min() > 0.0
    # the same student whatever torch's thread count was before (the run's count is used)
    again = _model()
    th.set_num_threads(2)
    try:
        imitate(again, spec, ENV, {}, seed=5)
    finally:
        th.set_num_threads(before_threads)
    assert np.array_equal(_weights(first), _weights(again))
    # the critic and the exploration noise are PPO's to learn: left as they were
    fresh = _model()
    assert np.array_equal(first.policy.log_std.detach().numpy(),
                          fresh.policy.log_std.detach().numpy())
    for a, b in zip(first.policy.value_net.parameters(), fresh.policy.value_net.parameters(),
                    strict=True):
        assert np.array_equal(a.detach().numpy(), b.detach().numpy())


def test_a_student_with_memory_is_fed_its_stack_as_vecframestack_feeds_it(monkeypatch):
    """With a frame stack, every pair's input is the last 3 sensor observations of its row,
    oldest first, zeros before the episode's first (episodes of 5 steps: each round of 12
    steps crosses two resets), and the student flies on the stack from round 1."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecFrameStack

    import training.imitation as imitation

    kwargs = {"observation": "sensors", "max_episode_steps": 5}

    class Labels:  # a teacher that needs no planning: a fixed action per step
        def __init__(self):
            self.t = 0

        def act(self, obs, batch):
            self.t += 1
            return np.full((len(obs), 2), np.sin(self.t), dtype=np.float32)

    fitted = []
    fit = imitation._fit

    def recording_fit(policy, obs, labels, spec, generator, weights=None):
        fitted.append(obs.copy())
        return fit(policy, obs, labels, spec, generator, weights)

    monkeypatch.setattr(imitation, "_teacher", lambda *a: Labels())
    monkeypatch.setattr(imitation, "_fit", recording_fit)
    stacked = VecFrameStack(SB3VecEnv(gym.make_vec(ENV, num_envs=3, **kwargs)), 3)
    model = PPO("MlpPolicy", stacked, n_steps=16, batch_size=16, seed=0, device="cpu",
                policy_kwargs={"features_extractor_class": Standardized})
    spec = Imitation.from_dict({**SMALL, "rounds": 2})
    imitate(model, spec, ENV, kwargs, seed=3, frame_stack=3)
    # the reference: the teacher's round flown again, each row's history kept by hand
    venv = gym.make_vec(ENV, num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
    obs, _ = venv.reset(seed=3)
    n = obs.shape[1]
    history = [[o] for o in obs]
    labels = Labels()
    for t in range(spec.steps):
        expected = np.stack([np.concatenate([np.zeros(n * (3 - len(h[-3:]))), *h[-3:]])
                             for h in history]).astype(np.float32)
        assert np.array_equal(fitted[0][3 * t:3 * t + 3], expected), t
        obs, _, terminated, truncated, _ = venv.step(labels.act(obs, None))
        for i, done in enumerate(terminated | truncated):
            history[i] = [obs[i]] if done else [*history[i], obs[i]]
    assert fitted[0].shape == (36, 3 * n) and fitted[1].shape == (72, 3 * n)
    # round 1 was flown by the student on its stack: its inputs are new states
    assert not np.array_equal(fitted[1][36:], fitted[0])


def test_each_pair_keeps_its_time_since_reset_and_the_settled_pairs_weigh_more(monkeypatch):
    """since_reset counts each row's control steps since its reset (episodes of 5 steps, on
    across rounds); with settled_weight the fit is given that weight from settled_after on
    and 1 before, and without it no weights at all (the loss as before)."""
    import training.imitation as imitation

    class Labels:
        def act(self, obs, batch):
            return np.zeros((len(obs), 2), dtype=np.float32)

    given = []
    fit = imitation._fit

    def recording_fit(policy, obs, labels, spec, generator, weights=None):
        given.append(weights)
        return fit(policy, obs, labels, spec, generator, weights)

    monkeypatch.setattr(imitation, "_teacher", lambda *a: Labels())
    monkeypatch.setattr(imitation, "_fit", recording_fit)
    kwargs = {"max_episode_steps": 5}
    spec = Imitation.from_dict({**SMALL, "settled_weight": 4.0, "settled_after": 0.025})
    taught = imitate(_model(), spec, ENV, kwargs, seed=3)
    steps = np.arange(spec.rounds * spec.steps) % 5
    assert np.allclose(taught.since_reset, np.repeat(steps * 0.01, spec.envs))
    assert given[0].dtype == np.float32
    assert given[1].tolist() == np.where(taught.since_reset >= 0.025, 4.0, 1.0).tolist()
    assert given[0].tolist() == given[1][:len(given[0])].tolist()
    given.clear()
    imitate(_model(), Imitation.from_dict(SMALL), ENV, kwargs, seed=3)
    assert given == [None, None]


def test_the_cosine_schedule_anneals_each_fit_from_the_rate_to_zero(monkeypatch):
    """fit_rates: none for the constant schedule (Adam's rate untouched: the fit as before);
    for cosine one rate a minibatch step, from learning_rate down to near 0; and the fit
    runs each step at its rate."""
    import torch as th

    import training.imitation as imitation

    assert fit_rates(Imitation.from_dict({}), 1000) is None
    spec = Imitation.from_dict({"epochs": 3, "batch_size": 100, "lr_schedule": "cosine",
                                "learning_rate": 2e-3})
    rates = fit_rates(spec, 1050)  # 11 minibatches an epoch, the last of 50 pairs
    assert len(rates) == 33 and rates[0] == 2e-3
    assert np.all(np.diff(rates) < 0) and 0 < rates[-1] < 1e-5
    assert np.isclose(rates[len(rates) // 2 + 1], 1e-3, rtol=0.1)  # half way: half
    seen = []
    step = th.optim.Adam.step

    def recording_step(self, *args, **kwargs):
        seen.append(self.param_groups[0]["lr"])
        return step(self, *args, **kwargs)

    monkeypatch.setattr(th.optim.Adam, "step", recording_step)
    model = _model()
    n_obs = model.observation_space.shape[0]
    obs = np.random.default_rng(0).normal(size=(1050, n_obs)).astype(np.float32)
    labels = np.zeros((1050, 2), dtype=np.float32)
    imitation._fit(model.policy, obs, labels, spec, th.Generator().manual_seed(0))
    assert seen == rates.tolist()


def test_label_every_labels_every_kth_step_and_the_teacher_flies_its_plan_between(monkeypatch):
    """label_every 3: a pair every third step of each row (its time since reset kept), the
    teacher planning at those steps alone and flying its last plan (``planned``) in round
    0 between them; from round 1 the student flies every step, labelled every third."""
    import training.imitation as imitation

    calls = []

    class Labels:
        def act(self, obs, batch):
            calls.append(("act", int(batch.steps[0])))
            return np.full((len(obs), 2), 0.5, dtype=np.float32)

        def planned(self, batch):
            calls.append(("planned", int(batch.steps[0])))
            return np.full((batch.n, 2), -0.5, dtype=np.float32)

    monkeypatch.setattr(imitation, "_teacher", lambda *a: Labels())
    spec = Imitation.from_dict({**SMALL, "label_every": 3, "steps": 10})
    taught = imitate(_model(), spec, ENV, {}, seed=3)
    kinds = [k for k, _ in calls]
    assert calls[:10] == [("act" if t % 3 == 0 else "planned", t) for t in range(10)]
    assert kinds[10:] == ["act"] * 4 and [t for _, t in calls[10:]] == [10, 13, 16, 19]
    assert taught.observations.shape[0] == 2 * 4 * spec.envs
    assert np.allclose(taught.since_reset,
                       np.repeat([0, 0.03, 0.06, 0.09, 0.1, 0.13, 0.16, 0.19], spec.envs))
    assert np.all(taught.actions == 0.5) and [r["pairs"] for r in taught.rows] == [12, 24]


def test_the_weighted_cloning_loss_is_the_mean_over_the_weighted_pairs():
    """Equal weights give the plain loss; a pair weighted k counts as k copies of it."""
    import torch as th


    model = _model()
    obs, labels = _pairs(6)
    set_statistics(model.policy, obs)
    obs, labels = th.as_tensor(obs), th.as_tensor(labels)
    with th.no_grad():
        _check_weighted_loss(model, obs, labels)


def _check_weighted_loss(model, obs, labels):
    import torch as th

    from training.imitation import cloning_loss

    plain = float(cloning_loss(model.policy, obs, labels))
    assert np.isclose(float(cloning_loss(model.policy, obs, labels, th.full((6,), 3.0))), plain,
                      rtol=1e-6)
    twice = [0, 0, 1, 2, 3, 4, 5]
    weighted = cloning_loss(model.policy, obs, labels, th.tensor([2.0, 1, 1, 1, 1, 1]))
    assert np.isclose(float(weighted),
                      float(cloning_loss(model.policy, obs[twice], labels[twice])), rtol=1e-6)


def test_the_stride_variant_is_the_default_recipe_but_for_its_rows_and_stride():
    default, stride = variant_configs("mpc-imitation-long-pitch30",
                                      "mpc-imitation-long-pitch30-stride4")
    assert stride.imitation == {**default.imitation, "envs": 128, "label_every": 4}
    assert replace(stride, variant=default.variant, imitation=default.imitation) == default
    # the longer recipe with the stride: the stride variant but for its rounds, the longer
    # recipe but for its rows and stride
    longer, longer_stride = variant_configs("mpc-imitation-rounds10-pitch30",
                                            "mpc-imitation-rounds10-pitch30-stride4")
    assert longer_stride.imitation == {**stride.imitation, "rounds": 10}
    assert longer_stride.imitation == {**longer.imitation, "envs": 128, "label_every": 4}
    assert replace(longer_stride, variant=stride.variant, imitation=stride.imitation) == stride


@pytest.mark.parametrize("variant, changed", [
    ("mpc-imitation-long-pitch30-cosine", {"lr_schedule": "cosine"}),
    ("mpc-imitation-long-pitch30-settled", {"settled_weight": 4.0, "settled_after": 2.0})])
def test_a_fit_variant_is_the_default_recipe_but_for_its_fit(variant, changed):
    """The cosine schedule and the settled weighting change the fit alone."""
    default, other = variant_configs("mpc-imitation-long-pitch30", variant)
    assert other.imitation == {**default.imitation, **changed}
    assert replace(other, variant=default.variant, imitation=default.imitation) == default


def test_the_longer_annealed_recipe_is_the_exact_teachers_annealed_recipe_but_for_its_rounds():
    """The longer recipe's rounds with annealed fits: the longer recipe but for the
    schedule, the six-round annealed recipe of the exact teacher but for the rounds."""
    annealed, longer, both = variant_configs("mpc-imitation-long-pitch30-cosine",
                                             "mpc-imitation-rounds10-pitch30",
                                             "mpc-imitation-rounds10-pitch30-cosine")
    assert annealed.imitation["lr_schedule"] == "cosine"
    assert both.imitation == {**annealed.imitation, "rounds": 10}
    assert both.imitation == {**longer.imitation, "lr_schedule": "cosine"}
    assert replace(both, variant=annealed.variant, imitation=annealed.imitation) == annealed


def test_the_rk5_variant_is_the_longer_annealed_recipe_but_for_its_teachers_prediction():
    longer, rk5 = variant_configs("mpc-imitation-rounds10-pitch30-cosine",
                                  "mpc-imitation-rounds10-pitch30-cosine-rk5")
    teacher = {**longer.imitation["teacher_kwargs"], "prediction_substeps": 5}
    assert rk5.imitation == {**longer.imitation, "teacher_kwargs": teacher}
    assert replace(rk5, variant=longer.variant, imitation=longer.imitation) == longer


def test_the_default_is_the_exact_teachers_recipe_taught_by_the_rk5_teacher():
    """What `python train.py` trains: the six annealed rounds of the exact teacher's
    recipe with the teacher predicting in 2 ms steps, so its students are the first six
    rounds of the rk5 variant's (a round's schedule is its own fit's)."""
    default, exact, rk5 = variant_configs(command_line_variant(None, None, "semi-active"),
                                          "mpc-imitation-long-pitch30-cosine",
                                          "mpc-imitation-rounds10-pitch30-cosine-rk5")
    assert default.variant == "mpc-imitation-long-pitch30-cosine-rk5"
    teacher = {**exact.imitation["teacher_kwargs"], "prediction_substeps": 5}
    assert default.imitation == {**exact.imitation, "teacher_kwargs": teacher}
    assert default.imitation == {**rk5.imitation, "rounds": 6}
    assert replace(default, variant=exact.variant, imitation=exact.imitation) == exact


def test_the_raw_inputs_ablation_needs_no_scaling():
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", SB3VecEnv(gym.make_vec(ENV, num_envs=2)), n_steps=16,
                batch_size=16, seed=0, device="cpu")
    rows, *_ = imitate(model, Imitation.from_dict({**SMALL, "rounds": 1, "inputs": "raw"}), ENV,
                   {}, seed=1)
    assert rows[0]["pairs"] == 36 and np.isfinite(rows[0]["loss"])


def test_the_symlog_inputs_resolve_small_motions_and_are_set_and_saved(tmp_path):
    import torch as th
    from stable_baselines3 import PPO

    from nes_env.sb3.acting import deterministic_actor

    model = PPO("MlpPolicy", SB3VecEnv(gym.make_vec(ENV, num_envs=2)), n_steps=16,
                batch_size=16, seed=0, device="cpu",
                policy_kwargs={"features_extractor_class": SymlogStandardized})
    ext = model.policy.features_extractor
    assert ext.features_dim == 20  # the 10 standardised entries and their logarithms
    rows, *_ = imitate(model, Imitation.from_dict({**SMALL, "rounds": 1, "inputs": "symlog"}),
                   ENV, {}, seed=1)
    assert rows[0]["pairs"] == 36 and np.isfinite(rows[0]["loss"])
    assert ext.scale.numpy().min() > 0.0 and not np.all(ext.scale.numpy() == 1.0)
    # 1e-3 of the scale either side of the centre: inputs of ±1e-3, logarithms of ±log 2
    centre, scale = ext.centre.numpy(), ext.scale.numpy()
    obs = th.as_tensor(np.stack([centre + 1e-3 * scale, centre - 1e-3 * scale]))
    f = ext(obs).detach().numpy()
    assert np.allclose(f[:, :10], [[1e-3] * 10, [-1e-3] * 10], atol=1e-5)
    assert np.allclose(f[:, 10:], [[np.log(2.0)] * 10, [-np.log(2.0)] * 10], atol=1e-3)
    model.save(tmp_path / "m.zip")
    back = PPO.load(tmp_path / "m.zip", device="cpu")
    assert isinstance(back.policy.features_extractor, SymlogStandardized)
    probe = obs.numpy().astype(np.float32)
    assert np.array_equal(deterministic_actor(back)(probe), deterministic_actor(model)(probe))
    with pytest.raises(ValueError, match="resolution"):
        SymlogStandardized(model.observation_space, resolution=0.0)


def test_the_symlog_variant_is_the_long_recipe_but_for_its_inputs():
    long, symlog = variant_configs("mpc-imitation-long", "mpc-imitation-long-symlog")
    assert symlog.imitation == {**long.imitation, "inputs": "symlog"}
    assert replace(symlog, variant=long.variant, imitation=long.imitation) == long


def test_the_samples256_variant_is_mpc_imitation_but_for_its_teacher():
    short, better = variant_configs("mpc-imitation", "mpc-imitation-samples256")
    assert better.imitation == {**short.imitation, "teacher_kwargs": {"samples": 256}}
    assert replace(better, variant=short.variant, imitation=short.imitation) == short


def test_the_envelope_variant_is_the_long_recipe_but_for_where_it_is_taught():
    long, wider = variant_configs("mpc-imitation-long", "mpc-imitation-long-envelope")
    assert wider.env_kwargs == {**long.env_kwargs, "speed_range": [16.5, 20.0],
                                "turbulence": "dryden"}
    assert long.env_kwargs["speed_range"] == [17.0, 19.5] and "turbulence" not in long.env_kwargs
    assert replace(wider, variant=long.variant, env_kwargs=long.env_kwargs) == long


@pytest.mark.parametrize("variant, changed", [
    ("mpc-imitation-long-speeds", {"speed_range": [16.5, 20.0]}),
    ("mpc-imitation-long-turbulence", {"turbulence": "dryden"}),
    ("mpc-imitation-long-turbulence-gust", {"turbulence": "dryden", "observe_gust": True})])
def test_the_envelope_ingredients_are_tried_apart(variant, changed):
    long, apart = variant_configs("mpc-imitation-long", variant)
    assert apart.env_kwargs == {**long.env_kwargs, **changed}
    assert replace(apart, variant=long.variant, env_kwargs=long.env_kwargs) == long


def test_the_edge_variant_is_the_long_recipe_but_for_where_some_rows_are_taught():
    long, edge = variant_configs("mpc-imitation-long", "mpc-imitation-long-edge")
    assert edge.imitation == {**long.imitation, "edge_envs": 8,
                              "edge_speed_range": [19.5, 20.0]}
    assert replace(edge, variant=long.variant, imitation=long.imitation) == long
    assert Imitation.from_dict(edge.imitation).as_dict() == edge.imitation  # round trip
    longer = build_config(algo=None, env="semi-active", seed=0, device="cpu", timesteps=None,
                          n_envs=None, quick=False, variant="mpc-imitation-long-edge-20s")
    assert longer.imitation == {**edge.imitation, "edge_episode_steps": 2000}
    assert replace(longer, variant=edge.variant, imitation=edge.imitation) == edge
    windy = build_config(algo=None, env="semi-active", seed=0, device="cpu", timesteps=None,
                         n_envs=None, quick=False, variant="mpc-imitation-long-edge-turbulence")
    assert windy.imitation == {**edge.imitation, "edge_env_kwargs": {
        "turbulence": "dryden", "turbulence_intensity": 1.0}}
    assert replace(windy, variant=edge.variant, imitation=edge.imitation) == edge
    assert Imitation.from_dict(windy.imitation).as_dict() == windy.imitation  # round trip


def test_the_edge_rows_fly_at_their_speeds_with_their_own_teacher(monkeypatch):
    """edge_envs rows fly their own env at edge_speed_range, labelled by their own teacher
    (seeded apart); the others fly the run's env; the pairs keep the rows' order."""
    import training.imitation as imitation
    from nes_env.tasks.config import EnvConfig
    from nes_env.tasks.observation import observation_layout

    made = []

    class Labels:
        def __init__(self, spec, env_id, env_kwargs, seed):
            made.append((env_kwargs, seed))

        def act(self, obs, batch):
            return np.zeros((len(obs), 2), dtype=np.float32)

    monkeypatch.setattr(imitation, "_teacher", Labels)
    run = {"speed_range": [17.0, 17.5]}
    spec = Imitation.from_dict({**SMALL, "envs": 4, "edge_envs": 1,
                                "edge_speed_range": [19.9, 20.0]})
    taught = imitate(_model(), spec, ENV, run, seed=7)
    assert made == [(run, 7), ({"speed_range": [19.9, 20.0]}, 7 + imitation.EDGE_SEED_OFFSET)]
    # edge_env_kwargs: those rows' env (and teacher) take them on top of the run's, alone
    made.clear()
    windy = Imitation.from_dict({**spec.as_dict(), "edge_env_kwargs": {"turbulence": "dryden"}})
    imitate(_model(), windy, ENV, run, seed=7)
    assert made == [(run, 7), ({"speed_range": [19.9, 20.0], "turbulence": "dryden"},
                               7 + imitation.EDGE_SEED_OFFSET)]
    # keywords that would feed the student another observation: refused before a flight
    sensed = Imitation.from_dict({**spec.as_dict(), "edge_env_kwargs": {"observation": "sensors"}})
    with pytest.raises(ParameterError, match=r"^imitation.edge_env_kwargs .*keep the run's "
                                             r"observation"):
        imitate(_model(), sensed, ENV, run, seed=7)
    ratio = [e.name for e in observation_layout(EnvConfig())].index("speed_ratio")
    speeds = taught.observations[:, ratio].reshape(spec.rounds * spec.steps, 4)
    assert speeds[:, 3].min() >= speeds[:, :3].max() * 19.9 / 17.5 * (1 - 1e-6)
    assert speeds[:, 3].max() <= speeds[:, :3].min() * 20.0 / 17.0 * (1 + 1e-6)


def test_the_edge_rows_fly_their_own_episode_length_across_rounds(monkeypatch):
    """edge_episode_steps: the edge rows' episodes end at that step count (their terminal
    cost counted to it), the run's rows keep the time limit, and a row flies on from one
    round into the next."""
    import training.imitation as imitation

    steps_seen = {}

    class Labels:
        def __init__(self, spec, env_id, env_kwargs, seed):
            self.key = "edge" if "horizon_steps" in env_kwargs else "run"
            steps_seen[self.key] = []
            assert env_kwargs.get("horizon_steps") in (None, 5)

        def act(self, obs, batch):
            steps_seen[self.key].append(batch.steps.copy())
            return np.zeros((len(obs), 2), dtype=np.float32)

    monkeypatch.setattr(imitation, "_teacher", Labels)
    spec = Imitation.from_dict({**SMALL, "envs": 3, "edge_envs": 1, "steps": 12,
                                "edge_speed_range": [19.0, 19.5], "edge_episode_steps": 5})
    imitate(_model(), spec, ENV, {}, seed=3)
    run, edge = (np.array(steps_seen[k]) for k in ("run", "edge"))
    assert run[:, 0].tolist() == list(range(spec.rounds * spec.steps))  # on across rounds
    assert edge[:, 0].tolist() == [t % 5 for t in range(spec.rounds * spec.steps)]


@pytest.mark.parametrize("bad, name", [
    ({"rounds": 0}, "imitation.rounds"), ({"envs": 10_000}, "imitation.envs"),
    ({"teacher": "oracle"}, "imitation.teacher"), ({"speed": 1}, "imitation"),
    ({"learning_rate": -1.0}, "imitation.learning_rate"),
    ({"rounds": 50, "envs": 1024, "steps": 1000}, "imitation"),
    ({"teacher_kwargs": [1]}, "imitation.teacher_kwargs"),
    *[({"teacher_kwargs": kwargs}, "imitation.teacher_kwargs")
      for kwargs in ({"samples": 3}, {"bogus": 1}, {"seed": 1}, {"env_kwargs": {}},
                     {"objective": {"speed": 18.0}}, {"objective": {"pitch_weight": -1.0}})],
    ({"inputs": "log"}, "imitation.inputs"),
    ({"settled_weight": 0.0}, "imitation.settled_weight"),
    ({"settled_weight": float("nan")}, "imitation.settled_weight"),
    ({"settled_after": -1.0}, "imitation.settled_after"),
    ({"label_every": 0}, "imitation.label_every"),
    ({"lr_schedule": "linear"}, "imitation.lr_schedule"),
    ({"rounds": 50, "envs": 1024, "steps": 1000, "label_every": 10}, "imitation"),
    ({"edge_envs": 8}, "imitation.edge_speed_range"),
    ({"edge_speed_range": [19.5, 20.0]}, "imitation.edge_speed_range"),
    ({"envs": 8, "edge_envs": 8, "edge_speed_range": [19.5, 20.0]}, "imitation.edge_envs"),
    ({"edge_envs": 2, "edge_speed_range": [20.0, 19.5]}, "imitation.edge_speed_range"),
    ({"edge_envs": 2, "edge_speed_range": [19.5, 200.0]}, "imitation.edge_speed_range"),
    ({"edge_episode_steps": 2000}, "imitation.edge_episode_steps"),
    ({"edge_envs": 2, "edge_speed_range": [19.5, 20.0], "edge_episode_steps": 0},
     "imitation.edge_episode_steps"),
    ({"edge_env_kwargs": {"turbulence": "dryden"}}, "imitation.edge_env_kwargs"),
    *[({"edge_envs": 2, "edge_speed_range": [19.5, 20.0], "edge_env_kwargs": kwargs},
       "imitation.edge_env_kwargs")
      for kwargs in ({}, [1], {"turbulence": "hurricane"}, {"bogus": 1},
                     {"turbulence_intensity": -1.0}, {"speed_range": [17.0, 18.0]},
                     {"horizon_steps": 2000})]])
def test_bad_imitation_settings_are_one_line(bad, name):
    with pytest.raises(ParameterError) as err:
        Imitation.from_dict(bad)
    assert str(err.value).startswith(f"{name} ")
    assert "\n" not in str(err.value)
    assert MAX_PAIRS >= 4 * 32 * 1000  # the shipped variant fits


def test_the_variant_resolves_and_is_refused_where_it_means_nothing(tmp_path):
    cfg = build_config(algo=None, env="semi-active", seed=0, device="cpu", timesteps=None,
                       n_envs=None, quick=False, variant="mpc-imitation")
    assert cfg.imitation["teacher"] == "mpc" and cfg.imitation["rounds"] >= 2
    assert cfg.n_timesteps == 0
    quick = build_config(algo=None, env="semi-active", seed=0, device="cpu", timesteps=None,
                         n_envs=None, quick=True, variant="mpc-imitation")
    assert quick.imitation["steps"] * quick.imitation["envs"] < 1000
    # refused before anything runs: an LSTM agent has no Gaussian-mean actor to fit, and
    # with an asymmetric critic the student would not be the actor of the observation alone
    for algo, entry, refusal in [
            ("ppo_lstm", "policy: MlpLstmPolicy", r"^algo = 'ppo_lstm on the semi-active env'"),
            ("ppo", "frame_stack: 2\n  privileged_critic: true",
             r"^privileged_critic = True is invalid")]:
        (tmp_path / f"{algo}.yml").write_text(
            f"nes_env/AirfoilNES-v1:\n  n_envs: 2\n  n_timesteps: 100\n  {entry}\n"
            "  imitation: {rounds: 2}\n")
        with pytest.raises(ParameterError, match=refusal):
            build_config(algo=algo, env="semi-active", seed=0, device="cpu",
                         timesteps=None, n_envs=None, quick=False, hyperparams_dir=tmp_path)
    # the memory variants taught by the MPC: the student is fed its stack of 8
    # (the -long ones taught as mpc-imitation-long: one ingredient changed, the rounds)
    rounds = {v: build_config(algo=None, env="semi-active", seed=0, device="cpu",
                              timesteps=None, n_envs=None, quick=False,
                              variant=v).imitation["rounds"]
              for v in ("mpc-imitation", "mpc-imitation-long")}
    for name, taught in [("sensors-memory-imitation", "mpc-imitation"),
                         ("noisy-memory-imitation", "mpc-imitation"),
                         ("robust-memory-imitation", "mpc-imitation"),
                         ("sensors-memory-imitation-long", "mpc-imitation-long"),
                         ("noisy-memory-imitation-long", "mpc-imitation-long")]:
        cfg = build_config(algo=None, env="semi-active", seed=0, device="cpu",
                           timesteps=None, n_envs=None, quick=False, variant=name)
        assert cfg.frame_stack == 8 and cfg.imitation["rounds"] == rounds[taught]
        assert cfg.env_kwargs["observation"] == "sensors" and cfg.n_timesteps == 0
        noisy = not name.startswith("sensors")
        assert (cfg.env_kwargs.get("sensor_noise", 0.0), cfg.env_kwargs.get(
            "observation_delay", 0)) == ((0.01, 1) if noisy else (0.0, 0))
    assert rounds == {"mpc-imitation": 3, "mpc-imitation-long": 6}
    # the rounds' ablation: mpc-imitation-long but for the number of rounds
    long, ten = variant_configs("mpc-imitation-long", "mpc-imitation-rounds10")
    assert ten.imitation == {**long.imitation, "rounds": 10}
    assert replace(ten, variant=long.variant, imitation=long.imitation) == long
    # the memory-depth ablation: sensors-memory-imitation-long but for the stack's length
    eight, sixteen = variant_configs("sensors-memory-imitation-long",
                                     "sensors-memory16-imitation-long")
    assert (eight.frame_stack, sixteen.frame_stack) == (8, 16)
    assert replace(sixteen, variant=eight.variant, frame_stack=8) == eight
    # memory for the full-state student: mpc-imitation-long but for the stack of 8
    long, memory = variant_configs("mpc-imitation-long", "mpc-imitation-long-memory")
    assert memory.frame_stack == 8 and "observation" not in memory.env_kwargs
    assert replace(memory, variant=long.variant, frame_stack=long.frame_stack) == long
    # the teacher's objective: mpc-imitation-long but for the pitch term's weight in its plans
    long, pitch = variant_configs("mpc-imitation-long", "mpc-imitation-long-pitch30")
    assert pitch.imitation == {**long.imitation,
                               "teacher_kwargs": {"objective": {"pitch_weight": 30.0}}}
    assert replace(pitch, variant=long.variant, imitation=long.imitation) == long
    # more rounds with the aimed teacher: mpc-imitation-long-pitch30 but for the rounds, and
    # mpc-imitation-rounds10 but for the teacher's objective
    rounds, rounds_pitch = variant_configs("mpc-imitation-rounds10",
                                           "mpc-imitation-rounds10-pitch30")
    assert rounds_pitch.imitation == {**pitch.imitation, "rounds": 10}
    assert rounds_pitch.imitation == {**rounds.imitation,
                                      "teacher_kwargs": {"objective": {"pitch_weight": 30.0}}}
    assert replace(rounds_pitch, variant=pitch.variant, imitation=pitch.imitation) == pitch
    quick = build_config(algo=None, env="semi-active", seed=0, device="cpu", timesteps=None,
                         n_envs=None, quick=True, variant="mpc-imitation-long-pitch30")
    assert quick.imitation["teacher_kwargs"] == {  # a smoke run's small teacher, the same aim
        "objective": {"pitch_weight": 30.0}, "samples": 16, "horizon": 0.1}
    # the network-size ablation: mpc-imitation-long but for the actor's width
    long, wide = variant_configs("mpc-imitation-long", "mpc-imitation-long-wide")
    wide_kwargs, long_kwargs = (c.algo_kwargs.pop("policy_kwargs") for c in (wide, long))
    assert wide_kwargs == {**long_kwargs, "net_arch": {"pi": [256, 256], "vf": [64, 64]}}
    assert long_kwargs["net_arch"]["pi"] == [64, 64]
    assert replace(wide, variant=long.variant) == long


@pytest.mark.slow
def test_train_py_teaches_then_fine_tunes_and_reports(tmp_path):
    import csv
    import json

    from nes_env.cli.train import main

    run = tmp_path / "run"
    assert main(["--quick", "--variant", "mpc-imitation-ppo", "--no-progress", "--run-dir",
                 str(run)]) == 0
    rows = list(csv.DictReader((run / "imitation.csv").open()))
    assert [r["flown_by"] for r in rows] == ["teacher", "student"]
    evals = list(csv.DictReader((run / "evaluations.csv").open()))
    assert evals[0]["timesteps"] == "0"  # the taught model was a candidate for the best
    assert (run / "checkpoints" / "model_0_steps.zip").exists()
    from training.rundir import run_outputs

    assert run / "imitation.csv" in run_outputs(run)  # removed by --overwrite as train.py's
    results = json.loads((run / "results.json").read_text())
    assert json.loads((run / "config.json").read_text())["imitation"]["rounds"] == 2
    assert results["rl"]["n"] == 24  # the test suite, evaluated as any run is
    # the student's disagreement with its teacher beside the labels' own noise, per phase
    out = tmp_path / "agreement.json"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "teacher_agreement.py"),
                           "--out", str(out), "--policies", str(run),
                           str(run / "imitation" / "round0.zip"), "--envs", "2", "--steps",
                           "30", "--transient", "0.1"], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads(out.read_text())
    labels = [r["label"] for r in doc["rows"]]
    assert labels[0].endswith("/run") and labels[1] == labels[0] + "@round0"
    for row in doc["rows"]:
        assert row["teacher_kwargs"] == {"samples": 16, "horizon": 0.1}  # the run's teacher
        phases = [row[p]["pairs"] for p in ("all", "transient", "settled")]
        assert phases == [60, 20, 40]  # 2 rows of 30 steps, the first 10 of each transient
        whole = row["all"]
        assert whole["ratio"] == whole["student_error"]["mean"] / whole["label_noise"]["mean"]


def _ppo(seed=0, **kwargs):
    from stable_baselines3 import PPO

    venv = SB3VecEnv(gym.make_vec(ENV, num_envs=2))
    return PPO("MlpPolicy", venv, n_steps=16, batch_size=16, n_epochs=2, seed=seed,
               device="cpu", learning_rate=1e-3,
               policy_kwargs={"features_extractor_class": Standardized}, **kwargs)


def _pairs(n=64):
    obs = np.random.default_rng(1).normal(0.0, 0.1, (n, 10)).astype(np.float32)
    return obs, np.full((n, 2), 0.7, dtype=np.float32)  # a teacher that says 0.7 always


def _actor(model):
    from training.imitation import actor_parameters

    ps = [*actor_parameters(model.policy), model.policy.log_std]
    return np.concatenate([p.detach().numpy().ravel() for p in ps])


def _critic(model):
    ps = [*model.policy.mlp_extractor.value_net.parameters(),
          *model.policy.value_net.parameters()]
    return np.concatenate([p.detach().numpy().ravel() for p in ps])


def test_the_critic_warms_up_with_the_taught_actor_frozen_then_both_train():
    from training.callbacks import TaughtFineTuning

    model = _ppo()
    actor, critic = _actor(model), _critic(model)
    obs, labels = _pairs()
    # two rollouts of 32 steps: both updates fit the critic alone
    model.learn(64, callback=TaughtFineTuning(2, 0, obs, labels, 16, seed=0))
    assert np.array_equal(_actor(model), actor)
    assert not np.array_equal(_critic(model), critic)
    assert all(p.requires_grad for p in model.policy.parameters())  # handed back unfrozen
    # resumed (a new callback, counting from step 0): the third update moves the actor
    model.learn(32, callback=TaughtFineTuning(2, 0, obs, labels, 16, seed=0),
                reset_num_timesteps=False)
    assert not np.array_equal(_actor(model), actor)


def test_cloning_steps_keep_the_actor_near_its_teacher_and_reproduce():
    import torch as th

    from training.callbacks import TaughtFineTuning
    from training.imitation import cloning_loss

    obs, labels = _pairs()

    def fine_tuned(steps):
        model = _ppo(seed=3)
        model.learn(96, callback=TaughtFineTuning(0, steps, obs, labels, 16, seed=0))
        with th.no_grad():
            return model, float(cloning_loss(model.policy, th.as_tensor(obs),
                                             th.as_tensor(labels)))

    _, plain_loss = fine_tuned(0)
    kept, kept_loss = fine_tuned(20)
    assert kept_loss < 0.5 * plain_loss  # pulled toward 0.7 after each of 3 updates
    again, again_loss = fine_tuned(20)
    assert again_loss == kept_loss and np.array_equal(_actor(again), _actor(kept))


def test_a_resumed_run_with_cloning_steps_reads_its_pairs_back(tmp_path):
    from training.run import PAIRS_FILE, _fine_tuning

    cfg = build_config(algo=None, env="semi-active", seed=0, device="cpu", timesteps=None,
                       n_envs=None, quick=False, variant="mpc-imitation-long-ppo")
    assert (cfg.imitation["critic_warmup"], cfg.imitation["cloning_steps"]) == (50, 40)
    assert cfg.n_timesteps == 1_000_000 and cfg.eval_freq == 250_000  # the variant's own
    long = build_config(algo=None, env="semi-active", seed=0, device="cpu", timesteps=None,
                        n_envs=None, quick=False, variant="mpc-imitation-long")
    assert _fine_tuning(long, tmp_path, None) == []  # plain: no callback, no pairs needed
    with pytest.raises(ParameterError, match=r"^resume = .*pairs\.npz.* the teacher's pairs"):
        _fine_tuning(cfg, tmp_path, None)
    obs, labels = _pairs()
    (tmp_path / "imitation").mkdir()
    np.savez(tmp_path / PAIRS_FILE, observations=obs, actions=labels)
    (callback,) = _fine_tuning(cfg, tmp_path, None)
    assert np.array_equal(callback.observations, obs) and callback.cloning_steps == 40
    quick = build_config(algo=None, env="semi-active", seed=0, device="cpu", timesteps=None,
                         n_envs=None, quick=True, variant="mpc-imitation-long-ppo")
    assert (quick.imitation["critic_warmup"], quick.imitation["cloning_steps"]) == (2, 4)


@pytest.mark.parametrize("bad, name", [({"critic_warmup": -1}, "imitation.critic_warmup"),
                                       ({"cloning_steps": 10**6}, "imitation.cloning_steps")])
def test_bad_fine_tuning_settings_are_one_line(bad, name):
    with pytest.raises(ParameterError, match=f"^{name} "):
        Imitation.from_dict(bad)
