"""Figures without pyplot: a new figure, and saving it atomically.

Reports and experiments draw on :class:`matplotlib.figure.Figure` objects so
no GUI backend is touched or switched, and save them through
:func:`geogait.data.fileio.atomic_path` so an interrupted save never leaves a
half-written PNG.
"""

from __future__ import annotations

from geogait.data.fileio import atomic_path
from geogait.errors import refuse_unknown

__all__ = ["new_figure", "save_figure"]


def new_figure(nrows=1, ncols=1, *, figsize=None, **subplot_kw):
    """``(figure, axes)`` drawn without pyplot, so no GUI backend is touched or switched.

    Keyword arguments other than ``figsize`` go to ``Figure.subplots``.

    Parameters
    ----------
    nrows, ncols : int, optional
        Rows and columns of the grid of axes (default 1 each).
    figsize : (float, float), optional, keyword-only
        Width and height of the figure, inches; None (default): matplotlib's ``figure.figsize``.
    **subplot_kw
        Keywords of :meth:`matplotlib.figure.Figure.subplots`: ``sharex``, ``sharey``,
        ``squeeze``, ``width_ratios``, ``height_ratios``, ``subplot_kw``, ``gridspec_kw`` (the
        names the installed matplotlib's ``Figure.subplots`` takes).

    Returns
    -------
    fig : matplotlib.figure.Figure
        The new figure, not registered with pyplot.
    axes : matplotlib.axes.Axes or ndarray of Axes
        As ``Figure.subplots`` returns them (one Axes for a 1 x 1 grid unless ``squeeze=False``).

    Raises
    ------
    UnknownOptionError
        For a keyword ``Figure.subplots`` does not take (before the figure is made).
    """
    import inspect

    from matplotlib.figure import Figure

    taken = [name for name, p in inspect.signature(Figure.subplots).parameters.items()
             if name not in ("self", "nrows", "ncols") and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    refuse_unknown("new_figure", subplot_kw, ["figsize", *taken])
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **subplot_kw)


def save_figure(fig, path, *, dpi: int = 100) -> str:
    """Save ``fig`` to ``path`` atomically (format from the suffix); return the path as a string.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to save.
    path : str or path-like
        The file to write (replaced if it exists); its suffix (``.png``, ``.pdf``, ...) gives the format.
    dpi : int, optional, keyword-only
        Resolution of a raster format, dots per inch (default 100).

    Returns
    -------
    str
        ``path``.
    """
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi)
    return str(path)
