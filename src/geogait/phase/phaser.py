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

Assumptions: within a trial, samples are uniformly spaced in time (no time
argument is taken; the phase rate is per sample), trials of one fit come
from the same oscillator sampled at the same rate, and every channel is
phase-locked to the rhythm (winds once per cycle around its mean).
"""

from __future__ import annotations

import numbers
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.fft import next_fast_len
from scipy.signal import butter, detrend, sosfiltfilt

from geogait.errors import GeogaitError, NotFittedError
from geogait.data.fileio import FileFormatError, check_kind, state_array, state_value
from geogait.phase.fourier import FourierSeries

__all__ = ["Phaser", "PhaserError", "PhaserNotFittedError", "PHASER_MIN_CYCLES", "PhasePeriodWarning",
           "PhaseHarmonicWarning", "FundamentalReport", "fundamental_check"]

TWO_PI = 2.0 * np.pi

#: fewest samples a trial may have (fit and phase)
MIN_SAMPLES = 16
#: fewest samples per cycle for the Hilbert protophase to mean anything
MIN_SAMPLES_PER_CYCLE = 6
#: length of the periodic extension on each side of a record, in periods
PAD_PERIODS = 3.0
#: records shorter than this many periods get a warning from Phaser.phase
SHORT_RECORD_PERIODS = 1.5
#: the section events must agree in phase: smallest resultant length allowed
MIN_SECTION_COHERENCE = 0.5
#: fewest cycles a Phaser fit accepts (the default ``min_cycles``): with fewer, the ``2 * order``
#: density coefficients of the corrections and the section offsets are too noisy to improve on the
#: raw protophase (see :class:`Phaser`); the one minimum-cycles rule of phase estimation, which the
#: optimizer also applies to its trials
PHASER_MIN_CYCLES = 7
#: upper edge of the reference band of the adaptive high-pass, in multiples of the high-pass corner
#: (:func:`_slow_band_floor`): the band just above the corner, below the fundamental's main lobe;
#: with the default corner 0.3 it spans 0.3-0.6 of the fundamental (``benchmarks/phaser_hopf.py``)
HIGHPASS_REFERENCE_BAND = 2.0
#: exponent of the floor ``rho ** p`` of the adaptive high-pass (:func:`_slow_band_floor`). Measured by
#: ``benchmarks/phaser_hopf.py``: on the noisy shape driver p = 1 leaves floors of 0.03-0.6 and costs
#: 7 % of its accuracy, p = 2 costs none (0.0142 vs 0.0139 rad, 3-link) while the Hopf records, whose
#: share is ~1, keep their whole slow band either way
HIGHPASS_FLOOR_POWER = 2
#: cut-off of the low-pass that keeps the fundamental of a channel running at a harmonic of
#: ``expected_period``, in multiples of the fundamental frequency: halfway between the fundamental
#: and its second harmonic
FUNDAMENTAL_LOWPASS = 1.5
#: exponent of that low-pass gain ``1 / (1 + (f / f_l)^p)``: gain 0.998 at the fundamental and 0.01
#: at the second harmonic, so a second harmonic five times stronger than the fundamental is left at
#: a twentieth of it
FUNDAMENTAL_LOWPASS_POWER = 16
#: a channel whose protophase completes at least this factor more (or fewer) cycles than the phase
#: runs at a different harmonic (:func:`fundamental_check`): between 1:1 and 2:1 (2^0.68), far
#: above the few per cent by which noise-driven phase slips change a count
HARMONIC_RATIO = 1.6
#: least share of a harmonic channel's power at the fundamental (:func:`_fundamental_concentration`) for it
#: to join the combination after its low-pass: a figure-eight joint at 2x alone has 0.002-0.013 (noisy
#: driver, three seeds), a knee with a fundamental a quarter of its second harmonic 0.058
#: (``tests/test_recording.py``'s biped); 0.03 is an amplitude ratio of about 1/6
MIN_FUNDAMENTAL_SHARE = 0.03
#: ``expected_period`` and the data's own period "agree" within this factor either way
PERIOD_TOLERANCE = 1.25


class PhaserError(GeogaitError, ValueError):
    """Bad input to, or a failed fit of, :class:`Phaser` (a ``ValueError``)."""


class PhasePeriodWarning(UserWarning):
    """The period Phaser used disagrees with ``expected_period`` or with some channels' own rate."""


class PhaseHarmonicWarning(PhasePeriodWarning):
    """The phase runs at a harmonic (or subharmonic) of what some channels show (:func:`fundamental_check`).

    The case it is for: on human walking, knee angles flex twice per stride;
    when they dominate the combination the phase advances once per *step*
    (twice per stride) while the hip angles wind once per stride.
    """


class PhaserNotFittedError(NotFittedError, PhaserError):
    """A :class:`Phaser` was used before :meth:`Phaser.fit`.

    Both the package's one "not fitted" error (:class:`geogait.errors.NotFittedError`)
    and a :class:`PhaserError`, so either ``except`` catches it.
    """


