"""Which harmonic is the fundamental? The harmonic checks of the Phaser.

The paper's estimator (Revzen & Guckenheimer 2008; thesis §2.3) assumes
every channel winds once per cycle. On legged gaits a knee flexes twice per
stride; when such channels dominate, the phase runs once per step instead of
once per stride. :func:`fundamental_report` compares each channel's spectral
peak (:mod:`geogait.phase.spectrum`) with the others' and with the phase's
own rate and says, in :class:`FundamentalReport`, what is wrong and which
Phaser options fix it; :func:`fix_from_channel_cycles` finds the fundamental
from the channels' own cycle counts when a first fit failed.
:func:`fundamental_check` (re-exported by :mod:`geogait.phase.phaser`) is the
public entry point; :func:`fit_fundamental` implements
:meth:`geogait.phase.phaser.Phaser.fit_fundamental`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from geogait.phase.phaser_input import PhaserError
from geogait.phase.protophase import TWO_PI, _channel_cycles
from geogait.phase.spectrum import PERIOD_TOLERANCE, _dominant_multiple, _fundamental_concentration, \
    _peak_frequencies, _peak_period

__all__ = ["PhasePeriodWarning", "PhaseHarmonicWarning", "FundamentalReport", "HARMONIC_RATIO",
           "fundamental_report", "fix_from_channel_cycles", "fundamental_check", "fit_fundamental"]

#: a channel whose protophase completes at least this factor more (or fewer) cycles than the phase
#: runs at a different harmonic (:func:`fundamental_report`): between 1:1 and 2:1 (2^0.68), far
#: above the few per cent by which noise-driven phase slips change a count
HARMONIC_RATIO = 1.6


class PhasePeriodWarning(UserWarning):
    """The period Phaser used disagrees with ``expected_period`` or with some channels' own rate."""


class PhaseHarmonicWarning(PhasePeriodWarning):
    """The phase runs at a harmonic (or subharmonic) of what some channels show (:func:`fundamental_check`).

    The case it is for: on human walking, knee angles flex twice per stride;
    when they dominate the combination the phase advances once per *step*
    (twice per stride) while the hip angles wind once per stride.
    """


