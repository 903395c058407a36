"""SE(2), the planar rigid motions: closed-form maps on arrays and the group object :data:`SE2`.

Conventions (DESIGN.md §2)
--------------------------
* **Shapes.** Every function is batched: batch/time axes come first and the
  group or algebra components come last. Any leading shape is accepted and
  leading axes broadcast like NumPy arrays. Inputs may be any real array-like;
  outputs are ``float64`` arrays.
* **Poses** ``g = (x, y, theta)``, shape ``(..., 3)``, stand for the
  homogeneous matrix ``[[cos θ, -sin θ, x], [sin θ, cos θ, y], [0, 0, 1]]``.
  Angles returned by this module are wrapped into ``[-pi, pi)``.
* **Twists** ``xi = (v_x, v_y, omega)``, shape ``(..., 3)``, are body
  velocities ``g⁻¹ġ``, i.e. the algebra element
  ``[[0, -omega, v_x], [omega, 0, v_y], [0, 0, 0]]``.
* **Composition** ``g · h`` expresses ``h`` in the frame of ``g``:
  ``p = p_g + R(θ_g) p_h``, ``θ = θ_g + θ_h``. Running products of body-frame
  steps (``se2_cumprod``) therefore reconstruct a trajectory from its body
  velocities: ``g_k = exp(ξ_0 Δt) ··· exp(ξ_k Δt)`` (the exact SE(2)
  reconstruction of the net motion of a cycle, DESIGN.md §2).
* **Errors.** Bad input raises :class:`~geogait.lie.base.GroupError` or
  :class:`~geogait.lie.base.GroupTypeError`, naming the function, the
  argument and the expected shape.

The exp/log maps use the Taylor-safe coefficients of :mod:`geogait.lie.taylor`.
:class:`SE2Group` (singleton :data:`SE2`) wraps the ``se2_*`` functions as a
:class:`~geogait.lie.base.LieGroup`, returning their results unchanged (bit
for bit).
"""

from __future__ import annotations

import math
import types

import numpy as np

from geogait.lie.base import (
    DEFAULT_ROTATION_WEIGHT,
    GroupError,
    _as_float,
    _batch_shape,
    _TabulatedGroup,
    _twists,
    checked_array,
    checked_weight,
    time_axis,
)
from geogait.lie.taylor import _cosc, _cotc, _sinc

__all__ = [
    "wrap_angle",
    "se2_exp",
    "se2_log",
    "se2_compose",
    "se2_inverse",
    "se2_adjoint",
    "se2_matrix",
    "se2_from_matrix",
    "se2_cumprod",
    "se2_product",
    "se2_distance",
    "SE2Group",
    "SE2",
]

_TWO_PI = 2.0 * math.pi


# ---------------------------------------------------------------------------
# angles
# ---------------------------------------------------------------------------


def wrap_angle(theta):
    """Wrap angles (radians) into ``[-pi, pi)``.

    ``theta - 2 pi floor((theta + pi) / (2 pi))``; angles already in range are
    returned unchanged (bit for bit), so tiny angles keep full precision.
    Non-finite input gives NaN.

    Parameters
    ----------
    theta : array_like
        Angles, radians, any shape.

    Returns
    -------
    ndarray
        The wrapped angles, float64, same shape.

    Raises
    ------
    GroupTypeError
        ``theta`` is not a real numeric array.

    Examples
    --------
    >>> float(wrap_angle(3 * np.pi / 2))
    -1.5707963267948966
    """
    th = _as_float(theta, "theta", "wrap_angle")
    with np.errstate(invalid="ignore"):
        inside = (th >= -math.pi) & (th < math.pi)
        out = np.where(
            inside, th, th - _TWO_PI * np.floor((th + math.pi) / _TWO_PI)
        )
        # rounding in the line above can land exactly on the boundary
        out = np.where(out >= math.pi, out - _TWO_PI, out)
        out = np.where(out < -math.pi, out + _TWO_PI, out)
    return out


# ---------------------------------------------------------------------------
# SE(2) maps on arrays
# ---------------------------------------------------------------------------


def _stack3(x, y, th):
    return np.stack(np.broadcast_arrays(x, y, th), axis=-1)


