"""Connection vector fields, curvature heat maps and data-driven curvature, in the report style.

Every function draws on a Matplotlib ``Axes`` it is given (see
:func:`geogait.viz.plotting.new_figure`), so callers compose panels freely.
"""

from __future__ import annotations

import numpy as np

from geogait.errors import InputError

__all__ = ["plot_connection_field", "plot_curvature", "plot_gaits", "plot_model_curvature", "component_index",
           "QUIVER_POINTS"]

#: Arrows per axis of a connection vector field (a subsample of the grid).
QUIVER_POINTS = 17
_NAMES = {"x": 0, "y": 1, "theta": 2}


def component_index(component, dim: int) -> int:
    """Index of a body coordinate given as "x", "y", "theta" or an integer.

    Parameters
    ----------
    component : str or int
        ``"x"``, ``"y"``, ``"theta"`` (indices 0, 1, 2) or an index.
    dim : int
        The number of body coordinates (the group's dimension).

    Returns
    -------
    int
        The index, in ``[0, dim)``.

    Raises
    ------
    InputError
        For another name, a bool, or an index outside ``[0, dim)``.
    """
    a = _NAMES.get(component, component)
    if isinstance(a, bool) or not isinstance(a, (int, np.integer)) or not 0 <= a < dim:
        raise InputError(f"component must be one of {sorted(_NAMES)} or an index in [0, {dim}), got {component!r}")
    return int(a)


def _labels(ax, fields):
    i, j = fields.plane.axes
    ax.set_xlabel(f"r{i}")
    ax.set_ylabel(f"r{j}")
    ax.set_aspect("equal")


def plot_gaits(ax, fields, gaits, *, colors=("tab:red", "tab:green", "tab:orange", "tab:purple"), labels=None):
    """Draw gaits (callables of phase, or (N, n) shape arrays) projected on the slice, with direction arrows.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    fields : SliceFields
        Its ``plane`` projects the gaits' shapes on slice coordinates.
    gaits : iterable
        Each a callable of phase (radians; sampled at 256 phases over one
        cycle) returning shapes (..., n), or an array (N, n) of one cycle's
        shapes (drawn closed).
    colors : sequence of str, default ("tab:red", "tab:green", "tab:orange", "tab:purple"), keyword-only
        Matplotlib colours, cycled over the gaits.
    labels : sequence of str, optional, keyword-only
        A legend label per gait (default none).

    Returns
    -------
    None
    """
    phi = np.linspace(0, 2 * np.pi, 256)
    for k, g in enumerate(gaits):
        pts = np.asarray(g(phi) if callable(g) else g, dtype=float)
        uv = fields.plane.coordinates(pts)
        if not callable(g):
            uv = np.vstack([uv, uv[:1]])
        c = colors[k % len(colors)]
        ax.plot(uv[:, 0], uv[:, 1], color=c, lw=2, label=None if labels is None else labels[k])
        m = len(uv) // 4
        ax.annotate("", xy=uv[m + 1], xytext=uv[m], arrowprops=dict(arrowstyle="->", color=c, lw=2))


