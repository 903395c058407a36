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
import warnings
from dataclasses import dataclass, field

import numpy as np

from geogait.errors import InputError, InputTypeError
from geogait.phase.gait import GAIT_MIN_CYCLES, GaitError, GaitEstimate, extract_gait
from geogait.lie.groups import SE2, LieGroup
from geogait.models import (PhaseAverageModel, PhaseLocalModel, StokesConnectionModel, StokesMetricModel, gamma_abs,
                     gamma_rms)
from geogait.phase.phaser import (PERIOD_TOLERANCE, PhaseHarmonicWarning, PhasePeriodWarning, Phaser, PhaserError,
                    fundamental_check)
from geogait.data.spectra import oscillating_channels, spectral_cycles
from geogait.data.trajectory import Trajectory

__all__ = ["FittedModels", "fit_models", "score_models", "oscillating_channels", "spectral_cycles", "join_phases",
           "save_models", "load_models"]

#: Stricter thresholds tried in turn when Phaser rejects a weak channel (1.0: the largest alone).
OSCILLATING_RETRY = (0.25, 0.5, 0.75, 1.0)
#: Fewest samples a fit needs after gaps and held-out folds are left out (the phase estimator's
#: fewest per trial, geogait.phase.phaser.MIN_SAMPLES).
MIN_FIT_SAMPLES = 16
#: A Phaser whose phase advances fewer than this fraction, or more than its inverse, of the cycles the
#: channels' spectra show is tried last: on figure-eight gaits (a joint at twice the gait's frequency)
#: the largest-swing section gave 6.9, 40.8 and 59.8 cycles over 30-cycle trials.
PHASE_ADVANCE_RATIO = 0.8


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


def join_phases(phases) -> np.ndarray:
    """One increasing phase over several bouts: each bout's phase shifted by whole turns past the last.

    The shift is a multiple of 2 pi, so every sample keeps its phase modulo
    2 pi; consecutive bouts are at least one turn apart, so a bout's cycles
    never merge with the next one's (:func:`geogait.models.validation.cycle_folds`).
    """
    out, end = [], None
    for phase in phases:
        phase = np.asarray(phase, dtype=float)
        if end is not None:
            phase = phase + 2 * np.pi * np.ceil((end - phase[0]) / (2 * np.pi) + 1)
        out.append(phase)
        end = phase[-1]
    return np.concatenate(out)


def _at_fundamental(report) -> bool:
    """Does the phase run once per full cycle (stride), the slowest rate the channels show?

    A joint at twice that rate (a figure-eight gait, a knee) is fine: the
    gait repeats at the slowest rate, and that is the phase's.
    """
    return abs(np.log(report.phase_period / report.suggested_period)) <= np.log(PERIOD_TOLERANCE)


