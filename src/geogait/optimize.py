"""Data-driven geometric gait optimisation (thesis §2.6): trial -> phase -> model -> gradient -> step.

Each iteration runs the current gait for a trial of noisy cycles on a trial
source (anything with ``run(gait, cycles, rng) -> Trajectory``), fits the
phase-local connection and metric models to it (:func:`geogait.pipeline.fit_models`),
finds the constant offset between the commanded and the estimated phase
(:meth:`geogait.gait.GaitEstimate.aligned_to`), predicts the objective of the current
gait and of a batch of perturbed gaits through the model
(:mod:`geogait.predict`), takes the gradient by central finite differences
over that batch (all ``2 P`` candidates in one vectorised prediction; see
``benchmarks/optimizer_speed.py``), and steps along it by the step size of
§2.6.2: the ``alpha`` at which the Mahalanobis distance (eq. 2.22)

    Z(alpha) = 1/(2 pi) int (theta_alpha - theta_0)^T C^-1 (theta_alpha - theta_0) dphi

between the stepped and the current gait reaches ``threshold`` (9.5),
located by bisection to a relative tolerance of 5 %. ``C(phi)`` is the
offset covariance of the trial (:class:`geogait.gait.GaitEstimate`), so the
step reaches as far as the trial's own noise explored, and no further.

The thesis takes that full step every time. With a fixed radius, gradient
ascent cannot settle: near the optimum it steps across it and back (on the
3-link swimmer, with the straight-swimming objective, runs wander between
true efficiencies 0.045 and 0.095 after 30 iterations). By default
(``adaptive=True``) the radius is adapted by the classic trust-region rule,
judging each step by the trial that followed it (:meth:`GaitOptimizer._radius`):
it shrinks when the measured gain falls short of the predicted one by more
than the trials' noise, and grows back (to the thesis's threshold at most)
when it is realised or too small to measure; the same runs then end at
0.099–0.102. ``adaptive=False`` is the thesis's rule.
The thesis steps along the model's gradient. By default (``momentum=0.5``)
the direction is the unit gradient plus half the unit vector of the previous
step, a heavy-ball direction that damps the zig-zag of steepest ascent in a
264-dimensional, ill-conditioned parametrization; its length is still set by
the Mahalanobis search. On four 9-link starts (30 x 30 cycles) it raised the
final true efficiency from 0.31-0.68 to 0.50-0.74 of the oracle, and in the
full Fig. 2.7 study (84 runs) the mean from 0.646 to 0.701 of it; on the
3-link it costs a little (10 seeds: 0.881 against 0.897 of the oracle). A
weight of 1 was worse on the 3-link, and dropping the momentum after a
failed step (a restart) was worse on both. ``momentum=0`` is the thesis's
direction.
Optionally (``backtrack=True``) the step is also halved, at most 6 times,
until the model predicts an improvement over the current gait.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import OptimizeResult

from .measure import measure_cycles
from .models import ModelFitError, StokesConnectionModel, StokesMetricModel
from .objectives import Efficiency, Objective
from .parametrize import GaitParametrization
from .pipeline import fit_models
from .predict import model_phases, predict_cycle

RIDGE_FALLBACK = 1e-6  # relative ridge of the refit when a trial leaves a phase's design rank-deficient

__all__ = ["ModelObjective", "finite_difference_gradient", "mahalanobis_step", "GaitOptimizer"]


def _to_jsonable(obj):
    if isinstance(obj, dict):
        return {k: _to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def _restore_state(saved, template):
    """A bit generator's saved state with arrays restored to the template's dtypes."""
    if isinstance(template, dict):
        if not isinstance(saved, dict) or saved.get("bit_generator", template.get("bit_generator")) != template.get(
                "bit_generator", saved.get("bit_generator")):
            raise ValueError(f"GaitOptimizer: the checkpoint's random generator {saved.get('bit_generator')!r} "
                             f"is not the one given ({template.get('bit_generator')!r})")
        return {k: _restore_state(v, template[k]) if k in template else v for k, v in saved.items()}
    if isinstance(template, np.ndarray):
        return np.asarray(saved, dtype=template.dtype)
    return saved


class ModelObjective:
    """The objective of parametrised gaits as the fitted models predict it.

    ``offset`` is the commanded-minus-estimated phase offset: a gait with
    parameters ``p`` is sampled at commanded phases ``psi_j = 2 pi j / N``,
    which are model phases ``psi_j - offset``, so every cycle starts at the
    commanded gait's phase 0 as it does on the robot and in the oracle.
    """

    def __init__(self, fitted, parametrization: GaitParametrization, objective: Objective, *,
                 offset: float = 0.0, n_phases: int = 128):
        self.fitted, self.parametrization, self.objective = fitted, parametrization, objective
        self.offset, self.phases = float(offset), model_phases(n_phases)

    def predict(self, p):
        psi = self.phases
        return predict_cycle(self.fitted.connection, self.fitted.metric,
                             self.parametrization.shapes(p, psi), self.parametrization.phase_derivative(p, psi),
                             period=self.fitted.gait.period, phases=psi - self.offset)

    def __call__(self, p) -> np.ndarray:
        pred = self.predict(p)
        return self.objective(pred.net, pred.cost)


def finite_difference_gradient(f, p, step: float = 1e-4) -> np.ndarray:
    """Central-difference gradient of a batched scalar function ``f`` (..., P) -> (...) at ``p`` (P,)."""
    p = np.asarray(p, dtype=float)
    E = step * np.eye(p.size)
    values = f(np.concatenate([p + E, p - E]))
    return (values[: p.size] - values[p.size:]) / (2 * step)


def mahalanobis_step(parametrization, p0, direction, gait_estimate, *, offset: float = 0.0,
                     threshold: float = 9.5, rtol: float = 0.05, n_phases: int = 128,
                     max_halvings: int = 60):
    """The step ``alpha`` along ``direction`` with Z(alpha) = threshold (eq. 2.22), by bisection.

    Returns ``(alpha, Z(alpha))``. Z is evaluated at ``n_phases`` model
    phases with ``C(phi)`` from ``gait_estimate.covariance_at``. A zero
    direction gives ``(0.0, 0.0)``.
    """
    direction = np.asarray(direction, dtype=float)
    if not np.any(direction):
        return 0.0, 0.0
    phi = model_phases(n_phases)
    Cinv = np.linalg.inv(gait_estimate.covariance_at(phi))  # (N, n, n)
    base = parametrization.shapes(p0, phi + offset)

    def Z(alpha):
        d = parametrization.shapes(p0 + alpha * direction, phi + offset) - base
        return float(np.mean(np.einsum("ni,nij,nj->n", d, Cinv, d)))

    # first guess from the quadratic growth of Z for a parametrization linear in p
    z1 = Z(1.0)
    hi = np.sqrt(threshold / z1) if z1 > 0 else 1.0
    lo = 0.0
    while Z(hi) < threshold:
        lo, hi = hi, 2 * hi
        if hi > 1e12:
            raise RuntimeError("mahalanobis_step: Z(alpha) does not reach the threshold along this direction")
    for _ in range(max_halvings):
        z = Z(hi)
        if abs(z / threshold - 1) <= rtol:
            return hi, z
        mid = 0.5 * (lo + hi)
        if Z(mid) < threshold:
            lo = mid
        else:
            hi = mid
    return hi, Z(hi)


def _batch_standard_error(objective, net, length, batches: int = 6) -> float:
    """Standard error of a trial's measured objective, from ``batches`` contiguous batches of cycles.

    Driver noise is correlated over many cycles, so the scatter of single
    cycles understates the error of their mean; batch means allow for it.
    Returns 0 when there are fewer than 4 cycles.
    """
    k = len(length)
    b = min(batches, k // 2)
    if b < 2:
        return 0.0
    groups = np.array_split(np.arange(k), b)
    values = np.array([objective(net[g].mean(0), length[g].mean()) for g in groups], dtype=float)
    return float(np.std(values, ddof=1) / np.sqrt(b))


class GaitOptimizer:
    """Iterate trial -> phase -> model -> gradient -> step (thesis §2.6); see the module docstring.

    Parameters
    ----------
    source : object with ``run(gait, cycles, rng) -> Trajectory``
        The robot, simulator or recorded-data adapter; ``gait`` is a callable of phase.
    parametrization : GaitParametrization
    objective : Objective
        What to maximise (default :class:`~geogait.objectives.Efficiency`).

    Keyword-only: ``iterations`` (30), ``cycles`` per trial (30), ``threshold``
    (9.5) and ``rtol`` (0.05) of the step search, ``n_phases`` at which
    candidates are sampled (128), ``fd_step`` of the gradient (1e-4),
    ``backtrack`` when the model predicts the full step to be worse (False),
    ``adaptive`` trust-region radius (True; False is the thesis's fixed threshold),
    ``noise_aware`` judging of steps by the trials' standard errors (True) and
    the radius floor ``min_radius`` (1e-3) (see :meth:`_radius`), ``momentum``
    (0.5; 0 is the thesis's plain gradient direction, see the module docstring),
    ``fit_options`` for :func:`~geogait.pipeline.fit_models`, ``checkpoint``
    (a path or None), ``progress`` (print one line per iteration to stderr),
    ``callback(iteration, record)``.
    """

    def __init__(self, source, parametrization: GaitParametrization, objective: Objective | None = None, *,
                 iterations: int = 30, cycles: float = 30, threshold: float = 9.5, rtol: float = 0.05,
                 n_phases: int = 128, fd_step: float = 1e-4, backtrack: bool = False,
                 adaptive: bool = True, noise_aware: bool = True, min_radius: float = 1e-3, momentum: float = 0.5,
                 fit_options: dict | None = None, checkpoint=None, progress: bool = True, callback=None):
        if not hasattr(source, "run"):
            raise TypeError("GaitOptimizer: source must have a run(gait, cycles, rng) -> Trajectory method")
        if not isinstance(parametrization, GaitParametrization):
            raise TypeError(f"GaitOptimizer: parametrization must be a GaitParametrization, "
                            f"got {type(parametrization).__name__}")
        if int(iterations) != iterations or iterations < 1:
            raise ValueError(f"GaitOptimizer: iterations must be a positive integer, got {iterations!r}")
        for nm, v in (("cycles", cycles), ("threshold", threshold), ("rtol", rtol), ("fd_step", fd_step)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"GaitOptimizer: {nm} must be positive, got {v!r}")
        if cycles < 7 and "phaser" not in (fit_options or {}):
            raise ValueError(f"GaitOptimizer: cycles={cycles!r} per trial is too few to estimate phase "
                             "(Phaser needs at least 7 cycles; the thesis uses 30)")
        if callback is not None and not callable(callback):
            raise TypeError("GaitOptimizer: callback must be callable(iteration, record)")
        self.source, self.parametrization = source, parametrization
        self.objective = Efficiency() if objective is None else objective
        self.iterations, self.cycles = int(iterations), float(cycles)
        self.threshold, self.rtol, self.n_phases, self.fd_step = float(threshold), float(rtol), int(n_phases), float(fd_step)
        self.backtrack, self.adaptive = bool(backtrack), bool(adaptive)
        if not (0 < min_radius <= 1):
            raise ValueError(f"GaitOptimizer: min_radius must be in (0, 1], got {min_radius!r}")
        self.min_radius = float(min_radius)
        if not (np.isfinite(momentum) and momentum >= 0):
            raise ValueError(f"GaitOptimizer: momentum must be >= 0, got {momentum!r}")
        self.momentum = float(momentum)
        self.noise_aware = bool(noise_aware)
        self.fit_options = dict(fit_options or {})
        self.checkpoint = None if checkpoint is None else Path(checkpoint)
        self.progress, self.callback = bool(progress), callback

    # -- one iteration ------------------------------------------------------
    def step(self, p, rng, previous: dict | None = None, previous_step=None):
        """Run one trial at parameters ``p`` and return ``(p_next, record)``.

        ``previous`` is the record of the trial before (None for the first):
        with ``adaptive=True`` the step it proposed, which led to ``p``, is
        judged by this trial's measurement, and the radius set accordingly.
        ``previous_step`` (P,) is the step that led to ``p``, for the momentum
        direction (None for the first).
        """
        gait = self.parametrization.gait(p)
        trajectory = self.source.run(gait, self.cycles, rng)
        fitted, regularised = self._fit(trajectory)
        _, offset = fitted.gait.aligned_to(gait)  # commanded phase = estimated phase + offset
        cycles = measure_cycles(trajectory, fitted.phase + offset)  # cycles start at commanded phase 0
        measured = float(self.objective(cycles.mean_net, cycles.mean_length))
        measured_se = _batch_standard_error(self.objective, cycles.net, cycles.length)
        radius = self._radius(previous, measured, measured_se)
        model = ModelObjective(fitted, self.parametrization, self.objective, offset=offset, n_phases=self.n_phases)
        predicted = float(model(p[None])[0])
        grad = finite_difference_gradient(model, p, self.fd_step)
        direction = grad
        if self.momentum and previous_step is not None and np.any(previous_step) and np.any(grad):
            direction = grad / np.linalg.norm(grad) + self.momentum * previous_step / np.linalg.norm(previous_step)
        alpha, z = mahalanobis_step(self.parametrization, p, direction, fitted.gait, offset=offset,
                                    threshold=self.threshold * radius, rtol=self.rtol, n_phases=self.n_phases)
        if self.backtrack and alpha > 0:
            fractions = 0.5 ** np.arange(7)  # 1, 1/2, ..., 1/64
            values = model(p[None] + (alpha * fractions)[:, None] * direction)
            better = np.flatnonzero(values > predicted)
            alpha = float(alpha * fractions[better[0] if better.size else -1])
        p_next = p + alpha * direction
        bad = [name for name, v in (("predicted objective", predicted), ("gradient", grad),
                                    ("direction", direction), ("step size", alpha), ("next parameters", p_next)) if not np.all(np.isfinite(v))]
        if bad:
            raise FloatingPointError(
                f"GaitOptimizer.step: the model gave a non-finite {', '.join(bad)} for this trial; "
                "nothing was saved for it. Check the trial (enough cycles? a power channel?) "
                "or the objective")
        record = {"measured_objective": measured, "measured_se": measured_se, "predicted_objective": predicted,
                  "predicted_next": float(model(p_next[None])[0]), "step_size": float(alpha),
                  "mahalanobis_limit": float(z), "gradient_norm": float(np.linalg.norm(grad)),
                  "phase_offset": float(offset), "regularised": regularised, "radius": float(radius), "cycles": float(trajectory.duration / fitted.gait.period),
                  "measured_net": cycles.mean_net.tolist(), "measured_cost": cycles.mean_length}
        return p_next, record

    def _fit(self, trajectory):
        """``fit_models`` on the trial; on a rank-deficient phase, refit with a small ridge.

        A trial that explores too little around some phase (low noise, a fast
        stretch of the gait) leaves the local design rank-deficient there; a
        long run should not die of it. Models the user configured in
        ``fit_options`` are left as given (the error is raised).
        Returns ``(fitted, regularised)``.
        """
        try:
            return fit_models(trajectory, **self.fit_options), False
        except ModelFitError:
            if "connection" in self.fit_options or "metric" in self.fit_options:
                raise
            opts = dict(self.fit_options, connection=StokesConnectionModel(ridge=RIDGE_FALLBACK),
                        metric=StokesMetricModel(ridge=RIDGE_FALLBACK))
            return fit_models(trajectory, **opts), True

    # -- the loop -----------------------------------------------------------
    def run(self, p0, *, rng: np.random.Generator | None = None, seed: int | None = None,
            resume: bool = False) -> OptimizeResult:
        """Optimise from parameters ``p0``; returns an ``OptimizeResult`` with the history.

        Give ``rng`` or ``seed``. With ``resume=True`` and an existing checkpoint
        the run continues from it (``p0`` and the random state come from the file).
        """
        if rng is not None and seed is not None:
            raise ValueError("GaitOptimizer.run: give rng or seed, not both")
        if rng is None:
            rng = np.random.default_rng(seed)
        state = self._load() if (resume and self.checkpoint is not None and self.checkpoint.exists()) else None
        if state is None:
            p = self.parametrization.check(p0).copy()
            history = {"params": [p.tolist()], "records": []}
        else:
            history = state["history"]
            p = np.asarray(history["params"][-1], dtype=float)
            rng.bit_generator.state = _restore_state(state["rng_state"], rng.bit_generator.state)
        start = len(history["records"])
        cycles_used = sum(r["cycles"] for r in history["records"])
        for k in range(start, self.iterations):
            t0 = time.perf_counter()
            prev_step = (p - np.asarray(history["params"][-2])) if len(history["params"]) > 1 else None
            p, record = self.step(p, rng, history["records"][-1] if history["records"] else None, prev_step)
            cycles_used += record["cycles"]
            record["cycles_used"] = cycles_used
            record["wall_time_s"] = time.perf_counter() - t0
            history["records"].append(record)
            history["params"].append(p.tolist())
            if self.checkpoint is not None:
                self._save(history, rng)
            if self.progress:
                print(f"iteration {k + 1}/{self.iterations}: {cycles_used:.0f} cycles, "
                      f"{self.objective.name} measured {record['measured_objective']:.4g}, "
                      f"predicted {record['predicted_objective']:.4g} -> next {record['predicted_next']:.4g}, "
                      f"step {record['step_size']:.3g}", file=sys.stderr, flush=True)
            if self.callback is not None:
                self.callback(k, record)
        return self._result(history)

    def _radius(self, previous, measured: float, measured_se: float = 0.0) -> float:
        """Trust-region factor on the threshold, judged by the trial just measured.

        With ``adaptive=True`` the step that led here is judged by its
        realised gain ``d_meas = measured - previous measured`` against its
        predicted gain ``d_pred = previous predicted_next - previous
        predicted``, allowing for the measurements' noise ``sigma`` (standard
        errors of the two trials' objectives, by batch means). The radius
        shrinks 4x when the model predicted no gain, or when the step fell
        short (``d_meas < d_pred / 4``) by more than ``2 sigma``; it grows 2x
        when the gain was realised (``d_meas > 3 d_pred / 4``) or when
        ``d_pred < sigma``, a step too small for the trial to judge. It stays
        between ``min_radius`` and 1 (the thesis's threshold): letting it grow
        to 4 or 8 did not help on the 9-link swimmer, since the full step
        already leaves the region where the model holds about as often as it
        succeeds. Without the noise allowance (``noise_aware=False``, the
        classic rule) noisy measurements of small steps shrink the radius far
        more often than they grow it, and it collapses to the floor (on the
        9-link swimmer to 0.001-0.004 within 15 iterations), freezing the run.
        """
        if not self.adaptive or previous is None:
            return 1.0
        gain_pred = previous["predicted_next"] - previous["predicted_objective"]
        gain_meas = measured - previous["measured_objective"]
        sigma = float(np.hypot(previous.get("measured_se", 0.0), measured_se)) if self.noise_aware else 0.0
        r = previous["radius"]
        if gain_pred <= 0 or (gain_meas < 0.25 * gain_pred and gain_meas < gain_pred - 2 * sigma):
            r = r / 4
        elif gain_meas > 0.75 * gain_pred or gain_pred < sigma:
            r = min(1.0, 2 * r)
        return float(max(r, self.min_radius))

    def _result(self, history) -> OptimizeResult:
        recs = history["records"]
        params = np.asarray(history["params"])
        arr = lambda key: np.array([r[key] for r in recs])
        return OptimizeResult(
            x=params[-1], params=params, nit=len(recs), success=True,
            message=f"completed {len(recs)} iterations",
            fun=recs[-1]["predicted_next"] if recs else np.nan,
            measured_objective=arr("measured_objective"), predicted_objective=arr("predicted_objective"),
            predicted_next=arr("predicted_next"), step_size=arr("step_size"), mahalanobis_limit=arr("mahalanobis_limit"),
            gradient_norm=arr("gradient_norm"), cycles_used=arr("cycles_used"), records=recs)

    def _save(self, history, rng):
        payload = {"version": 1, "parametrization": repr(self.parametrization), "objective": repr(self.objective),
                   "history": history, "rng_state": _to_jsonable(rng.bit_generator.state)}
        tmp = self.checkpoint.with_suffix(self.checkpoint.suffix + ".tmp")
        self.checkpoint.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps(payload))
        os.replace(tmp, self.checkpoint)

    def _load(self):
        payload = json.loads(self.checkpoint.read_text())
        for key, mine in (("parametrization", repr(self.parametrization)), ("objective", repr(self.objective))):
            if payload.get(key) != mine:
                raise ValueError(f"GaitOptimizer: checkpoint {self.checkpoint} was written for {key} "
                                 f"{payload.get(key)}, not {mine}; use another checkpoint path")
        return payload
