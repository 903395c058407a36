"""Phase-local regression models (thesis §2.4, Chapter IV) and how to score them.

Every data-driven model is a :class:`PhaseLocalModel`: a list of regressor
blocks (:mod:`geogait.models.blocks`) regressed at each phase and smoothed
over phase. :class:`StokesConnectionModel` (eq. 2.13) and
:class:`StokesMetricModel` (eq. 2.14) are two such block lists. The models
see only trajectories, phases and gait estimates;
:mod:`geogait.models.reference` holds the ground-truth reference models of
§2.5.1, which read a simulator and exist for comparison only.

:class:`GaitModelEstimator` fits all of it to a Trajectory (phase, gait,
connection, metric, extra models) and scores it on another
(:class:`Score`, :mod:`geogait.models.scoring`); :func:`geogait.models.fitting.fit_models`
is its functional form.
"""

from geogait.models import blocks
from geogait.models._local import LocalFitInfo, ModelFitError
from geogait.models.blocks import RegressorBlock
from geogait.models.local import (MODEL_KINDS, OUTPUT_CHANNELS, PhaseLocalModel, model_from_state, register_model,
                    register_output)
from geogait.models.quality import PhaseAverageModel, gamma_abs, gamma_delta, gamma_rms
from geogait.models.stokes import (ConnectionCoefficients, MetricCoefficients, StokesConnectionModel, StokesMetricModel,
                     stokes_connection_blocks, stokes_metric_blocks)
from geogait.models.perturbed import PerturbedStokesModel, perturbed_stokes_blocks
from geogait.models.suds import (SUDS_OUTPUTS, SUDSCoefficients, SUDSModel, SudsTorques, fit_template, gamma_by_output,
                   gamma_split, general_first_order_blocks, general_second_order_blocks, linear_blocks, n_unknowns,
                   suds_blocks, suds_torques, suds_unknowns, true_affine_map)
from geogait.models.selection import ModelChoice, choose_model, cycles_from_phase, default_candidates, register_candidate
from geogait.models.scoring import ChannelScore, Prediction, Score
from geogait.models.fit_options import FitOptions
from geogait.models.fitted import FittedModels
from geogait.models.estimator import GaitModelEstimator

__all__ = [
    "PhaseLocalModel", "RegressorBlock", "blocks", "StokesConnectionModel", "StokesMetricModel",
    "ConnectionCoefficients", "MetricCoefficients", "stokes_connection_blocks", "stokes_metric_blocks",
    "ModelFitError", "LocalFitInfo", "PhaseAverageModel", "gamma_abs", "gamma_rms", "gamma_delta",
    "MODEL_KINDS", "OUTPUT_CHANNELS", "model_from_state", "register_model", "register_output",
    "ModelChoice", "choose_model", "cycles_from_phase", "default_candidates", "register_candidate",
    "SUDSModel", "SUDSCoefficients", "SUDS_OUTPUTS", "suds_blocks", "linear_blocks", "general_first_order_blocks",
    "general_second_order_blocks", "n_unknowns", "suds_unknowns", "fit_template", "gamma_split", "gamma_by_output",
    "true_affine_map", "SudsTorques", "suds_torques", "PerturbedStokesModel", "perturbed_stokes_blocks",
    "GaitModelEstimator", "FitOptions", "FittedModels", "Score", "ChannelScore", "Prediction",
]
