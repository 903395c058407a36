"""Set-point tables: a gait sampled in time, clamped, repeatable, written as CSV.

:func:`setpoint_table` samples a gait at a set-point rate (a one-off stream
or, with ``periodic=True``, one whole cycle in :func:`periodic_rows` rows, to
be repeated); :func:`periodic_clamp` clamps a periodic table so that it is
safe when played over and over (its wrap-around from the last row to the
first within the limits too); :func:`write_setpoint_table` writes it.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from geogait.data.fileio import atomic_writer
from geogait.errors import InputError, InputTypeError
from geogait.sources.hardware.limits import (_LIMIT_NAMES, JointLimits, _evaluate_gait, _limit_arrays, _positive,
                                             _split_joint_limits, safety_clamp)

__all__ = ["periodic_rows", "setpoint_table", "write_setpoint_table", "periodic_clamp",
           "PERIODIC_CLAMP_COPIES", "PERIODIC_RATE_RTOL"]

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

    Parameters
    ----------
    path : str or path-like
        The CSV file to write (replaced if it exists).
    t : array_like, shape (K,)
        Times of the set-points, seconds, finite and strictly increasing (K >= 1).
    r : array_like, shape (K, n) or (K,)
        Shape set-points, radians, finite; one row per time.
    delimiter : str, optional
        Field separator (keyword-only; default ``","``).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        For shapes that do not match, non-finite values, or times not strictly increasing.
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


#: Most copies of a set-point table :func:`periodic_clamp` clamps in a row to reach a table that is safe when
#: repeated: the rate limiter of :func:`~geogait.sources.hardware.limits.safety_clamp` catches up with a gait
#: within the tolerances of :func:`~geogait.sources.hardware.limits.check_plausible_gait` within a cycle or two,
#: so ten copies that still do not repeat mean a table the clamp cannot make periodic.
PERIODIC_CLAMP_COPIES = 10
#: Relative tolerance of the wrap-around step of :func:`periodic_clamp` (the rounding of ``max_rate * dt``).
PERIODIC_RATE_RTOL = 1e-9


def periodic_clamp(raw, dt: float, limits: JointLimits, *, max_copies: int | None = None) -> np.ndarray:
    """The set-point table ``raw`` clamped so that it is safe when played over and over.

    :func:`~geogait.sources.hardware.limits.safety_clamp` limits the rate from
    one row to the next, but not from the last row back to the first, where a
    repeated table continues. So the clamp is run over ``k = 2 .. max_copies``
    copies of the table in a row (the clamp of copy ``k`` starting from the
    last row of copy ``k - 1``, which is the clamp of the concatenation,
    without holding it) and the last copy is kept as soon as its wrap-around
    step (last row -> first row) is within ``max_rate * dt`` (relative
    tolerance :data:`PERIODIC_RATE_RTOL`) and its rows within the limits: the
    limiter has reached a periodic steady state, and every step of the
    repeated table is within the limits and the rate.

    Parameters
    ----------
    raw : array_like, shape (K, n_u)
        One cycle of set-points (radians), e.g. ``setpoint_table(..., periodic=True)[1]``.
    dt : float
        Seconds between rows (``period / periodic_rows(period, rate)``).
    limits : JointLimits
        The joint limits (radians) and rate limits (rad/s) of the ``n_u`` joints.
    max_copies : int, optional
        Most copies clamped in a row (default :data:`PERIODIC_CLAMP_COPIES`).

    Returns
    -------
    ndarray, shape (K, n_u)
        The clamped table: within the limits, every step (the wrap-around too) within ``max_rate * dt``.

    Raises
    ------
    InputError
        If the table has not reached a repeatable steady state after ``max_copies`` copies (the message
        names the joint and its wrap-around step).
    InputTypeError
        If ``limits`` is not a :class:`~geogait.sources.hardware.limits.JointLimits`.

    Examples
    --------
    >>> import numpy as np
    >>> from geogait.sources.hardware import JointLimits, periodic_clamp, periodic_rows, setpoint_table
    >>> rows = periodic_rows(1.0, 50.0)
    >>> t, raw = setpoint_table(lambda phi: np.sin(phi)[:, None], 1.0, 50.0, 1.0, periodic=True)
    >>> safe = periodic_clamp(raw, 1.0 / rows, JointLimits(-0.5, 0.5, 10.0))
    >>> bool(np.abs(safe).max() <= 0.5)
    True
    """
    if not isinstance(limits, JointLimits):
        raise InputTypeError(f"periodic_clamp: limits must be a JointLimits, got {type(limits).__name__}")
    max_copies = PERIODIC_CLAMP_COPIES if max_copies is None else int(max_copies)
    lo, hi, mr = (np.asarray(getattr(limits, k), dtype=float) for k in ("lower", "upper", "max_rate"))
    step = mr * dt
    y = safety_clamp(raw, dt, lo, hi, mr)
    wrap = np.abs(y[0] - y[-1])
    for _ in range(2, max_copies + 1):
        y = safety_clamp(raw, dt, lo, hi, mr, start=y[-1])
        wrap = np.abs(y[0] - y[-1])
        if np.all(wrap <= step * (1 + PERIODIC_RATE_RTOL)) and np.all(y >= lo) and np.all(y <= hi):
            return y
    j = int(np.argmax(wrap / step))
    raise InputError(f"the set-point table cannot be made safe to repeat: after clamping {max_copies} copies in a "
                     f"row, joint {j} still steps {wrap[j]:.6g} rad from the last set-point back to the first "
                     f"(at most {step[j]:.6g} rad, {mr[j]:.6g} rad/s x {dt:.6g} s, allowed); lengthen the period, "
                     "raise max_rate if the robot is that fast, or take a smaller step threshold")
