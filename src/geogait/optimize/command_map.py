"""The commanded -> executed gait map of a plant, learned from trials (issue 12, item 2).

Behind position servos (lag, rate limits, compliance) the gait a robot
executes differs from the gait it is commanded. The optimizer fits its models
on *executed* shapes, so it must evaluate each candidate *commanded* gait at
the gait it will produce. :class:`CommandMap` predicts that gait.

Model
-----
Gaits are periodic in the commanded phase ``psi`` and sampled on the uniform
grid ``psi_j = 2 pi j / N`` (N even), as ``(..., N, n)`` arrays (time-first,
DESIGN.md §2). With the complex Fourier coefficients ``X_k = rfft(x)_k / N``
of a gait, the map is one complex gain per joint and harmonic,

    E_k[j] = G_k[j] C_k[j],      k = 0 .. K,

the frequency response of a linear time-invariant servo sampled at the gait's
harmonics ``w_k = 2 pi k / period`` (a first-order servo of time constant
``tau``: ``G_k = 1 / (1 + i w_k tau)``). Harmonics above ``K`` (and the grid's
Nyquist harmonic ``N / 2``) pass unchanged. ``G_0`` is real. A nonlinear
plant (a rate limit) has no such gains: the map then holds the best
per-harmonic linear description, and :meth:`CommandMap.predict_change`
(below) is the prediction to use.

Estimation (:meth:`CommandMap.update`, one call per trial)
----------------------------------------------------------
Three sources, combined per joint and harmonic by inverse-variance weighting
(the posterior mean for Gaussian errors):

(a) **Gait pair.** The commanded gait's coefficients ``C`` and the executed
    gait estimate's ``E`` of every trial, pooled by least squares:
    ``G_a = sum conj(C) E / sum |C|^2`` with error variance
    ``sigma^2 / sum |C|^2`` (``sigma``: ``gait_noise``, or ``mean_noise`` at
    k = 0, the RMS error of one executed coefficient). Harmonics the gaits
    barely excite get little weight. The commanded half is best the phase
    average of the set-points actually sent (:func:`observed_pair`), by the
    same estimator as the executed half: the driver's noise, shared by both,
    then cancels through the map.
(b) **Time series.** When the trial's :class:`~geogait.data.trajectory.Trajectory`
    records its ``commanded`` set-points, the noise the driver adds to them
    (eq. 2.18) is broadband, so one trial identifies the servo's response at
    every harmonic: a finite impulse response ``y_m = sum_j h_j u_{m-j} + c``
    of exactly one period of taps (``j = -lead .. P-1-lead``, ``P = period /
    dt``), fitted by least squares to the executed joints ``y`` and set-points
    ``u``, gives ``G_b(w_k) = sum_j h_j exp(-i w_k j dt)``. A period of taps
    represents *any* causal response exactly at the harmonics (its tail folds
    onto the harmonics, since ``exp(-i w_k P dt) = 1``), and a time-domain fit
    has no spectral leakage: on the servo below, the cross-spectral estimate
    ``S_uy / S_uu`` (Welch, Hann segments of 4 cycles) errs by up to 0.02 at
    k = 1..10 after one trial (0.013 after three: the gait's strong lines
    leak into the weakly excited harmonics), this fit by 8e-5 (the start-up
    transient), and it is exact to rounding on a delay or a short filter
    (``benchmarks/command_map.py``). Its error variance is the least-squares
    one, ``s^2 (X^T X)^-1`` propagated to ``G_b``, with the residual variance
    ``s^2`` inflated for the residuals' lag-one autocorrelation.
(c) **Prior** ``G = 1`` with standard deviation ``prior_std`` (default 1):
    the identity where nothing was measured.

Two sets of gains are kept. ``gain`` (used by :meth:`~CommandMap.predict`)
pools (a), (b) and (c). ``linear_gain`` (used by
:meth:`~CommandMap.predict_change`) is the small-signal response: when the
per-sample commanded phase of the trial is given (``update(..., phase=)``),
(b) regresses ``y`` on two impulse responses at once, one driven by the
set-points' deviation from the commanded gait, ``u - theta_cmd(phi)``, one by
the gait itself, ``theta_cmd(phi(t))`` (phase jitter included, so nothing of
``u`` is left out); the first is the response to a small change of the gait,
the second the describing function of the gait. For a linear plant both
equal ``G``; for a rate-limited servo they differ (a perturbation is frozen
while the servo saturates). Without the phase ``linear_gain`` is (b) on the
whole signals; where (b) is absent it falls back on (a). On the rate-limited
servo of ``benchmarks/command_map.py`` (section 4) ``predict_change`` errs by
0.003 rad RMS for a 0.005-rad bump change where the gains from scratch err by
0.029 and the unmapped change by 0.007 (0.012, 0.030 and 0.031 for 0.02-rad
bumps); one gain per harmonic cannot follow a linearization that varies over
the cycle, so about half of the change's effect is missed there (measured on
the noise-free response).

Prediction
----------
:meth:`~CommandMap.predict` maps a commanded gait to its executed gait from
scratch. :meth:`~CommandMap.predict_change` predicts the executed gait of a
*new* commanded gait from the current pair: ``executed_now + L(commanded_new
- commanded_now)``, exact at the current gait whatever the nonlinearity, with
an error of the order of ``|L - L_true| |change|`` plus the plant's curvature.
Both are vectorised over leading axes. The map is linear and commutes with
``d/dpsi``, so :meth:`~CommandMap.predict_change_derivative` applies it to
phase derivatives; :func:`phase_derivative` differentiates grid samples
spectrally when a derivative is not at hand.

An unfitted map, or one whose gains are all within ``identity_tolerance`` of 1
(a trial with recorded set-points on a plant that executes them exactly gives
gains 1 to ~1e-13), is the identity and returns its input bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geogait.errors import InputError, InputTypeError
from geogait.data.fileio import FileFormatError, check_kind, state_array, state_value
from geogait.optimize.frequency_response import (LEAD_TAPS, MAX_INFLATION, MIN_SERIES_PERIODS,  # noqa: F401
                                                 UNIFORM_RTOL, VARIANCE_FLOOR, _grid_samples, _interpolate_gait,
                                                 _positive_float, _positive_int, fir_response, harmonics,
                                                 phase_derivative)
from geogait.phase.gait import DEFAULT_ORDER, extract_gait, phase_grid, phase_offset

__all__ = ["CommandMap", "GaitPair", "observed_pair", "phase_derivative", "harmonics", "fir_response",
           "PRIOR_STD", "DEFAULT_GAIT_NOISE", "DEFAULT_MEAN_NOISE", "IDENTITY_TOLERANCE", "LEAD_TAPS",
           "MIN_SERIES_PERIODS", "DEFAULT_N_PHASES"]

#: Phase samples of the gaits the map works on (the optimizer's grid, :data:`geogait.optimize.optimizer.DEFAULT_N_PHASES`).
DEFAULT_N_PHASES = 128

#: Prior standard deviation of ``G - 1`` (complex): a servo's gain is between 0 and about 1 in
#: magnitude with a lag, so its distance to the identity is of order one.
PRIOR_STD = 1.0
#: Default RMS error (rad) of one complex Fourier coefficient (``rfft / N``, harmonics k >= 1) of
#: the executed gait estimate relative to the commanded half of the pair: measured 0.0004 with the
#: phase-averaged set-points and 0.0007 with the nominal commanded gait (30-cycle trials at the thesis
#: noise, eta = 0.025, alpha = 0.05; ``benchmarks/command_map.py`` section 5); about 3 times that, for
#: shorter trials and estimated phases.
DEFAULT_GAIT_NOISE = 0.002
#: The same for the mean (k = 0): the driver's offsets average to ~0.03 rad over 30 cycles (they
#: decorrelate over 1/alpha = 20 time units), which the nominal commanded gait does not contain.
DEFAULT_MEAN_NOISE = 0.03
#: Gains within this distance of 1 are exactly 1: the rounding of the time-series fit on an exact copy
#: of the set-points is ~1e-13 (measured), and no physical servo is this close to the identity.
IDENTITY_TOLERANCE = 1e-9

_KIND = "CommandMap"
_STATE_VERSION = 1
_SOURCES = ("pair", "series", "small")


# ---------------------------------------------------------------------------------------------
# what a trial gives the map


@dataclass(frozen=True)
class GaitPair:
    """One trial's commanded and executed gaits on the commanded-phase grid ``psi_j = 2 pi j / N``.

    Attributes
    ----------
    commanded : (N, n_u)
        The phase average of the set-points actually sent (driver noise included), or the nominal
        commanded gait when the trial records no set-points.
    executed : (N, n_u)
        The phase average of the executed actuated joints, by the same estimator.
    phase : (T,)
        The commanded phase of every sample (the estimated phase plus ``offset``).
    offset : float
        Commanded minus estimated phase (radians).
    order : int
        Fourier order of both estimates (the ``executed_order`` of :meth:`CommandMap.update`).
    sent : bool
        Whether ``commanded`` and the offset come from recorded set-points.
    """

    commanded: np.ndarray
    executed: np.ndarray
    phase: np.ndarray
    offset: float
    order: int
    sent: bool


def observed_pair(trajectory, phase, commanded_gait, *, n_phases: int = DEFAULT_N_PHASES,
                  order: int = DEFAULT_ORDER) -> GaitPair:
    """The commanded and executed gaits of one trial, on the commanded-phase grid, for :meth:`CommandMap.update`.

    ``phase`` (T,) is the trial's estimated phase (``FittedModels.phase``) and ``commanded_gait`` the
    gait that was commanded (a callable of phase, e.g. ``parametrization.gait(p)``). With recorded
    set-points the offset between estimated and commanded phase aligns the *set-points* with the
    commanded gait (:func:`geogait.phase.gait.phase_offset`), so the servo's lag stays in the executed
    gait instead of being absorbed into the offset (aligning the executed gait, as
    :meth:`GaitEstimate.aligned_to` does, hides the first harmonic's lag); and the set-points'
    phase average (:func:`geogait.phase.gait.extract_gait`, Fourier ``order``) is the commanded half of the
    pair, so the driver's noise, shared by both halves, cancels through the map. Without recorded
    set-points the executed gait is aligned and the nominal gait is the commanded half.

    Parameters
    ----------
    trajectory : Trajectory
        The trial's record (``t``, ``r``, ``actuated_mask``, optionally ``commanded`` set-points).
    phase : array_like, shape (T,)
        The trial's estimated phase (rad), one per sample.
    commanded_gait : callable
        The commanded gait, phases (N,) in rad -> joint angles (N, n_u) in rad.
    n_phases : int, default DEFAULT_N_PHASES (128)
        ``N`` of the commanded-phase grid; at least 4.
    order : int, default DEFAULT_ORDER
        Fourier order of the phase averages (:func:`geogait.phase.gait.extract_gait`).

    Returns
    -------
    GaitPair

    Raises
    ------
    InputTypeError
        If ``commanded_gait`` is not callable or a size is not an integer.
    InputError
        If ``phase`` is not one finite phase per sample, or a size is too small.
    """
    who = "observed_pair"
    if not callable(commanded_gait):
        raise InputTypeError(f"{who}: commanded_gait must be a callable of phase, got {type(commanded_gait).__name__}")
    t = np.asarray(trajectory.t, dtype=float)
    phase = np.asarray(phase, dtype=float)
    if phase.shape != t.shape or not np.all(np.isfinite(phase)):
        raise InputError(f"{who}: phase must be {t.size} finite phases (one per sample), got shape {phase.shape}")
    psi = phase_grid(_positive_int("n_phases", n_phases, who, minimum=4))
    order = _positive_int("order", order, who)
    mask = np.asarray(trajectory.actuated_mask, dtype=bool)
    y = np.asarray(trajectory.r, dtype=float)[:, mask]
    u = getattr(trajectory, "commanded", None)
    if u is not None:
        u = np.asarray(u, dtype=float).reshape(t.size, -1)
        offset = phase_offset(commanded_gait, phase, u)
        commanded = extract_gait(phase + offset, u, t=t, order=order).theta(psi)
    else:
        offset = phase_offset(commanded_gait, phase, y)
        commanded = np.asarray(commanded_gait(psi), dtype=float)
    executed = extract_gait(phase + offset, y, t=t, order=order).theta(psi)
    return GaitPair(commanded=commanded, executed=executed, phase=phase + offset, offset=float(offset),
                    order=order, sent=u is not None)


# ---------------------------------------------------------------------------------------------
# the map


class CommandMap:
    """Per-joint, per-harmonic complex gains from commanded to executed gaits; see the module docstring.

    Parameters
    ----------
    n_joints : int
        Number of actuated joints ``n_u`` (columns of the gaits).
    max_harmonic : int, optional
        Highest harmonic ``K`` with a learned gain; default ``N/2 - 1`` of the first trial's grid.
    pool_joints : bool
        Share one gain per harmonic across the joints (identical servos); default False.
    prior_std : float
        Prior standard deviation of ``G - 1`` (default :data:`PRIOR_STD`).
    gait_noise, mean_noise : float
        RMS error (rad) of one complex coefficient of the executed gait estimate, the noise of
        source (a), at harmonics k >= 1 and at k = 0 (defaults :data:`DEFAULT_GAIT_NOISE`,
        :data:`DEFAULT_MEAN_NOISE`).
    use_series : bool
        Use the time-series estimate (b) when a trial records its set-points (default True).
    forgetting : float
        In (0, 1]: every earlier trial's information is multiplied by it at each update (default 1:
        all trials count alike; less than 1 follows a plant or an operating point that drifts).
    lead : int
        Non-causal taps of the time-series impulse response (default :data:`LEAD_TAPS`).
    identity_tolerance : float
        Gains within this of 1 are taken as exactly 1 (default :data:`IDENTITY_TOLERANCE`).

    Attributes
    ----------
    n_trials : int
        Trials added by :meth:`update`.
    history : list of dict
        Per trial: the grid size, the harmonics each source informed, the time-series fit's median
        error; JSON values.
    """

    def __init__(self, n_joints: int, *, max_harmonic: int | None = None, pool_joints: bool = False,
                 prior_std: float = PRIOR_STD, gait_noise: float = DEFAULT_GAIT_NOISE,
                 mean_noise: float = DEFAULT_MEAN_NOISE, use_series: bool = True,
                 forgetting: float = 1.0, lead: int = LEAD_TAPS,
                 identity_tolerance: float = IDENTITY_TOLERANCE):
        who = "CommandMap"
        self.n_joints = _positive_int("n_joints", n_joints, who)
        self.max_harmonic = _positive_int("max_harmonic", max_harmonic, who, minimum=0, optional=True)
        for name, flag in (("pool_joints", pool_joints), ("use_series", use_series)):
            if not isinstance(flag, (bool, np.bool_)):
                raise InputTypeError(f"{who}: {name} must be True or False, got {flag!r}")
        self.pool_joints, self.use_series = bool(pool_joints), bool(use_series)
        self.prior_std = _positive_float("prior_std", prior_std, who)
        self.gait_noise = _positive_float("gait_noise", gait_noise, who)
        self.mean_noise = _positive_float("mean_noise", mean_noise, who)
        self.forgetting = _positive_float("forgetting", forgetting, who)
        if self.forgetting > 1:
            raise InputError(f"{who}: forgetting must be in (0, 1], got {forgetting!r}")
        self.lead = _positive_int("lead", lead, who, minimum=0)
        self.identity_tolerance = _positive_float("identity_tolerance", identity_tolerance, who, allow_zero=True)
        self.n_trials = 0
        self.history: list[dict] = []
        self._num: dict[str, np.ndarray] | None = None  # per source: sum of G_i / var_i, (K+1, n) complex
        self._den: dict[str, np.ndarray] | None = None  # per source: sum of 1 / var_i, (K+1, n)

    def __repr__(self):
        return (f"CommandMap(n_joints={self.n_joints}, max_harmonic={self.max_harmonic}, "
                f"pool_joints={self.pool_joints}, n_trials={self.n_trials})")

    # -- learning -------------------------------------------------------------------------------

    def _allocate(self, K):
        shape = (K + 1, self.n_joints)
        self._num = {s: np.zeros(shape, dtype=complex) for s in _SOURCES}
        self._den = {s: np.zeros(shape) for s in _SOURCES}

    def update(self, commanded, executed, *, trajectory=None, period: float = 2 * np.pi, phase=None,
               executed_order: int | None = None) -> "CommandMap":
        """Add one trial: its commanded gait and executed gait estimate, and optionally its record.

        Parameters
        ----------
        commanded, executed : (N, n_joints)
            The commanded gait and the estimate of the executed gait (actuated joints) on the same
            commanded-phase grid ``psi_j = 2 pi j / N`` (N even).
        trajectory : Trajectory, optional
            The trial's record; with ``commanded`` set-points (and ``use_series``) it gives the
            time-series estimate (b). Needs at least :data:`MIN_SERIES_PERIODS` periods.
        period : float
            Time units per cycle of the trial (default 2 pi).
        phase : (T,), optional
            The commanded phase of every sample of ``trajectory`` (radians, e.g. the estimated phase plus
            the commanded-minus-estimated offset): the small-signal estimate of ``linear_gain``.
        executed_order : int, optional
            Highest harmonic the executed estimate resolves (its Fourier order); the gait pair informs
            no harmonic above it. Default: every harmonic below N/2.

        Returns ``self``.
        """
        who = "CommandMap.update"
        c = _grid_samples(commanded, "commanded", self.n_joints, who)
        e = _grid_samples(executed, "executed", self.n_joints, who)
        if c.shape != e.shape:
            raise InputError(f"{who}: commanded {c.shape} and executed {e.shape} must be sampled on the same grid")
        period = _positive_float("period", period, who)
        executed_order = _positive_int("executed_order", executed_order, who, minimum=0, optional=True)
        N = c.shape[0]
        K = N // 2 - 1 if self.max_harmonic is None else self.max_harmonic
        series = small = None
        if trajectory is not None:
            series, small = self._series_estimates(trajectory, c, K, period, phase, who)
        elif phase is not None:
            raise InputError(f"{who}: phase is the per-sample phase of a trajectory; give the trajectory too")
        # every check passed and every estimate is made: only now is the map changed
        self.max_harmonic = K
        if self._num is None:
            self._allocate(K)
        if self.forgetting < 1:
            for s in _SOURCES:
                self._num[s] *= self.forgetting
                self._den[s] *= self.forgetting
        # (a) the gait pair, harmonics 0 .. min(K, N/2 - 1, executed_order)
        top = min(K, N // 2 - 1, N if executed_order is None else executed_order)
        C, E = harmonics(c, axis=0)[:top + 1], harmonics(e, axis=0)[:top + 1]
        noise2 = np.full((top + 1, 1), self.gait_noise**2)
        noise2[0] = self.mean_noise**2
        self._num["pair"][:top + 1] += np.conj(C) * E / noise2
        self._den["pair"][:top + 1] += np.abs(C) ** 2 / noise2
        record = {"n_phases": int(N), "period": period, "pair_harmonics": int(top),
                  "series": series is not None, "small_signal": small is not None}
        for name, est in (("series", series), ("small", small)):
            if est is None:
                continue
            G, var = est
            self._num[name] += G / var
            self._den[name] += 1.0 / var
            finite = np.isfinite(var)
            record[f"{name}_median_std"] = float(np.sqrt(np.median(var[finite]))) if finite.any() else None
        self.n_trials += 1
        self.history.append(record)
        return self

    def add_trial(self, trajectory, phase, commanded_gait, *, period: float = 2 * np.pi,
                  n_phases: int = DEFAULT_N_PHASES, order: int = DEFAULT_ORDER) -> GaitPair:
        """:func:`observed_pair` of a trial, then :meth:`update` with it and the record; returns the pair.

        ``phase`` is the trial's estimated phase (``FittedModels.phase``). The pair's ``commanded`` and
        ``executed`` are the ``commanded_now`` and ``executed_now`` of :meth:`predict_change`.

        Parameters
        ----------
        trajectory : Trajectory
            The trial's record.
        phase : array_like, shape (T,)
            Its estimated phase (rad), one per sample.
        commanded_gait : callable
            The commanded gait, phases (N,) in rad -> joint angles (N, n_joints) in rad.
        period : float, default 2 pi
            Time units per cycle of the trial.
        n_phases : int, default DEFAULT_N_PHASES (128)
            ``N`` of the commanded-phase grid (even).
        order : int, default DEFAULT_ORDER
            Fourier order of the phase averages.

        Returns
        -------
        GaitPair

        Raises
        ------
        InputError, InputTypeError
            As :func:`observed_pair` and :meth:`update`.
        """
        pair = observed_pair(trajectory, phase, commanded_gait, n_phases=n_phases, order=order)
        self.update(pair.commanded, pair.executed, trajectory=trajectory, period=period,
                    phase=pair.phase if pair.sent else None, executed_order=pair.order)
        return pair

    def _series_estimates(self, trajectory, c, K, period, phase, who):
        """Estimates (b) on the whole signals and, with ``phase``, on their deviations from the gaits."""
        for attr in ("t", "r"):
            if not hasattr(trajectory, attr):
                raise InputTypeError(f"{who}: trajectory must be a geogait Trajectory (t, r, commanded, "
                                     f"actuated_mask), got {type(trajectory).__name__}")
        u = getattr(trajectory, "commanded", None)
        if u is None or not self.use_series:
            if phase is not None and u is None:
                raise InputError(f"{who}: phase was given but the trajectory records no commanded set-points")
            return None, None
        t = np.asarray(trajectory.t, dtype=float)
        u = np.asarray(u, dtype=float)
        mask = getattr(trajectory, "actuated_mask", None)
        r = np.asarray(trajectory.r, dtype=float)
        y = r if mask is None else r[:, np.asarray(mask, dtype=bool)]
        if u.ndim == 1:
            u = u[:, None]
        if u.shape != (t.size, self.n_joints) or y.shape != u.shape:
            raise InputError(f"{who}: the trajectory has {u.shape[-1]} commanded and {y.shape[-1]} actuated "
                             f"joints over {t.size} samples; this map has {self.n_joints} joints")
        full = fir_response(t, u, y, period=period, n_harmonics=K, lead=self.lead)
        small = None
        if phase is not None:
            phase = np.asarray(phase, dtype=float)
            if phase.shape != t.shape or not np.all(np.isfinite(phase)):
                raise InputError(f"{who}: phase must be {t.size} finite phases (one per sample of the "
                                 f"trajectory), got shape {phase.shape}")
            periodic = _interpolate_gait(c, phase)
            both = fir_response(t, [u - periodic, periodic], y, period=period, n_harmonics=K, lead=self.lead)
            small = None if both is None else both[0]
        return full, small

    # -- the gains ------------------------------------------------------------------------------

    def _combine(self, sources) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and standard deviation of G from the named sources and the prior."""
        w0 = 1.0 / self.prior_std**2
        num = w0 + sum(self._num[s] for s in sources)
        den = w0 + sum(self._den[s] for s in sources)
        if self.pool_joints:
            num = np.repeat(num.sum(axis=1, keepdims=True) - (self.n_joints - 1) * w0, self.n_joints, axis=1)
            den = np.repeat(den.sum(axis=1, keepdims=True) - (self.n_joints - 1) * w0, self.n_joints, axis=1)
        G = num / den
        G[0] = G[0].real
        G[np.abs(G - 1) <= self.identity_tolerance] = 1.0
        return G, 1.0 / np.sqrt(den)

    @property
    def gain(self) -> np.ndarray:
        """Complex (K+1, n_joints): the gains of :meth:`predict`, from every source (ones if unfitted)."""
        if self._num is None:
            return np.ones((1 if self.max_harmonic is None else self.max_harmonic + 1, self.n_joints), complex)
        return self._combine(("pair", "series"))[0]

    @property
    def gain_std(self) -> np.ndarray:
        """(K+1, n_joints): posterior standard deviation of :attr:`gain` (RMS complex error)."""
        if self._num is None:
            return np.full(self.gain.shape, self.prior_std)
        return self._combine(("pair", "series"))[1]

    def _linear_sources(self):
        small = self._den["small"] > 0
        series = self._den["series"] > 0
        return small, series

    @property
    def linear_gain(self) -> np.ndarray:
        """Complex (K+1, n_joints): the small-signal gains of :meth:`predict_change`.

        Per joint and harmonic: the deviation fit (b, with ``phase``) where a trial gave one, else (b)
        on the whole signals, else the gait pairs (a); pooled with the prior.
        """
        if self._num is None:
            return self.gain
        small, series = self._linear_sources()
        G = np.where(small, self._combine(("small",))[0],
                     np.where(series, self._combine(("series",))[0], self._combine(("pair",))[0]))
        if self.pool_joints:  # one rule for all joints: the best source any joint has at that harmonic
            G = np.where(small.any(1, keepdims=True), self._combine(("small",))[0],
                         np.where(series.any(1, keepdims=True), self._combine(("series",))[0],
                                  self._combine(("pair",))[0]))
        return G

    @property
    def is_identity(self) -> bool:
        """Whether both sets of gains are exactly 1 (unfitted, or every gain within the tolerance)."""
        return bool(np.all(self.gain == 1) and np.all(self.linear_gain == 1))

    # -- prediction -----------------------------------------------------------------------------

    def _apply(self, x: np.ndarray, G: np.ndarray) -> np.ndarray:
        N = x.shape[-2]
        top = min(G.shape[0] - 1, N // 2 - 1)
        if np.all(G[:top + 1] == 1):
            return x.copy()
        X = np.fft.rfft(x, axis=-2)
        X[..., :top + 1, :] *= G[:top + 1]
        return np.fft.irfft(X, n=N, axis=-2)

    def apply(self, samples, *, linear: bool = False) -> np.ndarray:
        """The map's linear operator on periodic samples (..., N, n_joints): gains :attr:`gain`
        (``linear=False``) or :attr:`linear_gain` (``linear=True``).

        Parameters
        ----------
        samples : array_like, shape (..., N, n_joints)
            Periodic samples on the uniform grid (N even >= 4).
        linear : bool, default False
            Apply the small-signal gains instead of the from-scratch ones.

        Returns
        -------
        numpy.ndarray, shape (..., N, n_joints)

        Raises
        ------
        InputError, InputTypeError
            If the samples are not such an array of finite values.
        """
        x = _grid_samples(samples, "samples", self.n_joints, "CommandMap.apply", batched=True)
        return self._apply(x, self.linear_gain if linear else self.gain)

    def predict(self, commanded) -> np.ndarray:
        """The executed gait (..., N, n_joints) of commanded gaits (..., N, n_joints), from scratch.

        The identity map returns a copy of its input, bit for bit.

        Parameters
        ----------
        commanded : array_like, shape (..., N, n_joints)
            Commanded gaits (rad) on the uniform commanded-phase grid (N even >= 4).

        Returns
        -------
        numpy.ndarray, shape (..., N, n_joints)
            The predicted executed gaits (rad).

        Raises
        ------
        InputError, InputTypeError
            If ``commanded`` is not such an array of finite values.
        """
        c = _grid_samples(commanded, "commanded", self.n_joints, "CommandMap.predict", batched=True)
        return self._apply(c, self.gain)

    def _change(self, now, executed_now, new, who):
        c0 = _grid_samples(now, "commanded_now", self.n_joints, who, batched=True)
        e0 = _grid_samples(executed_now, "executed_now", self.n_joints, who, batched=True)
        c1 = _grid_samples(new, "commanded_new", self.n_joints, who, batched=True)
        if not (c0.shape[-2] == e0.shape[-2] == c1.shape[-2]):
            raise InputError(f"{who}: commanded_now {c0.shape}, executed_now {e0.shape} and commanded_new "
                             f"{c1.shape} must be sampled on the same phase grid")
        try:
            np.broadcast_shapes(c0.shape, e0.shape, c1.shape)
        except ValueError:
            raise InputError(f"{who}: the shapes {c0.shape}, {e0.shape} and {c1.shape} do not broadcast") from None
        return e0 + self._apply(c1 - c0, self.linear_gain)

    def predict_change(self, commanded_now, executed_now, commanded_new) -> np.ndarray:
        """``executed_now + L(commanded_new - commanded_now)``: the executed gait of a new commanded gait.

        ``commanded_now`` and ``executed_now`` (N, n_joints) are the current commanded gait and its
        executed estimate; ``commanded_new`` (..., N, n_joints) the candidates (leading axes broadcast).
        ``L`` uses :attr:`linear_gain`. Exact at ``commanded_new = commanded_now``.

        Parameters
        ----------
        commanded_now : array_like, shape (N, n_joints)
            The current commanded gait (rad).
        executed_now : array_like, shape (N, n_joints)
            Its executed gait estimate (rad).
        commanded_new : array_like, shape (..., N, n_joints)
            The candidate commanded gaits (rad).

        Returns
        -------
        numpy.ndarray, shape (..., N, n_joints)
            The predicted executed gaits (rad).

        Raises
        ------
        InputError
            If the three are not sampled on the same grid or do not broadcast.
        """
        return self._change(commanded_now, executed_now, commanded_new, "CommandMap.predict_change")

    def predict_change_derivative(self, commanded_now_derivative, executed_now_derivative,
                                  commanded_new_derivative) -> np.ndarray:
        """Phase derivative of :meth:`predict_change`: the same formula on ``d/dpsi`` of the three gaits.

        Exact, because the map commutes with ``d/dpsi``. Pass analytic derivatives where there are
        (``parametrization.phase_derivative``, the gait estimate's derivative), or
        :func:`phase_derivative` of the samples.

        Parameters
        ----------
        commanded_now_derivative : array_like, shape (N, n_joints)
            ``d/dpsi`` of the current commanded gait (rad per rad).
        executed_now_derivative : array_like, shape (N, n_joints)
            ``d/dpsi`` of its executed gait estimate.
        commanded_new_derivative : array_like, shape (..., N, n_joints)
            ``d/dpsi`` of the candidate commanded gaits.

        Returns
        -------
        numpy.ndarray, shape (..., N, n_joints)
            ``d/dpsi`` of the predicted executed gaits.

        Raises
        ------
        InputError
            If the three are not sampled on the same grid or do not broadcast.
        """
        return self._change(commanded_now_derivative, executed_now_derivative, commanded_new_derivative,
                            "CommandMap.predict_change_derivative")

    # -- reporting and state --------------------------------------------------------------------

    def summary(self, harmonics_shown: int | None = 10) -> dict:
        """JSON-ready: per joint and harmonic 0..``harmonics_shown``, gain magnitude, phase lag (rad,
        positive = executed lags), posterior std, and the small-signal gain's magnitude and lag.

        Parameters
        ----------
        harmonics_shown : int or None, default 10
            Highest harmonic listed; None lists every learned one.

        Returns
        -------
        dict
            JSON values; per-joint lists of per-harmonic numbers.
        """
        G, Gl, std = self.gain, self.linear_gain, self.gain_std
        top = G.shape[0] if harmonics_shown is None else min(G.shape[0], harmonics_shown + 1)
        return {
            "n_joints": self.n_joints, "n_trials": self.n_trials, "max_harmonic": self.max_harmonic,
            "is_identity": self.is_identity, "pool_joints": self.pool_joints,
            "magnitude": np.abs(G[:top]).T.tolist(), "phase_lag": (-np.angle(G[:top])).T.tolist(),
            "std": std[:top].T.tolist(), "linear_magnitude": np.abs(Gl[:top]).T.tolist(),
            "linear_phase_lag": (-np.angle(Gl[:top])).T.tolist(),
            "max_deviation_from_identity": float(np.max(np.abs(G - 1))),
        }

    def to_state(self) -> dict:
        """Plain dict of arrays and JSON values (for :func:`geogait.data.fileio.save_state`)."""
        state = {"kind": _KIND, "version": _STATE_VERSION, "n_joints": self.n_joints,
                 "max_harmonic": self.max_harmonic, "pool_joints": self.pool_joints,
                 "prior_std": self.prior_std, "gait_noise": self.gait_noise,
                 "mean_noise": self.mean_noise, "use_series": self.use_series,
                 "forgetting": self.forgetting, "lead": self.lead,
                 "identity_tolerance": self.identity_tolerance, "n_trials": self.n_trials,
                 "history": [dict(h) for h in self.history], "fitted": self._num is not None}
        if self._num is not None:
            for s in _SOURCES:
                state[f"num_{s}"] = self._num[s].copy()
                state[f"den_{s}"] = self._den[s].copy()
        return state

    @classmethod
    def from_state(cls, state) -> "CommandMap":
        """Rebuild a map from :meth:`to_state`'s dict (as :func:`geogait.data.fileio.load_state` returns it).

        Parameters
        ----------
        state : dict
            What :meth:`to_state` wrote.

        Returns
        -------
        CommandMap

        Raises
        ------
        FileFormatError
            If the state is of another kind or version, or holds invalid options or arrays.
        """
        who = "CommandMap.from_state"
        state = check_kind(state, _KIND)
        version = state_value(state, "version", int, what=who)
        if version != _STATE_VERSION:
            raise FileFormatError(f"{who}: state version {version} is not {_STATE_VERSION}")
        v = lambda key, types, **kw: state_value(state, key, types, what=who, **kw)  # noqa: E731
        try:
            out = cls(v("n_joints", int), max_harmonic=v("max_harmonic", (int, type(None))),
                      pool_joints=v("pool_joints", bool), prior_std=v("prior_std", float),
                      gait_noise=v("gait_noise", float), mean_noise=v("mean_noise", float),
                      use_series=v("use_series", bool),
                      forgetting=v("forgetting", float), lead=v("lead", int),
                      identity_tolerance=v("identity_tolerance", float))
        except (InputError, InputTypeError) as exc:
            raise FileFormatError(f"{who}: the state holds invalid options ({exc})") from None
        out.n_trials = v("n_trials", int)
        history = v("history", list)
        out.history = [dict(h) for h in history if isinstance(h, dict)]
        if v("fitted", bool):
            if out.max_harmonic is None:
                raise FileFormatError(f"{who}: a fitted map needs max_harmonic")
            shape = (out.max_harmonic + 1, out.n_joints)
            out._num = {s: state_array(state, f"num_{s}", what=who, kind="c", shape=shape) for s in _SOURCES}
            out._den = {s: state_array(state, f"den_{s}", what=who, shape=shape) for s in _SOURCES}
            if any(np.any(d < 0) for d in out._den.values()):
                raise FileFormatError(f"{who}: negative information in the state")
        return out
