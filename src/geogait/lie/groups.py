"""Lie groups as objects: one small interface for every group a body moves on.

Why
---
Chapter II moves bodies in the plane (SE(2)); Chapter III scores gait
libraries on SE(2) *and* SE(3); Chapter IV has one-dimensional swimmers that
move on the line R (thesis §4.1). Every stage that handles body motion
(:class:`~geogait.data.trajectory.Trajectory`, measurement, prediction,
objectives, models) therefore takes the group from the data instead of
assuming three body-velocity components: it asks the group for ``dim``,
``exp``, ``log``, ``compose``, ``product`` and ``distance``.

The interface (:class:`LieGroup`) follows jaxlie's shape: a handful of
batched maps, Taylor-safe near the identity, one class per group:

* :class:`SE2Group` (singleton :data:`SE2`): poses ``(..., 3)`` as
  ``(x, y, theta)``, twists ``(v_x, v_y, omega)``; a thin wrapper around the
  ``se2_*`` functions of :mod:`geogait.lie.core`, whose results it returns
  unchanged (bit for bit).
* :class:`SE3Group` (singleton :data:`SE3`): poses are homogeneous
  ``(..., 4, 4)`` matrices, twists ``(v_x, v_y, v_z, omega_x, omega_y,
  omega_z)`` (translation first); exp/log are :func:`geogait.lie.core.se3_exp` /
  :func:`geogait.lie.core.se3_log`; composition is the matrix product.
* :class:`Translations` ``(k)`` (R^k, singleton :data:`R1` for the line):
  poses and twists ``(..., k)``; exp and log are the identity map,
  composition is addition, the adjoint is the identity matrix.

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
hashable; :func:`get_group` resolves a group object, a name (``"SE2"``,
``"SE3"``, ``"R1"``, ``"R3"``, ...) or the dict of :meth:`LieGroup.to_dict`
(used to store the group in files as JSON).
"""

from __future__ import annotations

import math
import re
import types
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np

from geogait.lie import core as lie
from geogait.lie.core import GroupError, GroupTypeError, checked_array, checked_weight, time_axis

__all__ = [
    "GroupError",
    "GroupTypeError",
    "LieGroup",
    "SE2Group",
    "SE3Group",
    "Translations",
    "SE2",
    "SE3",
    "R1",
    "get_group",
    "DEFAULT_ROTATION_WEIGHT",
    "MEAN_TOL",
    "MEAN_ITERATIONS",
    "SE3_ROTATION_ATOL",
]

#: Convergence tolerance (on the mean tangent step) and iteration cap of :meth:`LieGroup.mean`.
MEAN_TOL, MEAN_ITERATIONS = 1e-13, 50

#: Default weight of rotation components in :meth:`LieGroup.distance`: half a
#: turn (pi rad) counts like one body length (thesis §3.3, eq. 3.2).
DEFAULT_ROTATION_WEIGHT = 1.0 / math.pi

