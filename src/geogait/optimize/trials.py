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
import math
from dataclasses import dataclass

import numpy as np

from geogait.errors import InputError
from geogait.options import Options
from geogait.phase.gait import mahalanobis_distance
from geogait.models import ModelFitError
from geogait.optimize.predict import model_phases

__all__ = ["Pooling", "RunMemory", "DEFAULT_POOL", "DEFAULT_POOL_SCALE", "TrialData", "gait_distance", "pool_weights", "pooled_models", "POOL_MIN_WEIGHT"]

#: Trials whose pooling weight falls below this are left out of a pooled fit (exp(-3): Z_j > 6 s).
POOL_MIN_WEIGHT = float(np.exp(-3.0))
#: Phases at which two trials' gaits are compared for their pooling weight.
POOL_N_PHASES = 64


@dataclass
class TrialData:
    """One trial of a run: what was commanded, what was recorded, and what was fitted and measured.

    Attributes
    ----------
    params : numpy.ndarray, shape (P,)
        The commanded parameters.
    trajectory : Trajectory
        The recorded trial.
    fitted : FittedModels
        The models fitted to this trial alone.
    offset : float
        Commanded minus estimated phase, rad: commanded phase = estimated phase + offset.
    regularised : bool
        Whether the fit needed the ridge fallback.
    nets : numpy.ndarray, shape (c, *pose_shape)
        Net motion of each of the trial's ``c`` cycles.
    lengths : numpy.ndarray, shape (c,)
        Metric length of each cycle.
    pair : GaitPair, optional
        Its commanded and executed gaits (:class:`~geogait.optimize.command_map.GaitPair`), when the
        command map is learned; default None.
    """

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
        """The executed gait estimate of the actuated joints at commanded phases ``psi`` (N,) -> (N, n_u).

        Parameters
        ----------
        psi : array_like, shape (N,)
            Commanded phases, rad.

        Returns
        -------
        numpy.ndarray, shape (N, n_u)
            Joint angles, rad.
        """
        return self.fitted.command_gait(np.asarray(psi, dtype=float) - self.offset)

    def precision(self, psi) -> np.ndarray:
        """Inverse noise covariance of this trial's actuated gait at commanded phases ``psi`` -> (N, n_u, n_u).

        Parameters
        ----------
        psi : array_like, shape (N,)
            Commanded phases, rad.

        Returns
        -------
        numpy.ndarray, shape (N, n_u, n_u)
            Per rad^2.
        """
        return np.linalg.inv(self.fitted.command_gait.covariance_at(np.asarray(psi, dtype=float) - self.offset))


def gait_distance(trial: TrialData, base: TrialData, n_phases: int = POOL_N_PHASES) -> float:
    """Mahalanobis distance (eq. 2.22) of ``trial``'s executed gait from ``base``'s, in ``base``'s covariance.

    Parameters
    ----------
    trial : TrialData
        The trial whose gait is measured.
    base : TrialData
        The trial whose gait and noise covariance are the reference.
    n_phases : int, default POOL_N_PHASES (64)
        Commanded phases ``2 pi j / n_phases`` the gaits are compared at.

    Returns
    -------
    float
        Z, dimensionless.
    """
    psi = model_phases(n_phases)
    return float(mahalanobis_distance(trial.executed(psi) - base.executed(psi), base.precision(psi)))


def pool_weights(trials, base: TrialData, *, pool: int, scale: float) -> list[tuple[TrialData, float]]:
    """The trials pooled with ``base`` and their weights: ``base`` (weight 1) first, then up to ``pool``
    others with ``exp(-Z / (2 scale)) >= POOL_MIN_WEIGHT``, nearest first.

    Parameters
    ----------
    trials : sequence of TrialData
        The run's trials (``base`` among them or not).
    base : TrialData
        The trial the models are centred on.
    pool : int
        At most this many other trials are kept (0: ``base`` alone).
    scale : float
        The pooling scale ``s``, in units of Z (the optimizer passes ``pool_scale * threshold``).

    Returns
    -------
    list of tuple
        ``(trial, weight)`` pairs.
    """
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

    Parameters
    ----------
    trials : sequence of TrialData
        The run's trials (``base`` among them or not).
    base : TrialData
        The trial the models are centred on.
    pool : int
        At most this many other trials are kept (0: ``base`` alone).
    scale : float
        The pooling scale ``s``, in units of Z (the optimizer passes ``pool_scale * threshold``).
    ridge_fallback : float
        The relative ridge of a refit whose design is rank-deficient without one.
    candidates : dict, optional
        Unfitted connection models by name, to choose among by held-out Gamma; default None (the base's
        connection model is refitted).

    Returns
    -------
    tuple
        ``(fitted, n_trials, regularised, choice)`` as above.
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


