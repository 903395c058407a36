"""Real Fourier series on the circle (phase in radians, period 2*pi).

A vector-valued series of order K is

    f(phi) = c_0 + sum_{k=1..K} a_k cos(k phi) + b_k sin(k phi),

with coefficients stored as one array ``coef`` of shape ``(2K+1, n)`` in the
order ``[c_0, a_1, b_1, a_2, b_2, ..., a_K, b_K]``, the same order as the
columns of :func:`fourier_basis`. Everything is vectorised over phases: a
phase array of shape ``(...)`` evaluates to values of shape ``(..., n)``.

Gaits (thesis eq. 2.3), reference gaits of the shape driver (eq. 2.18), the
Phaser corrections and the phase dependence of every model coefficient
(§2.4.2) are all series of this kind.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geogait.errors import GeogaitError
from geogait.data.fileio import FileFormatError, check_kind, state_array

__all__ = ["FourierSeries", "FourierError", "fourier_basis"]


class FourierError(GeogaitError, ValueError):
    """Bad coefficients, order or fitting data for a Fourier series (a ``ValueError``)."""


def fourier_basis(phi, order: int) -> np.ndarray:
    """Design matrix ``[1, cos phi, sin phi, ..., cos K phi, sin K phi]`` (the basis of thesis eq. 2.3).

    Parameters
    ----------
    phi : array_like (...)
        Phases in radians.
    order : int
        The highest harmonic ``K`` (0 = the constant alone).

    Returns
    -------
    ndarray (..., 2K+1)
        The columns in the order of :attr:`FourierSeries.coef`.

    Raises
    ------
    FourierError
        When ``order`` is not a non-negative integer.

    Examples
    --------
    >>> fourier_basis([0.0], 1).tolist()
    [[1.0, 1.0, 0.0]]
    """
    order = _check_order(order)
    phi = np.asarray(phi, dtype=float)
    k = np.arange(1, order + 1)
    kphi = phi[..., None] * k
    out = np.empty(phi.shape + (2 * order + 1,))
    out[..., 0] = 1.0
    out[..., 1::2] = np.cos(kphi)
    out[..., 2::2] = np.sin(kphi)
    return out


def _check_order(order) -> int:
    if int(order) != order or order < 0:
        raise FourierError(f"order must be a non-negative integer, got {order!r}")
    return int(order)


@dataclass(frozen=True)
class FourierSeries:
    """A vector-valued real Fourier series; see the module docstring.

    Parameters
    ----------
    coef : array of shape (2K+1, n) or (2K+1,)
        Coefficients ``[c_0, a_1, b_1, ..., a_K, b_K]``; a 1-D array is a
        scalar series (values of shape ``(..., 1)``).
    """

    coef: np.ndarray

    def __post_init__(self):
        coef = np.array(self.coef, dtype=float)
        if coef.ndim == 1:
            coef = coef[:, None]
        if coef.ndim != 2 or coef.shape[0] % 2 != 1:
            raise FourierError(
                "FourierSeries: coef must have shape (2K+1, n), got "
                f"{np.shape(self.coef)}"
            )
        if not np.all(np.isfinite(coef)):
            raise FourierError("FourierSeries: coef contains NaN or inf")
        coef.setflags(write=False)
        object.__setattr__(self, "coef", coef)

    # -- construction -------------------------------------------------------
    @classmethod
    def from_cos_sin(cls, mean, cos, sin) -> "FourierSeries":
        """Build from the mean and the cosine and sine coefficients.

        Parameters
        ----------
        mean : array_like (n,) or float
            ``c_0``.
        cos, sin : array_like (K, n)
            ``a_k`` and ``b_k``, k = 1..K.

        Returns
        -------
        FourierSeries

        Raises
        ------
        FourierError
            When ``cos`` and ``sin`` differ in shape.
        """
        mean = np.atleast_1d(np.asarray(mean, dtype=float))
        cos = np.asarray(cos, dtype=float).reshape(-1, mean.size)
        sin = np.asarray(sin, dtype=float).reshape(-1, mean.size)
        if cos.shape != sin.shape:
            raise FourierError(
                f"FourierSeries.from_cos_sin: cos {cos.shape} and sin "
                f"{sin.shape} must have the same shape (K, n)"
            )
        coef = np.empty((2 * cos.shape[0] + 1, mean.size))
        coef[0] = mean
        coef[1::2] = cos
        coef[2::2] = sin
        return cls(coef)

    @classmethod
    def fit(cls, phi, y, order: int, *, weights=None, ridge: float = 0.0):
        """Least-squares fit to samples ``y`` (N, n) at irregular phases ``phi`` (N,).

        Parameters
        ----------
        phi : array_like (N,)
            Phases in radians.
        y : array_like (N, n) or (N,)
            Values at those phases.
        order : int
            The highest harmonic ``K``.
        weights : array_like (N,), optional
            Non-negative weights of the squared residuals.
        ridge : float, default 0
            Adds ``ridge * |coef|^2`` (not on the mean) to regularise high orders.

        Returns
        -------
        FourierSeries

        Raises
        ------
        FourierError
            (a ``ValueError``) when there are fewer samples than coefficients,
            when data or weights are not finite, or shapes disagree.

        Examples
        --------
        >>> import numpy as np
        >>> phi = np.linspace(0, 2 * np.pi, 50, endpoint=False)
        >>> FourierSeries.fit(phi, 1 + np.cos(phi), 2).coef[:2, 0].round(6).tolist()
        [1.0, 1.0]
        """
        order = _check_order(order)
        phi = np.asarray(phi, dtype=float).reshape(-1)
        y = np.asarray(y, dtype=float)
        scalar = y.ndim == 1
        y = y.reshape(phi.size, -1) if not scalar else y[:, None]
        if y.shape[0] != phi.size:
            raise FourierError(
                f"FourierSeries.fit: {phi.size} phases but {y.shape[0]} samples"
            )
        n_coef = 2 * order + 1
        if phi.size < n_coef:
            raise FourierError(
                f"FourierSeries.fit: {phi.size} samples cannot determine "
                f"{n_coef} coefficients of order {order}; lower the order or "
                "give more samples"
            )
        if not (np.all(np.isfinite(phi)) and np.all(np.isfinite(y))):
            raise FourierError("FourierSeries.fit: phases or values contain NaN/inf")
        X = fourier_basis(phi, order)
        if weights is not None:
            w = np.asarray(weights, dtype=float).reshape(-1)
            if w.shape != phi.shape or not np.all(np.isfinite(w)) or np.any(w < 0):
                raise FourierError(
                    f"FourierSeries.fit: weights must be {phi.size} finite non-negative numbers"
                )
            w = np.sqrt(w)
            X, y = X * w[:, None], y * w[:, None]
        if ridge > 0:
            reg = np.sqrt(ridge) * np.eye(n_coef)[1:]
            X = np.vstack([X, reg])
            y = np.vstack([y, np.zeros((n_coef - 1, y.shape[1]))])
        coef, *_ = np.linalg.lstsq(X, y, rcond=None)
        return cls(coef)

    # -- state protocol (geogait.data.fileio) ---------------------------------------
    def to_state(self) -> dict:
        """The series as a state dict (``kind``, ``coef``) for :func:`geogait.data.fileio.save_state`."""
        return {"kind": "FourierSeries", "coef": self.coef}

    @classmethod
    def from_state(cls, state) -> "FourierSeries":
        """Rebuild a series from :meth:`to_state`; a malformed state raises ``FileFormatError``.

        Parameters
        ----------
        state : dict
            ``{"kind": "FourierSeries", "coef": ...}``; ``coef`` must be a finite float
            array of shape ``(2K+1, n)``.

        Returns
        -------
        FourierSeries

        Raises
        ------
        FileFormatError
            When the state is malformed.
        """
        what = "FourierSeries.from_state"
        coef = state_array(check_kind(state, "FourierSeries"), "coef", what=what, kind="f", ndim=2)
        if coef.shape[0] % 2 != 1 or coef.shape[1] < 1:
            raise FileFormatError(f"{what}: 'coef' has shape {coef.shape}; expected (2K+1, n)")
        return cls(coef)

    # -- properties ---------------------------------------------------------
    @property
    def order(self) -> int:
        """The highest harmonic ``K``."""
        return (self.coef.shape[0] - 1) // 2

    @property
    def dim(self) -> int:
        """The number ``n`` of components."""
        return self.coef.shape[1]

    @property
    def mean(self) -> np.ndarray:
        """``c_0`` (n,)."""
        return self.coef[0]

    @property
    def cos(self) -> np.ndarray:
        """``a_k`` (K, n)."""
        return self.coef[1::2]

    @property
    def sin(self) -> np.ndarray:
        """``b_k`` (K, n)."""
        return self.coef[2::2]

    # -- evaluation ---------------------------------------------------------
    def __call__(self, phi) -> np.ndarray:
        """Values at phases ``phi``.

        Parameters
        ----------
        phi : array_like (...)
            Phases in radians.

        Returns
        -------
        ndarray (..., n)
        """
        return fourier_basis(phi, self.order) @ self.coef

    def derivative(self, n: int = 1) -> "FourierSeries":
        """The ``n``-th derivative with respect to phase, as a series.

        Parameters
        ----------
        n : int, default 1
            The order of the derivative (0 = the series itself).

        Returns
        -------
        FourierSeries

        Raises
        ------
        FourierError
            When ``n`` is not a non-negative integer.
        """
        n = _check_order(n)
        k = np.arange(1, self.order + 1)[:, None]
        a, b = self.cos, self.sin
        for _ in range(n):
            a, b = k * b, -k * a
        return FourierSeries.from_cos_sin(np.zeros(self.dim) if n else self.mean, a, b)

    def integral(self) -> "FourierSeries":
        """The zero-mean periodic antiderivative.

        The mean term ``c_0`` would integrate to ``c_0 * phi``, which is not
        periodic; it is dropped (check :attr:`mean` when it matters, e.g. the
        mean of a fitted shape velocity should be close to zero).
        """
        k = np.arange(1, self.order + 1)[:, None]
        return FourierSeries.from_cos_sin(
            np.zeros(self.dim), -self.sin / k, self.cos / k
        )

    def with_order(self, order: int) -> "FourierSeries":
        """Truncate or zero-pad to ``order``.

        Parameters
        ----------
        order : int
            The new highest harmonic.

        Returns
        -------
        FourierSeries
        """
        order = _check_order(order)
        coef = np.zeros((2 * order + 1, self.dim))
        m = min(order, self.order)
        coef[: 2 * m + 1] = self.coef[: 2 * m + 1]
        return FourierSeries(coef)

    def shifted(self, offset: float) -> "FourierSeries":
        """The series ``phi -> f(phi + offset)``.

        Parameters
        ----------
        offset : float
            Radians.

        Returns
        -------
        FourierSeries
        """
        k = np.arange(1, self.order + 1)[:, None]
        c, s = np.cos(k * offset), np.sin(k * offset)
        a, b = self.cos, self.sin
        return FourierSeries.from_cos_sin(self.mean, a * c + b * s, b * c - a * s)

    def __add__(self, other: "FourierSeries") -> "FourierSeries":
        if not isinstance(other, FourierSeries):
            return NotImplemented
        K = max(self.order, other.order)
        return FourierSeries(self.with_order(K).coef + other.with_order(K).coef)

    def __mul__(self, scale) -> "FourierSeries":
        return FourierSeries(self.coef * np.asarray(scale, dtype=float))

    __rmul__ = __mul__
