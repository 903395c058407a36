"""Gait extraction from rhythmic data, and alignment of gaits in phase (thesis §2.3, §2.6.2).

Given per-sample phases ``phase`` (T,) — unwrapped radians, as the Phaser
estimator or a shape driver provides them — shapes ``r`` (T, n) and shape
velocities ``rdot`` (T, n) (or the sample times ``t``, from which ``rdot`` is
obtained with :func:`geogait.data.trajectory.differentiate`), :func:`extract_gait`
returns a :class:`GaitEstimate`: the gait *as executed*, ``theta(phi)``, its
time derivative ``theta_dot(phi)``, the period, and the phase-dependent noise
covariance ``C(phi)`` of the offsets ``delta = r - theta(phi)`` used by the
Mahalanobis step size of eq. 2.22.

Algorithm (:func:`extract_gait`)
--------------------------------
1. **Period.** ``period = 2 pi (t[-1] - t[0]) / (phase[-1] - phase[0])``:
   2 pi over the mean phase rate ``nu`` of the record. This is the factor
   that relates the velocity fit to the phase derivative of the gait
   (``E[rdot | phi] = theta'(phi) nu``); the *realised* mean rate, not a
   nominal one, is what makes the two fits below estimate the same thing.
2. **Two fits of order K**, ordinary least squares (the fit of
   :meth:`FourierSeries.fit`) on one design matrix
   ``X = fourier_basis(phase, K)``: ``theta_0(phi) ~ r`` and
   ``omega(phi) ~ rdot`` (time units).
3. **Integral of omega.** ``theta_1(phi) = (period / 2 pi) * integral of
   omega d phi``, analytically per harmonic: for ``k >= 1``
   ``a_k[theta_1] = -(period / 2 pi k) b_k[omega]`` and
   ``b_k[theta_1] = +(period / 2 pi k) a_k[omega]``. Its mean is not
   determined by ``omega`` and is taken from ``theta_0``.
4. **Matched filter**, coefficient by coefficient (harmonic ``k``, cos or
   sin, component ``i``): both ``theta_0`` and ``theta_1`` are unbiased,
   noisy estimates of the same coefficient, combined with inverse-variance
   weights::

       theta = w * theta_0 + (1 - w) * theta_1,      w = V_1 / (V_0 + V_1)

   (``w = 1`` for the mean, and where ``V_0 + V_1 = 0``). ``theta`` is one
   Fourier series, so ``theta_dot = theta' * 2 pi / period`` is its exact time
   derivative (self-consistent by construction). The weights are stored as
   :attr:`GaitEstimate.filter_weight`.
5. **Coefficient variances** ``V_0``, ``V_1`` from the residuals of each fit
   and its design matrix, as a sandwich (heteroskedasticity- and
   autocorrelation-consistent, "HAC") estimate. With ``G = (X^T X)^-1 X^T``
   the error of coefficient ``j`` is ``sum_n G_jn e_n`` (``e`` the residuals,
   samples in time order); with the score series ``s_n = G_jn e_n`` and the
   Hann taper ``h_l = sin^2(pi (l+1) / (L+1))``, ``l = 0 .. L-1``::

       V_j = sum_m ( sum_n h_{m-n} s_n )^2 / sum_l h_l^2

   (a lag-window estimate of the long-run variance whose weights are the
   taper's normalised autocorrelation). ``L = 1`` is White's estimator
   ``sum_n G_jn^2 e_n^2``, the heteroskedastic form of ``sigma^2 (X^T X)^-1``.
   The default ``L`` spans ``bandwidth = 4`` cycles (at most a third of the
   record), because shape noise is strongly autocorrelated: the
   Ornstein-Uhlenbeck offsets of eq. 2.18 decorrelate over ``1/alpha = 20``
   time units, about three cycles, which makes ``sigma^2 (X^T X)^-1``
   overstate the variance of the high harmonics of ``theta_0`` by an order
   of magnitude. (A plain Bartlett window leaks the large low-frequency
   power of such noise into the harmonics and overstates ``V_0``; the Hann
   taper's side lobes decay fast enough.) For ``theta_1`` the same estimate
   is made for ``omega`` and scaled:
   ``V_1[a_k] = (period / 2 pi k)^2 V_omega[b_k]`` and
   ``V_1[b_k] = (period / 2 pi k)^2 V_omega[a_k]``. The two estimates'
   errors are treated as independent (they are not exactly: both contain
   the low-frequency shape noise), see "Limits" below.
6. **Noise covariance** (§2.6.2). Offsets ``delta_n = r_n - theta(phi_n)``
   are grouped into ``n_bins`` equal phase bins of ``phi mod 2 pi``; in each
   bin ``C_m = mean(delta delta^T)`` (second moment about the gait, i.e. about
   zero, as in the thesis); the ``n(n+1)/2`` unique entries of ``C_m``
   (upper triangle, row by row: ``(0,0), (0,1), ..., (0,n-1), (1,1), ...``)
   are fitted over the bin centres by a Fourier series of order
   ``cov_order`` weighted by the bin counts, stored as
   :attr:`GaitEstimate.covariance`. :meth:`GaitEstimate.covariance_at`
   rebuilds symmetric matrices and clips their eigenvalues from below at
   ``covariance_floor = floor * mean_m(trace C_m) / n`` (``floor = 1e-3``),
   so that the Fourier interpolation can never give an indefinite or
   singular matrix.

Assumptions and limits. ``phase`` must be a *phase*: on average it advances
at the same rate ``nu`` at every phase (``E[dphi/dt | phi] = nu``), as the
Phaser estimator arranges; with a protophase (e.g. a raw Hilbert angle)
``theta_1`` is biased. The variance estimates see noise, not systematic error
of ``rdot``. Measured on the driver of eq. 2.18 (tests/test_gait.py): with the
driver's *own* phase the velocity fit carries the extra phase-rate noise
``theta'(phi) (dphi/dt - nu)`` and its shape-noise part is essentially the
derivative of the noise that ``theta_0`` sees, so the filter's gain is small
and can be slightly negative (the 3-link x-extremal gait, whose strokes are
large); with phases that carry estimation error, as any phase *estimate*
does, the filter is clearly better than ``theta_0``. The error of the gait's
mean, ``theta.mean``, is the time average of the slowly decaying shape noise,
the same in both fits; at thesis noise levels it dominates the error against
a commanded gait.

Alignment
---------
Phases from an estimator are defined up to a constant offset from the
commanded phase. :func:`phase_offset` finds the constant ``c`` such that
``reference(phase + c)`` best matches the data ``r`` (coarse grid search of
the mean squared mismatch over ``c`` in ``[0, 2 pi)``, then a bounded scalar
refinement around the best grid point, result wrapped to ``[-pi, pi)``).
:meth:`GaitEstimate.aligned_to` re-expresses an estimate in the reference's
phase.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from geogait.data.fileio import FileFormatError, check_kind, state_array, state_value
from geogait.phase.alignment import DEFAULT_GRID, phase_offset
from geogait.phase.fourier import FourierSeries, fourier_basis
from geogait.phase.known_gait import KnownGait
from geogait.phase.gait_fit import _fit_covariance, _hac_variance, _integrate_velocity, _matched_filter
from geogait.phase.gait_inputs import (GAIT_MIN_CYCLES, GaitError, GaitTypeError, _as_phase, _as_samples, _check_int,
                                       extraction_inputs)

__all__ = [
    "GaitEstimate",
    "KnownGait",
    "GaitError",
    "GaitTypeError",
    "extract_gait",
    "phase_offset",
    "phase_grid",
    "mahalanobis_distance",
    "GAIT_MIN_CYCLES",
    "DEFAULT_ORDER",
]


#: Default Fourier order of the gait fits: enough for the 5th harmonic of the
#: 3-link x-extremal gait with margin; raise it for gaits with sharp corners.
DEFAULT_ORDER = 8
#: Default number of phase bins of the noise covariance (thesis "phase bins m").
DEFAULT_N_BINS = 32
#: Default Fourier order of the covariance C(phi) over phase (low: smooth).
DEFAULT_COV_ORDER = 2
#: Default relative eigenvalue floor of C(phi), times the mean of trace(C_m)/n.
DEFAULT_FLOOR = 1e-3
#: How far below zero the smallest eigenvalue of a stored estimate's cycle-average noise covariance
#: (the constant term of its Fourier series) may fall, as a fraction of its largest |eigenvalue|
#: (:meth:`GaitEstimate.from_state`; issue 25, item 4). That average is the count-weighted mean of the
#: bins' sample covariances, which are positive semi-definite, up to the harmonics the weighted fit
#: mixes into it (bin counts differ by a few percent); fitted gaits of the Purcell swimmers have the
#: ratio between +0.02 and +0.8, while a negated or tampered covariance has it near -1.
GAIT_COVARIANCE_RTOL = 0.05
#: Default length of the taper of the HAC variance estimate, in cycles.
DEFAULT_BANDWIDTH = 4.0
#: Default number of phases of the quadrature of eq. 2.22 and of alignment.
DEFAULT_N_PHASES = 256


def phase_grid(n_phases: int) -> np.ndarray:
    """``n_phases`` evenly spaced phases ``2 pi j / n_phases``, ``j = 0 .. n_phases-1``.

    The grid on which :meth:`GaitEstimate.mahalanobis` expects arrays of gait
    samples.

    Parameters
    ----------
    n_phases : int
        Number of phases, at least 1.

    Returns
    -------
    numpy.ndarray, shape (n_phases,)
        The phases, radians in ``[0, 2 pi)``.

    Raises
    ------
    GaitError
        If ``n_phases`` is not an integer of at least 1.
    """
    n_phases = _check_int("n_phases", n_phases, "phase_grid", minimum=1)
    return 2 * np.pi * np.arange(n_phases) / n_phases


def mahalanobis_distance(delta, precision) -> np.ndarray | float:
    """Mahalanobis distance ``Z`` of eq. 2.22 from gait differences sampled on a phase grid.

    ``Z = mean_j delta_j^T C_j^-1 delta_j``: the rectangle rule, on
    ``phase_grid(N)``, of ``(1 / 2 pi) * integral of delta^T C^-1 delta d phi``
    (spectrally accurate for periodic integrands). This is the one definition
    of the distance; :meth:`GaitEstimate.mahalanobis` and the optimizer's
    step-size search (``geogait.optimize.optimizer.mahalanobis_step``) both call it.

    Parameters
    ----------
    delta : array_like (..., N, n)
        Differences ``theta_a(phi_j) - theta(phi_j)`` between a candidate gait
        and the reference gait at the ``N`` grid phases; leading axes are
        candidates.
    precision : array_like (N, n, n) or (..., N, n, n)
        ``C(phi_j)^-1``, the inverse noise covariance at the same phases
        (e.g. ``np.linalg.inv(estimate.covariance_at(phi))`` or
        :meth:`GaitEstimate.precision_at`), broadcast against ``delta``'s
        leading axes.

    Returns
    -------
    float for ``delta`` of shape (N, n), else an array of the leading shape (...).
    """
    where = "mahalanobis_distance"
    delta = np.asarray(delta, dtype=float)
    precision = np.asarray(precision, dtype=float)
    if delta.ndim < 2:
        raise GaitError(f"{where}: delta must have shape (..., N, n) (N phases, n shapes), got shape {delta.shape}")
    N, n = delta.shape[-2:]
    if precision.ndim < 3 or precision.shape[-3:] != (N, n, n):
        raise GaitError(f"{where}: precision must have shape (..., {N}, {n}, {n}) to match delta "
                        f"{delta.shape}, got shape {precision.shape}")
    z = np.mean(np.einsum("...ni,...nij,...nj->...n", delta, precision, delta), axis=-1)
    return float(z) if np.ndim(z) == 0 else z


# --------------------------------------------------------------------------
# the estimate
# --------------------------------------------------------------------------

@dataclass(frozen=True, repr=False)
class GaitEstimate:
    """The gait as executed, as functions of phase ``phi`` (radians, period 2 pi).

    Built by :func:`extract_gait`; see the module docstring for the method.

    Attributes
    ----------
    theta : FourierSeries
        The matched-filter gait ``theta(phi)``, shapes (n,).
    period : float
        Duration of one cycle (time units of the data), from the mean phase rate.
    covariance : FourierSeries
        The ``n(n+1)/2`` unique entries (upper triangle, row by row) of the
        offset covariance ``C(phi) = E[delta delta^T]``; use
        :meth:`covariance_at` for matrices.
    theta0 : FourierSeries
        The direct least-squares fit ``theta_0(phi) ~ r``.
    omega : FourierSeries
        The direct least-squares fit ``omega(phi) ~ rdot`` (time units).
    order : int
        Fourier order of ``theta``, ``theta0`` and ``omega``.
    filter_weight : ndarray (2 order + 1, n)
        Weight ``w`` of ``theta0`` in each coefficient of ``theta``
        (``theta.coef = w theta0.coef + (1 - w) omega_integral.coef``); row 0
        (the mean) is 1.
    covariance_floor : float
        Smallest eigenvalue :meth:`covariance_at` returns.
    n_cycles : float
        Cycles of data the estimate was built from.
    """

    theta: FourierSeries
    period: float
    covariance: FourierSeries
    theta0: FourierSeries
    omega: FourierSeries
    order: int
    filter_weight: np.ndarray
    covariance_floor: float
    n_cycles: float = float("nan")

    def __post_init__(self):
        where = "GaitEstimate"
        for name in ("theta", "covariance", "theta0", "omega"):
            if not isinstance(getattr(self, name), FourierSeries):
                raise GaitTypeError(f"{where}: {name} must be a FourierSeries, "
                                f"got {type(getattr(self, name)).__name__}")
        n = self.theta.dim
        for name in ("theta0", "omega"):
            if getattr(self, name).dim != n:
                raise GaitError(f"{where}: {name} has {getattr(self, name).dim} components "
                                 f"but theta has {n}")
        if self.covariance.dim != n * (n + 1) // 2:
            raise GaitError(f"{where}: covariance must have n(n+1)/2 = {n * (n + 1) // 2} "
                             f"entries for n = {n} shape variables, got {self.covariance.dim}")
        period = float(self.period)
        if not (np.isfinite(period) and period > 0):
            raise GaitError(f"{where}: period must be positive and finite, got {self.period!r}")
        object.__setattr__(self, "period", period)
        floor = float(self.covariance_floor)
        if not (np.isfinite(floor) and floor >= 0):
            raise GaitError(f"{where}: covariance_floor must be >= 0, "
                             f"got {self.covariance_floor!r}")
        object.__setattr__(self, "covariance_floor", floor)
        w = np.array(self.filter_weight, dtype=float)
        if w.shape != self.theta.coef.shape:
            raise GaitError(f"{where}: filter_weight must have the shape of theta.coef "
                             f"{self.theta.coef.shape}, got {w.shape}")
        w.setflags(write=False)
        object.__setattr__(self, "filter_weight", w)
        object.__setattr__(self, "order", int(self.order))
        object.__setattr__(self, "n_cycles", float(self.n_cycles))

    def summary(self) -> str:
        """A few lines: joints, period, cycles, order, the gait's range per joint and the noise level.

        Returns
        -------
        str
        """
        phi = phase_grid(64)
        theta = self.theta(phi)
        amp = 0.5 * (theta.max(axis=0) - theta.min(axis=0))
        noise = np.sqrt(np.maximum(np.mean(np.diagonal(self.covariance_at(phi), axis1=-2, axis2=-1), axis=0), 0))
        return (f"GaitEstimate: {self.shape_dim} joints, period {self.period:.4g} s, {self.n_cycles:.3g} cycles, "
                f"order {self.order}\n  half-range (rad) {np.array2string(amp, precision=3)}\n"
                f"  rms noise (rad)  {np.array2string(noise, precision=3)}")

    def __repr__(self) -> str:
        return f"<{self.summary()}>"

    # -- derived series -----------------------------------------------------
    @property
    def shape_dim(self) -> int:
        """Number of shape variables ``n``."""
        return self.theta.dim

    @property
    def theta_dot(self) -> FourierSeries:
        """``d theta / dt = theta'(phi) * 2 pi / period`` (time units), exactly."""
        return self.theta.derivative() * (2 * np.pi / self.period)

    @property
    def omega_integral(self) -> FourierSeries:
        """``theta_1``: the analytic integral of :attr:`omega` over phase, mean from :attr:`theta0`.

        ``(period / 2 pi) * integral omega d phi``; its time derivative is ``omega - omega.mean``.
        """
        return _integrate_velocity(self.omega, self.period, self.theta0.mean)

    def restrict(self, joints) -> "GaitEstimate":
        """The same estimate of some shape variables only (indices or a bool mask (n,)), in the given order.

        The covariance is the marginal one (the sub-block of ``C(phi)``): what
        the noise of those joints alone explores, e.g. the actuated joints of
        a plant with passive ones, whose gait is the one commanded.

        Parameters
        ----------
        joints : array_like of int or bool
            Distinct indices into the shape ``(n,)``, in the order wanted, or a boolean mask of ``n`` entries.

        Returns
        -------
        GaitEstimate
            The estimate of those shape variables; ``period``, ``order``, ``covariance_floor`` and
            ``n_cycles`` unchanged.

        Raises
        ------
        GaitError
            If ``joints`` is empty, a mask of the wrong length, or holds repeated or out-of-range indices.
        """
        n = self.shape_dim
        idx = np.asarray(joints)
        if idx.dtype == bool:
            if idx.shape != (n,):
                raise GaitError(f"GaitEstimate.restrict: a mask needs {n} entries, got shape {idx.shape}")
            idx = np.flatnonzero(idx)
        if idx.ndim != 1 or idx.size == 0 or not np.issubdtype(idx.dtype, np.integer) or \
                idx.min() < 0 or idx.max() >= n or np.unique(idx).size != idx.size:
            raise GaitError(f"GaitEstimate.restrict: joints must be distinct indices in [0, {n}), got {joints!r}")
        pos = np.full((n, n), -1)
        iu = np.triu_indices(n)
        pos[iu] = np.arange(iu[0].size)
        pos[iu[1], iu[0]] = pos[iu]
        sub = np.triu_indices(idx.size)
        entries = pos[idx[sub[0]], idx[sub[1]]]
        cols = lambda f: FourierSeries(f.coef[:, idx])
        return dataclasses.replace(self, theta=cols(self.theta), covariance=FourierSeries(self.covariance.coef[:, entries]),
                                   theta0=cols(self.theta0), omega=cols(self.omega),
                                   filter_weight=self.filter_weight[:, idx])

    # -- evaluation ---------------------------------------------------------
    def __call__(self, phi) -> np.ndarray:
        """``theta(phi)``: shapes (..., n) at phases (...).

        Parameters
        ----------
        phi : array_like
            Phases, radians (any shape ``...``).

        Returns
        -------
        numpy.ndarray, shape (..., n)
            The shapes of the gait at ``phi``.
        """
        return self.theta(phi)

    def offsets(self, phase, r) -> np.ndarray:
        """Offsets ``delta = r - theta(phase)`` (T, n) of shapes ``r`` (T, n) at ``phase`` (T,).

        Parameters
        ----------
        phase : array_like, shape (T,)
            Phases of the samples, radians.
        r : array_like, shape (T, n)
            Shapes at those phases, one row per phase.

        Returns
        -------
        numpy.ndarray, shape (T, n)
            ``r - theta(phase)``, in the shapes' units.

        Raises
        ------
        GaitError
            If ``phase`` is not a finite 1-D array or ``r`` has not shape (T, n).
        """
        where = "GaitEstimate.offsets"
        phase = _as_phase(phase, where)
        r = _as_samples("r", r, phase.size, where, self.shape_dim)
        return r - self.theta(phase)

    def covariance_at(self, phi) -> np.ndarray:
        """Noise covariance ``C(phi)`` (..., n, n) at phases (...): symmetric positive definite.

        The fitted entries are assembled into symmetric matrices whose
        eigenvalues are then clipped from below at :attr:`covariance_floor`
        (the Fourier interpolation of positive semi-definite bin covariances
        need not be positive definite between or even at the bins).

        Parameters
        ----------
        phi : array_like
            Phases, radians (any shape ``...``).

        Returns
        -------
        numpy.ndarray, shape (..., n, n)
            ``C(phi)``, in the shapes' units squared (rad^2 for joint angles).
        """
        w, v = self._covariance_eig(phi)
        c = (v * w[..., None, :]) @ np.swapaxes(v, -1, -2)
        return 0.5 * (c + np.swapaxes(c, -1, -2))  # exactly symmetric

    def _covariance_eig(self, phi):
        n = self.shape_dim
        entries = self.covariance(phi)  # (..., m)
        iu = np.triu_indices(n)
        c = np.zeros(entries.shape[:-1] + (n, n))
        c[..., iu[0], iu[1]] = entries
        c[..., iu[1], iu[0]] = entries
        w, v = np.linalg.eigh(c)
        return np.maximum(w, self.covariance_floor), v

    def precision_at(self, phi) -> np.ndarray:
        """Inverse noise covariance ``C(phi)^-1`` (..., n, n) at phases (...).

        From the same clipped eigendecomposition as :meth:`covariance_at`
        (``V diag(1/w) V^T``), so it is exactly symmetric and as accurate as
        the eigenvalues. Raises :class:`GaitError` when the covariance is
        singular (noise-free data with ``covariance_floor = 0``).

        Parameters
        ----------
        phi : array_like
            Phases, radians (any shape ``...``).

        Returns
        -------
        numpy.ndarray, shape (..., n, n)
            ``C(phi)^-1``, in the inverse of the shapes' units squared.

        Raises
        ------
        GaitError
            If the clipped covariance has an eigenvalue of 0 or less at one of the phases.
        """
        w, v = self._covariance_eig(phi)
        if np.any(w <= 0):
            raise GaitError("GaitEstimate.precision_at: the noise covariance is singular (noise-free "
                            "data and covariance_floor = 0?), so C^-1 and Z are undefined")
        p = (v / w[..., None, :]) @ np.swapaxes(v, -1, -2)
        return 0.5 * (p + np.swapaxes(p, -1, -2))

    def mahalanobis(self, other, n_phases: int | None = None) -> np.ndarray | float:
        """Mahalanobis distance ``Z`` of eq. 2.22 between another gait and this one.

        ``Z = (1 / 2 pi) * integral over the cycle of
        (theta_a - theta)^T C^-1 (theta_a - theta) d phi``, by the (spectrally
        accurate) rectangle rule on ``phi_j = 2 pi j / N``, ``j = 0 .. N-1``
        (:func:`phase_grid`).

        Parameters
        ----------
        other : callable or array_like
            Either a gait: a callable mapping phases (N,) to shapes (..., N, n)
            (a :class:`FourierSeries`, a :class:`GaitEstimate`, a
            parametrised gait), evaluated on ``N = n_phases`` phases; or an
            array (..., N, n) of candidate gaits already sampled on
            ``phase_grid(N)``.
        n_phases : int, optional
            ``N``: for a callable, default 256; for an array, taken from its
            shape (if given, it must match).

        Returns
        -------
        float for a single gait, else an array of the leading shape (...).
        """
        where = "GaitEstimate.mahalanobis"
        n = self.shape_dim
        if callable(other):
            N = DEFAULT_N_PHASES if n_phases is None else _check_int(
                "n_phases", n_phases, where, minimum=1)
            phi = phase_grid(N)
            values = np.asarray(other(phi), dtype=float)
        else:
            values = np.asarray(other, dtype=float)
            if values.ndim < 2:
                raise GaitError(f"{where}: an array of gait samples must have shape "
                                 f"(..., N, n), got shape {values.shape}")
            N = values.shape[-2]
            if n_phases is not None and _check_int("n_phases", n_phases, where, minimum=1) != N:
                raise GaitError(f"{where}: n_phases={n_phases} but the samples have "
                                 f"N = {N} phases (axis -2 of shape {values.shape}); "
                                 f"sample the gait on phase_grid(n_phases)")
            phi = phase_grid(N)
        if values.ndim < 2 or values.shape[-2:] != (N, n):
            raise GaitError(f"{where}: the other gait must give shapes (..., {N}, {n}) on "
                             f"{N} phases, got shape {values.shape}")
        if not np.all(np.isfinite(values)):
            raise GaitError(f"{where}: the other gait's samples contain NaN or inf")
        return mahalanobis_distance(values - self.theta(phi), self.precision_at(phi))

    # -- state protocol (geogait.data.fileio) ------------------------------------
    def to_state(self) -> dict:
        """The estimate as a state dict for :func:`geogait.data.fileio.save_state` (see :meth:`from_state`)."""
        return {"kind": "GaitEstimate", "theta": self.theta.to_state(), "period": self.period,
                "covariance": self.covariance.to_state(), "theta0": self.theta0.to_state(),
                "omega": self.omega.to_state(), "order": self.order, "filter_weight": self.filter_weight,
                "covariance_floor": self.covariance_floor, "n_cycles": self.n_cycles}

    @classmethod
    def from_state(cls, state) -> "GaitEstimate":
        """Rebuild an estimate from :meth:`to_state`; a malformed state raises ``FileFormatError``.

        The series are rebuilt with :meth:`FourierSeries.from_state` and the
        whole is re-validated by the constructor (matching dimensions,
        positive period, non-negative floor), and the noise covariance as data
        (:meth:`_check_covariance_data`: its cycle average positive
        semi-definite); ``n_cycles`` may be NaN (unknown).

        Parameters
        ----------
        state : dict
            A state dict as :meth:`to_state` writes it (``kind`` ``"GaitEstimate"``).

        Returns
        -------
        GaitEstimate
            The rebuilt estimate.

        Raises
        ------
        FileFormatError
            If the state is malformed or inconsistent.
        """
        what = "GaitEstimate.from_state"
        check_kind(state, "GaitEstimate")
        series = {name: FourierSeries.from_state(state.get(name))
                  for name in ("theta", "covariance", "theta0", "omega")}
        order = state_value(state, "order", int, what=what)
        n_cycles = state_value(state, "n_cycles", float, what=what, finite=False)
        try:
            estimate = cls(**series, period=state_value(state, "period", float, what=what), order=order,
                           filter_weight=state_array(state, "filter_weight", what=what, ndim=2),
                           covariance_floor=state_value(state, "covariance_floor", float, what=what),
                           n_cycles=n_cycles)
        except (GaitError, GaitTypeError) as exc:
            raise FileFormatError(f"{what}: inconsistent estimate: {exc}") from None
        estimate._check_covariance_data(what)
        return estimate

    def _check_covariance_data(self, what: str) -> None:
        """Refuse a stored noise covariance whose cycle average is not positive semi-definite.

        :meth:`covariance_at` clips eigenvalues at :attr:`covariance_floor`, so
        a negated covariance series would silently become ``floor * I``; as data
        the average over the cycle (the series' constant term) must be PSD
        within :data:`GAIT_COVARIANCE_RTOL`. Raises :class:`FileFormatError`
        naming ``covariance.coef``.
        """
        n = self.shape_dim
        iu = np.triu_indices(n)
        mean = np.zeros((n, n))
        mean[iu] = self.covariance.coef[0]
        mean[iu[1], iu[0]] = self.covariance.coef[0]
        top = float(np.max(np.abs(mean)))
        if top == 0:
            return  # noise-free data: the floor is all there is
        w = np.linalg.eigvalsh(mean / top)
        if w[0] < -GAIT_COVARIANCE_RTOL * np.max(np.abs(w)):
            raise FileFormatError(
                f"{what}: the gait's noise covariance ('covariance.coef') averages over the cycle to a matrix with "
                f"the negative eigenvalue {w[0] * top:.3g} (largest |eigenvalue| {np.max(np.abs(w)) * top:.3g}): a "
                "negative variance along the gait; a covariance is positive semi-definite (GAIT_COVARIANCE_RTOL = "
                f"{GAIT_COVARIANCE_RTOL:g}); the file was altered or corrupted, re-fit the model")

    # -- phase changes ------------------------------------------------------
    def shifted(self, offset: float) -> "GaitEstimate":
        """The estimate in the phase ``psi = phi - offset``.

        Every series ``f`` becomes ``psi -> f(psi + offset)`` (:meth:`FourierSeries.shifted`).

        :attr:`filter_weight` is kept as it was: it describes the filter in
        the phase the estimate was built in (a shift mixes each harmonic's
        cos and sin coefficients).

        Parameters
        ----------
        offset : float
            The phase offset, radians.

        Returns
        -------
        GaitEstimate
            The estimate as a function of ``psi``.
        """
        offset = float(offset)
        return GaitEstimate(
            theta=self.theta.shifted(offset), period=self.period,
            covariance=self.covariance.shifted(offset), theta0=self.theta0.shifted(offset),
            omega=self.omega.shifted(offset), order=self.order,
            filter_weight=self.filter_weight, covariance_floor=self.covariance_floor,
            n_cycles=self.n_cycles,
        )

    def aligned_to(self, reference, *, n_phases: int = DEFAULT_N_PHASES,
                   grid: int = DEFAULT_GRID) -> tuple["GaitEstimate", float]:
        """Re-express this estimate in the phase of a reference gait.

        Finds ``c = phase_offset(reference, phi, theta(phi))`` on ``n_phases``
        evenly spaced phases, i.e. ``theta(phi) ~ reference(phi + c)``, and
        returns ``(self.shifted(-c), c)``: the returned estimate satisfies
        ``aligned(psi) ~ reference(psi)``. To use it with the data it was
        built from, add ``c`` to the data's phases (``psi = phase + c``).
        ``grid`` is the number of candidate offsets of the coarse search of
        :func:`phase_offset` (default 128); ``n_phases`` the number of phases
        on which ``theta`` and ``reference`` are compared (default 256, at
        least 8).

        Parameters
        ----------
        reference : callable
            A gait, phases (T,) in radians to shapes (T, n) (a FourierSeries, a GaitEstimate, ...).
        n_phases : int, default ``DEFAULT_N_PHASES`` (256)
            Phases on which ``theta`` and ``reference`` are compared, at least 8.
        grid : int, default ``DEFAULT_GRID`` (128)
            Candidate offsets of :func:`phase_offset`'s coarse search.

        Returns
        -------
        aligned : GaitEstimate
            ``self.shifted(-c)``.
        c : float
            The offset, radians.

        Raises
        ------
        GaitError
            If ``n_phases`` is not an integer of at least 8.
        ValueError
            If ``grid`` is less than 8 or ``reference`` does not map phases to shapes (T, n)
            (:func:`phase_offset`).
        """
        phi = phase_grid(_check_int("n_phases", n_phases, "GaitEstimate.aligned_to", minimum=8))
        c = phase_offset(reference, phi, self.theta(phi), grid=grid)
        return self.shifted(-c), c


