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

import inspect
from typing import Callable, Sequence

import numpy as np

from geogait import registry
from geogait.errors import InputError, InputTypeError, NotFittedError, refuse_unknown
from geogait.data.fileio import FileFormatError
from geogait.phase.fourier import FourierSeries
from geogait.phase.choice import phase_and_gait
from geogait.phase.gait import phase_grid
from geogait.lie.groups import SE2, get_group
from geogait.models.blocks import LocalOffsets, RegressorBlock, block_from_dict
from geogait.models._local import LocalFitInfo, ModelFitError, neighbourhoods, smooth_over_phase, solve_local
from geogait.models.kinds import MODEL_KINDS, model_from_state, register_model
from geogait.models.state_checks import (COVARIANCE_RTOL, MAX_FOURIER_ORDER, MAX_N_PHASES, _check_config_integers,
                                         _check_residual_variances, _info_from_state, _real_array, check_covariances)
from geogait.models.state_checks import RESIDUAL_RELATION_RTOL as RESIDUAL_RELATION_RTOL  # re-exported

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


#: Output channels a model can be fitted to, by name: ``trajectory -> (values (T, k), names)``
#: (the registry's kind ``"output"``, a live read-only view).
OUTPUT_CHANNELS = registry.view("output")


def register_output(name: str, func: Callable) -> None:
    """Add an output channel ``func(trajectory) -> (values (T, k), names)`` under ``name``.

    Parameters
    ----------
    name : str
        A new output name.
    func : callable
        ``trajectory -> (values (T, k), names)``.

    Raises
    ------
    InputError
        If the name is taken or ``func`` is not callable.
    """
    if not callable(func) or not isinstance(name, str) or name in registry.names("output"):
        raise InputError(f"register_output: need a new name and a callable, got {name!r}, {func!r}")
    registry.register("output", name, func)


def gait_acceleration(gait, phi) -> np.ndarray:
    """``d^2 theta / dt^2 = theta''(phi) (2 pi / period)^2`` at phases ``phi`` (..., n), from the gait's Fourier series.

    Parameters
    ----------
    gait : GaitEstimate
        The gait: its Fourier series ``theta`` and ``period`` (seconds).
    phi : array_like (...)
        Phases, radians.

    Returns
    -------
    ndarray (..., n)
        The gait's shape acceleration at a steady phase rate, per second squared.
    """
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


