"""Periodic solutions of a passive joint's ODE over one cycle of a gait (SUDS, thesis §4.1.3).

A passive joint driven by a periodic gait of the actuated ones settles into a
periodic response ``y(phi)``. Both the model's prediction (the fitted eq. 4.20
is linear in the passive offsets) and the truth (the plant's force balance,
eq. 4.14) are ODEs over phase, ``dy/dphi = f(phi, y)``, solved here on the
evenly spaced grid ``phi_j = phi_0 + j h``, ``h = 2 pi / N``, by the
trapezoid rule closed around the cycle (collocation, second order, A-stable):

    (y_{j+1} - y_j) / h = (f_j + f_{j+1}) / 2,      y_N = y_0.

:func:`periodic_linear_response` solves the linear case
``f = alpha(phi) + Gamma(phi) y`` exactly: the step maps
``y_{j+1} = Phi_j y_j + c_j`` are composed around the cycle and the
periodicity ``(I - Phi_{N-1} ... Phi_0) y_0 = psi_N`` fixes the start, in
``O(N m^3)`` for ``m`` passive joints (not ``O(N^3 m^3)`` for the dense
cyclic system). :func:`periodic_response` solves a nonlinear ``f`` by Newton
iterations on that linearisation, with ``df/dy`` by central differences.
Everything is batched over leading axes (candidate gaits).

Stiff springs (``|Gamma| h`` large) are fine: the trapezoid rule is A-stable,
and over a whole cycle the homogeneous part decays by far more than the
periodicity condition needs. A response that does not decay (a joint with no
restoring force, or a fitted model whose passive rows grow along some
candidate) is not one a plant settles into: it raises
:class:`PeriodicSolveError`, or gives NaN (``invalid="nan"``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from geogait.errors import GeogaitError, InputError

__all__ = ["PeriodicSolveError", "periodic_linear_response", "periodic_response", "NEWTON_TOLERANCE",
           "NEWTON_MAX_ITERATIONS"]

#: Newton stops when the largest update is below this (radians or shape units).
NEWTON_TOLERANCE = 1e-11
#: Newton's iteration limit; the plants of geogait.systems.suds converge in 3-5 (their metric depends
#: smoothly and weakly on the passive angles).
NEWTON_MAX_ITERATIONS = 30
#: Newton's largest update per iteration (radians): a start far from the response (a soft spring's large swing)
#: is approached in limited steps instead of overshooting into shapes where the linearisation is useless.
NEWTON_MAX_STEP = 0.5
#: Condition number beyond which a step or the periodicity system counts as singular.
MAX_CONDITION = 1e12
#: Central-difference step of df/dy, relative to 1 + |y|.
JACOBIAN_STEP = 1e-6


class PeriodicSolveError(GeogaitError, ArithmeticError):
    """No unique periodic response: a singular step or periodicity system, or Newton did not converge."""


def _check(alpha, gamma):
    alpha = np.asarray(alpha, dtype=float)
    gamma = np.asarray(gamma, dtype=float)
    if alpha.ndim < 2 or gamma.shape != alpha.shape + alpha.shape[-1:]:
        raise InputError(f"periodic_linear_response: alpha must be (..., N, m) and Gamma (..., N, m, m), "
                         f"got {alpha.shape} and {gamma.shape}")
    if alpha.shape[-2] < 3:
        raise InputError(f"periodic_linear_response: need at least 3 phases, got {alpha.shape[-2]}")
    if not (np.all(np.isfinite(alpha)) and np.all(np.isfinite(gamma))):
        raise PeriodicSolveError("periodic_linear_response: alpha or Gamma is not finite")
    return alpha, gamma


def periodic_linear_response(alpha, gamma, *, invalid: str = "raise") -> np.ndarray:
    """The periodic trapezoid solution ``y`` (..., N, m) of ``dy/dphi = alpha + Gamma y`` over one cycle.

    ``alpha`` (..., N, m) and ``Gamma`` (..., N, m, m) are sampled at ``N``
    evenly spaced phases covering the cycle once (step ``2 pi / N``). Only a
    response that settles has a meaning for a plant: where the cycle's
    monodromy (the homogeneous map over one cycle) has a spectral radius of
    1 or more, or a step is singular, ``invalid="raise"`` raises
    :class:`PeriodicSolveError` and ``invalid="nan"`` returns NaN for that
    candidate (a batch's other candidates are solved as usual).

    Parameters
    ----------
    alpha : array_like (..., N, m)
        The forcing at the grid's phases.
    gamma : array_like (..., N, m, m)
        The linear coefficient ``Gamma`` at the grid's phases.
    invalid : {"raise", "nan"}, default "raise"
        What an unsettled or singular candidate gives.

    Returns
    -------
    ndarray (..., N, m)
        The periodic response at the grid's phases.

    Raises
    ------
    PeriodicSolveError
        For an unsettled or singular response with ``invalid="raise"``.
    InputError
        For bad shapes or a bad ``invalid``.
    """
    if invalid not in ("raise", "nan"):
        raise InputError(f"periodic_linear_response: invalid must be 'raise' or 'nan', got {invalid!r}")
    alpha, gamma = _check(alpha, gamma)
    N, m = alpha.shape[-2:]
    h = 2 * np.pi / N
    eye = np.eye(m)
    left = eye / h - 0.5 * gamma  # L_j: multiplies y_j on the left of step j-1 -> j
    right = eye / h + 0.5 * gamma  # R_j: multiplies y_j on the right of step j -> j+1
    L1 = np.roll(left, -1, axis=-3)  # L_{j+1}
    bad = np.any(np.linalg.cond(L1) > MAX_CONDITION, axis=-1)  # (...,)
    if np.any(bad) and invalid == "raise":
        raise PeriodicSolveError("periodic_linear_response: a trapezoid step is singular "
                                 "(1/h = Gamma/2: an unstable passive response as fast as the grid)")
    L1 = np.where(bad[..., None, None, None], eye, L1)
    rhs = np.concatenate([right, (0.5 * (alpha + np.roll(alpha, -1, axis=-2)))[..., None]], axis=-1)
    step = np.linalg.solve(L1, rhs)  # [Phi_j | c_j], (..., N, m, m + 1)
    phi, c = step[..., :m], step[..., m]
    lead = alpha.shape[:-2]
    prop = np.empty(lead + (N + 1, m, m))  # Pi_j = Phi_{j-1} ... Phi_0
    part = np.empty(lead + (N + 1, m))  # psi_j: the solution from y_0 = 0
    prop[..., 0, :, :] = eye
    part[..., 0, :] = 0.0
    for j in range(N):  # a recurrence around the cycle: each step needs the one before
        prop[..., j + 1, :, :] = phi[..., j, :, :] @ prop[..., j, :, :]
        part[..., j + 1, :] = np.einsum("...ij,...j->...i", phi[..., j, :, :], part[..., j, :]) + c[..., j, :]
    monodromy = prop[..., N, :, :]
    with np.errstate(invalid="ignore", over="ignore"):
        finite = np.all(np.isfinite(monodromy), axis=(-2, -1))
        radius = np.max(np.abs(np.linalg.eigvals(np.where(finite[..., None, None], monodromy, 0.0))), axis=-1)
    bad = bad | ~finite | (radius >= 1.0)
    if np.any(bad) and invalid == "raise":
        raise PeriodicSolveError("periodic_linear_response: the response does not decay over a cycle "
                                 "(the monodromy's spectral radius is 1 or more), so the passive joints "
                                 "do not settle into a periodic response")
    closing = np.where(bad[..., None, None], eye, eye - np.where(finite[..., None, None], monodromy, 0.0))
    y0 = np.linalg.solve(closing, np.where(finite[..., None], part[..., N, :], 0.0)[..., None])[..., 0]
    with np.errstate(invalid="ignore", over="ignore"):
        y = np.einsum("...nij,...j->...ni", prop[..., :N, :, :], y0) + part[..., :N, :]
    return np.where(bad[..., None, None], np.nan, y)


def periodic_response(rate: Callable[[np.ndarray], np.ndarray], y0, *, tol: float = NEWTON_TOLERANCE,
                      max_iterations: int = NEWTON_MAX_ITERATIONS) -> np.ndarray:
    """The periodic trapezoid solution of ``dy/dphi = rate(y)`` (..., N, m), by Newton from ``y0``.

    ``rate(y)`` maps states (..., N, m) at the grid's phases to their phase
    derivatives (same shape); the phase dependence is the caller's (the
    ``j``-th row belongs to ``phi_j``). ``y0`` (..., N, m) is the first guess.

    Parameters
    ----------
    rate : callable
        ``rate(y)`` (..., N, m) -> (..., N, m): the phase derivative of the states.
    y0 : array_like (..., N, m)
        The first guess.
    tol : float, default :data:`NEWTON_TOLERANCE`
        Newton stops when the largest change of an iteration is below ``tol * (1 + max |y|)``.
    max_iterations : int, default :data:`NEWTON_MAX_ITERATIONS`
        Newton steps at most.

    Returns
    -------
    ndarray (..., N, m)
        The periodic solution.

    Raises
    ------
    PeriodicSolveError
        When Newton does not converge or a linearised step is singular.
    InputError
        For a ``y0`` that is not (..., N, m).
    """
    y = np.array(y0, dtype=float)
    if y.ndim < 2:
        raise InputError(f"periodic_response: y0 must be (..., N, m), got shape {y.shape}")
    m = y.shape[-1]
    for _ in range(int(max_iterations)):
        f = np.asarray(rate(y), dtype=float)
        if f.shape != y.shape:
            raise InputError(f"periodic_response: rate(y) must return the shape of y {y.shape}, got {f.shape}")
        jac = np.empty(y.shape + (m,))
        for i in range(m):  # df/dy_i by central differences, every phase and candidate at once
            e = JACOBIAN_STEP * (1.0 + np.abs(y[..., i]))
            yp, ym = y.copy(), y.copy()
            yp[..., i] += e
            ym[..., i] -= e
            jac[..., i] = (np.asarray(rate(yp)) - np.asarray(rate(ym))) / (2 * e[..., None])
        new = periodic_linear_response(f - np.einsum("...ij,...j->...i", jac, y), jac)
        change = float(np.max(np.abs(new - y)))
        y = y + min(1.0, NEWTON_MAX_STEP / change) * (new - y) if change > 0 else new
        if change <= tol * (1.0 + float(np.max(np.abs(y)))):
            return y
    raise PeriodicSolveError(f"periodic_response: Newton did not converge in {max_iterations} iterations "
                             f"(last change {change:.3g})")
