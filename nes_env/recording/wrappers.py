"""Gymnasium wrappers that record every episode of an airfoil–NES env to rerun.

``RecordEpisodes`` wraps a single env of any registered id: a semi-active episode is
recorded step by step; a design episode (one step) as the response the chosen NES flew.
``RecordVectorEpisodes`` wraps a vector env — the native one in either autoreset mode, or
Gymnasium's ``sync`` vector env of single envs — and writes one recording per finished
episode of each sub-env; an ``async`` vector env keeps its sub-envs in other processes, so
it is refused (wrap its sub-envs instead: ``gym.make_vec(..., vectorization_mode="async",
wrappers=[...])`` with one file each). Per step they only append to buffers; an episode is
converted and written when it ends. Recording changes nothing the env computes.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorWrapper

from ..tasks.step import INFO
from .episode import episode_from_steps, task_settings
from .writer import RrdRecorder

__all__ = ["RecordEpisodes", "RecordVectorEpisodes"]


def _row(info, i: int | None = None) -> list[float]:
    """One step's INFO values from an env info dict (sub-env ``i`` of vector infos)."""
    return [float(info[k] if i is None else info[k][i]) for k in INFO.names]


class RecordEpisodes(gym.Wrapper):
    """Record every episode of an airfoil–NES env into one ``.rrd`` file (or a viewer).

    ``path``: the ``.rrd`` file, written on ``close()`` (never silently replaced:
    ``overwrite=True`` to replace). ``spawn=True`` / ``connect=URL`` stream to a viewer.
    Recording ids are ``{prefix}episode-{k:04d}-seed-{seed}``.
    """

    def __init__(self, env: gym.Env, path: str | Path | None = None, *, spawn: bool = False,
                 connect: str | None = None, overwrite: bool = False, prefix: str = ""):
        from ..envs.airfoil_nes import AirfoilNESEnv
        from ..envs.design import AirfoilNESDesignEnv

        raw = env.unwrapped
        if not isinstance(raw, AirfoilNESEnv | AirfoilNESDesignEnv):
            raise ValueError(f"env = {raw!r} is invalid: valid an nes_env environment "
                             "(AirfoilNES or AirfoilNESDesign)")
        super().__init__(env)
        self._design = isinstance(raw, AirfoilNESDesignEnv)
        self.recorder = RrdRecorder(path, spawn=spawn, connect=connect, overwrite=overwrite)
        self.prefix = prefix
        self.episode_index = -1
        self._buffer = None

    def _record(self, states, rows, actions, reason: str, truncated: bool, seed) -> None:
        raw = self.env.unwrapped
        rid = f"{self.prefix}episode-{self.episode_index:04d}-seed-{seed}"
        meta = {"episode": self.episode_index, "seed": seed, "truncated": truncated,
                **task_settings(raw.config)}
        start = raw.episode_start
        system = raw.episode_system
        self.recorder.record(episode_from_steps(rid, system, start, raw.config.control_dt,
                                                states, rows, actions, reason, truncated,
                                                meta))

    def _flush(self, reason: str, truncated: bool) -> None:
        if self._buffer is None:
            return
        states, rows, actions, seed = self._buffer
        self._buffer = None
        self._record(states, rows, actions, reason, truncated, seed)

    def reset(self, *, seed=None, options=None):
        if self._buffer is not None and not self._design and len(self._buffer[0]) > 1:
            self._flush("", truncated=True)  # an episode cut short by reset()
        obs, info = self.env.reset(seed=seed, options=options)
        raw = self.env.unwrapped
        self.episode_index += 1
        s = raw.np_random_seed if seed is None else seed
        self._buffer = None if self._design else ([raw.state], [_row(info)], [], int(s))
        self._seed = int(s)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self._design:  # the one step flew a whole response: record it
            states, rows = self.env.unwrapped.last_response
            actions = np.tile(np.asarray(action, dtype=np.float64), (len(states) - 1, 1))
            self._record(states, rows, actions, info["terminated_by"], False, self._seed)
            return obs, reward, terminated, truncated, info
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
        if self._buffer and len(self._buffer[0]) > 1:
            self._flush("", truncated=True)
        self._buffer = None
        self.recorder.close()
        return super().close()


