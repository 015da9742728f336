"""Rerun recording of episodes and headless read-back."""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import nes_env  # noqa: F401
from nes_env.cli import main as cli_main
from nes_env.recording import (
    RecordEpisodes,
    RecordVectorEpisodes,
    RrdRecorder,
    list_recordings,
    load_episode,
    require_rerun,
    summarize,
)
from nes_env.recording.writer import INFO_SERIES

# ideal actuation: random switching pumps energy in, so some episodes terminate
ENV_KW = {"max_episode_steps": 150, "speed_range": (18.0, 19.0), "gust_amplitude_range": (1.0, 5.0),
          "actuation": "ideal"}


def run(env, seeds, action_seed=0):
    """Roll out one episode per seed with seeded random actions; return per-episode data."""
    rng = np.random.default_rng(action_seed)
    episodes = []
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        raw = env.unwrapped
        rows = {"obs": [obs], "state": [raw.state], "reward": [0.0], "info": [info]}
        while True:
            a = rng.uniform(-1, 1, size=2).astype(np.float32)
            obs, r, term, trunc, info = env.step(a)
            rows["obs"].append(obs)
            rows["state"].append(raw.state)
            rows["reward"].append(r)
            rows["info"].append(info)
            if term or trunc:
                break
        episodes.append(rows)
    return episodes


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "episodes.rrd"
    env = RecordEpisodes(gym.make("nes_env/AirfoilNES-v1", **ENV_KW), path)
    data = run(env, [3, 4, 5])
    env.close()
    plain = run(gym.make("nes_env/AirfoilNES-v1", **ENV_KW), [3, 4, 5])
    return path, data, plain


def test_recording_does_not_change_the_env(recorded):
    _, data, plain = recorded
    for a, b in zip(data, plain, strict=True):
        assert len(a["obs"]) == len(b["obs"])
        for key in ("obs", "state", "reward"):
            np.testing.assert_array_equal(np.array(a[key]), np.array(b[key]))


def test_recorded_series_equal_the_trajectory(recorded):
    path, data, _ = recorded
    ids = list_recordings(path)
    assert ids == ["episode-0000-seed-3", "episode-0001-seed-4", "episode-0002-seed-5"]
    assert any(d["info"][-1]["terminated_by"] for d in data)  # at least one terminated
    for k, d in enumerate(data):
        ep = load_episode(path, ids[k])
        states = np.array(d["state"])
        n = len(states)
        for j, name in enumerate(("h", "theta", "y2", "h_dot", "theta_dot", "y2_dot")):
            steps, values = ep["series"][f"wing/{name}"]
            assert np.array_equal(steps, np.arange(n))
            np.testing.assert_allclose(values, states[:, j], atol=1e-6, rtol=0)
        rewards = ep["series"]["reward/total"][1]
        np.testing.assert_allclose(rewards[1:], d["reward"][1:], atol=1e-6, rtol=1e-9)
        np.testing.assert_allclose(ep["series"]["reward/return"][1][-1], sum(d["reward"]),
                                   rtol=1e-9)
        for key, entity in INFO_SERIES.items():  # every info value, as the env computed it
            np.testing.assert_allclose(ep["series"][entity][1], [i[key] for i in d["info"]],
                                       rtol=1e-12, atol=1e-15, err_msg=key)
        assert len(ep["series"]["action/0"][1]) == n - 1
        assert ep["meta"]["seed"] == 3 + k and ep["meta"]["length"] == n - 1
        assert ep["meta"]["speed"] == d["info"][0]["speed"]
        assert ep["meta"]["termination"] == d["info"][-1]["terminated_by"]
        outline = ep["geometry"]["section/outline"][1]
        assert outline.shape == (n, 42, 2)
        assert ep["geometry"]["section/elastic_axis"][1].shape == (n, 2)
        assert ep["geometry"]["section/nes"][1].shape == (n, 2)
        assert ep["geometry"]["section/nes_spring"][1].shape == (n, 2, 2)
        np.testing.assert_allclose(ep["geometry"]["section/elastic_axis"][1][:, 1],
                                   -states[:, 0], atol=1e-6)  # EA at −h (z up)
        assert ep["events"][0][2].startswith("gust passed")
        end = ep["events"][-1]  # the outcome, at the last step
        assert end[0] == n - 1 and end[2].startswith("end at t = ")
        assert f"return {sum(d['reward']):.4g}" in end[2]
        if d["info"][-1]["terminated_by"]:
            assert "terminated" in ep["events"][-2][2] and ep["events"][-2][0] == n - 1
            assert d["info"][-1]["terminated_by"] in end[2]
        # what the recording is: its name in the viewer and its settings document
        seed = [3, 4, 5][k]
        assert ep["name"] == f"episode {k} · seed {seed} · U = {ep['meta']['speed']:g} m/s"
        assert f"| speed U | {ep['meta']['speed']:g} m/s |" in ep["settings"]
        assert "| NES: m2/m1, d, k_n2, C_y2 |" in ep["settings"]


