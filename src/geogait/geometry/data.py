"""The curvature a fitted phase-local model implies along its gait, with its regression uncertainty.

A phase-local connection model (eq. 2.13, :class:`~geogait.models.StokesConnectionModel`
or any :class:`~geogait.models.PhaseLocalModel` whose blocks include
:class:`~geogait.models.blocks.DeltaDot` and :class:`~geogait.models.blocks.DeltaDotDelta`
over all shape variables) estimates at each fitted phase ``phi_m`` the
connection ``A(theta_m)`` (the ``deltadot`` coefficients) and its shape
derivative ``dA^k_i / dr_j`` (the ``deltadot_i delta_j`` coefficients). From
them, the curvature at the gait point ``theta_m`` (eqs. 2.5-2.8): ``dA`` is
linear in the coefficients and the bracket bilinear.

Uncertainty. Each phase's coefficients have the OLS covariance
``kron(S_m, U_m)`` (:meth:`~geogait.models.PhaseLocalModel.coefficient_covariance`);
the curvature's standard error is the delta method through the exact
Jacobian of the (polynomial) curvature map, taken by complex step. It covers
the noise of the regression, not the bias of the model's truncation.
Estimates are the per-phase (unsmoothed) ones, so neighbouring phases share
samples and are correlated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geogait.errors import InputError
from geogait.lie.groups import get_group
from geogait.models.blocks import DeltaDot, DeltaDotDelta
from geogait.geometry.curvature import Curvature, exterior_derivative, local_lie_bracket

__all__ = ["ModelCurvature", "model_curvature"]


@dataclass(frozen=True)
class ModelCurvature:
    """Data-driven curvature at the M fitted phases of a model; arrays lead with M.

    Built by :func:`model_curvature`; units as in
    :class:`~geogait.geometry.curvature.Curvature` (net motion per unit of
    signed shape area).

    Attributes
    ----------
    phases : ndarray (M,)
        The model's fitted phases ``phi_m``, radians in ``[0, 2 pi)``.
    curvature : Curvature
        The estimates at the gait points ``r = theta(phi_m)``: ``A`` (M, dim, n),
        ``dA`` and ``bracket`` (M, dim, n, n), from the per-phase (unsmoothed)
        coefficients.
    total_se : ndarray (M, dim, n, n)
        Standard error of the total Lie bracket ``DA`` (delta method through
        the OLS covariance; regression noise only, not truncation bias).
    dA_se : ndarray (M, dim, n, n)
        Standard error of the exterior derivative ``dA``, likewise.
    """

    phases: np.ndarray  # (M,)
    curvature: Curvature  # at r = theta(phi_m): A (M, dim, n), dA / bracket (M, dim, n, n)
    total_se: np.ndarray  # (M, dim, n, n): standard error of the total Lie bracket
    dA_se: np.ndarray  # (M, dim, n, n): standard error of dA

    @property
    def total(self) -> np.ndarray:
        return self.curvature.total


def _block_slices(model):
    n, start, found = model.shape_dim, 0, {}
    for b in model.blocks_:
        stop = start + b.n_columns(n)
        if isinstance(b, (DeltaDot, DeltaDotDelta)) and b.index is None and type(b) not in found:
            found[type(b)] = slice(start, stop)
        start = stop
    missing = [c.__name__ for c in (DeltaDot, DeltaDotDelta) if c not in found]
    if missing:
        raise InputError(f"model_curvature: the model's design has no {' or '.join(missing)} block over all "
                         "shape variables, so it does not estimate the connection and its derivative "
                         "(fit a StokesConnectionModel)")
    return found[DeltaDot], found[DeltaDotDelta]


def _curvature_of(beta, sl_A, sl_dA, n, group):
    """dA and bracket (..., k, n, n) from coefficients (..., k, P) (complex-safe)."""
    A = beta[..., sl_A]
    dAdr = beta[..., sl_dA].reshape(beta.shape[:-1] + (n, n))
    return A, exterior_derivative(dAdr), local_lie_bracket(A, group)


def model_curvature(model) -> ModelCurvature:
    """Curvature along a fitted connection model's gait, with standard errors (module docstring).

    Parameters
    ----------
    model : PhaseLocalModel
        A fitted phase-local connection model whose design has a
        :class:`~geogait.models.blocks.DeltaDot` and a
        :class:`~geogait.models.blocks.DeltaDotDelta` block over all shape
        variables (a fitted :class:`~geogait.models.StokesConnectionModel`),
        with its coefficient covariance.

    Returns
    -------
    ModelCurvature
        The curvature at each fitted phase's gait point, with the standard
        errors of ``DA`` and ``dA``.

    Raises
    ------
    InputError
        If the model is not fitted, its outputs are not the body velocity of
        its group, its design lacks those blocks, or it carries no
        coefficient covariance (a model saved by an older geogait).
    """
    if not getattr(model, "is_fitted", False):
        raise InputError("model_curvature: the model is not fitted")
    group = get_group(model.group_)
    beta = np.asarray(model.beta_, dtype=float)  # (M, k, P)
    M, k, P = beta.shape
    if k != group.dim:
        raise InputError(f"model_curvature: the model has {k} outputs, the body velocity on {group.name} {group.dim}")
    n = model.shape_dim
    sl_A, sl_dA = _block_slices(model)
    A, dA, bracket = _curvature_of(beta, sl_A, sl_dA, n, group)
    U, S = model.coefficient_covariance()
    # Jacobian of the total curvature (M, k, n, n) in every coefficient (k * P of them), by complex step
    h = 1e-30
    eye = (1j * h) * np.eye(k * P).reshape(k * P, k, P)
    _, dA_c, br_c = _curvature_of(beta[:, None] + eye[None], sl_A, sl_dA, n, group)  # (M, kP, k, n, n)
    J_total = np.moveaxis((dA_c + br_c).imag / h, 1, -1).reshape(M, k, n, n, k, P)
    J_dA = np.moveaxis(dA_c.imag / h, 1, -1).reshape(M, k, n, n, k, P)

    def se(J):
        var = np.einsum("mcijap,mab,mpq,mcijbq->mcij", J, S, U, J, optimize=True)
        return np.sqrt(np.maximum(var, 0.0))

    phases = np.asarray(model.info_.phases, dtype=float)
    curv = Curvature(r=model.gait_.theta(phases), A=A, dA=dA, bracket=bracket)
    return ModelCurvature(phases=phases, curvature=curv, total_se=se(J_total), dA_se=se(J_dA))
