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
by ``Trajectory.load_npz`` and :class:`geogait.sources.recorded.RecordedTrialSource`);
files of aborted trials carry the suffix ``.aborted.npz``.
"""


from __future__ import annotations

import concurrent.futures
import math
import os
import tempfile
import threading
import time
import warnings
from pathlib import Path
from typing import Any, Callable

import numpy as np

from geogait.data.fileio import atomic_writer
from geogait.data.trajectory import MIN_SAMPLES, Trajectory, TrajectoryError, joint_mask
from geogait.errors import InputError, InputTypeError, refuse_unknown
from geogait.sources.base import gait_callable, trial_rng
from geogait.sources.hardware.limits import (  # noqa: F401  (re-exported: the old home of these names)
    _LIMIT_NAMES, GAIT_LIMIT_TOLERANCE, GAIT_RATE_TOLERANCE, LIMIT_MARGIN, PLAUSIBLE_ANGLE, PLAUSIBLE_JOINT_RATE,
    RATE_FACTOR, JointLimits, PlausibilityError, SetpointClampWarning, _evaluate_gait, _limit_arrays,
    _plausible_arrays, _positive, _split_joint_limits, check_plausible_gait, check_plausible_limits,
    limits_from_trajectory, safety_clamp)
from geogait.sources.hardware.files import _TrialFiles
from geogait.sources.hardware.report import ABORTED_SUFFIX, TrialAborted, TrialReport, TrialSaveWarning
from geogait.sources.hardware.samples import (  # noqa: F401
    MAX_IMPLAUSIBLE_IN_A_ROW, MAX_INVALID_IN_A_ROW, MEASUREMENT_JUMP_ALLOWANCE, MEASUREMENT_RATE_FACTOR,
    PLAUSIBLE_BODY_SPEED, PLAUSIBLE_TURN_RATE, _Samples)
from geogait.sources.hardware.setpoints import (  # noqa: F401
    PERIODIC_CLAMP_COPIES, PERIODIC_RATE_RTOL, periodic_clamp, periodic_rows, setpoint_table, write_setpoint_table)
from geogait.sources.hardware.watchdog import WATCHDOG_GRACE, WATCHDOG_SLICES, _Stop, _Worker, _wait_watched  # noqa: F401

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
    "periodic_clamp",
    "PERIODIC_CLAMP_COPIES",
    "PERIODIC_RATE_RTOL",
]

_EPS = 1e-9  # seconds: what counts as "now" when comparing schedule times
#: Longest pre-trial ramp, seconds of set-points. A ramp from the reported pose to the gait's
#: start that would take longer means a wrong max_rate or a robot far from the gait; the
#: trial is refused (nothing sent) rather than creeping for minutes.
MAX_RAMP_DURATION = 120.0
#: Speed (rad/s) of the pre-trial ramp of a joint without a rate limit: slow enough for any servo,
#: so a robot given no max_rate is still never jumped to the gait's start.
UNLIMITED_RAMP_RATE = 1.0
#: How long ``run`` waits for a valid pre-trial sample when ``timeout`` is None, seconds.
STATE_WAIT = 1.0
_RATE_RTOL = 1e-9  # relative rounding allowed on a rate-limited step

#: The keyword options of :class:`HardwareTrialSource` (anything else is refused by name).
_OPTION_NAMES = ("period", "rate", "actuated", "joint_limits", "max_rate", "clock", "sleep", "save_dir", "save_path",
                 "fallback_dir", "abort", "on_abort", "timeout", "drain", "poll_interval")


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


class HardwareTrialSource(_TrialFiles):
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
    **unknown
        Any other keyword is refused with :class:`~geogait.errors.UnknownOptionError`
        (naming it and the options above); none is accepted.

    Attributes
    ----------
    last_report : TrialReport or None
        Counts of the most recent trial (complete or aborted).
    last_seed : int or None
        The seed given to the last :meth:`run` (unused: the robot's noise is real; kept for the protocol).

    Raises
    ------
    UnknownOptionError
        For a keyword option the source does not take.
    InputError, InputTypeError, PlausibilityError
        For a bad callable, limit, rate or timing option (the message names it).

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
                 timeout: float | None = 1.0, drain: float = 0.2, poll_interval: float | None = None,
                 **unknown):
        who = "HardwareTrialSource"
        refuse_unknown(who, unknown, _OPTION_NAMES)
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
        self.last_seed: int | None = None

    def __repr__(self):
        return (f"HardwareTrialSource(period={self.period}, rate={self.rate}, "
                f"joint_limits=({self.lower}, {self.upper}), max_rate={self.max_rate})")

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
    def run(self, gait, cycles: float, rng: np.random.Generator | None = None, *,
            seed: int | None = None) -> Trajectory:
        """Run ``cycles`` cycles of ``gait`` on the robot and return the recorded trajectory.

        Parameters
        ----------
        gait : callable or Proposal
            Phase in radians (K,) -> set-points of the actuated joints (K, n_u), radians.
        cycles : float
            Cycles of the gait to play (at :attr:`period` seconds each).
        rng : numpy.random.Generator, optional
            Accepted for the :class:`~geogait.sources.base.TrialSource` protocol and unused (the robot's
            noise is real).
        seed : int, optional, keyword-only
            Unused likewise; recorded as :attr:`last_seed`.

        Returns
        -------
        Trajectory
            The robot's samples (its clock's time stamps), with the set-points in force as ``commanded``.

        Raises
        ------
        TrialAborted
            (After saving the samples so far) if the trial cannot be completed.
        InputError, InputTypeError
            For invalid arguments (a gait that does not return finite shapes, joint limits that do not fit
            it), before anything is sent.
        PlausibilityError
            For a gait beyond the limits' tolerance or the plausibility bounds, before anything is sent.

        See the class Notes for the ramp, the watchdog and the checks.
        """
        who = "HardwareTrialSource.run"
        gait = gait_callable(who, gait)
        if rng is not None or seed is not None:
            _, self.last_seed = trial_rng(who, rng, seed)
        else:
            self.last_seed = None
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
        step = mr * (1.0 / self.rate)  # max_rate * dt, dt = 1 / rate, exactly as the clamp's step
        try:
            samples.keep = False
            try:
                state = self._pre_trial_state(samples, mask)
            except _Stop as exc:  # nothing was sent: nothing to hold or save
                raise self._aborted(exc.reason, str(exc), samples, counts, K, None, wall0,
                                    stop=False) from exc.__cause__
            t_all, plan, n_ramp = self._plan(t_sp, r_sp, state, (lo, hi, mr), samples, counts, wall0)
            self._stream(t_all, plan, n_ramp, state, (lo, hi, step), samples, counts)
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

    def _plan(self, t_sp: np.ndarray, r_sp: np.ndarray, state: np.ndarray, limits: tuple, samples: _Samples,
              counts: dict, wall0: float) -> tuple[np.ndarray, np.ndarray, int]:
        """The ramp from ``state`` to the gait's start and the clamped table: ``(t_all, plan, n_ramp)``.

        Refuses the trial (``TrialAborted``, reason ``"refused"``, nothing sent) when the robot stands
        outside its limits by more than one rate step, or the ramp would take longer than
        :data:`MAX_RAMP_DURATION`. Records the clamped rows in ``counts["clamped"]``.
        """
        lo, hi, mr = limits
        K = t_sp.shape[0]
        dt = 1.0 / self.rate
        # the ramp moves at most max_rate (UNLIMITED_RAMP_RATE where the rate is unlimited) per set-point
        ramp_step = np.where(np.isfinite(mr), mr, UNLIMITED_RAMP_RATE) * dt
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
                f"the clamped gait"), stacklevel=3)
        t_all = np.concatenate([(np.arange(ramp.shape[0]) - ramp.shape[0]) * dt, t_sp])
        plan = np.vstack([ramp, safe]) if ramp.shape[0] else safe
        return t_all, plan, ramp.shape[0]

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
