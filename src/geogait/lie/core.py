"""Lie-group functions for planar (SE(2)) and spatial (SE(3)) rigid motions.

Conventions (see DESIGN.md §2)
------------------------------
* **Shapes.** Every function is batched: batch/time axes come first and the
  group or algebra components come last. Any leading shape is accepted and
  leading axes broadcast like NumPy arrays. Inputs may be any real array-like;
  outputs are ``float64`` arrays.
* **SE(2) poses** ``g = (x, y, theta)``, shape ``(..., 3)``, stand for the
  homogeneous matrix ``[[cos θ, -sin θ, x], [sin θ, cos θ, y], [0, 0, 1]]``.
  Angles returned by this module are wrapped into ``[-pi, pi)``.
* **SE(2) twists** ``xi = (v_x, v_y, omega)``, shape ``(..., 3)``, are body
  velocities ``g⁻¹ġ``, i.e. the algebra element
  ``[[0, -omega, v_x], [omega, 0, v_y], [0, 0, 0]]``.
* **Composition** ``g · h`` expresses ``h`` in the frame of ``g``:
  ``p = p_g + R(θ_g) p_h``, ``θ = θ_g + θ_h``. Running products of body-frame
  steps (``se2_cumprod``) therefore reconstruct a trajectory from its body
  velocities: ``g_k = exp(ξ_0 Δt) ··· exp(ξ_k Δt)``.
* **SE(3) twists** are ordered ``(v_x, v_y, v_z, w_x, w_y, w_z)``
  (translation first), shape ``(..., 6)``; SE(3) elements are homogeneous
  ``(..., 4, 4)`` matrices. (``scipy.spatial.transform.RigidTransform`` orders
  its exponential coordinates rotation first.)
  ``se3_compose`` is the matrix product; ``se3_product`` / ``se3_cumprod``
  reduce along an axis with log-depth vectorised matrix products.
* **Errors.** Bad input raises :class:`GroupError` (a
  :class:`~geogait.errors.GeogaitError` and :class:`ValueError`) or
  :class:`GroupTypeError` (also a :class:`TypeError`), naming the function,
  the argument and the expected shape. :mod:`geogait.lie.groups` wraps these
  functions as group objects and shares their input checks
  (:func:`checked_array`, :func:`time_axis`, :func:`checked_weight`).

Numerics
--------
The closed-form exp/log maps contain the coefficient functions
``sin t / t``, ``(1 - cos t) / t²``, ``(t - sin t) / t³`` and
``(1 - (t/2) cot(t/2)) / t²``. Each is evaluated from its Taylor series below a
switch point (``1e-4`` for the first, ``1`` for the two that suffer from
cancellation, with enough terms for ~1e-16 relative truncation error) and from
the direct formula above it, so the maps are smooth and accurate to about one
rounding error near the identity, including at exactly zero rotation.
``(1 - cos t)`` is always computed as ``2 sin²(t/2)`` to avoid cancellation.
"""

from __future__ import annotations

import math
import operator

import numpy as np

from geogait.errors import GeogaitError

__all__ = [
    "GroupError",
    "GroupTypeError",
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
    "se3_exp",
    "se3_log",
    "se3_compose",
    "se3_inverse",
    "se3_adjoint",
    "se3_product",
    "se3_cumprod",
    "so3_hat",
    "checked_array",
    "time_axis",
    "checked_weight",
]

_TWO_PI = 2.0 * math.pi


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

    The one shape check of every group map (here and in
    :mod:`geogait.lie.groups`): raises :class:`GroupTypeError` for non-numeric
    input and :class:`GroupError` naming ``where``, ``name``, the expected
    and the actual shape. Finiteness is not checked (the maps propagate NaN).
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


# ---------------------------------------------------------------------------
# Taylor-safe coefficient functions
# ---------------------------------------------------------------------------


def _horner(t2: np.ndarray, coeffs: tuple[float, ...]) -> np.ndarray:
    out = np.full_like(t2, coeffs[-1])
    for c in coeffs[-2::-1]:
        out = out * t2 + c
    return out


def _series_or_direct(t, threshold, coeffs, direct):
    """``sum_k coeffs[k] t^(2k)`` where ``|t| < threshold``, else ``direct(t)``."""
    t = np.asarray(t, dtype=np.float64)
    small = np.abs(t) < threshold
    t_safe = np.where(small, 2.0 * threshold, t)  # keeps `direct` warning-free
    return np.where(small, _horner(t * t, coeffs), direct(t_safe))


