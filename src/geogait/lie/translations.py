"""The translation groups R^k: bodies that move on a line or in a plane without turning.

The one-dimensional swimmers of thesis §4.1 move on R^1 (:data:`R1`). Poses
and twists are ``(..., k)``; the group is abelian, so exp and log are the
identity map and composition is addition.
"""

from __future__ import annotations

import numpy as np

from geogait.lie.base import (
    DEFAULT_ROTATION_WEIGHT,
    GroupError,
    LieGroup,
    _twists,
    checked_array,
    checked_weight,
    time_axis,
)

__all__ = ["Translations", "R1"]


def _translation_names(k: int) -> tuple[str, ...]:
    if k == 1:
        return ("x",)
    if k == 2:
        return ("x", "y")
    return tuple(f"x{i}" for i in range(k))


class Translations(LieGroup):
    """The translation group R^k (e.g. the 1-D swimmers of thesis §4.1 move on R^1).

    Poses and twists are ``(..., k)``; ``exp`` and ``log`` are the identity
    map (copies as float64), ``compose`` is ``+``, ``inverse`` is ``-``, the
    adjoint is the identity matrix, ``product`` a sum and ``cumprod`` a
    cumulative sum. No component is a rotation, so :meth:`distance` is the
    Euclidean distance. Pose names: ``("x",)``, ``("x", "y")``, else
    ``("x0", ..., "x{k-1}")``; velocity names prefix ``v_``.

    Parameters
    ----------
    k : int
        The dimension (a positive integer).

    Raises
    ------
    GroupError
        ``k`` is not a positive integer.

    Examples
    --------
    >>> Translations(2).compose([1.0, 2.0], [0.5, 0.5])
    array([1.5, 2.5])
    """

    def __init__(self, k: int) -> None:
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise GroupError(
                f"Translations: k must be a positive integer (the dimension of R^k), got {k!r}"
            )
        k = int(k)
        names = _translation_names(k)
        super().__init__(name=f"R{k}", dim=k, pose_shape=(k,), pose_names=names,
                         velocity_names=tuple(f"v_{n}" for n in names),
                         rotation_mask=np.zeros(k, dtype=bool))

    def __repr__(self) -> str:
        return f"Translations({self.dim})"

    def _poses(self, g, name, where):
        return checked_array(g, name, where, self.pose_shape)

    def identity(self, batch_shape=()):
        return np.zeros(tuple(batch_shape) + self.pose_shape)

    def exp(self, xi):
        return self._poses(xi, "xi", f"{self.name}.exp").copy()

    def log(self, g):
        return self._poses(g, "g", f"{self.name}.log").copy()

    def compose(self, g, h):
        where = f"{self.name}.compose"
        return self._poses(g, "g", where) + self._poses(h, "h", where)

    def inverse(self, g):
        return -self._poses(g, "g", f"{self.name}.inverse")

    def adjoint(self, g):
        g = self._poses(g, "g", f"{self.name}.adjoint")
        return np.broadcast_to(np.eye(self.dim), g.shape[:-1] + (self.dim, self.dim)).copy()

    def bracket(self, xi, eta):
        """Zero: translations commute.

        Parameters
        ----------
        xi, eta : array_like
            Twists ``(..., k)`` (leading axes broadcast).

        Returns
        -------
        ndarray
            Zeros of the broadcast shape.

        Raises
        ------
        GroupError, GroupTypeError
            A bad shape or a non-numeric input.
        """
        xi, eta = _twists(xi, eta, self.dim, f"{self.name}.bracket")
        return np.zeros(np.broadcast_shapes(xi.shape, eta.shape), dtype=np.result_type(xi, eta))

    def between(self, g, h):
        where = f"{self.name}.between"
        return self._poses(h, "h", where) - self._poses(g, "g", where)

    def product(self, steps, axis=0):
        where = f"{self.name}.product"
        steps = self._poses(steps, "steps", where)
        ax = time_axis(steps, axis, where, n_tail=1)
        return np.sum(steps, axis=ax)

    def cumprod(self, steps, axis=0):
        where = f"{self.name}.cumprod"
        steps = self._poses(steps, "steps", where)
        ax = time_axis(steps, axis, where, n_tail=1)
        return np.cumsum(steps, axis=ax)

    def mean(self, g, axis=0):
        """The arithmetic mean along ``axis`` (the intrinsic mean of a vector group).

        Parameters
        ----------
        g : array_like
            Poses ``(..., N, ..., k)``.
        axis : int
            The axis holding the ``N`` poses to average.

        Returns
        -------
        ndarray
            ``g``'s shape with ``axis`` removed.

        Raises
        ------
        GroupError, GroupTypeError
            A bad shape or axis.
        """
        where = f"{self.name}.mean"
        g = self._poses(g, "g", where)
        return np.mean(g, axis=time_axis(g, axis, where, n_tail=1))

    def distance(self, g, h, *, rotation_weight=DEFAULT_ROTATION_WEIGHT):
        """Euclidean distance ``|h - g|`` (R^k has no rotations; the weight is only checked).

        Parameters
        ----------
        g, h : array_like
            Poses ``(..., k)`` (leading axes broadcast).
        rotation_weight : float
            Checked to be finite and non-negative, otherwise unused.

        Returns
        -------
        ndarray
            Distances, shape ``broadcast(g batch, h batch)``.

        Raises
        ------
        GroupError, GroupTypeError
            A bad shape or weight.
        """
        where = f"{self.name}.distance"
        checked_weight(rotation_weight, "rotation_weight", where)
        d = self.between(g, h)
        return np.sqrt(np.sum(d * d, axis=-1))


#: The line R^1.
R1 = Translations(1)
