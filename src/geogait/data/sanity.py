"""Measurement sanity checks: find recorded data that cannot be right, or looks wrong.

A :class:`~geogait.data.trajectory.Trajectory` is a container: it accepts any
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
  - a heading that steps out and straight back in one sample by more than
    :data:`HEADING_SPIKE_FACTOR` times its usual steps (a glitch that the
    unwrapping of a CSV heading folded back under the turn-rate limit);
  - a joint step faster than ``max_joint_rate`` (rad/s) between consecutive
    samples, or a joint angle with ``|r| > max_angle``; the commanded
    set-points (``cmd_`` columns, ``Trajectory.commanded``) are judged by the
    same rules;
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

:func:`check_plausibility` adds the units and frames of a whole recording
(period, travel per cycle and per radian, the direction of travel against the
heading, the cost's scale), and :func:`check_recording` is the one check
every command and entry point that reads a recording runs (``geogait fit``,
``geogait propose``, :func:`geogait.models.fitting.fit_models` via
:func:`ensure_checked`, trial files of ``optimize --resume``).
:func:`limits_trajectory` decides whether a trial's commanded set-points may
give a ``propose`` table's default limits.

Every threshold is a named constant below with its reason; the keyword
arguments of :func:`check_trajectory` override the physical limits (pass
``numpy.inf`` to switch one off).
"""

from __future__ import annotations

import math
import warnings
import weakref
from typing import Any, Sequence

import numpy as np

from geogait.errors import GeogaitError, InputError, InputTypeError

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
    "HEADING_SPIKE_FACTOR",
    "HEADING_SPIKE_MIN",
    "PLAUSIBLE_PERIOD",
    "PLAUSIBLE_CYCLE_TRAVEL",
    "PLAUSIBLE_TRAVEL_PER_RADIAN",
    "PLAUSIBLE_METRIC",
    "FRAME_MIN_CYCLES",
    "FRAME_CONSISTENCY",
    "FRAME_MIN_TURN",
    "FRAME_HANDEDNESS_MARGIN",
    "FRAME_LOST_TURN",
    "FRAME_LOST_SHARE",
    "COMMAND_GLITCH_FACTOR",
    "COMMAND_GLITCH_MIN",
    "check_trajectory",
    "check_plausibility",
    "check_recording",
    "ensure_checked",
    "limits_trajectory",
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


#: A heading that steps out by more than this many times the trial's 99th percentile turn per
#: sample (:data:`ROBUST_QUANTILE`) and straight back at the next sample is a one-sample glitch. A
#: body's heading is smooth at the sampling rate (it is the integral of a turn rate that changes over
#: a cycle, i.e. over tens of samples); 10 x the largest 1 % of its steps, out and back, is no turn.
#: It catches an absurd ``theta`` that unwrapping folded back into range (issue 25: theta x 1e5 at
#: one sample became a 0.95 rad spike, under the turn-rate limit).
HEADING_SPIKE_FACTOR = 10.0
#: ... and by more than this many radians (so that a heading that hardly turns, whose steps are all
#: noise, is not refused for its noise): 0.3 rad, about 17 degrees in one sample and back.
HEADING_SPIKE_MIN = 0.3

