"""Data-driven geometric gait optimisation (thesis §2.6): trial -> phase -> model -> gradient -> step.

Each iteration runs the current gait — or each gait of a library, each for its
own trial — on a trial source (anything with ``run(gait, cycles, rng) ->
Trajectory``), fits the phase-local models to each trial
(:func:`geogait.models.fitting.fit_models`), finds the constant offset between the
commanded and the estimated phase (:meth:`geogait.phase.gait.GaitEstimate.aligned_to`),
predicts the objective of the current gaits and of a batch of perturbed ones
through the models (:mod:`geogait.optimize.predict`), takes the gradient by central
finite differences over that batch (all ``2 P`` candidates of a gait in one
vectorised prediction), and steps each gait along its gradient by the step
size of §2.6.2: the ``alpha`` at which the Mahalanobis distance (eq. 2.22,
:func:`geogait.phase.gait.mahalanobis_distance`)

    Z(alpha) = 1/(2 pi) int (theta_alpha - theta_0)^T C^-1 (theta_alpha - theta_0) dphi

between the stepped and the current gait reaches ``threshold`` (9.5),
located by bisection to a relative tolerance of 5 %. ``C(phi)`` is the
offset covariance of that gait's trial, so each step reaches as far as its
trial's own noise explored, and no further.

An objective of one gait (:class:`~geogait.optimize.objectives.Objective`) is
optimised as a library of one; a :class:`~geogait.optimize.objectives.LibraryObjective`
(e.g. coverage, Chapter III) scores K gaits together, and every gait's
gradient is that of the library objective with respect to its own parameters.

Beyond the thesis's rule (``GaitOptimizer(..., **THESIS_RULE)`` restores it
exactly), the defaults add what ``benchmarks/sample_efficiency.py``
measured to need fewer cycles and to survive real plants (issue 12):

* **all the data**: each step's models are refitted on the samples of every
  earlier trial near the current gait, weighted by the Mahalanobis distance
  of its gait (``pool``, ``pool_scale``; :mod:`geogait.optimize.trials`); with that,
  short trials (``cycles=10``) buy more steps for the same robot time;
* **the step rule** (``step_rule``, :mod:`geogait.optimize.steps`): the trust-region
  subproblem on the model, a line search along the gradient inside
  ``Z <= R`` until the models pool several trials, then a few L-BFGS
  iterations on the model (``"auto"``); the thesis's step to the boundary
  is ``"gradient"`` (with the heavy-ball ``momentum``);
* **an adaptive radius** ``R`` on the threshold (``adaptive``,
  :meth:`GaitOptimizer._radius`), judged against the trials' noise
  (``noise_aware``), from ``initial_radius`` and between ``min_radius``
  and ``max_radius``;
* **steps that can be undone** (``reject``): a trial that measures worse
  than the best gait so far by more than its noise is rejected, and the
  next step starts from the best gait (:meth:`GaitOptimizer.step`); the
  result reports the best gait (``x``, with its standard error) and the last
  proposal (``x_last``);
* **commanded and executed gaits** (``command_map``): the map from the
  commanded to the executed gait (servo lag, saturation) is learned from
  every trial (:mod:`geogait.optimize.command_map`), and candidates are evaluated at
  the gait they will produce; on an ideal plant it is the identity and
  changes nothing;
* optionally (``model_choice=True``) the connection model is chosen at each
  step by held-out Gamma between the Stokes and the quadratic block lists
  (:mod:`geogait.models.selection`), recorded in each record's ``model``.

Optionally (``backtrack=True``, gradient rule) the step is also halved, at
most 6 times, until the model predicts an improvement over the current gait.

The run returns an :class:`OptimizationResult` whose ``records`` are
:class:`IterationRecord` objects; a ``callback(intermediate_result)`` in
scipy's manner sees the result so far after each iteration and may raise
``StopIteration`` to stop cleanly (the checkpoint is written before).
"""

from __future__ import annotations

import dataclasses
import inspect
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import OptimizeResult

from geogait.errors import GeogaitError, InputError, InputTypeError
from geogait.data.fileio import read_json, write_json
from geogait.phase.gait import mahalanobis_distance
from geogait.data.measure import measure_cycles
from geogait.models import ModelFitError
from geogait.optimize.objectives import Efficiency, LibraryObjective, Objective, as_library
from geogait.optimize.parametrize import MAX_CHECKPOINT_PARAMETER, GaitParametrization, parametrization_to_dict
from geogait.phase.phaser import PHASER_MIN_CYCLES
from geogait.models.fitting import fit_models
from geogait.optimize.predict import model_phases, predict_cycle, predict_suds_cycle
from geogait.progress import get_reporter
from geogait.optimize.steps import (IMPLAUSIBLE_GAIN_FACTOR, IMPLAUSIBLE_GAIN_HALVINGS, plausible_gain)
from geogait.optimize.steps import (STEP_RULES, exact_distance, natural_step, parameter_metric, quasi_newton_step, shape_jacobian,
                    trust_region_step, whitening)
from geogait.optimize.trials import TrialData, pooled_models

__all__ = ["ModelObjective", "GaitModel", "finite_difference_gradient", "chain_gradient", "mahalanobis_step", "GaitOptimizer",
           "IterationRecord", "OptimizationResult", "CheckpointError", "NonFiniteStepError", "StepSearchError",
           "TrialTimeoutError", "RIDGE_FALLBACK", "DEFAULT_THRESHOLD", "THESIS_RULE", "RunMemory"]

#: Relative ridge of the refit when a trial leaves a phase's design rank-deficient.
RIDGE_FALLBACK = 1e-6
#: The name in ``FittedModels.extra`` of the SUDS model (eq. 4.20) fitted to trials with passive joints.
SUDS_MODEL = "suds"
#: Cycles per trial: with the earlier trials pooled into each step's models, short trials buy more
#: steps for the same robot time (benchmarks/sample_efficiency.py; the thesis uses 30).
DEFAULT_CYCLES = 10
#: Mahalanobis threshold of the step (thesis §2.6.2).
DEFAULT_THRESHOLD = 9.5
#: Relative tolerance of the bisection on Z(alpha) = threshold (thesis §2.6.2).
DEFAULT_RTOL = 0.05
#: Trust-radius rule (:meth:`GaitOptimizer._radius`): shrink factor, growth factor, and the
#: fractions of the predicted gain below which a step failed / above which it succeeded
#: (the classic trust-region constants, Nocedal & Wright, Algorithm 4.1).
RADIUS_SHRINK, RADIUS_GROW, RHO_FAIL, RHO_SUCCEED = 2.0, 2.0, 0.1, 0.75
#: Grow also when a step realised at least RHO_FAIL_GROW of its predicted gain and that gain is clear
#: of the noise (a model that overpredicts every step by the same factor is no reason to stop growing).
GROW_ON_CLEAR_GAIN, RHO_FAIL_GROW = True, 0.25
#: Two rounds command the same gait when Z (eq. 2.22, in the first's noise) is below this; their
#: measurements are then pooled into one estimate of that gait's objective.
SAME_GAIT_Z = 0.5
SAME_GAIT_PHASES = 64
#: A shortfall counts as real only beyond this many standard errors of the two trials' difference.
NOISE_SIGMAS = 2.0
#: Contiguous batches of cycles for the standard error of a trial's objective.
SE_BATCHES = 6
#: Seconds the optimizer waits for a trial source to stop after cancelling it (trial timeout, Ctrl-C).
CANCEL_GRACE = 5.0
#: Halvings tried by ``backtrack=True``.
BACKTRACK_HALVINGS = 6
#: Fractions of a coupled library's combined step (every gait's own step at once) among which the
#: model's best is taken (:attr:`geogait.optimize.objectives.LibraryObjective.coupled`); 0 keeps the library.
LIBRARY_FRACTIONS = (1.0, 0.75, 0.5, 0.25, 0.125, 0.0)
#: Phases at which candidate gaits are sampled for prediction and for Z (rectangle rule; 128 resolves
#: the 30-bump gaits' harmonics).
DEFAULT_N_PHASES = 128
#: Step of the central finite-difference gradient in parameter units (radians for amplitudes and bumps).
DEFAULT_FD_STEP = 1e-4
#: Floor of the adaptive trust radius, as a fraction of the threshold (keeps a run from freezing).
DEFAULT_MIN_RADIUS = 1e-3
#: Ceiling of the adaptive trust radius, as a multiple of the threshold: steps whose gains the
#: trials confirm may grow past the single trial's threshold up to this factor (1: the thesis's cap).
DEFAULT_MAX_RADIUS = 16.0
#: The adaptive radius of the first step, as a multiple of the threshold.
DEFAULT_INITIAL_RADIUS = 4.0
#: Weight of the previous step's unit vector in the heavy-ball direction (0: the thesis's gradient).
DEFAULT_MOMENTUM = 0.5
#: 3: the run's trials are saved beside the checkpoint (``<checkpoint>.trials/``) for pooling.
_CHECKPOINT_VERSION = 3
#: Largest step ``alpha`` along a direction that :func:`mahalanobis_step` searches: a direction along
#: which Z(alpha) stays below the threshold up to here does not move the gait (StepSearchError). The
#: other step rules record ``|dp|``, at most 2 MAX_CHECKPOINT_PARAMETER sqrt(P), far below it; so a
#: record's ``step_size`` beyond it was not written by the optimizer.
MAX_STEP_ALPHA = 1e12
#: Largest |value| of a checkpoint record's objective-like numbers (objectives, predictions, standard
#: errors, gradient norms, costs, net motions, cycles, seconds; issue 25, item 4). On resume they enter
#: squares and products of two (the radius rule's hypot of standard errors, predicted over measured
#: gains, the report's log-scale plots); below 1e100 those stay far from float64's overflow at 1.8e308
#: (1e300 printed "overflow encountered in exp"), while the numbers of any real run, in body lengths,
#: radians, seconds and the objective's units, are smaller by dozens of orders of magnitude.
MAX_RECORD_MAGNITUDE = 1e100
#: Longest ``step_note`` of a checkpoint record (characters): a note is one sentence of a few hundred
#: characters (:meth:`GaitOptimizer._plausible_step`), never a chunk of a file.
MAX_STEP_NOTE_CHARS = 2000
#: Relative tolerance with which a saved trial, fitted again on resume, must reproduce the cycles and
#: the measured objective its iteration recorded. The fits are deterministic (the same data give the
#: same numbers, bit for bit, with one BLAS); 1e-6 allows for a different thread count of the BLAS
#: while a trial file that was edited (converted to degrees, swapped with another) is off by far more.
TRIAL_REPLAY_RTOL = 1e-6
#: The options that make :class:`GaitOptimizer` follow the thesis's rule (§2.6.2) exactly: a
#: fixed threshold, the plain gradient direction, each step from the newest trial alone.
THESIS_RULE = {"adaptive": False, "momentum": 0.0, "pool": 0, "reject": False, "step_rule": "gradient",
               "max_radius": 1.0, "initial_radius": 1.0, "command_map": False, "model_choice": False}
#: Earlier trials pooled into each step's models at most (:mod:`geogait.optimize.trials`; 0: the newest alone).
DEFAULT_POOL = 10
#: Pooling scale, in units of the threshold: trial j's samples weigh exp(-Z_j / (2 pool_scale threshold)).
DEFAULT_POOL_SCALE = 1.0
#: Step rule (:mod:`geogait.optimize.steps`; "auto": "trust_region" until the models pool
#: AUTO_QN_MIN_TRIALS trials, "quasi_newton" from then on).
DEFAULT_STEP_RULE = "auto"
AUTO_QN_MIN_TRIALS = 4


class CheckpointError(GeogaitError, ValueError):
    """A checkpoint belongs to another run, or is not a geogait checkpoint."""


class NonFiniteStepError(GeogaitError, FloatingPointError):
    """A trial's model gave a non-finite prediction, gradient or step; nothing was saved for it."""


class TrialTimeoutError(GeogaitError, TimeoutError):
    """A trial source did not return within the optimizer's ``trial_timeout``."""