def test_summary_rms_matches_the_env(recorded, capsys):
    path, data, _ = recorded
    rows = summarize(path)
    for row, d in zip(rows, data, strict=True):
        states = np.array(d["state"])
        tail = states[len(states) - round(0.25 * len(states)):]  # the final quarter, as
        # simulate and the evaluation measure
        assert row["rms_theta"] == pytest.approx(np.sqrt(np.mean(tail[:, 1] ** 2)), rel=1e-6)
        assert row["rms_h"] == pytest.approx(np.sqrt(np.mean(tail[:, 0] ** 2)), rel=1e-6)
        assert row["return"] == pytest.approx(sum(d["reward"]), rel=1e-9)
    assert cli_main(["replay", str(path), "--summary", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["recording_id"] for r in out["recordings"]] == list_recordings(path)
    assert cli_main(["replay", str(path), "--summary"]) == 0
    assert "episode-0001-seed-4" in capsys.readouterr().out


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _wait_for_port(port: int, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket() as sock:
            if sock.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise TimeoutError(f"no rerun server on port {port}")


def _wait_until_still(path: Path, quiet: float = 1.0, timeout: float = 60.0) -> None:
    """Until the file has stopped growing for ``quiet`` seconds (or ``timeout``)."""
    deadline, size, since = time.monotonic() + timeout, -1, time.monotonic()
    while time.monotonic() < deadline:
        now = path.stat().st_size if path.exists() else -1
        if now != size:
            size, since = now, time.monotonic()
        elif size > 0 and time.monotonic() - since >= quiet:
            return
        time.sleep(0.1)


def _stop_group(proc: subprocess.Popen, timeout: float = 60.0) -> None:
    """SIGINT to ``proc`` and every process of its session (the ``rerun`` command is a
    wrapper that runs the viewer binary as its child, and killing the wrapper alone left
    the binary running), then SIGKILL to whatever of it is left after ``timeout`` s."""
    os.killpg(proc.pid, signal.SIGINT)
    try:  # its exit can take minutes on a busy machine (> 120 s seen); the file is written
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)  # leave no server behind
    except ProcessLookupError:  # all of it has exited
        pass
    proc.wait()


def test_live_stream_reaches_a_rerun_server(tmp_path, recorded):
    """connect=URL streams to a running server; a headless `rerun --save` stands in for the
    viewer and writes what it receives, which must equal the file recording."""
    cli = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if not Path(cli).exists():
        pytest.skip("the rerun command (rerun-sdk) is not on PATH")
    port, saved = _free_port(), tmp_path / "live.rrd"
    server = subprocess.Popen([cli, "--bind", "127.0.0.1", "--port", str(port), "--save",
                               str(saved)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)  # its own group: stopped as one
    try:
        _wait_for_port(port)
        env = RecordEpisodes(gym.make("nes_env/AirfoilNES-v1", **ENV_KW),
                             connect=f"rerun+http://127.0.0.1:{port}/proxy")
        data = run(env, [3])
        env.close()
        _wait_until_still(saved)  # the server writes what it receives as it comes
    finally:
        _stop_group(server)  # what it received is checked below
    path, _, _ = recorded
    live, filed = load_episode(saved, "episode-0000-seed-3"), load_episode(path, 0)
    states = np.array(data[0]["state"])
    np.testing.assert_allclose(live["series"]["wing/theta"][1], states[:, 1], atol=1e-6)
    assert live["meta"] == filed["meta"]
    for entity, (steps, values) in filed["series"].items():
        np.testing.assert_array_equal(live["series"][entity][0], steps)
        np.testing.assert_array_equal(live["series"][entity][1], values)


def test_vector_recording_one_per_finished_episode(tmp_path):
    path = tmp_path / "vec.rrd"
    venv = RecordVectorEpisodes(gym.make_vec("nes_env/AirfoilNES-v1", num_envs=3,
                                             **ENV_KW), path)
    venv.reset(seed=20)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(400, 3, 2)).astype(np.float32)
    finished = 0
    for a in actions:
        _, _, term, trunc, _ = venv.step(a)
        finished += int(np.sum(term | trunc))
    venv.close()
    ids = list_recordings(path)
    assert len(ids) == finished >= 6
    # sub-env 1's first episode equals the single env seeded 21 with the same actions
    env = gym.make("nes_env/AirfoilNES-v1", **ENV_KW)
    env.reset(seed=21)
    states = [env.unwrapped.state]
    for a in actions[:, 1]:
        _, _, term, trunc, _ = env.step(a)
        states.append(env.unwrapped.state)
        if term or trunc:
            break
    ep = load_episode(path, "env-0001-episode-0000-seed-21")
    np.testing.assert_allclose(ep["series"]["wing/theta"][1], np.array(states)[:, 1], atol=1e-9)
    assert ep["meta"]["env_index"] == 1


def test_recorder_never_overwrites_and_needs_a_target(tmp_path):
    path = tmp_path / "x.rrd"
    path.write_bytes(b"mine")
    with pytest.raises(FileExistsError):
        RrdRecorder(path)
    assert path.read_bytes() == b"mine"
    with pytest.raises(ValueError, match="path"):
        RrdRecorder(tmp_path / "x.txt")
    with pytest.raises(ValueError, match="spawn"):
        RrdRecorder()


def test_recorder_keeps_a_file_that_appeared_while_it_recorded(tmp_path):
    """The check at creation is not enough: the file is moved into place without
    replacing anything, so a file created meanwhile survives and the recorder says so."""
    path = tmp_path / "late.rrd"
    env = RecordEpisodes(gym.make("nes_env/AirfoilNES-v1", **ENV_KW), path)
    run(env, [1])
    path.write_bytes(b"someone else's")
    with pytest.raises(FileExistsError, match=r"late\.rrd"):
        env.close()
    assert path.read_bytes() == b"someone else's"
    assert [p.name for p in tmp_path.iterdir()] == ["late.rrd"]  # no temporary file left


def test_missing_rerun_names_the_extra(monkeypatch):
    from gymnasium.error import DependencyNotInstalled

    monkeypatch.setitem(sys.modules, "rerun", None)
    with pytest.raises(DependencyNotInstalled, match=r"nes-env\[logging\]"):
        require_rerun()


def test_simulate_record_and_replay_cli(tmp_path, capsys):
    path = tmp_path / "sim.rrd"
    assert cli_main(["simulate", "--speed", "18.4", "--theta0", "0.05", "--duration", "1",
                     "--record", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    ep = load_episode(path, 0)
    theta = ep["series"]["wing/theta"][1]
    assert len(theta) == 1001
    assert np.sqrt(np.mean(theta[-250:] ** 2)) == pytest.approx(out["rms_theta"], rel=1e-3)
    assert cli_main(["simulate", "--speed", "18.4", "--record", str(path)]) == 2
    assert "--record" in capsys.readouterr().err
    env = {k: v for k, v in __import__("os").environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.run([sys.executable, "-m", "nes_env", "replay", str(path)], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "--summary" in proc.stderr


def test_evaluation_recording(tmp_path):
    from nes_env.cli.evaluation import main as baselines_main

    path = tmp_path / "eval.rrd"
    assert baselines_main(["evaluate", "--policy", "paper-5pct-front", "--suite", "test",
                           "--record", str(path)]) == 0
    ids = list_recordings(path)
    assert len(ids) == 24 and ids[0] == "paper-5pct-front-test-00-seed-5000"
    rows = summarize(path)
    assert all(r["length"] >= 1 for r in rows)


def test_a_recording_keeps_the_drawn_wing(tmp_path):
    path = tmp_path / "wing.rrd"
    env = RecordEpisodes(gym.make("nes_env/AirfoilNES-v1", wing_uncertainty=0.1,
                                  max_episode_steps=5), path)
    _, info = env.reset(seed=2)
    for _ in range(5):
        env.step(np.zeros(2, dtype=np.float32))
    env.close()
    (rid,) = list_recordings(path)
    meta = load_episode(path, rid)["meta"]
    assert meta["wing_k_h0"] == info["wing_k_h0"] and meta["wing_C_theta"] == info["wing_C_theta"]


def test_a_long_episode_streams_in_pieces_and_reads_back_whole(tmp_path, monkeypatch):
    """A recording is written CHUNK_ROWS steps at a time (bounded memory, whatever the
    length): read back, it equals the same episode written in one piece."""
    import nes_env.recording.writer as writer
    from nes_env.evaluation.rollouts import policy_rollouts
    from nes_env.evaluation.suites import load_suite
    from nes_env.recording import RrdRecorder, load_episode
    from nes_env.recording.episode import episode_from_rollout

    scenarios, _ = load_suite("test")
    rollout = policy_rollouts(lambda obs: np.zeros((len(obs), 2)), scenarios[:1],
                              {"tunable": ("stiffness", "damping")})[0]
    ep = episode_from_rollout(rollout, "piecewise", {"episode": 0})
    whole, pieces = tmp_path / "whole.rrd", tmp_path / "pieces.rrd"
    with RrdRecorder(whole) as rec:
        rec.record(ep)
    monkeypatch.setattr(writer, "CHUNK_ROWS", 7)
    with RrdRecorder(pieces) as rec:
        rec.record(ep)
    a, b = load_episode(whole), load_episode(pieces)
    assert a["meta"] == b["meta"] and a["events"] == b["events"]
    for kind in ("series", "geometry"):
        assert a[kind].keys() == b[kind].keys()
        for key in a[kind]:
            np.testing.assert_array_equal(a[kind][key][0], b[kind][key][0])
            np.testing.assert_array_equal(a[kind][key][1], b[kind][key][1])
    assert "action/0" in b["series"] and len(b["series"]["action/0"][0]) == rollout.rewards.size


def test_one_panel_per_quantity_and_only_panels_with_something_to_show(tmp_path):
    """Each panel holds one unit (a quantity is never drawn on another's axis); a
    simulate recording has no reward or action panel, a passive one no actuator-work
    panel, and the file's blueprint lists only what its episodes show."""
    from nes_env.integrate import initial_state, simulate
    from nes_env.params import NESParams, System, wing_preset
    from nes_env.recording.episode import episode_from_trajectory
    from nes_env.recording.writer import episode_series, panels

    env = gym.make("nes_env/AirfoilNES-v1", max_episode_steps=60)
    path = tmp_path / "one.rrd"
    rec_env = RecordEpisodes(env, path)
    rec_env.reset(seed=1)
    for _ in range(60):
        rec_env.step(rec_env.action_space.sample())
    rec_env.close()
    ep = load_episode(path)
    assert {"wing/theta", "wing/h", "device/nes_stiffness", "device/nes_damping",
            "reward/return", "energy/power_nes"} <= set(ep["series"])

    system = System(wing_preset("subcritical"), NESParams(0.05, -0.3, 1.5e5, 0.5))
    traj = simulate(system, 18.8, initial_state(0, 0.05, 0, 0, 0, 0), 0.5)
    sim = episode_from_trajectory(system, traj, meta={"command": "nes-env simulate"})
    units = {}
    for s in episode_series(sim):
        units.setdefault(s.entity, set()).add(s.unit)
        assert s.title.endswith(f"[{s.unit}]") or s.unit == "-"
    assert all(len(u) == 1 for u in units.values())
    assert units["wing/pitch"] == {"rad"} and units["wing/displacement"] == {"m"}
    shown = panels(sim)
    assert not any(e.startswith(("reward", "action")) for e in shown)
    assert "device/stiffness" in shown and "device/damping" in shown
    assert "device/energy" not in shown  # no actuator work, no store: nothing to show
    with RrdRecorder(tmp_path / "sim.rrd") as rec:
        rec.record(sim)
    assert rec._panels == shown
    back = load_episode(tmp_path / "sim.rrd")
    assert back["name"] == "nes-env simulate · U = 18.8 m/s"
    assert "| speed U | 18.8 m/s |" in back["settings"]
    assert back["events"][-1][2].startswith("end at t = 0.500 s: ran to its end")


@pytest.mark.slow
def test_the_web_viewer_shows_a_recording_in_a_real_browser(tmp_path):
    """As a user opens it: ``rerun FILE --serve-web`` and headless Chromium (Debian's
    package, driven by Playwright through its executable path). The page logs no error
    but the offline 404s the script answers for the internet, the viewer receives the
    recording, and the screenshot is a drawn page, not a blank one."""
    pytest.importorskip("playwright.sync_api")
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "viewer_screenshot", Path(__file__).resolve().parents[1] / "scripts" /
        "viewer_screenshot.py")
    viewer = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(viewer)
    chromium = viewer.find_chromium()
    if chromium is None:
        pytest.skip("no Chromium installed (apt-get install chromium)")
    sim = tmp_path / "sim.rrd"
    assert cli_main(["simulate", "--speed", "18.8", "--theta0", "0.05", "--duration", "2",
                     "--record", str(sim)]) == 0
    shot = tmp_path / "viewer.png"
    assert viewer.screenshot(sim, shot, chromium=chromium, settle=8.0) == []
    import matplotlib.image

    pixels = matplotlib.image.imread(shot)
    assert pixels.shape[:2] == (1000, 1600)
    assert len(np.unique(pixels.reshape(-1, pixels.shape[-1]), axis=0)) > 200


def test_an_evaluation_of_two_policies_puts_them_side_by_side(tmp_path):
    from baselines import resolve_policy
    from nes_env.evaluation.evaluate import evaluate, record_evaluations

    evals = [evaluate(resolve_policy(name), "test", keep_rollouts=True)
             for name in ("optimized-passive", "paper-5pct-front")]
    path = record_evaluations(tmp_path / "two.rrd", evals)
    ids = list_recordings(path)
    compare = [i for i in ids if i.startswith("compare-")]
    assert len(ids) == 72 and compare[0] == "compare-test-00-seed-5000" and len(compare) == 24
    assert len(summarize(path)) == 48  # the episodes, not the comparisons
    ep = load_episode(path, "compare-test-19-seed-5019")
    assert ep["name"] == "optimized-passive vs paper-5pct-front · test-19 · seed 5019 · " \
                        f"U = {evals[0].rollouts[19].start.speed:g} m/s"
    for ev in evals:  # each policy's series, as its own episode recorded it
        own = load_episode(path, f"{ev.policy}-test-19-seed-5019")
        np.testing.assert_array_equal(ep["series"][f"theta/{ev.policy}"][1],
                                      own["series"]["wing/theta"][1])
        np.testing.assert_array_equal(ep["series"][f"k_n2/{ev.policy}"][1],
                                      own["series"]["device/nes_stiffness"][1])
    assert sorted(e[2].split(":")[0] for e in ep["events"]) == ["optimized-passive",
                                                                "paper-5pct-front"]
    assert "policy |" not in ep["settings"] and "| speed U |" in ep["settings"]
