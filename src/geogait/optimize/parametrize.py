"""Gait parametrizations: flat parameter vectors <-> closed shape curves r(phi).

The families here (two of them the thesis's ellipse-plus-bumps gaits) are evaluated for
many parameter vectors and phases at once: ``p`` of shape ``(..., P)`` and
phases ``phi`` of shape ``(N,)`` give shapes ``(..., N, n)``.

* :class:`EllipseBumps` — eqs. 2.19–2.21: per shape variable
  ``r_i = c_i + a_i sin(phi + phi_i) + sum_k u_ik w(phi - 2 pi k / N_o)``,
  parameters ``p_i = (c_i, a_i, phi_i, u_i0..u_i(N_o-1))``; for 8 joints at
  ``N_o = 30`` that is 264 parameters.
* :class:`FourierStroke` — a truncated Fourier series per shape variable (the
  smooth strokes of :mod:`geogait.geometry`).
* :class:`BasePointBumps` — eqs. 3.10–3.12: ``r_i = c_i + (b_i - c_i) cos phi
  + a_i sin phi + sum_k u_ik w(phi - 2 pi k / N_o)`` with the bumps whose
  support contains ``phi = 0`` left out, so ``r(0) = b`` exactly (a gait
  library's gaits can share a base point).

The bump (eq. 2.20) is ``w(x) = 1 + cos(x N_o / f)`` for ``|x N_o / f| < pi``
and 0 outside, centred every ``2 pi / N_o``. Eq. 2.20 as printed has
``f = 1``: neighbouring bumps just touch, so a constant offset is not
representable by bumps and the bumps' slope is pinned to zero at every
junction. We default to ``overlap f = 2`` (each phase covered by two bumps,
which sum to a constant): a smoother, better conditioned family; ``f = 1``
reproduces the printed form. (Eq. 3.11 prints ``cos(x f N_o)``, bumps
narrowing as ``f`` grows; we use the same ``x N_o / f`` convention for both
families, so ``BasePointBumps(n, 18, overlap=3)`` keeps 15 bumps, not the
thesis's 16.) Everything is linear in the parameters except
the phases ``phi_i`` of :class:`EllipseBumps`.
"""

from __future__ import annotations

import numpy as np

from geogait.data.trajectory import TrajectoryError, joint_mask
from geogait.optimize.parametrization_base import (MAX_CHECKPOINT_PARAMETER, GaitParametrization,  # noqa: F401
                                                  ParametrizationError, _bump_basis, _check_sizes, bump_basis)

__all__ = ["parametrization_to_dict", "parametrization_from_dict", "GaitParametrization", "EllipseBumps",
           "BasePointBumps", "FourierStroke", "MaskedParametrization", "ParametrizationError", "lock_joint",
           "drop_joint", "largest_amplitude_joint", "bump_basis", "MAX_CHECKPOINT_PARAMETER"]


