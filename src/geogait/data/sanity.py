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

Every threshold is a named constant with its reason; the keyword
arguments of :func:`check_trajectory` override the physical limits (pass
``numpy.inf`` to switch one off).

Where the rules live (issue 26: one module per concept; every name is
re-exported here, so ``from geogait.data.sanity import X`` keeps working):

* :mod:`geogait.data.sanity_channels`: :func:`looks_like_degrees`,
  :func:`looks_like_cost` (one channel judged by its values);
* :mod:`geogait.data.sanity_trial`: :func:`check_trajectory`,
  :class:`MeasurementError`, :class:`MeasurementWarning` and the physical
  limits;
* :mod:`geogait.data.sanity_plausibility`: :func:`check_plausibility` (units
  and frames of a whole recording);
* this module: :func:`check_recording`, :func:`ensure_checked` and
  :func:`limits_trajectory`, the checks every reader runs.
"""

from __future__ import annotations

import warnings
import weakref

import numpy as np

from geogait.data.sanity_channels import (
    COST_NAME_WORDS,
    COST_NEGATIVE_TOLERANCE,
    COST_SPIKY_RATIO,
    DEGREES_MAX_SPAN,
    DEGREES_MIN_SPAN,
    MIN_OSCILLATIONS,
    RHYTHM_TOLERANCE,
    ROBUST_QUANTILE,
    looks_like_cost,
    looks_like_degrees,
)
from geogait.data.sanity_plausibility import (
    FRAME_CONSISTENCY,
    FRAME_HANDEDNESS_MARGIN,
    FRAME_LOST_SHARE,
    FRAME_LOST_TURN,
    FRAME_MIN_CYCLES,
    FRAME_MIN_TURN,
    PLAUSIBLE_CYCLE_TRAVEL,
    PLAUSIBLE_METRIC,
    PLAUSIBLE_PERIOD,
    PLAUSIBLE_TRAVEL_PER_RADIAN,
    check_plausibility,
)
from geogait.data.sanity_trial import (
    COST_SPIKE_FACTOR,
    HEADING_SPIKE_FACTOR,
    HEADING_SPIKE_MIN,
    MEASURED_MAX_ANGLE,
    MEASURED_MAX_JOINT_RATE,
    MEASURED_MAX_TURN_RATE,
    PLAUSIBLE_BODY_SPEED,
    MeasurementError,
    MeasurementWarning,
    _joint_findings,
    _limit,
    check_trajectory,
)
from geogait.errors import InputTypeError, refuse_unknown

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

#: A commanded set-point is an isolated glitch (and the commands are not used for a ``propose``
#: table's default limits) when it stands further from the median of its 5-sample neighbourhood than
#: this many times the column's typical second difference. A 5-sample median keeps smooth curves,
#: steps and staircases (a held set-point) to within their curvature, so smooth or stepped commands
#: stay below 1 and white set-point noise below about 5; issue 25's glitch (one cell + 0.6 rad, which
#: doubled the default rate limit) stands at about 250 at 100 samples per cycle and at 10 at 20.
COMMAND_GLITCH_FACTOR = 10.0
#: ... and by at least this much, radians (below it a glitch cannot loosen the 0.1 rad limit margin much).
COMMAND_GLITCH_MIN = 0.01


def _time_hint(bouts, midline: bool) -> str:
    """A note for a refusal when the bouts' period is implausibly short (time in minutes?), else ''."""
    found = [m for m in check_plausibility(bouts, midline=midline) if m.startswith("the gait's period")]
    return f" (and {found[0]})" if found else ""


# -- one check for every reader ----------------------------------------------

#: Trajectories :func:`check_recording` has passed, by ``id`` (the values are the objects themselves, held
#: weakly, so an id reused by a new object is not mistaken for a checked one). A memo, not a setting:
#: :func:`ensure_checked` skips what is in it, so a trial the CLI checked is not checked again in the fit.
_CHECKED = weakref.WeakValueDictionary()
#: The keyword arguments :func:`check_recording` passes on to :func:`check_trajectory`.
_LIMIT_NAMES = ("max_body_speed", "max_joint_rate", "max_angle", "max_turn_rate", "shape_names")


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
    UnknownOptionError
        If ``limits`` holds a name :func:`check_trajectory` does not take.
    """
    from geogait.data.recording import as_bouts

    refuse_unknown("check_recording", limits, _LIMIT_NAMES)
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
