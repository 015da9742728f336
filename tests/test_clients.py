"""Clients nobody here wrote, used as their users use them: rl_zoo3 with the project's
hyperparameter files, sb3-contrib algorithms, Gymnasium's vector wrappers."""

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium.vector import AutoresetMode

import nes_env  # noqa: F401  (registers the ids)
from baselines import resolve_policy
from baselines.configs import named_config
from nes_env.evaluation.evaluate import evaluate
from nes_env.sb3.models import algorithm_of

HYPERPARAMS = Path(__file__).parents[1] / "training" / "hyperparams"


def _zoo(*args, cwd):
    env = {**os.environ, "SB3_LOGDIR": str(cwd)}  # not SB3's default /tmp/SB3-<date>
    proc = subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True,
                          timeout=600, cwd=cwd, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


@pytest.mark.slow
@pytest.mark.parametrize("algo,params", [
    ("ppo", ["n_envs:2", "n_steps:64", "batch_size:64", "n_epochs:1"]),
    ("tqc", ["n_envs:1", "learning_starts:64", "batch_size:32"]),
    ("ppo_lstm", ["n_envs:2", "n_steps:64", "batch_size:64", "n_epochs:1"]),
    ("ppo", ["n_envs:2", "n_steps:64", "batch_size:64", "n_epochs:1", "frame_stack:4"]),
])
def test_rl_zoo3_trains_and_enjoys_with_the_project_files(tmp_path, algo, params):
    """The hyperparameter files load in rl_zoo3 as they are; the zoo's run is then
    evaluated through the protocol from its experiment folder (env keywords and
    normalisation read from it)."""
    logs = tmp_path / "logs"
    _zoo("rl_zoo3.train", "--algo", algo, "--env", "nes_env/AirfoilNES-v1", "--gym-packages",
         "nes_env", "-conf", str(HYPERPARAMS / f"{algo}.yml"), "-n", "256", "--eval-freq",
         "-1", "-f", str(logs), "--seed", "0", "--vec-env", "dummy", "--verbose", "0",
         "-params", *params, cwd=tmp_path)
    _zoo("rl_zoo3.enjoy", "--algo", algo, "--env", "nes_env/AirfoilNES-v1", "--gym-packages",
         "nes_env", "-f", str(logs), "--exp-id", "1", "-n", "150", "--no-render",
         "--deterministic", cwd=tmp_path)
    folder = logs / algo / "nes_env-AirfoilNES-v1_1"
    model = folder / "nes_env-AirfoilNES-v1.zip"
    assert algorithm_of(model) == algo
    resolved = resolve_policy(folder)  # its memory too: a stack or an LSTM, from the folder
    stack = next((p.split(":")[1] for p in params if p.startswith("frame_stack")), None)
    assert getattr(resolved.policy, "n_stack", None) == (int(stack) if stack else None)
    assert getattr(resolved.policy, "stateful", False) == (algo == "ppo_lstm" or bool(stack))
    ev = evaluate(resolved, "test")
    assert ev.kind == "semi-active" and ev.aggregate["n"] == 24 and ev.note == ""
    # the zoo's own zip inside its experiment folder is read with that folder's task
    inside = evaluate(resolve_policy(model), "test")
    assert inside.note == "" and inside.as_dict()["aggregate"] == ev.as_dict()["aggregate"]
    assert inside.env_id == "nes_env/AirfoilNES-v1" and inside.env_kwargs == ev.env_kwargs
    assert inside.as_dict()["env_kwargs"]["nes_location"] > 1.6  # the file's placement
    import shutil

    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(model, alone / "m.zip")  # a bare zip: says what it assumes
    bare = evaluate(resolve_policy(alone / "m.zip"), "test")
    assert "assumed" in bare.note and "no observation normalisation" in bare.note
    assert ("a frame stack" in bare.note) == bool(stack)


