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
from scipy.linalg import lapack

from geogait.errors import InputError, InputTypeError
from geogait.phase.fourier import FourierSeries
from geogait.phase.gait import phase_grid
from geogait.lie.groups import SE2
from geogait.lie.core import wrap_angle
from geogait.models._local import RANK_RTOL, ModelFitError, smooth_over_phase
from geogait.models.blocks import LocalOffsets
from geogait.models.local import PhaseLocalModel, gait_acceleration
from geogait.models.quality import PHASE_AVERAGE_ORDER, PhaseAverageModel, gamma_abs, gamma_rms
from geogait.models.stokes import StokesConnectionModel, StokesMetricModel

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
CANDIDATE_FACTORIES: dict[str, dict[str, Callable[[int], PhaseLocalModel | None]]] = {
    "body_velocity": {
        "stokes": lambda n: StokesConnectionModel(quadratic=False),
        "quadratic": lambda n: (StokesConnectionModel(quadratic=True)
                                if n <= QUADRATIC_CANDIDATE_MAX_SHAPE_DIM else None),
    },
    "cost_rate": {
        "metric": lambda n: StokesMetricModel(derivative=False),
        "metric_derivative": lambda n: (StokesMetricModel(derivative=True)
                                        if n <= METRIC_DERIVATIVE_CANDIDATE_MAX_SHAPE_DIM else None),
    },
}


def register_candidate(name: str, factory: Callable[[int], PhaseLocalModel | None], *,
                       outputs: str = "body_velocity") -> None:
    """Offer ``factory(shape_dim)`` (an unfitted model, or None where it does not apply) under ``name``.

    The hook for further block lists, e.g. the perturbed-Stokes one (issue 16):
    ``register_candidate("perturbed", lambda n: PhaseLocalModel(blocks=[...]))``.
    """
    if not isinstance(name, str) or not name or not callable(factory):
        raise InputTypeError(f"register_candidate: need a name and a callable factory, got {name!r}, {factory!r}")
    table = CANDIDATE_FACTORIES.setdefault(outputs, {})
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


def _blocks(model: PhaseLocalModel, n: int) -> tuple:
    blocks = tuple(model.default_blocks(n) if model.blocks is None else model.blocks)
    for b in blocks:
        b.check(n)
    return blocks


def candidate_size(model: PhaseLocalModel, shape_dim: int) -> int:
    """Unknowns per phase and output of an unfitted model at ``shape_dim`` (the parsimony order)."""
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

@dataclass(frozen=True)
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

def _gamma(pred, truth, base, weight, criterion):
    """Gamma per component (k,) of one held-out fold; weighted when ``weight`` is given."""
    with np.errstate(divide="ignore", invalid="ignore"):
        if weight is None:
            g = (gamma_rms if criterion == "gamma_rms" else gamma_abs)(pred, truth, base)
        else:
            w = weight[:, None]
            if criterion == "gamma_rms":
                g = 1.0 - np.sqrt(np.sum(w * (pred - truth) ** 2, axis=0) / np.sum(w * (base - truth) ** 2, axis=0))
            else:
                g = 1.0 - np.sum(w * np.abs(pred - truth), axis=0) / np.sum(w * np.abs(base - truth), axis=0)
    # a component the phase average predicts exactly on this fold carries no information: NaN, skipped
    return np.where(np.isfinite(g), g, np.nan)


def _baseline(phase, Y, weight):
    """The phase-average baseline of one training set (PhaseAverageModel, weighted if asked)."""
    if weight is None:
        return PhaseAverageModel().fit(phase, Y).predict
    series = FourierSeries.fit(phase, Y, PHASE_AVERAGE_ORDER, weights=weight)
    return series