class RecordVectorEpisodes(VectorWrapper):
    """Record every finished episode of each sub-env of a vector env (native, either
    autoreset mode, or ``sync``).

    Recording ids are ``{prefix}env-{i:04d}-episode-{k:04d}-seed-{seed}`` (k counts the
    episodes of sub-env i; seed is the one sub-env i was last seeded with).
    """

    def __init__(self, env, path: str | Path | None = None, *, spawn: bool = False,
                 connect: str | None = None, overwrite: bool = False, prefix: str = ""):
        from ..envs.vector import AirfoilNESVectorEnv

        raw = env.unwrapped
        self._sync = isinstance(raw, SyncVectorEnv)
        if not (isinstance(raw, AirfoilNESVectorEnv) or self._sync):
            raise ValueError(f"env = {type(raw).__name__} is invalid: valid the native vector "
                             "env or a sync vector env (an async one keeps its sub-envs in "
                             "other processes: wrap each in RecordEpisodes instead)")
        self._next_step = raw.metadata.get("autoreset_mode") == AutoresetMode.NEXT_STEP
        if self._sync and not self._next_step:
            raise ValueError("env is invalid: a sync vector env in SAME_STEP mode has already "
                             "reset a finished sub-env, so its last state is gone: valid the "
                             "sync env's default NEXT_STEP mode or the native vector env")
        super().__init__(env)
        self.recorder = RrdRecorder(path, spawn=spawn, connect=connect, overwrite=overwrite)
        self.prefix = prefix
        self._buffers: list | None = None
        self._episodes = np.zeros(env.num_envs, dtype=np.int64)

    # what each kind of vector env tells of sub-env i
    def _state(self, infos, i: int) -> np.ndarray:
        if self._sync:
            return self.env.unwrapped.envs[i].unwrapped.state
        return infos["state"][i].copy()

    def _start_of(self, i: int):
        raw = self.env.unwrapped
        if self._sync:
            sub = raw.envs[i].unwrapped
            return sub.episode_start, sub.episode_system, sub.np_random_seed, sub.config
        start = raw.episode_start(i)
        system = raw.config.system(start.nes_mass_ratio, start.nes_location)
        return start, system, raw.episode_seeds[i], raw.config

    def _begin(self, i: int, infos) -> None:
        self._buffers[i] = ([self._state(infos, i)], [_row(infos, i)], [], *self._start_of(i))

    def _finish(self, i: int, reason: str, truncated: bool) -> None:
        states, rows, acts, start, system, seed, config = self._buffers[i]
        k = int(self._episodes[i])
        rid = f"{self.prefix}env-{i:04d}-episode-{k:04d}-seed-{seed}"
        meta = {"episode": k, "env_index": i, "seed": seed, "truncated": truncated,
                **task_settings(config)}
        self.recorder.record(episode_from_steps(rid, system, start, config.control_dt, states,
                                                rows, acts, reason, truncated, meta))
        self._episodes[i] += 1
        self._buffers[i] = None

    def reset(self, *, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        self._buffers = [None] * self.num_envs
        for i in range(self.num_envs):
            self._begin(i, infos)
        return obs, infos

    def step(self, actions):
        obs, rewards, terminated, truncated, infos = self.env.step(actions)
        final = infos.get("final_info", {})
        done = terminated | truncated
        for i in range(self.num_envs):
            if self._buffers[i] is None:  # NEXT_STEP: this step reset sub-env i
                self._begin(i, infos)
                continue
            src = final if done[i] and not self._next_step else infos
            states, rows, acts = self._buffers[i][:3]
            states.append(self._state(src, i) if not (done[i] and not self._next_step)
                          else src["state"][i].copy())
            rows.append(_row(src, i))
            acts.append(np.asarray(actions[i], dtype=np.float64).copy())
            if done[i]:
                self._finish(i, str(src["terminated_by"][i]), bool(truncated[i]))
                if not self._next_step:
                    self._begin(i, infos)
        return obs, rewards, terminated, truncated, infos

    def close(self, **kwargs):
        self.recorder.close()
        return self.env.close(**kwargs)
