"""How well a fitted model predicts data it was not fitted on, for long and for short records.

The whole record (every bout) is phased first, by one Phaser; only then are
samples held out, by *whole cycles* of that phase, so a held-out stretch is
never phased on its own (a 40-sample slice cannot be phased: the Hilbert
transform needs ~1.5 periods) and a short record keeps all its cycles for the
phase estimate. Two schemes:

* ``"tail"``: the last ``fraction`` of the cycles is held out; the model is
  fitted on the rest (a long record);
* ``"kfold"``: the cycles are cut into ``folds`` contiguous blocks; each block
  is predicted by the model fitted on the others, and Gamma is computed on the
  pooled held-out predictions (a short record: every cycle is scored once
  and each fit still sees (k-1)/k of the data).

Gamma is eq. 4.32 (``gamma_abs``) and the RMS form of §4.2.4 (``gamma_rms``)
against the phase-average baseline fitted on the same training samples;
samples filled in across gaps are neither fitted nor scored.
"""

from __future__ import annotations

import dataclasses
import numbers

import numpy as np

from geogait.errors import InputError
from geogait.models import gamma_abs, gamma_rms
from geogait.models.fitting import FittedModels, fit_models
from geogait.data.recording import as_bouts

__all__ = ["cycle_folds", "validate", "Validation", "SCHEMES", "DEFAULT_FOLDS", "SHORT_RECORD_CYCLES",
           "DEFAULT_TAIL_FRACTION", "choose_scheme"]

SCHEMES = ("auto", "tail", "kfold")
#: Folds of the k-fold scheme: each fit sees 80 % of the cycles (the tail scheme's 70 % at 20 cycles).
DEFAULT_FOLDS = 5
#: Below this many cycles ``"auto"`` cross-validates (k-fold); the tail scheme would leave ~6 cycles to score.
SHORT_RECORD_CYCLES = 20.0
#: Share of the cycles the tail scheme holds out (the CLI's default ``--holdout-fraction``).
DEFAULT_TAIL_FRACTION = 0.3


def cycle_folds(phase, folds: int) -> np.ndarray:
    """Fold index (T,) of each sample: whole cycles of ``phase`` in ``folds`` contiguous blocks.

    A cycle is ``floor((phase - phase[0]) / 2 pi)``; cycle ``c`` of ``C``
    goes to fold ``floor(c * folds / C)``, so folds differ by at most one cycle.
    """
    cycle = _cycle_ids(phase)
    n = int(cycle.max()) + 1
    if folds > n:
        raise InputError(f"cross-validation needs at least one cycle per fold: {folds} folds but {n} cycles")
    return (cycle * folds) // n


def _cycle_ids(phase) -> np.ndarray:
    """Cycle number (T,) of each sample, counting only the cycles present: 0, 1, ... (joined bouts skip
    whole turns between them, :func:`geogait.models.fitting.join_phases`)."""
    phase = np.asarray(phase, dtype=float)
    _, ids = np.unique(np.floor((phase - phase[0]) / (2 * np.pi)).astype(int), return_inverse=True)
    return ids.reshape(-1)


def choose_scheme(scheme: str, cycles: float) -> str:
    if scheme not in SCHEMES:
        raise InputError(f"the hold-out scheme must be one of {list(SCHEMES)}, got {scheme!r}")
    if scheme == "auto":
        return "kfold" if cycles < SHORT_RECORD_CYCLES else "tail"
    return scheme


@dataclasses.dataclass(frozen=True)
class Validation:
    """Held-out scores of a model, and the predictions they come from.

    ``fitted``: the models fitted on every sample (the ones to save);
    ``scheme``, ``folds``, ``cycles``; ``gamma_abs``, ``gamma_rms`` (d,)
    per body-velocity component and ``cost_gamma_abs``, ``cost_gamma_rms``
    (None without a cost channel); ``scored`` (T,) bool, the samples scored;
    ``fold`` (T,) int (-1: not held out); ``t`` (T,) the bouts' times;
    ``truth``, ``prediction``, ``baseline`` (T, d): measured, held-out
    predicted and phase-average body velocities (NaN where not scored).
    """

    fitted: FittedModels
    scheme: str
    folds: int
    cycles: float
    gamma_abs: np.ndarray
    gamma_rms: np.ndarray
    cost_gamma_abs: float | None
    cost_gamma_rms: float | None
    scored: np.ndarray
    fold: np.ndarray
    t: np.ndarray
    truth: np.ndarray
    prediction: np.ndarray
    baseline: np.ndarray
    fraction: float = DEFAULT_TAIL_FRACTION

    def describe(self) -> str:
        if self.scheme == "kfold":
            return f"{self.folds}-fold cross-validation by whole cycles; the phase from all cycles"
        return f"last {100 * self.fraction:.0f} % of the cycles; the phase from all cycles"


