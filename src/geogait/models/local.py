"""The phase-local model: a block-list regression at each phase, smoothed over phase (thesis §2.4.2).

:class:`PhaseLocalModel` is the public base of every data-driven model of
geogait. At each of ``n_phases`` evenly spaced phases ``phi_m`` it gathers
the samples near the gait point ``theta(phi_m)``
(:func:`geogait.models._local.neighbourhoods`), builds the design matrix from
its :mod:`regressor blocks <geogait.models.blocks>` of the offsets
``delta = r - theta_m``, ``deltadot = rdot - thetadot_m`` (and
``deltaddot = rddot - thetaddot_m`` when a block needs accelerations), solves
one least-squares problem for every output channel at once
(:func:`~geogait.models._local.solve_local`), and fits every coefficient as
a Fourier series over phase so the model can be evaluated at any phase.

Outputs are any set of channels of a trajectory (:data:`OUTPUT_CHANNELS`):
the body velocity in the group's algebra, the passive joints' shape
velocities, the cost rate. Prediction at a sample uses the phase-matched gait
point (footnote 3 of §2.5.1).
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from geogait.errors import InputError, InputTypeError, NotFittedError
from geogait.data.fileio import FileFormatError, state_array
from geogait.phase.fourier import FourierSeries
from geogait.phase.gait import phase_grid
from geogait.lie.groups import SE2, get_group
from geogait.models.blocks import LocalOffsets, RegressorBlock, block_from_dict
from geogait.models.quality import PhaseAverageModel
from geogait.models._local import LocalFitInfo, ModelFitError, neighbourhoods, smooth_over_phase, solve_local

__all__ = ["PhaseLocalModel", "OUTPUT_CHANNELS", "register_output", "MODEL_KINDS", "register_model",
           "model_from_state", "gait_acceleration", "check_covariances", "MAX_FOURIER_ORDER", "MAX_N_PHASES",
           "COVARIANCE_RTOL"]

#: Default number of phases at which the local regressions are solved (§2.4.2).
DEFAULT_N_PHASES = 48
#: Neighbourhood radius in standard deviations of the gait offsets (:mod:`geogait.models._local`;
#: ``benchmarks/model_design.py`` compares 2 with 3).
DEFAULT_RADIUS_SCALE = 2.0
#: Samples per unknown required in a neighbourhood before it is widened.
DEFAULT_MIN_SAMPLES_FACTOR = 3.0
#: Half-width of the phase window of a neighbourhood: a quarter cycle either side keeps a gait that
#: passes near itself from mixing distant parts of the cycle.
DEFAULT_PHASE_WINDOW = np.pi / 2
#: Largest Fourier order a model file may declare (issue 25, item 4). A series of order K needs at
#: least 2K + 1 independent samples per cycle to be determined; the recordings geogait models have
#: about 100 samples per cycle (thesis §2.6, eq. 2.18), so K <= 50 is what data can determine, and the
#: defaults are 8 to 12. 1000 leaves a factor of 20 for densely sampled recordings, while an order
#: such as 1e308 (a crafted file) is refused before anything allocates 2K + 1 coefficients per value.
MAX_FOURIER_ORDER = 1000
#: Most phases a model file may declare for its local regressions (issue 25, item 4). Each phase
#: needs ``min_samples_factor`` (3) samples per unknown in its neighbourhood; the default is 48 phases
#: and the thesis's trials hold a few thousand samples, so more than 4096 phases cannot each have
#: their own data.
MAX_N_PHASES = 4096
#: Relative tolerance of the symmetry and positive-semi-definiteness checks of stored covariances:
#: an entry may differ from its transpose, and an eigenvalue may fall below zero, by this fraction of
#: the matrix's largest |eigenvalue|. Rounding in ``(V / w) @ V.T`` (the OLS covariance of
#: :func:`~geogait.models._local.solve_local`) is about P * 2.2e-16 of that (P <= a few hundred
#: unknowns), so 1e-8 leaves a wide margin; a negated or tampered matrix is off by order 1.
COVARIANCE_RTOL = 1e-8
#: Relative tolerance between a stored residual variance and the one its residual RMS gives
#: (:func:`_check_residual_variances`): both come from the same residuals, in sums of a few hundred
#: squares (rounding about 1e-13 relative), so 1e-6 allows for any BLAS while an edited value is off by
#: order 1.
RESIDUAL_RELATION_RTOL = 1e-6


# --------------------------------------------------------------------------
# output channels
# --------------------------------------------------------------------------

def _body_velocity(trajectory):
    return trajectory.body_velocity, list(trajectory.group.velocity_names)


def _cost_rate(trajectory):
    if trajectory.cost_rate is None:
        raise InputError("the trajectory has no cost_rate channel; record power "
                         "(simulators record dissipated power, hardware can record electrical power)")
    return trajectory.cost_rate[:, None], ["cost_rate"]


def _passive_rdot(trajectory):
    mask = trajectory.passive_mask
    if not np.any(mask):
        raise InputError("the trajectory has no passive joints (Trajectory(actuated=...) marks them)")
    idx = np.flatnonzero(mask)
    return trajectory.rdot[:, idx], [f"rdot[r{i}]" for i in idx]


#: Output channels a model can be fitted to, by name: ``trajectory -> (values (T, k), names)``.
OUTPUT_CHANNELS: dict[str, Callable] = {
    "body_velocity": _body_velocity, "cost_rate": _cost_rate, "passive_rdot": _passive_rdot}


def register_output(name: str, func: Callable) -> None:
    """Add an output channel ``func(trajectory) -> (values (T, k), names)`` under ``name``."""
    if not callable(func) or not isinstance(name, str) or name in OUTPUT_CHANNELS:
        raise InputError(f"register_output: need a new name and a callable, got {name!r}, {func!r}")
    OUTPUT_CHANNELS[name] = func


def gait_acceleration(gait, phi) -> np.ndarray:
    """``d^2 theta / dt^2 = theta''(phi) (2 pi / period)^2`` at phases ``phi`` (..., n), from the gait's Fourier series."""
    return gait.theta.derivative(2)(phi) * (2 * np.pi / gait.period) ** 2


