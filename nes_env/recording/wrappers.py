"""Gymnasium wrappers that record every episode of an airfoil–NES env to rerun.

``RecordEpisodes`` wraps ``nes_env/AirfoilNES-v0`` (single env); ``RecordVectorEpisodes``
wraps its native vector env and writes one recording per finished episode of each sub-env.
Per step they only append to buffers; an episode is converted and written when it ends.
Recording changes nothing the env computes.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium.vector import VectorWrapper

from ..tasks.step import INFO
from .episode import episode_from_steps
from .writer import RrdRecorder

__all__ = ["RecordEpisodes", "RecordVectorEpisodes"]

def _row(info, i: int | None = None) -> list[float]:
    """One step's INFO values from an env info dict (sub-env ``i`` of vector infos)."""
    return [float(info[k] if i is None else info[k][i]) for k in INFO.names]


class RecordEpisodes(gym.Wrapper):
    """Record every episode of an ``AirfoilNES-v0`` env into one ``.rrd`` file (or a viewer).

    ``path``: the ``.rrd`` file, written on ``close()`` (never silently replaced:
    ``overwrite=True`` to replace). ``spawn=True`` / ``connect=URL`` stream to a viewer.
    Recording ids are ``{prefix}episode-{k:04d}-seed-{seed}``.
    """

    def __init__(self, env: gym.Env, path: str | Path | None = None, *, spawn: bool = False,
                 connect: str | None = None, overwrite: bool = False, prefix: str = ""):
        super().__init__(env)
        self.recorder = RrdRecorder(path, spawn=spawn, connect=connect, overwrite=overwrite)
        self.prefix = prefix
        self.episode_index = -1
        self._buffer = None

    def _flush(self, reason: str, truncated: bool) -> None:
        if self._buffer is None:
            return
        raw = self.env.unwrapped
        states, rows, actions, seed = self._buffer
        self._buffer = None
        rid = f"{self.prefix}episode-{self.episode_index:04d}-seed-{seed}"
        meta = {"episode": self.episode_index, "seed": seed, "truncated": truncated}
        start = raw.episode_start
        system = raw.config.system(start.nes_mass_ratio, start.nes_location)
        self.recorder.record(episode_from_steps(rid, system, start, raw.config.control_dt,
                                                states, rows, actions, reason, truncated,
                                                meta))

    def reset(self, *, seed=None, options=None):
        if self._buffer is not None:
            self._flush("", truncated=True)  # an episode cut short by reset()
        obs, info = self.env.reset(seed=seed, options=options)
        raw = self.env.unwrapped
        self.episode_index += 1
        s = raw.np_random_seed if seed is None else seed
        self._buffer = ([raw.state], [_row(info)], [], int(s))
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self._buffer is None:  # stepped past the end of an episode: nothing to record
            return obs, reward, terminated, truncated, info
        states, rows, actions, _ = self._buffer
        states.append(self.env.unwrapped.state)
        rows.append(_row(info))
        actions.append(np.array(action, dtype=np.float64))
        if terminated or truncated:
            self._flush(info["terminated_by"], truncated)
        return obs, reward, terminated, truncated, info

    def close(self):
        self._flush("", truncated=True) if self._buffer and len(self._buffer[0]) > 1 else None
        self._buffer = None
        self.recorder.close()
        return super().close()


class RecordVectorEpisodes(VectorWrapper):
    """Record every finished episode of each sub-env of the native vector env.

    Recording ids are ``{prefix}env-{i:04d}-episode-{k:04d}-seed-{seed}`` (k counts the
    episodes of sub-env i; seed is the one sub-env i was last seeded with).
    """

    def __init__(self, env, path: str | Path | None = None, *, spawn: bool = False,
                 connect: str | None = None, overwrite: bool = False, prefix: str = ""):
        super().__init__(env)
        self.recorder = RrdRecorder(path, spawn=spawn, connect=connect, overwrite=overwrite)
        self.prefix = prefix
        self._buffers: list | None = None
        self._episodes = np.zeros(env.num_envs, dtype=np.int64)

    def _begin(self, i: int, state, info_row) -> None:
        raw = self.env.unwrapped
        self._buffers[i] = ([state], [info_row], [], raw.episode_start(i), raw.episode_seeds[i])

    def reset(self, *, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        n = self.num_envs
        self._buffers = [None] * n
        for i in range(n):
            self._begin(i, infos["state"][i].copy(), _row(infos, i))
        return obs, infos

    def step(self, actions):
        obs, rewards, terminated, truncated, infos = self.env.step(actions)
        raw = self.env.unwrapped
        final = infos.get("final_info", {})
        done = terminated | truncated
        for i in range(self.num_envs):
            src = final if done[i] else infos
            states, rows, acts, start, seed = self._buffers[i]
            states.append(src["state"][i].copy())
            rows.append(_row(src, i))
            acts.append(np.asarray(actions[i], dtype=np.float64).copy())
            if done[i]:
                k = int(self._episodes[i])
                rid = f"{self.prefix}env-{i:04d}-episode-{k:04d}-seed-{seed}"
                meta = {"episode": k, "env_index": i, "seed": seed,
                        "truncated": bool(truncated[i])}
                system = raw.config.system(start.nes_mass_ratio, start.nes_location)
                self.recorder.record(episode_from_steps(
                    rid, system, start, raw.config.control_dt, states, rows, acts,
                    str(final["terminated_by"][i]), bool(truncated[i]), meta))
                self._episodes[i] += 1
                self._begin(i, infos["state"][i].copy(), _row(infos, i))
        return obs, rewards, terminated, truncated, infos

    def close(self, **kwargs):
        self.recorder.close()
        return self.env.close(**kwargs)
