"""From one recorded trial to a fitted phase-local model, and how well it predicts.

This is the estimation side of the data flow in DESIGN.md §1, in one call:

    Trajectory -> Phaser phase -> gait estimate (theta, C) -> connection + metric models

:func:`fit_models` does it for a training trial; :func:`score_models`
phases a held-out trial with the *training* Phaser (so phases are
comparable) and reports Gamma (eq. 4.32 and the RMS form of §4.2.4) of the
body-velocity and cost-rate predictions against the phase-average baseline
fitted on the training trial.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError, InputTypeError
from .gait import GAIT_MIN_CYCLES, GaitError, GaitEstimate, extract_gait
from .groups import SE2, LieGroup
from .models import (PhaseAverageModel, PhaseLocalModel, StokesConnectionModel, StokesMetricModel, gamma_abs,
                     gamma_rms)
from .phase import Phaser, PhaserError
from .trajectory import Trajectory

__all__ = ["FittedModels", "fit_models", "score_models", "oscillating_channels", "save_models", "load_models"]

#: A shape channel carries the rhythm when its standard deviation is at least this fraction of the
#: largest channel's (the reciprocal starts of §2.7 drive two joints and hold the others still).
OSCILLATING_RELATIVE = 0.25
#: Stricter thresholds tried in turn when Phaser rejects a weak channel (1.0: the largest alone).
OSCILLATING_RETRY = (0.25, 0.5, 0.75, 1.0)
#: A Phaser whose phase advances fewer than this fraction, or more than its inverse, of the cycles the
#: channels' spectra show is tried last: on figure-eight gaits (a joint at twice the gait's frequency)
#: the largest-swing section gave 6.9, 40.8 and 59.8 cycles over 30-cycle trials.
PHASE_ADVANCE_RATIO = 0.8


def oscillating_channels(r, *, relative: float = OSCILLATING_RELATIVE) -> np.ndarray:
    """Indices of the shape channels that carry the rhythm, for phase estimation.

    A gait may hold some joints still (the reciprocal initial gaits of §2.7
    drive two of eight); those channels carry only noise and would make the
    phase estimate fail. Keep the channels whose standard deviation is at
    least ``relative`` times the largest channel's.
    """
    sd = np.std(np.asarray(r, dtype=float), axis=0)
    return np.flatnonzero(sd >= relative * sd.max())


@dataclass(frozen=True)
class FittedModels:
    """Everything estimated from one training trial.

    ``connection`` predicts the body velocity (in the algebra of ``group``),
    ``metric`` the cost rate (None without a cost channel); ``extra`` holds
    any further models the caller asked :func:`fit_models` for, by name
    (e.g. a passive-joint model), each fitted on the same phase and gait.
    ``actuated`` is the trial's actuated-joint mask (n,) when some joints are
    passive (None: every joint is actuated); :attr:`command_gait` is then the
    gait of the actuated joints, the one a controller commands.
    """

    phaser: Phaser
    channels: np.ndarray  # shape channels the phaser uses
    phase: np.ndarray  # (T,) phase of each training sample, radians
    gait: GaitEstimate
    connection: PhaseLocalModel
    metric: PhaseLocalModel | None
    velocity_baseline: PhaseAverageModel  # phase average of the body velocity
    cost_baseline: PhaseAverageModel | None = field(default=None)
    group: LieGroup = field(default=SE2)
    extra: dict = field(default_factory=dict)
    actuated: np.ndarray | None = field(default=None)

    @property
    def command_gait(self) -> GaitEstimate:
        """The gait estimate of the actuated joints (:meth:`GaitEstimate.restrict`); all of it without passive joints."""
        if self.actuated is None or bool(np.all(self.actuated)):
            return self.gait
        return self.gait.restrict(np.asarray(self.actuated, dtype=bool))

    def phase_of(self, trajectory: Trajectory) -> np.ndarray:
        """Phases of another trial's samples, with the training Phaser."""
        return np.asarray(self.phaser.phase(trajectory.r[:, self.channels]))

    def predict(self, trajectory: Trajectory):
        """Predicted body velocity (T, 3) and cost rate (T,) or None for another trial."""
        phase = self.phase_of(trajectory)
        xi = self.connection.predict(phase, trajectory.r, trajectory.rdot)
        cost = None if self.metric is None else self.metric.predict(phase, trajectory.r, trajectory.rdot)
        return xi, cost


