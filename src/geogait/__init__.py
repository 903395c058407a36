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

__version__ = "0.1.0"

#: Where each name re-exported here lives. The package root imports nothing until a name is used,
#: so ``geogait``'s command line starts (and answers Ctrl-C) before NumPy and SciPy are loaded.
_EXPORTS = {
    "CoverageObjective": "coverage",
    "GeogaitError": "errors",
    "NotFittedError": "errors",
    "FourierSeries": "fourier",
    "fourier_basis": "fourier",
    "GaitEstimate": "gait",
    "extract_gait": "gait",
    "phase_offset": "gait",
    "SE2": "groups",
    "SE3": "groups",
    "LieGroup": "groups",
    "Translations": "groups",
    "get_group": "groups",
    "HardwareTrialSource": "hardware",
    "load_models": "modelfile",
    "save_models": "modelfile",
    "ModelFitError": "models",
    "PhaseAverageModel": "models",
    "PhaseLocalModel": "models",
    "StokesConnectionModel": "models",
    "StokesMetricModel": "models",
    "gamma_abs": "models",
    "gamma_rms": "models",
    "CustomObjective": "objectives",
    "Efficiency": "objectives",
    "LibraryObjective": "objectives",
    "Objective": "objectives",
    "PenalizedDisplacement": "objectives",
    "StraightEfficiency": "objectives",
    "SumOverGaits": "objectives",
    "forward_objective": "objectives",
    "snake_objective": "objectives",
    "GaitOptimizer": "optimize",
    "IterationRecord": "optimize",
    "OptimizationResult": "optimize",
    "BasePointBumps": "parametrize",
    "EllipseBumps": "parametrize",
    "GaitParametrization": "parametrize",
    "Phaser": "phase",
    "PhaserError": "phase",
    "FittedModels": "pipeline",
    "fit_models": "pipeline",
    "score_models": "pipeline",
    "RecordedTrialSource": "runners",
    "SimulatedTrialSource": "runners",
    "TrialSource": "runners",
    "Trajectory": "trajectory",
    "TrajectoryError": "trajectory",
    "differentiate": "trajectory",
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