class _Trial:
    """The validated arrays of one choice, with what every fold and candidate share (gait at each sample)."""

    def __init__(self, phase, r, rdot, y, gait, rddot, weight, fold):
        self.phase, self.r, self.rdot, self.y, self.rddot = phase, r, rdot, y, rddot
        self.Y = y[:, None] if y.ndim == 1 else y
        self.gait, self.weight, self.fold = gait, weight, fold
        self.use = np.ones(len(phase), bool) if weight is None else weight > 0
        self._at_samples = None
        self._grid = {}  # (n_phases, phase_window) -> shared phase-grid quantities

    def at_samples(self, need_acc):
        """Gait position, velocity (and acceleration) at every sample's phase, computed once."""
        if self._at_samples is None:
            self._at_samples = [self.gait.theta(self.phase), self.gait.theta_dot(self.phase), None]
        if need_acc and self._at_samples[2] is None:
            self._at_samples[2] = gait_acceleration(self.gait, self.phase)
        return self._at_samples

    def grid(self, n_phases, phase_window, need_acc):
        """Phases phi_m, the gait there, and every used sample's distance to theta_m in sorted order.

        Computed once per (n_phases, phase_window) and shared by every fold and
        candidate. Distances are infinite outside the phase window (as in
        :func:`~geogait.models._local.neighbourhoods`) and for samples of weight 0.
        """
        key = (int(n_phases), float(phase_window))
        if key not in self._grid:
            pm = phase_grid(n_phases)
            theta_m = self.gait.theta(pm)
            dist = np.linalg.norm(self.r[None, :, :] - theta_m[:, None, :], axis=-1)  # (M, T)
            keep = (np.abs(wrap_angle(self.phase[None, :] - pm[:, None])) < phase_window) & self.use[None, :]
            dist = np.where(keep, dist, np.inf)
            order = np.argsort(dist, axis=1, kind="stable")
            sd = np.sqrt(np.trace(self.gait.covariance_at(pm), axis1=-2, axis2=-1))
            self._grid[key] = {"phases": pm, "theta": theta_m, "thetadot": self.gait.theta_dot(pm),
                               "thetaddot": None, "sd": sd, "order": order,
                               "dist_sorted": np.take_along_axis(dist, order, axis=1)}
        g = self._grid[key]
        if need_acc and g["thetaddot"] is None:
            g["thetaddot"] = gait_acceleration(self.gait, g["phases"])
        return g

    def train(self, f):
        return self.use & (self.fold != f)

    def test(self, f):
        return self.use & (self.fold == f)


def _design(blocks, x):
    return np.concatenate([b.features(x) for b in blocks], axis=-1)


def _solve_batched(G, R, ridge, P, pm, who):
    """Solve the column-scaled normal equations of M phases with :func:`~geogait.models._local.solve_local`'s numbers.

    ``G`` (M, P, P) = X^T W X and ``R`` (M, P, k) = X^T W Y. Columns are
    scaled to unit weighted RMS, and the rank test is solve_local's
    (eigenvalues of the scaled Gram ``Gs`` above ``RANK_RTOL`` times the
    largest), decided without eigenvalues where a certificate suffices: if
    ``Gs - tau I`` with ``tau = RANK_RTOL trace(Gs) >= RANK_RTOL lambda_max``
    has a Cholesky factor, ``lambda_min > tau`` and the design has full rank.
    Phases without the certificate get their eigenvalues. The coefficients
    come from the Cholesky factor of ``Gs`` (of ``Gs + lambda I`` with
    ``ridge``). A Cholesky factorisation costs a tenth of the eigenvalues.
    Returns beta (M, P, k).
    """
    scale = np.sqrt(np.diagonal(G, axis1=1, axis2=2))
    scale = np.where(scale == 0, 1.0, scale)  # the common factor (sum of weights) cancels
    Gs = G / (scale[:, :, None] * scale[:, None, :])
    Rs = R / scale[:, :, None]
    trace = np.trace(Gs, axis1=1, axis2=2)
    eye = np.eye(P)
    if ridge > 0:
        Gs = Gs + (ridge * trace / P)[:, None, None] * eye
    beta = np.empty_like(Rs)
    unproven = []
    for m in range(len(Gs)):
        if ridge == 0:
            _, info = lapack.dpotrf(Gs[m] - RANK_RTOL * trace[m] * eye, lower=1, clean=0)
            if info != 0:
                unproven.append(m)
                continue
        L, info = lapack.dpotrf(Gs[m], lower=1, clean=0)
        if info != 0:
            unproven.append(m)
            continue
        beta[m], _ = lapack.dpotrs(L, Rs[m], lower=1)
    if unproven:
        if ridge == 0:
            ev = np.linalg.eigvalsh(Gs[unproven])
            rank = np.sum(ev > ev[:, -1:] * RANK_RTOL, axis=1)
            bad = [m for m, k in zip(unproven, rank) if k < P]
            if bad:
                more = ", ..." if len(bad) > 4 else ""
                raise ModelFitError(f"{who}: rank-deficient design at {len(bad)} of {len(pm)} phases "
                                    f"({', '.join(f'{p:.3f}' for p in pm[bad[:4]])}{more} rad; rank "
                                    f"{int(rank.min())} < {P} unknowns); pass ridge > 0 (e.g. 1e-6) to regularise")
        beta[unproven] = np.linalg.solve(Gs[unproven], Rs[unproven])
    return beta / scale[:, :, None]