def validate(data, *, scheme: str = "auto", folds: int = DEFAULT_FOLDS, fraction: float = DEFAULT_TAIL_FRACTION,
             min_cycles: float | None = None, **fit_options) -> Validation:
    """Fit on all of ``data`` and score held-out cycles (module docstring).

    ``data``: a Trajectory, a :class:`~geogait.data.recording.Recording` or a list
    of trajectories of one gait. ``fit_options`` go to
    :func:`~geogait.models.fitting.fit_models`.
    """
    if isinstance(folds, bool) or not isinstance(folds, (int, np.integer)) or folds < 2:
        raise InputError(f"folds must be an integer >= 2, got {folds!r}")
    if "keep" in fit_options or "reuse_phase" in fit_options:
        raise InputError("validate chooses the samples each fit keeps; do not pass keep= or reuse_phase=")
    if isinstance(fraction, bool) or not (isinstance(fraction, numbers.Real) and 0 < fraction < 1):
        raise InputError(f"the held-out fraction must be above 0 and below 1, got {fraction!r}")
    bouts = as_bouts(data, "validate")
    fitted = fit_models(bouts, min_cycles=min_cycles, **fit_options)
    phase = fitted.phase
    cycles = sum(b.duration for b in bouts) / fitted.gait.period
    scheme = choose_scheme(scheme, cycles)
    if scheme == "tail":
        start = _cycle_ids(phase)
        n_cycles = start.max() + 1
        fold = np.where(start >= np.round((1 - fraction) * n_cycles), 0, -1)
        if not (fold == 0).any() or (fold == 0).all():
            raise InputError(f"a held-out fraction of {fraction:g} of {n_cycles:.0f} cycles leaves nothing to fit "
                             "or to score; choose a fraction nearer 0.3")
        n_folds = 1
    else:
        fold = cycle_folds(phase, folds)
        n_folds = int(folds)
    measured = np.concatenate([b.measured_mask for b in bouts])
    xi = np.concatenate([b.body_velocity for b in bouts])
    r = np.concatenate([b.r for b in bouts])
    rdot = np.concatenate([b.rdot for b in bouts])
    cost = None if bouts[0].cost_rate is None else np.concatenate([b.cost_rate for b in bouts])
    pred, base = np.full_like(xi, np.nan), np.full_like(xi, np.nan)
    cpred, cbase = (None, None) if cost is None else (np.full_like(cost, np.nan), np.full_like(cost, np.nan))
    for k in range(n_folds):
        test = fold == k
        model = fit_models(bouts, keep=~test, reuse_phase=fitted, **fit_options)
        pred[test] = model.connection.predict(phase[test], r[test], rdot[test])
        base[test] = model.velocity_baseline.predict(phase[test])
        if cost is not None and model.metric is not None:
            cpred[test] = model.metric.predict(phase[test], r[test], rdot[test])
            cbase[test] = model.cost_baseline.predict(phase[test])
    scored = (fold >= 0) & measured
    ga = gamma_abs(pred[scored], xi[scored], base[scored])
    gr = gamma_rms(pred[scored], xi[scored], base[scored])
    cga = cgr = None
    if cost is not None:
        cga = float(gamma_abs(cpred[scored, None], cost[scored, None], cbase[scored, None])[0])
        cgr = float(gamma_rms(cpred[scored, None], cost[scored, None], cbase[scored, None])[0])
    pred[~scored], base[~scored] = np.nan, np.nan
    return Validation(fitted=fitted, scheme=scheme, folds=n_folds, cycles=float(cycles), gamma_abs=ga,
                      gamma_rms=gr, cost_gamma_abs=cga, cost_gamma_rms=cgr, scored=scored, fold=fold,
                      t=np.concatenate([b.t for b in bouts]), truth=xi, prediction=pred, baseline=base,
                      fraction=float(fraction))
