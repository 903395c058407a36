"""A robot as a trial source: stream a gait's set-points safely, record what the robot reports.

:class:`HardwareTrialSource` lets :class:`geogait.optimize.GaitOptimizer` run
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
right on the robot's side.

Why a safety clamp
------------------
The optimizer proposes gaits from a model; a step can ask for joint angles a
robot cannot reach or (through a discontinuous or badly sampled gait) a jump
it must not attempt. Every set-point therefore passes :func:`safety_clamp`
before it is sent: it is clipped to the joint limits, and its change from the
previous set-point (the first one: from the joint angles the robot reports
before the trial) is limited to ``max_rate / rate`` per step, a rate limiter.
A gait within the limits and slower than ``max_rate`` passes unchanged; any
other is bent into a safe one, and a :class:`SetpointClampWarning` says how
many set-points were changed. The clamp is also available as a pure function,
as are :func:`setpoint_table` and :func:`write_setpoint_table`, so a
set-point table can be checked or played by a robot controller offline.

Why the abort path saves
------------------------
Trials on hardware are expensive. If the trial is aborted (``abort``
signalled, no data for ``timeout`` seconds, ``send_setpoint`` or
``read_state`` raising, Ctrl-C), sending stops at once, the optional
``on_abort`` callable is asked to hold the robot, the samples recorded so far
are written to disk and :class:`TrialAborted` (a :class:`RuntimeError`) is
raised with the file's path and the partial trajectory. Files of complete
trials are written by :meth:`geogait.trajectory.Trajectory.save_npz` (readable
by ``Trajectory.load_npz`` and :class:`geogait.runners.RecordedTrialSource`);
files of aborted trials carry the suffix ``.aborted.npz``.
"""

from __future__ import annotations

import csv
import math
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .errors import GeogaitError
from .fileio import atomic_writer
from .trajectory import MIN_SAMPLES, Trajectory, TrajectoryError, joint_mask

__all__ = [
    "HardwareTrialSource",
    "TrialAborted",
    "TrialReport",
    "SetpointClampWarning",
    "safety_clamp",
    "setpoint_table",
    "write_setpoint_table",
    "ABORTED_SUFFIX",
]

#: File-name suffix of the partial record of an aborted trial; readers of a
#: directory of trials (:class:`geogait.runners.RecordedTrialSource`) skip these.
ABORTED_SUFFIX = ".aborted.npz"
_LIMIT_NAMES = ("joint_limits lower", "joint_limits upper")
_EPS = 1e-9  # seconds: what counts as "now" when comparing schedule times


class SetpointClampWarning(UserWarning):
    """Some set-points of a trial were changed by the safety clamp (out of range or too fast)."""


