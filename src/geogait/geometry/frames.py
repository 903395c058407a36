"""Body-frame choice: Hatton & Choset's minimum-perturbation coordinates on a 2-D shape slice.

A new body frame ``g' = g h(r)`` (``h = (p, phi)`` in SE(2), a function of
shape) changes the connection to

    A'(r) = Ad_{h^-1} A(r) + h^-1 dh/dr
          = [R(phi)^T (A^xy + A^th J p + dp/dr); A^th + dphi/dr],

(``J`` the quarter turn) and the curvature covariantly, ``DA' = Ad_{h^-1} DA``;
the metric (dissipated power) is unchanged. Net motions become
``g'_net = h(r_0)^-1 g_net h(r_0)`` for a cycle starting at ``r_0``.

Minimum perturbation (Hatton & Choset 2011, 2013). Choose ``h`` to make
``A'`` as small as possible over the slice, ``min_h ∫ |A'|^2`` (Euclidean
norm of each row): then ``∮ A' dr`` loses little to higher-order terms and
the area integral of ``DA'`` approximates the net motion well. The rotation
and translation parts separate exactly (``R(phi)^T`` is orthogonal):

* ``min_phi ∫ |A^th + grad phi|^2``: the Poisson equation
  ``lap phi = -div A^th`` with Neumann boundary ``d phi/d n = -A^th . n``;
* ``min_p ∫ sum_i |A^xy_i + A^th_i J p + d_i p|^2``: with
  ``coupled=False`` the ``A^th J p`` term is dropped and it is the same
  Poisson equation for each translation component (Hatton & Choset's
  linearised construction); with ``coupled=True`` the full quadratic is
  minimised (a linear elliptic system, solved the same way).

Discretisation: the variational form on a grid. ``A`` is evaluated at the
midpoints of the grid's edges and ``grad`` is the edge difference, so the
normal equations are the 5-point Laplacian with its natural (Neumann)
boundary; ``h`` is pinned to the identity at the grid node nearest the
slice centre (constant frame changes only rotate or shift every motion).
Between nodes ``h`` is a bicubic spline (its derivative gives ``dh/dr``).
Only SE(2) connections are reframed here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.interpolate import RectBivariateSpline
from scipy.sparse.linalg import spsolve

from geogait.errors import InputError
from geogait.lie.groups import SE2, get_group
from geogait.lie.core import se2_adjoint, se2_compose, se2_inverse
from geogait.systems.base import StokesianSystem
from geogait.geometry.curvature import Curvature, local_lie_bracket
from geogait.geometry.fields import ShapeSlice, SliceFields

__all__ = ["BodyFrameChange", "ReframedSystem", "minimum_perturbation_frame", "reframe_fields",
           "MP_GRID_POINTS"]

#: Grid nodes per axis of the minimum-perturbation solve. On the 3-link swimmer the x-extremal
#: gait's curvature integral differs from the 81-node value by 6e-5 (relative; 41 nodes: 2e-4).
MP_GRID_POINTS = 61


def _rot_t(phi):
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)  # R(phi)^T


@dataclass(frozen=True)
class BodyFrameChange:
    """A shape-dependent change of SE(2) body frame ``h(r)``, tabulated on a slice grid.

    Built by :func:`minimum_perturbation_frame`; between the nodes ``h`` is a
    bicubic spline of the slice coordinates.

    Parameters
    ----------
    plane : ShapeSlice
        The slice on which ``h`` is tabulated (``h`` depends only on the
        shape's slice coordinates).
    u, v : ndarray (nu,) and (nv,)
        The grid's increasing slice coordinates (shape units; at least 4
        each, for the cubic spline).
    h : ndarray (nv, nu, 3)
        The frame change at the nodes, ``(p_x, p_y, phi)``: the new body
        frame's origin (body lengths) and heading (radians) in the old body
        frame; rows along ``v``.
    """

    plane: ShapeSlice
    u: np.ndarray
    v: np.ndarray
    h: np.ndarray  # (nv, nu, 3): (p_x, p_y, phi) at the nodes

    def __post_init__(self):
        splines = tuple(RectBivariateSpline(self.u, self.v, self.h[..., k].T, kx=3, ky=3) for k in range(3))
        object.__setattr__(self, "_splines", splines)

    def __call__(self, r) -> np.ndarray:
        """``h(r)`` (..., 3) at shapes (..., n) (their projection on the slice).

        Parameters
        ----------
        r : array_like (..., n)
            Shapes; their slice coordinates should lie inside the grid.

        Returns
        -------
        ndarray (..., 3)
            ``(p_x, p_y, phi)``, body lengths and radians.
        """
        uv = self.plane.coordinates(r)
        return np.stack([s.ev(uv[..., 0], uv[..., 1]) for s in self._splines], -1)

    def jacobian(self, r) -> np.ndarray:
        """``dh/dr`` (..., 3, n): non-zero only along the slice axes.

        Parameters
        ----------
        r : array_like (..., n)
            Shapes; their slice coordinates should lie inside the grid.

        Returns
        -------
        ndarray (..., 3, n)
            ``[..., k, l] = d h_k / d r_l`` (the spline's derivative).
        """
        r = np.asarray(r, dtype=float)
        uv = self.plane.coordinates(r)
        J = np.zeros(r.shape[:-1] + (3, self.plane.shape_dim))
        i, j = self.plane.axes
        for k, s in enumerate(self._splines):
            J[..., k, i] = s.ev(uv[..., 0], uv[..., 1], dx=1)
            J[..., k, j] = s.ev(uv[..., 0], uv[..., 1], dy=1)
        return J

    def connection(self, A, r) -> np.ndarray:
        """``A' = Ad_{h^-1} A + h^-1 dh/dr`` (..., 3, n) from ``A`` (..., 3, n) at shapes ``r``.

        Parameters
        ----------
        A : array_like (..., 3, n)
            The SE(2) connection in the old body frame at the shapes ``r``.
        r : array_like (..., n)
            The shapes at which ``A`` was evaluated.

        Returns
        -------
        ndarray (..., 3, n)
            The connection in the new body frame.
        """
        h, dh = self(r), self.jacobian(r)
        out = se2_adjoint(se2_inverse(h)) @ np.asarray(A, dtype=float)
        out[..., :2, :] += _rot_t(h[..., 2]) @ dh[..., :2, :]
        out[..., 2, :] += dh[..., 2, :]
        return out

    def curvature(self, DA, r) -> np.ndarray:
        """``DA' = Ad_{h^-1} DA``, (..., 3, n, n) (or (..., 3)) at shapes ``r``.

        Parameters
        ----------
        DA : array_like (..., 3, n, n) or (..., 3)
            The total Lie bracket in the old body frame: all components, or
            one plane's component.
        r : array_like (..., n)
            The shapes at which ``DA`` was evaluated.

        Returns
        -------
        ndarray
            The total Lie bracket in the new body frame, shaped as ``DA``.
        """
        DA = np.asarray(DA, dtype=float)
        Ad = se2_adjoint(se2_inverse(self(r)))
        if DA.ndim == Ad.ndim - 1:
            return np.einsum("...ab,...b->...a", Ad, DA)
        return np.einsum("...ab,...bij->...aij", Ad, DA)

    def motion(self, g_net, r0) -> np.ndarray:
        """A cycle's net motion in the new frame, ``h(r0)^-1 g_net h(r0)``, for a cycle starting at ``r0``.

        Parameters
        ----------
        g_net : array_like (..., 3)
            The net motion per cycle in the old body frame, a pose
            ``(x, y, theta)`` (body lengths, radians).
        r0 : array_like (..., n)
            The shape at which the cycle starts (and ends).

        Returns
        -------
        ndarray (..., 3)
            The net motion seen from the new body frame.
        """
        h0 = self(r0)
        return se2_compose(se2_inverse(h0), se2_compose(g_net, h0))


class ReframedSystem(StokesianSystem):
    """``system`` seen from the body frame ``g h(r)``: connection ``A'``, the same metric.

    Parameters
    ----------
    system : StokesianSystem
        An SE(2) system.
    frame : BodyFrameChange
        The frame change, on a slice of ``system``'s shape space.

    Raises
    ------
    InputError
        If ``system`` is not on SE(2) or the frame's slice has another number
        of shape variables.
    """

    def __init__(self, system: StokesianSystem, frame: BodyFrameChange):
        if get_group(getattr(system, "group", SE2)) != SE2:
            raise InputError(f"ReframedSystem: only SE(2) systems are reframed, got {system.group}")
        if frame.plane.shape_dim != system.shape_dim:
            raise InputError(f"ReframedSystem: the frame's slice has {frame.plane.shape_dim} shape variables, "
                             f"the system {system.shape_dim}")
        self.system, self.frame, self.shape_dim = system, frame, system.shape_dim

    def __repr__(self):
        return f"ReframedSystem({self.system!r})"

    def connection_and_metric(self, r):
        """The reframed connection and the system's metric at shapes ``r``.

        Parameters
        ----------
        r : array_like (..., n)
            Shapes, inside the frame's grid.

        Returns
        -------
        tuple of ndarray
            ``A'`` (..., 3, n) and the metric ``M`` (..., n, n), unchanged by
            the frame change.
        """
        A, M = self.system.connection_and_metric(r)
        return self.frame.connection(A, r), M

    def connection(self, r):
        """The connection ``A'(r)`` in the new body frame.

        Parameters
        ----------
        r : array_like (..., n)
            Shapes, inside the frame's grid.

        Returns
        -------
        ndarray (..., 3, n)
        """
        return self.connection_and_metric(r)[0]

    def metric(self, r):
        """The system's metric ``M(r)`` (dissipated power; a body frame does not change it).

        Parameters
        ----------
        r : array_like (..., n)
            Shapes.

        Returns
        -------
        ndarray (..., n, n)
        """
        return self.system.metric(r)


def _difference_operators(nu, nv, du, dv):
    """Edge-difference (gradient) and edge-average matrices on a (nv, nu) node grid (C order)."""
    def d1(m, h):
        return sp.diags([-np.ones(m - 1), np.ones(m - 1)], [0, 1], shape=(m - 1, m)) / h

    def a1(m):
        return sp.diags([np.full(m - 1, 0.5), np.full(m - 1, 0.5)], [0, 1], shape=(m - 1, m))

    Iu, Iv = sp.identity(nu), sp.identity(nv)
    Gu, Su = sp.kron(Iv, d1(nu, du)), sp.kron(Iv, a1(nu))  # horizontal edges, (nv*(nu-1), N)
    Gv, Sv = sp.kron(d1(nv, dv), Iu), sp.kron(a1(nv), Iu)  # vertical edges, ((nv-1)*nu, N)
    return Gu.tocsr(), Su.tocsr(), Gv.tocsr(), Sv.tocsr()


def _pinned_solve(K, rhs, pins):
    """Solve the normal equations ``K x = rhs`` with the unknowns ``pins`` held at 0."""
    keep = np.setdiff1d(np.arange(K.shape[0]), pins)
    x = np.zeros(K.shape[0])
    x[keep] = spsolve(K[keep][:, keep].tocsc(), rhs[keep])
    return x


def minimum_perturbation_frame(system, *, extent=np.pi, n: int = MP_GRID_POINTS, plane: ShapeSlice | None = None,
                               coupled: bool = True) -> BodyFrameChange:
    """The minimum-perturbation body frame of an SE(2) ``system`` over a square slice (module docstring).

    ``extent`` is the half-width or ``(lo, hi)`` of both slice coordinates
    (the frame is optimal for that region: choose it to hold the gaits of
    interest); ``plane`` defaults to shape axes (0, 1) through the origin.

    Parameters
    ----------
    system : StokesianSystem
        An SE(2) system (its ``connection`` is evaluated on the grid).
    extent : float or (float, float), default pi, keyword-only
        Half-width ``e`` (the square ``[-e, e]^2``) or ``(lo, hi)`` range of
        both slice coordinates, in shape units (radians for joint angles).
    n : int, default :data:`MP_GRID_POINTS` (61), keyword-only
        Grid nodes per axis, at least 5.
    plane : ShapeSlice, optional, keyword-only
        The slice; default shape axes (0, 1) through the origin.
    coupled : bool, default True, keyword-only
        Minimise the full quadratic in the translation (with the
        ``A^th J p`` term); False drops that term (Hatton & Choset's
        linearised construction: one Poisson equation per component).

    Returns
    -------
    BodyFrameChange
        ``h`` on the ``(n, n)`` grid, the identity at the node nearest the
        slice centre.

    Raises
    ------
    InputError
        For a system not on SE(2), ``n`` not an integer >= 5, or an extent
        that is not a half-width or ``(lo, hi)`` with ``hi > lo``.
    """
    if get_group(getattr(system, "group", SE2)) != SE2:
        raise InputError("minimum_perturbation_frame: only SE(2) systems have minimum-perturbation coordinates here")
    if isinstance(n, bool) or int(n) != n or n < 5:
        raise InputError(f"minimum_perturbation_frame: n must be an integer >= 5, got {n!r}")
    plane = ShapeSlice(np.zeros(system.shape_dim)) if plane is None else plane
    lo, hi = (-float(extent), float(extent)) if np.ndim(extent) == 0 else map(float, extent)
    if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
        raise InputError(f"minimum_perturbation_frame: extent must be a half-width or (lo, hi), got {extent!r}")
    n = int(n)
    u = v = np.linspace(lo, hi, n)
    du = dv = u[1] - u[0]
    Gu, Su, Gv, Sv = _difference_operators(n, n, du, dv)
    um, vm = 0.5 * (u[1:] + u[:-1]), 0.5 * (v[1:] + v[:-1])
    i, j = plane.axes
    Ah = system.connection(plane.points(*np.meshgrid(um, v)))[..., i].reshape(-1, 3)  # horizontal edges
    Av = system.connection(plane.points(*np.meshgrid(u, vm)))[..., j].reshape(-1, 3)  # vertical edges
    pin = int(np.argmin(np.abs(u))) if lo < 0 < hi else 0
    pin = pin * n + pin  # node nearest the centre (C order, row v, column u)
    G = sp.vstack([Gu, Gv]).tocsr()
    Ath = np.concatenate([Ah[:, 2], Av[:, 2]])
    phi = _pinned_solve((G.T @ G).tocsr(), -G.T @ Ath, [pin])
    # translation: residual a_xy + a_th J p_mid + G p, unknowns (p_x, p_y) stacked
    S = sp.vstack([Su, Sv]).tocsr()
    Z = sp.csr_matrix(G.shape)
    if coupled:
        W = sp.diags(Ath) @ S
        L = sp.bmat([[G, -W], [W, G]]).tocsr()  # J p = (-p_y, p_x)
    else:
        L = sp.bmat([[G, Z], [Z, G]]).tocsr()
    axy = np.concatenate([np.concatenate([Ah[:, 0], Av[:, 0]]), np.concatenate([Ah[:, 1], Av[:, 1]])])
    N = n * n
    p = _pinned_solve((L.T @ L).tocsr(), -L.T @ axy, [pin, N + pin])
    h = np.stack([p[:N], p[N:], phi], -1).reshape(n, n, 3)
    return BodyFrameChange(plane=plane, u=u, v=v, h=h)


def reframe_fields(fields: SliceFields, frame: BodyFrameChange) -> SliceFields:
    """The fields of ``fields`` seen from ``frame``: ``A'``, ``DA' = Ad_{h^-1} DA`` and the bracket of ``A'``.

    ``dA'`` is ``DA' - [A'_i, A'_j]``. The grid must lie inside the frame's grid.

    Parameters
    ----------
    fields : SliceFields
        SE(2) fields over a slice (:func:`~geogait.geometry.fields.slice_fields`),
        in the old body frame.
    frame : BodyFrameChange
        The new body frame, tabulated over a grid holding that of ``fields``.

    Returns
    -------
    SliceFields
        The same grid and slice, with the connection and curvature of the
        new frame.
    """
    c = fields.curvature
    A = frame.connection(c.A, c.r)
    total = frame.curvature(c.total, c.r)
    bracket = local_lie_bracket(A, SE2)
    new = Curvature(r=c.r, A=A, dA=total - bracket, bracket=bracket)
    return SliceFields(plane=fields.plane, u=fields.u, v=fields.v, A=fields.plane.restrict(A), curvature=new)
