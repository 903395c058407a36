"""Ground-truth sources: Stokesian swimmers, plants, pose reconstruction and noisy shape drivers.

A simulated trial is driver (eq. 2.18) -> plant (:mod:`.plants`: kinematic,
passive joints, inertia, servo) -> body.

These exist to *produce* trajectories (and, in comparison code, ground truth);
the estimation side of geogait never imports them.
"""

from geogait.systems.base import LinkedDragSwimmer, StokesianSystem
from geogait.systems.branches import Branch, TreeBranchRobot
from geogait.systems.driver import DriverRecord, NoisyGaitDriver, noisy_setpoints
from geogait.systems.locked import LockedJointSystem
from geogait.systems.novel import ThreeBranchSwimmer, TwoSliderSwimmer
from geogait.systems.paddle import PaddleBoat
from geogait.systems.paddle_inertial import InertialPaddleBoat
from geogait.systems.plants import (InertialPlant, KinematicPlant, PassiveJointPlant, Plant, PlantError, PlantRecord,
                     ServoPlant)
from geogait.systems.purcell import PurcellSwimmer
from geogait.systems.reference_gaits import purcell_x_extremal_gait, reciprocal_gait, serpenoid_gait
from geogait.systems.suds import SUDS_SYSTEMS, LinearPassiveSwimmer, PushmepullyouSwimmer, SudsCase
from geogait.systems.simulate import CycleMotion, Simulation, chord_steps, cycle_motion, gait_motion, poses_from_steps, simulate

__all__ = [
    "StokesianSystem", "LinkedDragSwimmer", "PurcellSwimmer", "TwoSliderSwimmer",
    "ThreeBranchSwimmer", "PaddleBoat", "InertialPaddleBoat", "NoisyGaitDriver", "DriverRecord", "noisy_setpoints", "Simulation", "simulate",
    "CycleMotion", "cycle_motion", "gait_motion", "purcell_x_extremal_gait",
    "serpenoid_gait", "reciprocal_gait", "simulate_gait", "chord_steps", "poses_from_steps",
    "Plant", "PlantRecord", "PlantError", "KinematicPlant", "PassiveJointPlant", "InertialPlant",
    "ServoPlant", "LockedJointSystem", "TreeBranchRobot", "Branch", "LinearPassiveSwimmer", "PushmepullyouSwimmer",
    "SudsCase", "SUDS_SYSTEMS",
]


def simulate_gait(system, reference, cycles, rng, **driver_options) -> Simulation:
    """Drive ``system`` along a noisy copy of ``reference`` (eq. 2.18) for ``cycles`` cycles.

    Parameters
    ----------
    system : StokesianSystem
        The simulated system.
    reference : callable
        The reference gait ``theta_ref(phi)`` (phases in radians -> shapes (..., n)).
    cycles : float
        Cycles to simulate.
    rng : numpy.random.Generator
        The noise of the driver.
    **driver_options
        Options of :class:`NoisyGaitDriver` (``eta``, ``alpha``, ``period``, ...).

    Returns
    -------
    Simulation

    Raises
    ------
    UnknownOptionError
        If a driver option is not one :class:`NoisyGaitDriver` takes (a :class:`~geogait.errors.GeogaitError`).
    InputError
        If the gait and the system have different numbers of shape variables.
    """
    from geogait.errors import InputError

    driver = NoisyGaitDriver(reference, **driver_options)
    if driver.shape_dim != system.shape_dim:
        raise InputError(
            f"simulate_gait: the reference gait has {driver.shape_dim} shape variables "
            f"but {system!r} has {system.shape_dim}"
        )
    rec = driver.sample(cycles, rng)
    return simulate(system, rec.t, rec.r, phase=rec.phase)
