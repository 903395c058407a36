"""Phase-local models of the connection and the metric in the Stokes regime (thesis §2.4).

Both are :class:`~geogait.models.PhaseLocalModel` block lists
(:mod:`geogait.models.blocks`), fitted from one or more noisy cycles of a gait: a
:class:`~geogait.data.trajectory.Trajectory` (shapes, their velocities, body
velocities and, for the metric, a cost-rate channel), a phase for every
sample, and the gait estimate ``theta(phi)`` with its time derivative and
offset covariance ``C(phi)`` (:class:`geogait.phase.gait.GaitEstimate`, or any
object with ``theta(phi)``, ``theta_dot(phi)`` and ``covariance_at(phi)``).

Connection (eqs. 2.12–2.13). At phase ``phi_m`` with ``theta_m``,
``thetadot_m``, and for samples near ``theta_m``, ``delta = r - theta_m``,
``deltadot = rdot - thetadot_m``; per body-velocity component k,

    xi^k ~ C^k + B^k_j delta^j + A^k_i deltadot^i + dA^k_ij deltadot^i delta^j,

``1 + 2n + n^2`` unknowns, where ``C = A(theta) thetadot``,
``B_j = dA/dr_j thetadot``, ``A = A(theta_m)`` and ``dA[k, i, j] =
d A^k_i / d r_j`` at ``theta_m``.

By default (``quadratic=None``: for ``n <= 4``) we add the symmetric second-order term
``E^k_ab delta^a delta^b`` (``E = 1/2 d^2A/dr^2 thetadot``; ``n(n+1)/2``
more unknowns). Reason: the neighbourhood of ``theta_m`` extends *along*
the gait as far as across it, and along the gait ``deltadot`` carries the
gait's own acceleration, so ``deltadot (x) delta`` correlates with the
unmodelled ``1/2 d^2A[delta, delta] thetadot``; eq. 2.13 then estimates
``dA/dr`` with a bias that does not shrink with the noise. With the term the
error of ``dA/dr`` falls with the noise (``benchmarks/model_design.py``
measures both; ``tests/test_models.py`` checks the rates). For many shape
variables its unknowns cost more variance than they remove bias at 30
cycles, hence the default's cut-off. ``quadratic=False`` is eq. 2.13 exactly.

Prediction at any sample uses the phase-matched gait point (footnote 3 of
§2.5.1): ``delta = r - theta(phi)``, ``deltadot = rdot - thetadot(phi)``
with every coefficient interpolated by its Fourier series over phase.

Metric (eq. 2.14), recentred the same way. Writing
``q_ab = w_ab (rdot_a rdot_b - thetadot_a thetadot_b)`` (``w_ab = 2`` off
the diagonal, 1 on it; ``a <= b``), the cost rate
``rdot^T [M + dM_j delta^j] rdot`` becomes

    P ~ c + b_j delta^j + M_ab q_ab + dM_abj q_ab delta^j,

where ``c = thetadot^T M thetadot`` and ``b_j = thetadot^T dM_j thetadot``
(the on-gait cost and its shape sensitivity) are free unknowns like ``C``
and ``B`` above, and only the symmetric entries of ``M`` and of each
``dM_j`` are unknowns: ``1 + n + n(n+1)/2 (1 + n)``. For many shape
variables the ``dM`` block outgrows the data; ``derivative=False`` drops it
(default: kept for ``n <= 4``), which keeps the first-order shape
dependence of the on-gait cost through ``b``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geogait.errors import InputError, InputTypeError, refuse_unknown

from geogait.models.blocks import (Constant, Delta, DeltaDot, DeltaDotDelta, RecentredVelocityQuadratic,
                     RecentredVelocityQuadraticDelta, SymDeltaDelta, sym_pairs)
from geogait.models.local import _FIT_OPTIONS, _MODEL_OPTIONS, PhaseLocalModel, register_model

__all__ = ["StokesConnectionModel", "StokesMetricModel", "ConnectionCoefficients", "MetricCoefficients",
           "stokes_connection_blocks", "stokes_metric_blocks", "QUADRATIC_MAX_SHAPE_DIM", "METRIC_DERIVATIVE_MAX_SHAPE_DIM"]

#: Largest shape dimension for which the connection model adds sym(delta (x) delta) by default
#: (``benchmarks/model_design.py``: on the 9-link swimmer at 30 cycles the term's 36 extra unknowns
#: per phase make the held-out error larger, on the 3-link swimmer they remove the dA/dr bias).
QUADRATIC_MAX_SHAPE_DIM = 4
#: Largest shape dimension for which the metric model keeps its dM/dr block by default.
METRIC_DERIVATIVE_MAX_SHAPE_DIM = 4


def stokes_connection_blocks(quadratic: bool = False):
    """Eq. 2.13's design ``[1, delta, deltadot, deltadot (x) delta]``, plus ``sym(delta (x) delta)`` if ``quadratic``.

    Parameters
    ----------
    quadratic : bool
        Add the symmetric second-order block ``sym(delta (x) delta)`` (default False: eq. 2.13 exactly).

    Returns
    -------
    tuple of RegressorBlock
    """
    blocks = (Constant(), Delta(), DeltaDot(), DeltaDotDelta())
    return blocks + (SymDeltaDelta(),) if quadratic else blocks


def stokes_metric_blocks(derivative: bool = True):
    """Eq. 2.14's recentred design ``[1, delta, q]``, plus ``q (x) delta`` (the dM/dr block) if ``derivative``.

    Parameters
    ----------
    derivative : bool
        Include the metric's shape-derivative block ``q (x) delta`` (default True).

    Returns
    -------
    tuple of RegressorBlock
    """
    blocks = (Constant(), Delta(), RecentredVelocityQuadratic())
    return blocks + (RecentredVelocityQuadraticDelta(),) if derivative else blocks


@dataclass(frozen=True)
class ConnectionCoefficients:
    """The regression coefficients of eq. 2.12 at some phases (leading axes ``...``); k body-velocity components.

    Attributes
    ----------
    C : ndarray (..., k)
        ``A(theta) thetadot``, the body velocity on the gait (body lengths and radians per second).
    B : ndarray (..., k, n)
        ``dA/dr_j thetadot``: its first-order shape dependence, per unit of shape.
    A : ndarray (..., k, n)
        ``A(theta)``, the connection at the gait point.
    dA : ndarray (..., k, n, n)
        ``dA[k, i, j] = d A^k_i / d r_j`` at the gait point.
    E : ndarray (..., k, n, n), optional
        Symmetric ``1/2 d^2A/dr^2 thetadot`` (only with ``quadratic=True``; default None).
    """

    C: np.ndarray  # (..., k)        A(theta) thetadot
    B: np.ndarray  # (..., k, n)     dA/dr_j thetadot
    A: np.ndarray  # (..., k, n)     A(theta)
    dA: np.ndarray  # (..., k, n, n) dA[k, i, j] = d A^k_i / d r_j
    E: np.ndarray | None = None  # (..., k, n, n) symmetric, 1/2 d^2A/dr^2 thetadot (quadratic=True)


@dataclass(frozen=True)
class MetricCoefficients:
    """The recentred metric regression's coefficients at some phases (leading axes ``...``).

    Attributes
    ----------
    c : ndarray (...)
        On-gait cost rate ``thetadot^T M thetadot`` (in the cost channel's units).
    b : ndarray (..., n)
        Its shape sensitivity ``thetadot^T dM_j thetadot``, per unit of shape.
    M : ndarray (..., n, n)
        The symmetric metric at the gait point.
    dM : ndarray (..., n, n, n) or None
        ``dM[a, b, j] = d M_ab / d r_j`` (None without the derivative block).
    """

    c: np.ndarray  # (...,)          on-gait cost rate thetadot^T M thetadot
    b: np.ndarray  # (..., n)        its shape sensitivity thetadot^T dM_j thetadot
    M: np.ndarray  # (..., n, n)     metric at the gait point
    dM: np.ndarray | None  # (..., n, n, n) dM[a, b, j] = d M_ab / d r_j (derivative=True)


@register_model
class StokesConnectionModel(PhaseLocalModel):
    """Phase-local first-order model of the local connection (eqs. 2.12–2.13); body velocity output.

    Parameters
    ----------
    quadratic : bool or None
        Add the second-order term ``E[delta, delta]`` (see the module
        docstring for why). False gives eq. 2.13 exactly. None (default)
        adds it for shape_dim <= :data:`QUADRATIC_MAX_SHAPE_DIM`. Keyword-only.
    order : int
        Fourier order of every coefficient over phase (default ``n_phases // 4``,
        12: the 3-link x-extremal gait has harmonics up to 5, and its products
        with the connection need more; ``benchmarks/model_design.py`` compares order 8).
    **options
        The keyword-only options of :class:`~geogait.models.PhaseLocalModel`:
        ``outputs`` (default ``"body_velocity"``), ``order`` (above),
        ``n_phases``, ``radius_scale``, ``delta_max``, ``phase_window``,
        ``min_samples_factor``, ``ridge``.

    Raises
    ------
    InputTypeError
        If ``blocks`` is given (the design is eq. 2.13).
    UnknownOptionError
        For any other name that is not an option.
    """

    kind = "StokesConnectionModel"
    default_outputs = "body_velocity"

    def __init__(self, *, quadratic: bool | None = None, **options):
        if "blocks" in options:
            raise InputTypeError("StokesConnectionModel: the design is eq. 2.13 (quadratic=...); "
                            "for another block list use PhaseLocalModel(blocks=...)")
        refuse_unknown("StokesConnectionModel", options, _MODEL_OPTIONS + ("quadratic",))
        super().__init__(**options)
        self.quadratic = quadratic

    def config(self) -> dict:
        cfg = super().config()
        del cfg["blocks"]
        return dict(cfg, quadratic=self.quadratic)

    def default_blocks(self, n):
        """Eq. 2.13's design for ``n`` shape variables (:func:`stokes_connection_blocks`).

        Parameters
        ----------
        n : int
            Number of shape variables; with ``quadratic=None`` the
            ``sym(delta (x) delta)`` block is added for ``n <= QUADRATIC_MAX_SHAPE_DIM``.

        Returns
        -------
        tuple of RegressorBlock
        """
        return stokes_connection_blocks(self._quadratic(n))

    def _quadratic(self, n) -> bool:
        return (n <= QUADRATIC_MAX_SHAPE_DIM) if self.quadratic is None else bool(self.quadratic)

    def fit_arrays(self, phase, r, rdot, xi, gait, **kwargs) -> "StokesConnectionModel":
        """Fit from plain arrays: phase (T,), r (T, n), rdot (T, n), body velocity xi (T, k).

        Parameters
        ----------
        phase : array_like (T,)
            Phase of each sample, radians.
        r : array_like (T, n)
            Shapes (radians for joint angles).
        rdot : array_like (T, n)
            Shape velocities, per second.
        xi : array_like (T, k)
            Body velocities in the group's algebra (body lengths and radians per second).
        gait : GaitEstimate
            The gait estimate the offsets are taken from.
        **kwargs
            The keyword-only arguments of :meth:`PhaseLocalModel.fit_arrays`:
            ``rddot``, ``output_names``, ``group``, ``sample_weight``.

        Returns
        -------
        StokesConnectionModel
            ``self``, fitted.

        Raises
        ------
        UnknownOptionError
            For a keyword that :meth:`PhaseLocalModel.fit_arrays` does not take.
        InputError
            If ``xi`` is not two-dimensional, or as :meth:`PhaseLocalModel.fit_arrays`.
        ModelFitError
            As :meth:`PhaseLocalModel.fit_arrays`.
        """
        refuse_unknown("StokesConnectionModel.fit_arrays", kwargs, _FIT_OPTIONS)
        xi = np.asarray(xi, dtype=float)
        if xi.ndim != 2:
            raise InputError(f"StokesConnectionModel.fit: xi must have shape (T, k), got {xi.shape}")
        return super().fit_arrays(phase, r, rdot, xi, gait, **kwargs)

    @property
    def uses_quadratic_(self) -> bool:
        self._require_fitted()
        return any(isinstance(b, SymDeltaDelta) for b in self.blocks_)

    def _unpack(self, beta) -> ConnectionCoefficients:
        """Split stacked unknowns (..., k, P) into named coefficients."""
        n = self.shape_dim
        lead = beta.shape[:-1]
        E = None
        if self.uses_quadratic_:
            a, b, _ = sym_pairs(n)
            e = beta[..., 1 + 2 * n + n * n:]
            E = np.zeros(lead + (n, n))
            E[..., a, b] = np.where(a == b, 1.0, 0.5) * e  # symmetric: E_ab = E_ba = e_ab / 2 off-diagonal
            E[..., b, a] = E[..., a, b]
        return ConnectionCoefficients(
            C=beta[..., 0], B=beta[..., 1:1 + n], A=beta[..., 1 + n:1 + 2 * n],
            dA=beta[..., 1 + 2 * n:1 + 2 * n + n * n].reshape(lead + (n, n)), E=E)

    @property
    def local_(self) -> ConnectionCoefficients:
        """The per-phase (unsmoothed) coefficients, leading axis the M fitted phases."""
        return self._unpack(self.beta_)

    def coefficients(self, phase) -> ConnectionCoefficients:
        """Fourier-interpolated coefficients at phases (...).

        Parameters
        ----------
        phase : array_like (...)
            Phases, radians.

        Returns
        -------
        ConnectionCoefficients
            With leading axes ``...``.
        """
        return self._unpack(self._coef(phase))

    def template(self, phase) -> np.ndarray:
        """The model's prediction on the gait itself (delta = deltadot = 0): C(phi), (..., k).

        Parameters
        ----------
        phase : array_like (...)
            Phases, radians.

        Returns
        -------
        ndarray (..., k)
            Body velocity on the gait (body lengths and radians per second).
        """
        return self._coef(phase)[..., 0]

    def predict(self, phase, r, rdot, rddot=None) -> np.ndarray:
        """Body velocity (..., k) at shapes r (..., n), velocities rdot (..., n) and phases (...).

        Eq. 2.12 contracted with the coefficient tensors: the same numbers as
        the generic design-matrix product, without building the design for
        every candidate (faster for the candidate batches of the optimizer: ``benchmarks/model_design.py``).

        Parameters
        ----------
        phase : array_like (...)
            Phase of each sample, radians.
        r : array_like (..., n)
            Shapes (radians for joint angles).
        rdot : array_like (..., n)
            Shape velocities, per second.
        rddot : array_like (..., n), optional
            Ignored (the Stokes connection does not depend on accelerations).

        Returns
        -------
        ndarray (..., k)
            Body velocity (body lengths and radians per second).
        """
        phase = np.asarray(phase, dtype=float)
        c = self.coefficients(phase)
        d = np.asarray(r, dtype=float) - self.gait_.theta(phase)
        dd = np.asarray(rdot, dtype=float) - self.gait_.theta_dot(phase)
        xi = (c.C + np.einsum("...kj,...j->...k", c.B, d) + np.einsum("...ki,...i->...k", c.A, dd)
              + np.einsum("...kij,...i,...j->...k", c.dA, dd, d))
        if c.E is not None:
            xi = xi + np.einsum("...kab,...a,...b->...k", c.E, d, d)
        return xi


@register_model
class StokesMetricModel(PhaseLocalModel):
    """Phase-local model of the cost metric (eq. 2.14, recentred); see the module docstring.

    Extra parameter ``derivative`` (bool or None): include the ``dM/dr``
    block; None keeps it for shape_dim <= :data:`METRIC_DERIVATIVE_MAX_SHAPE_DIM`.
    The output is the cost rate; :meth:`predict` returns (...).

    Parameters
    ----------
    derivative : bool or None
        Include the metric's shape-derivative block ``dM/dr`` (keyword-only).
        None (default) keeps it for shape_dim <= :data:`METRIC_DERIVATIVE_MAX_SHAPE_DIM`.
    **options
        The keyword-only options of :class:`~geogait.models.PhaseLocalModel`:
        ``outputs`` (default ``"cost_rate"``), ``n_phases``, ``order``,
        ``radius_scale``, ``delta_max``, ``phase_window``,
        ``min_samples_factor``, ``ridge``.

    Raises
    ------
    InputTypeError
        If ``blocks`` is given (the design is eq. 2.14).
    UnknownOptionError
        For any other name that is not an option.
    """

    kind = "StokesMetricModel"
    default_outputs = "cost_rate"

    def __init__(self, *, derivative: bool | None = None, **options):
        if "blocks" in options:
            raise InputTypeError("StokesMetricModel: the design is eq. 2.14 (derivative=...); "
                            "for another block list use PhaseLocalModel(blocks=...)")
        refuse_unknown("StokesMetricModel", options, _MODEL_OPTIONS + ("derivative",))
        super().__init__(**options)
        self.derivative = derivative

    def config(self) -> dict:
        cfg = super().config()
        del cfg["blocks"]
        return dict(cfg, derivative=self.derivative)

    def default_blocks(self, n):
        """Eq. 2.14's recentred design for ``n`` shape variables (:func:`stokes_metric_blocks`).

        Parameters
        ----------
        n : int
            Number of shape variables; with ``derivative=None`` the dM/dr
            block is kept for ``n <= METRIC_DERIVATIVE_MAX_SHAPE_DIM``.

        Returns
        -------
        tuple of RegressorBlock
        """
        use = (n <= METRIC_DERIVATIVE_MAX_SHAPE_DIM) if self.derivative is None else bool(self.derivative)
        return stokes_metric_blocks(use)

    def fit_arrays(self, phase, r, rdot, cost_rate, gait, **kwargs) -> "StokesMetricModel":
        """Fit from plain arrays: phase (T,), r (T, n), rdot (T, n), cost rate (T,).

        Parameters
        ----------
        phase : array_like (T,)
            Phase of each sample, radians.
        r : array_like (T, n)
            Shapes (radians for joint angles).
        rdot : array_like (T, n)
            Shape velocities, per second.
        cost_rate : array_like (T,) or (T, 1)
            The cost rate of each sample (e.g. dissipated power), in its recording's units.
        gait : GaitEstimate
            The gait estimate the offsets are taken from.
        **kwargs
            The keyword-only arguments of :meth:`PhaseLocalModel.fit_arrays`:
            ``rddot``, ``output_names`` (default ``["cost_rate"]``), ``group``,
            ``sample_weight``.

        Returns
        -------
        StokesMetricModel
            ``self``, fitted.

        Raises
        ------
        UnknownOptionError
            For a keyword that :meth:`PhaseLocalModel.fit_arrays` does not take.
        InputError
            If ``cost_rate`` is not (T,), or as :meth:`PhaseLocalModel.fit_arrays`.
        ModelFitError
            As :meth:`PhaseLocalModel.fit_arrays`.
        """
        refuse_unknown("StokesMetricModel.fit_arrays", kwargs, _FIT_OPTIONS)
        cost_rate = np.asarray(cost_rate, dtype=float)
        if cost_rate.ndim == 2 and cost_rate.shape[1:] == (1,):
            cost_rate = cost_rate[:, 0]
        if cost_rate.ndim != 1:
            raise InputError(f"StokesMetricModel.fit: cost_rate must have shape (T,), got {cost_rate.shape}")
        kwargs.setdefault("output_names", ["cost_rate"])
        return super().fit_arrays(phase, r, rdot, cost_rate, gait, **kwargs)

    @property
    def uses_derivative_(self) -> bool:
        self._require_fitted()
        return any(isinstance(b, RecentredVelocityQuadraticDelta) for b in self.blocks_)

    def _unpack(self, beta) -> MetricCoefficients:
        n = self.shape_dim
        a, b, _ = sym_pairs(n)
        lead = beta.shape[:-1]
        M = np.zeros(lead + (n, n))
        M[..., a, b] = beta[..., 1 + n:1 + n + len(a)]
        M[..., b, a] = M[..., a, b]
        dM = None
        if self.uses_derivative_:
            dm = beta[..., 1 + n + len(a):].reshape(lead + (len(a), n))
            dM = np.zeros(lead + (n, n, n))
            dM[..., a, b, :] = dm
            dM[..., b, a, :] = dm
        return MetricCoefficients(c=beta[..., 0], b=beta[..., 1:1 + n], M=M, dM=dM)

    @property
    def local_(self) -> MetricCoefficients:
        """The per-phase (unsmoothed) coefficients, leading axis the M fitted phases."""
        return self._unpack(self.beta_[:, 0])

    def coefficients(self, phase) -> MetricCoefficients:
        """Fourier-interpolated coefficients at phases (...).

        Parameters
        ----------
        phase : array_like (...)
            Phases, radians.

        Returns
        -------
        MetricCoefficients
            With leading axes ``...``.
        """
        return self._unpack(self._coef(phase)[..., 0, :])

    def predict(self, phase, r, rdot, rddot=None) -> np.ndarray:
        """Cost rate (...) at shapes r (..., n), velocities rdot (..., n) and phases (...).

        ``c + b.delta + rdot^T M(r) rdot - thetadot^T M(r) thetadot`` with
        ``M(r) = M + dM delta``: eq. 2.14 contracted with the coefficient tensors.

        Parameters
        ----------
        phase : array_like (...)
            Phase of each sample, radians.
        r : array_like (..., n)
            Shapes (radians for joint angles).
        rdot : array_like (..., n)
            Shape velocities, per second.
        rddot : array_like (..., n), optional
            Ignored.

        Returns
        -------
        ndarray (...)
            Cost rate, in the units of the fitted cost channel.
        """
        phase = np.asarray(phase, dtype=float)
        c = self.coefficients(phase)
        td = self.gait_.theta_dot(phase)
        rd = np.asarray(rdot, dtype=float)
        d = np.asarray(r, dtype=float) - self.gait_.theta(phase)
        M = c.M if c.dM is None else c.M + np.einsum("...abj,...j->...ab", c.dM, d)
        quad = np.einsum("...a,...ab,...b->...", rd, M, rd) - np.einsum("...a,...ab,...b->...", td, M, td)
        return c.c + np.einsum("...j,...j->...", c.b, d) + quad

    def metric(self, phase) -> np.ndarray:
        """Estimated metric M at the gait point theta(phi), (..., n, n).

        Parameters
        ----------
        phase : array_like (...)
            Phases, radians.

        Returns
        -------
        ndarray (..., n, n)
        """
        return self.coefficients(phase).M

    def on_gait_cost(self, phase) -> np.ndarray:
        """The fitted on-gait cost rate c(phi) = thetadot^T M thetadot, (...).

        Parameters
        ----------
        phase : array_like (...)
            Phases, radians.

        Returns
        -------
        ndarray (...)
            In the units of the fitted cost channel.
        """
        return self._coef(phase)[..., 0, 0]
