"""The estimator of the data flow's estimation side: a Trajectory in, fitted models out (issue 26, item 2).

:class:`GaitModelEstimator` does, in the manner of a scikit-learn estimator,
what DESIGN.md §1 draws between the trial source and the objective::

    Trajectory -> Phaser phase -> gait estimate (theta, C) -> connection + metric (+ extra) models

``fit(trajectory)`` estimates the phase with the phase-choice policy of
:mod:`geogait.phase.choice`, the gait (thesis §2.3), the Stokes connection
(eq. 2.13) and metric (eq. 2.14) models and any extra models (SUDS, eq. 4.20;
perturbed Stokes, §4.2); ``predict(trajectory)`` and ``score(trajectory)``
(Gamma, eq. 4.32 and §4.2.4, :mod:`geogait.models.scoring`) judge them on
another trial. :func:`geogait.models.fitting.fit_models` is a thin wrapper.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from geogait.errors import InputError, InputTypeError, NotFittedError, refuse_unknown
from geogait.data.trajectory import Trajectory
from geogait.models.fit_options import GAIT_OPTION_NAMES, FitOptions
from geogait.models.fitted import FittedModels
from geogait.models.local import PhaseLocalModel
from geogait.models.quality import PhaseAverageModel
from geogait.models.scoring import Prediction, Score, predict_fitted, score_fitted, with_channels
from geogait.models.stokes import StokesConnectionModel, StokesMetricModel
from geogait.phase.choice import phase_and_gait
from geogait.phase.phaser import Phaser
from geogait.threads import one_blas_thread

__all__ = ["GaitModelEstimator", "MIN_FIT_SAMPLES"]

#: Fewest samples a fit needs after gaps and held-out folds are left out (the phase estimator's
#: fewest per trial, geogait.phase.phaser.MIN_SAMPLES).
MIN_FIT_SAMPLES = 16


@dataclass(frozen=True)
class _Pooled:
    """The bouts' channels, pooled in order, and the samples the fits use."""

    bouts: list
    r: np.ndarray
    rdot: np.ndarray
    xi: np.ndarray
    cost: np.ndarray | None
    use: np.ndarray

    def cat(self, name):
        return np.concatenate([getattr(b, name) for b in self.bouts])


def _check_model(name, model, want=None):
    if model is None:
        return
    if not isinstance(model, PhaseLocalModel):
        raise InputTypeError(f"fit_models: {name} must be an unfitted PhaseLocalModel, got {type(model).__name__}")
    if want is not None and tuple(model.outputs) != (want,):
        raise InputError(f"fit_models: the {name} model must have outputs={want!r}, got {list(model.outputs)}; "
                         "pass models with other outputs in models={...}")


def _bouts(trajectory, check):
    """The bouts of ``trajectory``, checked once (:func:`geogait.data.sanity.ensure_checked`) if asked."""
    from geogait.data.recording import Recording, as_bouts

    if not isinstance(trajectory, (Trajectory, Recording, list, tuple)):
        raise InputTypeError(f"fit_models: expected a Trajectory, got {type(trajectory).__name__}")
    bouts = as_bouts(trajectory)
    if check:
        from geogait.data.sanity import ensure_checked

        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # absurd cells are refused by name
            ensure_checked(bouts)
    return bouts


def _exact(name, value, shape, what):
    """An exact channel as a float array of the trajectory's ``shape`` (one row per sample), else InputError."""
    try:
        value = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputTypeError(f"fit_models: {name} must be an array of numbers ({what}), got "
                             f"{type(value).__name__} ({exc})") from None
    if value.shape != shape:
        raise InputError(f"fit_models: {name} must have the shape {shape} of the trajectory's own {name} (one row "
                         f"per sample, one column per {'joint' if name == 'rdot' else 'component'}: {what}), got "
                         f"shape {value.shape}")
    return value


