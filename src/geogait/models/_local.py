"""Shared machinery of the phase-local regressions (thesis §2.4.2).

At each of M evenly spaced phases ``phi_m`` the samples whose shape lies
within ``delta_max`` of the gait point ``theta_m = theta(phi_m)`` are
gathered (and, to keep a gait that passes near itself from mixing distant
parts of the cycle, whose phase lies within ``phase_window`` of ``phi_m``).
A linear least-squares problem is solved per phase, and every coefficient is
then fitted as a Fourier series over phase so it can be evaluated anywhere.

Neighbourhood rule (documented default): ``delta_max_m = radius_scale *
sqrt(trace C(phi_m))`` with ``radius_scale = 2`` — two standard deviations
of the observed offsets from the gait at that phase (a wider neighbourhood
fits a secant that departs further from the local connection;
``benchmarks/model_design.py`` compares 2 with 3). When fewer than
``min_samples_factor * P`` samples (P unknowns) fall inside, the
neighbourhood grows to the nearest that many samples inside the phase
window; the per-phase radius actually used is reported. A phase whose
design is still rank-deficient raises :class:`ModelFitError` naming the
phases, unless ``ridge > 0`` asks for Tikhonov regularisation (penalty
``ridge * trace(X^T X) / P`` on every unknown, which shrinks unexcited
directions towards zero instead of leaving them undetermined).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geogait.errors import GeogaitError
from geogait.phase.fourier import FourierSeries
from geogait.lie.core import wrap_angle

__all__ = ["ModelFitError", "LocalFitInfo", "neighbourhoods", "solve_local", "smooth_over_phase",
           "RANK_RTOL"]

#: Relative eigenvalue threshold of the Gram matrix below which a direction counts as
#: unexcited (singular values below 1e-5 of the largest).
RANK_RTOL = 1e-10


class ModelFitError(GeogaitError, ValueError):
    """A phase-local regression could not be solved; the message names the phases and why."""


@dataclass(frozen=True)
class LocalFitInfo:
    """Diagnostics of one phase-local fit, one entry per phase.

    Attributes
    ----------
    phases : ndarray (M,)
        The phases ``phi_m`` of the local regressions, radians (``2 pi m / M``).
    n_samples : ndarray of int (M,)
        Samples used in each phase's neighbourhood.
    radius : ndarray (M,)
        Shape-space radius of each neighbourhood actually used (in the shape
        variables' units, radians for joint angles): ``delta_max_m``, or the
        distance of the farthest sample when the neighbourhood was widened.
    rank : ndarray of int (M,)
        Numerical rank of each phase's design matrix (at most ``n_unknowns``).
    n_unknowns : int
        P, the design's columns (unknowns per output).
    residual_rms : ndarray (M, k)
        RMS of each phase's fit residuals, per output, in the output's units.
    """

    phases: np.ndarray  # (M,) phi_m
    n_samples: np.ndarray  # (M,) samples used
    radius: np.ndarray  # (M,) shape radius used
    rank: np.ndarray  # (M,) numerical rank of the design
    n_unknowns: int
    residual_rms: np.ndarray  # (M, k) per output


def neighbourhoods(phase, r, gait, phases_m, *, n_unknowns, radius_scale=2.0,
                   delta_max=None, phase_window=np.pi / 2, min_samples_factor=3.0):
    """Indices of the samples used at each phase, and the radius used.

    Parameters
    ----------
    phase : ndarray (T,)
        Phase of each sample, radians.
    r : ndarray (T, n)
        Shape of each sample (radians for joint angles).
    gait : GaitEstimate
        The gait: ``theta(phi)`` and, when ``delta_max`` is None,
        ``covariance_at(phi)`` (:class:`geogait.phase.gait.GaitEstimate`).
    phases_m : ndarray (M,)
        The phases of the local regressions, radians.
    n_unknowns : int
        P, unknowns of each local regression; a neighbourhood holds at least
        ``min_samples_factor * P`` samples when the phase window has them.
    radius_scale : float
        Radius in standard deviations of the gait offsets,
        ``radius_scale * sqrt(trace C(phi_m))`` (default 2; used when
        ``delta_max`` is None).
    delta_max : float or array_like (M,), optional
        Fixed neighbourhood radius in shape units, instead of the
        covariance rule.
    phase_window : float
        Half-width of the phase window around ``phi_m``, radians (default
        ``pi / 2``, a quarter cycle either side).
    min_samples_factor : float
        Samples per unknown below which a neighbourhood grows to the
        nearest ``ceil(min_samples_factor * n_unknowns)`` samples in its
        window (default 3).

    Returns
    -------
    idx : list of ndarray of int
        For each of the M phases the indices of the samples used, nearest first.
    radius : ndarray (M,)
        The radius used at each phase (the farthest sample's distance when
        the neighbourhood was widened).

    Raises
    ------
    ModelFitError
        When a phase window holds fewer samples than ``n_unknowns``.
    """
    theta_m = gait.theta(phases_m)  # (M, n)
    if delta_max is None:
        C = gait.covariance_at(phases_m)
        radius = radius_scale * np.sqrt(np.trace(C, axis1=-2, axis2=-1))
    else:
        radius = np.broadcast_to(np.asarray(delta_max, dtype=float), phases_m.shape).copy()
    dist = np.linalg.norm(r[None, :, :] - theta_m[:, None, :], axis=-1)  # (M, T)
    in_window = np.abs(wrap_angle(phase[None, :] - phases_m[:, None])) < phase_window
    dist = np.where(in_window, dist, np.inf)
    need = int(np.ceil(min_samples_factor * n_unknowns))
    available = in_window.sum(axis=1)
    short = np.flatnonzero(available < n_unknowns)
    if short.size:
        raise ModelFitError(
            f"phases {np.round(phases_m[short], 3).tolist()} have only {available[short].tolist()} "
            f"samples within the phase window (+-{phase_window:.3g} rad) for {n_unknowns} unknowns; "
            "record more cycles or use fewer phases / a smaller model"
        )
    order = np.argsort(dist, axis=1)
    idx, used = [], np.empty(len(phases_m))
    for m in range(len(phases_m)):
        inside = int(np.sum(dist[m] < radius[m]))
        k = min(max(inside, need), int(available[m]))
        sel = order[m, :k]
        idx.append(sel)
        used[m] = radius[m] if inside >= need else dist[m, sel[-1]]
    return idx, used


def solve_local(X, Y, *, ridge=0.0, what="regression", phase=None, weight=None, covariance=False):
    """Least squares ``X beta ~ Y`` with column scaling; returns beta, rank, residual RMS.

    With ``covariance=True`` it also returns ``(U, S)``: the coefficients'
    covariance is ``kron(S, U)`` (``cov(beta[:, a], beta[:, b]) = S[a, b] U``)
    with ``U = (X^T X)^-1`` (P, P) — the ridge sandwich
    ``(X^T X + L)^-1 X^T X (X^T X + L)^-1`` when regularised — and ``S`` (k, k)
    the residual covariance with ``N - P`` degrees of freedom (the textbook
    OLS standard errors, for noise independent across samples).

    ``X`` (N, P), ``Y`` (N, k); ``weight`` (N,) > 0 makes it weighted least
    squares (rows scaled by ``sqrt(weight)``; the residual RMS is weighted too). Solved through the eigen-decomposition of the
    column-scaled Gram matrix (P x P; a few times faster than an SVD of X for
    the tall designs here); the numerical rank counts singular values above
    1e-5 of the largest. Raises :class:`ModelFitError` when rank-deficient
    and ``ridge == 0``.

    Parameters
    ----------
    X : ndarray (N, P)
        The design matrix.
    Y : ndarray (N, k)
        The outputs, one column per channel.
    ridge : float
        Tikhonov factor >= 0 (default 0: plain least squares); the penalty
        on every unknown is ``ridge * trace(Xs^T Xs) / P`` of the
        column-scaled design.
    what : str
        Who solves, for the error message (default ``"regression"``).
    phase : float, optional
        The regression's phase in radians, for the error message.
    weight : ndarray (N,), optional
        Positive sample weights (weighted least squares); None weighs every
        row alike.
    covariance : bool
        Also return the coefficients' covariance factors ``(U, S)`` (default False).

    Returns
    -------
    beta : ndarray (P, k)
        The coefficients.
    rank : int
        Numerical rank of the design.
    rms : ndarray (k,)
        Residual RMS per output (weighted when ``weight`` is given).
    (U, S) : tuple of ndarray (P, P) and (k, k)
        Only with ``covariance=True``: ``cov(beta[:, a], beta[:, b]) = S[a, b] U``.

    Raises
    ------
    ModelFitError
        When the design has rank below P and ``ridge == 0``.
    """
    N, P = X.shape
    if weight is not None:
        sw = np.sqrt(np.asarray(weight, dtype=float) / np.mean(weight))[:, None]
        X, Y = X * sw, Y * sw
    scale = np.sqrt(np.mean(X**2, axis=0))
    scale[scale == 0] = 1.0
    Xs = X / scale
    w, V = np.linalg.eigh(Xs.T @ Xs)  # w = singular values squared, ascending
    rank = int(np.sum(w > w[-1] * RANK_RTOL)) if P else 0
    rhs = V.T @ (Xs.T @ Y)
    if ridge > 0:
        lam = ridge * np.sum(w) / P  # ridge * trace(Xs^T Xs) / P
        gain = 1.0 / (w + lam)
        beta = V @ (rhs * gain[:, None])
        ucov = (V * (w * gain**2)) @ V.T
    else:
        if rank < P:
            where = "" if phase is None else f" at phase {phase:.3f} rad"
            raise ModelFitError(
                f"{what}{where}: the design has rank {rank} < {P} unknowns ({N} samples); "
                "the data do not excite every direction. Pass ridge > 0 (e.g. 1e-6) to "
                "regularise, or record more / noisier cycles"
            )
        beta = V @ (rhs / w[:, None])
        ucov = (V / w) @ V.T
    beta = beta / scale[:, None]
    resid = Y - X @ beta
    rms = np.sqrt(np.mean(resid**2, axis=0))
    if not covariance:
        return beta, rank, rms
    U = ucov / np.outer(scale, scale)
    S = resid.T @ resid / max(N - P, 1)
    return beta, rank, rms, (U, S)


def smooth_over_phase(phases_m, values, order):
    """Fourier series over phase of per-phase values (M, ...) -> FourierSeries of flattened values.

    Parameters
    ----------
    phases_m : ndarray (M,)
        The phases of the values, radians.
    values : ndarray (M, ...)
        One array per phase; flattened to (M, D) before fitting.
    order : int
        Fourier order of the series, capped at ``(M - 1) // 2`` (what M
        phases determine).

    Returns
    -------
    FourierSeries
        Of dimension D = the product of ``values.shape[1:]``.
    """
    M = len(phases_m)
    order = min(int(order), (M - 1) // 2)
    return FourierSeries.fit(phases_m, values.reshape(M, -1), order)
