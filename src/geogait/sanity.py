"""Measurement sanity checks: find recorded data that cannot be right, or looks wrong.

A :class:`~geogait.trajectory.Trajectory` is a container: it accepts any
finite numbers. Real recordings carry glitches a container cannot judge: a
motion-capture frame that puts the body 1e299 body lengths away, an encoder
that reports 50 rad for one sample, angles logged in degrees, a power column
that was read as a joint. Fitted on such data, the models return NaN or
confidently wrong numbers. :func:`check_trajectory` is the one place that
judges a trial physically, before it is fitted or used to command a robot:

* **Impossible data** raises :class:`MeasurementError` (a
  :class:`~geogait.errors.GeogaitError` and a :class:`ValueError`), naming
  the sample index, the column and the value:

  - a pose jump faster than ``max_body_speed`` (body lengths per second)
    between two consecutive samples, measured on the world-frame chord of the
    translation (exact for any group, no overflow for absurd values);
  - a heading that turns faster than ``max_turn_rate`` between consecutive
    samples (SE(2): the wrapped step of ``theta``; SE(3): the angle of the
    relative rotation), or that has drifted further from its start than
    ``2 pi + max_turn_rate * elapsed time`` allows (this catches an absurd
    ``theta`` such as 1e6 rad, which a wrapped step cannot see);
  - a joint step faster than ``max_joint_rate`` (rad/s) between consecutive
    samples, or a joint angle with ``|r| > max_angle``;
  - a cost rate that is constant (all zero included): no cost model can be
    fitted to it; a cost whose time integral is negative (a locomotor cannot
    recover more energy than it spends over a trial: a flipped sign); a cost
    sample more than :data:`COST_SPIKE_FACTOR` times the trial's 99th
    percentile of ``|cost|`` (a glitch that would dominate every fit).

* **Suspicious data** is returned as a list of messages and each is warned
  as a :class:`MeasurementWarning` (the caller continues, but says so):

  - a joint column, or SE(2) ``theta``, that looks like degrees
    (:func:`looks_like_degrees`); such a column is judged by the hard checks
    above in degrees (its limits are converted), so that the user gets the
    unit warning instead of a jump error caused by the unit;
  - a joint column that looks like a cost rate (:func:`looks_like_cost`).

Every threshold is a named constant below with its reason; the keyword
arguments of :func:`check_trajectory` override the physical limits (pass
``numpy.inf`` to switch one off).
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Sequence

import numpy as np

from .errors import GeogaitError, InputError, InputTypeError

__all__ = [
    "MeasurementError",
    "MeasurementWarning",
    "PLAUSIBLE_BODY_SPEED",
    "MEASURED_MAX_JOINT_RATE",
    "MEASURED_MAX_ANGLE",
    "MEASURED_MAX_TURN_RATE",
    "DEGREES_MIN_SPAN",
    "DEGREES_MAX_SPAN",
    "ROBUST_QUANTILE",
    "MIN_OSCILLATIONS",
    "COST_SPIKE_FACTOR",
    "COST_SPIKY_RATIO",
    "COST_NEGATIVE_TOLERANCE",
    "RHYTHM_TOLERANCE",
    "COST_NAME_WORDS",
    "check_trajectory",
    "looks_like_degrees",
    "looks_like_cost",
]

#: Fastest plausible body speed, body lengths per second. The fastest runners
#: relative to their size are mites (about 320 body lengths/s, Rubin et al.
#: 2016, J. Exp. Biol. 219:676); vertebrates stay below about 20 (cheetah),
#: and the robots and low-Reynolds swimmers geogait models move below about
#: 10 body lengths/s. 100 is an order of magnitude above any robot, so a
#: faster step is a tracking glitch, or poses not in body lengths (mm, m).
PLAUSIBLE_BODY_SPEED = 100.0
#: Fastest plausible joint rate, rad/s. Hobby and industrial servos reach
#: 5-15 rad/s, direct-drive legged-robot joints about 30-40 rad/s, and the
#: fastest animal appendage rotations (fish fast starts, insect wing strokes at
#: low amplitude) reach tens of rad/s. 100 rad/s is beyond all of them.
MEASURED_MAX_JOINT_RATE = 100.0
#: Largest plausible |joint angle|, rad. Relative joint angles of a rhythmic
#: gait stay within +-pi (links cannot pass through each other); 8 pi (four
#: turns) leaves room for multi-turn encoder offsets and unwrapped angles, and
#: is still far below a glitch (50 rad) or degrees of a large stroke (> 25).
MEASURED_MAX_ANGLE = 8.0 * math.pi  # wider than hardware.PLAUSIBLE_ANGLE (4 pi), the bound of what geogait commands
#: Fastest plausible body turn rate, rad/s. Fish C-starts, among the fastest
#: whole-body turns, peak at about 5000 deg/s ~ 90 rad/s (Domenici & Blake
#: 1997, J. Exp. Biol. 200:1165); 100 rad/s is beyond them.
MEASURED_MAX_TURN_RATE = 100.0

#: Smallest robust span (see :data:`ROBUST_QUANTILE`) of a column that
#: :func:`looks_like_degrees`: 4 pi. A joint of a rhythmic gait does not sweep
#: a full turn between its extremes, but shape variables that are not single
#: joint angles do: the eigenworm amplitudes of the real C. elegans trial in
#: ``../shared/data`` (wt2_cb4853_short) span up to 7.0 rad. Two full turns
#: leave a factor of ~1.8 above that; strokes in degrees are ±30-90 deg (spans
#: 60-180), far above it. Below it, degrees and radians cannot be told apart
#: from the values alone (a stroke of ±6 deg is missed).
DEGREES_MIN_SPAN = 4.0 * math.pi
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

#: A cost sample beyond this many times the trial's 99th percentile of |cost|
#: is a glitch: within one steady rhythmic trial, power peaks are a few times
#: its typical level (ṙᵀMṙ at the fastest phase), never a thousand times.
COST_SPIKE_FACTOR = 1.0e3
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


class MeasurementError(GeogaitError, ValueError):
    """Recorded data that cannot be right (a physical limit is exceeded).

    ``problems`` lists every finding (the message shows the first few).
    """

    def __init__(self, message: str, problems: Sequence[str] = ()):
        super().__init__(message)
        self.problems = list(problems) or [message]


class MeasurementWarning(UserWarning):
    """Recorded data that looks wrong (degrees, a cost read as a joint); processing continues."""


#: How many findings a MeasurementError message shows before "and N more".
_SHOWN_PROBLEMS = 5


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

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


def _limit(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputTypeError(
            f"check_trajectory: {name} must be a positive number (or numpy.inf to switch the "
            f"check off), got {value!r}"
        ) from None
    if not v > 0:  # also refuses NaN
        raise InputError(
            f"check_trajectory: {name} must be positive (or numpy.inf to switch the check "
            f"off), got {value!r}"
        )
    return v


def _first_step_violation(delta: np.ndarray, dt: np.ndarray, limit: float):
    """First index k (step k -> k+1) with |delta_k| > limit * dt_k, or None."""
    with np.errstate(over="ignore", invalid="ignore"):
        bad = np.flatnonzero(np.abs(delta) > limit * dt)
    return int(bad[0]) if bad.size else None


def _rate(delta: float, dt: float) -> float:
    with np.errstate(over="ignore"):
        return float(np.float64(abs(delta)) / np.float64(dt))


def _uniform(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``y`` resampled onto a uniform grid over ``t`` (for the frequency rules)."""
    grid = np.linspace(t[0], t[-1], t.shape[0])
    return np.interp(grid, t, y)


