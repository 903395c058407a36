"""Which Phaser phases a trial: the phase-choice policy of the fit (thesis §2.3; DESIGN.md §3).

:class:`~geogait.phase.phaser.Phaser` estimates a phase from the channels it
is given, with its Poincaré section on one of them. Which channels, which
section, and which of several candidate fits to trust is decided here:

* the channels are the :func:`~geogait.data.spectra.oscillating_channels`;
  when Phaser rejects a weak one, stricter thresholds
  (:data:`OSCILLATING_RETRY`) are tried in turn, then the section on each
  other channel;
* a phase must run once per stride (the slowest rate the channels show,
  :func:`at_fundamental`), refitting with
  :meth:`~geogait.phase.phaser.Phaser.fit_fundamental` when it runs at a
  harmonic (:func:`fit_stride`);
* a phase whose cycles disagree with the cycles the channels' spectra show
  (:data:`PHASE_ADVANCE_RATIO`) is tried only after every one that agrees.

:func:`phaser_candidates` yields the candidates, best first;
:func:`phase_and_gait` takes the first one whose gait can be extracted
(:func:`~geogait.phase.gait.extract_gait`, thesis §2.3). :func:`join_phases`
joins the phases of several bouts of one gait into one increasing phase.
"""

from __future__ import annotations

import warnings

import numpy as np

from geogait.errors import InputError
from geogait.data.spectra import oscillating_channels, spectral_cycles
from geogait.phase.gait import GAIT_MIN_CYCLES, GaitError, extract_gait
from geogait.phase.phaser import (PERIOD_TOLERANCE, PhaseHarmonicWarning, PhasePeriodWarning, Phaser, PhaserError,
                                  fundamental_check)

__all__ = ["OSCILLATING_RETRY", "PHASE_ADVANCE_RATIO", "at_fundamental", "fit_stride", "phaser_candidates",
           "join_phases", "phase_and_gait"]

#: Stricter thresholds tried in turn when Phaser rejects a weak channel (1.0: the largest alone).
OSCILLATING_RETRY = (0.25, 0.5, 0.75, 1.0)
#: A Phaser whose phase advances fewer than this fraction, or more than its inverse, of the cycles the
#: channels' spectra show is tried last: on figure-eight gaits (a joint at twice the gait's frequency)
#: the largest-swing section gave 6.9, 40.8 and 59.8 cycles over 30-cycle trials.
PHASE_ADVANCE_RATIO = 0.8


def join_phases(phases) -> np.ndarray:
    """One increasing phase over several bouts: each bout's phase shifted by whole turns past the last.

    The shift is a multiple of 2 pi, so every sample keeps its phase modulo
    2 pi; consecutive bouts are at least one turn apart, so a bout's cycles
    never merge with the next one's (:func:`geogait.models.validation.cycle_folds`).

    Parameters
    ----------
    phases : sequence of array_like (T_i,)
        The bouts' phases in radians, each increasing.

    Returns
    -------
    ndarray (sum T_i,)
        The joined phase, radians.
    """
    out, end = [], None
    for phase in phases:
        phase = np.asarray(phase, dtype=float)
        if end is not None:
            phase = phase + 2 * np.pi * np.ceil((end - phase[0]) / (2 * np.pi) + 1)
        out.append(phase)
        end = phase[-1]
    return np.concatenate(out)


def at_fundamental(report) -> bool:
    """Does the phase run once per full cycle (stride), the slowest rate the channels show?

    A joint at twice that rate (a figure-eight gait, a knee) is fine: the
    gait repeats at the slowest rate, and that is the phase's.

    Parameters
    ----------
    report
        :func:`geogait.phase.phaser.fundamental_check`'s report (``phase_period``, ``suggested_period``).

    Returns
    -------
    bool
        True when the two periods agree within :data:`geogait.phase.phaser.PERIOD_TOLERANCE`.
    """
    return abs(np.log(report.phase_period / report.suggested_period)) <= np.log(PERIOD_TOLERANCE)


