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
  :meth:`~geogait.optimize.stepper.StepperMixin._radius`), judged against the trials' noise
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

The run returns an :class:`~geogait.optimize.result.OptimizationResult` whose
``records`` are :class:`~geogait.optimize.result.IterationRecord` objects and
whose ``status`` (:class:`~geogait.optimize.result.Status`) says what to do
next; a ``callback(intermediate_result)`` in scipy's manner sees the result so
far after each iteration and may raise ``StopIteration`` to stop cleanly (the
checkpoint is written before). A user's own robot loop drives the same
iterations through :meth:`GaitOptimizer.ask` and :meth:`GaitOptimizer.tell`
(:mod:`geogait.optimize.asktell`); :meth:`GaitOptimizer.run` is that loop with
the trial source as the robot.

The pieces live in modules of their own: :mod:`~geogait.optimize.gradient`
(predictions of candidate gaits, gradients, the Mahalanobis step),
:mod:`~geogait.optimize.stepper` (the step of one iteration and the trust
radius), :mod:`~geogait.optimize.result` (records, status, result),
:mod:`~geogait.optimize.checkpoint` (saving and checking checkpoints),
:mod:`~geogait.optimize.asktell`; their public names are importable from here
as before.
"""

from __future__ import annotations

import inspect
import threading
import time
from pathlib import Path

import numpy as np

from geogait.errors import InputError, InputTypeError, refuse_unknown
from geogait.data.measure import measure_cycles
from geogait.models import ModelFitError
from geogait.optimize.asktell import AskTellError, AskTellMixin, RunState, one_blas_thread
from geogait.optimize.checkpoint import (CHECKPOINT_VERSION, MAX_RECORD_MAGNITUDE, MAX_STEP_NOTE_CHARS,  # noqa: F401
                                         TRIAL_REPLAY_RTOL, CheckpointMixin, _check_record_fields, _count_ok,
                                         _RECORD_FIELD_RANGES, _RECORD_FIELD_TYPES, _record_error, _restore_state)
from geogait.optimize.gradient import (DEFAULT_FD_STEP, DEFAULT_N_PHASES, MAX_STEP_ALPHA, MOTION_FD_STEP,  # noqa: F401
                                       SE_BATCHES, SUDS_MODEL, GaitModel, ModelObjective, StepSearchError,
                                       _batch_standard_error, _finite_rows, _library_standard_error, chain_gradient,
                                       finite_difference_gradient, mahalanobis_step)
from geogait.optimize.objectives import LibraryObjective, as_library
from geogait.optimize.optimizer_options import _bag_property, _callback_style, _objective, _option_bag, _same  # noqa: F401
from geogait.optimize.parametrize import MAX_CHECKPOINT_PARAMETER, GaitParametrization  # noqa: F401
from geogait.optimize.predict import model_phases, predict_cycle, predict_suds_cycle  # noqa: F401
from geogait.optimize.result import (STALL_REJECTIONS, CheckpointError, IterationRecord,  # noqa: F401
                                     NonFiniteStepError, OptimizationResult, Status, TrialTimeoutError,
                                     completion_status, make_result)
from geogait.optimize.stepper import (AUTO_QN_MIN_TRIALS, BACKTRACK_HALVINGS, GROW_ON_CLEAR_GAIN,  # noqa: F401
                                      LIBRARY_FRACTIONS, NOISE_SIGMAS, RADIUS_GROW, RADIUS_SHRINK, RHO_FAIL,
                                      RHO_FAIL_GROW, RHO_SUCCEED, StepperMixin)
from geogait.optimize.steps import (DEFAULT_INITIAL_RADIUS, DEFAULT_MAX_RADIUS, DEFAULT_MIN_RADIUS,  # noqa: F401
                                    DEFAULT_MOMENTUM, DEFAULT_RTOL, DEFAULT_STEP_RULE, DEFAULT_THRESHOLD, STEP_RULES,
                                    StepRule)
from geogait.optimize.trials import DEFAULT_POOL, DEFAULT_POOL_SCALE, Pooling, RunMemory, TrialData, pooled_models
from geogait.phase.gait import mahalanobis_distance
from geogait.phase.phaser import PHASER_MIN_CYCLES
from geogait.models.fitting import fit_models
from geogait.progress import get_reporter

__all__ = ["ModelObjective", "GaitModel", "finite_difference_gradient", "chain_gradient", "mahalanobis_step", "GaitOptimizer",
           "IterationRecord", "OptimizationResult", "Status", "CheckpointError", "NonFiniteStepError", "StepSearchError",
           "TrialTimeoutError", "AskTellError", "RIDGE_FALLBACK", "DEFAULT_THRESHOLD", "THESIS_RULE", "RunMemory",
           "StepRule", "Pooling"]

#: The old private name of :func:`~geogait.optimize.result.make_result` (kept for callers of earlier versions).
_make_result = make_result
_CHECKPOINT_VERSION = CHECKPOINT_VERSION

#: Relative ridge of the refit when a trial leaves a phase's design rank-deficient.
RIDGE_FALLBACK = 1e-6
#: Cycles per trial: with the earlier trials pooled into each step's models, short trials buy more
#: steps for the same robot time (benchmarks/sample_efficiency.py; the thesis uses 30).
DEFAULT_CYCLES = 10
#: Two rounds command the same gait when Z (eq. 2.22, in the first's noise) is below this; their
#: measurements are then pooled into one estimate of that gait's objective.
SAME_GAIT_Z = 0.5
SAME_GAIT_PHASES = 64
#: Seconds the optimizer waits for a trial source to stop after cancelling it (trial timeout, Ctrl-C).
CANCEL_GRACE = 5.0
#: The options that make :class:`GaitOptimizer` follow the thesis's rule (§2.6.2) exactly: a
#: fixed threshold, the plain gradient direction, each step from the newest trial alone.
THESIS_RULE = {"adaptive": False, "momentum": 0.0, "pool": 0, "reject": False, "step_rule": "gradient",
               "max_radius": 1.0, "initial_radius": 1.0, "command_map": False, "model_choice": False}
#: The keywords of :class:`GaitOptimizer` that are fields of its :class:`~geogait.optimize.steps.StepRule`
#: and :class:`~geogait.optimize.trials.Pooling` option bags (given either way, not both).
STEP_KEYWORDS = tuple(f for f in StepRule.__dataclass_fields__)
POOLING_KEYWORDS = tuple(f for f in Pooling.__dataclass_fields__)


class GaitOptimizer(AskTellMixin, CheckpointMixin, StepperMixin):
    """Iterate trial -> phase -> model -> gradient -> step (thesis §2.6); see the module docstring.

    Parameters
    ----------
    source : object with ``run(gait, cycles, rng) -> Trajectory``, or None
        The robot, simulator or recorded-data adapter; ``gait`` is a callable
        of phase. An ask/tell loop (:meth:`ask`, :meth:`tell`) runs its own
        trials; the source then only lends its ``period``, and may be None
        (:meth:`run` then refuses to start).
    parametrization : GaitParametrization
        Of each gait (a library's gaits share it).
    objective : Objective, LibraryObjective or str, optional
        What to maximise: an objective, or a name registered in
        :mod:`geogait.registry` (``"straight"``, ``"efficiency"``, ...); default
        :data:`geogait.registry.DEFAULT_OBJECTIVE` (``"straight"``). A library
        objective of K gaits makes the iterates (K, P).
    step : StepRule or dict, optional
        The step rule's options (:class:`~geogait.optimize.steps.StepRule`);
        or give its fields as keywords (``threshold``, ``rtol``,
        ``step_rule``, ``adaptive``, ``noise_aware``, ``min_radius``,
        ``max_radius``, ``initial_radius``, ``momentum``, ``reject``,
        ``backtrack``), not both.
    pooling : Pooling or dict, optional
        Which earlier trials enter each step's models
        (:class:`~geogait.optimize.trials.Pooling`); or ``pool`` and
        ``pool_scale`` as keywords, not both.
    iterations : int, default 30
        Iterations (trials, or rounds of K trials for a library) of :meth:`run`.
    cycles : float, default 10
        Cycles per trial.
    n_phases : int, default 128
        Phases at which candidate gaits are sampled.
    fd_step : float, default 1e-4
        Step of the finite-difference gradient (parameter units).
    fit_options : dict, optional
        Keywords of :func:`~geogait.models.fitting.fit_models`.
    checkpoint : path, optional
        Where the run is saved after every iteration (and its trials beside it), for ``resume=True``.
    progress : bool or reporter, default True
        A bar in a terminal, lines otherwise; False; or a :mod:`geogait.progress` reporter.
    callback : callable, optional
        scipy's ``callback(intermediate_result)`` (``callback(iteration,
        record)`` is still accepted); raising ``StopIteration`` stops the run.
    trial_timeout : float, optional
        Seconds a trial may take before the run stops with :class:`TrialTimeoutError`; None waits for ever.
    limits : JointLimits, optional
        Every gait is checked against them (and always against plausibility)
        before its trial; :meth:`ask` then also returns the clamped set-point table.
    command_map : bool, default True
        Learn the commanded -> executed map from every trial.
    model_choice : bool, default False
        Choose the connection model at each step by held-out Gamma.

    Other Parameters
    ----------------
    step_rule : str, default "auto"
        :attr:`StepRule.step_rule <geogait.optimize.steps.StepRule>`: ``"gradient"``, ``"natural"``,
        ``"trust_region"``, ``"quasi_newton"`` or ``"auto"``.
    threshold : float, default 9.5
        The Mahalanobis threshold of a step (eq. 2.22, thesis §2.6.2).
    rtol : float, default 0.05
        Relative tolerance of the bisection on ``Z(alpha) = threshold``.
    adaptive : bool, default True
        An adaptive trust radius on the threshold (False: the thesis's fixed threshold).
    noise_aware : bool, default True
        Judge a step's realised gain against the trials' standard errors.
    min_radius : float, default 1e-3
        Floor of the adaptive radius, a fraction of the threshold in (0, 1].
    max_radius : float, default 16
        Ceiling of the adaptive radius, a multiple of the threshold (>= 1).
    initial_radius : float or None, default None
        The first step's radius, a multiple of the threshold; None: ``min(4, max_radius)``.
    momentum : float, default 0.5
        Heavy-ball weight of the previous step's direction (``"gradient"`` rule; 0: the thesis's).
    reject : bool, default True
        Undo a step whose trial measured worse than the best gait beyond its noise.
    backtrack : bool, default False
        Halve a ``"gradient"`` step (at most 6 times) until the model predicts an improvement.
    pool : int, default 10
        :attr:`Pooling.pool <geogait.optimize.trials.Pooling>`: at most this many earlier trials enter each
        step's models (0: the newest trial alone).
    pool_scale : float, default 1
        :attr:`Pooling.pool_scale <geogait.optimize.trials.Pooling>`: the pooling scale, in units of the
        step threshold.
    **unknown
        Refused: any other keyword raises :class:`~geogait.errors.UnknownOptionError` naming it.

    Raises
    ------
    InputError, InputTypeError
        A bad value (the message names it), both a bag and its keywords.
    UnknownOptionError
        An unknown keyword.
    UnknownNameError
        An objective name that is not registered.

    Examples
    --------
    >>> from geogait.optimize import GaitOptimizer, StepRule
    >>> from geogait.optimize.parametrize import EllipseBumps
    >>> from geogait.sources.runners import SimulatedTrialSource
    >>> from geogait.systems import PurcellSwimmer
    >>> opt = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), EllipseBumps(2, 4), "straight",
    ...                     step=StepRule(threshold=5.0), iterations=2, progress=False)
    >>> opt.step_options.threshold, opt.objective.name
    (5.0, 'straight')

    :data:`THESIS_RULE` holds the keywords of the thesis's rule.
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
                 step_rule: str = DEFAULT_STEP_RULE, command_map: bool = True, model_choice: bool = False,
                 step: StepRule | dict | None = None, pooling: Pooling | dict | None = None, **unknown):
        refuse_unknown("GaitOptimizer", unknown, [name for name, par in inspect.signature(GaitOptimizer.__init__)
                                                  .parameters.items() if par.kind is par.KEYWORD_ONLY])
        if source is not None and not hasattr(source, "run"):
            raise InputTypeError("GaitOptimizer: source must have a run(gait, cycles, rng) -> Trajectory method, "
                                 "or be None for an ask/tell loop that runs its own trials")
        if not isinstance(parametrization, GaitParametrization):
            raise InputTypeError(f"GaitOptimizer: parametrization must be a GaitParametrization, "
                            f"got {type(parametrization).__name__}")
        if int(iterations) != iterations or iterations < 1:
            raise InputError(f"GaitOptimizer: iterations must be a positive integer, got {iterations!r}")
        for nm, v in (("cycles", cycles), ("fd_step", fd_step)):
            if not (np.isfinite(v) and v > 0):
                raise InputError(f"GaitOptimizer: {nm} must be positive, got {v!r}")
        if cycles < PHASER_MIN_CYCLES and "phaser" not in (fit_options or {}):
            raise InputError(f"GaitOptimizer: cycles={cycles!r} per trial is too few to estimate phase "
                             f"(Phaser needs at least {PHASER_MIN_CYCLES} cycles; the thesis uses 30)")
        if callback is not None and not callable(callback):
            raise InputTypeError("GaitOptimizer: callback must be callable(intermediate_result)")
        given = locals()
        self.step_options = _option_bag(StepRule, step, {k: given[k] for k in STEP_KEYWORDS}, "step",
                                        GaitOptimizer.__init__)
        self.pooling = _option_bag(Pooling, pooling, {k: given[k] for k in POOLING_KEYWORDS}, "pooling",
                                   GaitOptimizer.__init__)
        self.command_map, self.model_choice = bool(command_map), bool(model_choice)
        self.source, self.parametrization = source, parametrization
        self.objective = _objective(objective)
        self.library = as_library(self.objective)
        self.is_library = isinstance(self.objective, LibraryObjective)
        self.iterations, self.cycles = int(iterations), float(cycles)
        self.n_phases, self.fd_step = int(n_phases), float(fd_step)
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
        self._state = None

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

        Parameters
        ----------
        p : array_like (P,) or (K, P)
            The gait (a library's gaits) to run.
        rng : numpy.random.Generator
            Handed to ``source.run`` for each trial, one after another.
        previous, previous_step : IterationRecord, array_like, optional
            The record before and the step that led to ``p`` (without ``memory``).
        memory : RunMemory, optional
            The run's trials so far; updated in place.

        Returns
        -------
        p_next : ndarray (P,) or (K, P)
            The next parameters.
        record : IterationRecord
            What this iteration measured, predicted and did.
        """
        with one_blas_thread():
            P = self._as_library_params(p)
            memory = RunMemory() if memory is None else memory
            trials = [self._trial(P[k], k, rng, memory) for k in range(self.n_gaits)]  # one after another
            return self._finish_round(P, trials, memory, previous, previous_step)

    def _finish_round(self, P, trials, memory, previous=None, previous_step=None):
        """Measure a round of K trials at parameters ``P`` (K, P), judge it, and take the step; ``(p_next, record)``."""
        K = self.n_gaits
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

    def _check_gait(self, gait, k, period=None):
        """Refuse, before the trial, a gait beyond plausibility or beyond ``limits`` (:func:`~geogait.sources.hardware.source.check_plausible_gait`).

        The joint speed is judged at ``period`` when it is given (the period of
        the table :meth:`ask` makes), else with the source's ``period`` (a
        robot's, or a simulator's nominal one); a source without one is judged
        on its angles only, at a nominal period of one time unit per radian of phase.
        """
        from geogait.sources.hardware.source import check_plausible_gait

        period = getattr(self.source, "period", None) if period is None else period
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

    # -- the loop -----------------------------------------------------------
    def run(self, p0, *, rng: np.random.Generator | None = None, seed: int | None = None,
            resume: bool = False, **unknown) -> OptimizationResult:
        """Optimise from parameters ``p0`` ((P,), or (K, P) for a library); returns an :class:`OptimizationResult`.

        The loop of :meth:`ask`, ``source.run(gait, cycles, rng)`` and
        :meth:`tell`, for ``iterations`` rounds, with the BLAS pinned to one
        thread (:func:`~geogait.optimize.asktell.one_blas_thread`) so that a
        seed gives the same run for any thread count.

        Parameters
        ----------
        p0 : array_like (P,) or (K, P)
            The start (ignored when resuming an existing checkpoint).
        rng : numpy.random.Generator, optional
            The trials' generator (its seed is then recorded as None).
        seed : int, optional
            Seed of the trials' generator; without ``rng`` or ``seed`` one is
            drawn from fresh entropy, and recorded in the result
            (``result.seed``) and the checkpoint, so the run can be repeated.
        resume : bool, default False
            Continue from :attr:`checkpoint` when it exists (``p0`` and the
            random state come from the file).
        **unknown
            Refused: any other keyword raises :class:`~geogait.errors.UnknownOptionError` before the run starts.

        Returns
        -------
        OptimizationResult
            ``x`` the best gait measured, ``fun`` its measured objective,
            ``predicted_fun`` the models' value there, ``status`` a
            :class:`~geogait.optimize.result.Status` whose ``message`` says what to do next.

        Raises
        ------
        InputError
            Both ``rng`` and ``seed``, a bad seed, or parameters of the wrong shape.
        UnknownOptionError
            An unknown keyword.
        CheckpointError, TrialTimeoutError, NonFiniteStepError, ModelFitError, PlausibilityError
            As their names say; the checkpoint holds the iterations before.

        Examples
        --------
        >>> from geogait.optimize import GaitOptimizer
        >>> from geogait.optimize.parametrize import EllipseBumps
        >>> from geogait.sources.runners import SimulatedTrialSource
        >>> from geogait.systems import PurcellSwimmer
        >>> par = EllipseBumps(2, 4)
        >>> opt = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, iterations=1, progress=False)
        >>> res = opt.run(par.reciprocal([0, 1], 1.0), seed=0)
        >>> res.nit, res.seed, res.status.value in ("completed", "converged", "stalled")
        (1, 0, True)
        """
        refuse_unknown("GaitOptimizer.run", unknown, ("rng", "seed", "resume"))
        if self.source is None:
            raise InputTypeError("GaitOptimizer.run: this optimizer has no trial source (source=None); drive it with "
                                 "start(), ask() and tell(), or give it a source with a run(gait, cycles, rng) method")
        self._start(p0, rng=rng, seed=seed, resume=resume, where="GaitOptimizer.run")
        state = self._state
        style = None if self.callback is None else _callback_style(self.callback)
        status = None
        self.progress.start(self.iterations, "iteration")
        try:
            with one_blas_thread():
                for k in range(len(state.history["records"]), self.iterations):
                    record = self._run_round(state)
                    if self._report(k, record, style, state):
                        status = Status.STOPPED if k + 1 < self.iterations else None
                        state.status = status  # result() then says what run() returned
                        break
        except KeyboardInterrupt:
            state.status = Status.INTERRUPTED
            raise
        except TrialTimeoutError:
            state.status = Status.TRIAL_TIMEOUT
            raise
        except (ModelFitError, NonFiniteStepError, StepSearchError):
            state.status = Status.MODEL_FAILURE
            raise
        finally:
            self.progress.close()
        return self.result(status)

    def _run_round(self, state: RunState):
        """One round of the loop: ask, run on the source, tell, for each of the K gaits; the round's record."""
        record = None
        for _ in range(self.n_gaits):
            if state.asked is None:
                state.asked, state.asked_for = self._make_proposal(state, table=False), None
            proposal = state.asked
            if state.t0 is None:
                state.t0 = time.perf_counter()
            record = self.tell(self._run_trial(proposal.gait, state.rng))
        return record

    def _report(self, k: int, record, style, state: RunState) -> bool:
        """Progress and the callback after iteration ``k``; True when the callback stops the run."""
        self.progress.update(k + 1, f"{state.cycles_used:.0f} cycles, {self.library.name} measured "
                                    f"{record.measured_objective:.4g}"
                                    f"{'' if record.accepted else ' (rejected)'}, predicted "
                                    f"{record.predicted_objective:.4g} -> next {record.predicted_next:.4g}")
        if style is None:
            return False
        try:
            if style == "legacy":
                self.callback(k, record)
            elif style == "keyword":
                self.callback(intermediate_result=self.result(Status.IN_PROGRESS))
            else:
                self.callback(self.result(Status.IN_PROGRESS))
        except StopIteration:
            return True
        return False


for _name in STEP_KEYWORDS:
    setattr(GaitOptimizer, _name, _bag_property("step_options", _name))
for _name in POOLING_KEYWORDS:
    setattr(GaitOptimizer, _name, _bag_property("pooling", _name))
del _name
