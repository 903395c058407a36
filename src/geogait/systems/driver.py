"""Noisy rhythmic shape driver: the Stratonovich SDE of thesis eq. 2.18.

    d phi   = (2 pi / period) dt + eta o dW_phi,
    d delta = -alpha delta dt   + eta o dW_delta,
    r(t)    = theta_ref(phi(t)) + delta(t).

Phase is in radians (one cycle = 2 pi); with the default ``period = 2 pi``
the phase advances at rate 1 exactly as in the thesis. The noise is
additive, so the Stratonovich and Itô readings coincide and both processes
are sampled *exactly* at the sample times (Brownian increments for ``phi``,
the exact Ornstein–Uhlenbeck transition for ``delta``); no time-stepping
error. The stationary variance of each component of ``delta`` is
``eta^2 / (2 alpha)``; by default ``delta`` starts from that distribution so
the record is stationary from its first sample.

The driver produces set-points: ``r`` has one column per *actuated* joint,
and a plant (:mod:`geogait.systems.plants`) turns it into the executed shape
and the body's motion (for a :class:`~geogait.systems.KinematicPlant` the
executed shape is ``r`` itself). The driver draws all its randomness from the
one generator it is given, in a fixed order, so a seeded trial is reproducible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

__all__ = ["DriverRecord", "NoisyGaitDriver", "noisy_setpoints", "THESIS_ALPHA", "THESIS_ETA"]


@dataclass(frozen=True)
class DriverRecord:
    """Samples of the driver: times, unwrapped phase, shape and offset ``delta``."""

    t: np.ndarray
    phase: np.ndarray
    r: np.ndarray
    delta: np.ndarray
    reference: np.ndarray  # theta_ref(phase), so that r = reference + delta


#: Nominal period of one cycle of the driver (time units): one radian of phase per time unit.
DEFAULT_PERIOD = 2 * np.pi
#: Attraction rate alpha of eq. 2.18 (thesis §2.5.2), per time unit of a cycle of DEFAULT_PERIOD.
THESIS_ALPHA = 0.05
#: Noise magnitude eta of eq. 2.18 (thesis §2.5.2), per square root of a time unit of a cycle of
#: DEFAULT_PERIOD.
THESIS_ETA = 0.025


class NoisyGaitDriver:
    """Sample paths of eq. 2.18 around a reference gait.

    Parameters
    ----------
    reference : callable
        ``reference(phi)`` maps phases (...) in radians to shapes (..., n);
        a :class:`geogait.phase.fourier.FourierSeries` works.
    alpha : float
        Attraction rate of ``delta`` back to the gait (thesis: 0.05), 1/time.
    eta : float
        Noise magnitude of both Wiener processes (thesis: 0.025), 1/sqrt(time).
    period : float
        Nominal period of one cycle (default 2 pi, time units).
    samples_per_cycle : int
        Samples per nominal period (default 100).
    """

    def __init__(self, reference, *, alpha: float = 0.05, eta: float = 0.025,
                 period: float = DEFAULT_PERIOD, samples_per_cycle: int = 100):
        if not callable(reference):
            raise TypeError(f"NoisyGaitDriver: reference must be callable of phase, got {type(reference).__name__}")
        probe = np.asarray(reference(np.zeros(2)), dtype=float)
        if probe.ndim != 2 or probe.shape[0] != 2 or not np.all(np.isfinite(probe)):
            raise ValueError(
                "NoisyGaitDriver: reference(phi) must map phases of shape (T,) to finite "
                f"shapes of shape (T, n); for phi of shape (2,) it gave shape {probe.shape}"
            )
        for name, value in (("alpha", alpha), ("period", period)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"NoisyGaitDriver: {name} must be positive, got {value!r}")
        if not (np.isfinite(eta) and eta >= 0):
            raise ValueError(f"NoisyGaitDriver: eta must be >= 0, got {eta!r}")
        if int(samples_per_cycle) != samples_per_cycle or samples_per_cycle < 4:
            raise ValueError(
                f"NoisyGaitDriver: samples_per_cycle must be an integer >= 4, got {samples_per_cycle!r}"
            )
        self.reference = reference
        self.shape_dim = probe.shape[1]
        self.alpha, self.eta, self.period = float(alpha), float(eta), float(period)
        self.samples_per_cycle = int(samples_per_cycle)

    @property
    def dt(self) -> float:
        return self.period / self.samples_per_cycle

    @property
    def stationary_variance(self) -> float:
        """eta^2 / (2 alpha), the stationary variance of each delta component."""
        return self.eta**2 / (2 * self.alpha)

    def sample(self, cycles: float, rng: np.random.Generator, *, phase0: float = 0.0,
               delta0="stationary") -> DriverRecord:
        """Draw ``cycles`` nominal cycles (``round(cycles * samples_per_cycle) + 1`` samples).

        ``delta0`` is ``"stationary"`` (draw from the stationary law), ``"zero"``
        or an array of shape (n,).
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError("NoisyGaitDriver.sample: rng must be a numpy.random.Generator "
                            "(e.g. numpy.random.default_rng(seed))")
        if not (np.isfinite(cycles) and cycles > 0):
            raise ValueError(f"NoisyGaitDriver.sample: cycles must be positive, got {cycles!r}")
        n_steps = int(round(cycles * self.samples_per_cycle))
        if n_steps < 2:
            raise ValueError(f"NoisyGaitDriver.sample: {cycles!r} cycles give fewer than 3 samples")
        n, dt, a, eta = self.shape_dim, self.dt, self.alpha, self.eta
        t = dt * np.arange(n_steps + 1)
        dW_phi = rng.standard_normal(n_steps) * np.sqrt(dt)
        phase = phase0 + np.concatenate([[0.0], np.cumsum(2 * np.pi / self.period * dt + eta * dW_phi)])
        if isinstance(delta0, str):
            if delta0 == "stationary":
                d0 = rng.standard_normal(n) * np.sqrt(self.stationary_variance)
            elif delta0 == "zero":
                d0 = np.zeros(n)
            else:
                raise ValueError(f"delta0 must be 'stationary', 'zero' or an array, got {delta0!r}")
        else:
            d0 = np.asarray(delta0, dtype=float)
            if d0.shape != (n,) or not np.all(np.isfinite(d0)):
                raise ValueError(f"delta0 must be 'stationary', 'zero' or {n} finite numbers, got {delta0!r}")
        # Exact OU transition delta_{k+1} = c delta_k + s eps_k, a first-order
        # linear recursion run for all samples at once by an IIR filter.
        c = np.exp(-a * dt)
        s = eta * np.sqrt(-np.expm1(-2 * a * dt) / (2 * a))
        inputs = np.concatenate([d0[None], s * rng.standard_normal((n_steps, n))], axis=0)
        delta = lfilter([1.0], [1.0, -c], inputs, axis=0)
        reference = np.asarray(self.reference(phase), dtype=float)
        return DriverRecord(t=t, phase=phase, r=reference + delta, delta=delta, reference=reference)


