"""The plant interface: what every plant takes, checks and returns (see :mod:`geogait.systems.plants`).

A plant turns the commanded set-points of the actuated joints into what the robot executes; this
module holds what all plants share, apart from any one physics: the abstract :class:`Plant` (which
validates the set-points once and interleaves actuated and passive joints), the frozen
:class:`PlantRecord` it returns, the plant errors, and the small numerical helpers several plants
use (a check that a system is Stokesian, a uniform-grid test and a first-order linear recursion run
as one IIR filter). The implementations live in :mod:`geogait.systems.plants`, which re-exports
these names, so a new plant needs only this module.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from geogait.errors import GeogaitError
from geogait.lie.groups import SE2, LieGroup, get_group
from geogait.data.trajectory import Trajectory, TrajectoryError, check_uniform_step, joint_mask
from geogait.systems.base import StokesianSystem

__all__ = ["Plant", "PlantRecord", "PlantError", "PlantIntegrationError"]

#: Relative spread of the sample steps below which a grid counts as uniform, so a
#: constant-coefficient recursion can run as one IIR filter (scipy.signal.lfilter).
UNIFORM_STEP_RTOL = 1e-12

class PlantError(GeogaitError, ValueError):
    """Bad input to a plant (its configuration or the set-points it is asked to execute)."""


class PlantIntegrationError(GeogaitError, RuntimeError):
    """A plant's ODE solver failed (e.g. a stiffness the method cannot resolve)."""


@dataclass(frozen=True)
class PlantRecord:
    """What a plant executed, at the sample times of the set-points.

    Attributes
    ----------
    t : (T,)
        Sample times.
    r : (T, n)
        Executed shape, every joint (actuated and passive).
    g : (T, *pose_shape)
        World poses of the body frame (SE(2): ``(x, y, theta)``).
    cost_rate : (T,)
        Instantaneous cost (dissipated power) of the plant.
    commanded : (T, n_u)
        The set-points of the actuated joints the plant was given.
    actuated : (n,) bool
        Which joints are actuated (``r[:, actuated]`` follows ``commanded``).
    group : LieGroup
        The group of the poses (default SE(2)).
    rdot, body_velocity : optional
        Ground-truth shape velocity (T, n) and body velocity (T, dim) where
        the plant knows them; for comparison code only (a sensor does not
        record them; :meth:`trajectory` recomputes both from ``r`` and ``g``).
    """

    t: np.ndarray
    r: np.ndarray
    g: np.ndarray
    cost_rate: np.ndarray
    commanded: np.ndarray
    actuated: np.ndarray
    group: LieGroup = SE2
    rdot: np.ndarray | None = None
    body_velocity: np.ndarray | None = None

    @property
    def n_actuated(self) -> int:
        return int(np.count_nonzero(self.actuated))

    def trajectory(self, differentiation="central") -> Trajectory:
        """What a sensor records: time, executed shape, poses, cost rate, set-points and joint roles.

        Parameters
        ----------
        differentiation : str or Differentiation, optional
            How the trajectory computes ``rdot`` and ``body_velocity`` from ``r`` and ``g``:
            ``"central"`` (default), ``"savgol"`` or a strategy object (as
            :class:`~geogait.data.trajectory.Trajectory` takes it).

        Returns
        -------
        Trajectory
            The record's ``t``, ``r``, ``g``, ``cost_rate``, ``commanded`` and ``actuated``; the
            ground-truth ``rdot`` and ``body_velocity`` are not passed on.
        """
        return Trajectory(self.t, self.r, self.g, self.cost_rate, differentiation, group=self.group,
                          commanded=self.commanded, actuated=self.actuated)