def _fold_grams(X, Y, w, fold, ends):
    """Weighted Gram matrices ``X^T W X`` (n_folds, M, P, P) and ``X^T W Y`` of every fold's training rows.

    At phase m, fold f's rows are ``j < ends[f, m]`` with ``fold[m, j] != f``:
    ``G_f = A(ends_f) - F_f``, with ``A(l)`` the Gram matrix of all rows
    ``j < l`` (accumulated segment by segment between the folds' sorted ends)
    and ``F_f`` that of fold f's own rows before its end. Each row is
    multiplied about twice instead of once per fold; every product is
    ``Z^T Z`` of one array (numpy's symmetric product, half a general one).
    """
    K, M = ends.shape
    P, k = X.shape[-1], Y.shape[-1]
    G, R = np.empty((K, M, P, P)), np.empty((K, M, P, k))
    for m in range(M):
        Xm, Ym = X[m], Y[m]
        if w is not None:  # rows scaled by sqrt(weight)
            sw = np.sqrt(w[m])[:, None]
            Xm, Ym = Xm * sw, Ym * sw
        A, AR = np.zeros((P, P)), np.zeros((P, k))
        prev = 0
        for f in np.argsort(ends[:, m], kind="stable"):
            stop = ends[f, m]
            if stop > prev:
                seg = Xm[prev:stop]
                A += seg.T @ seg
                AR += seg.T @ Ym[prev:stop]
                prev = stop
            G[f, m], R[f, m] = A, AR
        for f in range(K):
            own = np.flatnonzero(fold[m, :ends[f, m]] == f)
            if own.size:
                Xo = Xm[own]
                G[f, m] -= Xo.T @ Xo
                R[f, m] -= Xo.T @ Ym[own]
    return G, R


