"""Native vector env of ``nes_env/AirfoilNES-v1`` (and ``-v0``): all sub-envs in one
parallel compiled step.

``gym.make_vec("nes_env/AirfoilNES-v1", num_envs=N)`` builds it (the registered
``vector_entry_point``). Sub-env i owns its own generator, seeded ``seed + i`` by
``reset(seed=seed)`` (or by ``seed[i]`` when a list is given), and resets exactly as the
single env does, so sub-env i seeded with s reproduces ``gym.make(...)`` seeded with s,
across autoresets too.

Autoreset (keyword ``autoreset_mode``):

- ``AutoresetMode.SAME_STEP`` (the default; what SB3 expects): when a sub-env terminates or
  reaches ``max_episode_steps`` it is reset within the same ``step``: the returned
  observation and info are the new episode's first ones, and ``infos["final_obs"][i]`` and
  ``infos["final_info"]`` hold the last ones of the finished episode (masks
  ``_final_obs``, ``_final_info``);
- ``AutoresetMode.NEXT_STEP`` (Gymnasium's default, which its vector wrappers such as
  ``NormalizeObservation`` require): the finished episode's last observation is returned
  as usual, and the *next* ``step`` resets that sub-env (ignoring its action) and returns
  its first observation with reward 0 — bit for bit what ``gym.make_vec(...,
  vectorization_mode="sync")`` returns.

Besides the single env's info keys, the vector infos carry ``state``: the physical state
(N, 6) of each sub-env (in ``final_info``: the state the episode ended in).
"""

from __future__ import annotations

import copy
import inspect
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..params import ParameterError, check_count
from ..tasks.batch import TaskBatch
from ..tasks.config import EnvConfig
from ..tasks.device import check_tunable_start
from ..tasks.disturbance import CHUNK_STEPS, Disturbance, gather_gusts, window_length
from ..tasks.episode import sample_episode
from ..tasks.step import INFO, STATUS
from .airfoil_nes import semi_active_spaces
from .common import check_render_mode, checked_action, task_parameters

__all__ = ["AirfoilNESVectorEnv"]

# terminated_by of each kernel status (0, OUT_OF_BOUNDS, NON_FINITE), indexed by it
_REASONS = np.array([STATUS[k] for k in range(len(STATUS))], dtype=object)


# Sub-envs one vector env may hold: each keeps its own generator, episode start and
# disturbance, about 30 µs and a few kB to make; 65,536 take a few seconds and ~0.5 GB.
MAX_NUM_ENVS = 65_536


