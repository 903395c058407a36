"""The paddle boat of thesis §4.2.3 (Fig. 4.2, eqs. 4.34-4.36) in its Stokes (viscous) limit.

A slender central body with two segmented slender paddles hinged at its
centre, all with Cox / resistive-force drag; :class:`PaddleBoat` gives its
local connection and metric (the ``epsilon -> 0`` limit of eq. 4.37).
"""

from __future__ import annotations

import numbers

import numpy as np

from geogait.systems.base import LinkedDragSwimmer, check_shapes

__all__ = ["PaddleBoat", "PADDLE_DRAG_RATIO", "PADDLE_BODY_LENGTH", "PADDLE_LENGTH",
           "PADDLE_DRAG_COEFFICIENT"]

#: Lateral / longitudinal drag per unit length, C_y / C_x with C_x = 1, C_y = 2
#: (thesis eq. 4.34 and §4.2.4; the slender-body limit of Cox 1970, via Hatton & Choset 2013).
PADDLE_DRAG_RATIO = 2.0
#: Length L of the central body (thesis §4.2.4: L = 1).
PADDLE_BODY_LENGTH = 1.0
#: Total length d of each paddle (thesis §4.2.4: d = 0.5, i.e. L / 2 as in §4.2.3).
PADDLE_LENGTH = 0.5
#: Overall drag factor c of eq. 4.34; it cancels from the connection and scales the metric.
PADDLE_DRAG_COEFFICIENT = 1.0


def _positive(value, name: str) -> float:
    """``value`` as a float if it is a positive finite real number, else ValueError."""
    ok = (isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
          and np.isfinite(value) and value > 0)
    if not ok:
        raise ValueError(f"PaddleBoat: {name} must be a positive finite number, got {value!r}")
    return float(value)


