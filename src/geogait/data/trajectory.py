"""Recorded trials: the :class:`Trajectory` container, its numerical derivatives and file I/O.

A :class:`Trajectory` is one recorded trial, as a simulator, a robot or a
motion-capture system delivers it:

* ``t`` (T,) sample times in seconds, strictly increasing (not necessarily
  uniformly spaced);
* ``r`` (T, n) shape variables (joint angles in radians, ...);
* ``g`` (T, *group.pose_shape) world-frame body poses on the trial's Lie
  group (:mod:`geogait.lie.groups`; keyword ``group``, default SE(2)): for SE(2)
  ``(T, 3)`` as ``(x, y, theta)`` (body lengths, radians; ``theta`` may be
  wrapped to ``[-pi, pi)`` or unwrapped), for R^k ``(T, k)`` (the 1-D
  swimmers of thesis §4.1 use R^1), for SE(3) ``(T, 4, 4)`` homogeneous
  matrices;
* ``cost_rate`` (T,) or ``None``: an instantaneous cost such as dissipated or
  electrical power;
* ``commanded`` (T, n_u) or ``None`` and ``actuated`` (n,) bool or ``None``:
  the commanded set-points of the actuated joints, recorded by the trial
  source next to the measured shape, and which joints are actuated (None:
  all); passive joints follow their own dynamics (thesis §4.1).

On construction it validates the data once and computes, once, the shape
velocities ``rdot`` (T, n) and the body velocities ``body_velocity``
(T, group.dim), ``xi = g^-1 g-dot`` in the body frame (SE(2):
``(v_x, v_y, omega)``, DESIGN.md §2). The shape accelerations ``rddot``
(T, n), needed by the perturbed-Stokes regressors of thesis §4.2, are
computed on first access and cached.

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
``"central"``).

:func:`differentiate` (``order=1`` or ``2``) and
:func:`body_velocity_from_poses` expose both strategies for plain arrays.

Files: :meth:`Trajectory.save_npz` / :meth:`Trajectory.load_npz` keep every
field (format version 2; version-1 files read as SE(2)); CSV keeps the SE(2)
format ``t,x,y,theta,<shapes>[,cost]`` and adds ``cmd_<shape name>`` columns
for commanded set-points; R^k trials use the group's pose names; SE(3)
trials are npz only.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
import os
import re
import types
import zipfile
import zlib
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar, Sequence

import numpy as np
from scipy.signal import savgol_filter

from geogait.errors import GeogaitError
from geogait.data.fileio import atomic_writer, check_numpy_file, check_text_file
from geogait.lie.groups import SE2, GroupError, GroupTypeError, LieGroup, Translations, get_group

__all__ = [
    "MIN_SAMPLES",
    "COMMANDED_PREFIX",
    "INTERPOLATED_COLUMN",
    "MAX_CSV_LINE_CHARS",
    "MAX_CSV_FIELD_CHARS",
    "TrajectoryError",
    "Trajectory",
    "Differentiation",
    "CentralDifference",
    "SavitzkyGolay",
    "DIFFERENTIATION_METHODS",
    "get_differentiation",
    "differentiate",
    "body_velocity_from_poses",
    "joint_mask",
    "check_uniform_step",
]

#: Fewest samples a :class:`Trajectory` accepts. The second-order one-sided
#: end formulas need three samples; five guarantees that the interior
#: (central) estimates are not outnumbered by end estimates and rejects
#: trials that are obviously truncated. Strategies may need more (the
#: Savitzky-Golay filter needs at least ``window`` samples).
MIN_SAMPLES = 5

#: Version 2 adds the group (JSON of ``LieGroup.to_dict``), ``commanded`` and
#: ``actuated``; version-1 files are read as SE(2) with neither.
_NPZ_FORMAT_VERSION = 2
#: Prefix of the CSV columns holding commanded set-points: ``cmd_<shape name>``.
COMMANDED_PREFIX = "cmd_"
#: CSV column of the samples filled in across a gap (0 measured, 1 filled in; :attr:`Trajectory.interpolated`).
INTERPOLATED_COLUMN = "interpolated"


class TrajectoryError(GeogaitError, ValueError):
    """Invalid trajectory data (or a differentiation method unfit for it).

    Subclasses :class:`~geogait.errors.GeogaitError` and :class:`ValueError`,
    so ``except ValueError`` also catches it.
    Messages name the array or file, the offending sample, column, line or
    value, and how to fix it.
    """


# --------------------------------------------------------------------------
# validation helpers (shared by Trajectory, differentiate and from_csv)
# --------------------------------------------------------------------------

def _float_array(name: str, value: Any, where: str) -> np.ndarray:
    """Copy ``value`` into a new float array, or raise a TrajectoryError."""
    if np.iscomplexobj(value):
        raise TrajectoryError(
            f"{where}: {name} is complex; pass real values (e.g. {name}.real)"
        )
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TrajectoryError(
            f"{where}: {name} cannot be converted to an array of floats ({exc}); "
            f"pass a numeric array"
        ) from None


def _describe_nonfinite(v: float) -> str:
    return "a NaN" if np.isnan(v) else f"an infinite value ({float(v)!r})"


def _check_finite(name: str, arr: np.ndarray, where: str,
                  columns: Sequence[str] | None = None) -> None:
    """Raise naming the first (in sample order) NaN or inf of ``arr``."""
    bad = ~np.isfinite(arr)
    if not bad.any():
        return
    idx = tuple(int(i) for i in np.argwhere(bad)[0])
    msg = f"{where}: {name} has {_describe_nonfinite(arr[idx])} at sample {idx[0]}"
    if len(idx) == 2:
        col = f"column {idx[1]}"
        if columns is not None:
            col += f" ({columns[idx[1]]})"
        msg += f", {col}"
    elif len(idx) > 2:
        msg += f", component {idx[1:]}"
    raise TrajectoryError(
        msg + "; remove or interpolate missing samples before building a Trajectory"
    )


def _check_time(t: np.ndarray, where: str) -> None:
    """``t`` must be 1-D, finite and strictly increasing."""
    if t.ndim != 1:
        raise TrajectoryError(
            f"{where}: t must be 1-D with one time stamp per sample, got shape {t.shape}"
        )
    _check_finite("t", t, where)
    bad = np.flatnonzero(~(np.diff(t) > 0))
    if bad.size:
        k = int(bad[0]) + 1
        raise TrajectoryError(
            f"{where}: time is not strictly increasing at sample {k} "
            f"(t[{k - 1}] = {float(t[k - 1])!r}, t[{k}] = {float(t[k])!r}); sort the samples by "
            f"time and drop duplicated time stamps"
        )


def _check_min_samples(n: int, needed: int, where: str, why: str,
                       fix: str = "use a longer recording") -> None:
    if n < needed:
        raise TrajectoryError(
            f"{where}: too few samples: got {n}, need at least {needed} ({why}); {fix}"
        )



def joint_mask(value: Any, n: int | None, *, what: str = "actuated", where: str = "joint_mask",
               item: str = "joint") -> np.ndarray:
    """``value`` as a new (n,) bool mask: None (all True), a bool mask, or indices of the True entries.

    The one parser of joint roles (which joints are actuated) and parameter
    masks in geogait. Indices are integers in ``[-n, n)`` (negative ones count
    from the end), each at most once; an empty sequence selects nothing.
    ``n=None`` means the mask itself fixes the number of entries: only a 1-D
    bool mask is accepted then (indices cannot say how many entries there
    are). Callers that need at least one True check that themselves.
    ``what``, ``where`` and ``item`` name the argument, the caller and one
    entry in the :class:`TrajectoryError` messages.
    """
    if value is None:
        if n is None:
            raise TrajectoryError(f"{where}: {what} must be a bool mask with one flag per {item}, got None")
        return np.ones(n, dtype=bool)
    a = np.asarray(value)
    if a.dtype == bool:
        if a.ndim != 1 or (n is not None and a.shape != (n,)):
            shown = "(n,)" if n is None else f"(n,) = ({n},)"
            raise TrajectoryError(
                f"{where}: {what} must have shape {shown}, one flag per {item}, got a bool array "
                f"of shape {a.shape}"
            )
        return a.copy()
    if n is None:
        raise TrajectoryError(
            f"{where}: {what} must be a 1-D bool mask with one flag per {item}, got {value!r}; "
            f"pass e.g. np.array([True, False, ...])"
        )
    if a.ndim != 1 or (a.size and not np.issubdtype(a.dtype, np.integer)):
        raise TrajectoryError(
            f"{where}: {what} must be a boolean mask of shape ({n},), one flag per {item}, or "
            f"integer indices of the selected {item}s, got {value!r}; pass e.g. "
            f"np.array([True, False, ...]) with {n} entries"
        )
    idx = a.astype(int)
    if np.any((idx < -n) | (idx >= n)) or np.unique(idx % n if n else idx).size != idx.size:
        hint = ("; for 0/1 flags pass a bool array (np.array(..., dtype=bool))"
                if idx.size == n and np.isin(idx, (0, 1)).all() else "")
        raise TrajectoryError(
            f"{where}: {what} indices {idx.tolist()} must be distinct {item}s of the {n}, "
            f"in [0, {n}) (or [-{n}, 0) counting from the end){hint}"
        )
    mask = np.zeros(n, dtype=bool)
    mask[idx] = True
    return mask


def check_uniform_step(t: np.ndarray, rtol: float, where: str, *,
                       fix: str = "resample onto a uniform grid (numpy.interp)",
                       rtol_name: str = "rtol") -> float:
    """Mean step of the increasing times ``t`` (T >= 2) when every step is within ``rtol`` of it.

    Otherwise raises :class:`TrajectoryError` naming the first step that
    deviates by more than ``rtol`` times the mean step. ``where`` (what needs
    the uniform grid) starts the message and ``fix`` ends it.
    """
    dt = (t[-1] - t[0]) / (t.shape[0] - 1)
    off = np.abs(np.diff(t) - dt)
    bad = np.flatnonzero(off > rtol * dt)
    if bad.size:
        k = int(bad[0])
        raise TrajectoryError(
            f"{where} requires uniform sampling, but the step from sample {k} to {k + 1} is "
            f"{float(t[k + 1] - t[k])!r} while the mean step is {float(dt)!r} (relative deviation "
            f"{float(off[k] / dt):.3g} > {rtol_name}={rtol:g}); {fix}"
        )
    return float(dt)

# --------------------------------------------------------------------------
# differentiation strategies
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

    #: Registry name, stored by :meth:`Trajectory.save_npz`.
    name: ClassVar[str] = ""

    @property
    def min_samples(self) -> int:
        """Fewest samples this strategy can differentiate."""
        return 3

    @abstractmethod
    def derivative(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``dy/dt`` of ``y`` (T, ...) sampled at ``t`` (T,); same shape as ``y``."""

    def second_derivative(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``d^2y/dt^2`` of ``y`` (T, ...); same shape as ``y``.

        Default: :meth:`derivative` applied twice (its accuracy and noise
        amplification compound); the built-in strategies override it.
        """
        return self.derivative(t, self.derivative(t, y))

    @abstractmethod
    def body_velocity(self, t: np.ndarray, g: np.ndarray, group: LieGroup = SE2) -> np.ndarray:
        """Body velocity ``g^-1 g-dot`` (T, group.dim) of world poses ``g`` (T, *group.pose_shape).

        ``group`` is always passed (as a keyword); a strategy that supports
        only some groups raises :class:`TrajectoryError` for the others.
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
        dt = self._uniform_step(t)
        return self._filter(np.asarray(y, dtype=float), 1, dt)

    def second_derivative(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``deriv=2`` of the local polynomial; needs ``polyorder >= 2``."""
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
        R^k: smooth and differentiate ``g`` directly. Other groups are refused."""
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
    returned as it is (options are then not allowed). Unknown option names
    raise :class:`TypeError`, unknown method names :class:`TrajectoryError`.
    """
    if isinstance(method, Differentiation):
        if options:
            raise TypeError(
                f"options {sorted(options)} cannot be combined with a "
                f"{type(method).__name__} instance; set them on the instance instead"
            )
        return method
    if not isinstance(method, str):
        raise TypeError(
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
    accepted = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(options) - set(accepted))
    if unknown:
        raise TypeError(
            f"differentiation method {method!r} got unknown option(s) {unknown}; "
            f"accepted options: {accepted if accepted else 'none'}"
        )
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


def _resolve_group(group: Any, where: str) -> LieGroup:
    try:
        return get_group(group)
    except GroupError as exc:
        raise TrajectoryError(f"{where}: group: {exc}") from None


def _pose_array(g: Any, group: LieGroup, where: str) -> np.ndarray:
    """``g`` as float poses of shape (T, *group.pose_shape) (values not checked).

    R^1 poses may also be given as (n,). SE(2) keeps its historical
    messages (``one (x, y, theta) pose per sample``).
    """
    g = _float_array("g", g, where)
    if group.pose_shape == (1,) and g.ndim == 1:
        g = g[:, None]
    if g.shape[1:] != group.pose_shape or g.ndim != 1 + group.pose_ndim:
        if group == SE2:
            desc = "one (x, y, theta) pose per sample"
        elif group.pose_names is not None:
            desc = f"one ({', '.join(group.pose_names)}) pose per sample"
        else:
            desc = f"one {' x '.join(map(str, group.pose_shape))} {group.name} pose per sample"
        shown = ", ".join(["T", *map(str, group.pose_shape)])
        extra = " (or (T,))" if group.pose_shape == (1,) else ""
        raise TrajectoryError(
            f"{where}: g must have shape ({shown}){extra}, {desc} of group {group.name}, "
            f"got shape {g.shape}"
            + ("" if group != SE2 or g.ndim != 1 else
               "; for poses on the line pass group='R1'")
        )
    return g


def _check_pose_values(g: np.ndarray, group: LieGroup, where: str) -> None:
    """Poses finite (naming sample and column) and valid for ``group`` (SE(3): rigid)."""
    _check_finite("g", g, where, group.pose_names)
    if group != SE2 and not isinstance(group, Translations):
        try:
            group.check_poses(g, f"{where}: g")
        except GroupError as exc:
            raise TrajectoryError(str(exc)) from None


def body_velocity_from_poses(t, g, method: str | Differentiation = "central", *,
                             group: LieGroup | str | dict = SE2,
                             **options: Any) -> np.ndarray:
    """Body velocities ``xi = g^-1 g-dot`` (T, group.dim) of world poses ``g``.

    ``g`` has shape (T, *group.pose_shape): for SE(2) (default) rows
    ``(x, y, theta)`` (``theta`` may be wrapped), for R^k ``(T, k)`` (R^1 also
    ``(T,)``), for SE(3) ``(T, 4, 4)`` homogeneous matrices. ``group`` is a
    :class:`~geogait.lie.groups.LieGroup` or anything
    :func:`~geogait.lie.groups.get_group` accepts. See the module docstring for
    the methods; other arguments as in :func:`differentiate`.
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


# --------------------------------------------------------------------------
# the Trajectory
# --------------------------------------------------------------------------

def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def _commanded_array(commanded: Any, actuated: np.ndarray | None, n: int,
                     where: str) -> np.ndarray | None:
    """``commanded`` as float (T, n_u), one column per actuated joint (values not checked)."""
    if commanded is None:
        return None
    n_u = n if actuated is None else int(actuated.sum())
    c = _float_array("commanded", commanded, where)
    if c.ndim == 1 and n_u == 1:
        c = c[:, None]
    if c.ndim != 2 or c.shape[1] != n_u:
        joints = ("every joint is actuated (actuated=None)" if actuated is None else
                  f"actuated joints {np.flatnonzero(actuated).tolist()}")
        raise TrajectoryError(
            f"{where}: commanded must have shape (T, n_u) = (T, {n_u}), one column per "
            f"actuated joint ({joints}), got shape {c.shape}; fix commanded or the actuated "
            f"mask"
        )
    return c


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One recorded trial with validated data and its derivatives.

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times in seconds, strictly increasing (need not be uniform).
    r : array_like, shape (T, n) or (T,)
        Shape variables; a 1-D array is one shape variable and becomes (T, 1).
    g : array_like, shape (T, *group.pose_shape)
        World-frame poses. SE(2) (default): ``(T, 3)`` as ``(x, y, theta)``,
        ``theta`` may be wrapped; R^k: ``(T, k)`` (R^1 also ``(T,)``); SE(3):
        ``(T, 4, 4)`` homogeneous matrices.
    cost_rate : array_like, shape (T,), optional
        Instantaneous cost (e.g. dissipated or electrical power).
    differentiation : str or Differentiation
        How ``rdot``, ``rddot`` and ``body_velocity`` are computed:
        ``"central"`` (default), ``"savgol"`` or a strategy object such as
        ``SavitzkyGolay(window=21)``. Stored as the resolved object.
    group : LieGroup, str or dict, keyword-only
        The group the body moves on (default :data:`geogait.lie.groups.SE2`);
        anything :func:`geogait.lie.groups.get_group` accepts. Stored as the
        resolved object.
    commanded : array_like, shape (T, n_u), optional, keyword-only
        Commanded set-points of the actuated joints, in the order of their
        columns in ``r`` (``n_u`` = number of actuated joints; ``(T,)`` when
        ``n_u = 1``), recorded by the trial source next to the measured shape.
    actuated : array_like of bool, shape (n,), or indices, optional, keyword-only
        Which shape variables are actuated joints (the others are passive),
        as a bool mask or the indices of the actuated ones (:func:`joint_mask`);
        stored as a read-only bool mask. None means every joint is actuated.
    interpolated : array_like of bool, shape (T,), optional, keyword-only
        Samples that were filled in across a short gap of the recording
        (:mod:`geogait.data.recording`) rather than measured; model fits leave
        them out (:func:`geogait.models.fitting.fit_models`), the phase estimator
        uses them to bridge the gap. None means every sample was measured.

    Attributes
    ----------
    rdot : ndarray, shape (T, n)
        Shape velocities.
    rddot : ndarray, shape (T, n)
        Shape accelerations, from the strategy's
        :meth:`Differentiation.second_derivative`; computed on first access
        and cached (read-only).
    body_velocity : ndarray, shape (T, group.dim)
        ``xi = g^-1 g-dot`` in the body frame, components
        ``group.velocity_names`` (SE(2): ``(v_x, v_y, omega)``).

    All arrays are private, read-only float copies, and the object is frozen.
    At least :data:`MIN_SAMPLES` samples are required. Equality is identity
    (compare the arrays to compare data). Slicing ``traj[a:b]`` or
    ``traj.slice(a, b)`` returns a new Trajectory whose derivatives are
    recomputed from the retained samples.
    """

    t: np.ndarray
    r: np.ndarray
    g: np.ndarray
    cost_rate: np.ndarray | None = None
    differentiation: Differentiation | str = "central"
    _: dataclasses.KW_ONLY
    group: LieGroup | str | dict = SE2
    commanded: np.ndarray | None = None
    actuated: np.ndarray | None = None
    interpolated: np.ndarray | None = None
    rdot: np.ndarray = field(init=False, repr=False)
    body_velocity: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        where = "Trajectory"
        strategy = get_differentiation(self.differentiation)
        group = _resolve_group(self.group, where)

        t = _float_array("t", self.t, where)
        if t.ndim != 1:
            raise TrajectoryError(
                f"{where}: t must be 1-D with one time stamp per sample, got shape {t.shape}"
            )
        r = _float_array("r", self.r, where)
        if r.ndim == 1:
            r = r[:, None]
        if r.ndim != 2 or r.shape[1] == 0:
            raise TrajectoryError(
                f"{where}: r must have shape (T, n) with n >= 1 shape variables "
                f"(or (T,) for one), got shape {r.shape}"
            )
        g = _pose_array(self.g, group, where)
        cost = None
        if self.cost_rate is not None:
            cost = _float_array("cost_rate", self.cost_rate, where)
            if cost.ndim == 2 and cost.shape[1] == 1:
                cost = cost[:, 0]
            if cost.ndim != 1:
                raise TrajectoryError(
                    f"{where}: cost_rate must have shape (T,), got shape {cost.shape}"
                )
        actuated = (None if self.actuated is None else
                    _readonly(joint_mask(self.actuated, r.shape[1], what="actuated", where=where)))
        commanded = _commanded_array(self.commanded, actuated, r.shape[1], where)
        interpolated = None
        if self.interpolated is not None:
            interpolated = np.asarray(self.interpolated)
            if interpolated.ndim != 1 or interpolated.dtype.kind not in "biu" or (
                    interpolated.dtype.kind != "b" and not np.isin(interpolated, (0, 1)).all()):
                raise TrajectoryError(f"{where}: interpolated must be a (T,) bool mask (or 0/1), got "
                                      f"dtype {interpolated.dtype} and shape {interpolated.shape}")
            interpolated = interpolated.astype(bool)

        lengths = {"t": t.shape[0], "r": r.shape[0], "g": g.shape[0]}
        if cost is not None:
            lengths["cost_rate"] = cost.shape[0]
        if commanded is not None:
            lengths["commanded"] = commanded.shape[0]
        if interpolated is not None:
            lengths["interpolated"] = interpolated.shape[0]
        if len(set(lengths.values())) > 1:
            listed = ", ".join(f"{k} has {v}" for k, v in lengths.items())
            raise TrajectoryError(
                f"{where}: arrays have different numbers of samples ({listed}); every "
                f"array needs exactly one row per time stamp in t"
            )
        _check_min_samples(t.shape[0], max(MIN_SAMPLES, strategy.min_samples), where,
                           f"MIN_SAMPLES = {MIN_SAMPLES}"
                           + (f"; {type(strategy).__name__} needs {strategy.min_samples}"
                              if strategy.min_samples > MIN_SAMPLES else ""),
                           "use a longer recording"
                           + (" or a differentiation method that needs fewer samples"
                              if strategy.min_samples > MIN_SAMPLES else ""))
        _check_finite("t", t, where)
        _check_finite("r", r, where)
        _check_pose_values(g, group, where)
        if cost is not None:
            _check_finite("cost_rate", cost, where)
        if commanded is not None:
            _check_finite("commanded", commanded, where)
        _check_time(t, where)

        set_ = object.__setattr__
        set_(self, "differentiation", strategy)
        set_(self, "group", group)
        set_(self, "t", _readonly(t))
        set_(self, "r", _readonly(r))
        set_(self, "g", _readonly(g))
        set_(self, "cost_rate", None if cost is None else _readonly(cost))
        set_(self, "commanded", None if commanded is None else _readonly(commanded))
        set_(self, "actuated", actuated)
        set_(self, "interpolated", None if interpolated is None or not interpolated.any() else _readonly(interpolated))
        # absurd but finite values (1e306) overflow their derivative to inf without a NumPy warning: a
        # Trajectory is a container, and geogait.data.sanity.check_trajectory names such a cell
        with np.errstate(over="ignore", invalid="ignore"):
            set_(self, "rdot", _readonly(np.asarray(strategy.derivative(t, r), dtype=float)))
            set_(self, "body_velocity",
                 _readonly(np.asarray(strategy.body_velocity(t, g, group=group), dtype=float)))

    # ---- derived quantities ----------------------------------------------

    @functools.cached_property
    def rddot(self) -> np.ndarray:
        """Shape accelerations (T, n): the strategy's second derivative of ``r`` (cached)."""
        return _readonly(np.asarray(self.differentiation.second_derivative(self.t, self.r),
                                    dtype=float))

    @property
    def actuated_mask(self) -> np.ndarray:
        """Read-only bool (n,): which shape variables are actuated (all if ``actuated`` is None)."""
        if self.actuated is None:
            return _readonly(np.ones(self.shape_dim, dtype=bool))
        return self.actuated

    @property
    def passive_mask(self) -> np.ndarray:
        """Read-only bool (n,): the passive (unactuated) shape variables."""
        return _readonly(~self.actuated_mask)

    @property
    def measured_mask(self) -> np.ndarray:
        """Read-only bool (T,): the samples that were measured, not filled in across a gap."""
        if self.interpolated is None:
            return _readonly(np.ones(self.n_samples, dtype=bool))
        return _readonly(~self.interpolated)

    @property
    def n_actuated(self) -> int:
        """Number of actuated joints ``n_u`` (columns of ``commanded``)."""
        return int(self.actuated_mask.sum())

    # ---- basic properties ------------------------------------------------

    @property
    def n_samples(self) -> int:
        """Number of samples T."""
        return int(self.t.shape[0])

    @property
    def shape_dim(self) -> int:
        """Number of shape variables n."""
        return int(self.r.shape[1])

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]`` in seconds."""
        return float(self.t[-1] - self.t[0])

    def __len__(self) -> int:
        return self.n_samples

    def __repr__(self) -> str:
        return (f"Trajectory(n_samples={self.n_samples}, shape_dim={self.shape_dim}, "
                f"t=[{self.t[0]:g}, {self.t[-1]:g}], "
                f"cost_rate={'yes' if self.cost_rate is not None else 'None'}, "
                f"differentiation={self.differentiation!r}"
                + ("" if self.group == SE2 else f", group={self.group.name}")
                + ("" if self.actuated is None else f", n_actuated={self.n_actuated}")
                + ("" if self.commanded is None else ", commanded=yes")
                + ("" if self.interpolated is None else f", interpolated={int(self.interpolated.sum())}")
                + ")")

    # ---- sample ranges ---------------------------------------------------

    def __getitem__(self, key: slice) -> Trajectory:
        if not isinstance(key, slice):
            raise TypeError(
                f"Trajectory indices must be slices of samples such as traj[10:200], "
                f"got {type(key).__name__}; for a single sample use traj.t[k], "
                f"traj.r[k], traj.g[k]"
            )
        return Trajectory(
            t=self.t[key], r=self.r[key], g=self.g[key],
            cost_rate=None if self.cost_rate is None else self.cost_rate[key],
            differentiation=self.differentiation, group=self.group,
            commanded=None if self.commanded is None else self.commanded[key],
            actuated=self.actuated,
            interpolated=None if self.interpolated is None else self.interpolated[key],
        )

    def slice(self, start: int | None = None, stop: int | None = None) -> Trajectory:
        """Samples ``start`` (inclusive) to ``stop`` (exclusive) as a new Trajectory.

        Indices follow Python slicing (negative counts from the end, ``None``
        is open). Derivatives are recomputed from the retained samples.
        """
        return self[start:stop]

    # ---- npz -------------------------------------------------------------

    def save_npz(self, path: str | os.PathLike) -> None:
        """Write to ``path`` exactly (no ``.npz`` suffix is added).

        Stores ``t``, ``r``, ``g``, ``cost_rate``, ``commanded`` and
        ``actuated`` (each if set), the group (JSON of
        :meth:`~geogait.lie.groups.LieGroup.to_dict`) and the differentiation
        method's name and options (format version 2); :meth:`load_npz`
        restores the same values bit for bit. Only plain arrays and strings
        are written, so the file loads with ``allow_pickle=False``.
        """
        arrays = {
            "t": self.t, "r": self.r, "g": self.g,
            "group": np.array(json.dumps(self.group.to_dict(), sort_keys=True)),
            "differentiation": np.array(self.differentiation.name),
            "differentiation_options": np.array(
                json.dumps(self.differentiation.options(), sort_keys=True)),
            "format_version": np.array(_NPZ_FORMAT_VERSION),
        }
        if self.cost_rate is not None:
            arrays["cost_rate"] = self.cost_rate
        if self.commanded is not None:
            arrays["commanded"] = self.commanded
        if self.actuated is not None:
            arrays["actuated"] = self.actuated
        if self.interpolated is not None:
            arrays["interpolated"] = self.interpolated
        with atomic_writer(path, "wb") as fh:  # an interrupted save leaves any old file intact
            np.savez(fh, **arrays)

    @classmethod
    def load_npz(cls, path: str | os.PathLike, *,
                 differentiation: str | Differentiation | None = None) -> Trajectory:
        """Read a file written by :meth:`save_npz` (never unpickles anything).

        ``differentiation`` overrides the stored method (needed for custom
        strategies, which are not in :data:`DIFFERENTIATION_METHODS`).
        Version-1 files (written before groups existed) are read as SE(2)
        trials without ``commanded`` / ``actuated``. The sizes the archive's
        members declare are checked against the read limit
        (:func:`geogait.data.fileio.max_read_bytes`, environment variable
        ``GEOGAIT_MAX_READ_MB``) before anything is decompressed.

        Parameters
        ----------
        path : path-like
            The ``.npz`` file.
        differentiation : str or Differentiation, optional
            Overrides the stored differentiation method.

        Returns
        -------
        Trajectory
            The trial as it was saved.

        Raises
        ------
        TrajectoryError
            The file is not a trial written by :meth:`save_npz`, is corrupt or
            crafted, or declares more data than the read limit (a
            decompression bomb).
        """
        where = f"Trajectory.load_npz({os.fspath(path)!r})"
        _check_npz_signature(path, where)
        check_numpy_file(path, where=where, error=TrajectoryError)  # declared sizes, before decompressing
        try:
            data = np.load(path, allow_pickle=False)
        except (ValueError, EOFError, zipfile.BadZipFile, NotImplementedError) as exc:  # an unknown zip version
            raise TrajectoryError(
                f"{where}: not an .npz archive written by Trajectory.save_npz "
                f"({_short(exc)}); write the file with Trajectory.save_npz"
            ) from None
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise TrajectoryError(
                f"{where}: holds a single array (a .npy file), not an .npz archive written "
                f"by Trajectory.save_npz; save the trial with Trajectory.save_npz"
            )
        with data:
            missing = [k for k in ("t", "r", "g") if k not in data.files]
            if missing:
                shown = data.files[:20] + (["..."] if len(data.files) > 20 else [])
                raise TrajectoryError(
                    f"{where}: missing array(s) {missing}; the file holds {shown}, "
                    f"expected t, r, g (and optionally cost_rate); write the file with "
                    f"Trajectory.save_npz"
                )
            stored = {k: _npz_member(data, k, where) for k in _NPZ_KEYS if k in data.files}
        for key in ("t", "r", "g", "cost_rate", "commanded", "actuated", "interpolated"):
            flag = key in ("actuated", "interpolated")
            kinds = "biu" if flag else "iufc"
            if key in stored and stored[key].dtype.kind not in kinds:
                raise TrajectoryError(
                    f"{where}: the array {key!r} has dtype {stored[key].dtype}, expected "
                    + ("bool (or integer indices)" if flag else "numbers (integer or float)")
                    + "; write the file with Trajectory.save_npz"
                )
        version = _npz_scalar(stored, "format_version", "integer", where, default=1)
        if version < 1:
            raise TrajectoryError(
                f"{where}: format_version {version} is not a valid version (1 or "
                f"{_NPZ_FORMAT_VERSION}); write the file with Trajectory.save_npz"
            )
        if version > _NPZ_FORMAT_VERSION:
            raise TrajectoryError(
                f"{where}: file format version {version} is newer than this geogait "
                f"reads (up to {_NPZ_FORMAT_VERSION}); upgrade geogait"
            )
        t, r, g = stored["t"], stored["r"], stored["g"]
        cost = stored.get("cost_rate")
        group: Any = SE2
        commanded = actuated = None
        if version >= 2:
            text = _npz_scalar(stored, "group", "text", where)
            if text is not None:
                spec = _npz_json(text, "group", where)
                try:
                    group = get_group(spec)
                except (GroupError, GroupTypeError) as exc:
                    raise TrajectoryError(
                        f"{where}: the stored group {_short(spec, 60)} is not a group "
                        f"({_short(exc)}); rewrite the file with Trajectory.save_npz"
                    ) from None
            commanded = stored.get("commanded")
            actuated = stored.get("actuated")
        if differentiation is None:
            name = _npz_scalar(stored, "differentiation", "text", where, default="central")
            opts = _npz_json(_npz_scalar(stored, "differentiation_options", "text", where,
                                         default="{}"), "differentiation_options", where)
            if not isinstance(opts, dict):
                raise TrajectoryError(
                    f"{where}: the stored differentiation_options must be a JSON object, got "
                    f"{type(opts).__name__}; pass differentiation=<strategy>, or rewrite the "
                    f"file with Trajectory.save_npz"
                )
            if name not in DIFFERENTIATION_METHODS:
                raise TrajectoryError(
                    f"{where}: stored differentiation method {name[:40]!r} is not one of "
                    f"{list(DIFFERENTIATION_METHODS)}; pass differentiation=<strategy>"
                )
            try:
                differentiation = get_differentiation(name, **opts)
            except (TypeError, GeogaitError) as exc:
                raise TrajectoryError(
                    f"{where}: the stored differentiation {name!r} with options "
                    f"{_short(opts)} is invalid ({_short(exc)}); pass "
                    f"differentiation=<strategy>, or rewrite the file with Trajectory.save_npz"
                ) from None
        try:
            return cls(t=t, r=r, g=g, cost_rate=cost, differentiation=differentiation,
                       group=group, commanded=commanded, actuated=actuated,
                       interpolated=stored.get("interpolated"))
        except (TrajectoryError, GroupError, GroupTypeError) as exc:
            raise TrajectoryError(f"{where}: {exc}") from None

    # ---- midlines --------------------------------------------------------

    @classmethod
    def from_midline(cls, points, *, t=None, fps: float | None = None, **options) -> Trajectory:
        """The trial of midline or keypoint frames ``points`` (T, K, 2) with frame times ``t`` or rate ``fps``.

        Poses and shapes as :func:`geogait.data.midline.points_to_pose_shape`
        computes them (its keywords pass through, as do ``max_gap`` and
        ``differentiation``); short runs of NaN frames are filled in and
        flagged (:mod:`geogait.data.recording`). A record that long gaps split into
        several bouts is refused with their sizes: read it with
        :func:`geogait.data.recording.recording_from_midline`, whose bouts
        :func:`geogait.models.fitting.fit_models` takes as one data set.
        """
        from geogait.data.recording import recording_from_midline

        recording = recording_from_midline(points, t=t, fps=fps, **options)
        if len(recording.bouts) > 1:
            raise TrajectoryError(
                f"Trajectory.from_midline: long gaps split the record into {len(recording.bouts)} bouts "
                f"({recording.describe()}); use geogait.data.recording.recording_from_midline for all of them")
        return recording.bouts[0]

    # ---- CSV -------------------------------------------------------------

    @classmethod
    def from_csv(cls, path: str | os.PathLike, *, time: str = "t", x: str = "x",
                 y: str = "y", theta: str = "theta",
                 shape: str | Sequence[str] | None = None, cost: str | bool | None = None,
                 delimiter: str = ",",
                 differentiation: str | Differentiation = "central",
                 group: LieGroup | str | dict = SE2,
                 pose: Sequence[str] | None = None,
                 commanded_prefix: str | None = COMMANDED_PREFIX) -> Trajectory:
        """Read a CSV file with a header line of column names.

        ``time`` and ``cost`` name the columns of the time stamps and the
        (optional) cost rate. ``cost=None`` (default) takes a column named
        ``cost`` as the cost rate if there is one, so that a cost column never
        silently becomes a joint; ``cost=False`` reads no cost column (a
        ``cost`` column is then a shape column like any other); with
        ``cost=<another column>`` and ``shape=None``, a column named ``cost``
        is refused (pass ``shape=``). The pose columns depend on ``group``: SE(2)
        (default) reads ``x``, ``y``, ``theta``; R^k reads the group's
        :attr:`~geogait.lie.groups.LieGroup.pose_names` (R^1: ``x`` only, R^2:
        ``x``, ``y``, R^k: ``x0, ..., x{k-1}``; ``x=`` and ``y=`` rename the
        first two); ``pose`` lists the pose columns explicitly in the group's
        component order. SE(3) poses have no column form: use
        :meth:`load_npz`. ``shape`` lists the shape columns in the order
        wanted; ``None`` takes every column not named otherwise, in file
        order (so pass ``cost=`` if the file has a cost column).

        Commanded set-points: a column ``<commanded_prefix><shape column>``
        (default ``cmd_<name>``) holds the commanded set-point of that joint.
        If any are present, the joints with one are the actuated joints
        (``actuated``) and their columns form ``commanded``; without them the
        trial has neither. ``commanded_prefix=None`` turns this off (then
        ``cmd_`` columns are ordinary columns).

        A column named ``interpolated`` (0 or 1 per sample) is the gap flag
        :attr:`interpolated`, never a joint.

        Header names are matched to the names given here (``time``, ``x``,
        ..., ``cost``, ``shape`` and the ``cmd_`` prefix) after removing
        surrounding white space, quotes and byte-order marks, and ignoring
        case (``"cost"``, `` Cost `` and ``\ufeffcost`` all match ``cost``);
        the returned shape columns keep the file's spelling. Two header
        names that match the same key (``x`` and ``X``) are refused as
        ambiguous. Empty lines are skipped; line ends may be ``\n``,
        ``\r\n`` or ``\r``.

        The file is read one physical line at a time with bounded line and
        field sizes (:data:`MAX_CSV_LINE_CHARS`,
        :data:`MAX_CSV_FIELD_CHARS`): quoted fields cannot span lines, so a
        stray quote is reported as ``line N, column C: unbalanced quote``.
        A file larger than the read limit (:func:`geogait.data.fileio.max_read_bytes`,
        256 MiB unless ``GEOGAIT_MAX_READ_MB`` says otherwise) is refused
        before it is read.
        Raises :class:`TrajectoryError` for every malformed file (an
        unbalanced quote, bytes that are not UTF-8, a NUL byte, an overlong
        line or field, a missing or ambiguous column, a line with the wrong
        number of fields, a non-numeric or non-finite value), naming the
        file, the line and the column and quoting at most 80 characters of
        the line, and for every :class:`Trajectory` validation error.
        Physically absurd but finite values are accepted (a Trajectory is a
        container); :func:`geogait.data.sanity.check_trajectory` finds them.
        """
        where = f"Trajectory.from_csv({os.fspath(path)!r})"
        columns = _csv_columns(path, where, time=time, x=x, y=y, theta=theta, shape=shape, cost=cost,
                               delimiter=delimiter, group=group, pose=pose, commanded_prefix=commanded_prefix,
                               missing=False)
        columns.pop("shape_names")
        try:
            return cls(**columns, differentiation=differentiation)
        except TrajectoryError as exc:
            raise TrajectoryError(f"{where}: {exc}") from None

    def to_csv(self, path: str | os.PathLike, *,
               shape_names: Sequence[str] | None = None, delimiter: str = ",") -> None:
        """Write a CSV with header ``t,<pose names>,<shape names>[,cost][,cmd_<name>...]``.

        Pose columns are the group's
        :attr:`~geogait.lie.groups.LieGroup.pose_names` (SE(2): ``x,y,theta``,
        exactly today's format; R^1: ``x``); SE(3) trials are refused (use
        :meth:`save_npz`). Shape columns are named ``r0, r1, ...`` unless
        ``shape_names`` is given. If ``commanded`` is set, one column
        ``cmd_<shape name>`` per actuated joint follows; the actuated mask is
        stored only through these columns (a mask without commanded
        set-points is not written to CSV; npz keeps it). Samples filled in
        across a gap get a last column ``interpolated`` (0 or 1). Values are written
        with ``repr`` (shortest exact form), so
        ``Trajectory.from_csv(path, cost="cost", group=traj.group)`` (drop
        ``cost=`` without a cost rate) reads back identical arrays. The
        differentiation method is not stored in CSV.
        """
        if self.group.pose_names is None:
            raise TrajectoryError(
                f"Trajectory.to_csv: {self.group.name} poses of shape "
                f"{self.group.pose_shape} have no CSV column form; use "
                f"Trajectory.save_npz (and Trajectory.load_npz) instead"
            )
        pose_names = list(self.group.pose_names)
        reserved = ["t", *pose_names, "cost", INTERPOLATED_COLUMN]
        if shape_names is None:
            names = [f"r{i}" for i in range(self.shape_dim)]
        else:
            names = [shape_names] if isinstance(shape_names, str) else list(shape_names)
            if len(names) != self.shape_dim:
                raise TrajectoryError(
                    f"Trajectory.to_csv: shape_names has {len(names)} names for "
                    f"{self.shape_dim} shape variables; give one name per column of r"
                )
            bad = sorted({str(n) for n in names
                          if not isinstance(n, str) or not n.strip() or n in reserved
                          or names.count(n) > 1 or n.startswith(COMMANDED_PREFIX)})
            if bad:
                raise TrajectoryError(
                    f"Trajectory.to_csv: invalid shape_names {bad}: names must be "
                    f"non-empty, unique strings other than {reserved} and not starting "
                    f"with {COMMANDED_PREFIX!r}"
                )
        header = ["t", *pose_names, *names]
        blocks = [self.t[:, None], self.g, self.r]
        if self.cost_rate is not None:
            header.append("cost")
            blocks.append(self.cost_rate[:, None])
        if self.commanded is not None:
            header.extend(COMMANDED_PREFIX + names[j]
                          for j in np.flatnonzero(self.actuated_mask))
            blocks.append(self.commanded)
        if self.interpolated is not None:
            header.append(INTERPOLATED_COLUMN)
            blocks.append(self.interpolated[:, None].astype(int))
        data = np.hstack(blocks).tolist()
        with atomic_writer(path, "w", newline="") as fh:
            writer = csv.writer(fh, delimiter=delimiter, lineterminator="\n")
            writer.writerow(header)
            writer.writerows([repr(v) for v in row] for row in data)


def _csv_columns(path, where: str, *, time: str, x: str, y: str, theta: str, shape, cost, delimiter: str, group,
                 pose, commanded_prefix, missing: bool) -> dict:
    """The arrays of a trajectory CSV (:meth:`Trajectory.from_csv` documents the format), as Trajectory keywords.

    ``missing=True`` keeps empty-but-numeric NaN cells (missing samples, for
    :mod:`geogait.data.recording`) instead of refusing them; inf is refused either way.
    """
    grp = _resolve_group(group, where)
    pose_roles = _csv_pose_columns(grp, x, y, theta, pose, where)
    header, rows, lines = _read_csv(path, delimiter, where)
    if header is None:
        raise TrajectoryError(
            f"{where}: the file is empty; expected a header line naming the "
            f"columns, such as t,{','.join(grp.pose_names)},r0"
        )
    index = _header_index(header, where)
    roles = {"time": time, **pose_roles}
    if cost is None:
        # a column named cost (after normalisation) is the cost rate, never a joint
        if _column_key("cost") in index:
            roles["cost"] = header[index[_column_key("cost")]]
    elif cost is not False:
        roles["cost"] = cost
    if _column_key(INTERPOLATED_COLUMN) in index:  # the gap flag of geogait.data.recording, never a joint
        roles["interpolated"] = header[index[_column_key(INTERPOLATED_COLUMN)]]
    for role, name in roles.items():
        _require_column(name, role, index, header, delimiter, where)
    # from here on every role names the column as it is spelled in the file
    roles = {role: header[index[_column_key(name)]] for role, name in roles.items()}
    named = list(roles.values())
    clash = sorted({n for n in named if named.count(n) > 1})
    if clash:
        raise TrajectoryError(
            f"{where}: column(s) {clash} are used for more than one of "
            f"time/{'/'.join(pose_roles)}/cost; give each its own column"
        )
    cost = roles.get("cost")
    flag = roles.get("interpolated")
    prefix_key = _column_key(commanded_prefix) if commanded_prefix else ""

    def is_cmd(name: str) -> bool:
        return bool(prefix_key) and _column_key(name).startswith(prefix_key) \
            and name not in named

    def cmd_target(name: str) -> str:
        return _column_key(name)[len(prefix_key):]

    if shape is None:
        shape_cols = [n for n in header if n not in named and not is_cmd(n)]
        if not shape_cols:
            raise TrajectoryError(
                f"{where}: no shape columns: every column of {header} is used for "
                f"time, pose, cost or commanded set-points; add shape columns to the file"
            )
        shape_keys = [_column_key(n) for n in shape_cols]
        stray = [n for n in header if is_cmd(n) and cmd_target(n) not in shape_keys]
        if stray:
            raise TrajectoryError(
                f"{where}: commanded column(s) {stray} name no shape column (expected "
                f"{commanded_prefix}<shape column>, shape columns are {shape_cols}); "
                f"rename them, pass shape=[...], or commanded_prefix=None to read them "
                f"as shape columns"
            )
        if cost is not None and _column_key("cost") in shape_keys:
            raise TrajectoryError(
                f"{where}: cost={cost!r} is the cost rate, and the column "
                f"{shape_cols[shape_keys.index(_column_key('cost'))]!r} would be read as a "
                f"joint angle; pass shape=[<joint columns>] to say which columns are joints"
            )
    else:
        shape_cols = [shape] if isinstance(shape, str) else list(shape)
        if not shape_cols:
            raise TrajectoryError(f"{where}: shape=[] selects no shape columns; "
                                  f"name at least one, or pass shape=None")
        for name in shape_cols:
            _require_column(name, "shape", index, header, delimiter, where)
        shape_cols = [header[index[_column_key(n)]] for n in shape_cols]
        bad = sorted({n for n in shape_cols if n in named or shape_cols.count(n) > 1})
        if bad:
            raise TrajectoryError(
                f"{where}: shape column(s) {bad} are listed twice or also used for "
                f"time/{'/'.join(pose_roles)}/cost; list each shape column once"
            )
    cmd_of = {}
    if prefix_key:
        for n in header:
            if is_cmd(n) and n not in shape_cols:
                cmd_of.setdefault(cmd_target(n), n)
    cmd_cols = [cmd_of[_column_key(n)] for n in shape_cols if _column_key(n) in cmd_of]
    time = roles["time"]
    pose_roles = {role: roles[role] for role in pose_roles}

    pose_cols = list(pose_roles.values())
    used = ([time, *pose_cols, *shape_cols] + ([cost] if cost is not None else [])
            + cmd_cols + ([flag] if flag is not None else []))
    cols = [index[_column_key(name)] for name in used]
    values = _parse_numbers(rows, lines, cols, header, where, empty_is_nan=missing)
    bad = ~np.isfinite(values) if not missing else np.isinf(values)
    if missing:  # NaN cells are missing samples (geogait.data.recording); the time column must be complete
        bad[:, 0] |= np.isnan(values[:, 0])
    if bad.any():
        i, j = (int(k) for k in np.argwhere(bad)[0])
        raise TrajectoryError(
            f"{where}: line {lines[i]}, column {header[cols[j]]!r} holds "
            f"{_describe_nonfinite(values[i, j])}; remove or interpolate missing "
            f"samples before building a Trajectory"
        )
    if values.shape[0] > 1:
        steps = np.flatnonzero(~(np.diff(values[:, 0]) > 0))
        if steps.size:
            k = int(steps[0]) + 1
            raise TrajectoryError(
                f"{where}: time column {time!r} is not strictly increasing at sample "
                f"{k} (line {lines[k]}: {float(values[k, 0])!r} after {float(values[k - 1, 0])!r} "
                f"on line {lines[k - 1]}); sort the rows by time and drop duplicated "
                f"time stamps"
            )
    p, n, c = len(pose_cols), len(shape_cols), int(cost is not None)
    interpolated = None
    if flag is not None:
        interpolated, values = values[:, -1], values[:, :-1]
        if not np.isin(interpolated, (0.0, 1.0)).all():
            i = int(np.flatnonzero(~np.isin(interpolated, (0.0, 1.0)))[0])
            raise TrajectoryError(f"{where}: line {lines[i]}, column {flag!r} holds {interpolated[i]!r}; "
                                  "the interpolated flag must be 0 (measured) or 1 (filled in)")
        interpolated = interpolated.astype(bool)
    actuated = commanded = None
    if cmd_cols:
        actuated = np.array([_column_key(name) in cmd_of for name in shape_cols])
        commanded = values[:, 1 + p + n + c:]
    return {"t": values[:, 0], "r": values[:, 1 + p:1 + p + n], "g": values[:, 1:1 + p],
            "cost_rate": values[:, 1 + p + n] if cost is not None else None, "group": grp,
            "commanded": commanded, "actuated": actuated, "interpolated": interpolated,
            "shape_names": tuple(shape_cols)}


# --------------------------------------------------------------------------
# npz helpers
# --------------------------------------------------------------------------

#: The arrays :meth:`Trajectory.save_npz` writes; others in a file are ignored
#: (and never read, so an archive with large foreign members costs nothing).
_NPZ_KEYS = ("t", "r", "g", "cost_rate", "commanded", "actuated", "interpolated", "group",
             "differentiation", "differentiation_options", "format_version")
#: File signatures: a zip archive (local file header, or an empty archive's
#: end record), a single .npy array, a pickle (protocol 2 and later).
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
_NPY_MAGIC = b"\x93NUMPY"
_PICKLE_MAGIC = b"\x80"


def _short(value: Any, limit: int = 120) -> str:
    text = str(value)
    return text if len(text) <= limit else text[:limit] + "..."


def _check_npz_signature(path: str | os.PathLike, where: str) -> None:
    """Refuse, by its first bytes, a file that is neither a zip archive nor a .npy array.

    Without this numpy reports any other file as "pickled data" and suggests
    loading it with ``allow_pickle=True``, the one thing never to do with an
    untrusted file. OSError (missing file, a directory) propagates.
    """
    with open(path, "rb") as fh:
        head = fh.read(8)
    if head.startswith(_ZIP_MAGIC) or head.startswith(_NPY_MAGIC):
        return
    if not head:
        what = "the file is empty"
    elif head.startswith(_PICKLE_MAGIC):
        what = "the file is a Python pickle (geogait never unpickles data)"
    else:
        what = f"the file starts with the bytes {head!r}, not an .npz (zip) signature"
    raise TrajectoryError(
        f"{where}: not an .npz archive written by Trajectory.save_npz: {what}; write the "
        f"trial with Trajectory.save_npz (or as CSV and read it with Trajectory.from_csv)"
    )


def _npz_member(data: Any, key: str, where: str) -> np.ndarray:
    """One array of an open npz archive, with a TrajectoryError for anything unreadable."""
    try:
        value = data[key]
    except ValueError as exc:  # numpy refuses object arrays without allow_pickle
        if "pickle" in str(exc).lower():
            raise TrajectoryError(
                f"{where}: the array {key!r} needs pickle to load ({_short(exc)}); geogait "
                f"never unpickles data; write the file with Trajectory.save_npz"
            ) from None
        raise TrajectoryError(
            f"{where}: the array {key!r} is not a readable .npy member ({_short(exc)}); the "
            f"file is corrupt: write it again with Trajectory.save_npz"
        ) from None
    except (OSError, EOFError, zipfile.BadZipFile, zlib.error, NotImplementedError) as exc:
        raise TrajectoryError(
            f"{where}: the array {key!r} cannot be read ({_short(exc)}); the file is corrupt "
            f"or truncated: write it again with Trajectory.save_npz"
        ) from None
    if not isinstance(value, np.ndarray):
        raise TrajectoryError(
            f"{where}: the member {key!r} is not a .npy array (a zip that is not an npz?); "
            f"write the file with Trajectory.save_npz"
        )
    return value


def _npz_scalar(stored: dict[str, np.ndarray], key: str, kind: str, where: str,
                default: Any = None) -> Any:
    """The 0-d ``integer`` or ``text`` array ``stored[key]`` as a Python value (``default`` if absent)."""
    if key not in stored:
        return default
    a = stored[key]
    ok = a.ndim == 0 and (np.issubdtype(a.dtype, np.integer) if kind == "integer"
                          else a.dtype.kind == "U")
    if not ok:
        raise TrajectoryError(
            f"{where}: {key} must be a single {kind} value, got an array of dtype {a.dtype} "
            f"and shape {a.shape}; write the file with Trajectory.save_npz"
        )
    return int(a) if kind == "integer" else str(a)


def _npz_json(text: str, key: str, where: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise TrajectoryError(
            f"{where}: the stored {key} is not valid JSON ({exc}); rewrite the file with "
            f"Trajectory.save_npz"
        ) from None


# --------------------------------------------------------------------------
# CSV helpers
# --------------------------------------------------------------------------

def _csv_pose_columns(group: LieGroup, x: str, y: str, theta: str,
                      pose: Sequence[str] | None, where: str) -> dict[str, str]:
    """Role -> column name of the pose columns for ``group`` (see :meth:`Trajectory.from_csv`)."""
    if group.pose_names is None:
        raise TrajectoryError(
            f"{where}: {group.name} poses of shape {group.pose_shape} have no CSV column "
            f"form; store the trial with Trajectory.save_npz and read it with "
            f"Trajectory.load_npz"
        )
    if pose is not None:
        cols = [pose] if isinstance(pose, str) else list(pose)
        if len(cols) != len(group.pose_names):
            raise TrajectoryError(
                f"{where}: pose lists {len(cols)} column(s) {cols} for the "
                f"{len(group.pose_names)} {group.name} pose components "
                f"{list(group.pose_names)}; name one column per component"
            )
        return {f"pose {name}": col for name, col in zip(group.pose_names, cols)}
    rename = {"x": x, "y": y, "theta": theta}
    roles = {}
    for name in group.pose_names:
        # the historical roles x/y/theta keep their keyword; others are set by pose=
        roles[name if name in rename else f"pose {name}"] = rename.get(name, name)
    return roles


#: Longest CSV line read, in characters. A row of numbers needs about 25
#: characters per column, so 1 Mi characters allows some 40 000 columns; a
#: longer "line" is a binary file, or a stray quote that swallowed the file.
#: Lines are read with this bound, so a broken file never fills the memory.
MAX_CSV_LINE_CHARS = 1 << 20
#: Longest CSV field (a header name or a number), in characters. ``repr`` of
#: a float has at most 24 characters and column names are short; a longer
#: field is a quoting or delimiter error. (The csv module's own limit, 128 Ki
#: characters, would report a stray quote only after swallowing that much.)
MAX_CSV_FIELD_CHARS = 256
#: How much of an offending line an error message quotes, in characters.
_CSV_QUOTE_CHARS = 80
#: Characters stripped from both ends of a header name: white space, quotes
#: (``"cost"`` written by tools that quote already-quoted names) and the
#: byte-order mark U+FEFF (Excel, PowerShell; also when files are pasted
#: together, so it may stand before any name).
_HEADER_STRIP = " \t\ufeff\"'"


#: Bytes that are not UTF-8, as the ``surrogateescape`` error handler decodes them.
_UNDECODED = re.compile("[\udc80-\udcff]")


def _blank(row: list[str]) -> bool:
    return not row or (len(row) == 1 and not row[0].strip())


def _clean_name(name: str) -> str:
    """A header name without surrounding white space, quotes and byte-order marks."""
    return name.strip(_HEADER_STRIP)


def _column_key(name: Any) -> str:
    """The key under which header names and role names are matched: cleaned, case-folded."""
    return _clean_name(str(name)).casefold()


def _excerpt(text: str) -> str:
    """At most :data:`_CSV_QUOTE_CHARS` characters of ``text``, as a repr."""
    if len(text) <= _CSV_QUOTE_CHARS:
        return repr(text)
    return repr(text[:_CSV_QUOTE_CHARS]) + f" ... ({len(text)} characters)"


def _column_label(field: int, header) -> str:
    """``column N`` (1-based) of a CSV line, with the header's name for it when known."""
    label = f"column {field + 1}"
    return label + (f" ({header[field]!r})" if header is not None and field < len(header) else "")


def _unbalanced_quote(text: str) -> int | None:
    """0-based character position of the quote left open at the end of ``text``, or None."""
    open_at = None
    for i, ch in enumerate(text):
        if ch == '"':
            open_at = i if open_at is None else None
    return open_at


def _read_csv(path: str | os.PathLike, delimiter: str, where: str
              ) -> tuple[list[str] | None, list[list[str]], list[int]]:
    """The cleaned header, the data rows and their line numbers, one physical line at a time.

    Each physical line is parsed on its own (numeric CSV has no multi-line
    fields), so a stray quote cannot swallow the rest of the file: it is
    reported as ``line N, column C: unbalanced quote``. Lines and fields are
    bounded (:data:`MAX_CSV_LINE_CHARS`, :data:`MAX_CSV_FIELD_CHARS`), and
    so is the file (:func:`geogait.data.fileio.check_text_file`: every row is
    kept); bytes that are not UTF-8 are reported with their line and column;
    messages quote at most 80 characters of a line.
    """
    if not isinstance(delimiter, str) or len(delimiter) != 1 or delimiter in '"\r\n':
        raise TrajectoryError(
            f"{where}: delimiter must be one character other than a quote or a line break, "
            f"got {delimiter!r}; pass e.g. delimiter=',' or ';'"
        )
    header: list[str] | None = None
    rows: list[list[str]] = []
    lines: list[int] = []
    # OSError (a missing file, a directory) propagates as it is, like open()'s
    if os.path.isfile(path):  # every row is kept: the file may not exceed the read limit (GEOGAIT_MAX_READ_MB)
        check_text_file(path, where=where, error=TrajectoryError)
    with open(path, encoding="utf-8-sig", errors="surrogateescape", newline=None) as fh:
        number = 0
        while True:
            text = fh.readline(MAX_CSV_LINE_CHARS + 1)
            if not text:
                break
            number += 1
            if len(text) > MAX_CSV_LINE_CHARS and not text.endswith("\n"):
                raise TrajectoryError(
                    f"{where}: line {number} is longer than {MAX_CSV_LINE_CHARS} characters "
                    f"(it starts {_excerpt(text)}); is this a CSV text file, and is every "
                    f"quote closed?"
                )
            text = text.rstrip("\n")
            undecoded = _UNDECODED.search(text)
            if undecoded is not None:
                bad = undecoded.start()
                raise TrajectoryError(
                    f"{where}: line {number}, column {bad + 1}: byte "
                    f"0x{ord(text[bad]) - 0xDC00:02x} is not UTF-8 text; save the file as "
                    f"UTF-8 (or plain ASCII) CSV"
                )
            if "\x00" in text:
                raise TrajectoryError(
                    f"{where}: line {number}, column {text.index(chr(0)) + 1}: NUL byte; the "
                    f"file is binary, or UTF-16 text: save it as UTF-8 CSV"
                )
            try:
                # without quotes, csv's split is the plain split on the delimiter (fast path)
                row = text.split(delimiter) if '"' not in text else \
                    next(csv.reader([text], delimiter=delimiter, strict=True), [])
            except csv.Error as exc:
                pos = _unbalanced_quote(text)
                if pos is not None:
                    col = _column_label(text[:pos].count(delimiter), header)
                    raise TrajectoryError(
                        f"{where}: line {number}, {col}, character {pos + 1}: "
                        f"unbalanced quote in {_excerpt(text)}; close the quote or remove it"
                    ) from None
                raise TrajectoryError(
                    f"{where}: line {number}: malformed CSV ({exc}) in {_excerpt(text)}; "
                    f"fix the quoting of that line"
                ) from None
            if _blank(row):
                continue
            long = None if len(text) <= MAX_CSV_FIELD_CHARS else next(
                (j for j, f in enumerate(row) if len(f) > MAX_CSV_FIELD_CHARS), None)
            if long is not None:
                raise TrajectoryError(
                    f"{where}: line {number}, {_column_label(long, header)}: a field of {len(row[long])} characters "
                    f"(more than {MAX_CSV_FIELD_CHARS}), starting {_excerpt(row[long])}; is "
                    f"the delimiter right (it is {delimiter!r}) and every quote closed?"
                )
            if header is None:
                header = [_clean_name(name) for name in row]
                continue
            if len(row) != len(header):
                raise TrajectoryError(
                    f"{where}: line {number} has {len(row)} fields, expected "
                    f"{len(header)} (one per header column); fix or remove that line "
                    f"(delimiter is {delimiter!r})"
                )
            rows.append(row)
            lines.append(number)
    return header, rows, lines


def _header_index(header: list[str], where: str) -> dict[str, int]:
    """Matching key (:func:`_column_key`) -> column index; refuses names that collide."""
    index: dict[str, int] = {}
    for i, name in enumerate(header):
        key = _column_key(name)
        if key in index:
            j = index[key]
            same = header[j] == name
            raise TrajectoryError(
                f"{where}: the header names column {name!r} twice (columns {j + 1} and "
                f"{i + 1})" + ("" if same else f" ({header[j]!r} and {name!r} differ only in "
                                               f"case, quotes or spaces)")
                + "; column names must be unique: rename one of them"
            )
        index[key] = i
    return index


def _require_column(name: str, role: str, index: dict[str, int], header: list[str],
                    delimiter: str, where: str) -> None:
    if isinstance(name, str) and _column_key(name) in index:
        return
    hint = ""
    if len(header) == 1:
        hint = (f" (only one column was found: is the delimiter right? it is "
                f"{delimiter!r}; pass delimiter=...)")
    raise TrajectoryError(
        f"{where}: missing column {name!r} (for {role}); the columns present are "
        f"{header}{hint}; "
        + ("pass pose=[<column names>] to use other pose columns" if role.startswith("pose ")
           else f"pass {role}=<column name> to use another column")
    )


def _parse_numbers(rows: list[list[str]], lines: list[int], cols: list[int],
                   header: list[str], where: str, empty_is_nan: bool = False) -> np.ndarray:
    """Convert the selected columns to floats; name the first bad cell (``empty_is_nan``: blank cells are NaN)."""
    if not rows:
        return np.empty((0, len(cols)))
    cells = np.array(rows, dtype=str)[:, cols]
    if empty_is_nan:
        cells = np.where(np.char.strip(cells) == "", "nan", cells)
    try:
        return cells.astype(float)
    except ValueError:
        pass
    # slow path, only to locate the offending cell
    out = np.empty(cells.shape)
    for i, row in enumerate(cells.tolist()):
        for j, text in enumerate(row):
            try:
                out[i, j] = float(text)
            except ValueError:
                shown = "an empty field" if not text.strip() else repr(text.strip())
                raise TrajectoryError(
                    f"{where}: line {lines[i]}, column {header[cols[j]]!r} holds "
                    f"{shown}, not a number; fix the value or remove the line"
                ) from None
    return out
