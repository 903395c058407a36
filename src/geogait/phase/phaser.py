"""Phaser: phase estimation for noisy multivariate oscillations.

An implementation of the *Phaser* algorithm of S. Revzen and J. M.
Guckenheimer, "Estimating the phase of synchronized oscillators",
Phys. Rev. E 78:051907 (2008), written from the paper and DESIGN.md §3. It
gives every sample of a rhythmic multivariate time series an estimate of its
*asymptotic phase* (thesis §1.2.2 and §2.3): a number in radians that
advances by 2 pi per cycle, uniformly in time on the limit cycle, and is zero
where the trajectory crosses a chosen Poincaré section.

Steps (each is a private function below; :class:`Phaser` strings them
together; "the paper" is Revzen & Guckenheimer 2008):

1. **z-scoring.** Every channel is centred on its mean and scaled to unit
   standard deviation (pooled over all training trials), so that channels in
   different units weigh alike when they are combined (the paper works with
   z-scored data for the same reason).
2. **Protophases.** For each channel, the argument of the analytic signal
   ``x + i H[x]`` (``H`` = Hilbert transform, computed by FFT exactly as
   :func:`scipy.signal.hilbert` does) of the mean-removed channel, unwrapped:
   the paper's per-channel protophase. A protophase winds once per cycle but
   need not advance uniformly in time. Two additions to the paper, both on
   by default:

   * *Edge-safe transform.* The FFT treats a record as periodic, so the jump
     between its end and its start spoils the first and last cycle (errors
     up to ~1 rad even for a clean sinusoid). Each record is therefore
     extended on both sides by repeating its own first / last cycle (the
     repeat length, within +-30 % of the mean period, that continues the
     record's edge with the least mismatch) for three periods, tapered
     smoothly to zero, and the extension is dropped after the transform
     (:func:`_analytic_signal`); edge errors fall to ~1e-3 rad.
   * *Slow-mean removal* (``highpass``): beyond the mean, a zero-phase
     high-pass gain suppresses frequencies well below the fundamental (slow
     drift, slow off-cycle excursions such as the Ornstein–Uhlenbeck offsets
     of the shape driver of eq. 2.18) without shifting the oscillation's
     phase. It makes such records 2–3x more accurate. Its strength is set
     per channel (``adaptive_highpass``) by how much the channel's slow band
     exceeds the broadband power just above it: a noise-driven oscillator
     has slow-band power of its own (the tail of its line, part of the
     analytic signal whose angle is the phase), which must be kept.
   * *Harmonic channels* (only with ``expected_period``): a channel that
     winds two or more times per expected cycle is low-passed to its
     fundamental, so that it winds once per cycle like the others.

   The mean period that scales these filters comes from a first pass of
   plain protophases (the median of the channels' cycle counts) or from
   ``expected_period``. After the fit, the cycles of each channel's plain
   protophase are compared with the phase's (:func:`fundamental_check`):
   a phase that runs at twice (or half) the rate of some channels warns
   with :class:`PhaseHarmonicWarning`, and :meth:`Phaser.fit_fundamental`
   refits it once per full cycle.

3. **Fourier correction** (the paper's Fourier-series correction of each
   protophase, here in the density form of Kralemann et al., "Phase dynamics
   of coupled oscillators reconstructed from data", Phys. Rev. E 77, 066205
   (2008)). A protophase ``theta`` is mapped to a phase ``phi`` that advances
   uniformly in time by asking that ``phi`` be uniformly distributed over the
   (uniformly timed) samples. If the samples of ``theta (mod 2 pi)`` have
   density ``sigma(theta)`` then ``d phi / d theta = 2 pi sigma(theta)``, and
   with the sample averages ``C_k = <cos k theta>``, ``S_k = <sin k theta>``
   (the Fourier coefficients of the density), truncated at ``order``,

       phi = theta + sum_{k=1..order} (2 / k) (C_k sin k theta - S_k cos k theta).

   This is equivalent to "fit d theta / dt as a Fourier series of theta,
   invert and integrate" (the time spent per unit protophase, ``1 /
   theta_dot``, is proportional to the density) but needs no differentiation
   of a noisy protophase. The averages run over whole protophase cycles of
   each trial (from its first sample up to its last completed cycle), so a
   partial last cycle does not bias the density.
4. **Poincaré section.** The section channel (z-scored and low-pass
   filtered with a zero-phase Butterworth filter) crosses ``section_level``
   in ``section_direction`` at the section events, located to a fraction of
   a sample by linear interpolation. Each channel's corrected phase is
   shifted so that its circular mean at the events is zero, which aligns the
   channels' arbitrary offsets.
5. **Combination.** The corrected, aligned phasors ``(cos phi_c, sin phi_c)``
   of all channels form a ``2n``-column matrix; its centred rows are
   projected on the leading principal plane (the two leading eigenvectors of
   the sample covariance: a PCA) and the angle in that plane is the combined
   protophase, as in the paper. With ``weighted=True`` (default) each
   channel's two columns are first scaled by the inverse square root of its
   estimated phase-noise variance (:func:`_channel_weights`), a diagonal
   form of the paper's use of the noise covariance to combine oscillators:
   a channel drowned in measurement noise then barely moves the estimate.
6. **Final correction and zero.** The combined protophase is corrected once
   more as in step 3 and shifted so that its circular mean at the section
   events is zero.

The phase of new data (:meth:`Phaser.phase`) reuses everything fitted:
z-scoring, per-channel corrections and offsets, principal plane, final
correction and zero. Only the Hilbert transform is computed afresh for each
new record.

Assumptions: within a trial, samples are uniformly spaced in time (the
phase rate is per sample), trials of one fit come from the same oscillator
sampled at the same rate, and every channel is phase-locked to the rhythm
(winds once per cycle around its mean).

Units. Data are (T, n) arrays or :class:`~geogait.data.trajectory.Trajectory`
objects. ``expected_period`` is in **seconds** whenever the Phaser knows its
sampling interval (its ``dt`` option, or the time axes of the trajectories it
is fitted to), and in samples for bare arrays without ``dt`` (the form the
estimator had before it knew time). ``section_channel`` and every channel
index in messages and in :class:`FundamentalReport` are indices of the
user's joints: with ``channels=`` (the joints the Phaser reads, e.g. the
oscillating subset a pipeline keeps, :meth:`Phaser.for_channels`) the
columns of arrays are those joints in that order.

The pieces: :mod:`geogait.phase.protophase` (steps 2-3),
:mod:`geogait.phase.sections` (steps 4-6), :mod:`geogait.phase.spectrum`
(the periodograms), :mod:`geogait.phase.harmonics` (the harmonic checks),
:mod:`geogait.phase.phaser_input` (errors and input checks),
:mod:`geogait.phase.phaser_state` (saving and loading).
"""

