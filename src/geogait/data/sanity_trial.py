"""The physical limits of one recorded trial: :func:`check_trajectory`.

A :class:`~geogait.data.trajectory.Trajectory` is a container: it accepts any
finite numbers. :func:`check_trajectory` is the one place that judges a trial
physically (the rules are listed in :mod:`geogait.data.sanity`): pose jumps
faster than a body moves, headings that turn faster than a body turns or
glitch for one sample, joints beyond a plausible angle or rate (measured and
commanded), and cost rates that are constant, negative-dominated or spiky
raise :class:`MeasurementError`; channels that look like degrees or like a
cost (:mod:`geogait.data.sanity_channels`) are returned as soft findings and
warned as :class:`MeasurementWarning`. Every threshold is a named constant
with its reason; the keyword arguments override the physical limits (pass
``numpy.inf`` to switch one off).
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Sequence

import numpy as np

from geogait.data.sanity_channels import (
    DEGREES_MAX_SPAN,
    ROBUST_QUANTILE,
    _cost_reason,
    _span_text,
    looks_like_degrees,
)
from geogait.errors import GeogaitError, InputError, InputTypeError

__all__ = [
    "MeasurementError",
    "MeasurementWarning",
    "PLAUSIBLE_BODY_SPEED",
    "MEASURED_MAX_JOINT_RATE",
    "MEASURED_MAX_ANGLE",
    "MEASURED_MAX_TURN_RATE",
    "COST_SPIKE_FACTOR",
    "HEADING_SPIKE_FACTOR",
    "HEADING_SPIKE_MIN",
    "check_trajectory",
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

#: A cost sample beyond this many times the trial's 99th percentile of |cost|
#: is a glitch: within one steady rhythmic trial, power peaks are a few times
#: its typical level (ṙᵀMṙ at the fastest phase), never a thousand times.
COST_SPIKE_FACTOR = 1.0e3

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


class MeasurementError(GeogaitError, ValueError):
    """Recorded data that cannot be right (a physical limit is exceeded).

    Parameters
    ----------
    message : str
        The message (the first few findings).
    problems : sequence of str
        Every finding (default: the message alone); kept as ``.problems``.
    """

    def __init__(self, message: str, problems: Sequence[str] = ()):
        super().__init__(message)
        self.problems = list(problems) or [message]


class MeasurementWarning(UserWarning):
    """Recorded data that looks wrong (degrees, a cost read as a joint); processing continues."""


#: How many findings a MeasurementError message shows before "and N more".
_SHOWN_PROBLEMS = 5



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
    """Check a recorded trial against physical limits; see :mod:`geogait.data.sanity` for the rules.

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
    InputTypeError
        If ``trajectory`` is not a Trajectory, or a limit is not a number.
    InputError
        If a limit is not positive, or ``shape_names`` misses joint columns.

    Examples
    --------
    >>> import numpy as np
    >>> from geogait.data.trajectory import Trajectory
    >>> t = np.linspace(0.0, 10.0, 501)
    >>> r = 0.5 * np.column_stack([np.sin(2 * np.pi * t), np.cos(2 * np.pi * t)])
    >>> g = np.column_stack([0.01 * t, np.zeros_like(t), np.zeros_like(t)])
    >>> check_trajectory(Trajectory(t=t, r=r, g=g))
    []
    """
    from geogait.data.trajectory import COMMANDED_PREFIX, Trajectory  # local: trajectory must not depend on this module

    if not isinstance(trajectory, Trajectory):
        raise InputTypeError(
            f"check_trajectory: trajectory must be a geogait Trajectory, got "
            f"{type(trajectory).__name__}; build one with Trajectory(...) or "
            f"Trajectory.from_csv(...)"
        )
    max_body_speed, max_joint_rate, max_angle, max_turn_rate = (
        _limit(max_body_speed, "max_body_speed"), _limit(max_joint_rate, "max_joint_rate"),
        _limit(max_angle, "max_angle"), _limit(max_turn_rate, "max_turn_rate"))
    names = _shape_names(shape_names, trajectory.shape_dim)

    t = np.asarray(trajectory.t, dtype=float)
    dt = np.diff(t)
    errors: list[str] = []
    soft: list[str] = []
    group = trajectory.group
    g = np.asarray(trajectory.g, dtype=float)
    _pose_findings(t, dt, group, g, max_body_speed, errors)
    if group.name == "SE2":
        _se2_heading_findings(t, dt, g[:, 2], max_turn_rate, errors, soft)
    elif group.name == "SE3":
        _se3_heading_findings(t, dt, g, max_turn_rate, errors)
    r = np.asarray(trajectory.r, dtype=float)  # the joints, measured and commanded
    n = trajectory.shape_dim
    _joint_findings(t, dt, r, [f"joint column {j} ({names[j]})" for j in range(n)], max_angle, max_joint_rate,
                    errors, soft)
    if trajectory.commanded is not None:  # the set-points are judged by the same rules as the joints
        act = np.flatnonzero(np.asarray(trajectory.actuated_mask, dtype=bool))
        u = np.asarray(trajectory.commanded, dtype=float)
        _joint_findings(t, dt, u, [f"commanded column {i} ({COMMANDED_PREFIX}{names[j]})"
                                   for i, j in enumerate(act)], max_angle, max_joint_rate, errors, soft)
    _cost_like_findings(t, r, names, shape_names is not None, soft)
    if trajectory.cost_rate is not None:
        _cost_findings(t, dt, np.asarray(trajectory.cost_rate, dtype=float), errors)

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


def _shape_names(shape_names, n: int) -> list[str]:
    """The ``n`` joint column names of :func:`check_trajectory` (default ``r0, r1, ...``), checked."""
    if shape_names is None:
        return [f"r{j}" for j in range(n)]
    names = [shape_names] if isinstance(shape_names, str) else [str(s) for s in shape_names]
    if len(names) != n:
        raise InputError(
            f"check_trajectory: shape_names has {len(names)} names for {n} joint "
            f"columns; give one name per column of r"
        )
    return names


def _pose_findings(t, dt, group, g, max_body_speed, errors) -> None:
    """The pose rule of :func:`check_trajectory`: the world-frame chord of the translation per step."""
    p = np.asarray(group.translation(g), dtype=float).reshape(t.shape[0], -1)
    if not p.shape[1]:
        return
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


def _se2_heading_findings(t, dt, theta, max_turn_rate, errors, soft) -> None:
    """The heading rules of :func:`check_trajectory` for SE(2): units, turn rate, drift, one-sample spikes."""
    theta_deg = False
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


def _se3_heading_findings(t, dt, g, max_turn_rate, errors) -> None:
    """The turn-rate rule of :func:`check_trajectory` for SE(3): the angle of each step's relative rotation."""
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


