"""The cross-validation fits of :func:`~geogait.models.selection.choose_model`: every fold at once.

For the plain block-list models the k training-fold fits of a candidate are
computed together with the numbers of ``fit_arrays`` (module docstring of
:mod:`geogait.models.selection`, "Speed"): the shared arrays of one choice
(:class:`_Trial`: the gait at every sample, each phase grid's sorted
distances), the folds' Gram matrices from their common rows
(:func:`_fold_grams`), the batched Cholesky solves with solve_local's rank test
(:func:`_solve_batched`) and the held-out predictions
(:func:`_fast_cv_predictions`); other models are fitted per fold by their own
``fit_arrays`` (:func:`_exact_fold_predict`). All private helpers of
:mod:`geogait.models.selection`, kept apart so that module holds the choice
and this one the arithmetic of the folds.
"""

from __future__ import annotations

import copy

import numpy as np
from scipy.linalg import lapack

from geogait.phase.fourier import FourierSeries
from geogait.phase.gait import phase_grid
from geogait.lie.core import wrap_angle
from geogait.models._local import RANK_RTOL, ModelFitError, smooth_over_phase
from geogait.models.blocks import LocalOffsets
from geogait.models.local import PhaseLocalModel, gait_acceleration
from geogait.models.quality import PHASE_AVERAGE_ORDER, PhaseAverageModel

__all__: list[str] = []  # private helpers of geogait.models.selection


def _blocks(model: PhaseLocalModel, n: int) -> tuple:
    blocks = tuple(model.default_blocks(n) if model.blocks is None else model.blocks)
    for b in blocks:
        b.check(n)
    return blocks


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
