"""What a run of :class:`~geogait.optimize.optimizer.GaitOptimizer` returns: records, status and result.

Each iteration leaves an :class:`IterationRecord`; a run (or an ask/tell loop
so far) is summed up by an :class:`OptimizationResult`, a
:class:`scipy.optimize.OptimizeResult` whose ``status`` is a :class:`Status`
that says what to do next, whose ``fun`` is the *measured* objective at ``x``
(the best gait measured) and ``predicted_fun`` the models' value there.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass

import numpy as np
from scipy.optimize import OptimizeResult

from geogait.errors import GeogaitError

__all__ = ["IterationRecord", "OptimizationResult", "Status", "CheckpointError", "NonFiniteStepError",
           "TrialTimeoutError", "make_result", "completion_status", "STALL_REJECTIONS", "CONVERGED_STEPS"]

#: A run whose last this many trials were all rejected has stalled (:attr:`Status.STALLED`).
STALL_REJECTIONS = 3
#: A run whose last this many steps were each predicted to gain less than their trial's standard error
#: has converged (:attr:`Status.CONVERGED`): the models see no gain the trials could measure.
CONVERGED_STEPS = 3


class CheckpointError(GeogaitError, ValueError):
    """A checkpoint belongs to another run, or is not a geogait checkpoint."""


class NonFiniteStepError(GeogaitError, FloatingPointError):
    """A trial's model gave a non-finite prediction, gradient or step; nothing was saved for it."""


