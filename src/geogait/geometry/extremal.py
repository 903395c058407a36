"""Extremal gaits from the curvature's zero level set, and the area integral of the curvature over a gait.

For a 2-D shape space (or slice) the net motion of a gait is approximately
the integral of the curvature ``DA`` over the region it encloses (thesis
eq. 2.5). The gait that maximises the enclosed integral of one component
runs along the zero contour of that component around its sign-definite
region (Hatton & Choset 2011; thesis §2.2.1, Fig. 4.4): the *extremal gait*.

:func:`enclosed_integral` computes ``∬ w(r) f(r) dA`` over the plane with
``w`` the loop's winding number (what Stokes' theorem pairs with ``∮ A dr``)
through the cone map ``(s, t) -> c + s (gamma(t) - c)``, whose signed
Jacobian ``s (gamma - c) x gamma'`` counts winding for any closed loop:
trapezoidal in ``t`` (spectral for smooth periodic loops), Gauss-Legendre in
``s``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.path import Path
from scipy.interpolate import RectBivariateSpline

from geogait.errors import GeogaitError, InputError
from geogait.phase.fourier import FourierSeries
from geogait.geometry.fields import SliceFields

__all__ = ["enclosed_integral", "zero_level_loop", "ExtremalGait", "extremal_gait", "grid_integral",
           "ExtremalGaitError", "RADIAL_NODES", "LEVEL_NUDGES", "LOOP_SAMPLES", "LOOP_HARMONICS"]

#: Gauss-Legendre nodes along the cone's rays in :func:`enclosed_integral`.
RADIAL_NODES = 24
#: Samples (equal arc length) of an extremal loop, and the harmonics of its Fourier series: on the
#: 3-link swimmer's x-extremal loop (201-point grid) 15 harmonics reproduce the contour to 1.3e-3 rad.
LOOP_SAMPLES = 512
LOOP_HARMONICS = 15

#: Levels (relative to max |Z|) tried in turn when the zero level set does not close (crossing
#: zero lines). The paddle boat's diamonds (61-201 point grids) close at 1e-2; tests/test_geometry.py
#: measures the enclosed integral against the region's.
LEVEL_NUDGES = (1e-3, 1e-2, 3e-2, 1e-1)

_COMPONENTS = {"x": 0, "y": 1, "theta": 2}


class ExtremalGaitError(GeogaitError, ValueError):
    """The zero level set does not give a closed loop around the seed inside the grid."""


def _spectral_derivative(loop):
    """d loop / dt of samples at t_k = 2 pi k / N (periodic), by FFT."""
    N = loop.shape[0]
    k = np.fft.fftfreq(N, d=1.0 / N)
    if N % 2 == 0:
        k[N // 2] = 0.0
    return np.real(np.fft.ifft(1j * k[:, None] * np.fft.fft(loop, axis=0), axis=0))  # d/dt, t in [0, 2 pi)


def enclosed_integral(f, loop, *, center=None, n_radial: int = RADIAL_NODES) -> np.ndarray:
    """``∬ w f`` over the plane for a closed loop (N, 2) sampled at equal steps of its parameter.

    ``f`` maps points (..., 2) to values (..., k) or (...); ``center`` is the
    cone's apex (default the loop's mean point). The loop is not repeated at
    its end. Counter-clockwise loops count positive.

    Parameters
    ----------
    f : callable
        ``f(points (S, N, 2)) -> values (S, N)`` or ``(S, N, k)``: the
        integrand at points of the plane (vectorised over leading axes).
    loop : array_like (N, 2)
        The closed loop, ``N >= 8`` finite points at equal steps of its
        parameter (a smooth loop sampled so is integrated spectrally), the
        first point not repeated at the end.
    center : array_like (2,), optional, keyword-only
        The apex of the cone map (default the loop's mean point); the result
        does not depend on it for a closed loop, up to quadrature error.
    n_radial : int, default :data:`RADIAL_NODES` (24), keyword-only
        Gauss-Legendre nodes along each ray from the apex.

    Returns
    -------
    float or ndarray (k,)
        The winding-weighted integral (values of ``f`` times plane area; for
        a curvature over a shape slice, the approximate net motion: body
        lengths or radians).

    Raises
    ------
    InputError
        If ``loop`` is not (N >= 8, 2) finite points.
    """
    loop = np.asarray(loop, dtype=float)
    if loop.ndim != 2 or loop.shape[1] != 2 or loop.shape[0] < 8 or not np.all(np.isfinite(loop)):
        raise InputError(f"enclosed_integral: loop must be (N >= 8, 2) finite points, got {loop.shape}")
    c = loop.mean(axis=0) if center is None else np.asarray(center, dtype=float)
    N = loop.shape[0]
    dgamma = _spectral_derivative(loop)  # d gamma / dt with t in [0, 2 pi)
    rel = loop - c
    cross = rel[:, 0] * dgamma[:, 1] - rel[:, 1] * dgamma[:, 0]  # (N,)
    s, ws = np.polynomial.legendre.leggauss(int(n_radial))
    s, ws = 0.5 * (s + 1), 0.5 * ws
    pts = c + s[:, None, None] * rel[None]  # (S, N, 2)
    vals = np.asarray(f(pts))
    weight = (ws[:, None] * s[:, None] * cross[None, :]) * (2 * np.pi / N)  # (S, N)
    return np.tensordot(weight, vals, axes=([0, 1], [0, 1])) if vals.ndim > 2 else np.sum(weight * vals)


def grid_integral(u, v, Z, loop) -> float:
    """:func:`enclosed_integral` of a grid function ``Z`` (len(v), len(u)) through its bicubic spline.

    Parameters
    ----------
    u, v : array_like (nu,) and (nv,)
        The grid's increasing coordinates (at least 4 points each, for the
        cubic spline).
    Z : array_like (nv, nu)
        Values on the grid, rows along ``v`` (as :class:`~geogait.geometry.fields.SliceFields`).
    loop : array_like (N, 2)
        The closed loop in ``(u, v)`` coordinates, as :func:`enclosed_integral`
        takes it, inside the grid.

    Returns
    -------
    float
        The winding-weighted integral of ``Z`` over the loop's interior.
    """
    spline = RectBivariateSpline(u, v, np.asarray(Z).T, kx=3, ky=3)
    return float(enclosed_integral(lambda q: spline.ev(q[..., 0], q[..., 1]), loop))


def _closed_lines(u, v, Z, level=0.0):
    import contourpy

    lines = contourpy.contour_generator(x=u, y=v, z=Z, line_type=contourpy.LineType.Separate).lines(level)
    out = []
    for line in lines:
        if len(line) >= 8 and np.allclose(line[0], line[-1], atol=1e-12 * max(1.0, np.abs(line).max())):
            out.append(np.asarray(line[:-1], dtype=float))
    return out


def _polygon_area(p):
    return 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])


def _resample(loop, m):
    closed = np.vstack([loop, loop[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], m, endpoint=False)
    return np.stack([np.interp(t, s, closed[:, k]) for k in range(2)], -1)


def zero_level_loop(u, v, Z, seed=(0.0, 0.0)) -> np.ndarray:
    """The innermost closed zero contour of ``Z`` (nv, nu) around ``seed``, counter-clockwise, (N, 2).

    Where zero lines cross (saddles of ``Z`` on the region's boundary, as at
    the corners of the paddle boat's diamonds) the zero contour does not
    close; the loop is then the first closed contour at :data:`LEVEL_NUDGES`
    times ``max |Z|`` on the seed's side, just inside the region (a flat
    saddle needs a level above the grid's resolution of it).

    Parameters
    ----------
    u, v : array_like (nu,) and (nv,)
        The grid's coordinates.
    Z : array_like (nv, nu)
        Values on the grid, rows along ``v``.
    seed : (float, float), default (0.0, 0.0)
        A point ``(u, v)`` the loop must enclose.

    Returns
    -------
    ndarray (N, 2)
        The contour's vertices (as traced on the grid, not resampled),
        counter-clockwise, the first not repeated at the end.

    Raises
    ------
    ExtremalGaitError
        If no closed contour (at zero or at any nudged level) encloses
        ``seed`` inside the grid.
    """
    seed = np.asarray(seed, dtype=float)
    u, v, Z = np.asarray(u), np.asarray(v), np.asarray(Z)
    loops = [p for p in _closed_lines(u, v, Z) if Path(p).contains_point(seed)]
    z_seed = Z[np.argmin(np.abs(v - seed[1])), np.argmin(np.abs(u - seed[0]))]
    for nudge in LEVEL_NUDGES:
        if loops:
            break
        level = np.sign(z_seed) * nudge * np.abs(Z).max()
        loops = [p for p in _closed_lines(u, v, Z, level) if Path(p).contains_point(seed)]
    if not loops:
        raise ExtremalGaitError(
            "the zero level set of the curvature has no closed loop around the seed "
            f"{seed.tolist()} inside the grid; enlarge the grid's extent or move the seed into the region "
            "of one sign")
    loop = min(loops, key=lambda p: abs(_polygon_area(p)))
    return loop if _polygon_area(loop) > 0 else loop[::-1]


@dataclass(frozen=True)
class ExtremalGait:
    """A closed gait along a curvature zero contour; ``loop`` in slice coordinates, ``gait`` in shapes.

    Built by :func:`extremal_gait`.

    Attributes
    ----------
    component : str
        The body coordinate, as it was given (``"x"``, ``"y"``, ``"theta"``
        or an index written as a string).
    loop : ndarray (N, 2)
        :data:`LOOP_SAMPLES` points at equal arc length along the contour, in
        slice coordinates, oriented so that the enclosed integral of the
        component is positive.
    gait : FourierSeries
        The loop as a gait, phase (radians, one cycle per ``2 pi``) ->
        shape (n,), fitted with ``n_harmonics`` harmonics.
    enclosed : float
        The enclosed integral of the component's curvature (the approximate
        net motion per cycle: body lengths for x, y; radians for theta).
    """

    component: str
    loop: np.ndarray  # (N, 2), oriented so that the enclosed integral of the component is positive
    gait: FourierSeries  # phase -> shape (n,)
    enclosed: float  # the enclosed integral of the component's curvature


def extremal_gait(fields: SliceFields, component="x", *, seed=(0.0, 0.0), part: str = "total",
                  n_harmonics: int = LOOP_HARMONICS) -> ExtremalGait:
    """The extremal gait of body coordinate ``component`` ("x", "y", "theta" or an index) on ``fields``.

    The loop is the zero contour of ``DA^component`` around the sign-definite
    region containing ``seed`` (slice coordinates), traversed so that it
    encloses a positive integral (a positive net motion of that component).
    ``part="dA"`` uses the exterior derivative instead: its loop maximises
    ``∫ xi^a dt = ∮ A^a dr`` exactly (the integral of body velocity, the
    goal functional of thesis §4.2.4.2), where ``DA`` approximates the net
    motion.

    Parameters
    ----------
    fields : SliceFields
        The connection's fields over a slice (:func:`~geogait.geometry.fields.slice_fields`).
    component : str or int, default "x"
        The body coordinate: ``"x"``, ``"y"``, ``"theta"`` or an index in
        ``[0, dim)``.
    seed : (float, float), default (0.0, 0.0), keyword-only
        A point ``(u, v)`` of slice coordinates inside the sign-definite
        region whose boundary the gait follows.
    part : {"total", "dA"}, default "total", keyword-only
        The curvature whose zero contour is followed: the total Lie bracket
        ``DA`` or the exterior derivative ``dA``.
    n_harmonics : int, default :data:`LOOP_HARMONICS` (15), keyword-only
        Harmonics of the Fourier series fitted to the loop's shapes.

    Returns
    -------
    ExtremalGait
        The loop, its gait and its enclosed integral.

    Raises
    ------
    InputError
        For an unknown ``part`` or ``component``.
    ExtremalGaitError
        If the zero level set has no closed loop around ``seed`` inside the
        grid.
    """
    if part not in ("total", "dA"):
        raise InputError(f"extremal_gait: part must be 'total' or 'dA', got {part!r}")
    a = _COMPONENTS.get(component, component)
    dim = fields.A.shape[-2]
    if isinstance(a, bool) or not isinstance(a, (int, np.integer)) or not 0 <= a < dim:
        raise InputError(f"extremal_gait: component must be one of {sorted(_COMPONENTS)} or an index in "
                         f"[0, {dim}), got {component!r}")
    Z = (fields.total if part == "total" else fields.dA)[..., a]
    loop = zero_level_loop(fields.u, fields.v, Z, seed)
    pts = _resample(loop, LOOP_SAMPLES)
    value = grid_integral(fields.u, fields.v, Z, pts)
    if value < 0:
        pts, value = pts[::-1], -value
    shapes = fields.plane.points(pts[:, 0], pts[:, 1])
    series = FourierSeries.fit(2 * np.pi * np.arange(LOOP_SAMPLES) / LOOP_SAMPLES, shapes, int(n_harmonics))
    return ExtremalGait(component=str(component), loop=pts, gait=series, enclosed=value)
