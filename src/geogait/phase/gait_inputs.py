"""Input checks of gait extraction and alignment, and their errors (thesis §2.3).

The validation half of :func:`geogait.phase.gait.extract_gait` (every
argument checked once, with a message that names it and the fix) and the
small checks that :mod:`geogait.phase.gait` and
:mod:`geogait.phase.alignment` share. :class:`GaitError` and
:class:`GaitTypeError` are re-exported by :mod:`geogait.phase.gait`.
"""

from __future__ import annotations

import numbers
from typing import NamedTuple

import numpy as np

from geogait.errors import GeogaitError
from geogait.data.trajectory import differentiate

__all__ = ["GaitError", "GaitTypeError", "GAIT_MIN_CYCLES", "ExtractionInputs", "extraction_inputs"]


class GaitError(GeogaitError, ValueError):
    """Bad input to gait extraction, alignment or the Mahalanobis distance (a ``ValueError``)."""


class GaitTypeError(GeogaitError, TypeError):
    """An argument of the wrong type (e.g. a non-callable reference gait) (a ``TypeError``)."""


#: Fewest cycles (``(phase[-1] - phase[0]) / 2 pi``) :func:`extract_gait` accepts: the gait
#: extraction rule (three cycles give the two Fourier fits and the phase bins of C(phi) samples
#: from more than one pass), not the Phaser's :data:`geogait.phase.phaser.PHASER_MIN_CYCLES`.
GAIT_MIN_CYCLES = 3.0


class ExtractionInputs(NamedTuple):
    """The checked arguments of :func:`~geogait.phase.gait.extract_gait` and what follows from them.

    ``phase`` (T,) radians, ``r`` and ``rdot`` (T, n), the checked options,
    the ``period`` in time units, ``n_cycles`` the cycles the samples
    cover, ``samples_per_cycle`` and ``wrapped`` (the phases modulo 2 pi).
    """

    phase: np.ndarray
    r: np.ndarray
    rdot: np.ndarray
    order: int
    n_bins: int
    cov_order: int
    bandwidth: float
    floor: float
    period: float
    n_cycles: float
    samples_per_cycle: float
    wrapped: np.ndarray