from __future__ import annotations

import warnings

import numpy as np

from geogait.errors import refuse_unknown
from geogait.phase.fourier import FourierSeries
from geogait.phase.harmonics import (HARMONIC_RATIO, FundamentalReport, PhaseHarmonicWarning,  # noqa: F401
                                     PhasePeriodWarning, fit_fundamental, fix_from_channel_cycles,
                                     fundamental_check, fundamental_report)
from geogait.phase.phaser_input import (MIN_SAMPLES, MIN_SAMPLES_PER_CYCLE, PHASER_MIN_CYCLES,  # noqa: F401
                                        PhaserError, PhaserNotFittedError, check_channels, check_options,
                                        check_trials, expected_samples, section_column)
from geogait.phase.period import mean_period, period_text  # noqa: F401
from geogait.phase.phaser_state import CONFIG, LEGACY_CONFIG, phaser_from_state, phaser_to_state
from geogait.phase.protophase import (FUNDAMENTAL_LOWPASS, FUNDAMENTAL_LOWPASS_POWER, PAD_PERIODS,  # noqa: F401
                                      TWO_PI, _analytic_signal, _apply_corrections, _best_lag, _channel_cycles,
                                      _fit_corrections, _hilbert_highpass, _protophases, _whole_cycle_mask)
from geogait.phase.sections import (_at_events, _channel_weights, _circular_mean, _combine,  # noqa: F401
                                    _phasors, _principal_plane, _section_events, section_crossings)
from geogait.phase.spectrum import (HIGHPASS_FLOOR_POWER, HIGHPASS_REFERENCE_BAND,  # noqa: F401
                                    MIN_FUNDAMENTAL_SHARE, PERIOD_TOLERANCE, _dominant_multiple,
                                    _fundamental_concentration, _peak_frequencies, _peak_period, _periodogram,
                                    _slow_band_floor)