@pytest.mark.slow
def test_rl_zoo3_trains_both_design_versions_from_one_entry(tmp_path):
    """sac.yml gives v1 (gust preview) the v2 entry's hyperparameters by a YAML alias; the
    zoo trains both, and the v2 run (told the speed: a 4-entry observation) is evaluated
    through the protocol in its own task."""
    logs = tmp_path / "logs"
    for env_id in ("nes_env/AirfoilNESDesign-v2", "nes_env/AirfoilNESDesign-v1"):
        _zoo("rl_zoo3.train", "--algo", "sac", "--env", env_id, "--gym-packages", "nes_env",
             "-conf", str(HYPERPARAMS / "sac.yml"), "-n", "120", "--eval-freq", "-1", "-f",
             str(logs), "--seed", "0", "--vec-env", "dummy", "--verbose", "0", "-params",
             "learning_starts:40", "batch_size:32", cwd=tmp_path)
    v2 = resolve_policy(logs / "sac" / "nes_env-AirfoilNESDesign-v2_1")
    v1 = resolve_policy(logs / "sac" / "nes_env-AirfoilNESDesign-v1_1")
    assert (v2.kind, v2.env_id, v1.env_id) == ("design", "nes_env/AirfoilNESDesign-v2",
                                               "nes_env/AirfoilNESDesign-v1")
    ev = evaluate(v2, "test")
    assert ev.kind == "design" and ev.aggregate["n"] == 24 and ev.note == ""


def test_hyperparameter_files_place_the_nes_where_the_best_passive_design_is():
    """The zoo cannot expand a configuration name, so the files spell the placement out:
    it must stay equal to the shipped optimized-passive configuration."""
    nes = named_config("optimized-passive")["nes"]
    for path in HYPERPARAMS.glob("*.yml"):
        doc = yaml.safe_load(path.read_text())
        kw = doc["nes_env/AirfoilNES-v1"]["env_kwargs"]
        assert (kw["nes_mass_ratio"], kw["nes_location"], kw["nes_stiffness"],
                kw["nes_damping"]) == (nes.mass_ratio, nes.location, nes.k_n2, nes.C_y2), path
        for env_id, entry in doc.items():  # zoo entries hold only zoo and algorithm keys
            if env_id != "train.py":
                assert not {"eval_freq", "checkpoint_freq", "quick", "variants",
                            "nes_from"} & set(entry), (path, env_id)


@pytest.mark.parametrize("wrapper", ["NormalizeObservation", "FlattenObservation",
                                     "DtypeObservation", "RecordEpisodeStatistics",
                                     "NormalizeReward", "ClipReward"])
def test_gymnasium_vector_wrappers_run_on_the_native_vector_env(wrapper):
    from gymnasium.wrappers import vector as vw

    venv = gym.make_vec("nes_env/AirfoilNES-v1", num_envs=3, max_episode_steps=40,
                        autoreset_mode=AutoresetMode.NEXT_STEP)
    args = {"DtypeObservation": (np.float64,), "ClipReward": (-1.0, 0.0)}.get(wrapper, ())
    env = getattr(vw, wrapper)(venv, *args)
    env.reset(seed=0)
    for _ in range(90):
        obs = env.step(np.zeros((3, 2), dtype=np.float32))[0]
    assert np.all(np.isfinite(obs)) and obs.shape[0] == 3


def test_native_next_step_mode_is_bit_for_bit_the_sync_vector_env():
    kw = {"speed_range": (18.5, 19.5), "gust_amplitude_range": (3.0, 5.0),
          "actuation": "ideal", "max_episode_steps": 60}
    native = gym.make_vec("nes_env/AirfoilNES-v1", num_envs=3,
                          autoreset_mode=AutoresetMode.NEXT_STEP, **kw)
    sync = gym.make_vec("nes_env/AirfoilNES-v1", num_envs=3, vectorization_mode="sync", **kw)
    assert native.metadata["autoreset_mode"] == sync.metadata["autoreset_mode"]
    a, _ = native.reset(seed=3)
    b, _ = sync.reset(seed=3)
    np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(250):
        act = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        x, y = native.step(act), sync.step(act)
        for k in range(4):
            np.testing.assert_array_equal(x[k], y[k])
        for key in ("reward_pitch", "actuator_work", "energy_store", "speed"):
            np.testing.assert_array_equal(x[4][key], y[4][key])
        ends += int((x[2] | x[3]).sum())
    assert ends >= 6  # terminations and truncations both happened and reset alike