# --------------------------------------------------------------------------
# the check
# --------------------------------------------------------------------------

def check_trajectory(trajectory, *, max_body_speed=PLAUSIBLE_BODY_SPEED,
                     max_joint_rate=MEASURED_MAX_JOINT_RATE, max_angle=MEASURED_MAX_ANGLE,
                     max_turn_rate=MEASURED_MAX_TURN_RATE,
                     shape_names: Sequence[str] | None = None,
                     warn: bool = True) -> list[str]:
    """Check a recorded trial against physical limits; see the module docstring for the rules.

    Parameters
    ----------
    trajectory : Trajectory
        The trial (poses in body lengths and radians, joints in radians).
    max_body_speed : float
        Body lengths per second (:data:`PLAUSIBLE_BODY_SPEED`).
    max_joint_rate : float
        rad/s (:data:`MEASURED_MAX_JOINT_RATE`).
    max_angle : float
        Largest |joint angle|, rad (:data:`MEASURED_MAX_ANGLE`).
    max_turn_rate : float
        rad/s of the body's heading (:data:`MEASURED_MAX_TURN_RATE`).
    shape_names : sequence of str, optional
        Names of the joint columns, for the messages and the cost-name rule
        (default ``r0, r1, ...``).
    warn : bool
        Also issue each soft finding as a :class:`MeasurementWarning`
        (default True).

    Returns
    -------
    list of str
        The soft findings (empty for clean data).

    Raises
    ------
    MeasurementError
        For impossible data, naming sample index, column and value of each
        finding (``.problems`` lists them all).
    """
    from .trajectory import Trajectory  # local: trajectory must not depend on this module

    if not isinstance(trajectory, Trajectory):
        raise InputTypeError(
            f"check_trajectory: trajectory must be a geogait Trajectory, got "
            f"{type(trajectory).__name__}; build one with Trajectory(...) or "
            f"Trajectory.from_csv(...)"
        )
    max_body_speed = _limit(max_body_speed, "max_body_speed")
    max_joint_rate = _limit(max_joint_rate, "max_joint_rate")
    max_angle = _limit(max_angle, "max_angle")
    max_turn_rate = _limit(max_turn_rate, "max_turn_rate")
    n = trajectory.shape_dim
    if shape_names is None:
        names = [f"r{j}" for j in range(n)]
    else:
        names = [shape_names] if isinstance(shape_names, str) else [str(s) for s in shape_names]
        if len(names) != n:
            raise InputError(
                f"check_trajectory: shape_names has {len(names)} names for {n} joint "
                f"columns; give one name per column of r"
            )

    t = np.asarray(trajectory.t, dtype=float)
    dt = np.diff(t)
    errors: list[str] = []
    soft: list[str] = []
    group = trajectory.group
    g = np.asarray(trajectory.g, dtype=float)

    # ---- poses: translation chords ---------------------------------------------------
    p = np.asarray(group.translation(g), dtype=float).reshape(t.shape[0], -1)
    if p.shape[1]:
        with np.errstate(over="ignore", invalid="ignore"):
            dp = np.diff(p, axis=0)
            # scaled norm: no overflow for absurd but finite values
            scale = np.max(np.abs(dp), axis=1)
            safe = np.where(scale > 0, scale, 1.0)
            dist = scale * np.sqrt(np.sum((dp / safe[:, None]) ** 2, axis=1))
        k = _first_step_violation(dist, dt, max_body_speed)
        if k is not None:
            axis = _translation_names(group, p.shape[1])[int(np.argmax(np.abs(dp[k])))]
            errors.append(
                f"the pose jumps by {float(dist[k]):.6g} body lengths (mostly in {axis}) "
                f"from sample {k} to "
                f"{k + 1} (t = {float(t[k]):.6g} s to {float(t[k + 1]):.6g} s), a speed of "
                f"{_rate(dist[k], dt[k]):.6g} body lengths/s beyond the plausible "
                f"{max_body_speed:.6g} (max_body_speed); sample {k + 1} has position "
                f"{np.array2string(p[k + 1], precision=6)}. Remove the glitch, or give "
                f"poses in body lengths (divide mm or m by the body length)"
            )

    # ---- heading -----------------------------------------------------------------------
    theta_deg = False
    if group.name == "SE2":
        theta = g[:, 2]
        if looks_like_degrees(theta) or _wraps_in_degrees(theta):
            theta_deg = True
            soft.append(
                f"theta looks like degrees (robust span {_span_text(theta)}; "
                f"expected radians); convert it with numpy.deg2rad. It is judged in degrees "
                f"here but fitted as given"
            )
        th = np.deg2rad(theta) if theta_deg else theta
        with np.errstate(over="ignore", invalid="ignore"):
            step = np.diff(th)
            wrapped = np.mod(step + np.pi, 2.0 * np.pi) - np.pi
        k = _first_step_violation(wrapped, dt, max_turn_rate)
        if k is not None:
            errors.append(
                f"theta turns by {float(abs(wrapped[k])):.6g} rad from sample {k} to {k + 1} "
                f"(t = {float(t[k]):.6g} s), a rate of {_rate(wrapped[k], dt[k]):.6g} rad/s "
                f"beyond the plausible {max_turn_rate:.6g} (max_turn_rate); remove the "
                f"glitch or check the heading's units"
            )
        with np.errstate(over="ignore", invalid="ignore"):
            drift = np.abs(th - th[0])
            allowed = 2.0 * np.pi + max_turn_rate * (t - t[0])
            bad = np.flatnonzero(drift > allowed)
        if bad.size:
            k = int(bad[0])
            errors.append(
                f"theta at sample {k} is {float(theta[k]):.6g}, {float(drift[k]):.6g} rad from "
                f"its start after {float(t[k] - t[0]):.6g} s, more than a turn rate of "
                f"{max_turn_rate:.6g} rad/s (max_turn_rate) allows; remove the glitch"
            )
    elif group.name == "SE3":
        R = g[:, :3, :3]
        rel = np.einsum("kji,kjl->kil", R[:-1], R[1:])
        cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
        ang = np.arccos(cos)
        k = _first_step_violation(ang, dt, max_turn_rate)
        if k is not None:
            errors.append(
                f"the body rotates by {float(ang[k]):.6g} rad from sample {k} to {k + 1} "
                f"(t = {float(t[k]):.6g} s), a rate of {_rate(ang[k], dt[k]):.6g} rad/s beyond "
                f"the plausible {max_turn_rate:.6g} (max_turn_rate); remove the glitch"
            )

    # ---- joints ----------------------------------------------------------------------
    r = np.asarray(trajectory.r, dtype=float)
    for j in range(n):
        col = r[:, j]
        deg = looks_like_degrees(col)
        unit, factor = ("deg", 180.0 / np.pi) if deg else ("rad", 1.0)
        label = f"joint column {j} ({names[j]})"
        if deg:
            soft.append(
                f"{label} looks like degrees (robust span {_span_text(col)}, more than two full "
                f"turns in radians); convert it with numpy.deg2rad. It is judged in degrees "
                f"here but fitted as given"
            )
        with np.errstate(over="ignore", invalid="ignore"):
            big = np.flatnonzero(np.abs(col) > max_angle * factor)
        if big.size:
            k = int(big[0])
            errors.append(
                f"{label} at sample {k} (t = {float(t[k]):.6g} s) is {float(col[k]):.6g} {unit}, "
                f"beyond the plausible |angle| of {max_angle * factor:.6g} {unit} (max_angle); "
                f"remove the glitch or check the units"
            )
        k = _first_step_violation(np.diff(col), dt, max_joint_rate * factor)
        if k is not None:
            d = float(col[k + 1] - col[k])
            errors.append(
                f"{label} jumps from {float(col[k]):.6g} to {float(col[k + 1]):.6g} {unit} "
                f"between samples {k} and {k + 1} (t = {float(t[k]):.6g} s), a rate of "
                f"{_rate(d, dt[k]):.6g} {unit}/s beyond the plausible "
                f"{max_joint_rate * factor:.6g} {unit}/s (max_joint_rate); remove the glitch"
            )

    # ---- joints that look like a cost ------------------------------------------------
    if t.shape[0] >= 4:
        uni = np.column_stack([_uniform(t, r[:, j]) for j in range(n)]) if n else r
        for j in range(n):
            others = np.delete(uni, j, axis=1)
            why = _cost_reason(uni[:, j], names[j] if shape_names is not None else None,
                               others if others.shape[1] else None)
            if why is not None:
                soft.append(
                    f"joint column {j} ({names[j]}) looks like a cost rate, not a joint angle "
                    f"({why}); if it is the cost, read it as the cost column "
                    f"(Trajectory.from_csv(..., cost=<column>), geogait --cost <column>)"
                )

    # ---- cost ------------------------------------------------------------------------
    c = trajectory.cost_rate
    if c is not None:
        c = np.asarray(c, dtype=float)
        top = float(np.max(np.abs(c)))
        if float(np.ptp(c)) <= 8.0 * np.finfo(float).eps * top:
            errors.append(
                f"the cost rate is constant ({float(c[0]):.6g} at every sample"
                + (", all zero" if top == 0 else "")
                + "); no cost model can be fitted to it. Check that the cost column holds "
                  "the measured power"
            )
        else:
            with np.errstate(over="ignore", invalid="ignore"):
                total = float(np.sum(0.5 * (c[1:] + c[:-1]) * dt))
            if total < 0:
                errors.append(
                    f"the cost rate is negative-dominated (its integral over the trial is "
                    f"{total:.6g}; {100.0 * np.mean(c < 0):.3g} % of samples are negative); a "
                    f"cost rate must dissipate more than it recovers: is its sign flipped?"
                )
            scale = float(np.quantile(np.abs(c), 1.0 - ROBUST_QUANTILE))
            with np.errstate(over="ignore", invalid="ignore"):
                spikes = np.flatnonzero(np.abs(c) > COST_SPIKE_FACTOR * scale)
            if spikes.size:
                k = int(spikes[0])
                errors.append(
                    f"the cost rate at sample {k} (t = {float(t[k]):.6g} s) is {float(c[k]):.6g}, "
                    f"more than {COST_SPIKE_FACTOR:.6g} times its 99th percentile of |cost| "
                    f"({scale:.6g}); remove the glitch"
                )

    if errors:
        shown = "; ".join(errors[:_SHOWN_PROBLEMS])
        more = len(errors) - _SHOWN_PROBLEMS
        raise MeasurementError(
            f"implausible measurements: {shown}" + (f"; and {more} more" if more > 0 else ""),
            errors,
        )
    if warn:
        for msg in soft:
            warnings.warn(msg, MeasurementWarning, stacklevel=2)
    return soft


#: A step of ``theta`` within this fraction of 360 is a wrap of an angle in degrees.
_DEGREE_WRAP_TOLERANCE = 0.1


def _wraps_in_degrees(theta: np.ndarray) -> bool:
    """Whether ``theta`` looks like a heading wrapped in degrees.

    All values within [-360, 360] and some consecutive step within 10 % of 360 in size: a
    radian heading wraps by 2 pi, and a 360-rad step would be far beyond any turn rate.
    """
    if theta.size < 2 or float(np.max(np.abs(theta))) > DEGREES_MAX_SPAN:
        return False
    step = np.abs(np.diff(theta))
    return bool(np.any(np.abs(step - 360.0) <= _DEGREE_WRAP_TOLERANCE * 360.0))


def _translation_names(group, d: int) -> tuple[str, ...]:
    """Names of the ``d`` translation components of ``group`` (its pose column names where known)."""
    names = tuple(group.pose_names or ())[:d]
    if len(names) == d:
        return names
    return ("x", "y", "z")[:d] if d <= 3 else tuple(f"x{i}" for i in range(d))


def _span_text(a: np.ndarray) -> str:
    lo, hi = _robust_span(a)
    return f"{lo:.4g} to {hi:.4g}"
