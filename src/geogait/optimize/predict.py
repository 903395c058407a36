"""What a fitted model says nearby gaits would do (thesis §2.6).

A candidate gait is sampled at ``N`` evenly spaced phases ``phi_j`` of the
model's (estimated) phase; by default ``phi_j = 2 pi j / N``, but a caller
that commands gaits in its own phase ``psi = phi + offset`` passes
``phi_j = 2 pi j / N - offset`` so that the cycle starts where the commanded
gait starts (the net motion of a cycle, in the body frame at its start,
depends on where the cycle starts when the gait turns or sidles). With the gait's period ``T`` the
shape velocity is ``rdot = dr/dphi * 2 pi / T``; the connection model
(eq. 2.12) gives the body velocity ``xi_j`` and the metric model (eq. 2.14)
the cost rate ``P_j``. The net motion of one cycle is the product of exact
exponentials ``prod_j exp((xi_j + xi_{j+1}) T / (2 N))`` (DESIGN.md §2;
averaging neighbours makes the ordered product second-order accurate, where
``exp(xi_j T / N)`` alone would be first-order) and its metric length
``s = sum_j sqrt(max(P_j, 0)) T / N``. Both are independent of ``T`` up to
the sampling error. Everything is vectorised over candidates: shapes of
``(..., N, n)`` give net motions ``(..., *group.pose_shape)``.

The group is the connection model's (``connection.group_``, set when it was fitted; SE(2) for models
without one) unless given: the body velocity has ``group.dim`` components
and the exponentials and their ordered product are the group's (for SE(2)
exactly :func:`geogait.lie.core.se2_exp` and :func:`geogait.lie.core.se2_product`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geogait.errors import GeogaitError
from geogait.phase.gait import phase_grid
from geogait.lie.groups import SE2, get_group

__all__ = ["GaitPrediction", "PredictionError", "predict_cycle", "predict_suds_cycle", "model_phases"]


class PredictionError(GeogaitError, ValueError):
    """A model's prediction does not fit the group (wrong number of body-velocity components)."""


def model_phases(n_phases: int) -> np.ndarray:
    """The phases 2 pi j / N, j = 0..N-1, at which candidates are sampled (:func:`geogait.phase.gait.phase_grid`).

    Parameters
    ----------
    n_phases : int
        ``N``, the number of phases.

    Returns
    -------
    numpy.ndarray, shape (N,)
        Phases in radians.
    """
    return phase_grid(n_phases)


@dataclass(frozen=True)
class GaitPrediction:
    """Predicted body velocity (..., N, dim), cost rate (..., N), net motion (..., *pose_shape), metric length (...).

    ``dim`` and ``pose_shape`` are the group's (SE(2): 3 and (3,)).

    Parameters
    ----------
    body_velocity : numpy.ndarray, shape (..., N, dim)
        Predicted body velocity ``xi = g^-1 gdot`` at each model phase (SE(2): body lengths and radians per
        time unit).
    cost_rate : numpy.ndarray, shape (..., N)
        Predicted cost rate ``P`` (power) at each phase.
    net : numpy.ndarray, shape (..., *pose_shape)
        Net motion of one cycle, in the body frame at its start.
    cost : numpy.ndarray, shape (...)
        Metric length ``s = sum_j sqrt(max(P_j, 0)) T / N`` of the cycle.
    """

    body_velocity: np.ndarray
    cost_rate: np.ndarray
    net: np.ndarray
    cost: np.ndarray