class EllipseBumps(GaitParametrization):
    """Ellipse + compactly supported cosine bumps (eqs. 2.19–2.21).

    Parameter layout (flat, length ``n (3 + N_o)``): ``[c (n), a (n),
    phase (n), u (n, N_o) row by row]``; :meth:`pack` / :meth:`unpack`
    convert from and to named parts.

    Parameters
    ----------
    shape_dim : int
        ``n``, the number of shape variables (joints); a positive integer.
    n_bumps : int, default 30
        ``N_o``, the bumps per shape variable, centred every ``2 pi / N_o``; 0 for ellipses only.
    overlap : float, default 2
        ``f``, the bumps covering each phase (:func:`bump_basis`; 1 is the printed eq. 2.20); at most
        ``n_bumps``.

    Raises
    ------
    ValueError
        If a size is not a valid integer or ``overlap`` is not positive, finite and at most ``n_bumps``.
    """

    def __init__(self, shape_dim: int, n_bumps: int = 30, overlap: float = 2.0):
        _check_sizes("EllipseBumps", shape_dim, n_bumps, overlap)
        self.shape_dim, self.n_bumps, self.overlap = int(shape_dim), int(n_bumps), float(overlap)
        self.n_params = self.shape_dim * (3 + self.n_bumps)

    def __repr__(self):
        return f"EllipseBumps(shape_dim={self.shape_dim}, n_bumps={self.n_bumps}, overlap={self.overlap})"

    def pack(self, c=None, a=None, phase=None, u=None) -> np.ndarray:
        """The flat parameter vector of named parts (a part not given is zeros).

        Parameters
        ----------
        c : array_like, shape (n,), optional
            Offsets ``c_i``, rad.
        a : array_like, shape (n,), optional
            Amplitudes ``a_i``, rad.
        phase : array_like, shape (n,), optional
            Phases ``phi_i``, rad.
        u : array_like, shape (n, N_o), optional
            Bump heights ``u_ik``, rad.

        Returns
        -------
        numpy.ndarray, shape (n (3 + N_o),)
        """
        n, K = self.shape_dim, self.n_bumps
        parts = [np.zeros(n) if c is None else c, np.zeros(n) if a is None else a,
                 np.zeros(n) if phase is None else phase, np.zeros((n, K)) if u is None else u]
        return np.concatenate([np.asarray(parts[0], float).reshape(n), np.asarray(parts[1], float).reshape(n),
                               np.asarray(parts[2], float).reshape(n), np.asarray(parts[3], float).reshape(n * K)])

    def unpack(self, p):
        """The named parts ``(c, a, phase, u)`` of parameters ``p``, the inverse of :meth:`pack`.

        Parameters
        ----------
        p : array_like, shape (..., P)
            Parameter vectors.

        Returns
        -------
        tuple of numpy.ndarray
            ``c``, ``a``, ``phase`` (..., n) and ``u`` (..., n, N_o).
        """
        p = self.check(p)
        n, K = self.shape_dim, self.n_bumps
        return (p[..., :n], p[..., n:2 * n], p[..., 2 * n:3 * n], p[..., 3 * n:].reshape(p.shape[:-1] + (n, K)))

    def reciprocal(self, joints, amplitude: float = 1.0) -> np.ndarray:
        """Parameters of the thesis's reciprocal initial gait: ``r_j = amplitude sin(phi)`` on ``joints``.

        Parameters
        ----------
        joints : iterable of int
            The shape variables that move; the others stay at 0.
        amplitude : float, default 1
            The amplitude, rad.

        Returns
        -------
        numpy.ndarray, shape (P,)
        """
        a = np.zeros(self.shape_dim)
        a[list(joints)] = amplitude
        return self.pack(a=a)

    def fit(self, phi, r, *, ridge: float = 1e-6) -> np.ndarray:
        """Parameters whose gait best matches samples ``r`` (K, n) at phases ``phi`` (K,).

        For a gait recorded from another controller (the gait estimate of a
        trial), so it can be optimised in this parametrization. The model is
        linear in ``(c, s, k, u)`` with ``a sin(phi + phase) = s sin(phi) +
        k cos(phi)``: one ridge-regularised least-squares solve per joint
        (``ridge`` times the design's largest eigenvalue keeps it well posed,
        as the bumps and ``c`` overlap), then ``a = hypot(s, k)`` and
        ``phase = atan2(k, s)``. A gait of this parametrization is recovered
        to about ``sqrt(ridge)`` of its size.

        Parameters
        ----------
        phi : array_like, shape (K,)
            Phases of the samples, rad.
        r : array_like, shape (K, n)
            Joint angles at those phases, rad.
        ridge : float, default 1e-6
            Ridge weight, relative to the largest eigenvalue of the design's Gram matrix.

        Returns
        -------
        numpy.ndarray, shape (P,)

        Raises
        ------
        ValueError
            If the samples have the wrong shape, are fewer than 3 or are not finite.
        """
        phi = self._check_phi(phi)
        r = np.asarray(r, dtype=float)
        if r.shape != (phi.size, self.shape_dim):
            raise ValueError(f"EllipseBumps.fit: samples must have shape ({phi.size}, {self.shape_dim}), got {r.shape}")
        if phi.size < 3 or not np.all(np.isfinite(r)) or not np.all(np.isfinite(phi)):
            raise ValueError("EllipseBumps.fit: need at least 3 finite samples")
        X = np.column_stack([np.ones_like(phi), np.sin(phi), np.cos(phi),
                             bump_basis(phi, self.n_bumps, self.overlap)])
        G = X.T @ X
        lam = ridge * max(np.linalg.eigvalsh(G)[-1], 1e-300)
        coef = np.linalg.solve(G + lam * np.eye(G.shape[0]), X.T @ r)  # (3 + N_o, n)
        c, s, k, u = coef[0], coef[1], coef[2], coef[3:].T
        return self.pack(c=c, a=np.hypot(s, k), phase=np.arctan2(k, s), u=u)

    def shapes(self, p, phi):
        c, a, ph, u = self.unpack(p)
        phi = self._check_phi(phi)
        W = bump_basis(phi, self.n_bumps, self.overlap)  # (N, K)
        ell = a[..., None, :] * np.sin(phi[:, None] + ph[..., None, :])
        return c[..., None, :] + ell + np.einsum("nk,...ik->...ni", W, u)

    def phase_derivative(self, p, phi):
        _, a, ph, u = self.unpack(p)
        phi = self._check_phi(phi)
        dW = bump_basis(phi, self.n_bumps, self.overlap, derivative=True)
        return a[..., None, :] * np.cos(phi[:, None] + ph[..., None, :]) + np.einsum("nk,...ik->...ni", dW, u)