@dataclass(frozen=True)
class TrialReport:
    """What happened during one hardware trial (``HardwareTrialSource.last_report``).

    Attributes
    ----------
    path : Path or None
        File the trial's data was written to (None when saving is off or failed).
    aborted : str or None
        None for a complete trial, else the reason: ``"abort"``, ``"timeout"``,
        ``"error"``, ``"interrupted"`` or ``"too few samples"``.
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


class TrialAborted(GeogaitError, RuntimeError):
    """A hardware trial stopped early; the data recorded so far was saved.

    Attributes
    ----------
    reason : str
        ``"abort"``, ``"timeout"``, ``"error"``, ``"interrupted"`` or
        ``"too few samples"``. For ``"error"`` and ``"interrupted"`` the
        original exception is ``__cause__``.
    path : Path or None
        The ``.aborted.npz`` file holding the samples so far (None when no
        save location was configured or writing failed). With at least
        :data:`~geogait.trajectory.MIN_SAMPLES` samples it is a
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
        raise TypeError(f"{who}: {name} must be a number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not (v > 0 and (allow_inf or np.isfinite(v))):
        raise ValueError(f"{who}: {name} must be a positive{'' if allow_inf else ' finite'} number, "
                         f"got {value!r}")
    return v


def _per_joint(who: str, name: str, value: Any, n: int) -> np.ndarray:
    """A scalar or (n,) array as a float array of shape (n,)."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{who}: {name} must be a number or an array of {n} numbers, "
                        f"got {value!r}") from None
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape != (n,):
        raise ValueError(f"{who}: {name} must be a scalar or have shape ({n},) (one value per "
                         f"shape variable), got shape {a.shape}")
    return a


def _limit_arrays(who: str, lower, upper, max_rate, n: int, names=("lower", "upper")):
    """Validated (lower, upper, max_rate) arrays of shape (n,); None means unlimited."""
    lo = np.full(n, -np.inf) if lower is None else _per_joint(who, names[0], lower, n)
    hi = np.full(n, np.inf) if upper is None else _per_joint(who, names[1], upper, n)
    if np.isnan(lo).any() or np.isnan(hi).any():
        raise ValueError(f"{who}: joint limits contain NaN (lower={lo}, upper={hi})")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        j = int(bad[0])
        raise ValueError(f"{who}: lower limit {lo[j]!r} is above the upper limit {hi[j]!r} for "
                         f"shape variable {j}; give (lower, upper) with lower <= upper")
    if max_rate is None:
        mr = np.full(n, np.inf)
    else:
        mr = _per_joint(who, "max_rate", max_rate, n)
        if not np.all(mr > 0):  # also rejects NaN
            raise ValueError(f"{who}: max_rate must be positive (rad/s; np.inf for no limit), got {mr}")
    return lo, hi, mr


def _split_joint_limits(who: str, joint_limits):
    """``joint_limits`` -> (lower, upper): None, a scalar L (-> (-L, L)) or a pair (lower, upper)."""
    if joint_limits is None:
        return None, None
    if isinstance(joint_limits, (tuple, list)):
        if len(joint_limits) == 2:
            return joint_limits[0], joint_limits[1]
    elif isinstance(joint_limits, np.ndarray) and joint_limits.ndim > 0:
        if joint_limits.shape[0] != 2:
            raise ValueError(f"{who}: joint_limits as an array must have shape (2,) or (2, n) "
                             f"as (lower, upper), got shape {joint_limits.shape}")
        return joint_limits[0], joint_limits[1]
    elif isinstance(joint_limits, (int, float, np.integer, np.floating, np.ndarray)) \
            and not isinstance(joint_limits, bool):
        L = float(joint_limits)
        if not L > 0:
            raise ValueError(f"{who}: a scalar joint_limits L means (-L, L) and must be positive, "
                             f"got {joint_limits!r}")
        return -L, L
    raise ValueError(f"{who}: joint_limits must be None, a positive scalar L (meaning (-L, L)) or a "
                     f"pair (lower, upper) of scalars or per-joint arrays, got {joint_limits!r}")


def _evaluate_gait(who: str, gait, phi: np.ndarray) -> np.ndarray:
    if not callable(gait):
        raise TypeError(f"{who}: gait must be a callable of phase (radians, shape (K,)) returning "
                        f"shapes (K, n), got {type(gait).__name__}")
    r = np.asarray(gait(phi), dtype=float)
    if r.ndim == 1 and r.shape[0] == phi.shape[0]:
        r = r[:, None]
    if r.ndim != 2 or r.shape[0] != phi.shape[0] or r.shape[1] < 1:
        raise ValueError(f"{who}: gait(phi) for phases of shape {phi.shape} must return shapes of "
                         f"shape ({phi.shape[0]}, n), got shape {r.shape}")
    bad = np.flatnonzero(~np.isfinite(r).all(axis=1))
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"{who}: gait returned a non-finite shape {r[k]} at phase {phi[k]!r}; "
                         f"check the gait's parameters")
    return r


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


def setpoint_table(gait, period: float, rate: float, cycles: float, *, joint_limits=None,
                   max_rate=None, start=None) -> tuple[np.ndarray, np.ndarray]:
    """The set-point stream of ``cycles`` cycles of ``gait``, sampled at ``rate``.

    Parameters
    ----------
    gait : callable
        Phase in radians (K,) -> shapes (K, n), e.g.
        :meth:`geogait.parametrize.GaitParametrization.gait`.
    period : float
        Seconds per cycle; the phase of time ``t`` is ``2 pi t / period``.
    rate : float
        Set-points per second (Hz).
    cycles : float
        Number of cycles; the table covers ``0 <= t <= cycles * period``.
    joint_limits, max_rate, start : optional
        If either limit is given the table is passed through
        :func:`safety_clamp` (``joint_limits`` as in
        :class:`HardwareTrialSource`), so the table can be played as it is.

    Returns
    -------
    t : ndarray (K,)
        ``k / rate`` seconds for ``k = 0 .. K-1``.
    r : ndarray (K, n)
        Set-points, radians.
    """
    who = "setpoint_table"
    period = _positive(who, "period", period)
    rate = _positive(who, "rate", rate)
    cycles = _positive(who, "cycles", cycles)
    K = int(math.floor(cycles * period * rate + 1e-9)) + 1
    if K < 2:
        raise ValueError(f"{who}: cycles * period * rate = {cycles * period * rate:g} gives fewer than "
                         f"two set-points; raise the rate or the number of cycles")
    t = np.arange(K) / rate
    r = _evaluate_gait(who, gait, 2 * np.pi * t / period)
    if joint_limits is not None or max_rate is not None:
        lower, upper = _split_joint_limits(who, joint_limits)
        _limit_arrays(who, lower, upper, max_rate, r.shape[1], _LIMIT_NAMES)
        r = safety_clamp(r, 1.0 / rate, lower, upper, max_rate, start=start)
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


class _Samples:
    """Collects samples from ``read_state``: validation, dropping duplicates and invalid ones."""

    def __init__(self, n: int, last_t: float = -np.inf, actuated: np.ndarray | None = None):
        self.n, self.last_t = n, last_t
        self.actuated = np.ones(n, dtype=bool) if actuated is None else actuated
        self.t: list[float] = []
        self.g: list[np.ndarray] = []
        self.r: list[np.ndarray] = []
        self.cmd: list[np.ndarray] = []  # the set-point in force when each kept sample arrived
        self.cost: list[float] = []  # NaN where a sample had no cost rate
        self.duplicates = self.invalid = 0

    def __len__(self):
        return len(self.t)

    def add(self, sample, commanded: np.ndarray | None = None) -> bool:
        """Validate one sample; keep it if it is finite and newer than the last kept. True if kept.

        ``commanded`` is the set-point in force (n_u,), recorded beside a kept sample.
        """
        if not isinstance(sample, (tuple, list)) or len(sample) not in (3, 4):
            raise TypeError(f"HardwareTrialSource: read_state must return (t, g, r), (t, g, r, "
                            f"cost_rate) or None, got {type(sample).__name__} {sample!r:.200}")
        try:
            t = float(sample[0])
            g = np.asarray(sample[1], dtype=float).reshape(-1)
            r = np.asarray(sample[2], dtype=float).reshape(-1)
            c = float(sample[3]) if len(sample) == 4 and sample[3] is not None else np.nan
        except (TypeError, ValueError) as exc:
            raise TypeError(f"HardwareTrialSource: read_state returned a sample that is not numeric "
                            f"({exc}): {sample!r:.200}") from None
        if g.shape != (3,):
            raise ValueError(f"HardwareTrialSource: read_state's pose g must be (x, y, theta), 3 "
                             f"numbers, got {g.size}")
        if r.shape != (self.n,):
            raise ValueError(f"HardwareTrialSource: read_state's joint angles r have {r.size} "
                             f"values but the gait has {self.n} shape variables"
                             if self.actuated.all() else
                             f"HardwareTrialSource: read_state's joint angles r have {r.size} "
                             f"values but the robot has {self.n} joints (actuated mask of length "
                             f"{self.n})")
        if not (np.isfinite(t) and np.isfinite(g).all() and np.isfinite(r).all()) or np.isinf(c):
            self.invalid += 1
            return False
        if not t > self.last_t:
            self.duplicates += 1
            return False
        self.last_t = t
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


class HardwareTrialSource:
    """Run gaits on a robot through two user callables; see the module docstring.

    Parameters
    ----------
    send_setpoint : callable ``(t: float, r: ndarray (n,)) -> None``
        Commands the shape set-point ``r`` (radians) at ``t`` seconds since the
        trial started.
    read_state : callable ``() -> (t, g, r) | (t, g, r, cost_rate) | None``
        Returns the next unread sample (robot clock ``t`` in seconds, world
        pose ``g = (x, y, theta)``, joint angles ``r`` (n,), optional cost
        rate), or None when there is none. Samples whose time stamp is not
        newer than the last kept one are dropped as duplicates or out of
        order; samples with NaN or inf are dropped as invalid; missing samples
        are simply missing (the Trajectory allows non-uniform time).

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
    joint_limits : None, float or (lower, upper)
        A scalar ``L`` means ``(-L, L)`` for every actuated joint;
        ``lower``/``upper`` are scalars or per-joint arrays (radians) of
        length ``n_u`` (or ``n``: the actuated entries are used). None:
        unlimited (set it on real hardware).
    max_rate : None, float or array (n_u,) or (n,)
        Largest speed of an actuated joint, rad/s; set-points never change by
        more than ``max_rate / rate`` per step. None: unlimited (set it on
        real hardware).
    clock : callable () -> float
        Host clock in seconds (default :func:`time.monotonic`); used for the
        send schedule and the timeout.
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
    abort : callable () -> bool or threading.Event, optional
        Polled before every set-point; True (or a set event) aborts the trial.
    on_abort : callable () -> None, optional
        Called once when a trial is aborted, after sending stopped and before
        the data is saved: hold or stop the robot here.
    timeout : float or None
        Abort when no new sample has arrived for this many seconds of the host
        clock (default 1.0). None waits forever.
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
    ``run`` first reads every sample already waiting (they predate the trial
    and are discarded); the actuated joint angles of the newest one are the start of
    the rate limiter, so the first set-point does not jump away from where the
    robot is. The returned trajectory's time stamps are the robot's.
    If the loop falls behind schedule it sends the newest due set-point and
    skips the older ones (counted in ``n_skipped``).
    """

    def __init__(self, send_setpoint: Callable[[float, np.ndarray], None],
                 read_state: Callable[[], Any], *, period: float, rate: float = 50.0,
                 actuated=None, joint_limits=None, max_rate=None, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep, save_dir=None, save_path=None,
                 abort=None, on_abort: Callable[[], None] | None = None,
                 timeout: float | None = 1.0, drain: float = 0.2, poll_interval: float | None = None):
        who = "HardwareTrialSource"
        for name, fn in (("send_setpoint", send_setpoint), ("read_state", read_state),
                         ("clock", clock), ("sleep", sleep)):
            if not callable(fn):
                raise TypeError(f"{who}: {name} must be callable, got {type(fn).__name__}")
        if on_abort is not None and not callable(on_abort):
            raise TypeError(f"{who}: on_abort must be callable or None, got {type(on_abort).__name__}")
        if abort is not None and not callable(abort) and not callable(getattr(abort, "is_set", None)):
            raise TypeError(f"{who}: abort must be a callable returning True to stop, a "
                            f"threading.Event, or None; got {type(abort).__name__}")
        if save_dir is not None and save_path is not None:
            raise ValueError(f"{who}: give save_dir or save_path, not both")
        self.send_setpoint, self.read_state = send_setpoint, read_state
        self.period = _positive(who, "period", period)
        self.rate = _positive(who, "rate", rate)
        self.lower, self.upper = _split_joint_limits(who, joint_limits)
        # check limits and rates now; their per-joint sizes are checked against the gait in run()
        sizes = {int(np.size(v)) for v in (self.lower, self.upper, max_rate)
                 if v is not None and np.ndim(v) > 0}
        if len(sizes) > 1:
            raise ValueError(f"{who}: joint_limits and max_rate give different numbers of joints "
                             f"({sorted(sizes)}); give scalars or arrays of one length n")
        _limit_arrays(who, self.lower, self.upper, max_rate, sizes.pop() if sizes else 1, _LIMIT_NAMES)
        self.max_rate = max_rate
        if actuated is None:
            self.actuated = None
        else:  # the robot's number of joints n is the mask's length
            self.actuated = joint_mask(actuated, None, what="actuated", where=who)
            if not self.actuated.any():
                raise ValueError(f"{who}: actuated must mark at least one joint True, got {actuated!r}")
        self.clock, self.sleep = clock, sleep
        self.save_dir = None if save_dir is None else Path(save_dir)
        self.save_path = None if save_path is None else str(os.fspath(save_path))
        if self.save_path is not None:
            try:
                self.save_path.format(trial=0)
            except (KeyError, IndexError, ValueError) as exc:
                raise ValueError(f"{who}: save_path {self.save_path!r} may contain only the field "
                                 f"{{trial}} (e.g. 'gait_{{trial:03d}}.npz'); formatting it failed: "
                                 f"{exc!r}") from None
        self.abort, self.on_abort = abort, on_abort
        self.timeout = None if timeout is None else _positive(who, "timeout", timeout)
        if isinstance(drain, bool) or not (np.isfinite(float(drain)) and float(drain) >= 0):
            raise ValueError(f"{who}: drain must be a finite number of seconds >= 0, got {drain!r}")
        self.drain = float(drain)
        self.poll_interval = (0.25 / self.rate if poll_interval is None
                              else _positive(who, "poll_interval", poll_interval))
        self.last_report: TrialReport | None = None
        self._trial = 0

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

    # -- helpers -------------------------------------------------------------
    def _abort_requested(self) -> bool:
        if self.abort is None:
            return False
        if callable(self.abort):
            return bool(self.abort())
        return bool(self.abort.is_set())

    def _poll(self, samples: _Samples, commanded: np.ndarray, max_polls: int = 1000) -> int:
        """Read every waiting sample (at most ``max_polls``); returns the number kept.

        ``commanded`` is the set-point in force, recorded beside each kept sample.
        """
        kept = 0
        for _ in range(max_polls):
            s = self.read_state()
            if s is None:
                break
            kept += samples.add(s, commanded)
        return kept

    def _joint_roles(self, who: str, n_u: int) -> np.ndarray:
        """The (n,) actuated mask for a gait of ``n_u`` shape variables; checked against ``actuated``."""
        if self.actuated is None:
            return np.ones(n_u, dtype=bool)
        if int(np.count_nonzero(self.actuated)) != n_u:
            raise ValueError(f"{who}: the gait has {n_u} shape variables but actuated marks "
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

    def _flush(self, n: int, mask: np.ndarray) -> tuple[np.ndarray | None, float]:
        """Discard samples that predate the trial; the newest one's actuated joint angles and time."""
        pre = _Samples(n, actuated=mask)
        for _ in range(10000):
            s = self.read_state()
            if s is None:
                break
            before = pre.duplicates
            pre.add(s)
            if pre.duplicates > before:
                break  # a robot that repeats its latest sample: nothing new will come
        if len(pre):
            return pre.r[-1][mask], pre.t[-1]
        return None, -np.inf

    # -- the trial -----------------------------------------------------------
    def run(self, gait, cycles: float, rng: np.random.Generator | None = None) -> Trajectory:
        """Run ``cycles`` cycles of ``gait`` on the robot and return the recorded trajectory.

        ``rng`` is accepted for the :class:`~geogait.runners.TrialSource`
        protocol and unused (the robot's noise is real). Raises
        :class:`TrialAborted` (after saving the samples so far) if the trial
        cannot be completed; invalid arguments (a gait that does not return
        finite shapes, joint limits that do not fit it) raise ValueError or
        TypeError before anything is sent.
        """
        who = "HardwareTrialSource.run"
        cycles = _positive(who, "cycles", cycles)
        t_sp, r_sp = setpoint_table(gait, self.period, self.rate, cycles)
        mask = self._joint_roles(who, r_sp.shape[1])
        n = mask.size
        lo, hi, mr = self._limits(who, mask)
        path, aborted_path = self._paths()
        dt = 1.0 / self.rate
        K = t_sp.shape[0]
        samples = _Samples(n, actuated=mask)
        counts = {"sent": 0, "skipped": 0, "clamped": 0}
        wall0 = self.clock()
        try:
            start, last_t = self._flush(n, mask)
            samples.last_t = last_t
            safe = safety_clamp(r_sp, dt, lo, hi, mr, start=start)
            counts["clamped"] = int(np.count_nonzero((safe != r_sp).any(axis=1)))
            if counts["clamped"]:
                warnings.warn(SetpointClampWarning(
                    f"HardwareTrialSource: the safety clamp changed {counts['clamped']} of {K} "
                    f"set-points (joint limits {lo}..{hi} rad, max_rate {mr} rad/s"
                    + ("" if start is None else f", starting from the measured r = {np.round(start, 4)}")
                    + "); the robot runs the clamped gait"), stacklevel=2)
            self._stream(t_sp, safe, samples, counts)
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
        saved = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            trajectory.save_npz(path)  # atomic
            saved = path
        self.last_report = self._report(saved, None, samples, counts, K, wall0)
        return trajectory

    def _stream(self, t_sp: np.ndarray, r_sp: np.ndarray, samples: _Samples, counts: dict) -> None:
        """Send the set-points on schedule while collecting samples; raise _Stop to abort."""
        K = t_sp.shape[0]
        t0 = self.clock()
        last_new = t0
        k = 0
        current = r_sp[0].copy()  # the set-point in force (before the first send: the first one)
        t_end = None  # host time (since t0) at which the last set-point went out
        while True:
            now = self.clock() - t0
            if k < K and t_sp[k] <= now + _EPS:
                if self._abort_requested():
                    raise _Stop("abort", f"abort was signalled after {counts['sent']} set-points")
                j = min(K - 1, int(math.floor((now + _EPS) * self.rate)))
                j = max(j, k)
                self.send_setpoint(float(t_sp[j]), r_sp[j].copy())
                current = r_sp[j].copy()
                counts["sent"] += 1
                counts["skipped"] += j - k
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
            due = t_sp[k] if k < K else t_end + self.drain
            wait = min(due - now, self.poll_interval)
            if wait > _EPS:  # a shorter wait may not advance a simulated clock at all
                self.sleep(wait)

    def _report(self, path, aborted, samples, counts, K, wall0) -> TrialReport:
        return TrialReport(path=path, aborted=aborted, n_setpoints=K, n_sent=counts["sent"],
                           n_skipped=counts["skipped"], n_clamped=counts["clamped"],
                           n_samples=len(samples), n_duplicates=samples.duplicates,
                           n_invalid=samples.invalid, wall_time=float(self.clock() - wall0))

    def _aborted(self, reason, what, samples, counts, K, path, wall0, stop=True) -> TrialAborted:
        """Hold the robot, save the samples so far, and build the exception."""
        notes = []
        if stop and self.on_abort is not None:
            try:
                self.on_abort()
            except Exception as exc:  # saving the data matters more; report it
                notes.append(f"on_abort raised {type(exc).__name__}: {exc}")
        try:
            trajectory = samples.trajectory()
        except TrajectoryError:
            trajectory = None  # saved as plain arrays below
        saved = None
        if path is not None:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                if trajectory is not None:
                    trajectory.save_npz(path)  # atomic
                else:
                    t, r, g, cost = samples.arrays()
                    arrays = {"t": t, "r": r, "g": g, "commanded": samples.commanded()}
                    if samples.actuated is not None and not samples.actuated.all():
                        arrays["actuated"] = samples.actuated
                    if cost is not None:
                        arrays["cost_rate"] = cost

                    with atomic_writer(path, "wb") as fh:
                        np.savez(fh, **arrays)
                saved = path
            except OSError as exc:
                notes.append(f"saving to {path} failed: {exc}")
        report = self._report(saved, reason, samples, counts, K, wall0)
        self.last_report = report
        where = f"saved to {saved}" if saved is not None else "not saved (no save_dir or save_path)" \
            if path is None else "NOT saved"
        msg = (f"HardwareTrialSource: trial aborted ({reason}): {what}; {counts['sent']} of {K} "
               f"set-points sent, {len(samples)} samples recorded, {where}")
        if notes:
            msg += "; " + "; ".join(notes)
        return TrialAborted(msg, reason=reason, path=saved, trajectory=trajectory,
                            n_samples=len(samples), report=report)