@dataclass(frozen=True)
class FundamentalReport:
    """Outcome of :func:`fundamental_check`: does the phase run at the fundamental of every channel?

    The paper's estimator assumes every channel winds once per cycle (1:1
    synchronised oscillators). A channel dominated by its second harmonic
    (a knee angle that flexes twice per stride) winds twice per cycle, and
    if such channels dominate the principal plane of step 5 the phase runs
    twice per cycle (or, mixed with channels at the fundamental, at some
    rate in between). The check compares each channel's own rate (the peak
    of its spectrum, :func:`_peak_frequencies`) with the other channels' and
    with the phase's.

    Attributes
    ----------
    phase_cycles : float
        Cycles the phase completes on the data (advance / 2 pi, summed over trials).
    phase_period : float
        Samples per cycle of the phase.
    channel_periods : ndarray (n,)
        Period (samples) of each channel's spectral peak, one per column of the data.
    channel_cycles : ndarray (n,)
        Cycles each channel's plain protophase completes (for information;
        noisy channels slip extra turns, so the decision uses the spectra).
    ratios : ndarray (n,)
        ``phase_period / channel_periods``: channel cycles per phase cycle.
    fundamental_channels : tuple of int
        Channels at the lowest rate any channel shows (within :data:`PERIOD_TOLERANCE`).
        Here and below, channels are named by their index among the user's
        joints: the Phaser's ``channels[i]`` when it has ``channels``, else
        the column index ``i`` of the data.
    harmonic_channels : tuple of int
        Channels at :data:`HARMONIC_RATIO` times that rate or more, apart from
        those the Phaser already low-passes because ``expected_period``
        declared them harmonics (``expected_harmonics``).
    expected_harmonics : tuple of int
        Channels the Phaser treats as harmonics of its ``expected_period``.
    slow_channels, fast_channels : tuple of int
        Channels with ``ratios <= 1 / HARMONIC_RATIO`` (the phase runs at a
        harmonic of theirs: once per step instead of once per stride) and
        with ``ratios >= HARMONIC_RATIO`` (not counting the expected harmonics).
    candidate_periods : tuple of float
        The phase's period and the channel groups' periods, shortest first.
    suggested_period : float
        The fundamental period in samples: that of the fundamental channels,
        which a phase advancing once per full cycle (stride) must have.
    suggested_section : int
        A section channel at the fundamental (a joint index, as above): the
        Phaser's own section channel when it is one, else the fundamental
        channel with the largest share of its power there.
    message : str
        What is wrong and how to fix it (empty when :attr:`ok`); periods are
        in seconds when the Phaser knows its sampling interval, else in samples.
    sampling_interval : float or None
        Seconds per sample of the data (the Phaser's ``dt`` or the time axis
        of the trajectories it was fitted to), ``None`` when unknown.
    """

    phase_cycles: float
    phase_period: float
    channel_periods: np.ndarray
    channel_cycles: np.ndarray
    ratios: np.ndarray
    fundamental_channels: tuple
    harmonic_channels: tuple
    expected_harmonics: tuple
    slow_channels: tuple
    fast_channels: tuple
    candidate_periods: tuple
    suggested_period: float
    suggested_section: int
    message: str
    sampling_interval: float | None = None

    @property
    def ok(self) -> bool:
        """All channels (but the expected harmonics) run at one rate, and the phase runs at it."""
        return not self.message

    @property
    def suggested_period_seconds(self) -> float | None:
        """:attr:`suggested_period` in seconds (``None`` when the sampling interval is unknown)."""
        return None if self.sampling_interval is None else float(self.suggested_period * self.sampling_interval)

    @property
    def fix_options(self) -> dict:
        """Phaser options that make the phase run once per ``suggested_period``.

        ``{"expected_period": ..., "section_channel": ...}``: with them the
        channels at a harmonic are low-passed to the fundamental and the
        section sits on a channel that crosses it once per cycle. The period
        is in the unit the Phaser reads ``expected_period`` in: seconds
        when it knows its sampling interval (:attr:`suggested_period_seconds`),
        else samples; the section channel is a joint index. So
        ``Phaser(**options, **report.fix_options).fit(trials)`` works with the
        options and trials of the fit that made the report.
        """
        period = self.suggested_period if self.sampling_interval is None else self.suggested_period_seconds
        return {"expected_period": float(period), "section_channel": int(self.suggested_section)}


def _units(dt: float | None):
    """How the messages write a period given in samples: ``(format, unit, phrase for "a cycle of p")``."""
    if dt is None:
        return (lambda p: f"{p:.1f}"), "samples", (lambda p: f"{p:.1f}-sample cycle")
    return (lambda p: f"{p * dt:.4g}"), "s", (lambda p: f"cycle of {p * dt:.4g} s")


def _fix_text(suggested: float, section: int, dt: float | None, configured_dt: float | None) -> str:
    """The Phaser call that phases once per ``suggested`` samples, in the units its reader uses."""
    if dt is None:
        return f"Phaser(expected_period={suggested:.1f}, section_channel={section})"
    with_dt = "" if configured_dt is None else f", dt={configured_dt:.6g}"
    return f"Phaser(expected_period={suggested * dt:.4g}{with_dt}, section_channel={section})"


