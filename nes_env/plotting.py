"""Figures without pyplot: a bare :class:`matplotlib.figure.Figure` needs no backend, so the
library never calls ``matplotlib.use`` (a notebook's or an application's backend is left as
it is) and no figure stays registered in pyplot's global state."""

from __future__ import annotations

from pathlib import Path

__all__ = ["figure_suffixes", "save_figure", "subplots"]


def figure_suffixes() -> tuple[str, ...]:
    """The file name endings a figure can be saved as (``.png``, ``.pdf``, ``.svg``, ...)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(f".{k}" for k in sorted(FigureCanvasBase.get_supported_filetypes()))


def subplots(nrows: int = 1, ncols: int = 1, **kwargs):
    """``(figure, axes)`` as ``pyplot.subplots`` gives them; figure keywords (``figsize``,
    ``constrained_layout``) and axes keywords (``sharex``, ...) as there."""
    from matplotlib.figure import Figure

    fig_keys = ("figsize", "dpi", "constrained_layout", "layout")
    fig = Figure(**{k: kwargs.pop(k) for k in fig_keys if k in kwargs})
    return fig, fig.subplots(nrows, ncols, **kwargs)


def save_figure(fig, path: str | Path, *, overwrite: bool = False, dpi: int = 110,
                name: str = "out", title: str = "") -> Path:
    """Save a figure atomically (:func:`nes_env.files.atomic_output`: nothing half-written,
    nothing existing replaced without ``overwrite``), with an optional ``title``."""
    from .files import atomic_output

    if title:
        fig.suptitle(title)
    with atomic_output(path, overwrite=overwrite, name=name) as tmp:
        fig.savefig(tmp, dpi=dpi, format=Path(path).suffix.lstrip(".") or "png")
    return Path(path)