#: Plausible period of a gait cycle, seconds (low, high). Fast rhythmic locomotion: cockroaches
#: run at about 25 strides/s and small fish beat their tails at 20-30 Hz, robots' servo-driven gaits
#: stay below 10 Hz; 50 Hz (0.02 s) is beyond them (wing beats are flight, not a gait of geogait's
#: models). Slow: C. elegans undulates at about 0.3-2 Hz, snails' pedal waves and slow robots take
#: tens of seconds; 10 minutes per cycle (600 s) is beyond them. A 1 s gait logged in milliseconds
#: has a "period" of 1000; a 1 s gait logged in minutes one of 0.017.
PLAUSIBLE_PERIOD = (0.02, 600.0)
#: Most plausible net travel per cycle, body lengths. Low-Reynolds swimmers travel about 0.1 body
#: lengths per cycle (the 3-link swimmer's x-extremal gait: 0.11), undulators on a substrate up to
#: about one wavelength (< 1 body length), galloping animals 2-5 body lengths per stride (a
#: cheetah's 7 m stride at 1.3 m of body); 10 is beyond all of them: the poses are not in body
#: lengths (cm or mm of a robot measured in metres of body, ...).
PLAUSIBLE_CYCLE_TRAVEL = 10.0
#: Most plausible net travel per radian of joint motion, body lengths per radian (the median over
#: cycles of the net displacement over the summed joint path ``sum |dr|`` of that cycle). A joint that
#: turns by 1 rad moves a point at distance L from it by L; the body frame sits in the middle of the
#: body (the middle link, the centroid), at most half a body length from any joint, so one radian of
#: shape change moves it by at most half a body length relative to the rest of the body, and by less
#: against the ground (the simulated 3-link swimmer travels 0.010 body lengths per radian, the real worm
#: trial 0.026). This is a heuristic: poses 10 times too large on a swimmer are not caught (50 are).
PLAUSIBLE_TRAVEL_PER_RADIAN = 0.5
#: Plausible implied metric ``sum(cost) / sum(|rdot|^2)`` (cost units per (rad/s)^2), a heuristic. The
#: efficiency objectives set displacement in body lengths against the metric path length
#: ``integral sqrt(rdot' M rdot) dt`` (eq. 2.9), and the straight objective's penalty 10 (y^2 + theta^2)
#: is weighed against that efficiency, so their balance assumes the metric of a normalised body (unit
#: length, drag of order 1 per unit length, thesis §2.5.2: link rotations cost L^3/12; the simulated
#: 3-link swimmer's implied metric is 0.0098, a 5-link one's about 0.004). A metric more than 100 x
#: beyond that on either side (1e-5 .. 1) is a cost in other units (mW instead of W, or an
#: un-normalised power) and shifts the penalties' balance by sqrt(100) = 10.
PLAUSIBLE_METRIC = (1e-5, 1.0)
#: Fewest whole cycles (by the shapes' spectra) before the frame rules judge the direction of travel:
#: with fewer, a consistent direction can arise by chance from the noise of a gait that hardly moves.
#: Five, so that the real worm trial of ``../shared/data`` (about 8 undulations, 5 by the spectra of its
#: principal modes) is judged.
FRAME_MIN_CYCLES = 5
#: Circular resultant length (0 .. 1) of the per-cycle travel directions, relative to the heading,
#: above which they count as consistent (a gait that moves: the 3-link swimmer's 30 cycles give 0.99;
#: five random directions exceed 0.8 with a probability of about 3 %, six of about 1.4 %, by simulation).
FRAME_CONSISTENCY = 0.8
#: Fewest radians the mean heading must turn across cycles before the handedness rule can tell a
#: right- from a left-handed frame (both agree for a body that never turns).
FRAME_MIN_TURN = 0.5
#: How much more consistent the left-handed reading of the travel directions must be than the
#: right-handed one (difference of resultant lengths) before the frame is called left-handed.
FRAME_HANDEDNESS_MARGIN = 0.2
#: The heading has lost the direction of travel (theta is not the heading: a joint in its column) when
#: the travel direction turns by at least this much (radians) from the first to the last third of the
#: cycles ...
FRAME_LOST_TURN = 1.0
#: ... while the heading turns by less than this share of it (a body's heading turns with its travel).
FRAME_LOST_SHARE = 0.25
#: A commanded set-point is an isolated glitch (and the commands are not used for a ``propose``
#: table's default limits) when it stands further from the median of its 5-sample neighbourhood than
#: this many times the column's typical second difference. A 5-sample median keeps smooth curves,
#: steps and staircases (a held set-point) to within their curvature, so smooth or stepped commands
#: stay below 1 and white set-point noise below about 5; issue 25's glitch (one cell + 0.6 rad, which
#: doubled the default rate limit) stands at about 250 at 100 samples per cycle and at 10 at 20.
COMMAND_GLITCH_FACTOR = 10.0
#: ... and by at least this much, radians (below it a glitch cannot loosen the 0.1 rad limit margin much).
COMMAND_GLITCH_MIN = 0.01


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
    from geogait.data.trajectory import COMMANDED_PREFIX, Trajectory  # local: trajectory must not depend on this module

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
        spike = None if bad.size else _heading_spike(th)
        if spike is not None:
            k, jump, scale = spike
            errors.append(
                f"theta at sample {k} (t = {float(t[k]):.6g} s) jumps by {jump:+.6g} rad and straight back at "
                f"the next sample, more than {HEADING_SPIKE_FACTOR:g} times the trial's 99th percentile turn "
                f"per sample ({scale:.3g} rad) and {HEADING_SPIKE_MIN:g} rad: a one-sample heading glitch "
                f"(an absurd theta the unwrapping folded back into range?); remove that sample"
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

    # ---- joints, measured and commanded ----------------------------------------------
    r = np.asarray(trajectory.r, dtype=float)
    _joint_findings(t, dt, r, [f"joint column {j} ({names[j]})" for j in range(n)], max_angle, max_joint_rate,
                    errors, soft)
    if trajectory.commanded is not None:  # the set-points are judged by the same rules as the joints
        act = np.flatnonzero(np.asarray(trajectory.actuated_mask, dtype=bool))
        u = np.asarray(trajectory.commanded, dtype=float)
        _joint_findings(t, dt, u, [f"commanded column {i} ({COMMANDED_PREFIX}{names[j]})"
                                   for i, j in enumerate(act)], max_angle, max_joint_rate, errors, soft)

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


def _joint_findings(t, dt, r, labels, max_angle, max_joint_rate, errors, soft) -> None:
    """The joint rules of :func:`check_trajectory` on the columns of ``r`` (measured joints or set-points)."""
    for j, label in enumerate(labels):
        col = r[:, j]
        deg = looks_like_degrees(col)
        unit, factor = ("deg", 180.0 / np.pi) if deg else ("rad", 1.0)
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


def _heading_spike(th: np.ndarray):
    """First sample ``k`` whose heading steps out and straight back (see :data:`HEADING_SPIKE_FACTOR`), or None.

    Returns ``(k, out_step, scale)``: the wrapped step into sample ``k`` and the
    trial's 99th percentile of ``|step|`` it is compared with.
    """
    if th.shape[0] < 3:
        return None
    with np.errstate(over="ignore", invalid="ignore"):
        step = np.mod(np.diff(th) + np.pi, 2.0 * np.pi) - np.pi
    scale = float(np.quantile(np.abs(step), 1.0 - ROBUST_QUANTILE))
    limit = max(HEADING_SPIKE_MIN, HEADING_SPIKE_FACTOR * scale)
    out, back = step[:-1], step[1:]
    with np.errstate(over="ignore", invalid="ignore"):
        bad = np.flatnonzero((out * back < 0) & (np.minimum(np.abs(out), np.abs(back)) > limit))
    if not bad.size:
        return None
    k = int(bad[0])
    return k + 1, float(out[k]), scale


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


# --------------------------------------------------------------------------
# units and frames: plausibility of a whole recording
# --------------------------------------------------------------------------

def _cycles_of(trajectory):
    """``(cycles, period)`` of one bout by its shapes' spectra (:func:`geogait.data.spectra.spectral_cycles`)."""
    from geogait.data.spectra import TREND_CYCLES, spectral_cycles

    r = np.asarray(trajectory.r, dtype=float)
    if r.shape[0] < 8 or not np.any(np.std(r, axis=0) > 0):
        return 0, math.nan
    cycles = int(spectral_cycles([r], slowest=TREND_CYCLES))
    return cycles, (float(trajectory.duration) / cycles if cycles > 0 else math.nan)


def _per_cycle(trajectory, cycles: int, period: float):
    """Per whole cycle of an SE(2) bout: net displacement (2,), mean heading, summed joint path."""
    t = np.asarray(trajectory.t, dtype=float)
    g = np.asarray(trajectory.g, dtype=float)
    r = np.asarray(trajectory.r, dtype=float)
    edges = t[0] + period * np.arange(cycles + 1)
    x, y = np.interp(edges, t, g[:, 0]), np.interp(edges, t, g[:, 1])
    cut = np.searchsorted(t, edges)
    path = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(r, axis=0), axis=1))])
    out = []
    for k in range(cycles):
        a, b = int(cut[k]), int(min(cut[k + 1], t.shape[0] - 1))
        if b - a < 2:
            continue
        h = float(np.angle(np.mean(np.exp(1j * g[a:b + 1, 2]))))
        out.append((np.array([x[k + 1] - x[k], y[k + 1] - y[k]]), h, float(path[b] - path[a])))
    return out


