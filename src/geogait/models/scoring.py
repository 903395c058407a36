"""Held-out prediction and scoring, in one place (thesis eq. 4.32 and §4.2.4).

A fitted model is judged on samples it was not fitted on by Gamma, the
share of the phase-average baseline's error it removes, in both forms of
:mod:`geogait.models.quality`: the absolute-error form of eq. 4.32
(``gamma_abs``) and the RMS form of §4.2.4 (``gamma_rms``). Everything that
scores held-out data calls this module:

* :func:`score_fitted` scores a :class:`~geogait.models.fitted.FittedModels`
  on another trial (``score_models``, the estimator's ``score``);
* :func:`score_predictions` turns pooled predictions into a :class:`Score`
  (the folds of :func:`geogait.models.validation.validate`);
* :func:`fold_gamma` is the (optionally weighted) Gamma of one fold of
  :func:`geogait.models.selection.choose_model`.

Truth is the trial's measured channels on its measured samples (not those
filled in across gaps), or the exact channels a simulator supplies
(``body_velocity=``, ``rdot=``).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from geogait.errors import InputError
from geogait.models.quality import gamma_abs, gamma_rms

__all__ = ["ChannelScore", "Score", "Prediction", "fold_gamma", "score_predictions", "predict_fitted",
           "score_fitted", "with_channels", "SCORE_KEYS"]

#: The keys of the dict ``score_models`` returned before it returned a :class:`Score`; ``score[key]``
#: still answers them.
SCORE_KEYS = ("gamma_abs", "gamma_rms", "cost_gamma_abs", "cost_gamma_rms", "phase")


@dataclass(frozen=True)
class ChannelScore:
    """Gamma of one output channel, in both forms.

    Parameters
    ----------
    name : str
        The channel (``"v_x"``, ``"omega"``, ``"cost_rate"``, ``"suds.rdot[r1]"``, ...).
    gamma_rms : float
        RMS form (§4.2.4): ``1 - rms(pred - truth) / rms(base - truth)``.
    gamma_abs : float
        Absolute-error form (eq. 4.32): ``1 - sum|pred - truth| / sum|base - truth|``.
    """

    name: str
    gamma_rms: float
    gamma_abs: float


@dataclass(frozen=True, repr=False)
class Score:
    """Held-out Gamma of fitted models, per named output channel.

    Parameters
    ----------
    velocity_names : tuple of str
        The body-velocity components (SE(2): ``("v_x", "v_y", "omega")``).
    gamma_rms, gamma_abs : ndarray (d,)
        Gamma of the body-velocity prediction per component (§4.2.4, eq. 4.32).
    cost_gamma_rms, cost_gamma_abs : float or None
        Gamma of the cost-rate prediction (None without a metric model or cost channel).
    extra : dict
        ``name -> tuple of ChannelScore`` for the extra models scored.
    phase : ndarray (T,) or None
        The training Phaser's phase of the scored trial's samples (radians; bouts one after another).
    n_scored : int
        How many samples were scored.

    Notes
    -----
    ``score["gamma_abs"]`` and the other :data:`SCORE_KEYS` answer as the dict
    ``score_models`` used to return; ``score["omega"]`` gives a channel's :class:`ChannelScore`.
    """

    velocity_names: tuple
    gamma_rms: np.ndarray
    gamma_abs: np.ndarray
    cost_gamma_rms: float | None = None
    cost_gamma_abs: float | None = None
    extra: dict = field(default_factory=dict)
    phase: np.ndarray | None = None
    n_scored: int = 0

    @property
    def components(self) -> tuple:
        """Every scored channel as a :class:`ChannelScore`: body velocity, then cost, then extra models.

        Returns
        -------
        tuple of ChannelScore
        """
        out = [ChannelScore(n, float(r), float(a)) for n, r, a in
               zip(self.velocity_names, self.gamma_rms, self.gamma_abs, strict=True)]
        if self.cost_gamma_rms is not None:
            out.append(ChannelScore("cost_rate", self.cost_gamma_rms, self.cost_gamma_abs))
        for scores in self.extra.values():
            out.extend(scores)
        return tuple(out)

    def __getitem__(self, key):
        if key in SCORE_KEYS:
            return getattr(self, key)
        for c in self.components:
            if c.name == key:
                return c
        raise KeyError(f"Score has no channel {key!r}; it has {[c.name for c in self.components]} "
                       f"and the keys {list(SCORE_KEYS)}")

    def get(self, key, default=None):
        """``self[key]``, or ``default`` when there is no such key or channel.

        Parameters
        ----------
        key : str
            A :data:`SCORE_KEYS` entry or a channel name.
        default
            Returned for a missing key.

        Returns
        -------
        object
        """
        try:
            return self[key]
        except KeyError:
            return default

    def to_dict(self) -> dict:
        """JSON-ready: ``{channel: {"gamma_rms": .., "gamma_abs": ..}}`` and ``n_scored`` (no phases).

        Returns
        -------
        dict
        """
        return {"channels": {c.name: {"gamma_rms": c.gamma_rms, "gamma_abs": c.gamma_abs} for c in self.components},
                "n_scored": int(self.n_scored)}

    def summary(self) -> str:
        """One line per channel: Gamma in both forms.

        Returns
        -------
        str
        """
        lines = [f"Score on {self.n_scored} samples (Gamma: 1 perfect, 0 = phase average)"]
        lines += [f"  {c.name:<14s} gamma_rms {c.gamma_rms:+.3f}  gamma_abs {c.gamma_abs:+.3f}"
                  for c in self.components]
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"<{self.summary()}>"


@dataclass(frozen=True, repr=False)
class Prediction:
    """What fitted models predict at a trial's samples, and the phase-average baselines.

    Parameters
    ----------
    phase : ndarray (T,)
        The training Phaser's phase of each sample, radians.
    body_velocity : ndarray (T, d)
        Predicted body velocity (connection model, eq. 2.13).
    cost_rate : ndarray (T,) or None
        Predicted cost rate (metric model, eq. 2.14).
    velocity_baseline : ndarray (T, d)
        The phase average of the training body velocity at these phases.
    cost_baseline : ndarray (T,) or None
        The phase average of the training cost rate.
    extra : dict
        ``name -> (T, k)`` predictions of the extra models.
    """

    phase: np.ndarray
    body_velocity: np.ndarray
    cost_rate: np.ndarray | None
    velocity_baseline: np.ndarray
    cost_baseline: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    def summary(self) -> str:
        """One line: samples and channels predicted.

        Returns
        -------
        str
        """
        chans = ["body_velocity"] + (["cost_rate"] if self.cost_rate is not None else []) + list(self.extra)
        return f"Prediction of {', '.join(chans)} at {self.phase.size} samples"

    def __repr__(self) -> str:
        return f"<{self.summary()}>"


def fold_gamma(pred, truth, base, weight, criterion):
    """Gamma per component (k,) of one held-out fold; weighted when ``weight`` is given.

    Parameters
    ----------
    pred, truth, base : ndarray (T, k)
        Prediction, truth and phase-average baseline.
    weight : ndarray (T,) or None
        Sample weights (None: the plain forms of :mod:`geogait.models.quality`).
    criterion : str
        ``"gamma_rms"`` (§4.2.4) or ``"gamma_abs"`` (eq. 4.32).

    Returns
    -------
    ndarray (k,)
        NaN for a component the baseline predicts exactly (it carries no information).
    """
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


def _channel_scores(prefix, names, pred, truth, base):
    pred, truth, base = (np.asarray(x, dtype=float).reshape(len(x), -1) for x in (pred, truth, base))
    ga, gr = gamma_abs(pred, truth, base), gamma_rms(pred, truth, base)
    return tuple(ChannelScore(f"{prefix}.{n}", float(r), float(a)) for n, r, a in zip(names, gr, ga, strict=True))


def score_predictions(velocity_names, pred, truth, base, mask, *, cost=None, phase=None, extra=None) -> Score:
    """A :class:`Score` from predictions, truth and baselines at the samples ``mask`` selects.

    Parameters
    ----------
    velocity_names : sequence of str
        Names of the body-velocity components.
    pred, truth, base : ndarray (T, d)
        Predicted, true and phase-average body velocity.
    mask : ndarray of bool (T,)
        The samples scored.
    cost : tuple, optional
        ``(pred (T,), truth (T,), base (T,))`` of the cost rate.
    phase : ndarray (T,), optional
        Kept in the score.
    extra : dict, optional
        ``name -> (output names, pred (T, k), truth (T, k), base (T, k))`` of extra models.

    Returns
    -------
    Score
    """
    m = np.asarray(mask, dtype=bool)
    out = {"gamma_abs": gamma_abs(pred[m], truth[m], base[m]), "gamma_rms": gamma_rms(pred[m], truth[m], base[m])}
    if cost is not None:
        p, t, b = (np.asarray(x)[m, None] for x in cost)
        out["cost_gamma_abs"] = float(gamma_abs(p, t, b)[0])
        out["cost_gamma_rms"] = float(gamma_rms(p, t, b)[0])
    scored_extra = {name: _channel_scores(name, names, p[m], t[m], b[m])
                    for name, (names, p, t, b) in (extra or {}).items()}
    return Score(velocity_names=tuple(velocity_names), extra=scored_extra, phase=phase, n_scored=int(m.sum()), **out)


def with_channels(trajectory, *, rdot=None, body_velocity=None):
    """``trajectory`` with its shape velocities and body velocity replaced by exact ones (a simulator's).

    Parameters
    ----------
    trajectory : Trajectory
        The trial.
    rdot : array_like (T, n), optional
        Exact shape velocities, rad/s.
    body_velocity : array_like (T, d), optional
        Exact body velocity (body lengths/s, rad/s).

    Returns
    -------
    Trajectory
        A copy (the same object when neither is given); every other channel is the trajectory's own.

    Raises
    ------
    InputError
        For arrays of the wrong shape.
    """
    if rdot is None and body_velocity is None:
        return trajectory
    view = copy.copy(trajectory)
    for name, value in (("rdot", rdot), ("body_velocity", body_velocity)):
        if value is None:
            continue
        value = np.array(value, dtype=float)
        own = getattr(trajectory, name)
        if value.shape != own.shape:
            raise InputError(f"{name} must have the shape {own.shape} of the trajectory's own {name}, got "
                             f"{value.shape}")
        value.setflags(write=False)
        object.__setattr__(view, name, value)  # a frozen dataclass: its fields are replaced on the copy only
    return view


def predict_fitted(fitted, trajectory, *, rdot=None, extra_models=True) -> Prediction:
    """Predictions of ``fitted``'s models at the samples of ``trajectory`` (one trial or bouts).

    Parameters
    ----------
    fitted : FittedModels
        The fit of a training trial.
    trajectory : Trajectory, Recording or list of Trajectory
        The trial(s) to predict; each bout is phased on its own by the training Phaser.
    rdot : array_like (T, n), optional
        Exact shape velocities (rad/s) to predict from (one trajectory only).
    extra_models : bool
        Also predict the extra models (default True).

    Returns
    -------
    Prediction
    """
    from geogait.data.recording import as_bouts

    bouts = as_bouts(trajectory, "predict")
    if rdot is not None:
        if len(bouts) > 1:
            raise InputError(f"predict: rdot= needs a single trajectory, got {len(bouts)} bouts")
        bouts = [with_channels(bouts[0], rdot=rdot)]
    phase = np.concatenate([fitted.phase_of(b) for b in bouts])
    cat = lambda name: np.concatenate([getattr(b, name) for b in bouts])  # noqa: E731
    r, rd = cat("r"), cat("rdot")
    xi = fitted.connection.predict(phase, r, rd)
    base = fitted.velocity_baseline.predict(phase)
    cost = cost_base = None
    if fitted.metric is not None:
        cost = fitted.metric.predict(phase, r, rd)
        cost_base = None if fitted.cost_baseline is None else fitted.cost_baseline.predict(phase)
    extra = {}
    for name, model in (fitted.extra.items() if extra_models else ()):
        rddot = cat("rddot") if model._needs_acceleration(r.shape[1]) else None
        extra[name] = np.asarray(model.predict(phase, r, rd, rddot), dtype=float).reshape(len(phase), -1)
    return Prediction(phase=phase, body_velocity=xi, cost_rate=cost, velocity_baseline=base, cost_baseline=cost_base,
                      extra=extra)


def score_fitted(fitted, trajectory, *, rdot=None, body_velocity=None, extra_baselines=None) -> Score:
    """Gamma of fitted models on a (held-out) trial, per named channel; see the module docstring.

    Parameters
    ----------
    fitted : FittedModels
        The fit of a training trial.
    trajectory : Trajectory, Recording or list of Trajectory
        The trial(s) to score; bouts are phased one by one and their samples pooled.
    rdot, body_velocity : array_like, optional
        Exact channels of a single trajectory: the shape velocities predicted from, and the body
        velocity (also the extra models' body-velocity truth) scored against.
    extra_baselines : dict, optional
        ``name -> fitted PhaseAverageModel`` of each extra model's training outputs; the extra models
        named here are scored too (:class:`~geogait.models.estimator.GaitModelEstimator` keeps them).

    Returns
    -------
    Score
    """
    from geogait.data.recording import as_bouts

    bouts = as_bouts(trajectory, "score_models")
    if (rdot is not None or body_velocity is not None) and len(bouts) > 1:
        raise InputError(f"score: rdot= and body_velocity= need a single trajectory, got {len(bouts)} bouts")
    if rdot is not None or body_velocity is not None:
        bouts = [with_channels(bouts[0], rdot=rdot, body_velocity=body_velocity)]
    pred = predict_fitted(fitted, bouts, extra_models=bool(extra_baselines))
    cat = lambda name: np.concatenate([getattr(b, name) for b in bouts])  # noqa: E731
    m = cat("measured_mask")  # samples filled in across gaps are not scored
    cost = None
    if fitted.metric is not None and bouts[0].cost_rate is not None:
        cost = (pred.cost_rate, cat("cost_rate"), pred.cost_baseline)
    extra = {}
    for name, baseline in (extra_baselines or {}).items():
        model = fitted.extra[name]
        truth = np.concatenate([model.output_data(b)[0] for b in bouts])
        extra[name] = (list(model.output_names_), pred.extra[name], truth,
                       np.asarray(baseline.predict(pred.phase), dtype=float).reshape(len(truth), -1))
    return score_predictions(fitted.group.velocity_names, pred.body_velocity, cat("body_velocity"),
                             pred.velocity_baseline, m, cost=cost, phase=pred.phase, extra=extra)
