"""A simulated robot as a trial source: a plant driven along a noisy copy (eq. 2.18) of the gait.

:class:`SimulatedTrialSource` drives a plant (:mod:`geogait.systems.plants`;
a Stokesian system is wrapped in a :class:`~geogait.systems.KinematicPlant`)
with the noisy driver of eq. 2.18 (:class:`geogait.systems.driver.NoisyGaitDriver`,
configured by a :class:`~geogait.systems.driver.DriverOptions`).
"""

from __future__ import annotations

import dataclasses

from geogait.data.trajectory import Trajectory
from geogait.errors import GeogaitError, InputTypeError
from geogait.sources.base import gait_callable, trial_rng
from geogait.systems.driver import DriverOptions, NoisyGaitDriver
from geogait.systems.driver import driver_options as _driver_options
from geogait.systems.plants import KinematicPlant, Plant

__all__ = ["SimulatedTrialSource", "SimulatedTrialError"]


class SimulatedTrialError(GeogaitError, ValueError):
    """The gait given to a :class:`SimulatedTrialSource` does not fit its plant."""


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
    driver : DriverOptions, optional, keyword-only
        The noisy driver's options (default: the thesis's, ``DriverOptions()``).
    **driver_options
        Fields of :class:`~geogait.systems.driver.DriverOptions` replacing
        those of ``driver``: ``alpha``, ``eta``, ``period``, ``samples_per_cycle``.

    Raises
    ------
    UnknownOptionError
        For a driver option that is not a field of DriverOptions.
    InputError
        For an out-of-range driver option.
    InputTypeError
        If ``system_or_plant`` is neither a StokesianSystem nor a Plant.

    The gait given to :meth:`run` has one shape variable per *actuated*
    joint (``plant.n_actuated``); the driver's noisy set-points drive those
    joints, and the returned Trajectory carries them as ``commanded`` beside
    the executed shape, with the plant's ``actuated`` mask and group.

    Attributes
    ----------
    plant : Plant
    system : StokesianSystem or None
        The system given, or the plant's ``system`` attribute if it has one.
    driver : DriverOptions
        The driver's options.
    driver_options : dict
        The driver options given as keywords (shown by ``repr``).
    last_seed : int or None
        The seed of the last trial (None if it was given an ``rng``).

    Examples
    --------
    >>> import numpy as np
    >>> from geogait.systems import PurcellSwimmer
    >>> source = SimulatedTrialSource(PurcellSwimmer(3), eta=0.0)
    >>> traj = source.run(lambda phi: 0.5 * np.column_stack([np.cos(phi), np.sin(phi)]), 2, seed=1)
    >>> traj.r.shape, source.last_seed
    ((201, 2), 1)
    """

    def __init__(self, system_or_plant, *, record_cost: bool = True, driver: DriverOptions | None = None,
                 **driver_options):
        self.driver = _driver_options("SimulatedTrialSource", driver, **driver_options)
        if isinstance(system_or_plant, Plant):
            self.plant = system_or_plant
            self.system = getattr(system_or_plant, "system", None)
            self._shown = system_or_plant
        elif hasattr(system_or_plant, "connection_and_metric") and hasattr(system_or_plant, "shape_dim"):
            self.plant = KinematicPlant(system_or_plant)
            self.system = self._shown = system_or_plant
        else:
            raise InputTypeError(f"SimulatedTrialSource: expected a StokesianSystem or a Plant, got "
                                 f"{type(system_or_plant).__name__}")
        self.driver_options = dict(driver_options) if driver is None else {
            k: v for k, v in self.driver.to_dict().items() if v != getattr(DriverOptions(), k)}
        self.record_cost = bool(record_cost)
        self.last_seed: int | None = None

    def __repr__(self):
        extra = "" if self.record_cost else ", record_cost=False"
        return f"SimulatedTrialSource({self._shown!r}, {self.driver_options}{extra})"

    @property
    def period(self) -> float:
        """The driver's nominal period of one cycle (time units of the trajectories)."""
        return float(self.driver.period)

    def run(self, gait, cycles, rng=None, *, seed=None) -> Trajectory:
        """Drive the plant along a noisy copy of ``gait`` for ``cycles`` cycles; the recorded trajectory.

        Parameters
        ----------
        gait : callable or Proposal
            Phase in radians, shape ``(K,)`` -> set-points of the actuated joints, ``(K, n_actuated)``.
        cycles : float
            Nominal cycles of the driver.
        rng : numpy.random.Generator, optional
            The driver's noise (drawn in a fixed order: the same generator state gives the same trial).
        seed : int, optional, keyword-only
            Instead of ``rng``: the seed of a fresh generator. With neither, a fresh seed is drawn and
            recorded as :attr:`last_seed`.

        Returns
        -------
        Trajectory
            Time, executed shape, poses, cost rate (unless ``record_cost=False``), the set-points as
            ``commanded`` and the plant's joint roles.

        Raises
        ------
        SimulatedTrialError
            If the gait's number of shape variables is not the plant's number of actuated joints.
        InputError, InputTypeError
            For a bad gait, cycles, rng or seed.
        """
        who = "SimulatedTrialSource.run"
        gait = gait_callable(who, gait)
        rng, self.last_seed = trial_rng(who, rng, seed)
        driver = NoisyGaitDriver(gait, options=self.driver)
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