def _fit_stride(data, section, extra):
    """A Phaser on ``data`` (bouts of the phase channels) whose phase runs once per stride, and its report.

    The plain fit first; when its phase runs at a harmonic of slower channels
    (once per step instead of per stride) or the fit fails because some
    channels wind half as often as the others, the refit of
    :meth:`Phaser.fit_fundamental` (``expected_period`` at the stride) if that
    runs per stride. Phaser's own harmonic warnings are silenced: the
    candidates are judged by :func:`_phaser_candidates`.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhasePeriodWarning)
        try:
            fitted = Phaser(section_channel=section, **extra).fit(data)
        except PhaserError:
            fitted = Phaser.fit_fundamental(data, section_channel=section, **extra)  # raises when no fix
        report = fundamental_check(data, fitted)
        if not _at_fundamental(report) and fitted.expected_period is None:
            try:
                refit = Phaser.fit_fundamental(data, section_channel=section, **extra)
                again = fundamental_check(data, refit)
                if _at_fundamental(again):
                    fitted, report = refit, again
            except PhaserError:
                pass
    return fitted, report


def _phaser_candidates(r, phaser, min_cycles=None):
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

    ``r`` is one (T, n) array or a list of them (bouts of one gait, phased
    by one Phaser fitted on all of them); the phase yielded is one array per
    bout. ``min_cycles`` overrides Phaser's minimum number of cycles.
    """
    bouts = [np.asarray(x, dtype=float) for x in (r if isinstance(r, list) else [r])]
    r = np.concatenate(bouts)

    def phases(fitted, channels):
        return [np.asarray(p) for p in fitted.phase([b[:, channels] for b in bouts])]

    if phaser is not None:
        channels = oscillating_channels(r, relative=OSCILLATING_RETRY[0])
        fitted = copy.deepcopy(phaser)  # the caller's object stays unfitted
        if min_cycles is not None:
            fitted.min_cycles = float(min_cycles)
        fitted.fit([b[:, channels] for b in bouts])
        yield fitted, channels, phases(fitted, channels)
        return
    extra = {} if min_cycles is None else {"min_cycles": float(min_cycles)}
    sd = np.std(r, axis=0)
    tries = [(oscillating_channels(r, relative=rel), None) for rel in OSCILLATING_RETRY]
    first = tries[0][0]
    tries += [(first, int(sec)) for sec in np.argsort(-sd[first])[1:]]
    expected = spectral_cycles(bouts, first)
    seen, last_error, fallback, any_ok = set(), None, [], False
    for channels, section in tries:
        if section is None:
            section = int(np.argmax(sd[channels]))
        key = (tuple(channels.tolist()), section)
        if key in seen:
            continue
        seen.add(key)
        data = [b[:, channels] for b in bouts]
        try:
            fitted, report = _fit_stride(data, section, extra)
        except PhaserError as exc:
            last_error = exc
            continue
        phase = phases(fitted, channels)
        cycles = sum(float(np.ptp(p)) for p in phase) / (2 * np.pi)
        if cycles < GAIT_MIN_CYCLES:
            last_error = PhaserError(f"Phaser: the phase advances only {cycles:.3g} cycles over the record "
                                     f"(section on channel {section} of {channels.tolist()})")
            continue
        if not _at_fundamental(report):
            fallback.append((fitted, channels, phase, report.message))  # step against stride: warned if used
            continue
        if expected and not PHASE_ADVANCE_RATIO <= cycles / expected <= 1 / PHASE_ADVANCE_RATIO:
            fallback.append((fitted, channels, phase, None))  # bent or doubled, unless nothing better turns up
            continue
        any_ok = True
        yield fitted, channels, phase
    for fitted, channels, phase, message in fallback:
        if message:
            warnings.warn(f"phase estimate: {message}", PhaseHarmonicWarning, stacklevel=3)
        yield fitted, channels, phase
    if not (any_ok or fallback) and last_error is not None:
        raise last_error