def _pool(bouts, rdot, body_velocity, keep, single_only):
    """Pooled channels (exact ones where given) and the fitted samples: measured and kept."""
    if len(bouts) > 1 and (single_only or rdot is not None or body_velocity is not None):
        raise InputError("fit_models: models=, rdot= and body_velocity= need a single trajectory, got "
                         f"{len(bouts)} bouts")
    cat = lambda name: np.concatenate([getattr(b, name) for b in bouts])  # noqa: E731
    r = cat("r")
    rdot = cat("rdot") if rdot is None else _exact("rdot", rdot, (r.shape[0], r.shape[1]), "shape velocities, rad/s")
    xi = cat("body_velocity") if body_velocity is None else _exact(
        "body_velocity", body_velocity, (r.shape[0], len(bouts[0].group.velocity_names)),
        f"body velocity {', '.join(bouts[0].group.velocity_names)}")
    cost = None if bouts[0].cost_rate is None else cat("cost_rate")
    use = cat("measured_mask")
    if keep is not None:
        keep = np.asarray(keep, dtype=bool)
        if keep.shape != use.shape:
            raise InputError(f"fit_models: keep must be a (T,) bool mask over all {use.size} samples, got shape "
                             f"{keep.shape}")
        use = use & keep
    if single_only and not use.all():
        raise InputError("fit_models: models= are fitted on every sample of one trajectory; this one has samples "
                         "filled in across gaps or held out (keep=)")
    if use.sum() < MIN_FIT_SAMPLES:
        raise InputError(f"fit_models: only {int(use.sum())} of {use.size} samples are measured (not filled in or "
                         f"next to a gap{', and not held out' if keep is not None else ''}); at least "
                         f"{MIN_FIT_SAMPLES} are needed: record with fewer gaps")
    return _Pooled(bouts=bouts, r=r, rdot=rdot, xi=xi, cost=cost, use=use)


