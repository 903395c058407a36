"""Spectra of periodic gait samples and the time-series frequency-response fit of the command map.

:class:`~geogait.optimize.command_map.CommandMap` works on gaits sampled on the
uniform phase grid and on trial records; this module holds what it builds on and
what needs no map: the checks of its sizes and grid samples, the Fourier
coefficients of periodic samples (:func:`harmonics`), their spectral phase
derivative (:func:`phase_derivative`), the trigonometric interpolation of a gait at
arbitrary phases, and the finite-impulse-response fit of a servo's response at the
gait's harmonics (:func:`fir_response`, the time-series estimate (b) of
:mod:`geogait.optimize.command_map`), kept apart so that the map's module holds the
map. Every name is importable from :mod:`geogait.optimize.command_map` as before.
"""

from __future__ import annotations

import math

import numpy as np

from geogait.errors import InputError, InputTypeError

__all__ = ["harmonics", "phase_derivative", "fir_response", "LEAD_TAPS", "MIN_SERIES_PERIODS", "UNIFORM_RTOL",
           "MAX_INFLATION", "VARIANCE_FLOOR"]

#: Non-causal taps of the impulse response (samples): tolerate set-points stamped up to 2 samples late.
LEAD_TAPS = 2
#: Fewest periods of samples a trial needs for the time-series estimate (b): the impulse response
#: has one period of taps, so 3 periods leave twice as many equations as unknowns.
MIN_SERIES_PERIODS = 3.0
#: Relative spread of the sample steps above which a trial is resampled onto a uniform grid
#: (linear interpolation, the same for set-points and executed joints) before the fit.
UNIFORM_RTOL = 1e-6
#: Largest factor by which the residual autocorrelation inflates the variance of (b).
MAX_INFLATION = 100.0
#: Least error variance of any estimate, so a zero residual does not divide by zero.
VARIANCE_FLOOR = 1e-30


# ---------------------------------------------------------------------------------------------
# validation


def _positive_int(name, value, who, *, minimum=1, optional=False):
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputTypeError(f"{who}: {name} must be an integer, got {type(value).__name__} {value!r}")
    if value < minimum:
        raise InputError(f"{who}: {name} must be >= {minimum}, got {value!r}")
    return int(value)


def _positive_float(name, value, who, *, allow_zero=False):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputTypeError(f"{who}: {name} must be a number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        raise InputError(f"{who}: {name} must be a {'non-negative' if allow_zero else 'positive'} finite "
                         f"number, got {value!r}")
    return value


def _grid_samples(x, name, n_joints, who, *, batched=False) -> np.ndarray:
    """``x`` as float (..., N, n_joints) samples on the uniform grid psi_j = 2 pi j / N, N even >= 4."""
    try:
        x = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise InputTypeError(f"{who}: {name} must be an array of gait samples (N, {n_joints}), "
                             f"got {type(x).__name__}") from None
    if n_joints == 1 and x.ndim == 1:
        x = x[:, None]
    if x.ndim < 2 or (x.ndim > 2 and not batched) or x.shape[-1] != n_joints:
        want = f"(..., N, {n_joints})" if batched else f"(N, {n_joints})"
        raise InputError(f"{who}: {name} must have shape {want} (samples on the uniform phase grid "
                         f"2 pi j / N, one column per actuated joint), got {x.shape}")
    N = x.shape[-2]
    if N < 4 or N % 2:
        raise InputError(f"{who}: {name} must have an even number N >= 4 of phase samples (the uniform "
                         f"grid 2 pi j / N), got N = {N}")
    if not np.all(np.isfinite(x)):
        bad = np.argwhere(~np.isfinite(x))[0]
        raise InputError(f"{who}: {name}{list(bad)} = {x[tuple(bad)]} is not finite; fix the gait")
    return x


def harmonics(x, axis: int = -2) -> np.ndarray:
    """Complex Fourier coefficients ``rfft(x) / N`` of periodic samples along ``axis`` (k = 0 .. N/2).

    A joint ``a cos(k psi) + b sin(k psi)`` has coefficient ``(a - i b) / 2`` at ``k`` (0 < k < N/2).

    Parameters
    ----------
    x : array_like
        Samples of one period on a uniform grid along ``axis`` (joint angles in rad, or any signal).
    axis : int, default -2
        The phase axis (time-first arrays (..., N, n)).

    Returns
    -------
    numpy.ndarray of complex
        ``x``'s shape with ``axis`` of length ``N // 2 + 1``, in the units of ``x``.
    """
    x = np.asarray(x, dtype=float)
    return np.fft.rfft(x, axis=axis) / x.shape[axis]