def _message(phase_cycles, phase_period, suggested, candidates, slow, fund_list, harm_list, multiple, periods,
             harmonic, fix, dt) -> str:
    """What :class:`FundamentalReport` says is wrong (empty when nothing is), periods in seconds when ``dt``."""
    fmt, unit, cycle_of = _units(dt)
    phase_at_fundamental = abs(np.log(phase_period / suggested)) <= np.log(PERIOD_TOLERANCE)
    listed = ", ".join(fmt(p) for p in candidates)
    if phase_at_fundamental and not harmonic.any():
        return ""
    if not phase_at_fundamental and phase_period < suggested:
        what = ("runs at a harmonic of the true cycle (once per step instead of once per stride)"
                if slow.any() else "mixes channels at different harmonics (it is bent between them)")
        return (
            f"the phase completes {phase_cycles:.1f} cycles ({fmt(phase_period)} {unit} each) but channels "
            f"{list(fund_list)} run at a period of {fmt(suggested)} {unit} (their spectral peak; "
            f"{phase_period / suggested:.2f} of their cycles per phase cycle): the phase probably {what}; "
            f"candidate periods {listed} {unit}. To phase once per {cycle_of(suggested)} use "
            f"Phaser.fit_fundamental(trials) or {fix}")
    if not harmonic.any():  # the phase runs slower than every channel: at a subharmonic
        return (
            f"the phase completes {phase_cycles:.1f} cycles ({fmt(phase_period)} {unit} each) but every channel "
            f"runs at a period of about {fmt(suggested)} {unit}: the phase probably runs at a subharmonic "
            f"(it skips cycles); candidate periods {listed} {unit}. To phase once per {cycle_of(suggested)} "
            f"use {fix}")
    return (
        f"channels {list(harm_list)} run at {float(np.median(multiple[harmonic])):.1f}x the rate of channels "
        f"{list(fund_list)} (periods {fmt(float(np.median(periods[harmonic])))} and {fmt(suggested)} {unit}) "
        f"and the phase has {fmt(phase_period)} {unit} per cycle; candidate periods {listed} {unit}. If "
        f"the {cycle_of(suggested)} is the true one (e.g. knees that flex twice per stride), say so "
        f"with {fix} (or Phaser.fit_fundamental(trials)), which low-passes those channels to the "
        "fundamental")


def fundamental_report(channel_cycles: np.ndarray, phase_cycles: float, samples: float, zs: list[np.ndarray], *,
                       expected_harmonics: np.ndarray | None, section: int, channels=None, dt: float | None = None,
                       configured_dt: float | None = None) -> FundamentalReport:
    """The :class:`FundamentalReport` of a fitted Phaser (see :func:`geogait.phase.phaser.fundamental_check`).

    Parameters
    ----------
    channel_cycles : array_like (n,)
        Cycles each channel's plain protophase completes (:func:`~geogait.phase.protophase._channel_cycles`).
    phase_cycles : float
        Cycles the phase completes on the data.
    samples : float
        Samples the cycles span (sum over trials of ``T_i - 1``).
    zs : list of ndarray (T_i, n)
        The z-scored trials.
    expected_harmonics : ndarray (n,) of bool or None
        Channels the Phaser low-passes as harmonics of its ``expected_period``.
    section : int
        The Phaser's section column (an index into the ``n`` columns).
    channels : sequence of int, optional
        The user's joint indices of the ``n`` columns (default: the columns themselves).
    dt : float, optional
        Seconds per sample: the message then gives periods in seconds.
    configured_dt : float, optional
        The Phaser's own ``dt`` option, repeated in the suggested call.

    Returns
    -------
    FundamentalReport
    """
    tiny = np.finfo(float).tiny
    channel_cycles = np.asarray(channel_cycles, dtype=float)
    phase_cycles = float(phase_cycles)
    phase_period = samples / max(phase_cycles, tiny)
    span = 3.0 * PERIOD_TOLERANCE  # search from a third to three times the phase's rate
    peaks = _peak_frequencies(zs, 1.0 / (phase_period * span), span / phase_period)
    peaks = np.where(peaks > 0, peaks, 1.0 / phase_period)
    periods = 1.0 / peaks
    ratios = phase_period / periods
    n = peaks.size
    expected = (expected_harmonics if expected_harmonics is not None else np.zeros(n, bool)).copy()
    considered = ~expected if (~expected).any() else np.ones(n, bool)
    f_fund = peaks[considered].min()
    multiple = peaks / f_fund
    fundamental = considered & (multiple < PERIOD_TOLERANCE)
    harmonic = considered & (multiple >= HARMONIC_RATIO)
    suggested = _peak_period(zs, 1.0 / f_fund, fundamental)
    slow = considered & (ratios <= 1.0 / HARMONIC_RATIO)
    fast = considered & (ratios >= HARMONIC_RATIO)
    groups = [suggested] + ([float(np.median(periods[harmonic]))] if harmonic.any() else []) + [phase_period]
    candidates = []
    for p in groups:  # one entry per group: periods within 5 % are the same candidate (the first named)
        if all(abs(np.log(p / q)) > np.log(1.05) for q in candidates):
            candidates.append(float(p))
    candidates = tuple(sorted(candidates))
    if not fundamental[section]:
        score = np.where(fundamental, _fundamental_concentration(zs, suggested), -np.inf)
        section = int(np.argmax(score))
    joint = np.arange(n) if channels is None else np.asarray(channels, dtype=int)
    as_tuple = lambda mask: tuple(joint[mask].tolist())  # noqa: E731
    fix = _fix_text(suggested, int(joint[section]), dt, configured_dt)
    fund_list, harm_list = as_tuple(fundamental), as_tuple(harmonic)
    message = _message(phase_cycles, phase_period, suggested, candidates, slow, fund_list, harm_list, multiple,
                       periods, harmonic, fix, dt)
    return FundamentalReport(phase_cycles, phase_period, periods, channel_cycles, ratios, fund_list, harm_list,
                             as_tuple(expected), as_tuple(slow), as_tuple(fast), candidates, float(suggested),
                             int(joint[section]), message, None if dt is None else float(dt))


