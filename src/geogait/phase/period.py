"""The mean period of the training data and the channels at a harmonic of it (the scale of step 2).

Part of the Phaser (:mod:`geogait.phase.phaser`; Revzen & Guckenheimer 2008,
thesis §2.3): the period (samples per cycle) sets the edge extension, the
high-pass corner and the section low-pass; with ``expected_period`` the
channels that run at a harmonic of it are low-passed to the fundamental.
"""

from __future__ import annotations

import warnings

import numpy as np

from geogait.phase.harmonics import HARMONIC_RATIO, PhasePeriodWarning
from geogait.phase.phaser_input import MIN_SAMPLES_PER_CYCLE, PhaserError
from geogait.phase.spectrum import _dominant_multiple, _peak_period

__all__ = ["mean_period", "period_text"]


def period_text(samples: float, dt: float | None, spec: str = "g") -> str:
    """A period in samples as the messages write it: with its seconds first when ``dt`` is known.

    Parameters
    ----------
    samples : float
        The period in samples.
    dt : float or None
        Seconds per sample.
    spec : str, default "g"
        Format of the number of samples.

    Returns
    -------
    str
        ``"100 samples"`` or ``"1 s (100 samples)"``.
    """
    text = f"{samples:{spec}} samples"
    return text if dt is None else f"{samples * dt:.4g} s ({text})"


def mean_period(zs, cycles, expected_samples: float | None, min_cycles: float, *, dt: float | None = None,
                joints=None) -> tuple[float, np.ndarray]:
    """Mean period (samples) and the channels (n,) that run at a harmonic of ``expected_period``.

    ``cycles`` (trials, n) are the first-pass cycle counts of
    :func:`_channel_cycles`. Without ``expected_period`` the median over
    channels of their summed counts gives the data's cycles and period,
    and no channel is treated as a harmonic. With it, a channel that
    completes at least :data:`HARMONIC_RATIO` times the expected cycles,
    and has most of its power at a multiple of the expected frequency
    (:func:`_dominant_multiple`), runs at a harmonic of the fundamental (the paper assumes every
    channel winds once per cycle, 1:1 synchrony) and its fundamental is
    kept by a low-pass (:func:`_hilbert_highpass`); the period is refined
    to the spectral peak (:func:`_peak_period`) of the channels whose
    power lies mostly within :data:`PERIOD_TOLERANCE` of the expected
    frequency (a spectral peak, unlike a cycle count, is not inflated by
    the protophase slips of a noisy channel), or is ``expected_period``
    itself (with a :class:`PhasePeriodWarning`) when no channel runs at it. Also checks
    that there are enough cycles, that every channel winds with the
    others (or with the expected period) and that the sampling resolves
    a cycle.

    Parameters
    ----------
    zs : list of ndarray (T_i, n)
        The z-scored trials.
    cycles : ndarray (trials, n)
        Their first-pass cycle counts.
    expected_samples : float or None
        The Phaser's ``expected_period`` in samples.
    min_cycles : float
        Fewest cycles the data must hold.
    dt : float, optional
        Seconds per sample, for the messages.
    joints : sequence of int, optional
        The user's joint index of each column, for the messages.

    Returns
    -------
    tuple
        ``(period in samples, harmonic channels (n,) of bool)``.

    Raises
    ------
    PhaserError
        Too few cycles, a channel that does not wind with the others, or too few samples per cycle.
    """
    joints = np.arange(cycles.shape[1]) if joints is None else np.asarray(joints, dtype=int)
    samples = np.array([z.shape[0] - 1 for z in zs], dtype=float)
    total = cycles.sum(axis=0)
    n = total.size
    if expected_samples is None:
        harmonic = np.zeros(n, dtype=bool)
        typical = float(np.median(total))
        reference = np.median(cycles, axis=1, keepdims=True)
        against = "the channels' median"
    else:
        expected = samples.sum() / expected_samples
        ratio = total / expected
        dominant = _dominant_multiple(zs, expected_samples)
        harmonic = (ratio >= HARMONIC_RATIO) & (dominant > 1)
        agree = ~harmonic & (dominant == 1)
        if agree.any():
            typical = samples.sum() / _peak_period(zs, expected_samples, agree)
        else:
            typical = expected
            warnings.warn(
                f"Phaser.fit: no channel runs at expected_period={period_text(expected_samples, dt)} "
                f"(channels complete {np.array2string(ratio, precision=2)} times the {expected:.1f} "
                f"cycles it implies; the data's own estimate is "
                f"{period_text(samples.sum() / np.median(total), dt, '.1f')} per cycle); the expected "
                "period is used as given"
                + (f", and channels {joints[harmonic].tolist()} are low-pass filtered to it"
                   if harmonic.any() else ""), PhasePeriodWarning, stacklevel=3)
        reference = (samples / expected_samples)[:, None]
        against = f"the expected period's ({period_text(expected_samples, dt)})"
    if typical < min_cycles:
        raise PhaserError(
            f"Phaser.fit: the training data hold only about {typical:.1f} cycles but Phaser needs "
            f"at least min_cycles={min_cycles:g}; record more or longer trials (or lower "
            "min_cycles, at the cost of accuracy)")
    lazy = np.argwhere(cycles < 0.5 * reference)
    if lazy.size:
        i, c = lazy[0]
        hint = ("" if expected_samples is not None else
                "; if the other channels run at a multiple of its rate (e.g. knees that flex twice per "
                "stride while hips swing once), pass expected_period=<its period> instead (seconds, or "
                "samples for bare arrays without dt)")
        raise PhaserError(
            f"Phaser.fit: channel {joints[c]} does not oscillate with the others in trial {i} (its "
            f"protophase completes {cycles[i, c]:.1f} cycles while {against} is "
            f"{float(reference[i, 0]):.1f}); drop or fix that channel{hint}")
    period = samples.sum() / typical
    if period < MIN_SAMPLES_PER_CYCLE:
        raise PhaserError(
            f"Phaser.fit: only {period:.1f} samples per cycle; Phaser needs at least "
            f"{MIN_SAMPLES_PER_CYCLE} (sample faster)")
    return period, harmonic