class TrialTimeoutError(GeogaitError, TimeoutError):
    """A trial source did not return within the optimizer's ``trial_timeout``."""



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

    Attributes
    ----------
    measured_objective : float
        The objective of this round's trials, from the mean net motion and mean metric length per cycle.
    measured_se : float
        Its standard error (batch means over the trials' cycles).
    predicted_objective : float
        The models' prediction of the objective at the gait the step started from (the incumbent).
    predicted_next : float
        The models' prediction at the proposed next gait.
    step_size : float or list
        The step: ``alpha`` along the direction for the ``"gradient"`` rule, ``|dp|`` (parameter units)
        for the others.
    mahalanobis_limit : float or list
        The Mahalanobis distance Z (eq. 2.22) the step reaches.
    gradient_norm : float or list
        ``|grad|`` of the model objective in the parameters.
    phase_offset : float or list
        Commanded minus estimated phase of the incumbent's trial, rad.
    regularised : bool or list
        Whether the models were refitted with a ridge (a rank-deficient trial).
    radius : float
        The adaptive trust radius, a multiple of the threshold.
    cycles : float
        Cycles of every trial of this iteration.
    measured_net : list
        Mean net motion per cycle of the trial, a pose (SE(2): x, y in body lengths, theta in rad).
    measured_cost : float or list
        Mean metric length per cycle.
    cycles_used : float, default NaN
        Cycles of every trial so far.
    wall_time_s : float, default NaN
        Wall-clock seconds from asking for the round's first gait to recording the round.
    accepted : bool, default True
        Whether this trial became the incumbent.
    incumbent : int, default -1
        The iteration (0-based) whose gait the proposed step started from.
    n_pooled : int or list, default 1
        Trials whose samples entered each gait's models.
    model : dict or list, default {}
        The automatic model choice (``model_choice=True``), else empty.
    best : int, default -1
        The best gait's iteration so far.
    best_objective : float, default NaN
        Its pooled measured objective.
    best_se : float, default NaN
        Its standard error.
    step_note : str, default ""
        Why the proposed step was shortened; empty when it was not.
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
        """The field ``key``, or ``default`` when there is no such field (as :meth:`dict.get`).

        Parameters
        ----------
        key : str
            A field name.
        default : object, default None
            Returned for a name that is not a field.

        Returns
        -------
        object
        """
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
        """Rebuild a record from :meth:`to_dict` (as a checkpoint stores it; null read back as NaN).

        Parameters
        ----------
        d : dict
            The fields by name; names that are not fields are ignored, the defaulted ones may be missing.

        Returns
        -------
        IterationRecord

        Raises
        ------
        CheckpointError
            If ``d`` is not a dict or lacks a field without a default.
        """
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


class Status(enum.Enum):
    """How a run of :class:`~geogait.optimize.optimizer.GaitOptimizer` ended; :attr:`message` says what next.

    Members
    -------
    COMPLETED
        Every iteration ran.
    CONVERGED
        Every iteration ran, and the models predicted each of the last
        :data:`CONVERGED_STEPS` steps to gain less than its trial's standard
        error: no gain the trials could measure.
    STALLED
        Every iteration ran, but the last :data:`STALL_REJECTIONS` trials were
        all rejected, or the trust radius sits at its floor.
    STOPPED
        The callback raised ``StopIteration`` before the iterations were done.
    INTERRUPTED
        Ctrl-C (``KeyboardInterrupt``) stopped the run.
    TRIAL_TIMEOUT
        A trial did not return within ``trial_timeout``.
    MODEL_FAILURE
        A trial's models could not be fitted, or gave a non-finite prediction or step.
    IN_PROGRESS
        An ask/tell loop (or a callback) looking at the run so far.
    """

    COMPLETED = "completed"
    CONVERGED = "converged"
    STALLED = "stalled"
    STOPPED = "stopped"
    INTERRUPTED = "interrupted"
    TRIAL_TIMEOUT = "trial timeout"
    MODEL_FAILURE = "model failure"
    IN_PROGRESS = "in progress"

    @property
    def message(self) -> str:
        """What the status means and what to do next (one sentence).

        Returns
        -------
        str
        """
        return _STATUS_MESSAGES[self]

    @property
    def success(self) -> bool:
        """True when the run did what it was asked (every iteration, or still going).

        Returns
        -------
        bool
        """
        return self in (Status.COMPLETED, Status.CONVERGED, Status.STALLED, Status.IN_PROGRESS)


_STATUS_MESSAGES = {
    Status.COMPLETED: "x is the best gait measured; to go on, resume from the checkpoint with more iterations",
    Status.CONVERGED: "the models predict no gain the trials could measure: x is near an optimum of the "
                      "models; confirm it with a longer trial, or stop here",
    Status.STALLED: "the last trials were rejected or the trust radius reached its floor: the models do not "
                    "predict the plant near x; lengthen the trials (cycles=), lower the noise, or restart from x",
    Status.STOPPED: "the callback stopped the run; run again with resume=True (and the same checkpoint) to "
                    "continue",
    Status.INTERRUPTED: "the run was interrupted; run again with resume=True (and the same checkpoint) to "
                        "continue from the last saved iteration",
    Status.TRIAL_TIMEOUT: "a trial did not return in time; check the robot or simulator (or raise "
                          "trial_timeout), then resume from the checkpoint",
    Status.MODEL_FAILURE: "a trial's models failed (no fit, or a non-finite prediction); check the trial "
                          "(enough cycles? a power channel?) and the objective, then resume from the checkpoint",
    Status.IN_PROGRESS: "the run is under way; ask() for the next gait and tell() its trial",
}


class OptimizationResult(OptimizeResult):
    """The result of :meth:`GaitOptimizer.run` (or of an ask/tell loop), a :class:`scipy.optimize.OptimizeResult`.

    Attributes
    ----------
    x : ndarray (P,) or (K, P)
        The best gait measured (the accepted gait with the highest lower
        confidence bound of its pooled measurements; the start's parameters
        when no trial ran).
    fun : float
        The *measured* objective at ``x`` (its pooled measurement, as scipy's
        ``fun`` is the objective at ``x``); NaN when no trial ran.
    predicted_fun : float
        The models' prediction of the objective at ``x`` (from the models
        fitted around it, the last time a step started from it).
    best_iteration, best_objective, best_se
        The iteration (0-based) of ``x``, its pooled measured objective (=
        ``fun``) and standard error (batch means; the winner of many noisy
        trials is likely to have measured above its true value by about this much).
    x_last : ndarray
        The parameters after the last step (proposed, not yet run).
    incumbents : ndarray (nit + 1, P) or (nit + 1, K, P)
        The gait each step started from: row 0 the start, row i + 1 the
        incumbent after iteration i (the recommended gait after i + 1 trials).
    params : ndarray (nit + 1, P) or (nit + 1, K, P)
        Every iterate, the start first (row i is the gait run in iteration i).
    nit : int
        Iterations (trials, or trial rounds for a library) done.
    status : Status
        How the run ended; ``status.message`` says what to do next.
    success : bool
        ``status.success``: False when the run was stopped before its iterations were done.
    message : str
        The status, the iterations done and what to do next.
    seed : int or None
        The seed of the run's random generator (drawn from fresh entropy and
        recorded when none was given; None when a generator was passed).
    records : list of IterationRecord
    measured_objective, predicted_objective, predicted_next, step_size,
    mahalanobis_limit, gradient_norm, cycles_used : ndarray
        Per-iteration arrays of the records' fields (per-gait fields have a
        trailing axis K for a library).
    """

    def summary(self) -> str:
        """A few lines: status, iterations and cycles, the best gait's measured and predicted objective.

        Returns
        -------
        str
        """
        cycles = float(self.cycles_used[-1]) if len(self.cycles_used) else 0.0
        lines = [f"GaitOptimizer result: {self.status.value} after {self.nit} iterations "
                 f"({cycles:.0f} cycles; seed {self.seed})",
                 f"  best gait: iteration {self.best_iteration}, measured objective {self.fun:.6g} "
                 f"+- {self.best_se:.3g}, predicted {self.predicted_fun:.6g}",
                 f"  accepted trials: {sum(bool(r.get('accepted', True)) for r in self.records)} of {self.nit}",
                 f"  next: {self.status.message}"]
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (f"OptimizationResult(status={self.status.value!r}, nit={self.nit}, fun={self.fun:.6g}, "
                f"predicted_fun={self.predicted_fun:.6g}, best_iteration={self.best_iteration}, "
                f"x.shape={tuple(np.shape(self.x))}, seed={self.seed})")

    __str__ = __repr__


def completion_status(records, min_radius: float) -> Status:
    """The status of a run that did all its iterations: STALLED, CONVERGED or COMPLETED.

    Parameters
    ----------
    records : list of IterationRecord
        The run's records.
    min_radius : float
        The trust radius's floor (a radius at it means the steps kept failing).

    Returns
    -------
    Status
    """
    if not records:
        return Status.COMPLETED
    last = records[-1]
    tail = records[-STALL_REJECTIONS:]
    if (len(tail) == STALL_REJECTIONS and not any(r.get("accepted", True) for r in tail)) or \
            float(last["radius"]) <= min_radius:
        return Status.STALLED
    def small(r):
        gain = float(r["predicted_next"]) - float(r["predicted_objective"])
        se = float(r.get("measured_se", np.nan))
        return bool(np.isfinite(gain) and np.isfinite(se) and gain <= se)

    if len(records) >= CONVERGED_STEPS and all(small(r) for r in records[-CONVERGED_STEPS:]):
        return Status.CONVERGED
    return Status.COMPLETED


def _predicted_at(records, best) -> float:
    """The models' prediction at round ``best``: the last record whose step started from it."""
    for r in reversed(records):
        if int(r.get("incumbent", -1)) == best:
            return float(r["predicted_objective"])
    return float("nan")


def make_result(history, *, status: Status = Status.COMPLETED, seed=None) -> OptimizationResult:
    """The :class:`OptimizationResult` of a run's history (``{"params": [...], "records": [...]}``).

    Parameters
    ----------
    history : dict
        ``params`` (nit + 1 iterates, the start first) and ``records`` (nit :class:`IterationRecord`).
    status : Status
        How the run ended.
    seed : int or None
        The run's seed, recorded in the result.

    Returns
    -------
    OptimizationResult
    """
    recs = history["records"]
    params = np.asarray(history["params"], dtype=float)
    arr = lambda key: np.array([r[key] for r in recs], dtype=float)
    done = len(recs)
    what = {Status.STOPPED: f"stopped by the callback after {done} iterations",
            Status.IN_PROGRESS: f"{done} iterations so far"}.get(status, f"{status.value}: {done} iterations done")
    if status in (Status.COMPLETED, Status.CONVERGED, Status.STALLED):
        what = f"completed {done} iterations" + ("" if status is Status.COMPLETED else f" ({status.value})")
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
        params=params, nit=done, status=status, success=status.success, message=f"{what}; {status.message}",
        fun=best_value, predicted_fun=_predicted_at(recs, best) if best is not None else np.nan, seed=seed,
        measured_objective=arr("measured_objective"), predicted_objective=arr("predicted_objective"),
        predicted_next=arr("predicted_next"), step_size=arr("step_size"), mahalanobis_limit=arr("mahalanobis_limit"),
        gradient_norm=arr("gradient_norm"), cycles_used=arr("cycles_used"), records=list(recs))