def extraction_inputs(phase, r, rdot, t, *, order, n_bins, cov_order, period, bandwidth, floor, differentiation,
                      cycles) -> ExtractionInputs:
    """Check :func:`~geogait.phase.gait.extract_gait`'s arguments; see its Parameters.

    Parameters
    ----------
    phase, r, rdot, t, order, n_bins, cov_order, period, bandwidth, floor, differentiation, cycles
        As :func:`~geogait.phase.gait.extract_gait`.

    Returns
    -------
    ExtractionInputs

    Raises
    ------
    GaitError
        Naming the argument and the fix.
    """
    where = "extract_gait"
    order = _check_int("order", order, where, minimum=1)
    n_bins = _check_int("n_bins", n_bins, where, minimum=1)
    cov_order = _check_int("cov_order", cov_order, where, minimum=0)
    if 2 * cov_order + 1 > n_bins:
        raise GaitError(f"{where}: cov_order={cov_order} needs at least {2 * cov_order + 1} "
                         f"phase bins, got n_bins={n_bins}; raise n_bins or lower cov_order")
    bandwidth = _check_nonneg("bandwidth", bandwidth, where)
    floor = _check_nonneg("floor", floor, where)

    phase = _as_phase(phase, where)
    T = phase.size
    r = _as_samples("r", r, T, where)
    n = r.shape[1]
    if t is not None:
        t = np.asarray(t, dtype=float)
        if t.shape != (T,):
            raise GaitError(f"{where}: t must have shape ({T},) like phase, got {t.shape}")
        if not np.all(np.isfinite(t)):
            raise GaitError(f"{where}: t contains NaN or inf")
        if not np.all(np.diff(t) > 0):
            k = int(np.flatnonzero(~(np.diff(t) > 0))[0]) + 1
            raise GaitError(f"{where}: t is not strictly increasing at sample {k}; "
                             f"sort the samples by time")
    if rdot is None:
        if t is None:
            raise GaitError(f"{where}: give rdot (shape velocities) or t (sample times, "
                             f"to differentiate r)")
        rdot = differentiate(t, r, differentiation)
    else:
        rdot = _as_samples("rdot", rdot, T, where, n)

    advance = float(phase[-1] - phase[0])
    if not advance > 0:
        raise GaitError(f"{where}: the phase must advance over the record, but "
                         f"phase[-1] - phase[0] = {advance!r} rad; pass an increasing "
                         f"(unwrapped) phase, e.g. -phase if it runs backwards")
    n_cycles = advance / (2 * np.pi)
    if cycles is not None:
        if isinstance(cycles, bool) or not (isinstance(cycles, numbers.Real) and np.isfinite(cycles) and cycles > 0):
            raise GaitError(f"{where}: cycles must be a positive number, got {cycles!r}")
        if period is None:
            raise GaitError(f"{where}: give period with cycles (the samples do not span the record)")
        n_cycles = float(cycles)
    if n_cycles < GAIT_MIN_CYCLES:
        raise GaitError(f"{where}: the record holds only {n_cycles:.3g} cycles "
                         f"(phase advances {advance:.3g} rad); at least {GAIT_MIN_CYCLES:g} "
                         f"cycles are needed; record more cycles")
    samples_per_cycle = T / n_cycles
    if 2 * order + 1 > samples_per_cycle:
        raise GaitError(f"{where}: order={order} is too high for the data: harmonic "
                         f"{order} needs at least {2 * order + 1} samples per cycle, got "
                         f"{samples_per_cycle:.3g}; lower order to at most "
                         f"{max(int((samples_per_cycle - 1) // 2), 0)}")
    wrapped = np.mod(phase, 2 * np.pi)
    gap = _largest_gap(wrapped)
    if gap > np.pi / order:
        raise GaitError(f"{where}: order={order} is too high for the data: the phases "
                         f"leave a gap of {gap:.3g} rad in the cycle, longer than half a "
                         f"period of harmonic {order} ({np.pi / order:.3g} rad); lower the order")

    if period is None:
        if t is None:
            raise GaitError(f"{where}: t (sample times) is needed to estimate the period; "
                             f"pass t or period")
        period = 2 * np.pi * float(t[-1] - t[0]) / advance
    else:
        period = float(period)
        if not (np.isfinite(period) and period > 0):
            raise GaitError(f"{where}: period must be positive and finite, got {period!r}")
    return ExtractionInputs(phase=phase, r=r, rdot=rdot, order=order, n_bins=n_bins, cov_order=cov_order,
                            bandwidth=bandwidth, floor=floor, period=period, n_cycles=n_cycles,
                            samples_per_cycle=samples_per_cycle, wrapped=wrapped)


def _check_int(name, value, where, *, minimum):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise GaitError(f"{where}: {name} must be an integer, got {value!r}")
    if value < minimum:
        raise GaitError(f"{where}: {name} must be >= {minimum}, got {value!r}")
    return int(value)


def _check_nonneg(name, value, where):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise GaitError(f"{where}: {name} must be a number, got {value!r}") from None
    if not (np.isfinite(v) and v >= 0):
        raise GaitError(f"{where}: {name} must be finite and >= 0, got {value!r}")
    return v


def _as_phase(phase, where):
    phase = np.asarray(phase, dtype=float)
    if phase.ndim != 1 or phase.size == 0:
        raise GaitError(f"{where}: phase must be a non-empty 1-D array (T,), "
                         f"got shape {phase.shape}")
    bad = np.flatnonzero(~np.isfinite(phase))
    if bad.size:
        raise GaitError(f"{where}: phase has NaN or inf at sample {int(bad[0])}; remove "
                         f"or interpolate missing samples")
    return phase


def _as_samples(name, value, T, where, n=None):
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1 and n in (None, 1):
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] != T or (n is not None and arr.shape[1] != n):
        want = f"({T}, {n if n is not None else 'n'})"
        raise GaitError(f"{where}: {name} must have shape {want}, one row per phase "
                         f"sample, got shape {arr.shape}")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        i, j = (int(x) for x in bad[0])
        raise GaitError(f"{where}: {name} has NaN or inf at sample {i}, column {j}; "
                         f"remove or interpolate missing samples")
    return arr


def _largest_gap(wrapped: np.ndarray) -> float:
    """Largest empty arc of the circle between the wrapped phases."""
    s = np.sort(wrapped)
    gaps = np.diff(np.concatenate([s, [s[0] + 2 * np.pi]]))
    return float(gaps.max())