__all__ = ["Phaser", "PhaserError", "PhaserNotFittedError", "PHASER_MIN_CYCLES", "PhasePeriodWarning",
           "PhaseHarmonicWarning", "FundamentalReport", "fundamental_check"]

#: records shorter than this many periods get a warning from Phaser.phase
SHORT_RECORD_PERIODS = 1.5
#: the section events must agree in phase: smallest resultant length allowed
MIN_SECTION_COHERENCE = 0.5


# ---------------------------------------------------------------------------
# the estimator
# ---------------------------------------------------------------------------

class Phaser:
    """The Phaser phase estimator (Revzen & Guckenheimer 2008); see the module docstring.

    Configure, :meth:`fit` to training trials, then evaluate :meth:`phase`
    on the training trials or on new data with the same channels::

        phaser = Phaser(section_channel=0).fit([trial_a, trial_b])
        phi = phaser.phase(trial_c)          # (T,) unwrapped phase, radians

    With a time axis the period is in seconds, and channels are the user's joints::

        phaser = Phaser(expected_period=1.2, section_channel=3).fit(trajectory)
        phaser.period                        # seconds per cycle

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(3000) * 0.01                       # 30 s at 100 Hz, a 1 s cycle
    >>> x = np.column_stack([np.cos(2 * np.pi * t), np.sin(2 * np.pi * t)])
    >>> phaser = Phaser(expected_period=1.0, dt=0.01).fit(x)
    >>> round(phaser.period, 3), round(phaser.samples_per_cycle, 1)
    (1.0, 100.0)

    Parameters
    ----------
    All keyword-only.

    order : int, default 10
        Order of the Fourier-series corrections (steps 3 and 6). Ten harmonics
        undo the protophase distortion of strongly non-sinusoidal channels
        (on a noise-free cycle, the residual of e.g. ``x**3 + y/2`` drops from
        0.05 rad at order 5 to 0.007 rad at order 10), while with the 7+
        cycles of ~100 samples that Phaser expects the 20 density
        coefficients stay well determined; the statistical error of the
        correction grows only slowly with the order.
    section_channel : int or None, default None
        The joint whose crossings of ``section_level`` define the Poincaré
        section (zero phase); it must cross the level once per cycle. An
        index of the user's joints: the column of the data without
        ``channels``, else one of ``channels``. ``None`` = the first channel
        (column 0).
    section_direction : {"up", "down"}, default "up"
        Crossing direction that counts: "up" = the channel rises through the
        level.
    section_level : float or None, default None
        Level of the section in the channel's own units; ``None`` = the
        channel's mean over the training data (its zero crossing after
        centring).
    lowpass : float or None, default 2.0
        Cut-off of the zero-phase (forward-backward 2nd-order Butterworth)
        low-pass filter applied to the section channel before its crossings
        are detected, in multiples of the fundamental frequency (estimated
        from the data). 2.0 passes the fundamental intact and suppresses the
        measurement noise that would make the channel chatter across the
        level; ``None`` disables it. It only moves where zero phase lies,
        never the phase's rate.
    highpass : float or None, default 0.3
        Corner of the zero-phase high-pass gain ``1 / (1 + (f_c / f)^4)``
        applied to every channel before its protophase is taken (step 2), in
        multiples of the fundamental frequency. 0.3 leaves the fundamental
        and its harmonics (gain 0.992 at the fundamental) and the amplitude
        modulation of transients (sidebands within ~0.5 of the fundamental)
        practically untouched while removing drift and slow excursions; on
        the noisy shape driver (eq. 2.18, 9-link serpenoid gait, 30 cycles)
        it lowers the phase error from 0.03–0.06 to ~0.016 rad. ``None`` =
        remove only the mean, as the paper does.
    adaptive_highpass : bool, default True
        Scale the high-pass per channel by how much of the channel's slow
        band is excess over the oscillation's own broadband power
        (:func:`_slow_band_floor`): a channel with slow additive content
        (drift, the driver's offsets) gets the full gain, a noise-driven
        oscillator whose slow band is the tail of its own line (the Hopf
        oscillator with process noise) keeps it. On the 2-channel noisy Hopf
        benchmark (``benchmarks/phaser_hopf.py``) the full gain costs 1-13 %
        of accuracy; the adaptive one costs the shape driver nothing.
        ``False`` = the full gain on every channel.
    weighted : bool, default True
        Weigh each channel by its inverse phase-noise variance in the
        principal component analysis (step 5). ``False`` = plain PCA of the
        phasors, as the paper describes it. In the five-channel test of
        ``tests/test_phase.py`` one channel with strong measurement noise
        (+0.31 rad on its own protophase) costs the plain combination +0.06
        rad and the weighted one +0.001 rad.
    min_cycles : float, default :data:`PHASER_MIN_CYCLES` (7)
        Fewest cycles the training data must hold (summed over trials). The
        corrections estimate ``2 * order`` Fourier coefficients of a density
        on the circle and the section offsets average over cycles; with fewer
        than about 7 cycles these are too noisy to improve reliably on the
        raw protophase (the thesis records 30 cycles per trial).
    expected_period : float or None, default None
        The period of one full cycle (e.g. one stride), when it is known: in
        **seconds** when the Phaser knows its sampling interval (``dt``, or
        :meth:`fit` given :class:`~geogait.data.trajectory.Trajectory`
        objects), in samples for bare arrays without ``dt``; it must span at
        least :data:`~geogait.phase.phaser_input.MIN_SAMPLES_PER_CYCLE` samples.
        ``None`` = estimate it from the data (the median of the
        channels' cycle counts). Channels whose protophase winds at least
        :data:`HARMONIC_RATIO` times per expected period (a knee that flexes
        twice per stride) are low-pass filtered to their fundamental before
        the Hilbert transform (``harmonic_channels``), so that every channel
        winds once per cycle as the paper's combination assumes and the
        phase advances once per full cycle. The period used is refined to
        the channels that run within :data:`PERIOD_TOLERANCE` of it; when
        none do, it is used as given and :class:`PhasePeriodWarning` says so.
    channels : sequence of int or None, default None
        The user's joints the Phaser reads, in the order of the columns of
        the arrays it is given (e.g. the oscillating joints a pipeline
        keeps); a Trajectory's shape columns ``channels`` are taken.
        ``None`` = column ``i`` is joint ``i`` (a Trajectory: all joints).
        Only names the columns; the estimate is the same.
    dt : float or None, default None
        Sampling interval in seconds: ``expected_period`` is then in seconds
        and :attr:`period` is known. Trajectories given to :meth:`fit` or
        :meth:`phase` must be sampled at it. ``None`` = unknown unless the
        data are trajectories.

    Raises
    ------
    PhaserError
        For an option out of its range (its message names the option and the range).

    Attributes (set by :meth:`fit`)
    -------------------------------
    sampling_interval : float or None
        Seconds per sample of the training data (``dt``, or the trajectories'
        median time step), ``None`` for bare arrays without ``dt``.
    period : float or None
        ``samples_per_cycle * sampling_interval``: the mean period in seconds.
    n_channels : int
        Number of channels (columns).
    cycles_seen : float
        Estimated number of cycles in the training data (phase advance / 2 pi,
        summed over trials).
    samples_per_cycle : float
        Estimated mean period, in samples.
    mean, scale : ndarray (n,)
        The z-scoring: ``z = (x - mean) / scale``.
    channel_corrections : list of FourierSeries
        Step 3's periodic corrections, one scalar series per channel.
    channel_offsets : ndarray (n,)
        Step 4's offsets subtracted from the corrected channel phases.
    principal_mean, principal_axes : ndarray (2n,), (2n, 2)
        Step 5's centre of the phasors and their (weighted) principal plane:
        the combined protophase is the angle of
        ``(phasors - principal_mean) @ principal_axes``.
    channel_weights : ndarray (n,)
        Step 5's channel weights (all ones when ``weighted=False``).
    correction : FourierSeries
        Step 6's periodic correction of the combined protophase.
    offset : float
        Step 6's zero-phase offset.
    section_events : int
        Number of section crossings found in the training data.
    highpass_floor : ndarray (n,)
        Per-channel floor of the high-pass gain (0 = the full high-pass,
        1 = none; all zeros without ``adaptive_highpass``).
    harmonic_channels : ndarray (n,) of bool
        Channels low-passed to the fundamental because they run at a
        harmonic of ``expected_period`` (none without it).
    channel_cycles : ndarray (n,)
        Cycles each channel's plain protophase completes on the training data
        (the first pass; :func:`fundamental_check` compares them with the phase's).
    """

    def __init__(self, *, order: int = 10, section_channel: int | None = None,
                 section_direction: str = "up", section_level: float | None = None,
                 lowpass: float | None = 2.0, highpass: float | None = 0.3,
                 weighted: bool = True, min_cycles: float = PHASER_MIN_CYCLES,
                 expected_period: float | None = None, adaptive_highpass: bool = True,
                 channels=None, dt: float | None = None):
        check_options(order, section_channel, section_direction, section_level, lowpass, highpass, weighted,
                      min_cycles, expected_period, adaptive_highpass, dt)
        self.channels = check_channels(channels)
        self.order = int(order)
        self.section_channel = None if section_channel is None else int(section_channel)
        self._section_column = section_column(self.section_channel, self.channels)
        self.section_direction = section_direction
        self.section_level = None if section_level is None else float(section_level)
        self.lowpass = None if lowpass is None else float(lowpass)
        self.highpass = None if highpass is None else float(highpass)
        self.weighted = bool(weighted)
        self.min_cycles = float(min_cycles)
        self.expected_period = None if expected_period is None else float(expected_period)
        self.adaptive_highpass = bool(adaptive_highpass)
        self.dt = None if dt is None else float(dt)
        self._expected_override: float | None = None  # the period in samples, exactly (fit_fundamental)
        self._expected_samples: float | None = None  # expected_period in samples, during fit
        # fitted state
        self.n_channels: int | None = None
        self.cycles_seen: float | None = None
        self.samples_per_cycle: float | None = None
        self.sampling_interval: float | None = None
        self.mean = self.scale = None
        self.channel_corrections = self.channel_offsets = None
        self.principal_mean = self.principal_axes = self.channel_weights = None
        self.correction: FourierSeries | None = None
        self.offset: float | None = None
        self.section_events: int | None = None
        self.highpass_floor = self.harmonic_channels = None
        self.channel_cycles: np.ndarray | None = None

    def __repr__(self):
        extra = "".join(f", {name}={getattr(self, name)!r}" for name in ("channels", "dt")
                        if getattr(self, name) is not None)
        return (f"Phaser(order={self.order}, section_channel={self._section_joint}, "
                f"section_direction={self.section_direction!r}, section_level={self.section_level!r}, "
                f"lowpass={self.lowpass!r}, highpass={self.highpass!r}, weighted={self.weighted!r}, "
                f"min_cycles={self.min_cycles!r}, expected_period={self.expected_period!r}, "
                f"adaptive_highpass={self.adaptive_highpass!r}{extra})")

    @property
    def period(self) -> float | None:
        """Mean period of the training data in seconds (``None`` before :meth:`fit` or without a time axis)."""
        if self.samples_per_cycle is None or self.sampling_interval is None:
            return None
        return float(self.samples_per_cycle * self.sampling_interval)

    def config(self) -> dict:
        """The constructor's keywords of this Phaser, as it was configured.

        Returns
        -------
        dict
            ``Phaser(**phaser.config())`` is an unfitted copy.
        """
        return {name: getattr(self, name) for name in CONFIG}

    def for_channels(self, channels, *, dt: float | None = None) -> "Phaser":
        """An unfitted copy that reads the joints ``channels`` (and, with ``dt``, knows the sampling interval).

        For a pipeline that hands the Phaser a subset of the user's joints
        (:func:`~geogait.data.spectra.oscillating_channels`): the copy's
        ``section_channel`` stays the user's joint index and its messages
        and reports name joints, not positions in the subset; with ``dt``
        its ``expected_period`` is in seconds. The estimate is the one a
        Phaser with ``section_channel`` set to the joint's position in the
        subset (and ``expected_period`` in samples) gives.

        Parameters
        ----------
        channels : sequence of int
            Joint indices, in the order of the columns the copy will be given.
        dt : float, optional
            Seconds per sample of those data (default: this Phaser's ``dt``).

        Returns
        -------
        Phaser

        Raises
        ------
        PhaserError
            When this Phaser reads other ``channels``, has another ``dt``, or its
            section joint is not among ``channels``.
        """
        channels = check_channels(channels)
        if self.channels is not None and self.channels != channels:
            raise PhaserError(f"Phaser.for_channels: this Phaser reads joints {list(self.channels)}, not "
                              f"{list(channels)}")
        if dt is not None and self.dt is not None and abs(float(dt) - self.dt) > 1e-6 * self.dt:
            raise PhaserError(f"Phaser.for_channels: the data are sampled every {float(dt):.6g} s but this "
                              f"Phaser's dt is {self.dt:.6g} s")
        copied = type(self)(**{**self.config(), "channels": channels, "dt": self.dt if dt is None else dt})
        copied._expected_override = self._expected_override
        return copied

    # -- input checking -----------------------------------------------------
    def _check_trials(self, trials, who: str, n_channels: int | None, dt: float | None = None):
        """``(list of float arrays (T_i, n), was_single, sampling interval or None)`` (:func:`check_trials`)."""
        return check_trials(trials, who, n_channels, self.channels, dt)

    def _require_fitted(self, who: str):
        if self.correction is None:
            raise PhaserNotFittedError(f"Phaser.{who}: this Phaser is not fitted yet; call fit(trials) first")

    # -- state protocol (geogait.data.fileio) ----------------------------------------
    _CONFIG = CONFIG
    _LEGACY_CONFIG = LEGACY_CONFIG

    def to_state(self) -> dict:
        """Configuration and (when fitted) everything :meth:`phase` needs, as a state dict.

        Returns
        -------
        dict
            For :func:`geogait.data.fileio.save_state`; :meth:`from_state` rebuilds a
            Phaser whose :meth:`phase` and :meth:`channel_phases` are bit-identical to this one's.
        """
        return phaser_to_state(self)

    @classmethod
    def from_state(cls, state) -> "Phaser":
        """Rebuild a Phaser from :meth:`to_state` (:func:`~geogait.phase.phaser_state.phaser_from_state`).

        Parameters
        ----------
        state : dict
            A state from :meth:`to_state`.

        Returns
        -------
        Phaser

        Raises
        ------
        FileFormatError
            When the state is malformed.
        """
        return phaser_from_state(cls, state)

    # -- fitting ------------------------------------------------------------
    def fit(self, trials) -> "Phaser":
        """Fit the estimator to ``trials`` and return ``self``.

        ``trials`` is one array (T, n) or a list of arrays (T_i, n) whose
        lengths may differ (a 1-D array is one channel), or Trajectory
        objects (their shapes ``r``, the columns ``channels``; their time
        axes give the sampling interval, so ``expected_period`` is in
        seconds). Samples are assumed uniformly spaced in time within each
        trial, at the same rate in all trials. Raises :class:`PhaserError` for non-finite data, mismatched
        channels, too few samples or cycles, channels that do not oscillate
        and a section that is never crossed (or crossed at inconsistent
        phases). Warns with :class:`PhaseHarmonicWarning` when the fitted
        phase runs at twice (or half) the rate some channels wind at
        (:func:`fundamental_check` on the training data), and with
        :class:`PhasePeriodWarning` when no channel runs at
        ``expected_period``.

        Parameters
        ----------
        trials : array (T, n), Trajectory, or list of them
            The training data.

        Returns
        -------
        Phaser
            ``self``, fitted.

        Raises
        ------
        PhaserError
            For bad data or a failed fit (the message says what to change).
        """
        xs, _, dt = self._check_trials(trials, "fit", None, self.dt)
        n = xs[0].shape[1]
        if self._section_column >= n:
            raise PhaserError(
                f"Phaser.fit: section_channel={self.section_channel} is out of range for data with "
                f"{n} channels; choose a column index between 0 and {n - 1}")
        self._expected_samples = (None if self.expected_period is None else self._expected_override
                                  if self._expected_override is not None else
                                  expected_samples(self.expected_period, dt, "Phaser.fit"))
        mean, scale = self._zscoring(xs)                                      # step 1
        zs = [(x - mean) / scale for x in xs]
        cycles = _channel_cycles(zs)
        period, harmonic = mean_period(zs, cycles, self._expected_samples, self.min_cycles, dt=dt,
                                       joints=self.channels)
        floor = (_slow_band_floor(zs, period, self.highpass) if self.adaptive_highpass and self.highpass
                 else np.zeros(n))
        analytic = [_analytic_signal(z, period, self.highpass, floor, harmonic) for z in zs]
        thetas = [np.unwrap(np.angle(a), axis=0) for a in analytic]           # step 2
        channel_corrections = _fit_corrections(thetas, self.order)            # step 3
        phis = [_apply_corrections(th, channel_corrections) for th in thetas]
        events = section_crossings(zs, analytic, harmonic, mean, scale, period, column=self._section_column,
                                   level=self.section_level, direction=self.section_direction,
                                   lowpass=self.lowpass, joint=self._section_joint)  # step 4
        at = np.concatenate([_at_events(p, e) for p, e in zip(phis, events)], axis=0)
        channel_offsets, _ = _circular_mean(at, axis=0)
        phis = [p - channel_offsets for p in phis]
        weights = _channel_weights(np.concatenate(phis, axis=0)) if self.weighted else np.ones(n)
        if harmonic.any():  # a harmonic channel with no fundamental left after its low-pass is only noise
            silent = harmonic & (_fundamental_concentration(zs, period) < MIN_FUNDAMENTAL_SHARE)
            if not silent.all():
                weights = np.where(silent, 0.0, weights)
        pmean, axes, psis = _principal_plane([_phasors(p) for p in phis], weights)  # step 5
        correction = _fit_corrections([ps[:, None] for ps in psis], self.order)[0]   # step 6
        final = [_apply_corrections(ps[:, None], [correction])[:, 0] for ps in psis]
        at = np.concatenate([_at_events(f, e) for f, e in zip(final, events)])
        offset, coherence = _circular_mean(at)
        if coherence < MIN_SECTION_COHERENCE:
            raise PhaserError(
                f"Phaser.fit: the section channel {self._section_joint} crosses the section at "
                f"inconsistent phases (resultant length {coherence:.2f} of the phases at its "
                f"{at.size} crossings); it must cross the level once per cycle: choose another "
                "section_channel or section_level")

        self.n_channels = n
        self.samples_per_cycle = float(period)
        self.sampling_interval = dt
        self.mean, self.scale = mean, scale
        self.highpass_floor, self.harmonic_channels = floor, harmonic
        self.channel_cycles = cycles.sum(axis=0)
        self.channel_corrections = channel_corrections
        self.channel_offsets = channel_offsets
        self.principal_mean, self.principal_axes = pmean, axes
        self.channel_weights = weights
        self.correction = correction
        self.offset = float(offset)
        self.section_events = int(at.size)
        self.cycles_seen = float(sum(f[-1] - f[0] for f in final) / TWO_PI)
        report = self._report(self.channel_cycles, self.cycles_seen, zs)
        if not report.ok:
            warnings.warn(f"Phaser.fit: {report.message}", PhaseHarmonicWarning, stacklevel=2)
        return self

    @property
    def _section_joint(self) -> int:
        """The section channel as the user names it (a joint index)."""
        return self._joint(self._section_column)

    def _joint(self, column: int) -> int:
        """The user's joint index of a column of the data."""
        return int(column) if self.channels is None else self.channels[int(column)]

    def _report(self, channel_cycles, phase_cycles, zs) -> FundamentalReport:
        """:func:`~geogait.phase.harmonics.fundamental_report` of this fitted Phaser on the z-scored ``zs``."""
        return fundamental_report(channel_cycles, phase_cycles, sum(z.shape[0] - 1 for z in zs), zs,
                                  expected_harmonics=self.harmonic_channels, section=self._section_column,
                                  channels=self.channels, dt=self.sampling_interval, configured_dt=self.dt)

    def _zscoring(self, xs):
        """Step 1: pooled mean and standard deviation (n,) of every channel."""
        pooled = np.concatenate(xs, axis=0)
        mean = pooled.mean(axis=0)
        scale = pooled.std(axis=0)
        flat = ~(scale > 1e-10 * np.maximum(np.abs(mean), np.finfo(float).tiny))
        if flat.any():
            c = int(np.flatnonzero(flat)[0])
            raise PhaserError(
                f"Phaser.fit: channel {self._joint(c)} does not oscillate (zero or near-zero variance: "
                f"std {scale[c]:.3g} about mean {mean[c]:.6g}); drop that channel")
        return mean, scale

    # -- evaluation ---------------------------------------------------------
    def channel_phases(self, data, *, corrected: bool = True):
        """Per-channel phases (T, n) of ``data`` (or a list of them).

        ``corrected=True``: the Fourier-corrected, section-aligned channel
        phases of steps 3–4; ``corrected=False``: the raw Hilbert protophases
        of step 2 (same z-scoring and edge handling). Useful for diagnosing a
        channel; :meth:`phase` combines them.

        Parameters
        ----------
        data : array (T, n), Trajectory, or list of them
            Data with the fitted channels.
        corrected : bool, default True
            Corrected and aligned phases, or raw protophases.

        Returns
        -------
        ndarray (T, n) or list of them
            Radians, unwrapped; a list for a list.

        Raises
        ------
        PhaserError
            Before :meth:`fit`, or for data that do not fit it.
        """
        self._require_fitted("channel_phases")
        xs, single, _ = self._check_trials(data, "channel_phases", self.n_channels, self.sampling_interval)
        out = []
        for x in xs:
            theta = _protophases((x - self.mean) / self.scale, self.samples_per_cycle, self.highpass,
                                 self.highpass_floor, self.harmonic_channels)
            if corrected:
                theta = _apply_corrections(theta, self.channel_corrections) - self.channel_offsets
            out.append(theta)
        return out[0] if single else out

    def phase(self, data):
        """Unwrapped phase (radians) of ``data``: (T, n) -> (T,), or a list -> list.

        Works on the training data or on new data with the same channels
        (uniformly sampled at the training rate): arrays of the columns the
        Phaser reads, or Trajectory objects (sampled at the training rate). It uses the fitted
        z-scoring, corrections, principal plane and zero; only the Hilbert
        transform is computed per trial. The phase increases by 2 pi per
        cycle and is 0 (mod 2 pi), on average, at the section crossings.
        Records shorter than about 1.5 periods cannot be phased accurately by
        a Hilbert transform; they raise a ``UserWarning``.

        Parameters
        ----------
        data : array (T, n), Trajectory, or list of them
            Data with the fitted channels.

        Returns
        -------
        ndarray (T,) or list of them
            The phase in radians, unwrapped; a list for a list.

        Raises
        ------
        PhaserError
            Before :meth:`fit`, or for data that do not fit it.
        """
        self._require_fitted("phase")
        xs, single, _ = self._check_trials(data, "phase", self.n_channels, self.sampling_interval)
        for i, x in enumerate(xs):
            if x.shape[0] < SHORT_RECORD_PERIODS * self.samples_per_cycle:
                warnings.warn(
                    f"Phaser.phase: trial {i} has {x.shape[0]} samples, less than "
                    f"{SHORT_RECORD_PERIODS:g} periods of {self.samples_per_cycle:.0f} samples; the "
                    "Hilbert transform of so short a record is inaccurate (errors of 0.2-1 rad); "
                    "phase a longer record that contains it and cut the result", stacklevel=2)
        out = []
        for phi in self.channel_phases(xs):
            psi = _combine(_phasors(phi), self.principal_mean, self.principal_axes)
            out.append(_apply_corrections(psi[:, None], [self.correction])[:, 0] - self.offset)
        return out[0] if single else out

    def fit_phase(self, trials):
        """:meth:`fit` on ``trials``, then their :meth:`phase`.

        Parameters
        ----------
        trials : array (T, n), Trajectory, or list of them
            The training data.

        Returns
        -------
        ndarray (T,) or list of them
            Their phase in radians.
        """
        return self.fit(trials).phase(trials)

    @classmethod
    def fit_fundamental(cls, trials, **options) -> "Phaser":
        """A Phaser fitted to ``trials`` whose phase advances once per full cycle (stride), not per step.

        Fits ``Phaser(**options)``; when :func:`fundamental_check` finds
        channels that wind at half (or twice) the phase's rate, refits with
        the report's :attr:`FundamentalReport.fix_options`: ``expected_period``
        set to the longest period the channels support (those at a harmonic
        of it are then low-passed to the fundamental) and the section on a
        channel at that period. When the first fit fails because a channel
        winds about half as often as the others (the stride-rate hips among
        step-rate knees), the fundamental is taken from the slowest channels'
        own cycle counts instead. With ``expected_period`` in ``options`` it
        is a plain :meth:`fit`. A refit that still disagrees warns with
        :class:`PhaseHarmonicWarning`.

        Parameters
        ----------
        trials : array (T, n), Trajectory, or list of them
            The training data.
        **options
            :class:`Phaser` options (``section_channel``, ``channels``, ``dt``, ...).

        Returns
        -------
        Phaser
            Fitted.

        Raises
        ------
        UnknownOptionError
            For a name that is not a :class:`Phaser` option.
        PhaserError
            When neither the fit nor the fix works.
        """
        refuse_unknown("Phaser.fit_fundamental", options, CONFIG)
        return fit_fundamental(cls, trials, options)
