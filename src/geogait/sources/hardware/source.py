"""A robot as a trial source: stream a gait's set-points safely, record what the robot reports.

:class:`HardwareTrialSource` lets :class:`geogait.optimize.optimizer.GaitOptimizer` run
its trials on a physical robot. The roboticist supplies two small callables
and no other code:

``send_setpoint(t, r) -> None``
    Command the set-point ``r`` (n_u,) of the actuated joints (joint angles,
    radians) at time ``t``, seconds since the start of the trial.
``read_state() -> (t, g, r) | (t, g, r, cost_rate) | None``
    The newest sample the robot has, or ``None`` when none has arrived since
    the last call. ``t`` is in seconds of the *robot's* clock, ``g`` the world
    pose ``(x, y, theta)`` (body lengths, radians), ``r`` (n,) the measured
    angles of *all* joints and ``cost_rate`` an optional instantaneous cost
    (e.g. electrical power).

A robot may have passive joints: ``actuated`` (an (n,) bool mask, one flag
per joint ``read_state`` reports) says which of the ``n`` measured joints the
``n_u`` set-points drive; the gait, the set-point table, the joint and rate
limits and the safety clamp are about the actuated joints only. The recorded
Trajectory holds the measured shape of every joint and, as ``commanded``, the
set-point in force (the last one sent) when each sample was received.

Both are called from one thread, in turn: there is no concurrency to get
right on the robot's side. (With a ``timeout``, the default, that thread is a
worker thread of the source, so that a call that blocks can be given up on;
see the watchdog below.)

Why a safety clamp
------------------
The optimizer proposes gaits from a model; a step can ask for joint angles a
robot cannot reach or (through a discontinuous or badly sampled gait) a jump
it must not attempt. Every set-point therefore passes :func:`safety_clamp`
before it is sent: it is clipped to the joint limits, and its change from the
previous set-point (the first one: from the joint angles the robot reports
before the trial) is limited to ``max_rate / rate`` per step, a rate limiter.
A gait within the limits and slower than ``max_rate`` passes unchanged; one
a little outside (:data:`GAIT_LIMIT_TOLERANCE`, :data:`GAIT_RATE_TOLERANCE`)
is bent into a safe one, and a :class:`SetpointClampWarning` says how many
set-points were changed; one further out, or beyond the plausibility bounds
(:data:`PLAUSIBLE_ANGLE`, :data:`PLAUSIBLE_JOINT_RATE`), is refused by
:func:`check_plausible_gait` before anything is sent. Before the trial a
**ramp** brings the robot from the joint angles it reports to the gait's first
set-point at ``max_rate``; without a valid reported pose nothing is sent at
all. The clamp is also available as a pure function, as are
:func:`setpoint_table` and :func:`write_setpoint_table`, so a set-point table
can be checked or played by a robot controller offline, and
:func:`limits_from_trajectory` derives :class:`JointLimits` from a recorded
trial (its range plus :data:`LIMIT_MARGIN`, its peak rate times
:data:`RATE_FACTOR`), which :func:`check_plausible_limits` checks.

Why a watchdog and sanity checks
--------------------------------
A robot link can hang (a blocked socket, a serial read without timeout) and a
sensor can glitch. Every callback is watched: one that does not return within
``timeout`` aborts the trial, and nothing more is sent (the blocked thread is
abandoned: Python cannot kill it). Samples that jump faster than physically
plausible, or hold absurd angles, are dropped and counted, and too many in a
row abort the trial (see :class:`HardwareTrialSource`).

Why the abort path saves
------------------------
Trials on hardware are expensive. If the trial is aborted (``abort``
signalled, no data for ``timeout`` seconds, ``send_setpoint`` or
``read_state`` raising, Ctrl-C), sending stops at once, the optional
``on_abort`` callable is asked to hold the robot, the samples recorded so far
are written to disk and :class:`TrialAborted` (a :class:`RuntimeError`) is
raised with the file's path and the partial trajectory. If the file cannot be
written where configured (``save_dir`` is a file, no permission), it goes to a
fallback directory (default ``tempfile.gettempdir()/geogait-trials``), a
:class:`TrialSaveWarning` names it and the report records it: the data is
never lost to a failed save. Files of complete trials are written by
:meth:`geogait.data.trajectory.Trajectory.save_npz` (readable
by ``Trajectory.load_npz`` and :class:`geogait.sources.runners.RecordedTrialSource`);
files of aborted trials carry the suffix ``.aborted.npz``.
"""

from __future__ import annotations

import concurrent.futures
import csv
import math
import os
import queue
import tempfile
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from geogait.errors import GeogaitError, InputError, InputTypeError
from geogait.data.fileio import atomic_writer
from geogait.data.sanity import PLAUSIBLE_BODY_SPEED  # one definition: the fastest plausible body, body lengths/s
from geogait.data.trajectory import MIN_SAMPLES, Trajectory, TrajectoryError, joint_mask

__all__ = [
    "HardwareTrialSource",
    "JointLimits",
    "PlausibilityError",
    "limits_from_trajectory",
    "check_plausible_limits",
    "check_plausible_gait",
    "LIMIT_MARGIN",
    "RATE_FACTOR",
    "PLAUSIBLE_ANGLE",
    "PLAUSIBLE_JOINT_RATE",
    "GAIT_LIMIT_TOLERANCE",
    "GAIT_RATE_TOLERANCE",
    "TrialAborted",
    "TrialReport",
    "SetpointClampWarning",
    "TrialSaveWarning",
    "MEASUREMENT_RATE_FACTOR",
    "UNLIMITED_RAMP_RATE",
    "PLAUSIBLE_BODY_SPEED",
    "PLAUSIBLE_TURN_RATE",
    "MEASUREMENT_JUMP_ALLOWANCE",
    "MAX_IMPLAUSIBLE_IN_A_ROW",
    "MAX_INVALID_IN_A_ROW",
    "MAX_RAMP_DURATION",
    "STATE_WAIT",
    "safety_clamp",
    "setpoint_table",
    "periodic_rows",
    "write_setpoint_table",
    "ABORTED_SUFFIX",
]

#: File-name suffix of the partial record of an aborted trial; readers of a
#: directory of trials (:class:`geogait.sources.runners.RecordedTrialSource`) skip these.
ABORTED_SUFFIX = ".aborted.npz"
_LIMIT_NAMES = ("joint_limits lower", "joint_limits upper")
_EPS = 1e-9  # seconds: what counts as "now" when comparing schedule times


#: Measured joint speed (a factor on ``max_rate``) beyond which a sample is implausible: a
#: servo that follows rate-limited set-points overshoots its commanded speed by well under 2x
#: (first-order lag, backlash); 3x leaves margin, while the glitches seen in practice (a
#: wrapped encoder, a corrupted byte, a 50 rad spike) are orders of magnitude faster.
MEASUREMENT_RATE_FACTOR = 3.0
#: Fastest plausible body turning rate, rad/s (same reasoning as PLAUSIBLE_JOINT_RATE).
PLAUSIBLE_TURN_RATE = 50.0
#: Jump between two samples always accepted, in radians (joints, heading) or body lengths
#: (position): sensor noise and quantisation (encoders ~0.002 rad, motion capture ~0.01
#: body length) with margin, so samples close together in time are not refused for noise.
MEASUREMENT_JUMP_ALLOWANCE = 0.05
#: Implausible samples in a row after which the trial is aborted (reason ``"implausible"``):
#: isolated glitches are dropped and counted; ten in a row (0.1 s at 100 Hz) mean the sensor
#: or the robot is not doing what the checks assume, and the gait must not go on.
MAX_IMPLAUSIBLE_IN_A_ROW = 10
#: Unusable samples in a row (NaN or infinite values, or implausible ones) after which the trial is
#: aborted (reason ``"invalid"``), the same limit as :data:`MAX_IMPLAUSIBLE_IN_A_ROW` for the same
#: reason: a sensor that reports NaN ten times in a row has failed, and set-points must not go on
#: blind (with ``timeout=None`` nothing else would stop them: all 101 of 101 were sent, issue 25).
MAX_INVALID_IN_A_ROW = MAX_IMPLAUSIBLE_IN_A_ROW
#: Longest pre-trial ramp, seconds of set-points. A ramp from the reported pose to the gait's
#: start that would take longer means a wrong max_rate or a robot far from the gait; the
#: trial is refused (nothing sent) rather than creeping for minutes.
MAX_RAMP_DURATION = 120.0
#: Speed (rad/s) of the pre-trial ramp of a joint without a rate limit: slow enough for any servo,
#: so a robot given no max_rate is still never jumped to the gait's start.
UNLIMITED_RAMP_RATE = 1.0
#: How long ``run`` waits for a valid pre-trial sample when ``timeout`` is None, seconds.
STATE_WAIT = 1.0
#: Real seconds the watchdog first waits for a callback before it starts to advance the
#: injected clock with ``sleep``: a callback that returns within it never costs host-clock
#: time in the watchdog, so simulated-clock trials stay deterministic.
WATCHDOG_GRACE = 0.2
#: Slices of the timeout in which the watchdog polls a slow callback (each ``sleep`` is
#: ``timeout / WATCHDOG_SLICES``).
WATCHDOG_SLICES = 20
_RATE_RTOL = 1e-9  # relative rounding allowed on a rate-limited step


class SetpointClampWarning(UserWarning):
    """Some set-points of a trial were changed by the safety clamp (out of range or too fast)."""


class TrialSaveWarning(UserWarning):
    """A trial's file could not be written where configured; it went to the fallback location."""


@dataclass(frozen=True)
class TrialReport:
    """What happened during one hardware trial (``HardwareTrialSource.last_report``).

    Attributes
    ----------
    path : Path or None
        File the trial's data was written to (None when saving is off or failed).
    aborted : str or None
        None for a complete trial, else the reason (see :class:`TrialAborted`).
    n_setpoints : int
        Set-points planned for the trial.
    n_sent : int
        Set-points actually sent.
    n_skipped : int
        Set-points not sent because the loop fell behind (the next due one was
        sent instead; the clamp's rate limit still holds per unit time).
    n_clamped : int
        Set-points the safety clamp changed.
    n_samples : int
        Samples kept.
    n_duplicates : int
        Samples dropped because their time stamp was not newer than the last
        kept one (duplicates or out of order).
    n_invalid : int
        Samples dropped because they held NaN or infinite values.
    wall_time : float
        Duration of the trial on the host's clock, seconds.
    n_ramp : int
        Set-points of the pre-trial ramp sent (from the robot's reported
        joint angles to the gait's first set-point; not part of ``n_sent``).
    n_implausible : int
        Samples dropped by the measurement sanity checks (a joint or pose
        jump faster than physically plausible, or an absurd angle).
    save_error : str or None
        Why saving to the configured location failed (the data then went to
        the fallback location, ``path``), else None.
    """

    path: Path | None
    aborted: str | None
    n_setpoints: int
    n_sent: int
    n_skipped: int
    n_clamped: int
    n_samples: int
    n_duplicates: int
    n_invalid: int
    wall_time: float
    n_ramp: int = 0
    n_implausible: int = 0
    save_error: str | None = None


