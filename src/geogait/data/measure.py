"""What a trial achieved, measured from its record the way a robot's sensors would.

Cycles are cut where the phase (the driver's, or Phaser's) crosses a multiple
of 2 pi; the net motion of cycle k is ``g_a^-1 g_b`` between its first and
last sample, computed in the trial's group (body frame at its start; body
lengths, radians), and its metric length is ``s = int sqrt(cost rate) dt``
(trapezoidal rule), the measured counterpart of eq. 2.2 when the cost rate is
the dissipated power.

Net motions are returned as *poses* of the group, not as log coordinates:
for SE(2) (the default) ``(k, 3)`` rows ``(x, y, theta)`` exactly as before
groups existed, for R^k ``(k, k)`` displacements, for SE(3) ``(k, 4, 4)``
homogeneous matrices. Take ``group.log(net)`` for algebra coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geogait.errors import InputError
from geogait.lie.groups import SE2, LieGroup, get_group

__all__ = ["CycleRecord", "per_cycle_motion", "measure_cycles"]


@dataclass(frozen=True)
class CycleRecord:
    """Net motion (k, *group.pose_shape) and metric length (k,) of each whole cycle of a trial.

    Attributes
    ----------
    net : ndarray
        The net motion ``g_a^-1 g_b`` of each cycle, poses ``(k, *group.pose_shape)``
        (body frame at the cycle's start; body lengths, radians).
    length : ndarray
        The metric length ``s = int sqrt(cost rate) dt`` of each cycle, ``(k,)``
        (the measured counterpart of eq. 2.2; NaN without a cost rate).
    group : LieGroup
        The group the net motions are poses of (default SE(2)).
    """

    net: np.ndarray
    length: np.ndarray
    group: LieGroup = SE2

    @property
    def n_cycles(self) -> int:
        """The number of whole cycles ``k``."""
        return int(self.length.size)

    @property
    def mean_net(self) -> np.ndarray:
        """The mean net motion per cycle, :meth:`LieGroup.mean <geogait.lie.base.LieGroup.mean>` of the cycles.

        SE(2): the mean of x, y and the angles unwrapped about the first cycle's;
        SE(3): the intrinsic mean.
        """
        return self.group.mean(self.net, axis=0)

    @property
    def mean_length(self) -> float:
        """The mean metric length per cycle (NaN without a cost rate)."""
        return float(self.length.mean())

    @property
    def efficiency(self) -> float:
        """Mean forward displacement per cycle over mean metric length per cycle.

        Forward is the first translation component of the net pose: ``x`` for
        SE(2) and R^k, the ``(0, 3)`` entry of the matrix for SE(3).
        """
        return float(self.group.translation(self.net)[:, 0].mean() / self.mean_length)

    def __repr__(self) -> str:
        """A one-line summary: cycles, group, mean metric length (the arrays are left out)."""
        return (f"CycleRecord({self.n_cycles} cycles on {self.group.name}, mean length "
                f"{self.mean_length:.4g})")


def per_cycle_motion(t, g, cost_rate, phase, *, group=SE2):
    """Net motion ``g_a^-1 g_b`` in ``group`` and metric length of each whole cycle.

    Cycles are cut where the phase crosses a multiple of 2 pi (its running
    maximum, so a phase that dithers back does not cut twice); the metric
    length is ``s = int sqrt(cost rate) dt`` by the trapezoidal rule (eq. 2.2).

    Parameters
    ----------
    t : array_like
        Sample times (T,), seconds.
    g : array_like
        Poses (T, *group.pose_shape) (R^1 also (T,)).
    cost_rate : array_like or None
        The dissipated power (T,); None gives NaN lengths.
    phase : array_like
        The unwrapped phase (T,), radians.
    group : LieGroup, str or dict
        A LieGroup or anything :func:`geogait.lie.groups.get_group` accepts
        (default SE(2)).

    Returns
    -------
    net : ndarray
        Net poses (k, *group.pose_shape).
    length : ndarray
        Metric lengths (k,).

    Raises
    ------
    InputError
        The record holds no whole cycle.
    """
    group = get_group(group)
    t, g, phase = (np.asarray(x, dtype=float) for x in (t, g, phase))
    if group.pose_shape == (1,) and g.ndim == 1:
        g = g[:, None]
    # running maximum: a phase that dithers back across a multiple of 2 pi does not cut twice
    k = np.maximum.accumulate(np.floor(phase / (2 * np.pi)).astype(int))
    cuts = np.flatnonzero(np.diff(k) > 0) + 1
    if cuts.size < 2:
        raise InputError(f"per_cycle_motion: the record holds no whole cycle (phase spans "
                         f"{phase[-1] - phase[0]:.3g} rad)")
    if cost_rate is None:
        cost_rate = np.full(t.shape, np.nan)
    sqrt_p = np.sqrt(np.maximum(np.asarray(cost_rate, dtype=float), 0.0))
    seg = 0.5 * (sqrt_p[1:] + sqrt_p[:-1]) * np.diff(t)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    a, b = cuts[:-1], cuts[1:]
    return group.between(g[a], g[b]), cum[b] - cum[a]


def measure_cycles(trajectory, phase) -> CycleRecord:
    """:func:`per_cycle_motion` of a :class:`~geogait.data.trajectory.Trajectory`, in its group.

    Parameters
    ----------
    trajectory : Trajectory
        The trial (``getattr(trajectory, "group", SE2)`` is its group, for
        duck-typed records).
    phase : array_like
        Its unwrapped phase (T,), radians.

    Returns
    -------
    CycleRecord
        Net motions and metric lengths (NaN without a cost channel).

    Raises
    ------
    InputError
        The record holds no whole cycle.
    """
    group = get_group(getattr(trajectory, "group", SE2))
    net, length = per_cycle_motion(trajectory.t, trajectory.g, trajectory.cost_rate, phase,
                                   group=group)
    return CycleRecord(net=net, length=length, group=group)
