"""The trials of an optimisation run, and phase-local models pooled over the trials near a gait.

Every trial of a run is kept (:class:`TrialData`: its commanded parameters,
the recorded :class:`~geogait.data.trajectory.Trajectory`, the models fitted to
it alone, the offset between its commanded and estimated phase, and its
measured cycles). Near the optimum the newest trial alone is a noisy basis
for a gradient; but the phase-local model of thesis §2.4.2 is a *local*
regression around the gait, valid for any sample near it, whichever trial
recorded it. :func:`pooled_models` therefore refits the connection and
metric models around one trial's gait estimate on the samples of that trial
and of earlier trials whose gaits lie near it:

* every sample is put in the base trial's estimated phase through the
  commanded phase both trials share, ``phi = (phase_j + offset_j) - offset_base``;
* trial ``j`` enters with weight ``w_j = exp(-Z_j / (2 s))`` on each of its
  samples, where ``Z_j`` is the Mahalanobis distance (eq. 2.22) between
  trial j's executed gait and the base's, in the base's noise covariance,
  and ``s`` the pooling scale (``pool_scale``; in units of Z, like the
  step threshold); trials with ``w_j < POOL_MIN_WEIGHT`` are left out, and
  at most ``pool`` of the nearest are kept;
* the models are refitted by weighted least squares
  (``PhaseLocalModel.fit_arrays(..., sample_weight=...)``), the base trial's
  gait estimate (theta, C) defining the offsets and neighbourhoods.

With ``pool=0`` the base trial's own models are returned unchanged (the
thesis's rule: each step from the newest trial alone).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from geogait.phase.gait import mahalanobis_distance
from geogait.models import ModelFitError
from geogait.optimize.predict import model_phases

__all__ = ["TrialData", "gait_distance", "pool_weights", "pooled_models", "POOL_MIN_WEIGHT"]

#: Trials whose pooling weight falls below this are left out of a pooled fit (exp(-3): Z_j > 6 s).
POOL_MIN_WEIGHT = float(np.exp(-3.0))
#: Phases at which two trials' gaits are compared for their pooling weight.
POOL_N_PHASES = 64


@dataclass
class TrialData:
    """One trial of a run: what was commanded, what was recorded, and what was fitted and measured."""

    params: np.ndarray  # (P,) commanded parameters
    trajectory: object  # the recorded Trajectory
    fitted: object  # FittedModels from this trial alone
    offset: float  # commanded phase = estimated phase + offset
    regularised: bool  # the fit needed the ridge fallback
    nets: np.ndarray  # (c, *pose) net motion of each cycle
    lengths: np.ndarray  # (c,) metric length of each cycle
    pair: object = None  # its commanded and executed gaits (a command_map.GaitPair), when the map is learned

    @property
    def commanded_phase(self) -> np.ndarray:
        """(T,) each sample's phase in the commanded gait's phase."""
        return self.fitted.phase + self.offset

    def executed(self, psi) -> np.ndarray:
        """The executed gait estimate of the actuated joints at commanded phases ``psi`` (N,) -> (N, n_u)."""
        return self.fitted.command_gait(np.asarray(psi, dtype=float) - self.offset)

    def precision(self, psi) -> np.ndarray:
        """Inverse noise covariance of this trial's actuated gait at commanded phases ``psi`` -> (N, n_u, n_u)."""
        return np.linalg.inv(self.fitted.command_gait.covariance_at(np.asarray(psi, dtype=float) - self.offset))


def gait_distance(trial: TrialData, base: TrialData, n_phases: int = POOL_N_PHASES) -> float:
    """Mahalanobis distance (eq. 2.22) of ``trial``'s executed gait from ``base``'s, in ``base``'s covariance."""
    psi = model_phases(n_phases)
    return float(mahalanobis_distance(trial.executed(psi) - base.executed(psi), base.precision(psi)))


def pool_weights(trials, base: TrialData, *, pool: int, scale: float) -> list[tuple[TrialData, float]]:
    """The trials pooled with ``base`` and their weights: ``base`` (weight 1) first, then up to ``pool``
    others with ``exp(-Z / (2 scale)) >= POOL_MIN_WEIGHT``, nearest first."""
    chosen = [(base, 1.0)]
    if pool <= 0:
        return chosen
    others = [t for t in trials if t is not base]
    if not others:
        return chosen
    psi = model_phases(POOL_N_PHASES)  # the base's gait and noise once, every other trial's gait in one batch
    z = mahalanobis_distance(np.stack([t.executed(psi) for t in others]) - base.executed(psi), base.precision(psi))
    w = np.exp(-np.atleast_1d(z) / (2.0 * scale))
    others = [(t, float(wt)) for t, wt in zip(others, w) if wt >= POOL_MIN_WEIGHT]
    others.sort(key=lambda tw: -tw[1])
    return chosen + others[:pool]