#: Tolerance of :meth:`SE3Group.check_poses` on ``R^T R - I`` and on the bottom
#: row ``(0, 0, 0, 1)``: loose enough for rotations stored in single precision
#: (~1e-7 relative) or re-orthonormalised by a motion-capture system, tight
#: enough to reject matrices that are not rigid motions.
SE3_ROTATION_ATOL = 1e-5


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

        Raises :class:`GroupError` naming ``where``, the expected and the
        actual shape, or the first non-finite entry. Subclasses add
        group-specific checks (SE(3): rigid-motion matrices).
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
        """Identity poses of shape ``(*batch_shape, *pose_shape)``."""

    @abstractmethod
    def exp(self, xi) -> np.ndarray:
        """Group exponential of algebra elements ``(..., dim)``: poses ``(..., *pose_shape)``."""

    @abstractmethod
    def log(self, g) -> np.ndarray:
        """Group logarithm (principal branch) of poses: algebra elements ``(..., dim)``."""

    @abstractmethod
    def compose(self, g, h) -> np.ndarray:
        """Group product ``g · h`` (leading axes broadcast)."""

    @abstractmethod
    def inverse(self, g) -> np.ndarray:
        """Group inverse ``g^-1``."""

    @abstractmethod
    def adjoint(self, g) -> np.ndarray:
        """Adjoint matrices ``(..., dim, dim)``: ``g exp(xi) g^-1 = exp(Ad_g xi)``."""

    @abstractmethod
    def product(self, steps, axis: int = 0) -> np.ndarray:
        """Ordered product ``s_0 · s_1 ··· s_{T-1}`` along ``axis`` (identity for T = 0)."""

    @abstractmethod
    def cumprod(self, steps, axis: int = 0) -> np.ndarray:
        """Running products ``s_0 ··· s_k`` along ``axis``; same shape as ``steps``."""

    def bracket(self, xi, eta) -> np.ndarray:
        """Lie bracket ``[xi, eta]`` of twists ``(..., dim)`` (the matrix commutator ``XY - YX``).

        It is the second-order term of composition,
        ``log(exp(s xi) exp(s eta) exp(-s xi) exp(-s eta)) = s^2 [xi, eta] + O(s^3)``,
        and the local Lie bracket of thesis eq. 2.7-2.8 is it applied to the
        connection's columns. Complex inputs stay complex (for complex-step
        differentiation).
        """
        raise NotImplementedError(f"{type(self).__name__} does not define its Lie bracket")

    def between(self, g, h) -> np.ndarray:
        """Relative motion ``g^-1 · h`` (``h`` in the body frame of ``g``)."""
        return self.compose(self.inverse(g), h)

    def translation(self, g) -> np.ndarray:
        """The translation part of poses (..., *pose): (..., d) in the world (or parent) frame."""
        g = self.check_poses(g, f"{self.name}.translation")
        return g[..., :2] if self.name == "SE2" else g

    def mean(self, g, axis: int = 0) -> np.ndarray:
        """The Karcher (intrinsic) mean of poses along ``axis``: ``m`` with ``sum_i log(m^-1 g_i) = 0``.

        Found by the fixed-point iteration ``m <- m exp(mean_i log(m^-1 g_i))``
        from the first pose, to :data:`MEAN_TOL` or :data:`MEAN_ITERATIONS`
        steps; well defined while the poses lie within the injectivity radius
        of their mean (rotations less than pi apart).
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
        (:attr:`rotation_mask`) by ``rotation_weight`` (default ``1/pi``: half
        a turn like one body length). Returns shape
        ``broadcast(g batch, h batch)``.
        """
        where = f"{self.name}.distance"
        w = checked_weight(rotation_weight, "rotation_weight", where)
        xi = self.log(self.between(g, h))
        weights = np.where(self._rotation_mask, w[..., None], 1.0)
        return np.sqrt(np.sum((weights * xi) ** 2, axis=-1))


# ---------------------------------------------------------------------------
# groups whose maps are functions of geogait.lie.core
# ---------------------------------------------------------------------------