# --------------------------------------------------------------------------
# the model
# --------------------------------------------------------------------------

def _check_arrays(who, phase, r, rdot, y, rddot):
    phase, r, rdot = (np.asarray(a, dtype=float) for a in (phase, r, rdot))
    if r.ndim != 2 or rdot.shape != r.shape or phase.shape != r.shape[:1]:
        raise InputError(f"{who}: need phase (T,), r (T, n) and rdot (T, n); "
                         f"got {phase.shape}, {r.shape}, {rdot.shape}")
    y = np.asarray(y, dtype=float)
    if y.ndim not in (1, 2) or y.shape[0] != r.shape[0]:
        raise InputError(f"{who}: the outputs must have shape (T,) or (T, k) with T = {r.shape[0]}, got {y.shape}")
    arrays = [("phase", phase), ("r", r), ("rdot", rdot), ("outputs", y)]
    if rddot is not None:
        rddot = np.asarray(rddot, dtype=float)
        if rddot.shape != r.shape:
            raise InputError(f"{who}: rddot must have the shape of r {r.shape}, got {rddot.shape}")
        arrays.append(("rddot", rddot))
    for name, a in arrays:
        if not np.all(np.isfinite(a)):
            raise InputError(f"{who}: {name} contains NaN or inf")
    return phase, r, rdot, y, rddot