def test_copies_made_mid_episode_continue_exactly():
    """copy.deepcopy and pickle carry the episode (state, generator, disturbance)."""
    import copy
    import pickle

    for env_id, kw in (("nes_env/AirfoilNES-v1", {"turbulence": "dryden"}),
                       ("nes_env/AirfoilNES-v0", {})):
        env = gym.make(env_id, **kw)
        env.reset(seed=4)
        env.action_space.seed(4)
        for _ in range(25):
            env.step(env.action_space.sample())
        copies = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
        actions = [env.action_space.sample() for _ in range(60)]
        ref = [env.step(a) for a in actions]
        for c in copies:
            out = [c.step(a) for a in actions]
            for (o1, r1, *_), (o2, r2, *_) in zip(ref, out, strict=True):
                np.testing.assert_array_equal(o1, o2)
                assert r1 == r2


def test_sb3_adapter_passes_each_sub_env_its_options_and_honours_indices():
    from nes_env.sb3.vec_env import SB3VecEnv

    venv = SB3VecEnv(gym.make_vec("nes_env/AirfoilNES-v1", num_envs=3))
    venv.set_options([{"speed": 17.5}, {"speed": 18.5}, {"speed": 19.0}])
    venv.reset()
    assert [i["speed"] for i in venv.reset_infos] == [17.5, 18.5, 19.0]
    starts = venv.env_method("episode_start", indices=[0, 2])
    assert [s.speed for s in starts] == [17.5, 19.0]
    assert len(venv.get_attr("num_envs", indices=[1])) == 1
    assert venv.env_method("render", indices=[0, 1]) == [None, None]  # called once
    with pytest.raises(ValueError, match="indices"):
        venv.set_attr("max_episode_steps", 10, indices=[1])
    venv.set_attr("max_episode_steps", 10)
    assert venv.venv.max_episode_steps == 10


def test_recordings_of_every_env_and_vectorisation_mode(tmp_path):
    from nes_env.recording import RecordEpisodes, RecordVectorEpisodes, list_recordings

    env = RecordEpisodes(gym.make("nes_env/AirfoilNESDesign-v1"), tmp_path / "design.rrd")
    env.reset(seed=0)
    env.step(np.zeros(4, dtype=np.float32))
    env.close()
    assert list_recordings(tmp_path / "design.rrd") == ["episode-0000-seed-0"]
    for mode, kw in (("sync", {"vectorization_mode": "sync"}),
                     ("next", {"autoreset_mode": AutoresetMode.NEXT_STEP})):
        venv = RecordVectorEpisodes(gym.make_vec("nes_env/AirfoilNES-v1", num_envs=2,
                                                 max_episode_steps=20, **kw),
                                    tmp_path / f"{mode}.rrd")
        venv.reset(seed=0)
        for _ in range(45):
            venv.step(np.zeros((2, 2), dtype=np.float32))
        venv.close()
        assert len(list_recordings(tmp_path / f"{mode}.rrd")) == 4
    with pytest.raises(ValueError, match="async"):
        RecordVectorEpisodes(gym.make_vec("nes_env/AirfoilNES-v1", num_envs=2,
                                          vectorization_mode="async"), tmp_path / "a.rrd")