def pooled_models(trials, base: TrialData, *, pool: int, scale: float, ridge_fallback: float,
                  candidates=None):
    """The base trial's FittedModels with connection, metric and extra models refitted on the pooled samples.

    Returns ``(fitted, n_trials, regularised, choice)``: the number of trials
    whose samples entered, whether the ridge fallback was needed, and the
    model choice's record. The models are unfitted copies of the base
    trial's (same blocks and options), except with ``candidates`` (a dict of
    unfitted connection models): the connection is then the candidate with
    the best held-out Gamma on the pooled samples, by folds of whole cycles
    (:func:`geogait.models.selection.choose_model`), and ``choice`` its
    :meth:`~geogait.models.selection.ModelChoice.to_dict`.
    """
    chosen = pool_weights(trials, base, pool=pool, scale=scale)
    if len(chosen) == 1 and candidates is None:
        return base.fitted, 1, base.regularised, {}
    fitted = base.fitted

    def cat(get):
        return np.concatenate([get(t) for t, _ in chosen])

    phase = cat(lambda t: t.commanded_phase - base.offset)
    r, rdot = cat(lambda t: t.trajectory.r), cat(lambda t: t.trajectory.rdot)
    weight = np.concatenate([np.full(t.trajectory.t.size, w) for t, w in chosen])
    group = fitted.group

    def refit(model, get_y, names, ridge):
        if model is None:
            return None
        fresh = model.with_options(ridge=max(model.ridge, ridge))
        rddot = cat(lambda t: t.trajectory.rddot) if fresh._needs_acceleration(r.shape[1]) else None
        return fresh.fit_arrays(phase, r, rdot, cat(get_y), fitted.gait, rddot=rddot, output_names=names,
                                group=group, sample_weight=weight)

    def fit_both(ridge):
        conn = refit(fitted.connection, lambda t: t.trajectory.body_velocity, list(group.velocity_names), ridge)
        met = None
        if fitted.metric is not None and all(t.trajectory.cost_rate is not None for t, _ in chosen):
            met = refit(fitted.metric, lambda t: t.trajectory.cost_rate, ["cost_rate"], ridge)
        return conn, met

    def fit_extra(ridge):
        return {name: refit(model, lambda t, m=model: m.output_data(t.trajectory)[0], list(model.output_names_), ridge)
                for name, model in fitted.extra.items()}

    def with_fallback(fit):
        """``fit(ridge)`` without a ridge, or with the fallback ridge on a rank-deficient design."""
        try:
            return fit(0.0), False
        except ModelFitError:
            return fit(ridge_fallback), True

    record = {}
    if candidates is not None:
        from geogait.models.selection import choose_model, cycles_from_phase

        labels = np.concatenate([cycles_from_phase(t.fitted.phase) + 100_000 * i for i, (t, _) in enumerate(chosen)])
        acc = cat(lambda t: t.trajectory.rddot) if any(
            m._needs_acceleration(r.shape[1]) for m in candidates.values()) else None
        choice = choose_model(candidates, phase, r, rdot, cat(lambda t: t.trajectory.body_velocity), fitted.gait,
                              cycle=labels, rddot=acc, sample_weight=weight,
                              output_names=list(group.velocity_names), group=group)
        record = choice.to_dict()
        conn, met, refitted = choice.model, fitted.metric, False
        if len(chosen) > 1 and fitted.metric is not None and all(t.trajectory.cost_rate is not None for t, _ in chosen):
            met, refitted = with_fallback(
                lambda ridge: refit(fitted.metric, lambda t: t.trajectory.cost_rate, ["cost_rate"], ridge))
    else:
        (conn, met), refitted = with_fallback(fit_both)
    extra, extra_refitted = with_fallback(fit_extra) if fitted.extra else ({}, False)
    if met is None:
        met = fitted.metric
    return (dataclasses.replace(fitted, connection=conn, metric=met, extra=extra), len(chosen),
            base.regularised or refitted or extra_refitted, record)
