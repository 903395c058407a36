"""The interface of a Stokesian (kinematic, dissipative) locomotor.

A Stokesian system is fully described by two shape-dependent fields
(thesis §2.2, eqs. 2.1–2.2):

* the local connection ``A(r)`` of shape ``(..., group.dim, n)`` (3 rows on
  SE(2), the default ``group``), with body velocity ``xi = A(r) @ rdot``
  (DESIGN.md §2: *no* minus sign), and
* the metric ``M(r)`` of shape ``(..., n, n)``, symmetric positive definite,
  with cost rate (dissipated power) ``rdot^T M(r) rdot``.

Both are batched over any leading axes of ``r`` (``(..., n)``).

Complex step. The built-in systems accept complex shapes and evaluate them
with complex (analytic) arithmetic, so ``A(r + i h e_j).imag / h`` (``h``
tiny, e.g. 1e-30) is the derivative ``dA/dr_j`` to rounding, and the real
part is ``A(r)`` to a few ulp (complex BLAS/LAPACK kernels sum in another
order than the real ones). Real input takes exactly the real code path. Implementations must therefore allocate arrays with the
input's dtype and avoid non-analytic operations (``abs``, ``maximum``,
comparisons of values, conjugation) on shape-dependent quantities.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from geogait.lie.groups import SE2, LieGroup

__all__ = ["StokesianSystem", "LinkedDragSwimmer", "check_shapes"]


def check_shapes(r, n: int, who: str) -> np.ndarray:
    """Return ``r`` as an array of shape (..., n), or raise ValueError.

    Real (and integer, boolean, ...) input becomes a float array; complex
    input stays complex (at least double precision), so that complex-step
    differentiation, ``A(r + i h e_j).imag / h``, flows through the systems.

    Parameters
    ----------
    r : array_like
        Shapes; the last axis must have length ``n``.
    n : int
        The number of shape variables expected.
    who : str
        The caller, prefixing the error message.

    Returns
    -------
    ndarray, shape (..., n)
        ``r`` as a float array (complex input: a complex array of at least double precision).

    Raises
    ------
    ValueError
        If ``r`` is a scalar or its last axis is not of length ``n``.
    """
    if np.iscomplexobj(r):
        r = np.asarray(r)
        r = r.astype(np.result_type(r, float), copy=False)
    else:
        r = np.asarray(r, dtype=float)
    if r.ndim == 0 or r.shape[-1] != n:
        raise ValueError(
            f"{who}: shapes must have shape (..., {n}), got {r.shape}"
        )
    return r


class StokesianSystem(ABC):
    """A ground-truth source of ``A(r)`` and ``M(r)``; see the module docstring."""

    #: number of shape variables n
    shape_dim: int
    #: the Lie group the body moves on; ``A(r)`` has ``group.dim`` rows. The
    #: plants and :func:`~geogait.systems.simulate` reconstruct poses on it.
    group: LieGroup = SE2

    @abstractmethod
    def connection(self, r) -> np.ndarray:
        """Local connection A(r), shape (..., 3, n).

        Parameters
        ----------
        r : array_like, shape (..., n)
            Shapes (``n = shape_dim``; joint angles in radians, slider extensions in body
            lengths), any leading batch axes; may be complex (complex step, see the module
            docstring).

        Returns
        -------
        ndarray, shape (..., group.dim, n)
            ``A(r)``, with body velocity ``xi = A(r) @ rdot`` (3 rows on SE(2): forward and
            lateral speed in body lengths per unit shape change, rotation in rad per unit).
        """

    @abstractmethod
    def metric(self, r) -> np.ndarray:
        """Metric M(r), shape (..., n, n).

        Parameters
        ----------
        r : array_like, shape (..., n)
            Shapes (``n = shape_dim``; joint angles in radians, slider extensions in body
            lengths), any leading batch axes; may be complex (complex step, see the module
            docstring).

        Returns
        -------
        ndarray, shape (..., n, n)
            ``M(r)``, symmetric positive definite; the cost rate is ``rdot^T M(r) rdot``.
        """

    def connection_and_metric(self, r) -> tuple[np.ndarray, np.ndarray]:
        """Both fields at once (subclasses override when that saves work).

        Parameters
        ----------
        r : array_like, shape (..., n)
            Shapes (``n = shape_dim``; joint angles in radians, slider extensions in body
            lengths), any leading batch axes; may be complex (complex step, see the module
            docstring).

        Returns
        -------
        A : ndarray, shape (..., group.dim, n)
            The local connection, as :meth:`connection`.
        M : ndarray, shape (..., n, n)
            The metric, as :meth:`metric`.
        """
        return self.connection(r), self.metric(r)

    def body_velocity(self, r, rdot) -> np.ndarray:
        """xi = A(r) rdot, shape (..., 3).

        Parameters
        ----------
        r : array_like, shape (..., n)
            Shapes (``n = shape_dim``; joint angles in radians, slider extensions in body
            lengths), any leading batch axes; may be complex (complex step, see the module
            docstring).
        rdot : array_like, shape (..., n)
            Shape velocities (rad/s for joints), broadcastable with ``r``.

        Returns
        -------
        ndarray, shape (..., group.dim)
            Body velocity ``xi`` (on SE(2): forward and lateral speed in body lengths/s,
            turning rate in rad/s), in the body frame.
        """
        return np.einsum("...ij,...j->...i", self.connection(r), rdot)

    def power(self, r, rdot) -> np.ndarray:
        """Cost rate rdot^T M(r) rdot, shape (...).

        Parameters
        ----------
        r : array_like, shape (..., n)
            Shapes (``n = shape_dim``; joint angles in radians, slider extensions in body
            lengths), any leading batch axes; may be complex (complex step, see the module
            docstring).
        rdot : array_like, shape (..., n)
            Shape velocities (rad/s for joints), broadcastable with ``r``; real.

        Returns
        -------
        ndarray, shape (...)
            The dissipated power ``rdot^T M(r) rdot``.
        """
        rdot = np.asarray(rdot, dtype=float)
        return np.einsum("...i,...ij,...j->...", rdot, self.metric(r), rdot)


def _rot(beta):
    """Rotation matrices R(beta), shape (..., 2, 2)."""
    c, s = np.cos(beta), np.sin(beta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


class LinkedDragSwimmer(StokesianSystem):
    """Rigid slender links in a fluid with linear resistive-force drag.

    A subclass gives, in the body frame, each link's centre ``p_i`` and
    direction ``beta_i`` and their derivatives with respect to the shape.
    A link of length ``L`` moving with velocity ``(u, v)`` along/across its
    axis and angular rate ``w`` about its centre feels the drag wrench
    ``-D (u, v, w)`` with ``D = diag(L, k L, k L^3 / 12)`` (``k`` the
    lateral/longitudinal drag ratio; longitudinal drag 1 per unit length;
    the rotational term is the lateral drag integrated over the link).

    Quasi-static balance. Link ``i``'s velocity in its own frame is
    ``T_i xi + J_i rdot`` with ``T_i = [[R_i^T, R_i^T p_i^perp], [0, 0, 1]]``
    (``p^perp = (-p_y, p_x)``) and ``J_i = [R_i^T dp_i/dr; dbeta_i/dr]``.
    Zero net drag wrench in the body frame,
    ``sum_i T_i^T D_i (T_i xi + J_i rdot) = 0``, gives
    ``A = -(sum T^T D T)^{-1} sum T^T D J``, and the dissipated power
    ``sum |T_i xi + J_i rdot|^2_{D_i}`` gives
    ``M = sum (T_i A + J_i)^T D_i (T_i A + J_i)`` (thesis eq. 2.2 metric).

    Parameters
    ----------
    lengths : array_like, shape (N,)
        Length of each link, body lengths; positive and finite.
    drag_ratio : float
        ``k``, the lateral / longitudinal drag per unit length of every link; positive.

    Raises
    ------
    ValueError
        For a non-positive or non-finite length or drag ratio.
    """

    def __init__(self, lengths, drag_ratio: float):
        lengths = np.asarray(lengths, dtype=float)
        if lengths.ndim != 1 or np.any(lengths <= 0) or not np.all(np.isfinite(lengths)):
            raise ValueError(f"link lengths must be positive and finite, got {lengths}")
        if not (np.isfinite(drag_ratio) and drag_ratio > 0):
            raise ValueError(f"drag_ratio must be positive, got {drag_ratio!r}")
        self.lengths = lengths
        self.drag_ratio = float(drag_ratio)
        k = self.drag_ratio
        self._drag = np.stack(
            [lengths, k * lengths, k * lengths**3 / 12.0], axis=-1
        )  # (N, 3): the diagonal of D_i

    @abstractmethod
    def link_frames(self, r):
        """Link centres and directions in the body frame, with derivatives.

        Returns ``p`` (..., N, 2), ``beta`` (..., N), ``dp`` (..., N, 2, n),
        ``dbeta`` (..., N, n). ``r`` may be complex (complex step; see the
        module docstring): the results must then be complex-analytic in ``r``.

        Parameters
        ----------
        r : array_like, shape (..., n)
            Shapes (``n = shape_dim``; joint angles in radians, slider extensions in body
            lengths), any leading batch axes; may be complex (complex step, see the module
            docstring).

        Returns
        -------
        p : ndarray, shape (..., N, 2)
            Link centres in the body frame, body lengths.
        beta : ndarray, shape (..., N)
            Link directions relative to the body frame's x axis, radians.
        dp : ndarray, shape (..., N, 2, n)
            ``dp / dr``.
        dbeta : ndarray, shape (..., N, n)
            ``dbeta / dr``.
        """

    def link_endpoints(self, r) -> np.ndarray:
        """End points of each link in the body frame, shape (..., N, 2, 2).

        Parameters
        ----------
        r : array_like, shape (..., n)
            Shapes (``n = shape_dim``; joint angles in radians, slider extensions in body
            lengths), any leading batch axes; may be complex (complex step, see the module
            docstring).

        Returns
        -------
        ndarray, shape (..., N, 2, 2)
            For each link its two end points ``(x, y)`` (body lengths), the one at
            ``p - L/2`` along the link first.
        """
        p, beta, _, _ = self.link_frames(check_shapes(r, self.shape_dim, type(self).__name__))
        half = 0.5 * self.lengths[:, None] * np.stack([np.cos(beta), np.sin(beta)], -1)
        return np.stack([p - half, p + half], axis=-2)

    def _link_maps(self, r):
        p, beta, dp, dbeta = self.link_frames(r)
        Rt = np.swapaxes(_rot(beta), -1, -2)  # R_i^T, (..., N, 2, 2)
        pperp = np.stack([-p[..., 1], p[..., 0]], -1)
        T = np.zeros(beta.shape + (3, 3), dtype=np.result_type(p, beta, float))
        T[..., :2, :2] = Rt
        T[..., :2, 2] = (Rt @ pperp[..., None])[..., 0]
        T[..., 2, 2] = 1.0
        J = np.concatenate([Rt @ dp, dbeta[..., None, :]], axis=-2)  # (..., N, 3, n)
        return T, J

    def resistance(self, r):
        """The drag wrench's linear maps ``(K (..., 3, 3), B (..., 3, n))``: the total drag on the body,
        in the body frame, is ``-(K xi + B rdot)``; ``A = -K^{-1} B`` (the balance ``K xi + B rdot = 0``).

        Parameters
        ----------
        r : array_like, shape (..., n)
            Shapes (``n = shape_dim``; joint angles in radians, slider extensions in body
            lengths), any leading batch axes; may be complex (complex step, see the module
            docstring).

        Returns
        -------
        K : ndarray, shape (..., 3, 3)
            Drag wrench per unit body velocity ``xi``.
        B : ndarray, shape (..., 3, n)
            Drag wrench per unit shape velocity ``rdot``.
        """
        T, J = self._link_maps(check_shapes(r, self.shape_dim, type(self).__name__))
        return self._resistance(T, J)

    def _resistance(self, T, J):
        TtD = np.swapaxes(T, -1, -2) * self._drag[:, None, :]  # T^T D, (..., N, 3, 3)
        return (TtD @ T).sum(axis=-3), (TtD @ J).sum(axis=-3)

    def connection_and_metric(self, r):
        r = check_shapes(r, self.shape_dim, type(self).__name__)
        T, J = self._link_maps(r)
        D = self._drag  # (N, 3)
        K, B = self._resistance(T, J)
        A = -np.linalg.solve(K, B)
        V = T @ A[..., None, :, :] + J  # link velocities per unit rdot, (..., N, 3, n)
        M = (np.swapaxes(V * D[:, :, None], -1, -2) @ V).sum(axis=-3)
        M = 0.5 * (M + np.swapaxes(M, -1, -2))
        return A, M

    def connection(self, r):
        return self.connection_and_metric(r)[0]

    def metric(self, r):
        return self.connection_and_metric(r)[1]