def fit_models(trajectory, *, phaser: Phaser | None = None,
               connection: PhaseLocalModel | None = None,
               metric: PhaseLocalModel | None = None, models: dict | None = None,
               gait_options: dict | None = None, rdot=None, body_velocity=None,
               min_cycles: float | None = None, keep=None, reuse_phase: FittedModels | None = None,
               check: bool = True) -> FittedModels:
    """Phase, gait and phase-local models from one trial of noisy cycles (or several bouts of one gait).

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
    :func:`geogait.phase.gait.extract_gait`. ``rdot`` and ``body_velocity``
    replace the trajectory's numerically differentiated velocities when a
    source knows them exactly (a simulator's own ``A(r) rdot``, as in the
    thesis's model-accuracy study).

    ``trajectory`` may also be a :class:`~geogait.data.recording.Recording` or a
    list of trajectories of one gait (bouts split by gaps, or several
    files): one Phaser is fitted on all of them, their phases are joined
    (:func:`join_phases`; :attr:`FittedModels.phase` covers every sample of
    every bout, in order), and the gait and models are fitted on their
    pooled samples, with no velocity across a join. Samples flagged
    :attr:`~geogait.data.trajectory.Trajectory.interpolated` are left out of the
    gait and model fits, as are those where the (T_total,) bool ``keep`` is
    False (cross-validation folds). ``min_cycles`` overrides Phaser's floor
    (:data:`geogait.phase.phaser.PHASER_MIN_CYCLES`). ``models``, ``rdot`` and
    ``body_velocity`` need a single trajectory. ``reuse_phase``, the fit of
    the same data, lends its Phaser and phases instead of fitting them again
    (the folds of :func:`geogait.models.validation.validate`).

    ``check`` (default True) runs the one recording check of the package,
    :func:`geogait.data.sanity.check_recording` through
    :func:`geogait.data.sanity.ensure_checked`, on every bout it has not passed
    before (the commands ``fit`` and ``propose`` check what they read, so
    their trials are not checked twice): impossible data (a pose or joint
    jump beyond physical limits, a one-sample heading glitch, a commanded
    set-point beyond them, a constant cost) raises
    :class:`~geogait.data.sanity.MeasurementError`; suspicious units or frames
    (time in ms, a mirrored frame, a cost in other units, ...) warn a
    :class:`~geogait.data.sanity.MeasurementWarning`. The direction-of-travel rule
    for a forward-moving body is not applied here (optimisers and gait
    libraries fit gaits that move sideways on purpose); the commands apply it.
    ``check=False`` skips all of it (data the caller has judged).

    Raises
    ------
    MeasurementError
        For impossible data (``check=True``).
    InputError
        For bad arguments, or data too short to fit.
    """
    from geogait.data.recording import Recording, as_bouts

    if not isinstance(trajectory, (Trajectory, Recording, list, tuple)):
        raise InputTypeError(f"fit_models: expected a Trajectory, got {type(trajectory).__name__}")
    bouts = as_bouts(trajectory)
    if check:
        from geogait.data.sanity import ensure_checked

        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # absurd cells are refused by name
            ensure_checked(bouts)
    if len(bouts) > 1 and (models or rdot is not None or body_velocity is not None):
        raise InputError("fit_models: models=, rdot= and body_velocity= need a single trajectory, got "
                         f"{len(bouts)} bouts")
    for name, m in (("connection", connection), ("metric", metric), *(models or {}).items()):
        if m is not None and not isinstance(m, PhaseLocalModel):
            raise InputTypeError(f"fit_models: {name} must be an unfitted PhaseLocalModel, got {type(m).__name__}")
    for name, m, want in (("connection", connection, "body_velocity"), ("metric", metric, "cost_rate")):
        if m is not None and tuple(m.outputs) != (want,):
            raise InputError(f"fit_models: the {name} model must have outputs={want!r}, got {list(m.outputs)}; "
                             "pass models with other outputs in models={...}")
    group, first = bouts[0].group, bouts[0]
    cat = lambda name: np.concatenate([getattr(b, name) for b in bouts])  # noqa: E731
    r = cat("r")
    rdot = cat("rdot") if rdot is None else np.asarray(rdot, dtype=float)
    xi = cat("body_velocity") if body_velocity is None else np.asarray(body_velocity, dtype=float)
    cost = None if first.cost_rate is None else cat("cost_rate")
    use = cat("measured_mask")
    if keep is not None:
        keep = np.asarray(keep, dtype=bool)
        if keep.shape != use.shape:
            raise InputError(f"fit_models: keep must be a (T,) bool mask over all {use.size} samples, got shape "
                             f"{keep.shape}")
        use = use & keep
    if models and not use.all():
        raise InputError("fit_models: models= are fitted on every sample of one trajectory; this one has samples "
                         "filled in across gaps or held out (keep=)")
    if use.sum() < MIN_FIT_SAMPLES:
        raise InputError(f"fit_models: only {int(use.sum())} of {use.size} samples are measured (not filled in or "
                         f"next to a gap{', and not held out' if keep is not None else ''}); at least "
                         f"{MIN_FIT_SAMPLES} are needed: record with fewer gaps")
    first_error = None
    if reuse_phase is not None:
        if reuse_phase.phase.shape != use.shape:
            raise InputError(f"fit_models: reuse_phase holds {reuse_phase.phase.size} phases for {use.size} samples; "
                             "it must be the fit of the same data")
        ends = np.cumsum([b.n_samples for b in bouts])[:-1]
        candidates = [(reuse_phase.phaser, reuse_phase.channels, np.split(reuse_phase.phase, ends))]
    else:
        candidates = _phaser_candidates([b.r for b in bouts], phaser, min_cycles)
    for phaser, channels, phases in candidates:
        phase = join_phases(phases)
        options = dict(gait_options or {})
        if len(bouts) > 1 or not use.all():  # the phase jumps over joins or left-out samples: say what it spans
            steps = [float(p[-1] - p[0]) / max(p.size - 1, 1) for p in phases]  # phase per sample, per bout
            if "period" not in options:
                options["period"] = 2 * np.pi * sum(b.duration for b in bouts) / sum(
                    float(p[-1] - p[0]) for p in phases)
            kept = np.split(use, np.cumsum([b.n_samples for b in bouts])[:-1])
            options.setdefault("cycles", sum(int(k.sum()) * st for k, st in zip(kept, steps)) / (2 * np.pi))
        try:  # a bent phase leaves phase bins empty: try the next candidate section
            t = cat("t") if len(bouts) == 1 else None
            gait = extract_gait(phase[use], r[use], rdot[use], None if t is None else t[use], **options)
            break
        except GaitError as exc:
            first_error = first_error or exc
    else:
        raise first_error
    rddot_all = None

    def fit_copy(model, y, names):
        nonlocal rddot_all
        model = copy.deepcopy(model)
        rddot = None
        if model._needs_acceleration(first.shape_dim):
            rddot_all = cat("rddot") if rddot_all is None else rddot_all
            rddot = rddot_all[use]
        return model.fit_arrays(phase[use], r[use], rdot[use], y[use], gait, rddot=rddot, output_names=names,
                                group=group)

    conn = fit_copy(StokesConnectionModel() if connection is None else connection, xi, list(group.velocity_names))
    met, cost_base = None, None
    if cost is not None:
        met = fit_copy(StokesMetricModel() if metric is None else metric, cost, ["cost_rate"])
        cost_base = PhaseAverageModel().fit(phase[use], cost[use])
    extra = {}
    for name, model in (models or {}).items():
        extra[name] = copy.deepcopy(model).fit(first, phase, gait)
    base = PhaseAverageModel().fit(phase[use], xi[use])
    mask = np.asarray(first.actuated_mask, dtype=bool)
    return FittedModels(phaser=phaser, channels=channels, phase=phase, gait=gait, connection=conn, metric=met,
                        velocity_baseline=base, cost_baseline=cost_base, group=group, extra=extra,
                        actuated=None if mask.all() else mask.copy())


