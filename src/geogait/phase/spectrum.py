"""Spectra of the z-scored phase channels: the periodogram and what the Phaser reads from it.

Part of the Phaser (:mod:`geogait.phase.phaser`; Revzen & Guckenheimer 2008,
thesis §1.2.2 and §2.3). Every function takes the z-scored trials ``zs`` (a
list of (T_i, n) arrays, uniformly sampled) and works on their Hann-windowed
periodograms (:func:`periodogram`, through :func:`scipy.signal.periodogram`):

* :func:`_slow_band_floor`: how much of each channel's slow band is its own
  (the adaptive high-pass of step 2);
* :func:`_dominant_multiple`, :func:`_peak_frequencies`, :func:`_peak_period`,
  :func:`_fundamental_concentration`: at which multiple of a cycle's
  frequency a channel moves, for the harmonic checks of
  :mod:`geogait.phase.harmonics` and ``expected_period``.

Frequencies are in cycles per sample, periods in samples.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import periodogram as _scipy_periodogram
from scipy.signal.windows import hann

__all__ = ["periodogram", "PERIOD_TOLERANCE", "HIGHPASS_REFERENCE_BAND", "HIGHPASS_FLOOR_POWER",
           "MIN_FUNDAMENTAL_SHARE"]

#: upper edge of the reference band of the adaptive high-pass, in multiples of the high-pass corner
#: (:func:`_slow_band_floor`): the band just above the corner, below the fundamental's main lobe;
#: with the default corner 0.3 it spans 0.3-0.6 of the fundamental (``benchmarks/phaser_hopf.py``)
HIGHPASS_REFERENCE_BAND = 2.0
#: exponent of the floor ``rho ** p`` of the adaptive high-pass (:func:`_slow_band_floor`). Measured by
#: ``benchmarks/phaser_hopf.py``: on the noisy shape driver p = 1 leaves floors of 0.03-0.6 and costs
#: 7 % of its accuracy, p = 2 costs none (0.0142 vs 0.0139 rad, 3-link) while the Hopf records, whose
#: share is ~1, keep their whole slow band either way
HIGHPASS_FLOOR_POWER = 2
#: ``expected_period`` and the data's own period "agree" within this factor either way
PERIOD_TOLERANCE = 1.25
#: least share of a harmonic channel's power at the fundamental (:func:`_fundamental_concentration`) for it
#: to join the combination after its low-pass: a figure-eight joint at 2x alone has 0.002-0.013 (noisy
#: driver, three seeds), a knee with a fundamental a quarter of its second harmonic 0.058
#: (``tests/test_recording.py``'s biped); 0.03 is an amplitude ratio of about 1/6
MIN_FUNDAMENTAL_SHARE = 0.03


def periodogram(z: np.ndarray) -> np.ndarray:
    """Hann-windowed periodogram (T // 2 + 1, n) of the mean-removed columns of ``z`` (T, n).

    :func:`scipy.signal.periodogram` with the symmetric Hann window of ``T``
    samples (:func:`scipy.signal.windows.hann` with ``sym=True``, the window
    :func:`numpy.hanning` gives), the mean removed (``detrend="constant"``)
    and ``scaling="spectrum"``: ``P_k = c_k |sum_t w_t (z_t - mean) e^{-2 pi i k t / T}|^2
    / (sum_t w_t)^2`` at the frequencies ``k / T`` (cycles per sample),
    ``k = 0 .. T // 2``, with ``c_k = 2`` but at zero frequency (and at the
    Nyquist frequency for even ``T``), where ``c_k = 1``. Every use in the
    Phaser compares bins or bands of one periodogram, so the common scale
    only fixes the units; against the plain ``|FFT|^2`` the Phaser used
    before, the zero-frequency and Nyquist bins weigh half as much relative
    to the others (only the parabolic refinement of a peak at the lowest
    bin and the Nyquist bin of a band sum see it) and the last bits differ,
    which moves seeded fits of the reproductions by ~1e-9 relative (their
    optimiser histories then drift apart further). The symmetric window keeps the estimate the one the
    Phaser was tuned with; scipy's default ``window="hann"`` is the periodic
    (DFT-even) window, which moves its fits by up to ~1 % (measured on the
    thesis reproductions, ``benchmarks/experiment_digests.py``).

    Parameters
    ----------
    z : ndarray (T, n)
        Uniformly sampled columns.

    Returns
    -------
    ndarray (T // 2 + 1, n)
        The power of each column at the frequencies ``numpy.fft.rfftfreq(T)``.
    """
    window = hann(z.shape[0], sym=True)
    return _scipy_periodogram(z, window=window, detrend="constant", scaling="spectrum", axis=0)[1]


#: the name the Phaser's steps use
_periodogram = periodogram


def _slow_band_floor(zs: list[np.ndarray], period: float, highpass: float) -> np.ndarray:
    """Per-channel floor (n,) of the high-pass gain: how much of the slow band is the oscillation's own.

    The high-pass of step 2 is meant for *additive* slow content (drift, the
    slow offsets of the shape driver of eq. 2.18), which piles up spectral
    power below the corner ``f_c = highpass / period``. But a noise-driven
    oscillator such as the Hopf normal form with process noise also has
    power there of its own: its amplitude fluctuations spread the line at
    the fundamental into a wide Lorentzian whose tail reaches zero
    frequency, and that part belongs to the analytic signal ``r e^{i phi}``
    whose angle is the phase. Removing it biases the protophase (on the
    2-channel Hopf benchmark by ~10 %, ``benchmarks/phaser_hopf.py``).

    The two cases are told apart by the spectrum: the mean power density of
    the z-scored, mean-removed, Hann-windowed channel in the slow band
    ``(0, f_c]`` is compared with that in the reference band ``(f_c,
    HIGHPASS_REFERENCE_BAND * f_c]`` just above it, where slow additive
    content has died out but the oscillation's own broadband power is
    similar (for a Lorentzian centred on the fundamental it is larger, so
    the comparison errs on the side of keeping the slow band). In the spirit
    of a Wiener gain, the share ``rho = min(1, reference / slow)`` of the
    slow-band power that the oscillation itself explains sets the floor
    ``rho ** HIGHPASS_FLOOR_POWER`` (squared, so that a channel with a clear
    slow excess gets nearly the full high-pass). Densities are
    pooled over trials; a channel with no frequency bin in the slow band
    (records shorter than ``1 / f_c`` samples) gets floor 0 (the full
    high-pass, which then has little to act on).
    """
    fc = highpass / period
    n = zs[0].shape[1]
    slow, ref = np.zeros(n), np.zeros(n)
    n_slow = n_ref = 0
    for z in zs:
        T = z.shape[0]
        power = _periodogram(z)
        f = np.fft.rfftfreq(T)
        in_slow = (f > 0) & (f <= fc)
        in_ref = (f > fc) & (f <= HIGHPASS_REFERENCE_BAND * fc)
        slow += power[in_slow].sum(axis=0)
        ref += power[in_ref].sum(axis=0)
        n_slow += int(in_slow.sum())
        n_ref += int(in_ref.sum())
    if n_slow == 0 or n_ref == 0:
        return np.zeros(n)
    slow, ref = slow / n_slow, ref / n_ref
    share = np.minimum(1.0, ref / np.maximum(slow, np.finfo(float).tiny))
    return np.where(slow > 0, share ** HIGHPASS_FLOOR_POWER, 1.0)


#: multiples of a cycle's frequency whose spectral bands :func:`_dominant_multiple` compares
_MULTIPLES = np.array([1 / 3, 1 / 2, 1.0, 2.0, 3.0])


def _dominant_multiple(zs: list[np.ndarray], period: float) -> np.ndarray:
    """The multiple (n,) of the frequency ``1 / period`` near which each channel has most power.

    Among the bands ``[m / PERIOD_TOLERANCE, m * PERIOD_TOLERANCE] / period``
    for ``m`` in 1/3, 1/2, 1, 2, 3, the one holding most of the channel's
    power (Hann-windowed periodograms of the z-scored trials, pooled). A
    cycle count alone cannot tell a channel that moves at a harmonic (its
    power is at 2x) from a channel whose protophase slips extra turns in
    broadband measurement noise (its power stays at 1x); this can.
    """
    power_in = 0.0
    for z in zs:
        T = z.shape[0]
        power = _periodogram(z)
        f = np.fft.rfftfreq(T) * period
        inside = ((f[:, None] >= _MULTIPLES / PERIOD_TOLERANCE) & (f[:, None] <= _MULTIPLES * PERIOD_TOLERANCE))
        power_in = power_in + inside.T.astype(float) @ power          # (multiples, n)
    return _MULTIPLES[np.argmax(power_in, axis=0)]


def _peak_frequencies(zs: list[np.ndarray], lo: float, hi: float, channels=None, summed: bool = False):
    """Spectral peak frequencies (cycles per sample) in the band ``[lo, hi]``, per channel or summed.

    Per trial, the Hann-windowed periodograms of the z-scored ``channels``
    (all by default; their sum with ``summed=True``), the largest bin in
    the band refined by a parabola through the logarithms of it and its
    neighbours; the peaks are averaged over trials weighted by their
    lengths. ``nan`` where no trial has a bin in the band. A spectral peak,
    unlike a protophase cycle count, is not inflated by the slips of a
    channel drowned in measurement noise.
    """
    total, weight = 0.0, 0
    for z in zs:
        if channels is not None:
            z = z[:, channels]
        T = z.shape[0]
        power = _periodogram(z)
        if summed:
            power = power.sum(axis=1, keepdims=True)
        f = np.fft.rfftfreq(T)
        band = np.flatnonzero((f >= lo) & (f <= hi))
        band = band[(band > 0) & (band < f.size - 1)]
        if band.size == 0:
            continue
        k = band[np.argmax(power[band], axis=0)]                       # (m,)
        cols = np.arange(power.shape[1])
        a, b, c = (np.log(np.maximum(power[k + d, cols], np.finfo(float).tiny)) for d in (-1, 0, 1))
        curvature = a - 2 * b + c
        shift = np.where(curvature < 0, 0.5 * (a - c) / np.where(curvature < 0, curvature, -1.0), 0.0)
        total = total + T * (k + np.clip(shift, -0.5, 0.5)) / T
        weight += T
    width = 1 if summed else (len(channels) if channels is not None and np.ndim(channels) else zs[0].shape[1])
    if weight == 0:
        return np.full(width, np.nan)
    return np.asarray(total, dtype=float) / weight


def _peak_period(zs: list[np.ndarray], period: float, channels: np.ndarray) -> float:
    """Period (samples) of the summed spectral peak of ``channels`` within :data:`PERIOD_TOLERANCE` of ``period``.

    :func:`_peak_frequencies` of the channels' summed periodograms; ``period``
    itself when no trial resolves the band.
    """
    f = _peak_frequencies(zs, 1 / (period * PERIOD_TOLERANCE), PERIOD_TOLERANCE / period, channels, summed=True)[0]
    return period if not f > 0 else 1.0 / float(f)


def _fundamental_concentration(zs: list[np.ndarray], period: float) -> np.ndarray:
    """Share (n,) of each channel's power within half a fundamental of the frequency ``1 / period``.

    From the Hann-windowed periodograms of the z-scored trials, pooled. A
    channel that moves at the fundamental scores near 1; one dominated by its
    second harmonic scores low. Used to pick a section channel.
    """
    inside, total = 0.0, 0.0
    for z in zs:
        T = z.shape[0]
        power = _periodogram(z)
        f = np.fft.rfftfreq(T) * period
        inside = inside + power[(f >= 0.5) & (f <= 1.5)].sum(axis=0)
        total = total + power[1:].sum(axis=0)
    return inside / np.maximum(total, np.finfo(float).tiny)