class BasePointBumps(GaitParametrization):
    """Base-point ellipse + bumps (eqs. 3.10–3.12); ``r(0) = b``.

    Parameter layout: ``[c (n), b (n), a (n), u (n, K)]`` with ``K`` the
    bumps kept (those whose support misses phase 0).

    Parameters
    ----------
    shape_dim : int
        ``n``, the number of shape variables (joints); a positive integer.
    n_bumps : int, default 18
        ``N_o``, the bumps per shape variable, centred every ``2 pi / N_o``; 0 for no bumps.
    overlap : float, default 2
        ``f``, the bumps covering each phase (:func:`bump_basis`; 1 is the printed eq. 3.11); at most
        ``n_bumps``.

    Raises
    ------
    ValueError
        If a size is not a valid integer or ``overlap`` is not positive, finite and at most ``n_bumps``.
    """

    def __init__(self, shape_dim: int, n_bumps: int = 18, overlap: float = 2.0):
        _check_sizes("BasePointBumps", shape_dim, n_bumps, overlap)
        self.shape_dim, self.n_bumps, self.overlap = int(shape_dim), int(n_bumps), float(overlap)
        zero = bump_basis(np.zeros(1), self.n_bumps, self.overlap)[0] if self.n_bumps else np.zeros(0)
        self._kept = np.flatnonzero(zero == 0.0)
        self.n_kept = self._kept.size
        self.n_params = self.shape_dim * (3 + self.n_kept)

    def __repr__(self):
        return f"BasePointBumps(shape_dim={self.shape_dim}, n_bumps={self.n_bumps}, overlap={self.overlap})"

    def pack(self, c=None, b=None, a=None, u=None) -> np.ndarray:
        """The flat parameter vector of named parts (a part not given is zeros).

        Parameters
        ----------
        c : array_like, shape (n,), optional
            Centres ``c_i`` of the ellipses, rad.
        b : array_like, shape (n,), optional
            The base point ``b_i = r_i(0)``, rad.
        a : array_like, shape (n,), optional
            Amplitudes ``a_i`` of ``sin phi``, rad.
        u : array_like, shape (n, K), optional
            Heights of the kept bumps, rad.

        Returns
        -------
        numpy.ndarray, shape (n (3 + K),)
        """
        n, K = self.shape_dim, self.n_kept
        z = np.zeros(n)
        return np.concatenate([np.asarray(z if v is None else v, float).reshape(n) for v in (c, b, a)]
                              + [np.asarray(np.zeros((n, K)) if u is None else u, float).reshape(n * K)])

    def unpack(self, p):
        """The named parts ``(c, b, a, u)`` of parameters ``p``, the inverse of :meth:`pack`.

        Parameters
        ----------
        p : array_like, shape (..., P)
            Parameter vectors.

        Returns
        -------
        tuple of numpy.ndarray
            ``c``, ``b``, ``a`` (..., n) and ``u`` (..., n, K).
        """
        p = self.check(p)
        n, K = self.shape_dim, self.n_kept
        return (p[..., :n], p[..., n:2 * n], p[..., 2 * n:3 * n], p[..., 3 * n:].reshape(p.shape[:-1] + (n, K)))

    def _basis(self, phi, derivative=False):
        if self.n_bumps == 0:
            return np.zeros((phi.size, 0))
        return bump_basis(phi, self.n_bumps, self.overlap, derivative=derivative)[:, self._kept]

    def shapes(self, p, phi):
        c, b, a, u = self.unpack(p)
        phi = self._check_phi(phi)
        cos, sin = np.cos(phi)[:, None], np.sin(phi)[:, None]
        # c (1 - cos) + b cos, with 1 - cos = 2 sin^2(phi/2), so that r(0) == b exactly
        return (c[..., None, :] * (2 * np.sin(phi / 2) ** 2)[:, None] + b[..., None, :] * cos
                + a[..., None, :] * sin + np.einsum("nk,...ik->...ni", self._basis(phi), u))

    def phase_derivative(self, p, phi):
        c, b, a, u = self.unpack(p)
        phi = self._check_phi(phi)
        cos, sin = np.cos(phi)[:, None], np.sin(phi)[:, None]
        return (-(b - c)[..., None, :] * sin + a[..., None, :] * cos
                + np.einsum("nk,...ik->...ni", self._basis(phi, True), u))


