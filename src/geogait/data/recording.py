"""Real recordings: gaps filled or split into bouts, several bouts or files of one gait as one data set.

A tracker loses frames: a worm tracker while its stage moves (a few frames
every few seconds), motion capture when a marker is hidden. Such frames come
as NaN. :func:`split_into_bouts` turns a record with NaN frames into
*bouts*, contiguous :class:`~geogait.data.trajectory.Trajectory` objects:

* a run of at most ``max_gap`` missing frames inside a bout is filled by a
  cubic spline through the bout's measured frames (the heading unwrapped
  first), and the filled frames *and their neighbours* (whose central-
  difference velocities use a filled value; more for a wider differentiator) are flagged in
  :attr:`Trajectory.interpolated`. Model fits leave flagged samples out; the
  phase estimator uses them to bridge the gap, so a bout is phased whole;
* a longer run ends the bout; the next measured frame starts a new one. No
  velocity is ever taken across a join;
* missing frames at the ends are dropped, and bouts shorter than
  ``min_samples`` are dropped (and counted in the report).

A :class:`Recording` is the bouts of one gait and a report of what was done
to them; :func:`geogait.models.fitting.fit_models` and
:func:`geogait.models.validation.validate` take its ``bouts`` (or any list of
trajectories of one gait, such as several files) as one data set.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any, Sequence

import numpy as np
from scipy.interpolate import CubicSpline

from geogait.errors import InputError
from geogait.data.checks import MIN_PHASE_SAMPLES
from geogait.data.csvfile import COMMANDED_PREFIX, CsvColumns, read_trajectory_csv
from geogait.data.differentiate import get_differentiation
from geogait.data.pose_from_points import points_to_pose_shape
from geogait.data.trajectory import Trajectory

__all__ = ["Recording", "split_into_bouts", "recording_from_midline", "recording_from_csv", "trajectory_from_midline",
           "DEFAULT_MAX_GAP", "DEFAULT_TOWARD", "MIN_BOUT_SAMPLES", "END_STENCIL", "as_bouts"]

#: Longest run of missing frames that is filled in (frames). The worm tracker's stage moves lose ~5 frames
#: at 30 fps (the WT2 README in shared/data), a sixth of the worm's 2 s undulation; 10 frames bridge them
#: with a margin while a spline through an undulation of >= 60 frames stays accurate.
DEFAULT_MAX_GAP = 10
#: Shortest bout kept (samples): the fewest the phase estimator accepts in a trial
#: (:data:`geogait.data.checks.MIN_PHASE_SAMPLES`, equal to geogait.phase.phaser.MIN_SAMPLES).
MIN_BOUT_SAMPLES = MIN_PHASE_SAMPLES
#: Which way along a midline the body x axis points by default: toward the first point (the head of a
#: head-first skeleton), so forward crawling has positive forward velocity; ``geogait fit --forward`` has the
#: same default.
DEFAULT_TOWARD = "first"
#: Samples at each end of a bout whose derivatives use one-sided formulas reaching this far in (the
#: cubic of the second derivative's ends, geogait.data.trajectory "central"): flagged together when one is.
END_STENCIL = 4


def _stencil_reach(differentiation) -> int:
    """Measured samples on each side of a filled run whose derivatives use a filled value: the
    differentiator's half-width (central differences 1, a Savitzky-Golay window w: (w - 1) / 2)."""
    window = getattr(get_differentiation(differentiation), "window", None)
    return 1 if window is None else int(window) // 2


