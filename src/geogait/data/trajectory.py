"""Recorded trials: the :class:`Trajectory` container, its numerical derivatives and file I/O.

A :class:`Trajectory` is one recorded trial, as a simulator, a robot or a
motion-capture system delivers it:

* ``t`` (T,) sample times in seconds, strictly increasing (not necessarily
  uniformly spaced);
* ``r`` (T, n) shape variables (joint angles in radians, ...);
* ``g`` (T, *group.pose_shape) world-frame body poses on the trial's Lie
  group (:mod:`geogait.lie.groups`; keyword ``group``, default SE(2)): for SE(2)
  ``(T, 3)`` as ``(x, y, theta)`` (body lengths, radians; ``theta`` may be
  wrapped to ``[-pi, pi)`` or unwrapped), for R^k ``(T, k)`` (the 1-D
  swimmers of thesis §4.1 use R^1), for SE(3) ``(T, 4, 4)`` homogeneous
  matrices;
* ``cost_rate`` (T,) or ``None``: an instantaneous cost such as dissipated or
  electrical power;
* ``commanded`` (T, n_u) or ``None`` and ``actuated`` (n,) bool or ``None``:
  the commanded set-points of the actuated joints, recorded by the trial
  source next to the measured shape, and which joints are actuated (None:
  all); passive joints follow their own dynamics (thesis §4.1).

On construction it validates the data once and computes, once, the shape
velocities ``rdot`` (T, n) and the body velocities ``body_velocity``
(T, group.dim), ``xi = g^-1 g-dot`` in the body frame (SE(2):
``(v_x, v_y, omega)``, DESIGN.md §2). The shape accelerations ``rddot``
(T, n), needed by the perturbed-Stokes regressors of thesis §4.2, are
computed on first access and cached.

The derivatives come from a differentiation strategy
(:mod:`geogait.data.differentiate`: ``"central"``, the default, or
``"savgol"``); the module's docstring gives the formulas and their accuracy.

Files: :meth:`Trajectory.save_npz` / :meth:`Trajectory.load_npz` keep every
field (format version 2, :mod:`geogait.data.npzfile`; version-1 files read
as SE(2)); CSV (:mod:`geogait.data.csvfile`) keeps the SE(2) format
``t,x,y,theta,<shapes>[,cost]`` and adds ``cmd_<shape name>`` columns for
commanded set-points; R^k trials use the group's pose names; SE(3) trials
are npz only. A trial of midline points is built by
:func:`geogait.data.midline.trajectory_from_midline`.

The names that lived here before the module was split (the differentiation
strategies, :func:`differentiate`, :func:`joint_mask`, the CSV constants)
are re-exported, so ``from geogait.data.trajectory import differentiate``
keeps working.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from geogait.data.checks import (
    MIN_SAMPLES,
    TrajectoryError,
    _check_finite,
    _check_min_samples,
    _check_pose_values,
    _check_time,
    _float_array,
    _pose_array,
    _readonly,
    _resolve_group,
    check_uniform_step,
    joint_mask,
)
from geogait.data.csvfile import (
    COMMANDED_PREFIX,
    INTERPOLATED_COLUMN,
    MAX_CSV_FIELD_CHARS,
    MAX_CSV_LINE_CHARS,
    CsvColumns,
    read_trajectory_csv,
    write_trajectory_csv,
)
from geogait.data.differentiate import (
    DIFFERENTIATION_METHODS,
    CentralDifference,
    Differentiation,
    SavitzkyGolay,
    body_velocity_from_poses,
    differentiate,
    get_differentiation,
)
from geogait.data.npzfile import read_trajectory_npz, write_trajectory_npz
from geogait.lie.groups import SE2, GroupError, GroupTypeError, LieGroup

__all__ = [
    "MIN_SAMPLES",
    "COMMANDED_PREFIX",
    "INTERPOLATED_COLUMN",
    "MAX_CSV_LINE_CHARS",
    "MAX_CSV_FIELD_CHARS",
    "CsvColumns",
    "TrajectoryError",
    "Trajectory",
    "Differentiation",
    "CentralDifference",
    "SavitzkyGolay",
    "DIFFERENTIATION_METHODS",
    "get_differentiation",
    "differentiate",
    "body_velocity_from_poses",
    "joint_mask",
    "check_uniform_step",
]


def _commanded_array(commanded: Any, actuated: np.ndarray | None, n: int,
                     where: str) -> np.ndarray | None:
    """``commanded`` as float (T, n_u), one column per actuated joint (values not checked)."""
    if commanded is None:
        return None
    n_u = n if actuated is None else int(actuated.sum())
    c = _float_array("commanded", commanded, where)
    if c.ndim == 1 and n_u == 1:
        c = c[:, None]
    if c.ndim != 2 or c.shape[1] != n_u:
        joints = ("every joint is actuated (actuated=None)" if actuated is None else
                  f"actuated joints {np.flatnonzero(actuated).tolist()}")
        raise TrajectoryError(
            f"{where}: commanded must have shape (T, n_u) = (T, {n_u}), one column per "
            f"actuated joint ({joints}), got shape {c.shape}; fix commanded or the actuated "
            f"mask"
        )
    return c


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One recorded trial with validated data and its derivatives.

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times in seconds, strictly increasing (need not be uniform).
    r : array_like, shape (T, n) or (T,)
        Shape variables; a 1-D array is one shape variable and becomes (T, 1).
    g : array_like, shape (T, *group.pose_shape)
        World-frame poses. SE(2) (default): ``(T, 3)`` as ``(x, y, theta)``,
        ``theta`` may be wrapped; R^k: ``(T, k)`` (R^1 also ``(T,)``); SE(3):
        ``(T, 4, 4)`` homogeneous matrices.
    cost_rate : array_like, shape (T,), optional
        Instantaneous cost (e.g. dissipated or electrical power).
    differentiation : str or Differentiation
        How ``rdot``, ``rddot`` and ``body_velocity`` are computed:
        ``"central"`` (default), ``"savgol"`` or a strategy object such as
        ``SavitzkyGolay(window=21)``. Stored as the resolved object.
    group : LieGroup, str or dict, keyword-only
        The group the body moves on (default :data:`geogait.lie.groups.SE2`);
        anything :func:`geogait.lie.groups.get_group` accepts. Stored as the
        resolved object.
    commanded : array_like, shape (T, n_u), optional, keyword-only
        Commanded set-points of the actuated joints, in the order of their
        columns in ``r`` (``n_u`` = number of actuated joints; ``(T,)`` when
        ``n_u = 1``), recorded by the trial source next to the measured shape.
    actuated : array_like of bool, shape (n,), or indices, optional, keyword-only
        Which shape variables are actuated joints (the others are passive),
        as a bool mask or the indices of the actuated ones (:func:`joint_mask`);
        stored as a read-only bool mask. None means every joint is actuated.
    interpolated : array_like of bool, shape (T,), optional, keyword-only
        Samples that were filled in across a short gap of the recording
        (:mod:`geogait.data.recording`) rather than measured; model fits leave
        them out (:func:`geogait.models.fitting.fit_models`), the phase estimator
        uses them to bridge the gap. None means every sample was measured.

    Attributes
    ----------
    rdot : ndarray, shape (T, n)
        Shape velocities.
    rddot : ndarray, shape (T, n)
        Shape accelerations, from the strategy's
        :meth:`Differentiation.second_derivative`; computed on first access
        and cached (read-only).
    body_velocity : ndarray, shape (T, group.dim)
        ``xi = g^-1 g-dot`` in the body frame, components
        ``group.velocity_names`` (SE(2): ``(v_x, v_y, omega)``).

    All arrays are private, read-only float copies, and the object is frozen.
    At least :data:`MIN_SAMPLES` samples are required. Equality is identity
    (compare the arrays to compare data). Slicing ``traj[a:b]`` or
    ``traj.slice(a, b)`` returns a new Trajectory whose derivatives are
    recomputed from the retained samples.
    """

    t: np.ndarray
    r: np.ndarray
    g: np.ndarray
    cost_rate: np.ndarray | None = None
    differentiation: Differentiation | str = "central"
    _: dataclasses.KW_ONLY
    group: LieGroup | str | dict = SE2
    commanded: np.ndarray | None = None
    actuated: np.ndarray | None = None
    interpolated: np.ndarray | None = None
    rdot: np.ndarray = field(init=False, repr=False)
    body_velocity: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        where = "Trajectory"
        strategy = get_differentiation(self.differentiation)
        group = _resolve_group(self.group, where)

        t = _float_array("t", self.t, where)
        if t.ndim != 1:
            raise TrajectoryError(
                f"{where}: t must be 1-D with one time stamp per sample, got shape {t.shape}"
            )
        r = _float_array("r", self.r, where)
        if r.ndim == 1:
            r = r[:, None]
        if r.ndim != 2 or r.shape[1] == 0:
            raise TrajectoryError(
                f"{where}: r must have shape (T, n) with n >= 1 shape variables "
                f"(or (T,) for one), got shape {r.shape}"
            )
        g = _pose_array(self.g, group, where)
        cost = None
        if self.cost_rate is not None:
            cost = _float_array("cost_rate", self.cost_rate, where)
            if cost.ndim == 2 and cost.shape[1] == 1:
                cost = cost[:, 0]
            if cost.ndim != 1:
                raise TrajectoryError(
                    f"{where}: cost_rate must have shape (T,), got shape {cost.shape}"
                )
        actuated = (None if self.actuated is None else
                    _readonly(joint_mask(self.actuated, r.shape[1], what="actuated", where=where)))
        commanded = _commanded_array(self.commanded, actuated, r.shape[1], where)
        interpolated = None
        if self.interpolated is not None:
            interpolated = np.asarray(self.interpolated)
            if interpolated.ndim != 1 or interpolated.dtype.kind not in "biu" or (
                    interpolated.dtype.kind != "b" and not np.isin(interpolated, (0, 1)).all()):
                raise TrajectoryError(f"{where}: interpolated must be a (T,) bool mask (or 0/1), got "
                                      f"dtype {interpolated.dtype} and shape {interpolated.shape}")
            interpolated = interpolated.astype(bool)

        lengths = {"t": t.shape[0], "r": r.shape[0], "g": g.shape[0]}
        if cost is not None:
            lengths["cost_rate"] = cost.shape[0]
        if commanded is not None:
            lengths["commanded"] = commanded.shape[0]
        if interpolated is not None:
            lengths["interpolated"] = interpolated.shape[0]
        if len(set(lengths.values())) > 1:
            listed = ", ".join(f"{k} has {v}" for k, v in lengths.items())
            raise TrajectoryError(
                f"{where}: arrays have different numbers of samples ({listed}); every "
                f"array needs exactly one row per time stamp in t"
            )
        _check_min_samples(t.shape[0], max(MIN_SAMPLES, strategy.min_samples), where,
                           f"MIN_SAMPLES = {MIN_SAMPLES}"
                           + (f"; {type(strategy).__name__} needs {strategy.min_samples}"
                              if strategy.min_samples > MIN_SAMPLES else ""),
                           "use a longer recording"
                           + (" or a differentiation method that needs fewer samples"
                              if strategy.min_samples > MIN_SAMPLES else ""))
        _check_finite("t", t, where)
        _check_finite("r", r, where)
        _check_pose_values(g, group, where)
        if cost is not None:
            _check_finite("cost_rate", cost, where)
        if commanded is not None:
            _check_finite("commanded", commanded, where)
        _check_time(t, where)

        set_ = object.__setattr__
        set_(self, "differentiation", strategy)
        set_(self, "group", group)
        set_(self, "t", _readonly(t))
        set_(self, "r", _readonly(r))
        set_(self, "g", _readonly(g))
        set_(self, "cost_rate", None if cost is None else _readonly(cost))
        set_(self, "commanded", None if commanded is None else _readonly(commanded))
        set_(self, "actuated", actuated)
        set_(self, "interpolated", None if interpolated is None or not interpolated.any() else _readonly(interpolated))
        # absurd but finite values (1e306) overflow their derivative to inf without a NumPy warning: a
        # Trajectory is a container, and geogait.data.sanity.check_trajectory names such a cell
        with np.errstate(over="ignore", invalid="ignore"):
            set_(self, "rdot", _readonly(np.asarray(strategy.derivative(t, r), dtype=float)))
            set_(self, "body_velocity",
                 _readonly(np.asarray(strategy.body_velocity(t, g, group=group), dtype=float)))

    # ---- derived quantities ----------------------------------------------

    @functools.cached_property
    def rddot(self) -> np.ndarray:
        """Shape accelerations (T, n): the strategy's second derivative of ``r`` (cached)."""
        return _readonly(np.asarray(self.differentiation.second_derivative(self.t, self.r),
                                    dtype=float))

    @property
    def actuated_mask(self) -> np.ndarray:
        """Read-only bool (n,): which shape variables are actuated (all if ``actuated`` is None)."""
        if self.actuated is None:
            return _readonly(np.ones(self.shape_dim, dtype=bool))
        return self.actuated

    @property
    def passive_mask(self) -> np.ndarray:
        """Read-only bool (n,): the passive (unactuated) shape variables."""
        return _readonly(~self.actuated_mask)

    @property
    def measured_mask(self) -> np.ndarray:
        """Read-only bool (T,): the samples that were measured, not filled in across a gap."""
        if self.interpolated is None:
            return _readonly(np.ones(self.n_samples, dtype=bool))
        return _readonly(~self.interpolated)

    @property
    def n_actuated(self) -> int:
        """Number of actuated joints ``n_u`` (columns of ``commanded``)."""
        return int(self.actuated_mask.sum())

    # ---- basic properties ------------------------------------------------

    @property
    def n_samples(self) -> int:
        """Number of samples T."""
        return int(self.t.shape[0])

    @property
    def shape_dim(self) -> int:
        """Number of shape variables n."""
        return int(self.r.shape[1])

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]`` in seconds."""
        return float(self.t[-1] - self.t[0])

    def __len__(self) -> int:
        return self.n_samples

    def __repr__(self) -> str:
        return (f"Trajectory(n_samples={self.n_samples}, shape_dim={self.shape_dim}, "
                f"t=[{self.t[0]:g}, {self.t[-1]:g}], "
                f"cost_rate={'yes' if self.cost_rate is not None else 'None'}, "
                f"differentiation={self.differentiation!r}"
                + ("" if self.group == SE2 else f", group={self.group.name}")
                + ("" if self.actuated is None else f", n_actuated={self.n_actuated}")
                + ("" if self.commanded is None else ", commanded=yes")
                + ("" if self.interpolated is None else f", interpolated={int(self.interpolated.sum())}")
                + ")")

    # ---- sample ranges ---------------------------------------------------

    def __getitem__(self, key: slice) -> Trajectory:
        if not isinstance(key, slice):
            raise TypeError(
                f"Trajectory indices must be slices of samples such as traj[10:200], "
                f"got {type(key).__name__}; for a single sample use traj.t[k], "
                f"traj.r[k], traj.g[k]"
            )
        return Trajectory(
            t=self.t[key], r=self.r[key], g=self.g[key],
            cost_rate=None if self.cost_rate is None else self.cost_rate[key],
            differentiation=self.differentiation, group=self.group,
            commanded=None if self.commanded is None else self.commanded[key],
            actuated=self.actuated,
            interpolated=None if self.interpolated is None else self.interpolated[key],
        )

    def slice(self, start: int | None = None, stop: int | None = None) -> Trajectory:
        """Samples ``start`` (inclusive) to ``stop`` (exclusive) as a new Trajectory.

        Indices follow Python slicing (negative counts from the end, ``None``
        is open). Derivatives are recomputed from the retained samples.

        Parameters
        ----------
        start, stop : int, optional
            The first sample kept and the first one after.

        Returns
        -------
        Trajectory
        """
        return self[start:stop]

    # ---- npz -------------------------------------------------------------

    def save_npz(self, path: str | os.PathLike) -> None:
        """Write to ``path`` exactly (no ``.npz`` suffix is added).

        Stores ``t``, ``r``, ``g``, ``cost_rate``, ``commanded`` and
        ``actuated`` (each if set), the group (JSON of
        :meth:`~geogait.lie.groups.LieGroup.to_dict`) and the differentiation
        method's name and options (format version 2); :meth:`load_npz`
        restores the same values bit for bit. Only plain arrays and strings
        are written, so the file loads with ``allow_pickle=False``
        (:func:`geogait.data.npzfile.write_trajectory_npz`).

        Parameters
        ----------
        path : path-like
            The file, written atomically.
        """
        write_trajectory_npz(self, path)

    @classmethod
    def load_npz(cls, path: str | os.PathLike, *,
                 differentiation: str | Differentiation | None = None) -> Trajectory:
        """Read a file written by :meth:`save_npz` (never unpickles anything).

        ``differentiation`` overrides the stored method (needed for custom
        strategies, which are not in :data:`DIFFERENTIATION_METHODS`).
        Version-1 files (written before groups existed) are read as SE(2)
        trials without ``commanded`` / ``actuated``. The sizes the archive's
        members declare are checked against the read limit
        (:func:`geogait.data.fileio.max_read_bytes`, environment variable
        ``GEOGAIT_MAX_READ_MB``) before anything is decompressed
        (:func:`geogait.data.npzfile.read_trajectory_npz`).

        Parameters
        ----------
        path : path-like
            The ``.npz`` file.
        differentiation : str or Differentiation, optional
            Overrides the stored differentiation method.

        Returns
        -------
        Trajectory
            The trial as it was saved.

        Raises
        ------
        TrajectoryError
            The file is not a trial written by :meth:`save_npz`, is corrupt or
            crafted, or declares more data than the read limit (a
            decompression bomb).
        """
        where = f"Trajectory.load_npz({os.fspath(path)!r})"
        fields = read_trajectory_npz(path, differentiation=differentiation, where=where)
        try:
            return cls(**fields)
        except (TrajectoryError, GroupError, GroupTypeError) as exc:
            raise TrajectoryError(f"{where}: {exc}") from None

    # ---- CSV -------------------------------------------------------------

    @classmethod
    def from_csv(cls, path: str | os.PathLike, *, time: str = "t", x: str = "x",
                 y: str = "y", theta: str = "theta",
                 shape: str | Sequence[str] | None = None, cost: str | bool | None = None,
                 delimiter: str = ",",
                 differentiation: str | Differentiation = "central",
                 group: LieGroup | str | dict = SE2,
                 pose: Sequence[str] | None = None,
                 commanded_prefix: str | None = COMMANDED_PREFIX,
                 columns: CsvColumns | dict | None = None) -> Trajectory:
        """Read a CSV file with a header line of column names.

        ``time`` and ``cost`` name the columns of the time stamps and the
        (optional) cost rate. ``cost=None`` (default) takes a column named
        ``cost`` as the cost rate if there is one, so that a cost column never
        silently becomes a joint; ``cost=False`` reads no cost column (a
        ``cost`` column is then a shape column like any other); with
        ``cost=<another column>`` and ``shape=None``, a column named ``cost``
        is refused (pass ``shape=``). The pose columns depend on ``group``: SE(2)
        (default) reads ``x``, ``y``, ``theta``; R^k reads the group's
        :attr:`~geogait.lie.groups.LieGroup.pose_names` (R^1: ``x`` only, R^2:
        ``x``, ``y``, R^k: ``x0, ..., x{k-1}``; ``x=`` and ``y=`` rename the
        first two); ``pose`` lists the pose columns explicitly in the group's
        component order. SE(3) poses have no column form: use
        :meth:`load_npz`. ``shape`` lists the shape columns in the order
        wanted; ``None`` takes every column not named otherwise, in file
        order (so pass ``cost=`` if the file has a cost column).

        Commanded set-points: a column ``<commanded_prefix><shape column>``
        (default ``cmd_<name>``) holds the commanded set-point of that joint.
        If any are present, the joints with one are the actuated joints
        (``actuated``) and their columns form ``commanded``; without them the
        trial has neither. ``commanded_prefix=None`` turns this off (then
        ``cmd_`` columns are ordinary columns).

        A column named ``interpolated`` (0 or 1 per sample) is the gap flag
        :attr:`interpolated`, never a joint.

        Header names are matched to the names given here (``time``, ``x``,
        ..., ``cost``, ``shape`` and the ``cmd_`` prefix) after removing
        surrounding white space, quotes and byte-order marks, and ignoring
        case (``"cost"``, `` Cost `` and ``\ufeffcost`` all match ``cost``);
        the returned shape columns keep the file's spelling. Two header
        names that match the same key (``x`` and ``X``) are refused as
        ambiguous. Empty lines are skipped; line ends may be ``\n``,
        ``\r\n`` or ``\r``.

        The file is read one physical line at a time with bounded line and
        field sizes (:data:`MAX_CSV_LINE_CHARS`,
        :data:`MAX_CSV_FIELD_CHARS`): quoted fields cannot span lines, so a
        stray quote is reported as ``line N, column C: unbalanced quote``.
        A file larger than the read limit (:func:`geogait.data.fileio.max_read_bytes`,
        256 MiB unless ``GEOGAIT_MAX_READ_MB`` says otherwise) is refused
        before it is read.
        Raises :class:`TrajectoryError` for every malformed file (an
        unbalanced quote, bytes that are not UTF-8, a NUL byte, an overlong
        line or field, a missing or ambiguous column, a line with the wrong
        number of fields, a non-numeric or non-finite value), naming the
        file, the line and the column and quoting at most 80 characters of
        the line, and for every :class:`Trajectory` validation error.
        Physically absurd but finite values are accepted (a Trajectory is a
        container); :func:`geogait.data.sanity.check_trajectory` finds them.

        Parameters
        ----------
        path : path-like
            The CSV file.
        time, x, y, theta, shape, cost, delimiter, pose, commanded_prefix
            The column options (above; :class:`~geogait.data.csvfile.CsvColumns`
            documents each).
        differentiation : str or Differentiation
            How the derivatives are computed.
        group : LieGroup, str or dict
            The group of the poses (default SE(2)); decides the pose columns.
        columns : CsvColumns or dict, optional
            The column options as one object, instead of the keywords.

        Returns
        -------
        Trajectory
            The trial; the shape columns' names are not kept (read them with
            :func:`geogait.data.csvfile.read_trajectory_csv`).

        Raises
        ------
        TrajectoryError
            A malformed file or invalid column options (see above).
        UnknownOptionError
            ``columns`` as a dict with a name that is not a column option.
        """
        where = f"Trajectory.from_csv({os.fspath(path)!r})"
        cols = CsvColumns.resolve(columns, where, dict(time=time, x=x, y=y, theta=theta, shape=shape, cost=cost,
                                  delimiter=delimiter, pose=pose, commanded_prefix=commanded_prefix))
        arrays = read_trajectory_csv(path, cols, group=group, missing=False, where=where)
        arrays.pop("shape_names")
        try:
            return cls(**arrays, differentiation=differentiation)
        except TrajectoryError as exc:
            raise TrajectoryError(f"{where}: {exc}") from None

    def to_csv(self, path: str | os.PathLike, *,
               shape_names: Sequence[str] | None = None, delimiter: str = ",") -> None:
        """Write a CSV with header ``t,<pose names>,<shape names>[,cost][,cmd_<name>...]``.

        Pose columns are the group's
        :attr:`~geogait.lie.groups.LieGroup.pose_names` (SE(2): ``x,y,theta``,
        exactly today's format; R^1: ``x``); SE(3) trials are refused (use
        :meth:`save_npz`). Shape columns are named ``r0, r1, ...`` unless
        ``shape_names`` is given. If ``commanded`` is set, one column
        ``cmd_<shape name>`` per actuated joint follows; the actuated mask is
        stored only through these columns (a mask without commanded
        set-points is not written to CSV; npz keeps it). Samples filled in
        across a gap get a last column ``interpolated`` (0 or 1). Values are written
        with ``repr`` (shortest exact form), so
        ``Trajectory.from_csv(path, cost="cost", group=traj.group)`` (drop
        ``cost=`` without a cost rate) reads back identical arrays. The
        differentiation method is not stored in CSV
        (:func:`geogait.data.csvfile.write_trajectory_csv`).

        Parameters
        ----------
        path : path-like
            The file, written atomically.
        shape_names : sequence of str, optional
            The shape columns' names (default ``r0, r1, ...``).
        delimiter : str
            The field delimiter.

        Raises
        ------
        TrajectoryError
            SE(3) poses (no column form), or invalid ``shape_names``.
        """
        write_trajectory_csv(self, path, shape_names=shape_names, delimiter=delimiter)
