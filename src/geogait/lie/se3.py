"""SE(3), the spatial rigid motions: closed-form maps on arrays and the group object :data:`SE3`.

Conventions (DESIGN.md §2)
--------------------------
* **Shapes.** Every function is batched: batch/time axes come first and the
  group or algebra components come last; leading axes broadcast like NumPy
  arrays; outputs are ``float64`` arrays.
* **Poses** are homogeneous ``(..., 4, 4)`` matrices ``[[R, p], [0, 0, 0, 1]]``.
* **Twists** are ordered ``(v_x, v_y, v_z, w_x, w_y, w_z)`` (translation
  first, like SE(2)'s ``(v_x, v_y, omega)``), shape ``(..., 6)``.
  ``scipy.spatial.transform.RigidTransform`` orders its exponential
  coordinates rotation first (``[rx, ry, rz, vx, vy, vz]``): the same twist
  with its halves swapped gives the same matrix (the tests check both maps
  against it).
* :func:`se3_compose` is the matrix product; :func:`se3_product` /
  :func:`se3_cumprod` reduce along an axis with log-depth vectorised matrix
  products.
* **Errors.** Bad input raises :class:`~geogait.lie.base.GroupError` or
  :class:`~geogait.lie.base.GroupTypeError`, naming the function, the
  argument and the expected shape.

The exp/log maps use the Taylor-safe coefficients of :mod:`geogait.lie.taylor`.
:class:`SE3Group` (singleton :data:`SE3`) wraps the ``se3_*`` functions as a
:class:`~geogait.lie.base.LieGroup`, returning their results unchanged.
"""

from __future__ import annotations

import types

import numpy as np

from geogait.lie.base import (
    GroupError,
    _batch_shape,
    _TabulatedGroup,
    _twists,
    checked_array,
    time_axis,
)
from geogait.lie.taylor import _atanc, _cosc, _cotc, _sinc, _sinc3

__all__ = [
    "so3_hat",
    "se3_exp",
    "se3_log",
    "se3_compose",
    "se3_inverse",
    "se3_adjoint",
    "se3_product",
    "se3_cumprod",
    "SE3Group",
    "SE3",
    "SE3_ROTATION_ATOL",
]

#: Tolerance of :meth:`SE3Group.check_poses` on ``R^T R - I`` and on the bottom
#: row ``(0, 0, 0, 1)``: loose enough for rotations stored in single precision
#: (~1e-7 relative) or re-orthonormalised by a motion-capture system, tight
#: enough to reject matrices that are not rigid motions.
SE3_ROTATION_ATOL = 1e-5


# ---------------------------------------------------------------------------
# SE(3) maps on arrays
# ---------------------------------------------------------------------------