class MaskedParametrization(GaitParametrization):
    """A parametrization over some of another's parameters, the rest held fixed (a parameter mask).

    ``q`` (..., Q) are the free parameters; :meth:`expand` puts them into a
    full vector of ``base`` (the others taken from ``values``) and
    :meth:`restrict` takes them out again. Shapes, phase derivatives and
    gaits are the base's at the expanded parameters, so everything
    downstream (objective, gradient, Mahalanobis step) sees a smaller,
    ordinary parametrization. A locked joint (thesis §3.8) is a mask
    (:func:`lock_joint`) plus a plant change.

    Parameters
    ----------
    base : GaitParametrization
    free : bool array (P,) or integer indices
        The parameters that stay free (at least one).
    values : array (P,)
        A full parameter vector of ``base``; its entries outside ``free`` are
        the held values (its free entries are only a starting point,
        ``restrict(values)``).
    """

    def __init__(self, base: GaitParametrization, free, values):
        who = "MaskedParametrization"
        if not isinstance(base, GaitParametrization):
            raise ParametrizationError(f"{who}: base must be a GaitParametrization, got {type(base).__name__}")
        P = base.n_params
        try:
            mask = joint_mask(free, P, what="free", where=who, item="parameter")
        except TrajectoryError as exc:
            raise ParametrizationError(str(exc)) from None
        if not mask.any():
            raise ParametrizationError(f"{who}: no parameter is free; free at least one")
        try:
            values = base.check(values)
        except ValueError as exc:
            raise ParametrizationError(f"{who}: values: {exc}") from None
        if values.shape != (P,):
            raise ParametrizationError(f"{who}: values must be one parameter vector ({P},), got {values.shape}")
        mask.setflags(write=False)
        values = values.copy()
        values.setflags(write=False)
        self.base, self.free, self.values = base, mask, values
        self.free_indices = np.flatnonzero(mask)
        self.shape_dim, self.n_params = base.shape_dim, int(self.free_indices.size)

    def __repr__(self):
        return f"MaskedParametrization({self.base!r}, {self.n_params} of {self.base.n_params} parameters free)"

    def expand(self, q) -> np.ndarray:
        """Full base parameters (..., P) from free parameters q (..., Q).

        Parameters
        ----------
        q : array_like, shape (..., Q)
            Free parameters.

        Returns
        -------
        numpy.ndarray, shape (..., P)
            The held values with the free entries set to ``q``.
        """
        q = self.check(q)
        p = np.broadcast_to(self.values, q.shape[:-1] + self.values.shape).copy()
        p[..., self.free_indices] = q
        return p

    def restrict(self, p) -> np.ndarray:
        """The free parameters (..., Q) of full base parameters p (..., P).

        Parameters
        ----------
        p : array_like, shape (..., P)
            Parameters of the base.

        Returns
        -------
        numpy.ndarray, shape (..., Q)
        """
        return self.base.check(p)[..., self.free_indices]

    def shapes(self, q, phi):
        """The base's shapes (rad) at the expanded parameters.

        Parameters
        ----------
        q : array_like, shape (..., Q)
            Free parameters; leading axes are a batch.
        phi : array_like, shape (N,)
            Phases, in radians.

        Returns
        -------
        numpy.ndarray, shape (..., N, n)
        """
        return self.base.shapes(self.expand(q), phi)

    def phase_derivative(self, q, phi):
        """The base's dr/dphi at the expanded parameters.

        Parameters
        ----------
        q : array_like, shape (..., Q)
            Free parameters; leading axes are a batch.
        phi : array_like, shape (N,)
            Phases, in radians.

        Returns
        -------
        numpy.ndarray, shape (..., N, n)
        """
        return self.base.phase_derivative(self.expand(q), phi)

    def joint_parameters(self, i: int) -> np.ndarray:
        """Indices into q of the free parameters of shape variable ``i`` (may be empty).

        Parameters
        ----------
        i : int
            The shape variable (joint), ``-n <= i < n``.

        Returns
        -------
        numpy.ndarray of int
        """
        return np.flatnonzero(np.isin(self.free_indices, self.base.joint_parameters(i)))


