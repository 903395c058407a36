"""Trial sources: where the optimizer's trials come from.

The optimizer needs one method, ``run(gait, cycles, rng) -> Trajectory``:
drive ``gait`` (a callable of phase in radians returning shapes) for
``cycles`` cycles and return what was recorded (time, shapes, poses, a
cost-rate channel and, where the source knows them, the commanded set-points
and which joints are actuated). :class:`SimulatedTrialSource` drives a
plant (:mod:`geogait.systems.plants`; a Stokesian system is wrapped in a
:class:`~geogait.systems.KinematicPlant`) with the noisy driver of eq. 2.18;
:class:`RecordedTrialSource` replays trials recorded elsewhere (CSV or
``.npz`` files), so a model can be fitted and a next gait proposed offline.
A robot is driven by :class:`geogait.sources.hardware.source.HardwareTrialSource`.
"""

from __future__ import annotations

import dataclasses

import glob
import os
import re
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from geogait.errors import GeogaitError
from geogait.sources.hardware.source import ABORTED_SUFFIX  # partial trials are skipped when reading a directory
from geogait.data.trajectory import Trajectory

__all__ = ["TrialSource", "SimulatedTrialSource", "SimulatedTrialError", "RecordedTrialSource",
           "RecordedTrialsExhausted"]


@runtime_checkable
class TrialSource(Protocol):
    """Anything that can run a gait for some cycles and return the record."""

    def run(self, gait, cycles: float, rng: np.random.Generator) -> Trajectory: ...


_DRIVER_OPTIONS = ("alpha", "eta", "period", "samples_per_cycle")


class SimulatedTrialSource:
    """A simulated robot: a plant driven along a noisy copy (eq. 2.18) of the commanded gait.

    Parameters
    ----------
    system_or_plant : StokesianSystem or Plant
        A :class:`~geogait.systems.StokesianSystem` is wrapped in
        :class:`~geogait.systems.KinematicPlant` (every joint actuated,
        exactly today's simulated robot, bit for bit); any
        :class:`~geogait.systems.Plant` is used as it is.
    record_cost : bool, keyword-only
        Record the plant's cost rate (default True). An objective of motion
        alone (coverage) does not need it, and without it no metric model is
        fitted (half of a trial's modelling time).
    **driver_options
        For :class:`geogait.systems.NoisyGaitDriver`: ``alpha``, ``eta``,
        ``period``, ``samples_per_cycle``.

    The gait given to :meth:`run` has one shape variable per *actuated*
    joint (``plant.n_actuated``); the driver's noisy set-points drive those
    joints, and the returned Trajectory carries them as ``commanded`` beside
    the executed shape, with the plant's ``actuated`` mask and group.

    Attributes
    ----------
    plant : Plant
    system : StokesianSystem or None
        The system given, or the plant's ``system`` attribute if it has one.
    """

    def __init__(self, system_or_plant, *, record_cost: bool = True, **driver_options):
        from geogait.systems import KinematicPlant, Plant

        unknown = sorted(set(driver_options) - set(_DRIVER_OPTIONS))
        if unknown:
            raise TypeError(f"SimulatedTrialSource: unknown driver option(s) {unknown}; the driver "
                            f"takes {list(_DRIVER_OPTIONS)}")
        if isinstance(system_or_plant, Plant):
            self.plant = system_or_plant
            self.system = getattr(system_or_plant, "system", None)
            self._shown = system_or_plant
        elif hasattr(system_or_plant, "connection_and_metric") and hasattr(system_or_plant, "shape_dim"):
            self.plant = KinematicPlant(system_or_plant)
            self.system = self._shown = system_or_plant
        else:
            raise TypeError(f"SimulatedTrialSource: expected a StokesianSystem or a Plant, got "
                            f"{type(system_or_plant).__name__}")
        self.driver_options = dict(driver_options)
        self.record_cost = bool(record_cost)

    def __repr__(self):
        extra = "" if self.record_cost else ", record_cost=False"
        return f"SimulatedTrialSource({self._shown!r}, {self.driver_options}{extra})"

    @property
    def period(self) -> float:
        """The driver's nominal period of one cycle (time units of the trajectories)."""
        from geogait.systems.driver import DEFAULT_PERIOD

        return float(self.driver_options.get("period", DEFAULT_PERIOD))

    def run(self, gait, cycles, rng) -> Trajectory:
        """Drive the plant along a noisy copy of ``gait`` for ``cycles`` cycles; the recorded trajectory."""
        from geogait.systems import NoisyGaitDriver

        driver = NoisyGaitDriver(gait, **self.driver_options)
        if driver.shape_dim != self.plant.n_actuated:
            raise SimulatedTrialError(
                f"SimulatedTrialSource: the gait has {driver.shape_dim} shape variables, "
                f"{self._shown!r} has {self.plant.n_actuated} actuated joints "
                f"(of {self.plant.shape_dim}); give the gait of the actuated joints only")
        rec = driver.sample(cycles, rng)
        trajectory = self.plant.run(rec.t, rec.r).trajectory()
        if not self.record_cost and trajectory.cost_rate is not None:
            trajectory = dataclasses.replace(trajectory, cost_rate=None)
        return trajectory


