"""What one recorded channel looks like: an angle in degrees, or a cost rate read as a joint.

The heuristics of the recording checks (:mod:`geogait.data.sanity`) that
judge one column of numbers by its values alone: :func:`looks_like_degrees`
(a span wider than two turns in radians but within one turn in degrees, and
an oscillation) and :func:`looks_like_cost` (a cost-like name, or
non-negative values that are spiky or off the gait's rhythm). Every threshold
is a named constant with its reason.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from geogait.errors import InputError, InputTypeError

__all__ = [
    "DEGREES_MIN_SPAN",
    "DEGREES_MAX_SPAN",
    "ROBUST_QUANTILE",
    "MIN_OSCILLATIONS",
    "COST_SPIKY_RATIO",
    "COST_NEGATIVE_TOLERANCE",
    "RHYTHM_TOLERANCE",
    "COST_NAME_WORDS",
    "looks_like_degrees",
    "looks_like_cost",
]

#: Smallest robust span (see :data:`ROBUST_QUANTILE`) of a column that
#: :func:`looks_like_degrees`: 4 pi. A joint of a rhythmic gait does not sweep
#: a full turn between its extremes, but shape variables that are not single
#: joint angles do: the eigenworm amplitudes of the real C. elegans trial in
#: ``../shared/data`` (wt2_cb4853_short) span up to 7.0 rad. Two full turns
#: leave a factor of ~1.8 above that; strokes in degrees are ±30-90 deg (spans
#: 60-180), far above it. Below it, degrees and radians cannot be told apart
#: from the values alone (a stroke of ±6 deg is missed).
DEGREES_MIN_SPAN = 4.0 * np.pi
#: Largest robust span of a column that looks like degrees: 360, i.e. a full
#: turn once converted. A wider span is implausible in either unit (and is
#: judged by the hard checks).
DEGREES_MAX_SPAN = 360.0
#: Quantile used for robust spans and scales: the span is taken between the
#: ``q`` and ``1 - q`` quantiles, so that a few glitched samples (1 %) do not
#: make a radian column look like degrees; glitches are found by the hard
#: checks instead.
ROBUST_QUANTILE = 0.01
#: Fewest full oscillations (swings between the lower and the upper quarter of
#: the span) that make a column "oscillating". Two cycles separate a rhythmic
#: channel from a ramp (an unwrapped, continuously rotating joint or heading,
#: which is radians however wide it gets).
MIN_OSCILLATIONS = 2

#: A non-negative column whose maximum exceeds this many times its median is
#: "spiky" (:func:`looks_like_cost`). A joint oscillation, even offset to be
#: non-negative (``a + b sin``, a >= b), has max/median <= 2; power pulses and
#: impacts are far spikier.
COST_SPIKY_RATIO = 10.0
#: A column "is non-negative" if its minimum is above ``-tolerance * max``:
#: measured power dips slightly below zero with sensor noise and regeneration.
COST_NEGATIVE_TOLERANCE = 0.05
#: Relative tolerance on the dominant frequency when comparing a column with
#: the gait's rhythm: a joint shares the gait's fundamental (to the FFT's
#: resolution), a power ``ṙᵀMṙ`` oscillates at twice it; 25 % separates them.
RHYTHM_TOLERANCE = 0.25
#: Words that, found in a normalised column name, mark it as a cost rate.
COST_NAME_WORDS = ("cost", "power", "energy", "watt")


def _column(values: Any, what: str) -> np.ndarray:
    """``values`` as a finite 1-D float array, or an InputError."""
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputTypeError(
            f"{what}: values must be a 1-D array of numbers, got {type(values).__name__}"
        ) from None
    if a.ndim != 1:
        raise InputError(f"{what}: values must be 1-D (one channel), got shape {a.shape}; "
                         f"pass one column at a time")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{what}: values contain NaN or inf; pass finite samples")
    return a


def _robust_span(a: np.ndarray) -> tuple[float, float]:
    lo, hi = np.quantile(a, [ROBUST_QUANTILE, 1.0 - ROBUST_QUANTILE])
    return float(lo), float(hi)


def _oscillations(a: np.ndarray, lo: float, hi: float) -> int:
    """Full swings between the lower and the upper quarter of ``[lo, hi]`` (hysteresis count)."""
    span = hi - lo
    if not span > 0:
        return 0
    low, high = lo + 0.25 * span, hi - 0.25 * span
    state = np.where(a <= low, -1, np.where(a >= high, 1, 0))
    state = state[state != 0]
    if state.size == 0:
        return 0
    changes = int(np.count_nonzero(np.diff(state)))
    return changes // 2


def _dominant_frequency(a: np.ndarray) -> int:
    """Index of the strongest non-constant FFT bin of ``a`` after removing a linear trend (0: none)."""
    n = a.shape[0]
    if n < 4:
        return 0
    k = np.arange(n, dtype=float)
    with np.errstate(all="ignore"):
        coef = np.polyfit(k, a, 1)
        resid = a - np.polyval(coef, k)
    if not np.all(np.isfinite(resid)):
        return 0
    scale = np.max(np.abs(resid))
    if not scale > 0:
        return 0
    spec = np.abs(np.fft.rfft(resid / scale)) ** 2
    spec[0] = 0.0
    return int(np.argmax(spec))


def _normalise_name(name: Any) -> str:
    return str(name).replace("\ufeff", "").strip().strip("\"'").strip().lower()


def looks_like_degrees(values) -> bool:
    """Whether one angle channel (1-D) looks like it was recorded in degrees.

    Rule: with the robust span ``hi - lo`` between the 1 % and 99 % quantiles
    (:data:`ROBUST_QUANTILE`; a few glitches do not count),

    * ``DEGREES_MIN_SPAN < span <= DEGREES_MAX_SPAN``: wider than two full
      turns in radians (implausible for a shape variable of a rhythmic gait)
      but within a full turn once divided by 180/pi (plausible), and
    * the channel oscillates at least :data:`MIN_OSCILLATIONS` times between
      its lower and upper quarter, so that it is not a ramp (a continuously
      rotating joint or heading, unwrapped, is radians however wide).

    Small strokes in degrees (a span below 4 pi, e.g. +-6 deg) cannot be told
    from radians and return False. Raises InputError for a non-1-D or
    non-finite input.

    Parameters
    ----------
    values : array_like
        One channel, 1-D, finite.

    Returns
    -------
    bool
        Whether it looks like degrees.

    Raises
    ------
    InputError, InputTypeError
        ``values`` is not a finite 1-D array of numbers.
    """
    a = _column(values, "looks_like_degrees")
    if a.size < 2:
        return False
    lo, hi = _robust_span(a)
    span = hi - lo
    if not (DEGREES_MIN_SPAN < span <= DEGREES_MAX_SPAN):
        return False
    return _oscillations(a, lo, hi) >= MIN_OSCILLATIONS


def looks_like_cost(values, name=None, *, reference=None) -> bool:
    """Whether a channel recorded as a joint looks like a cost rate (power) instead.

    Rule: True if the normalised ``name`` (byte-order mark, quotes and
    surrounding spaces stripped, lower case) contains one of
    :data:`COST_NAME_WORDS`; otherwise True if the values are non-negative
    (minimum above ``-COST_NEGATIVE_TOLERANCE * max``, max > 0) and either

    * spiky: ``max > COST_SPIKY_RATIO * median`` (a joint oscillation, even
      offset to be non-negative, has max/median <= 2), or
    * not at the gait's rhythm: ``reference`` (other channels of the same
      trial, same samples, shape (T,) or (T, k)) is given and the dominant
      frequency of ``values`` differs by more than :data:`RHYTHM_TOLERANCE`
      from the dominant frequency of every reference channel (joints share
      the gait's fundamental; a power ``ṙᵀMṙ`` oscillates at twice it).

    Raises InputError for a non-1-D or non-finite input or a reference of
    another length.

    Parameters
    ----------
    values : array_like
        One channel, 1-D, finite.
    name : str, optional
        Its column name (the cost-name rule).
    reference : array_like, optional
        The other joint channels of the trial, (T,) or (T, k) (the rhythm rule).

    Returns
    -------
    bool
        Whether it looks like a cost rate.

    Raises
    ------
    InputError, InputTypeError
        ``values`` is not a finite 1-D array, or ``reference`` has another
        number of samples.
    """
    return _cost_reason(values, name, reference) is not None


def _cost_reason(values, name, reference) -> str | None:
    """Why :func:`looks_like_cost` holds (a short phrase), or None."""
    if name is not None and any(w in _normalise_name(name) for w in COST_NAME_WORDS):
        return f"it is named {str(name)[:40]!r}"
    a = _column(values, "looks_like_cost")
    if a.size < 2:
        return None
    top = float(np.max(a))
    if not top > 0 or float(np.min(a)) < -COST_NEGATIVE_TOLERANCE * top:
        return None
    median = float(np.median(a))
    if top > COST_SPIKY_RATIO * median:
        return f"it is non-negative and spiky (max {top:.4g}, median {median:.4g})"
    if reference is None:
        return None
    ref = np.asarray(reference, dtype=float)
    if ref.ndim == 1:
        ref = ref[:, None]
    if ref.ndim != 2 or ref.shape[0] != a.shape[0]:
        raise InputError(
            f"looks_like_cost: reference must have shape ({a.shape[0]},) or ({a.shape[0]}, k), "
            f"one row per sample of values, got {ref.shape}"
        )
    f = _dominant_frequency(a)
    if f == 0 or ref.shape[1] == 0:
        return None
    rhythm = []
    for j in range(ref.shape[1]):
        col = ref[:, j]
        if not np.all(np.isfinite(col)):
            continue
        f_ref = _dominant_frequency(col)
        if f_ref > 0 and abs(f - f_ref) <= RHYTHM_TOLERANCE * f_ref:
            return None
        if f_ref > 0:
            rhythm.append(f_ref)
    if not rhythm:
        return None
    return (f"it is non-negative and oscillates {f / min(rhythm):.3g} times as fast as the "
            f"other joints; a power oscillates at twice the gait's rhythm")

def _span_text(a: np.ndarray) -> str:
    lo, hi = _robust_span(a)
    return f"{lo:.4g} to {hi:.4g}"
