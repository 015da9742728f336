"""What the Gymnasium shells share: action checks, render plumbing, the episode's time limit."""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
from gymnasium import utils

from ..tasks.step import valid_action

__all__ = [
    "EpisodePickle",
    "check_render_mode",
    "checked_action",
    "enclosing_time_limit",
    "human_window",
    "show_frame",
    "warn_no_render_mode",
]


class EpisodePickle(utils.EzPickle):
    """Pickling and ``copy.deepcopy`` that carry the episode: the env is rebuilt from its
    constructor arguments (validated again; a human window opens anew), then its episode
    state — workspace, step count, generator, disturbance — is restored, so a copy made
    mid-episode continues exactly as the original would."""

    _NOT_COPIED = ("_window",)

    def __getstate__(self):
        state = super().__getstate__()
        state["_episode"] = {k: v for k, v in self.__dict__.items()
                             if k not in self._NOT_COPIED and not k.startswith("_ezpickle")}
        return state

    def __setstate__(self, state):
        episode = state.pop("_episode", {})
        super().__setstate__(state)
        self.__dict__.update(episode)
        self._bind_views()

    def _bind_views(self) -> None:
        """Re-create attributes that are views into another (none by default)."""


def checked_action(action, shape: tuple[int, ...], name: str = "action") -> np.ndarray:
    """The action as a C-contiguous float64 array, or a ValueError if it is not a real
    array of that shape with finite values in [-1, 1] (no complex, object or string
    values; any real dtype is converted)."""
    a = np.asarray(action) if not isinstance(action, np.ndarray) else action
    if a.dtype.kind in "fiub" and a.dtype.kind != "b" and a.shape == shape:
        a = np.ascontiguousarray(a, dtype=np.float64)
        if valid_action(a.reshape(-1)):
            return a
    raise ValueError(f"{name} = {action!r} is invalid: valid range finite real values in "
                     f"[-1, 1] of shape {shape}")


def check_render_mode(render_mode: str | None, modes: list[str]) -> str | None:
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode = {render_mode!r} is invalid: valid values {modes} "
                         "or None")
    return render_mode


def human_window(env, title: str):
    """The pygame window of ``render_mode="human"`` (pygame checked now, at construction),
    or None."""
    if env.render_mode != "human":
        return None
    from .rendering import HumanWindow

    return HumanWindow(env.metadata["render_fps"], title)


def show_frame(env, frame: np.ndarray):
    """render()'s result: the frame ("rgb_array"), or None once shown ("human")."""
    if env._window is None:
        return frame
    env._window.show(frame)
    return None


def warn_no_render_mode() -> None:
    """What render() does without a render mode (Gymnasium's convention: warn, no frame)."""
    gym.logger.warn('render() called without render_mode; pass render_mode="rgb_array" to '
                    "gym.make")


def enclosing_time_limit(max_frames: int = 40) -> int | None:
    """``max_episode_steps`` of the TimeLimit wrapper whose ``reset`` is calling the env's
    (the limit ``gym.make(..., max_episode_steps=T)`` set), or None outside one.

    An env cannot see the wrappers around it; the terminal cost charges the steps left to
    the episode's real limit, so the env's reset looks for the TimeLimit among its callers.
    """
    frame = sys._getframe(2)
    for _ in range(max_frames):
        if frame is None:
            return None
        owner = frame.f_locals.get("self")
        if isinstance(owner, gym.wrappers.TimeLimit):
            return int(owner._max_episode_steps)
        frame = frame.f_back
    return None
