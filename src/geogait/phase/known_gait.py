"""A gait known exactly, standing in for a :class:`~geogait.phase.gait.GaitEstimate` (tests, benchmarks, simulators)."""

from __future__ import annotations

import numpy as np

from geogait.phase.fourier import FourierSeries
from geogait.phase.gait_inputs import GaitError, GaitTypeError

__all__ = ["KnownGait"]


class KnownGait:
    """A gait known exactly (e.g. a commanded reference), with an isotropic offset covariance.

    Has what the phase-local models read from a :class:`GaitEstimate`:
    ``theta(phi)``, ``theta_dot(phi)``, ``covariance_at(phi)`` (``variance``
    times the identity) and ``period``. It isolates a later stage (the
    regression, the step search) from phase and gait estimation errors, in
    tests, benchmarks and comparisons with a simulator's own driver.

    Parameters
    ----------
    series : FourierSeries
        The gait ``theta(phi)``, phases in radians to shapes (n,).
    variance : float
        Variance of each shape variable's offset from the gait, in the shapes' units squared
        (rad^2 for joint angles); at least 0.
    period : float, default ``2 pi``
        Duration of one cycle, in the data's time units; ``theta_dot`` is ``dtheta/dphi * 2 pi / period``.

    Raises
    ------
    GaitTypeError
        If ``series`` is not a FourierSeries.
    GaitError
        If ``variance`` is negative or not finite, or ``period`` is not positive and finite.
    """

    def __init__(self, series: FourierSeries, variance: float, period: float = 2 * np.pi):
        if not isinstance(series, FourierSeries):
            raise GaitTypeError(f"KnownGait: series must be a FourierSeries, got {type(series).__name__}")
        if not (np.isfinite(variance) and variance >= 0 and np.isfinite(period) and period > 0):
            raise GaitError(f"KnownGait: variance must be >= 0 and period positive, got {variance!r}, {period!r}")
        self.theta, self.variance, self.period = series, float(variance), float(period)
        self._theta_dot = series.derivative() * (2 * np.pi / self.period)

    @property
    def shape_dim(self) -> int:
        return self.theta.dim

    def theta_dot(self, phi) -> np.ndarray:
        """``d theta / dt`` at phases (...): (..., n).

        Parameters
        ----------
        phi : array_like
            Phases, radians (any shape ``...``).

        Returns
        -------
        numpy.ndarray, shape (..., n)
            The shapes' rate of change, shape units per time unit.
        """
        return self._theta_dot(phi)

    def covariance_at(self, phi) -> np.ndarray:
        """``variance * I`` at phases (...): (..., n, n).

        Parameters
        ----------
        phi : array_like
            Phases, radians (any shape ``...``).

        Returns
        -------
        numpy.ndarray, shape (..., n, n)
            A read-only broadcast view of ``variance`` times the identity.
        """
        phi = np.asarray(phi, dtype=float)
        n = self.shape_dim
        return np.broadcast_to(self.variance * np.eye(n), phi.shape + (n, n))