def so3_hat(w):
    """Skew matrices ``hat(w)`` (``hat(w) u = w x u``), ``(..., 3, 3)``, of vectors ``(..., 3)``.

    Parameters
    ----------
    w : ndarray
        Vectors ``(..., 3)`` (not checked: an internal building block).

    Returns
    -------
    ndarray
        ``hat(w)``, ``(..., 3, 3)``.
    """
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
    ``B = (1 - cos t)/t²``, ``C = (t - sin t)/t³``.
    ``scipy.spatial.transform.RigidTransform.from_exp_coords`` gives the same
    matrix for the coordinates ``(w, v)`` (rotation first).

    Parameters
    ----------
    xi : array_like
        Twists ``(..., 6)``, translation first.

    Returns
    -------
    ndarray
        Homogeneous matrices ``(..., 4, 4)``.

    Raises
    ------
    GroupError, GroupTypeError
        ``xi`` has the wrong shape or is not a real numeric array.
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

    The rotation vector ``w`` (``|w| ≤ pi``) comes from the unit quaternion
    (Shepperd's method) and ``v = (I - K/2 + D K²) p``, ``K = hat(w)``,
    ``D = (1 - (t/2) cot(t/2))/t²``, ``t = |w|`` (inverse left Jacobian). The
    bottom row is not checked; ``T[..., :3, :3]`` should be a rotation.

    Parameters
    ----------
    T : array_like
        Homogeneous matrices ``(..., 4, 4)``.

    Returns
    -------
    ndarray
        Twists ``(v, w)``, ``(..., 6)``.

    Raises
    ------
    GroupError, GroupTypeError
        ``T`` has the wrong shape or is not a real numeric array.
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

    Parameters
    ----------
    g, h : array_like
        Homogeneous matrices ``(..., 4, 4)``.

    Returns
    -------
    ndarray
        ``g @ h``.

    Raises
    ------
    GroupError, GroupTypeError
        A shape is wrong, the batch shapes do not broadcast, or an input is
        not numeric.
    """
    g = checked_array(g, "g", "se3_compose", (4, 4))
    h = checked_array(h, "h", "se3_compose", (4, 4))
    _batch_shape("se3_compose", g=g.shape[:-2], h=h.shape[:-2])
    return g @ h


def se3_inverse(g):
    """Group inverse ``[[Rᵀ, -Rᵀ p], [0, 1]]`` of homogeneous SE(3) matrices ``(..., 4, 4)``.

    Parameters
    ----------
    g : array_like
        Homogeneous matrices ``(..., 4, 4)``.

    Returns
    -------
    ndarray
        ``g⁻¹``, same shape.

    Raises
    ------
    GroupError, GroupTypeError
        ``g`` has the wrong shape or is not a real numeric array.
    """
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

    Parameters
    ----------
    g : array_like
        Homogeneous matrices ``(..., 4, 4)``.

    Returns
    -------
    ndarray
        ``Ad_g``, ``(..., 6, 6)``.

    Raises
    ------
    GroupError, GroupTypeError
        ``g`` has the wrong shape or is not a real numeric array.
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

    Log-depth vectorised scan (Hillis-Steele), the order of the factors kept.

    Parameters
    ----------
    steps : array_like
        Matrices ``(..., T, ..., 4, 4)``.
    axis : int
        The axis of ``steps`` to run along (not one of the two matrix axes).

    Returns
    -------
    ndarray
        The running products, same shape as ``steps``.

    Raises
    ------
    GroupError, GroupTypeError
        A bad shape or axis, or a non-numeric input.
    """
    steps = checked_array(steps, "steps", "se3_cumprod", (4, 4))
    ax = time_axis(steps, axis, "se3_cumprod", n_tail=2)
    out = _matcumprod_axis0(np.moveaxis(steps, ax, 0))
    return np.moveaxis(out, 0, ax)


def se3_product(steps, axis=0):
    """Total product ``s_0 · s_1 ··· s_{T-1}`` of SE(3) matrices along ``axis``.

    Equal (to rounding) to the last element of :func:`se3_cumprod`; the
    identity for ``T = 0``. Pairwise (tree) reduction.

    Parameters
    ----------
    steps : array_like
        Matrices ``(..., T, ..., 4, 4)``.
    axis : int
        The axis of ``steps`` to reduce (not one of the two matrix axes).

    Returns
    -------
    ndarray
        ``steps``'s shape with ``axis`` removed.

    Raises
    ------
    GroupError, GroupTypeError
        A bad shape or axis, or a non-numeric input.
    """
    steps = checked_array(steps, "steps", "se3_product", (4, 4))
    ax = time_axis(steps, axis, "se3_product", n_tail=2)
    moved = np.moveaxis(steps, ax, 0)
    if moved.shape[0] == 0:
        return np.broadcast_to(np.eye(4), moved.shape[1:]).copy()
    return _matprod_axis0(moved)


# ---------------------------------------------------------------------------
# the group object
# ---------------------------------------------------------------------------

class SE3Group(_TabulatedGroup):
    """Spatial rigid motions as homogeneous ``(..., 4, 4)`` matrices.

    Twists are ``(v_x, v_y, v_z, omega_x, omega_y, omega_z)`` (translation
    first, like SE(2)'s ``(v_x, v_y, omega)``; note that
    ``scipy.spatial.transform.RigidTransform`` orders its exponential
    coordinates rotation first). ``exp`` / ``log`` are
    :func:`se3_exp` / :func:`se3_log` (closed forms
    with Taylor-safe coefficients near zero rotation; log returns rotation
    angles ``|omega| <= pi``). Composition is the 4x4 matrix product
    (:func:`se3_compose`), exact in the bottom row and as accurate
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

        Parameters
        ----------
        g : array_like
            Homogeneous matrices ``(..., 4, 4)``.
        where : str
            The caller, for the message.

        Returns
        -------
        ndarray
            The poses as float64.

        Raises
        ------
        GroupError
            A bad shape, a non-finite entry, or a matrix that is not a rigid
            motion (naming its batch index and how far it is off).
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
        """Identity matrices of shape ``(*batch_shape, 4, 4)``.

        Parameters
        ----------
        batch_shape : tuple of int
            Leading shape (default ``()``).

        Returns
        -------
        ndarray
            ``eye(4)`` for every batch element.
        """
        return np.broadcast_to(np.eye(4), tuple(batch_shape) + (4, 4)).copy()

    def translation(self, g):
        """The translations ``p = T[..., :3, 3]`` of poses, in the world (or parent) frame.

        Parameters
        ----------
        g : array_like
            Homogeneous matrices ``(..., 4, 4)``, rigid motions.

        Returns
        -------
        ndarray
            ``(..., 3)``.

        Raises
        ------
        GroupError
            As :meth:`check_poses`.
        """
        return self.check_poses(g, f"{self.name}.translation")[..., :3, 3]

    def bracket(self, xi, eta):
        """``[(v, w), (u, z)] = (w x u - z x v, w x z)`` (translation first, as the twists).

        Parameters
        ----------
        xi, eta : array_like
            Twists ``(..., 6)``, real or complex (leading axes broadcast).

        Returns
        -------
        ndarray
            ``[xi, eta]``, ``(..., 6)``.

        Raises
        ------
        GroupError, GroupTypeError
            A bad shape or a non-numeric input.
        """
        xi, eta = _twists(xi, eta, 6, f"{self.name}.bracket")
        v, w, u, z = xi[..., :3], xi[..., 3:], eta[..., :3], eta[..., 3:]
        return np.concatenate([np.cross(w, u) - np.cross(z, v), np.cross(w, z)], axis=-1)

    _maps = types.MappingProxyType(dict(
        exp=se3_exp, log=se3_log, compose=se3_compose, inverse=se3_inverse,
        adjoint=se3_adjoint, product=se3_product, cumprod=se3_cumprod))


#: Spatial rigid motions, 4x4 homogeneous matrices.
SE3 = SE3Group()