def phase_derivative(samples) -> np.ndarray:
    """Spectral ``d/dpsi`` of periodic samples (..., N, n) on the uniform grid (N even).

    Exact for trigonometric polynomials of degree below N/2; the Nyquist harmonic is dropped (its
    derivative vanishes on the grid). Use the parametrization's analytic derivative where there is one.

    Parameters
    ----------
    samples : array_like, shape (..., N, n)
        One period on the grid ``psi_j = 2 pi j / N``, N even >= 4 (rad).

    Returns
    -------
    numpy.ndarray, shape (..., N, n)
        ``d samples / d psi`` (rad per rad of phase).

    Raises
    ------
    InputError
        If the samples are not (..., N, n) with N even and >= 4.
    """
    x = np.asarray(samples, dtype=float)
    if x.ndim < 2 or x.shape[-2] < 4 or x.shape[-2] % 2:
        raise InputError(f"phase_derivative: samples must have shape (..., N, n) with N even >= 4, got {x.shape}")
    N = x.shape[-2]
    X = np.fft.rfft(x, axis=-2)
    k = np.arange(N // 2 + 1, dtype=float)
    k[-1] = 0.0
    return np.fft.irfft(X * (1j * k)[:, None], n=N, axis=-2)


def _interpolate_gait(grid_samples: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """The trigonometric interpolant of grid samples (N, n) at phases (T,): (T, n)."""
    N = grid_samples.shape[0]
    C = harmonics(grid_samples, axis=0)  # (N/2+1, n)
    w = np.full(N // 2 + 1, 2.0)
    w[0] = 1.0
    w[-1] = 1.0  # Nyquist: C_{N/2} cos(N psi / 2), real
    out = np.zeros((phase.size, grid_samples.shape[1]))
    for start in range(0, phase.size, 4096):  # (block, N/2+1) complex at a time
        ph = phase[start:start + 4096]
        E = np.exp(1j * np.outer(ph, np.arange(N // 2 + 1)))
        out[start:start + ph.size] = np.real(E @ (w[:, None] * C))
    return out


# ---------------------------------------------------------------------------------------------
# the time-series estimate (b)


def _uniform_series(t, u, y):
    """Sample step and (u, y) on a uniform grid; resampled by linear interpolation if the steps vary."""
    h = np.diff(t)
    dt = float(np.median(h))
    if np.max(np.abs(h - dt)) <= UNIFORM_RTOL * dt:
        return dt, u, y
    n = int(np.floor((t[-1] - t[0]) / dt)) + 1
    tu = t[0] + dt * np.arange(n)
    interp = lambda z: np.column_stack([np.interp(tu, t, z[:, j]) for j in range(z.shape[1])])  # noqa: E731
    return dt, interp(u), interp(y)


def fir_response(t, inputs, y, *, period: float, n_harmonics: int, lead: int = LEAD_TAPS):
    """Frequency responses of ``inputs -> y`` at the harmonics ``w_k = 2 pi k / period``, k = 0..n_harmonics.

    The time-series estimate (b) of the module docstring: per column ``j``, the least-squares fit
    ``y_m = sum_i sum_l h_il x_i,m-l + c`` with one period of taps ``l = -lead .. P-1-lead`` for every
    input ``x_i`` (a (T, n) array, or a list of them). ``t`` (T,), ``y`` (T, n). Returns one
    ``(G, var)`` per input (a list when ``inputs`` is a list): complex (K+1, n) responses and their
    error variances ``E|G_hat - G|^2`` (K+1, n), infinite at harmonics at or above the sampling's
    Nyquist frequency; or ``None`` when the record is shorter than :data:`MIN_SERIES_PERIODS` periods.

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times (time units); resampled onto a uniform grid if the steps vary.
    inputs : array_like (T, n), or a list of them
        The input signals (set-points, rad), one column per joint.
    y : array_like, shape (T, n)
        The output signals (executed joints, rad).
    period : float
        Duration of one cycle (time units); the taps span one period, ``P = round(period / dt)``.
    n_harmonics : int
        ``K``, the highest harmonic returned.
    lead : int, default LEAD_TAPS (2)
        Non-causal taps (samples).

    Returns
    -------
    tuple or list of tuple or None
        ``(G, var)`` per input as described above, or None for a record that is too short.
    """
    single = not isinstance(inputs, (list, tuple))
    xs = [np.asarray(x, dtype=float) for x in ([inputs] if single else inputs)]
    t = np.asarray(t, dtype=float)
    dt, stacked, y = _uniform_series(t, np.concatenate(xs, axis=1), np.asarray(y, dtype=float))
    n = y.shape[1]
    xs = [stacked[:, i * n:(i + 1) * n] for i in range(len(xs))]
    P = int(round(period / dt))
    T = y.shape[0]
    if P < 2 or T < MIN_SERIES_PERIODS * P:
        return None
    taps = np.arange(-lead, P - lead)
    first, last = P - 1 - lead, T - lead  # rows m with every x_{m-l} inside the record
    rows, q = last - first, len(xs)
    w = 2 * np.pi * np.arange(n_harmonics + 1) / period
    E = np.exp(-1j * np.outer(w, taps * dt))  # (K+1, P)
    out = [(np.empty((w.size, n), dtype=complex), np.empty((w.size, n))) for _ in xs]
    for j in range(n):
        X = np.empty((rows, q * P + 1))
        for i, x in enumerate(xs):
            for col, lag in enumerate(taps):  # column i P + col is x_i at m - lag, m = first .. last-1
                X[:, i * P + col] = x[first - lag:last - lag, j]
        X[:, -1] = 1.0
        target = y[first:last, j]
        U, s, Vt = np.linalg.svd(X, full_matrices=False)
        keep = s > s[0] * 1e-12
        coef = Vt[keep].T @ ((U[:, keep].T @ target) / s[keep])
        resid = target - X @ coef
        r0 = float(resid @ resid)
        s2 = r0 / max(rows - int(keep.sum()), 1)
        rho = float(resid[1:] @ resid[:-1]) / r0 if r0 > 0 else 0.0
        inflation = MAX_INFLATION if rho >= 1 else (min((1 + rho) / (1 - rho), MAX_INFLATION) if rho > 0 else 1.0)
        for i in range(q):
            G, var = out[i]
            G[:, j] = E @ coef[i * P:(i + 1) * P]
            B = E @ Vt[keep, i * P:(i + 1) * P].T / s[keep]  # G's sensitivity to the whitened coefficients
            var[:, j] = s2 * inflation * np.sum(np.abs(B) ** 2, axis=1)
    for G, var in out:
        G[0] = G[0].real
        np.maximum(var, VARIANCE_FLOOR, out=var)
        var[w * dt >= np.pi - 1e-12] = np.inf  # at or above the sampling Nyquist: not identified
    return out[0] if single else out