def fix_from_channel_cycles(zs: list[np.ndarray], section: int) -> tuple[float, int] | None:
    """The fundamental from the channels' own cycle counts, or ``None`` when no harmonic pattern shows.

    The slowest channels (within :data:`PERIOD_TOLERANCE` of the smallest
    count) are taken to run at the fundamental when every other channel
    completes about an integer multiple (2, 3, ...; within 20 %) of their
    cycles and at least one completes :data:`HARMONIC_RATIO` times as many.

    Parameters
    ----------
    zs : list of ndarray (T_i, n)
        The z-scored trials.
    section : int
        The Phaser's section column (an index into the ``n`` columns).

    Returns
    -------
    tuple or None
        ``(period in samples, section column at that period)``.
    """
    total = _channel_cycles(zs).sum(axis=0)
    base = total.min()
    if not base > 0:
        return None
    fundamental = total <= base * PERIOD_TOLERANCE
    multiple = total[~fundamental] / np.median(total[fundamental])
    if not multiple.size or multiple.max() < HARMONIC_RATIO or np.any(
            np.abs(multiple / np.maximum(np.round(multiple), 1) - 1) > 0.2):
        return None
    period = sum(z.shape[0] - 1 for z in zs) / float(np.median(total[fundamental]))
    at_multiple = ~fundamental & (total >= HARMONIC_RATIO * np.median(total[fundamental]))
    if np.any(_dominant_multiple(zs, period)[at_multiple] <= 1):
        return None  # extra turns without power at a harmonic: noise, not a harmonic pattern
    if not fundamental[section]:
        score = np.where(fundamental, _fundamental_concentration(zs, period), -np.inf)
        section = int(np.argmax(score))
    return period, section


def fit_fundamental(cls, trials, options: dict):
    """:meth:`Phaser.fit_fundamental <geogait.phase.phaser.Phaser.fit_fundamental>`: a fit that phases once per stride.

    Parameters
    ----------
    cls : type
        :class:`~geogait.phase.phaser.Phaser`.
    trials : array (T, n), Trajectory, or list of them
        The training data.
    options : dict
        Phaser options.

    Returns
    -------
    Phaser
        Fitted.

    Raises
    ------
    PhaserError
        When neither the fit nor the fix works.
    """
    if options.get("expected_period") is not None:
        return cls(**options).fit(trials)
    first = cls(**options)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PhasePeriodWarning)
            first.fit(trials)
    except PhaserError as exc:
        fix = _fix_from_channel_cycles(first, trials)
        if fix is None:
            raise
        try:
            return _refit(cls, trials, options, *fix)
        except PhaserError:
            raise exc from None
    report = fundamental_check(trials, first)
    if report.ok:
        return first
    return _refit(cls, trials, options, report.suggested_period, report.suggested_section, first.sampling_interval)


def _refit(cls, trials, options: dict, samples: float, joint: int, dt: float | None):
    """``Phaser(**options)`` with the period ``samples`` (exactly) and the section on ``joint``, fitted."""
    refit = cls(**{**options, "expected_period": samples if dt is None else samples * dt,
                   "section_channel": joint})
    refit._expected_override = float(samples)  # seconds -> samples need not round-trip to the last bit
    return refit.fit(trials)