def _weighted_samples(who, sample_weight, phase, r, rdot, y, rddot):
    """The samples of positive weight and their weights (None without ``sample_weight``), the weights checked."""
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
    return phase, r, rdot, y, rddot, weight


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
        :data:`OUTPUT_CHANNELS`; several are stacked in order). None (default)
        uses the class's ``default_outputs`` (``"body_velocity"`` here).
    n_phases : int
        M, the number of evenly spaced phases at which the local regressions
        are solved (keyword-only; integer >= 3, default 48).
    order : int, optional
        Order of the Fourier series of the coefficients over phase
        (keyword-only; default ``n_phases // 4``; capped at
        ``(n_phases - 1) // 2`` when fitting).
    radius_scale : float
        Neighbourhood radius in standard deviations of the gait offsets,
        ``radius_scale * sqrt(trace C(phi_m))`` (keyword-only; > 0, default 2;
        :mod:`geogait.models._local`).
    delta_max : float or array_like (n_phases,), optional
        A fixed neighbourhood radius in shape units (radians for joint
        angles) instead of the covariance rule (keyword-only; default None).
    phase_window : float
        Half-width of each neighbourhood's phase window, radians
        (keyword-only; > 0, default ``pi / 2``).
    min_samples_factor : float
        Samples per unknown a neighbourhood must hold before it is widened to
        the nearest samples (keyword-only; > 0, default 3).
    ridge : float
        Tikhonov regularisation factor >= 0 (keyword-only; default 0: plain
        least squares, a rank-deficient phase raises
        :class:`~geogait.models._local.ModelFitError`; e.g. 1e-6 shrinks
        unexcited directions towards zero).

    Raises
    ------
    InputTypeError
        If ``blocks`` is not a non-empty sequence of :class:`RegressorBlock`.
    InputError
        For an unknown output channel or an option out of its range.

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
        """The design used when ``blocks`` is None, for ``n`` shape variables.

        Parameters
        ----------
        n : int
            Number of shape variables of the data.

        Returns
        -------
        tuple of RegressorBlock
            The block list, in column order.

        Raises
        ------
        InputError
            For :class:`PhaseLocalModel` itself, which has no default design.
        """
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
        """An unfitted copy with some constructor arguments changed (e.g. ``ridge=1e-6``).

        Parameters
        ----------
        **changes
            Constructor arguments to replace (the keys of :meth:`config`);
            the others keep this model's values.

        Returns
        -------
        PhaseLocalModel
            A new unfitted model of the same class.

        Raises
        ------
        UnknownOptionError
            For a name the constructor does not take.
        """
        args = self._init_args(self.config())
        refuse_unknown(f"{type(self).__name__}.with_options", changes, args)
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
        """The output channels of ``trajectory``: values (T, k) and their names.

        Parameters
        ----------
        trajectory : Trajectory
            The trial whose channels :attr:`outputs` are read (:data:`OUTPUT_CHANNELS`).

        Returns
        -------
        values : ndarray (T, k)
            The channels stacked in the order of :attr:`outputs`.
        names : list of str
            One name per column.

        Raises
        ------
        InputError
            When the trajectory lacks a channel (e.g. no cost rate).
        """
        values, names = [], []
        for o in self.outputs:
            try:
                v, nm = OUTPUT_CHANNELS[o](trajectory)
            except ValueError as exc:
                raise InputError(f"{type(self).__name__}.fit: output {o!r}: {exc}") from None
            values.append(np.asarray(v, dtype=float).reshape(len(trajectory.t), -1))
            names += list(nm)
        return np.concatenate(values, axis=1), names

    @staticmethod
    def _phase_and_gait(trajectory, phase, gait, who):
        """``(phase, gait)`` as given, or estimated from ``trajectory`` as ``fit_models`` does when both are None."""
        if phase is None and gait is None:
            if not hasattr(trajectory, "measured_mask"):
                raise InputTypeError(f"{who}: without phase and gait, give a Trajectory (got "
                                     f"{type(trajectory).__name__})")
            _, _, phase, gait = phase_and_gait([trajectory], trajectory.r, trajectory.rdot, trajectory.measured_mask)
            return phase, gait
        if phase is None or gait is None:
            raise InputError(f"{who}: give both phase and gait (as fit_models estimates them), or neither")
        return phase, gait

    def fit(self, trajectory, phase=None, gait=None) -> "PhaseLocalModel":
        """Fit to ``trajectory``'s channels :attr:`outputs` at per-sample phases with a gait estimate.

        Parameters
        ----------
        trajectory : Trajectory
            The training trial.
        phase : array_like (T,), optional
            Phase of each sample, radians. With ``gait`` omitted too, the phase and gait are estimated
            as :func:`geogait.models.fitting.fit_models` does (:func:`geogait.phase.choice.phase_and_gait`);
            unlike ``fit_models``, every sample is then fitted and the recording is not checked.
        gait : GaitEstimate, optional
            The gait estimate (thesis §2.3).

        Returns
        -------
        PhaseLocalModel
            ``self``, fitted.

        Raises
        ------
        InputError
            For only one of ``phase`` and ``gait``, or a missing output channel.

        Examples
        --------
        >>> model = StokesConnectionModel().fit(trajectory)     # doctest: +SKIP
        """
        phase, gait = self._phase_and_gait(trajectory, phase, gait, f"{type(self).__name__}.fit")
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

        Parameters
        ----------
        phase : array_like (T,)
            Phase of each sample, radians.
        r : array_like (T, n)
            Shapes (radians for joint angles).
        rdot : array_like (T, n)
            Shape velocities, per second.
        y : array_like (T, k) or (T,)
            The outputs (e.g. body velocity, cost rate); a 1-D ``y`` makes a
            scalar-output model whose :meth:`predict` returns (...).
        gait : GaitEstimate
            The gait estimate the offsets are taken from.
        rddot : array_like (T, n), optional
            Shape accelerations, per second squared (keyword-only; needed when
            a block uses accelerations).
        output_names : sequence of str, optional
            One name per output column (keyword-only; default ``y0, y1, ...``).
        group : LieGroup or str
            The group of the trial's poses (keyword-only; default SE(2)).
        sample_weight : array_like (T,), optional
            Finite weights >= 0 of the samples (keyword-only; default None,
            every sample weighs 1).

        Returns
        -------
        PhaseLocalModel
            ``self``, fitted.

        Raises
        ------
        InputError
            For arrays of inconsistent shapes or with NaN/inf, a bad
            ``sample_weight``, missing accelerations, or an index of a block
            that does not fit ``n``.
        ModelFitError
            When a phase's design is rank-deficient and ``ridge == 0``, or a
            phase window holds too few samples.
        """
        who = f"{type(self).__name__}.fit"
        phase, r, rdot, y, rddot = _check_arrays(who, phase, r, rdot, y, rddot)
        phase, r, rdot, y, rddot, weight = _weighted_samples(who, sample_weight, phase, r, rdot, y, rddot)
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
        info, beta, covs = self._local_regressions(blocks, phase, r, rdot, rddot, Y, gait, weight)
        self.blocks_, self.shape_dim, self.gait_, self.info_ = blocks, n, gait, info
        self.group_ = get_group(group)
        self.scalar_output_ = scalar
        self.feature_names_ = [lab for b in blocks for lab in b.labels(names)]
        self.output_names_ = list(output_names) if output_names is not None else [f"y{k}" for k in range(Y.shape[1])]
        if len(self.output_names_) != Y.shape[1]:
            raise InputError(f"{who}: {len(self.output_names_)} output names for {Y.shape[1]} outputs")
        self.beta_, self.series_ = beta, smooth_over_phase(info.phases, beta, self.order)
        self.coef_cov_ = np.stack([c[0] for c in covs])  # (M, P, P)
        self.resid_cov_ = np.stack([c[1] for c in covs])  # (M, k, k)
        return self

    def _local_regressions(self, blocks, phase, r, rdot, rddot, Y, gait, weight):
        """Solve the local least-squares problem at every phase of the grid: ``(info, beta (M, k, P), covs)``.

        ``covs`` holds each phase's ``(U (P, P), S (k, k))``
        (:func:`~geogait.models._local.solve_local`); raises
        :class:`~geogait.models._local.ModelFitError` naming every
        rank-deficient phase.
        """
        n = r.shape[1]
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
        return info, np.swapaxes(np.stack(betas), 1, 2), covs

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
        """Coefficients of each block at phases (...): ``{repr(block): (..., k, n_columns)}``.

        Parameters
        ----------
        phase : array_like (...)
            Phases, radians.

        Returns
        -------
        dict of str to ndarray (..., k, n_columns)
            The Fourier-interpolated coefficients, keyed by the block's repr.

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        """
        coef = self._coef(phase)
        out, start = {}, 0
        for b in self.blocks_:
            stop = start + b.n_columns(self.shape_dim)
            out[repr(b)] = coef[..., start:stop]
            start = stop
        return out

    def offsets(self, phase, r, rdot, rddot=None) -> LocalOffsets:
        """Offsets of samples from the phase-matched gait point, for the design.

        Parameters
        ----------
        phase : array_like (...)
            Phase of each sample, radians.
        r : array_like (..., n)
            Shapes.
        rdot : array_like (..., n)
            Shape velocities, per second.
        rddot : array_like (..., n), optional
            Shape accelerations, per second squared; None leaves
            ``deltaddot`` None.

        Returns
        -------
        LocalOffsets
            ``delta = r - theta(phi)``, ``deltadot = rdot - thetadot(phi)``,
            ``thetadot`` and ``deltaddot``.

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        """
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
        needs them) and phases (...).

        Parameters
        ----------
        phase : array_like (...)
            Phase of each sample, radians.
        r : array_like (..., n)
            Shapes (radians for joint angles).
        rdot : array_like (..., n)
            Shape velocities, per second.
        rddot : array_like (..., n), optional
            Shape accelerations, per second squared (needed when a block uses them).

        Returns
        -------
        ndarray (..., k) or (...)
            The predicted outputs, in the outputs' units.

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        InputError
            When the model needs ``rddot`` and it is not given.
        """
        self._require_fitted()
        if rddot is None and any(b.needs_acceleration for b in self.blocks_):
            raise InputError(f"{type(self).__name__}.predict: this model needs shape accelerations rddot")
        X = self._design(self.blocks_, self.offsets(phase, r, rdot, rddot))
        y = np.einsum("...p,...kp->...k", X, self._coef(phase))
        return y[..., 0] if self.scalar_output_ else y

    def template(self, phase) -> np.ndarray:
        """The prediction on the gait itself (every offset zero): the constant block, (..., k).

        Parameters
        ----------
        phase : array_like (...)
            Phases, radians.

        Returns
        -------
        ndarray (..., k) or (...)
            The on-gait outputs ((...) for a scalar-output model).

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        """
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


#: The keyword-only options of :class:`PhaseLocalModel` (what a subclass's ``**options`` may hold).
_MODEL_OPTIONS = tuple(p.name for p in inspect.signature(PhaseLocalModel.__init__).parameters.values()
                       if p.kind is p.KEYWORD_ONLY)
#: The keyword-only arguments of :meth:`PhaseLocalModel.fit_arrays` (what a subclass's ``**kwargs`` may hold).
_FIT_OPTIONS = tuple(p.name for p in inspect.signature(PhaseLocalModel.fit_arrays).parameters.values()
                     if p.kind is p.KEYWORD_ONLY)
