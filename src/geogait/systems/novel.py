"""The two unconventional swimmers of thesis §3.4.1: two-slider and three-branch."""

from __future__ import annotations

import numpy as np

from geogait.systems.base import LinkedDragSwimmer, StokesianSystem, check_shapes

__all__ = ["TwoSliderSwimmer", "ThreeBranchSwimmer"]


class TwoSliderSwimmer(StokesianSystem):
    """Two spheres pushed along prismatic joints (thesis §3.4.1.1, eq. 3.3).

    The connection is eq. 3.3 taken literally,

        [[3d, 0, 0], [0, 3d, 0], [-d r2, -d r1, d (r1^2 + r2^2) + d^3/4]] xi
            = R(alpha) [[0, d], [-d, 0], [0, 0]] rdot,     alpha = -pi/2,

    with ``R(alpha)`` the rotation acting on the (x, y) rows. The thesis
    gives no metric for this system; we take the power dissipated by the two
    spheres' linear drag ``d``: sphere ``i`` sits at ``r_i e_i`` in the body
    frame (``e_1``, ``e_2`` the body x and y axes) and moves with
    ``v_i = v + omega e_z x (r_i e_i) + rdot_i e_i``, so
    ``M = d sum_i J_i^T J_i`` with ``J_i`` the map from ``rdot`` to ``v_i``.

    Parameters
    ----------
    d : float
        Sphere drag coefficient (it also sets the d^3/4 rotational term), default 1.
    alpha : float
        Rotation angle of eq. 3.3, default -pi/2.
    """

    shape_dim = 2

    def __init__(self, d: float = 1.0, alpha: float = -np.pi / 2):
        if not (np.isfinite(d) and d > 0):
            raise ValueError(f"TwoSliderSwimmer: d must be positive, got {d!r}")
        self.d = float(d)
        self.alpha = float(alpha)
        c, s = np.cos(alpha), np.sin(alpha)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self._rhs = rot @ np.array([[0.0, d], [-d, 0.0], [0.0, 0.0]])

    def __repr__(self):
        return f"TwoSliderSwimmer(d={self.d}, alpha={self.alpha})"

    def connection(self, r):
        r = check_shapes(r, 2, "TwoSliderSwimmer")
        d = self.d
        r1, r2 = r[..., 0], r[..., 1]
        K = np.zeros(r.shape[:-1] + (3, 3), dtype=np.result_type(r, float))
        K[..., 0, 0] = K[..., 1, 1] = 3 * d
        K[..., 2, 0] = -d * r2
        K[..., 2, 1] = -d * r1
        K[..., 2, 2] = d * (r1**2 + r2**2) + d**3 / 4
        return np.linalg.solve(K, np.broadcast_to(self._rhs, r.shape[:-1] + (3, 2)))

    def connection_and_metric(self, r):
        r = check_shapes(r, 2, "TwoSliderSwimmer")
        A = self.connection(r)
        r1, r2 = r[..., 0], r[..., 1]
        # sphere 1 at (r1, 0): v1 = (vx, vy + w r1) + (rdot1, 0)
        J1 = np.stack([A[..., 0, :], A[..., 1, :] + r1[..., None] * A[..., 2, :]], -2)
        J1[..., 0, 0] += 1.0
        # sphere 2 at (0, r2): v2 = (vx - w r2, vy) + (0, rdot2)
        J2 = np.stack([A[..., 0, :] - r2[..., None] * A[..., 2, :], A[..., 1, :]], -2)
        J2[..., 1, 1] += 1.0
        M = self.d * (np.swapaxes(J1, -1, -2) @ J1 + np.swapaxes(J2, -1, -2) @ J2)
        return A, M

    def metric(self, r):
        return self.connection_and_metric(r)[1]


class ThreeBranchSwimmer(LinkedDragSwimmer):
    """An equilateral triangle with a rotating slender link at each corner (thesis §3.4.1.2).

    Geometry (our choices; the thesis gives none): triangle side
    ``side`` (default 1, circumradius ``side/sqrt(3)``) with corners at
    angles ``2 pi i / 3`` in the body frame, whose origin is the triangle's
    centre and whose x axis points at corner 0. Branch ``i`` has length
    ``branch_length`` (default 1), is hinged at corner ``i`` and points at
    angle ``2 pi i / 3 + r_i`` (radially outward at ``r = 0``). The
    triangle's own drag is three fixed links of length equal to the
    circumradius from the centre to the corners. All links use the same
    resistive-force drag as the Purcell swimmer (``drag_ratio``, default 2).

    Parameters
    ----------
    side : float
        Side of the triangle, body lengths (> 0; default 1).
    branch_length : float
        Length of each of the three branches, body lengths (> 0; default 1).
    drag_ratio : float
        Lateral / longitudinal drag per unit length of every link (> 0; default 2).

    Raises
    ------
    ValueError
        For a non-positive ``side``, ``branch_length`` or ``drag_ratio``.
    """

    shape_dim = 3

    def __init__(self, side: float = 1.0, branch_length: float = 1.0, drag_ratio: float = 2.0):
        if not (side > 0 and branch_length > 0):
            raise ValueError(
                f"ThreeBranchSwimmer: side and branch_length must be positive, got {side}, {branch_length}"
            )
        rho = side / np.sqrt(3.0)
        super().__init__([rho] * 3 + [branch_length] * 3, drag_ratio)
        self.side, self.branch_length, self.circumradius = float(side), float(branch_length), rho
        self._psi = 2 * np.pi * np.arange(3) / 3
        self._corners = rho * np.stack([np.cos(self._psi), np.sin(self._psi)], -1)

    def __repr__(self):
        return (f"ThreeBranchSwimmer(side={self.side}, branch_length={self.branch_length}, "
                f"drag_ratio={self.drag_ratio})")

    def link_frames(self, r):
        batch = r.shape[:-1]
        beta_b = self._psi + r  # branch directions (..., 3)
        u = np.stack([np.cos(beta_b), np.sin(beta_b)], -1)
        uperp = np.stack([-np.sin(beta_b), np.cos(beta_b)], -1)
        L = self.branch_length
        p_b = self._corners + 0.5 * L * u
        p_f = np.broadcast_to(0.5 * self._corners, batch + (3, 2))
        beta_f = np.broadcast_to(self._psi, batch + (3,))
        p = np.concatenate([p_f, p_b], axis=-2)
        beta = np.concatenate([beta_f, beta_b], axis=-1)
        eye = np.eye(3)
        dtype = np.result_type(r, float)  # complex r stays complex (complex step)
        dp = np.zeros(batch + (6, 2, 3), dtype=dtype)
        dp[..., 3:, :, :] = 0.5 * L * uperp[..., :, :, None] * eye[:, None, :]
        dbeta = np.zeros(batch + (6, 3), dtype=dtype)
        dbeta[..., 3:, :] = eye
        return p, beta, dp, dbeta