class TrialAborted(GeogaitError, RuntimeError):
    """A hardware trial stopped early; the data recorded so far was saved.

    Attributes
    ----------
    reason : str
        ``"abort"`` (signalled), ``"timeout"`` (no new sample, or a callback
        blocked, for ``timeout`` seconds), ``"error"`` (a callback raised),
        ``"interrupted"`` (KeyboardInterrupt), ``"too few samples"``,
        ``"implausible"`` (too many implausible measurements in a row),
        ``"invalid"`` (too many unusable measurements, NaN or infinite, in a row),
        ``"no state"`` (no valid joint angles before the trial: nothing was
        sent), ``"refused"`` (the pre-trial ramp would take longer than
        :data:`MAX_RAMP_DURATION`: nothing was sent) or ``"hung"`` (a
        callback of an earlier trial is still blocked: nothing was called).
        For ``"error"`` and ``"interrupted"`` the original exception is
        ``__cause__``.
    path : Path or None
        The ``.aborted.npz`` file holding the samples so far (None when no
        save location was configured, nothing was sent, or writing failed
        also at the fallback location). With at least
        :data:`~geogait.data.trajectory.MIN_SAMPLES` samples it is a
        ``Trajectory.save_npz`` file, otherwise a plain ``.npz`` of the arrays
        ``t``, ``r``, ``g``, ``commanded`` (and ``cost_rate``; ``actuated``
        when some joints are passive).
    trajectory : Trajectory or None
        The partial trajectory (None with too few samples).
    n_samples : int
        Samples recorded before the abort.
    report : TrialReport
        Counts of set-points and samples.
    """

    def __init__(self, message: str, *, reason: str, path: Path | None,
                 trajectory: Trajectory | None, n_samples: int, report: TrialReport):
        super().__init__(message)
        self.reason, self.path, self.trajectory = reason, path, trajectory
        self.n_samples, self.report = int(n_samples), report

    def __reduce__(self):  # keyword-only fields: pickle (e.g. across joblib workers) explicitly
        return (_rebuild_trial_aborted, (str(self), self.reason, self.path, self.trajectory,
                                         self.n_samples, self.report))


def _rebuild_trial_aborted(message, reason, path, trajectory, n_samples, report):
    return TrialAborted(message, reason=reason, path=path, trajectory=trajectory,
                        n_samples=n_samples, report=report)


# --------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------

