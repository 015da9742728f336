"""Recording overhead per env step (rerun, geometry included), against the unrecorded env.

Run by hand: ``python benchmarks/bench_recording.py``. Both runs use the same seeds and
actions in the same process; the recorded time includes writing and merging the ``.rrd``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import nes_env  # noqa: F401
from nes_env.recording import RecordEpisodes

N_EPISODES = 20


def rollout(env, actions) -> int:
    steps = 0
    for ep in range(N_EPISODES):
        env.reset(seed=ep)
        for a in actions:
            steps += 1
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                break
    return steps


def main() -> None:
    actions = np.random.default_rng(0).uniform(-1, 1, size=(1000, 2)).astype(np.float32)
    kwargs = {"speed_range": (16.0, 17.5)}  # mostly full-length episodes
    rollout(gym.make("nes_env/AirfoilNES-v1", **kwargs), actions[:10])  # warm caches
    t0 = time.perf_counter()
    steps = rollout(gym.make("nes_env/AirfoilNES-v1", **kwargs), actions)
    t_plain = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.rrd"
        env = RecordEpisodes(gym.make("nes_env/AirfoilNES-v1", **kwargs), path)
        t0 = time.perf_counter()
        steps_rec = rollout(env, actions)
        env.close()
        t_rec = time.perf_counter() - t0
        size = path.stat().st_size
    assert steps == steps_rec
    print(f"{N_EPISODES} episodes, {steps} steps")
    print(f"  unrecorded        {t_plain / steps * 1e6:8.2f} us/step")
    print(f"  recorded (+ .rrd) {t_rec / steps * 1e6:8.2f} us/step   ({size / 1e6:.1f} MB)")
    print(f"  overhead          {(t_rec - t_plain) / steps * 1e6:8.2f} us/step   "
          f"ratio {t_rec / t_plain:.2f}")


if __name__ == "__main__":
    main()
