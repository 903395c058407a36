"""Taylor-safe coefficient functions of the closed-form SE(2)/SE(3) exp and log maps.

The closed-form exp/log maps (:mod:`geogait.lie.se2`, :mod:`geogait.lie.se3`)
contain the coefficient functions ``sin t / t``, ``(1 - cos t) / t²``,
``(t - sin t) / t³`` and ``(1 - (t/2) cot(t/2)) / t²``. Each is evaluated
from its Taylor series below a switch point (``1e-4`` for the first, ``1`` for
the two that suffer from cancellation, with enough terms for ~1e-16 relative
truncation error) and from the direct formula above it, so the maps are
smooth and accurate to about one rounding error near the identity, including
at exactly zero rotation. ``(1 - cos t)`` is always computed as
``2 sin²(t/2)`` to avoid cancellation.

All names here are private to :mod:`geogait.lie` (no public API).
"""

from __future__ import annotations

import math

import numpy as np

__all__: list[str] = []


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