# --------------------------------------------------------------------------
# extraction
# --------------------------------------------------------------------------

def extract_gait(phase, r, rdot=None, t=None, *, order: int = DEFAULT_ORDER,
                 n_bins: int = DEFAULT_N_BINS, cov_order: int = DEFAULT_COV_ORDER,
                 period: float | None = None, bandwidth: float = DEFAULT_BANDWIDTH,
                 floor: float = DEFAULT_FLOOR, differentiation="central",
                 cycles: float | None = None) -> GaitEstimate:
    """Estimate the gait cycle theta(phi), theta_dot and the noise covariance C(phi) from data.

    See the module docstring for the exact procedure (two Fourier fits, the
    analytic integral of the velocity fit, the inverse-variance matched
    filter per coefficient, the binned covariance).

    Parameters
    ----------
    phase : array_like (T,)
        Phase of each sample, unwrapped, in radians (2 pi per cycle), e.g.
        from the Phaser estimator; increasing over the record. Samples must
        be in time order.
    r : array_like (T, n)
        Shapes.
    rdot : array_like (T, n), optional
        Shape velocities (time units). If omitted, computed from ``r`` and
        ``t`` with :func:`geogait.data.trajectory.differentiate`.
    t : array_like (T,), optional
        Sample times, strictly increasing. Needed unless both ``rdot`` and
        ``period`` are given.
    order : int
        Fourier order ``K`` of the gait fits (default 8). Must satisfy
        ``2K + 1 <= samples per cycle``.
    n_bins : int
        Phase bins of the covariance estimate (default 32); every bin must
        receive samples.
    cov_order : int
        Fourier order of ``C(phi)`` over phase (default 2);
        ``2 cov_order + 1 <= n_bins``.
    period : float, optional
        The cycle period in time units, if known; by default
        ``2 pi (t[-1] - t[0]) / (phase[-1] - phase[0])``.
    bandwidth : float
        Length of the Hann taper of the HAC coefficient-variance estimate, in
        cycles (default 4; capped at a third of the record; 0 gives one
        sample, i.e. White's estimator for uncorrelated noise).
    floor : float
        Relative eigenvalue floor of ``C(phi)`` (default 1e-3), times the mean
        over bins of ``trace(C_m) / n``.
    differentiation : str or Differentiation
        Method of :func:`geogait.data.trajectory.differentiate` used when ``rdot``
        is omitted (default ``"central"``).
    cycles : float, optional
        How many cycles the samples cover, when the phase jumps over samples
        that are not given (bouts joined by :func:`geogait.phase.choice.join_phases`,
        held-out folds); default ``(phase[-1] - phase[0]) / 2 pi``. It sets
        the cycle count of the checks, the samples per cycle and the HAC
        window; give ``period`` with it.

    Returns
    -------
    GaitEstimate

    Raises
    ------
    ValueError
        On mismatched lengths, NaN/inf, fewer than :data:`GAIT_MIN_CYCLES` cycles, a
        phase that does not advance, an order or bin count the data cannot
        support, or missing ``t``.
    """
    x = extraction_inputs(phase, r, rdot, t, order=order, n_bins=n_bins, cov_order=cov_order, period=period,
                          bandwidth=bandwidth, floor=floor, differentiation=differentiation, cycles=cycles)
    phase, r, rdot, order, n_cycles, period, wrapped = x.phase, x.r, x.rdot, x.order, x.n_cycles, x.period, x.wrapped
    n_bins, cov_order, bandwidth, floor = x.n_bins, x.cov_order, x.bandwidth, x.floor
    where, T, samples_per_cycle = "extract_gait", phase.size, x.samples_per_cycle

    # --- the two fits (ordinary least squares on one design matrix, as
    # FourierSeries.fit; normal equations, which are well conditioned for a
    # Fourier basis on phases that cover the cycle) and their coefficient variances
    X = fourier_basis(phase, order)
    xtx = X.T @ X
    if np.linalg.cond(xtx) > 1e10:
        raise GaitError(f"{where}: order={order} is too high for the data: the Fourier "
                         f"design matrix is (nearly) singular at these phases; lower the order")
    G = cho_solve(cho_factor(xtx), X.T)  # (p, T): coefficient error = G @ residual
    theta0 = FourierSeries(G @ r)
    omega = FourierSeries(G @ rdot)
    window = max(1, min(int(round(bandwidth * samples_per_cycle)), T // 3))
    v0 = _hac_variance(G, r - X @ theta0.coef, window)  # (p, n)
    v_omega = _hac_variance(G, rdot - X @ omega.coef, window)

    theta, w = _matched_filter(theta0, omega, v0, v_omega, period, order)

    # --- noise covariance C(phi)
    delta = r - X @ theta.coef
    covariance, cov_floor = _fit_covariance(wrapped, delta, n_bins, cov_order, floor, where)
    return GaitEstimate(theta=theta, period=period, covariance=covariance, theta0=theta0,
                        omega=omega, order=order, filter_weight=w,
                        covariance_floor=cov_floor, n_cycles=n_cycles)