class PaddleBoat(LinkedDragSwimmer):
    """Viscous-limit paddle boat: a slender body and two segmented paddles (thesis §4.2.3).

    Geometry (Fig. 4.2). The body frame is the central body's centre and
    direction: the body is a slender link of length ``body_length`` (L)
    along the body x axis, centred on the origin. Two identical paddles are
    hinged at the origin (the body's centre); each is a chain of
    ``n_segments`` equal slender segments of total length ``paddle_length``
    (d), so each segment has length ``d / n_segments``.

    Shape (``shape_dim = 2 * n_segments``). ``r[:n]`` are paddle 0's joint
    angles and ``r[n:]`` paddle 1's (``n = n_segments``). Paddle 0 is on the
    +y side: its first segment points at absolute angle ``+pi/2 + r[0]``
    from the body axis; paddle 1 is on the -y side, first segment at
    ``-pi/2 + r[n]``. Each further segment's angle is the previous segment's
    plus the next relative joint angle (a chain, as in
    :class:`~geogait.systems.PurcellSwimmer`). At ``r = 0`` both paddles are
    straight and perpendicular to the body ("a quarter turn away from the
    body", §4.2.4.1). With one segment per paddle the thesis's gaits
    (Fig. 4.3) are

    * "twist in place": ``r0 = r1 = sin(phi)`` (in-phase paddle angles,
      slope +1 in the shape plane; the paddle tips sweep in opposite
      directions and the boat turns in place);
    * "symmetric flap": ``r0 = -r1 = sin(phi)`` (bilaterally symmetric,
      slope -1; the boat moves along its x axis only);
    * "circle, amplitude 1": ``r0 = sin(phi)``, ``r1 = cos(phi)``.

    Reflection in the body x axis maps shape ``(r_paddle0, r_paddle1)`` to
    ``(-r_paddle1, -r_paddle0)`` and body velocity ``(vx, vy, w)`` to
    ``(vx, -vy, -w)``; the half turn about the origin maps it to
    ``(r_paddle1, r_paddle0)`` and ``(vx, vy, w)`` to ``(-vx, -vy, w)``.

    Drag (eqs. 4.34-4.36). Every link (body and paddle segments) of length
    ``l`` has the drag ``c diag(C_x l, C_y l, C_y l^3 / 12)`` with
    ``C_x = 1``, ``C_y = drag_ratio`` (default :data:`PADDLE_DRAG_RATIO` = 2):
    the :class:`~geogait.systems.LinkedDragSwimmer` model scaled by
    ``c = drag_coefficient`` (default 1). ``c`` cancels from the connection
    ``A(r)`` and multiplies the metric ``M(r)``. The paddles are massless and
    inertia is ignored (the ``epsilon = m / c -> 0`` limit of eq. 4.37), so
    ``xi = A(r) rdot`` (DESIGN.md §2 sign). Links are ordered: 0 the body,
    ``1 .. n`` paddle 0's segments from the hinge outwards, ``n+1 .. 2n``
    paddle 1's; :meth:`link_endpoints` gives their end points.

    Parameters
    ----------
    n_segments : int, >= 1
        Segments per paddle (default 1; the thesis uses 1, 2 and 3).
    body_length : float
        L, default :data:`PADDLE_BODY_LENGTH` (1).
    paddle_length : float
        d, total length of one paddle, default :data:`PADDLE_LENGTH` (0.5).
    drag_ratio : float
        C_y / C_x, default 2.
    drag_coefficient : float
        The factor c of eq. 4.34, default 1.

    Complex shapes are evaluated with complex arithmetic (complex-step
    differentiation; see :mod:`geogait.systems.base`).
    """

    def __init__(self, n_segments: int = 1, *, body_length: float = PADDLE_BODY_LENGTH,
                 paddle_length: float = PADDLE_LENGTH, drag_ratio: float = PADDLE_DRAG_RATIO,
                 drag_coefficient: float = PADDLE_DRAG_COEFFICIENT):
        if (not isinstance(n_segments, numbers.Real) or isinstance(n_segments, (bool, np.bool_))
                or not np.isfinite(n_segments) or int(n_segments) != n_segments or n_segments < 1):
            raise ValueError(f"PaddleBoat: n_segments must be an integer >= 1, got {n_segments!r}")
        n = int(n_segments)
        self.body_length = _positive(body_length, "body_length")
        self.paddle_length = _positive(paddle_length, "paddle_length")
        drag_ratio = _positive(drag_ratio, "drag_ratio")
        self.drag_coefficient = _positive(drag_coefficient, "drag_coefficient")
        self.n_segments = n
        self.segment_length = self.paddle_length / n
        super().__init__([self.body_length] + [self.segment_length] * (2 * n), drag_ratio)
        self._drag = self.drag_coefficient * self._drag  # c C_D, c C_L of eq. 4.34
        self.shape_dim = 2 * n
        self.n_links = 1 + 2 * n
        self._reach = np.tril(np.ones((n, n)))  # [j, m] = 1: joint m moves segment j (m <= j)

    def __repr__(self):
        return (f"PaddleBoat(n_segments={self.n_segments}, body_length={self.body_length}, "
                f"paddle_length={self.paddle_length}, drag_ratio={self.drag_ratio}, "
                f"drag_coefficient={self.drag_coefficient})")

    def link_frames(self, r):
        """Link centres ``p`` (..., N, 2), directions ``beta`` (..., N) and their shape
        derivatives ``dp`` (..., N, 2, 2n), ``dbeta`` (..., N, 2n), ``N = 2n + 1``.

        Link 0 (the body) is fixed in the body frame. Turning joint ``m`` of a
        paddle rotates every segment ``j >= m`` of it about the joint's
        position ``q_m``, so ``dp_j / dr_m = e_z x (p_j - q_m)`` and
        ``dbeta_j / dr_m = 1``.

        Parameters
        ----------
        r : array_like, shape (..., 2n)
            Joint angles of the two paddles' ``n`` segments each, radians (may be complex:
            complex step).

        Returns
        -------
        p : ndarray, shape (..., N, 2)
            Link centres in the body frame, body lengths.
        beta : ndarray, shape (..., N)
            Link directions, radians.
        dp : ndarray, shape (..., N, 2, 2n)
            ``dp / dr``.
        dbeta : ndarray, shape (..., N, 2n)
            ``dbeta / dr``.
        """
        r = check_shapes(r, self.shape_dim, "PaddleBoat")
        n, step_len = self.n_segments, self.segment_length
        batch = r.shape[:-1]
        dtype = np.result_type(r, float)  # complex r stays complex (complex step)
        p = np.zeros(batch + (self.n_links, 2), dtype=dtype)
        beta = np.zeros(batch + (self.n_links,), dtype=dtype)
        dp = np.zeros(batch + (self.n_links, 2, 2 * n), dtype=dtype)
        dbeta = np.zeros(batch + (self.n_links, 2 * n), dtype=dtype)
        for k, side in enumerate((1.0, -1.0)):  # paddle 0 on +y, paddle 1 on -y
            links, cols = slice(1 + k * n, 1 + (k + 1) * n), slice(k * n, (k + 1) * n)
            angle = side * (np.pi / 2) + np.cumsum(r[..., cols], axis=-1)  # (..., n)
            seg = step_len * np.stack([np.cos(angle), np.sin(angle)], -1)  # (..., n, 2)
            ends = np.cumsum(seg, axis=-2)  # distal end of each segment
            joints = np.concatenate([np.zeros_like(ends[..., :1, :]), ends[..., :-1, :]], axis=-2)
            centres = joints + 0.5 * seg
            lever = centres[..., :, None, :] - joints[..., None, :, :]  # p_j - q_m, (..., j, m, 2)
            # e_z x lever for the joints m <= j that move segment j, (..., j, 2, m)
            moved = np.stack([-lever[..., 1], lever[..., 0]], axis=-2) * self._reach[:, None, :]
            p[..., links, :] = centres
            beta[..., links] = angle
            dp[..., links, :, cols] = moved
            dbeta[..., links, cols] = self._reach
        return p, beta, dp, dbeta
