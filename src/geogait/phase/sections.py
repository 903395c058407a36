"""Poincaré section and the combination of channels: steps 4 to 6 of the Phaser.

Part of the Phaser (:mod:`geogait.phase.phaser`; Revzen & Guckenheimer 2008,
thesis §1.2.2 and §2.3):

* step 4, the section events: where the (low-passed) section channel crosses
  its level, to a fraction of a sample (:func:`_section_events`), the phases
  there (:func:`_at_events`) and their circular mean (:func:`_circular_mean`),
  which aligns the channels' offsets and sets zero phase (step 6);
* step 5, the combination: the aligned phasors of all channels
  (:func:`_phasors`), weighted by their inverse phase-noise (:func:`_channel_weights`),
  projected on their leading principal plane (:func:`_principal_plane`, :func:`_combine`).

Arrays in, arrays out; the checks of input live in :class:`~geogait.phase.phaser.Phaser`.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfiltfilt

from geogait.phase.phaser_input import PhaserError

__all__ = ["section_crossings"]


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


def section_crossings(zs, analytic, harmonic, mean, scale, period, *, column: int, level: float | None,
                      direction: str, lowpass: float | None, joint: int) -> list[np.ndarray]:
    """Step 4: fractional sample indices of the section events, per trial.

    A section channel that runs at a harmonic of ``expected_period`` is
    read through the real part of its band-limited analytic signal
    (its fundamental alone, which crosses the level once per cycle)
    instead of the Butterworth low-pass.

    Parameters
    ----------
    zs, analytic : list of ndarray (T_i, n)
        The z-scored trials and their analytic signals.
    harmonic : ndarray (n,) of bool
        Channels at a harmonic of ``expected_period``.
    mean, scale : ndarray (n,)
        The z-scoring.
    period : float
        Samples per cycle.
    column : int
        The section channel's column.
    level : float or None
        The section level in the channel's units (``None``: its mean).
    direction : {"up", "down"}
        The crossing direction.
    lowpass : float or None
        Cut-off of the section channel's low-pass, in multiples of the fundamental.
    joint : int
        The section channel as the user names it, for the message.

    Returns
    -------
    list of ndarray
        Per trial, the fractional sample indices of the crossings.

    Raises
    ------
    PhaserError
        When the channel never crosses the level.
    """
    sc = column
    section_level = level
    level = 0.0 if section_level is None else (section_level - mean[sc]) / scale[sc]
    sos = None
    if lowpass is not None and 2.0 * lowpass / period < 0.95:  # cut-off below Nyquist
        sos = butter(2, 2.0 * lowpass / period, output="sos")
    events = []
    for z, a in zip(zs, analytic):
        x = z[:, sc]
        if harmonic[sc]:
            x = a[:, sc].real
        elif sos is not None and x.size > 3 * (2 * sos.shape[0] + 1):
            x = sosfiltfilt(sos, x)
        events.append(_section_events(x, level, direction))
    if sum(e.size for e in events) == 0:
        lo = min(z[:, sc].min() for z in zs) * scale[sc] + mean[sc]
        hi = max(z[:, sc].max() for z in zs) * scale[sc] + mean[sc]
        raise PhaserError(
            f"Phaser.fit: section channel {joint} never crosses section_level="
            f"{level * scale[sc] + mean[sc]:.6g} ({direction}) in any trial; "
            f"choose a level inside its range [{lo:.6g}, {hi:.6g}] or another section_channel")
    return events