def plot_connection_field(ax, fields, component="x", *, gaits=(), labels=None, n_arrows: int = QUIVER_POINTS):
    """The connection vector field ``(A^a_i, A^a_j)`` of one body coordinate over the slice.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    fields : SliceFields
        The fields (:func:`~geogait.geometry.fields.slice_fields`).
    component : str or int, default "x"
        The body coordinate (:func:`component_index`).
    gaits : iterable, default (), keyword-only
        Gaits drawn on top (:func:`plot_gaits`).
    labels : sequence of str, optional, keyword-only
        Their legend labels.
    n_arrows : int, default :data:`QUIVER_POINTS` (17), keyword-only
        About how many arrows per axis (every ``len(u) // n_arrows``-th grid point).

    Returns
    -------
    None

    Raises
    ------
    InputError
        For an unknown ``component``.
    """
    a = component_index(component, fields.A.shape[-2])
    step = max(1, len(fields.u) // n_arrows)
    U, V = np.meshgrid(fields.u[::step], fields.v[::step])
    F = fields.A[::step, ::step, a, :]
    ax.quiver(U, V, F[..., 0], F[..., 1], color="k", angles="xy", pivot="mid", width=0.004)
    plot_gaits(ax, fields, gaits, labels=labels)
    _labels(ax, fields)
    ax.set_title(f"connection vector field A^{component}")


def plot_curvature(ax, fields, component="x", *, part: str = "total", gaits=(), labels=None, zero_level=True):
    """Heat map of one component of the curvature (``part`` "total", "dA" or "bracket"), zero contour in black.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw (a colour bar is added beside it).
    fields : SliceFields
        The fields (:func:`~geogait.geometry.fields.slice_fields`).
    component : str or int, default "x"
        The body coordinate (:func:`component_index`).
    part : {"total", "dA", "bracket"}, default "total", keyword-only
        The form drawn: ``DA``, ``dA`` or the local Lie bracket, in the slice plane.
    gaits : iterable, default (), keyword-only
        Gaits drawn on top (:func:`plot_gaits`).
    labels : sequence of str, optional, keyword-only
        Their legend labels.
    zero_level : bool, default True, keyword-only
        Draw the zero contour (when the component changes sign on the grid).

    Returns
    -------
    None

    Raises
    ------
    InputError
        For an unknown ``component``.
    KeyError
        For another ``part``.
    """
    a = component_index(component, fields.A.shape[-2])
    Z = {"total": fields.total, "dA": fields.dA, "bracket": fields.bracket}[part][..., a]
    lim = float(np.abs(Z).max()) or 1.0
    mesh = ax.pcolormesh(fields.u, fields.v, Z, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="auto")
    if zero_level and Z.min() < 0 < Z.max():
        ax.contour(fields.u, fields.v, Z, [0.0], colors="k", linewidths=1)
    ax.figure.colorbar(mesh, ax=ax, shrink=0.8)
    plot_gaits(ax, fields, gaits, labels=labels)
    _labels(ax, fields)
    ax.set_title({"total": "DA", "dA": "dA", "bracket": "[A_i, A_j]"}[part] + f"^{component}")


def plot_model_curvature(ax, mc, component="x", pair=(0, 1), *, true=None, band: float = 1.96):
    """Data-driven curvature along the gait (with a ``band`` x standard-error band) against phase.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    mc : ModelCurvature
        The model's curvature (:func:`~geogait.geometry.data.model_curvature`).
    component : str or int, default "x"
        The body coordinate (:func:`component_index`).
    pair : (int, int), default (0, 1)
        The shape indices ``(i, j)`` of the plane ``dr_i ^ dr_j``.
    true : ndarray (M, dim, n, n), optional, keyword-only
        The true total Lie bracket at the model's gait points
        (``curvature(system, mc.curvature.r).total``), drawn dashed.
    band : float, default 1.96, keyword-only
        Half-width of the shaded band, in standard errors (1.96: a 95 %
        band for Gaussian errors).

    Returns
    -------
    None

    Raises
    ------
    InputError
        For an unknown ``component``.
    """
    a = component_index(component, mc.total.shape[-3])
    i, j = pair
    y, s = mc.total[:, a, i, j], mc.total_se[:, a, i, j]
    ax.fill_between(mc.phases, y - band * s, y + band * s, color="tab:blue", alpha=0.25,
                    label=f"model ± {band:g} s.e.")
    ax.plot(mc.phases, y, color="tab:blue", lw=1.5)
    if true is not None:
        ax.plot(mc.phases, true[:, a, i, j], color="k", lw=1.2, ls="--", label="true")
    ax.set_xlabel("phase (rad)")
    ax.set_ylabel(f"DA^{component}_{i}{j}")
    ax.legend(fontsize=8)
