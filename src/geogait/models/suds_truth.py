"""Ground truth of the SUDS models: eq. 4.16 and the joint torques from a plant (thesis §4.1.3–4.1.5).

Comparison code only: :func:`true_affine_map` evaluates the affine map of
eq. 4.16 from a :class:`~geogait.systems.PassiveJointPlant`'s metric,
connection, springs and dampers, and :func:`suds_torques` the joint torques of
eqs. 4.3, 4.8 and 4.15. Both read the plant, which the estimator never does,
so they live apart from the data-driven :class:`~geogait.models.SUDSModel` of
:mod:`geogait.models.suds` (which re-exports them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geogait.errors import InputError, InputTypeError

__all__ = ["true_affine_map", "SudsTorques", "suds_torques"]


def _plant_parts(plant, who):
    for name in ("system", "actuated", "stiffness", "damping", "rest"):
        if not hasattr(plant, name):
            raise InputTypeError(f"{who}: expected a PassiveJointPlant (system, actuated, stiffness, damping, "
                                 f"rest), got {type(plant).__name__}")
    return plant.system, np.asarray(plant.actuated, dtype=bool)


def true_affine_map(plant, r) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 4.16 of a :class:`~geogait.systems.PassiveJointPlant` at shapes ``r`` (..., n): ``(C~, B)``.

    With ``H = M_pp + D`` the passive rows give
    ``rdot_p = -H^-1 (M_pu rdot_u + K (r_p - rest))`` (eq. 4.14 with
    ``f_o = K (r_p - rest)``, ``F_u = 0``, ``F_p = D``), and the connection
    ``xi = A_u rdot_u + A_p rdot_p`` (eq. 4.13). Returns ``C~`` (..., k) and
    ``B`` (..., k, n_u) with rows ordered like :class:`SUDSModel`'s outputs
    (body-velocity components, then passive joints).

    Parameters
    ----------
    plant : PassiveJointPlant
        The plant (its ``system``, ``actuated``, ``stiffness``, ``damping``, ``rest``).
    r : array_like (..., n)
        Shapes (radians for joint angles).

    Returns
    -------
    C : ndarray (..., k)
        ``C~(r)``.
    B : ndarray (..., k, n_u)
        ``B(r)``.

    Raises
    ------
    InputTypeError
        If ``plant`` lacks a PassiveJointPlant's attributes.
    """
    system, u = _plant_parts(plant, "true_affine_map")
    p = ~u
    r = np.asarray(r, dtype=float)
    A, M = system.connection_and_metric(r)
    H = M[..., p, :][..., :, p] + plant.damping
    Mpu = M[..., p, :][..., :, u]
    spring = (r[..., p] - plant.rest) @ np.asarray(plant.stiffness).T
    Bp = -np.linalg.solve(H, Mpu)
    Cp = -np.linalg.solve(H, spring[..., None])[..., 0]
    Au, Ap = A[..., :, u], A[..., :, p]
    Bx = Au + Ap @ Bp
    Cx = np.einsum("...kj,...j->...k", Ap, Cp)
    return np.concatenate([Cx, Cp], axis=-1), np.concatenate([Bx, Bp], axis=-2)


@dataclass(frozen=True)
class SudsTorques:
    """Joint torques of a SUDS at some samples (leading axes ``...``); sign convention of eq. 4.3.

    ``fluid`` (..., n) is ``tau = -M(r) rdot`` on every joint; ``actuated``
    (..., n_u) its actuated rows, ``-M_uu rdot_u - M_up rdot_p`` (eq. 4.15),
    the torque the actuators must supply against the fluid, and ``passive``
    (..., n_p) the passive rows, ``-M_pu rdot_u - M_pp rdot_p`` (eq. 4.8).
    ``elastic`` (..., n_p) is ``K (r_p - rest) + D rdot_p``, what the springs
    and dampers carry; ``balance = passive - elastic`` is zero on the plant's
    own velocities (the passive force balance, eqs. 4.8–4.12).

    Attributes
    ----------
    fluid : ndarray (..., n)
        ``tau = -M(r) rdot`` on every joint.
    actuated : ndarray (..., n_u)
        Its actuated rows (eq. 4.15).
    passive : ndarray (..., n_p)
        Its passive rows (eq. 4.8).
    elastic : ndarray (..., n_p)
        ``K (r_p - rest) + D rdot_p``, carried by the springs and dampers.
    balance : ndarray (..., n_p)
        ``passive - elastic``; zero on the plant's own velocities.
    """

    fluid: np.ndarray
    actuated: np.ndarray
    passive: np.ndarray
    elastic: np.ndarray
    balance: np.ndarray


def suds_torques(plant, r, rdot=None) -> SudsTorques:
    """Joint torques (eqs. 4.3, 4.8, 4.15) of a :class:`~geogait.systems.PassiveJointPlant` with known metric.

    ``r`` and ``rdot`` (..., n) are shapes and shape velocities, or pass a
    :class:`~geogait.data.trajectory.Trajectory` as ``r`` (its ``r`` and ``rdot``).
    For reference: the estimator never needs the metric.

    Parameters
    ----------
    plant : PassiveJointPlant
        The plant with its metric (``plant.system.metric``).
    r : array_like (..., n) or Trajectory
        Shapes (radians for joint angles), or a trajectory giving ``r`` and ``rdot``.
    rdot : array_like (..., n), optional
        Shape velocities, per second; None when ``r`` is a trajectory.

    Returns
    -------
    SudsTorques

    Raises
    ------
    InputTypeError
        If ``plant`` is not a PassiveJointPlant, or ``rdot`` is None and ``r`` is not a trajectory.
    InputError
        If ``r`` and ``rdot`` do not both have shape (..., n).
    """
    system, u = _plant_parts(plant, "suds_torques")
    p = ~u
    if rdot is None:
        if not (hasattr(r, "r") and hasattr(r, "rdot")):
            raise InputTypeError("suds_torques: give r and rdot arrays, or a Trajectory as r")
        r, rdot = r.r, r.rdot
    r, rdot = np.asarray(r, dtype=float), np.asarray(rdot, dtype=float)
    if r.shape != rdot.shape or r.shape[-1] != u.size:
        raise InputError(f"suds_torques: r and rdot must both have shape (..., {u.size}), got {r.shape}, {rdot.shape}")
    M = system.metric(r)
    tau = -np.einsum("...ij,...j->...i", M, rdot)
    elastic = (r[..., p] - plant.rest) @ np.asarray(plant.stiffness).T + rdot[..., p] @ np.asarray(plant.damping).T
    return SudsTorques(fluid=tau, actuated=tau[..., u], passive=tau[..., p], elastic=elastic,
                       balance=tau[..., p] - elastic)
