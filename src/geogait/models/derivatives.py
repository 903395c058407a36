"""Shape derivatives of a connection ``A(r)``: complex step where the code allows, central differences otherwise.

``dA[..., a, i, j] = d A^a_i / d r_j`` (``A`` of shape ``(..., dim, n)``,
DESIGN.md §2), the input of the exterior derivative (thesis eq. 2.6).

* ``"complex"``: ``Im A(r + i h e_j) / h`` (Squire & Trapp 1998). No
  subtraction, so any tiny ``h`` is exact to rounding; the built-in systems
  (:mod:`geogait.systems`) compute in complex arithmetic when given complex
  shapes.
* ``"central"``: the fourth-order central stencil
  ``(-A(r+2h) + 8 A(r+h) - 8 A(r-h) + A(r-2h)) / 12 h``, error ``O(h^4)``
  plus rounding ``O(eps / h)``.
* ``"auto"``: complex step when the connection computes in complex
  arithmetic (it returns complex values, casts nothing to real on the way,
  and agrees with central differences at the first shape to
  :data:`AUTO_AGREEMENT`), otherwise central differences.

All ``n`` directions are evaluated in one batched call of the connection.
"""

from __future__ import annotations

from collections.abc import Callable

import warnings

import numpy as np
from numpy.exceptions import ComplexWarning

from geogait.errors import InputError

__all__ = ["connection_jacobian", "COMPLEX_STEP", "CENTRAL_STEP", "DERIVATIVE_METHODS"]

#: Complex step ``h``: far below sqrt(machine eps), so the O(h^2) truncation is below rounding.
COMPLEX_STEP = 1e-30
#: Step of the fourth-order central stencil, relative to ``max(1, |r|)``: balances the
#: O(h^4) truncation against O(eps/h) rounding (eps^(1/5) ~ 7e-4 for float64).
CENTRAL_STEP = 1e-3
DERIVATIVE_METHODS = ("auto", "complex", "central")
#: Relative agreement (to the largest entry) that ``"auto"`` asks of the complex step against the
#: central stencil at one shape before trusting it: the stencil's error is ~1e-10 on the built-in
#: systems, a connection that silently drops imaginary parts is off by O(1).
AUTO_AGREEMENT = 1e-6


def _batched(connection, r, offsets):
    """``connection(r + offsets)`` with offsets (n, n) broadcast over r (..., n): (..., n, dim, n)."""
    return np.asarray(connection(r[..., None, :] + offsets))


def _complex_step(connection, r):
    n = r.shape[-1]
    with warnings.catch_warnings():
        warnings.simplefilter("error", ComplexWarning)
        out = _batched(connection, r.astype(complex), 1j * COMPLEX_STEP * np.eye(n))
    if not np.iscomplexobj(out):
        return None
    return np.moveaxis(out.imag / COMPLEX_STEP, -3, -1)  # (..., dim, n, n_j)


def _central(connection, r, step):
    n = r.shape[-1]
    h = step * np.maximum(1.0, np.abs(r))  # (..., n)
    e = np.eye(n)
    f = [_batched(connection, r, k * h[..., None, :] * e) for k in (2, 1, -1, -2)]  # each (..., n_j, dim, n)
    d = (-f[0] + 8 * f[1] - 8 * f[2] + f[3]) / (12 * h[..., :, None, None])
    return np.moveaxis(d, -3, -1)


def connection_jacobian(connection: Callable, r, *, method: str = "auto", step: float = CENTRAL_STEP):
    """``d A^a_i / d r_j`` of ``connection`` (``r (..., n) -> A (..., dim, n)``) at shapes ``r``.

    Returns ``(A, dA)`` with ``A`` (..., dim, n) and ``dA`` (..., dim, n, n).
    ``method`` is one of :data:`DERIVATIVE_METHODS` (see the module
    docstring); ``step`` is the relative step of ``"central"``.

    Parameters
    ----------
    connection : callable
        ``r (..., n) -> A (..., dim, n)``, the local connection at shapes.
    r : array_like (..., n)
        Finite shapes (radians for joint angles).
    method : str
        ``"auto"`` (default), ``"complex"`` or ``"central"`` (keyword-only).
    step : float
        Relative step of the central stencil, ``h = step * max(1, |r|)``
        (keyword-only; > 0, default :data:`CENTRAL_STEP`).

    Returns
    -------
    A : ndarray (..., dim, n)
        The connection at ``r``.
    dA : ndarray (..., dim, n, n)
        ``dA[..., a, i, j] = d A^a_i / d r_j``, per unit of shape.

    Raises
    ------
    InputError
        For an unknown method, a non-positive step, non-finite shapes, a
        connection of the wrong shape, or ``method="complex"`` on a
        connection that does not compute in complex arithmetic.
    """
    if method not in DERIVATIVE_METHODS:
        raise InputError(f"connection_jacobian: method must be one of {DERIVATIVE_METHODS}, got {method!r}")
    if not (np.isfinite(step) and step > 0):
        raise InputError(f"connection_jacobian: step must be positive, got {step!r}")
    r = np.asarray(r, dtype=float)
    if r.ndim == 0 or not np.all(np.isfinite(r)):
        raise InputError(f"connection_jacobian: shapes must be a finite array (..., n), got {r.shape}")
    A = np.asarray(connection(r), dtype=float)
    if A.shape[:-2] != r.shape[:-1] or A.shape[-1] != r.shape[-1]:
        raise InputError(f"connection_jacobian: the connection of shapes {r.shape} has shape {A.shape}, "
                         f"expected (..., dim, {r.shape[-1]})")
    dA = None
    if method in ("auto", "complex"):
        try:
            dA = _complex_step(connection, r)
        except (TypeError, ValueError, ComplexWarning):
            dA = None
        if dA is not None and method == "auto":
            first = (0,) * (r.ndim - 1)
            check = _central(connection, r[first], step)
            if not np.allclose(dA[first], check, rtol=0, atol=AUTO_AGREEMENT * max(1.0, np.abs(check).max())):
                dA = None
        if dA is None and method == "complex":
            raise InputError("connection_jacobian: this connection does not compute in complex arithmetic "
                             "(it returned real values or failed for complex shapes); use method='central'")
    if dA is None:
        dA = _central(connection, r, step)
    return A, dA