class StepSearchError(GeogaitError, RuntimeError):
    """The Mahalanobis step search found no step reaching the threshold along the direction."""


class GaitModel:
    """What one gait's fitted models predict for parametrised candidate gaits.

    ``offset`` is the commanded-minus-estimated phase offset: a gait with
    parameters ``p`` is sampled at commanded phases ``psi_j = 2 pi j / N``,
    which are model phases ``psi_j - offset``, so every cycle starts at the
    commanded gait's phase 0 as it does on the robot and in the oracle.

    ``command`` is ``(command_map, p_base)``: a learned
    :class:`~geogait.optimize.command_map.CommandMap` and the commanded parameters of
    the trial the models were fitted around. Candidates are then evaluated
    at the gait the plant will *execute*, ``theta + L(commanded -
    commanded_base)`` (:meth:`~geogait.optimize.command_map.CommandMap.predict_change`),
    where ``theta`` is the models' own estimate of the executed gait: the
    base gait is predicted exactly where the models are centred. None, or an
    identity map, evaluates the commanded gait.

    A plant with passive joints (thesis §4.1): the parameters are those of
    the actuated joints' gait (:attr:`gait` is the estimate of those joints,
    whose noise bounds the steps), and when the fitted models include a
    :class:`~geogait.models.SUDSModel` (``fitted.extra["suds"]``) the
    passive joints' periodic response, the body motion and the cost are
    predicted through it (:func:`~geogait.optimize.predict.predict_suds_cycle`).
    """

    def __init__(self, fitted, parametrization: GaitParametrization, *, offset: float = 0.0,
                 n_phases: int = DEFAULT_N_PHASES, command=None):
        self.fitted, self.parametrization = fitted, parametrization
        self.gait = getattr(fitted, "command_gait", fitted.gait)
        self.suds = fitted.extra.get(SUDS_MODEL) if getattr(fitted, "extra", None) else None
        self.offset, self.phases = float(offset), model_phases(n_phases)
        self.command = None
        if command is not None and not command[0].is_identity:
            cmap, p_base = command
            psi, phi = self.phases, self.phases - self.offset
            self.command = (cmap, parametrization.shapes(p_base, psi), self.gait(phi),
                            parametrization.phase_derivative(p_base, psi), self.gait.theta.derivative(1)(phi))

    def shapes(self, p):
        """The shapes (..., N, n) and phase derivatives the plant will execute for parameters (..., P)."""
        psi = self.phases
        r, dr = self.parametrization.shapes(p, psi), self.parametrization.phase_derivative(p, psi)
        if self.command is None:
            return r, dr
        cmap, c0, e0, dc0, de0 = self.command
        return cmap.predict_change(c0, e0, r), cmap.predict_change_derivative(dc0, de0, dr)

    def predict(self, p):
        """:class:`~geogait.optimize.predict.GaitPrediction` of parameters (..., P)."""
        r, dr = self.shapes(p)
        if self.suds is not None:
            return predict_suds_cycle(self.suds, self.fitted.metric, self.fitted.gait, r, dr,
                                      period=self.fitted.gait.period, phases=self.phases - self.offset,
                                      group=self.fitted.group)[0]
        return predict_cycle(self.fitted.connection, self.fitted.metric, r, dr,
                             period=self.fitted.gait.period, phases=self.phases - self.offset,
                             group=self.fitted.group)


class ModelObjective(GaitModel):
    """The objective of one parametrised gait as the fitted models predict it (see :class:`GaitModel`)."""

    def __init__(self, fitted, parametrization: GaitParametrization, objective: Objective, *,
                 offset: float = 0.0, n_phases: int = DEFAULT_N_PHASES):
        super().__init__(fitted, parametrization, offset=offset, n_phases=n_phases)
        self.objective = objective

    def __call__(self, p) -> np.ndarray:
        pred = self.predict(p)
        return self.objective(pred.net, pred.cost)


def finite_difference_gradient(f, p, step: float = DEFAULT_FD_STEP) -> np.ndarray:
    """Central-difference gradient of a batched scalar function ``f`` (..., P) -> (...) at ``p`` (P,)."""
    p = np.asarray(p, dtype=float)
    E = step * np.eye(p.size)
    values = f(np.concatenate([p + E, p - E]))
    return (values[: p.size] - values[p.size:]) / (2 * step)


#: Step of the central differences of a library objective in a gait's body-frame motion and cost
#: (:func:`chain_gradient`); h_4 is piecewise smooth in the nets on this scale (motions ~0.1-1).
MOTION_FD_STEP = 1e-6


def chain_gradient(library, predict, nets, costs, k: int, p, step: float = DEFAULT_FD_STEP,
                   motion_step: float = MOTION_FD_STEP) -> np.ndarray:
    """Gradient in gait ``k``'s parameters of ``library(nets, costs)`` by the chain rule through its motion.

    ``dL/dp = J_xi^T dL/dxi + J_s^T dL/ds``, with ``xi = log(g_k(p0)^-1 g_k(p))``
    the body-frame change of gait k's net motion, ``s`` its cost, ``J`` their
    central differences in ``p`` (one batched ``predict`` of 2P candidates) and
    ``dL/dxi``, ``dL/ds`` central differences of the library objective in
    ``g_k exp(xi)`` and ``s`` (2 (dim + 1) libraries). To first order it equals
    :func:`finite_difference_gradient` of ``p -> library(..., predict(p), ...)``,
    at (2 dim + 2) instead of 2P evaluations of the library objective.
    ``predict(candidates (B, P)) -> (nets (B, *pose), costs (B,))``.
    """
    group = library.group
    p = np.asarray(p, dtype=float)
    P = p.size
    E = step * np.eye(P)
    cand_nets, cand_costs = predict(np.concatenate([p + E, p - E]))
    xi = group.log(group.between(nets[k], cand_nets))  # (2P, dim)
    J_xi = (xi[:P] - xi[P:]) / (2 * step)  # (P, dim)
    J_s = (cand_costs[:P] - cand_costs[P:]) / (2 * step)  # (P,)
    dim = group.dim
    twists = motion_step * np.concatenate([np.eye(dim), -np.eye(dim)])  # (2 dim, dim)
    B = 2 * dim + 2
    all_nets = np.broadcast_to(nets, (B,) + nets.shape).copy()
    all_costs = np.broadcast_to(costs, (B,) + costs.shape).copy()
    all_nets[:2 * dim, k] = group.compose(nets[k], group.exp(twists))
    all_costs[2 * dim, k] += motion_step
    all_costs[2 * dim + 1, k] -= motion_step
    values = np.asarray(library(all_nets, all_costs), dtype=float)
    dL_dxi = (values[:dim] - values[dim:2 * dim]) / (2 * motion_step)
    dL_ds = (values[2 * dim] - values[2 * dim + 1]) / (2 * motion_step)
    return J_xi @ dL_dxi + J_s * dL_ds


def mahalanobis_step(parametrization, p0, direction, gait_estimate, *, offset: float = 0.0,
                     threshold: float = DEFAULT_THRESHOLD, rtol: float = DEFAULT_RTOL,
                     n_phases: int = DEFAULT_N_PHASES,
                     max_halvings: int = 60, shapes=None):
    """The step ``alpha`` along ``direction`` with Z(alpha) = threshold (eq. 2.22), by bisection.

    Returns ``(alpha, Z(alpha))``. Z is evaluated at ``n_phases`` model
    phases with ``C(phi)`` from ``gait_estimate.covariance_at``. A zero
    direction gives ``(0.0, 0.0)``. ``shapes(p) -> (N, n)``, when given,
    replaces the parametrization's samples; it samples the commanded phases
    ``psi_j = 2 pi j / N`` (the executed gait of :meth:`GaitModel.shapes`).
    """
    direction = np.asarray(direction, dtype=float)
    if not np.any(direction):
        return 0.0, 0.0
    phi = model_phases(n_phases)
    if shapes is None:  # at commanded phases phi + offset, which are the model phases phi
        Cinv = np.linalg.inv(gait_estimate.covariance_at(phi))  # (N, n, n)
        shapes = lambda q: parametrization.shapes(q, phi + offset)
    else:  # at commanded phases phi, which are the model phases phi - offset
        Cinv = np.linalg.inv(gait_estimate.covariance_at(phi - offset))
    base = shapes(p0)

    def Z(alpha):
        return mahalanobis_distance(shapes(p0 + alpha * direction) - base, Cinv)

    # first guess from the quadratic growth of Z for a parametrization linear in p
    z1 = Z(1.0)
    hi = np.sqrt(threshold / z1) if z1 > 0 else 1.0
    lo = 0.0
    while Z(hi) < threshold:
        lo, hi = hi, 2 * hi
        if hi > MAX_STEP_ALPHA:
            raise StepSearchError("mahalanobis_step: Z(alpha) does not reach the threshold along this direction")
    for _ in range(max_halvings):
        z = Z(hi)
        if abs(z / threshold - 1) <= rtol:
            return hi, z
        mid = 0.5 * (lo + hi)
        if Z(mid) < threshold:
            lo = mid
        else:
            hi = mid
    return hi, Z(hi)


def _finite_rows(library, nets, costs) -> np.ndarray:
    """``library(nets, costs)`` over a batch (B, K, *pose), (B, K); NaN where a candidate's prediction is not finite.

    A SUDS model predicts NaN for candidates whose passive joints would not
    settle (:func:`~geogait.optimize.predict.predict_suds_cycle`); the step rules rank
    them below every finite value.
    """
    nets, costs = np.asarray(nets, dtype=float), np.asarray(costs, dtype=float)
    ok = np.all(np.isfinite(nets.reshape(nets.shape[0], -1)), axis=1) & np.all(np.isfinite(costs.reshape(costs.shape[0], -1)), axis=1)
    if ok.all():
        return library(nets, costs)
    out = np.full(nets.shape[0], np.nan)
    if ok.any():
        out[ok] = library(nets[ok], costs[ok])
    return out


