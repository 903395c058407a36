"""Numerical differentiation of sampled data: shape velocities, accelerations and body velocities.

Strategies are small objects (:class:`CentralDifference`,
:class:`SavitzkyGolay`) that can also be named by a string (``"central"``,
``"savgol"``) wherever a differentiation method is accepted;
:func:`differentiate` (``order=1`` or ``2``) and
:func:`body_velocity_from_poses` expose them for plain arrays, and
:class:`~geogait.data.trajectory.Trajectory` computes its derivatives with
them once, on construction.

Numerical differentiation
-------------------------
Measured data is sampled at times that are rarely exactly uniform (dropped
frames, jittery time stamps), is noisy, and has orientations that wrap. Two
strategies are provided; both are small objects (:class:`CentralDifference`,
:class:`SavitzkyGolay`) that can also be named by a string (``"central"``,
``"savgol"``) wherever a differentiation method is accepted.

``"central"`` (default): second-order finite differences that are valid for
non-uniform spacing. With steps ``h0 = t_k - t_{k-1}`` and ``h1 = t_{k+1} - t_k``
the interior derivative is the three-point formula for unequal steps (the
derivative at ``t_k`` of the parabola through the three samples)::

    y'_k = -h1/(h0 (h0+h1)) y_{k-1} + (h1-h0)/(h0 h1) y_k + h0/(h1 (h0+h1)) y_{k+1}

and the two end samples use the second-order one-sided three-point formulas
(derivative of the same parabola at its first or last node). These are
exactly the formulas of :func:`numpy.gradient` with ``edge_order=2``, which
computes them. It is exact for quadratics on any grid, has an ``O(h^2)``
error for smooth data, adds no lag and needs no parameters, which is why it
is the default for clean (simulated or well-filtered) data. It amplifies
noise of size ``sigma`` to roughly ``sigma / h``. Second derivatives use the
second derivative of the same parabola in the interior (exact for
quadratics; second order on uniform grids, first order where consecutive
steps differ by O(h)) and of the cubic through the first / last four samples
at the ends (second order on any grid); noise grows like ``sigma / h^2``.

Body velocities from poses respect the group: a world-frame derivative of
``(x, y, theta)`` would need unwrapping and a rotation, and is not exact even
for motion along a circle. Instead the one-step relative motions are taken
through the group logarithm (``group.log``; SE(2): ``se2_log``),

    c_j = log(g_j^-1 g_{j+1}) / (t_{j+1} - t_j),

which is the *exact* constant twist that carries ``g_j`` to ``g_{j+1}``. By
the Magnus (BCH) expansion ``c_j`` equals the true body velocity at the mid
point ``(t_j + t_{j+1}) / 2`` up to ``O(h^2)``. The body velocity at sample
``k`` is the linear interpolation of the two adjacent mid-point values,
``xi_k = (h1 c_{k-1} + h0 c_k) / (h0 + h1)`` (at the two ends: the linear
extrapolation from the first or last two mid points). The result is

* exact, to rounding, for constant-twist motion ``g(t) = g0 exp(t xi)``,
  however many times ``theta`` wraps;
* second-order accurate for smooth motion on uniform *and* non-uniform grids,
  including the end samples. (The two-step log
  ``se2_log(g_{k-1}^-1 g_{k+1}) / (t_{k+1} - t_{k-1})`` agrees with this to
  ``O(h^2)`` on uniform grids, but is only first order where the steps are
  unequal; the mid-point form needs each *single* step to rotate by less
  than half a turn rather than each pair of steps.)

Requirement: the body must turn by less than pi radians between consecutive
samples; otherwise no method can tell a wrap from fast rotation. On R^k the
log is the identity and this is the second-order derivative of ``g`` on the
one-step differences; on SE(3) the same construction holds with 6 twist
components.

``"savgol"``: the Savitzky-Golay filter (:func:`scipy.signal.savgol_filter`
with ``deriv=1``): a least-squares polynomial of degree ``polyorder`` over a
sliding ``window`` of samples, differentiated at the centre; ends use a fit to
the first/last window. It averages over the window, so it is much less
sensitive to measurement noise than three-point differences, at the price of
smoothing away features shorter than the window. It requires uniform
sampling (checked to a relative tolerance ``uniform_rtol``; resample with
:func:`numpy.interp` first, or use ``"central"``). Second derivatives use
``deriv=2`` (``polyorder >= 2``). Body velocities: on SE(2) the world-frame
``(x, y, unwrapped theta)`` are smoothed and differentiated, and the world
velocity is rotated into the body frame with the smoothed heading; on R^k
the poses are smoothed and differentiated directly; SE(3) is refused (use
"""