def _phaser_candidates(r, phaser):
    """Fitted Phasers to try, best first: ``(phaser, channels, phase)``; raises when none can be fitted.

    The default puts the Poincaré section on the oscillating channel with the
    largest swing (:func:`oscillating_channels`). A joint with a small swing at
    high noise may pass that test yet wind irregularly, and a channel at twice
    the gait's frequency (a figure-eight gait) bends the phase; so the next
    candidates keep only stronger channels (0.5, 0.75 of the largest swing,
    then the largest alone), then put the section on each other channel. A
    phase that advances fewer than ``GAIT_MIN_CYCLES`` cycles counts as a
    failure. A phase whose cycles differ from those the oscillating channels'
    spectra show (the lowest of their dominant frequencies) by more than the
    factor :data:`PHASE_ADVANCE_RATIO` either way (a bent phase loses cycles, a
    section crossed twice per cycle doubles them) is tried only after every
    candidate that agrees. A configured ``phaser`` is the only candidate.
    """
    if phaser is not None:
        channels = oscillating_channels(r, relative=OSCILLATING_RETRY[0])
        fitted = copy.deepcopy(phaser).fit(r[:, channels])  # the caller's object stays unfitted
        yield fitted, channels, np.asarray(fitted.phase(r[:, channels]))
        return
    sd = np.std(r, axis=0)
    tries = [(oscillating_channels(r, relative=rel), None) for rel in OSCILLATING_RETRY]
    first = tries[0][0]
    tries += [(first, int(sec)) for sec in np.argsort(-sd[first])[1:]]
    spectra = np.abs(np.fft.rfft(r[:, first] - r[:, first].mean(axis=0), axis=0))
    expected = int(np.min(np.argmax(spectra[1:], axis=0) + 1)) if spectra.shape[0] > 1 else 0
    seen, last_error, fallback, any_ok = set(), None, [], False
    for channels, section in tries:
        if section is None:
            section = int(np.argmax(sd[channels]))
        key = (tuple(channels.tolist()), section)
        if key in seen:
            continue
        seen.add(key)
        try:
            fitted = Phaser(section_channel=section).fit(r[:, channels])
        except PhaserError as exc:
            last_error = exc
            continue
        phase = np.asarray(fitted.phase(r[:, channels]))
        cycles = (float(np.ptp(phase)) if phase.size else 0.0) / (2 * np.pi)
        if cycles < GAIT_MIN_CYCLES:
            last_error = PhaserError(f"Phaser: the phase advances only {cycles:.3g} cycles over the record "
                                     f"(section on channel {section} of {channels.tolist()})")
            continue
        if expected and not PHASE_ADVANCE_RATIO <= cycles / expected <= 1 / PHASE_ADVANCE_RATIO:
            fallback.append((fitted, channels, phase))  # bent or doubled, unless nothing better turns up
            continue
        any_ok = True
        yield fitted, channels, phase
    yield from fallback
    if not (any_ok or fallback) and last_error is not None:
        raise last_error