class Plant(ABC):
    """The stage between the set-point driver and the body; see the module docstring.

    Attributes
    ----------
    group : LieGroup
        The group the body moves on (``group=None``: SE(2)).
    shape_dim : int
        Number of joints n.
    actuated : (n,) bool
        Which joints the set-points drive.
    n_actuated : int
        Number of set-point channels n_u.

    Subclasses call ``Plant.__init__(self, shape_dim, actuated, group)`` and
    implement :meth:`_run`; :meth:`run` validates the input once.

    Parameters
    ----------
    shape_dim : int
        Number of joints n (a positive integer).
    actuated : bool mask (n,) or indices, optional
        The joints the set-points drive; None (default): every joint. At least one.
    group : LieGroup, str or dict, optional
        The group the body moves on, as :func:`~geogait.lie.groups.get_group` takes it;
        None (default): SE(2).

    Raises
    ------
    PlantError
        For a bad ``shape_dim`` or ``actuated`` mask, or one with no actuated joint.
    """

    def __init__(self, shape_dim: int, actuated=None, group=None):
        who = type(self).__name__
        if isinstance(shape_dim, bool) or int(shape_dim) != shape_dim or shape_dim < 1:
            raise PlantError(f"{who}: shape_dim must be a positive integer, got {shape_dim!r}")
        self.shape_dim = int(shape_dim)
        try:
            mask = joint_mask(actuated, self.shape_dim, what="actuated", where=who)
        except TrajectoryError as exc:
            raise PlantError(str(exc)) from None
        if not mask.any():
            raise PlantError(f"{who}: at least one joint must be actuated (actuated={mask.tolist()})")
        mask.setflags(write=False)
        self.actuated = mask
        self.group = SE2 if group is None else get_group(group)

    @property
    def n_actuated(self) -> int:
        return int(np.count_nonzero(self.actuated))

    @property
    def passive(self) -> np.ndarray:
        """(n,) bool, the joints no set-point drives."""
        return ~self.actuated

    def run(self, t, r_commanded) -> PlantRecord:
        """Execute the set-points ``r_commanded`` (T, n_u) given at times ``t`` (T,).

        Returns a :class:`PlantRecord` at the same times. ``t`` must be
        strictly increasing with at least 3 samples; for one actuated joint
        ``r_commanded`` may be (T,).

        Parameters
        ----------
        t : array_like, shape (T,)
            Sample times (time units of the plant: seconds for a robot), finite, strictly
            increasing, T >= 3.
        r_commanded : array_like, shape (T, n_u) or (T,)
            Set-points of the actuated joints, radians, finite; (T,) only when ``n_u = 1``.

        Returns
        -------
        PlantRecord
            What the plant executed, at the times ``t``.

        Raises
        ------
        PlantError
            For shapes that do not match, too few or unordered times, or non-finite set-points.
        """
        who = f"{type(self).__name__}.run"
        t = np.asarray(t, dtype=float)
        u = np.asarray(r_commanded, dtype=float)
        if u.ndim == 1 and self.n_actuated == 1:
            u = u[:, None]
        if t.ndim != 1 or u.ndim != 2 or u.shape != (t.size, self.n_actuated):
            raise PlantError(f"{who}: t must have shape (T,) and r_commanded (T, {self.n_actuated}) "
                             f"(one column per actuated joint); got {t.shape} and {u.shape}")
        if t.size < 3 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise PlantError(f"{who}: need at least 3 finite samples at strictly increasing times, "
                             f"got {t.size} samples")
        if not np.all(np.isfinite(u)):
            k = int(np.flatnonzero(~np.isfinite(u).all(axis=1))[0])
            raise PlantError(f"{who}: r_commanded[{k}] = {u[k]} is not finite; fix the gait or driver")
        return self._run(t, u)

    @abstractmethod
    def _run(self, t: np.ndarray, commanded: np.ndarray) -> PlantRecord:
        """Execute validated set-points: ``t`` (T,) increasing, ``commanded`` (T, n_u) finite."""

    def _full_shape(self, actuated_part, passive_part) -> np.ndarray:
        """Interleave actuated (..., n_u) and passive (..., n_p) values into (..., n)."""
        r = np.empty(actuated_part.shape[:-1] + (self.shape_dim,))
        r[..., self.actuated] = actuated_part
        r[..., self.passive] = passive_part
        return r


def _check_system(who: str, system) -> StokesianSystem:
    if not all(hasattr(system, name) for name in ("connection_and_metric", "shape_dim", "group")):
        raise PlantError(f"{who}: system must be a StokesianSystem (connection_and_metric, shape_dim, "
                         f"group), got {type(system).__name__}")
    return system


def _uniform(t: np.ndarray) -> bool:
    """Whether the sample times are uniform to :data:`UNIFORM_STEP_RTOL`."""
    try:
        check_uniform_step(t, UNIFORM_STEP_RTOL, "plant")
    except TrajectoryError:
        return False
    return True


def _linear_recursion(a: np.ndarray, b: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """x_{k+1} = a_k x_k + b_k for k = 0..K-1: (K+1, m) from a (K,), b (K, m), x0 (m,).

    One IIR filter when ``a`` is constant (uniform sample steps), else a loop
    over the steps, vectorised over the components.
    """
    if a.size == 0:
        return x0[None].copy()
    if np.all(a == a[0]):
        return lfilter([1.0], [1.0, -a[0]], np.concatenate([x0[None], b], axis=0), axis=0)
    x = np.empty((a.size + 1,) + x0.shape)
    x[0] = x0
    for k in range(a.size):  # non-uniform grid: the coefficients change every step
        x[k + 1] = a[k] * x[k] + b[k]
    return x
