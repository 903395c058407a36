"""The shared part of every Lie group: errors, input checks and the :class:`LieGroup` interface.

Chapter II moves bodies in the plane (SE(2)); Chapter III scores gait
libraries on SE(2) *and* SE(3); Chapter IV has one-dimensional swimmers that
move on the line R (thesis §4.1). Every stage that handles body motion
(:class:`~geogait.data.trajectory.Trajectory`, measurement, prediction,
objectives, models) therefore takes the group from the data instead of
assuming three body-velocity components: it asks the group for ``dim``,
``exp``, ``log``, ``compose``, ``product`` and ``distance``.

The interface (:class:`LieGroup`) follows jaxlie's shape: a handful of
batched maps, Taylor-safe near the identity, one class per group, each in its
own module: :mod:`geogait.lie.se2` (:class:`~geogait.lie.se2.SE2Group`),
:mod:`geogait.lie.se3` (:class:`~geogait.lie.se3.SE3Group`) and
:mod:`geogait.lie.translations` (:class:`~geogait.lie.translations.Translations`);
:func:`geogait.lie.groups.get_group` finds one by name.

Conventions (DESIGN.md §2): batch/time axes first, group components last;
every method broadcasts leading axes like NumPy. ``compose(g, h)`` is
``g · h`` (``h`` expressed in the frame of ``g``), so a running product of
body-frame steps ``exp(xi_k dt)`` reconstructs a trajectory, and
``log(g^-1 h)`` is the body-frame twist that carries ``g`` to ``h``.

The left-invariant distance (thesis §3.3, eq. 3.2) is
``d(g, h) = || W log(g^-1 h) ||`` with weight 1 on translation components and
``rotation_weight`` (default ``1/pi``: half a turn weighs like one body
length) on rotation components; ``d(k g, k h) = d(g, h)`` for every ``k``.

Groups are immutable, compare equal by :attr:`LieGroup.name` and are
hashable.

Errors
------
Bad input raises :class:`GroupError` (a :class:`~geogait.errors.GeogaitError`
and :class:`ValueError`) or :class:`GroupTypeError` (also a
:class:`TypeError`), naming the function, the argument and the expected
shape. The array functions of every group module and the group objects share
the input checks here (:func:`checked_array`, :func:`time_axis`,
:func:`checked_weight`).
"""

from __future__ import annotations

import math
import operator
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np

from geogait.errors import GeogaitError

__all__ = [
    "GroupError",
    "GroupTypeError",
    "LieGroup",
    "checked_array",
    "time_axis",
    "checked_weight",
    "DEFAULT_ROTATION_WEIGHT",
    "MEAN_TOL",
    "MEAN_ITERATIONS",
]

#: Convergence tolerance (on the mean tangent step) and iteration cap of :meth:`LieGroup.mean`.
MEAN_TOL, MEAN_ITERATIONS = 1e-13, 50

#: Default weight of rotation components in :meth:`LieGroup.distance`: half a
#: turn (pi rad) counts like one body length (thesis §3.3, eq. 3.2).
DEFAULT_ROTATION_WEIGHT = 1.0 / math.pi


class GroupError(GeogaitError, ValueError):
    """Bad group data (wrong shape, bad axis, non-finite poses) or an unknown group name."""


class GroupTypeError(GeogaitError, TypeError):
    """An argument of the wrong type (non-numeric array, non-integer axis, bad group spec)."""


# ---------------------------------------------------------------------------
# input checking
# ---------------------------------------------------------------------------


def _as_float(x, name: str, func: str) -> np.ndarray:
    arr = np.asarray(x)
    if arr.dtype.kind not in "iuf":
        raise GroupTypeError(
            f"{func}: {name} must be a real numeric array, got dtype {arr.dtype}"
        )
    return arr.astype(np.float64, copy=False)


def checked_array(x, name: str, where: str, tail: tuple[int, ...]) -> np.ndarray:
    """``x`` as a float64 array whose trailing shape is ``tail``.

    The one shape check of every group map (the array functions and the
    group objects of every group module). Finiteness is not checked (the maps
    propagate NaN).

    Parameters
    ----------
    x : array_like
        The array to check (real numbers).
    name : str
        The argument's name, for the message.
    where : str
        The function checking it, for the message.
    tail : tuple of int
        The required trailing shape, e.g. ``(3,)`` or ``(4, 4)``.

    Returns
    -------
    ndarray
        ``x`` as float64 (no copy when it already is).

    Raises
    ------
    GroupTypeError
        ``x`` is not a real numeric array.
    GroupError
        The trailing shape is not ``tail`` (naming ``where``, ``name``, the
        expected and the actual shape).
    """
    arr = _as_float(x, name, where)
    k = len(tail)
    if arr.ndim < k or arr.shape[arr.ndim - k:] != tail:
        expected = "(..., " + ", ".join(str(n) for n in tail) + ")"
        raise GroupError(
            f"{where}: {name} must have shape {expected}, got {arr.shape}"
        )
    return arr


