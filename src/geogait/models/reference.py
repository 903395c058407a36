"""Reference models of §2.5.1 — for comparison against ground truth only.

These read a simulator's true connection, so they live apart from the
estimation code (which never imports :mod:`geogait.systems`). All share the
``predict(phase, r, rdot) -> (..., 3)`` interface of the data-driven model.

* :class:`GroundTruthModel` — eq. 2.15, ``A(r_n) rdot_n``.
* :class:`AnalyticTaylorModel` — eq. 2.16, ``A(theta_n) rdot_n + dA/dr(theta_n) delta_n rdot_n``
  with the derivative of the simulator's ``A`` by complex step (or central differences).
* :class:`TemplateModel` — eq. 2.17, ``A(theta_n) thetadot_n``.

``theta_n = theta(phi_n)`` and ``thetadot_n`` are the phase-matched points of
the gait estimate used by the data-driven model.
"""

from __future__ import annotations

import numpy as np

from geogait.models.derivatives import connection_jacobian

__all__ = ["GroundTruthModel", "AnalyticTaylorModel", "TemplateModel", "connection_derivative"]


def connection_derivative(system, r) -> np.ndarray:
    """dA[..., k, i, j] = d A^k_i / d r_j, shape (..., 3, n, n): complex step where the system allows,
    else fourth-order central differences (:func:`geogait.models.derivatives.connection_jacobian`).

    Parameters
    ----------
    system : object
        A simulator with ``connection(r) -> A (..., 3, n)`` (:mod:`geogait.systems`).
    r : array_like (..., n)
        Shapes (radians for joint angles).

    Returns
    -------
    ndarray (..., 3, n, n)
    """
    return connection_jacobian(system.connection, r)[1]


class GroundTruthModel:
    """Eq. 2.15: the simulator's own connection at the sample.

    Parameters
    ----------
    system : object
        A simulator with ``body_velocity(r, rdot)`` (:mod:`geogait.systems`).
    """

    def __init__(self, system):
        self.system = system

    def predict(self, phase, r, rdot):
        """``A(r) rdot`` at every sample; ``phase`` is not used.

        Parameters
        ----------
        phase : array_like (...)
            Phase of each sample, radians.
        r : array_like (..., n)
            Shapes (radians for joint angles).
        rdot : array_like (..., n)
            Shape velocities, per second.

        Returns
        -------
        ndarray (..., 3)
            Body velocity (body lengths per second, radians per second).
        """
        return self.system.body_velocity(r, rdot)


class AnalyticTaylorModel:
    """Eq. 2.16: first-order Taylor expansion of the true connection about the gait.

    Parameters
    ----------
    system : object
        A simulator with ``connection(r)`` (:mod:`geogait.systems`).
    gait : GaitEstimate
        The gait estimate of the data-driven model (``theta(phi)``).
    """

    def __init__(self, system, gait):
        self.system, self.gait = system, gait

    def predict(self, phase, r, rdot):
        """``A(theta) rdot + dA/dr(theta) delta rdot`` at the phase-matched gait points ``theta(phase)``.

        Parameters
        ----------
        phase : array_like (...)
            Phase of each sample, radians.
        r : array_like (..., n)
            Shapes (radians for joint angles).
        rdot : array_like (..., n)
            Shape velocities, per second.

        Returns
        -------
        ndarray (..., 3)
            Body velocity (body lengths per second, radians per second).
        """
        theta = self.gait.theta(np.asarray(phase, dtype=float))
        rdot = np.asarray(rdot, dtype=float)
        A = self.system.connection(theta)
        dA = connection_derivative(self.system, theta)
        delta = np.asarray(r, dtype=float) - theta
        return np.einsum("...ki,...i->...k", A, rdot) + np.einsum("...kij,...j,...i->...k", dA, delta, rdot)


class TemplateModel:
    """Eq. 2.17: the connection on the gait applied to the gait's own velocity.

    Parameters
    ----------
    system : object
        A simulator with ``connection(r)`` (:mod:`geogait.systems`).
    gait : GaitEstimate
        The gait estimate (``theta(phi)``, ``theta_dot(phi)``).
    """

    def __init__(self, system, gait):
        self.system, self.gait = system, gait

    def predict(self, phase, r=None, rdot=None):
        """``A(theta(phase)) thetadot(phase)``: the same at every shape.

        Parameters
        ----------
        phase : array_like (...)
            Phase of each sample, radians.
        r, rdot : optional
            Ignored (the template knows only the phase).

        Returns
        -------
        ndarray (..., 3)
            Body velocity (body lengths per second, radians per second).
        """
        phase = np.asarray(phase, dtype=float)
        return np.einsum("...ki,...i->...k", self.system.connection(self.gait.theta(phase)),
                         self.gait.theta_dot(phase))
