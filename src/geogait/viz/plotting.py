"""Figures without pyplot: a new figure, and saving it atomically.

Reports and experiments draw on :class:`matplotlib.figure.Figure` objects so
no GUI backend is touched or switched, and save them through
:func:`geogait.data.fileio.atomic_path` so an interrupted save never leaves a
half-written PNG.
"""

from __future__ import annotations

from geogait.data.fileio import atomic_path

__all__ = ["new_figure", "save_figure"]


def new_figure(nrows=1, ncols=1, *, figsize=None, **subplot_kw):
    """``(figure, axes)`` drawn without pyplot, so no GUI backend is touched or switched.

    Keyword arguments other than ``figsize`` go to ``Figure.subplots``.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **subplot_kw)


def save_figure(fig, path, *, dpi: int = 100) -> str:
    """Save ``fig`` to ``path`` atomically (format from the suffix); return the path as a string."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi)
    return str(path)
