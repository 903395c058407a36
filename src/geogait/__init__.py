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

import importlib

from geogait import _moved

_moved.install()  # old module paths (before the subpackages) keep working, with a DeprecationWarning

__version__ = "0.1.0"

#: Where each name re-exported here lives. The package root imports nothing until a name is used,
#: so ``geogait``'s command line starts (and answers Ctrl-C) before NumPy and SciPy are loaded.
_EXPORTS = {
    "CoverageObjective": "coverage",
    "GeogaitError": "errors",
    "NotFittedError": "errors",
    "FourierSeries": "phase.fourier",
    "fourier_basis": "phase.fourier",
    "GaitEstimate": "phase.gait",
    "extract_gait": "phase.gait",
    "phase_offset": "phase.gait",
    "SE2": "lie.groups",
    "SE3": "lie.groups",
    "LieGroup": "lie.groups",
    "Translations": "lie.groups",
    "get_group": "lie.groups",
    "HardwareTrialSource": "sources.hardware.source",
    "load_models": "models.modelfile",
    "save_models": "models.modelfile",
    "ModelFitError": "models",
    "PhaseAverageModel": "models",
    "PhaseLocalModel": "models",
    "StokesConnectionModel": "models",
    "StokesMetricModel": "models",
    "gamma_abs": "models",
    "gamma_rms": "models",
    "CustomObjective": "optimize.objectives",
    "Efficiency": "optimize.objectives",
    "LibraryObjective": "optimize.objectives",
    "Objective": "optimize.objectives",
    "PenalizedDisplacement": "optimize.objectives",
    "StraightEfficiency": "optimize.objectives",
    "SumOverGaits": "optimize.objectives",
    "forward_objective": "optimize.objectives",
    "snake_objective": "optimize.objectives",
    "GaitOptimizer": "optimize.optimizer",
    "StepRule": "optimize.steps",
    "Pooling": "optimize.trials",
    "Status": "optimize.result",
    "AskTellError": "optimize.asktell",
    "IterationRecord": "optimize.optimizer",
    "OptimizationResult": "optimize.optimizer",
    "BasePointBumps": "optimize.parametrize",
    "EllipseBumps": "optimize.parametrize",
    "GaitParametrization": "optimize.parametrize",
    "Phaser": "phase.phaser",
    "PhaserError": "phase.phaser",
    "FittedModels": "models.fitted",
    "GaitModelEstimator": "models.estimator",
    "FitOptions": "models.fit_options",
    "Score": "models.scoring",
    "fit_models": "models.fitting",
    "score_models": "models.fitting",
    "RecordedTrialSource": "sources.recorded",
    "SimulatedTrialSource": "sources.simulated",
    "TrialSource": "sources.base",
    "propose": "optimize.propose",
    "Proposal": "optimize.proposal",
    "DriverOptions": "systems.driver",
    "Trajectory": "data.trajectory",
    "trajectory_from_midline": "data.midline",
    "CsvColumns": "data.csvfile",
    "TrajectoryError": "data.trajectory",
    "differentiate": "data.trajectory",
}


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'geogait' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))

__all__ = [
    "GeogaitError", "NotFittedError",
    "SE2", "SE3", "Translations", "LieGroup", "get_group",
    "FourierSeries", "fourier_basis", "Trajectory", "TrajectoryError", "differentiate", "trajectory_from_midline", "CsvColumns",
    "Phaser", "PhaserError", "GaitEstimate", "extract_gait", "phase_offset",
    "PhaseLocalModel", "StokesConnectionModel", "StokesMetricModel", "ModelFitError", "PhaseAverageModel",
    "gamma_abs", "gamma_rms", "FittedModels", "GaitModelEstimator", "FitOptions", "Score", "fit_models", "score_models", "save_models", "load_models",
    "GaitParametrization", "EllipseBumps", "BasePointBumps",
    "Objective", "LibraryObjective", "Efficiency", "StraightEfficiency", "PenalizedDisplacement",
    "CustomObjective", "SumOverGaits", "CoverageObjective", "snake_objective", "forward_objective",
    "GaitOptimizer", "OptimizationResult", "IterationRecord", "StepRule", "Pooling", "Status", "AskTellError",
    "TrialSource", "SimulatedTrialSource", "RecordedTrialSource", "HardwareTrialSource",
    "propose", "Proposal", "DriverOptions",
    "__version__",
]