# ---------------------------------------------------------------------------
# the algorithm's steps (array in, array out; no validation here)
# ---------------------------------------------------------------------------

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


def _periodogram(z: np.ndarray) -> np.ndarray:
    """Hann-windowed periodogram (T // 2 + 1, n) of the mean-removed columns of ``z`` (T, n)."""
    window = np.hanning(z.shape[0])[:, None]
    return np.abs(np.fft.rfft((z - z.mean(axis=0)) * window, axis=0)) ** 2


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


def _section_events(x: np.ndarray, level: float, direction: str) -> np.ndarray:
    """Fractional sample indices where the signal ``x`` (T,) crosses ``level``."""
    below = x < level
    if direction == "up":
        k = np.flatnonzero(below[:-1] & ~below[1:])
    else:
        k = np.flatnonzero(~below[:-1] & below[1:])
    a, b = x[k], x[k + 1]
    return k + (level - a) / (b - a)


def _at_events(phi: np.ndarray, events: np.ndarray) -> np.ndarray:
    """Linear interpolation of unwrapped phases ``phi`` (T, ...) at fractional indices."""
    k = np.minimum(np.floor(events).astype(int), phi.shape[0] - 2)
    f = (events - k).reshape((-1,) + (1,) * (phi.ndim - 1))
    return (1 - f) * phi[k] + f * phi[k + 1]


def _circular_mean(angles: np.ndarray, axis=0) -> tuple[np.ndarray, np.ndarray]:
    """Circular mean and resultant length of ``angles`` along ``axis``."""
    resultant = np.mean(np.exp(1j * angles), axis=axis)
    return np.angle(resultant), np.abs(resultant)


def _channel_weights(phi: np.ndarray) -> np.ndarray:
    """Inverse noise weights (n,) of the aligned channel phases ``phi`` (N, n).

    The consensus phase is the angle of the sum of the channels' phasors. A
    channel whose phase has noise of variance ``v`` around the consensus has
    a phasor resultant ``rho = |<exp(i (phi_c - consensus))>| ~ 1 - v / 2``,
    so ``1 - rho^2 ~ v`` estimates its noise variance (the unique variance of
    the channel's phasor in a one-factor model); the weight is
    ``1 / sqrt(1 - rho^2)`` (floored at a variance of 1e-6). Scaling the
    phasor columns by these weights before the principal component analysis
    makes the principal plane weigh each channel by the inverse of its noise
    variance, the diagonal form of the paper's use of the noise covariance to
    combine oscillators.
    """
    consensus = np.angle(np.exp(1j * phi).sum(axis=1))
    rho = np.abs(np.mean(np.exp(1j * (phi - consensus[:, None])), axis=0))
    return 1.0 / np.sqrt(np.maximum(1.0 - rho**2, 1e-6))