_SINC = (1.0, -1.0 / 6.0, 1.0 / 120.0)
# (t - sin t)/t^3 = sum_k (-1)^k t^(2k) / (2k+3)!
_SINC3 = tuple((-1.0) ** k / math.factorial(2 * k + 3) for k in range(8))
# (1 - (t/2)cot(t/2))/t^2 = sum_{n>=1} |B_2n| t^(2n-2) / (2n)!
_ABS_BERNOULLI = (
    (1, 6), (1, 30), (1, 42), (1, 30), (5, 66), (691, 2730), (7, 6),
    (3617, 510), (43867, 798), (174611, 330), (854513, 138),
    (236364091, 2730),
)
_COTC = tuple(
    num / den / math.factorial(2 * n)
    for n, (num, den) in enumerate(_ABS_BERNOULLI, start=1)
)
_ATANC = (1.0, -1.0 / 3.0, 1.0 / 5.0)


def _sinc(t):
    """``sin(t)/t``."""
    return _series_or_direct(t, 1e-4, _SINC, lambda s: np.sin(s) / s)


def _cosc(t):
    """``(1 - cos t)/t² = ½ (sin(t/2)/(t/2))²`` (exact identity, no cancellation)."""
    return 0.5 * _sinc(0.5 * np.asarray(t, dtype=np.float64)) ** 2


def _sinc3(t):
    """``(t - sin t)/t³``."""
    return _series_or_direct(t, 1.0, _SINC3, lambda s: (s - np.sin(s)) / s**3)


def _cotc(t):
    """``(1 - (t/2) cot(t/2))/t²`` (finite for ``|t| < 2 pi``)."""
    return _series_or_direct(
        t, 1.0, _COTC, lambda s: (1.0 - 0.5 * s / np.tan(0.5 * s)) / (s * s)
    )


def _atanc(x):
    """``atan(x)/x``."""
    return _series_or_direct(x, 1e-4, _ATANC, lambda s: np.arctan(s) / s)


# ---------------------------------------------------------------------------
# angles
# ---------------------------------------------------------------------------


