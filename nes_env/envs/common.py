"""What the Gymnasium shells share: action checks, render plumbing, signatures and keyword tables generated from :class:`~nes_env.tasks.config.EnvConfig`."""

from __future__ import annotations

import inspect
import textwrap
from dataclasses import fields

import gymnasium as gym
import numpy as np
from gymnasium import utils

from ..tasks.config import EnvConfig, keyword_table
from ..tasks.step import valid_action

__all__ = [
    "EpisodePickle",
    "check_render_mode",
    "checked_action",
    "human_window",
    "show_frame",
    "task_parameters",
    "warn_no_render_mode",
    "with_keyword_table",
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
    raise ValueError(f"{name} = {_brief(action)} is invalid: valid range finite real values "
                     f"in [-1, 1] of shape {shape}")


def _brief(value) -> str:
    """A value as a short one-line text (an array by its shape, dtype and first entries)."""
    try:
        a = np.asarray(value)
    except Exception:  # an object numpy cannot take
        a = None
    if a is not None and a.size > 4:
        first = np.array2string(a.reshape(-1)[:4], separator=", ", max_line_width=10**6)
        return f"array of shape {a.shape}, {a.dtype}, first {first}"
    text = " ".join(repr(value).split())
    return text if len(text) <= 120 else text[:119] + "…"


def check_render_mode(render_mode: str | None, modes: list[str]) -> str | None:
    if render_mode is not None and (not isinstance(render_mode, str) or render_mode not in modes):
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


def task_parameters(exclude: tuple[str, ...] = ()) -> list[inspect.Parameter]:
    """Every EnvConfig field (but ``exclude``) as a keyword-only parameter with its default
    and type: the env signatures are built from these, so they cannot disagree with the
    config."""
    return [inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default,
                              annotation=f.type)
            for f in fields(EnvConfig) if f.name not in exclude]


def with_keyword_table(doc: str, names=None, own: str = "") -> str:
    """An env docstring with the keyword table generated from EnvConfig (``names``: those
    the env takes) after its ``## Arguments`` paragraph, and ``own`` rows (the env's own
    keywords) first."""
    table = keyword_table(names)
    if own:
        head, rows = table.split("\n", 2)[:2], table.split("\n", 2)[2]
        table = "\n".join(head) + "\n" + own + rows
    block = textwrap.indent(table, "    ")
    return doc.replace("    ## Version History", block + "\n    ## Version History")