#: Earlier trials pooled into each step's models at most (0: the newest alone, the thesis's rule).
DEFAULT_POOL = 10
#: Pooling scale, in units of the threshold: trial j's samples weigh exp(-Z_j / (2 pool_scale threshold)).
DEFAULT_POOL_SCALE = 1.0


@dataclasses.dataclass(frozen=True)
class Pooling(Options):
    """Which earlier trials enter each step's models (:func:`pooled_models`), as an option bag.

    Parameters
    ----------
    pool : int, default 10
        At most this many earlier trials are pooled (0: the newest trial alone, the thesis's rule).
    pool_scale : float, default 1
        The pooling scale in units of the step threshold: trial j's samples
        weigh ``exp(-Z_j / (2 pool_scale threshold))`` (Z_j of eq. 2.22).

    Raises
    ------
    InputError
        Naming ``pool`` (not a whole number >= 0) or ``pool_scale`` (not positive and finite).

    Examples
    --------
    >>> Pooling(pool=0).to_dict()
    {'pool': 0, 'pool_scale': 1.0}
    """

    pool: int = DEFAULT_POOL
    pool_scale: float = DEFAULT_POOL_SCALE

    def __post_init__(self):
        pool = self.pool
        if isinstance(pool, bool) or not isinstance(pool, (int, float, np.integer, np.floating)) \
                or not math.isfinite(pool) or int(pool) != pool or pool < 0:
            raise InputError(f"Pooling: pool must be a number of trials >= 0, got {pool!r}")
        scale = self.pool_scale
        if isinstance(scale, bool) or not isinstance(scale, (int, float, np.integer, np.floating)) \
                or not (math.isfinite(scale) and scale > 0):
            raise InputError(f"Pooling: pool_scale must be positive, got {scale!r}")
        object.__setattr__(self, "pool", int(pool))
        object.__setattr__(self, "pool_scale", float(scale))


@dataclass
class RunMemory:
    """What a run remembers between iterations: every round of trials and the incumbent.

    ``rounds[i]`` holds the K :class:`~geogait.optimize.trials.TrialData` of iteration
    i, ``params[i]`` its (K, P) parameters, ``measured[i]`` and
    ``measured_se[i]`` its measured library objective; ``incumbent`` is the
    index of the round the next step starts from, ``last_step`` (K, P) the
    step proposed last, ``last_record`` its record, ``command_map`` the
    commanded -> executed map learned from every trial so far.

    Attributes
    ----------
    rounds : list of list of TrialData, default []
        The K trials of each iteration.
    params : list of numpy.ndarray, default []
        Each iteration's (K, P) parameters.
    measured : list of float, default []
        Each iteration's measured library objective.
    measured_se : list of float, default []
        Its standard error.
    incumbent : int or None, default None
        The round the next step starts from.
    last_step : numpy.ndarray or None, default None
        The (K, P) step proposed last.
    last_record : IterationRecord or None, default None
        The record of the last step.
    command_map : CommandMap or None, default None
        The commanded -> executed map learned from every trial (``command_map=True``).
    accepted : list of int, default []
        The rounds that became the incumbent.
    precision : dict, default {}
        Cache: ``(round, gait) -> C^-1`` on the phase grid.
    shapes : dict, default {}
        Cache: ``(round, gait) ->`` commanded shapes on that grid.
    same : dict, default {}
        Cache: ``(round, round) ->`` whether they commanded the same gait.
    """

    rounds: list = dataclasses.field(default_factory=list)
    params: list = dataclasses.field(default_factory=list)
    measured: list = dataclasses.field(default_factory=list)
    measured_se: list = dataclasses.field(default_factory=list)
    incumbent: int | None = None
    last_step: np.ndarray | None = None
    last_record: object = None  # the IterationRecord of the last step
    command_map: object = None  # the CommandMap learned from every trial (command_map=True)
    accepted: list = dataclasses.field(default_factory=list)  # rounds that became the incumbent
    precision: dict = dataclasses.field(default_factory=dict)  # (round, gait) -> C^-1 on the phase grid, cached
    shapes: dict = dataclasses.field(default_factory=dict)  # (round, gait) -> commanded shapes on that grid
    same: dict = dataclasses.field(default_factory=dict)  # (round, round) -> same commanded gait?

    def add(self, params, trials, measured: float, measured_se: float) -> int:
        """Append a round of trials (K TrialData) at ``params`` (K, P) with its measured objective; its index.

        Parameters
        ----------
        params : array_like (K, P)
        trials : list of TrialData
        measured, measured_se : float
            The round's measured library objective and its standard error.

        Returns
        -------
        int
            The round's index (0-based).
        """
        self.rounds.append(list(trials))
        self.params.append(np.array(params, dtype=float))
        self.measured.append(float(measured))
        self.measured_se.append(float(measured_se))
        return len(self.rounds) - 1