def _fast_cv_predictions(model, trial, n_folds):
    """Held-out predictions [(T_f, k) for each fold] of ``model`` fitted on the other folds.

    The numbers of ``copy(model).fit_arrays(..., sample_weight=w * train)``
    followed by ``predict`` on the held-out samples, computed together: the
    neighbourhood rule of :func:`~geogait.models._local.neighbourhoods` (the
    nearest samples to each ``theta_m`` within the phase window, at least
    ``min_samples_factor`` per unknown, else all within the radius) applied to
    each fold's training samples through one sort of the distances of all
    samples; the design of each phase built once on the samples any fold
    uses; weighted column-scaled least squares with solve_local's rank test
    (:func:`_solve_batched`); Fourier smoothing over phase; prediction at the
    phase-matched gait point. Raises ModelFitError naming the fold.
    """
    n = trial.r.shape[1]
    who = type(model).__name__
    blocks = _blocks(model, n)
    acc = any(b.needs_acceleration for b in blocks)
    P = sum(b.n_columns(n) for b in blocks)
    grid = trial.grid(model.n_phases, model.phase_window, acc)
    pm, D_sorted, order = grid["phases"], grid["dist_sorted"], grid["order"]
    M, T = order.shape
    if model.delta_max is None:
        radius = model.radius_scale * grid["sd"]
    else:
        radius = np.broadcast_to(np.asarray(model.delta_max, dtype=float), pm.shape)
    need = int(np.ceil(model.min_samples_factor * P))
    finite = np.isfinite(D_sorted)
    inside_r = D_sorted < radius[:, None]
    fold_sorted = trial.fold[order]  # (M, T): fold of each sample in distance order (-1: unused)
    # per fold: how far down each phase's distance order its training neighbourhood reaches
    ends = []
    for f in range(n_folds):
        tr = (fold_sorted != f) & finite  # unused samples have infinite distance
        avail = tr.sum(axis=1)
        short = np.flatnonzero(avail < P)
        if short.size:
            raise ModelFitError(
                f"fold {f + 1} of {n_folds}: phases {np.round(pm[short], 3).tolist()} have only "
                f"{avail[short].tolist()} training samples within the phase window for {P} unknowns")
        k = np.minimum(np.maximum((tr & inside_r).sum(axis=1), need), avail)
        count = np.cumsum(tr, axis=1)
        # the first k training samples in distance order: those before the k-th one, outside fold f
        ends.append(np.argmax(count >= k[:, None], axis=1) + 1)
    Lmax = int(np.max(ends))
    rows = order[:, :Lmax]
    theta_m, thetadot_m, thetaddot_m = grid["theta"], grid["thetadot"], grid["thetaddot"]
    x = LocalOffsets(delta=trial.r[rows] - theta_m[:, None], deltadot=trial.rdot[rows] - thetadot_m[:, None],
                     thetadot=thetadot_m[:, None],
                     deltaddot=None if not acc else trial.rddot[rows] - thetaddot_m[:, None])
    X = _design(blocks, x)  # (M, Lmax, P): every sample some fold's neighbourhood uses
    Yr = trial.Y[rows]
    w_rows = None if trial.weight is None else trial.weight[rows]
    # every sample's design at its own phase-matched gait point, for the held-out predictions
    theta, thetadot, thetaddot = trial.at_samples(acc)
    xs = LocalOffsets(delta=trial.r - theta, deltadot=trial.rdot - thetadot, thetadot=thetadot,
                      deltaddot=None if not acc else trial.rddot - thetaddot)
    Xs = _design(blocks, xs)
    k_out = trial.Y.shape[1]
    ends = np.stack(ends)  # (n_folds, M): fold f's neighbourhood at phase m is rows[m, :ends] outside fold f
    G_all, R_all = _fold_grams(X, Yr, w_rows, fold_sorted[:, :Lmax], ends)
    out = []
    for f in range(n_folds):
        G, R = G_all[f], R_all[f]
        try:
            beta = _solve_batched(G, R, model.ridge, P, pm, who)
        except ModelFitError as exc:
            raise ModelFitError(f"fold {f + 1} of {n_folds}: {exc}") from None
        series = smooth_over_phase(pm, np.swapaxes(beta, 1, 2), model.order)
        test = trial.test(f)
        coef = series(trial.phase[test]).reshape(int(test.sum()), k_out, P)
        out.append(np.einsum("tp,tkp->tk", Xs[test], coef))
    return out


def _exact_fold_predict(model, trial, f, n_folds):
    """Held-out predictions of a copy of ``model`` fitted by its own ``fit_arrays`` on the other folds."""
    w = trial.train(f).astype(float)
    if trial.weight is not None:
        w = w * trial.weight
    m = copy.deepcopy(model)
    acc = m._needs_acceleration(trial.r.shape[1])
    try:
        m.fit_arrays(trial.phase, trial.r, trial.rdot, trial.y, trial.gait, rddot=trial.rddot if acc else None,
                     sample_weight=w)
    except ModelFitError as exc:
        raise ModelFitError(f"fold {f + 1} of {n_folds}: {exc}") from None
    test = trial.test(f)
    pred = m.predict(trial.phase[test], trial.r[test], trial.rdot[test],
                     trial.rddot[test] if acc else None)
    return np.asarray(pred, dtype=float).reshape(int(test.sum()), -1)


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
        per_fold[name] = np.array([_gamma(p, truths[f], bases[f], wts[f], criterion) for f, p in enumerate(preds)])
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