class GaitModelEstimator:
    """Fits phase, gait and phase-local models to a Trajectory; predicts and scores other trials.

    Parameters
    ----------
    phaser : Phaser, optional
        A configured, unfitted phase estimator; default: the phase choice of :mod:`geogait.phase.choice`.
        Its ``section_channel`` is a joint index of the trajectory's own joints (a column of ``r``; the
        pipeline hands the Phaser the oscillating joints, :meth:`Phaser.for_channels`), and its
        ``expected_period`` is in seconds (the Phaser is given the trajectory's time axis).
    connection : PhaseLocalModel, optional
        Unfitted model of the body velocity (default :class:`StokesConnectionModel`, eq. 2.13).
    metric : PhaseLocalModel, optional
        Unfitted model of the cost rate (default :class:`StokesMetricModel`, eq. 2.14); fitted only when
        the trajectory has a cost channel.
    models : dict, optional
        Further unfitted models by name (any outputs: a :class:`~geogait.models.SUDSModel`, a
        :class:`~geogait.models.PerturbedStokesModel`, ...), fitted on the same phase and gait.
    options : FitOptions or dict, optional
        Gait-extraction options, the Phaser's fewest cycles, the section joint and the recording check.
    **unknown
        Any other keyword is refused with :class:`~geogait.errors.UnknownOptionError`.

    Raises
    ------
    InputTypeError
        For a model that is not a PhaseLocalModel, or a phaser that is not a Phaser.
    InputError
        For a connection or metric model with other outputs.
    UnknownOptionError
        For an unknown keyword, or an unknown name in a dict of ``options``.

    Examples
    --------
    >>> from geogait.experiments.common import swimmer_trial   # doctest: +SKIP
    >>> est = GaitModelEstimator().fit(train)                  # doctest: +SKIP
    >>> est.score(test).gamma_rms                               # doctest: +SKIP
    """

    def __init__(self, *, phaser: Phaser | None = None, connection: PhaseLocalModel | None = None,
                 metric: PhaseLocalModel | None = None, models: dict | None = None,
                 options: FitOptions | dict | None = None, **unknown):
        refuse_unknown("GaitModelEstimator", unknown, ("phaser", "connection", "metric", "models", "options"))
        if phaser is not None and not isinstance(phaser, Phaser):
            raise InputTypeError(f"GaitModelEstimator: phaser must be a Phaser, got {type(phaser).__name__}")
        _check_model("connection", connection, "body_velocity")
        _check_model("metric", metric, "cost_rate")
        if models is not None and not isinstance(models, dict):
            raise InputTypeError(f"GaitModelEstimator: models must be a dict of name -> model, got "
                                 f"{type(models).__name__}")
        for name, model in (models or {}).items():
            _check_model(name, model)
        if options is None:
            options = FitOptions()
        elif isinstance(options, dict):
            options = FitOptions.from_dict(options)
        elif not isinstance(options, FitOptions):
            raise InputTypeError(f"GaitModelEstimator: options must be FitOptions or a dict, got "
                                 f"{type(options).__name__}")
        self.phaser, self.connection, self.metric = phaser, connection, metric
        self.models, self.options = dict(models or {}), options

    # -- fitting ---------------------------------------------------------------
    def fit(self, trajectory, *, rdot=None, body_velocity=None, keep=None,
            reuse_phase: FittedModels | None = None, **unknown) -> "GaitModelEstimator":
        """Fit phase, gait and every model to ``trajectory``; returns ``self`` (``fitted_`` is set).

        Parameters
        ----------
        trajectory : Trajectory, Recording or list of Trajectory
            One trial, or bouts of one gait (one Phaser on all of them; pooled fits).
        rdot : array_like (T, n), optional
            Exact shape velocities (rad/s) replacing the differentiated ones, for every model; one row per
            sample and one column per joint of the (single) trajectory, the shape of its own ``rdot``.
        body_velocity : array_like (T, d), optional
            Exact body velocity replacing the differentiated one, for every model (extra models too); the
            shape of the (single) trajectory's own ``body_velocity`` (``d`` components of its group).
        keep : array_like of bool (T,), optional
            Samples to fit on (False: held out); gaps' filled-in samples are left out anyway.
        reuse_phase : FittedModels, optional
            The fit of the same data, lending its Phaser and phases.
        **unknown
            Any other keyword is refused with :class:`~geogait.errors.UnknownOptionError` (before any work).

        Returns
        -------
        GaitModelEstimator
            ``self``.

        Raises
        ------
        MeasurementError
            For impossible data (``options.check``).
        InputError
            For bad arguments (``rdot`` or ``body_velocity`` of another shape than the trajectory's own),
            or data too short to fit.
        UnknownOptionError
            For an unknown keyword.
        """
        refuse_unknown("GaitModelEstimator.fit", unknown, ("rdot", "body_velocity", "keep", "reuse_phase"))
        self.fitted_, self.extra_baselines_ = self._fit(trajectory, rdot, body_velocity, keep, reuse_phase,
                                                        exact_extra=True)
        return self

    def _fit(self, trajectory, rdot, body_velocity, keep, reuse_phase, *, exact_extra):
        """``(FittedModels, {extra name: PhaseAverageModel})``; ``exact_extra``: exact channels for extra models.

        Computed with one BLAS thread (:func:`geogait.threads.one_blas_thread`): the same fit on any machine.
        """
        with one_blas_thread():
            return self._fit_unthreaded(trajectory, rdot, body_velocity, keep, reuse_phase, exact_extra=exact_extra)

    def _fit_unthreaded(self, trajectory, rdot, body_velocity, keep, reuse_phase, *, exact_extra):
        opts = self.options
        bouts = _bouts(trajectory, opts.check)
        pooled = _pool(bouts, rdot, body_velocity, keep, bool(self.models))
        reuse = None
        if reuse_phase is not None:
            if reuse_phase.phase.shape != pooled.use.shape:
                raise InputError(f"fit_models: reuse_phase holds {reuse_phase.phase.size} phases for "
                                 f"{pooled.use.size} samples; it must be the fit of the same data")
            reuse = (reuse_phase.phaser, reuse_phase.channels, reuse_phase.phase)
        phaser, channels, phase, gait = phase_and_gait(
            bouts, pooled.r, pooled.rdot, pooled.use, phaser=self.phaser, min_cycles=opts.min_cycles,
            gait_options=opts.gait_kwargs(), reuse=reuse, section_joint=opts.section_joint)
        conn, met, base, cost_base = self._fit_stokes(pooled, phase, gait)
        extra, extra_base = {}, {}
        first = bouts[0]
        if self.models:
            view = with_channels(first, rdot=rdot, body_velocity=body_velocity) if exact_extra else first
            for name, model in self.models.items():
                extra[name] = copy.deepcopy(model).fit(view, phase, gait)
                extra_base[name] = PhaseAverageModel().fit(phase, extra[name].output_data(view)[0])
        mask = np.asarray(first.actuated_mask, dtype=bool)
        fitted = FittedModels(phaser=phaser, channels=channels, phase=phase, gait=gait, connection=conn, metric=met,
                              velocity_baseline=base, cost_baseline=cost_base, group=first.group, extra=extra,
                              actuated=None if mask.all() else mask.copy())
        return fitted, extra_base

    def _fit_stokes(self, pooled, phase, gait):
        """Connection and metric models (copies of the configured ones) and the phase-average baselines."""
        use, group, n = pooled.use, pooled.bouts[0].group, pooled.bouts[0].shape_dim
        rddot_all = None

        def fit_copy(model, y, names):
            nonlocal rddot_all
            model = copy.deepcopy(model)
            rddot = None
            if model._needs_acceleration(n):
                rddot_all = pooled.cat("rddot") if rddot_all is None else rddot_all
                rddot = rddot_all[use]
            return model.fit_arrays(phase[use], pooled.r[use], pooled.rdot[use], y[use], gait, rddot=rddot,
                                    output_names=names, group=group)

        conn = fit_copy(StokesConnectionModel() if self.connection is None else self.connection, pooled.xi,
                        list(group.velocity_names))
        met, cost_base = None, None
        if pooled.cost is not None:
            met = fit_copy(StokesMetricModel() if self.metric is None else self.metric, pooled.cost, ["cost_rate"])
            cost_base = PhaseAverageModel().fit(phase[use], pooled.cost[use])
        base = PhaseAverageModel().fit(phase[use], pooled.xi[use])
        return conn, met, base, cost_base

    # -- using the fit ---------------------------------------------------------
    @property
    def is_fitted(self) -> bool:
        """Whether :meth:`fit` has run."""
        return hasattr(self, "fitted_")

    def _require_fitted(self) -> FittedModels:
        if not self.is_fitted:
            raise NotFittedError.of(self, "call fit(trajectory) first")
        return self.fitted_

    def predict(self, trajectory, *, rdot=None, **unknown) -> Prediction:
        """The models' predictions at ``trajectory``'s samples (phased by the training Phaser).

        Parameters
        ----------
        trajectory : Trajectory, Recording or list of Trajectory
            The trial(s) to predict.
        rdot : array_like (T, n), optional
            Exact shape velocities (rad/s) to predict from.
        **unknown
            Any other keyword is refused with :class:`~geogait.errors.UnknownOptionError`.

        Returns
        -------
        Prediction
            Body velocity, cost rate, extra models' outputs and the baselines.

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        UnknownOptionError
            For an unknown keyword (fitted or not).
        """
        refuse_unknown("GaitModelEstimator.predict", unknown, ("rdot",))
        return predict_fitted(self._require_fitted(), trajectory, rdot=rdot)

    def score(self, trajectory, *, rdot=None, body_velocity=None, **unknown) -> Score:
        """Held-out Gamma (eq. 4.32 and §4.2.4) of every model on ``trajectory``, per named channel.

        Parameters
        ----------
        trajectory : Trajectory, Recording or list of Trajectory
            The trial(s) to score (measured samples only).
        rdot, body_velocity : array_like, optional
            Exact channels of a single trajectory (predict from ``rdot``; score against ``body_velocity``).
        **unknown
            Any other keyword is refused with :class:`~geogait.errors.UnknownOptionError`.

        Returns
        -------
        Score
            Body velocity per component, cost rate, and each extra model's outputs.

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        UnknownOptionError
            For an unknown keyword (fitted or not).
        """
        refuse_unknown("GaitModelEstimator.score", unknown, ("rdot", "body_velocity"))
        return score_fitted(self._require_fitted(), trajectory, rdot=rdot, body_velocity=body_velocity,
                            extra_baselines=self.extra_baselines_)

    # -- description ---------------------------------------------------------
    def summary(self) -> str:
        """A few lines: the configuration and, once fitted, the fit's summary.

        Returns
        -------
        str
        """
        conn = "StokesConnectionModel" if self.connection is None else type(self.connection).__name__
        met = "StokesMetricModel" if self.metric is None else type(self.metric).__name__
        lines = [f"GaitModelEstimator(connection={conn}, metric={met}"
                 + (f", models={sorted(self.models)}" if self.models else "")
                 + ("" if self.options == FitOptions() else f", options={self.options.summary()}") + ")"]
        lines.append("  " + self.fitted_.summary().replace("\n", "\n  ") if self.is_fitted else "  not fitted")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"<{self.summary()}>"


