"""A joint locked into a static kink (thesis §3.8): the system on the remaining joints.

"We locked this joint at its value taken at the base point of the
parametrization ... one of its joints had been turned into a static kink."
Locking joint ``j`` at ``value`` gives a Stokesian system on the other
``n - 1`` shape variables whose connection and metric are the original's at
``r`` with ``r_j = value`` inserted, restricted to the free joints' columns
(the locked joint's velocity is zero, so its column never acts). Nothing of
the locked joint remains in the trials: no channel, no noise.
"""

from __future__ import annotations

import numpy as np

from geogait.systems.base import StokesianSystem, check_shapes

__all__ = ["LockedJointSystem"]


class LockedJointSystem(StokesianSystem):
    """``system`` with shape variable ``joint`` held at ``value``; shape ``(..., n - 1)``.

    Parameters
    ----------
    system : StokesianSystem
        With at least two shape variables (locking the only joint leaves nothing to drive).
    joint : int
        Index of the locked shape variable in ``system``'s shape (negative counts from the end).
    value : float
        The locked joint's angle (or length), finite.
    """

    def __init__(self, system: StokesianSystem, joint: int, value: float):
        if not isinstance(system, StokesianSystem):
            raise TypeError(f"LockedJointSystem: system must be a StokesianSystem, got {type(system).__name__}")
        n = system.shape_dim
        if n < 2:
            raise ValueError(f"LockedJointSystem: {system!r} has {n} shape variable; locking it leaves none to drive")
        if isinstance(joint, bool) or int(joint) != joint or not -n <= joint < n:
            raise ValueError(f"LockedJointSystem: joint must be an integer index into {n} shape variables, "
                             f"got {joint!r}")
        if not np.isfinite(value):
            raise ValueError(f"LockedJointSystem: value must be finite, got {value!r}")
        self.system, self.joint, self.value = system, int(joint) % n, float(value)
        self.free = np.array([i for i in range(n) if i != self.joint])
        self.shape_dim = n - 1
        self.group = system.group

    def __repr__(self):
        return f"LockedJointSystem({self.system!r}, joint={self.joint}, value={self.value:.6g})"

    def full_shape(self, r) -> np.ndarray:
        """The original system's shape (..., n): ``r`` (..., n - 1) with the locked value inserted.

        Parameters
        ----------
        r : array_like, shape (..., n - 1)
            Shapes of the free joints, in the original system's units (radians for joints).

        Returns
        -------
        ndarray, shape (..., n)
            ``r`` at the free joints' indices and :attr:`value` at :attr:`joint`.

        Raises
        ------
        ValueError
            If the last axis of ``r`` is not ``n - 1`` long.
        """
        r = check_shapes(r, self.shape_dim, "LockedJointSystem")
        full = np.empty(r.shape[:-1] + (self.shape_dim + 1,), dtype=r.dtype)
        full[..., self.free] = r
        full[..., self.joint] = self.value
        return full

    def connection(self, r):
        return self.system.connection(self.full_shape(r))[..., self.free]

    def metric(self, r):
        return self.system.metric(self.full_shape(r))[..., self.free[:, None], self.free]

    def connection_and_metric(self, r):
        A, M = self.system.connection_and_metric(self.full_shape(r))
        return A[..., self.free], M[..., self.free[:, None], self.free]

    def link_endpoints(self, r):
        """The original's link end points (for drawing), when it has them.

        Parameters
        ----------
        r : array_like, shape (..., n - 1)
            Shapes of the free joints.

        Returns
        -------
        ndarray, shape (..., N, 2, 2)
            The original system's ``link_endpoints`` at :meth:`full_shape` ``(r)``
            (an AttributeError if it has none).
        """
        return self.system.link_endpoints(self.full_shape(r))
