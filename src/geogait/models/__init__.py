"""Phase-local regression models (thesis §2.4, Chapter IV) and how to score them.

Every data-driven model is a :class:`PhaseLocalModel`: a list of regressor
blocks (:mod:`geogait.models.blocks`) regressed at each phase and smoothed
over phase. :class:`StokesConnectionModel` (eq. 2.13) and
:class:`StokesMetricModel` (eq. 2.14) are two such block lists. The models
see only trajectories, phases and gait estimates;
:mod:`geogait.models.reference` holds the ground-truth reference models of
§2.5.1, which read a simulator and exist for comparison only.
"""

from . import blocks
from ._local import LocalFitInfo, ModelFitError
from .blocks import RegressorBlock
from .local import (MODEL_KINDS, OUTPUT_CHANNELS, PhaseLocalModel, model_from_state, register_model,
                    register_output)
from .quality import PhaseAverageModel, gamma_abs, gamma_delta, gamma_rms
from .stokes import (ConnectionCoefficients, MetricCoefficients, StokesConnectionModel, StokesMetricModel,
                     stokes_connection_blocks, stokes_metric_blocks)
from .selection import ModelChoice, choose_model, cycles_from_phase, default_candidates, register_candidate

__all__ = [
    "PhaseLocalModel", "RegressorBlock", "blocks", "StokesConnectionModel", "StokesMetricModel",
    "ConnectionCoefficients", "MetricCoefficients", "stokes_connection_blocks", "stokes_metric_blocks",
    "ModelFitError", "LocalFitInfo", "PhaseAverageModel", "gamma_abs", "gamma_rms", "gamma_delta",
    "MODEL_KINDS", "OUTPUT_CHANNELS", "model_from_state", "register_model", "register_output",
    "ModelChoice", "choose_model", "cycles_from_phase", "default_candidates", "register_candidate",
]