def se2_exp(xi):
    """Group exponential of body twists ``xi = (v_x, v_y, omega)``, ``(..., 3)``.

    ``theta = wrap(omega)`` and ``p = V(omega) v`` with
    ``V = [[a, -b], [b, a]]``, ``a = sin(ω)/ω``, ``b = (1 - cos ω)/ω``
    (``a -> 1``, ``b -> 0`` as ``ω -> 0``): the exact motion of one body-frame
    step ``exp(ξ Δt)`` of DESIGN.md §2.

    Parameters
    ----------
    xi : array_like
        Twists ``(..., 3)``.

    Returns
    -------
    ndarray
        Poses ``(..., 3)`` as ``(x, y, theta)``.

    Raises
    ------
    GroupError, GroupTypeError
        ``xi`` has the wrong shape or is not a real numeric array.

    Examples
    --------
    >>> se2_exp([1.0, 0.0, 0.0])
    array([1., 0., 0.])
    """
    xi = checked_array(xi, "xi", "se2_exp", (3,))
    vx, vy, w = xi[..., 0], xi[..., 1], xi[..., 2]
    a = _sinc(w)
    b = w * _cosc(w)
    return _stack3(a * vx - b * vy, b * vx + a * vy, wrap_angle(w))


def se2_log(g):
    """Group logarithm of poses ``g = (x, y, theta)``: the twist ``xi`` with ``se2_exp(xi) == g``.

    ``omega = wrap(theta)`` in ``[-pi, pi)`` and ``v = V(ω)⁻¹ p`` with
    ``V⁻¹ = [[c, ω/2], [-ω/2, c]]``, ``c = (ω/2) cot(ω/2)``.

    Parameters
    ----------
    g : array_like
        Poses ``(..., 3)``.

    Returns
    -------
    ndarray
        Twists ``(..., 3)`` as ``(v_x, v_y, omega)``.

    Raises
    ------
    GroupError, GroupTypeError
        ``g`` has the wrong shape or is not a real numeric array.
    """
    g = checked_array(g, "g", "se2_log", (3,))
    x, y = g[..., 0], g[..., 1]
    w = wrap_angle(g[..., 2])
    c = 1.0 - w * w * _cotc(w)  # (w/2) cot(w/2), accurate near 0
    hw = 0.5 * w
    return _stack3(c * x + hw * y, -hw * x + c * y, w)


def _compose(g, h):
    c, s = np.cos(g[..., 2]), np.sin(g[..., 2])
    x = g[..., 0] + c * h[..., 0] - s * h[..., 1]
    y = g[..., 1] + s * h[..., 0] + c * h[..., 1]
    return _stack3(x, y, wrap_angle(g[..., 2] + h[..., 2]))


def _inverse(g):
    c, s = np.cos(g[..., 2]), np.sin(g[..., 2])
    x, y = g[..., 0], g[..., 1]
    return _stack3(-c * x - s * y, s * x - c * y, wrap_angle(-g[..., 2]))


def se2_compose(g, h):
    """Group product ``g · h`` of poses ``(..., 3)`` (leading axes broadcast).

    ``p = p_g + R(θ_g) p_h``, ``θ = wrap(θ_g + θ_h)``: ``h`` is expressed in the
    frame of ``g``.

    Parameters
    ----------
    g, h : array_like
        Poses ``(..., 3)``.

    Returns
    -------
    ndarray
        ``g · h``, shape ``broadcast(g batch, h batch) + (3,)``.

    Raises
    ------
    GroupError, GroupTypeError
        A shape is wrong, the batch shapes do not broadcast, or an input is
        not numeric.
    """
    g = checked_array(g, "g", "se2_compose", (3,))
    h = checked_array(h, "h", "se2_compose", (3,))
    _batch_shape("se2_compose", g=g.shape[:-1], h=h.shape[:-1])
    return _compose(g, h)


def se2_inverse(g):
    """Group inverse of poses ``(..., 3)``: ``(-R(θ)ᵀ p, wrap(-θ))``.

    Parameters
    ----------
    g : array_like
        Poses ``(..., 3)``.

    Returns
    -------
    ndarray
        ``g⁻¹``, same shape.

    Raises
    ------
    GroupError, GroupTypeError
        ``g`` has the wrong shape or is not a real numeric array.
    """
    g = checked_array(g, "g", "se2_inverse", (3,))
    return _inverse(g)


