"""Spectral counts of a shape record, before any phase estimate exists.

Which shape channels carry the rhythm (:func:`oscillating_channels`) and how
many cycles a record holds by its channels' spectra (:func:`spectral_cycles`).
The pipeline's phase choice, the commands' cycle floors and the units checks
of :mod:`geogait.data.sanity` all count cycles here; the module depends on NumPy
only, so every stage can use it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["OSCILLATING_RELATIVE", "TREND_CYCLES", "oscillating_channels", "spectral_cycles"]

#: A shape channel carries the rhythm when its standard deviation is at least this fraction of the
#: largest channel's (the reciprocal starts of §2.7 drive two joints and hold the others still).
OSCILLATING_RELATIVE = 0.25


def oscillating_channels(r, *, relative: float = OSCILLATING_RELATIVE) -> np.ndarray:
    """Indices of the shape channels that carry the rhythm, for phase estimation.

    A gait may hold some joints still (the reciprocal initial gaits of §2.7
    drive two of eight); those channels carry only noise and would make the
    phase estimate fail. Keep the channels whose standard deviation is at
    least ``relative`` times the largest channel's.

    Parameters
    ----------
    r : array_like
        Shapes (T, n).
    relative : float
        The fraction of the largest standard deviation a channel needs
        (:data:`OSCILLATING_RELATIVE`).

    Returns
    -------
    ndarray
        The indices of the oscillating channels (int).
    """
    sd = np.std(np.asarray(r, dtype=float), axis=0)
    return np.flatnonzero(sd >= relative * sd.max())


#: Spectral peaks below this many cycles per record are a joint's trend (a steering offset, a drift), not
#: the gait, where a count of cycles is checked against a floor (the commands' floors, the units checks of
#: geogait.data.sanity): a slowly steered swimmer's record was counted as 1 cycle.
TREND_CYCLES = 3


def spectral_cycles(rs, channels=None, *, slowest: int = 1) -> int:
    """Cycles a record holds as its shapes' spectra count them, before any phase estimate exists.

    Per bout, the lowest of the ``channels``' dominant frequencies in cycles
    per record, summed over bouts. Only frequencies of at least ``slowest``
    cycles per record compete: with ``slowest=3`` a slow steering offset or a
    drift of one joint (a peak at 1 or 2 cycles per record) is not taken for
    the gait; a record that really holds fewer cycles is then counted at 3 or
    more, which floors of several cycles refuse all the same.

    Parameters
    ----------
    rs : array_like or list of array_like
        One (T, n) shape record or a list of them (bouts).
    channels : sequence of int, optional
        The channels to count on (default: the :func:`oscillating_channels` of
        all bouts).
    slowest : int
        The lowest frequency, cycles per record, that may count
        (:data:`TREND_CYCLES` in the recording checks).

    Returns
    -------
    int
        The number of cycles.
    """
    bouts = [np.asarray(x, dtype=float) for x in (rs if isinstance(rs, list) else [rs])]
    if channels is None:
        channels = oscillating_channels(np.concatenate(bouts))
    total = 0
    for b in bouts:
        spectra = np.abs(np.fft.rfft(b[:, channels] - b[:, channels].mean(axis=0), axis=0))
        if spectra.shape[0] > slowest:
            total += int(np.min(np.argmax(spectra[slowest:], axis=0) + slowest))
    return total
