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
from typing import Any, Sequence

import numpy as np
from scipy.interpolate import CubicSpline

from geogait.errors import InputError
from geogait.phase.phaser import MIN_SAMPLES as PHASER_MIN_SAMPLES
from geogait.data.trajectory import Trajectory

__all__ = ["Recording", "split_into_bouts", "recording_from_midline", "recording_from_csv", "DEFAULT_MAX_GAP",
           "MIN_BOUT_SAMPLES", "as_bouts"]

#: Longest run of missing frames that is filled in (frames). The worm tracker's stage moves lose ~5 frames
#: at 30 fps (the WT2 README in shared/data), a sixth of the worm's 2 s undulation; 10 frames bridge them
#: with a margin while a spline through an undulation of >= 60 frames stays accurate.
DEFAULT_MAX_GAP = 10
#: Shortest bout kept (samples): the fewest the phase estimator accepts in a trial (geogait.phase.phaser.MIN_SAMPLES).
MIN_BOUT_SAMPLES = PHASER_MIN_SAMPLES
#: Samples at each end of a bout whose derivatives use one-sided formulas reaching this far in (the
#: cubic of the second derivative's ends, geogait.data.trajectory "central"): flagged together when one is.
END_STENCIL = 4


def _stencil_reach(differentiation) -> int:
    """Measured samples on each side of a filled run whose derivatives use a filled value: the
    differentiator's half-width (central differences 1, a Savitzky-Golay window w: (w - 1) / 2)."""
    from geogait.data.trajectory import get_differentiation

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
    """

    bouts: tuple
    report: dict
    shape_names: tuple = ()
    info: dict = dataclasses.field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        return int(sum(b.n_samples for b in self.bouts))

    @property
    def duration(self) -> float:
        """Summed duration of the bouts (s)."""
        return float(sum(b.duration for b in self.bouts))

    def describe(self) -> str:
        r = self.report
        return (f"{r['frames']} frames, {r['missing']} missing; {r['filled']} filled in across gaps of at most "
                f"{r['max_gap']} frames; {len(self.bouts)} bout(s) of {', '.join(map(str, r['bout_samples']))} "
                f"samples" + (f"; {r['dropped_bouts']} short bout(s) dropped ({r['dropped_samples']} samples)"
                              if r["dropped_bouts"] else "")
                + ("; the cost column is empty: left out" if r.get("empty_cost") else ""))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` of the runs of True in a 1-D bool array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def _check_count(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise InputError(f"split_into_bouts: {name} must be an integer >= {low}, got {value!r}")
    return int(value)


def split_into_bouts(t, r, g, cost_rate=None, *, max_gap: int = DEFAULT_MAX_GAP, min_samples: int = MIN_BOUT_SAMPLES,
                     differentiation="central", commanded=None, actuated=None,
                     interpolated=None) -> tuple[list[Trajectory], dict]:
    """Bouts of an SE(2) record whose missing frames are NaN rows; see the module docstring.

    ``t`` (T,) strictly increasing times (every frame's, measured or not);
    ``r`` (T, n), ``g`` (T, 3), ``cost_rate`` (T,) and ``commanded``
    (T, n_u) with NaN in the missing frames (a frame with any NaN counts as
    missing); ``actuated`` as for :class:`~geogait.data.trajectory.Trajectory`;
    ``interpolated`` (T,) flags samples filled in before (a file written
    from bouts), kept beside the new flags. Returns ``(bouts, report)``. Raises :class:`~geogait.errors.InputError` when no bout of
    ``min_samples`` measured frames is left.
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
    # a bout: measured frames joined by gaps of at most max_gap
    long_gaps = [(a, b) for a, b in _runs(missing) if b - a > max_gap or a == 0 or b == t.size]
    bounds, start = [], 0
    for a, b in long_gaps:
        if a > start:
            bounds.append((start, a))
        start = b
    if start < t.size:
        bounds.append((start, t.size))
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
            for end in (slice(0, END_STENCIL), slice(b - a - END_STENCIL, b - a)):  # one-sided end formulas
                if flag[end].any():
                    flag[end] = True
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
    """A Trajectory, a :class:`Recording` or a sequence of trajectories of one gait, as a list of bouts."""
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
                       shape=None, cost=None, delimiter: str = ",", commanded_prefix="cmd_") -> Recording:
    """A :class:`Recording` from a trajectory CSV (the format of :meth:`Trajectory.from_csv`, SE(2)) whose
    missing samples are blank or ``nan`` cells; every frame needs its time."""
    import os

    from geogait.data.trajectory import _csv_columns

    where = f"recording_from_csv({os.fspath(path)!r})"
    cols = _csv_columns(path, where, time=time, x=x, y=y, theta=theta, shape=shape, cost=cost, delimiter=delimiter,
                        group="SE2", pose=None, commanded_prefix=commanded_prefix, missing=True)
    try:
        bouts, report = split_into_bouts(cols["t"], cols["r"], cols["g"], cols["cost_rate"], max_gap=max_gap,
                                         min_samples=min_samples, differentiation=differentiation,
                                         commanded=cols["commanded"], actuated=cols["actuated"],
                                         interpolated=cols["interpolated"])
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    return Recording(bouts=tuple(bouts), report=report, shape_names=cols["shape_names"])


def recording_from_midline(points, *, t=None, fps: float | None = None, max_gap: int = DEFAULT_MAX_GAP,
                           min_samples: int = MIN_BOUT_SAMPLES, differentiation="central", **pose_options) -> Recording:
    """A :class:`Recording` from midline or keypoint frames (T, K, 2), NaN where the tracker lost the body.

    The pose and shape come from :func:`geogait.data.midline.points_to_pose_shape`
    (``pose_options`` go there); frames without a skeleton are gaps
    (:func:`split_into_bouts`). Give the frame times ``t`` (s) or the frame
    rate ``fps``.
    """
    from geogait.data.midline import points_to_pose_shape

    pts = np.asarray(points, dtype=float)
    if pts.ndim != 3:
        raise InputError(f"recording_from_midline: points must be (T, K, 2), got shape {pts.shape}")
    if t is None:
        if fps is None or not (np.isfinite(fps) and fps > 0):
            raise InputError(f"recording_from_midline: give the frame times t or a positive frame rate fps, got "
                             f"fps={fps!r}")
        t = np.arange(pts.shape[0]) / float(fps)
    poses = points_to_pose_shape(pts, **pose_options)
    bouts, report = split_into_bouts(t, poses.r, poses.g, max_gap=max_gap, min_samples=min_samples,
                                     differentiation=differentiation)
    info = {"shape_kind": poses.shape_kind, "length_scale": poses.length_scale, "modes": poses.modes,
            "explained_variance": poses.explained_variance,
            "body_length_median": float(np.nanmedian(poses.body_length)) if poses.valid.any() else float("nan")}
    return Recording(bouts=tuple(bouts), report=report, shape_names=tuple(poses.shape_names), info=info)
