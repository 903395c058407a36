"""geogait: data-driven geometric mechanics of locomotion.

From a few dozen noisy cycles of a rhythmic gait, geogait estimates phase,
fits a phase-local model of the mechanical connection and cost metric around
the gait, and uses it to predict and improve nearby gaits and gait libraries
(thesis Chapters II–IV). Conventions: see DESIGN.md §2 (``xi = A(r) @ rdot``;
poses on a Lie group, ``(x, y, theta)`` on SE(2); time axes first).

The main job is re-exported here: a trial source (:class:`SimulatedTrialSource`,
:class:`RecordedTrialSource`, :class:`HardwareTrialSource`), a gait
parametrization (:class:`EllipseBumps`, :class:`BasePointBumps`), an objective
(:class:`StraightEfficiency`, ..., :class:`CoverageObjective` for libraries)
and the :class:`GaitOptimizer` that climbs it. Simulators live in
:mod:`geogait.systems`, which the estimation side never imports.
"""

from .coverage import CoverageObjective
from .errors import GeogaitError, NotFittedError
from .fourier import FourierSeries, fourier_basis
from .gait import GaitEstimate, extract_gait, phase_offset
from .groups import SE2, SE3, LieGroup, Translations, get_group
from .hardware import HardwareTrialSource
from .modelfile import load_models, save_models
from .models import (ModelFitError, PhaseAverageModel, PhaseLocalModel, StokesConnectionModel, StokesMetricModel,
                     gamma_abs, gamma_rms)
from .objectives import (CustomObjective, Efficiency, LibraryObjective, Objective, PenalizedDisplacement,
                         StraightEfficiency, SumOverGaits, forward_objective, snake_objective)
from .optimize import GaitOptimizer, IterationRecord, OptimizationResult
from .parametrize import BasePointBumps, EllipseBumps, GaitParametrization
from .phase import Phaser, PhaserError
from .pipeline import FittedModels, fit_models, score_models
from .runners import RecordedTrialSource, SimulatedTrialSource, TrialSource
from .trajectory import Trajectory, TrajectoryError, differentiate

__version__ = "0.1.0"

__all__ = [
    "GeogaitError", "NotFittedError",
    "SE2", "SE3", "Translations", "LieGroup", "get_group",
    "FourierSeries", "fourier_basis", "Trajectory", "TrajectoryError", "differentiate",
    "Phaser", "PhaserError", "GaitEstimate", "extract_gait", "phase_offset",
    "PhaseLocalModel", "StokesConnectionModel", "StokesMetricModel", "ModelFitError", "PhaseAverageModel",
    "gamma_abs", "gamma_rms", "FittedModels", "fit_models", "score_models", "save_models", "load_models",
    "GaitParametrization", "EllipseBumps", "BasePointBumps",
    "Objective", "LibraryObjective", "Efficiency", "StraightEfficiency", "PenalizedDisplacement",
    "CustomObjective", "SumOverGaits", "CoverageObjective", "snake_objective", "forward_objective",
    "GaitOptimizer", "OptimizationResult", "IterationRecord",
    "TrialSource", "SimulatedTrialSource", "RecordedTrialSource", "HardwareTrialSource",
    "__version__",
]
