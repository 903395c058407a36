"""Automatic model choice by held-out Gamma (thesis Gamma: eq. 4.32 and the RMS form of §4.2.4).

Which block list should a trial be modelled with: eq. 2.13 alone, eq. 2.13
with the second-order term ``sym(delta (x) delta)``, or (when it exists) the
perturbed-Stokes list? :func:`choose_model` answers it from the trial itself,
by k-fold cross-validation over whole cycles:

1. **Cycles.** Every sample carries a cycle label (``cycle=``; by default
   :func:`cycles_from_phase`: a new cycle each time the unwrapped phase passes
   a multiple of 2 pi, i.e. the Poincaré section at phase 0). The sorted cycles
   are split into ``n_folds`` *contiguous* blocks. Contiguous, not
   interleaved: the offsets of eq. 2.18 are correlated over ``1 / alpha = 20``
   time units (about 3 cycles), so a cycle held out between two training
   cycles would be nearly seen in training.
2. **Fits.** Each candidate (an unfitted configured
   :class:`~geogait.models.PhaseLocalModel`; never modified) is fitted on the
   other k-1 folds, with the gait estimate of the whole trial (a phase
   average, common to all candidates and nearly insensitive to one fold).
   The phase-average baseline (:class:`~geogait.models.PhaseAverageModel`)
   is fitted on the same training folds.
3. **Score.** On the held-out fold, Gamma of every output component against
   that baseline (``criterion``: ``"gamma_rms"``, §4.2.4, or ``"gamma_abs"``,
   eq. 4.32; weighted by ``sample_weight`` when given). A candidate's score is
   the mean over folds and components; per fold and per component are kept.
4. **Choice.** Gamma is an accuracy (1 perfect, 0 no better than the phase
   average), so the best candidate is the one of *highest* mean Gamma (lowest
   held-out error relative to the baseline). Then the one-standard-error rule
   (Breiman et al. 1984, *Classification and Regression Trees* §3.4.3; Hastie,
   Tibshirani & Friedman, *Elements of Statistical Learning* §7.10): the
   smallest candidate (fewest unknowns per phase) whose score is within one
   standard error of the best wins. The standard error is that of the
   fold-wise *difference* between the best and the candidate (both are
   scored on the same folds, so fold difficulty, common to both, cancels;
   :attr:`ModelChoice.score_se` keeps each candidate's own SE as well).
   Why prefer the smaller model: a difference inside the fold-to-fold noise
   is not evidence, and the optimizer evaluates the model *off* the trial
   (at candidate gaits), where every extra unknown adds variance the
   held-out score of on-trial samples does not see; the smaller model is
   also cheaper to fit and evaluate every iteration.
5. **Refit.** The winner is refitted on all the data (a plain
   :meth:`~geogait.models.PhaseLocalModel.fit_arrays`).

Candidates whose fit fails on some fold (:class:`~geogait.models.ModelFitError`:
a rank-deficient design, too few samples in a phase window) are reported in
:attr:`ModelChoice.failed` and left out; if all fail, ModelFitError is raised.

Speed. A naive k-fold choice costs k + 1 fits per candidate. For the plain
block-list models (:data:`FAST_PATH_TYPES`) the cross-validation fits are
computed together instead, with the numbers of ``fit_arrays`` on the
training folds (``tests/test_model_selection.py`` checks them against each
candidate's own fit): the distances of all samples to every ``theta_m`` are
sorted once per phase grid and every fold's neighbourhood (the rule of
:func:`~geogait.models._local.neighbourhoods`) read off that order; each
phase's design is built once on the samples any fold uses; the folds' Gram
matrices share their common rows (:func:`_fold_grams`); the local problems
are solved by Cholesky factors, with a Cholesky certificate in place of the
eigenvalues of the rank test (:func:`_solve_batched`); the gait at every
sample and each fold's phase-average baseline are shared by all candidates.
Other model classes are fitted with their own ``fit_arrays``. Measured
(CPU time, ``OMP_NUM_THREADS=1``, minimum of 7 interleaved runs): on a
30-cycle trial of the 9-link swimmer (100 samples per cycle, 8 shape
variables), choosing between "stokes" and "quadratic" with 5 folds, refit of
the winner included, takes 240 ms: 4.7 fits of eq. 2.13 (51 ms) or 2.8 fits
of the quadratic model (87 ms); the same choice through each candidate's own
``fit_arrays`` per fold takes 750 ms (15 fits). 3-link swimmer: 59 ms, 4.7
fits of eq. 2.13 (12 ms).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

from geogait import registry
from geogait.errors import InputError, InputTypeError
from geogait.lie.groups import SE2
from geogait.models._local import ModelFitError
from geogait.models.local import PhaseLocalModel
from geogait.models.scoring import fold_gamma
from geogait.models.stokes import StokesConnectionModel, StokesMetricModel
from geogait.models.cross_validation import _Trial, _baseline, _blocks, _exact_fold_predict, _fast_cv_predictions

__all__ = ["ModelChoice", "choose_model", "default_candidates", "register_candidate", "cycles_from_phase",
           "candidate_size", "one_standard_error_choice", "CANDIDATE_FACTORIES", "FAST_PATH_TYPES", "CRITERIA",
           "DEFAULT_N_FOLDS", "SCORE_TIE", "QUADRATIC_CANDIDATE_MAX_SHAPE_DIM",
           "METRIC_DERIVATIVE_CANDIDATE_MAX_SHAPE_DIM"]

#: Default number of folds: 5 folds of 6 cycles from a 30-cycle trial (the thesis's trial length, §2.5.3).
DEFAULT_N_FOLDS = 5
#: Held-out quality measures: the RMS form of §4.2.4 and the absolute-error form of eq. 4.32.
CRITERIA = ("gamma_rms", "gamma_abs")
#: Largest shape dimension for which :func:`default_candidates` offers the quadratic connection model.
#: Larger than :data:`~geogait.models.stokes.QUADRATIC_MAX_SHAPE_DIM` (4, where the term is on by
#: default), since the choice is what decides whether the term pays: on the 9-link swimmer (8 shape
#: variables) it loses to eq. 2.13 at 30 cycles and wins at 120 (pooled trials;
#: ``tests/test_model_selection.py``, both confirmed against the true connection). There its 117
#: unknowns per phase cost 1.7 fits of eq. 2.13's 81; the per-phase solve grows as the cube of the
#: unknowns (~n^6), so beyond the thesis's largest system the candidate would cost more than it saves.
QUADRATIC_CANDIDATE_MAX_SHAPE_DIM = 8
#: Largest shape dimension for which the metric candidates include the dM/dr block:
#: ``1 + n + n(n+1)/2 (1+n)`` unknowns per phase, 154 at n = 6 (about the quadratic connection's 117 at
#: n = 8), 333 at n = 8, which would need 1000 of a 30-cycle trial's ~1500 samples per phase window.
METRIC_DERIVATIVE_CANDIDATE_MAX_SHAPE_DIM = 6
#: Gamma differences below this are ties (rounding: two models exact on noiseless data both score 1).
SCORE_TIE = 1e-9


# --------------------------------------------------------------------------
# candidates
# --------------------------------------------------------------------------

#: Candidate factories by output channel and name: ``factory(shape_dim) -> unfitted model or None``
#: (None: not offered at that shape dimension). :func:`register_candidate` adds to it.
#: The registry's kind ``"candidate"`` (a live read-only view); its built-ins are the two tables below.
CANDIDATE_FACTORIES = registry.view("candidate")
#: Connection candidates (output ``"body_velocity"``).
BODY_VELOCITY_CANDIDATES: dict[str, Callable[[int], PhaseLocalModel | None]] = {
    "stokes": lambda n: StokesConnectionModel(quadratic=False),
    "quadratic": lambda n: (StokesConnectionModel(quadratic=True)
                            if n <= QUADRATIC_CANDIDATE_MAX_SHAPE_DIM else None),
}
#: Metric candidates (output ``"cost_rate"``).
COST_RATE_CANDIDATES: dict[str, Callable[[int], PhaseLocalModel | None]] = {
    "metric": lambda n: StokesMetricModel(derivative=False),
    "metric_derivative": lambda n: (StokesMetricModel(derivative=True)
                                    if n <= METRIC_DERIVATIVE_CANDIDATE_MAX_SHAPE_DIM else None),
}


def register_candidate(name: str, factory: Callable[[int], PhaseLocalModel | None], *,
                       outputs: str = "body_velocity") -> None:
    """Offer ``factory(shape_dim)`` (an unfitted model, or None where it does not apply) under ``name``.

    The hook for further block lists, e.g. the perturbed-Stokes one (issue 16):
    ``register_candidate("perturbed", lambda n: PhaseLocalModel(blocks=[...]))``.

    Parameters
    ----------
    name : str
        The candidate's name, new for ``outputs``.
    factory : callable
        ``factory(shape_dim) -> unfitted PhaseLocalModel or None`` (None:
        not offered at that number of shape variables).
    outputs : str
        The output channel the candidate models (keyword-only; default
        ``"body_velocity"``).

    Returns
    -------
    None

    Raises
    ------
    InputTypeError
        Without a non-empty name and a callable factory.
    InputError
        If ``name`` is already a candidate for ``outputs``.
    """
    if not isinstance(name, str) or not name or not callable(factory):
        raise InputTypeError(f"register_candidate: need a name and a callable factory, got {name!r}, {factory!r}")
    if outputs not in registry.names("candidate"):
        registry.register("candidate", outputs, {}, f"candidates for {outputs}")
    table = registry.lookup("candidate", outputs)
    if name in table:
        raise InputError(f"register_candidate: {name!r} is already a candidate for {outputs!r}")
    table[name] = factory


def default_candidates(shape_dim: int, outputs: str = "body_velocity") -> dict[str, PhaseLocalModel]:
    """The unfitted candidate models for ``shape_dim`` shape variables and one output channel.

    ``"body_velocity"``: ``"stokes"`` (eq. 2.13, ``quadratic=False``) and
    ``"quadratic"`` (with ``sym(delta (x) delta)``; for shape_dim <=
    :data:`QUADRATIC_CANDIDATE_MAX_SHAPE_DIM`). ``"cost_rate"``: ``"metric"``
    (eq. 2.14 without dM/dr) and ``"metric_derivative"`` (with it; shape_dim
    <= :data:`METRIC_DERIVATIVE_CANDIDATE_MAX_SHAPE_DIM`). Further candidates
    join through :func:`register_candidate`.

    Parameters
    ----------
    shape_dim : int
        Number of shape variables (positive integer).
    outputs : str
        The output channel, a key of :data:`CANDIDATE_FACTORIES` (default ``"body_velocity"``).

    Returns
    -------
    dict of str to PhaseLocalModel
        The candidates offered at ``shape_dim``, unfitted.

    Raises
    ------
    InputError
        For a bad ``shape_dim`` or an output channel without candidates.
    """
    if isinstance(shape_dim, bool) or int(shape_dim) != shape_dim or shape_dim < 1:
        raise InputError(f"default_candidates: shape_dim must be a positive integer, got {shape_dim!r}")
    if outputs not in CANDIDATE_FACTORIES:
        raise InputError(f"default_candidates: no candidates for outputs={outputs!r}; "
                         f"known: {sorted(CANDIDATE_FACTORIES)} (or pass your own dict to choose_model)")
    out = {}
    for name, factory in CANDIDATE_FACTORIES[outputs].items():
        model = factory(int(shape_dim))
        if model is not None:
            out[name] = model
    return out


def candidate_size(model: PhaseLocalModel, shape_dim: int) -> int:
    """Unknowns per phase and output of an unfitted model at ``shape_dim`` (the parsimony order).

    Parameters
    ----------
    model : PhaseLocalModel
        An unfitted candidate (its ``blocks``, or its default design).
    shape_dim : int
        Number of shape variables.

    Returns
    -------
    int
    """
    return sum(b.n_columns(shape_dim) for b in _blocks(model, shape_dim))


# --------------------------------------------------------------------------
# cycles and folds
# --------------------------------------------------------------------------

def cycles_from_phase(phase) -> np.ndarray:
    """Integer cycle labels (T,) from phases (T,) in radians: 0, 1, 2, ... from the first sample.

    The phase is unwrapped (so wrapped and unwrapped phases give the same
    labels) and a new cycle starts each time it first passes a multiple of
    2 pi (phase 0, the Poincaré section). "First": the running maximum is
    used, so phase noise that jitters back across the section does not flip
    samples between two cycles; the labels never decrease. Samples are
    assumed in time order (one trial); for pooled trials pass your own labels.

    Parameters
    ----------
    phase : array_like (T,)
        Finite phases, radians, in time order (wrapped or unwrapped).

    Returns
    -------
    ndarray of int (T,)

    Raises
    ------
    InputError
        For an empty, non-finite or not one-dimensional phase.
    """
    phase = np.asarray(phase, dtype=float)
    if phase.ndim != 1 or phase.size == 0 or not np.all(np.isfinite(phase)):
        raise InputError(f"cycles_from_phase: need finite phases of shape (T,), got shape {phase.shape}")
    turns = np.floor(np.maximum.accumulate(np.unwrap(phase)) / (2 * np.pi))
    return (turns - turns[0]).astype(int)


def _fold_of_samples(cycle, n_folds):
    labels = np.unique(cycle)
    if labels.size < n_folds:
        raise InputError(f"choose_model: the data hold {labels.size} cycles, fewer than n_folds = {n_folds}; "
                         f"record more cycles or pass n_folds <= {labels.size}")
    fold_of_label = np.empty(labels.size, dtype=int)
    for f, block in enumerate(np.array_split(np.arange(labels.size), n_folds)):
        fold_of_label[block] = f
    return fold_of_label[np.searchsorted(labels, cycle)], labels.size


# --------------------------------------------------------------------------
# the result
# --------------------------------------------------------------------------

@dataclass(frozen=True, repr=False)
class ModelChoice:
    """The outcome of :func:`choose_model`.

    ``name`` and ``model`` (refitted on all the data) of the winner;
    ``scores`` {name: mean held-out Gamma over folds and components},
    ``score_se`` {name: its standard error over folds}, ``per_component``
    {name: (k,) mean over folds}, ``per_fold`` {name: (n_folds, k)}, for
    every candidate that did not fail; ``failed`` {name: message};
    ``sizes`` {name: unknowns per phase}; ``best`` the candidate of highest
    score (``name`` differs from it when the one-standard-error rule picked a
    smaller one) and ``diff_se`` {name: standard error of the fold-wise
    difference best - name}, the margin the rule used.

    Attributes
    ----------
    name : str
        The chosen candidate.
    model : PhaseLocalModel
        The chosen candidate, refitted on all the data.
    scores : dict of str to float
        Mean held-out score (Gamma, dimensionless) over folds and components, per candidate.
    score_se : dict of str to float
        Standard error of that mean over folds.
    per_component : dict of str to ndarray (k,)
        Mean held-out score over folds, per output component.
    failed : dict of str to str
        The candidates that failed to fit, with the error message.
    n_folds : int
        Number of cross-validation folds (whole cycles).
    per_fold : dict of str to ndarray (n_folds, k)
        Held-out score of every fold and component (default empty).
    sizes : dict of str to int
        Unknowns per phase and output of each candidate (default empty).
    best : str
        The candidate of highest mean score (default ``""``).
    diff_se : dict of str to float
        Standard error of the fold-wise difference best - name (default empty).
    criterion : str
        The score: ``"gamma_rms"`` (§4.2.4, default) or ``"gamma_abs"`` (eq. 4.32).
    n_cycles : int
        Number of cycles in the data (default 0).
    output_names : tuple of str
        The winner's output names (default ``()``).
    """

    name: str
    model: PhaseLocalModel
    scores: dict
    score_se: dict
    per_component: dict
    failed: dict
    n_folds: int
    per_fold: dict = field(default_factory=dict)
    sizes: dict = field(default_factory=dict)
    best: str = ""
    diff_se: dict = field(default_factory=dict)
    criterion: str = "gamma_rms"
    n_cycles: int = 0
    output_names: tuple = ()

    def summary(self) -> str:
        """A few lines: the winner, the criterion and each candidate's held-out score.

        Returns
        -------
        str
        """
        lines = [f"ModelChoice: {self.name!r} by {self.criterion} over {self.n_folds} folds of {self.n_cycles} cycles"
                 + ("" if self.best in ("", self.name) else f" (best score: {self.best!r}; one-standard-error rule)")]
        lines += [f"  {k:<20s} {v:+.3f} +- {self.score_se.get(k, float('nan')):.3f}" for k, v in self.scores.items()]
        if self.failed:
            lines.append(f"  failed: {sorted(self.failed)}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"<{self.summary()}>"

    def to_dict(self) -> dict:
        """JSON-able record (plain floats, lists and strings; the fitted model is not included)."""
        def floats(d):
            return {k: float(v) for k, v in d.items()}

        return {"name": self.name, "kind": self.model.kind, "config": self.model.config(),
                "best": self.best, "criterion": self.criterion, "n_folds": int(self.n_folds),
                "n_cycles": int(self.n_cycles), "output_names": list(self.output_names),
                "scores": floats(self.scores), "score_se": floats(self.score_se), "diff_se": floats(self.diff_se),
                "per_component": {k: np.asarray(v, dtype=float).tolist() for k, v in self.per_component.items()},
                "per_fold": {k: np.asarray(v, dtype=float).tolist() for k, v in self.per_fold.items()},
                "sizes": {k: int(v) for k, v in self.sizes.items()},
                "failed": {k: str(v) for k, v in self.failed.items()}}


# --------------------------------------------------------------------------
# scoring
# --------------------------------------------------------------------------

#: Model classes whose cross-validation fits take the shared, batched path (their fit and predict are
#: the generic block-list ones); any other PhaseLocalModel subclass is fitted with its own fit_arrays.
FAST_PATH_TYPES = (PhaseLocalModel, StokesConnectionModel, StokesMetricModel)


def one_standard_error_choice(fold_scores: Mapping[str, np.ndarray], sizes: Mapping[str, int]):
    """The one-standard-error rule on held-out scores (higher is better); see the module docstring.

    ``fold_scores`` {name: (n_folds,) score of each fold}, ``sizes`` {name:
    unknowns}. The best is the highest mean; the choice is the smallest
    candidate (ties in size: the higher mean) whose mean is below the best's
    by at most the standard error of their fold-wise difference (or by
    :data:`SCORE_TIE`). Returns ``(chosen, best, diff_se)`` with ``diff_se``
    {name: that standard error}.

    Parameters
    ----------
    fold_scores : mapping of str to array_like (n_folds,)
        Each candidate's held-out score (dimensionless Gamma) per fold.
    sizes : mapping of str to int
        Each candidate's unknowns (the parsimony order).

    Returns
    -------
    chosen : str
        The smallest candidate within the margin of the best.
    best : str
        The candidate of highest mean score.
    diff_se : dict of str to float
        Standard error of the fold-wise difference best - name.
    """
    means = {k: float(np.mean(v)) for k, v in fold_scores.items()}
    best = max(means, key=means.get)
    diff_se = {k: float(np.std(np.asarray(fold_scores[best]) - np.asarray(v), ddof=1) / np.sqrt(len(v)))
               for k, v in fold_scores.items()}
    within = [k for k in means if means[best] - means[k] <= max(diff_se[k], SCORE_TIE)]
    chosen = min(within, key=lambda k: (sizes[k], -means[k]))
    return chosen, best, diff_se


def _check_inputs(phase, r, rdot, y, rddot, sample_weight):
    phase, r, rdot = (np.asarray(a, dtype=float) for a in (phase, r, rdot))
    y = np.asarray(y, dtype=float)
    if r.ndim != 2 or rdot.shape != r.shape or phase.shape != r.shape[:1]:
        raise InputError(f"choose_model: need phase (T,), r (T, n) and rdot (T, n); "
                         f"got {phase.shape}, {r.shape}, {rdot.shape}")
    if y.ndim not in (1, 2) or y.shape[0] != r.shape[0]:
        raise InputError(f"choose_model: the outputs y must have shape (T,) or (T, k) with T = {r.shape[0]}, "
                         f"got {y.shape}")
    arrays = [("phase", phase), ("r", r), ("rdot", rdot), ("y", y)]
    if rddot is not None:
        rddot = np.asarray(rddot, dtype=float)
        if rddot.shape != r.shape:
            raise InputError(f"choose_model: rddot must have the shape of r {r.shape}, got {rddot.shape}")
        arrays.append(("rddot", rddot))
    weight = None
    if sample_weight is not None:
        weight = np.asarray(sample_weight, dtype=float)
        if weight.shape != phase.shape or np.any(weight < 0) or not np.any(weight > 0):
            raise InputError(f"choose_model: sample_weight must be {phase.shape} values >= 0, not all 0; "
                             f"got shape {weight.shape}")
        arrays.append(("sample_weight", weight))
    for name, a in arrays:
        if not np.all(np.isfinite(a)):
            raise InputError(f"choose_model: {name} contains NaN or inf")
    return phase, r, rdot, y, rddot, weight


def _prepare(candidates, phase, r, rdot, y, gait, cycle, n_folds, rddot, sample_weight, criterion):
    """Check the arguments once; the shared :class:`_Trial` with every sample's fold, sizes, number of cycles."""
    if not isinstance(candidates, Mapping) or not candidates:
        raise InputTypeError(f"choose_model: candidates must be a non-empty dict of name -> unfitted "
                             f"PhaseLocalModel, got {candidates!r}")
    for name, m in candidates.items():
        if not isinstance(name, str) or not isinstance(m, PhaseLocalModel):
            raise InputTypeError(f"choose_model: candidate {name!r} must be a PhaseLocalModel under a str name, "
                                 f"got {type(m).__name__}")
    if criterion not in CRITERIA:
        raise InputError(f"choose_model: criterion must be one of {CRITERIA}, got {criterion!r}")
    if isinstance(n_folds, bool) or int(n_folds) != n_folds or n_folds < 2:
        raise InputError(f"choose_model: n_folds must be an integer >= 2, got {n_folds!r}")
    phase, r, rdot, y, rddot, weight = _check_inputs(phase, r, rdot, y, rddot, sample_weight)
    n = r.shape[1]
    sizes = {name: candidate_size(m, n) for name, m in candidates.items()}
    if rddot is None:
        need = [name for name, m in candidates.items() if m._needs_acceleration(n)]
        if need:
            raise InputError(f"choose_model: candidates {need} need shape accelerations; pass rddot")
    if cycle is None:
        cycle = cycles_from_phase(phase)
    else:
        cycle = np.asarray(cycle)
        if cycle.shape != phase.shape or not np.issubdtype(cycle.dtype, np.integer):
            raise InputError(f"choose_model: cycle must be integer labels of shape {phase.shape}, "
                             f"got {cycle.dtype} of shape {cycle.shape}")
    use = np.ones(len(phase), bool) if weight is None else weight > 0
    fold, n_cycles = _fold_of_samples(cycle[use], int(n_folds))
    fold_all = np.full(len(phase), -1)
    fold_all[use] = fold
    return _Trial(phase, r, rdot, y, gait, rddot, weight, fold_all), sizes, n_cycles