def fit_stride(data, section, extra):
    """A Phaser on ``data`` (bouts of the phase channels) whose phase runs once per stride, and its report.

    The plain fit first; when its phase runs at a harmonic of slower channels
    (once per step instead of per stride) or the fit fails because some
    channels wind half as often as the others, the refit of
    :meth:`Phaser.fit_fundamental` (``expected_period`` at the stride) if that
    runs per stride. Phaser's own harmonic warnings are silenced: the
    candidates are judged by :func:`phaser_candidates`.

    Parameters
    ----------
    data : list of ndarray (T_i, m)
        The bouts' phase channels.
    section : int
        The Poincaré-section joint: an index of the user's joints, among ``extra['channels']``.
    extra : dict
        Further Phaser options (``min_cycles``, ``channels``: the joints the ``m`` columns hold, ``dt``).

    Returns
    -------
    tuple
        ``(fitted Phaser, fundamental_check report)``.

    Raises
    ------
    PhaserError
        When neither fit works.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhasePeriodWarning)
        try:
            fitted = Phaser(section_channel=section, **extra).fit(data)
        except PhaserError:
            fitted = Phaser.fit_fundamental(data, section_channel=section, **extra)  # raises when no fix
        report = fundamental_check(data, fitted)
        if not at_fundamental(report) and fitted.expected_period is None:
            try:
                refit = Phaser.fit_fundamental(data, section_channel=section, **extra)
                again = fundamental_check(data, refit)
                if at_fundamental(again):
                    fitted, report = refit, again
            except PhaserError:
                pass
    return fitted, report


def _configured(bouts, phaser, min_cycles, phases, section_joint=None, dt=None):
    """The one candidate of a caller's configured Phaser (a fitted copy), or of a section joint."""
    r = np.concatenate(bouts)
    channels = oscillating_channels(r, relative=OSCILLATING_RETRY[0])
    if section_joint is not None:
        where = np.flatnonzero(channels == int(section_joint))
        if where.size == 0:
            raise InputError(f"section joint {section_joint} does not oscillate enough to carry the phase; the "
                             f"oscillating joints are {channels.tolist()}: choose one of them, or None")
        phaser = Phaser(section_channel=int(section_joint))
    fitted = phaser.for_channels(channels.tolist(), dt=dt)  # a copy: the caller's object stays unfitted
    if min_cycles is not None:
        fitted.min_cycles = float(min_cycles)
    fitted.fit([b[:, channels] for b in bouts])
    return fitted, channels, phases(fitted, channels)


def _tries(r):
    """``(channels, section or None)`` in the order :func:`phaser_candidates` tries them."""
    sd = np.std(r, axis=0)
    tries = [(oscillating_channels(r, relative=rel), None) for rel in OSCILLATING_RETRY]
    first = tries[0][0]
    tries += [(first, int(sec)) for sec in np.argsort(-sd[first])[1:]]
    return tries, first, sd


def phaser_candidates(r, phaser=None, min_cycles=None, *, section_joint=None, dt=None):
    """Fitted Phasers to try, best first: ``(phaser, channels, phase)``; raises when none can be fitted.

    The default puts the Poincaré section on the oscillating channel with the
    largest swing (:func:`oscillating_channels`). A joint with a small swing at
    high noise may pass that test yet wind irregularly, and a channel at twice
    the gait's frequency (a figure-eight gait) bends the phase; so the next
    candidates keep only stronger channels (0.5, 0.75 of the largest swing,
    then the largest alone), then put the section on each other channel. A
    phase that advances fewer than ``GAIT_MIN_CYCLES`` cycles counts as a
    failure. A phase whose cycles differ from those the oscillating channels'
    spectra show (the lowest of their dominant frequencies) by more than the
    factor :data:`PHASE_ADVANCE_RATIO` either way (a bent phase loses cycles, a
    section crossed twice per cycle doubles them) is tried only after every
    candidate that agrees. A configured ``phaser`` is the only candidate.

    Parameters
    ----------
    r : ndarray (T, n) or list of them
        Shapes: one trial, or bouts of one gait (phased by one Phaser fitted on all of them).
    phaser : Phaser, optional
        A configured, unfitted Phaser (its ``section_channel`` is a joint index, its ``expected_period``
        in seconds when ``dt`` is given); a fitted copy is the only candidate.
    min_cycles : float, optional
        Overrides Phaser's minimum number of cycles.
    section_joint : int, optional
        The joint (column of ``r``) of the Poincaré section; then a default Phaser with its
        section there is the only candidate. Not with ``phaser``.
    dt : float, optional
        Seconds per sample; the candidates' periods are then in seconds.

    Yields
    ------
    tuple
        ``(fitted Phaser, channels (joint indices), phases: one array per bout, radians)``.

    Raises
    ------
    PhaserError
        When no candidate can be fitted.
    """
    bouts = [np.asarray(x, dtype=float) for x in (r if isinstance(r, list) else [r])]
    r = np.concatenate(bouts)

    def phases(fitted, channels):
        return [np.asarray(p) for p in fitted.phase([b[:, channels] for b in bouts])]

    if phaser is not None and section_joint is not None:
        raise InputError("give a configured phaser or a section joint, not both (the phaser's section_channel "
                         "is the section joint: a joint index of the trajectory's own joints)")
    if phaser is not None or section_joint is not None:
        yield _configured(bouts, phaser, min_cycles, phases, section_joint, dt)
        return
    extra = {} if min_cycles is None else {"min_cycles": float(min_cycles)}
    tries, first, sd = _tries(r)
    expected = spectral_cycles(bouts, first)
    seen, last_error, fallback, any_ok = set(), None, [], False
    for channels, section in tries:
        if section is None:
            section = int(np.argmax(sd[channels]))
        key = (tuple(channels.tolist()), section)
        if key in seen:
            continue
        seen.add(key)
        data = [b[:, channels] for b in bouts]
        try:
            fitted, report = fit_stride(data, int(channels[section]), {**extra, "channels": channels.tolist(), "dt": dt})
        except PhaserError as exc:
            last_error = exc
            continue
        phase = phases(fitted, channels)
        cycles = sum(float(np.ptp(p)) for p in phase) / (2 * np.pi)
        if cycles < GAIT_MIN_CYCLES:
            last_error = PhaserError(f"Phaser: the phase advances only {cycles:.3g} cycles over the record "
                                     f"(section on joint {int(channels[section])} of {channels.tolist()})")
            continue
        if not at_fundamental(report):
            fallback.append((fitted, channels, phase, report.message))  # step against stride: warned if used
            continue
        if expected and not PHASE_ADVANCE_RATIO <= cycles / expected <= 1 / PHASE_ADVANCE_RATIO:
            fallback.append((fitted, channels, phase, None))  # bent or doubled, unless nothing better turns up
            continue
        any_ok = True
        yield fitted, channels, phase
    for fitted, channels, phase, message in fallback:
        if message:
            warnings.warn(f"phase estimate: {message}", PhaseHarmonicWarning, stacklevel=3)
        yield fitted, channels, phase
    if not (any_ok or fallback) and last_error is not None:
        raise last_error