def wrap_angle(theta):
    """Wrap angles (radians) into ``[-pi, pi)``.

    ``theta - 2 pi floor((theta + pi) / (2 pi))``; angles already in range are
    returned unchanged (bit for bit), so tiny angles keep full precision.
    Non-finite input gives NaN.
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
# SE(2)
# ---------------------------------------------------------------------------


def _stack3(x, y, th):
    return np.stack(np.broadcast_arrays(x, y, th), axis=-1)


def se2_exp(xi):
    """Group exponential of body twists ``xi = (v_x, v_y, omega)``, ``(..., 3)``.

    ``theta = wrap(omega)`` and ``p = V(omega) v`` with
    ``V = [[a, -b], [b, a]]``, ``a = sin(ω)/ω``, ``b = (1 - cos ω)/ω``
    (``a -> 1``, ``b -> 0`` as ``ω -> 0``). Returns poses ``(..., 3)``.
    """
    xi = checked_array(xi, "xi", "se2_exp", (3,))
    vx, vy, w = xi[..., 0], xi[..., 1], xi[..., 2]
    a = _sinc(w)
    b = w * _cosc(w)
    return _stack3(a * vx - b * vy, b * vx + a * vy, wrap_angle(w))


def se2_log(g):
    """Group logarithm of poses ``g = (x, y, theta)``: the twist ``xi`` with
    ``se2_exp(xi) == g`` and ``omega = wrap(theta)`` in ``[-pi, pi)``.

    ``v = V(ω)⁻¹ p`` with ``V⁻¹ = [[c, ω/2], [-ω/2, c]]``,
    ``c = (ω/2) cot(ω/2)``. Returns twists ``(..., 3)``.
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
    """
    g = checked_array(g, "g", "se2_compose", (3,))
    h = checked_array(h, "h", "se2_compose", (3,))
    _batch_shape("se2_compose", g=g.shape[:-1], h=h.shape[:-1])
    return _compose(g, h)


def se2_inverse(g):
    """Group inverse of poses ``(..., 3)``: ``(-R(θ)ᵀ p, wrap(-θ))``."""
    g = checked_array(g, "g", "se2_inverse", (3,))
    return _inverse(g)


def se2_adjoint(g):
    """Adjoint matrices ``Ad_g``, shape ``(..., 3, 3)``, of poses ``(..., 3)``.

    ``Ad_g ξ`` is the twist of ``g exp(ξ) g⁻¹``;
    ``Ad_g = [[R(θ), (p_y, -p_x)ᵀ], [0, 0, 1]]``.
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
    """Homogeneous matrices ``[[R(θ), p], [0, 0, 1]]``, ``(..., 3, 3)``, of poses."""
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
    """
    m = checked_array(m, "m", "se2_from_matrix", (3, 3))
    th = wrap_angle(np.arctan2(m[..., 1, 0], m[..., 0, 0]))
    return _stack3(m[..., 0, 2], m[..., 1, 2], th)


def time_axis(steps: np.ndarray, axis, where: str, n_tail: int = 1) -> int:
    """Validate the product axis ``axis`` of ``steps`` (last ``n_tail`` axes are components).

    Returns the axis as a non-negative index. Raises :class:`GroupTypeError`
    for a non-integer and :class:`GroupError` for an axis out of range or on
    the components. Shared by the ``*_product`` / ``*_cumprod`` functions and
    :mod:`geogait.lie.groups`.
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

    ``steps`` has shape ``(..., T, ..., 3)`` (pose components last; ``axis``
    indexes ``steps`` and may not be the component axis). Closed form, no
    loop: ``θ_k = Σ_{j≤k} θ_j`` and ``p_k = Σ_{j≤k} R(θ_{j-1}) p_j`` (with
    ``θ_{-1} = 0``), both by cumulative sums. Returns the same shape.
    """
    steps = checked_array(steps, "steps", "se2_cumprod", (3,))
    ax = time_axis(steps, axis, "se2_cumprod")
    out = _cumprod_axis0(np.moveaxis(steps, ax, 0))
    return np.moveaxis(out, 0, ax)


def se2_product(steps, axis=0):
    """Total product ``s_0 · s_1 ··· s_{T-1}`` of poses along ``axis``.

    Equal to the last element of :func:`se2_cumprod`; the identity for
    ``T = 0``. Returns ``steps``'s shape with ``axis`` removed.
    """
    steps = checked_array(steps, "steps", "se2_product", (3,))
    ax = time_axis(steps, axis, "se2_product")
    moved = np.moveaxis(steps, ax, 0)
    if moved.shape[0] == 0:
        return np.zeros(moved.shape[1:])
    return _cumprod_axis0(moved)[-1]


def checked_weight(weight, name: str, where: str) -> np.ndarray:
    """``weight`` as float64, checked finite and non-negative (a distance's rotation weight)."""
    w = _as_float(weight, name, where)
    if not np.all(np.isfinite(w) & (w >= 0)):
        raise GroupError(
            f"{where}: {name} must be finite and non-negative, got {weight!r}; the "
            f"default 1/pi weighs half a turn (pi rad) like one body length"
        )
    return w


def se2_distance(g, h, *, angle_weight=1.0 / math.pi):
    """Left-invariant distance between poses ``g`` and ``h``, ``(..., 3)``.

    ``d = ‖(v_x, v_y, angle_weight · ω)‖`` with ``(v_x, v_y, ω) =
    se2_log(g⁻¹ · h)``. The default weight ``1/pi`` makes half a turn
    (``pi`` rad) count like one body length. ``d(k g, k h) = d(g, h)``.
    Returns shape ``broadcast(g.shape[:-1], h.shape[:-1])``.
    """
    func = "se2_distance"
    g = checked_array(g, "g", func, (3,))
    h = checked_array(h, "h", func, (3,))
    _batch_shape(func, g=g.shape[:-1], h=h.shape[:-1])
    aw = checked_weight(angle_weight, "angle_weight", func)
    xi = se2_log(_compose(_inverse(g), h))
    return np.hypot(np.hypot(xi[..., 0], xi[..., 1]), aw * xi[..., 2])


# ---------------------------------------------------------------------------
# SE(3)
# ---------------------------------------------------------------------------


def so3_hat(w):
    """Skew matrices ``hat(w)`` (``hat(w) u = w x u``), ``(..., 3, 3)``, of vectors ``(..., 3)``."""
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1] = -w[..., 2]
    out[..., 0, 2] = w[..., 1]
    out[..., 1, 0] = w[..., 2]
    out[..., 1, 2] = -w[..., 0]
    out[..., 2, 0] = -w[..., 1]
    out[..., 2, 1] = w[..., 0]
    return out