def _combine(phasors: np.ndarray, mean: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Angle of the phasors (T, 2n) projected on the principal plane ``axes`` (2n, 2)."""
    p = (phasors - mean) @ axes
    return np.unwrap(np.arctan2(p[:, 1], p[:, 0]))


def _phasors(phi: np.ndarray) -> np.ndarray:
    """Phasor matrix ``[cos phi_1 .. cos phi_n, sin phi_1 .. sin phi_n]`` (T, 2n)."""
    return np.concatenate([np.cos(phi), np.sin(phi)], axis=1)


def _principal_plane(phasors: list[np.ndarray], weights: np.ndarray):
    """Step 5: centre (2n,), projection (2n, 2) and combined protophases of the phasors.

    The phasor columns of channel ``c`` are scaled by ``weights[c]``; the two
    leading eigenvectors of the covariance of the scaled, centred phasors
    (pooled over trials) span the principal plane. The projection folds the
    scaling in (``(phasors - centre) @ projection``) and is oriented so that
    the combined protophase increases with time.
    """
    allp = np.concatenate(phasors, axis=0)
    centre = allp.mean(axis=0)
    w = np.tile(weights, 2)
    scaled = (allp - centre) * w
    _, evecs = np.linalg.eigh(scaled.T @ scaled / scaled.shape[0])
    axes = w[:, None] * evecs[:, ::-1][:, :2]
    psis = [_combine(p, centre, axes) for p in phasors]
    if sum(ps[-1] - ps[0] for ps in psis) < 0:
        axes[:, 1] *= -1
        psis = [_combine(p, centre, axes) for p in phasors]
    return centre, axes, psis


# ---------------------------------------------------------------------------
# the estimator
# ---------------------------------------------------------------------------

class Phaser:
    """The Phaser phase estimator (Revzen & Guckenheimer 2008); see the module docstring.

    Configure, :meth:`fit` to training trials, then evaluate :meth:`phase`
    on the training trials or on new data with the same channels::

        phaser = Phaser(section_channel=0).fit([trial_a, trial_b])
        phi = phaser.phase(trial_c)          # (T,) unwrapped phase, radians

    Parameters (keyword-only)
    -------------------------
    order : int, default 10
        Order of the Fourier-series corrections (steps 3 and 6). Ten harmonics
        undo the protophase distortion of strongly non-sinusoidal channels
        (on a noise-free cycle, the residual of e.g. ``x**3 + y/2`` drops from
        0.05 rad at order 5 to 0.007 rad at order 10), while with the 7+
        cycles of ~100 samples that Phaser expects the 20 density
        coefficients stay well determined; the statistical error of the
        correction grows only slowly with the order.
    section_channel : int, default 0
        Column whose crossings of ``section_level`` define the Poincaré
        section (zero phase). It must cross the level once per cycle.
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
        The period of one full cycle (e.g. one stride), in samples, when it
        is known; ``None`` = estimate it from the data (the median of the
        channels' cycle counts). Channels whose protophase winds at least
        :data:`HARMONIC_RATIO` times per expected period (a knee that flexes
        twice per stride) are low-pass filtered to their fundamental before
        the Hilbert transform (``harmonic_channels``), so that every channel
        winds once per cycle as the paper's combination assumes and the
        phase advances once per full cycle. The period used is refined to
        the channels that run within :data:`PERIOD_TOLERANCE` of it; when
        none do, it is used as given and :class:`PhasePeriodWarning` says so.

    Attributes (set by :meth:`fit`)
    -------------------------------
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

    def __init__(self, *, order: int = 10, section_channel: int = 0,
                 section_direction: str = "up", section_level: float | None = None,
                 lowpass: float | None = 2.0, highpass: float | None = 0.3,
                 weighted: bool = True, min_cycles: float = PHASER_MIN_CYCLES,
                 expected_period: float | None = None, adaptive_highpass: bool = True):
        if isinstance(order, bool) or not isinstance(order, numbers.Integral) or order < 1:
            raise PhaserError(f"Phaser: order must be an integer >= 1, got {order!r}")
        if (isinstance(section_channel, bool) or not isinstance(section_channel, numbers.Integral)
                or section_channel < 0):
            raise PhaserError(
                f"Phaser: section_channel must be a non-negative integer (a column index), "
                f"got {section_channel!r}")
        if section_direction not in ("up", "down"):
            raise PhaserError(
                f"Phaser: section_direction must be 'up' or 'down', got {section_direction!r}")
        if section_level is not None and not (isinstance(section_level, numbers.Real)
                                              and np.isfinite(section_level)):
            raise PhaserError(
                f"Phaser: section_level must be a finite number or None, got {section_level!r}")
        if lowpass is not None and not (isinstance(lowpass, numbers.Real) and np.isfinite(lowpass)
                                        and lowpass > 0):
            raise PhaserError(
                f"Phaser: lowpass must be a positive multiple of the fundamental frequency "
                f"or None, got {lowpass!r}")
        if highpass is not None and not (isinstance(highpass, numbers.Real) and np.isfinite(highpass)
                                         and 0 < highpass < 1):
            raise PhaserError(
                f"Phaser: highpass must be a fraction of the fundamental frequency in (0, 1) "
                f"or None, got {highpass!r}")
        if not isinstance(weighted, (bool, np.bool_)):
            raise PhaserError(f"Phaser: weighted must be True or False, got {weighted!r}")
        if not (isinstance(min_cycles, numbers.Real) and np.isfinite(min_cycles) and min_cycles >= 1):
            raise PhaserError(f"Phaser: min_cycles must be a number >= 1, got {min_cycles!r}")
        if expected_period is not None and (isinstance(expected_period, bool) or not (
                isinstance(expected_period, numbers.Real) and np.isfinite(expected_period)
                and expected_period >= MIN_SAMPLES_PER_CYCLE)):
            raise PhaserError(
                f"Phaser: expected_period must be a number of samples per cycle >= {MIN_SAMPLES_PER_CYCLE} "
                f"or None (estimate it from the data), got {expected_period!r}")
        if not isinstance(adaptive_highpass, (bool, np.bool_)):
            raise PhaserError(f"Phaser: adaptive_highpass must be True or False, got {adaptive_highpass!r}")
        self.order = int(order)
        self.section_channel = int(section_channel)
        self.section_direction = section_direction
        self.section_level = None if section_level is None else float(section_level)
        self.lowpass = None if lowpass is None else float(lowpass)
        self.highpass = None if highpass is None else float(highpass)
        self.weighted = bool(weighted)
        self.min_cycles = float(min_cycles)
        self.expected_period = None if expected_period is None else float(expected_period)
        self.adaptive_highpass = bool(adaptive_highpass)
        # fitted state
        self.n_channels: int | None = None
        self.cycles_seen: float | None = None
        self.samples_per_cycle: float | None = None
        self.mean = self.scale = None
        self.channel_corrections = self.channel_offsets = None
        self.principal_mean = self.principal_axes = self.channel_weights = None
        self.correction: FourierSeries | None = None
        self.offset: float | None = None
        self.section_events: int | None = None
        self.highpass_floor = self.harmonic_channels = None
        self.channel_cycles: np.ndarray | None = None

    def __repr__(self):
        return (f"Phaser(order={self.order}, section_channel={self.section_channel}, "
                f"section_direction={self.section_direction!r}, section_level={self.section_level!r}, "
                f"lowpass={self.lowpass!r}, highpass={self.highpass!r}, weighted={self.weighted!r}, "
                f"min_cycles={self.min_cycles!r}, expected_period={self.expected_period!r}, "
                f"adaptive_highpass={self.adaptive_highpass!r})")

    # -- input checking -----------------------------------------------------
    def _check_trials(self, trials, who: str, n_channels: int | None):
        """Return (list of float arrays (T_i, n), was_single)."""
        single = isinstance(trials, np.ndarray) or (
            isinstance(trials, (list, tuple)) and len(trials) > 0
            and all(isinstance(v, numbers.Real) for v in trials))
        items = [trials] if single else list(trials) if isinstance(trials, (list, tuple)) else None
        if items is None:
            raise PhaserError(
                f"Phaser.{who}: expected an array (T, n) or a list of such arrays, "
                f"got {type(trials).__name__}")
        if len(items) == 0:
            raise PhaserError(f"Phaser.{who}: got an empty list of trials; give at least one (T, n) array")
        out = []
        for i, x in enumerate(items):
            x = np.asarray(x, dtype=float)
            if x.ndim == 1:
                x = x[:, None]
            if x.ndim != 2:
                raise PhaserError(
                    f"Phaser.{who}: trial {i} has shape {x.shape}; expected (T, n) with time first "
                    "(pass several trials as a list of (T_i, n) arrays)")
            bad = ~np.isfinite(x)
            if bad.any():
                t, c = np.argwhere(bad)[0]
                raise PhaserError(
                    f"Phaser.{who}: trial {i} contains NaN or inf (first at sample {t}, channel {c}); "
                    "remove or interpolate the bad samples first")
            if x.shape[0] < MIN_SAMPLES:
                raise PhaserError(
                    f"Phaser.{who}: trial {i} has only {x.shape[0]} samples; at least {MIN_SAMPLES} "
                    "are needed (give longer trials)")
            expected = n_channels if n_channels is not None else out[0].shape[1] if out else None
            if expected is not None and x.shape[1] != expected:
                origin = "the fitted Phaser has" if n_channels is not None else "trial 0 has"
                raise PhaserError(
                    f"Phaser.{who}: trial {i} has {x.shape[1]} channels but {origin} {expected}; "
                    "every trial must have the same channels (columns)")
            out.append(x)
        return out, single

    def _require_fitted(self, who: str):
        if self.correction is None:
            raise PhaserNotFittedError(f"Phaser.{who}: this Phaser is not fitted yet; call fit(trials) first")

    # -- state protocol (geogait.data.fileio) ----------------------------------------
    _CONFIG = ("order", "section_channel", "section_direction", "section_level", "lowpass", "highpass",
               "weighted", "min_cycles", "expected_period", "adaptive_highpass")
    #: values of configuration entries that states written before the entry existed lack: what the
    #: estimator then did (no expected period; the full high-pass gain on every channel)
    _LEGACY_CONFIG = {"expected_period": None, "adaptive_highpass": False}

    def to_state(self) -> dict:
        """Configuration and (when fitted) everything :meth:`phase` needs, as a state dict.

        For :func:`geogait.data.fileio.save_state`; :meth:`from_state` rebuilds a
        Phaser whose :meth:`phase` and :meth:`channel_phases` are
        bit-identical to this one's.
        """
        state = {"kind": "Phaser", "config": {name: getattr(self, name) for name in self._CONFIG},
                 "fitted": self.correction is not None}
        if self.correction is not None:
            state.update(
                n_channels=self.n_channels, cycles_seen=self.cycles_seen,
                samples_per_cycle=self.samples_per_cycle, mean=self.mean, scale=self.scale,
                channel_corrections=np.stack([c.coef[:, 0] for c in self.channel_corrections]),
                channel_offsets=self.channel_offsets, principal_mean=self.principal_mean,
                principal_axes=self.principal_axes, channel_weights=self.channel_weights,
                correction=self.correction.to_state(), offset=self.offset, section_events=self.section_events,
                highpass_floor=self.highpass_floor, harmonic_channels=self.harmonic_channels,
                channel_cycles=self.channel_cycles)
        return state

    @classmethod
    def from_state(cls, state) -> "Phaser":
        """Rebuild a Phaser from :meth:`to_state`; a malformed state raises ``FileFormatError``.

        The configuration is re-validated by the constructor; the fitted
        arrays are checked for dtype, finiteness and consistent shapes
        (``n`` channels: ``mean``, ``scale``, ``channel_offsets``,
        ``channel_weights`` (n,), ``principal_mean`` (2n,), ``principal_axes``
        (2n, 2), ``channel_corrections`` (n, 2K+1)). States written before an
        entry existed still load: a missing configuration entry takes its
        value in :attr:`_LEGACY_CONFIG`, a missing ``highpass_floor`` is all
        zeros (the full high-pass), missing ``harmonic_channels`` are none,
        and missing ``channel_cycles`` are unknown (``None``), so the phase is
        the one the state was written with.
        """
        what = "Phaser.from_state"
        check_kind(state, "Phaser")
        config = state_value(state, "config", dict, what=what)
        unknown = set(config) - set(cls._CONFIG)
        if unknown:
            raise FileFormatError(f"{what}: unknown configuration entries {sorted(unknown)}")
        try:
            phaser = cls(**{**cls._LEGACY_CONFIG, **config})
        except PhaserError as exc:
            raise FileFormatError(f"{what}: invalid configuration: {exc}") from None
        if not state_value(state, "fitted", bool, what=what):
            return phaser
        n = state_value(state, "n_channels", int, what=what)
        if n < 1:
            raise FileFormatError(f"{what}: 'n_channels' must be >= 1, got {n}")
        vec = {key: state_array(state, key, what=what, shape=(n,))
               for key in ("mean", "scale", "channel_offsets", "channel_weights")}
        if not np.all(vec["scale"] > 0):
            raise FileFormatError(f"{what}: 'scale' must be positive")
        corrections = state_array(state, "channel_corrections", what=what, shape=(n, None))
        if corrections.shape[1] % 2 != 1:
            raise FileFormatError(f"{what}: 'channel_corrections' has shape {corrections.shape}; "
                                  "expected (n, 2K+1)")
        phaser.n_channels = n
        phaser.cycles_seen = state_value(state, "cycles_seen", float, what=what)
        phaser.samples_per_cycle = state_value(state, "samples_per_cycle", float, what=what)
        if not phaser.samples_per_cycle > 0:
            raise FileFormatError(f"{what}: 'samples_per_cycle' must be positive")
        phaser.mean, phaser.scale = vec["mean"], vec["scale"]
        phaser.channel_corrections = [FourierSeries(c) for c in corrections]
        phaser.channel_offsets = vec["channel_offsets"]
        phaser.principal_mean = state_array(state, "principal_mean", what=what, shape=(2 * n,))
        phaser.principal_axes = state_array(state, "principal_axes", what=what, shape=(2 * n, 2))
        phaser.channel_weights = vec["channel_weights"]
        correction = FourierSeries.from_state(state.get("correction"))
        if correction.dim != 1:
            raise FileFormatError(f"{what}: 'correction' must be a scalar series, got dimension {correction.dim}")
        phaser.correction = correction
        phaser.offset = state_value(state, "offset", float, what=what)
        phaser.section_events = state_value(state, "section_events", int, what=what)
        floor = state_array(state, "highpass_floor", what=what, shape=(n,), optional=True)
        phaser.highpass_floor = np.zeros(n) if floor is None else floor
        if not np.all((phaser.highpass_floor >= 0) & (phaser.highpass_floor <= 1)):
            raise FileFormatError(f"{what}: 'highpass_floor' must lie in [0, 1]")
        harmonic = state_array(state, "harmonic_channels", what=what, kind="b", shape=(n,), optional=True)
        phaser.harmonic_channels = np.zeros(n, dtype=bool) if harmonic is None else harmonic
        phaser.channel_cycles = state_array(state, "channel_cycles", what=what, shape=(n,), optional=True)
        return phaser

    # -- fitting ------------------------------------------------------------
    def fit(self, trials) -> "Phaser":
        """Fit the estimator to ``trials`` and return ``self``.

        ``trials`` is one array (T, n) or a list of arrays (T_i, n) whose
        lengths may differ; a 1-D array is one channel. Samples are assumed
        uniformly spaced in time within each trial, at the same rate in all
        trials. Raises :class:`PhaserError` for non-finite data, mismatched
        channels, too few samples or cycles, channels that do not oscillate
        and a section that is never crossed (or crossed at inconsistent
        phases). Warns with :class:`PhaseHarmonicWarning` when the fitted
        phase runs at twice (or half) the rate some channels wind at
        (:func:`fundamental_check` on the training data), and with
        :class:`PhasePeriodWarning` when no channel runs at
        ``expected_period``.
        """
        xs, _ = self._check_trials(trials, "fit", None)
        n = xs[0].shape[1]
        if self.section_channel >= n:
            raise PhaserError(
                f"Phaser.fit: section_channel={self.section_channel} is out of range for data with "
                f"{n} channels; choose a column index between 0 and {n - 1}")
        mean, scale = self._zscoring(xs)                                      # step 1
        zs = [(x - mean) / scale for x in xs]
        cycles = _channel_cycles(zs)
        period, harmonic = self._mean_period(zs, cycles)
        floor = (_slow_band_floor(zs, period, self.highpass) if self.adaptive_highpass and self.highpass
                 else np.zeros(n))
        analytic = [_analytic_signal(z, period, self.highpass, floor, harmonic) for z in zs]
        thetas = [np.unwrap(np.angle(a), axis=0) for a in analytic]           # step 2
        channel_corrections = _fit_corrections(thetas, self.order)            # step 3
        phis = [_apply_corrections(th, channel_corrections) for th in thetas]
        events = self._section_crossings(zs, analytic, harmonic, mean, scale, period)  # step 4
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
                f"Phaser.fit: the section channel {self.section_channel} crosses the section at "
                f"inconsistent phases (resultant length {coherence:.2f} of the phases at its "
                f"{at.size} crossings); it must cross the level once per cycle: choose another "
                "section_channel or section_level")

        self.n_channels = n
        self.samples_per_cycle = float(period)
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
        report = _fundamental_report(self, self.channel_cycles, self.cycles_seen,
                                     sum(z.shape[0] - 1 for z in zs), zs)
        if not report.ok:
            warnings.warn(f"Phaser.fit: {report.message}", PhaseHarmonicWarning, stacklevel=2)
        return self

    def _zscoring(self, xs):
        """Step 1: pooled mean and standard deviation (n,) of every channel."""
        pooled = np.concatenate(xs, axis=0)
        mean = pooled.mean(axis=0)
        scale = pooled.std(axis=0)
        flat = ~(scale > 1e-10 * np.maximum(np.abs(mean), np.finfo(float).tiny))
        if flat.any():
            c = int(np.flatnonzero(flat)[0])
            raise PhaserError(
                f"Phaser.fit: channel {c} does not oscillate (zero or near-zero variance: "
                f"std {scale[c]:.3g} about mean {mean[c]:.6g}); drop that channel")
        return mean, scale

    def _mean_period(self, zs, cycles) -> tuple[float, np.ndarray]:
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
        """
        samples = np.array([z.shape[0] - 1 for z in zs], dtype=float)
        total = cycles.sum(axis=0)
        n = total.size
        if self.expected_period is None:
            harmonic = np.zeros(n, dtype=bool)
            typical = float(np.median(total))
            reference = np.median(cycles, axis=1, keepdims=True)
            against = "the channels' median"
        else:
            expected = samples.sum() / self.expected_period
            ratio = total / expected
            dominant = _dominant_multiple(zs, self.expected_period)
            harmonic = (ratio >= HARMONIC_RATIO) & (dominant > 1)
            agree = ~harmonic & (dominant == 1)
            if agree.any():
                typical = samples.sum() / _peak_period(zs, self.expected_period, agree)
            else:
                typical = expected
                warnings.warn(
                    f"Phaser.fit: no channel runs at expected_period={self.expected_period:g} samples "
                    f"(channels complete {np.array2string(ratio, precision=2)} times the {expected:.1f} "
                    f"cycles it implies; the data's own estimate is {samples.sum() / np.median(total):.1f} "
                    "samples per cycle); the expected period is used as given"
                    + (f", and channels {np.flatnonzero(harmonic).tolist()} are low-pass filtered to it"
                       if harmonic.any() else ""), PhasePeriodWarning, stacklevel=3)
            reference = (samples / self.expected_period)[:, None]
            against = f"the {self.expected_period:g}-sample expected period's"
        if typical < self.min_cycles:
            raise PhaserError(
                f"Phaser.fit: the training data hold only about {typical:.1f} cycles but Phaser needs "
                f"at least min_cycles={self.min_cycles:g}; record more or longer trials (or lower "
                "min_cycles, at the cost of accuracy)")
        lazy = np.argwhere(cycles < 0.5 * reference)
        if lazy.size:
            i, c = lazy[0]
            hint = ("" if self.expected_period is not None else
                    "; if the other channels run at a multiple of its rate (e.g. knees that flex twice per "
                    "stride while hips swing once), pass expected_period=<its period in samples> instead")
            raise PhaserError(
                f"Phaser.fit: channel {c} does not oscillate with the others in trial {i} (its "
                f"protophase completes {cycles[i, c]:.1f} cycles while {against} is "
                f"{float(reference[i, 0]):.1f}); drop or fix that channel{hint}")
        period = samples.sum() / typical
        if period < MIN_SAMPLES_PER_CYCLE:
            raise PhaserError(
                f"Phaser.fit: only {period:.1f} samples per cycle; Phaser needs at least "
                f"{MIN_SAMPLES_PER_CYCLE} (sample faster)")
        return period, harmonic

    def _section_crossings(self, zs, analytic, harmonic, mean, scale, period) -> list[np.ndarray]:
        """Step 4: fractional sample indices of the section events, per trial.

        A section channel that runs at a harmonic of ``expected_period`` is
        read through the real part of its band-limited analytic signal
        (its fundamental alone, which crosses the level once per cycle)
        instead of the Butterworth low-pass.
        """
        sc = self.section_channel
        level = 0.0 if self.section_level is None else (self.section_level - mean[sc]) / scale[sc]
        sos = None
        if self.lowpass is not None and 2.0 * self.lowpass / period < 0.95:  # cut-off below Nyquist
            sos = butter(2, 2.0 * self.lowpass / period, output="sos")
        events = []
        for z, a in zip(zs, analytic):
            x = z[:, sc]
            if harmonic[sc]:
                x = a[:, sc].real
            elif sos is not None and x.size > 3 * (2 * sos.shape[0] + 1):
                x = sosfiltfilt(sos, x)
            events.append(_section_events(x, level, self.section_direction))
        if sum(e.size for e in events) == 0:
            lo = min(z[:, sc].min() for z in zs) * scale[sc] + mean[sc]
            hi = max(z[:, sc].max() for z in zs) * scale[sc] + mean[sc]
            raise PhaserError(
                f"Phaser.fit: section channel {sc} never crosses section_level="
                f"{level * scale[sc] + mean[sc]:.6g} ({self.section_direction}) in any trial; "
                f"choose a level inside its range [{lo:.6g}, {hi:.6g}] or another section_channel")
        return events

    # -- evaluation ---------------------------------------------------------
    def channel_phases(self, data, *, corrected: bool = True):
        """Per-channel phases (T, n) of ``data`` (or a list of them).

        ``corrected=True``: the Fourier-corrected, section-aligned channel
        phases of steps 3–4; ``corrected=False``: the raw Hilbert protophases
        of step 2 (same z-scoring and edge handling). Useful for diagnosing a
        channel; :meth:`phase` combines them.
        """
        self._require_fitted("channel_phases")
        xs, single = self._check_trials(data, "channel_phases", self.n_channels)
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
        (uniformly sampled at the training rate). It uses the fitted
        z-scoring, corrections, principal plane and zero; only the Hilbert
        transform is computed per trial. The phase increases by 2 pi per
        cycle and is 0 (mod 2 pi), on average, at the section crossings.
        Records shorter than about 1.5 periods cannot be phased accurately by
        a Hilbert transform; they raise a ``UserWarning``.
        """
        self._require_fitted("phase")
        xs, single = self._check_trials(data, "phase", self.n_channels)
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
        """:meth:`fit` on ``trials``, then their :meth:`phase`."""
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
        """
        if options.get("expected_period") is not None:
            return cls(**options).fit(trials)
        first = cls(**options)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", PhasePeriodWarning)
                first.fit(trials)
        except PhaserError as exc:
            fix = cls._fix_from_channel_cycles(first, trials)
            if fix is None:
                raise
            try:
                return cls(**{**options, **fix}).fit(trials)
            except PhaserError:
                raise exc from None
        report = fundamental_check(trials, first)
        if report.ok:
            return first
        return cls(**{**options, **report.fix_options}).fit(trials)

    @staticmethod
    def _fix_from_channel_cycles(phaser: "Phaser", trials) -> dict | None:
        """``fix_options`` from the channels' own cycle counts, or ``None`` when no harmonic pattern shows.

        The slowest channels (within :data:`PERIOD_TOLERANCE` of the smallest
        count) are taken to run at the fundamental when every other channel
        completes about an integer multiple (2, 3, ...; within 20 %) of their
        cycles and at least one completes :data:`HARMONIC_RATIO` times as many.
        """
        xs, _ = phaser._check_trials(trials, "fit_fundamental", None)
        if phaser.section_channel >= xs[0].shape[1]:
            return None
        pooled = np.concatenate(xs, axis=0)
        scale = pooled.std(axis=0)
        if not np.all(scale > 0):
            return None
        zs = [(x - pooled.mean(axis=0)) / scale for x in xs]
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
        section = phaser.section_channel
        if not fundamental[section]:
            score = np.where(fundamental, _fundamental_concentration(zs, period), -np.inf)
            section = int(np.argmax(score))
        return {"expected_period": period, "section_channel": section}


# ---------------------------------------------------------------------------
# which harmonic is the fundamental?
# ---------------------------------------------------------------------------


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
        Period (samples) of each channel's spectral peak.
    channel_cycles : ndarray (n,)
        Cycles each channel's plain protophase completes (for information;
        noisy channels slip extra turns, so the decision uses the spectra).
    ratios : ndarray (n,)
        ``phase_period / channel_periods``: channel cycles per phase cycle.
    fundamental_channels : tuple of int
        Channels at the lowest rate any channel shows (within :data:`PERIOD_TOLERANCE`).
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
        The fundamental period: that of the fundamental channels, which a
        phase advancing once per full cycle (stride) must have.
    suggested_section : int
        A section channel at the fundamental: the Phaser's own section
        channel when it is one, else the fundamental channel with the
        largest share of its power there.
    message : str
        What is wrong and how to fix it (empty when :attr:`ok`).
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

    @property
    def ok(self) -> bool:
        """All channels (but the expected harmonics) run at one rate, and the phase runs at it."""
        return not self.message

    @property
    def fix_options(self) -> dict:
        """Phaser options that make the phase run once per ``suggested_period``.

        ``{"expected_period": ..., "section_channel": ...}``: with them the
        channels at a harmonic are low-passed to the fundamental and the
        section sits on a channel that crosses it once per cycle.
        """
        return {"expected_period": float(self.suggested_period), "section_channel": int(self.suggested_section)}


def _fundamental_report(phaser: "Phaser", channel_cycles: np.ndarray, phase_cycles: float, samples: float,
                        zs: list[np.ndarray]) -> FundamentalReport:
    """Build the :class:`FundamentalReport` of a fitted ``phaser`` (see :func:`fundamental_check`)."""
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
    expected = (phaser.harmonic_channels if phaser.harmonic_channels is not None else np.zeros(n, bool)).copy()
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
    section = phaser.section_channel
    if not fundamental[section]:
        score = np.where(fundamental, _fundamental_concentration(zs, suggested), -np.inf)
        section = int(np.argmax(score))
    as_tuple = lambda mask: tuple(np.flatnonzero(mask).tolist())  # noqa: E731
    phase_at_fundamental = abs(np.log(phase_period / suggested)) <= np.log(PERIOD_TOLERANCE)
    fix = f"Phaser(expected_period={suggested:.1f}, section_channel={section})"
    listed = ", ".join(f"{p:.1f}" for p in candidates)
    fund_list, harm_list = as_tuple(fundamental), as_tuple(harmonic)
    if phase_at_fundamental and not harmonic.any():
        message = ""
    elif not phase_at_fundamental and phase_period < suggested:
        what = ("runs at a harmonic of the true cycle (once per step instead of once per stride)"
                if slow.any() else "mixes channels at different harmonics (it is bent between them)")
        message = (
            f"the phase completes {phase_cycles:.1f} cycles ({phase_period:.1f} samples each) but channels "
            f"{list(fund_list)} run at a period of {suggested:.1f} samples (their spectral peak; "
            f"{phase_period / suggested:.2f} of their cycles per phase cycle): the phase probably {what}; "
            f"candidate periods {listed} samples. To phase once per {suggested:.1f}-sample cycle use "
            f"Phaser.fit_fundamental(trials) or {fix}")
    elif not harmonic.any():  # the phase runs slower than every channel: at a subharmonic
        message = (
            f"the phase completes {phase_cycles:.1f} cycles ({phase_period:.1f} samples each) but every channel "
            f"runs at a period of about {suggested:.1f} samples: the phase probably runs at a subharmonic "
            f"(it skips cycles); candidate periods {listed} samples. To phase once per {suggested:.1f}-sample "
            f"cycle use {fix}")
    else:
        message = (
            f"channels {list(harm_list)} run at {float(np.median(multiple[harmonic])):.1f}x the rate of channels "
            f"{list(fund_list)} (periods {float(np.median(periods[harmonic])):.1f} and {suggested:.1f} samples) "
            f"and the phase has {phase_period:.1f} samples per cycle; candidate periods {listed} samples. If "
            f"the {suggested:.1f}-sample cycle is the true one (e.g. knees that flex twice per stride), say so "
            f"with {fix} (or Phaser.fit_fundamental(trials)), which low-passes those channels to the "
            "fundamental")
    return FundamentalReport(phase_cycles, phase_period, periods, channel_cycles, ratios, fund_list, harm_list,
                             as_tuple(expected), as_tuple(slow), as_tuple(fast), candidates, float(suggested),
                             int(section), message)


def fundamental_check(trials, phaser: "Phaser", *, warn: bool = False) -> FundamentalReport:
    """Check that the fitted ``phaser`` advances once per cycle of every channel on ``trials``.

    ``trials`` are the data the phaser was fitted to (or new data with the
    same channels): one array (T, n) or a list of them. Each channel's rate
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
    or :meth:`Phaser.fit_fundamental`.
    """
    if not isinstance(phaser, Phaser):
        raise PhaserError(f"fundamental_check: phaser must be a fitted Phaser, got {type(phaser).__name__}")
    phaser._require_fitted("fundamental_check")
    xs, _ = phaser._check_trials(trials, "fundamental_check", phaser.n_channels)
    zs = [(x - phaser.mean) / phaser.scale for x in xs]
    channel_cycles = _channel_cycles(zs).sum(axis=0)
    phases = phaser.phase(xs)
    phase_cycles = sum(float(p[-1] - p[0]) for p in phases) / TWO_PI
    report = _fundamental_report(phaser, channel_cycles, phase_cycles, sum(z.shape[0] - 1 for z in zs), zs)
    if warn and not report.ok:
        warnings.warn(f"fundamental_check: {report.message}", PhaseHarmonicWarning, stacklevel=2)
    return report