def _fix_from_channel_cycles(phaser, trials) -> tuple | None:
    """``(period in samples, section joint, dt)`` from the channels' cycle counts, or ``None``.

    :func:`~geogait.phase.harmonics.fix_from_channel_cycles` on the
    z-scored ``trials``; ``None`` when no harmonic pattern shows.
    """
    xs, _, dt = phaser._check_trials(trials, "fit_fundamental", None, phaser.dt)
    if phaser._section_column >= xs[0].shape[1]:
        return None
    pooled = np.concatenate(xs, axis=0)
    scale = pooled.std(axis=0)
    if not np.all(scale > 0):
        return None
    zs = [(x - pooled.mean(axis=0)) / scale for x in xs]
    fix = fix_from_channel_cycles(zs, phaser._section_column)
    if fix is None:
        return None
    period, column = fix
    return period, (column if phaser.channels is None else phaser.channels[column]), dt


def fundamental_check(trials, phaser, *, warn: bool = False) -> FundamentalReport:
    """Check that the fitted ``phaser`` advances once per cycle of every channel on ``trials``.

    ``trials`` are the data the phaser was fitted to (or new data with the
    same channels): one array (T, n), a Trajectory, or a list of them. Each channel's rate
    is the peak of its spectrum (between a third and three times the
    phase's rate); the channels at the lowest rate are the *fundamental*
    ones, those at :data:`HARMONIC_RATIO` times it or more are *harmonic*
    (not counting the channels the phaser already low-passes as harmonics
    of its ``expected_period``). The report is ``ok`` when there are no
    harmonic channels and the phase's own rate (its advance over the data)
    is within :data:`PERIOD_TOLERANCE` of the fundamental. Otherwise the
    phase runs at a harmonic of the true cycle (once per step, not per
    stride), is bent between harmonics, or runs at the fundamental while
    some channels move at a harmonic of it (which violates the paper's
    assumption of 1:1 locked channels and bends the phase). Spectral peaks
    are used rather than protophase cycle counts because a channel drowned
    in measurement noise slips extra protophase turns without any power at
    a harmonic.

    Returns a :class:`FundamentalReport`; with ``warn=True`` a report that
    is not ``ok`` also raises a :class:`PhaseHarmonicWarning` with its
    message. The fix is ``Phaser(**options, **report.fix_options).fit(trials)``,
    or :meth:`Phaser.fit_fundamental`. Channels in the report are the
    user's joint indices; its message gives periods in seconds when the
    Phaser knows its sampling interval.

    Parameters
    ----------
    trials : array (T, n), Trajectory, or list of them
        Data with the Phaser's channels.
    phaser : Phaser
        A fitted Phaser.
    warn : bool, default False
        Also warn when the report is not ``ok``.

    Returns
    -------
    FundamentalReport

    Raises
    ------
    PhaserError
        When ``phaser`` is not a fitted Phaser or the data do not fit it.

    Examples
    --------
    >>> import numpy as np
    >>> from geogait.phase.phaser import Phaser
    >>> t = np.arange(3000) * 0.01
    >>> x = np.column_stack([np.cos(2 * np.pi * t), np.sin(2 * np.pi * t)])
    >>> fundamental_check(x, Phaser().fit(x)).ok
    True
    """
    if not callable(getattr(phaser, "_report", None)):  # a Phaser (duck-typed: phaser.py imports this module)
        raise PhaserError(f"fundamental_check: phaser must be a fitted Phaser, got {type(phaser).__name__}")
    phaser._require_fitted("fundamental_check")
    xs, _, _ = phaser._check_trials(trials, "fundamental_check", phaser.n_channels, phaser.sampling_interval)
    zs = [(x - phaser.mean) / phaser.scale for x in xs]
    channel_cycles = _channel_cycles(zs).sum(axis=0)
    phases = phaser.phase(xs)
    phase_cycles = sum(float(p[-1] - p[0]) for p in phases) / TWO_PI
    report = phaser._report(channel_cycles, phase_cycles, zs)
    if warn and not report.ok:
        warnings.warn(f"fundamental_check: {report.message}", PhaseHarmonicWarning, stacklevel=2)
    return report