def _positive(who: str, name: str, value: Any, *, allow_inf: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputTypeError(f"{who}: {name} must be a number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not (v > 0 and (allow_inf or np.isfinite(v))):
        raise InputError(f"{who}: {name} must be a positive{'' if allow_inf else ' finite'} number, "
                         f"got {value!r}")
    return v


def _per_joint(who: str, name: str, value: Any, n: int) -> np.ndarray:
    """A scalar or (n,) array as a float array of shape (n,)."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputTypeError(f"{who}: {name} must be a number or an array of {n} numbers, "
                        f"got {value!r}") from None
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape != (n,):
        raise InputError(f"{who}: {name} must be a scalar or have shape ({n},) (one value per "
                         f"shape variable), got shape {a.shape}")
    return a


def _limit_arrays(who: str, lower, upper, max_rate, n: int, names=("lower", "upper")):
    """Validated (lower, upper, max_rate) arrays of shape (n,); None means unlimited."""
    lo = np.full(n, -np.inf) if lower is None else _per_joint(who, names[0], lower, n)
    hi = np.full(n, np.inf) if upper is None else _per_joint(who, names[1], upper, n)
    if np.isnan(lo).any() or np.isnan(hi).any():
        raise InputError(f"{who}: joint limits contain NaN (lower={lo}, upper={hi})")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        j = int(bad[0])
        raise InputError(f"{who}: lower limit {lo[j]!r} is above the upper limit {hi[j]!r} for "
                         f"shape variable {j}; give (lower, upper) with lower <= upper")
    if max_rate is None:
        mr = np.full(n, np.inf)
    else:
        mr = _per_joint(who, "max_rate", max_rate, n)
        if not np.all(mr > 0):  # also rejects NaN
            raise InputError(f"{who}: max_rate must be positive (rad/s; np.inf for no limit), got {mr}")
    return lo, hi, mr


def _split_joint_limits(who: str, joint_limits):
    """``joint_limits`` -> (lower, upper): None, a scalar L (-> (-L, L)) or a pair (lower, upper)."""
    if joint_limits is None:
        return None, None
    if isinstance(joint_limits, JointLimits):
        return joint_limits.lower, joint_limits.upper
    if isinstance(joint_limits, (tuple, list)):
        if len(joint_limits) == 2:
            return joint_limits[0], joint_limits[1]
    elif isinstance(joint_limits, np.ndarray) and joint_limits.ndim > 0:
        if joint_limits.shape[0] != 2:
            raise InputError(f"{who}: joint_limits as an array must have shape (2,) or (2, n) "
                             f"as (lower, upper), got shape {joint_limits.shape}")
        return joint_limits[0], joint_limits[1]
    elif isinstance(joint_limits, (int, float, np.integer, np.floating, np.ndarray)) \
            and not isinstance(joint_limits, bool):
        L = float(joint_limits)
        if not L > 0:
            raise InputError(f"{who}: a scalar joint_limits L means (-L, L) and must be positive, "
                             f"got {joint_limits!r}")
        return -L, L
    raise InputError(f"{who}: joint_limits must be None, a positive scalar L (meaning (-L, L)) or a "
                     f"pair (lower, upper) of scalars or per-joint arrays, got {joint_limits!r}")


def _evaluate_gait(who: str, gait, phi: np.ndarray) -> np.ndarray:
    if not callable(gait):
        raise InputTypeError(f"{who}: gait must be a callable of phase (radians, shape (K,)) returning "
                        f"shapes (K, n), got {type(gait).__name__}")
    r = np.asarray(gait(phi), dtype=float)
    if r.ndim == 1 and r.shape[0] == phi.shape[0]:
        r = r[:, None]
    if r.ndim != 2 or r.shape[0] != phi.shape[0] or r.shape[1] < 1:
        raise InputError(f"{who}: gait(phi) for phases of shape {phi.shape} must return shapes of "
                         f"shape ({phi.shape[0]}, n), got shape {r.shape}")
    bad = np.flatnonzero(~np.isfinite(r).all(axis=1))
    if bad.size:
        k = int(bad[0])
        raise InputError(f"{who}: gait returned a non-finite shape {r[k]} at phase {phi[k]!r}; "
                         f"check the gait's parameters")
    return r


# --------------------------------------------------------------------------
# plausibility bounds: limits from a recorded trial, checks before anything is sent
# --------------------------------------------------------------------------

#: Margin (radians, about 6 degrees) added on each side of the joint range seen in a recorded
#: trial by :func:`limits_from_trajectory`. Reason: the optimizer's next gait is one bounded
#: step (Mahalanobis distance 9.5) from the recorded one, so it may reach a little beyond the
#: recorded range, but not far: the robot was seen to be safe, and the model has data, only
#: near that range.
LIMIT_MARGIN = 0.1
#: Factor on the peak joint speed seen in a recorded trial (:func:`limits_from_trajectory`).
#: Reason: a step may speed the gait up modestly (a larger amplitude at the same period);
#: one and a half times the fastest speed the robot was seen to follow allows that and
#: nothing like the 10-300x speed-ups of a runaway proposal.
RATE_FACTOR = 1.5
#: Largest joint angle (radians, absolute) geogait commands: joint limits, gaits, and the samples
#: streamed back from a robot it commands (recordings from elsewhere are judged by the wider
#: :data:`geogait.data.sanity.MEASURED_MAX_ANGLE`, since geogait sends them nothing). Two full turns either way: no revolute joint of a locomoting robot needs
#: more, while the faults seen in practice (degrees taken as radians, a 50 rad amplitude, an
#: encoder glitch) are far beyond it.
PLAUSIBLE_ANGLE = 4 * math.pi
#: Largest joint speed (rad/s) geogait commands (limits, gaits; streamed samples of passive or
#: unlimited joints); recordings are judged by :data:`geogait.data.sanity.MEASURED_MAX_JOINT_RATE`. Hobby
#: servos reach about 10 rad/s (0.1 s per 60 degrees), fast industrial joints 10-20 rad/s;
#: 50 rad/s leaves room for the fastest direct-drive actuators and still catches a
#: set-point table of hundreds of rad/s.
PLAUSIBLE_JOINT_RATE = 50.0
#: How far (radians) a gait may leave the joint limits and still be run, bent by the safety
#: clamp (:func:`check_plausible_gait`). A gait a little outside is clipped flat there and
#: is still nearly the gait the optimizer proposed; one that leaves them by more than about
#: 30 degrees would run as a different gait (and usually signals a bad step or wrong limits).
GAIT_LIMIT_TOLERANCE = 0.5
#: How much faster than ``max_rate`` (a factor) a gait may be and still be run, slowed by the
#: rate limiter (:func:`check_plausible_gait`). Up to twice too fast the limiter lags the gait
#: and flattens its fastest parts; beyond it, the executed gait loses much of its amplitude
#: and is no longer the proposed one.
GAIT_RATE_TOLERANCE = 2.0


class PlausibilityError(InputError):
    """Joint limits or a gait beyond geogait's plausibility bounds; refused before anything is sent.

    An :class:`~geogait.errors.InputError` (so also a ``ValueError``); the message names the
    value, the bound it breaks and what to do.
    """


def _float_vector(where: str, name: str, value: Any) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputTypeError(f"{where}: {name} must be numbers, got {type(value).__name__} "
                             f"{value!r:.100}") from None
    if a.ndim > 1:
        raise InputError(f"{where}: {name} must be a scalar or a 1-D array (one value per "
                         f"actuated joint), got shape {a.shape}")
    return a


def _fmt(values: np.ndarray, digits: int = 4) -> str:
    return "[" + ", ".join(f"{v:.{digits}g}" for v in np.asarray(values, dtype=float)) + "]"


@dataclass(frozen=True, eq=False)
class JointLimits:
    """Joint and rate limits of the ``n_u`` actuated joints, the input of the safety clamp.

    Attributes
    ----------
    lower, upper : ndarray (n_u,)
        Joint limits, radians (``-inf``/``inf``: unlimited on that side).
    max_rate : ndarray (n_u,)
        Largest joint speed, rad/s (``inf``: unlimited).

    Scalars are broadcast to the length of the 1-D entries. The arrays are
    read-only. Nothing here judges plausibility; :func:`check_plausible_limits`
    does. ``joint_limits=`` of :func:`setpoint_table` and
    :class:`HardwareTrialSource` accept a ``JointLimits`` (its ``max_rate``
    is then used unless ``max_rate=`` is given).
    """

    lower: np.ndarray
    upper: np.ndarray
    max_rate: np.ndarray

    def __post_init__(self) -> None:
        where = "JointLimits"
        arrays = [_float_vector(where, k, getattr(self, k)) for k in ("lower", "upper", "max_rate")]
        sizes = {a.size for a in arrays if a.ndim == 1}
        if len(sizes) > 1:
            raise InputError(f"{where}: lower, upper and max_rate have different lengths "
                             f"{[a.size for a in arrays]}; give one value per actuated joint")
        n = sizes.pop() if sizes else 1
        if n < 1:
            raise InputError(f"{where}: limits for at least one joint are needed, got empty arrays")
        for key, a in zip(("lower", "upper", "max_rate"), arrays):
            a = np.array(np.broadcast_to(a, (n,)), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, key, a)

    def __eq__(self, other) -> bool:
        if not isinstance(other, JointLimits):
            return NotImplemented
        return all(np.array_equal(getattr(self, k), getattr(other, k))
                   for k in ("lower", "upper", "max_rate"))

    __hash__ = None  # arrays: not hashable

    @property
    def n_u(self) -> int:
        """Number of actuated joints."""
        return int(self.lower.size)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)``, as ``joint_limits=`` takes it."""
        return self.lower, self.upper

    def describe(self) -> str:
        """One line for people: each joint's range (rad) and largest speed (rad/s)."""
        parts = [f"r{j} [{lo:.4g}, {hi:.4g}] rad, <= {mr:.4g} rad/s"
                 for j, (lo, hi, mr) in enumerate(zip(self.lower, self.upper, self.max_rate))]
        return "joint limits: " + "; ".join(parts)

    def to_dict(self) -> dict:
        """``{"lower": [...], "upper": [...], "max_rate": [...]}`` as plain floats (radians, rad/s)."""
        return {"lower": [float(v) for v in self.lower], "upper": [float(v) for v in self.upper],
                "max_rate": [float(v) for v in self.max_rate]}

    @classmethod
    def from_dict(cls, d: dict) -> "JointLimits":
        """The inverse of :meth:`to_dict`; the message names a missing key."""
        if not isinstance(d, dict):
            raise InputTypeError(f"JointLimits.from_dict: expected a dict with lower, upper and "
                                 f"max_rate, got {type(d).__name__}")
        missing = [k for k in ("lower", "upper", "max_rate") if k not in d]
        if missing:
            raise InputError(f"JointLimits.from_dict: missing {', '.join(missing)} (have "
                             f"{sorted(map(str, d))[:10]})")
        return cls(d["lower"], d["upper"], d["max_rate"])


def limits_from_trajectory(trajectory: Trajectory, *, margin: float = LIMIT_MARGIN,
                           rate_factor: float = RATE_FACTOR) -> JointLimits:
    """Joint and rate limits of the actuated joints from a recorded trial.

    For each actuated joint, the values are the trajectory's ``commanded``
    set-points if it has them, else the measured ``r[:, trajectory.actuated_mask]``;
    ``lower = min - margin``, ``upper = max + margin`` and
    ``max_rate = rate_factor * peak |rate|``, the rate being the derivative of
    those values by the trajectory's own differentiation method (for measured
    joints: ``trajectory.rdot``). Defaults :data:`LIMIT_MARGIN` (0.1 rad) and
    :data:`RATE_FACTOR` (1.5); see them for the reasons. The result is not
    checked for plausibility; call :func:`check_plausible_limits`.

    Raises :class:`~geogait.errors.InputError` for a bad ``margin`` /
    ``rate_factor`` or a trial whose actuated joints never move (no rate to
    scale).
    """
    where = "limits_from_trajectory"
    if not isinstance(trajectory, Trajectory):
        raise InputTypeError(f"{where}: trajectory must be a geogait Trajectory, got "
                             f"{type(trajectory).__name__}")
    for name, v, ok in (("margin", margin, lambda x: x >= 0), ("rate_factor", rate_factor, lambda x: x > 0)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not (math.isfinite(float(v)) and ok(float(v))):
            raise InputError(f"{where}: {name} must be a finite number "
                             f"{'>= 0' if name == 'margin' else '> 0'}, got {v!r}")
    mask = trajectory.actuated_mask
    if trajectory.commanded is not None:
        values = np.asarray(trajectory.commanded, dtype=float)
        rates = np.asarray(trajectory.differentiation.derivative(trajectory.t, values), dtype=float)
        what = "commanded set-points"
    else:
        values = np.asarray(trajectory.r, dtype=float)[:, mask]
        rates = np.asarray(trajectory.rdot, dtype=float)[:, mask]
        what = "measured actuated joints"
    peak = np.abs(rates).max(axis=0)
    still = np.flatnonzero(~(peak > 0))
    if still.size:
        raise InputError(f"{where}: the {what} of joint {int(still[0])} never move in this trial "
                         f"(peak rate {peak[still[0]]!r} rad/s), so no rate limit can be derived "
                         f"from it; give the limits explicitly")
    return JointLimits(values.min(axis=0) - float(margin), values.max(axis=0) + float(margin),
                       float(rate_factor) * peak)


def _plausible_arrays(lo: np.ndarray, hi: np.ndarray, mr: np.ndarray, where: str,
                      allow_unlimited: bool) -> None:
    """The checks of :func:`check_plausible_limits` on arrays (inf allowed if ``allow_unlimited``)."""
    for name, a in (("lower", lo), ("upper", hi), ("max_rate", mr)):
        bad = np.flatnonzero(np.isnan(a) if allow_unlimited else ~np.isfinite(a))
        if bad.size:
            j = int(bad[0])
            raise PlausibilityError(f"{where}: {name} limit of joint {j} is {a[j]!r}; limits must be "
                                    f"finite numbers" + (" (inf for no limit)" if allow_unlimited else ""))
    for name, a in (("lower", lo), ("upper", hi)):
        bad = np.flatnonzero(np.isfinite(a) & (np.abs(a) > PLAUSIBLE_ANGLE))
        if bad.size:
            j = int(bad[0])
            raise PlausibilityError(
                f"{where}: {name} joint limit of joint {j} is {a[j]:.6g} rad, beyond the plausible "
                f"|angle| <= PLAUSIBLE_ANGLE = {PLAUSIBLE_ANGLE:.4g} rad (two turns); are the limits "
                f"in degrees? give them in radians" + (", or None for no limit" if allow_unlimited else ""))
    bad = np.flatnonzero(~(lo < hi))
    if bad.size:
        j = int(bad[0])
        raise PlausibilityError(f"{where}: lower limit {lo[j]:.6g} rad is not below the upper limit "
                                f"{hi[j]:.6g} rad for joint {j}; give lower < upper")
    bad = np.flatnonzero(~(mr > 0))
    if bad.size:
        j = int(bad[0])
        raise PlausibilityError(f"{where}: max_rate of joint {j} is {mr[j]!r} rad/s; it must be positive")
    bad = np.flatnonzero(np.isfinite(mr) & (mr > PLAUSIBLE_JOINT_RATE))
    if bad.size:
        j = int(bad[0])
        raise PlausibilityError(
            f"{where}: max_rate of joint {j} is {mr[j]:.6g} rad/s, beyond the plausible "
            f"PLAUSIBLE_JOINT_RATE = {PLAUSIBLE_JOINT_RATE:g} rad/s (fast servos reach ~10 rad/s); "
            f"give the joint's real top speed in rad/s" + (", or None for no limit" if allow_unlimited else ""))


def check_plausible_limits(limits: JointLimits, *, where: str, allow_unlimited: bool = False) -> None:
    """Refuse joint limits no robot has; returns None when they are plausible.

    Refused (:class:`PlausibilityError`, an InputError/ValueError, the
    message naming the value and the bound): a non-finite entry (unless
    ``allow_unlimited``, which accepts ``inf`` meaning "no limit", never NaN),
    ``|lower|`` or ``|upper|`` beyond :data:`PLAUSIBLE_ANGLE` (4 pi rad),
    ``lower >= upper``, ``max_rate <= 0`` or beyond
    :data:`PLAUSIBLE_JOINT_RATE` (50 rad/s). ``where`` prefixes the message
    (e.g. ``"propose --joint-limits"``).
    """
    if not isinstance(limits, JointLimits):
        raise InputTypeError(f"{where}: limits must be a JointLimits, got {type(limits).__name__}")
    _plausible_arrays(limits.lower, limits.upper, limits.max_rate, where, allow_unlimited)


def check_plausible_gait(gait, limits: JointLimits | None, *, period: float, where: str,
                         n_phases: int = 256, tolerance: float = GAIT_LIMIT_TOLERANCE,
                         rate_tolerance: float = GAIT_RATE_TOLERANCE) -> None:
    """Refuse a gait that no safety clamp should be asked to bend into a safe one.

    The gait is sampled at ``n_phases`` phases over one cycle; its joint speed
    is the forward difference over the circle times ``2 pi / period`` (rad/s).
    Refused with :class:`PlausibilityError` (message: which joint, at which
    phase, by how much, what to do): any ``|angle|`` beyond
    :data:`PLAUSIBLE_ANGLE` or speed beyond :data:`PLAUSIBLE_JOINT_RATE` (even
    without limits); with ``limits``, a set-point more than ``tolerance`` rad
    (:data:`GAIT_LIMIT_TOLERANCE`) outside ``[lower, upper]`` or a speed above
    ``rate_tolerance * max_rate`` (:data:`GAIT_RATE_TOLERANCE`). Within
    these, :func:`safety_clamp` makes the gait safe (clipping and rate
    limiting what is left over). A gait that is not a callable returning
    finite (K, n_u) shapes raises InputError / InputTypeError. Use it before
    anything is sent to a robot or written as a set-point table.
    """
    period = _positive(where, "period", period)
    if isinstance(n_phases, bool) or not isinstance(n_phases, (int, np.integer)) or n_phases < 8:
        raise InputError(f"{where}: n_phases must be an integer >= 8, got {n_phases!r}")
    tolerance = float(tolerance)
    rate_tolerance = float(rate_tolerance)
    if not (tolerance >= 0 and math.isfinite(tolerance)) or not (rate_tolerance >= 1 and
                                                                  math.isfinite(rate_tolerance)):
        raise InputError(f"{where}: tolerance must be finite >= 0 rad and rate_tolerance finite >= 1, "
                         f"got {tolerance!r} and {rate_tolerance!r}")
    if limits is not None and not isinstance(limits, JointLimits):
        raise InputTypeError(f"{where}: limits must be a JointLimits or None, got {type(limits).__name__}")
    phi = 2 * np.pi * np.arange(int(n_phases)) / int(n_phases)
    r = _evaluate_gait(where, gait, phi)
    n_u = r.shape[1]
    rate = np.abs(np.roll(r, -1, axis=0) - r) * (int(n_phases) / period)  # (K, n_u), rad/s

    def refuse(what: str, values: np.ndarray, fix: str):
        k, j = np.unravel_index(int(np.argmax(values)), values.shape)
        raise PlausibilityError(f"{where}: the gait {what(k, j)}; {fix}")

    if np.abs(r).max() > PLAUSIBLE_ANGLE:
        refuse(lambda k, j: f"reaches {r[k, j]:.6g} rad on joint {j} at phase {phi[k]:.3f} rad, beyond "
                            f"the plausible |angle| <= PLAUSIBLE_ANGLE = {PLAUSIBLE_ANGLE:.4g} rad",
               np.abs(r), "check the gait's parameters (radians, not degrees) and reduce its amplitude")
    if rate.max() > PLAUSIBLE_JOINT_RATE:
        refuse(lambda k, j: f"moves joint {j} at {rate[k, j]:.6g} rad/s near phase {phi[k]:.3f} rad "
                            f"(period {period:g} s), beyond the plausible PLAUSIBLE_JOINT_RATE = "
                            f"{PLAUSIBLE_JOINT_RATE:g} rad/s",
               rate, "reduce the amplitude, lengthen the period or smooth the gait")
    if limits is None:
        return
    if limits.n_u != n_u:
        raise InputError(f"{where}: the gait has {n_u} shape variables but the limits are for "
                         f"{limits.n_u} joints; give limits for the gait's actuated joints")
    excess = np.maximum(limits.lower - r, r - limits.upper)  # > 0 outside, rad
    if excess.max() > tolerance:
        refuse(lambda k, j: f"leaves the joint limits [{limits.lower[j]:.4g}, {limits.upper[j]:.4g}] "
                            f"rad of joint {j} by {excess[k, j]:.4g} rad (reaching {r[k, j]:.4g} rad at "
                            f"phase {phi[k]:.3f} rad), more than the tolerance {tolerance:g} rad",
               excess, "reduce the gait's amplitude or offset, or widen the joint limits if the "
                       "robot can safely go there")
    over = rate / (rate_tolerance * limits.max_rate)
    if over.max() > 1:
        refuse(lambda k, j: f"moves joint {j} at {rate[k, j]:.4g} rad/s near phase {phi[k]:.3f} rad "
                            f"(period {period:g} s), {rate[k, j] / limits.max_rate[j]:.3g} times its "
                            f"max_rate {limits.max_rate[j]:.4g} rad/s (tolerated: {rate_tolerance:g} times)",
               over, "lengthen the period, reduce the amplitude, or raise max_rate if the joint is "
                     "that fast")


# --------------------------------------------------------------------------
# pure functions: the clamp and the set-point table
# --------------------------------------------------------------------------

def safety_clamp(setpoints, dt: float, lower=None, upper=None, max_rate=None, start=None) -> np.ndarray:
    """Clip set-points to joint limits and limit their rate of change.

    Parameters
    ----------
    setpoints : array_like, shape (T, n) or (T,)
        Shape set-points in sending order, one row per step of ``dt``.
    dt : float
        Seconds between consecutive set-points (``1 / rate``).
    lower, upper : float, array_like (n,) or None
        Joint limits (radians); None is unlimited on that side.
    max_rate : float, array_like (n,) or None
        Largest joint speed (rad/s); None (or ``np.inf``) is unlimited. No
        set-point differs from the one before by more than ``max_rate * dt``.
    start : array_like (n,), optional
        The set-point (or measured joint angles) before the first one; the
        first output is then also within ``max_rate * dt`` of ``start``
        (clipped into the limits). Without it the first set-point is only
        clipped.

    Returns
    -------
    ndarray, same shape as ``setpoints``
        ``y`` with ``lower <= y <= upper`` and ``|y[k] - y[k-1]| <= max_rate * dt``
        (to rounding) for every joint and step. Each output row moves from the
        previous one towards the clipped set-point by as much as the rate limit
        allows, so a slow, in-range sequence is returned unchanged, exactly,
        and a sequence that jumps is followed at the largest allowed speed.

    Notes
    -----
    Clipping is vectorised over time. The rate limiter is a recursion (each
    row depends on the one before); it runs row by row (vectorised over
    joints) only from a step that violates the limit until the output has
    caught up with the clipped set-points; the rest is checked vectorised.
    Once caught up, the output equals the clipped set-points exactly.
    """
    who = "safety_clamp"
    dt = _positive(who, "dt", dt)
    x = np.array(setpoints, dtype=float)
    one_d = x.ndim == 1
    if one_d:
        x = x[:, None]
    if x.ndim != 2 or x.shape[1] < 1:
        raise ValueError(f"{who}: setpoints must have shape (T, n) or (T,), got {np.shape(setpoints)}")
    if not np.isfinite(x).all():
        k = int(np.flatnonzero(~np.isfinite(x).all(axis=1))[0])
        raise ValueError(f"{who}: setpoints[{k}] = {x[k]} is not finite; a NaN or inf set-point "
                         f"cannot be made safe; fix the gait")
    n = x.shape[1]
    lo, hi, mr = _limit_arrays(who, lower, upper, max_rate, n)
    y = np.clip(x, lo, hi)
    prev = None
    if start is not None:
        prev = np.array(start, dtype=float).reshape(-1)
        if prev.shape != (n,) or not np.isfinite(prev).all():
            raise ValueError(f"{who}: start must be {n} finite numbers (the set-point before the "
                             f"first), got {start!r}")
        prev = np.clip(prev, lo, hi)
    step = mr * dt  # (n,), inf where unlimited
    if np.isfinite(step).any():
        k, last = 0, prev  # next row to check; the output before it (None: no constraint on row 0)
        while k < y.shape[0]:
            # vectorised: the first row from k on that the rate limit changes
            # (without a start, row 0 is compared with itself: it is never rate-limited)
            head = y[k:k + 1] if last is None else last[None]
            jumps = (np.abs(np.diff(np.concatenate([head, y[k:]]), axis=0)) > step).any(axis=1)
            rows = np.flatnonzero(jumps)
            if not rows.size:
                break
            k0 = k + int(rows[0])
            if k0 > k:
                last = y[k0 - 1].copy()
            # the recursion, until the output has caught up with the clipped set-points again
            j = k0
            for j in range(k0, y.shape[0]):
                delta = y[j] - last
                ok = np.abs(delta) <= step
                last = np.clip(np.where(ok, y[j], last + np.clip(delta, -step, step)), lo, hi)
                y[j] = last
                if ok.all():
                    break
            k = j + 1
    return y[:, 0] if one_d else y


def periodic_rows(period: float, rate: float) -> int:
    """Rows per cycle of a periodic set-point table: ``N = ceil(period * rate)`` (at least 2).

    A table meant to be repeated must span a whole cycle in whole rows, or
    each repetition stretches the cycle: rows ``1 / rate`` apart span
    ``ceil(period * rate) / rate`` seconds, up to one row more than ``period``
    (1.7 % at 1.2 s and 50 Hz). With ``N`` rows of ``period / N`` seconds the
    table plays ``period`` exactly, at ``N / period`` Hz: never slower than
    ``rate``, faster by less than one row per cycle, so each row's step under
    a rate limit is never larger than at ``rate``.

    Parameters
    ----------
    period : float
        Seconds per cycle (positive, finite).
    rate : float
        The requested set-point rate, Hz (positive, finite).

    Returns
    -------
    int
        ``N``, the rows per cycle; the row interval is ``period / N``.

    Raises
    ------
    InputError, InputTypeError
        If ``period`` or ``rate`` is not a positive finite number (or not a number).
    """
    who = "periodic_rows"
    period = _positive(who, "period", period)
    rate = _positive(who, "rate", rate)
    return max(2, int(math.ceil(period * rate * (1 - 1e-9))))


def setpoint_table(gait, period: float, rate: float, cycles: float, *, joint_limits=None,
                   max_rate=None, start=None, periodic: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The set-point stream of ``cycles`` cycles of ``gait``, sampled at ``rate``.

    Parameters
    ----------
    gait : callable
        Phase in radians (K,) -> shapes (K, n), e.g.
        :meth:`geogait.optimize.parametrize.GaitParametrization.gait`.
    period : float
        Seconds per cycle; the phase of time ``t`` is ``2 pi t / period``.
    rate : float
        Set-points per second (Hz).
    cycles : float
        Number of cycles; the table covers ``0 <= t <= cycles * period``.
    joint_limits, max_rate, start : optional
        If either limit is given the table is passed through
        :func:`safety_clamp` (``joint_limits`` as in
        :class:`HardwareTrialSource`, or a :class:`JointLimits`, whose
        ``max_rate`` is used unless ``max_rate`` is given), so the table can be
        played as it is. With ``start`` (the robot's joint angles before the
        table) the first set-point is also within ``max_rate / rate`` of
        ``start``.
    periodic : bool
        False (default): rows ``1 / rate`` apart covering
        ``0 <= t <= cycles * period`` (a one-off stream, as
        :class:`HardwareTrialSource` plays). True: a table to be repeated
        cycle after cycle, which plays ``period`` exactly: ``N =``
        :func:`periodic_rows` rows per cycle, ``period / N`` seconds apart
        (the actual rate is ``N / period`` Hz, at least ``rate``), and
        ``round(cycles * N)`` rows, without the closing row at
        ``cycles * period`` (row 0 of the next repetition). The rate limit of
        the clamp then applies per ``period / N`` seconds.

    Returns
    -------
    t : ndarray (K,)
        ``k / rate`` seconds (``periodic``: ``k * period / N``) for ``k = 0 .. K-1``.
    r : ndarray (K, n)
        Set-points, radians.

    Raises
    ------
    InputError, InputTypeError
        If ``period``, ``rate`` or ``cycles`` is not a positive finite number (or not a number).
    ValueError
        If the table would have fewer than two set-points.
    """
    who = "setpoint_table"
    period = _positive(who, "period", period)
    rate = _positive(who, "rate", rate)
    cycles = _positive(who, "cycles", cycles)
    if periodic:
        rows = periodic_rows(period, rate)
        dt = period / rows
        K = int(round(cycles * rows))
    else:
        dt = 1.0 / rate
        K = int(math.floor(cycles * period * rate + 1e-9)) + 1
    if K < 2:
        raise ValueError(f"{who}: cycles * period * rate = {cycles * period * rate:g} gives fewer than "
                         f"two set-points; raise the rate or the number of cycles")
    t = np.arange(K) * dt if periodic else np.arange(K) / rate
    r = _evaluate_gait(who, gait, 2 * np.pi * t / period)
    if isinstance(joint_limits, JointLimits) and max_rate is None:
        max_rate = joint_limits.max_rate
    if joint_limits is not None or max_rate is not None:
        lower, upper = _split_joint_limits(who, joint_limits)
        _limit_arrays(who, lower, upper, max_rate, r.shape[1], _LIMIT_NAMES)
        r = safety_clamp(r, dt, lower, upper, max_rate, start=start)
    return t, r


def write_setpoint_table(path, t, r, *, delimiter: str = ",") -> Path:
    """Write a set-point table as CSV with header ``t,r0,...,r{n-1}``; returns the path.

    Values are written in their shortest exact form (``repr``), so reading
    the file back (e.g. ``numpy.loadtxt(path, delimiter=",", skiprows=1)``)
    gives identical numbers. The file is written to a temporary name and
    renamed, so an existing table is never left half written.
    """
    who = "write_setpoint_table"
    t = np.asarray(t, dtype=float)
    r = np.asarray(r, dtype=float)
    if r.ndim == 1:
        r = r[:, None]
    if t.ndim != 1 or r.ndim != 2 or r.shape[0] != t.shape[0] or t.shape[0] == 0:
        raise ValueError(f"{who}: t must have shape (K,) and r (K, n) with K >= 1, got {t.shape} "
                         f"and {r.shape}")
    if not (np.isfinite(t).all() and np.isfinite(r).all()):
        raise ValueError(f"{who}: t and r must be finite")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"{who}: t must be strictly increasing")
    path = Path(path)
    with atomic_writer(path, "w", newline="") as fh:
        writer = csv.writer(fh, delimiter=delimiter, lineterminator="\n")
        writer.writerow(["t"] + [f"r{i}" for i in range(r.shape[1])])
        writer.writerows([repr(v) for v in row] for row in np.column_stack([t, r]).tolist())
    return path


# --------------------------------------------------------------------------
# the trial source
# --------------------------------------------------------------------------

class _Stop(Exception):
    """Internal: leave the streaming loop for ``reason``."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


# --------------------------------------------------------------------------
# the watchdog: user callbacks in a worker thread, timed by the injected clock
# --------------------------------------------------------------------------

class _Worker:
    """One daemon thread that runs the user's callbacks in turn (a daemon: a hung call never
    keeps the interpreter from exiting)."""

    def __init__(self):
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._loop, name="geogait-robot-callbacks", daemon=True)
        self._thread.start()

    def _loop(self):
        while True:
            item = self._queue.get()
            if item is None:
                return
            fut, fn, args = item
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                fut.set_result(fn(*args))
            except BaseException as exc:  # KeyboardInterrupt too: handed back to the caller
                fut.set_exception(exc)

    def submit(self, fn, *args) -> concurrent.futures.Future:
        fut: concurrent.futures.Future = concurrent.futures.Future()
        self._queue.put((fut, fn, args))
        return fut

    def close(self):
        self._queue.put(None)


def _wait_watched(fut: concurrent.futures.Future, name: str, timeout: float, clock, sleep):
    """The callback's result, or _Stop("timeout") once it blocked ``timeout`` s of ``clock``."""
    start = clock()
    concurrent.futures.wait([fut], timeout=min(WATCHDOG_GRACE, timeout))
    while not fut.done():
        if clock() - start >= timeout * (1 - 1e-9):  # (rounding of a simulated clock's sums)
            raise _Stop("timeout", f"{name} did not return within the timeout of {timeout:g} s; the "
                                   f"call is abandoned (a Python thread cannot be killed) and nothing "
                                   f"more is sent")
        sleep(timeout / WATCHDOG_SLICES)  # fixed slices: at most one slice late, never a Zeno loop
        concurrent.futures.wait([fut], timeout=0.01)
    return fut.result()


# --------------------------------------------------------------------------
# samples
# --------------------------------------------------------------------------

def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


class _Samples:
    """Collects samples from ``read_state``: validation, dropping duplicates, invalid and
    implausible ones.

    ``joint_speed`` (n,) is the fastest plausible speed of each joint (rad/s); a sample whose
    joints, position or heading moved further from the last accepted sample than physically
    plausible (speed * time + :data:`MEASUREMENT_JUMP_ALLOWANCE`), or with an angle beyond
    :data:`PLAUSIBLE_ANGLE`, is dropped and counted (``implausible``). While ``keep`` is False
    (the pre-trial ramp) accepted samples only move the reference, they are not recorded.
    """

    def __init__(self, n: int, last_t: float = -np.inf, actuated: np.ndarray | None = None,
                 joint_speed: np.ndarray | None = None, step_allowance: np.ndarray | None = None):
        self.n, self.last_t = n, last_t
        # a servo may reach a new set-point (one rate step away) between two reads at any read rate
        self.step_allowance = np.zeros(n) if step_allowance is None else step_allowance
        self.actuated = np.ones(n, dtype=bool) if actuated is None else actuated
        self.joint_speed = np.full(n, PLAUSIBLE_JOINT_RATE) if joint_speed is None else joint_speed
        self.t: list[float] = []
        self.g: list[np.ndarray] = []
        self.r: list[np.ndarray] = []
        self.cmd: list[np.ndarray] = []  # the set-point in force when each kept sample arrived
        self.cost: list[float] = []  # NaN where a sample had no cost rate
        self.duplicates = self.invalid = self.implausible = 0
        self.implausible_run = 0  # implausible samples since the last accepted one
        self.unusable_run = 0  # invalid (NaN/inf) or implausible samples since the last accepted one
        self.last_invalid = ""
        self.last_bad = ""
        self.ref: tuple[np.ndarray, np.ndarray] | None = None  # (r, g) of the last accepted sample
        self.keep = True

    def __len__(self):
        return len(self.t)

    def _parse(self, sample):
        if not isinstance(sample, (tuple, list)) or len(sample) not in (3, 4):
            raise InputTypeError(f"HardwareTrialSource: read_state must return (t, g, r), (t, g, r, "
                                 f"cost_rate) or None, got {type(sample).__name__} {sample!r:.200}")
        try:
            t = float(sample[0])
            g = np.asarray(sample[1], dtype=float).reshape(-1)
            r = np.asarray(sample[2], dtype=float).reshape(-1)
            c = float(sample[3]) if len(sample) == 4 and sample[3] is not None else np.nan
        except (TypeError, ValueError) as exc:
            raise InputTypeError(f"HardwareTrialSource: read_state returned a sample that is not "
                                 f"numeric ({exc}): {sample!r:.200}") from None
        if g.shape != (3,):
            raise InputError(f"HardwareTrialSource: read_state's pose g must be (x, y, theta), 3 "
                             f"numbers, got {g.size}")
        if r.shape != (self.n,):
            raise InputError(f"HardwareTrialSource: read_state's joint angles r have {r.size} "
                             f"values but the gait has {self.n} shape variables"
                             if self.actuated.all() else
                             f"HardwareTrialSource: read_state's joint angles r have {r.size} "
                             f"values but the robot has {self.n} joints (actuated mask of length "
                             f"{self.n})")
        return t, g, r, c

    def _implausible(self, t: float, g: np.ndarray, r: np.ndarray) -> str:
        """Why the sample is physically implausible, or '' if it is not."""
        big = np.flatnonzero(np.abs(r) > PLAUSIBLE_ANGLE)
        if big.size:
            j = int(big[0])
            return f"joint {j} at {r[j]:.6g} rad (|angle| > PLAUSIBLE_ANGLE = {PLAUSIBLE_ANGLE:.4g})"
        if self.ref is None or not np.isfinite(self.last_t):
            return ""
        dt = t - self.last_t
        r0, g0 = self.ref
        jump = np.abs(r - r0)
        allowed = self.joint_speed * dt + self.step_allowance + MEASUREMENT_JUMP_ALLOWANCE
        bad = np.flatnonzero(jump > allowed)
        if bad.size:
            j = int(bad[0])
            return (f"joint {j} jumped {jump[j]:.4g} rad in {dt:.4g} s (plausible: {self.joint_speed[j]:.4g} "
                    f"rad/s)")
        d = float(np.hypot(*(g[:2] - g0[:2])))
        if d > PLAUSIBLE_BODY_SPEED * dt + MEASUREMENT_JUMP_ALLOWANCE:
            return (f"the pose moved {d:.4g} body lengths in {dt:.4g} s (PLAUSIBLE_BODY_SPEED = "
                    f"{PLAUSIBLE_BODY_SPEED:g} body lengths/s)")
        turn = abs(float(_wrap(g[2] - g0[2])))
        if turn > PLAUSIBLE_TURN_RATE * dt + MEASUREMENT_JUMP_ALLOWANCE:
            return (f"the heading turned {turn:.4g} rad in {dt:.4g} s (PLAUSIBLE_TURN_RATE = "
                    f"{PLAUSIBLE_TURN_RATE:g} rad/s)")
        return ""

    def add(self, sample, commanded: np.ndarray | None = None, *, check_jumps: bool = True) -> bool:
        """Validate one sample; accept it if finite, newer than the last accepted and plausible.

        Returns True if accepted (recorded when ``keep``); ``commanded`` is the set-point in force
        (n_u,), recorded beside a kept sample. ``check_jumps=False`` checks only absurd values
        (for the first sample of the pre-trial state).
        """
        t, g, r, c = self._parse(sample)
        if not (np.isfinite(t) and np.isfinite(g).all() and np.isfinite(r).all()) or np.isinf(c):
            self.invalid += 1
            self.unusable_run += 1
            bad = [name for name, ok in (("t", np.isfinite(t)), ("g", np.isfinite(g).all()),
                                         ("r", np.isfinite(r).all()), ("cost_rate", not np.isinf(c))) if not ok]
            self.last_invalid = f"{', '.join(bad)} not finite"
            return False
        if not t > self.last_t:
            self.duplicates += 1
            return False
        why = self._implausible(t, g, r) if check_jumps else (
            "" if np.abs(r).max() <= PLAUSIBLE_ANGLE else
            f"an angle of {r[np.argmax(np.abs(r))]:.6g} rad (|angle| > PLAUSIBLE_ANGLE)")
        if why:
            self.implausible += 1
            self.implausible_run += 1
            self.unusable_run += 1
            self.last_bad = f"sample at t = {t:.6g}: {why}"
            return False
        self.implausible_run = self.unusable_run = 0
        self.last_t = t
        self.ref = (r, g)
        if self.keep:
            self.t.append(t)
            self.g.append(g)
            self.r.append(r)
            self.cmd.append(r[self.actuated] if commanded is None else np.asarray(commanded, dtype=float))
            self.cost.append(c)
        return True

    def arrays(self):
        t = np.array(self.t, dtype=float)
        r = np.array(self.r, dtype=float).reshape(-1, self.n)
        g = np.array(self.g, dtype=float).reshape(-1, 3)
        cost = np.array(self.cost, dtype=float)
        return t, r, g, (cost if cost.size and not np.isnan(cost).any() else None)

    def commanded(self) -> np.ndarray:
        return np.array(self.cmd, dtype=float).reshape(-1, int(np.count_nonzero(self.actuated)))

    def trajectory(self) -> Trajectory | None:
        """The samples as a Trajectory, or None if there are too few; may raise TrajectoryError."""
        if len(self) < MIN_SAMPLES:
            return None
        t, r, g, cost = self.arrays()
        return Trajectory(t, r, g, cost, commanded=self.commanded(), actuated=self.actuated)


def _ramp(start: np.ndarray, target: np.ndarray, step: np.ndarray) -> np.ndarray:
    """Set-points on the straight line from ``start`` to ``target``, before ``target``.

    ``m = ceil(max_j |target_j - start_j| / step_j)`` equal steps, all joints arriving
    together; returns the ``m - 1`` intermediate points (m-1, n) (none when ``target`` is
    within one step). ``target`` itself is the first set-point of the trial proper.
    """
    dist = np.abs(target - start)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(np.isfinite(step), dist / step, 0.0)
    m = int(math.ceil(float(ratio.max()) * (1 - 1e-12))) if ratio.size else 0
    if m <= 1:
        return np.empty((0, start.size))
    frac = np.arange(1, m)[:, None] / m
    return start[None, :] + (target - start)[None, :] * frac


class HardwareTrialSource:
    """Run gaits on a robot through two user callables; see the module docstring.

    Parameters
    ----------
    send_setpoint : callable ``(t: float, r: ndarray (n,)) -> None``
        Commands the shape set-point ``r`` (radians) at ``t`` seconds since the
        trial started (negative during the pre-trial ramp).
    read_state : callable ``() -> (t, g, r) | (t, g, r, cost_rate) | None``
        Returns the next unread sample (robot clock ``t`` in seconds, world
        pose ``g = (x, y, theta)``, joint angles ``r`` (n,), optional cost
        rate), or None when there is none. Samples whose time stamp is not
        newer than the last kept one are dropped as duplicates or out of
        order; samples with NaN or inf are dropped as invalid; implausible
        samples (see Notes) are dropped and counted; missing samples are
        simply missing (the Trajectory allows non-uniform time).

    Other Parameters
    ----------------
    period : float
        Seconds per gait cycle (required; this and all options below are
        keyword-only). Phase ``= 2 pi t / period``.
    rate : float
        Set-points per second, Hz (default 50).
    actuated : None or bool array (n,)
        Which of the robot's ``n`` joints (as ``read_state`` reports them) the
        set-points drive; None (default): every joint, ``n = n_u``. The gait
        then has ``n_u = actuated.sum()`` shape variables.
    joint_limits : None, float, (lower, upper) or JointLimits
        A scalar ``L`` means ``(-L, L)`` for every actuated joint;
        ``lower``/``upper`` are scalars or per-joint arrays (radians) of
        length ``n_u`` (or ``n``: the actuated entries are used). A
        :class:`JointLimits` also gives ``max_rate`` (unless ``max_rate`` is
        given). None: unlimited (set it on real hardware). Limits beyond the
        plausibility bounds (:func:`check_plausible_limits`) are refused.
    max_rate : None, float or array (n_u,) or (n,)
        Largest speed of an actuated joint, rad/s; set-points never change by
        more than ``max_rate / rate`` per step. None: unlimited (set it on
        real hardware: without it the pre-trial ramp is a single step).
    clock : callable () -> float
        Host clock in seconds (default :func:`time.monotonic`); used for the
        send schedule, the timeout and the watchdog.
    sleep : callable (float) -> None
        Waits that many seconds (default :func:`time.sleep`). Injecting a clock
        and a sleep that advance a simulated time runs trials faster than real
        time.
    save_dir : path, optional
        Directory for the trials' files, ``trial_0000.npz``, ``trial_0001.npz``,
        ... (numbers of existing files are skipped, nothing is overwritten);
        aborted trials are ``trial_NNNN.aborted.npz``.
    save_path : path, optional
        A file name instead of ``save_dir``; ``{trial}`` in it is replaced by
        the trial number (e.g. ``"runs/gait_{trial:03d}.npz"``); without it each
        trial rewrites the same file. Aborted trials go to the same name with
        ``.aborted.npz`` as suffix. Give ``save_dir`` or ``save_path`` (or
        neither: nothing is saved).
    fallback_dir : path, optional
        Where a trial's file goes when writing it to ``save_dir``/``save_path``
        fails (a file in the way, no permission, disk full): default
        ``tempfile.gettempdir()/geogait-trials``. A :class:`TrialSaveWarning`
        names the file, and the report's ``path`` and ``save_error`` record it.
    abort : callable () -> bool or threading.Event, optional
        Polled before every set-point; True (or a set event) aborts the trial.
    on_abort : callable () -> None, optional
        Called once when a trial is aborted, after sending stopped and before
        the data is saved: hold or stop the robot here.
    timeout : float or None
        Abort when no new sample has arrived for this many seconds of the host
        clock, or when a callback (``send_setpoint``, ``read_state``, a
        callable ``abort``, ``on_abort``) has not returned within it (default
        1.0). Also the longest wait for a valid pre-trial sample. None waits
        forever, calls the callbacks in the calling thread without a watchdog,
        and waits :data:`STATE_WAIT` s for the pre-trial sample.
    drain : float
        Seconds to keep reading samples after the last set-point was sent, so
        the samples still in flight (latency) are recorded (default 0.2).
    poll_interval : float, optional
        Longest sleep between polls of ``read_state`` (default ``1 / (4 rate)``).

    Attributes
    ----------
    last_report : TrialReport or None
        Counts of the most recent trial (complete or aborted).

    Notes
    -----
    **Before the trial.** ``run`` checks the gait against the limits and the
    plausibility bounds (:func:`check_plausible_gait`); then it reads every
    sample already waiting (they predate the trial and are discarded), waiting
    up to ``timeout`` for one. Without a valid one (none, NaN, wrong length,
    an angle beyond :data:`PLAUSIBLE_ANGLE`) nothing at all is sent: the trial
    is refused (:class:`TrialAborted`, reason ``"no state"``). From the
    newest sample's actuated joint angles a **ramp** of set-points, at most
    ``max_rate / rate`` apart, all joints on one straight line, brings the
    robot to the gait's first set-point (clipped into the limits) before the
    trial starts. A robot reported outside its limits is brought back at
    ``max_rate`` (the ramp's set-points lie between the reported angles and
    the limits, never further out), never commanded into the limits at once.
    Ramp set-points are sent with negative ``t``; samples during the ramp are
    checked but not recorded.

    **During the trial** every sent set-point is within the limits (ramp:
    see above) and within ``max_rate`` times the elapsed schedule time of the
    previous one, by construction: the planned table passes
    :func:`safety_clamp` from the ramp's end, and each set-point passes the
    same rate limiter again, online, from the one actually sent before it (so
    a loop that fell behind and skipped set-points catches up at
    ``max_rate``). The returned trajectory's time stamps are the robot's.

    **Watchdog.** With a ``timeout``, the callbacks run, in turn, in one
    worker thread of this source, and the calling thread waits for each at
    most ``timeout`` seconds of ``clock`` (advanced by ``sleep`` while it
    waits). A call that blocks longer aborts the trial (reason
    ``"timeout"``): nothing more is sent, ``on_abort`` runs in a fresh thread
    (also watched) and the data is saved. A Python thread cannot be killed:
    the blocked call is abandoned, and this source refuses to run another
    trial (reason ``"hung"``) until that call has returned.

    **Measurement sanity checks.** A sample is implausible, dropped and
    counted (``n_implausible``) when an angle exceeds :data:`PLAUSIBLE_ANGLE`,
    or, compared with the last accepted sample, an actuated joint moved faster
    than :data:`MEASUREMENT_RATE_FACTOR` times its ``max_rate`` (a passive or
    unlimited joint: :data:`PLAUSIBLE_JOINT_RATE`), the position faster than
    :data:`PLAUSIBLE_BODY_SPEED` or the heading faster than
    :data:`PLAUSIBLE_TURN_RATE` (each plus :data:`MEASUREMENT_JUMP_ALLOWANCE`
    for noise). :data:`MAX_IMPLAUSIBLE_IN_A_ROW` in a row abort the trial
    (reason ``"implausible"``). Samples with NaN or infinite values are
    dropped and counted (``n_invalid``); :data:`MAX_INVALID_IN_A_ROW` unusable
    samples in a row (invalid or implausible) abort the trial (reason
    ``"invalid"``): sending stops, ``on_abort`` holds the robot and the data
    is saved, with or without a ``timeout``.
    """

    def __init__(self, send_setpoint: Callable[[float, np.ndarray], None],
                 read_state: Callable[[], Any], *, period: float, rate: float = 50.0,
                 actuated=None, joint_limits=None, max_rate=None, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep, save_dir=None, save_path=None,
                 fallback_dir=None, abort=None, on_abort: Callable[[], None] | None = None,
                 timeout: float | None = 1.0, drain: float = 0.2, poll_interval: float | None = None):
        who = "HardwareTrialSource"
        for name, fn in (("send_setpoint", send_setpoint), ("read_state", read_state),
                         ("clock", clock), ("sleep", sleep)):
            if not callable(fn):
                raise InputTypeError(f"{who}: {name} must be callable, got {type(fn).__name__}")
        if on_abort is not None and not callable(on_abort):
            raise InputTypeError(f"{who}: on_abort must be callable or None, got {type(on_abort).__name__}")
        if abort is not None and not callable(abort) and not callable(getattr(abort, "is_set", None)):
            raise InputTypeError(f"{who}: abort must be a callable returning True to stop, a "
                                 f"threading.Event, or None; got {type(abort).__name__}")
        if save_dir is not None and save_path is not None:
            raise InputError(f"{who}: give save_dir or save_path, not both")
        self.send_setpoint, self.read_state = send_setpoint, read_state
        self.period = _positive(who, "period", period)
        self.rate = _positive(who, "rate", rate)
        if isinstance(joint_limits, JointLimits) and max_rate is None:
            max_rate = joint_limits.max_rate
        self.lower, self.upper = _split_joint_limits(who, joint_limits)
        # check limits and rates now; their per-joint sizes are checked against the gait in run()
        sizes = {int(np.size(v)) for v in (self.lower, self.upper, max_rate)
                 if v is not None and np.ndim(v) > 0}
        if len(sizes) > 1:
            raise InputError(f"{who}: joint_limits and max_rate give different numbers of joints "
                             f"({sorted(sizes)}); give scalars or arrays of one length n")
        lo, hi, mr = _limit_arrays(who, self.lower, self.upper, max_rate, sizes.pop() if sizes else 1,
                                   _LIMIT_NAMES)
        _plausible_arrays(lo, hi, mr, who, allow_unlimited=True)
        self.max_rate = max_rate
        if actuated is None:
            self.actuated = None
        else:  # the robot's number of joints n is the mask's length
            self.actuated = joint_mask(actuated, None, what="actuated", where=who)
            if not self.actuated.any():
                raise InputError(f"{who}: actuated must mark at least one joint True, got {actuated!r}")
        self.clock, self.sleep = clock, sleep
        self.save_dir = None if save_dir is None else Path(save_dir)
        self.save_path = None if save_path is None else str(os.fspath(save_path))
        self.fallback_dir = (Path(tempfile.gettempdir()) / "geogait-trials" if fallback_dir is None
                             else Path(fallback_dir))
        if self.save_path is not None:
            try:
                self.save_path.format(trial=0)
            except (KeyError, IndexError, ValueError) as exc:
                raise InputError(f"{who}: save_path {self.save_path!r} may contain only the field "
                                 f"{{trial}} (e.g. 'gait_{{trial:03d}}.npz'); formatting it failed: "
                                 f"{exc!r}") from None
        self.abort, self.on_abort = abort, on_abort
        self.timeout = None if timeout is None else _positive(who, "timeout", timeout)
        if isinstance(drain, bool) or not (np.isfinite(float(drain)) and float(drain) >= 0):
            raise InputError(f"{who}: drain must be a finite number of seconds >= 0, got {drain!r}")
        self.drain = float(drain)
        self.poll_interval = (0.25 / self.rate if poll_interval is None
                              else _positive(who, "poll_interval", poll_interval))
        self.last_report: TrialReport | None = None
        self._trial = 0
        self._worker: _Worker | None = None
        self._hung: tuple[str, concurrent.futures.Future] | None = None
        self._cancel = threading.Event()  # set by cancel(), cleared when a run starts

    def __repr__(self):
        return (f"HardwareTrialSource(period={self.period}, rate={self.rate}, "
                f"joint_limits=({self.lower}, {self.upper}), max_rate={self.max_rate})")

    # -- file names --------------------------------------------------------
    def _paths(self) -> tuple[Path | None, Path | None]:
        """(complete, aborted) file names of the next trial."""
        if self.save_dir is not None:
            k = self._trial
            while True:
                done = self.save_dir / f"trial_{k:04d}.npz"
                aborted = self.save_dir / f"trial_{k:04d}{ABORTED_SUFFIX}"
                if not done.exists() and not aborted.exists():
                    self._trial = k + 1
                    return done, aborted
                k += 1
        if self.save_path is not None:
            name = self.save_path.format(trial=self._trial)
            self._trial += 1
            done = Path(name)
            stem = done.name[:-4] if done.name.endswith(".npz") else done.name
            return done, done.with_name(stem + ABORTED_SUFFIX)
        self._trial += 1
        return None, None

    def _fallback_path(self, path: Path) -> Path:
        """A free name in ``fallback_dir`` for ``path``'s file (keeps ``.npz``/``.aborted.npz``)."""
        name = path.name
        suffix = next((s for s in (ABORTED_SUFFIX, ".npz") if name.endswith(s)), "")
        base = name[:len(name) - len(suffix)] if suffix else name
        k = 0
        while True:
            candidate = self.fallback_dir / (f"{base}{suffix}" if k == 0 else f"{base}-{k}{suffix}")
            if not candidate.exists():
                return candidate
            k += 1

    def _save(self, path: Path, write: Callable[[Path], None]) -> tuple[Path | None, str | None]:
        """Write with ``write(path)``; on failure, to the fallback location. (saved path, error)."""
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            write(path)
            return path, None
        except OSError as exc:
            error = f"saving to {path} failed ({type(exc).__name__}: {exc})"
        fallback = self._fallback_path(path)
        try:
            fallback.parent.mkdir(parents=True, exist_ok=True)
            write(fallback)
        except OSError as exc:
            error += f"; the fallback {fallback} failed too ({type(exc).__name__}: {exc})"
            warnings.warn(TrialSaveWarning(f"HardwareTrialSource: {error}; the trial's data is NOT "
                                           f"on disk"), stacklevel=3)
            return None, error
        warnings.warn(TrialSaveWarning(f"HardwareTrialSource: {error}; saved to {fallback} instead"),
                      stacklevel=3)
        return fallback, error

    # -- callbacks, through the watchdog -----------------------------------
    def _call(self, name: str, fn, *args):
        """``fn(*args)`` in the worker thread, at most ``timeout`` s of ``clock`` (see Notes)."""
        if self.timeout is None:
            return fn(*args)
        if self._worker is None:
            self._worker = _Worker()
        fut = self._worker.submit(fn, *args)
        try:
            return _wait_watched(fut, name, self.timeout, self.clock, self.sleep)
        except _Stop:
            self._hung = (name, fut)
            self._worker.close()  # the thread ends once the blocked call returns
            self._worker = None
            raise

    def cancel(self) -> None:
        """Ask a running trial to stop (thread-safe): it aborts at its next set-point, saving its data.

        The optimizer calls it when its ``trial_timeout`` runs out or on Ctrl-C,
        so the robot is not left running a trial nobody waits for. The request
        is cleared when the next :meth:`run` starts.
        """
        self._cancel.set()

    def _abort_requested(self) -> bool:
        if self._cancel.is_set():
            return True
        if self.abort is None:
            return False
        if callable(self.abort):
            return bool(self._call("abort", self.abort))
        return bool(self.abort.is_set())

    def _poll(self, samples: _Samples, commanded: np.ndarray | None, max_polls: int = 1000) -> int:
        """Read every waiting sample (at most ``max_polls``); returns the number accepted.

        ``commanded`` is the set-point in force, recorded beside each kept sample.
        """
        accepted = 0
        for _ in range(max_polls):
            s = self._call("read_state", self.read_state)
            if s is None:
                break
            accepted += samples.add(s, commanded)
            if samples.implausible_run >= MAX_IMPLAUSIBLE_IN_A_ROW:
                raise _Stop("implausible", f"{samples.implausible_run} implausible samples in a row "
                                           f"(last: {samples.last_bad}); check the sensors, units and "
                                           f"max_rate")
            if samples.unusable_run >= MAX_INVALID_IN_A_ROW:
                raise _Stop("invalid", f"{samples.unusable_run} unusable samples in a row from read_state "
                                       f"(NaN or infinite values, or implausible; last invalid: "
                                       f"{samples.last_invalid or 'none'}); sending stopped: the robot's "
                                       f"feedback failed, check its sensors and read_state")
        return accepted

    def _joint_roles(self, who: str, n_u: int) -> np.ndarray:
        """The (n,) actuated mask for a gait of ``n_u`` shape variables; checked against ``actuated``."""
        if self.actuated is None:
            return np.ones(n_u, dtype=bool)
        if int(np.count_nonzero(self.actuated)) != n_u:
            raise InputError(f"{who}: the gait has {n_u} shape variables but actuated marks "
                             f"{int(np.count_nonzero(self.actuated))} of the robot's {self.actuated.size} "
                             f"joints as actuated; give a gait of the actuated joints only")
        return self.actuated

    def _limits(self, who: str, mask: np.ndarray):
        """(lower, upper, max_rate) of the actuated joints, shape (n_u,)."""
        n, n_u = mask.size, int(np.count_nonzero(mask))

        def actuated_part(v):
            if n != n_u and v is not None and np.ndim(v) == 1 and np.size(v) == n:
                return np.asarray(v, dtype=float)[mask]
            return v

        return _limit_arrays(who, actuated_part(self.lower), actuated_part(self.upper),
                             actuated_part(self.max_rate), n_u, _LIMIT_NAMES)

    def _pre_trial_state(self, samples: _Samples, mask: np.ndarray) -> np.ndarray:
        """Discard samples that predate the trial; the newest valid one's actuated joint angles.

        Waits up to ``timeout`` (or :data:`STATE_WAIT`) for one; raises _Stop("no state") without.
        """
        wait = self.timeout if self.timeout is not None else STATE_WAIT
        start = self.clock()
        newest = None
        errors = []
        while True:
            for _ in range(10000):
                s = self._call("read_state", self.read_state)
                if s is None:
                    break
                before = samples.duplicates
                try:
                    ok = samples.add(s, check_jumps=False)
                except (InputError, InputTypeError) as exc:
                    raise _Stop("no state", f"the robot's reported state cannot be used ({exc}); "
                                            f"nothing was sent") from exc
                if ok:
                    newest = samples.ref[0]
                if samples.duplicates > before:
                    break  # a robot that repeats its latest sample: nothing new will come
            if newest is not None:
                return newest[mask]
            if self.clock() - start >= wait:
                if samples.invalid or samples.implausible:
                    errors.append(f"{samples.invalid} with NaN/inf, {samples.implausible} implausible"
                                  + (f" (last: {samples.last_bad})" if samples.last_bad else ""))
                raise _Stop("no state",
                            f"no valid joint angles from read_state within {wait:g} s before the trial"
                            + (f" ({'; '.join(errors)})" if errors else "")
                            + "; nothing was sent: without the robot's pose the first set-point could "
                              "jump; make read_state return the robot's current sample")
            self.sleep(self.poll_interval)

    # -- the trial -----------------------------------------------------------
    def run(self, gait, cycles: float, rng: np.random.Generator | None = None) -> Trajectory:
        """Run ``cycles`` cycles of ``gait`` on the robot and return the recorded trajectory.

        ``rng`` is accepted for the :class:`~geogait.sources.runners.TrialSource`
        protocol and unused (the robot's noise is real). Raises
        :class:`TrialAborted` (after saving the samples so far) if the trial
        cannot be completed; invalid arguments (a gait that does not return
        finite shapes, joint limits that do not fit it) raise InputError or
        InputTypeError, and a gait beyond the limits' tolerance or the
        plausibility bounds :class:`PlausibilityError`, before anything is sent.
        See the class Notes for the ramp, the watchdog and the checks.
        """
        who = "HardwareTrialSource.run"
        cycles = _positive(who, "cycles", cycles)
        t_sp, r_sp = setpoint_table(gait, self.period, self.rate, cycles)
        mask = self._joint_roles(who, r_sp.shape[1])
        n = mask.size
        lo, hi, mr = self._limits(who, mask)
        check_plausible_gait(gait, JointLimits(lo, hi, mr), period=self.period, where=who)
        joint_speed = np.full(n, PLAUSIBLE_JOINT_RATE)
        joint_speed[mask] = np.where(np.isfinite(mr), MEASUREMENT_RATE_FACTOR * mr, PLAUSIBLE_JOINT_RATE)
        allowance = np.zeros(n)
        allowance[mask] = np.where(np.isfinite(mr), mr / self.rate, 0.0)
        samples = _Samples(n, actuated=mask, joint_speed=joint_speed, step_allowance=allowance)
        counts = {"sent": 0, "skipped": 0, "ramp": 0, "clamped": set()}
        K = t_sp.shape[0]
        wall0 = self.clock()
        if self._hung is not None:
            name, fut = self._hung
            if not fut.done():
                raise self._aborted("hung", f"{name} of an earlier trial is still blocked; nothing was "
                                            f"called; fix the robot link (or make a new source once "
                                            f"the call returns)", samples, counts, K, None, wall0,
                                    stop=False)
            self._hung = None
        self._cancel.clear()
        path, aborted_path = self._paths()
        dt = 1.0 / self.rate
        step = mr * dt
        # the ramp moves at most max_rate (UNLIMITED_RAMP_RATE where the rate is unlimited) per set-point
        ramp_step = np.where(np.isfinite(mr), mr, UNLIMITED_RAMP_RATE) * dt
        try:
            samples.keep = False
            try:
                state = self._pre_trial_state(samples, mask)
            except _Stop as exc:  # nothing was sent: nothing to hold or save
                raise self._aborted(exc.reason, str(exc), samples, counts, K, None, wall0,
                                    stop=False) from exc.__cause__
            outside = np.maximum(lo - state, state - hi)
            if np.any(outside > ramp_step * (1 + 1e-9)):
                j = int(np.argmax(outside - ramp_step))
                raise self._aborted(
                    "refused", f"the robot reports joint {j} at {state[j]:.6g} rad, outside its limits "
                               f"[{lo[j]:.6g}, {hi[j]:.6g}] by more than one step of the rate limit; no "
                               f"set-point can be both within the limits and within the rate of the "
                               f"robot's pose, so nothing was sent; bring the joint inside its limits "
                               f"first (or widen joint_limits)", samples, counts, K, None, wall0, stop=False)
            target = np.clip(r_sp[0], lo, hi)
            ramp = np.clip(_ramp(state, target, ramp_step), lo, hi)  # clipping keeps each step <= ramp_step
            if ramp.shape[0] * dt > MAX_RAMP_DURATION:
                raise self._aborted(
                    "refused", f"the ramp from the reported joint angles {np.round(state, 4)} to the "
                               f"gait's start {np.round(target, 4)} would take {ramp.shape[0] * dt:.4g} s "
                               f"at max_rate {mr} rad/s (unlimited: {UNLIMITED_RAMP_RATE:g} rad/s; "
                               f"MAX_RAMP_DURATION = {MAX_RAMP_DURATION:g} s); "
                               f"nothing was sent; move the robot near the gait's start or check max_rate",
                    samples, counts, K, None, wall0, stop=False)
            # the table's first set-point is the ramp's target: within one step of the ramp's last
            # point by construction (to rounding, which the online limiter in _stream absorbs)
            safe = safety_clamp(r_sp, dt, lo, hi, mr, start=ramp[-1] if ramp.shape[0] else state)
            counts["clamped"] = set(np.flatnonzero((safe != r_sp).any(axis=1)).tolist())
            if counts["clamped"]:
                warnings.warn(SetpointClampWarning(
                    f"HardwareTrialSource: the safety clamp changed {len(counts['clamped'])} of {K} "
                    f"set-points (joint limits {lo}..{hi} rad, max_rate {mr} rad/s); the robot runs "
                    f"the clamped gait"), stacklevel=2)
            t_all = np.concatenate([(np.arange(ramp.shape[0]) - ramp.shape[0]) * dt, t_sp])
            plan = np.vstack([ramp, safe]) if ramp.shape[0] else safe
            self._stream(t_all, plan, ramp.shape[0], state, (lo, hi, step), samples, counts)
        except TrialAborted:
            raise
        except (Exception, KeyboardInterrupt) as exc:
            if isinstance(exc, _Stop):
                reason, what, cause = exc.reason, str(exc), None
            elif isinstance(exc, KeyboardInterrupt):
                reason, what, cause = "interrupted", "interrupted (KeyboardInterrupt)", exc
            else:
                reason, what, cause = "error", f"{type(exc).__name__}: {exc}", exc
            raise self._aborted(reason, what, samples, counts, K, aborted_path, wall0) from cause
        try:
            trajectory = samples.trajectory()
        except TrajectoryError as exc:
            raise self._aborted("error", f"the recorded samples do not make a Trajectory ({exc})",
                                samples, counts, K, aborted_path, wall0, stop=False) from exc
        if trajectory is None:
            raise self._aborted("too few samples",
                                f"only {len(samples)} usable samples were recorded (need "
                                f"{MIN_SAMPLES}); is read_state returning the robot's samples?",
                                samples, counts, K, aborted_path, wall0, stop=False)
        saved = error = None
        if path is not None:
            saved, error = self._save(path, trajectory.save_npz)  # atomic
        self.last_report = self._report(saved, None, samples, counts, K, wall0, error)
        return trajectory

    def _stream(self, t_all: np.ndarray, plan: np.ndarray, n_ramp: int, state: np.ndarray,
                guard: tuple, samples: _Samples, counts: dict) -> None:
        """Send the ramp and the set-points on schedule while collecting samples; raise _Stop to abort.

        ``plan`` (K, n_u) holds the ramp's ``n_ramp`` set-points then the clamped table, due at
        ``t_all`` (the trial's first at 0). Each sent value passes the rate limiter again from the
        value sent before it (``state`` for the first): ``guard = (lower, upper, step)``.
        """
        lo, hi, step = guard
        K = t_all.shape[0]
        t0 = self.clock() - t_all[0]  # host time of the trial's t = 0
        last_new = self.clock()
        k = 0
        prev = np.asarray(state, dtype=float).copy()  # the set-point (or pose) before the next one
        current = None  # the trial's set-point in force
        t_end = None  # host time (since t0) at which the last set-point went out
        while True:
            now = self.clock() - t0
            if k < K and t_all[k] <= now + _EPS:
                if self._abort_requested():
                    raise _Stop("abort", f"abort was signalled after {counts['sent']} set-points")
                j = min(K - 1, n_ramp + int(math.floor((now + _EPS) * self.rate)))
                j = max(j, k)
                value = plan[j]
                if j >= n_ramp:  # the trial proper: within the limits
                    value = np.clip(value, lo, hi)
                delta = value - prev
                too_fast = np.abs(delta) > step * (1 + _RATE_RTOL)
                if too_fast.any():  # only after skipped set-points: catch up at max_rate
                    value = np.where(too_fast, prev + np.clip(delta, -step, step), value)
                    if j >= n_ramp:
                        counts["clamped"].add(j - n_ramp)
                self._call("send_setpoint", self.send_setpoint, float(t_all[j]), value.copy())
                prev = value
                if j >= n_ramp:
                    current = value.copy()
                    samples.keep = True
                    counts["sent"] += 1
                    counts["skipped"] += j - max(k, n_ramp)
                else:
                    counts["ramp"] += 1
                k = j + 1
                if k == K:
                    t_end = now
            if self._poll(samples, current):
                last_new = self.clock()
            now_abs = self.clock()
            now = now_abs - t0
            if t_end is not None and now - t_end >= self.drain - _EPS:
                return
            if self.timeout is not None and now_abs - last_new > self.timeout:
                raise _Stop("timeout", f"no new sample from read_state for {self.timeout:g} s "
                                       f"(after {len(samples)} samples)")
            if k >= K and self._abort_requested():
                raise _Stop("abort", f"abort was signalled after all {counts['sent']} set-points")
            due = t_all[k] if k < K else t_end + self.drain
            wait = min(due - now, self.poll_interval)
            if wait > _EPS:  # a shorter wait may not advance a simulated clock at all
                self.sleep(wait)

    def _report(self, path, aborted, samples, counts, K, wall0, save_error=None) -> TrialReport:
        return TrialReport(path=path, aborted=aborted, n_setpoints=K, n_sent=counts["sent"],
                           n_skipped=counts["skipped"], n_clamped=len(counts["clamped"]),
                           n_samples=len(samples), n_duplicates=samples.duplicates,
                           n_invalid=samples.invalid, wall_time=float(self.clock() - wall0),
                           n_ramp=counts["ramp"], n_implausible=samples.implausible,
                           save_error=save_error)

    def _hold(self) -> str | None:
        """Call ``on_abort`` (watched, in a fresh thread: the worker may be blocked); a note if it failed."""
        if self.on_abort is None:
            return None
        try:
            if self.timeout is None:
                self.on_abort()
            else:
                worker = _Worker()
                try:
                    _wait_watched(worker.submit(self.on_abort), "on_abort", self.timeout, self.clock,
                                  self.sleep)
                finally:
                    worker.close()
        except _Stop as exc:
            return f"on_abort: {exc}"
        except Exception as exc:  # saving the data matters more; report it
            return f"on_abort raised {type(exc).__name__}: {exc}"
        return None

    def _aborted(self, reason, what, samples, counts, K, path, wall0, stop=True) -> TrialAborted:
        """Hold the robot, save the samples so far, and build the exception."""
        notes = []
        if stop:
            note = self._hold()
            if note:
                notes.append(note)
        try:
            trajectory = samples.trajectory()
        except TrajectoryError:
            trajectory = None  # saved as plain arrays below
        saved = error = None
        if path is not None:
            if trajectory is not None:
                write = trajectory.save_npz  # atomic
            else:
                t, r, g, cost = samples.arrays()
                arrays = {"t": t, "r": r, "g": g, "commanded": samples.commanded()}
                if samples.actuated is not None and not samples.actuated.all():
                    arrays["actuated"] = samples.actuated
                if cost is not None:
                    arrays["cost_rate"] = cost

                def write(p):
                    with atomic_writer(p, "wb") as fh:
                        np.savez(fh, **arrays)
            saved, error = self._save(path, write)
            if error:
                notes.append(error)
        report = self._report(saved, reason, samples, counts, K, wall0, error)
        self.last_report = report
        if saved is not None:
            where = f"saved to {saved}"
        elif path is None:
            where = "nothing saved (no save_dir or save_path)" if stop or reason not in (
                "no state", "refused", "hung") else "nothing to save"
        else:
            where = "NOT saved"
        msg = (f"HardwareTrialSource: trial aborted ({reason}): {what}; {counts['sent']} of {K} "
               f"set-points sent, {len(samples)} samples recorded, {where}")
        if notes:
            msg += "; " + "; ".join(notes)
        return TrialAborted(msg, reason=reason, path=saved, trajectory=trajectory,
                            n_samples=len(samples), report=report)