from __future__ import annotations

import dataclasses
import types
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from scipy.signal import savgol_filter

from geogait.errors import InputTypeError, refuse_unknown
from geogait.data.checks import (
    TrajectoryError,
    _check_finite,
    _check_min_samples,
    _check_pose_values,
    _check_time,
    _float_array,
    _pose_array,
    _resolve_group,
    check_uniform_step,
)
from geogait.lie.groups import SE2, LieGroup, Translations

__all__ = [
    "Differentiation",
    "CentralDifference",
    "SavitzkyGolay",
    "DIFFERENTIATION_METHODS",
    "get_differentiation",
    "differentiate",
    "body_velocity_from_poses",
]

# --------------------------------------------------------------------------

def _cubic_second_derivative_weights(tn: np.ndarray, t0: float) -> np.ndarray:
    """Weights ``w`` (4,) with ``y''(t0) = w @ y(tn)`` for the cubic through four nodes ``tn``.

    The Lagrange basis polynomial of node ``j`` is
    ``prod_{l != j} (t - t_l) / (t_j - t_l)``; its second derivative is
    ``2 sum_{l != j} (t - t_l) / prod_{l != j} (t_j - t_l)``. Exact for cubics.
    """
    w = np.empty(4)
    for j in range(4):  # the four stencil nodes, not samples
        others = np.delete(tn, j)
        w[j] = 2.0 * np.sum(t0 - others) / np.prod(tn[j] - others)
    return w


