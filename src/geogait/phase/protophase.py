"""Protophases and their Fourier corrections: steps 2 and 3 of the Phaser.

Part of the Phaser (:mod:`geogait.phase.phaser`; Revzen & Guckenheimer 2008,
thesis §1.2.2 and §2.3; the module docstring of :mod:`geogait.phase.phaser`
describes the steps):

* step 2, the protophase of every channel: the angle of its analytic signal
  (:func:`_analytic_signal`, an FFT Hilbert transform with an edge-safe
  periodic extension, the optional zero-phase high-pass and the low-pass of
  channels at a harmonic), unwrapped (:func:`_protophases`);
* step 3, the density correction ``phi = theta + sum_k (2/k)(C_k sin k theta
  - S_k cos k theta)`` (Kralemann et al. 2008, eq. for the protophase-to-phase
  map; :func:`_fit_corrections`, :func:`_apply_corrections`), also used for
  the final correction of step 6;
* the first-pass cycle counts of the plain protophases (:func:`_channel_cycles`).

Arrays in, arrays out; the checks of input live in :class:`~geogait.phase.phaser.Phaser`.
"""

from __future__ import annotations

import numpy as np
from scipy.fft import next_fast_len
from scipy.signal import detrend

from geogait.phase.fourier import FourierSeries

__all__ = ["TWO_PI", "PAD_PERIODS", "FUNDAMENTAL_LOWPASS", "FUNDAMENTAL_LOWPASS_POWER"]

#: one turn, radians
TWO_PI = 2.0 * np.pi
#: length of the periodic extension on each side of a record, in periods
PAD_PERIODS = 3.0
#: cut-off of the low-pass that keeps the fundamental of a channel running at a harmonic of
#: ``expected_period``, in multiples of the fundamental frequency: halfway between the fundamental
#: and its second harmonic
FUNDAMENTAL_LOWPASS = 1.5
#: exponent of that low-pass gain ``1 / (1 + (f / f_l)^p)``: gain 0.998 at the fundamental and 0.01
#: at the second harmonic, so a second harmonic five times stronger than the fundamental is left at
#: a twentieth of it
FUNDAMENTAL_LOWPASS_POWER = 16


def _best_lag(z: np.ndarray, period: float, at_end: bool) -> int | None:
    """Length ``L`` of the cycle to repeat at one edge of the record ``z`` (T, n).

    Among ``L`` within +-30 % of ``period`` (samples), the one that minimises
    the squared mismatch, over the last (or first) eighth of a period,
    between the record and the record ``L`` samples earlier (or later), so
    that repeating the last (first) ``L`` samples continues the record with
    the least jump in value and slope. ``None`` when the record is too short.
    """
    T = z.shape[0]
    width = max(2, int(round(period / 8)))
    lags = np.arange(max(2, int(np.floor(0.7 * period))), int(np.ceil(1.3 * period)) + 1)
    lags = lags[lags + width <= T - 1]
    if lags.size == 0:
        return None
    w = np.arange(width)
    if at_end:
        here = z[T - 1 - w]                                  # (W, n)
        there = z[(T - 1 - w)[None, :] - lags[:, None]]      # (L, W, n)
    else:
        here = z[w]
        there = z[w[None, :] + lags[:, None]]
    mismatch = np.sum((there - here[None]) ** 2, axis=(1, 2))
    return int(lags[np.argmin(mismatch)])


