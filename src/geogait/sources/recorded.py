"""Trials recorded elsewhere as a trial source: files (CSV, ``.npz``) or trajectories in memory.

:class:`RecordedTrialSource` replays trials one after another, so that a
model can be fitted and a next gait proposed offline
(:func:`geogait.optimize.propose.propose` uses it), from files or from
:class:`~geogait.data.trajectory.Trajectory` objects a user's own loop holds.
"""

from __future__ import annotations

import glob
import os
import re
from pathlib import Path

import numpy as np

from geogait.data.trajectory import Trajectory
from geogait.errors import GeogaitError, InputError, InputTypeError, refuse_unknown
from geogait.sources.base import gait_callable, trial_rng
from geogait.sources.hardware.report import ABORTED_SUFFIX  # partial trials are skipped when reading a directory

__all__ = ["RecordedTrialSource", "RecordedTrialsExhausted", "TrialFileNotFoundError", "CSV_OPTION_NAMES"]


class RecordedTrialsExhausted(GeogaitError, RuntimeError):
    """A :class:`RecordedTrialSource` was asked for more trials than it has."""


class TrialFileNotFoundError(GeogaitError, FileNotFoundError):
    """A trial file, directory or pattern given to :class:`RecordedTrialSource` does not exist."""


#: The column options of CSV trial files (keywords of :meth:`geogait.data.trajectory.Trajectory.from_csv`).
CSV_OPTION_NAMES = ("time", "x", "y", "theta", "shape", "cost", "delimiter")


