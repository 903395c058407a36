"""The perturbed-Stokes connection model (thesis §4.2.1, KBR19): Stokes regressors plus the first inertial correction.

A body with a little momentum relaxes towards the Stokes connection at rates
``~ 1 / epsilon`` (epsilon the inertia-to-damping ratio). On the slow manifold
(Fenichel; expansion in epsilon, derived for the paddle boat of eq. 4.37 in
:mod:`geogait.systems.paddle_inertial`)

    xi = A(r) rdot + epsilon [ Q(r)(rdot, rdot) + P(r) rddot ] + O(epsilon^2),

``Q`` a symmetric quadratic form in the shape velocity (the body frame's
rotation acting on the Stokes velocity, and the change of ``A`` along the
motion, ``(dA/dr . rdot) rdot``) and ``P`` a linear map of the shape
acceleration (``P = -(D K)^-1 A`` for the boat: the body lags the
connection). Expanding about the gait, ``r = theta + delta``,
``rdot = thetadot + deltadot``, ``rddot = thetaddot + deltaddot``, the new
terms are

    Q(theta)(thetadot, thetadot) + 2 Q(theta)(thetadot, deltadot) + Q(theta)(deltadot, deltadot)
    + P(theta) thetaddot + P(theta) deltaddot + (first order in delta, times the gait's velocities),

of which the constants join the Stokes model's intercept ``C``, the terms
linear in ``delta`` and ``deltadot`` join its ``B`` and ``A`` blocks, and two
are new: ``Q(deltadot, deltadot)``, the symmetric products
``deltadot_a deltadot_b`` (:class:`~geogait.models.blocks.SymDeltaDotDeltaDot`,
``n (n + 1) / 2`` columns), and ``P deltaddot``
(:class:`~geogait.models.blocks.DeltaDDot`, ``n`` columns). Products of
``delta`` with the correction's terms are second order in the offsets times
epsilon and are left out. :func:`perturbed_stokes_blocks` is the design and
:class:`PerturbedStokesModel` the connection model with it; as ``epsilon -> 0``
its ``deltaddot`` coefficients tend to ``epsilon P(theta)`` and its
``deltadot_a deltadot_b`` coefficients to ``epsilon w_ab Q_ab(theta)``
(``w = 1`` on the diagonal, 2 off it).
"""

from __future__ import annotations

import numpy as np

from geogait.models.blocks import DeltaDDot, SymDeltaDotDeltaDot, sym_pairs
from geogait.models.local import PhaseLocalModel, register_model
from geogait.models.stokes import StokesConnectionModel, stokes_connection_blocks

__all__ = ["PerturbedStokesModel", "perturbed_stokes_blocks"]


def perturbed_stokes_blocks(quadratic: bool = False):
    """:func:`~geogait.models.stokes_connection_blocks` plus ``sym(deltadot (x) deltadot)`` and ``deltaddot``.

    Parameters
    ----------
    quadratic : bool
        Also include ``sym(delta (x) delta)`` in the Stokes part (default False).

    Returns
    -------
    tuple of RegressorBlock
    """
    return stokes_connection_blocks(quadratic) + (SymDeltaDotDeltaDot(), DeltaDDot())


@register_model
class PerturbedStokesModel(StokesConnectionModel):
    """Phase-local perturbed-Stokes model of the body velocity; see the module docstring.

    Options as :class:`~geogait.models.StokesConnectionModel` (``quadratic``
    adds ``sym(delta (x) delta)`` to the Stokes part). Fitting and
    prediction need the shape accelerations (``rddot``; a
    :class:`~geogait.data.trajectory.Trajectory` differentiates them).
    """

    kind = "PerturbedStokesModel"

    def default_blocks(self, n):
        """The perturbed-Stokes design for ``n`` shape variables (:func:`perturbed_stokes_blocks`).

        Parameters
        ----------
        n : int
            Number of shape variables; with ``quadratic=None`` the
            ``sym(delta (x) delta)`` term is added for ``n <= QUADRATIC_MAX_SHAPE_DIM``.

        Returns
        -------
        tuple of RegressorBlock
        """
        return perturbed_stokes_blocks(self._quadratic(n))

    def predict(self, phase, r, rdot, rddot=None) -> np.ndarray:
        """Body velocity (..., k) at shapes, velocities and accelerations (..., n) and phases (...).

        Parameters
        ----------
        phase : array_like (...)
            Phase of each sample, radians.
        r : array_like (..., n)
            Shapes (radians for joint angles).
        rdot : array_like (..., n)
            Shape velocities, per second.
        rddot : array_like (..., n)
            Shape accelerations, per second squared; required (None raises).

        Returns
        -------
        ndarray (..., k)
            Body velocity in the group's algebra (body lengths and radians per second).

        Raises
        ------
        InputError
            Without ``rddot``.
        NotFittedError
            Before :meth:`fit`.
        """
        return PhaseLocalModel.predict(self, phase, r, rdot, rddot)

    def correction(self, phase) -> tuple[np.ndarray, np.ndarray]:
        """The fitted correction at phases (...): ``(Q (..., k, n, n) symmetric, P (..., k, n))``.

        ``Q`` is the quadratic form whose value ``Q(deltadot, deltadot)`` the
        ``deltadot_a deltadot_b`` columns fit (off-diagonal columns halved),
        ``P`` the ``deltaddot`` coefficients.

        Parameters
        ----------
        phase : array_like (...)
            Phases, radians.

        Returns
        -------
        Q : ndarray (..., k, n, n)
            Symmetric, per output; in output units per (shape velocity)^2.
        P : ndarray (..., k, n)
            In output units per unit of shape acceleration.
        """
        coef = self.block_coefficients(phase)
        q = coef[repr(SymDeltaDotDeltaDot())]
        P = coef[repr(DeltaDDot())]
        n = self.shape_dim
        a, b, _ = sym_pairs(n)
        Q = np.zeros(q.shape[:-1] + (n, n))
        Q[..., a, b] = np.where(a == b, 1.0, 0.5) * q
        Q[..., b, a] = Q[..., a, b]
        return Q, P