def estimator_from_fit_options(*, phaser, connection, metric, models, gait_options, min_cycles, check, options=None):
    """The estimator :func:`~geogait.models.fitting.fit_models` builds from its keyword arguments.

    Parameters
    ----------
    phaser, connection, metric, models
        As :class:`GaitModelEstimator`.
    gait_options : dict or None
        :func:`~geogait.phase.gait.extract_gait` keywords (names in
        :data:`geogait.models.fit_options.GAIT_OPTION_NAMES`).
    min_cycles : float or None
        The Phaser's fewest cycles.
    check : bool
        Run the recording check.
    options : FitOptions, optional
        All of the above at once (then ``gait_options`` and ``min_cycles`` must be None, ``check`` True).

    Returns
    -------
    GaitModelEstimator

    Raises
    ------
    UnknownOptionError
        For a name in ``gait_options`` that :func:`~geogait.phase.gait.extract_gait` does not take.
    InputError
        For ``options`` together with ``gait_options``, ``min_cycles`` or ``check=False``.
    """
    from geogait.errors import refuse_unknown

    if options is not None:
        if gait_options is not None or min_cycles is not None or check is not True:
            raise InputError("fit_models: give options=FitOptions(...) or gait_options=/min_cycles=/check=, "
                             "not both")
        return GaitModelEstimator(phaser=phaser, connection=connection, metric=metric, models=models,
                                  options=options)
    gait_options = dict(gait_options or {})
    refuse_unknown("fit_models: gait_options", gait_options, GAIT_OPTION_NAMES)
    options = FitOptions(min_cycles=None if min_cycles is None else float(min_cycles), check=bool(check),
                         **gait_options)
    return GaitModelEstimator(phaser=phaser, connection=connection, metric=metric, models=models, options=options)