def score_models(fitted: FittedModels, trajectory) -> dict:
    """Gamma of the fitted models on a (held-out) trial, per body-velocity component.

    Returns ``{"gamma_abs": (3,), "gamma_rms": (3,), "cost_gamma_abs": float | None,
    "cost_gamma_rms": float | None, "phase": (T,)}``; truth is the trial's own
    measured body velocity and cost rate, on its measured samples (not those
    filled in across gaps). ``trajectory`` may also be several bouts (a
    :class:`~geogait.data.recording.Recording` or a list): each is phased on its
    own and the scores pool their samples; ``phase`` then lists the bouts'
    phases one after another.
    """
    from geogait.data.recording import as_bouts

    bouts = as_bouts(trajectory, "score_models")
    phase = np.concatenate([fitted.phase_of(b) for b in bouts])
    cat = lambda name: np.concatenate([getattr(b, name) for b in bouts])  # noqa: E731
    r, rdot, truth_xi = cat("r"), cat("rdot"), cat("body_velocity")
    xi = fitted.connection.predict(phase, r, rdot)
    base = fitted.velocity_baseline.predict(phase)
    m = cat("measured_mask")  # samples filled in across gaps are not scored
    out = {"gamma_abs": gamma_abs(xi[m], truth_xi[m], base[m]),
           "gamma_rms": gamma_rms(xi[m], truth_xi[m], base[m]),
           "cost_gamma_abs": None, "cost_gamma_rms": None, "phase": phase}
    if fitted.metric is not None and bouts[0].cost_rate is not None:
        p = fitted.metric.predict(phase, r, rdot)[m, None]
        b = fitted.cost_baseline.predict(phase)[m, None]
        truth = cat("cost_rate")[m, None]
        out["cost_gamma_abs"] = float(gamma_abs(p, truth, b)[0])
        out["cost_gamma_rms"] = float(gamma_rms(p, truth, b)[0])
    return out



from geogait.models.modelfile import load_models, save_models  # noqa: E402  (model files: npz + JSON, no pickle)