def lock_joint(par: GaitParametrization, p, joint: int) -> MaskedParametrization:
    """The parametrization that holds shape variable ``joint`` at its value at phase 0 (thesis §3.8).

    "We locked this joint at its value taken at the base point of the
    parametrization": the joint's parameters are fixed so that
    ``r_joint(phi) = r_joint(0)`` for all phases (for :class:`EllipseBumps`:
    offset ``c = r_joint(0)``, amplitude, phase and bumps 0; for
    :class:`BasePointBumps`: ``c = b = r_joint(0)``, amplitude and bumps 0);
    every other parameter stays free, starting from ``p``. ``par`` may itself
    be a :class:`MaskedParametrization` (joints locked one after another);
    ``p`` is then its free parameters. Start the locked study from
    ``locked.restrict(locked.values)``.

    Parameters
    ----------
    par : EllipseBumps or BasePointBumps or MaskedParametrization
        The family (a mask must have one of the two as its base).
    p : array_like, shape (P,)
        One parameter vector of ``par`` (its free parameters for a mask).
    joint : int
        The shape variable to lock, ``-n <= joint < n``.

    Returns
    -------
    MaskedParametrization

    Raises
    ------
    ParametrizationError
        If ``p`` is not one vector, the layout is another family's, ``joint`` is out of range or no
        parameter would stay free.
    """
    who = "lock_joint"
    if isinstance(par, MaskedParametrization):
        base, full, free = par.base, par.expand(p), par.free.copy()
    else:
        base, full, free = par, par.check(p), np.ones(par.n_params, dtype=bool)
    if full.shape != (base.n_params,):
        raise ParametrizationError(f"{who}: p must be one parameter vector, got shape {np.shape(p)}")
    if not isinstance(base, (EllipseBumps, BasePointBumps)):
        raise ParametrizationError(f"{who}: locking a joint needs the layout of EllipseBumps or "
                                   f"BasePointBumps, got {type(base).__name__}")
    idx = base.joint_parameters(joint)
    value = base.shapes(full, np.zeros(1))[0, int(joint) % base.shape_dim]
    held = full.copy()
    held[idx] = 0.0
    n, j = base.shape_dim, int(joint) % base.shape_dim
    held[j] = value  # c
    if isinstance(base, BasePointBumps):
        held[n + j] = value  # b
    free[idx] = False
    if not free.any():
        raise ParametrizationError(f"{who}: locking joint {joint} leaves no free parameter")
    return MaskedParametrization(base, free, held)