class PhaseLocalModel:
    """A phase-local regression of output channels on regressor blocks; see the module docstring.

    Parameters
    ----------
    blocks : sequence of RegressorBlock, optional
        The design, in column order (e.g. ``[Constant(), Delta(), DeltaDot(),
        DeltaDotDelta()]`` is eq. 2.13). Subclasses supply a default that may
        depend on the number of shape variables (:meth:`default_blocks`).
    outputs : str or sequence of str
        Channels of the trajectory that :meth:`fit` regresses (names in
        :data:`OUTPUT_CHANNELS`; several are stacked in order).

    Keyword-only: ``n_phases`` M (48), ``order`` of the Fourier series of the
    coefficients over phase (``n_phases // 4``), and the neighbourhood and
    regularisation rules ``radius_scale``, ``delta_max``, ``phase_window``,
    ``min_samples_factor``, ``ridge`` (:mod:`geogait.models._local`).

    Fitted attributes: ``blocks_`` (resolved), ``feature_names_``,
    ``output_names_``, ``shape_dim``, ``gait_``, ``info_``
    (:class:`~geogait.models.LocalFitInfo`), ``beta_`` (M, k, P) per-phase
    coefficients and ``series_`` their Fourier series.
    """

    kind = "PhaseLocalModel"
    default_outputs: str | tuple[str, ...] = "body_velocity"

    def __init__(self, blocks: Sequence[RegressorBlock] | None = None, *, outputs=None,
                 n_phases: int = DEFAULT_N_PHASES, order: int | None = None,
                 radius_scale: float = DEFAULT_RADIUS_SCALE, delta_max=None,
                 phase_window: float = DEFAULT_PHASE_WINDOW,
                 min_samples_factor: float = DEFAULT_MIN_SAMPLES_FACTOR, ridge: float = 0.0):
        who = type(self).__name__
        if blocks is not None:
            blocks = tuple(blocks)
            if not blocks or not all(isinstance(b, RegressorBlock) for b in blocks):
                raise InputTypeError(f"{who}: blocks must be a non-empty sequence of RegressorBlock objects, got {blocks!r}")
        outputs = self.default_outputs if outputs is None else outputs
        outputs = (outputs,) if isinstance(outputs, str) else tuple(outputs)
        unknown = [o for o in outputs if o not in OUTPUT_CHANNELS]
        if unknown or not outputs:
            raise InputError(f"{who}: unknown output channel(s) {unknown or outputs}; "
                             f"choose from {sorted(OUTPUT_CHANNELS)}")
        if int(n_phases) != n_phases or n_phases < 3:
            raise InputError(f"{who}: n_phases must be an integer >= 3, got {n_phases!r}")
        if order is not None and (int(order) != order or order < 0):
            raise InputError(f"{who}: order must be a non-negative integer or None, got {order!r}")
        for name, v in (("radius_scale", radius_scale), ("phase_window", phase_window),
                        ("min_samples_factor", min_samples_factor)):
            if not (np.isfinite(v) and v > 0):
                raise InputError(f"{who}: {name} must be positive, got {v!r}")
        if not (np.isfinite(ridge) and ridge >= 0):
            raise InputError(f"{who}: ridge must be >= 0, got {ridge!r}")
        self.blocks, self.outputs = blocks, outputs
        self.n_phases = int(n_phases)
        self.order = self.n_phases // 4 if order is None else int(order)
        self.radius_scale, self.delta_max = float(radius_scale), delta_max
        self.phase_window, self.min_samples_factor = float(phase_window), float(min_samples_factor)
        self.ridge = float(ridge)

    # -- configuration -------------------------------------------------------
    def default_blocks(self, n: int) -> tuple[RegressorBlock, ...]:
        """The design used when ``blocks`` is None, for ``n`` shape variables."""
        raise InputError(f"{type(self).__name__}: give blocks=[...] (PhaseLocalModel has no default design)")

    def config(self) -> dict:
        """The constructor's arguments as JSON-able values (``type(self)(**from_config(...))`` rebuilds it)."""
        return {"blocks": None if self.blocks is None else [b.to_dict() for b in self.blocks],
                "outputs": list(self.outputs), "n_phases": self.n_phases, "order": self.order,
                "radius_scale": self.radius_scale,
                "delta_max": None if self.delta_max is None else np.asarray(self.delta_max, dtype=float).tolist(),
                "phase_window": self.phase_window, "min_samples_factor": self.min_samples_factor,
                "ridge": self.ridge}

    @classmethod
    def _init_args(cls, config: dict) -> dict:
        args = dict(config)
        if args.get("blocks") is not None:
            args["blocks"] = [block_from_dict(b) for b in args["blocks"]]
        return args

    def with_options(self, **changes) -> "PhaseLocalModel":
        """An unfitted copy with some constructor arguments changed (e.g. ``ridge=1e-6``)."""
        args = self._init_args(self.config())
        args.update(changes)
        return type(self)(**args)

    def __repr__(self):
        blocks = "default" if self.blocks is None else ", ".join(map(repr, self.blocks))
        return f"{type(self).__name__}(blocks=[{blocks}], outputs={list(self.outputs)}, n_phases={self.n_phases})"

    # -- fitting -------------------------------------------------------------
    @property
    def is_fitted(self) -> bool:
        return hasattr(self, "series_")

    def _require_fitted(self):
        if not self.is_fitted:
            raise NotFittedError.of(self, "call fit(trajectory, phase, gait) first")

    def output_data(self, trajectory):
        """The output channels of ``trajectory``: values (T, k) and their names."""
        values, names = [], []
        for o in self.outputs:
            try:
                v, nm = OUTPUT_CHANNELS[o](trajectory)
            except ValueError as exc:
                raise InputError(f"{type(self).__name__}.fit: output {o!r}: {exc}") from None
            values.append(np.asarray(v, dtype=float).reshape(len(trajectory.t), -1))
            names += list(nm)
        return np.concatenate(values, axis=1), names

    def fit(self, trajectory, phase, gait) -> "PhaseLocalModel":
        """Fit to ``trajectory``'s channels :attr:`outputs` with per-sample ``phase`` and gait estimate ``gait``."""
        y, names = self.output_data(trajectory)
        rddot = trajectory.rddot if self._needs_acceleration(trajectory.shape_dim) else None
        return self.fit_arrays(phase, trajectory.r, trajectory.rdot, y, gait, rddot=rddot, output_names=names,
                               group=trajectory.group)

    def _needs_acceleration(self, n: int) -> bool:
        blocks = self.default_blocks(n) if self.blocks is None else self.blocks
        return any(b.needs_acceleration for b in blocks)

    def fit_arrays(self, phase, r, rdot, y, gait, *, rddot=None, output_names=None,
                   group=SE2, sample_weight=None) -> "PhaseLocalModel":
        """Fit from plain arrays: phase (T,), r (T, n), rdot (T, n), outputs y (T, k) or (T,).

        ``rddot`` (T, n) is needed when a block uses accelerations. ``gait``
        has ``theta(phi)``, ``theta_dot(phi)``, ``covariance_at(phi)`` and
        ``period`` (:class:`geogait.phase.gait.GaitEstimate`). ``group`` is that of
        the trial's poses (stored as ``group_``; prediction of net motions
        composes on it). ``sample_weight`` (T,) >= 0 weights each sample's
        row in every local least-squares problem (samples of weight 0 are
        dropped; e.g. samples of earlier trials pooled by their distance to
        this gait, :class:`geogait.optimize.optimizer.GaitOptimizer`).
        """
        who = f"{type(self).__name__}.fit"
        phase, r, rdot, y, rddot = _check_arrays(who, phase, r, rdot, y, rddot)
        weight = None
        if sample_weight is not None:
            weight = np.asarray(sample_weight, dtype=float)
            if weight.shape != phase.shape or not np.all(np.isfinite(weight)) or np.any(weight < 0):
                raise InputError(f"{who}: sample_weight must be {phase.shape} finite values >= 0, "
                                 f"got shape {weight.shape}")
            keep = weight > 0
            if not np.all(keep):
                phase, r, rdot, y, weight = phase[keep], r[keep], rdot[keep], y[keep], weight[keep]
                rddot = None if rddot is None else rddot[keep]
        scalar = y.ndim == 1
        Y = y[:, None] if scalar else y
        n = r.shape[1]
        blocks = tuple(self.default_blocks(n) if self.blocks is None else self.blocks)
        for b in blocks:
            b.check(n)
        if any(b.needs_acceleration for b in blocks) and rddot is None:
            raise InputError(f"{who}: blocks {[b for b in blocks if b.needs_acceleration]} need shape "
                             "accelerations; pass rddot (Trajectory.rddot)")
        names = [f"r{i}" for i in range(n)]
        n_unknowns = sum(b.n_columns(n) for b in blocks)
        phases_m = phase_grid(self.n_phases)
        idx, radius = neighbourhoods(
            phase, r, gait, phases_m, n_unknowns=n_unknowns, radius_scale=self.radius_scale,
            delta_max=self.delta_max, phase_window=self.phase_window,
            min_samples_factor=self.min_samples_factor)
        theta_m, thetadot_m = gait.theta(phases_m), gait.theta_dot(phases_m)
        thetaddot_m = gait_acceleration(gait, phases_m) if rddot is not None else None
        betas, ranks, resid, covs, failed = [], [], [], [], []
        for m, sel in enumerate(idx):
            x = LocalOffsets(delta=r[sel] - theta_m[m], deltadot=rdot[sel] - thetadot_m[m], thetadot=thetadot_m[m],
                             deltaddot=None if rddot is None else rddot[sel] - thetaddot_m[m])
            X = self._design(blocks, x)
            try:
                beta, rank, res, cov = solve_local(X, Y[sel], ridge=self.ridge, what=type(self).__name__,
                                                   phase=phases_m[m], weight=None if weight is None else weight[sel],
                                                   covariance=True)
            except ModelFitError:
                failed.append(m)
                continue
            betas.append(beta)
            ranks.append(rank)
            resid.append(res)
            covs.append(cov)
        if failed:
            raise ModelFitError(
                f"{type(self).__name__}: rank-deficient design at phases {np.round(phases_m[failed], 3).tolist()} "
                f"({n_unknowns} unknowns); pass ridge > 0 (e.g. ridge=1e-6) to regularise, or "
                "record more cycles or noisier excitation around the gait")
        info = LocalFitInfo(phases=phases_m, n_samples=np.array([len(i) for i in idx]), radius=radius,
                            rank=np.array(ranks), n_unknowns=n_unknowns, residual_rms=np.array(resid))
        beta = np.swapaxes(np.stack(betas), 1, 2)  # (M, k, P)
        self.blocks_, self.shape_dim, self.gait_, self.info_ = blocks, n, gait, info
        self.group_ = get_group(group)
        self.scalar_output_ = scalar
        self.feature_names_ = [lab for b in blocks for lab in b.labels(names)]
        self.output_names_ = list(output_names) if output_names is not None else [f"y{k}" for k in range(Y.shape[1])]
        if len(self.output_names_) != Y.shape[1]:
            raise InputError(f"{who}: {len(self.output_names_)} output names for {Y.shape[1]} outputs")
        self.beta_, self.series_ = beta, smooth_over_phase(phases_m, beta, self.order)
        self.coef_cov_ = np.stack([c[0] for c in covs])  # (M, P, P)
        self.resid_cov_ = np.stack([c[1] for c in covs])  # (M, k, k)
        return self

    def coefficient_covariance(self) -> tuple[np.ndarray, np.ndarray]:
        """Uncertainty of the per-phase coefficients :attr:`beta_`: ``(U (M, P, P), S (M, k, k))``.

        ``cov(beta_[m, a, :], beta_[m, b, :]) = S[m, a, b] U[m]`` (the OLS
        standard errors of each phase's local regression; see
        :func:`~geogait.models._local.solve_local`). The Fourier-smoothed
        coefficients of :meth:`block_coefficients` average neighbouring phases
        and are less uncertain than this. Models read from files written before
        this was stored have none (``InputError``).
        """
        self._require_fitted()
        if getattr(self, "coef_cov_", None) is None:
            raise InputError(f"{type(self).__name__}: this model carries no coefficient covariance "
                             "(it was saved by an older geogait); refit it")
        return self.coef_cov_, self.resid_cov_


    @staticmethod
    def _design(blocks, x: LocalOffsets) -> np.ndarray:
        return np.concatenate([b.features(x) for b in blocks], axis=-1)

    # -- evaluation ----------------------------------------------------------
    @property
    def n_outputs(self) -> int:
        self._require_fitted()
        return self.beta_.shape[1]

    def _coef(self, phase) -> np.ndarray:
        """Fourier-interpolated coefficients (..., k, P) at phases (...)."""
        self._require_fitted()
        phase = np.asarray(phase, dtype=float)
        return self.series_(phase).reshape(phase.shape + self.beta_.shape[1:])

    def block_coefficients(self, phase) -> dict[str, np.ndarray]:
        """Coefficients of each block at phases (...): ``{repr(block): (..., k, n_columns)}``."""
        coef = self._coef(phase)
        out, start = {}, 0
        for b in self.blocks_:
            stop = start + b.n_columns(self.shape_dim)
            out[repr(b)] = coef[..., start:stop]
            start = stop
        return out

    def offsets(self, phase, r, rdot, rddot=None) -> LocalOffsets:
        """Offsets of samples from the phase-matched gait point, for the design."""
        self._require_fitted()
        phase = np.asarray(phase, dtype=float)
        td = self.gait_.theta_dot(phase)
        dd = None
        if rddot is not None:
            dd = np.asarray(rddot, dtype=float) - gait_acceleration(self.gait_, phase)
        return LocalOffsets(delta=np.asarray(r, dtype=float) - self.gait_.theta(phase),
                            deltadot=np.asarray(rdot, dtype=float) - td, thetadot=td, deltaddot=dd)

    def predict(self, phase, r, rdot, rddot=None) -> np.ndarray:
        """Outputs (..., k) — or (...) for a model fitted to one scalar channel — at shapes
        ``r`` (..., n), velocities ``rdot`` (..., n), accelerations ``rddot`` (if a block
        needs them) and phases (...)."""
        self._require_fitted()
        if rddot is None and any(b.needs_acceleration for b in self.blocks_):
            raise InputError(f"{type(self).__name__}.predict: this model needs shape accelerations rddot")
        X = self._design(self.blocks_, self.offsets(phase, r, rdot, rddot))
        y = np.einsum("...p,...kp->...k", X, self._coef(phase))
        return y[..., 0] if self.scalar_output_ else y

    def template(self, phase) -> np.ndarray:
        """The prediction on the gait itself (every offset zero): the constant block, (..., k)."""
        X = self._design(self.blocks_, self.offsets(phase, self.gait_.theta(phase), self.gait_.theta_dot(phase),
                                                    gait_acceleration(self.gait_, phase)
                                                    if any(b.needs_acceleration for b in self.blocks_) else None))
        y = np.einsum("...p,...kp->...k", X, self._coef(phase))
        return y[..., 0] if self.scalar_output_ else y

    # -- state (model files) -------------------------------------------------
    def to_state(self) -> dict:
        """Configuration and fitted arrays as a nested dict of JSON values and arrays (no pickle)."""
        state = {"kind": self.kind, "config": self.config(), "fitted": None}
        if self.is_fitted:
            i = self.info_
            state["fitted"] = {
                "blocks": [b.to_dict() for b in self.blocks_], "shape_dim": self.shape_dim,
                "scalar_output": bool(self.scalar_output_), "output_names": list(self.output_names_),
                "group": self.group_.to_dict(),
                "local": self.beta_, "series_coef": self.series_.coef,
                "coef_cov": getattr(self, "coef_cov_", None), "resid_cov": getattr(self, "resid_cov_", None),
                "gait": self.gait_.to_state(),
                "info": {"phases": i.phases, "n_samples": i.n_samples, "radius": i.radius, "rank": i.rank,
                         "n_unknowns": int(i.n_unknowns), "residual_rms": i.residual_rms},
                "extra": self._extra_state()}
        return state

    def _extra_state(self) -> dict:
        return {}

    def _restore_extra(self, extra: dict) -> None:
        pass

    @classmethod
    def from_state(cls, state: dict) -> "PhaseLocalModel":
        """Rebuild a model written by :meth:`to_state`; the arrays are checked as data, never executed.

        Parameters
        ----------
        state : dict
            What :meth:`to_state` returned (read back from a model file).

        Returns
        -------
        PhaseLocalModel
            The model, fitted if the state holds a fit.

        Raises
        ------
        FileFormatError
            When the state does not fit its kind: the configuration's ``order``
            or ``n_phases`` is not an integer within :data:`MAX_FOURIER_ORDER`
            / :data:`MAX_N_PHASES`, an array is complex, non-finite or of a
            shape that does not fit the design, the coefficient series is not of
            the order the configuration gives, or a stored covariance is not
            symmetric positive semi-definite (:func:`check_covariances`). The
            message names the entry (e.g. ``'fitted.coef_cov'``).
        """
        from geogait.phase.gait import GaitEstimate  # the gait estimate is part of a fitted model's state

        what = f"{cls.__name__}.from_state"
        if not isinstance(state, dict) or state.get("kind") != cls.kind:
            raise InputError(f"{what}: not a {cls.kind} state")
        config = state["config"]
        _check_config_integers(config, what)
        model = cls(**cls._init_args(config))
        fitted = state.get("fitted")
        if fitted is None:
            return model
        blocks = tuple(block_from_dict(b) for b in fitted["blocks"])
        n = fitted["shape_dim"]
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_N_PHASES:
            raise FileFormatError(f"{what}: 'fitted.shape_dim' must be a positive integer number of shape "
                                  f"variables, got {n!r}")
        n = int(n)
        P = sum(b.n_columns(n) for b in blocks)
        local = _real_array(fitted, "local", what, ndim=3)
        names = [str(s) for s in fitted["output_names"]]
        if local.shape[0] != model.n_phases or local.shape[2] != P or local.shape[1] != len(names):
            raise InputError(f"{what}: coefficients of shape {local.shape} do not fit "
                             f"{model.n_phases} phases, {len(names)} outputs and {P} unknowns")
        series = FourierSeries(_real_array(fitted, "series_coef", what, ndim=2))
        if series.dim != local.shape[1] * P:
            raise InputError(f"{what}: the coefficient series has {series.dim} values, "
                             f"expected {local.shape[1] * P}")
        order = min(model.order, (model.n_phases - 1) // 2)  # what fit_arrays smooths with (smooth_over_phase)
        if series.order != order:
            raise FileFormatError(f"{what}: the coefficient series ('fitted.series_coef') is of order "
                                  f"{series.order}, but 'config.order' {model.order} and 'config.n_phases' "
                                  f"{model.n_phases} give order {order}; the file was altered, re-fit the model")
        model.blocks_, model.shape_dim = blocks, n
        model.gait_ = GaitEstimate.from_state(fitted["gait"])
        model.info_ = _info_from_state(fitted.get("info"), model.n_phases, local.shape[1], P, what)
        model.scalar_output_ = bool(fitted["scalar_output"])
        model.group_ = get_group(fitted.get("group", SE2))
        model.output_names_ = names
        model.feature_names_ = [lab for b in blocks for lab in b.labels([f"r{j}" for j in range(n)])]
        model.beta_, model.series_ = local, series
        model.coef_cov_ = model.resid_cov_ = None
        if fitted.get("coef_cov") is not None and fitted.get("resid_cov") is not None:
            U = _real_array(fitted, "coef_cov", what, ndim=3)
            S = _real_array(fitted, "resid_cov", what, ndim=3)
            k = local.shape[1]
            if U.shape != (model.n_phases, P, P) or S.shape != (model.n_phases, k, k):
                raise InputError(f"{what}: coefficient covariances of shapes {U.shape}, "
                                 f"{S.shape} do not fit {model.n_phases} phases, {k} outputs, {P} unknowns")
            check_covariances(U, name="fitted.coef_cov", what=what)
            check_covariances(S, name="fitted.resid_cov", what=what)
            _check_residual_variances(S, model.info_, what)
            model.coef_cov_, model.resid_cov_ = U, S
        model._restore_extra(fitted.get("extra") or {})
        return model


def _info_from_state(info, M: int, k: int, P: int, what: str) -> LocalFitInfo:
    """The fit's diagnostics of a model file, each array checked against the sizes the configuration implies.

    Parameters
    ----------
    info : dict
        The state's ``fitted.info``.
    M, k, P : int
        Phases (``config.n_phases``), outputs and unknowns (from the stored
        design) of the model.
    what : str
        Who reads it, for the message.

    Returns
    -------
    LocalFitInfo

    Raises
    ------
    FileFormatError
        Naming ``fitted.info.<entry>`` when an entry is missing or not an array
        of its shape (``phases``, ``n_samples``, ``radius``, ``rank`` (M,),
        ``residual_rms`` (M, k)), ``n_unknowns`` is not P, the phases are not
        the model's grid, or a count, radius, rank or RMS is out of its range
        (``n_samples`` integers >= 1, ``rank`` integers 0 to P, ``radius`` and
        ``residual_rms`` >= 0).
    """
    fix = "the file was altered or corrupted; re-fit the model"
    if not isinstance(info, dict):
        raise FileFormatError(f"{what}: 'fitted.info' must be a dict, got {type(info).__name__} ({fix})")
    shapes = {"phases": (M,), "n_samples": (M,), "radius": (M,), "rank": (M,), "residual_rms": (M, k)}
    arrays = {}
    for key, shape in shapes.items():
        value = info.get(key)
        if not isinstance(value, np.ndarray) or value.dtype.kind not in "fiu" or value.shape != shape:
            got = (f"shape {value.shape} of dtype {value.dtype}" if isinstance(value, np.ndarray)
                   else type(value).__name__)
            raise FileFormatError(f"{what}: 'fitted.info.{key}' must be an array of shape {shape} ({M} phases"
                                  f"{f', {k} outputs' if len(shape) == 2 else ''}), got {got} ({fix})")
        arrays[key] = value
    n_unknowns = info.get("n_unknowns")
    if isinstance(n_unknowns, bool) or not isinstance(n_unknowns, (int, np.integer)) or n_unknowns != P:
        raise FileFormatError(f"{what}: 'fitted.info.n_unknowns' is {n_unknowns!r}, but the stored design has "
                              f"{P} unknowns ({fix})")
    if not np.allclose(arrays["phases"], phase_grid(M), rtol=0.0, atol=1e-9):
        raise FileFormatError(f"{what}: 'fitted.info.phases' are not the {M} model phases 2 pi m / {M} ({fix})")
    counts, rank = arrays["n_samples"], arrays["rank"]
    rules = (("n_samples", counts.dtype.kind in "iu" and bool(np.all(counts >= 1)), "sample counts >= 1 (integers)"),
             ("rank", rank.dtype.kind in "iu" and bool(np.all((rank >= 0) & (rank <= P))),
              f"ranks from 0 to {P} (integers)"),
             ("radius", bool(np.all(arrays["radius"] >= 0)), "radii >= 0"),
             ("residual_rms", bool(np.all(arrays["residual_rms"] >= 0)), "RMS values >= 0"))
    for key, good, rule in rules:
        if not good:
            raise FileFormatError(f"{what}: 'fitted.info.{key}' must hold {rule} ({fix})")
    return LocalFitInfo(phases=arrays["phases"].astype(float), n_samples=counts, radius=arrays["radius"].astype(float),
                        rank=rank, n_unknowns=int(n_unknowns), residual_rms=arrays["residual_rms"].astype(float))


def _check_residual_variances(S, info: LocalFitInfo, what: str) -> None:
    """Refuse residual covariances whose variances disagree with the fit's residual RMS.

    :func:`~geogait.models._local.solve_local` stores both from the same
    residuals: ``S[m, a, a] = N_m rms[m, a]^2 / max(N_m - P, 1)`` with
    ``N_m`` the samples of phase m. A residual covariance edited since (a
    variance raised, a matrix scaled) breaks that, by far more than the
    rounding :data:`COVARIANCE_RTOL` allows. Raises
    :class:`~geogait.data.fileio.FileFormatError` naming ``fitted.resid_cov``.
    """
    N = info.n_samples.astype(float)[:, None]
    expected = N * info.residual_rms**2 / np.maximum(N - info.n_unknowns, 1.0)
    stored = np.diagonal(S, axis1=1, axis2=2)
    scale = np.maximum(np.max(np.abs(expected), axis=0), np.max(np.abs(stored), axis=0))  # per output
    bad = np.abs(stored - expected) > RESIDUAL_RELATION_RTOL * np.maximum(np.abs(expected), 1e-12 * scale)
    if np.any(bad):
        m, a = (int(x) for x in np.argwhere(bad)[0])
        raise FileFormatError(f"{what}: 'fitted.resid_cov' matrix {m} has the variance {stored[m, a]:.6g} for output "
                              f"{a}, but the fit's residual RMS ('fitted.info.residual_rms' {info.residual_rms[m, a]:.6g}"
                              f" over {int(info.n_samples[m])} samples, {info.n_unknowns} unknowns) gives "
                              f"{expected[m, a]:.6g}; the file was altered or corrupted, re-fit the model")


def _check_config_integers(config, what: str) -> None:
    """Refuse a stored configuration whose ``order`` or ``n_phases`` is not an integer within its bound."""
    if not isinstance(config, dict):
        raise FileFormatError(f"{what}: 'config' must be a dict, got {type(config).__name__}")
    for key, low, high, bound in (("order", 0, MAX_FOURIER_ORDER, "MAX_FOURIER_ORDER"),
                                  ("n_phases", 3, MAX_N_PHASES, "MAX_N_PHASES")):
        value = config.get(key)  # None too: to_state always writes the order it fitted with (an integer)
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not low <= value <= high:
            raise FileFormatError(f"{what}: 'config.{key}' must be an integer from {low} to {high} ({bound}), "
                                  f"got {value!r}"[:300] + "; the file was altered or corrupted, re-fit the model")


def _real_array(fitted: dict, key: str, what: str, *, ndim: int) -> np.ndarray:
    """``fitted[key]`` as a finite real float array of ``ndim`` dimensions, else :class:`FileFormatError`."""
    value = fitted.get(key)
    if not isinstance(value, np.ndarray):
        raise FileFormatError(f"{what}: 'fitted.{key}' must be an array, got {type(value).__name__}")
    if value.dtype.kind == "c":
        raise FileFormatError(f"{what}: 'fitted.{key}' holds complex values; a model stores real numbers only "
                              "(the file was altered or corrupted; re-fit the model)")
    return state_array(fitted, key, what=f"{what}: 'fitted'", kind="f", ndim=ndim)


def check_covariances(C, *, name: str, what: str, rtol: float = COVARIANCE_RTOL) -> None:
    """Refuse a stack of covariance matrices that are not real, finite, symmetric and positive semi-definite.

    Parameters
    ----------
    C : ndarray (..., m, m)
        The matrices (one per phase, say).
    name : str
        The entry's name for the message (e.g. ``"fitted.coef_cov"``).
    what : str
        Who reads it, for the message (e.g. ``"StokesConnectionModel.from_state"``).
    rtol : float
        Tolerance of both checks relative to each matrix's largest
        |eigenvalue| (:data:`COVARIANCE_RTOL`).

    Returns
    -------
    None

    Raises
    ------
    FileFormatError
        Naming the entry, the first bad matrix's index and what is wrong:
        complex, NaN or infinite entries, a matrix that is not square or not
        symmetric within ``rtol``, or an eigenvalue below ``-rtol`` times the
        largest |eigenvalue|.
    """
    C = np.asarray(C)
    fix = "the file was altered or corrupted; re-fit the model"
    if C.dtype.kind == "c":
        raise FileFormatError(f"{what}: '{name}' holds complex values; a covariance is real ({fix})")
    if C.dtype.kind not in "fiu":
        raise FileFormatError(f"{what}: '{name}' has dtype {C.dtype}; a covariance is a real float array ({fix})")
    C = C.astype(float)
    if C.ndim < 2 or C.shape[-1] != C.shape[-2]:
        raise FileFormatError(f"{what}: '{name}' has shape {C.shape}; covariances are square matrices ({fix})")
    flat = C.reshape((-1,) + C.shape[-2:])
    finite = np.all(np.isfinite(flat), axis=(1, 2))
    if not finite.all():
        raise FileFormatError(f"{what}: '{name}' holds NaN or infinite values (matrix {int(np.argmin(finite))}); "
                              f"a covariance is finite ({fix})")
    if flat.size == 0:
        return
    # scale each matrix before the checks: no overflow for absurd but finite values
    scale = np.max(np.abs(flat), axis=(1, 2))
    unit = flat / np.where(scale > 0, scale, 1.0)[:, None, None]
    asym = np.max(np.abs(unit - np.swapaxes(unit, 1, 2)), axis=(1, 2))
    if np.any(asym > rtol):
        m = int(np.argmax(asym))
        raise FileFormatError(f"{what}: '{name}' matrix {m} is not symmetric (entries differ from their "
                              f"transpose by {asym[m]:.3g} of the largest entry); a covariance is symmetric ({fix})")
    w = np.linalg.eigvalsh(0.5 * (unit + np.swapaxes(unit, 1, 2)))  # (B, m), ascending
    top = np.max(np.abs(w), axis=1)
    low = w[:, 0] < -rtol * top
    if np.any(low):
        m = int(np.argmax(low))
        raise FileFormatError(f"{what}: '{name}' matrix {m} is not positive semi-definite (smallest eigenvalue "
                              f"{w[m, 0] * scale[m]:.3g} against a largest |eigenvalue| of {top[m] * scale[m]:.3g}); "
                              f"a covariance has no negative variances ({fix})")


#: Model kinds a model file may name, by :attr:`PhaseLocalModel.kind` (a whitelist; see :func:`model_from_state`).
MODEL_KINDS: dict[str, type] = {PhaseLocalModel.kind: PhaseLocalModel, PhaseAverageModel.kind: PhaseAverageModel}


def register_model(cls):
    """Let model files name ``cls`` (a class with ``kind``, ``to_state`` and ``from_state``); a decorator."""
    kind = getattr(cls, "kind", None)
    if not isinstance(kind, str) or not hasattr(cls, "from_state"):
        raise InputTypeError(f"register_model: {cls!r} needs a kind and from_state")
    if MODEL_KINDS.get(kind, cls) is not cls:
        raise InputError(f"register_model: the kind {kind!r} is taken by {MODEL_KINDS[kind].__name__}")
    MODEL_KINDS[kind] = cls
    return cls


def model_from_state(state: dict):
    """Rebuild any registered model from its :meth:`~PhaseLocalModel.to_state` dict.

    Only registered kinds are built (:data:`MODEL_KINDS`); a state that does not
    fit its kind (missing or mistyped entries) raises
    :class:`~geogait.data.fileio.FileFormatError` naming what is wrong.
    """
    from geogait.data.fileio import FileFormatError

    kind = state.get("kind") if isinstance(state, dict) else None
    if kind not in MODEL_KINDS:
        raise FileFormatError(f"model_from_state: unknown model kind {kind!r}; known: {sorted(MODEL_KINDS)}")
    try:
        return MODEL_KINDS[kind].from_state(state)
    except FileFormatError:
        raise
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
        raise FileFormatError(f"model_from_state: a {kind} state that does not fit its kind "
                              f"({type(exc).__name__}: {exc})") from None

