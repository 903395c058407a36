"""The epsilon sweep of thesis §4.2.4 shared by fig4_3, fig4_4 and fig4_5: Stokes against perturbed-Stokes models.

One task is one noisy trial of the inertial paddle boat (:class:`~geogait.systems.InertialPaddleBoat`)
at one epsilon: ``cycles`` training cycles and :data:`HELD_OUT_FRACTION` more held out, driven by
the eq. 2.18 driver along a gait. On the training cycles it fits the phase, the gait and both
models of the body velocity — the Stokes connection model (:class:`~geogait.models.StokesConnectionModel`)
and the perturbed-Stokes model (:class:`~geogait.models.PerturbedStokesModel`), the same Stokes
blocks plus the correction's — and scores them on the held-out cycles with the RMS form of
Gamma (§4.2.4, :func:`~geogait.models.gamma_rms`) against the zeroth-order phase model (a Fourier
series of the body velocity in the estimated phase), per component, and ``Delta = Gamma_p - Gamma_s``.
As in the thesis ("ground truth samples" of the simulation), the models see the simulator's own
channels: the body velocity, the shape velocity and acceleration of the executed (spline) path; the
phase comes from the sampled shapes (Phaser). From twice-differentiated noisy shapes the
acceleration regressor is mostly noise (see the closing note of issue 16).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from scipy.interpolate import CubicSpline

from geogait.models import ModelFitError, PerturbedStokesModel, PhaseAverageModel, StokesConnectionModel, gamma_rms
from geogait.models.fitting import fit_models
from geogait.systems import InertialPaddleBoat, NoisyGaitDriver, PaddleBoat
from geogait.systems.driver import DEFAULT_PERIOD
from geogait.experiments._common import cached_run, parallel_map, task_rng

__all__ = ["sweep", "summarise", "delta_run", "HELD_OUT_FRACTION", "EPSILON_DECADES", "EPSILON_LABEL", "GAIT_PERIOD",
           "COMPONENTS"]

#: Cycles simulated and dropped before each trial: the body's velocity starts on the Stokes connection and
#: relaxes to its stationary motion in ~epsilon / 0.2 time units (the slowest drag rate, the rotation's).
BURN_IN_CYCLES = 5
#: Held-out cycles per trial, as a fraction of the training cycles.
HELD_OUT_FRACTION = 1.0 / 3.0
#: The thesis's span of epsilon: six decades, 1e-3 .. 1e3 (Figs. 4.3-4.5).
EPSILON_DECADES = (-3.0, 3.0)
COMPONENTS = ("x", "y", "theta")
#: The gait's period in the time units of eq. 4.37 (the driver's default). Only epsilon / period matters
#: (eq. 4.37's one time constant; ``tests/test_inertial_paddle.py``), and the thesis does not give its period.
GAIT_PERIOD = DEFAULT_PERIOD
EPSILON_LABEL = "epsilon (inertia / damping, time units; gait period 2 pi)"


def _trial(task) -> dict:
    rng = task_rng(task["seed"], task["stream"])
    plant = InertialPaddleBoat(task["epsilon"], boat=PaddleBoat(task["n_segments"]))
    held = max(3, int(round(task["cycles"] * HELD_OUT_FRACTION)))
    driver = NoisyGaitDriver(task["gait"])
    d = driver.sample(BURN_IN_CYCLES + task["cycles"] + held, rng)
    rec = plant.run(d.t, d.r)
    rddot = CubicSpline(d.t, d.r, axis=0)(d.t, 2)  # the executed path's acceleration (the plant's spline)
    start = int(np.searchsorted(d.t, d.t[0] + BURN_IN_CYCLES * driver.period))
    split = int(np.searchsorted(d.t, d.t[0] + (BURN_IN_CYCLES + task["cycles"]) * driver.period))
    traj = dataclasses.replace(rec.trajectory(), cost_rate=None)
    tr, te = slice(start, split), slice(split, None)
    nan = [float("nan")] * 3
    try:
        fm = fit_models(traj.slice(start, split))  # the phase and the gait, from the shapes alone
        stokes = StokesConnectionModel().fit_arrays(fm.phase, rec.r[tr], rec.rdot[tr], rec.body_velocity[tr],
                                                    fm.gait)
        perturbed = PerturbedStokesModel().fit_arrays(fm.phase, rec.r[tr], rec.rdot[tr], rec.body_velocity[tr],
                                                      fm.gait, rddot=rddot[tr])
    except (ModelFitError, ValueError) as exc:  # a trial the estimator cannot phase or fit is recorded as such
        return {"gamma_s": nan, "gamma_p": nan, "delta": nan, "error": str(exc)[:200]}
    phase = fm.phase_of(traj.slice(split, None))
    truth = rec.body_velocity[te]
    base = PhaseAverageModel().fit(fm.phase, rec.body_velocity[tr]).predict(phase)
    gs = gamma_rms(stokes.predict(phase, rec.r[te], rec.rdot[te]), truth, base)
    gp = gamma_rms(perturbed.predict(phase, rec.r[te], rec.rdot[te], rddot[te]), truth, base)
    return {"gamma_s": gs.tolist(), "gamma_p": gp.tolist(), "delta": (gp - gs).tolist(), "error": None}


def _cell(task) -> dict:
    """All trials of one (gait, epsilon) cell, cached as one file."""
    key = {k: v for k, v in task.items() if k not in ("cache", "gait")}
    return cached_run(task["cache"], key, lambda: {"trials": [_trial(dict(task, stream=task["stream"] * 1000 + i))
                                                              for i in range(task["trials"])]}, "perturbed sweep")


def sweep(gaits: dict, *, n_segments, epsilons, trials: int, cycles: int, seed: int, cache_dir, jobs: int = 1,
          backend=None) -> dict:
    """``{gait name: [cell per epsilon]}``; ``gaits`` maps names to callables of phase (a shape per phase).

    ``n_segments`` is an int or a dict of them per gait name.
    """
    tasks = []
    for gi, (name, gait) in enumerate(gaits.items()):
        segs = n_segments[name] if isinstance(n_segments, dict) else n_segments
        for ei, eps in enumerate(epsilons):
            tasks.append({"gait_name": name, "gait": gait, "n_segments": int(segs), "epsilon": float(eps),
                          "trials": int(trials), "cycles": int(cycles), "seed": int(seed), "stream": 100 * gi + ei,
                          "cache": None if cache_dir is None else str(cache_dir / f"{name}_{ei:02d}.json")})
    cells = parallel_map(_cell, tasks, jobs=jobs, backend=backend)
    out = {name: [] for name in gaits}
    for task, cell in zip(tasks, cells):
        out[task["gait_name"]].append(cell)
    return out


def summarise(cells) -> dict:
    """Mean and standard deviation over trials, per epsilon and component, of Gamma_s, Gamma_p and Delta."""
    out = {}
    for key in ("gamma_s", "gamma_p", "delta"):
        values = np.array([[t[key] for t in cell["trials"]] for cell in cells], dtype=float)  # (E, trials, 3)
        with np.errstate(invalid="ignore"):
            out[key] = {"mean": np.nanmean(values, axis=1).tolist(), "sd": np.nanstd(values, axis=1).tolist()}
    out["failed_trials"] = int(sum(t["error"] is not None for cell in cells for t in cell["trials"]))
    return out


def delta_run(epsilons, delta_mean, threshold: float, *, around: float = 1.0) -> dict:
    """The contiguous run of epsilon values with mean Delta above ``threshold`` nearest ``around``.

    Returns ``{"from": eps, "to": eps, "decades": float, "contains_around": bool}`` (``decades`` 0 and
    the bounds None when no value is above).
    """
    le = np.log10(np.asarray(epsilons, dtype=float))
    above = np.asarray(delta_mean, dtype=float) > threshold
    runs, start = [], None
    for i, a in enumerate(np.append(above, False)):
        if a and start is None:
            start = i
        elif not a and start is not None:
            runs.append((start, i - 1))
            start = None
    if not runs:
        return {"from": None, "to": None, "decades": 0.0, "contains_around": False}
    target = np.log10(around)
    dist = [0.0 if le[a] <= target <= le[b] else min(abs(le[a] - target), abs(le[b] - target)) for a, b in runs]
    a, b = runs[int(np.argmin(dist))]
    return {"from": float(10 ** le[a]), "to": float(10 ** le[b]), "decades": float(le[b] - le[a]),
            "contains_around": bool(le[a] <= target <= le[b])}