def check_plausibility(data, *, forward: bool = True, midline: bool = False) -> list[str]:
    """Units and frames of a recording that look wrong: a list of messages, each naming the fix.

    These are heuristics (each message says what it assumed); none raises for
    the data (use :func:`check_trajectory` for impossible values). The cycles
    are counted by the shapes' spectra (:func:`geogait.data.spectra.spectral_cycles`),
    per bout; bouts of fewer than two cycles are not judged.

    * **Time units**: a period outside :data:`PLAUSIBLE_PERIOD` (time in
      milliseconds, or in minutes).
    * **Length units** (SE(2)): a median net travel per cycle above
      :data:`PLAUSIBLE_CYCLE_TRAVEL` body lengths, or above
      :data:`PLAUSIBLE_TRAVEL_PER_RADIAN` body lengths per radian of joint
      motion.
    * **Frames** (SE(2), at least :data:`FRAME_MIN_CYCLES` cycles): per cycle,
      the direction of the net displacement against the mean heading. If, as
      the heading turns across cycles (by at least :data:`FRAME_MIN_TURN`),
      the direction of travel turns the opposite way (the sum of the two
      angles is consistent, :data:`FRAME_CONSISTENCY`, their difference is
      not), the frame is left-handed (y negated, or x and y swapped). With
      ``forward`` (the body is meant to move forward), a consistent offset
      near +-90 degrees (x and y swapped, or theta offset by 90 degrees) or
      near 180 degrees (moving backwards: heading reversed, or a midline's
      points tail-first) is reported too.
    * **Cost units**: an implied metric ``sum(cost) / sum(|rdot|^2)`` outside
      :data:`PLAUSIBLE_METRIC`.

    Parameters
    ----------
    data : Trajectory, Recording or sequence of Trajectory
        One trial, or the bouts of one data set.
    forward : bool
        Whether the body is meant to move forward along its heading, so that
        a consistent sideways or backwards travel is reported (default True;
        an optimiser or a gait library that moves sideways on purpose passes
        False).
    midline : bool
        The poses come from midline points (the messages name the midline
        options: ``--fps``, ``--forward``).

    Returns
    -------
    list of str
        The findings (empty for plausible data).

    Raises
    ------
    InputError
        If ``data`` is not a trajectory or bouts of one data set.
    """
    from geogait.data.recording import as_bouts  # local: recording imports the trajectory module

    bouts = as_bouts(data, "check_plausibility")
    found: list[str] = []
    time_fix = ("give --fps with the frame rate, or --time-scale with the seconds per time unit of the file"
                if midline else "multiply t by the seconds per time unit (geogait fit/propose --time-scale)")
    counted = [(b, *_cycles_of(b)) for b in bouts]
    judged = [(b, c, p) for b, c, p in counted if c >= 2 and math.isfinite(p) and p > 0]
    if not judged:
        return found
    duration = sum(float(b.duration) for b, _, _ in judged)
    cycles = sum(c for _, c, _ in judged)
    period = duration / cycles
    low, high = PLAUSIBLE_PERIOD
    if period > high:
        found.append(f"the gait's period is about {period:.4g} s ({cycles} cycles in {duration:.4g} time units), "
                     f"slower than any gait ({low:g} to {high:g} s, PLAUSIBLE_PERIOD): is time in milliseconds? "
                     f"{time_fix}, e.g. 0.001 for ms")
    elif period < low:
        found.append(f"the gait's period is about {period:.4g} s ({cycles} cycles in {duration:.4g} time units), "
                     f"faster than any gait ({low:g} to {high:g} s, PLAUSIBLE_PERIOD): is time in minutes? "
                     f"{time_fix}, e.g. 60 for minutes")
    if bouts[0].group.name == "SE2":
        stats = [s for b, c, p in judged for s in _per_cycle(b, c, p)]
        if stats:
            travel = np.array([float(np.hypot(*d)) for d, _, _ in stats])
            path = np.array([jp for _, _, jp in stats])
            length_fix = ("--length-scale with the file's length units per body length (default for midlines: "
                          "body)" if midline else "divide x and y by the body length in the file's units "
                          "(geogait fit/propose --length-scale)")
            per_cycle = float(np.median(travel))
            with np.errstate(divide="ignore", invalid="ignore"):
                per_radian = float(np.median(np.where(path > 0, travel / np.where(path > 0, path, 1.0), np.inf)))
            if per_cycle > PLAUSIBLE_CYCLE_TRAVEL:
                found.append(f"the body travels {per_cycle:.4g} body lengths per cycle (median over {len(stats)} "
                             f"cycles), more than any gait ({PLAUSIBLE_CYCLE_TRAVEL:g}, PLAUSIBLE_CYCLE_TRAVEL): are "
                             f"the poses in body lengths? {length_fix}")
            elif per_radian > PLAUSIBLE_TRAVEL_PER_RADIAN:
                found.append(f"the body travels {per_radian:.4g} body lengths per radian of joint motion (median "
                             f"over {len(stats)} cycles), more than a body's own shape change can move it "
                             f"({PLAUSIBLE_TRAVEL_PER_RADIAN:g}, PLAUSIBLE_TRAVEL_PER_RADIAN): are the poses in "
                             f"body lengths? {length_fix}")
            found.extend(_frame_findings(stats, forward, midline))
    cost = [b.cost_rate for b, _, _ in judged]
    if low <= period <= high and all(c is not None for c in cost):  # rdot in wrong time units: no metric
        c = np.concatenate([np.asarray(x, dtype=float) for x in cost])
        v2 = np.concatenate([np.sum(np.asarray(b.rdot, dtype=float) ** 2, axis=1) for b, _, _ in judged])
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            metric = float(np.sum(c) / np.sum(v2))
        lo_m, hi_m = PLAUSIBLE_METRIC
        if math.isfinite(metric) and metric > 0 and not lo_m <= metric <= hi_m:
            found.append(f"the cost's scale disagrees with the shape velocities: the implied metric "
                         f"sum(cost)/sum(|rdot|^2) is {metric:.3g}, outside {lo_m:g} to {hi_m:g} "
                         f"(PLAUSIBLE_METRIC, a heuristic for a normalised body; the efficiency objectives weigh "
                         f"sqrt(cost) against body lengths): is the cost in other units (mW instead of W)? "
                         f"multiply the cost by a scale (geogait fit/propose --cost-scale, e.g. 0.001 for mW)")
    return found


