"""Joint limits, the safety clamp and the plausibility checks of what geogait commands.

:class:`JointLimits` holds the joint and rate limits of a robot's actuated
joints; :func:`limits_from_trajectory` derives them from a recorded trial
(its range plus :data:`LIMIT_MARGIN`, its peak rate times :data:`RATE_FACTOR`);
:func:`check_plausible_limits` and :func:`check_plausible_gait` refuse limits
and gaits no robot should be given (:class:`PlausibilityError`), and
:func:`safety_clamp` clips set-points to the limits and rate-limits them.
Every trial source that commands joints (a robot, MuJoCo) and every
set-point table goes through these; see :mod:`geogait.sources.hardware.source`
for why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from geogait.data.trajectory import Trajectory
from geogait.errors import InputError, InputTypeError

__all__ = ["JointLimits", "PlausibilityError", "SetpointClampWarning", "limits_from_trajectory",
           "check_plausible_limits", "check_plausible_gait", "safety_clamp", "LIMIT_MARGIN", "RATE_FACTOR",
           "PLAUSIBLE_ANGLE", "PLAUSIBLE_JOINT_RATE", "GAIT_LIMIT_TOLERANCE", "GAIT_RATE_TOLERANCE"]

_LIMIT_NAMES = ("joint_limits lower", "joint_limits upper")


class SetpointClampWarning(UserWarning):
    """Some set-points of a trial were changed by the safety clamp (out of range or too fast)."""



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
        """The inverse of :meth:`to_dict`; the message names a missing key.

        Parameters
        ----------
        d : dict
            ``{"lower": ..., "upper": ..., "max_rate": ...}``: joint limits in radians and
            the largest joint speed in rad/s, scalars or per-joint lists (other keys ignored).

        Returns
        -------
        JointLimits

        Raises
        ------
        InputTypeError
            If ``d`` is not a dict.
        InputError
            If a key is missing (or the values are invalid, as for :class:`JointLimits`).
        """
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

    Parameters
    ----------
    trajectory : Trajectory
        The recorded trial; only its actuated joints are used.
    margin : float, optional
        Radians added below the minimum and above the maximum of each joint
        (finite, >= 0; default :data:`LIMIT_MARGIN`, 0.1 rad).
    rate_factor : float, optional
        Factor on each joint's peak speed giving ``max_rate`` (finite, > 0;
        default :data:`RATE_FACTOR`, 1.5).

    Returns
    -------
    JointLimits
        Limits (radians) and largest speeds (rad/s) of the ``n_u`` actuated joints.

    Raises
    ------
    InputTypeError
        If ``trajectory`` is not a :class:`~geogait.data.trajectory.Trajectory`.
    InputError
        For a bad ``margin`` / ``rate_factor`` or a trial whose actuated joints
        never move (no rate to scale).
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

    Parameters
    ----------
    limits : JointLimits
        The joint limits (radians) and largest speeds (rad/s) to check.
    where : str
        The caller, prefixing the message (keyword-only, required).
    allow_unlimited : bool, optional
        Accept ``inf`` entries as "no limit" (default False: every entry must be finite).

    Raises
    ------
    InputTypeError
        If ``limits`` is not a :class:`JointLimits`.
    PlausibilityError
        For implausible limits, as listed above.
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

    Parameters
    ----------
    gait : callable
        ``gait(phi)`` for phases ``phi`` (radians, shape (K,)) returns the shapes,
        shape (K, n_u) (radians).
    limits : JointLimits or None
        The actuated joints' limits; None checks only the plausibility bounds.
    period : float
        Seconds per gait cycle (keyword-only, required, > 0); converts the speed per
        phase into rad/s.
    where : str
        The caller, prefixing the message (keyword-only, required).
    n_phases : int, optional
        Phases sampled over the cycle (an integer >= 8; default 256).
    tolerance : float, optional
        Radians a set-point may lie outside ``[lower, upper]`` (finite, >= 0; default
        :data:`GAIT_LIMIT_TOLERANCE`, 0.5 rad).
    rate_tolerance : float, optional
        Factor on ``max_rate`` the gait's speed may reach (finite, >= 1; default
        :data:`GAIT_RATE_TOLERANCE`, 2).

    Raises
    ------
    PlausibilityError
        For a gait beyond the bounds, as listed above.
    InputError, InputTypeError
        For a bad ``period``, ``n_phases``, tolerance or ``limits``, a gait that is not
        callable or returns bad shapes, or limits for a different number of joints.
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
