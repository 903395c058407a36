"""From one recorded trial to a fitted phase-local model, and how well it predicts.

This is the estimation side of the data flow in DESIGN.md §1, in one call:

    Trajectory -> Phaser phase -> gait estimate (theta, C) -> connection + metric models

:func:`fit_models` does it for a training trial; :func:`score_models`
phases a held-out trial with the *training* Phaser (so phases are
comparable) and reports Gamma (eq. 4.32 and the RMS form of §4.2.4) of the
body-velocity and cost-rate predictions against the phase-average baseline
fitted on the training trial. Both are thin wrappers: the work is done by
:class:`geogait.models.estimator.GaitModelEstimator` (the fit),
:mod:`geogait.phase.choice` (which Phaser), :mod:`geogait.models.scoring`
(held-out scores) and :class:`geogait.models.fitted.FittedModels` (the result).
"""

from __future__ import annotations

from geogait.data.spectra import oscillating_channels, spectral_cycles
from geogait.errors import refuse_unknown
from geogait.models.estimator import MIN_FIT_SAMPLES, GaitModelEstimator, estimator_from_fit_options
from geogait.models.fit_options import FitOptions
from geogait.models.fitted import FittedModels
from geogait.models.local import PhaseLocalModel
from geogait.models.modelfile import load_models, save_models  # model files: npz + JSON, no pickle
from geogait.models.scoring import Score, score_fitted
from geogait.phase.choice import OSCILLATING_RETRY, PHASE_ADVANCE_RATIO, join_phases
from geogait.phase.choice import at_fundamental as _at_fundamental  # noqa: F401  (old private names)
from geogait.phase.choice import fit_stride as _fit_stride  # noqa: F401
from geogait.phase.choice import phaser_candidates as _phaser_candidates  # noqa: F401
from geogait.phase.phaser import Phaser

__all__ = ["FittedModels", "fit_models", "score_models", "oscillating_channels", "spectral_cycles", "join_phases",
           "save_models", "load_models", "FitOptions", "GaitModelEstimator", "Score", "OSCILLATING_RETRY",
           "PHASE_ADVANCE_RATIO", "MIN_FIT_SAMPLES"]

#: The keywords of :func:`fit_models`.
_FIT_MODELS_OPTIONS = ("phaser", "connection", "metric", "models", "gait_options", "rdot", "body_velocity",
                       "min_cycles", "keep", "reuse_phase", "check", "options")