def _batch_shape(func: str, **shapes: tuple[int, ...]) -> tuple[int, ...]:
    try:
        return np.broadcast_shapes(*shapes.values())
    except ValueError:
        desc = " and ".join(f"{n} {s}" for n, s in shapes.items())
        raise GroupError(
            f"{func}: the batch (leading) shapes of {desc} do not broadcast "
            f"together"
        ) from None


def time_axis(steps: np.ndarray, axis, where: str, n_tail: int = 1) -> int:
    """Validate the product axis ``axis`` of ``steps`` (last ``n_tail`` axes are components).

    Shared by the ``*_product`` / ``*_cumprod`` functions and the group objects.

    Parameters
    ----------
    steps : ndarray
        The poses to reduce, ``(..., T, ..., *components)``.
    axis : int
        The time axis (negative counts from the end).
    where : str
        The function asking, for the message.
    n_tail : int
        Number of trailing component axes (1 for SE(2) and R^k, 2 for SE(3)).

    Returns
    -------
    int
        The axis as a non-negative index.

    Raises
    ------
    GroupTypeError
        ``axis`` is not an integer.
    GroupError
        ``axis`` is out of range, is a component axis, or ``steps`` has no axis
        before its components.
    """
    try:
        ax = operator.index(axis)
    except TypeError:
        raise GroupTypeError(
            f"{where}: axis must be an integer, got {type(axis).__name__}"
        ) from None
    nd = steps.ndim
    comps = ", ".join(str(n) for n in steps.shape[nd - n_tail:]) if nd >= n_tail else "..."
    if nd < n_tail + 1:
        raise GroupError(
            f"{where}: steps must have shape (..., T, ..., {comps}) with at least one "
            f"axis before the pose components, got {steps.shape}"
        )
    if not -nd <= ax < nd:
        raise GroupError(
            f"{where}: axis {axis} is out of range for steps of shape "
            f"{steps.shape}"
        )
    ax %= nd
    if ax >= nd - n_tail:
        raise GroupError(
            f"{where}: axis {axis} is a pose-component axis of steps with "
            f"shape {steps.shape}; pass the time axis instead (e.g. axis={-n_tail - 1} "
            f"for the last axis before the components)"
        )
    return ax


def checked_weight(weight, name: str, where: str) -> np.ndarray:
    """``weight`` as float64, checked finite and non-negative (a distance's rotation weight).

    Parameters
    ----------
    weight : float or array_like
        The weight of rotation components (thesis §3.3, eq. 3.2).
    name : str
        The argument's name, for the message.
    where : str
        The function checking it, for the message.

    Returns
    -------
    ndarray
        ``weight`` as float64.

    Raises
    ------
    GroupTypeError
        ``weight`` is not numeric.
    GroupError
        ``weight`` is negative or not finite.
    """
    w = _as_float(weight, name, where)
    if not np.all(np.isfinite(w) & (w >= 0)):
        raise GroupError(
            f"{where}: {name} must be finite and non-negative, got {weight!r}; the "
            f"default 1/pi weighs half a turn (pi rad) like one body length"
        )
    return w


def _twists(xi, eta, dim: int, where: str):
    """Two twist arrays ``(..., dim)``, real or complex, or a GroupError."""
    out = []
    for name, x in (("xi", xi), ("eta", eta)):
        x = np.asarray(x)
        if not (np.issubdtype(x.dtype, np.number) and not np.issubdtype(x.dtype, np.bool_)):
            raise GroupTypeError(f"{where}: {name} must be numeric, got dtype {x.dtype}")
        if x.ndim == 0 or x.shape[-1] != dim:
            raise GroupError(f"{where}: {name} must have shape (..., {dim}), got {x.shape}")
        out.append(x if np.iscomplexobj(x) else x.astype(float, copy=False))
    return out


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


# ---------------------------------------------------------------------------
# the interface
# ---------------------------------------------------------------------------