class FourierStroke(GaitParametrization):
    """A smooth closed stroke as a truncated Fourier series of phase (the geometry tools' optimal strokes).

    ``r_i(phi) = c_i + sum_{k=1..K} (a_ik cos k phi + b_ik sin k phi)``;
    flat layout ``[c (n), a (K, n) row by row, b (K, n)]``, ``n (1 + 2K)``
    parameters, linear in all of them.

    Parameters
    ----------
    shape_dim : int
        ``n``, the number of shape variables (joints); an integer >= 1.
    n_harmonics : int, default 5
        ``K``, the harmonics per shape variable; an integer >= 1.

    Raises
    ------
    ParametrizationError
        If a size is not an integer >= 1.
    """

    def __init__(self, shape_dim: int, n_harmonics: int = 5):
        for name, v, lo in (("shape_dim", shape_dim, 1), ("n_harmonics", n_harmonics, 1)):
            if isinstance(v, bool) or int(v) != v or v < lo:
                raise ParametrizationError(f"FourierStroke: {name} must be an integer >= {lo}, got {v!r}")
        self.shape_dim, self.n_harmonics = int(shape_dim), int(n_harmonics)
        self.n_params = self.shape_dim * (1 + 2 * self.n_harmonics)

    def __repr__(self):
        return f"FourierStroke(shape_dim={self.shape_dim}, n_harmonics={self.n_harmonics})"

    def joint_parameters(self, i: int) -> np.ndarray:
        n, K = self.shape_dim, self.n_harmonics
        if isinstance(i, bool) or int(i) != i or not -n <= i < n:
            raise ParametrizationError(f"FourierStroke.joint_parameters: joint must be an integer in [0, {n}), got {i!r}")
        return int(i) % n + n * np.arange(1 + 2 * K)

    def _basis(self, phi, derivative=False):
        k = np.arange(1, self.n_harmonics + 1)
        kp = phi[:, None] * k
        if derivative:
            return np.column_stack([np.zeros_like(phi), -k * np.sin(kp), k * np.cos(kp)])
        return np.column_stack([np.ones_like(phi), np.cos(kp), np.sin(kp)])  # (N, 1 + 2K)

    def _coef(self, p):
        p = self.check(p)
        return p.reshape(p.shape[:-1] + (1 + 2 * self.n_harmonics, self.shape_dim))

    def shapes(self, p, phi):
        return self._basis(self._check_phi(phi)) @ self._coef(p)

    def phase_derivative(self, p, phi):
        return self._basis(self._check_phi(phi), derivative=True) @ self._coef(p)

    def fit(self, phi, r) -> np.ndarray:
        """Least-squares parameters of samples ``r`` (N, n) at phases ``phi`` (N,).

        Parameters
        ----------
        phi : array_like, shape (N,)
            Phases of the samples, rad.
        r : array_like, shape (N, n)
            Joint angles at those phases, rad; ``N >= 1 + 2 n_harmonics``.

        Returns
        -------
        numpy.ndarray, shape (P,)

        Raises
        ------
        ParametrizationError
            If ``r`` has the wrong shape or there are too few samples.
        """
        phi = self._check_phi(phi)
        r = np.asarray(r, dtype=float)
        if r.shape != (phi.size, self.shape_dim) or phi.size < 1 + 2 * self.n_harmonics:
            raise ParametrizationError(f"FourierStroke.fit: need >= {1 + 2 * self.n_harmonics} samples of shape "
                                       f"(N, {self.shape_dim}), got {r.shape}")
        coef, *_ = np.linalg.lstsq(self._basis(phi), r, rcond=None)
        return coef.reshape(-1)


PARAMETRIZATIONS = {"EllipseBumps": EllipseBumps, "BasePointBumps": BasePointBumps, "FourierStroke": FourierStroke}


def drop_joint(par: GaitParametrization, p, joint: int):
    """The same family on the other ``n - 1`` shape variables, and ``p``'s parameters of those joints.

    For a robot whose ``joint`` was locked into a static kink
    (:class:`~geogait.systems.LockedJointSystem`, thesis §3.8): returns
    ``(reduced, q)`` with ``reduced`` a parametrization of ``n - 1`` shape
    variables of the same type and sizes, and ``q`` (..., P') such that
    ``reduced.shapes(q, phi)`` equals ``par.shapes(p, phi)`` without column
    ``joint``. Also returns the locked value ``r_joint(0)``, the joint's value at the
    base point: ``(reduced, q, value)``; for a batch of parameter vectors,
    the first one's.

    Parameters
    ----------
    par : EllipseBumps or BasePointBumps or FourierStroke
        The family (not a mask).
    p : array_like, shape (..., P)
        Parameter vectors of ``par``.
    joint : int
        The shape variable to drop, ``-n <= joint < n``.

    Returns
    -------
    tuple
        ``(reduced, q, value)``: the reduced parametrization, ``q`` (..., P'), and ``r_joint(0)`` in rad.

    Raises
    ------
    ParametrizationError
        If ``par`` is not one of the three families, has one shape variable, or ``joint`` is out of range.
    """
    who = "drop_joint"
    if isinstance(par, MaskedParametrization) or type(par).__name__ not in PARAMETRIZATIONS:
        raise ParametrizationError(f"{who}: needs one of {sorted(PARAMETRIZATIONS)}, got {type(par).__name__}")
    n = par.shape_dim
    if n < 2:
        raise ParametrizationError(f"{who}: a parametrization of one shape variable has no joint to spare")
    if isinstance(joint, bool) or int(joint) != joint or not -n <= joint < n:
        raise ParametrizationError(f"{who}: joint must be an integer in [0, {n}), got {joint!r}")
    j = int(joint) % n
    p = par.check(p)
    spec = parametrization_to_dict(par)
    spec["shape_dim"] = n - 1
    reduced = parametrization_from_dict(spec)
    q = np.zeros(p.shape[:-1] + (reduced.n_params,))
    for new, old in enumerate(i for i in range(n) if i != j):
        q[..., reduced.joint_parameters(new)] = p[..., par.joint_parameters(old)]
    value = float(par.shapes(p.reshape(-1, p.shape[-1])[0], np.zeros(1))[0, j])
    return reduced, q, value


