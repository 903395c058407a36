"""Checks of sampled arrays shared by the trajectory, its differentiators and its file readers.

:class:`TrajectoryError` (bad trajectory data), :data:`MIN_SAMPLES`, the
parser of joint roles :func:`joint_mask`, the uniform-step check
:func:`check_uniform_step`, and the private checks of time stamps, finite
values and pose arrays that :class:`~geogait.data.trajectory.Trajectory`,
:func:`~geogait.data.differentiate.differentiate` and the CSV / npz readers
run once on their input. Nothing here imports another module of
:mod:`geogait.data`, so every module of the stage can use it.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from geogait.errors import GeogaitError
from geogait.lie.groups import SE2, GroupError, LieGroup, Translations, get_group

__all__ = ["MIN_SAMPLES", "MIN_PHASE_SAMPLES", "TrajectoryError", "joint_mask", "check_uniform_step"]

#: Fewest samples a :class:`Trajectory` accepts. The second-order one-sided
#: end formulas need three samples; five guarantees that the interior
#: (central) estimates are not outnumbered by end estimates and rejects
#: trials that are obviously truncated. Strategies may need more (the
#: Savitzky-Golay filter needs at least ``window`` samples).
MIN_SAMPLES = 5
#: Fewest samples of one trial that the phase estimator phases: its Hilbert protophase and Fourier
#: corrections need a few cycles of at least 6 samples (geogait.phase.phaser.MIN_SAMPLES_PER_CYCLE).
#: It lives here, in the data stage, because recordings drop bouts shorter than it
#: (:data:`geogait.data.recording.MIN_BOUT_SAMPLES`) and the data stage may not import the phase
#: stage; :data:`geogait.phase.phaser.MIN_SAMPLES` has the same value (a test checks it).
MIN_PHASE_SAMPLES = 16

class TrajectoryError(GeogaitError, ValueError):
    """Invalid trajectory data (or a differentiation method unfit for it).

    Subclasses :class:`~geogait.errors.GeogaitError` and :class:`ValueError`,
    so ``except ValueError`` also catches it.
    Messages name the array or file, the offending sample, column, line or
    value, and how to fix it.
    """


# --------------------------------------------------------------------------
# validation helpers (shared by Trajectory, differentiate and from_csv)
# --------------------------------------------------------------------------

def _float_array(name: str, value: Any, where: str) -> np.ndarray:
    """Copy ``value`` into a new float array, or raise a TrajectoryError."""
    if np.iscomplexobj(value):
        raise TrajectoryError(
            f"{where}: {name} is complex; pass real values (e.g. {name}.real)"
        )
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TrajectoryError(
            f"{where}: {name} cannot be converted to an array of floats ({exc}); "
            f"pass a numeric array"
        ) from None


def _describe_nonfinite(v: float) -> str:
    return "a NaN" if np.isnan(v) else f"an infinite value ({float(v)!r})"


def _check_finite(name: str, arr: np.ndarray, where: str,
                  columns: Sequence[str] | None = None) -> None:
    """Raise naming the first (in sample order) NaN or inf of ``arr``."""
    bad = ~np.isfinite(arr)
    if not bad.any():
        return
    idx = tuple(int(i) for i in np.argwhere(bad)[0])
    msg = f"{where}: {name} has {_describe_nonfinite(arr[idx])} at sample {idx[0]}"
    if len(idx) == 2:
        col = f"column {idx[1]}"
        if columns is not None:
            col += f" ({columns[idx[1]]})"
        msg += f", {col}"
    elif len(idx) > 2:
        msg += f", component {idx[1:]}"
    raise TrajectoryError(
        msg + "; remove or interpolate missing samples before building a Trajectory"
    )


def _check_time(t: np.ndarray, where: str) -> None:
    """``t`` must be 1-D, finite and strictly increasing."""
    if t.ndim != 1:
        raise TrajectoryError(
            f"{where}: t must be 1-D with one time stamp per sample, got shape {t.shape}"
        )
    _check_finite("t", t, where)
    bad = np.flatnonzero(~(np.diff(t) > 0))
    if bad.size:
        k = int(bad[0]) + 1
        raise TrajectoryError(
            f"{where}: time is not strictly increasing at sample {k} "
            f"(t[{k - 1}] = {float(t[k - 1])!r}, t[{k}] = {float(t[k])!r}); sort the samples by "
            f"time and drop duplicated time stamps"
        )


def _check_min_samples(n: int, needed: int, where: str, why: str,
                       fix: str = "use a longer recording") -> None:
    if n < needed:
        raise TrajectoryError(
            f"{where}: too few samples: got {n}, need at least {needed} ({why}); {fix}"
        )



def joint_mask(value: Any, n: int | None, *, what: str = "actuated", where: str = "joint_mask",
               item: str = "joint") -> np.ndarray:
    """``value`` as a new (n,) bool mask: None (all True), a bool mask, or indices of the True entries.

    The one parser of joint roles (which joints are actuated) and parameter
    masks in geogait. Indices are integers in ``[-n, n)`` (negative ones count
    from the end), each at most once; an empty sequence selects nothing.
    ``n=None`` means the mask itself fixes the number of entries: only a 1-D
    bool mask is accepted then (indices cannot say how many entries there
    are). Callers that need at least one True check that themselves.
    ``what``, ``where`` and ``item`` name the argument, the caller and one
    entry in the :class:`TrajectoryError` messages.

    Parameters
    ----------
    value : None, array_like of bool, or sequence of int
        The mask, or the indices of its True entries.
    n : int or None
        The number of entries (joints); None: the bool mask's own length.
    what, where, item : str
        The argument's name, the caller and the name of one entry, for messages.

    Returns
    -------
    ndarray of bool, shape (n,)
        A new mask.

    Raises
    ------
    TrajectoryError
        A mask of the wrong shape, indices out of range or repeated, or
        indices without ``n``.
    """
    if value is None:
        if n is None:
            raise TrajectoryError(f"{where}: {what} must be a bool mask with one flag per {item}, got None")
        return np.ones(n, dtype=bool)
    a = np.asarray(value)
    if a.dtype == bool:
        if a.ndim != 1 or (n is not None and a.shape != (n,)):
            shown = "(n,)" if n is None else f"(n,) = ({n},)"
            raise TrajectoryError(
                f"{where}: {what} must have shape {shown}, one flag per {item}, got a bool array "
                f"of shape {a.shape}"
            )
        return a.copy()
    if n is None:
        raise TrajectoryError(
            f"{where}: {what} must be a 1-D bool mask with one flag per {item}, got {value!r}; "
            f"pass e.g. np.array([True, False, ...])"
        )
    if a.ndim != 1 or (a.size and not np.issubdtype(a.dtype, np.integer)):
        raise TrajectoryError(
            f"{where}: {what} must be a boolean mask of shape ({n},), one flag per {item}, or "
            f"integer indices of the selected {item}s, got {value!r}; pass e.g. "
            f"np.array([True, False, ...]) with {n} entries"
        )
    idx = a.astype(int)
    if np.any((idx < -n) | (idx >= n)) or np.unique(idx % n if n else idx).size != idx.size:
        hint = ("; for 0/1 flags pass a bool array (np.array(..., dtype=bool))"
                if idx.size == n and np.isin(idx, (0, 1)).all() else "")
        raise TrajectoryError(
            f"{where}: {what} indices {idx.tolist()} must be distinct {item}s of the {n}, "
            f"in [0, {n}) (or [-{n}, 0) counting from the end){hint}"
        )
    mask = np.zeros(n, dtype=bool)
    mask[idx] = True
    return mask


def check_uniform_step(t: np.ndarray, rtol: float, where: str, *,
                       fix: str = "resample onto a uniform grid (numpy.interp)",
                       rtol_name: str = "rtol") -> float:
    """Mean step of the increasing times ``t`` (T >= 2) when every step is within ``rtol`` of it.

    Otherwise raises :class:`TrajectoryError` naming the first step that
    deviates by more than ``rtol`` times the mean step. ``where`` (what needs
    the uniform grid) starts the message and ``fix`` ends it.

    Parameters
    ----------
    t : ndarray, shape (T,)
        Increasing times (s), T >= 2.
    rtol : float
        Largest accepted relative deviation of a step from the mean step.
    where : str
        What needs the uniform grid (the start of the message).
    fix : str
        What to do (the end of the message).
    rtol_name : str
        The name of ``rtol`` in the caller's options, for the message.

    Returns
    -------
    float
        The mean step (s).

    Raises
    ------
    TrajectoryError
        A step deviates by more than ``rtol`` times the mean step.
    """
    dt = (t[-1] - t[0]) / (t.shape[0] - 1)
    off = np.abs(np.diff(t) - dt)
    bad = np.flatnonzero(off > rtol * dt)
    if bad.size:
        k = int(bad[0])
        raise TrajectoryError(
            f"{where} requires uniform sampling, but the step from sample {k} to {k + 1} is "
            f"{float(t[k + 1] - t[k])!r} while the mean step is {float(dt)!r} (relative deviation "
            f"{float(off[k] / dt):.3g} > {rtol_name}={rtol:g}); {fix}"
        )
    return float(dt)

# --------------------------------------------------------------------------

def _resolve_group(group: Any, where: str) -> LieGroup:
    try:
        return get_group(group)
    except GroupError as exc:
        raise TrajectoryError(f"{where}: group: {exc}") from None


def _pose_array(g: Any, group: LieGroup, where: str) -> np.ndarray:
    """``g`` as float poses of shape (T, *group.pose_shape) (values not checked).

    R^1 poses may also be given as (n,). SE(2) keeps its historical
    messages (``one (x, y, theta) pose per sample``).
    """
    g = _float_array("g", g, where)
    if group.pose_shape == (1,) and g.ndim == 1:
        g = g[:, None]
    if g.shape[1:] != group.pose_shape or g.ndim != 1 + group.pose_ndim:
        if group == SE2:
            desc = "one (x, y, theta) pose per sample"
        elif group.pose_names is not None:
            desc = f"one ({', '.join(group.pose_names)}) pose per sample"
        else:
            desc = f"one {' x '.join(map(str, group.pose_shape))} {group.name} pose per sample"
        shown = ", ".join(["T", *map(str, group.pose_shape)])
        extra = " (or (T,))" if group.pose_shape == (1,) else ""
        raise TrajectoryError(
            f"{where}: g must have shape ({shown}){extra}, {desc} of group {group.name}, "
            f"got shape {g.shape}"
            + ("" if group != SE2 or g.ndim != 1 else
               "; for poses on the line pass group='R1'")
        )
    return g


def _check_pose_values(g: np.ndarray, group: LieGroup, where: str) -> None:
    """Poses finite (naming sample and column) and valid for ``group`` (SE(3): rigid)."""
    _check_finite("g", g, where, group.pose_names)
    if group != SE2 and not isinstance(group, Translations):
        try:
            group.check_poses(g, f"{where}: g")
        except GroupError as exc:
            raise TrajectoryError(str(exc)) from None


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a