def fit_models(trajectory: Trajectory, *, phaser: Phaser | None = None,
               connection: PhaseLocalModel | None = None,
               metric: PhaseLocalModel | None = None, models: dict | None = None,
               gait_options: dict | None = None, rdot=None, body_velocity=None) -> FittedModels:
    """Phase, gait and phase-local models from one trial of noisy cycles.

    ``phaser``, ``connection`` and ``metric`` are unfitted configured objects
    (defaults: ``Phaser()``, ``StokesConnectionModel()``,
    ``StokesMetricModel()``; any :class:`~geogait.models.PhaseLocalModel`
    whose outputs are the body velocity, resp. the cost rate, will do;
    copies are fitted, the caller's objects are left untouched). ``models``
    maps names to further unfitted models (any output channels, e.g.
    ``PhaseLocalModel(blocks, outputs="passive_rdot")``), fitted on the same
    phase and gait into :attr:`FittedModels.extra` (from the trajectory's own
    channels; ``rdot`` and ``body_velocity`` below apply to the connection
    and metric only). The phaser sees only the
    :func:`oscillating_channels` (a given Phaser's ``section_channel``
    indexes those), and by default puts its Poincaré section on the one with
    the largest standard deviation, dropping weak channels that Phaser
    rejects (:func:`_phaser_candidates`). The metric model is fitted only when the
    trajectory has a cost-rate channel. ``gait_options`` go to
    :func:`geogait.gait.extract_gait`. ``rdot`` and ``body_velocity``
    replace the trajectory's numerically differentiated velocities when a
    source knows them exactly (a simulator's own ``A(r) rdot``, as in the
    thesis's model-accuracy study).
    """
    if not isinstance(trajectory, Trajectory):
        raise InputTypeError(f"fit_models: expected a Trajectory, got {type(trajectory).__name__}")
    for name, m in (("connection", connection), ("metric", metric), *(models or {}).items()):
        if m is not None and not isinstance(m, PhaseLocalModel):
            raise InputTypeError(f"fit_models: {name} must be an unfitted PhaseLocalModel, got {type(m).__name__}")
    for name, m, want in (("connection", connection, "body_velocity"), ("metric", metric, "cost_rate")):
        if m is not None and tuple(m.outputs) != (want,):
            raise InputError(f"fit_models: the {name} model must have outputs={want!r}, got {list(m.outputs)}; "
                             "pass models with other outputs in models={...}")
    group = trajectory.group
    rdot = trajectory.rdot if rdot is None else np.asarray(rdot, dtype=float)
    xi = trajectory.body_velocity if body_velocity is None else np.asarray(body_velocity, dtype=float)
    first_error = None
    for phaser, channels, phase in _phaser_candidates(trajectory.r, phaser):
        try:  # a bent phase leaves phase bins empty: try the next candidate section
            gait = extract_gait(phase, trajectory.r, rdot, trajectory.t, **(gait_options or {}))
            break
        except GaitError as exc:
            first_error = first_error or exc
    else:
        raise first_error

    def fit_copy(model, y, names):
        model = copy.deepcopy(model)
        rddot = trajectory.rddot if model._needs_acceleration(trajectory.shape_dim) else None
        return model.fit_arrays(phase, trajectory.r, rdot, y, gait, rddot=rddot, output_names=names, group=group)

    conn = fit_copy(StokesConnectionModel() if connection is None else connection, xi, list(group.velocity_names))
    met, cost_base = None, None
    if trajectory.cost_rate is not None:
        met = fit_copy(StokesMetricModel() if metric is None else metric, trajectory.cost_rate, ["cost_rate"])
        cost_base = PhaseAverageModel().fit(phase, trajectory.cost_rate)
    extra = {}
    for name, model in (models or {}).items():
        extra[name] = copy.deepcopy(model).fit(trajectory, phase, gait)
    base = PhaseAverageModel().fit(phase, xi)
    mask = np.asarray(trajectory.actuated_mask, dtype=bool)
    return FittedModels(phaser=phaser, channels=channels, phase=phase, gait=gait, connection=conn, metric=met,
                        velocity_baseline=base, cost_baseline=cost_base, group=group, extra=extra,
                        actuated=None if mask.all() else mask.copy())


def score_models(fitted: FittedModels, trajectory: Trajectory) -> dict:
    """Gamma of the fitted models on a (held-out) trial, per body-velocity component.

    Returns ``{"gamma_abs": (3,), "gamma_rms": (3,), "cost_gamma_abs": float | None,
    "cost_gamma_rms": float | None, "phase": (T,)}``; truth is the trial's own
    measured body velocity and cost rate.
    """
    phase = fitted.phase_of(trajectory)
    xi = fitted.connection.predict(phase, trajectory.r, trajectory.rdot)
    base = fitted.velocity_baseline.predict(phase)
    out = {"gamma_abs": gamma_abs(xi, trajectory.body_velocity, base),
           "gamma_rms": gamma_rms(xi, trajectory.body_velocity, base),
           "cost_gamma_abs": None, "cost_gamma_rms": None, "phase": phase}
    if fitted.metric is not None and trajectory.cost_rate is not None:
        p = fitted.metric.predict(phase, trajectory.r, trajectory.rdot)[:, None]
        b = fitted.cost_baseline.predict(phase)[:, None]
        truth = trajectory.cost_rate[:, None]
        out["cost_gamma_abs"] = float(gamma_abs(p, truth, b)[0])
        out["cost_gamma_rms"] = float(gamma_rms(p, truth, b)[0])
    return out



from .modelfile import load_models, save_models  # noqa: E402  (model files: npz + JSON, no pickle)