def largest_amplitude_joint(par: GaitParametrization, params, n_phases: int = 256) -> int:
    """The shape variable with the largest peak-to-peak excursion over the gaits ``params`` (..., P).

    §3.8: "found the joint that used the highest amplitude behavior"; the
    amplitude of a joint is its largest ``max - min`` over phase in any of the gaits.

    Parameters
    ----------
    par : GaitParametrization
        The family of the gaits.
    params : array_like, shape (..., P)
        The gaits' parameter vectors.
    n_phases : int, default 256
        Phases ``2 pi j / n_phases`` the excursion is measured at.

    Returns
    -------
    int
        The index of the shape variable.
    """
    phi = 2 * np.pi * np.arange(int(n_phases)) / n_phases
    r = par.shapes(par.check(params), phi)  # (..., N, n)
    r = r.reshape((-1,) + r.shape[-2:])
    return int(np.argmax((r.max(axis=1) - r.min(axis=1)).max(axis=0)))


def parametrization_to_dict(par: GaitParametrization) -> dict:
    """A JSON-able description of a parametrization; :func:`parametrization_from_dict` rebuilds it.

    A :class:`MaskedParametrization` is described by its base's description,
    the indices of its free parameters and the held values.

    Parameters
    ----------
    par : GaitParametrization
        An :class:`EllipseBumps`, :class:`BasePointBumps`, :class:`FourierStroke` or a
        :class:`MaskedParametrization` of one.

    Returns
    -------
    dict
        ``type`` and the constructor's sizes (or ``base``, ``free``, ``values`` for a mask).

    Raises
    ------
    TypeError
        If ``par`` is of another class.
    """
    if isinstance(par, MaskedParametrization):
        return {"type": "MaskedParametrization", "base": parametrization_to_dict(par.base),
                "free": par.free_indices.tolist(), "values": par.values.tolist()}
    name = type(par).__name__
    if name not in PARAMETRIZATIONS or type(par) is not PARAMETRIZATIONS[name]:
        raise TypeError(f"parametrization_to_dict: cannot describe {name}; known: "
                        f"{sorted(PARAMETRIZATIONS) + ['MaskedParametrization']}")
    if isinstance(par, FourierStroke):
        return {"type": name, "shape_dim": par.shape_dim, "n_harmonics": par.n_harmonics}
    return {"type": name, "shape_dim": par.shape_dim, "n_bumps": par.n_bumps, "overlap": par.overlap}


def parametrization_from_dict(spec: dict) -> GaitParametrization:
    """Rebuild a parametrization from :func:`parametrization_to_dict`'s description.

    Parameters
    ----------
    spec : dict
        What :func:`parametrization_to_dict` wrote.

    Returns
    -------
    GaitParametrization

    Raises
    ------
    ParametrizationError
        If ``spec`` is not a dict, or its type or sizes are missing or unknown.
    """
    known = sorted(PARAMETRIZATIONS) + ["MaskedParametrization"]
    if not isinstance(spec, dict):
        raise ParametrizationError(f"parametrization_from_dict: expected a dict, got {type(spec).__name__}")
    try:
        if spec["type"] == "MaskedParametrization":
            base = parametrization_from_dict(spec["base"])
            free = np.asarray(spec["free"], dtype=int)
            return MaskedParametrization(base, free, np.asarray(spec["values"], dtype=float))
        cls = PARAMETRIZATIONS[spec["type"]]
        if cls is FourierStroke:
            return FourierStroke(int(spec["shape_dim"]), int(spec["n_harmonics"]))
        return cls(int(spec["shape_dim"]), int(spec["n_bumps"]), float(spec.get("overlap", 2.0)))
    except (KeyError, TypeError) as exc:
        raise ParametrizationError(
            f"parametrization_from_dict: bad description {spec!r} (missing or unknown {exc}); expected "
            f"type in {known}, with shape_dim, n_bumps (or base, free, values for a mask)") from None
