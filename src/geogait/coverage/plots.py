"""Plots of a gait library: the motions its words reach (Figs. 3.4, 3.7) and a run's coverage per iteration."""

from __future__ import annotations

import numpy as np

from geogait.coverage.cost import reduced_words

__all__ = ["WORD_COLOURS", "plot_horizon", "library_report"]

#: Colours of words of 1..5 letters (Figs. 3.4, 3.7: black, green, blue, magenta, cyan).
WORD_COLOURS = ("black", "green", "blue", "magenta", "cyan")


def plot_horizon(ax_plane, ax_group, nets, k: int = 4, *, goal_box=(1.0, np.pi), title: str = ""):
    """The words of 1..k letters of a library (nets (K, 3)), coloured by length, on the plane and in SE(2).

    Drawn longest first so that short words stay visible; the grey box is
    the goal volume (|x|, |y| <= goal_box[0], |theta| <= goal_box[1]).

    Parameters
    ----------
    ax_plane : matplotlib.axes.Axes
        The plane ``(x, y)`` of the words' net translations (body lengths).
    ax_group : mpl_toolkits.mplot3d.axes3d.Axes3D or None
        A 3-D axes for the words in ``(x, y, theta)``; None draws the plane only.
    nets : array_like (K, 3)
        The library's net motions per cycle on SE(2), ``(x, y, theta)`` in
        body lengths and radians.
    k : int, default 4
        The longest word drawn, in letters; at most ``len(WORD_COLOURS)`` (5).
    goal_box : (float, float), default (1.0, pi), keyword-only
        Half-widths of the goal box: translation (body lengths) and rotation
        (radians).
    title : str, default "", keyword-only
        Title of ``ax_plane``.

    Returns
    -------
    None

    Raises
    ------
    CoverageError
        If ``k`` is not a positive integer.
    """
    nets = np.asarray(nets, dtype=float)
    words, letters = reduced_words(nets, k, return_letters=True)
    lengths = np.count_nonzero(letters >= 0, axis=1)  # the identity (length 0) is not drawn
    t, r = goal_box
    for length in range(k, 0, -1):
        w = words[lengths == length]
        c = WORD_COLOURS[length - 1]
        ax_plane.scatter(w[:, 0], w[:, 1], s=3 if length > 2 else 10, color=c, lw=0, label=f"{length}")
        if ax_group is not None:
            ax_group.scatter(w[:, 0], w[:, 1], w[:, 2], s=2 if length > 2 else 8, color=c, lw=0)
    ax_plane.plot([-t, t, t, -t, -t], [-t, -t, t, t, -t], color="0.5", lw=1)
    ax_plane.plot(0, 0, "o", color="red", ms=3)
    ax_plane.set_aspect("equal", adjustable="datalim")
    ax_plane.set_title(title, fontsize=8)
    if ax_group is not None:
        for zs in (-r, r):
            ax_group.plot([-t, t, t, -t, -t], [-t, -t, t, t, -t], [zs] * 5, color="0.5", lw=0.7)
        for x, y in ((-t, -t), (t, -t), (t, t), (-t, t)):
            ax_group.plot([x, x], [y, y], [-r, r], color="0.5", lw=0.7)
        ax_group.set_xlabel("x", fontsize=7)
        ax_group.set_ylabel("y", fontsize=7)
        ax_group.set_zlabel("theta", fontsize=7)
        ax_group.tick_params(labelsize=6)


def library_report(stages, path, *, title: str = "coverage optimisation", k: int = 4) -> str:
    """A PNG of a library run: h per iteration (measured and exact) and the final library's horizon.

    ``stages``: the :class:`~geogait.coverage.study.LibraryStage` objects in order
    (before and, after a joint locked, after). ``h_true`` may be all NaN (a
    robot: no exact motions).

    Parameters
    ----------
    stages : sequence of LibraryStage
        The stages of one run, in order (at least one); the last one's
        recommended library is drawn (:func:`plot_horizon`).
    path : str or path
        The PNG to write (saved atomically, 100 dpi).
    title : str, default "coverage optimisation", keyword-only
        Title of the h per iteration panel.
    k : int, default 4, keyword-only
        The longest word (the ``h_k`` of the run), at most 5.

    Returns
    -------
    str
        ``path``.
    """
    from geogait.viz.plotting import new_figure, save_figure

    fig, (ax, ax2) = new_figure(1, 2, figsize=(11, 4.5))
    start = 0
    for i, st in enumerate(stages):
        it = start + np.arange(1, len(st.h_measured) + 1)
        ax.plot(it, st.h_measured, "o-", ms=3, color="tab:blue", label="measured" if i == 0 else None)
        if np.any(np.isfinite(st.h_true)):
            ax.plot(it, st.h_true, "s--", ms=3, color="tab:green", label="exact (simulator)" if i == 0 else None)
        if i > 0:
            ax.axvline(start + 0.5, color="0.6", lw=1)
        start += len(st.h_measured)
    ax.set_xlabel("iteration")
    ax.set_ylabel(f"h_{k}")
    ax.set_title(title, fontsize=8, wrap=True)
    ax.legend(fontsize=8)
    last = stages[-1]
    plot_horizon(ax2, None, last.best_nets, k, title=f"words of 1..{k} letters of the recommended library "
                 f"(h_{k} = {last.h_best:.3f})")
    fig.tight_layout()
    return save_figure(fig, path, dpi=100)