def _gait_options(bouts, phases, use, gait_options):
    """``extract_gait`` options; with bouts or left-out samples, the period and cycles the phase spans."""
    options = dict(gait_options or {})
    if len(bouts) > 1 or not use.all():  # the phase jumps over joins or left-out samples: say what it spans
        steps = [float(p[-1] - p[0]) / max(p.size - 1, 1) for p in phases]  # phase per sample, per bout
        if "period" not in options:
            options["period"] = 2 * np.pi * sum(b.duration for b in bouts) / sum(float(p[-1] - p[0]) for p in phases)
        kept = np.split(use, np.cumsum([b.n_samples for b in bouts])[:-1])
        options.setdefault("cycles", sum(int(k.sum()) * st for k, st in zip(kept, steps)) / (2 * np.pi))
    return options


def phase_and_gait(bouts, r, rdot, use, *, phaser=None, min_cycles=None, gait_options=None, reuse=None,
                   section_joint=None):
    """The phase of every sample and the gait estimate, from the first candidate Phaser whose gait fits.

    Tries :func:`phaser_candidates` in order; a bent phase leaves phase bins
    empty and :func:`~geogait.phase.gait.extract_gait` fails, so the next
    candidate is tried. The gait is fitted on the samples ``use`` selects
    (measured, not held out).

    Parameters
    ----------
    bouts : list of Trajectory
        Bouts of one gait (``r``, ``t``, ``duration`` and ``n_samples`` are read).
    r, rdot : ndarray (T, n)
        The bouts' shapes and shape velocities (rad, rad/s), pooled in order.
    use : ndarray of bool (T,)
        Samples the gait is fitted on.
    phaser : Phaser, optional
        A configured Phaser (then the only candidate): its ``section_channel`` a joint index of the
        trajectory's own joints (a column of ``r``), its ``expected_period`` in seconds (the bouts' time axis).
    min_cycles : float, optional
        Overrides Phaser's minimum number of cycles.
    gait_options : dict, optional
        Keyword arguments of :func:`~geogait.phase.gait.extract_gait`.
    section_joint : int, optional
        The joint of the Poincaré section (:func:`phaser_candidates`).
    reuse : tuple, optional
        ``(fitted Phaser, channels, joined phase (T,))`` of an earlier fit of the same data, used
        instead of fitting a Phaser again.

    Returns
    -------
    tuple
        ``(fitted Phaser, channels (joint indices), phase (T,) radians, GaitEstimate)``.

    Raises
    ------
    PhaserError
        When no Phaser can be fitted.
    GaitError
        The first candidate's error when no candidate's gait can be extracted.
    """
    if reuse is not None:
        ends = np.cumsum([b.n_samples for b in bouts])[:-1]
        candidates = [(reuse[0], reuse[1], np.split(reuse[2], ends))]
    else:
        dt = float(np.median(np.concatenate([np.diff(b.t) for b in bouts])))  # seconds per sample, as the CLI
        candidates = phaser_candidates([b.r for b in bouts], phaser, min_cycles, section_joint=section_joint, dt=dt)
    first_error = None
    t = bouts[0].t if len(bouts) == 1 else None
    for fitted, channels, phases in candidates:
        phase = join_phases(phases)
        options = _gait_options(bouts, phases, use, gait_options)
        try:  # a bent phase leaves phase bins empty: try the next candidate section
            gait = extract_gait(phase[use], r[use], rdot[use], None if t is None else t[use], **options)
            return fitted, channels, phase, gait
        except GaitError as exc:
            first_error = first_error or exc
    raise first_error
