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
exactly :func:`geogait.lie.se2_exp` and :func:`geogait.lie.se2_product`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import GeogaitError
from .gait import phase_grid
from .groups import SE2, get_group

__all__ = ["GaitPrediction", "PredictionError", "predict_cycle", "model_phases"]


class PredictionError(GeogaitError, ValueError):
    """A model's prediction does not fit the group (wrong number of body-velocity components)."""


def model_phases(n_phases: int) -> np.ndarray:
    """The phases 2 pi j / N, j = 0..N-1, at which candidates are sampled (:func:`geogait.gait.phase_grid`)."""
    return phase_grid(n_phases)


@dataclass(frozen=True)
class GaitPrediction:
    """Predicted body velocity (..., N, dim), cost rate (..., N), net motion (..., *pose_shape), metric length (...).

    ``dim`` and ``pose_shape`` are the group's (SE(2): 3 and (3,)).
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
    ``group`` (a LieGroup or anything :func:`geogait.groups.get_group`
    accepts) defaults to ``getattr(connection, "group_", SE2)``; the
    connection's prediction must have ``group.dim`` components.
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
    xi_mid = 0.5 * (xi + np.roll(xi, -1, axis=-2))
    # the phase axis of the poses sits before the pose axes (-2 for SE(2), -3 for SE(3))
    net = group.product(group.exp(xi_mid * dt), axis=-1 - len(group.pose_shape))
    if metric is None:
        P = np.zeros(xi.shape[:-1])
    else:
        P = metric.predict(phi, shapes, rdot)
    cost = np.sqrt(np.maximum(P, 0.0)).sum(axis=-1) * dt
    return GaitPrediction(body_velocity=xi, cost_rate=P, net=net, cost=cost)