def _norm3(w):
    # hypot avoids under/overflow of the squared norm
    return np.hypot(np.hypot(w[..., 0], w[..., 1]), w[..., 2])


def se3_exp(xi):
    """Group exponential of SE(3) twists ``(v_x, v_y, v_z, w_x, w_y, w_z)``.

    With ``K = hat(w)`` and ``t = |w|``: ``R = I + A K + B K²`` (Rodrigues) and
    ``p = (I + B K + C K²) v`` (left Jacobian), where ``A = sin t / t``,
    ``B = (1 - cos t)/t²``, ``C = (t - sin t)/t³``. Returns ``(..., 4, 4)``.
    """
    xi = checked_array(xi, "xi", "se3_exp", (6,))
    v, w = xi[..., :3], xi[..., 3:]
    t = _norm3(w)
    K = so3_hat(w)
    K2 = K @ K
    A = _sinc(t)[..., None, None]
    B = _cosc(t)[..., None, None]
    C = _sinc3(t)[..., None, None]
    eye = np.eye(3)
    R = eye + A * K + B * K2
    V = eye + B * K + C * K2
    out = np.zeros(xi.shape[:-1] + (4, 4))
    out[..., :3, :3] = R
    out[..., :3, 3] = (V @ v[..., None])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def _so3_log(R):
    """Rotation vectors (``|w| ≤ pi``) of rotation matrices ``(..., 3, 3)``.

    Via the unit quaternion (Shepperd's method: the component of largest
    magnitude is taken from the diagonal, the others from off-diagonal sums),
    so it is well conditioned everywhere including near ``pi``. Returns
    ``(w, t)`` with ``t = |w|``.
    """
    def r(i, j):
        return R[..., i, j]

    tr = r(0, 0) + r(1, 1) + r(2, 2)
    d0, d1, d2 = r(2, 1) - r(1, 2), r(0, 2) - r(2, 0), r(1, 0) - r(0, 1)
    s01, s02, s12 = r(0, 1) + r(1, 0), r(0, 2) + r(2, 0), r(1, 2) + r(2, 1)
    # N = 4 q qᵀ for q = (q_w, q_x, q_y, q_z)
    N = np.stack(
        [
            np.stack([1.0 + tr, d0, d1, d2], axis=-1),
            np.stack([d0, 1.0 + 2.0 * r(0, 0) - tr, s01, s02], axis=-1),
            np.stack([d1, s01, 1.0 + 2.0 * r(1, 1) - tr, s12], axis=-1),
            np.stack([d2, s02, s12, 1.0 + 2.0 * r(2, 2) - tr], axis=-1),
        ],
        axis=-2,
    )
    diag = np.stack([tr, r(0, 0), r(1, 1), r(2, 2)], axis=-1)
    k = np.argmax(diag, axis=-1)[..., None, None]
    row = np.take_along_axis(N, k, axis=-2)[..., 0, :]
    nkk = np.take_along_axis(row, k[..., 0], axis=-1)
    # N_kk = 4 q_k^2 >= 1 for a rotation; the floor only guards garbage input
    q = row / (2.0 * np.sqrt(np.maximum(nkk, np.finfo(np.float64).tiny)))
    q = np.where(q[..., :1] < 0.0, -q, q)
    qw, qv = q[..., 0], q[..., 1:]
    n = _norm3(qv)
    # 2 atan2(n, qw) / n, Taylor-safe as n -> 0 (there qw -> 1); with n < qw
    # the ratio is 2 atan(x)/x / qw, x = n/qw < 1, otherwise n is not small.
    small = n < qw
    qw_s = np.where(small, qw, 1.0)
    n_s = np.where(small, 1.0, n)
    ratio = np.where(
        small,
        2.0 * _atanc(np.where(small, n, 0.0) / qw_s) / qw_s,
        2.0 * np.arctan2(n, qw) / n_s,
    )
    t = 2.0 * np.arctan2(n, qw)
    return ratio[..., None] * qv, t


def se3_log(T):
    """Group logarithm of homogeneous SE(3) matrices ``(..., 4, 4)``.

    Returns twists ``(v, w)``, ``(..., 6)``, with rotation angle ``|w| ≤ pi``
    and ``v = (I - K/2 + D K²) p``, ``K = hat(w)``,
    ``D = (1 - (t/2) cot(t/2))/t²``, ``t = |w|`` (inverse left Jacobian). The
    bottom row is not checked; ``T[..., :3, :3]`` should be a rotation.
    """
    T = checked_array(T, "T", "se3_log", (4, 4))
    w, t = _so3_log(T[..., :3, :3])
    p = T[..., :3, 3]
    K = so3_hat(w)
    D = _cotc(t)[..., None, None]
    Vinv = np.eye(3) - 0.5 * K + D * (K @ K)
    v = (Vinv @ p[..., None])[..., 0]
    return np.concatenate([v, w], axis=-1)


