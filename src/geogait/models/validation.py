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
import inspect
import numbers

import numpy as np

from geogait.errors import InputError, refuse_unknown
from geogait.data.recording import as_bouts
from geogait.models.fitted import FittedModels
from geogait.models.fitting import fit_models
from geogait.models.scoring import Score, score_predictions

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

    Parameters
    ----------
    phase : array_like (T,)
        Unwrapped phase of each sample, radians.
    folds : int
        Number of folds.

    Returns
    -------
    ndarray of int (T,)
        Fold 0 to ``folds - 1`` of each sample.

    Raises
    ------
    InputError
        When there are fewer cycles than folds.
    """
    cycle = _cycle_ids(phase)
    n = int(cycle.max()) + 1
    if folds > n:
        raise InputError(f"cross-validation needs at least one cycle per fold: {folds} folds but {n} cycles")
    return (cycle * folds) // n


def _cycle_ids(phase) -> np.ndarray:
    """Cycle number (T,) of each sample, counting only the cycles present: 0, 1, ... (joined bouts skip
    whole turns between them, :func:`geogait.phase.choice.join_phases`)."""
    phase = np.asarray(phase, dtype=float)
    _, ids = np.unique(np.floor((phase - phase[0]) / (2 * np.pi)).astype(int), return_inverse=True)
    return ids.reshape(-1)


def choose_scheme(scheme: str, cycles: float) -> str:
    """The hold-out scheme to use: ``"auto"`` resolved by the record's length.

    Parameters
    ----------
    scheme : str
        ``"auto"``, ``"tail"`` or ``"kfold"`` (:data:`SCHEMES`).
    cycles : float
        Number of cycles in the record; ``"auto"`` gives ``"kfold"`` below
        :data:`SHORT_RECORD_CYCLES`, else ``"tail"``.

    Returns
    -------
    str
        ``"tail"`` or ``"kfold"``.

    Raises
    ------
    InputError
        For a scheme not in :data:`SCHEMES`.
    """
    if scheme not in SCHEMES:
        raise InputError(f"the hold-out scheme must be one of {list(SCHEMES)}, got {scheme!r}")
    if scheme == "auto":
        return "kfold" if cycles < SHORT_RECORD_CYCLES else "tail"
    return scheme


@dataclasses.dataclass(frozen=True, repr=False)
class Validation:
    """Held-out scores of a model, and the predictions they come from.

    ``fitted``: the models fitted on every sample (the ones to save);
    ``scheme``, ``folds``, ``cycles``; ``gamma_abs``, ``gamma_rms`` (d,)
    per body-velocity component and ``cost_gamma_abs``, ``cost_gamma_rms``
    (None without a cost channel); ``scored`` (T,) bool, the samples scored;
    ``fold`` (T,) int (-1: not held out); ``t`` (T,) the bouts' times;
    ``truth``, ``prediction``, ``baseline`` (T, d): measured, held-out
    predicted and phase-average body velocities (NaN where not scored).

    Attributes
    ----------
    fitted : FittedModels
        The models fitted on every sample (the ones to save).
    scheme : str
        ``"tail"`` or ``"kfold"``.
    folds : int
        Number of folds fitted (1 for ``"tail"``).
    cycles : float
        Cycles in the record (its duration over the gait's period).
    gamma_abs, gamma_rms : ndarray (d,)
        Held-out Gamma per body-velocity component (eq. 4.32, §4.2.4).
    cost_gamma_abs, cost_gamma_rms : float or None
        The same for the cost rate (None without a cost channel).
    scored : ndarray of bool (T,)
        The samples scored.
    fold : ndarray of int (T,)
        Fold of each sample (-1: not held out).
    t : ndarray (T,)
        The bouts' times, seconds.
    truth, prediction, baseline : ndarray (T, d)
        Measured, held-out predicted and phase-average body velocities (NaN where not scored).
    fraction : float
        Share of the cycles the tail scheme holds out (default :data:`DEFAULT_TAIL_FRACTION`).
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

    @property
    def score(self) -> Score:
        """The held-out Gamma as a :class:`~geogait.models.scoring.Score` (per named channel).

        Returns
        -------
        Score
        """
        names = self.fitted.group.velocity_names
        return Score(velocity_names=tuple(names), gamma_rms=self.gamma_rms, gamma_abs=self.gamma_abs,
                     cost_gamma_rms=self.cost_gamma_rms, cost_gamma_abs=self.cost_gamma_abs,
                     phase=self.fitted.phase, n_scored=int(np.sum(self.scored)))

    def summary(self) -> str:
        """A few lines: the scheme and the held-out Gamma per channel.

        Returns
        -------
        str
        """
        return f"Validation: {self.describe()}, {self.cycles:.3g} cycles\n" + self.score.summary()

    def __repr__(self) -> str:
        return f"<{self.summary()}>"

    def describe(self) -> str:
        """The hold-out scheme in words.

        Returns
        -------
        str
        """
        if self.scheme == "kfold":
            return f"{self.folds}-fold cross-validation by whole cycles; the phase from all cycles"
        return f"last {100 * self.fraction:.0f} % of the cycles; the phase from all cycles"


#: What ``validate(**fit_options)`` may pass on to :func:`~geogait.models.fitting.fit_models` (validate sets
#: ``min_cycles``, ``keep`` and ``reuse_phase`` itself).
_FIT_MODELS_OPTIONS = tuple(name for name, p in inspect.signature(fit_models).parameters.items()
                            if p.kind is p.KEYWORD_ONLY and name not in ("min_cycles", "keep", "reuse_phase"))


def validate(data, *, scheme: str = "auto", folds: int = DEFAULT_FOLDS, fraction: float = DEFAULT_TAIL_FRACTION,
             min_cycles: float | None = None, **fit_options) -> Validation:
    """Fit on all of ``data`` and score held-out cycles (module docstring).

    ``data``: a Trajectory, a :class:`~geogait.data.recording.Recording` or a list
    of trajectories of one gait. ``fit_options`` go to
    :func:`~geogait.models.fitting.fit_models`.

    Parameters
    ----------
    data : Trajectory, Recording or list of Trajectory
        The record, every bout of one gait.
    scheme : str
        ``"auto"`` (default), ``"tail"`` or ``"kfold"`` (keyword-only; :func:`choose_scheme`).
    folds : int
        Folds of the k-fold scheme, integer >= 2 (keyword-only; default :data:`DEFAULT_FOLDS`).
    fraction : float
        Share of the cycles the tail scheme holds out, between 0 and 1
        (keyword-only; default :data:`DEFAULT_TAIL_FRACTION`).
    min_cycles : float, optional
        Overrides Phaser's floor of cycles (keyword-only; :func:`~geogait.models.fitting.fit_models`).
    **fit_options
        Further keyword arguments of :func:`~geogait.models.fitting.fit_models`
        (``phaser``, ``connection``, ``metric``, ``models``, ``gait_options``,
        ``rdot``, ``body_velocity``, ``check``, ``options``); not ``keep`` or
        ``reuse_phase``, which validate sets.

    Returns
    -------
    Validation

    Raises
    ------
    InputError
        For a bad ``folds`` or ``fraction``, ``keep``/``reuse_phase`` given,
        an unknown scheme, or too few cycles to hold out.
    UnknownOptionError
        For a keyword :func:`~geogait.models.fitting.fit_models` does not take.
    """
    if isinstance(folds, bool) or not isinstance(folds, (int, np.integer)) or folds < 2:
        raise InputError(f"folds must be an integer >= 2, got {folds!r}")
    if "keep" in fit_options or "reuse_phase" in fit_options:
        raise InputError("validate chooses the samples each fit keeps; do not pass keep= or reuse_phase=")
    refuse_unknown("validate", fit_options, _FIT_MODELS_OPTIONS)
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
    score = score_predictions(fitted.group.velocity_names, pred, xi, base, scored,
                              cost=None if cost is None else (cpred, cost, cbase), phase=phase)
    pred[~scored], base[~scored] = np.nan, np.nan
    return Validation(fitted=fitted, scheme=scheme, folds=n_folds, cycles=float(cycles), gamma_abs=score.gamma_abs,
                      gamma_rms=score.gamma_rms, cost_gamma_abs=score.cost_gamma_abs,
                      cost_gamma_rms=score.cost_gamma_rms, scored=scored, fold=fold,
                      t=np.concatenate([b.t for b in bouts]), truth=xi, prediction=pred, baseline=base,
                      fraction=float(fraction))
