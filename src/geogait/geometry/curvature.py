"""Constraint curvature of a local connection: dA, the local Lie bracket and their sum (thesis eqs. 2.5-2.8).

With body velocity ``xi = A(r) rdot`` (DESIGN.md §2, no minus sign) the net
motion of a small loop of signed area ``a`` in the ``(r_i, r_j)`` plane about
``r`` is ``log g = DA_ij(r) a + O(a^{3/2})``, where

* ``dA_ij = d A_j / d r_i - d A_i / d r_j`` (eq. 2.6, the curl: ``∮ A dr``
  by Stokes' theorem),
* ``[A_i, A_j]`` is the Lie bracket of the group's algebra applied to the
  connection's columns (eqs. 2.7-2.8; on SE(2) the translation rows
  ``(A_i^y A_j^th - A_j^y A_i^th, A_j^x A_i^th - A_i^x A_j^th)``): the
  second-order term of composing the loop's steps,
  ``log(exp(X) exp(Y)) = X + Y + [X, Y] / 2 + ...``,
* ``DA_ij = dA_ij + [A_i, A_j]``, the total Lie bracket (eq. 2.5).

Both terms carry the sign of this convention: under ``xi = -A rdot``
(Hatton & Choset's) the bracket term changes sign relative to ``dA``.
Every array keeps a pair of shape axes: ``(..., dim, n, n)``, antisymmetric
in the last two (``[..., a, i, j]`` is the ``dr_i ^ dr_j`` component of
body coordinate ``a``).

Under a change of body frame ``g' = g h(r)`` the total Lie bracket is
covariant, ``DA' = Ad_{h^-1} DA`` (so its rotation row is unchanged on
SE(2)), while ``dA`` and the bracket separately are not;
:mod:`geogait.geometry.frames` relies on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geogait.errors import InputError
from geogait.lie.groups import SE2, get_group
from geogait.models.derivatives import connection_jacobian

__all__ = ["Curvature", "exterior_derivative", "local_lie_bracket", "curvature", "connection_of"]


@dataclass(frozen=True)
class Curvature:
    """The curvature 2-forms of a connection at shapes ``r`` (..., n); arrays (..., dim, n, n).

    Built by :func:`curvature`. Shapes are in the system's shape units
    (radians for joint angles); the connection is body velocity per unit of
    shape velocity (translation rows in body lengths, the rotation row in
    radians, per unit of shape), and the 2-forms are net motion per unit of
    signed shape area (body lengths or radians per rad^2 for joint angles).

    Attributes
    ----------
    r : ndarray (..., n)
        The shapes at which the forms are evaluated.
    A : ndarray (..., dim, n)
        The connection ``A(r)`` itself (``xi = A rdot``, DESIGN.md §2).
    dA : ndarray (..., dim, n, n)
        The exterior derivative ``dA_ij = d A_j / d r_i - d A_i / d r_j``
        (eq. 2.6), antisymmetric in the last two axes.
    bracket : ndarray (..., dim, n, n)
        The local Lie bracket ``[A_i, A_j]`` (eqs. 2.7-2.8), antisymmetric in
        the last two axes.
    """

    r: np.ndarray
    A: np.ndarray  # (..., dim, n): the connection itself
    dA: np.ndarray  # exterior derivative, eq. 2.6
    bracket: np.ndarray  # local Lie bracket, eqs. 2.7-2.8

    @property
    def total(self) -> np.ndarray:
        """The total Lie bracket ``DA = dA + [A_i, A_j]`` (eq. 2.5), (..., dim, n, n)."""
        return self.dA + self.bracket

    def component(self, i: int = 0, j: int = 1, part: str = "total") -> np.ndarray:
        """The ``dr_i ^ dr_j`` component of ``part`` ("total", "dA" or "bracket"), (..., dim).

        Parameters
        ----------
        i, j : int, default 0 and 1
            Shape indices in ``[0, n)`` of the plane ``dr_i ^ dr_j``; swapping
            them flips the sign (the forms are antisymmetric).
        part : {"total", "dA", "bracket"}, default "total"
            Which form: the total Lie bracket ``DA`` (eq. 2.5), the exterior
            derivative ``dA`` (eq. 2.6) or the local Lie bracket (eqs. 2.7-2.8).

        Returns
        -------
        ndarray (..., dim)
            One value per body coordinate at each shape of :attr:`r`.

        Raises
        ------
        InputError
            For an unknown ``part`` or a shape index that is not an integer in
            ``[0, n)``.
        """
        arrays = {"total": self.total, "dA": self.dA, "bracket": self.bracket}
        if part not in arrays:
            raise InputError(f"Curvature.component: part must be one of {sorted(arrays)}, got {part!r}")
        n = self.dA.shape[-1]
        for k in (i, j):
            if isinstance(k, bool) or int(k) != k or not 0 <= k < n:
                raise InputError(f"Curvature.component: shape indices must be integers in [0, {n}), got {k!r}")
        return arrays[part][..., int(i), int(j)]


def exterior_derivative(dAdr) -> np.ndarray:
    """``dA_ij = d_i A_j - d_j A_i`` from ``dAdr[..., a, i, j] = d A^a_i / d r_j`` (eq. 2.6).

    Parameters
    ----------
    dAdr : array_like (..., dim, n, n)
        The shape derivative of the connection, ``dAdr[..., a, i, j] = d A^a_i / d r_j``
        (the second output of :func:`~geogait.models.derivatives.connection_jacobian`);
        complex values pass through (the complex-step Jacobian of
        :mod:`geogait.geometry.data`).

    Returns
    -------
    ndarray (..., dim, n, n)
        ``dA``, antisymmetric in the last two axes: ``[..., a, i, j]`` is the
        ``dr_i ^ dr_j`` component of body coordinate ``a``.
    """
    dAdr = np.asarray(dAdr)
    return np.swapaxes(dAdr, -1, -2) - dAdr


def local_lie_bracket(A, group=SE2) -> np.ndarray:
    """``[A_i, A_j]`` for all pairs, (..., dim, n, n), from the connection ``A`` (..., dim, n) (eqs. 2.7-2.8).

    Parameters
    ----------
    A : array_like (..., dim, n)
        The connection: column ``i`` is the body velocity per unit ``rdot_i``.
    group : LieGroup, str or dict, default SE2
        The group of the body velocities (anything :func:`~geogait.lie.groups.get_group`
        takes); its algebra's bracket is applied to the columns.

    Returns
    -------
    ndarray (..., dim, n, n)
        ``[..., a, i, j]`` is body coordinate ``a`` of ``[A_i, A_j]``;
        antisymmetric in the last two axes (zero on a commutative group).

    Raises
    ------
    InputError
        If ``A`` is not of shape ``(..., group.dim, n)``.
    GroupError, GroupTypeError
        For a ``group`` that :func:`~geogait.lie.groups.get_group` does not resolve.
    """
    group = get_group(group)
    A = np.asarray(A)
    if A.ndim < 2 or A.shape[-2] != group.dim:
        raise InputError(f"local_lie_bracket: the connection must have shape (..., {group.dim}, n) "
                         f"on {group.name}, got {A.shape}")
    cols = np.swapaxes(A, -1, -2)  # (..., n, dim)
    b = group.bracket(cols[..., :, None, :], cols[..., None, :, :])  # (..., n, n, dim)
    return np.moveaxis(b, -1, -3)


def connection_of(source):
    """``(connection callable, group)`` of a Stokesian system or of a ``(callable, group)`` pair.

    Parameters
    ----------
    source : StokesianSystem, callable or tuple
        A system (anything with ``connection`` and ``shape_dim``; its
        ``group``, default SE(2)), a connection callable ``r (..., n) -> A (..., dim, n)``
        on SE(2), or a pair ``(callable, group)``.

    Returns
    -------
    tuple
        ``(connection, group)``: the callable ``r -> A`` and the resolved
        :class:`~geogait.lie.groups.LieGroup`.

    Raises
    ------
    InputError
        If ``source`` is none of these.
    """
    if hasattr(source, "connection") and hasattr(source, "shape_dim"):
        return source.connection, get_group(getattr(source, "group", SE2))
    if isinstance(source, tuple) and len(source) == 2 and callable(source[0]):
        return source[0], get_group(source[1])
    if callable(source):
        return source, SE2
    raise InputError(f"expected a Stokesian system (with .connection) or a connection callable, got {source!r}")


def curvature(source, r, *, method: str = "auto") -> Curvature:
    """dA, [A_i, A_j] and DA of ``source`` (a system, or a callable ``r -> A`` on SE(2), or ``(callable, group)``)
    at shapes ``r`` (..., n); derivatives by :func:`~geogait.models.derivatives.connection_jacobian`.

    Parameters
    ----------
    source : StokesianSystem, callable or tuple
        What :func:`connection_of` takes: a system, a connection callable
        ``r (..., n) -> A (..., dim, n)`` on SE(2), or ``(callable, group)``.
    r : array_like (..., n)
        Shapes (the system's shape units: radians for joint angles); any
        leading axes.
    method : {"auto", "complex", "central"}, default "auto", keyword-only
        How the connection's shape derivative is taken
        (:data:`~geogait.models.derivatives.DERIVATIVE_METHODS`): complex step,
        fourth-order central differences, or complex step where the
        connection computes in complex arithmetic and central differences
        otherwise.

    Returns
    -------
    Curvature
        ``A``, ``dA`` and the bracket at ``r`` (``.total`` is ``DA``).

    Raises
    ------
    InputError
        For a ``source`` :func:`connection_of` does not take, an unknown
        ``method``, non-finite shapes, a connection of the wrong shape, or
        ``method="complex"`` on a connection that does not compute in
        complex arithmetic.
    """
    connection, group = connection_of(source)
    r = np.asarray(r, dtype=float)
    A, dAdr = connection_jacobian(connection, r, method=method)
    return Curvature(r=r, A=A, dA=exterior_derivative(dAdr), bracket=local_lie_bracket(A, group))
