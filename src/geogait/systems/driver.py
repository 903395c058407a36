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

import numbers
from dataclasses import dataclass, fields, replace

import numpy as np
from scipy.signal import lfilter

from geogait.errors import InputError, InputTypeError, refuse_unknown
from geogait.options import Options

__all__ = ["DriverRecord", "DriverOptions", "NoisyGaitDriver", "noisy_setpoints", "driver_options",
           "DRIVER_OPTION_NAMES", "THESIS_ALPHA", "THESIS_ETA", "DEFAULT_PERIOD"]


@dataclass(frozen=True)
class DriverRecord:
    """Samples of the driver: times, unwrapped phase, shape and offset ``delta``.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Sample times from 0, in the driver's time units (uniform steps of ``dt``).
    phase : ndarray, shape (K,)
        The noisy phase ``phi`` of eq. 2.18, radians, unwrapped.
    r : ndarray, shape (K, n)
        The shape set-points ``reference + delta``.
    delta : ndarray, shape (K, n)
        The Ornstein-Uhlenbeck offset from the gait.
    reference : ndarray, shape (K, n)
        The gait at the noisy phase, ``theta_ref(phase)``.
    """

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


@dataclass(frozen=True)
class DriverOptions(Options):
    """The option bag of :class:`NoisyGaitDriver` (eq. 2.18), in the driver's time units.

    Parameters
    ----------
    alpha : float
        Attraction rate of ``delta`` back to the gait, 1/time (default :data:`THESIS_ALPHA`, 0.05).
    eta : float
        Noise magnitude of both Wiener processes, 1/sqrt(time) (default :data:`THESIS_ETA`, 0.025;
        0 gives the noiseless gait).
    period : float
        Nominal period of one cycle, time units (default :data:`DEFAULT_PERIOD`, 2 pi: one radian of
        phase per time unit, as in the thesis).
    samples_per_cycle : int
        Samples per nominal period, at least 4 (default 100, as in the thesis).

    Raises
    ------
    InputError
        If a value is out of range (the message names the field).

    Examples
    --------
    >>> DriverOptions(eta=0.05).to_dict()
    {'alpha': 0.05, 'eta': 0.05, 'period': 6.283185307179586, 'samples_per_cycle': 100}
    >>> DriverOptions.from_dict({"eta": 0.0}).eta
    0.0
    """

    alpha: float = THESIS_ALPHA
    eta: float = THESIS_ETA
    period: float = DEFAULT_PERIOD
    samples_per_cycle: int = 100

    def __post_init__(self) -> None:
        where = "NoisyGaitDriver"
        values = {}
        for name in ("alpha", "eta", "period"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise InputError(f"{where}: {name} must be a number, got {type(value).__name__} {value!r:.60}")
            values[name] = float(value)
        for name in ("alpha", "period"):
            if not (np.isfinite(values[name]) and values[name] > 0):
                raise InputError(f"{where}: {name} must be positive, got {getattr(self, name)!r}")
        if not (np.isfinite(values["eta"]) and values["eta"] >= 0):
            raise InputError(f"{where}: eta must be >= 0, got {self.eta!r}")
        spc = self.samples_per_cycle
        if isinstance(spc, bool) or not isinstance(spc, numbers.Real) or int(spc) != spc or spc < 4:
            raise InputError(f"{where}: samples_per_cycle must be an integer >= 4, got {spc!r}")
        values["samples_per_cycle"] = int(spc)
        for name, value in values.items():
            object.__setattr__(self, name, value)


#: The names :class:`NoisyGaitDriver` takes as options (the fields of :class:`DriverOptions`).
DRIVER_OPTION_NAMES = tuple(f.name for f in fields(DriverOptions))


def driver_options(where: str, options: DriverOptions | None = None, **overrides) -> DriverOptions:
    """``options`` (default :class:`DriverOptions`) with ``overrides`` replacing fields.

    Parameters
    ----------
    where : str
        The caller, for messages.
    options : DriverOptions, optional
        The base options.
    **overrides
        Fields of :class:`DriverOptions` (``alpha``, ``eta``, ``period``, ``samples_per_cycle``).

    Returns
    -------
    DriverOptions

    Raises
    ------
    UnknownOptionError
        If ``overrides`` names something that is not a field.
    InputTypeError
        If ``options`` is not a DriverOptions.
    InputError
        If a value is out of range.
    """
    refuse_unknown(where, overrides, DRIVER_OPTION_NAMES)
    if options is None:
        return DriverOptions(**overrides)
    if not isinstance(options, DriverOptions):
        raise InputTypeError(f"{where}: options must be a DriverOptions, got {type(options).__name__}")
    return replace(options, **overrides) if overrides else options


class NoisyGaitDriver:
    """Sample paths of eq. 2.18 around a reference gait.

    Parameters
    ----------
    reference : callable
        ``reference(phi)`` maps phases (...) in radians to shapes (..., n);
        a :class:`geogait.phase.fourier.FourierSeries` works.
    options : DriverOptions, optional, keyword-only
        The driver's options (default ``DriverOptions()``: the thesis's values).
    **overrides
        Fields of :class:`DriverOptions` replacing those of ``options``:
        ``alpha`` (attraction rate of ``delta`` back to the gait, 1/time; thesis 0.05),
        ``eta`` (noise magnitude of both Wiener processes, 1/sqrt(time); thesis 0.025),
        ``period`` (nominal period of one cycle, default 2 pi time units),
        ``samples_per_cycle`` (samples per nominal period, default 100).

    Raises
    ------
    UnknownOptionError
        For an option that is not a field of :class:`DriverOptions`.
    InputError
        For an out-of-range option, or a reference that does not map phases (T,) to finite shapes (T, n).
    InputTypeError
        If ``reference`` is not callable.

    Attributes
    ----------
    options : DriverOptions
    alpha, eta, period : float
    samples_per_cycle : int
    shape_dim : int
        Number of shape variables ``n`` of the reference.
    """

    def __init__(self, reference, *, options: DriverOptions | None = None, **overrides):
        opts = driver_options("NoisyGaitDriver", options, **overrides)
        if not callable(reference):
            raise InputTypeError(f"NoisyGaitDriver: reference must be callable of phase, got {type(reference).__name__}")
        probe = np.asarray(reference(np.zeros(2)), dtype=float)
        if probe.ndim != 2 or probe.shape[0] != 2 or not np.all(np.isfinite(probe)):
            raise InputError(
                "NoisyGaitDriver: reference(phi) must map phases of shape (T,) to finite "
                f"shapes of shape (T, n); for phi of shape (2,) it gave shape {probe.shape}"
            )
        self.reference = reference
        self.options = opts
        self.shape_dim = probe.shape[1]
        self.alpha, self.eta, self.period = opts.alpha, opts.eta, opts.period
        self.samples_per_cycle = opts.samples_per_cycle

    @property
    def dt(self) -> float:
        return self.period / self.samples_per_cycle

    @property
    def stationary_variance(self) -> float:
        """eta^2 / (2 alpha), the stationary variance of each delta component."""
        return self.eta**2 / (2 * self.alpha)

    def sample(self, cycles: float, rng: np.random.Generator, *, phase0: float = 0.0,
               delta0="stationary", **unknown) -> DriverRecord:
        """Draw ``cycles`` nominal cycles (``round(cycles * samples_per_cycle) + 1`` samples) of eq. 2.18.

        Parameters
        ----------
        cycles : float
            Nominal cycles (positive).
        rng : numpy.random.Generator
            All randomness, drawn in a fixed order: the phase increments, the initial offset (when
            stationary), the offset's increments.
        phase0 : float, keyword-only
            Initial phase, radians.
        delta0 : {"stationary", "zero"} or array_like (n,), keyword-only
            Initial offset: drawn from the stationary law (default), zero, or given.
        **unknown
            Any other keyword is refused with :class:`~geogait.errors.UnknownOptionError`.

        Returns
        -------
        DriverRecord

        Raises
        ------
        InputTypeError
            If ``rng`` is not a Generator.
        InputError
            For bad ``cycles`` or ``delta0``.
        UnknownOptionError
            For a keyword this method does not take.
        """
        refuse_unknown("NoisyGaitDriver.sample", unknown, ("phase0", "delta0"))
        if not isinstance(rng, np.random.Generator):
            raise InputTypeError("NoisyGaitDriver.sample: rng must be a numpy.random.Generator "
                                 "(e.g. numpy.random.default_rng(seed))")
        if not (np.isfinite(cycles) and cycles > 0):
            raise InputError(f"NoisyGaitDriver.sample: cycles must be positive, got {cycles!r}")
        n_steps = int(round(cycles * self.samples_per_cycle))
        if n_steps < 2:
            raise InputError(f"NoisyGaitDriver.sample: {cycles!r} cycles give fewer than 3 samples")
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
                raise InputError(f"NoisyGaitDriver.sample: delta0 must be 'stationary', 'zero' or an array, "
                                 f"got {delta0!r}")
        else:
            d0 = np.asarray(delta0, dtype=float)
            if d0.shape != (n,) or not np.all(np.isfinite(d0)):
                raise InputError(f"NoisyGaitDriver.sample: delta0 must be 'stationary', 'zero' or {n} finite "
                                 f"numbers, got {delta0!r}")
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
                    phase0: float = 0.0, delta0="stationary", **unknown) -> tuple[np.ndarray, np.ndarray]:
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
    **unknown
        Any other keyword is refused with :class:`~geogait.errors.UnknownOptionError`.

    Returns
    -------
    t : ndarray (K,)
        Sample times from 0, in the source's time units (uniform steps of
        ``period / samples_per_cycle``).
    r : ndarray (K, n)
        The noisy set-points.

    Raises
    ------
    InputError
        For a bad period or driver option.
    UnknownOptionError
        For a keyword this function does not take.
    """
    refuse_unknown("noisy_setpoints", unknown, ("period", "samples_per_cycle", "alpha", "eta", "phase0", "delta0"))
    period_f = float(period)
    if not (np.isfinite(period_f) and period_f > 0):
        raise InputError(f"noisy_setpoints: period must be a positive number of time units, got {period!r}")
    scale = DEFAULT_PERIOD / period_f  # thesis time units per source time unit
    a = THESIS_ALPHA * scale if alpha is None else alpha
    e = THESIS_ETA * np.sqrt(scale) if eta is None else eta
    driver = NoisyGaitDriver(gait, alpha=a, eta=e, period=period_f, samples_per_cycle=samples_per_cycle)
    rec = driver.sample(cycles, rng, phase0=phase0, delta0=delta0)
    return rec.t, rec.r