def _natural_key(path: Path):
    """Sort ``trial_2`` before ``trial_10``."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", str(path))]


def _check_file(who: str, q: Path) -> None:
    if not q.is_file():
        raise TrialFileNotFoundError(f"{who}: trial file {str(q)!r} does not exist")
    if q.suffix.lower() not in (".csv", ".npz"):
        raise InputError(f"{who}: {str(q)!r} is neither .csv nor .npz; trial files are read "
                         f"with Trajectory.from_csv or Trajectory.load_npz")


def _resolve_path(who: str, files) -> list[Path]:
    """The files of a directory, a glob pattern or one file, in natural order."""
    p = Path(files)
    if p.is_dir():
        paths = [q for q in p.iterdir() if q.is_file() and q.suffix.lower() in (".csv", ".npz")
                 and not q.name.endswith(ABORTED_SUFFIX)]
        if not paths:
            raise InputError(f"{who}: directory {str(p)!r} holds no .csv or .npz files")
        return sorted(paths, key=_natural_key)
    if p.is_file():
        return [p]
    if glob.has_magic(str(files)):
        paths = sorted((Path(q) for q in glob.glob(str(files))), key=_natural_key)
        if not paths:
            raise InputError(f"{who}: the pattern {str(files)!r} matches no files")
        return paths
    raise TrialFileNotFoundError(f"{who}: {str(p)!r} is not a file, directory or glob pattern")


def _resolve(who: str, files) -> list:
    """The trials: Paths (checked to exist) and Trajectories, in order."""
    if isinstance(files, Trajectory):
        return [files]
    if isinstance(files, (str, os.PathLike)):
        items = _resolve_path(who, files)
    else:
        try:
            given = list(files)
        except TypeError:
            raise InputTypeError(f"{who}: files must be a path, a glob pattern, a Trajectory or a sequence of "
                                 f"paths and Trajectories, got {type(files).__name__}") from None
        if not given:
            raise InputError(f"{who}: files is empty; give at least one trial (a file or a Trajectory)")
        items = []
        for q in given:
            if isinstance(q, Trajectory):
                items.append(q)
            elif isinstance(q, (str, os.PathLike)):
                items.append(Path(q))
            else:
                raise InputTypeError(f"{who}: each trial must be a path or a Trajectory, got "
                                     f"{type(q).__name__}")
    for q in items:
        if isinstance(q, Path):
            _check_file(who, q)
    return items


class RecordedTrialSource:
    """Trials read from files or given as trajectories, one per trial, returned in order by :meth:`run`.

    A recorded trial cannot be commanded: :meth:`run` ignores the gait it is
    given (except to check that the trial has as many actuated joints) and
    returns the next trial. With one trial and
    ``GaitOptimizer(source, ...).step(p, rng)`` this fits the models to a
    trial recorded elsewhere (another machine, a motion-capture session, a
    robot controller's log) and proposes the next gait, offline; ``p`` must be
    the parameters of the gait that was recorded (:func:`geogait.propose` does
    exactly this).

    Parameters
    ----------
    files : path, glob pattern, Trajectory, or sequence of paths and Trajectories
        A directory (its ``*.csv`` and ``*.npz`` files in natural order,
        ``trial_2`` before ``trial_10``, leaving out partial trials named
        ``*.aborted.npz`` by :class:`geogait.sources.hardware.source.HardwareTrialSource`),
        a glob pattern such as ``"runs/trial_*.csv"`` (natural order), a
        single file, a :class:`~geogait.data.trajectory.Trajectory` (returned
        as it is), or a sequence of files and Trajectories (in the order given).
    differentiation : str or Differentiation, optional
        How the files' derivatives are computed; default: CSV files
        use ``"central"``, ``.npz`` files the method stored in them.
        (Trajectories given in memory keep their own.)
    **csv_options
        Column mapping for CSV files, passed to
        :meth:`geogait.data.trajectory.Trajectory.from_csv`: ``time``, ``x``,
        ``y``, ``theta``, ``shape``, ``cost``, ``delimiter``. (A column named
        ``cost``, as ``to_csv`` writes it, is the cost rate; name another with
        ``cost=<name>``, or pass ``cost=False`` to read every column as a joint.)

    Raises
    ------
    UnknownOptionError
        For a CSV option not in :data:`CSV_OPTION_NAMES`.
    TrialFileNotFoundError
        For a file, directory or pattern that does not exist.
    InputError, InputTypeError
        For an empty directory, pattern or sequence, a file that is neither CSV nor npz, or an item that
        is neither a path nor a Trajectory.

    Attributes
    ----------
    trials : list of Path or Trajectory
        The trials, in the order they are returned.
    paths : list of Path or None
        Each trial's file (None for a trial given as a Trajectory).
    index : int
        Number of trials returned so far (the next is ``trials[index]``).
    last_path : Path or None
        The file returned by the last :meth:`run` (None for a Trajectory).
    last_seed : int or None
        The seed given to the last :meth:`run` (a recorded trial uses no randomness; kept for the protocol).

    Examples
    --------
    >>> import numpy as np
    >>> from geogait.data.trajectory import Trajectory
    >>> t = np.linspace(0.0, 10.0, 101)
    >>> trial = Trajectory(t, np.column_stack([np.sin(t), np.cos(t)]), np.zeros((101, 3)))
    >>> source = RecordedTrialSource([trial])
    >>> source.run() is trial, source.remaining
    (True, 0)
    """

    def __init__(self, files, *, differentiation=None, **csv_options):
        who = "RecordedTrialSource"
        refuse_unknown(who, csv_options, CSV_OPTION_NAMES)
        self.csv_options, self.differentiation = dict(csv_options), differentiation
        self.trials = _resolve(who, files)
        self.index, self.last_path, self.last_seed = 0, None, None

    @property
    def paths(self) -> list:
        """Each trial's file, or None for a trial given as a Trajectory."""
        return [q if isinstance(q, Path) else None for q in self.trials]

    def __len__(self) -> int:
        return len(self.trials)

    def __repr__(self):
        n_files = sum(isinstance(q, Path) for q in self.trials)
        n_mem = len(self.trials) - n_files
        what = f"{n_files} files" if not n_mem else (
            f"{n_mem} trajectories" if not n_files else f"{n_files} files and {n_mem} trajectories")
        return f"RecordedTrialSource({what}, {self.index} used)"

    @property
    def remaining(self) -> int:
        """Trials left."""
        return len(self.trials) - self.index

    def reset(self) -> None:
        """Start again from the first trial."""
        self.index, self.last_path = 0, None

    def load(self, path) -> Trajectory:
        """Read one trial file (CSV with the column options, or npz).

        Parameters
        ----------
        path : path
            A ``.csv`` or ``.npz`` file.

        Returns
        -------
        Trajectory
        """
        path = Path(path)
        if path.suffix.lower() == ".npz":
            return Trajectory.load_npz(path, differentiation=self.differentiation)
        options = dict(self.csv_options)
        if self.differentiation is not None:
            options["differentiation"] = self.differentiation
        return Trajectory.from_csv(path, **options)

    def run(self, gait=None, cycles=None, rng=None, *, seed=None) -> Trajectory:
        """The next recorded trial; ``cycles``, ``rng`` and ``seed`` are not used.

        Parameters
        ----------
        gait : callable, Proposal or None
            The gait that was recorded; only its number of shape variables is checked against the trial's
            actuated joints (None skips the check).
        cycles : float, optional
            Ignored (the trial is as long as it was recorded).
        rng : numpy.random.Generator, optional
            Ignored (checked to be a Generator when given).
        seed : int, optional, keyword-only
            Ignored; recorded as :attr:`last_seed`.

        Returns
        -------
        Trajectory
            The trial as the file holds it (or the Trajectory as given), with its set-points and joint roles.

        Raises
        ------
        RecordedTrialsExhausted
            When every trial has been returned.
        InputError
            When the trial's number of actuated joints (all its shape variables, unless it records joint
            roles) differs from the gait's.
        """
        who = "RecordedTrialSource.run"
        if rng is not None or seed is not None:
            _, self.last_seed = trial_rng(who, rng, seed)
        else:
            self.last_seed = None
        if self.index >= len(self.trials):
            last = self.trials[-1]
            shown = repr(str(last)) if isinstance(last, Path) else "a Trajectory"
            raise RecordedTrialsExhausted(
                f"{who}: all {len(self.trials)} recorded trials have been used (the last was "
                f"{shown}); record more trials, pass more files, or call reset()")
        item = self.trials[self.index]
        trajectory = self.load(item) if isinstance(item, Path) else item
        if gait is not None:
            self._check_joints(who, gait_callable(who, gait), trajectory, item)
        self.index += 1
        self.last_path = item if isinstance(item, Path) else None
        return trajectory

    def _check_joints(self, who: str, gait, trajectory: Trajectory, item) -> None:
        """Refuse a trial whose actuated joints are not the gait's shape variables."""
        probe = np.asarray(gait(np.zeros(2)), dtype=float)
        n = probe.shape[-1] if probe.ndim == 2 else 1
        # a gait commands the actuated joints; a file without joint roles has every joint actuated
        n_actuated = trajectory.n_actuated
        if n_actuated == n:
            return
        hint = ""
        if isinstance(item, Path) and item.suffix.lower() == ".csv" and "cost" not in self.csv_options:
            hint = "; if one column is a cost rate, pass cost=<its name>, or name the shape columns with shape=[...]"
        what = (f"{trajectory.shape_dim} shape variables" if n_actuated == trajectory.shape_dim else
                f"{n_actuated} actuated joints (of {trajectory.shape_dim} shape variables)")
        name = repr(str(item)) if isinstance(item, Path) else "the trajectory"
        raise InputError(f"{who}: {name} has {what} but the gait has {n}{hint}")