def _cost_like_findings(t, r, names, named: bool, soft) -> None:
    """The rule of :func:`check_trajectory` that finds joint columns that look like a cost rate.

    ``named``: the names are the user's (so the cost-name rule applies), not the default ``r<j>``.
    """
    if t.shape[0] < 4:
        return
    n = r.shape[1]
    uni = np.column_stack([_uniform(t, r[:, j]) for j in range(n)]) if n else r
    for j in range(n):
        others = np.delete(uni, j, axis=1)
        why = _cost_reason(uni[:, j], names[j] if named else None,
                           others if others.shape[1] else None)
        if why is not None:
            soft.append(
                f"joint column {j} ({names[j]}) looks like a cost rate, not a joint angle "
                f"({why}); if it is the cost, read it as the cost column "
                f"(Trajectory.from_csv(..., cost=<column>), geogait --cost <column>)"
            )


def _cost_findings(t, dt, c, errors) -> None:
    """The cost rules of :func:`check_trajectory`: constant, negative-dominated or spiky cost rates."""
    top = float(np.max(np.abs(c)))
    if float(np.ptp(c)) <= 8.0 * np.finfo(float).eps * top:
        errors.append(
            f"the cost rate is constant ({float(c[0]):.6g} at every sample"
            + (", all zero" if top == 0 else "")
            + "); no cost model can be fitted to it. Check that the cost column holds "
              "the measured power"
        )
        return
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
