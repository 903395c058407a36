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
    """The curvature 2-forms of a connection at shapes ``r`` (..., n); arrays (..., dim, n, n)."""

    r: np.ndarray
    A: np.ndarray  # (..., dim, n): the connection itself
    dA: np.ndarray  # exterior derivative, eq. 2.6
    bracket: np.ndarray  # local Lie bracket, eqs. 2.7-2.8

    @property
    def total(self) -> np.ndarray:
        """The total Lie bracket ``DA = dA + [A_i, A_j]`` (eq. 2.5), (..., dim, n, n)."""
        return self.dA + self.bracket

    def component(self, i: int = 0, j: int = 1, part: str = "total") -> np.ndarray:
        """The ``dr_i ^ dr_j`` component of ``part`` ("total", "dA" or "bracket"), (..., dim)."""
        arrays = {"total": self.total, "dA": self.dA, "bracket": self.bracket}
        if part not in arrays:
            raise InputError(f"Curvature.component: part must be one of {sorted(arrays)}, got {part!r}")
        n = self.dA.shape[-1]
        for k in (i, j):
            if isinstance(k, bool) or int(k) != k or not 0 <= k < n:
                raise InputError(f"Curvature.component: shape indices must be integers in [0, {n}), got {k!r}")
        return arrays[part][..., int(i), int(j)]


def exterior_derivative(dAdr) -> np.ndarray:
    """``dA_ij = d_i A_j - d_j A_i`` from ``dAdr[..., a, i, j] = d A^a_i / d r_j`` (eq. 2.6)."""
    dAdr = np.asarray(dAdr)
    return np.swapaxes(dAdr, -1, -2) - dAdr


def local_lie_bracket(A, group=SE2) -> np.ndarray:
    """``[A_i, A_j]`` for all pairs, (..., dim, n, n), from the connection ``A`` (..., dim, n) (eqs. 2.7-2.8)."""
    group = get_group(group)
    A = np.asarray(A)
    if A.ndim < 2 or A.shape[-2] != group.dim:
        raise InputError(f"local_lie_bracket: the connection must have shape (..., {group.dim}, n) "
                         f"on {group.name}, got {A.shape}")
    cols = np.swapaxes(A, -1, -2)  # (..., n, dim)
    b = group.bracket(cols[..., :, None, :], cols[..., None, :, :])  # (..., n, n, dim)
    return np.moveaxis(b, -1, -3)


def connection_of(source):
    """``(connection callable, group)`` of a Stokesian system or of a ``(callable, group)`` pair."""
    if hasattr(source, "connection") and hasattr(source, "shape_dim"):
        return source.connection, get_group(getattr(source, "group", SE2))
    if isinstance(source, tuple) and len(source) == 2 and callable(source[0]):
        return source[0], get_group(source[1])
    if callable(source):
        return source, SE2
    raise InputError(f"expected a Stokesian system (with .connection) or a connection callable, got {source!r}")


def curvature(source, r, *, method: str = "auto") -> Curvature:
    """dA, [A_i, A_j] and DA of ``source`` (a system, or a callable ``r -> A`` on SE(2), or ``(callable, group)``)
    at shapes ``r`` (..., n); derivatives by :func:`~geogait.models.derivatives.connection_jacobian`."""
    connection, group = connection_of(source)
    r = np.asarray(r, dtype=float)
    A, dAdr = connection_jacobian(connection, r, method=method)
    return Curvature(r=r, A=A, dA=exterior_derivative(dAdr), bracket=local_lie_bracket(A, group))
