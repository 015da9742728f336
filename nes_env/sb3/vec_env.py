"""Train stable-baselines3 directly on the native vector env.

SB3 algorithms take their own :class:`~stable_baselines3.common.vec_env.VecEnv`, not a
Gymnasium ``VectorEnv``. :class:`SB3VecEnv` adapts :class:`AirfoilNESVectorEnv` (or any
Gymnasium vector env with ``AutoresetMode.SAME_STEP``): ``dones = terminated | truncated``,
a list of per-env info dicts, ``info["terminal_observation"]`` holding the last observation
of a finished episode and ``info["TimeLimit.truncated"]`` as SB3 expects. Seeds set with
``seed()`` and options with ``set_options()`` apply at the next ``reset()``.

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor
    venv = VecMonitor(SB3VecEnv(gym.make_vec("nes_env/AirfoilNES-v0", num_envs=16)))
    PPO("MlpPolicy", venv).learn(10_000)
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from ..layout import dict_writer

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ImportError as err:  # pragma: no cover - the train extra is missing
    from gymnasium.error import DependencyNotInstalled

    raise DependencyNotInstalled(
        'stable-baselines3 is not installed: pip install "nes-env[train]"') from err

__all__ = ["SB3VecEnv"]

_VECTOR_KEYS = ("final_obs", "final_info")
_PER_SUB_ENV = ("episode_start",)  # vector-env methods that take a sub-env index


def _python(v: Any) -> Any:
    """A numpy scalar as the Python scalar SB3's callbacks expect; anything else as it is."""
    return v.item() if isinstance(v, np.generic) else v


class SB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` view of a Gymnasium vector env with same-step autoreset."""

    def __init__(self, vector_env):
        mode = vector_env.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(f"autoreset_mode = {mode!r} is invalid: valid value "
                             f"{AutoresetMode.SAME_STEP} (SB3 resets in the same step)")
        self.venv = vector_env
        super().__init__(vector_env.num_envs, vector_env.single_observation_space,
                         vector_env.single_action_space)
        self._actions: np.ndarray | None = None
        try:
            self.render_mode = vector_env.render_mode
        except AttributeError:
            self.render_mode = None

    def _split(self, infos: dict[str, Any]) -> list[dict[str, Any]]:
        """One info dict per sub-env, numpy scalars as Python ones (``tolist`` converts a
        whole column at once, as ``item`` would each value). The keys every sub-env has
        (the native vector env's, every step) are written into a copy of one template by
        one generated assignment (:func:`~nes_env.layout.dict_writer`; a loop over the
        sub-envs per key cost more than the vector env's step); a key only some sub-envs
        have is then set in theirs."""
        n = self.num_envs
        keys, columns, partial = [], [], []
        full: dict[int, bool] = {}  # by mask: a vector env may share one among its keys
        for key, value in infos.items():
            if key.startswith("_") or key in _VECTOR_KEYS:
                continue
            if isinstance(value, np.ndarray):  # a column of scalars, or each sub-env's row
                column = value.tolist() if value.ndim == 1 else list(value)
            else:
                column = [_python(value[i]) for i in range(n)]
            mask = infos.get(f"_{key}")
            if mask is not None and id(mask) not in full:
                full[id(mask)] = bool(np.all(mask))
            if mask is None or full[id(mask)]:
                keys.append(key)
                columns.append(column)
            else:
                partial.append((key, column, mask))
        template, write = dict.fromkeys(keys), dict_writer(tuple(keys))
        out = []
        for row in zip(*columns, strict=True) if columns else [()] * n:
            info = template.copy()
            write(info, row)
            out.append(info)
        for key, column, mask in partial:
            for i in np.flatnonzero(mask).tolist():
                out[i][key] = column[i]
        return out

    def reset(self):
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        # one options dict per sub-env (set_options may give each its own)
        options = [o or None for o in self._options] if any(self._options) else None
        obs, infos = self.venv.reset(seed=seeds, options=options)
        self.reset_infos = self._split(infos)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        info_list = self._split(infos)
        if np.any(dones):
            final_obs = infos["final_obs"]
            for i in np.nonzero(dones)[0]:
                info_list[i]["terminal_observation"] = final_obs[i]
                info_list[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                final = infos.get("final_info", {})
                for key, value in final.items():
                    if not key.startswith("_"):
                        info_list[i][key] = _python(value[i])
        return obs, rewards.astype(np.float32), dones, info_list

    def close(self) -> None:
        self.venv.close()

    # The native vector env is one object: an attribute or method of "sub-env i" is the
    # vector env's own, asked once per index (or, for a per-sub-env value, its row i).
    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        if indices is not None and sorted(self._get_indices(indices)) != list(
                range(self.num_envs)):
            raise ValueError(f"indices = {indices!r} is invalid: the native vector env has one "
                             "set of attributes for all sub-envs (valid: None or every index)")
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        """``method_name(i, *args)`` for each index i if the vector env's method takes a
        sub-env index (``episode_start``), else the method once, its result per index."""
        method = getattr(self.venv, method_name)
        index = self._get_indices(indices)
        if method_name in _PER_SUB_ENV:
            return [method(i, *method_args, **method_kwargs) for i in index]
        result = method(*method_args, **method_kwargs)
        return [result for _ in index]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs
