"""The N-link viscous (Purcell) swimmer of thesis §2.5.2 (after Hatton & Choset 2013).

Conventions (DESIGN.md §2): links ``0..N-1`` in a chain, total length 1 by
default (equal links unless ``lengths`` is given), shape ``r_i`` = angle of
link ``i+1`` minus angle of link ``i`` (``n = N - 1`` joints). Body frame: the
centre and direction of the middle link for odd N; for even N the middle
joint, directed along the mean angle of the two links beside it. Drag: 1 per
unit length along a link, ``drag_ratio`` across it, ``drag_ratio L^3/12`` for
rotation about its centre (see :class:`LinkedDragSwimmer`).
"""

from __future__ import annotations

import numpy as np

from geogait.systems.base import LinkedDragSwimmer

__all__ = ["PurcellSwimmer"]


class PurcellSwimmer(LinkedDragSwimmer):
    """N-link viscous swimmer with ``n_links - 1`` joint angles as shape.

    Parameters
    ----------
    n_links : int, >= 2
    drag_ratio : float
        Lateral / longitudinal drag per unit length (thesis: 2).
    lengths : sequence of float, optional
        Link lengths; default ``n_links`` equal links of total length 1.
    """

    def __init__(self, n_links: int = 3, drag_ratio: float = 2.0, *, lengths=None):
        if int(n_links) != n_links or n_links < 2:
            raise ValueError(f"PurcellSwimmer: n_links must be an integer >= 2, got {n_links!r}")
        n_links = int(n_links)
        if lengths is None:
            lengths = np.full(n_links, 1.0 / n_links)
        lengths = np.asarray(lengths, dtype=float)
        if lengths.shape != (n_links,):
            raise ValueError(
                f"PurcellSwimmer: lengths must have {n_links} entries, got shape {lengths.shape}"
            )
        super().__init__(lengths, drag_ratio)
        self.n_links = n_links
        self.shape_dim = n_links - 1
        N, n = n_links, n_links - 1
        # Link angles relative to link 0: alpha_i = sum_{j<i} r_j = S0 @ r.
        S0 = np.tril(np.ones((N, n)), -1)
        # Body direction and reference point: middle link (odd N) or middle joint.
        m = N // 2
        ref_angle = S0[m] if N % 2 else 0.5 * (S0[m - 1] + S0[m])
        self._S = S0 - ref_angle  # beta_i = S[i] @ r, (N, n)
        # Centres relative to the tail of link 0: c_i = sum_{k<i} L_k u_k + L_i/2 u_i
        # = sum_k C[i, k] L_k u_k; reference point likewise ref = sum_k c_ref[k] L_k u_k.
        C = np.tril(np.ones((N, N)), -1) + 0.5 * np.eye(N)
        c_ref = C[m] if N % 2 else np.tril(np.ones((N, N)), -1)[m]
        self._W = (C - c_ref) * lengths  # p_i = sum_k W[i, k] u(beta_k), (N, N)

    def __repr__(self):
        return f"PurcellSwimmer(n_links={self.n_links}, drag_ratio={self.drag_ratio})"

    def link_frames(self, r):
        beta = r @ self._S.T  # (..., N)
        u = np.stack([np.cos(beta), np.sin(beta)], -1)  # (..., N, 2)
        uperp = np.stack([-np.sin(beta), np.cos(beta)], -1)
        p = self._W @ u
        # dp_i/dr_j = sum_k W[i,k] u_perp(beta_k) S[k, j]  (matmul: much faster than einsum here)
        N, n = self._S.shape
        X = (uperp[..., :, :, None] * self._S[:, None, :]).reshape(beta.shape[:-1] + (N, 2 * n))
        dp = (self._W @ X).reshape(beta.shape[:-1] + (N, 2, n))
        dbeta = np.broadcast_to(self._S, beta.shape + (self.shape_dim,))
        return p, beta, dp, dbeta