def se2_adjoint(g):
    """Adjoint matrices ``Ad_g``, shape ``(..., 3, 3)``, of poses ``(..., 3)``.

    ``Ad_g ξ`` is the twist of ``g exp(ξ) g⁻¹``;
    ``Ad_g = [[R(θ), (p_y, -p_x)ᵀ], [0, 0, 1]]``.

    Parameters
    ----------
    g : array_like
        Poses ``(..., 3)``.

    Returns
    -------
    ndarray
        ``Ad_g``, ``(..., 3, 3)``.

    Raises
    ------
    GroupError, GroupTypeError
        ``g`` has the wrong shape or is not a real numeric array.
    """
    g = checked_array(g, "g", "se2_adjoint", (3,))
    c, s = np.cos(g[..., 2]), np.sin(g[..., 2])
    out = np.zeros(g.shape[:-1] + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    out[..., 0, 2] = g[..., 1]
    out[..., 1, 2] = -g[..., 0]
    out[..., 2, 2] = 1.0
    return out


def se2_matrix(g):
    """Homogeneous matrices ``[[R(θ), p], [0, 0, 1]]``, ``(..., 3, 3)``, of poses.

    Parameters
    ----------
    g : array_like
        Poses ``(..., 3)``.

    Returns
    -------
    ndarray
        Matrices ``(..., 3, 3)``.

    Raises
    ------
    GroupError, GroupTypeError
        ``g`` has the wrong shape or is not a real numeric array.
    """
    g = checked_array(g, "g", "se2_matrix", (3,))
    c, s = np.cos(g[..., 2]), np.sin(g[..., 2])
    out = np.zeros(g.shape[:-1] + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    out[..., 0, 2] = g[..., 0]
    out[..., 1, 2] = g[..., 1]
    out[..., 2, 2] = 1.0
    return out


def se2_from_matrix(m):
    """Poses ``(x, y, θ)`` from homogeneous matrices ``(..., 3, 3)``.

    ``x = m[0, 2]``, ``y = m[1, 2]``, ``θ = wrap(atan2(m[1, 0], m[0, 0]))``; the
    bottom row is not checked.

    Parameters
    ----------
    m : array_like
        Matrices ``(..., 3, 3)``.

    Returns
    -------
    ndarray
        Poses ``(..., 3)``.

    Raises
    ------
    GroupError, GroupTypeError
        ``m`` has the wrong shape or is not a real numeric array.
    """
    m = checked_array(m, "m", "se2_from_matrix", (3, 3))
    th = wrap_angle(np.arctan2(m[..., 1, 0], m[..., 0, 0]))
    return _stack3(m[..., 0, 2], m[..., 1, 2], th)


def _cumprod_axis0(s):
    """Running product along axis 0 of poses ``s`` with shape ``(T, ..., 3)``."""
    th = np.cumsum(s[..., 2], axis=0)
    prev = np.zeros_like(th)
    prev[1:] = th[:-1]  # θ_{k-1}, with θ_{-1} = 0
    c, sn = np.cos(prev), np.sin(prev)
    x = np.cumsum(c * s[..., 0] - sn * s[..., 1], axis=0)
    y = np.cumsum(sn * s[..., 0] + c * s[..., 1], axis=0)
    return _stack3(x, y, wrap_angle(th))


def se2_cumprod(steps, axis=0):
    """Running products ``g_k = s_0 · s_1 ··· s_k`` of poses along ``axis``.

    Closed form, no loop: ``θ_k = Σ_{j≤k} θ_j`` and
    ``p_k = Σ_{j≤k} R(θ_{j-1}) p_j`` (with ``θ_{-1} = 0``), both by cumulative
    sums. With steps ``se2_exp(ξ Δt)`` this is the exact SE(2) reconstruction
    of a trajectory from its body velocities (DESIGN.md §2).

    Parameters
    ----------
    steps : array_like
        Poses ``(..., T, ..., 3)`` (pose components last).
    axis : int
        The axis of ``steps`` to run along (not the component axis).

    Returns
    -------
    ndarray
        The running products, same shape as ``steps``.

    Raises
    ------
    GroupError, GroupTypeError
        A bad shape or axis, or a non-numeric input.
    """
    steps = checked_array(steps, "steps", "se2_cumprod", (3,))
    ax = time_axis(steps, axis, "se2_cumprod")
    out = _cumprod_axis0(np.moveaxis(steps, ax, 0))
    return np.moveaxis(out, 0, ax)


def se2_product(steps, axis=0):
    """Total product ``s_0 · s_1 ··· s_{T-1}`` of poses along ``axis``.

    Equal to the last element of :func:`se2_cumprod`; the identity for
    ``T = 0``.

    Parameters
    ----------
    steps : array_like
        Poses ``(..., T, ..., 3)``.
    axis : int
        The axis of ``steps`` to reduce (not the component axis).

    Returns
    -------
    ndarray
        ``steps``'s shape with ``axis`` removed.

    Raises
    ------
    GroupError, GroupTypeError
        A bad shape or axis, or a non-numeric input.
    """
    steps = checked_array(steps, "steps", "se2_product", (3,))
    ax = time_axis(steps, axis, "se2_product")
    moved = np.moveaxis(steps, ax, 0)
    if moved.shape[0] == 0:
        return np.zeros(moved.shape[1:])
    return _cumprod_axis0(moved)[-1]


def se2_distance(g, h, *, angle_weight=1.0 / math.pi):
    """Left-invariant distance between poses ``g`` and ``h``, ``(..., 3)`` (thesis §3.3, eq. 3.2).

    ``d = ‖(v_x, v_y, angle_weight · ω)‖`` with ``(v_x, v_y, ω) =
    se2_log(g⁻¹ · h)``; ``d(k g, k h) = d(g, h)``.

    Parameters
    ----------
    g, h : array_like
        Poses ``(..., 3)`` (leading axes broadcast).
    angle_weight : float
        Weight of the rotation; the default ``1/pi`` makes half a turn
        (``pi`` rad) count like one body length.

    Returns
    -------
    ndarray
        Distances, shape ``broadcast(g.shape[:-1], h.shape[:-1])``.

    Raises
    ------
    GroupError, GroupTypeError
        A bad shape, batch shapes that do not broadcast, or a negative or
        non-finite ``angle_weight``.
    """
    func = "se2_distance"
    g = checked_array(g, "g", func, (3,))
    h = checked_array(h, "h", func, (3,))
    _batch_shape(func, g=g.shape[:-1], h=h.shape[:-1])
    aw = checked_weight(angle_weight, "angle_weight", func)
    xi = se2_log(_compose(_inverse(g), h))
    return np.hypot(np.hypot(xi[..., 0], xi[..., 1]), aw * xi[..., 2])



# ---------------------------------------------------------------------------
# the group object
# ---------------------------------------------------------------------------

class SE2Group(_TabulatedGroup):
    """Planar rigid motions; poses ``(x, y, theta)`` and twists ``(v_x, v_y, omega)``.

    Every map is the corresponding function of this module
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

        Parameters
        ----------
        g : array_like
            Poses ``(..., N, ..., 3)``.
        axis : int
            The axis holding the ``N`` poses to average.

        Returns
        -------
        ndarray
            The mean pose, ``g``'s shape with ``axis`` removed.

        Raises
        ------
        GroupError
            No poses, bad or non-finite poses, or a bad axis.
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
        out[..., 2] = wrap_angle(out[..., 2])
        return out

    _maps = types.MappingProxyType(dict(
        exp=se2_exp, log=se2_log, compose=se2_compose, inverse=se2_inverse,
        adjoint=se2_adjoint, product=se2_product, cumprod=se2_cumprod))

    def identity(self, batch_shape=()):
        """Identity poses ``(0, 0, 0)`` of shape ``(*batch_shape, 3)``.

        Parameters
        ----------
        batch_shape : tuple of int
            Leading shape (default ``()``).

        Returns
        -------
        ndarray
            Zeros ``(*batch_shape, 3)``.
        """
        return np.zeros(tuple(batch_shape) + (3,))

    def bracket(self, xi, eta):
        """``[(v, w), (u, z)] = (w J u - z J v, 0)`` (thesis eq. 2.8).

        With ``J`` the quarter turn ``(a, b) -> (-b, a)``: ``[xi, eta]_x = xi_y eta_w - eta_y xi_w``,
        ``[xi, eta]_y = eta_x xi_w - xi_x eta_w``.

        Parameters
        ----------
        xi, eta : array_like
            Twists ``(..., 3)``, real or complex (leading axes broadcast).

        Returns
        -------
        ndarray
            ``[xi, eta]``, ``(..., 3)``.

        Raises
        ------
        GroupError, GroupTypeError
            A bad shape or a non-numeric input.
        """
        xi, eta = _twists(xi, eta, 3, f"{self.name}.bracket")
        out = np.zeros(np.broadcast_shapes(xi.shape, eta.shape), dtype=np.result_type(xi, eta))
        out[..., 0] = xi[..., 1] * eta[..., 2] - eta[..., 1] * xi[..., 2]
        out[..., 1] = eta[..., 0] * xi[..., 2] - xi[..., 0] * eta[..., 2]
        return out

    def distance(self, g, h, *, rotation_weight=DEFAULT_ROTATION_WEIGHT):
        """Left-invariant distance, :func:`se2_distance` with ``angle_weight=rotation_weight`` (thesis eq. 3.2).

        Parameters
        ----------
        g, h : array_like
            Poses ``(..., 3)`` (leading axes broadcast).
        rotation_weight : float
            Weight of the rotation (default ``1/pi``).

        Returns
        -------
        ndarray
            Distances, shape ``broadcast(g batch, h batch)``.

        Raises
        ------
        GroupError, GroupTypeError
            As :func:`se2_distance`.
        """
        return se2_distance(g, h, angle_weight=rotation_weight)


#: Planar rigid motions (the default group of every stage).
SE2 = SE2Group()