def noisy_setpoints(gait, cycles: float, rng: np.random.Generator, *, period: float,
                    samples_per_cycle: int = 100, alpha: float | None = None, eta: float | None = None,
                    phase0: float = 0.0, delta0="stationary") -> tuple[np.ndarray, np.ndarray]:
    """Set-points of eq. 2.18 for a deterministic simulator, in the simulator's own time units.

    A simulator without noise of its own (MuJoCo, a kinematic model) is given
    the thesis's *system noise* through its set-points: they follow the gait
    at a noisy phase, plus an Ornstein-Uhlenbeck offset (eq. 2.18),

        d phi = (2 pi / period) dt + eta o dW_phi,   d delta = -alpha delta dt + eta o dW_delta,
        r*(t) = gait(phi(t)) + delta(t).

    This is :class:`NoisyGaitDriver` (same generator draws, same order), so
    every trial source shares one definition of the noise.

    Parameters
    ----------
    gait : callable
        Phase in radians (K,) -> set-points (K, n).
    cycles : float
        Nominal cycles to draw (``round(cycles * samples_per_cycle) + 1`` samples).
    rng : numpy.random.Generator
    period : float, keyword-only
        Nominal period of one cycle in the source's time units (e.g. seconds).
    samples_per_cycle : int
        Set-points per nominal period (default 100, as in the thesis).
    alpha, eta : float or None
        Attraction rate (1/time) and noise magnitude (1/sqrt(time)) in the
        source's time units. ``None`` (default) takes the thesis's values
        (:data:`THESIS_ALPHA`, :data:`THESIS_ETA`, stated for a period of
        2 pi time units) rescaled to ``period`` so that the noise *per cycle*
        is the thesis's: ``alpha = THESIS_ALPHA * 2 pi / period`` (the same
        decay of the offset per cycle) and ``eta = THESIS_ETA * sqrt(2 pi /
        period)`` (the same phase diffusion per cycle, and with both, the same
        stationary offset variance ``eta^2 / (2 alpha)`` in radians^2). With
        these defaults the set-points equal ``NoisyGaitDriver(gait)``'s
        (period 2 pi) for the same generator, to rounding, on a time axis
        scaled by ``period / (2 pi)``. ``eta=0`` gives the noiseless gait.
    phase0, delta0
        As in :meth:`NoisyGaitDriver.sample` (initial phase; ``"stationary"``,
        ``"zero"`` or an (n,) array for the initial offset).

    Returns
    -------
    t : ndarray (K,)
        Sample times from 0, in the source's time units (uniform steps of
        ``period / samples_per_cycle``).
    r : ndarray (K, n)
        The noisy set-points.
    """
    period_f = float(period)
    if not (np.isfinite(period_f) and period_f > 0):
        raise ValueError(f"noisy_setpoints: period must be a positive number of time units, got {period!r}")
    scale = DEFAULT_PERIOD / period_f  # thesis time units per source time unit
    a = THESIS_ALPHA * scale if alpha is None else alpha
    e = THESIS_ETA * np.sqrt(scale) if eta is None else eta
    driver = NoisyGaitDriver(gait, alpha=a, eta=e, period=period_f, samples_per_cycle=samples_per_cycle)
    rec = driver.sample(cycles, rng, phase0=phase0, delta0=delta0)
    return rec.t, rec.r