def fit_models(trajectory, *, phaser: Phaser | None = None,
               connection: PhaseLocalModel | None = None,
               metric: PhaseLocalModel | None = None, models: dict | None = None,
               gait_options: dict | None = None, rdot=None, body_velocity=None,
               min_cycles: float | None = None, keep=None, reuse_phase: FittedModels | None = None,
               check: bool = True, options: FitOptions | None = None, **unknown) -> FittedModels:
    """Phase, gait and phase-local models from one trial of noisy cycles (or several bouts of one gait).

    ``phaser``, ``connection`` and ``metric`` are unfitted configured objects
    (defaults: ``Phaser()``, ``StokesConnectionModel()``,
    ``StokesMetricModel()``; any :class:`~geogait.models.PhaseLocalModel`
    whose outputs are the body velocity, resp. the cost rate, will do;
    copies are fitted, the caller's objects are left untouched). ``models``
    maps names to further unfitted models (any output channels, e.g.
    ``PhaseLocalModel(blocks, outputs="passive_rdot")``), fitted on the same
    phase and gait into :attr:`FittedModels.extra` (from the trajectory's own
    channels; ``rdot`` and ``body_velocity`` below apply to the connection
    and metric only). The phaser sees only the
    :func:`oscillating_channels` (a given Phaser's ``section_channel`` is a
    joint index and its ``expected_period`` is in seconds), and by default puts its Poincaré section on the one with
    the largest standard deviation, dropping weak channels that Phaser
    rejects (:func:`geogait.phase.choice.phaser_candidates`). The metric
    model is fitted only when the trajectory has a cost-rate channel. ``gait_options`` go to
    :func:`geogait.phase.gait.extract_gait`. ``rdot`` and ``body_velocity``
    replace the trajectory's numerically differentiated velocities when a
    source knows them exactly (a simulator's own ``A(r) rdot``, as in the
    thesis's model-accuracy study).

    ``trajectory`` may also be a :class:`~geogait.data.recording.Recording` or a
    list of trajectories of one gait (bouts split by gaps, or several
    files): one Phaser is fitted on all of them, their phases are joined
    (:func:`join_phases`; :attr:`FittedModels.phase` covers every sample of
    every bout, in order), and the gait and models are fitted on their
    pooled samples, with no velocity across a join. Samples flagged
    :attr:`~geogait.data.trajectory.Trajectory.interpolated` are left out of the
    gait and model fits, as are those where the (T_total,) bool ``keep`` is
    False (cross-validation folds). ``min_cycles`` overrides Phaser's floor
    (:data:`geogait.phase.phaser.PHASER_MIN_CYCLES`). ``models``, ``rdot`` and
    ``body_velocity`` need a single trajectory. ``reuse_phase``, the fit of
    the same data, lends its Phaser and phases instead of fitting them again
    (the folds of :func:`geogait.models.validation.validate`).

    ``check`` (default True) runs the one recording check of the package,
    :func:`geogait.data.sanity.check_recording` through
    :func:`geogait.data.sanity.ensure_checked`, on every bout it has not passed
    before (the commands ``fit`` and ``propose`` check what they read, so
    their trials are not checked twice): impossible data (a pose or joint
    jump beyond physical limits, a one-sample heading glitch, a commanded
    set-point beyond them, a constant cost) raises
    :class:`~geogait.data.sanity.MeasurementError`; suspicious units or frames
    (time in ms, a mirrored frame, a cost in other units, ...) warn a
    :class:`~geogait.data.sanity.MeasurementWarning`. The direction-of-travel rule
    for a forward-moving body is not applied here (optimisers and gait
    libraries fit gaits that move sideways on purpose); the commands apply it.
    ``check=False`` skips all of it (data the caller has judged).

    ``options``, a :class:`~geogait.models.fit_options.FitOptions`, gives the
    gait options, ``min_cycles``, the section joint and ``check`` at once (then
    leave ``gait_options`` and ``min_cycles`` out). This is
    ``GaitModelEstimator(...).fit(trajectory).fitted_``, except that the
    extra ``models`` are fitted on the trajectory's own channels, not on
    ``rdot``/``body_velocity`` (the estimator uses the exact channels for
    every model).

    Parameters
    ----------
    trajectory : Trajectory, Recording or list of Trajectory
        The training data.
    phaser, connection, metric, models, gait_options, rdot, body_velocity, min_cycles, keep, reuse_phase, check, options
        As described above (``rdot`` and ``body_velocity`` of the shape of the trajectory's own).
    **unknown
        Any other keyword is refused with :class:`~geogait.errors.UnknownOptionError` (before any work).

    Returns
    -------
    FittedModels

    Raises
    ------
    MeasurementError
        For impossible data (``check=True``).
    InputError
        For bad arguments (``rdot`` or ``body_velocity`` of another shape than the trajectory's own), or
        data too short to fit.
    UnknownOptionError
        For an unknown keyword, or an unknown name in ``gait_options``.

    Examples
    --------
    >>> fitted = fit_models(trajectory)               # doctest: +SKIP
    >>> score_models(fitted, held_out).gamma_rms      # doctest: +SKIP
    """
    refuse_unknown("fit_models", unknown, _FIT_MODELS_OPTIONS)
    estimator = estimator_from_fit_options(phaser=phaser, connection=connection, metric=metric, models=models,
                                           gait_options=gait_options, min_cycles=min_cycles, check=check,
                                           options=options)
    fitted, _ = estimator._fit(trajectory, rdot, body_velocity, keep, reuse_phase, exact_extra=False)
    return fitted


def score_models(fitted: FittedModels, trajectory, *, rdot=None, body_velocity=None) -> Score:
    """Gamma of the fitted models on a (held-out) trial, per body-velocity component and for the cost.

    Truth is the trial's own measured body velocity and cost rate, on its
    measured samples (not those filled in across gaps). ``trajectory`` may
    also be several bouts (a :class:`~geogait.data.recording.Recording` or a
    list): each is phased on its own and the scores pool their samples;
    ``phase`` then lists the bouts' phases one after another.

    Parameters
    ----------
    fitted : FittedModels
        The fit of the training trial.
    trajectory : Trajectory, Recording or list of Trajectory
        The held-out trial(s).
    rdot, body_velocity : array_like, optional
        Exact channels of a single trajectory (:func:`geogait.models.scoring.score_fitted`).

    Returns
    -------
    Score
        ``gamma_abs``, ``gamma_rms`` (d,), ``cost_gamma_abs``, ``cost_gamma_rms`` (None without a cost),
        ``phase`` (T,); ``score["gamma_abs"]`` etc. still work as with the dict returned before.
    """
    return score_fitted(fitted, trajectory, rdot=rdot, body_velocity=body_velocity)