class Differentiation(ABC):
    """Strategy that differentiates sampled data along its first (time) axis.

    Subclasses set :attr:`name` and implement :meth:`derivative` and
    :meth:`body_velocity`; :meth:`second_derivative` has a generic default
    (the derivative of the derivative) that strategies override with a
    direct formula. All receive validated input (``t`` 1-D, finite, strictly
    increasing, at least :attr:`min_samples` samples; data finite and of
    matching length; poses of the group's shape); checks that depend on the
    strategy (uniform sampling, window length) are the strategy's own.
    """

    #: Registry name, stored by :meth:`~geogait.data.trajectory.Trajectory.save_npz`.
    name: ClassVar[str] = ""

    @property
    def min_samples(self) -> int:
        """Fewest samples this strategy can differentiate."""
        return 3

    @abstractmethod
    def derivative(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``dy/dt`` of ``y`` (T, ...) sampled at ``t`` (T,); same shape as ``y``.

        Parameters
        ----------
        t : ndarray, shape (T,)
            Validated sample times (s).
        y : ndarray, shape (T, ...)
            Validated samples.

        Returns
        -------
        ndarray, same shape as ``y``
        """

    def second_derivative(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``d^2y/dt^2`` of ``y`` (T, ...); same shape as ``y``.

        Default: :meth:`derivative` applied twice (its accuracy and noise
        amplification compound); the built-in strategies override it.

        Parameters
        ----------
        t : ndarray, shape (T,)
            Validated sample times (s).
        y : ndarray, shape (T, ...)
            Validated samples.

        Returns
        -------
        ndarray, same shape as ``y``
        """
        return self.derivative(t, self.derivative(t, y))

    @abstractmethod
    def body_velocity(self, t: np.ndarray, g: np.ndarray, group: LieGroup = SE2) -> np.ndarray:
        """Body velocity ``g^-1 g-dot`` (T, group.dim) of world poses ``g`` (T, *group.pose_shape).

        ``group`` is always passed (as a keyword); a strategy that supports
        only some groups raises :class:`TrajectoryError` for the others.

        Parameters
        ----------
        t : ndarray, shape (T,)
            Validated sample times (s).
        g : ndarray, shape (T, *group.pose_shape)
            Validated world-frame poses.
        group : LieGroup
            The group of the poses.

        Returns
        -------
        ndarray, shape (T, group.dim)
        """

    def options(self) -> dict[str, Any]:
        """Keyword arguments that rebuild this strategy (JSON-serialisable)."""
        if dataclasses.is_dataclass(self):
            return dataclasses.asdict(self)
        return {}


@dataclass(frozen=True)
class CentralDifference(Differentiation):
    """Second-order differences for non-uniform grids (see the module docstring).

    First derivative: the three-point formula for unequal steps in the
    interior and second-order one-sided formulas at the two ends; this is
    exactly :func:`numpy.gradient` with ``edge_order=2`` (the same formulas,
    bit-identical results), which is therefore used. Body velocities: one-step
    group logs interpolated to the samples. Second derivative: see
    :meth:`second_derivative`. No parameters.
    """

    name: ClassVar[str] = "central"

    def derivative(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Three-point first derivative for unequal steps, second-order one-sided ends (:func:`numpy.gradient`).

        Parameters
        ----------
        t : ndarray, shape (T,)
            Validated sample times (s).
        y : ndarray, shape (T, ...)
            Validated samples.

        Returns
        -------
        ndarray, same shape as ``y``
        """
        return np.gradient(np.asarray(y, dtype=float), t, axis=0, edge_order=2)

    def second_derivative(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Three-point second derivative for unequal steps; four-point ends.

        Interior (steps ``h0 = t_k - t_{k-1}``, ``h1 = t_{k+1} - t_k``), the
        second derivative of the parabola through the three samples::

            y''_k = 2 (h1 y_{k-1} - (h0 + h1) y_k + h0 y_{k+1}) / (h0 h1 (h0 + h1))

        exact for quadratics on any grid; its error is
        ``(h1 - h0) y'''/3 + O(h^2)``: second order on uniform (and smoothly
        graded) grids, first order where consecutive steps differ by O(h)
        (jittered time stamps). The two end samples use the second derivative
        of the cubic through the first (last) four samples, which is second
        order on any grid (exact for cubics). Needs four samples; with three,
        all samples get the parabola's constant second derivative (first
        order at the ends).

        Parameters
        ----------
        t : ndarray, shape (T,)
            Validated sample times (s).
        y : ndarray, shape (T, ...)
            Validated samples.

        Returns
        -------
        ndarray, same shape as ``y``
        """
        y = np.asarray(y, dtype=float)
        bshape = (-1,) + (1,) * (y.ndim - 1)  # broadcast (T,) weights over (T, ...)
        h = np.diff(t)
        h0, h1 = h[:-1].reshape(bshape), h[1:].reshape(bshape)
        d = np.empty_like(y)
        d[1:-1] = 2.0 * (h1 * y[:-2] - (h0 + h1) * y[1:-1] + h0 * y[2:]) / (h0 * h1 * (h0 + h1))
        if t.shape[0] < 4:
            d[0], d[-1] = d[1], d[-2]
            return d
        d[0] = np.tensordot(_cubic_second_derivative_weights(t[:4], t[0]), y[:4], axes=(0, 0))
        d[-1] = np.tensordot(_cubic_second_derivative_weights(t[-4:], t[-1]), y[-4:],
                             axes=(0, 0))
        return d

    def body_velocity(self, t: np.ndarray, g: np.ndarray, group: LieGroup = SE2) -> np.ndarray:
        """One-step group logs ``log(g_j^-1 g_{j+1}) / h_j``, linearly interpolated to the samples.

        Parameters
        ----------
        t : ndarray, shape (T,)
            Validated sample times (s).
        g : ndarray, shape (T, *group.pose_shape)
            Validated world-frame poses.
        group : LieGroup
            The group of the poses.

        Returns
        -------
        ndarray, shape (T, group.dim)
        """
        h = np.diff(t)
        # exact constant twist over each step, ~ xi at the step's mid point
        c = group.log(group.between(g[:-1], g[1:])) / h[:, None]
        xi = np.empty((t.shape[0], group.dim))
        h0, h1 = h[:-1, None], h[1:, None]
        xi[1:-1] = (h1 * c[:-1] + h0 * c[1:]) / (h0 + h1)
        a, b = h[0], h[1]
        xi[0] = ((2 * a + b) * c[0] - a * c[1]) / (a + b)
        a, b = h[-2], h[-1]
        xi[-1] = ((a + 2 * b) * c[-1] - b * c[-2]) / (a + b)
        return xi


@dataclass(frozen=True)
class SavitzkyGolay(Differentiation):
    """Savitzky-Golay smoothing derivative for noisy, uniformly sampled data.

    Parameters
    ----------
    window : int
        Odd number of samples in each local fit (default 11). Longer windows
        suppress more noise and smooth away more of the signal.
    polyorder : int
        Degree of the local polynomial, ``1 <= polyorder < window``
        (default 3).
    uniform_rtol : float
        Largest accepted relative deviation of any time step from the mean
        step (default 1e-6).
    """

    window: int = 11
    polyorder: int = 3
    uniform_rtol: float = 1e-6

    name: ClassVar[str] = "savgol"

    def __post_init__(self) -> None:
        for key in ("window", "polyorder"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise TrajectoryError(
                    f"SavitzkyGolay: {key} must be an integer, got {value!r}"
                )
            object.__setattr__(self, key, int(value))
        if self.window < 3 or self.window % 2 == 0:
            raise TrajectoryError(
                f"SavitzkyGolay: window must be an odd number of samples >= 3, "
                f"got {self.window}; try window={max(3, self.window + 1)}"
            )
        if not 1 <= self.polyorder < self.window:
            raise TrajectoryError(
                f"SavitzkyGolay: polyorder must satisfy 1 <= polyorder < window "
                f"(= {self.window}), got {self.polyorder}"
            )
        rtol = float(self.uniform_rtol)
        if not (np.isfinite(rtol) and rtol >= 0):
            raise TrajectoryError(
                f"SavitzkyGolay: uniform_rtol must be a finite number >= 0, "
                f"got {self.uniform_rtol!r}"
            )
        object.__setattr__(self, "uniform_rtol", rtol)

    @property
    def min_samples(self) -> int:
        return max(3, self.window)

    def _uniform_step(self, t: np.ndarray) -> float:
        if t.shape[0] < self.window:
            raise TrajectoryError(
                f"SavitzkyGolay: the window of {self.window} samples is longer than "
                f"the data ({t.shape[0]} samples); pass a smaller window or use "
                f"method='central'"
            )
        return check_uniform_step(
            t, self.uniform_rtol, "SavitzkyGolay: savgol differentiation",
            fix="resample onto a uniform grid (numpy.interp), raise uniform_rtol, or use "
                "method='central'", rtol_name="uniform_rtol")

    def _filter(self, y: np.ndarray, deriv: int, dt: float) -> np.ndarray:
        return savgol_filter(y, self.window, self.polyorder, deriv=deriv, delta=dt,
                             axis=0, mode="interp")

    def derivative(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``deriv=1`` of the local polynomial (uniform sampling only).

        Parameters
        ----------
        t : ndarray, shape (T,)
            Validated sample times (s).
        y : ndarray, shape (T, ...)
            Validated samples.

        Returns
        -------
        ndarray, same shape as ``y``
        """
        dt = self._uniform_step(t)
        return self._filter(np.asarray(y, dtype=float), 1, dt)

    def second_derivative(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``deriv=2`` of the local polynomial; needs ``polyorder >= 2``.

        Parameters
        ----------
        t : ndarray, shape (T,)
            Validated sample times (s).
        y : ndarray, shape (T, ...)
            Validated samples.

        Returns
        -------
        ndarray, same shape as ``y``
        """
        dt = self._uniform_step(t)
        if self.polyorder < 2:
            raise TrajectoryError(
                f"SavitzkyGolay: second derivatives need polyorder >= 2, got "
                f"polyorder={self.polyorder} (a local line has no curvature); use "
                f"SavitzkyGolay(window={self.window}, polyorder=3) or method='central'"
            )
        return self._filter(np.asarray(y, dtype=float), 2, dt)

    def body_velocity(self, t: np.ndarray, g: np.ndarray, group: LieGroup = SE2) -> np.ndarray:
        """SE(2): rotate the smoothed world velocity into the smoothed heading's frame;
        R^k: smooth and differentiate ``g`` directly. Other groups are refused.

        Parameters
        ----------
        t : ndarray, shape (T,)
            Validated sample times (s).
        g : ndarray, shape (T, *group.pose_shape)
            Validated world-frame poses.
        group : LieGroup
            The group of the poses.

        Returns
        -------
        ndarray, shape (T, group.dim)
        """
        if isinstance(group, Translations):
            return self.derivative(t, g)
        if group != SE2:
            raise TrajectoryError(
                f"SavitzkyGolay: savgol body velocities are implemented for SE2 and R^k "
                f"only, not for {group.name}; use differentiation='central' (one-step "
                f"group logs), or smooth the poses before building the Trajectory"
            )
        dt = self._uniform_step(t)
        world = np.column_stack([g[:, 0], g[:, 1], np.unwrap(g[:, 2])])
        rate = self._filter(world, 1, dt)
        heading = self._filter(world[:, 2], 0, dt)
        c, s = np.cos(heading), np.sin(heading)
        return np.column_stack([c * rate[:, 0] + s * rate[:, 1],
                                -s * rate[:, 0] + c * rate[:, 1],
                                rate[:, 2]])


#: Differentiation strategies by name (read-only).
DIFFERENTIATION_METHODS = types.MappingProxyType({
    CentralDifference.name: CentralDifference,
    SavitzkyGolay.name: SavitzkyGolay,
})


def get_differentiation(method: str | Differentiation = "central",
                        **options: Any) -> Differentiation:
    """Resolve a method name (plus its options) or a strategy object.

    ``get_differentiation("savgol", window=21)`` returns
    ``SavitzkyGolay(window=21)``; a :class:`Differentiation` instance is
    returned as it is (options are then not allowed).

    Parameters
    ----------
    method : str or Differentiation
        A name of :data:`DIFFERENTIATION_METHODS` or a strategy object.
    **options
        The named method's options (its dataclass fields).

    Returns
    -------
    Differentiation
        The strategy.

    Raises
    ------
    UnknownOptionError
        An option the method does not take (also a :class:`TypeError`).
    InputTypeError
        ``method`` is neither a name nor a strategy, or options come with a
        strategy object (also a :class:`TypeError`).
    TrajectoryError
        An unknown method name.
    """
    if isinstance(method, Differentiation):
        if options:
            raise InputTypeError(
                f"options {sorted(options)} cannot be combined with a "
                f"{type(method).__name__} instance; set them on the instance instead"
            )
        return method
    if not isinstance(method, str):
        raise InputTypeError(
            f"differentiation method must be a name ({', '.join(map(repr, DIFFERENTIATION_METHODS))}) "
            f"or a Differentiation instance, got {type(method).__name__}"
        )
    cls = DIFFERENTIATION_METHODS.get(method)
    if cls is None:
        raise TrajectoryError(
            f"unknown differentiation method {method!r}; choose one of "
            f"{', '.join(map(repr, DIFFERENTIATION_METHODS))} or pass a "
            f"Differentiation instance"
        )
    refuse_unknown(f"differentiation method {method!r}", options, [f.name for f in dataclasses.fields(cls)])
    return cls(**options)


def differentiate(t, y, method: str | Differentiation = "central", *, order: int = 1,
                  **options: Any) -> np.ndarray:
    """Time derivative (first or second) of sampled data along axis 0.

    Parameters
    ----------
    t : array_like, shape (T,)
        Strictly increasing sample times.
    y : array_like, shape (T, ...)
        Samples; any trailing shape.
    method : {"central", "savgol"} or Differentiation
        See the module docstring. ``"savgol"`` needs uniform sampling.
    order : {1, 2}
        1 for ``dy/dt`` (default), 2 for ``d^2y/dt^2``
        (:meth:`Differentiation.second_derivative`).
    **options
        Options of the named method, e.g. ``window=21, polyorder=3``.

    Returns
    -------
    ndarray, same shape as ``y``.

    Raises
    ------
    TrajectoryError
        Times not 1-D, finite and strictly increasing, ``y`` of the wrong
        length or not finite, too few samples for the method, or ``order``
        not 1 or 2.
    UnknownOptionError
        An option the method does not take.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> bool(np.allclose(differentiate(t, t ** 2), 2 * t))
    True
    """
    where = "differentiate"
    if isinstance(order, bool) or order not in (1, 2):
        raise TrajectoryError(
            f"{where}: order must be 1 (first derivative) or 2 (second derivative), got "
            f"{order!r}"
        )
    strategy = get_differentiation(method, **options)
    t = _float_array("t", t, where)
    _check_time(t, where)
    y = _float_array("y", y, where)
    if y.ndim == 0 or y.shape[0] != t.shape[0]:
        raise TrajectoryError(
            f"{where}: y must have one row per time sample, shape ({t.shape[0]}, ...), "
            f"got shape {y.shape}"
        )
    _check_finite("y", y, where)
    _check_min_samples(t.shape[0], strategy.min_samples, where,
                       f"for the {type(strategy).__name__} method",
                       "use more samples or a method that needs fewer (e.g. a smaller window)")
    if order == 2:
        return strategy.second_derivative(t, y)
    return strategy.derivative(t, y)


def body_velocity_from_poses(t, g, method: str | Differentiation = "central", *,
                             group: LieGroup | str | dict = SE2,
                             **options: Any) -> np.ndarray:
    """Body velocities ``xi = g^-1 g-dot`` (T, group.dim) of world poses ``g``.

    ``g`` has shape (T, *group.pose_shape): for SE(2) (default) rows
    ``(x, y, theta)`` (``theta`` may be wrapped), for R^k ``(T, k)`` (R^1 also
    ``(T,)``), for SE(3) ``(T, 4, 4)`` homogeneous matrices. ``group`` is a
    :class:`~geogait.lie.groups.LieGroup` or anything
    :func:`~geogait.lie.groups.get_group` accepts. See the module docstring for
    the methods.

    Parameters
    ----------
    t : array_like, shape (T,)
        Strictly increasing sample times (s).
    g : array_like, shape (T, *group.pose_shape)
        World-frame poses.
    method : {"central", "savgol"} or Differentiation
        As in :func:`differentiate`.
    group : LieGroup, str or dict
        The group of the poses (default SE(2)).
    **options
        Options of the named method.

    Returns
    -------
    ndarray, shape (T, group.dim)
        Body velocities, components ``group.velocity_names``.

    Raises
    ------
    TrajectoryError
        Bad times, poses of the wrong shape, not finite or not on the group,
        too few samples, or a method that does not support the group.
    UnknownOptionError
        An option the method does not take.
    """
    where = "body_velocity_from_poses"
    grp = _resolve_group(group, where)
    strategy = get_differentiation(method, **options)
    t = _float_array("t", t, where)
    _check_time(t, where)
    g = _pose_array(g, grp, where)
    if g.shape[0] != t.shape[0]:
        raise TrajectoryError(
            f"{where}: g must have one pose per time stamp ({t.shape[0]}), got "
            f"{g.shape[0]} poses"
        )
    _check_pose_values(g, grp, where)
    _check_min_samples(t.shape[0], strategy.min_samples, where,
                       f"for the {type(strategy).__name__} method",
                       "use more samples or a method that needs fewer (e.g. a smaller window)")
    return strategy.body_velocity(t, g, group=grp)