class _TabulatedGroup(LieGroup):
    """A group whose maps are the functions of :mod:`geogait.lie.core` listed in ``_maps``.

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


# ---------------------------------------------------------------------------
# SE(2)
# ---------------------------------------------------------------------------

class SE2Group(_TabulatedGroup):
    """Planar rigid motions; poses ``(x, y, theta)`` and twists ``(v_x, v_y, omega)``.

    Every map is the corresponding function of :mod:`geogait.lie.core`
    (``se2_exp``, ``se2_log``, ``se2_compose``, ``se2_inverse``,
    ``se2_adjoint``, ``se2_product``, ``se2_cumprod``, ``se2_distance``), so
    results are bit-identical to them; angles come back wrapped to
    ``[-pi, pi)``.
    """

    def __init__(self) -> None:
        super().__init__(name="SE2", dim=3, pose_shape=(3,), pose_names=("x", "y", "theta"),
                         velocity_names=("v_x", "v_y", "omega"),
                         rotation_mask=(False, False, True))

    def mean(self, g, axis: int = 0) -> np.ndarray:
        """The coordinate mean of poses ``(x, y, theta)`` along ``axis``, angles unwrapped about the first.

        Each ``theta_i`` is moved by a multiple of 2 pi to within pi of the
        first pose's angle before averaging (angles already within pi of it
        are used as they are, bit for bit), and the mean angle is wrapped to
        ``[-pi, pi)``. This is the mean net motion of cycles as their
        coordinates are measured; it differs from :meth:`LieGroup.mean` (the
        intrinsic mean) at second order in the poses' spread.
        """
        where = f"{self.name}.mean"
        g = np.moveaxis(self.check_poses(g, where), time_axis(np.asarray(g), axis, where, n_tail=1), 0)
        if g.shape[0] == 0:
            raise GroupError(f"{where}: no poses to average")
        turns = np.round((g[..., 2] - g[:1, ..., 2]) / (2 * math.pi))
        if np.any(turns):
            g = g.copy()
            g[..., 2] -= 2 * math.pi * turns
        out = g.mean(axis=0)
        out[..., 2] = lie.wrap_angle(out[..., 2])
        return out

    _maps = types.MappingProxyType(dict(
        exp=lie.se2_exp, log=lie.se2_log, compose=lie.se2_compose, inverse=lie.se2_inverse,
        adjoint=lie.se2_adjoint, product=lie.se2_product, cumprod=lie.se2_cumprod))

    def identity(self, batch_shape=()):
        return np.zeros(tuple(batch_shape) + (3,))

    def bracket(self, xi, eta):
        """``[(v, w), (u, z)] = (w J u - z J v, 0)`` (thesis eq. 2.8).

        With ``J`` the quarter turn ``(a, b) -> (-b, a)``: ``[xi, eta]_x = xi_y eta_w - eta_y xi_w``,
        ``[xi, eta]_y = eta_x xi_w - xi_x eta_w``.
        """
        xi, eta = _twists(xi, eta, 3, f"{self.name}.bracket")
        out = np.zeros(np.broadcast_shapes(xi.shape, eta.shape), dtype=np.result_type(xi, eta))
        out[..., 0] = xi[..., 1] * eta[..., 2] - eta[..., 1] * xi[..., 2]
        out[..., 1] = eta[..., 0] * xi[..., 2] - xi[..., 0] * eta[..., 2]
        return out

    def distance(self, g, h, *, rotation_weight=DEFAULT_ROTATION_WEIGHT):
        return lie.se2_distance(g, h, angle_weight=rotation_weight)


# ---------------------------------------------------------------------------
# SE(3)
# ---------------------------------------------------------------------------

class SE3Group(_TabulatedGroup):
    """Spatial rigid motions as homogeneous ``(..., 4, 4)`` matrices.

    Twists are ``(v_x, v_y, v_z, omega_x, omega_y, omega_z)`` (translation
    first, like SE(2)'s ``(v_x, v_y, omega)``; note that
    ``scipy.spatial.transform.RigidTransform`` orders its exponential
    coordinates rotation first). ``exp`` / ``log`` are
    :func:`geogait.lie.core.se3_exp` / :func:`geogait.lie.core.se3_log` (closed forms
    with Taylor-safe coefficients near zero rotation; log returns rotation
    angles ``|omega| <= pi``). Composition is the 4x4 matrix product
    (:func:`geogait.lie.core.se3_compose`), exact in the bottom row and as accurate
    as a quaternion route; ``product`` and ``cumprod`` use log-depth
    vectorised matrix products. Poses have no flat
    column names (:attr:`pose_names` is None), so they are stored in npz, not
    CSV.
    """

    def __init__(self) -> None:
        super().__init__(name="SE3", dim=6, pose_shape=(4, 4), pose_names=None,
                         velocity_names=("v_x", "v_y", "v_z", "omega_x", "omega_y", "omega_z"),
                         rotation_mask=(False, False, False, True, True, True))

    def check_poses(self, g, where: str = "poses") -> np.ndarray:
        """As :meth:`LieGroup.check_poses`, and each pose must be a rigid motion.

        The bottom row must be ``(0, 0, 0, 1)`` and the rotation block
        orthonormal with determinant +1, both to :data:`SE3_ROTATION_ATOL`.
        """
        arr = super().check_poses(g, where)
        if arr.size == 0:
            return arr
        bottom = np.abs(arr[..., 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=-1)
        R = arr[..., :3, :3]
        ortho = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1))
        det = np.linalg.det(R)
        bad = (bottom > SE3_ROTATION_ATOL) | (ortho > SE3_ROTATION_ATOL) | (det < 0)
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            raise GroupError(
                f"{where}: the SE3 pose at batch index {idx} is not a rigid motion "
                f"(bottom row deviates from (0, 0, 0, 1) by {float(bottom[idx]):.3g}, "
                f"|R^T R - I| = {float(ortho[idx]):.3g}, det R = {float(det[idx]):.6g}; "
                f"tolerance {SE3_ROTATION_ATOL:g}); pass homogeneous 4x4 matrices "
                f"[[R, p], [0, 0, 0, 1]] with R a rotation (re-orthonormalise R, e.g. via "
                f"scipy.spatial.transform.Rotation.from_matrix)"
            )
        return arr

    def identity(self, batch_shape=()):
        return np.broadcast_to(np.eye(4), tuple(batch_shape) + (4, 4)).copy()

    def translation(self, g):
        return self.check_poses(g, f"{self.name}.translation")[..., :3, 3]

    def bracket(self, xi, eta):
        """``[(v, w), (u, z)] = (w x u - z x v, w x z)`` (translation first, as the twists)."""
        xi, eta = _twists(xi, eta, 6, f"{self.name}.bracket")
        v, w, u, z = xi[..., :3], xi[..., 3:], eta[..., :3], eta[..., 3:]
        return np.concatenate([np.cross(w, u) - np.cross(z, v), np.cross(w, z)], axis=-1)

    _maps = types.MappingProxyType(dict(
        exp=lie.se3_exp, log=lie.se3_log, compose=lie.se3_compose, inverse=lie.se3_inverse,
        adjoint=lie.se3_adjoint, product=lie.se3_product, cumprod=lie.se3_cumprod))


# ---------------------------------------------------------------------------
# R^k
# ---------------------------------------------------------------------------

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
        """Zero: translations commute."""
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
        """The arithmetic mean along ``axis`` (the intrinsic mean of a vector group)."""
        where = f"{self.name}.mean"
        g = self._poses(g, "g", where)
        return np.mean(g, axis=time_axis(g, axis, where, n_tail=1))

    def distance(self, g, h, *, rotation_weight=DEFAULT_ROTATION_WEIGHT):
        """Euclidean distance ``|h - g|`` (R^k has no rotations; the weight is only checked)."""
        where = f"{self.name}.distance"
        checked_weight(rotation_weight, "rotation_weight", where)
        d = self.between(g, h)
        return np.sqrt(np.sum(d * d, axis=-1))


# ---------------------------------------------------------------------------
# singletons and lookup
# ---------------------------------------------------------------------------

#: Planar rigid motions (the default group of every stage).
SE2 = SE2Group()
#: Spatial rigid motions, 4x4 homogeneous matrices.
SE3 = SE3Group()
#: The line R^1.
R1 = Translations(1)

_NAMED = {"SE2": SE2, "SE3": SE3}
_TRANSLATION_NAME = re.compile(r"^R(?:\^)?(\d+)$")


def _from_name(spec: str) -> LieGroup:
    key = spec.strip().upper().replace("(", "").replace(")", "")
    if key in _NAMED:
        return _NAMED[key]
    if key == "R":
        return R1
    m = _TRANSLATION_NAME.match(key)
    if m and int(m.group(1)) >= 1:
        k = int(m.group(1))
        return R1 if k == 1 else Translations(k)
    raise GroupError(
        f"unknown group {spec!r}; use 'SE2', 'SE3' or 'R<k>' (e.g. 'R1', 'R3'), a LieGroup "
        f"such as geogait.lie.groups.SE2, or a dict from LieGroup.to_dict()"
    )


def get_group(spec) -> LieGroup:
    """Resolve a group from a :class:`LieGroup`, a name or a :meth:`LieGroup.to_dict` dict.

    Names are case-insensitive: ``"SE2"`` / ``"SE(2)"``, ``"SE3"``,
    ``"R1"`` / ``"R^1"`` / ``"R"``, ``"R3"``, .... A dict needs the key
    ``"name"``. Raises :class:`GroupError` for unknown names and
    :class:`GroupTypeError` for other types.
    """
    if isinstance(spec, LieGroup):
        return spec
    if isinstance(spec, str):
        return _from_name(spec)
    if isinstance(spec, dict):
        if "name" not in spec or not isinstance(spec["name"], str):
            raise GroupError(
                f"group dict {spec!r} needs a string entry 'name' (e.g. {{'name': 'SE2'}}); "
                f"write it with LieGroup.to_dict()"
            )
        extra = sorted(set(spec) - {"name"})
        if extra:
            raise GroupError(
                f"group dict {spec!r} has unknown key(s) {extra}; LieGroup.to_dict() writes "
                f"only 'name'"
            )
        return _from_name(spec["name"])
    raise GroupTypeError(
        f"group must be a LieGroup, a name such as 'SE2' or 'R1', or a dict from "
        f"LieGroup.to_dict(); got {type(spec).__name__} {spec!r}"
    )