def predict_cycle(connection, metric, shapes, dshapes, *, period: float, phases=None,
                  group=None) -> GaitPrediction:
    """Predict candidate cycles from their shapes and phase derivatives at ``phases``.

    ``connection`` and ``metric`` are fitted models with ``predict(phase, r,
    rdot)`` (a metric of None gives zero cost); ``shapes`` and ``dshapes``
    (dr/dphi) have shape (..., N, n) and are sampled at the model phases
    ``phases`` (N,) (default :func:`model_phases`), evenly spaced over one cycle.
    ``group`` (a LieGroup or anything :func:`geogait.lie.groups.get_group`
    accepts) defaults to ``getattr(connection, "group_", SE2)``; the
    connection's prediction must have ``group.dim`` components.

    Parameters
    ----------
    connection : fitted model
        Body-velocity model with ``predict(phase, r, rdot) -> (..., N, dim)`` (eq. 2.12).
    metric : fitted model or None
        Cost-rate model with ``predict(phase, r, rdot) -> (..., N)`` (eq. 2.14); None gives zero cost.
    shapes : array_like, shape (..., N, n)
        Candidates' joint angles (rad) at ``phases``.
    dshapes : array_like, shape (..., N, n)
        Their phase derivatives ``dr/dphi`` (rad per rad).
    period : float
        ``T``, the gait's period (time units): ``rdot = dr/dphi * 2 pi / T``.
    phases : array_like, shape (N,), optional
        The model phases (rad) the candidates are sampled at; default :func:`model_phases`.
    group : LieGroup or str, optional
        The group of the motion (:func:`geogait.lie.groups.get_group`); default the connection's ``group_``, or
        SE(2).

    Returns
    -------
    GaitPrediction

    Raises
    ------
    PredictionError
        If the connection's prediction does not have ``group.dim`` components.
    """
    shapes = np.asarray(shapes, dtype=float)
    N = shapes.shape[-2]
    phi = model_phases(N) if phases is None else np.asarray(phases, dtype=float)
    rdot = np.asarray(dshapes, dtype=float) * (2 * np.pi / period)
    dt = period / N
    group = get_group(getattr(connection, "group_", SE2) if group is None else group)
    xi = np.asarray(connection.predict(phi, shapes, rdot), dtype=float)
    if xi.ndim < 2 or xi.shape[-1] != group.dim:
        raise PredictionError(
            f"predict_cycle: the connection predicts body velocities of shape {xi.shape}, "
            f"but group {group.name} needs {group.dim} components (..., N, {group.dim}); "
            f"pass the group the connection was fitted on (group=...)"
        )
    return _cycle(group, xi, metric, phi, shapes, rdot, dt)


def _cycle(group, xi, metric, phi, shapes, rdot, dt) -> GaitPrediction:
    """Net motion (ordered product of midpoint exponentials) and metric length of sampled velocities."""
    xi_mid = 0.5 * (xi + np.roll(xi, -1, axis=-2))
    # the phase axis of the poses sits before the pose axes (-2 for SE(2), -3 for SE(3))
    net = group.product(group.exp(xi_mid * dt), axis=-1 - len(group.pose_shape))
    if metric is None:
        P = np.zeros(xi.shape[:-1])
    else:
        P = metric.predict(phi, shapes, rdot)
    cost = np.sqrt(np.maximum(P, 0.0)).sum(axis=-1) * dt
    return GaitPrediction(body_velocity=xi, cost_rate=P, net=net, cost=cost)