def test_evaluation_recordings_hold_what_the_env_computed_in_turbulence(tmp_path):
    """The change penalty and the turbulent gust velocity are recorded as computed."""
    import json as _json

    from nes_env.recording import load_episode
    from nes_env.recording.writer import INFO_SERIES

    suite = tmp_path / "suite.json"
    suite.write_text(_json.dumps({"version": 1, "suites": {"x": [
        {"name": "a", "wing": "subcritical", "cs": 0.0, "speed": 18.0, "gust_amplitude": 1.0,
         "gust_length": 2.0, "duration": 1.0, "seed": 1,
         "turbulence": {"model": "von_karman", "intensity": 1.0, "scale": 30.0}}]}}))

    def wiggle(obs):
        return np.sin(30 * obs[:, :2]).astype(np.float32)

    ev = evaluate(wiggle, "x", suite_path=suite, keep_rollouts=True)
    ev.record(tmp_path / "ev.rrd")
    ep = load_episode(tmp_path / "ev.rrd", 0)
    r = ev.rollouts[0]
    for name in ("reward_change", "gust_velocity", "actuator_work", "aero_work"):
        np.testing.assert_allclose(ep["series"][INFO_SERIES[name]][1], r.info(name),
                                   rtol=1e-12, atol=1e-15)
    assert np.any(r.info("gust_velocity") != 0.0) and np.any(r.info("reward_change") != 0.0)


def test_the_thread_count_is_the_users_to_set():
    import nes_env as ne

    ne.set_num_threads(1)
    try:
        assert ne.get_num_threads() == 1
        venv = gym.make_vec("nes_env/AirfoilNES-v1", num_envs=512)
        venv.reset(seed=0)
        venv.step(np.zeros((512, 2), dtype=np.float32))
        import numba

        assert numba.get_num_threads() == 1
    finally:
        ne.set_num_threads(None)
    with pytest.raises(ValueError, match="num_threads"):
        ne.set_num_threads(0)


def test_each_batch_sets_numbas_count_in_the_thread_that_runs_it():
    """threads_for remembers what it gave numba per Python thread (numba's count is
    thread-local) and sets it again only when a batch needs another count."""
    import threading

    import numba

    import nes_env as ne
    from nes_env.threads import threads_for

    big = min(ne.get_num_threads(), 4096)
    assert threads_for(1, 10) == 1 and numba.get_num_threads() == 1
    assert threads_for(4096, 1000) == big and numba.get_num_threads() == big
    seen = []
    worker = threading.Thread(target=lambda: seen.append(
        (threads_for(1, 10), numba.get_num_threads())))
    worker.start()
    worker.join()
    assert seen == [(1, 1)] and numba.get_num_threads() == big  # this thread's is untouched
    assert threads_for(2, 10) == 1 and numba.get_num_threads() == 1