@dataclasses.dataclass(frozen=True)
class Recording:
    """The bouts of one recorded gait and what was done to make them.

    ``bouts``: tuple of :class:`~geogait.data.trajectory.Trajectory`, in time
    order; ``report``: frames in all, missing, filled in, flagged, the
    bouts' sample counts and the dropped short bouts; ``shape_names`` and
    ``info`` (e.g. the length scale and modes of a midline import) describe
    the shape variables.

    Parameters
    ----------
    bouts : tuple of Trajectory
        The bouts, in time order.
    report : dict
        What :func:`split_into_bouts` did (frames, missing, filled, flagged,
        bout sizes and start times, dropped bouts, missing by channel).
    shape_names : tuple of str
        The shape variables' names.
    info : dict
        What else the reader knows (a midline import: shape kind, length
        scale, modes, explained variance, median body length).
    """

    bouts: tuple
    report: dict
    shape_names: tuple = ()
    info: dict = dataclasses.field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        """Summed number of samples of the bouts."""
        return int(sum(b.n_samples for b in self.bouts))

    @property
    def duration(self) -> float:
        """Summed duration of the bouts (s)."""
        return float(sum(b.duration for b in self.bouts))

    def describe(self) -> str:
        """What was done to the record, in one line (frames, gaps filled, bouts kept and dropped).

        Returns
        -------
        str
        """
        r = self.report
        return (f"{r['frames']} frames, {r['missing']} missing; {r['filled']} filled in across gaps of at most "
                f"{r['max_gap']} frames; {len(self.bouts)} bout(s) of {', '.join(map(str, r['bout_samples']))} "
                f"samples" + (f"; {r['dropped_bouts']} short bout(s) dropped ({r['dropped_samples']} samples)"
                              if r["dropped_bouts"] else "")
                + ("; the cost column is empty: left out" if r.get("empty_cost") else ""))

    def __repr__(self) -> str:
        shape = len(self.shape_names) if self.shape_names else (self.bouts[0].shape_dim if self.bouts else 0)
        return (f"Recording({len(self.bouts)} bout(s), {self.n_samples} samples, {self.duration:.4g} s, "
                f"{shape} shape variable(s); {self.report.get('missing', 0)} of {self.report.get('frames', 0)} "
                f"frames missing, {self.report.get('filled', 0)} filled in)")


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` of the runs of True in a 1-D bool array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def _check_count(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise InputError(f"split_into_bouts: {name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _bout_bounds(missing: np.ndarray, max_gap: int) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` of the bouts: measured frames joined by gaps of at most ``max_gap``."""
    n = missing.shape[0]
    long_gaps = [(a, b) for a, b in _runs(missing) if b - a > max_gap or a == 0 or b == n]
    bounds, start = [], 0
    for a, b in long_gaps:
        if a > start:
            bounds.append((start, a))
        start = b
    if start < n:
        bounds.append((start, n))
    return bounds


def _fill_gaps(tb: np.ndarray, miss: np.ndarray, arrays: list, flag: np.ndarray, reach: int) -> None:
    """Fill the missing frames ``miss`` of one bout's ``arrays`` by cubic splines (in place) and flag them.

    The filled frames, the ``reach`` measured frames on each side of a run
    (whose derivatives use a filled value), and the :data:`END_STENCIL`
    samples of an end that holds a flag are set in ``flag``.
    """
    ok = ~miss
    for what, arr in zip(("joint angles", "pose (x, y, theta)", "cost rate", "commanded set-points"), arrays):
        if arr is None:
            continue
        try:  # an absurd finite value (1e308) overflows the spline's slopes: SciPy's "`dydx` must ..."
            with np.errstate(over="ignore", invalid="ignore"):
                arr[miss] = CubicSpline(tb[ok], arr[ok], axis=0)(tb[miss])
        except ValueError:
            big = float(np.abs(arr[ok]).max())
            raise InputError(f"the {what} around the missing frames at t = {float(tb[miss][0]):.6g} s "
                             f"cannot be interpolated: they hold values up to {big:.3g}, too large for "
                             "a spline (an absurd cell?); fix or remove that value, or the gap") from None
        if not np.all(np.isfinite(arr[miss])):
            raise InputError(f"the {what} filled into the missing frames at t = {float(tb[miss][0]):.6g} s "
                             "came out infinite: the values around the gap are absurdly large; fix them")
    for ga, gb_ in _runs(miss):
        flag[max(0, ga - reach):gb_ + reach] = True
    n = tb.shape[0]
    for end in (slice(0, END_STENCIL), slice(n - END_STENCIL, n)):  # one-sided end formulas
        if flag[end].any():
            flag[end] = True


def split_into_bouts(t, r, g, cost_rate=None, *, max_gap: int = DEFAULT_MAX_GAP, min_samples: int = MIN_BOUT_SAMPLES,
                     differentiation="central", commanded=None, actuated=None,
                     interpolated=None) -> tuple[list[Trajectory], dict]:
    """Bouts of an SE(2) record whose missing frames are NaN rows; see the module docstring.

    Parameters
    ----------
    t : array_like, shape (T,)
        Strictly increasing times (s) of every frame, measured or not.
    r, g, cost_rate, commanded : array_like
        Shapes (T, n), poses (T, 3), cost rate (T,) and commanded set-points
        (T, n_u), NaN in the missing frames (a frame with any NaN counts as
        missing).
    max_gap : int
        Longest run of missing frames filled in (frames).
    min_samples : int
        Shortest bout kept (samples).
    differentiation : str or Differentiation
        The bouts' differentiation method (a wider one flags more neighbours).
    actuated : array_like, optional
        As for :class:`~geogait.data.trajectory.Trajectory`.
    interpolated : array_like of bool, shape (T,), optional
        Samples filled in before (a file written from bouts), kept beside
        the new flags.

    Returns
    -------
    bouts : list of Trajectory
    report : dict
        Frames, missing, filled, flagged, the bouts' sizes and start times,
        the dropped bouts, and the missing frames by channel.

    Raises
    ------
    InputError
        Bad arrays or counts, or no bout of ``min_samples`` frames left.
    """
    t = np.asarray(t, dtype=float)
    r = np.asarray(r, dtype=float)
    r = r[:, None] if r.ndim == 1 else r
    g = np.asarray(g, dtype=float)
    max_gap = _check_count("max_gap", max_gap, 0)
    min_samples = _check_count("min_samples", min_samples, 1)
    if t.ndim != 1 or r.ndim != 2 or g.shape != (t.size, 3) or r.shape[0] != t.size:
        raise InputError(f"split_into_bouts: expected t (T,), r (T, n) and g (T, 3), got {t.shape}, {r.shape}, "
                         f"{g.shape}")
    if not np.isfinite(t).all() or (t.size > 1 and not (np.diff(t) > 0).all()):
        raise InputError("split_into_bouts: t must be finite and strictly increasing (a time for every frame, "
                         "measured or not)")
    cost = None if cost_rate is None else np.asarray(cost_rate, dtype=float).reshape(-1)
    empty_cost = cost is not None and not np.isfinite(cost).any()
    if empty_cost:  # a cost column with no value at all: no cost channel, not a record without frames
        cost = None
    cmd = None if commanded is None else np.asarray(commanded, dtype=float).reshape(t.size, -1)
    channels = [r, g] + ([cost[:, None]] if cost is not None else []) + ([cmd] if cmd is not None else [])
    missing = ~np.all(np.isfinite(np.hstack(channels)), axis=1)
    bounds = _bout_bounds(missing, max_gap)
    bouts, dropped, dropped_samples, filled, flagged = [], 0, 0, 0, 0
    reach = _stencil_reach(differentiation)
    for a, b in bounds:
        if b - a < min_samples:
            dropped, dropped_samples = dropped + 1, dropped_samples + int((~missing[a:b]).sum())
            continue
        tb, miss = t[a:b], missing[a:b]
        gb = g[a:b].copy()
        ok = ~miss
        gb[ok, 2] = np.unwrap(gb[ok, 2])
        arrays = [r[a:b].copy(), gb, None if cost is None else cost[a:b, None].copy(),
                  None if cmd is None else cmd[a:b].copy()]
        flag = (np.zeros(b - a, dtype=bool) if interpolated is None
                else np.asarray(interpolated[a:b], dtype=bool).copy())
        if miss.any():
            _fill_gaps(tb, miss, arrays, flag, reach)
            filled += int(miss.sum())
        flagged += int(flag.sum())
        bouts.append(Trajectory(t=tb, r=arrays[0], g=arrays[1],
                                cost_rate=None if cost is None else arrays[2][:, 0],
                                differentiation=differentiation, interpolated=flag, commanded=arrays[3],
                                actuated=actuated))
    report = {"frames": int(t.size), "missing": int(missing.sum()), "filled": filled, "flagged": flagged,
              "max_gap": max_gap, "bout_samples": [b.n_samples for b in bouts],
              "bout_start_s": [float(b.t[0]) for b in bouts], "dropped_bouts": dropped,
              "dropped_samples": dropped_samples, "empty_cost": bool(empty_cost),
              "missing_by_channel": {name: int((~np.isfinite(arr)).any(axis=1).sum())
                                     for name, arr in (("shape", r), ("pose", g),
                                                       ("cost", None if cost is None else cost[:, None]),
                                                       ("commanded", cmd)) if arr is not None}}
    if not bouts:
        by = ", ".join(f"{k} {v}" for k, v in report["missing_by_channel"].items() if v)
        raise InputError(f"the record has no run of at least {min_samples} frames without a gap longer than "
                         f"{max_gap} frames ({report['frames']} frames, {report['missing']} missing; missing by "
                         f"channel: {by}); raise max_gap (--max-gap) or record longer bouts")
    return bouts, report


def as_bouts(data, who: str = "fit_models") -> list[Trajectory]:
    """A Trajectory, a :class:`Recording` or a sequence of trajectories of one gait, as a list of bouts.

    Parameters
    ----------
    data : Trajectory, Recording or sequence of Trajectory
        The data set.
    who : str
        The caller, for messages.

    Returns
    -------
    list of Trajectory

    Raises
    ------
    InputError
        Anything else, or bouts with different joints, groups or cost channels.
    """
    if isinstance(data, Trajectory):
        return [data]
    if isinstance(data, Recording):
        return list(data.bouts)
    if isinstance(data, Sequence) and not isinstance(data, (str, bytes)) and data \
            and all(isinstance(b, Trajectory) for b in data):
        bouts = list(data)
        first = bouts[0]
        for i, b in enumerate(bouts[1:], 1):
            if b.shape_dim != first.shape_dim or b.group != first.group:
                raise InputError(f"{who}: bout {i} has {b.shape_dim} shape variables on {b.group.name} but bout 0 "
                                 f"has {first.shape_dim} on {first.group.name}; bouts of one data set must record "
                                 "the same joints")
            if (b.cost_rate is None) != (first.cost_rate is None):
                raise InputError(f"{who}: bout {i} {'has no' if b.cost_rate is None else 'has a'} cost channel "
                                 f"but bout 0 {'has one' if b.cost_rate is None else 'has none'}; give all bouts "
                                 "a cost channel or none")
        return bouts
    raise InputError(f"{who}: expected a Trajectory, a Recording or a non-empty list of Trajectory objects, got "
                     f"{type(data).__name__}")


def recording_from_csv(path, *, max_gap: int = DEFAULT_MAX_GAP, min_samples: int = MIN_BOUT_SAMPLES,
                       differentiation="central", time: str = "t", x: str = "x", y: str = "y", theta: str = "theta",
                       shape=None, cost=None, delimiter: str = ",", commanded_prefix=COMMANDED_PREFIX,
                       columns: CsvColumns | dict | None = None) -> Recording:
    """A :class:`Recording` from a trajectory CSV whose missing samples are blank or ``nan`` cells.

    The format is that of :meth:`geogait.data.trajectory.Trajectory.from_csv`
    (SE(2) poses); every frame needs its time. The gaps are filled or split
    as :func:`split_into_bouts` says.

    Parameters
    ----------
    path : path-like
        The CSV file.
    max_gap : int
        Longest run of missing frames filled in (frames).
    min_samples : int
        Shortest bout kept (samples).
    differentiation : str or Differentiation
        The bouts' differentiation method.
    time, x, y, theta, shape, cost, delimiter, commanded_prefix
        The column options (:class:`~geogait.data.csvfile.CsvColumns`).
    columns : CsvColumns or dict, optional
        The column options as one object, instead of the keywords.

    Returns
    -------
    Recording
        The bouts, the report and the shape columns' names.

    Raises
    ------
    TrajectoryError
        A malformed file or bad column options.
    InputError
        No bout of ``min_samples`` frames is left.
    """
    where = f"recording_from_csv({os.fspath(path)!r})"
    cols = CsvColumns.resolve(columns, where, dict(time=time, x=x, y=y, theta=theta, shape=shape, cost=cost,
                              delimiter=delimiter, commanded_prefix=commanded_prefix))
    arrays = read_trajectory_csv(path, cols, group="SE2", missing=True, where=where)
    try:
        bouts, report = split_into_bouts(arrays["t"], arrays["r"], arrays["g"], arrays["cost_rate"],
                                         max_gap=max_gap, min_samples=min_samples, differentiation=differentiation,
                                         commanded=arrays["commanded"], actuated=arrays["actuated"],
                                         interpolated=arrays["interpolated"])
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    return Recording(bouts=tuple(bouts), report=report, shape_names=arrays["shape_names"])


def recording_from_midline(points, *, t=None, fps: float | None = None, max_gap: int = DEFAULT_MAX_GAP,
                           min_samples: int = MIN_BOUT_SAMPLES, differentiation="central",
                           toward: str = DEFAULT_TOWARD, origin: Any = "centroid", heading: Any = "mean_tangent",
                           shape: str = "tangent", modes: Any = None, n_modes: int | None = None,
                           length_scale: Any = "body") -> Recording:
    """A :class:`Recording` from midline or keypoint frames (T, K, 2), NaN where the tracker lost the body.

    The pose and shape come from
    :func:`geogait.data.pose_from_points.points_to_pose_shape`; frames
    without a skeleton are gaps (:func:`split_into_bouts`).

    Parameters
    ----------
    points : array_like, shape (T, K, 2)
        The points along the body in every frame (any unit; point 0 first).
    t : array_like, shape (T,), optional
        The frame times (s); or give ``fps``.
    fps : float, optional
        The frame rate (frames per second), when ``t`` is not given.
    max_gap, min_samples, differentiation
        As for :func:`split_into_bouts`.
    toward : {"first", "last"}
        Which way the body x axis points: toward the first point (default,
        :data:`DEFAULT_TOWARD`: the head of a head-first skeleton, so forward
        crawling has positive forward speed, as ``geogait fit --forward
        first``) or toward the last (the N-link swimmer's convention).
    origin, heading, shape, modes, n_modes, length_scale
        The body frame, the shape variables and the length unit, as for
        :func:`~geogait.data.pose_from_points.points_to_pose_shape` (same
        defaults; its module docstring describes every choice).

    Returns
    -------
    Recording
        The bouts, the report, the shape names and ``info`` (shape kind,
        length scale, modes, explained variance, median body length).

    Raises
    ------
    InputError
        Points that are not (T, K, 2), neither times nor a positive frame
        rate, or no bout left.
    MidlineError
        Bad points or pose options (an :class:`~geogait.errors.InputError`).
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 3:
        raise InputError(f"recording_from_midline: points must be (T, K, 2), got shape {pts.shape}")
    if t is None:
        if fps is None or not (np.isfinite(fps) and fps > 0):
            raise InputError(f"recording_from_midline: give the frame times t or a positive frame rate fps, got "
                             f"fps={fps!r}")
        t = np.arange(pts.shape[0]) / float(fps)
    poses = points_to_pose_shape(pts, origin=origin, heading=heading, shape=shape, modes=modes, n_modes=n_modes,
                                 length_scale=length_scale, toward=toward)
    bouts, report = split_into_bouts(t, poses.r, poses.g, max_gap=max_gap, min_samples=min_samples,
                                     differentiation=differentiation)
    info = {"shape_kind": poses.shape_kind, "length_scale": poses.length_scale, "modes": poses.modes,
            "explained_variance": poses.explained_variance,
            "body_length_median": float(np.nanmedian(poses.body_length)) if poses.valid.any() else float("nan")}
    return Recording(bouts=tuple(bouts), report=report, shape_names=tuple(poses.shape_names), info=info)


def trajectory_from_midline(points, *, t=None, fps: float | None = None, toward: str = DEFAULT_TOWARD,
                            max_gap: int = DEFAULT_MAX_GAP, min_samples: int = MIN_BOUT_SAMPLES,
                            differentiation="central", origin: Any = "centroid", heading: Any = "mean_tangent",
                            shape: str = "tangent", modes: Any = None, n_modes: int | None = None,
                            length_scale: Any = "body") -> Trajectory:
    """The trial of midline or keypoint frames ``points`` (T, K, 2) with frame times ``t`` or rate ``fps``.

    Poses and shapes as
    :func:`geogait.data.pose_from_points.points_to_pose_shape` computes them;
    short runs of NaN frames are filled in and flagged
    (:func:`split_into_bouts`). A record that long gaps split into several
    bouts is refused with their sizes: read it with
    :func:`recording_from_midline`, whose bouts
    :func:`geogait.models.fitting.fit_models` takes as one data set. (This
    was ``Trajectory.from_midline``, whose ``toward`` defaulted to
    ``"last"``.)

    Parameters
    ----------
    points : array_like, shape (T, K, 2)
        The points along the body in every frame (point 0 first).
    t : array_like, shape (T,), optional
        The frame times (s); or give ``fps``.
    fps : float, optional
        The frame rate (frames per second).
    toward : {"first", "last"}
        Which way the body x axis points (default ``"first"``, toward point
        0, as ``geogait fit --forward first``: a head-first worm crawling
        forward has positive forward speed); see
        :func:`recording_from_midline`.
    max_gap, min_samples, differentiation
        As for :func:`split_into_bouts`.
    origin, heading, shape, modes, n_modes, length_scale
        As for :func:`recording_from_midline`.

    Returns
    -------
    Trajectory
        The one bout of the record.

    Raises
    ------
    InputError
        Long gaps split the record into several bouts, or any error of
        :func:`recording_from_midline`.

    Examples
    --------
    >>> import numpy as np
    >>> s = np.linspace(0.0, 1.0, 6)                      # six points, head first at s = 0
    >>> frames = [np.column_stack([0.01 * k - s, 0.05 * np.sin(2 * np.pi * (s - 0.05 * k))])
    ...           for k in range(40)]                        # crawling toward +x, head first
    >>> traj = trajectory_from_midline(np.array(frames), fps=10.0)
    >>> bool(np.median(traj.body_velocity[:, 0]) > 0)      # forward speed is positive
    True
    """
    recording = recording_from_midline(points, t=t, fps=fps, toward=toward, max_gap=max_gap, min_samples=min_samples,
                                       differentiation=differentiation, origin=origin, heading=heading, shape=shape,
                                       modes=modes, n_modes=n_modes, length_scale=length_scale)
    if len(recording.bouts) > 1:
        raise InputError(
            f"trajectory_from_midline: long gaps split the record into {len(recording.bouts)} bouts "
            f"({recording.describe()}); use geogait.data.recording.recording_from_midline for all of them")
    return recording.bouts[0]