def _frame_findings(stats, forward: bool, midline: bool) -> list[str]:
    """The frame rules of :func:`check_plausibility` on per-cycle ``(displacement, heading, path)``."""
    if len(stats) < FRAME_MIN_CYCLES:
        return []
    d = np.array([s[0] for s in stats])
    h = np.array([s[1] for s in stats])
    psi = np.arctan2(d[:, 1], d[:, 0])
    moving = np.hypot(d[:, 0], d[:, 1]) > 0
    if moving.sum() < FRAME_MIN_CYCLES:
        return []
    psi, h = psi[moving], h[moving]
    right = np.mean(np.exp(1j * (psi - h)))  # constant for a right-handed frame: travel turns with the heading
    left = np.mean(np.exp(1j * (psi + h)))  # constant for a mirrored frame: travel turns against it
    turn = float(np.ptp(np.unwrap(h)))
    n = int(moving.sum())
    if turn >= FRAME_MIN_TURN and abs(left) >= FRAME_CONSISTENCY and abs(left) > abs(right) + FRAME_HANDEDNESS_MARGIN:
        fix = ("the points' x and y look swapped or one axis mirrored: swap them back or negate one" if midline
               else "negate y, or swap x and y back")
        return [f"the direction of travel turns opposite to the heading across {n} cycles (the heading turns by "
                f"{turn:.3g} rad; travel and heading agree as a mirror image, consistency {abs(left):.2f} against "
                f"{abs(right):.2f}): the frame looks left-handed (y negated, or x and y swapped); {fix}"]
    third = max(1, n // 3)
    first, last = np.mean(np.exp(1j * psi[:third])), np.mean(np.exp(1j * psi[-third:]))
    travel_turn = float(np.angle(last * np.conj(first)))
    heading_turn = float(np.angle(np.mean(np.exp(1j * h[-third:])) * np.conj(np.mean(np.exp(1j * h[:third])))))
    # a body that goes somewhere, not noise: each third holds FRAME_MIN_CYCLES consistent travel directions
    steady = third >= FRAME_MIN_CYCLES and min(abs(first), abs(last)) >= FRAME_CONSISTENCY
    if steady and abs(travel_turn) >= FRAME_LOST_TURN and abs(heading_turn) < FRAME_LOST_SHARE * abs(travel_turn):
        return [f"the direction of travel turns by {travel_turn:+.3g} rad from the first to the last third of the "
                f"{n} cycles while the heading turns by only {heading_turn:+.3g} rad: is the theta column the "
                f"body's heading? (a joint angle in the theta column, or theta and a joint swapped); fix the "
                f"columns"]
    if not forward or abs(right) < FRAME_CONSISTENCY:
        return []
    offset = float(np.degrees(np.angle(right)))
    if 45.0 < abs(offset) < 135.0:
        return [f"the body travels at {offset:+.0f} degrees to its heading (median over {n} cycles, consistency "
                f"{abs(right):.2f}); for a body that moves forward they agree: x and y swapped, or theta offset by "
                f"{'+' if offset < 0 else '-'}90 degrees? swap x and y, or "
                f"{'add' if offset < 0 else 'subtract'} pi/2 to theta (if the gait really moves sideways, pass "
                f"--travel any)"]
    if abs(offset) >= 135.0:
        fix = ("the points look tail-first: give --forward last" if midline
               else "the heading looks reversed: add pi to theta")
        return [f"the body travels backwards, at {offset:+.0f} degrees to its heading (median over {n} cycles, "
                f"consistency {abs(right):.2f}); {fix} (if the gait really swims backwards, pass --travel any)"]
    return []


def _time_hint(bouts, midline: bool) -> str:
    """A note for a refusal when the bouts' period is implausibly short (time in minutes?), else ''."""
    found = [m for m in check_plausibility(bouts, midline=midline) if m.startswith("the gait's period")]
    return f" (and {found[0]})" if found else ""


# -- one check for every reader ----------------------------------------------

#: Trajectories :func:`check_recording` has passed, by ``id`` (the values are the objects themselves, held
#: weakly, so an id reused by a new object is not mistaken for a checked one). A memo, not a setting:
#: :func:`ensure_checked` skips what is in it, so a trial the CLI checked is not checked again in the fit.
_CHECKED = weakref.WeakValueDictionary()


def check_recording(data, *, forward: bool = True, midline: bool = False, warn: bool = True, **limits) -> list[str]:
    """The one sanity check of a recording, run by every command and entry point that reads one.

    ``geogait fit`` and ``geogait propose`` (every file they read),
    :func:`geogait.models.fitting.fit_models` (so the Python propose path,
    ``GaitOptimizer(...).step`` on a :class:`~geogait.sources.runners.RecordedTrialSource`,
    too; via :func:`ensure_checked`) and trial files read on ``optimize
    --resume`` run it. Per bout, :func:`check_trajectory` (measured joints,
    commanded set-points, poses, heading, cost); then, over the whole data
    set, :func:`check_plausibility` (units and frames).

    Parameters
    ----------
    data : Trajectory, Recording or sequence of Trajectory
        One trial or the bouts of one data set.
    forward : bool
        The body is meant to move forward (:func:`check_plausibility`).
    midline : bool
        The poses come from midline points (the fixes named differ).
    warn : bool
        Issue each finding as a :class:`MeasurementWarning` (default True);
        the CLI passes False and prints them as its own lines.
    **limits
        ``max_body_speed``, ``max_joint_rate``, ``max_angle``,
        ``max_turn_rate``, ``shape_names``: passed to :func:`check_trajectory`.

    Returns
    -------
    list of str
        The soft findings, each once, in order (empty for clean data).

    Raises
    ------
    MeasurementError
        For impossible data in any bout (the message names the bout when
        there are several).
    InputError
        If ``data`` is not a trajectory or bouts of one data set.
    """
    from geogait.data.recording import as_bouts

    bouts = as_bouts(data, "check_recording")
    found: list[str] = []
    for i, b in enumerate(bouts):
        try:
            soft = check_trajectory(b, warn=False, **limits)
        except MeasurementError as exc:
            hint = _time_hint(bouts, midline)  # rates beyond every limit: often time in minutes, not a glitch
            if len(bouts) == 1 and not hint:
                raise
            where = f"bout {i} of {len(bouts)}: " if len(bouts) > 1 else ""
            raise MeasurementError(f"{where}{exc}{hint}", exc.problems) from None
        found.extend(soft)
    found.extend(check_plausibility(bouts, forward=forward, midline=midline))
    unique = list(dict.fromkeys(found))
    for b in bouts:
        _CHECKED[id(b)] = b
    if warn:
        for msg in unique:
            warnings.warn(msg, MeasurementWarning, stacklevel=2)
    return unique


def ensure_checked(data, *, forward: bool = False) -> list[str]:
    """:func:`check_recording` on the bouts of ``data`` it has not passed yet (warning each finding).

    The entry point of :func:`geogait.models.fitting.fit_models`: a trial checked
    once (by the CLI, or an earlier fit) is not checked again, so folds and
    refits cost nothing and warn once. ``forward`` defaults to False here
    (optimisers and gait libraries fit gaits that move sideways or backwards
    on purpose); the commands judge the direction of travel themselves.

    Parameters
    ----------
    data : Trajectory, Recording or sequence of Trajectory
        One trial or the bouts of one data set.
    forward : bool
        As in :func:`check_plausibility` (default False).

    Returns
    -------
    list of str
        The findings of the bouts checked now (empty if all were checked).

    Raises
    ------
    MeasurementError
        For impossible data.
    """
    from geogait.data.recording import as_bouts

    bouts = as_bouts(data, "fit_models")
    todo = [b for b in bouts if _CHECKED.get(id(b)) is not b]
    if not todo:
        return []
    found = check_recording(todo, forward=forward, warn=False)
    for msg in found:
        warnings.warn(msg, MeasurementWarning, stacklevel=3)
    return found


def limits_trajectory(trajectory, *, glitch_factor: float = COMMAND_GLITCH_FACTOR):
    """The trial to derive a ``propose`` table's default limits from, and why the commands were not used.

    :func:`geogait.sources.hardware.source.limits_from_trajectory` takes the limits from the
    commanded set-points when a trial has them. They are used only if they
    pass the joint rules of :func:`check_trajectory` and hold no isolated
    glitch: no set-point further than ``glitch_factor`` times the column's
    median absolute second difference (and :data:`COMMAND_GLITCH_MIN`) from
    the median of its 5-sample neighbourhood. Commands that differ from the
    measured joints as a whole (a servo that lags, saturates or is rate
    limited) are kept: they are what the robot was asked to do. Otherwise the
    trial is returned without its commands (the measured shapes give the
    limits) with the reason, which the caller warns.

    Parameters
    ----------
    trajectory : Trajectory
        The recorded trial.
    glitch_factor : float
        :data:`COMMAND_GLITCH_FACTOR` by default.

    Returns
    -------
    (Trajectory, str or None)
        The trial (unchanged, or without ``commanded``) and the reason the
        commands were set aside (None: they were not, or there are none).

    Raises
    ------
    InputTypeError
        If ``trajectory`` is not a Trajectory.
    """
    import dataclasses

    from geogait.data.trajectory import COMMANDED_PREFIX, Trajectory

    if not isinstance(trajectory, Trajectory):
        raise InputTypeError(f"limits_trajectory: trajectory must be a geogait Trajectory, got "
                             f"{type(trajectory).__name__}")
    glitch_factor = _limit(glitch_factor, "glitch_factor")
    if trajectory.commanded is None:
        return trajectory, None
    act = np.flatnonzero(np.asarray(trajectory.actuated_mask, dtype=bool))
    u = np.asarray(trajectory.commanded, dtype=float)
    t = np.asarray(trajectory.t, dtype=float)
    reason = None
    errors: list[str] = []
    _joint_findings(t, np.diff(t), u, [f"{COMMANDED_PREFIX}r{j}" for j in act], MEASURED_MAX_ANGLE,
                    MEASURED_MAX_JOINT_RATE, errors, [])
    if errors:
        reason = f"they fail the sanity check ({errors[0]})"
    elif u.shape[0] >= 5:
        with np.errstate(over="ignore", invalid="ignore"):
            padded = np.pad(u, ((2, 2), (0, 0)), mode="reflect", reflect_type="odd")  # ends continue their trend
            window = np.lib.stride_tricks.sliding_window_view(padded, 5, axis=0)  # (T, n, 5)
            off = np.abs(u - np.median(window, axis=-1))
            scale = np.median(np.abs(np.diff(u, 2, axis=0)), axis=0)
        bad = off > np.maximum(glitch_factor * scale, COMMAND_GLITCH_MIN)
        if bad.any():
            i = int(np.flatnonzero(bad.any(axis=0))[0])
            k = int(np.argmax(np.where(bad[:, i], off[:, i], -np.inf)))
            reason = (f"{COMMANDED_PREFIX}r{act[i]} has an isolated glitch at sample {k} (t = {t[k]:.6g} s), "
                      f"{off[k, i]:.3g} rad off its neighbours (COMMAND_GLITCH_FACTOR)")
    if reason is None:
        return trajectory, None
    return dataclasses.replace(trajectory, commanded=None), (
        f"the commanded set-points are not used for the default limits: {reason}; they are taken from the "
        f"measured joints instead (repair the {COMMANDED_PREFIX} column, or give --joint-limits and --max-rate)")