def _library_standard_error(objective: LibraryObjective, nets, lengths, batches: int = SE_BATCHES) -> float:
    """Standard error of a library's measured objective from contiguous batches of each gait's cycles.

    Driver noise is correlated over many cycles, so the scatter of single
    cycles understates the error of their mean; batch means allow for it.
    ``nets[k]`` (c_k, *pose) and ``lengths[k]`` (c_k,) are gait k's cycles.
    Returns 0 when a gait has fewer than 4 cycles.
    """
    b = min(batches, min(len(length) for length in lengths) // 2)
    if b < 2:
        return 0.0
    group = objective.group
    batches_of = [np.array_split(np.arange(len(length)), b) for length in lengths]
    values = np.array([objective(np.stack([group.mean(net[g[j]], axis=0) for net, g in zip(nets, batches_of)]),
                                 np.array([length[g[j]].mean() for length, g in zip(lengths, batches_of)]))
                       for j in range(b)], dtype=float)
    return float(np.std(values, ddof=1) / np.sqrt(b))


def _batch_standard_error(objective, net, length, batches: int = SE_BATCHES) -> float:
    """:func:`_library_standard_error` of one gait's trial."""
    return _library_standard_error(as_library(objective), [np.asarray(net)], [np.asarray(length)], batches)


# --------------------------------------------------------------------------
# records and results
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class IterationRecord:
    """What one iteration measured, predicted and did.

    Library-level numbers are floats; per-gait ones are floats for a single
    gait and lists of K values for a library: ``step_size``,
    ``mahalanobis_limit``, ``gradient_norm``, ``phase_offset``,
    ``regularised``, ``measured_net`` (the mean net motion per cycle of the
    trial, a pose) and ``measured_cost`` (mean metric length per cycle).
    ``cycles`` counts every trial's cycles of this iteration, ``cycles_used``
    all cycles so far. ``accepted`` says whether this trial became the
    incumbent (False: it measured worse than the incumbent beyond its noise,
    and the step was taken again from the incumbent), ``incumbent`` is the
    iteration (0-based) whose gait the proposed step started from, and
    ``best`` is the best gait's iteration so far (:meth:`GaitOptimizer._best`)
    and ``best_objective``, ``best_se`` its pooled measurement;
    ``n_pooled`` the number of trials whose samples entered the models of
    each gait (:mod:`geogait.optimize.trials`), ``model`` the automatic model choice
    (``model_choice=True``: the connection model chosen by held-out Gamma
    and every candidate's score, :class:`~geogait.models.selection.ModelChoice`), ``step_note`` why the
    proposed step was shortened (empty when it was not: a predicted gain beyond
    :func:`~geogait.optimize.steps.plausible_gain`). Indexing by field name
    (``record["radius"]``) is supported (with ``get``, ``keys``, ``items``),
    as for the dicts of earlier versions.
    """

    measured_objective: float
    measured_se: float
    predicted_objective: float
    predicted_next: float
    step_size: float | list
    mahalanobis_limit: float | list
    gradient_norm: float | list
    phase_offset: float | list
    regularised: bool | list
    radius: float
    cycles: float
    measured_net: list
    measured_cost: float | list
    cycles_used: float = float("nan")
    wall_time_s: float = float("nan")
    accepted: bool = True
    incumbent: int = -1
    n_pooled: int | list = 1
    model: dict | list = dataclasses.field(default_factory=dict)
    best: int = -1
    best_objective: float = float("nan")
    best_se: float = float("nan")
    step_note: str = ""

    def __getitem__(self, key):
        if key not in self.__dataclass_fields__:
            raise KeyError(key)
        return getattr(self, key)

    def get(self, key, default=None):
        return getattr(self, key) if key in self.__dataclass_fields__ else default

    def __contains__(self, key):
        return key in self.__dataclass_fields__

    def keys(self):
        return [f.name for f in dataclasses.fields(self)]

    def items(self):
        return [(k, getattr(self, k)) for k in self.keys()]

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d) -> "IterationRecord":
        if not isinstance(d, dict):
            raise CheckpointError(f"an iteration record must be a JSON object, got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        optional = {f.name for f in dataclasses.fields(cls) if f.default is not dataclasses.MISSING}
        missing = sorted(n for n in names - set(d) if n not in optional)
        if missing:
            raise CheckpointError(f"an iteration record lacks {missing}")
        return cls(**{k: _nan_for_none(v) for k, v in d.items() if k in names})


def _nan_for_none(v):
    """Checkpoints write NaN as null (strict JSON); read it back as NaN."""
    if v is None:
        return float("nan")
    if isinstance(v, list):
        return [_nan_for_none(x) for x in v]
    return v


class OptimizationResult(OptimizeResult):
    """The result of :meth:`GaitOptimizer.run`, a :class:`scipy.optimize.OptimizeResult`.

    Attributes
    ----------
    x : ndarray (P,) or (K, P)
        The best gait measured (:meth:`GaitOptimizer._best`: the accepted
        gait with the highest lower confidence bound of its pooled
        measurements; the start's parameters when no trial ran).
    best_iteration, best_objective, best_se
        Its iteration (0-based), pooled measured objective and standard error
        (batch means; the winner of many noisy trials is likely to have
        measured above its true value by about this much).
    x_last : ndarray
        The parameters after the last step (proposed, not yet run).
    incumbents : ndarray (nit + 1, P) or (nit + 1, K, P)
        The gait each step started from: row 0 the start, row i + 1 the
        incumbent after iteration i (the recommended gait after i + 1 trials).
    params : ndarray (nit + 1, P) or (nit + 1, K, P)
        Every iterate, the start first (row i is the gait run in iteration i).
    nit : int
        Iterations (trials, or trial rounds for a library) done.
    success : bool
        True unless the run was stopped before its iterations were done.
    message : str
    fun : float
        The model's prediction of the objective at ``x``.
    records : list of IterationRecord
    measured_objective, predicted_objective, predicted_next, step_size,
    mahalanobis_limit, gradient_norm, cycles_used : ndarray
        Per-iteration arrays of the records' fields (per-gait fields have a
        trailing axis K for a library).
    """


def _make_result(history, *, stopped: bool = False) -> OptimizationResult:
    recs = history["records"]
    params = np.asarray(history["params"], dtype=float)
    arr = lambda key: np.array([r[key] for r in recs], dtype=float)
    done = len(recs)
    msg = f"completed {done} iterations" if not stopped else f"stopped by the callback after {done} iterations"
    base = [int(r.get("incumbent", i)) if r.get("incumbent", -1) >= 0 else i for i, r in enumerate(recs)]
    incumbents = np.concatenate([params[:1], params[base]]) if recs else params[:1]
    measured = arr("measured_objective")
    best, best_value, best_se = None, np.nan, np.nan
    if recs and recs[-1].get("best", -1) >= 0:
        best, best_value, best_se = int(recs[-1]["best"]), float(recs[-1]["best_objective"]), float(recs[-1]["best_se"])
    elif recs and np.any(np.isfinite(measured)):
        best = int(np.nanargmax(measured))
        best_value, best_se = float(measured[best]), float(recs[best]["measured_se"])
    return OptimizationResult(
        x=params[best] if best is not None else params[-1], x_last=params[-1], incumbents=incumbents,
        best_iteration=best, best_objective=best_value, best_se=best_se,
        params=params, nit=done, success=not stopped, message=msg,
        fun=recs[-1]["predicted_next"] if recs else np.nan,
        measured_objective=arr("measured_objective"), predicted_objective=arr("predicted_objective"),
        predicted_next=arr("predicted_next"), step_size=arr("step_size"), mahalanobis_limit=arr("mahalanobis_limit"),
        gradient_norm=arr("gradient_norm"), cycles_used=arr("cycles_used"), records=list(recs))


def _restore_state(saved, template):
    """A bit generator's saved state with arrays restored to the template's dtypes."""
    if isinstance(template, dict):
        if not isinstance(saved, dict) or saved.get("bit_generator", template.get("bit_generator")) != template.get(
                "bit_generator", saved.get("bit_generator")):
            got = saved.get("bit_generator") if isinstance(saved, dict) else saved
            raise CheckpointError(f"GaitOptimizer: the checkpoint's random generator {got!r} "
                                  f"is not the one given ({template.get('bit_generator')!r})")
        return {k: _restore_state(v, template[k]) if k in template else v for k, v in saved.items()}
    if isinstance(template, np.ndarray):
        return np.asarray(saved, dtype=template.dtype)
    return saved


def _callback_style(callback) -> str:
    """How to call a user callback, as scipy decides it.

    ``"keyword"``: it has a parameter named ``intermediate_result`` (scipy's
    rule), called as ``callback(intermediate_result=result)``; ``"legacy"``:
    it takes two positional arguments, called as ``callback(iteration,
    record)`` (the form of earlier versions); otherwise ``"positional"``:
    ``callback(result)``.
    """
    try:
        params = inspect.signature(callback).parameters
    except (TypeError, ValueError):
        return "positional"
    if "intermediate_result" in params:
        return "keyword"
    required = [p for p in params.values()
                if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.default is p.empty]
    return "legacy" if len(required) >= 2 else "positional"


#: How each field of a saved :class:`IterationRecord` is checked on resume (:func:`_check_record_fields`):
#: ``finite`` a finite number, ``number`` a number or null (NaN written by strict JSON), ``bool``, ``int``,
#: ``net`` a pose (a list of finite numbers), ``model`` a JSON object, ``note`` a string;
#: per-gait fields (a list of K values for a library) are marked with ``gait_``.
_RECORD_FIELD_TYPES = {
    "measured_objective": "number", "measured_se": "number", "predicted_objective": "number",
    "predicted_next": "number", "step_size": "gait_finite", "mahalanobis_limit": "gait_finite",
    "gradient_norm": "gait_number", "phase_offset": "gait_finite", "regularised": "gait_bool",
    "radius": "finite", "cycles": "finite", "measured_net": "gait_net", "measured_cost": "gait_number",
    "cycles_used": "number", "wall_time_s": "number", "accepted": "bool", "incumbent": "int",
    "n_pooled": "gait_int", "model": "gait_model", "best": "int", "best_objective": "number",
    "best_se": "number", "step_note": "note",
}

#: The plausible range of each numeric field of a saved record, ``(low, high, low_open, what)``, checked on
#: resume after its type (issue 25, item 4); null (NaN) passes where the type allows it (``_M`` is
#: :data:`MAX_RECORD_MAGNITUDE`). Beyond these, :meth:`GaitOptimizer._restore_memory` checks the
#: fields that the saved trials determine against those trials fitted again (``measured_objective``,
#: ``measured_se``, ``cycles``, ``measured_net``, ``measured_cost``, ``phase_offset``, ``best_objective``,
#: ``best_se``, ``cycles_used``), :meth:`GaitOptimizer._check_record_bounds` the fields that the run's
#: settings bound (``radius`` within ``min_radius`` to ``max_radius``, ``mahalanobis_limit`` within the
#: record's radius times the threshold), and the integer fields are iteration indices (``incumbent``,
#: ``best``: -1 to i) and trial counts (``n_pooled``: 0 to i + 1 trials so far).
_M = MAX_RECORD_MAGNITUDE
_RECORD_FIELD_RANGES = {
    "measured_objective": (-_M, _M, False, "an objective value"),
    "measured_se": (0, _M, False, "a standard error"),
    "predicted_objective": (-_M, _M, False, "an objective value"),
    "predicted_next": (-_M, _M, False, "an objective value"),
    "step_size": (0, MAX_STEP_ALPHA, False, "a step length"),
    "mahalanobis_limit": (0, _M, False, "a Mahalanobis distance"),
    "gradient_norm": (0, _M, False, "a gradient norm"),
    "phase_offset": (-MAX_CHECKPOINT_PARAMETER, MAX_CHECKPOINT_PARAMETER, False,
                     "a phase offset in radians"),
    "radius": (0, _M, True, "a trust radius"),
    "cycles": (0, _M, True, "a number of cycles"),
    "measured_net": (-_M, _M, False, "a net motion per cycle"),
    "measured_cost": (0, _M, False, "a metric length per cycle"),
    "cycles_used": (0, _M, False, "a number of cycles"),
    "wall_time_s": (0, _M, False, "a time in seconds"),
    "best_objective": (-_M, _M, False, "an objective value"),
    "best_se": (0, _M, False, "a standard error"),
}


def _record_error(where: str, i: int, name: str, v, expected: str) -> CheckpointError:
    """The one message for a record field that fails its check (the value shortened)."""
    shown = repr(v)
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    return CheckpointError(f"{where}: history.records[{i}].{name} is {shown}, not {expected}; the checkpoint was "
                           "altered or damaged: restore it, or start again in another --out")


def _check_record_fields(d, i: int, n_gaits: int, is_library: bool, where: str) -> None:
    """Refuse a checkpoint's iteration record ``i`` whose fields lack, have the wrong types or implausible values.

    Parameters
    ----------
    d : dict
        The record as read from the checkpoint's JSON.
    i : int
        Its index in ``history.records`` (0-based).
    n_gaits : int
        Gaits of the run (per-gait fields of a library hold one value each).
    is_library : bool
        Whether per-gait fields are lists (a library) or single values.
    where : str
        The checkpoint, for the message.

    Returns
    -------
    None

    Raises
    ------
    CheckpointError
        Naming the file and ``history.records[i].<field>`` when a required
        field (one without a default in :class:`IterationRecord`) is missing,
        a field is not of its type in :data:`_RECORD_FIELD_TYPES`
        (``phase_offset: null`` is refused: an offset is always a finite
        number), a number is outside its range in
        :data:`_RECORD_FIELD_RANGES` (magnitudes within
        :data:`MAX_RECORD_MAGNITUDE`), an iteration index is not between -1
        and ``i``, ``n_pooled`` exceeds the ``i + 1`` trials so far, or
        ``step_note`` is longer than :data:`MAX_STEP_NOTE_CHARS`.
    """
    import math

    if not isinstance(d, dict):
        raise CheckpointError(f"{where} has a malformed iteration record history.records[{i}] "
                              f"(a {type(d).__name__}, not a JSON object)")
    required = [f.name for f in dataclasses.fields(IterationRecord)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    missing = [name for name in required if name not in d]
    if missing:
        raise CheckpointError(f"{where}: history.records[{i}] lacks {missing}; the checkpoint was altered or "
                              "damaged: restore it, or start again in another --out")

    def is_number(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    def ok(kind, v):
        if kind == "finite":
            return is_number(v) and math.isfinite(v)
        if kind == "number":
            return v is None or (is_number(v) and not math.isinf(v))
        if kind == "bool":
            return isinstance(v, bool)
        if kind == "int":
            return isinstance(v, int) and not isinstance(v, bool) and -1 <= v <= i
        if kind == "net":
            return isinstance(v, list) and len(v) > 0 and all(is_number(x) and math.isfinite(x) for x in v)
        if kind == "model":
            return isinstance(v, dict)
        if kind == "note":
            return isinstance(v, str) and len(v) <= MAX_STEP_NOTE_CHARS
        if kind == "count":
            return _count_ok(v) and v <= i + 1
        return True

    def in_range(name, x):
        low, high, low_open, _ = _RECORD_FIELD_RANGES[name]
        items = x if isinstance(x, list) else [x]  # a pose's components
        return all(y is None or math.isnan(y) or ((y > low if low_open else y >= low) and y <= high) for y in items)

    expected = {"finite": "a finite number", "number": "a number or null", "bool": "true or false",
                "int": f"an iteration index from -1 to {i}", "net": "a pose (a list of finite numbers)",
                "model": "a JSON object", "note": f"a string of at most MAX_STEP_NOTE_CHARS = {MAX_STEP_NOTE_CHARS} "
                                                  "characters",
                "count": f"a count of trials from 0 to {i + 1} (the trials so far)"}
    for name, kind in _RECORD_FIELD_TYPES.items():
        if name not in d:
            continue
        v = d[name]
        per_gait = kind.startswith("gait_")
        base = kind[5:] if per_gait else kind
        if per_gait and base == "int":
            base = "count"
        values = (v if is_library else [v]) if per_gait else [v]
        per = f" ({n_gaits} values, one per gait)" if per_gait and is_library else ""
        if per_gait and is_library and not (isinstance(v, list) and len(v) == n_gaits):
            raise _record_error(where, i, name, v, expected[base] + per)
        if not all(ok(base, x) for x in values):
            raise _record_error(where, i, name, v, expected[base] + per)
        if name in _RECORD_FIELD_RANGES and not all(in_range(name, x) for x in values):
            low, high, low_open, noun = _RECORD_FIELD_RANGES[name]
            bound = {MAX_RECORD_MAGNITUDE: "MAX_RECORD_MAGNITUDE", MAX_STEP_ALPHA: "MAX_STEP_ALPHA",
                     MAX_CHECKPOINT_PARAMETER: "MAX_CHECKPOINT_PARAMETER"}[high]
            span = (f"above {low:g} and at most {bound} = {high:g}" if low_open
                    else f"from {low:g} to {bound} = {high:g}")
            raise _record_error(where, i, name, v, f"{noun} {span}{per}")


def _count_ok(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and x >= 0


@dataclass
class RunMemory:
    """What a run remembers between iterations: every round of trials and the incumbent.

    ``rounds[i]`` holds the K :class:`~geogait.optimize.trials.TrialData` of iteration
    i, ``params[i]`` its (K, P) parameters, ``measured[i]`` and
    ``measured_se[i]`` its measured library objective; ``incumbent`` is the
    index of the round the next step starts from, ``last_step`` (K, P) the
    step proposed last, ``last_record`` its record, ``command_map`` the
    commanded -> executed map learned from every trial so far.
    """

    rounds: list = dataclasses.field(default_factory=list)
    params: list = dataclasses.field(default_factory=list)
    measured: list = dataclasses.field(default_factory=list)
    measured_se: list = dataclasses.field(default_factory=list)
    incumbent: int | None = None
    last_step: np.ndarray | None = None
    last_record: IterationRecord | None = None
    command_map: object = None  # the CommandMap learned from every trial (command_map=True)
    accepted: list = dataclasses.field(default_factory=list)  # rounds that became the incumbent
    precision: dict = dataclasses.field(default_factory=dict)  # (round, gait) -> C^-1 on the phase grid, cached
    shapes: dict = dataclasses.field(default_factory=dict)  # (round, gait) -> commanded shapes on that grid
    same: dict = dataclasses.field(default_factory=dict)  # (round, round) -> same commanded gait?

    def add(self, params, trials, measured: float, measured_se: float) -> int:
        self.rounds.append(list(trials))
        self.params.append(np.array(params, dtype=float))
        self.measured.append(float(measured))
        self.measured_se.append(float(measured_se))
        return len(self.rounds) - 1


# --------------------------------------------------------------------------
# the optimizer
# --------------------------------------------------------------------------

class GaitOptimizer:
    """Iterate trial -> phase -> model -> gradient -> step (thesis §2.6); see the module docstring.

    Parameters
    ----------
    source : object with ``run(gait, cycles, rng) -> Trajectory``
        The robot, simulator or recorded-data adapter; ``gait`` is a callable of phase.
    parametrization : GaitParametrization
        Of each gait (a library's gaits share it).
    objective : Objective or LibraryObjective
        What to maximise (default :class:`~geogait.optimize.objectives.Efficiency`);
        a library objective of K gaits makes the iterates (K, P).

    Keyword-only: ``iterations`` (30), ``cycles`` per trial (10), ``threshold``
    (9.5) and ``rtol`` (0.05) of the step search, ``n_phases`` at which
    candidates are sampled (128), ``fd_step`` of the gradient (1e-4),
    ``backtrack`` when the model predicts the full step to be worse (False),
    ``adaptive`` trust-region radius (True; False is the thesis's fixed threshold),
    ``noise_aware`` judging of steps by the trials' standard errors (True) and
    the radius floor ``min_radius`` (1e-3) (see :meth:`_radius`), ``momentum``
    (0.5; 0 is the thesis's plain gradient direction), ``fit_options`` for
    :func:`~geogait.models.fitting.fit_models`, ``checkpoint`` (a path or None),
    ``progress`` (True: a bar in a terminal, lines otherwise; False; or a
    reporter, :mod:`geogait.progress`), ``callback`` (scipy's
    ``callback(intermediate_result)``; ``callback(iteration, record)`` is
    still accepted), ``trial_timeout`` (seconds a trial may take before the
    run stops with :class:`TrialTimeoutError`; None waits for ever), ``limits``
    (a :class:`~geogait.sources.hardware.source.JointLimits`: every gait is checked against
    them, and always against plausibility, before its trial is run), and the
    options of the module docstring: ``pool`` (10 trials) and ``pool_scale``
    (1 threshold), ``step_rule`` ("auto"), ``max_radius`` (16) and
    ``initial_radius`` (4, at most ``max_radius``), ``reject`` (True),
    ``command_map`` (True), ``model_choice`` (False). :data:`THESIS_RULE`
    holds the values of the thesis's rule.
    """

    def __init__(self, source, parametrization: GaitParametrization, objective=None, *,
                 iterations: int = 30, cycles: float = DEFAULT_CYCLES, threshold: float = DEFAULT_THRESHOLD,
                 rtol: float = DEFAULT_RTOL, n_phases: int = DEFAULT_N_PHASES, fd_step: float = DEFAULT_FD_STEP,
                 backtrack: bool = False, adaptive: bool = True, noise_aware: bool = True,
                 min_radius: float = DEFAULT_MIN_RADIUS, max_radius: float = DEFAULT_MAX_RADIUS,
                 initial_radius: float | None = None,
                 momentum: float = DEFAULT_MOMENTUM,
                 fit_options: dict | None = None, checkpoint=None, progress=True, callback=None,
                 trial_timeout: float | None = None, limits=None, pool: int = DEFAULT_POOL,
                 pool_scale: float = DEFAULT_POOL_SCALE, reject: bool = True,
                 step_rule: str = DEFAULT_STEP_RULE, command_map: bool = True, model_choice: bool = False):
        if not hasattr(source, "run"):
            raise InputTypeError("GaitOptimizer: source must have a run(gait, cycles, rng) -> Trajectory method")
        if not isinstance(parametrization, GaitParametrization):
            raise InputTypeError(f"GaitOptimizer: parametrization must be a GaitParametrization, "
                            f"got {type(parametrization).__name__}")
        if int(iterations) != iterations or iterations < 1:
            raise InputError(f"GaitOptimizer: iterations must be a positive integer, got {iterations!r}")
        for nm, v in (("cycles", cycles), ("threshold", threshold), ("rtol", rtol), ("fd_step", fd_step)):
            if not (np.isfinite(v) and v > 0):
                raise InputError(f"GaitOptimizer: {nm} must be positive, got {v!r}")
        if cycles < PHASER_MIN_CYCLES and "phaser" not in (fit_options or {}):
            raise InputError(f"GaitOptimizer: cycles={cycles!r} per trial is too few to estimate phase "
                             f"(Phaser needs at least {PHASER_MIN_CYCLES} cycles; the thesis uses 30)")
        if callback is not None and not callable(callback):
            raise InputTypeError("GaitOptimizer: callback must be callable(intermediate_result)")
        if not (0 < min_radius <= 1):
            raise InputError(f"GaitOptimizer: min_radius must be in (0, 1], got {min_radius!r}")
        if not (np.isfinite(momentum) and momentum >= 0):
            raise InputError(f"GaitOptimizer: momentum must be >= 0, got {momentum!r}")
        if isinstance(pool, bool) or int(pool) != pool or pool < 0:
            raise InputError(f"GaitOptimizer: pool must be a number of trials >= 0, got {pool!r}")
        if not (np.isfinite(pool_scale) and pool_scale > 0):
            raise InputError(f"GaitOptimizer: pool_scale must be positive, got {pool_scale!r}")
        if step_rule not in STEP_RULES:
            raise InputError(f"GaitOptimizer: step_rule must be one of {list(STEP_RULES)}, got {step_rule!r}")
        self.pool, self.pool_scale, self.reject, self.step_rule = int(pool), float(pool_scale), bool(reject), step_rule
        self.command_map, self.model_choice = bool(command_map), bool(model_choice)
        self.source, self.parametrization = source, parametrization
        self.objective = Efficiency() if objective is None else objective
        self.library = as_library(self.objective)
        self.is_library = isinstance(self.objective, LibraryObjective)
        self.iterations, self.cycles = int(iterations), float(cycles)
        self.threshold, self.rtol, self.n_phases, self.fd_step = float(threshold), float(rtol), int(n_phases), float(fd_step)
        self.backtrack, self.adaptive = bool(backtrack), bool(adaptive)
        self.min_radius = float(min_radius)
        if not (np.isfinite(max_radius) and max_radius >= 1):
            raise InputError(f"GaitOptimizer: max_radius must be >= 1, got {max_radius!r}")
        self.max_radius = float(max_radius)
        if initial_radius is None:
            initial_radius = min(DEFAULT_INITIAL_RADIUS, self.max_radius)
        if not (np.isfinite(initial_radius) and self.min_radius <= initial_radius <= self.max_radius):
            raise InputError(f"GaitOptimizer: initial_radius must be between min_radius and max_radius, "
                             f"got {initial_radius!r}")
        self.initial_radius = float(initial_radius)
        self.momentum = float(momentum)
        self.noise_aware = bool(noise_aware)
        self.fit_options = dict(fit_options or {})
        self.checkpoint = None if checkpoint is None else Path(checkpoint)
        self.progress = get_reporter(progress)
        self.callback = callback
        if trial_timeout is not None and not (np.isfinite(trial_timeout) and trial_timeout > 0):
            raise InputError(f"GaitOptimizer: trial_timeout must be positive seconds or None, got {trial_timeout!r}")
        self.trial_timeout = None if trial_timeout is None else float(trial_timeout)
        from geogait.sources.hardware.source import JointLimits, check_plausible_limits

        if limits is not None:
            if not isinstance(limits, JointLimits):
                raise InputTypeError(f"GaitOptimizer: limits must be a hardware.JointLimits or None, "
                                     f"got {type(limits).__name__}")
            check_plausible_limits(limits, where="GaitOptimizer limits")
        self.limits = limits

    @property
    def n_gaits(self) -> int:
        return self.library.n_gaits

    def _as_library_params(self, p) -> np.ndarray:
        """Parameters as (K, P): a single gait's (P,) becomes (1, P)."""
        p = np.asarray(p, dtype=float)
        want = (self.n_gaits, self.parametrization.n_params)
        if not self.is_library:
            p = self.parametrization.check(p)
            if p.ndim != 1:
                raise InputError(f"GaitOptimizer: one parameter vector ({want[1]},) expected, got {p.shape}")
            return p[None]
        if p.shape != want:
            raise InputError(f"GaitOptimizer: a library of {want[0]} gaits needs parameters of shape {want}, "
                             f"got {p.shape}")
        return self.parametrization.check(p)

    def _per_gait(self, values):
        """A record's per-gait values: a scalar for a single gait, a list for a library."""
        return values[0] if not self.is_library else list(values)

    # -- one iteration ------------------------------------------------------
    def step(self, p, rng, previous=None, previous_step=None, memory=None):
        """Run one trial per gait at parameters ``p`` and return ``(p_next, record)``.

        ``memory`` (a :class:`RunMemory`, kept by :meth:`run`) holds the
        run's earlier trials: the incumbent (the gait the step that led to
        ``p`` started from), the trials pooled into the models, and the last
        step (momentum). Without it this is a first iteration, unless
        ``previous`` (the record of the iteration before) and ``previous_step``
        (the step that led to ``p``) are given, as in earlier versions: the
        radius is then judged against ``previous`` and momentum uses
        ``previous_step``. ``memory`` is updated in place.

        The step that led here is judged against the incumbent it started
        from (:meth:`_radius`). With ``reject=True`` a trial that measures
        worse than the best gait so far (:meth:`_best`) by more than
        ``NOISE_SIGMAS`` standard errors of the difference is rejected: the
        next step starts from the best gait, with the radius the judgement
        gave (smaller). Each gait's value is the pooled measurement of every
        trial of (nearly) the same commanded gait (:meth:`_estimate`), so one
        lucky trial does not hold the run back for long.
        """
        P = self._as_library_params(p)
        K = self.n_gaits
        memory = RunMemory() if memory is None else memory
        trials = [self._trial(P[k], k, rng, memory) for k in range(K)]  # one after another, on one stream
        cycles = float(sum(t.trajectory.duration / t.fitted.gait.period for t in trials))
        group = self.library.group
        mean_nets = np.stack([group.mean(t.nets, axis=0) for t in trials])
        mean_lengths = np.array([t.lengths.mean() for t in trials])
        measured = float(self.library(mean_nets, mean_lengths))
        measured_se = _library_standard_error(self.library, [t.nets for t in trials], [t.lengths for t in trials])
        this = memory.add(P, trials, measured, measured_se)

        inc = memory.incumbent
        last = memory.last_record if memory.last_record is not None else previous
        if inc is None:
            reference = None if previous is None else (previous["measured_objective"], previous.get("measured_se", 0.0))
        else:
            reference = self._estimate(memory, inc)
        radius = self._radius(last, measured, measured_se, reference=reference)
        accepted = True
        if self.reject and inc is not None:
            best = self._best(memory)
            best_value, best_se = self._estimate(memory, best)
            accepted = not (measured < best_value - NOISE_SIGMAS * float(np.hypot(best_se, measured_se)))
            if not accepted:
                memory.incumbent = best
        if accepted:
            memory.incumbent = this
            memory.accepted.append(this)
        best = self._best(memory)
        best_value, best_se = self._estimate(memory, best)
        base = memory.incumbent
        P_base = memory.params[base]
        if memory.last_step is not None:
            prev_steps = memory.last_step if accepted else None
        else:
            prev_steps = None if previous_step is None else np.asarray(previous_step, dtype=float).reshape(P.shape)

        models, offsets, regs, pooled, choices = [], [], [], [], []
        for k in range(K):
            fitted, n_pooled, reg, choice = self._models_around(memory, base, k)
            trial = memory.rounds[base][k]
            command = None if trial.pair is None else (memory.command_map, trial.params)
            models.append(GaitModel(fitted, self.parametrization, offset=trial.offset, n_phases=self.n_phases,
                                    command=command))
            offsets.append(float(trial.offset))
            regs.append(bool(reg))
            pooled.append(int(n_pooled))
            choices.append(choice)
        base_cycles = min(len(t.lengths) for t in memory.rounds[base])
        base_value, base_se = memory.measured[base], memory.measured_se[base]
        P_next, predicted, predicted_next, alphas, zs, grad_norms = self._propose(P_base, models, radius, prev_steps,
                                                                                  pooled)
        P_next, predicted_next, alphas, zs, note = self._plausible_step(P_base, P_next, models, predicted,
                                                                        predicted_next, alphas, zs,
                                                                        (base_value, base_se, base_cycles))
        memory.last_step = P_next - P_base
        record = IterationRecord(
            measured_objective=measured, measured_se=measured_se, predicted_objective=predicted,
            predicted_next=predicted_next, step_size=self._per_gait(alphas), mahalanobis_limit=self._per_gait(zs),
            gradient_norm=self._per_gait(grad_norms), phase_offset=self._per_gait(offsets),
            regularised=self._per_gait(regs), radius=float(radius), cycles=cycles,
            measured_net=self._per_gait([n.tolist() for n in mean_nets]),
            measured_cost=self._per_gait([float(c) for c in mean_lengths]),
            accepted=bool(accepted), incumbent=int(base), n_pooled=self._per_gait(pooled),
            model=self._per_gait(choices), best=int(best), best_objective=float(best_value), best_se=float(best_se),
            step_note=note)
        memory.last_record = record
        return (P_next[0] if not self.is_library else P_next), record

    def _same_gait(self, memory, i: int, j: int) -> bool:
        """Rounds i and j commanded (nearly) the same gaits: Z < SAME_GAIT_Z for every gait (eq. 2.22, i's noise)."""
        if i == j:
            return True
        if (i, j) in memory.same:
            return memory.same[i, j]
        psi = model_phases(SAME_GAIT_PHASES)
        same = True
        for k, trial in enumerate(memory.rounds[i]):
            for r in (i, j):
                if (r, k) not in memory.shapes:
                    memory.shapes[r, k] = self.parametrization.shapes(memory.params[r][k], psi)
            if (i, k) not in memory.precision:
                memory.precision[i, k] = trial.precision(psi)
            d = memory.shapes[j, k] - memory.shapes[i, k]
            if mahalanobis_distance(d, memory.precision[i, k]) >= SAME_GAIT_Z:
                same = False
                break
        memory.same[i, j] = same
        return same

    def _estimate(self, memory, i: int) -> tuple[float, float]:
        """Round i's objective: the inverse-variance mean of the measurements of every round of the same gaits."""
        same = [j for j in range(len(memory.rounds)) if self._same_gait(memory, i, j)]
        values = np.array([memory.measured[j] for j in same])
        se = np.array([memory.measured_se[j] for j in same])
        if len(same) == 1 or not np.all(se > 0):
            return float(memory.measured[i]), float(memory.measured_se[i])
        w = 1.0 / se**2
        return float(np.sum(w * values) / np.sum(w)), float(1.0 / np.sqrt(np.sum(w)))

    def _best(self, memory) -> int:
        """The accepted round with the highest :meth:`_estimate` (its lower confidence bound breaks ties)."""
        rounds = memory.accepted or [memory.incumbent]
        scores = [self._estimate(memory, i) for i in rounds]
        return int(rounds[int(np.argmax([v - NOISE_SIGMAS * e for v, e in scores]))])

    def _trial(self, params, k, rng, memory) -> TrialData:
        """Run gait ``k`` at ``params``, fit its models, align its phase, measure its cycles."""
        gait = self.parametrization.gait(params)
        self._check_gait(gait, k)
        trajectory = self._run_trial(gait, rng)
        return self._trial_data(params, trajectory, memory)

    def _trial_data(self, params, trajectory, memory) -> TrialData:
        """Fit and measure one recorded trial; with ``command_map`` also teach the run's map.

        The offset between commanded and estimated phase aligns the recorded
        set-points with the commanded gait when the trial has them and the
        map is on (:func:`geogait.optimize.command_map.observed_pair`: the servo's lag
        then stays in the executed gait); otherwise the executed gait estimate
        is aligned with the commanded gait.
        """
        fitted, regularised = self._fit(trajectory)
        if fitted.group != self.library.group:
            raise InputError(f"GaitOptimizer: the trial's poses are on {fitted.group!r} but the objective "
                             f"scores motions on {self.library.group!r}; construct the objective with "
                             f"group={fitted.group.name!r}")
        gait = self.parametrization.gait(params)
        pair = None
        if self.command_map:
            from geogait.optimize.command_map import CommandMap

            if memory.command_map is None:
                memory.command_map = CommandMap(int(np.sum(trajectory.actuated_mask)))
            pair = memory.command_map.add_trial(trajectory, fitted.phase, gait, period=fitted.gait.period,
                                                n_phases=self.n_phases)
            offset = pair.offset
        else:
            _, offset = fitted.command_gait.aligned_to(gait)  # commanded phase = estimated phase + offset
        measured = measure_cycles(trajectory, fitted.phase + offset)  # cycles start at commanded phase 0
        return TrialData(params=np.array(params, dtype=float), trajectory=trajectory, fitted=fitted,
                         offset=float(offset), regularised=regularised, nets=np.asarray(measured.net),
                         lengths=np.asarray(measured.length), pair=pair)

    def _models_around(self, memory, base: int, k: int):
        """Gait ``k``'s models around the trial of round ``base``, pooled over the run's trials (:mod:`geogait.optimize.trials`).

        Returns ``(fitted, n_trials, regularised, choice)``; ``choice`` is the
        model choice's record (``model_choice=True``), else ``{}``.
        """
        trial = memory.rounds[base][k]
        candidates = None
        if self.model_choice:
            from geogait.models.selection import default_candidates

            candidates = default_candidates(trial.trajectory.shape_dim)
        if self.pool == 0 and candidates is None:
            return trial.fitted, 1, trial.regularised, {}
        others = [r[k] for r in memory.rounds]
        return pooled_models(others, trial, pool=self.pool, scale=self.pool_scale * self.threshold,
                             ridge_fallback=RIDGE_FALLBACK, candidates=candidates)

    def _propose(self, P, models, radius, prev_steps, pooled=None):
        """The next parameters from ``P`` (K, P) by the step rule; with the predictions and per-gait step data."""
        K = self.n_gaits
        now = [m.predict(P[k][None]) for k, m in enumerate(models)]
        now_nets = np.concatenate([pr.net for pr in now])  # (K, *pose)
        now_costs = np.concatenate([pr.cost for pr in now])  # (K,)
        if any(m.suds is not None and not np.all(np.isfinite(now_nets[k])) for k, m in enumerate(models)):
            # the SUDS model predicts passive joints that do not settle on the gait that was run: it cannot
            # rank nearby gaits, so no step is taken; the next trial repeats the gait and pools into the models
            nan = float("nan")
            return P.copy(), nan, nan, [0.0] * K, [0.0] * K, [nan] * K

        def library_value(k, candidates):
            """The library objective with gait k at candidate parameters (B, P), the others as they are."""
            pred = models[k].predict(candidates)
            B = candidates.shape[0]
            all_nets = np.broadcast_to(now_nets, (B,) + now_nets.shape).copy()
            all_costs = np.broadcast_to(now_costs, (B, K)).copy()
            all_nets[:, k] = pred.net
            all_costs[:, k] = pred.cost
            return _finite_rows(self.library, all_nets, all_costs)

        predicted = float(self.library(now_nets, now_costs))
        if not np.isfinite(predicted) and np.all(np.isfinite(now_nets)) and np.all(np.isfinite(now_costs)):
            raise NonFiniteStepError(
                f"GaitOptimizer.step: the objective {self.library.name!r} returned {predicted} for the predicted "
                f"motion of the current gait (net {np.round(now_nets, 4).tolist()}, cost "
                f"{np.round(now_costs, 4).tolist()}); nothing was saved. Check the objective")
        def gradient(k, q):
            """The gradient of the library objective in gait k's parameters at q (P,)."""
            if not self.library.chain_gradient:
                return finite_difference_gradient(lambda c: library_value(k, c), q, self.fd_step)
            nets, costs = now_nets, now_costs
            if not np.array_equal(q, P[k]):
                here = models[k].predict(q[None])
                nets, costs = now_nets.copy(), now_costs.copy()
                nets[k], costs[k] = here.net[0], here.cost[0]

            def predict(c):
                pr = models[k].predict(c)
                return pr.net, pr.cost

            return chain_gradient(self.library, predict, nets, costs, k, q, self.fd_step)

        P_next, alphas, zs, grad_norms = P.copy(), [], [], []
        for k in range(K):
            f = lambda c, k=k: library_value(k, c)
            grad = gradient(k, P[k])
            threshold = self.threshold * radius
            prev = None if prev_steps is None else prev_steps[k]
            if self.step_rule == "gradient":
                direction = grad
                if self.momentum and prev is not None and np.any(prev) and np.any(grad):
                    direction = grad / np.linalg.norm(grad) + self.momentum * prev / np.linalg.norm(prev)
                alpha, z = mahalanobis_step(self.parametrization, P[k], direction, models[k].gait,
                                            offset=models[k].offset, threshold=threshold, rtol=self.rtol,
                                            n_phases=self.n_phases,
                                            shapes=None if models[k].command is None
                                            else (lambda q, m=models[k]: m.shapes(q)[0]))
                if self.backtrack and alpha > 0:
                    fractions = 0.5 ** np.arange(BACKTRACK_HALVINGS + 1)  # 1, 1/2, ..., 1/64
                    values = f(P[k][None] + (alpha * fractions)[:, None] * direction)
                    better = np.flatnonzero(values > predicted)
                    alpha = float(alpha * fractions[better[0] if better.size else -1])
                dp = alpha * direction
            else:
                rule = self.step_rule
                if rule == "auto":  # the model's curvature is trusted once it rests on several trials
                    rule = "quasi_newton" if (pooled is not None and pooled[k] >= AUTO_QN_MIN_TRIALS) else "trust_region"
                dp, z = self._metric_step(models[k], P[k], grad, f, predicted, threshold, rule,
                                          lambda q, k=k: gradient(k, q))
                alpha = float(np.linalg.norm(dp))
            P_next[k] = P[k] + dp
            bad = [name for name, v in (("gradient", grad), ("step", dp), ("next parameters", P_next[k]))
                   if not np.all(np.isfinite(v))]
            if not np.isfinite(predicted):
                bad.insert(0, "predicted objective")
            if bad:
                raise NonFiniteStepError(
                    f"GaitOptimizer.step: the model gave a non-finite {', '.join(bad)} for this trial; "
                    "nothing was saved for it. Check the trial (enough cycles? a power channel?) "
                    "or the objective")
            alphas.append(float(alpha))
            zs.append(float(z))
            grad_norms.append(float(np.linalg.norm(grad)))
        if K > 1 and self.library.coupled:
            P_next, alphas, zs = self._library_fraction(P, P_next, models, alphas, zs)
        nxt = [m.predict(P_next[k][None]) for k, m in enumerate(models)]
        predicted_next = float(_finite_rows(self.library, np.concatenate([pr.net for pr in nxt])[None],
                                            np.concatenate([pr.cost for pr in nxt])[None])[0])
        return P_next, predicted, predicted_next, alphas, zs, grad_norms

    def _plausible_step(self, P, P_next, models, predicted, predicted_next, alphas, zs, trial):
        """Shorten a step whose predicted gain is beyond what the trial makes plausible (:func:`~geogait.optimize.steps.plausible_gain`).

        ``trial`` is ``(measured, measured_se, cycles)`` of the round the step
        starts from. The step ``P_next - P`` is halved up to
        :data:`~geogait.optimize.steps.IMPLAUSIBLE_GAIN_HALVINGS` times until the models'
        predicted gain is within the bound for the shortened step's Mahalanobis
        distance (Z scales with the square of the step); if none is, the
        shortest is taken. Returns ``(P_next, predicted_next, alphas, zs,
        note)``; ``note`` is empty, and everything unchanged, when the full step
        is plausible.
        """
        measured, measured_se, cycles = trial
        z_full = float(max(zs)) if zs else 0.0
        gain = predicted_next - predicted
        if not np.isfinite(gain) or gain <= plausible_gain(measured, measured_se, cycles, z_full):
            return P_next, predicted_next, alphas, zs, ""
        fr = 0.5 ** np.arange(1, IMPLAUSIBLE_GAIN_HALVINGS + 1)
        cand = P[None] + fr[:, None, None] * (P_next - P)[None]  # (F, K, P)
        preds = [m.predict(cand[:, k]) for k, m in enumerate(models)]
        nets = np.stack([pr.net for pr in preds], axis=1)
        costs = np.stack([pr.cost for pr in preds], axis=1)
        values = np.asarray(_finite_rows(self.library, nets, costs), dtype=float)
        gains = values - predicted
        limits = np.array([plausible_gain(measured, measured_se, cycles, z_full * f**2) for f in fr])
        ok = np.flatnonzero(np.isfinite(gains) & (gains <= limits))
        pick = int(ok[0]) if ok.size else len(fr) - 1
        f = float(fr[pick])
        scale = limits[0] / IMPLAUSIBLE_GAIN_FACTOR  # the trial's scale at the full step's Z
        note = (f"the model predicted a gain of {gain:.4g} for the full step (Mahalanobis distance {z_full:.3g}), "
                f"more than IMPLAUSIBLE_GAIN_FACTOR = {IMPLAUSIBLE_GAIN_FACTOR:g} times the trial's scale "
                f"{scale:.3g} (the larger of |measured objective| {abs(measured):.3g} and sqrt(Z) times the "
                f"single-cycle scatter {measured_se * np.sqrt(max(cycles, 1)):.3g}); the step was shortened to "
                f"{f:g} of its length (predicted gain {gains[pick]:.4g}")
        note += ")" if ok.size else ", still beyond the trial's scale: check the trial's units and frame)"
        new_next = values[pick]
        return (cand[pick], float(new_next), [a * f for a in alphas], [z * f**2 for z in zs], note)

    def _library_fraction(self, P, P_next, models, alphas, zs):
        """The fraction of the combined step ``P_next - P`` (:data:`LIBRARY_FRACTIONS`) the models predict best.

        Each gait's step was chosen with the other gaits held where they are;
        taken together they can undo each other's gains (two gaits moving onto
        the same goals). A fraction of every step stays inside each gait's
        Mahalanobis limit. Ties go to the longer step.
        """
        fr = np.asarray(LIBRARY_FRACTIONS)
        cand = P[None] + fr[:, None, None] * (P_next - P)[None]  # (F, K, P)
        preds = [m.predict(cand[:, k]) for k, m in enumerate(models)]
        nets = np.stack([pr.net for pr in preds], axis=1)
        costs = np.stack([pr.cost for pr in preds], axis=1)
        values = np.asarray(_finite_rows(self.library, nets, costs), dtype=float)
        values = np.where(np.isfinite(values), values, -np.inf)
        best = int(np.argmax(values))  # first maximum: the longest step among ties
        if fr[best] == 1.0:
            return P_next, alphas, zs
        scale = float(fr[best])
        return cand[best], [a * scale for a in alphas], [z * scale for z in zs]

    def _metric_step(self, model, p0, grad, f, f0, threshold, rule, gradient):
        """A ``"natural"`` or ``"trust_region"`` step (:mod:`geogait.optimize.steps`) within Z <= threshold; ``(dp, Z)``.

        ``gradient(q)`` is the objective's gradient at parameters q (P,).
        """
        psi = model.phases
        shapes = lambda q: model.shapes(q)[0]
        precision = np.linalg.inv(model.gait.covariance_at(psi - model.offset))
        M = parameter_metric(shape_jacobian(shapes, p0, self.fd_step), precision)
        if rule == "natural":
            dp = natural_step(grad, whitening(M), threshold)
        elif rule == "quasi_newton":
            dp, _ = quasi_newton_step(f, gradient, p0, f0, M, threshold)
        else:
            dp, _ = trust_region_step(f, gradient, p0, f0, grad, M, threshold)
        z = exact_distance(shapes, p0, dp, precision)
        if z > threshold * (1 + self.rtol):  # a parametrization nonlinear in p: shrink back onto Z = threshold
            lo, hi = 0.0, 1.0
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if exact_distance(shapes, p0, mid * dp, precision) > threshold:
                    hi = mid
                else:
                    lo = mid
                if hi - lo < 1e-3:
                    break
            dp = lo * dp
            z = exact_distance(shapes, p0, dp, precision)
        return dp, z

    def _check_gait(self, gait, k):
        """Refuse, before the trial, a gait beyond plausibility or beyond ``limits`` (:func:`~geogait.sources.hardware.source.check_plausible_gait`).

        The joint speed is judged with the source's ``period`` (a robot's, or a
        simulator's nominal one); a source without one is judged on its angles
        only, at a nominal period of one time unit per radian of phase.
        """
        from geogait.sources.hardware.source import check_plausible_gait

        period = getattr(self.source, "period", None)
        check_plausible_gait(gait, self.limits, period=2 * np.pi if period is None else float(period),
                             where=f"GaitOptimizer (gait {k + 1} of {self.n_gaits})" if self.is_library
                             else "GaitOptimizer")

    def _run_trial(self, gait, rng):
        """``source.run(gait, cycles, rng)``, under the watchdog when ``trial_timeout`` is set.

        The trial runs in a worker thread; if it has not returned after
        ``trial_timeout`` seconds, :class:`TrialTimeoutError` is raised and
        nothing of this iteration is saved (the checkpoint holds the
        iterations before). A Python thread cannot be killed: the hung call is
        abandoned (a daemon thread), and the source should not be used again.
        """
        if self.trial_timeout is None:
            return self.source.run(gait, self.cycles, rng)
        box: dict = {}
        done = threading.Event()

        def work():
            try:
                box["value"] = self.source.run(gait, self.cycles, rng)
            except BaseException as exc:  # handed to the caller below
                box["error"] = exc
            finally:
                done.set()

        threading.Thread(target=work, name="geogait-trial", daemon=True).start()
        try:
            finished = done.wait(self.trial_timeout)
        except KeyboardInterrupt:
            self._cancel_trial(done)
            raise
        if not finished:
            stopped = self._cancel_trial(done)
            raise TrialTimeoutError(
                f"GaitOptimizer: the trial source {self.source!r} did not return within trial_timeout="
                f"{self.trial_timeout:g} s; the run stops here (the checkpoint holds the iterations before); "
                + ("the source was cancelled and stopped. " if stopped else
                   "the source was asked to cancel but has not stopped (a source without cancel() cannot be "
                   "stopped from here). ")
                + "Check the robot or simulator, or raise trial_timeout")
        if "error" in box:
            raise box["error"]
        return box["value"]

    def _cancel_trial(self, done: threading.Event) -> bool:
        """Ask the source to stop the trial (``source.cancel()``, if it has one); True once it returned."""
        cancel = getattr(self.source, "cancel", None)
        if not callable(cancel):
            return done.is_set()
        cancel()
        return done.wait(CANCEL_GRACE)

    def _fit(self, trajectory):
        """``fit_models`` on the trial; on a rank-deficient phase, refit with a small ridge.

        A trial that explores too little around some phase (low noise, a fast
        stretch of the gait) leaves the local design rank-deficient there; a
        long run should not die of it. Models the user configured in
        ``fit_options`` are left as given (the error is raised). A trial with
        passive joints also gets a :class:`~geogait.models.SUDSModel`
        (``extra[SUDS_MODEL]``) unless ``fit_options["models"]`` names one.
        Returns ``(fitted, regularised)``.
        """
        options = dict(self.fit_options)
        default_suds = False
        if not np.all(trajectory.actuated_mask) and SUDS_MODEL not in (options.get("models") or {}):
            from geogait.models import SUDSModel

            options["models"] = dict(options.get("models") or {}, **{SUDS_MODEL: SUDSModel()})
            default_suds = True
        try:
            return fit_models(trajectory, **options), False
        except ModelFitError:
            if "connection" in self.fit_options or "metric" in self.fit_options:
                raise
            from geogait.models import StokesConnectionModel, StokesMetricModel

            opts = dict(options, connection=StokesConnectionModel(ridge=RIDGE_FALLBACK),
                        metric=StokesMetricModel(ridge=RIDGE_FALLBACK))
            if default_suds:
                opts["models"] = dict(opts["models"], **{SUDS_MODEL: opts["models"][SUDS_MODEL].with_options(
                    ridge=RIDGE_FALLBACK)})
            return fit_models(trajectory, **opts), True

    # -- the loop -----------------------------------------------------------
    def run(self, p0, *, rng: np.random.Generator | None = None, seed: int | None = None,
            resume: bool = False) -> OptimizationResult:
        """Optimise from parameters ``p0`` ((P,), or (K, P) for a library); returns an :class:`OptimizationResult`.

        Give ``rng`` or ``seed``. With ``resume=True`` and an existing checkpoint
        the run continues from it (``p0`` and the random state come from the file).
        """
        if rng is not None and seed is not None:
            raise InputError("GaitOptimizer.run: give rng or seed, not both")
        if rng is None:
            rng = np.random.default_rng(seed)
        memory = RunMemory()
        if resume and self.checkpoint is not None and self.checkpoint.exists():
            history, rng_state = self.load_checkpoint(rng)
            memory = self._restore_memory(history)
            rng.bit_generator.state = rng_state
            p = np.asarray(history["params"][-1], dtype=float)
        else:
            p = self._as_library_params(p0)
            p = p[0] if not self.is_library else p
            history = {"params": [p.tolist()], "records": []}
        start = len(history["records"])
        cycles_used = sum(r["cycles"] for r in history["records"])
        style = None if self.callback is None else _callback_style(self.callback)
        stopped = False
        self.progress.start(self.iterations, "iteration")
        try:
            for k in range(start, self.iterations):
                t0 = time.perf_counter()
                p, record = self.step(p, rng, memory=memory)
                cycles_used += record.cycles
                record = dataclasses.replace(record, cycles_used=cycles_used,
                                             wall_time_s=time.perf_counter() - t0)
                memory.last_record = record
                history["records"].append(record)
                history["params"].append(p.tolist())
                if self.checkpoint is not None:
                    self._save_trials(k, memory.rounds[k])  # before the checkpoint that refers to them
                    self._save(history, rng)
                self.progress.update(k + 1, f"{cycles_used:.0f} cycles, {self.library.name} measured "
                                            f"{record.measured_objective:.4g}"
                                            f"{'' if record.accepted else ' (rejected)'}, predicted "
                                            f"{record.predicted_objective:.4g} -> next {record.predicted_next:.4g}")
                if style is not None:
                    try:
                        if style == "legacy":
                            self.callback(k, record)
                        elif style == "keyword":
                            self.callback(intermediate_result=_make_result(history))
                        else:
                            self.callback(_make_result(history))
                    except StopIteration:
                        stopped = k + 1 < self.iterations
                        break
        finally:
            self.progress.close()
        return _make_result(history, stopped=stopped)

    # -- the trials of a checkpointed run ---------------------------------------
    @property
    def trials_dir(self) -> Path | None:
        """Where a checkpointed run keeps its trials (``<checkpoint>.trials/``), for pooling after a resume."""
        return None if self.checkpoint is None else self.checkpoint.with_name(self.checkpoint.name + ".trials")

    def _trial_path(self, iteration: int, k: int) -> Path:
        return self.trials_dir / f"iteration{iteration:05d}_gait{k}.npz"

    def _save_trials(self, iteration: int, trials) -> None:
        self.trials_dir.mkdir(parents=True, exist_ok=True)
        for k, trial in enumerate(trials):
            trial.trajectory.save_npz(self._trial_path(iteration, k))

    def _restore_memory(self, history) -> RunMemory:
        """Rebuild a run's memory from its checkpoint and saved trials (the fits are deterministic).

        Each iteration's trials are checked (:meth:`_check_saved_trial`) and
        fitted again, and the record's fields that they determine must come out
        as recorded (:meth:`_check_replay`, :meth:`_check_replay_memory`);
        otherwise :class:`CheckpointError` names the field.
        """
        from geogait.data.trajectory import Trajectory

        memory = RunMemory()
        records = history["records"]
        total_cycles = 0.0
        for i, rec in enumerate(records):
            P = self._as_library_params(history["params"][i])
            trials = []
            for k in range(self.n_gaits):
                path = self._trial_path(i, k)
                if not path.exists():
                    raise CheckpointError(f"GaitOptimizer: checkpoint {self.checkpoint} needs the trial {path}, "
                                          "which is missing (the run pools its earlier trials); restore the "
                                          f"{self.trials_dir.name} directory beside the checkpoint, or start again")
                trajectory = Trajectory.load_npz(path)
                self._check_saved_trial(trajectory, path, P[k], i, k, trials_so_far=memory.rounds)
                trials.append(self._trial_data(P[k], trajectory, memory))
            self._check_replay(trials, rec, i)
            memory.add(P, trials, rec["measured_objective"], rec["measured_se"])
            if rec.get("accepted", True):
                memory.accepted.append(i)
            total_cycles += float(rec["cycles"])
            self._check_replay_memory(memory, rec, i, total_cycles)
        if records:
            last = records[-1]
            inc = int(last.get("incumbent", len(records) - 1))
            memory.incumbent = inc if 0 <= inc < len(records) else len(records) - 1
            memory.last_step = (self._as_library_params(history["params"][-1])
                                - memory.params[memory.incumbent])
            memory.last_record = last
        return memory

    def _check_saved_trial(self, trajectory, path, params, i: int, k: int, *, trials_so_far) -> None:
        """Refuse a saved trial file that is not what iteration ``i`` of this run recorded for gait ``k``.

        Checked before the trial is fitted again: its actuated joints are the
        parametrization's (count) and the same as those of the run's earlier
        trials of gait ``k`` (the actuated mask); it passes
        :func:`geogait.data.sanity.check_trajectory` (a finding that a column looks
        like degrees is refused too: the run wrote its trials in radians). Raises
        :class:`CheckpointError` naming the file.
        """
        import warnings

        from geogait.data.sanity import MeasurementError, MeasurementWarning, check_trajectory

        where = f"GaitOptimizer: checkpoint {self.checkpoint}: the saved trial {path}"
        fix = ("the trial file was altered or belongs to another run: restore the "
               f"{self.trials_dir.name} directory beside the checkpoint, or start again in another --out")
        n_u = int(np.sum(trajectory.actuated_mask))
        if n_u != self.parametrization.shape_dim:
            raise CheckpointError(f"{where} has {n_u} actuated joints, but the run's gaits command "
                                  f"{self.parametrization.shape_dim}; {fix}")
        if trials_so_far:
            first = trials_so_far[0][k].trajectory
            if not np.array_equal(first.actuated_mask, trajectory.actuated_mask):
                raise CheckpointError(f"{where} has actuated joints {np.flatnonzero(trajectory.actuated_mask).tolist()} "
                                      f"of {trajectory.shape_dim}, but the run's first trial has "
                                      f"{np.flatnonzero(first.actuated_mask).tolist()} of {first.shape_dim}; {fix}")
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", MeasurementWarning)
                findings = check_trajectory(trajectory, warn=False)
        except MeasurementError as exc:
            raise CheckpointError(f"{where} does not pass the measurement checks ({exc}); {fix}") from None
        degrees = [f for f in findings if "degree" in str(f).lower()]
        if degrees:
            raise CheckpointError(f"{where} looks converted to degrees ({degrees[0]}); {fix}")

    def _check_replay(self, trials, rec, i: int) -> None:
        """Refuse saved trials that, fitted again, do not give what iteration ``i`` recorded of them.

        The fits are deterministic, so a resumed run refits its saved trials to
        the very numbers it recorded (within :data:`TRIAL_REPLAY_RTOL`): the
        cycles, the measured objective and its standard error, each gait's mean
        net motion and metric length per cycle. A trial file edited since (a
        column converted to degrees or scaled, a trial of another run), or a
        record edited since, does not. Raises :class:`CheckpointError` naming
        the field ``history.records[i].<field>``.
        """
        cycles = float(sum(t.trajectory.duration / t.fitted.gait.period for t in trials))
        group = self.library.group
        nets = np.stack([group.mean(t.nets, axis=0) for t in trials])
        lengths = np.array([t.lengths.mean() for t in trials])
        with np.errstate(all="ignore"):
            measured = float(self.library(nets, lengths))
            measured_se = _library_standard_error(self.library, [t.nets for t in trials],
                                                  [t.lengths for t in trials])
        fix = (f"the saved trials in {self.trials_dir} were altered or belong to another run, or the record was "
               "altered: restore them, or start again in another --out")
        one = (lambda a: a) if self.is_library else (lambda a: a[0])
        scale = abs(measured) if np.isfinite(measured) else 0.0
        for name, now, then, atol in (
                ("cycles", cycles, rec["cycles"], 1e-12),
                ("measured_objective", measured, rec["measured_objective"], 1e-12),
                ("measured_se", measured_se, rec["measured_se"], 1e-12 + TRIAL_REPLAY_RTOL * scale),
                ("measured_net", one(nets), rec["measured_net"], TRIAL_REPLAY_RTOL * float(np.max(np.abs(nets)))),
                ("measured_cost", one(lengths), rec["measured_cost"], 1e-12)):
            now = np.asarray(now, dtype=float)
            try:
                then = np.asarray(then, dtype=float)
            except (TypeError, ValueError):  # ragged lists of a library's poses
                then = np.array([np.nan])
            if then.shape != now.shape:
                raise CheckpointError(f"GaitOptimizer: checkpoint {self.checkpoint}: history.records[{i}].{name} "
                                      f"has shape {then.shape}, but the saved trials of iteration {i} give "
                                      f"{now.shape} ({'one value per gait' if self.is_library else 'a pose'} of "
                                      f"the group {group.name}); the checkpoint was altered or damaged: restore it, "
                                      "or start again in another --out")
            if not np.allclose(now, then, rtol=TRIAL_REPLAY_RTOL, atol=max(atol, 1e-12), equal_nan=True):
                shown = lambda a: f"{float(a):.9g}" if a.ndim == 0 else str(np.round(a, 9).tolist())
                raise CheckpointError(f"GaitOptimizer: checkpoint {self.checkpoint}: the saved trials of iteration "
                                      f"{i} give {name} {shown(now)} when fitted again, but "
                                      f"history.records[{i}].{name} is {shown(then)}; {fix}")

    def _check_replay_memory(self, memory, rec, i: int, total_cycles: float) -> None:
        """Refuse record ``i``'s fields that the run's memory, rebuilt up to iteration ``i``, determines otherwise.

        ``phase_offset`` is the offset of the incumbent's trial of each gait,
        ``best_objective`` and ``best_se`` the pooled estimate
        (:meth:`_estimate`) of the round ``best``, and ``cycles_used`` the
        cycles of iterations 0 to ``i``; each must be what the run recorded
        (within :data:`TRIAL_REPLAY_RTOL`). Raises :class:`CheckpointError`
        naming ``history.records[i].<field>``.
        """
        checks = []
        inc = int(rec["incumbent"])
        if 0 <= inc <= i:
            offsets = [float(t.offset) for t in memory.rounds[inc]]
            checks.append(("phase_offset", offsets if self.is_library else offsets[0], 1e-9))
        best = int(rec["best"])
        if 0 <= best <= i:
            value, se = self._estimate(memory, best)
            checks += [("best_objective", value, 1e-12), ("best_se", se, 1e-12 + TRIAL_REPLAY_RTOL * abs(value))]
        checks.append(("cycles_used", total_cycles, 1e-9))
        for name, now, atol in checks:
            then = np.asarray(rec[name], dtype=float)
            now = np.asarray(now, dtype=float)
            if name == "cycles_used" and np.isnan(then):
                continue  # not recorded (a record of GaitOptimizer.step, not of run)
            if then.shape != now.shape or not np.allclose(now, then, rtol=TRIAL_REPLAY_RTOL, atol=atol,
                                                          equal_nan=True):
                raise CheckpointError(f"GaitOptimizer: checkpoint {self.checkpoint}: history.records[{i}].{name} is "
                                      f"{np.round(then, 9).tolist()}, but the saved trials of iterations 0 to {i} "
                                      f"give {np.round(now, 9).tolist()}; the checkpoint or its trials were altered: "
                                      "restore them, or start again in another --out")

    def _check_record_bounds(self, d, i: int, where: str) -> None:
        """Refuse record ``i``'s ``radius`` and ``mahalanobis_limit`` beyond what this optimizer's settings allow.

        The adaptive radius stays between ``min_radius`` and ``max_radius``
        (1 without adaptation), and each gait's step reaches a Mahalanobis
        distance of at most the record's radius times ``threshold``, within the
        bisection's ``rtol`` (:func:`mahalanobis_step`,
        :meth:`_metric_step`; shortened steps reach less). Called after
        :func:`_check_record_fields` (the types are right). Raises
        :class:`CheckpointError` naming the file and the field.
        """
        slack = 1 + 1e-9
        low, high = min(self.min_radius, 1.0), max(self.max_radius, 1.0)
        radius = float(d["radius"])
        if not low / slack <= radius <= high * slack:
            raise _record_error(where, i, "radius", d["radius"], f"a trust radius from min_radius = {low:g} to "
                                                                  f"max_radius = {high:g} of this optimizer")
        top = radius * self.threshold * (1 + self.rtol) * slack
        limits = d["mahalanobis_limit"] if self.is_library else [d["mahalanobis_limit"]]
        if any(z > top for z in limits):
            raise _record_error(where, i, "mahalanobis_limit", d["mahalanobis_limit"],
                                f"a Mahalanobis distance from 0 to the record's radius {radius:g} times the "
                                f"threshold {self.threshold:g} (within rtol {self.rtol:g}): at most {top:.6g}")

    def _radius(self, previous, measured: float, measured_se: float = 0.0, *, reference=None) -> float:
        """Trust-region factor on the threshold, judged by the trial just measured.

        With ``adaptive=True`` the step that led here is judged by its
        realised gain ``d_meas = measured - previous measured`` against its
        predicted gain ``d_pred = previous predicted_next - previous
        predicted``, allowing for the measurements' noise ``sigma`` (standard
        errors of the two trials' objectives, by batch means). The radius
        shrinks :data:`RADIUS_SHRINK` times when the model predicted no gain,
        or when the step fell short (``d_meas < RHO_FAIL d_pred``) by more
        than ``NOISE_SIGMAS sigma``; it grows :data:`RADIUS_GROW` times when
        the gain was realised (``d_meas > RHO_SUCCEED d_pred``) or when
        ``d_pred < sigma``, a step too small for the trial to judge. It stays
        between ``min_radius`` and 1 (the thesis's threshold). ``reference``
        ``(measured, se)`` is the measurement the step is judged against when
        it is not ``previous``'s: the incumbent's, which the step started from
        (after a rejected trial they differ). Without the
        noise allowance (``noise_aware=False``, the classic rule) noisy
        measurements of small steps shrink the radius far more often than
        they grow it.
        """
        if not self.adaptive:
            return 1.0
        if previous is None:
            return self.initial_radius
        gain_pred = previous["predicted_next"] - previous["predicted_objective"]
        ref, ref_se = ((previous["measured_objective"], previous.get("measured_se", 0.0)) if reference is None
                       else reference)
        gain_meas = measured - ref
        sigma = float(np.hypot(ref_se, measured_se)) if self.noise_aware else 0.0
        r = previous["radius"]
        if gain_pred <= 0 or (gain_meas < RHO_FAIL * gain_pred and gain_meas < gain_pred - NOISE_SIGMAS * sigma):
            r = r / RADIUS_SHRINK
        elif (gain_meas > RHO_SUCCEED * gain_pred or gain_pred < sigma
              or (GROW_ON_CLEAR_GAIN and gain_meas > RHO_FAIL_GROW * gain_pred and gain_meas > NOISE_SIGMAS * sigma)):
            r = min(self.max_radius, RADIUS_GROW * r)
        return float(max(r, self.min_radius))

    # -- checkpoints ----------------------------------------------------------
    def config(self) -> dict:
        """What identifies a run: the objective and the parametrization, by configuration."""
        try:
            par = parametrization_to_dict(self.parametrization)
        except TypeError:  # a user's own parametrization: its repr is all there is
            par = {"repr": repr(self.parametrization)}
        return {"objective": self.objective.to_dict(), "parametrization": par, "n_gaits": self.n_gaits,
                "cycles": self.cycles}

    def _save(self, history, rng):
        payload = {"format": "geogait-checkpoint", "version": _CHECKPOINT_VERSION, "config": self.config(),
                   "history": {"params": history["params"],
                               "records": [r.to_dict() if isinstance(r, IterationRecord) else r
                                           for r in history["records"]]},
                   "rng_state": rng.bit_generator.state}
        self.checkpoint.parent.mkdir(parents=True, exist_ok=True)
        write_json(self.checkpoint, payload, indent=None, nonfinite="null")

    def load_checkpoint(self, rng: np.random.Generator | None = None):
        """Read and check :attr:`checkpoint` as ``run(resume=True)`` will; return ``(history, rng_state)``.

        Everything is validated before the run touches it: the format, the
        run's configuration (objective, parametrization, number of gaits), the
        records (every field's type and plausible range, :func:`_check_record_fields`
        and :meth:`_check_record_bounds`), every iterate's shape and finiteness, and the random state
        against ``rng``'s bit generator (default PCG64). A damaged, crafted or
        foreign file raises :class:`CheckpointError` (or
        :class:`~geogait.data.fileio.FileFormatError` for broken JSON) naming it.
        """
        where = f"GaitOptimizer: checkpoint {self.checkpoint}"
        state = self._load()
        rng = np.random.default_rng() if rng is None else rng
        try:
            for i, q in enumerate(state["history"]["params"]):
                self._check_saved_params(self._as_library_params(q), i)
            rng_state = _restore_state(state["rng_state"], rng.bit_generator.state)
            np.random.Generator(type(rng.bit_generator)()).bit_generator.state = rng_state  # a dry run
            cycles = np.array([float(r["cycles"]) for r in state["history"]["records"]])
            if not np.all(np.isfinite(cycles) & (cycles >= 0)):
                raise CheckpointError(f"{where} records a non-finite or negative number of cycles")
        except CheckpointError as exc:
            raise CheckpointError(f"{where}: {exc}") from None
        except (TypeError, ValueError, KeyError, IndexError, AttributeError, OverflowError) as exc:
            raise CheckpointError(f"{where} holds parameters, records or a random state that do not fit this run "
                                  f"({type(exc).__name__}: {str(exc)[:200]}); it is damaged or from another run: "
                                  "restore it, or use another checkpoint path") from None
        return state["history"], rng_state

    def _check_saved_params(self, P, i: int) -> None:
        """Refuse iterate ``i`` (K, P) of a checkpoint beyond :data:`MAX_CHECKPOINT_PARAMETER` or plausibility.

        Every gait of it must pass the check the optimizer applies before every
        trial (:meth:`_check_gait`: :func:`~geogait.sources.hardware.source.check_plausible_gait`
        with ``limits``). Raises :class:`CheckpointError` naming the file and
        ``history.params[i]`` (:meth:`load_checkpoint` adds the file).
        """
        from geogait.sources.hardware.source import PlausibilityError

        field = f"history.params[{i}]"
        top = float(np.max(np.abs(P))) if P.size else 0.0
        if top > MAX_CHECKPOINT_PARAMETER:
            j = int(np.argmax(np.abs(P).reshape(-1)))
            raise CheckpointError(f"{field} holds the parameter {P.reshape(-1)[j]:.6g} (index {j}), beyond "
                                  f"the plausible |parameter| <= MAX_CHECKPOINT_PARAMETER = "
                                  f"{MAX_CHECKPOINT_PARAMETER:g} rad; the checkpoint was altered or damaged: restore "
                                  "it, or start again in another --out")
        for k in range(self.n_gaits):
            try:
                self._check_gait(self.parametrization.gait(P[k]), k)
            except PlausibilityError as exc:
                raise CheckpointError(f"{field} is not a gait this optimizer would run ({exc}); the "
                                      "checkpoint was altered or damaged: restore it, or start again in another "
                                      "--out") from None

    def _load(self):
        payload = read_json(self.checkpoint, what="GaitOptimizer checkpoint")
        where = f"GaitOptimizer: checkpoint {self.checkpoint}"
        if not isinstance(payload, dict) or "history" not in payload:
            raise CheckpointError(f"{where} is not a geogait checkpoint")
        version = payload.get("version")
        if (payload.get("format") == "geogait-checkpoint" and isinstance(version, int)
                and not isinstance(version, bool) and version > _CHECKPOINT_VERSION):
            raise CheckpointError(f"{where} has version {version}, which this geogait does not know (it reads "
                                  f"checkpoint version {_CHECKPOINT_VERSION}); it was written by a newer geogait "
                                  "or altered: resume it with the geogait that wrote it, or start again")
        if payload.get("format") != "geogait-checkpoint" or payload.get("version") != _CHECKPOINT_VERSION:
            raise CheckpointError(f"{where} has format {payload.get('format')!r} version {payload.get('version')!r}, "
                                  f"not geogait-checkpoint version {_CHECKPOINT_VERSION} (checkpoints of earlier "
                                  "versions lack what this version needs: a run's configuration, or its saved "
                                  "trials; finish that run with the version that wrote it, or start again)")
        saved, mine = payload.get("config"), self.config()
        if saved != mine:
            for key in ("objective", "parametrization", "n_gaits", "cycles"):
                if not isinstance(saved, dict) or saved.get(key) != mine.get(key):
                    raise CheckpointError(f"{where} was written for {key} "
                                          f"{None if not isinstance(saved, dict) else saved.get(key)}, "
                                          f"not {mine.get(key)}; use another checkpoint path")
        history = payload["history"]
        if not (isinstance(history, dict) and isinstance(history.get("params"), list)
                and isinstance(history.get("records"), list) and len(history["params"]) == len(history["records"]) + 1):
            raise CheckpointError(f"{where} has a malformed history (params and records do not match)")
        for i, r in enumerate(history["records"]):
            _check_record_fields(r, i, self.n_gaits, self.is_library, where)
            self._check_record_bounds(r, i, where)
        try:
            records = [IterationRecord.from_dict(r) for r in history["records"]]
        except (CheckpointError, TypeError) as exc:
            raise CheckpointError(f"{where} has a malformed iteration record ({exc})") from None
        if "rng_state" not in payload:
            raise CheckpointError(f"{where} has no random state")
        return {"history": {"params": history["params"], "records": records}, "rng_state": payload["rng_state"]}