class SimulatedTrialError(GeogaitError, ValueError):
    """The gait given to a :class:`SimulatedTrialSource` does not fit its plant."""


class RecordedTrialsExhausted(GeogaitError, RuntimeError):
    """A :class:`RecordedTrialSource` was asked for more trials than it has files."""


_CSV_OPTIONS = ("time", "x", "y", "theta", "shape", "cost", "delimiter")


def _natural_key(path: Path):
    """Sort ``trial_2`` before ``trial_10``."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", str(path))]


class RecordedTrialSource:
    """Trials read from files, one file per trial, returned in order by :meth:`run`.

    A recorded trial cannot be commanded: :meth:`run` ignores the gait it is
    given (except to check that the file has as many shape variables) and
    returns the next file's trajectory. With one file and
    ``GaitOptimizer(source, ...).step(p, rng)`` this fits the models to a
    trial recorded elsewhere (another machine, a motion-capture session, a
    robot controller's log) and proposes the next gait, offline; ``p`` must be
    the parameters of the gait that was recorded.

    Parameters
    ----------
    files : path, glob pattern or sequence of paths
        A directory (its ``*.csv`` and ``*.npz`` files in natural order,
        ``trial_2`` before ``trial_10``, leaving out partial trials named
        ``*.aborted.npz`` by :class:`geogait.sources.hardware.source.HardwareTrialSource`),
        a glob pattern such as ``"runs/trial_*.csv"`` (natural order), a
        single file, or a sequence of files (in the order given).
    differentiation : str or Differentiation, optional
        How the trajectories' derivatives are computed; default: CSV files
        use ``"central"``, ``.npz`` files the method stored in them.
    **csv_options
        Column mapping for CSV files, passed to
        :meth:`geogait.data.trajectory.Trajectory.from_csv`: ``time``, ``x``,
        ``y``, ``theta``, ``shape``, ``cost``, ``delimiter``. (A column named
        ``cost``, as ``to_csv`` writes it, is the cost rate; name another with
        ``cost=<name>``, or pass ``cost=False`` to read every column as a joint.)

    Attributes
    ----------
    paths : list of Path
        The files, in the order they are returned.
    index : int
        Number of trials returned so far (the next file is ``paths[index]``).
    last_path : Path or None
        The file returned by the last :meth:`run`.
    """

    def __init__(self, files, *, differentiation=None, **csv_options):
        who = "RecordedTrialSource"
        unknown = sorted(set(csv_options) - set(_CSV_OPTIONS))
        if unknown:
            raise TypeError(f"{who}: unknown option(s) {unknown}; CSV column options are "
                            f"{list(_CSV_OPTIONS)}")
        self.csv_options, self.differentiation = dict(csv_options), differentiation
        self.paths = self._resolve(files, who)
        self.index, self.last_path = 0, None

    @staticmethod
    def _resolve(files, who) -> list[Path]:
        if isinstance(files, (str, os.PathLike)):
            p = Path(files)
            if p.is_dir():
                paths = [q for q in p.iterdir() if q.is_file() and q.suffix.lower() in (".csv", ".npz")
                         and not q.name.endswith(ABORTED_SUFFIX)]
                if not paths:
                    raise ValueError(f"{who}: directory {str(p)!r} holds no .csv or .npz files")
                return sorted(paths, key=_natural_key)
            if p.is_file():
                paths = [p]
            elif glob.has_magic(str(files)):
                paths = sorted((Path(q) for q in glob.glob(str(files))), key=_natural_key)
                if not paths:
                    raise ValueError(f"{who}: the pattern {str(files)!r} matches no files")
            else:
                raise FileNotFoundError(f"{who}: {str(p)!r} is not a file, directory or glob pattern")
        else:
            try:
                paths = [Path(q) for q in files]
            except TypeError:
                raise TypeError(f"{who}: files must be a path, a glob pattern or a sequence of paths, "
                                f"got {type(files).__name__}") from None
            if not paths:
                raise ValueError(f"{who}: files is empty; give at least one trial file")
        for q in paths:
            if not q.is_file():
                raise FileNotFoundError(f"{who}: trial file {str(q)!r} does not exist")
            if q.suffix.lower() not in (".csv", ".npz"):
                raise ValueError(f"{who}: {str(q)!r} is neither .csv nor .npz; trial files are read "
                                 f"with Trajectory.from_csv or Trajectory.load_npz")
        return paths

    def __len__(self) -> int:
        return len(self.paths)

    def __repr__(self):
        return f"RecordedTrialSource({len(self.paths)} files, {self.index} used)"

    @property
    def remaining(self) -> int:
        """Trials left."""
        return len(self.paths) - self.index

    def reset(self) -> None:
        """Start again from the first file."""
        self.index, self.last_path = 0, None

    def load(self, path) -> Trajectory:
        """Read one trial file (CSV with the column options, or npz)."""
        path = Path(path)
        if path.suffix.lower() == ".npz":
            return Trajectory.load_npz(path, differentiation=self.differentiation)
        options = dict(self.csv_options)
        if self.differentiation is not None:
            options["differentiation"] = self.differentiation
        return Trajectory.from_csv(path, **options)

    def run(self, gait=None, cycles=None, rng=None) -> Trajectory:
        """The next recorded trial; ``cycles`` and ``rng`` are ignored.

        Raises :class:`RecordedTrialsExhausted` when every file has been
        returned, and ValueError when the file's number of actuated joints
        (all its shape variables, unless it records joint roles) differs from
        the gait's (``gait`` may be None to skip that check). The trajectory
        is returned as the file holds it, with its set-points and joint roles.
        """
        who = "RecordedTrialSource.run"
        if self.index >= len(self.paths):
            raise RecordedTrialsExhausted(
                f"{who}: all {len(self.paths)} recorded trials have been used (the last was "
                f"{str(self.paths[-1])!r}); record more trials, pass more files, or call reset()")
        path = self.paths[self.index]
        trajectory = self.load(path)
        if gait is not None:
            if not callable(gait):
                raise TypeError(f"{who}: gait must be a callable of phase or None, got {type(gait).__name__}")
            probe = np.asarray(gait(np.zeros(2)), dtype=float)
            n = probe.shape[-1] if probe.ndim == 2 else 1
            # a gait commands the actuated joints; a file without joint roles has every joint actuated
            n_actuated = trajectory.n_actuated
            if n_actuated != n:
                hint = ""
                if path.suffix.lower() == ".csv" and "cost" not in self.csv_options:
                    hint = "; if one column is a cost rate, pass cost=<its name>, or name the shape columns with shape=[...]"
                what = (f"{trajectory.shape_dim} shape variables" if n_actuated == trajectory.shape_dim else
                        f"{n_actuated} actuated joints (of {trajectory.shape_dim} shape variables)")
                raise ValueError(f"{who}: {str(path)!r} has {what} but the gait has {n}{hint}")
        self.index += 1
        self.last_path = path
        return trajectory