def _hilbert_highpass(x: np.ndarray, n_fft: int, period: float | None,
                      highpass: float | None, floor: np.ndarray | None = None,
                      harmonic: np.ndarray | None = None) -> np.ndarray:
    """Analytic signal of ``x`` (N, n) by FFT, optionally high-passed and band-limited.

    The spectrum's positive frequencies are doubled and the negative ones
    dropped (the analytic signal); the mean (zero frequency) is removed. With
    ``highpass`` and ``period``, every frequency ``f`` is also weighted by the
    zero-phase Butterworth high-pass gain ``1 / (1 + (f_c / f)^4)`` with
    ``f_c = highpass / period`` cycles per sample, which removes a slowly
    varying local mean (drift, slow off-cycle excursions) without shifting
    the phase of the oscillation. ``floor`` (n,) raises each channel's gain
    to ``floor + (1 - floor) / (1 + (f_c / f)^4)``: a floor of 1 leaves the
    channel's slow band untouched (:func:`_slow_band_floor`). Channels marked
    in ``harmonic`` (n,) are also low-passed by the zero-phase gain
    ``1 / (1 + (f / f_l)^p)``, ``f_l = FUNDAMENTAL_LOWPASS / period``,
    ``p = FUNDAMENTAL_LOWPASS_POWER``, which keeps their fundamental and
    drops the harmonic that dominates them (:class:`Phaser`'s
    ``expected_period``).
    """
    spectrum = np.fft.fft(x, n=n_fft, axis=0)
    f = np.fft.fftfreq(n_fft)
    gain = np.zeros(n_fft)
    positive = f > 0
    gain[positive] = 2.0
    if n_fft % 2 == 0:
        gain[n_fft // 2] = 1.0
    gain = np.repeat(gain[:, None], x.shape[1], axis=1)
    if highpass is not None and period is not None:
        fc = highpass / period
        if floor is None or not np.any(floor):
            gain[positive] /= (1.0 + (fc / f[positive]) ** 4)[:, None]
        else:
            hp = 1.0 / (1.0 + (fc / f[positive]) ** 4)
            gain[positive] *= floor + (1.0 - floor) * hp[:, None]
    if harmonic is not None and period is not None and np.any(harmonic):
        lp = 1.0 / (1.0 + (f[positive] * period / FUNDAMENTAL_LOWPASS) ** FUNDAMENTAL_LOWPASS_POWER)
        gain[np.ix_(positive, harmonic)] *= lp[:, None]
    return np.fft.ifft(spectrum * gain, axis=0)[: x.shape[0]]


def _analytic_signal(z: np.ndarray, period: float | None, highpass: float | None = None,
                     floor: np.ndarray | None = None, harmonic: np.ndarray | None = None) -> np.ndarray:
    """Analytic signal (T, n) of the centred record ``z`` (T, n), column by column.

    With a ``period`` (samples per cycle), the record is first extended on
    both sides by ``PAD_PERIODS`` periods of its own first / last cycle
    (:func:`_best_lag`), multiplied by a raised-cosine taper that goes from 1
    at the record's edge to 0 at the extension's outer end, so that the
    periodic signal the FFT sees is continuous; the extension is dropped
    afterwards. Without a period (or for records too short to hold a cycle
    to repeat) the plain FFT Hilbert transform is used. ``highpass``,
    ``floor`` and ``harmonic`` go to :func:`_hilbert_highpass`.
    """
    T = z.shape[0]
    lag_end = lag_start = None
    if period is not None:
        lag_end, lag_start = _best_lag(z, period, True), _best_lag(z, period, False)
    if lag_end is None or lag_start is None:
        return _hilbert_highpass(z, T, period, highpass, floor, harmonic)
    n_pad = int(np.ceil(PAD_PERIODS * period))
    s = np.arange(n_pad)
    taper = (0.5 * (1.0 + np.cos(np.pi * (s + 1) / (n_pad + 1))))[:, None]
    after = z[T - lag_end + (s % lag_end)] * taper                # continues z[T-1]
    before = (z[lag_start - 1 - (s % lag_start)] * taper)[::-1]   # leads into z[0]
    extended = np.concatenate([before, z, after], axis=0)
    n_fft = next_fast_len(extended.shape[0])  # zero-padding the tapered tail is continuous
    return _hilbert_highpass(extended, n_fft, period, highpass, floor, harmonic)[n_pad:n_pad + T]


def _protophases(z: np.ndarray, period: float | None, highpass: float | None = None,
                 floor: np.ndarray | None = None, harmonic: np.ndarray | None = None) -> np.ndarray:
    """Unwrapped Hilbert protophases (T, n) of the centred record ``z`` (T, n)."""
    return np.unwrap(np.angle(_analytic_signal(z, period, highpass, floor, harmonic)), axis=0)


def _whole_cycle_mask(theta: np.ndarray) -> np.ndarray:
    """Samples (T, n) of each column up to its last completed protophase cycle.

    ``theta`` (T, n) is unwrapped. A column keeps the samples whose running
    maximum is below ``theta[0] + 2 pi K`` with ``K`` the number of whole
    cycles it completes. Columns that complete no cycle keep every sample.
    """
    start = theta[0]
    whole = np.floor((theta[-1] - start) / TWO_PI)
    running = np.maximum.accumulate(theta, axis=0)
    mask = running < start + TWO_PI * whole
    mask[:, whole < 1] = True
    return mask


def _fit_corrections(thetas: list[np.ndarray], order: int) -> list[FourierSeries]:
    """Per-column density corrections ``theta -> phi - theta`` (step 3).

    ``thetas`` is a list (one per trial) of unwrapped protophases (T_i, n).
    Returns one scalar :class:`FourierSeries` per column: the periodic part
    ``sum_k (2/k)(C_k sin k theta - S_k cos k theta)`` of the corrected phase,
    with ``C_k + i S_k = <exp(i k theta)>`` over the whole-cycle samples.
    The powers ``exp(i k theta)`` are built by repeated multiplication (a loop
    over the ``order`` harmonics, vectorised over samples and channels).
    """
    n = thetas[0].shape[1]
    moments = np.zeros((order, n), dtype=complex)
    count = np.zeros(n)
    for theta in thetas:
        mask = _whole_cycle_mask(theta)
        unit = np.where(mask, np.exp(1j * theta), 0.0)   # masked samples contribute nothing
        base = np.exp(1j * theta)
        power = unit
        for k in range(order):
            moments[k] += power.sum(axis=0)
            power = power * base
        count += mask.sum(axis=0)
    moments /= count
    # d phi / d theta = 1 + sum 2 (C_k cos k theta + S_k sin k theta); its
    # zero-mean antiderivative is the periodic correction.
    return [FourierSeries.from_cos_sin(0.0, 2.0 * moments[:, c].real, 2.0 * moments[:, c].imag).integral()
            for c in range(n)]


def _apply_corrections(theta: np.ndarray, corrections: list[FourierSeries]) -> np.ndarray:
    """``theta + correction_c(theta)`` for each column of ``theta`` (T, n).

    Evaluates ``sum_k a_k cos k theta + b_k sin k theta = Re sum_k (a_k - i
    b_k) exp(i k theta)`` for all columns at once (loop over harmonics only).
    """
    order = max(c.order for c in corrections)
    coef = np.zeros((order, len(corrections)), dtype=complex)
    mean = np.zeros(len(corrections))
    for c, corr in enumerate(corrections):
        coef[: corr.order, c] = corr.cos[:, 0] - 1j * corr.sin[:, 0]
        mean[c] = corr.mean[0]
    base = np.exp(1j * theta)
    power = base
    total = np.zeros(theta.shape, dtype=complex)
    for k in range(order):
        total += coef[k] * power
        power = power * base
    return theta + mean + total.real


def _channel_cycles(zs: list[np.ndarray]) -> np.ndarray:
    """First-pass cycle counts (trials, n): total advance / 2 pi of each channel's plain protophase.

    Each z-scored trial is linearly detrended and its plain Hilbert
    protophases' total advance counts the cycles each channel winds (the
    paper's protophase, which for a channel dominated by its second harmonic
    winds twice per cycle).
    """
    out = np.zeros((len(zs), zs[0].shape[1]))
    for i, z in enumerate(zs):
        th = _protophases(detrend(z, axis=0), None)
        out[i] = (th[-1] - th[0]) / TWO_PI
    return out