def test_rows_of_uneven_length_are_each_claimed_once_by_a_free_thread():
    """claim hands out every row exactly once, whatever the threads; a passive suite (its
    episodes end at uneven times) flies the same numbers on one thread as on all, and its
    kernel writes every entry of its results (they are made empty)."""
    import numba
    from numba import njit, prange

    import nes_env as ne
    from baselines.configs import passive_config
    from nes_env.evaluation.rollouts import passive_rollouts
    from nes_env.evaluation.suites import load_suite
    from nes_env.threads import claim

    @njit(parallel=True)
    def share(n_rows, workers, taken, by, counter):
        for w in prange(workers):
            while True:
                k = claim(counter)
                if k >= n_rows:
                    break
                taken[k] += 1
                by[k] = w
        return counter[0]

    workers = min(2, numba.config.NUMBA_NUM_THREADS)
    taken, by = np.zeros(1000, dtype=np.int64), np.full(1000, -1)
    # each worker's last claim finds no row left
    assert share(1000, workers, taken, by, np.zeros(1, dtype=np.int64)) == 1000 + workers
    assert np.all(taken == 1) and set(by) <= set(range(workers))

    nes = passive_config("paper-5pct-front")
    scenarios = load_suite("test")[0]
    ne.set_num_threads(1)
    try:
        alone = passive_rollouts(nes, scenarios)
    finally:
        ne.set_num_threads(None)
    from nes_env.tasks import passive

    calls = []
    run_held = passive.run_held
    passive.run_held = lambda *args: calls.append([a.copy() if isinstance(a, np.ndarray)
                                                   else a for a in args]) or run_held(*args)
    try:
        shared = passive_rollouts(nes, scenarios)
    finally:
        passive.run_held = run_held
    assert len({len(r.states) for r in shared}) > 1  # the episodes do end unevenly
    # the kernel writes every entry of its results (run_passive makes them empty): into
    # arrays of NaN it writes what it wrote before, and after an episode's end its last
    # state, zero info and zero reward
    args = calls[0]
    outputs = args[5:11]  # states, infos, rewards, returns, status, steps
    again = [np.full_like(a, np.nan) if a.dtype.kind == "f" else np.full_like(a, -7)
             for a in outputs]
    run_held(*args[:5], *again, *args[11:13], np.zeros(1, dtype=np.int64))
    states, infos, rewards, _, _, steps = again
    for i, t in enumerate(steps):
        assert np.array_equal(states[i, :t + 1], shared[i].states)
        assert np.array_equal(infos[i, :t + 1], shared[i].infos)
        assert np.all(states[i, t:] == states[i, t])
        assert not infos[i, t + 1:].any() and not rewards[i, t:].any()
    for a, b in zip(alone, shared, strict=True):
        assert np.array_equal(a.states, b.states) and np.array_equal(a.infos, b.infos)
        assert a.total_reward == b.total_reward and a.status == b.status


def test_a_held_row_flies_the_same_whatever_row_it_is_paired_with():
    """run_held flies its rows two at a time (their intervals side by side): each row's
    entries are the same whichever row shares its worker, or none: rows of uneven length,
    in calm air and in turbulence, and one ended by its reset gust."""
    from baselines.configs import passive_config
    from nes_env.evaluation.rollouts import passive_rollouts
    from nes_env.evaluation.suites import load_suite
    from nes_env.tasks import passive

    calls = []
    run_held = passive.run_held
    passive.run_held = lambda *args: calls.append([a.copy() if isinstance(a, np.ndarray)
                                                   else a for a in args]) or run_held(*args)
    try:
        passive_rollouts(passive_config("paper-5pct-front"), load_suite("test")[0][:9])
        passive_rollouts(passive_config("paper-5pct-front"), load_suite("stress")[0][:5])
    finally:
        passive.run_held = run_held
    for args in calls:
        WS, first = args[0], args[4]
        first[1] = 1  # ended by its reset gust
        n = len(WS)

        def fly(order, args=args):
            out = [np.full_like(a, np.nan) if a.dtype.kind == "f" else np.full_like(a, -7)
                   for a in args[5:11]]
            run_held(args[0].copy(), *args[1:5], *out, np.asarray(order, dtype=np.int64),
                     args[12], np.zeros(1, dtype=np.int64))
            return out

        paired = fly(np.arange(n))
        alone = [fly([i]) for i in range(n)]
        other = fly(np.roll(np.arange(n), 1))
        assert len(set(paired[5])) > 1 and paired[4][1] == 1  # uneven ends, one at once
        for i in range(n):
            for a, b, c in zip(paired, other, alone[i], strict=True):
                np.testing.assert_array_equal(a[i], b[i])
                np.testing.assert_array_equal(a[i], c[i])

@pytest.mark.parametrize("value, expect", [("1", "1"), ("x", "NES_ENV_NUM_THREADS = 'x'")])
def test_the_thread_count_from_the_environment(value, expect):
    import os
    import subprocess
    import sys

    code = ("import nes_env\ntry:\n    print(nes_env.get_num_threads())\n"
            "except ValueError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "NES_ENV_NUM_THREADS": value}, check=True)
    assert out.stdout.strip().splitlines()[-1].startswith(expect)