def predict_suds_cycle(suds, metric, gait, actuated, dactuated, *, period: float, phases=None,
                       group=None) -> tuple[GaitPrediction, np.ndarray, np.ndarray]:
    """Predict candidate cycles of a plant with passive joints from the actuated joints' gait (thesis §4.1).

    ``suds`` is a fitted :class:`~geogait.models.SUDSModel` (outputs body
    velocity, then passive shape velocity), ``gait`` the executed gait
    estimate it was fitted around (all ``n`` joints), ``actuated`` and
    ``dactuated`` (..., N, n_u) the candidates' actuated joints and their
    phase derivatives at the model phases ``phases`` (N,). ``metric`` (a
    cost-rate model of all joints, or None) is evaluated on the predicted
    whole shape.

    With ``delta = r - theta`` and the actuated offsets known, eq. 4.20 is
    affine in the passive offsets ``delta_p`` at each phase:
    ``(xi, rdot_p) = a(phi) + G(phi) delta_p`` with
    ``E = C_r + sum_i deltadot_u,i B_r[:, i, :]``, ``a = C + B deltadot_u + E_u delta_u``
    and ``G = E_p``. The passive rows, with ``rdot_p = omega (theta_p' + delta_p')``
    (``omega = 2 pi / period``), are the periodic linear ODE
    ``delta_p' = (a_p + G_p delta_p) / omega - theta_p'``, solved by
    :func:`geogait.phase.periodic.periodic_linear_response`; the body rows then give
    ``xi`` and :func:`predict_cycle`'s product of exponentials the net motion.
    Returns ``(prediction, r, rdot)``: the :class:`GaitPrediction` and the
    predicted whole shapes and shape velocities (..., N, n). A candidate for
    which the fitted passive rows do not settle (the cycle's monodromy does
    not contract; the model is far outside the data there) is NaN throughout,
    which the optimiser's step rules treat as worse than any other.

    Parameters
    ----------
    suds : SUDSModel
        The fitted SUDS model (outputs body velocity, then passive shape velocity).
    metric : fitted model or None
        Cost-rate model of all joints; None gives zero cost.
    gait : GaitEstimate
        The executed gait estimate the model was fitted around (all ``n`` joints).
    actuated : array_like, shape (..., N, n_u)
        Candidates' actuated joint angles (rad) at ``phases``.
    dactuated : array_like, shape (..., N, n_u)
        Their phase derivatives (rad per rad).
    period : float
        ``T``, the gait's period (time units): ``rdot = dr/dphi * 2 pi / T``.
    phases : array_like, shape (N,), optional
        The model phases (rad) the candidates are sampled at; default :func:`model_phases`.
    group : LieGroup or str, optional
        The group of the motion (:func:`geogait.lie.groups.get_group`); default the SUDS model's ``group_``, or
        SE(2).

    Returns
    -------
    tuple
        ``(prediction, r, rdot)``: the :class:`GaitPrediction`, and whole shapes (rad) and shape
        velocities (rad per time unit), each (..., N, n).

    Raises
    ------
    PredictionError
        If the candidates do not have the model's actuated joints, or its outputs do not match the group
        and the passive joints.
    """
    from geogait.phase.periodic import periodic_linear_response

    u = np.asarray(actuated, dtype=float)
    du = np.asarray(dactuated, dtype=float)
    N = u.shape[-2]
    phi = model_phases(N) if phases is None else np.asarray(phases, dtype=float)
    group = get_group(getattr(suds, "group_", SE2) if group is None else group)
    act = list(suds.actuated_)
    n = gait.shape_dim
    pas = [j for j in range(n) if j not in act]
    if u.shape[-1] != len(act) or du.shape != u.shape:
        raise PredictionError(f"predict_suds_cycle: the candidates must have {len(act)} actuated joints "
                              f"(..., N, {len(act)}), got {u.shape} and {du.shape}")
    omega = 2 * np.pi / period
    theta, dtheta = gait.theta(phi), gait.theta.derivative(1)(phi)  # (N, n)
    d_u = u - theta[:, act]
    dd_u = (du - dtheta[:, act]) * omega
    c = suds.coefficients(phi)
    E = c.C_r + np.einsum("nkij,...ni->...nkj", c.B_r, dd_u)  # (..., N, k, n)
    a = c.C + np.einsum("nki,...ni->...nk", c.B, dd_u) + np.einsum("...nki,...ni->...nk", E[..., act], d_u)
    G = E[..., pas]
    dim = group.dim
    if a.shape[-1] != dim + len(pas):
        raise PredictionError(f"predict_suds_cycle: the SUDS model has {a.shape[-1]} outputs, but the group "
                              f"{group.name} and {len(pas)} passive joints need {dim + len(pas)} "
                              f"(body velocity, then passive shape velocity)")
    d_p = periodic_linear_response(a[..., dim:] / omega - dtheta[:, pas], G[..., dim:, :] / omega, invalid="nan")
    xi = a[..., :dim] + np.einsum("...nkj,...nj->...nk", G[..., :dim, :], d_p)
    rdot_p = a[..., dim:] + np.einsum("...nkj,...nj->...nk", G[..., dim:, :], d_p)
    lead = u.shape[:-1]
    r = np.empty(lead + (n,))
    rdot = np.empty(lead + (n,))
    r[..., act], r[..., pas] = u, theta[:, pas] + d_p
    rdot[..., act], rdot[..., pas] = du * omega, rdot_p
    return _cycle(group, xi, metric, phi, r, rdot, period / N), r, rdot
