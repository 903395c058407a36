"""The numerical pieces of :func:`geogait.phase.gait.extract_gait` (thesis §2.4.1, eqs. 2.15-2.17).

The matched filter that combines the gait's Fourier fit with the integral of
its velocity fit, the integration of a velocity series over phase, the
heteroskedasticity-and-autocorrelation-consistent variance of a regression's
coefficients, and the phase-binned fit of the offset covariance ``C(phi)``.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import fftconvolve

from geogait.phase.fourier import FourierSeries
from geogait.phase.gait_inputs import GaitError

__all__: list[str] = []


def _matched_filter(theta0, omega, v0, v_omega, period, order):
    """Steps 3-4 of the module docstring: the integral of omega and the inverse-variance combination.

    Returns ``(theta, w)``: the matched-filter series and the weight of ``theta0`` per coefficient.
    """
    theta1 = _integrate_velocity(omega, period, theta0.mean)
    k = np.arange(1, order + 1)[:, None]
    scale2 = (period / (2 * np.pi * k)) ** 2
    v1 = np.zeros_like(v0)
    v1[1::2] = scale2 * v_omega[2::2]  # a_k[theta1] from b_k[omega]
    v1[2::2] = scale2 * v_omega[1::2]  # b_k[theta1] from a_k[omega]
    total = v0 + v1
    w = np.ones_like(v0)
    ok = total > 0
    w[ok] = v1[ok] / total[ok]
    w[0] = 1.0
    return FourierSeries(w * theta0.coef + (1 - w) * theta1.coef), w


def _integrate_velocity(omega: FourierSeries, period: float, mean) -> FourierSeries:
    """``(period / 2 pi) * integral omega d phi`` with the given mean."""
    integral = omega.integral() * (period / (2 * np.pi))
    coef = np.array(integral.coef)
    coef[0] = mean
    return FourierSeries(coef)


def _hac_variance(G: np.ndarray, e: np.ndarray, window: int) -> np.ndarray:
    """Tapered HAC variance of the coefficient errors ``G @ e``; shape (p, n).

    For each component ``i`` the score series ``s_n = G[:, n] e[n, i]``
    (T, p) is convolved with the Hann taper ``h_j = sin^2(pi (j+1) / (L+1))``,
    ``j = 0 .. L-1`` (full convolution); the variance is
    ``sum_m (h * s)_m^2 / sum_j h_j^2``, i.e. the sum of the score's
    autocovariances weighted by the taper's normalised autocorrelation (a
    positive lag window whose spectral side lobes decay fast, so the large
    low-frequency power of slowly varying shape noise does not leak into the
    variance of the harmonics). ``L = 1`` gives White's ``sum_n s_n^2``.
    """
    L = int(window)
    h = np.sin(np.pi * (np.arange(L) + 1) / (L + 1)) ** 2
    out = np.empty((G.shape[0], e.shape[1]))
    for i in range(e.shape[1]):
        scores = G.T * e[:, i:i + 1]  # (T, p)
        tapered = fftconvolve(scores, h[:, None], axes=0) if L > 1 else scores
        out[:, i] = np.sum(tapered**2, axis=0) / np.sum(h**2)
    return out


def _fit_covariance(wrapped, delta, n_bins, cov_order, floor, where):
    n = delta.shape[1]
    width = 2 * np.pi / n_bins
    idx = np.minimum((wrapped / width).astype(int), n_bins - 1)
    counts = np.bincount(idx, minlength=n_bins)
    if np.any(counts == 0):
        empty = np.flatnonzero(counts == 0)
        raise GaitError(f"{where}: {empty.size} of the n_bins={n_bins} phase bins receive no "
                         f"samples (first: bin {int(empty[0])}); lower n_bins or give more data")
    iu = np.triu_indices(n)
    outer = delta[:, iu[0]] * delta[:, iu[1]]  # (T, m) unique entries of delta delta^T
    sums = np.zeros((n_bins, outer.shape[1]))
    np.add.at(sums, idx, outer)
    entries = sums / counts[:, None]
    centres = (np.arange(n_bins) + 0.5) * width
    covariance = FourierSeries.fit(centres, entries, cov_order, weights=counts)
    diag = np.flatnonzero(iu[0] == iu[1])
    mean_trace = float(np.sum(entries[:, diag] * counts[:, None]) / counts.sum())
    return covariance, floor * mean_trace / n