class AirfoilNESVectorEnv(VectorEnv):
    """N copies of :class:`~nes_env.envs.airfoil_nes.AirfoilNESEnv` (the same keyword
    arguments, plus ``num_envs`` and ``max_episode_steps``) stepped by one parallel
    compiled kernel. ``max_episode_steps`` truncates; the terminal cost counts to
    ``horizon_steps`` (default 1000), as in the single env."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100,
                "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 1, max_episode_steps: int = 1000, *,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP,
                 render_mode: str | None = None, **kwargs: Any):
        modes = (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP)
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in modes:
            raise ParameterError("autoreset_mode", autoreset_mode,
                                 "AutoresetMode.SAME_STEP or AutoresetMode.NEXT_STEP")
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.num_envs = check_count("num_envs", num_envs, 1, MAX_NUM_ENVS)
        self.max_episode_steps = check_count("max_episode_steps", max_episode_steps, 1, 1e9)
        self.config = EnvConfig.from_kwargs(**kwargs)
        check_tunable_start(self.config)
        self.tunable = self.config.tunable
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.metadata["render_fps"] = round(1.0 / self.config.control_dt)
        self.single_action_space, self.single_observation_space = semi_active_spaces(
            self.config)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        n = self.num_envs
        self._rngs: list[np.random.Generator | None] = [None] * n
        self.episode_seeds: list[int | None] = [None] * n  # seed of each sub-env's stream
        self._started = False
        self._starts: list = [None] * n
        self._speeds, self._flutter_speeds = np.zeros(n), np.zeros(n)  # of the starts
        self._disturbances: list[Disturbance | None] = [None] * n
        self._windy = self.config.turbulence is not None or bool(self.config.gust_schedule)
        # one packed workspace row per sub-env, stepped by the task's batch engine
        self._batch = TaskBatch(self.config, n, windy=self._windy)
        self._const = self._batch.const
        self._states, self._info = self._batch.states, self._batch.info
        self._steps, self._obs = self._batch.steps, self._batch.obs
        self._to_reset = np.zeros(n, dtype=bool)  # NEXT_STEP: reset at the next step
        # each windy row's gust samples of its present chunk of steps (Disturbance.window)
        per_step = self._batch.gusts.shape[1] - 1  # a step's samples: 2 n_sub + 1
        self._windows = np.zeros((n, window_length(per_step) if self._windy else 0))
        self._window_chunk = np.full(n, -1, dtype=np.int64)

    # -- one sub-env ----------------------------------------------------------------------
    def _reset_one(self, i: int, options: dict | None) -> None:
        start = sample_episode(self.config, self._rngs[i], options)
        self._starts[i] = start
        self._speeds[i], self._flutter_speeds[i] = start.speed, start.flutter_speed
        self._disturbances[i] = Disturbance(self.config, start.speed, self._rngs[i])
        self._window_chunk[i] = -1
        self._batch.start(i, start, self._disturbances[i].value(0), self._rngs[i])

    def _infos(self, index: np.ndarray, status: np.ndarray) -> dict[str, Any]:
        """Gymnasium vector info: one array per key (rows ``index``) and its ``_key`` mask
        (array operations only: nothing done per row in Python)."""
        out: dict[str, Any] = INFO.unpack_rows(self._info, index)
        out["time"] = self._steps[index] * self.config.control_dt
        out["speed"] = self._speeds[index]
        out["flutter_speed"] = self._flutter_speeds[index]
        out["terminated_by"] = _REASONS[status]
        out["state"] = self._states[index].copy()
        return out

    def _start_infos(self, index: np.ndarray) -> dict[str, Any]:
        keys = self._starts[index[0]].info().keys()
        return {k: np.array([self._starts[i].info()[k] for i in index]) for k in keys}

    @staticmethod
    def _with_masks(info: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
        return {**info, **{f"_{k}": mask for k in info}}

    # -- Gymnasium API ----------------------------------------------------------------------
    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict | list[dict | None] | None = None):
        """Reset every sub-env. ``options``: one dict for all, or a list of one per sub-env
        (e.g. one evaluation scenario each)."""
        n = self.num_envs
        per_env = options if isinstance(options, list | tuple) else [options] * n
        if len(per_env) != n:
            raise ValueError(f"options is invalid: valid a dict, None or a list of {n} dicts")
        valid = f"an integer ≥ 0, None or a list of {n} of them"
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        elif isinstance(seed, list | tuple):
            seeds = list(seed)
            if len(seeds) != n:
                raise ParameterError("seed", seed, valid)
        else:  # 1.5, "3", an array: one line naming it
            raise ParameterError("seed", seed, valid)
        if any(s is not None and (isinstance(s, bool) or not isinstance(s, int | np.integer)
                                  or s < 0) for s in seeds):
            raise ParameterError("seed", seed, valid)
        super().reset(seed=seeds[0])
        for i, s in enumerate(seeds):
            if s is not None or self._rngs[i] is None:
                self._rngs[i], self.episode_seeds[i] = seeding.np_random(s)
        self._started = True
        self._to_reset[:] = False
        for i in range(n):
            self._reset_one(i, per_env[i])
        index = np.arange(n)
        info = {**self._start_infos(index), **self._infos(index, np.zeros(n, dtype=np.int64))}
        return self._obs.copy(), self._with_masks(info, np.ones(n, dtype=bool))

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = checked_action(actions, self.action_space.shape, "actions")
        if self.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP:
            return self._step_next(a)
        return self._step_same(a)

    def _advance(self, a: np.ndarray, stepping: np.ndarray) -> None:
        """Step the sub-envs marked ``stepping`` (one compiled call)."""
        if self._windy:  # each row's samples sliced from its window of a chunk of steps
            args = (self._windows, self._window_chunk, self._steps, stepping, self._batch.gusts)
            if gather_gusts(*args):  # rows entering their next chunk: new windows
                chunks = self._steps // CHUNK_STEPS
                for i in np.nonzero(stepping & (chunks != self._window_chunk))[0]:
                    self._windows[i] = self._disturbances[i].window(int(chunks[i]))
                    self._window_chunk[i] = chunks[i]
                gather_gusts(*args)
        self._batch.step(a, stepping)

    def advance(self, actions, stepping: np.ndarray | None = None) -> None:
        """Step the sub-envs marked ``stepping`` (default: all) one control step, with no
        autoreset and none of Gymnasium's return values: for a loop that reads the results
        from :attr:`task_batch` (``obs``, ``states``, ``info`` rows, ``rewards``,
        ``status``; a row not stepped keeps its state and gets status 0), as the evaluation
        protocol does. The same compiled step as :meth:`step`."""
        if not self._started:
            raise RuntimeError("call reset() before advance()")
        a = checked_action(actions, self.action_space.shape, "actions")
        rows = np.ones(self.num_envs, dtype=bool) if stepping is None else np.asarray(
            stepping, dtype=bool)
        if rows.shape != (self.num_envs,):
            raise ParameterError("stepping", stepping, f"{self.num_envs} booleans")
        self._advance(a, rows)

    def _step_same(self, a: np.ndarray):
        n = self.num_envs
        self._advance(a, np.ones(n, dtype=bool))
        terminated = self._batch.status != 0
        truncated = (self._steps >= self.max_episode_steps) & ~terminated
        rewards = self._batch.rewards.copy()
        infos = self._infos(np.arange(n), self._batch.status)
        done = np.nonzero(terminated | truncated)[0]
        mask = np.zeros(n, dtype=bool)
        mask[done] = True
        if done.size:
            final_info = self._with_masks({k: v.copy() for k, v in infos.items()}, mask)
            final_obs = np.full(n, None, dtype=object)
            for i in done:
                final_obs[i] = self._obs[i].copy()
                self._reset_one(int(i), None)  # autoreset draws freely, like env.reset()
            for key, value in self._infos(done, np.zeros(done.size, dtype=np.int64)).items():
                infos[key][done] = value
            infos = self._with_masks(infos, np.ones(n, dtype=bool))
            infos.update(final_obs=final_obs, _final_obs=mask, final_info=final_info,
                         _final_info=mask)
        else:
            infos = self._with_masks(infos, np.ones(n, dtype=bool))
        return self._obs.copy(), rewards, terminated, truncated, infos

    def _step_next(self, a: np.ndarray):
        n = self.num_envs
        resetting = self._to_reset.copy()
        for i in np.nonzero(resetting)[0]:
            self._reset_one(int(i), None)  # its action is ignored, as Gymnasium's sync env
        self._advance(a, ~resetting)
        terminated = (self._batch.status != 0) & ~resetting
        truncated = (self._steps >= self.max_episode_steps) & ~terminated & ~resetting
        rewards = np.where(resetting, 0.0, self._batch.rewards)
        infos = self._with_masks(self._infos(np.arange(n), np.where(resetting, 0,
                                                                    self._batch.status)),
                                 np.ones(n, dtype=bool))
        if resetting.any():  # the reset rows' start infos; the other rows keep their values
            for key, value in self._start_infos(np.nonzero(resetting)[0]).items():
                if key in infos:
                    infos[key][resetting] = value
                else:  # a key only a reset has: the other rows 0 and masked out, as sync's
                    infos[key] = np.zeros(n, dtype=value.dtype)
                    infos[key][resetting] = value
                    infos[f"_{key}"] = resetting.copy()
        self._to_reset = terminated | truncated
        return self._obs.copy(), rewards, terminated, truncated, infos

    def render(self):
        if self.render_mode is None or not self._started:
            return None
        from .rendering import render_section

        frames = []
        for i in range(self.num_envs):
            s = self._starts[i]
            frames.append(render_section(self.config.system(s.nes_mass_ratio, s.nes_location),
                                         self._states[i]))
        return tuple(frames)

    def future_gusts(self, i: int, n_steps: int) -> np.ndarray:
        """Sub-env i's gust velocity w_g [m/s] at the RK4 half steps of its next ``n_steps``
        control steps (2 n_sub n_steps + 1 samples; empty in calm air), from a copy of its
        disturbance (the env itself is not advanced). Foreknowledge: what a clairvoyant
        per-episode optimum may use, never a policy."""
        if self._disturbances[i] is None or not self._disturbances[i]:
            return np.empty(0)
        return copy.deepcopy(self._disturbances[i]).ahead(int(self._steps[i]), n_steps)

    @property
    def task_batch(self) -> TaskBatch:
        """The rows the sub-envs fly (read only): what a model-based policy plans with."""
        return self._batch

    def episode_start(self, i: int):
        """The :class:`~nes_env.tasks.episode.EpisodeStart` of sub-env i's current episode."""
        return self._starts[i]


def _vector_signature() -> inspect.Signature:
    """``num_envs``, ``max_episode_steps``, ``autoreset_mode`` and every EnvConfig field, so
    that ``help()`` and ``inspect.signature`` show them (the single env's keywords)."""
    own = inspect.signature(AirfoilNESVectorEnv.__init__).parameters
    return inspect.Signature([own["self"], own["num_envs"], own["max_episode_steps"],
                              own["autoreset_mode"], *task_parameters(), own["render_mode"]])


AirfoilNESVectorEnv.__init__.__signature__ = _vector_signature()
