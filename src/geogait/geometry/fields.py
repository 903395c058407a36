"""Connection vector fields and curvature over a 2-D shape space or a 2-D slice of one.

A :class:`ShapeSlice` is the plane ``r = center + u e_i + v e_j`` through
``center`` spanned by shape axes ``i, j`` (the whole shape space when
``n = 2``). Restricted to it, a connection's vector field for body coordinate
``a`` is ``(A^a_i, A^a_j)`` (Hatton & Choset's connection vector fields;
``xi^a = A^a . rdot``, so a gait running along the arrows gains ``xi^a``),
and the curvature of the restricted connection is the ``(i, j)`` component
of the full one (pull-back commutes with d and with the bracket).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geogait.errors import InputError
from geogait.geometry.curvature import Curvature, connection_of, curvature

__all__ = ["ShapeSlice", "SliceFields", "slice_fields", "DEFAULT_GRID_POINTS"]

#: Grid points per axis of :func:`slice_fields` (the heat maps of ``geogait geometry``).
DEFAULT_GRID_POINTS = 61


@dataclass(frozen=True)
class ShapeSlice:
    """The plane ``center + u e_i + v e_j`` of an ``n``-D shape space, ``axes = (i, j)``.

    Parameters
    ----------
    center : array_like (n,)
        The shape the plane passes through (``u = v = 0``), ``n >= 2`` finite
        values in the system's shape units (radians for joint angles).
    axes : tuple of two int, default (0, 1)
        The shape indices ``(i, j)`` spanning the plane: two different
        integers in ``[0, n)``; ``u`` runs along ``r_i`` and ``v`` along ``r_j``.

    Raises
    ------
    InputError
        For a center that is not a finite vector of at least two values, or
        axes that are not two different indices in ``[0, n)``.
    """

    center: np.ndarray  # (n,)
    axes: tuple[int, int] = (0, 1)

    def __post_init__(self):
        c = np.asarray(self.center, dtype=float)
        if c.ndim != 1 or c.size < 2 or not np.all(np.isfinite(c)):
            raise InputError(f"ShapeSlice: center must be a finite vector of >= 2 shape values, got {self.center!r}")
        i, j = self.axes
        if any(isinstance(k, bool) or int(k) != k or not 0 <= k < c.size for k in (i, j)) or i == j:
            raise InputError(f"ShapeSlice: axes must be two different shape indices in [0, {c.size}), got {self.axes!r}")
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "axes", (int(i), int(j)))

    @property
    def shape_dim(self) -> int:
        return self.center.size

    def points(self, u, v) -> np.ndarray:
        """Shapes (..., n) at slice coordinates u, v (broadcast).

        Parameters
        ----------
        u, v : array_like
            Slice coordinates along ``axes[0]`` and ``axes[1]``, offsets from
            :attr:`center` in shape units; broadcast against each other.

        Returns
        -------
        ndarray (..., n)
            ``center + u e_i + v e_j``, with the broadcast shape of ``u, v``
            leading.
        """
        u, v = np.broadcast_arrays(np.asarray(u, dtype=float), np.asarray(v, dtype=float))
        r = np.broadcast_to(self.center, u.shape + (self.shape_dim,)).copy()
        r[..., self.axes[0]] += u
        r[..., self.axes[1]] += v
        return r

    def coordinates(self, r) -> np.ndarray:
        """Slice coordinates (..., 2) of shapes r (..., n) (their projection on the plane).

        Parameters
        ----------
        r : array_like (..., n)
            Shapes; components off the slice axes are ignored.

        Returns
        -------
        ndarray (..., 2)
            ``(u, v) = (r_i - center_i, r_j - center_j)``.
        """
        r = np.asarray(r, dtype=float)
        return (r - self.center)[..., list(self.axes)]

    def restrict(self, A) -> np.ndarray:
        """The connection's columns along the slice, (..., dim, 2).

        Parameters
        ----------
        A : array_like (..., dim, n)
            A connection at shapes of the slice.

        Returns
        -------
        ndarray (..., dim, 2)
            Columns ``i`` and ``j``: the connection vector field
            ``(A^a_i, A^a_j)`` of each body coordinate ``a``.
        """
        return np.asarray(A)[..., list(self.axes)]


@dataclass(frozen=True)
class SliceFields:
    """Fields on a ``(len(v), len(u))`` grid of a slice (rows are v, as for ``imshow``/``pcolormesh``).

    Built by :func:`slice_fields` (or :func:`~geogait.geometry.frames.reframe_fields`).

    Attributes
    ----------
    plane : ShapeSlice
        The slice.
    u, v : ndarray (nu,) and (nv,)
        The grid's slice coordinates along ``plane.axes[0]`` and
        ``plane.axes[1]``, increasing, in shape units.
    A : ndarray (nv, nu, dim, 2)
        The connection vector fields: ``A[q, p, a]`` is ``(A^a_i, A^a_j)`` at
        ``(u[p], v[q])``.
    curvature : Curvature
        The full curvature on the grid (``r`` (nv, nu, n), forms
        (nv, nu, dim, n, n)); :attr:`total`, :attr:`dA` and :attr:`bracket`
        are its components in the slice plane.
    """

    plane: ShapeSlice
    u: np.ndarray
    v: np.ndarray
    A: np.ndarray  # (nv, nu, dim, 2): the connection vector fields
    curvature: Curvature  # on the grid, full (..., dim, n, n) components

    @property
    def total(self) -> np.ndarray:
        """DA of the slice plane, (nv, nu, dim)."""
        return self.curvature.component(*self.plane.axes)

    @property
    def dA(self) -> np.ndarray:
        return self.curvature.component(*self.plane.axes, part="dA")

    @property
    def bracket(self) -> np.ndarray:
        return self.curvature.component(*self.plane.axes, part="bracket")


def _grid_axis(extent, n, name):
    lo, hi = (-float(extent), float(extent)) if np.ndim(extent) == 0 else map(float, extent)
    if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
        raise InputError(f"slice_fields: {name} extent must be a positive half-width or (lo, hi) with hi > lo, "
                         f"got {extent!r}")
    return np.linspace(lo, hi, n)


def slice_fields(source, *, extent=np.pi, extent_v=None, n: int = DEFAULT_GRID_POINTS,
                 plane: ShapeSlice | None = None, method: str = "auto") -> SliceFields:
    """Connection vector fields and curvature of ``source`` over a slice.

    ``source`` is a Stokesian system (or what :func:`~geogait.geometry.curvature.curvature`
    takes; then ``plane`` is required). ``extent`` is a half-width or a
    ``(lo, hi)`` range of the slice coordinates, ``extent_v`` that of the
    second axis when it differs; ``n`` grid points per axis; ``plane``
    defaults to axes (0, 1) through the shape origin.

    Parameters
    ----------
    source : StokesianSystem, callable or tuple
        A system, or what :func:`~geogait.geometry.curvature.connection_of`
        takes (a connection callable on SE(2) or ``(callable, group)``; then
        ``plane`` is required).
    extent : float or (float, float), default pi, keyword-only
        Half-width ``e`` (the range ``[-e, e]``) or ``(lo, hi)`` range of the
        first slice coordinate ``u``, in shape units (radians for joint
        angles); also of ``v`` unless ``extent_v`` is given.
    extent_v : float or (float, float), optional, keyword-only
        The same for the second slice coordinate ``v`` (default ``extent``).
    n : int, default :data:`DEFAULT_GRID_POINTS` (61), keyword-only
        Grid points per axis, at least 3.
    plane : ShapeSlice, optional, keyword-only
        The slice; default axes (0, 1) through the origin of a system's
        shape space.
    method : {"auto", "complex", "central"}, default "auto", keyword-only
        How the connection's derivative is taken
        (:func:`~geogait.geometry.curvature.curvature`).

    Returns
    -------
    SliceFields
        The fields on the ``(n, n)`` grid.

    Raises
    ------
    InputError
        For ``n`` not an integer >= 3, a bare callable without ``plane``, an
        extent that is not a positive half-width or ``(lo, hi)`` with
        ``hi > lo``, or what :func:`~geogait.geometry.curvature.curvature` refuses.
    """
    if isinstance(n, bool) or int(n) != n or n < 3:
        raise InputError(f"slice_fields: n must be an integer >= 3, got {n!r}")
    if plane is None:
        dim = getattr(source, "shape_dim", None)
        if dim is None:
            raise InputError("slice_fields: pass plane= (a ShapeSlice) for a bare connection callable")
        plane = ShapeSlice(np.zeros(int(dim)))
    connection_of(source)
    u = _grid_axis(extent, int(n), "u")
    v = _grid_axis(extent if extent_v is None else extent_v, int(n), "v")
    U, V = np.meshgrid(u, v)
    c = curvature(source, plane.points(U, V), method=method)
    return SliceFields(plane=plane, u=u, v=v, A=plane.restrict(c.A), curvature=c)