def se3_compose(g, h):
    """Group product ``g · h`` of homogeneous SE(3) matrices ``(..., 4, 4)`` (matrix product).

    The bottom row of the result is exactly ``(0, 0, 0, 1)`` when the inputs'
    are; leading axes broadcast.
    """
    g = checked_array(g, "g", "se3_compose", (4, 4))
    h = checked_array(h, "h", "se3_compose", (4, 4))
    _batch_shape("se3_compose", g=g.shape[:-2], h=h.shape[:-2])
    return g @ h


def se3_inverse(g):
    """Group inverse ``[[Rᵀ, -Rᵀ p], [0, 1]]`` of homogeneous SE(3) matrices ``(..., 4, 4)``."""
    g = checked_array(g, "g", "se3_inverse", (4, 4))
    Rt = np.swapaxes(g[..., :3, :3], -1, -2)
    out = np.zeros(g.shape)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -(Rt @ g[..., :3, 3:4])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def se3_adjoint(g):
    """Adjoint matrices ``(..., 6, 6)`` of SE(3) poses, for twists ordered ``(v, w)``.

    ``Ad_g = [[R, hat(p) R], [0, R]]``: ``Ad_g ξ`` is the twist of
    ``g exp(ξ) g⁻¹``.
    """
    g = checked_array(g, "g", "se3_adjoint", (4, 4))
    R = g[..., :3, :3]
    out = np.zeros(g.shape[:-2] + (6, 6))
    out[..., :3, :3] = R
    out[..., 3:, 3:] = R
    out[..., :3, 3:] = so3_hat(g[..., :3, 3]) @ R
    return out


def _matprod_axis0(m):
    """Ordered matrix product ``m_0 m_1 ··· m_{T-1}`` along axis 0, ``T >= 1``.

    Pairwise (tree) reduction: ``ceil(log2 T)`` vectorised matmuls instead of
    ``T - 1`` sequential ones; the order of the factors is kept.
    """
    while m.shape[0] > 1:
        n = m.shape[0]
        paired = m[0:n - 1:2] @ m[1:n:2]
        m = np.concatenate([paired, m[n - 1:]], axis=0) if n % 2 else paired
    return m[0]


def _matcumprod_axis0(m):
    """Running matrix products along axis 0 (Hillis-Steele inclusive scan).

    After the pass with offset ``d``, ``out[k]`` is the product of the
    ``min(2d, k+1)`` factors ending at ``k``; ``ceil(log2 T)`` passes.
    """
    out = np.array(m, dtype=np.float64, copy=True)
    d = 1
    while d < out.shape[0]:
        out[d:] = out[:-d] @ out[d:]
        d *= 2
    return out


def se3_cumprod(steps, axis=0):
    """Running products ``s_0 · s_1 ··· s_k`` of SE(3) matrices along ``axis``.

    ``steps`` has shape ``(..., T, ..., 4, 4)``; ``axis`` may not be one of
    the two matrix axes. Log-depth vectorised scan. Returns the same shape.
    """
    steps = checked_array(steps, "steps", "se3_cumprod", (4, 4))
    ax = time_axis(steps, axis, "se3_cumprod", n_tail=2)
    out = _matcumprod_axis0(np.moveaxis(steps, ax, 0))
    return np.moveaxis(out, 0, ax)


def se3_product(steps, axis=0):
    """Total product ``s_0 · s_1 ··· s_{T-1}`` of SE(3) matrices along ``axis``.

    Equal (to rounding) to the last element of :func:`se3_cumprod`; the
    identity for ``T = 0``. Returns ``steps``'s shape with ``axis`` removed.
    """
    steps = checked_array(steps, "steps", "se3_product", (4, 4))
    ax = time_axis(steps, axis, "se3_product", n_tail=2)
    moved = np.moveaxis(steps, ax, 0)
    if moved.shape[0] == 0:
        return np.broadcast_to(np.eye(4), moved.shape[1:]).copy()
    return _matprod_axis0(moved)