class LieGroup(ABC):
    """A matrix Lie group acting on body poses, batched over leading axes.

    Attributes (read-only)
    ----------------------
    name : str
        ``"SE2"``, ``"SE3"``, ``"R1"``, ``"R2"``, ...; identifies the group
        (equality, hashing, :func:`get_group`, files).
    dim : int
        Dimension of the Lie algebra (components of a body velocity).
    pose_shape : tuple of int
        Trailing shape of one pose.
    pose_names : tuple of str or None
        Column names of a pose in files (CSV); None if poses have no flat
        column form (SE(3) matrices).
    velocity_names : tuple of str
        Names of the ``dim`` body-velocity components.
    rotation_mask : ndarray of bool, shape (dim,)
        Which algebra components are rotations (weighted by
        ``rotation_weight`` in :meth:`distance`).

    Subclasses implement the maps; :meth:`distance` and :meth:`between` are
    written once here in terms of them (a subclass may override with an
    equal, faster formula).
    """

    name: str
    dim: int
    pose_shape: tuple[int, ...]
    pose_names: tuple[str, ...] | None
    velocity_names: tuple[str, ...]

    def __init__(self, *, name: str, dim: int, pose_shape: tuple[int, ...],
                 pose_names: tuple[str, ...] | None, velocity_names: tuple[str, ...],
                 rotation_mask) -> None:
        """Set the group's read-only description (called by the subclasses).

        Parameters
        ----------
        name : str
            The group's name (``"SE2"``, ``"R3"``, ...).
        dim : int
            Dimension of the Lie algebra.
        pose_shape : tuple of int
            Trailing shape of one pose.
        pose_names : tuple of str or None
            Column names of a flat pose in files, or None.
        velocity_names : tuple of str
            Names of the ``dim`` body-velocity components.
        rotation_mask : array_like of bool, shape (dim,)
            Which algebra components are rotations.
        """
        set_ = object.__setattr__
        set_(self, "name", str(name))
        set_(self, "dim", int(dim))
        set_(self, "pose_shape", tuple(int(n) for n in pose_shape))
        set_(self, "pose_names", None if pose_names is None else tuple(pose_names))
        set_(self, "velocity_names", tuple(velocity_names))
        mask = np.array(rotation_mask, dtype=bool).reshape(self.dim)
        set_(self, "_rotation_mask", _readonly(mask))

    # ---- immutability, identity --------------------------------------------

    def __setattr__(self, key, value):
        raise AttributeError(f"{type(self).__name__} is immutable; cannot set {key!r}")

    def __delattr__(self, key):
        raise AttributeError(f"{type(self).__name__} is immutable; cannot delete {key!r}")

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self

    def __eq__(self, other) -> bool:
        if not isinstance(other, LieGroup):
            return NotImplemented
        return self.name == other.name

    def __hash__(self) -> int:
        return hash(("geogait.LieGroup", self.name))

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"

    @property
    def rotation_mask(self) -> np.ndarray:
        """Read-only bool array (dim,): which algebra components are rotations."""
        return self._rotation_mask

    @property
    def pose_ndim(self) -> int:
        """Number of trailing pose axes (``len(pose_shape)``)."""
        return len(self.pose_shape)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description; ``get_group(group.to_dict()) == group``."""
        return {"name": self.name}

    # ---- validation --------------------------------------------------------

    def check_poses(self, g, where: str = "poses") -> np.ndarray:
        """``g`` as a float64 array of shape ``(..., *pose_shape)``, all finite.

        Subclasses add group-specific checks (SE(3): rigid-motion matrices).

        Parameters
        ----------
        g : array_like
            Poses, ``(..., *pose_shape)``.
        where : str
            The caller, for the message.

        Returns
        -------
        ndarray
            The poses as float64.

        Raises
        ------
        GroupError
            Naming ``where``, the expected and the actual shape, or the first
            non-finite entry.
        """
        try:
            arr = checked_array(g, "poses", where, self.pose_shape)
        except GroupError:
            expected = "(..., " + ", ".join(str(n) for n in self.pose_shape) + ")"
            names = f" as {self.pose_names}" if self.pose_names else ""
            raise GroupError(
                f"{where}: {self.name} poses must have shape {expected}{names}, got shape "
                f"{np.shape(g)}"
            ) from None
        bad = ~np.isfinite(arr)
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            raise GroupError(
                f"{where}: {self.name} poses hold a non-finite value ({float(arr[idx])!r}) at index "
                f"{idx}; remove or interpolate missing samples"
            )
        return arr

    # ---- the maps ----------------------------------------------------------

    @abstractmethod
    def identity(self, batch_shape: tuple[int, ...] = ()) -> np.ndarray:
        """Identity poses of shape ``(*batch_shape, *pose_shape)``.

        Parameters
        ----------
        batch_shape : tuple of int
            Leading shape (default ``()``: one pose).

        Returns
        -------
        ndarray
            Identity poses.
        """

    @abstractmethod
    def exp(self, xi) -> np.ndarray:
        """Group exponential of algebra elements ``(..., dim)``: poses ``(..., *pose_shape)``.

        The exact pose reached by moving with constant body velocity ``xi`` for unit
        time (DESIGN.md §2: net motion as a product of exponentials of ``xi dt``).

        Parameters
        ----------
        xi : array_like
            Twists (body velocities times time), ``(..., dim)``.

        Returns
        -------
        ndarray
            Poses ``(..., *pose_shape)``.

        Raises
        ------
        GroupError, GroupTypeError
            ``xi`` has the wrong shape or is not numeric.
        """

    @abstractmethod
    def log(self, g) -> np.ndarray:
        """Group logarithm (principal branch) of poses: algebra elements ``(..., dim)``.

        Parameters
        ----------
        g : array_like
            Poses ``(..., *pose_shape)``.

        Returns
        -------
        ndarray
            Twists ``xi`` with ``exp(xi) == g`` (rotation angles at most pi).

        Raises
        ------
        GroupError, GroupTypeError
            ``g`` has the wrong shape or is not numeric.
        """

    @abstractmethod
    def compose(self, g, h) -> np.ndarray:
        """Group product ``g · h`` (``h`` expressed in the frame of ``g``; leading axes broadcast).

        Parameters
        ----------
        g, h : array_like
            Poses ``(..., *pose_shape)``.

        Returns
        -------
        ndarray
            ``g · h``, with the broadcast batch shape.

        Raises
        ------
        GroupError, GroupTypeError
            A shape is wrong, the batch shapes do not broadcast, or an input is
            not numeric.
        """

    @abstractmethod
    def inverse(self, g) -> np.ndarray:
        """Group inverse ``g^-1``.

        Parameters
        ----------
        g : array_like
            Poses ``(..., *pose_shape)``.

        Returns
        -------
        ndarray
            ``g^-1``, same shape.

        Raises
        ------
        GroupError, GroupTypeError
            ``g`` has the wrong shape or is not numeric.
        """

    @abstractmethod
    def adjoint(self, g) -> np.ndarray:
        """Adjoint matrices ``(..., dim, dim)``: ``g exp(xi) g^-1 = exp(Ad_g xi)``.

        Parameters
        ----------
        g : array_like
            Poses ``(..., *pose_shape)``.

        Returns
        -------
        ndarray
            ``Ad_g``, ``(..., dim, dim)``.

        Raises
        ------
        GroupError, GroupTypeError
            ``g`` has the wrong shape or is not numeric.
        """

    @abstractmethod
    def product(self, steps, axis: int = 0) -> np.ndarray:
        """Ordered product ``s_0 · s_1 ··· s_{T-1}`` along ``axis`` (identity for T = 0).

        Parameters
        ----------
        steps : array_like
            Poses ``(..., T, ..., *pose_shape)``.
        axis : int
            The axis of ``steps`` to reduce (not a pose-component axis).

        Returns
        -------
        ndarray
            ``steps``'s shape with ``axis`` removed.

        Raises
        ------
        GroupError, GroupTypeError
            A bad shape or axis.
        """

    @abstractmethod
    def cumprod(self, steps, axis: int = 0) -> np.ndarray:
        """Running products ``s_0 ··· s_k`` along ``axis``; same shape as ``steps``.

        With body-frame steps ``exp(xi_k dt)`` this reconstructs the trajectory
        from its body velocities (DESIGN.md §2).

        Parameters
        ----------
        steps : array_like
            Poses ``(..., T, ..., *pose_shape)``.
        axis : int
            The axis of ``steps`` to run along (not a pose-component axis).

        Returns
        -------
        ndarray
            The running products, same shape as ``steps``.

        Raises
        ------
        GroupError, GroupTypeError
            A bad shape or axis.
        """

    def bracket(self, xi, eta) -> np.ndarray:
        """Lie bracket ``[xi, eta]`` of twists ``(..., dim)`` (the matrix commutator ``XY - YX``).

        It is the second-order term of composition,
        ``log(exp(s xi) exp(s eta) exp(-s xi) exp(-s eta)) = s^2 [xi, eta] + O(s^3)``,
        and the local Lie bracket of thesis eq. 2.7-2.8 is it applied to the
        connection's columns. Complex inputs stay complex (for complex-step
        differentiation).

        Parameters
        ----------
        xi, eta : array_like
            Twists ``(..., dim)`` (real or complex; leading axes broadcast).

        Returns
        -------
        ndarray
            ``[xi, eta]``, ``(..., dim)``.

        Raises
        ------
        GroupError, GroupTypeError
            A bad shape or a non-numeric input.
        NotImplementedError
            The group does not define its bracket.
        """
        raise NotImplementedError(f"{type(self).__name__} does not define its Lie bracket")

    def between(self, g, h) -> np.ndarray:
        """Relative motion ``g^-1 · h`` (``h`` in the body frame of ``g``).

        Parameters
        ----------
        g, h : array_like
            Poses ``(..., *pose_shape)`` (leading axes broadcast).

        Returns
        -------
        ndarray
            ``g^-1 · h``.
        """
        return self.compose(self.inverse(g), h)

    def translation(self, g) -> np.ndarray:
        """The translation part of poses: ``(..., d)`` in the world (or parent) frame.

        Parameters
        ----------
        g : array_like
            Poses ``(..., *pose_shape)``.

        Returns
        -------
        ndarray
            SE(2): ``(x, y)``; SE(3): ``p``; R^k: the poses themselves.

        Raises
        ------
        GroupError
            Bad or non-finite poses.
        """
        g = self.check_poses(g, f"{self.name}.translation")
        return g[..., :2] if self.name == "SE2" else g

    def mean(self, g, axis: int = 0) -> np.ndarray:
        """The Karcher (intrinsic) mean of poses along ``axis``: ``m`` with ``sum_i log(m^-1 g_i) = 0``.

        Found by the fixed-point iteration ``m <- m exp(mean_i log(m^-1 g_i))``
        from the first pose, to :data:`MEAN_TOL` or :data:`MEAN_ITERATIONS`
        steps; well defined while the poses lie within the injectivity radius
        of their mean (rotations less than pi apart).

        Parameters
        ----------
        g : array_like
            Poses ``(..., N, ..., *pose_shape)``.
        axis : int
            The axis holding the ``N`` poses to average.

        Returns
        -------
        ndarray
            The mean, ``g``'s shape with ``axis`` removed.

        Raises
        ------
        GroupError
            No poses, bad or non-finite poses, or a bad axis.
        """
        where = f"{self.name}.mean"
        g = np.moveaxis(self.check_poses(g, where), time_axis(np.asarray(g), axis, where, n_tail=self.pose_ndim), 0)
        if g.shape[0] == 0:
            raise GroupError(f"{where}: no poses to average")
        m = g[0]
        for _ in range(MEAN_ITERATIONS):
            step = self.log(self.between(m[None], g)).mean(axis=0)
            m = self.compose(m, self.exp(step))
            if np.max(np.abs(step), initial=0.0) < MEAN_TOL:
                break
        return m

    def distance(self, g, h, *, rotation_weight=DEFAULT_ROTATION_WEIGHT) -> np.ndarray:
        """Left-invariant distance ``|| W log(g^-1 h) ||`` (thesis §3.3, eq. 3.2).

        ``W`` weighs translation components by 1 and rotation components
        (:attr:`rotation_mask`) by ``rotation_weight``.

        Parameters
        ----------
        g, h : array_like
            Poses ``(..., *pose_shape)`` (leading axes broadcast).
        rotation_weight : float
            Weight of rotation components (default ``1/pi``: half a turn like one
            body length, :data:`DEFAULT_ROTATION_WEIGHT`).

        Returns
        -------
        ndarray
            Distances, shape ``broadcast(g batch, h batch)``.

        Raises
        ------
        GroupError
            ``rotation_weight`` is negative or not finite, or a bad shape.
        """
        where = f"{self.name}.distance"
        w = checked_weight(rotation_weight, "rotation_weight", where)
        xi = self.log(self.between(g, h))
        weights = np.where(self._rotation_mask, w[..., None], 1.0)
        return np.sqrt(np.sum((weights * xi) ** 2, axis=-1))


# ---------------------------------------------------------------------------
# groups whose maps are array functions of their module
# ---------------------------------------------------------------------------

class _TabulatedGroup(LieGroup):
    """A group whose maps are the array functions (of its own module) listed in ``_maps``.

    The methods hand their arguments straight to those functions, so the
    group object returns exactly (bit for bit) what the functions return.
    """

    _maps: ClassVar[Mapping[str, Callable[..., np.ndarray]]]

    def exp(self, xi):
        return self._maps["exp"](xi)

    def log(self, g):
        return self._maps["log"](g)

    def compose(self, g, h):
        return self._maps["compose"](g, h)

    def inverse(self, g):
        return self._maps["inverse"](g)

    def adjoint(self, g):
        return self._maps["adjoint"](g)

    def product(self, steps, axis=0):
        return self._maps["product"](steps, axis=axis)

    def cumprod(self, steps, axis=0):
        return self._maps["cumprod"](steps, axis=axis)
