"""Data-driven geometric gait optimisation (thesis §2.6): trial -> phase -> model -> gradient -> step.

Each iteration runs the current gait — or each gait of a library, each for its
own trial — on a trial source (anything with ``run(gait, cycles, rng) ->
Trajectory``), fits the phase-local models to each trial
(:func:`geogait.pipeline.fit_models`), finds the constant offset between the
commanded and the estimated phase (:meth:`geogait.gait.GaitEstimate.aligned_to`),
predicts the objective of the current gaits and of a batch of perturbed ones
through the models (:mod:`geogait.predict`), takes the gradient by central
finite differences over that batch (all ``2 P`` candidates of a gait in one
vectorised prediction), and steps each gait along its gradient by the step
size of §2.6.2: the ``alpha`` at which the Mahalanobis distance (eq. 2.22,
:func:`geogait.gait.mahalanobis_distance`)

    Z(alpha) = 1/(2 pi) int (theta_alpha - theta_0)^T C^-1 (theta_alpha - theta_0) dphi

between the stepped and the current gait reaches ``threshold`` (9.5),
located by bisection to a relative tolerance of 5 %. ``C(phi)`` is the
offset covariance of that gait's trial, so each step reaches as far as its
trial's own noise explored, and no further.

An objective of one gait (:class:`~geogait.objectives.Objective`) is
optimised as a library of one; a :class:`~geogait.objectives.LibraryObjective`
(e.g. coverage, Chapter III) scores K gaits together, and every gait's
gradient is that of the library objective with respect to its own parameters.

Beyond the thesis's rule, three options are on by default (each switchable
to the thesis's behaviour; their measured effect is recorded in the project's
closing notes of the optimisation work, and ``benchmarks/sample_efficiency.py``
measures the defaults against CMA-ES and random search): an adaptive trust-region radius on the
threshold (``adaptive``; :meth:`GaitOptimizer._radius`), judged against the
trials' noise (``noise_aware``); and a heavy-ball direction (``momentum``):
the unit gradient plus ``momentum`` times the unit previous step.
Optionally (``backtrack=True``) the step is also halved, at most 6 times,
until the model predicts an improvement over the current gait.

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

from .errors import GeogaitError, InputError, InputTypeError
from .fileio import read_json, write_json
from .gait import mahalanobis_distance
from .measure import measure_cycles
from .models import ModelFitError
from .objectives import Efficiency, LibraryObjective, Objective, as_library
from .parametrize import GaitParametrization, parametrization_to_dict
from .phase import PHASER_MIN_CYCLES
from .pipeline import fit_models
from .predict import model_phases, predict_cycle
from .progress import get_reporter

__all__ = ["ModelObjective", "GaitModel", "finite_difference_gradient", "mahalanobis_step", "GaitOptimizer",
           "IterationRecord", "OptimizationResult", "CheckpointError", "NonFiniteStepError", "StepSearchError",
           "TrialTimeoutError", "RIDGE_FALLBACK", "DEFAULT_THRESHOLD"]

#: Relative ridge of the refit when a trial leaves a phase's design rank-deficient.
RIDGE_FALLBACK = 1e-6
#: Mahalanobis threshold of the step (thesis §2.6.2).
DEFAULT_THRESHOLD = 9.5
#: Relative tolerance of the bisection on Z(alpha) = threshold (thesis §2.6.2).
DEFAULT_RTOL = 0.05
#: Trust-radius rule (:meth:`GaitOptimizer._radius`): shrink factor, growth factor, and the
#: fractions of the predicted gain below which a step failed / above which it succeeded
#: (the classic trust-region constants, Nocedal & Wright, Algorithm 4.1).
RADIUS_SHRINK, RADIUS_GROW, RHO_FAIL, RHO_SUCCEED = 4.0, 2.0, 0.25, 0.75
#: A shortfall counts as real only beyond this many standard errors of the two trials' difference.
NOISE_SIGMAS = 2.0
#: Contiguous batches of cycles for the standard error of a trial's objective.
SE_BATCHES = 6
#: Seconds the optimizer waits for a trial source to stop after cancelling it (trial timeout, Ctrl-C).
CANCEL_GRACE = 5.0
#: Halvings tried by ``backtrack=True``.
BACKTRACK_HALVINGS = 6
#: Phases at which candidate gaits are sampled for prediction and for Z (rectangle rule; 128 resolves
#: the 30-bump gaits' harmonics).
DEFAULT_N_PHASES = 128
#: Step of the central finite-difference gradient in parameter units (radians for amplitudes and bumps).
DEFAULT_FD_STEP = 1e-4
#: Floor of the adaptive trust radius, as a fraction of the threshold (keeps a run from freezing).
DEFAULT_MIN_RADIUS = 1e-3
#: Weight of the previous step's unit vector in the heavy-ball direction (0: the thesis's gradient).
DEFAULT_MOMENTUM = 0.5
_CHECKPOINT_VERSION = 2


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
    """

    def __init__(self, fitted, parametrization: GaitParametrization, *, offset: float = 0.0,
                 n_phases: int = DEFAULT_N_PHASES):
        self.fitted, self.parametrization = fitted, parametrization
        self.offset, self.phases = float(offset), model_phases(n_phases)

    def predict(self, p):
        """:class:`~geogait.predict.GaitPrediction` of parameters (..., P)."""
        psi = self.phases
        return predict_cycle(self.fitted.connection, self.fitted.metric,
                             self.parametrization.shapes(p, psi), self.parametrization.phase_derivative(p, psi),
                             period=self.fitted.gait.period, phases=psi - self.offset,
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


def mahalanobis_step(parametrization, p0, direction, gait_estimate, *, offset: float = 0.0,
                     threshold: float = DEFAULT_THRESHOLD, rtol: float = DEFAULT_RTOL,
                     n_phases: int = DEFAULT_N_PHASES,
                     max_halvings: int = 60):
    """The step ``alpha`` along ``direction`` with Z(alpha) = threshold (eq. 2.22), by bisection.

    Returns ``(alpha, Z(alpha))``. Z is evaluated at ``n_phases`` model
    phases with ``C(phi)`` from ``gait_estimate.covariance_at``. A zero
    direction gives ``(0.0, 0.0)``.
    """
    direction = np.asarray(direction, dtype=float)
    if not np.any(direction):
        return 0.0, 0.0
    phi = model_phases(n_phases)
    Cinv = np.linalg.inv(gait_estimate.covariance_at(phi))  # (N, n, n)
    base = parametrization.shapes(p0, phi + offset)

    def Z(alpha):
        return mahalanobis_distance(parametrization.shapes(p0 + alpha * direction, phi + offset) - base, Cinv)

    # first guess from the quadratic growth of Z for a parametrization linear in p
    z1 = Z(1.0)
    hi = np.sqrt(threshold / z1) if z1 > 0 else 1.0
    lo = 0.0
    while Z(hi) < threshold:
        lo, hi = hi, 2 * hi
        if hi > 1e12:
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
    all cycles so far. Indexing by field name (``record["radius"]``) is
    supported (with ``get``, ``keys``, ``items``), as for the dicts of earlier versions.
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
        missing = sorted(n for n in names - set(d) if n not in ("cycles_used", "wall_time_s"))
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
        The parameters after the last step (of each gait of a library).
    params : ndarray (nit + 1, P) or (nit + 1, K, P)
        Every iterate, the start first.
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
    return OptimizationResult(
        x=params[-1], params=params, nit=done, success=not stopped, message=msg,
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
        What to maximise (default :class:`~geogait.objectives.Efficiency`);
        a library objective of K gaits makes the iterates (K, P).

    Keyword-only: ``iterations`` (30), ``cycles`` per trial (30), ``threshold``
    (9.5) and ``rtol`` (0.05) of the step search, ``n_phases`` at which
    candidates are sampled (128), ``fd_step`` of the gradient (1e-4),
    ``backtrack`` when the model predicts the full step to be worse (False),
    ``adaptive`` trust-region radius (True; False is the thesis's fixed threshold),
    ``noise_aware`` judging of steps by the trials' standard errors (True) and
    the radius floor ``min_radius`` (1e-3) (see :meth:`_radius`), ``momentum``
    (0.5; 0 is the thesis's plain gradient direction), ``fit_options`` for
    :func:`~geogait.pipeline.fit_models`, ``checkpoint`` (a path or None),
    ``progress`` (True: a bar in a terminal, lines otherwise; False; or a
    reporter, :mod:`geogait.progress`), ``callback`` (scipy's
    ``callback(intermediate_result)``; ``callback(iteration, record)`` is
    still accepted), ``trial_timeout`` (seconds a trial may take before the
    run stops with :class:`TrialTimeoutError`; None waits for ever), ``limits``
    (a :class:`~geogait.hardware.JointLimits`: every gait is checked against
    them, and always against plausibility, before its trial is run).
    """

    def __init__(self, source, parametrization: GaitParametrization, objective=None, *,
                 iterations: int = 30, cycles: float = 30, threshold: float = DEFAULT_THRESHOLD,
                 rtol: float = DEFAULT_RTOL, n_phases: int = DEFAULT_N_PHASES, fd_step: float = DEFAULT_FD_STEP,
                 backtrack: bool = False, adaptive: bool = True, noise_aware: bool = True,
                 min_radius: float = DEFAULT_MIN_RADIUS, momentum: float = DEFAULT_MOMENTUM,
                 fit_options: dict | None = None, checkpoint=None, progress=True, callback=None,
                 trial_timeout: float | None = None, limits=None):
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
        self.source, self.parametrization = source, parametrization
        self.objective = Efficiency() if objective is None else objective
        self.library = as_library(self.objective)
        self.is_library = isinstance(self.objective, LibraryObjective)
        self.iterations, self.cycles = int(iterations), float(cycles)
        self.threshold, self.rtol, self.n_phases, self.fd_step = float(threshold), float(rtol), int(n_phases), float(fd_step)
        self.backtrack, self.adaptive = bool(backtrack), bool(adaptive)
        self.min_radius = float(min_radius)
        self.momentum = float(momentum)
        self.noise_aware = bool(noise_aware)
        self.fit_options = dict(fit_options or {})
        self.checkpoint = None if checkpoint is None else Path(checkpoint)
        self.progress = get_reporter(progress)
        self.callback = callback
        if trial_timeout is not None and not (np.isfinite(trial_timeout) and trial_timeout > 0):
            raise InputError(f"GaitOptimizer: trial_timeout must be positive seconds or None, got {trial_timeout!r}")
        self.trial_timeout = None if trial_timeout is None else float(trial_timeout)
        from .hardware import JointLimits, check_plausible_limits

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
    def step(self, p, rng, previous=None, previous_step=None):
        """Run one trial per gait at parameters ``p`` and return ``(p_next, record)``.

        ``previous`` is the record of the iteration before (None for the
        first): with ``adaptive=True`` the step it proposed, which led to
        ``p``, is judged by this iteration's measurement, and the radius set
        accordingly. ``previous_step`` is the step that led to ``p``, for the
        momentum direction (None for the first).
        """
        P = self._as_library_params(p)
        K = self.n_gaits
        prev_steps = None if previous_step is None else np.asarray(previous_step, dtype=float).reshape(P.shape)
        models, offsets, regs, nets, lengths, cycles = [], [], [], [], [], 0.0
        for k in range(K):  # trials one after another, on one random stream
            gait = self.parametrization.gait(P[k])
            self._check_gait(gait, k)
            trajectory = self._run_trial(gait, rng)
            fitted, regularised = self._fit(trajectory)
            if fitted.group != self.library.group:
                raise InputError(f"GaitOptimizer: the trial's poses are on {fitted.group!r} but the objective "
                                 f"scores motions on {self.library.group!r}; construct the objective with "
                                 f"group={fitted.group.name!r}")
            _, offset = fitted.gait.aligned_to(gait)  # commanded phase = estimated phase + offset
            measured = measure_cycles(trajectory, fitted.phase + offset)  # cycles start at commanded phase 0
            models.append(GaitModel(fitted, self.parametrization, offset=offset, n_phases=self.n_phases))
            offsets.append(float(offset))
            regs.append(regularised)
            nets.append(measured.net)
            lengths.append(measured.length)
            cycles += float(trajectory.duration / fitted.gait.period)
        group = self.library.group
        mean_nets = np.stack([group.mean(n, axis=0) for n in nets])
        mean_lengths = np.array([length.mean() for length in lengths])
        measured = float(self.library(mean_nets, mean_lengths))
        measured_se = _library_standard_error(self.library, nets, lengths)
        radius = self._radius(previous, measured, measured_se)

        now = [m.predict(P[k][None]) for k, m in enumerate(models)]
        now_nets = np.concatenate([pr.net for pr in now])  # (K, *pose)
        now_costs = np.concatenate([pr.cost for pr in now])  # (K,)

        def library_value(k, candidates):
            """The library objective with gait k at candidate parameters (B, P), the others as they are."""
            pred = models[k].predict(candidates)
            B = candidates.shape[0]
            all_nets = np.broadcast_to(now_nets, (B,) + now_nets.shape).copy()
            all_costs = np.broadcast_to(now_costs, (B, K)).copy()
            all_nets[:, k] = pred.net
            all_costs[:, k] = pred.cost
            return self.library(all_nets, all_costs)

        predicted = float(self.library(now_nets, now_costs))
        if not np.isfinite(predicted) and np.all(np.isfinite(now_nets)) and np.all(np.isfinite(now_costs)):
            raise NonFiniteStepError(
                f"GaitOptimizer.step: the objective {self.library.name!r} returned {predicted} for the predicted "
                f"motion of the current gait (net {np.round(now_nets, 4).tolist()}, cost "
                f"{np.round(now_costs, 4).tolist()}); nothing was saved. Check the objective")
        P_next, alphas, zs, grad_norms = P.copy(), [], [], []
        for k in range(K):
            grad = finite_difference_gradient(lambda c: library_value(k, c), P[k], self.fd_step)
            direction = grad
            prev = None if prev_steps is None else prev_steps[k]
            if self.momentum and prev is not None and np.any(prev) and np.any(grad):
                direction = grad / np.linalg.norm(grad) + self.momentum * prev / np.linalg.norm(prev)
            alpha, z = mahalanobis_step(self.parametrization, P[k], direction, models[k].fitted.gait,
                                        offset=offsets[k], threshold=self.threshold * radius, rtol=self.rtol,
                                        n_phases=self.n_phases)
            if self.backtrack and alpha > 0:
                fractions = 0.5 ** np.arange(BACKTRACK_HALVINGS + 1)  # 1, 1/2, ..., 1/64
                values = library_value(k, P[k][None] + (alpha * fractions)[:, None] * direction)
                better = np.flatnonzero(values > predicted)
                alpha = float(alpha * fractions[better[0] if better.size else -1])
            P_next[k] = P[k] + alpha * direction
            bad = [name for name, v in (("gradient", grad), ("direction", direction), ("step size", alpha),
                                        ("next parameters", P_next[k])) if not np.all(np.isfinite(v))]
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
        nxt = [m.predict(P_next[k][None]) for k, m in enumerate(models)]
        predicted_next = float(self.library(np.concatenate([pr.net for pr in nxt]),
                                            np.concatenate([pr.cost for pr in nxt])))
        record = IterationRecord(
            measured_objective=measured, measured_se=measured_se, predicted_objective=predicted,
            predicted_next=predicted_next, step_size=self._per_gait(alphas), mahalanobis_limit=self._per_gait(zs),
            gradient_norm=self._per_gait(grad_norms), phase_offset=self._per_gait(offsets),
            regularised=self._per_gait(regs), radius=float(radius), cycles=cycles,
            measured_net=self._per_gait([n.tolist() for n in mean_nets]),
            measured_cost=self._per_gait([float(c) for c in mean_lengths]))
        return (P_next[0] if not self.is_library else P_next), record

    def _check_gait(self, gait, k):
        """Refuse, before the trial, a gait beyond plausibility or beyond ``limits`` (:func:`~geogait.hardware.check_plausible_gait`).

        The joint speed is judged with the source's ``period`` (a robot's, or a
        simulator's nominal one); a source without one is judged on its angles
        only, at a nominal period of one time unit per radian of phase.
        """
        from .hardware import check_plausible_gait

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
        ``fit_options`` are left as given (the error is raised).
        Returns ``(fitted, regularised)``.
        """
        try:
            return fit_models(trajectory, **self.fit_options), False
        except ModelFitError:
            if "connection" in self.fit_options or "metric" in self.fit_options:
                raise
            from .models import StokesConnectionModel, StokesMetricModel

            opts = dict(self.fit_options, connection=StokesConnectionModel(ridge=RIDGE_FALLBACK),
                        metric=StokesMetricModel(ridge=RIDGE_FALLBACK))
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
        if resume and self.checkpoint is not None and self.checkpoint.exists():
            history, rng_state = self.load_checkpoint(rng)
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
                prev_step = (p - np.asarray(history["params"][-2])) if len(history["params"]) > 1 else None
                p, record = self.step(p, rng, history["records"][-1] if history["records"] else None, prev_step)
                cycles_used += record.cycles
                record = dataclasses.replace(record, cycles_used=cycles_used,
                                             wall_time_s=time.perf_counter() - t0)
                history["records"].append(record)
                history["params"].append(p.tolist())
                if self.checkpoint is not None:
                    self._save(history, rng)
                self.progress.update(k + 1, f"{cycles_used:.0f} cycles, {self.library.name} measured "
                                            f"{record.measured_objective:.4g}, predicted "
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

    def _radius(self, previous, measured: float, measured_se: float = 0.0) -> float:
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
        between ``min_radius`` and 1 (the thesis's threshold). Without the
        noise allowance (``noise_aware=False``, the classic rule) noisy
        measurements of small steps shrink the radius far more often than
        they grow it.
        """
        if not self.adaptive or previous is None:
            return 1.0
        gain_pred = previous["predicted_next"] - previous["predicted_objective"]
        gain_meas = measured - previous["measured_objective"]
        sigma = float(np.hypot(previous.get("measured_se", 0.0), measured_se)) if self.noise_aware else 0.0
        r = previous["radius"]
        if gain_pred <= 0 or (gain_meas < RHO_FAIL * gain_pred and gain_meas < gain_pred - NOISE_SIGMAS * sigma):
            r = r / RADIUS_SHRINK
        elif gain_meas > RHO_SUCCEED * gain_pred or gain_pred < sigma:
            r = min(1.0, RADIUS_GROW * r)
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
        records, every iterate's shape and finiteness, and the random state
        against ``rng``'s bit generator (default PCG64). A damaged, crafted or
        foreign file raises :class:`CheckpointError` (or
        :class:`~geogait.fileio.FileFormatError` for broken JSON) naming it.
        """
        where = f"GaitOptimizer: checkpoint {self.checkpoint}"
        state = self._load()
        rng = np.random.default_rng() if rng is None else rng
        try:
            for q in state["history"]["params"]:
                self._as_library_params(q)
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

    def _load(self):
        payload = read_json(self.checkpoint, what="GaitOptimizer checkpoint")
        where = f"GaitOptimizer: checkpoint {self.checkpoint}"
        if not isinstance(payload, dict) or "history" not in payload:
            raise CheckpointError(f"{where} is not a geogait checkpoint")
        if payload.get("format") != "geogait-checkpoint" or payload.get("version") != _CHECKPOINT_VERSION:
            raise CheckpointError(f"{where} has format {payload.get('format')!r} version {payload.get('version')!r}, "
                                  f"not geogait-checkpoint version {_CHECKPOINT_VERSION} (checkpoints of earlier "
                                  "versions identified runs by repr; finish that run with the version that wrote "
                                  "it, or start again)")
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
        try:
            records = [IterationRecord.from_dict(r) for r in history["records"]]
        except (CheckpointError, TypeError) as exc:
            raise CheckpointError(f"{where} has a malformed iteration record ({exc})") from None
        if "rng_state" not in payload:
            raise CheckpointError(f"{where} has no random state")
        return {"history": {"params": history["params"], "records": records}, "rng_state": payload["rng_state"]}