def _score_candidates(candidates, trial, n_folds, criterion):
    """Held-out Gamma {name: (n_folds, k)} of the candidates that fit on every fold; {name: message} of the rest."""
    phase, weight = trial.phase, trial.weight
    truths, bases, wts = [], [], []  # the phase-average baseline of each fold, shared by every candidate
    for f in range(n_folds):
        tr, te = trial.train(f), trial.test(f)
        base = _baseline(phase[tr], trial.Y[tr], None if weight is None else weight[tr])
        bases.append(np.asarray(base(phase[te]), dtype=float).reshape(int(te.sum()), -1))
        truths.append(trial.Y[te])
        wts.append(None if weight is None else weight[te])
    per_fold, failed = {}, {}
    for name, model in candidates.items():
        try:
            if type(model) in FAST_PATH_TYPES:
                preds = _fast_cv_predictions(model, trial, n_folds)
            else:
                preds = [_exact_fold_predict(model, trial, f, n_folds) for f in range(n_folds)]
        except ModelFitError as exc:
            failed[name] = str(exc)
            continue
        per_fold[name] = np.array([fold_gamma(p, truths[f], bases[f], wts[f], criterion) for f, p in enumerate(preds)])
    return per_fold, failed


def choose_model(candidates: Mapping[str, PhaseLocalModel], phase, r, rdot, y, gait, *, cycle=None,
                 n_folds: int = DEFAULT_N_FOLDS, rddot=None, sample_weight=None, output_names=None,
                 group=SE2, criterion: str = "gamma_rms") -> ModelChoice:
    """Choose among ``candidates`` by held-out Gamma over folds of whole cycles; see the module docstring.

    Parameters
    ----------
    candidates : mapping of name -> unfitted PhaseLocalModel
        E.g. :func:`default_candidates`; the objects are not modified
        (copies are fitted).
    phase, r, rdot, y, gait
        As :meth:`PhaseLocalModel.fit_arrays <geogait.models.PhaseLocalModel.fit_arrays>`:
        phases (T,) in radians, shapes and their velocities (T, n), outputs
        (T, k) or (T,), the gait estimate.
    cycle : array_like (T,) of int, optional
        Cycle label of every sample; default :func:`cycles_from_phase`
        (give labels when several trials are pooled).
    n_folds : int
        Folds of contiguous cycles (default 5); at least 2 and at most the
        number of cycles.
    rddot, sample_weight, output_names, group
        Passed to every fit (``rddot`` only to candidates that need it).
        ``sample_weight`` also weights the held-out Gamma and the baseline.
    criterion : ``"gamma_rms"`` (§4.2.4, default) or ``"gamma_abs"`` (eq. 4.32).

    Returns
    -------
    ModelChoice
    """
    trial, sizes, n_cycles = _prepare(candidates, phase, r, rdot, y, gait, cycle, n_folds, rddot, sample_weight,
                                      criterion)
    n_folds, weight, n = int(n_folds), trial.weight, trial.r.shape[1]
    phase, r, rdot, y, rddot = trial.phase, trial.r, trial.rdot, trial.y, trial.rddot
    per_fold, failed = _score_candidates(candidates, trial, n_folds, criterion)
    if not per_fold:
        raise ModelFitError("choose_model: every candidate failed to fit: "
                            + "; ".join(f"{k}: {v}" for k, v in failed.items()))

    fold_means = {k: np.nanmean(v, axis=1) for k, v in per_fold.items()}
    scores = {k: float(np.mean(v)) for k, v in fold_means.items()}
    score_se = {k: float(np.std(v, ddof=1) / np.sqrt(n_folds)) for k, v in fold_means.items()}
    per_component = {k: np.nanmean(v, axis=0) for k, v in per_fold.items()}

    names = list(per_fold)
    while True:
        chosen, best, diff_se = one_standard_error_choice({k: fold_means[k] for k in names}, sizes)
        winner = copy.deepcopy(candidates[chosen])
        names_arg = {} if output_names is None else {"output_names": output_names}  # keep a model's own default
        try:
            winner.fit_arrays(phase, r, rdot, y, gait, rddot=rddot if winner._needs_acceleration(n) else None,
                              group=group, sample_weight=weight, **names_arg)
            break
        except ModelFitError as exc:  # passed every fold, failed on all the data: unusual, but not fatal
            failed[chosen] = f"refit on all data: {exc}"
            names.remove(chosen)
            for d in (per_fold, scores, score_se, per_component):
                d.pop(chosen)
            if not names:
                raise ModelFitError("choose_model: every candidate failed to fit: "
                                    + "; ".join(f"{k}: {v}" for k, v in failed.items())) from None
    return ModelChoice(name=chosen, model=winner, scores=scores, score_se=score_se, per_component=per_component,
                       failed=failed, n_folds=n_folds, per_fold=per_fold, sizes=sizes, best=best, diff_se=diff_se,
                       criterion=criterion, n_cycles=n_cycles, output_names=tuple(winner.output_names_))
