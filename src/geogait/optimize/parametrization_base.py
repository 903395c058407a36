"""The interface of gait parametrizations, their error, and the bump basis the bump families share.

:class:`GaitParametrization` is what the optimizer, its objectives and the
checkpoints see of a family of gaits (parameters ``(..., P)`` and phases
``(N,)`` to shapes ``(..., N, n)``); :func:`bump_basis` evaluates the
compactly supported cosine bumps of eq. 2.20 (cached per phase grid). They live
here, below the families of :mod:`geogait.optimize.parametrize` (which documents
the families and the bump), so that module holds the families and the operations
on them; every name is importable from :mod:`geogait.optimize.parametrize` as before.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from geogait.errors import GeogaitError

__all__ = ["GaitParametrization", "ParametrizationError", "bump_basis", "MAX_CHECKPOINT_PARAMETER"]

#: Largest |parameter| a stored gait (a checkpoint's history, a library's gaits) may hold (issue 25,
#: item 4). A gait parameter is an offset, an amplitude or a bump height in radians (bounded through the
#: gait by :func:`geogait.sources.hardware.source.check_plausible_gait`, |r| <= 4 pi) or a phase in radians, which
#: moves by a fraction of a radian per step; 1e3 rad is about 160 turns of a phase, beyond any run's drift.
MAX_CHECKPOINT_PARAMETER = 1e3


class ParametrizationError(GeogaitError, ValueError):
    """A parameter mask, a locked joint or a parametrization description is not valid."""


#: Bump bases kept for reuse: the optimizer samples every candidate on the same phase grid, and
#: rebuilding the basis was most of the cost of ``shapes`` (``benchmarks/speed.py``).
_BASIS_CACHE: dict = {}
_BASIS_CACHE_SIZE = 64


def bump_basis(phi, n_bumps: int, overlap: float = 2.0, *, derivative: bool = False) -> np.ndarray:
    """Bump values w(phi - 2 pi k / N_o) (or their phase derivatives), shape (N, n_bumps).

    Bases of phase grids of at most 4096 phases are cached (keyed by the
    phases' bytes) and returned read-only.

    Parameters
    ----------
    phi : array_like, shape (N,)
        Phases, in radians.
    n_bumps : int
        ``N_o``, the number of bumps, centred at ``2 pi k / N_o``.
    overlap : float, default 2
        ``f`` of ``w(x) = 1 + cos(x N_o / f)``: the number of bumps covering each phase (1 is eq. 2.20 as
        printed).
    derivative : bool, default False
        Return ``dw/dphi`` (per radian) instead of ``w``.

    Returns
    -------
    numpy.ndarray, shape (N, n_bumps)
        Read-only when cached.
    """
    phi = np.asarray(phi, dtype=float)
    if phi.ndim == 1 and phi.size <= 4096:
        key = (phi.tobytes(), int(n_bumps), float(overlap), bool(derivative))
        hit = _BASIS_CACHE.get(key)
        if hit is None:
            if len(_BASIS_CACHE) >= _BASIS_CACHE_SIZE:
                _BASIS_CACHE.clear()
            hit = _bump_basis(phi, n_bumps, overlap, derivative)
            hit.setflags(write=False)
            _BASIS_CACHE[key] = hit
        return hit
    return _bump_basis(phi, n_bumps, overlap, derivative)


def _bump_basis(phi, n_bumps, overlap, derivative):
    centres = 2 * np.pi * np.arange(n_bumps) / n_bumps
    x = (phi[:, None] - centres + np.pi) % (2 * np.pi) - np.pi  # wrapped distance to centre
    s = n_bumps / overlap
    inside = np.abs(x * s) < np.pi
    if derivative:
        return np.where(inside, -s * np.sin(x * s), 0.0)
    return np.where(inside, 1.0 + np.cos(x * s), 0.0)


def _check_sizes(who, shape_dim, n_bumps, overlap):
    if int(shape_dim) != shape_dim or shape_dim < 1:
        raise ValueError(f"{who}: shape_dim must be a positive integer, got {shape_dim!r}")
    if int(n_bumps) != n_bumps or n_bumps < 0:
        raise ValueError(f"{who}: n_bumps must be a non-negative integer, got {n_bumps!r}")
    if not (np.isfinite(overlap) and overlap > 0):
        raise ValueError(f"{who}: overlap must be positive and finite, got {overlap!r}")
    if n_bumps and overlap > n_bumps:
        raise ValueError(f"{who}: overlap must be at most n_bumps ({n_bumps}), got {overlap!r}: "
                         "a wider bump would wrap around the whole cycle")


class GaitParametrization(ABC):
    """Maps parameters ``p`` (..., P) to shapes ``r(phi)`` (..., N, n); see the module docstring."""

    shape_dim: int
    n_params: int

    @abstractmethod
    def shapes(self, p, phi) -> np.ndarray:
        """r(phi) for parameters p (..., P) at phases phi (N,): (..., N, n).

        Parameters
        ----------
        p : array_like, shape (..., P)
            Parameter vectors; leading axes are a batch.
        phi : array_like, shape (N,)
            Phases, in radians.

        Returns
        -------
        numpy.ndarray, shape (..., N, n)
            Joint angles (rad).
        """

    @abstractmethod
    def phase_derivative(self, p, phi) -> np.ndarray:
        """dr/dphi, (..., N, n).

        Parameters
        ----------
        p : array_like, shape (..., P)
            Parameter vectors; leading axes are a batch.
        phi : array_like, shape (N,)
            Phases, in radians.

        Returns
        -------
        numpy.ndarray, shape (..., N, n)
            The phase derivative of the joint angles (rad per rad of phase).
        """

    def gait(self, p):
        """The gait of one parameter vector as a callable of phase: phases (...) -> shapes (..., n).

        Parameters
        ----------
        p : array_like, shape (P,)
            One parameter vector.

        Returns
        -------
        callable
            ``gait(phi)``: phases (...) in radians -> joint angles (..., n) in radians.

        Raises
        ------
        ValueError
            If ``p`` is not one finite vector of ``n_params`` parameters.
        """
        p = self.check(p)
        if p.ndim != 1:
            raise ValueError(f"{type(self).__name__}.gait: one parameter vector (P,) expected, got {p.shape}")

        def gait(phi):
            phi = np.asarray(phi, dtype=float)
            return self.shapes(p, phi.reshape(-1)).reshape(phi.shape + (self.shape_dim,))

        return gait

    def joint_parameters(self, i: int) -> np.ndarray:
        """Indices (into the flat parameter vector) of the parameters of shape variable ``i``.

        The families here lay parameters out as three per-joint scalars
        (blocks of length n) followed by each joint's bumps; a subclass with
        another layout overrides this.

        Parameters
        ----------
        i : int
            The shape variable (joint), ``-n <= i < n`` (negative counts from the end).

        Returns
        -------
        numpy.ndarray of int
            Indices into the flat parameter vector.

        Raises
        ------
        ParametrizationError
            If ``i`` is not an integer in range.
        """
        if isinstance(i, bool) or int(i) != i or not -self.shape_dim <= i < self.shape_dim:
            raise ParametrizationError(f"{type(self).__name__}.joint_parameters: joint must be an integer "
                                       f"in [0, {self.shape_dim}), got {i!r}")
        i, n = int(i) % self.shape_dim, self.shape_dim
        k = (self.n_params - 3 * n) // n  # bumps per joint
        return np.concatenate([np.arange(3) * n + i, 3 * n + i * k + np.arange(k)])

    def check(self, p) -> np.ndarray:
        """The parameters as a float array, checked.

        Parameters
        ----------
        p : array_like, shape (..., P)
            Parameter vectors.

        Returns
        -------
        numpy.ndarray, shape (..., P)

        Raises
        ------
        ValueError
            If the last axis is not ``n_params`` long or a parameter is NaN or infinite.
        """
        p = np.asarray(p, dtype=float)
        if p.shape[-1:] != (self.n_params,):
            raise ValueError(f"{type(self).__name__}: parameters must have shape (..., {self.n_params}), got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError(f"{type(self).__name__}: parameters contain NaN or inf")
        return p

    def _check_phi(self, phi):
        phi = np.asarray(phi, dtype=float)
        if phi.ndim != 1:
            raise ValueError(f"{type(self).__name__}: phases must be a 1-D array, got shape {phi.shape}")
        return phi
