"""Fig. 4.1: predictive quality of data-driven SUDS models (thesis §4.1.5–4.1.6).

The four shape-underactuated dissipative systems of §4.1.5
(:data:`geogait.systems.suds.SUDS_SYSTEMS`: the linear passive swimmer, the
pushmepullyou swimmer, the 3-link and 9-link Purcell swimmers with sprung
passive joints; one row each) are driven on their actuated joints by the
noisy driver of eq. 2.18 (alpha = 0.05, eta = 0.025, 100 samples per cycle)
around the thesis's drives. One trial per system: ``full`` 50 cycles (§4.1.6),
``quick`` 20. The first 70 % of the cycles train, the rest are held out.

Phase and gait come from the observed data (:func:`geogait.models.fitting.fit_models`:
Phaser on the oscillating channels, gait extraction); the held-out cycles are
phased by the training Phaser. The SUDS model of eq. 4.20
(:class:`~geogait.models.SUDSModel`) and the template (the phase average of
each output over the training phase, :class:`~geogait.models.PhaseAverageModel`)
predict the body velocity ``xi`` and the passive shape velocity ``rdot_p`` on
the held-out cycles, scored by Gamma of eq. 4.32 (absolute-error form,
:func:`~geogait.models.gamma_split`; ``pooled`` over an output's components,
and per component).

Decisions (the thesis is silent or inconsistent):

* **Drive frequency.** §4.1.6 and the caption drive every gait "at a half Hz
  frequency", while §4.1.5 writes the drives as functions of time, e.g.
  ``r_u = sin(t)`` (0.16 Hz). We keep the stated 0.5 Hz: the driver's period
  is :data:`PERIOD` = 2 s and the drives are read as functions of phase,
  ``r_u(phi)``, i.e. ``sin(pi t)``. The passive dynamics are not rate
  independent (the springs relax in fixed time), so this is a choice of
  experiment: at 0.5 Hz the passive joints move about three times more than
  at ``period = 2 pi`` (e.g. 3-link passive angle s.d. 2.3e-3 vs 7e-4 rad).
  Time units are seconds.
* **Velocities.** As in §4.1.6 ("ground truth body velocity and shape velocity
  samples") the models are fitted to and scored against the simulator's own
  velocities at the samples (the plant's ``rdot`` and ``A(r) rdot``;
  ``gamma``). The same study with velocities differentiated from the sampled
  shapes and poses, as a robot would measure them, is ``gamma_measured``.
  (The trajectories are exactly what :class:`geogait.sources.runners.SimulatedTrialSource`
  records; :func:`simulate_case` keeps the plant's record beside them.)
* **Model options** (:data:`MODEL_OPTIONS`): 96 phases, coefficients' Fourier
  order 47 (interpolating) and ridge 1e-6 for every model. The 9-link's
  passive tail is nearly quasi-static (spring rate ``k / M_pp`` up to ~8e3 per
  second), so its offsets ``delta_p`` are almost determined by
  ``(delta_u, deltadot_u)``: the local designs are numerically rank-deficient
  without a ridge (rank 21 of 27), and the large, nearly cancelling
  coefficients change quickly with phase, so smoothing them at the library's
  default order (48 phases, order 12) loses much of the passive-velocity
  prediction (9-link held-out Gamma of ``rdot_p`` 0.3-0.8 against 0.87-0.91
  over the trials we ran). ``gamma_library_defaults`` records the SUDS model
  at the library's defaults (with the same ridge); the other three systems
  do not care (Gamma equal to 3 decimals).

The 9-link row also has a model comparison (§4.1.4.1; ``model_comparison``):
unknowns per output, held-out Gamma and fit time of eq. 4.20 against the
linear model in ``(delta, deltadot_u)`` (§4.1.4.1 item 1), the general
first- and second-order models in ``(delta, deltadot)`` of every joint, and
the second-order model in ``(delta, deltadot_u)``. The "every joint" models
take the passive velocities as inputs (their ``rdot_p`` "prediction" contains
the output among the regressors), so they are references, not causal models.

Panels per system: [A] raw shape data (red) and the phase-averaged gait
(black) in the plane of the first actuated and first passive joint; [B] body
velocity residuals on three held-out cycles, template (grey) and SUDS (blue),
for the component with the largest template error; [C] the same for the passive
velocity (SUDS red) of the passive joint with the largest template error;
[D] held-out Gamma of both outputs (solid: simulator velocities; hatched:
differentiated) with the thesis's 0.5 line.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from geogait.models import (PhaseAverageModel, PhaseLocalModel, SUDSModel, gamma_split, general_first_order_blocks,
                      general_second_order_blocks, linear_blocks, n_unknowns, suds_blocks)
from geogait.models.blocks import Constant
from geogait.models.fitting import fit_models
from geogait.systems import NoisyGaitDriver
from geogait.systems.suds import SUDS_SYSTEMS
from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, parallel_map, task_rng, write_outputs

NAME = "fig4_1"
SIZES = {"quick": {"cycles": 20}, "full": {"cycles": 50}}
SYSTEMS = ("linear-passive", "pushmepullyou", "purcell3-passive", "purcell9-passive")
#: Driver: 0.5 Hz (period 2 s), thesis noise, 100 samples per cycle (module docstring).
PERIOD = 2.0
DRIVER = {"alpha": 0.05, "eta": 0.025, "period": PERIOD, "samples_per_cycle": 100}
#: Fraction of the cycles that train; the rest are held out.
TRAIN_FRACTION = 0.7
#: Options of every phase-local model of the study (module docstring).
MODEL_OPTIONS = {"n_phases": 96, "order": 47, "ridge": 1e-6}
#: The library's defaults, with the ridge the 9-link needs.
LIBRARY_OPTIONS = {"ridge": 1e-6}
#: Held-out cycles drawn in panels B and C.
PLOT_CYCLES = 3
#: The thesis's claim (Fig. 4.1, §4.1.6) checked per system: Gamma of both outputs at least this.
THESIS_GAMMA = 0.5


@dataclasses.dataclass(frozen=True)
class CaseTrial:
    """One simulated trial: the plant's record (with its exact velocities) and the sensor's trajectory.

    Attributes
    ----------
    record : PlantRecord
        The plant's record of the trial, with its exact velocities.
    trajectory : Trajectory
        What the sensors saw, exactly :meth:`SimulatedTrialSource.run`'s trajectory.
    n_train : int
        Number of samples of the training part (the first ``TRAIN_FRACTION`` of the cycles).
    """

    record: object  # PlantRecord
    trajectory: object  # Trajectory, exactly SimulatedTrialSource.run's
    n_train: int  # samples of the training part: trajectory[:n_train + 1]


def simulate_case(case, cycles, rng, *, driver=None) -> CaseTrial:
    """Drive ``case`` (a :class:`~geogait.systems.suds.SudsCase`) for ``cycles`` cycles.

    The same draws and steps as ``SimulatedTrialSource(case.plant,
    **driver).run(case.actuated_gait, cycles, rng)`` (so the trajectory is
    identical), keeping the plant's record for its exact velocities.

    Parameters
    ----------
    case : SudsCase
        The system and its actuated gait.
    cycles : int
        Number of gait cycles to run.
    rng : numpy.random.Generator
        Draws the driver's noise.
    driver : dict, optional
        :class:`~geogait.systems.driver.NoisyGaitDriver` options (``alpha``, ``eta``, ``period`` in the
        driver's time units, and ``samples_per_cycle``, which must be given); None is this module's
        ``DRIVER``.

    Returns
    -------
    CaseTrial
        The record, the trajectory and the number of training samples.
    """
    opts = dict(DRIVER if driver is None else driver)
    rec = NoisyGaitDriver(case.actuated_gait, **opts).sample(cycles, rng)
    record = case.plant.run(rec.t, rec.r)
    n_train = int(round(TRAIN_FRACTION * cycles)) * opts["samples_per_cycle"]
    return CaseTrial(record=record, trajectory=record.trajectory(), n_train=n_train)


def _outputs(record, passive):
    """Exact outputs (T, k): body velocity, then the passive joints' velocities."""
    return np.concatenate([record.body_velocity, record.rdot[:, passive]], axis=1)


def _sizes(trajectory):
    idx = np.flatnonzero(trajectory.passive_mask)
    return {"body_velocity": (trajectory.group.dim, list(trajectory.group.velocity_names)),
            "passive_rdot": (idx.size, [f"rdot[r{i}]" for i in idx])}


def _score(model, phase, r, rdot, truth, base, sizes):
    pred = model.predict(phase, r, rdot)
    return pred, gamma_split(pred, truth, base, sizes)


def comparison_designs(n, actuated):
    """The designs of the 9-link comparison: name -> (blocks, takes passive velocities as inputs).

    Parameters
    ----------
    n : int
        Number of joints.
    actuated : array_like of bool, shape (n,)
        Which joints are actuated.

    Returns
    -------
    dict
        Design label -> (the regressor blocks, whether the design takes the passive joints' velocities
        as inputs).
    """
    u = np.flatnonzero(actuated).tolist()
    return {
        "eq. 4.20 (SUDS): delta, deltadot_u, delta x deltadot_u": (suds_blocks(n, u), False),
        "linear in (delta, deltadot_u) (4.1.4.1 item 1)": (linear_blocks(u), False),
        "general first order, every joint: delta, deltadot, delta x deltadot": (general_first_order_blocks(), True),
        "general second order, every joint (+ delta^2, deltadot^2)": (general_second_order_blocks(), True),
        "second order in (delta, deltadot_u)": (general_second_order_blocks(u), False),
    }


def study_case(name, cycles, rng, *, compare=False) -> dict:
    """One system's row: simulate, phase, fit on the training cycles, score on the held-out ones.

    Parameters
    ----------
    name : str
        The system, a key of :data:`geogait.systems.suds.SUDS_SYSTEMS` (one of ``SYSTEMS``).
    cycles : int
        Number of gait cycles of the trial; the first ``TRAIN_FRACTION`` train the models.
    rng : numpy.random.Generator
        Draws the trial's driver noise.
    compare : bool, default False
        Also fit and score the designs of :func:`comparison_designs` (the 9-link comparison table).

    Returns
    -------
    dict
        ``figures`` (the row of the JSON: the held-out Gamma per output, fit times in seconds, the
        errors and the thesis's check) and ``plot`` (what the figure draws).
    """
    case = SUDS_SYSTEMS[name]()
    trial = simulate_case(case, cycles, rng)
    rec, traj, nt = trial.record, dataclasses.replace(trial.trajectory, cost_rate=None), trial.n_train
    tr, te = slice(0, nt + 1), slice(nt, None)
    train, test = traj.slice(0, nt + 1), traj.slice(nt, None)
    passive = traj.passive_mask
    sizes = _sizes(traj)
    names = [nm for _, labels in sizes.values() for nm in labels]
    y = _outputs(rec, passive)
    # phase and gait from the observed shapes (the simulator's velocities for the gait's derivative); the
    # pipeline's connection slot gets the cheapest model (the phase-only constant), the SUDS model is
    # fitted below; models={...} fits the "measured" variant on the trajectory's differentiated channels.
    t0 = time.perf_counter()
    fm = fit_models(train, rdot=rec.rdot[tr], body_velocity=rec.body_velocity[tr],
                    connection=PhaseLocalModel([Constant()], outputs="body_velocity"),
                    models={"measured": SUDSModel(**MODEL_OPTIONS)})
    phase_time = time.perf_counter() - t0
    ph_tr, ph_te = fm.phase, fm.phase_of(test)
    template = PhaseAverageModel().fit(ph_tr, y[tr])
    base_te = template.predict(ph_te)
    t0 = time.perf_counter()
    suds = SUDSModel(**MODEL_OPTIONS).fit_arrays(ph_tr, rec.r[tr], rec.rdot[tr], y[tr], fm.gait,
                                                 actuated=traj.actuated_mask, group=traj.group, output_names=names)
    fit_time = time.perf_counter() - t0
    pred_te, gamma = _score(suds, ph_te, rec.r[te], rec.rdot[te], y[te], base_te, sizes)
    _, gamma_in = _score(suds, ph_tr, rec.r[tr], rec.rdot[tr], y[tr], template.predict(ph_tr), sizes)
    lib = SUDSModel(**LIBRARY_OPTIONS).fit_arrays(ph_tr, rec.r[tr], rec.rdot[tr], y[tr], fm.gait,
                                                   actuated=traj.actuated_mask, group=traj.group, output_names=names)
    _, gamma_lib = _score(lib, ph_te, rec.r[te], rec.rdot[te], y[te], base_te, sizes)
    # the same with differentiated velocities (fitted by fit_models on the training trajectory's channels)
    y_meas_tr = np.concatenate([train.body_velocity, train.rdot[:, passive]], axis=1)
    y_meas_te = np.concatenate([test.body_velocity, test.rdot[:, passive]], axis=1)
    template_meas = PhaseAverageModel().fit(ph_tr, y_meas_tr)
    _, gamma_meas = _score(fm.extra["measured"], ph_te, test.r, test.rdot, y_meas_te,
                           template_meas.predict(ph_te), sizes)
    # how large the differentiation error is against what the template misses (held-out)
    k = traj.group.dim
    rms = lambda e: np.sqrt(np.mean(np.square(e), axis=0))  # noqa: E731
    diag = {"template_error_rms": rms(base_te - y[te]).tolist(),
            "suds_error_rms": rms(pred_te - y[te]).tolist(),
            "differentiation_error_rms": rms(y_meas_te - y[te]).tolist(),
            "passive_angle_sd_rad": np.std(rec.r[:, passive], axis=0).tolist()}
    n, n_u = traj.shape_dim, traj.n_actuated
    out = {
        "description": case.description, "shape_dim": n, "n_actuated": n_u,
        "actuated_joints": np.flatnonzero(traj.actuated_mask).tolist(), "group": traj.group.name,
        "cycles": cycles, "train_cycles": nt // DRIVER["samples_per_cycle"],
        "held_out_cycles": cycles - nt // DRIVER["samples_per_cycle"],
        "unknowns_per_output": suds.info_.n_unknowns, "outputs": suds.output_names_,
        "min_local_rank": int(suds.info_.rank.min()),
        "gamma": gamma, "gamma_in_sample": gamma_in, "gamma_library_defaults": gamma_lib,
        "gamma_measured": gamma_meas, "errors": diag,
        "thesis_claim_gamma_at_least_0_5": bool(min(gamma["body_velocity"]["pooled"],
                                                    gamma["passive_rdot"]["pooled"]) >= THESIS_GAMMA),
        "fit_time_s": fit_time, "phase_and_gait_time_s": phase_time,
    }
    if compare:
        table = []
        for label, (blocks, uses_passive) in comparison_designs(n, traj.actuated_mask).items():
            model = PhaseLocalModel(blocks, outputs=("body_velocity", "passive_rdot"), **MODEL_OPTIONS)
            t0 = time.perf_counter()
            model.fit_arrays(ph_tr, rec.r[tr], rec.rdot[tr], y[tr], fm.gait, group=traj.group)
            dt = time.perf_counter() - t0
            _, g = _score(model, ph_te, rec.r[te], rec.rdot[te], y[te], base_te, sizes)
            table.append({"model": label, "unknowns_per_output": n_unknowns(blocks, n),
                          "unknowns_total": n_unknowns(blocks, n) * y.shape[1] * model.n_phases,
                          "gamma_body_velocity": g["body_velocity"]["pooled"],
                          "gamma_passive_rdot": g["passive_rdot"]["pooled"], "fit_time_s": dt,
                          "min_local_rank": int(model.info_.rank.min()),
                          "passive_velocities_as_inputs": uses_passive})
        out["model_comparison"] = table
    plot = {"r": rec.r, "theta": fm.gait.theta(np.linspace(0, 2 * np.pi, 300)), "t": rec.t[te],
            "truth": y[te], "suds": pred_te, "template": base_te, "k": k,
            "samples_per_cycle": DRIVER["samples_per_cycle"]}
    return {"figures": out, "plot": plot}


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Run the study; write fig4_1.png and fig4_1.json; return the figures.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``fig4_1.png`` and ``fig4_1.json``; created if missing.
    seed : int, default 0
        Seed of the study: each task draws from its own stream, ``task_rng(seed, stream)`` (a child of
        ``numpy.random.SeedSequence(seed)``), so the figures do not depend on ``jobs`` or ``backend``.
    jobs : int, default 1
        Number of workers for the study's independent tasks (joblib's ``n_jobs``; ``-1`` is one
        per core); with 1 and no ``backend`` the tasks run one after another in this process.
    backend : str or None, default None
        How the tasks are run (:func:`geogait.experiments._common.parallel_map`): ``"loky"``,
        ``"multiprocessing"``, ``"threading"``, ``"sequential"``, ``"dask"`` or ``"ray"``; None is
        joblib's default, loky.

    Returns
    -------
    dict
        The figures written to ``fig4_1.json``, with the paths ``png`` and ``json`` and the wall time
        ``wall_time_s`` (seconds) added.

    Raises
    ------
    ValueError
        If ``size`` is not ``"quick"`` or ``"full"``,
        ``jobs`` is not a positive integer or -1, or ``backend`` is not one of the above.
    """
    check_size(size)
    started = time.perf_counter()
    cycles = SIZES[size]["cycles"]
    results = parallel_map(lambda task: study_case(task[1], cycles, task_rng(seed, task[0]),
                                                   compare=task[1] == "purcell9-passive"),
                           list(enumerate(SYSTEMS)), jobs=jobs, backend=backend)
    figures = {
        "seed": seed, "size": size, "cycles": cycles, "train_fraction": TRAIN_FRACTION, "driver": DRIVER,
        "drive_frequency_hz": 1.0 / PERIOD, "model_options": MODEL_OPTIONS,
        "library_options": LIBRARY_OPTIONS, "gamma_form": "eq. 4.32, absolute errors (gamma_abs); pooled over "
        "an output's components and per component; baseline: phase average (template) fitted on the "
        "training cycles; scored on the held-out cycles",
        "units": "time s (period 2 s); body velocity in body lengths/s (R1: x; SE(2): v_x, v_y, omega in rad/s); "
                 "shape velocities rad/s (linear swimmer: lengths/s)",
        "systems": {},
    }
    fig, axes = new_figure(len(SYSTEMS), 4, figsize=(19, 4.1 * len(SYSTEMS)),
                           gridspec_kw={"width_ratios": [1.0, 1.6, 1.6, 0.9]})
    for row, (name, res) in enumerate(zip(SYSTEMS, results)):
        figures["systems"][name] = res["figures"]
        _plot_row(axes[row], name, res["figures"], res["plot"])
    fig.suptitle("Fig. 4.1: SUDS model (eq. 4.20) vs template on held-out cycles, driven at 0.5 Hz "
                 f"({cycles} cycles, {int(100 * TRAIN_FRACTION)} % train)", fontsize=13)
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    return write_outputs(NAME, figures, fig, out_dir, started=started)


def _plot_row(ax, name, res, plot):
    r, theta = plot["r"], plot["theta"]
    u = res["actuated_joints"][0]
    p = [j for j in range(res["shape_dim"]) if j not in res["actuated_joints"]][0]
    ax[0].plot(r[:, u], r[:, p], color="tab:red", lw=0.3, alpha=0.5, label="raw data")
    ax[0].plot(theta[:, u], theta[:, p], color="k", lw=2, label="phase-averaged gait")
    ax[0].set_xlabel(f"r{u} (actuated)")
    ax[0].set_ylabel(f"r{p} (passive)")
    ax[0].set_title(f"[A] {name}: gait", fontsize=10)
    ax[0].legend(fontsize=7, loc="best")
    k = plot["k"]
    t = plot["t"]
    sel = slice(0, min(len(t), PLOT_CYCLES * plot["samples_per_cycle"] + 1))
    truth, suds, tmpl = plot["truth"], plot["suds"], plot["template"]
    names = res["outputs"]
    for a, cols, color, what, key in ((ax[1], range(k), "tab:blue", "body velocity", "body_velocity"),
                                      (ax[2], range(k, truth.shape[1]), "tab:red", "passive velocity",
                                       "passive_rdot")):
        cols = list(cols)
        c = cols[int(np.argmax(np.abs(tmpl[:, cols] - truth[:, cols]).sum(axis=0)))]
        e_t, e_s = (tmpl - truth)[:, c], (suds - truth)[:, c]
        a.plot(t[sel], e_t[sel], color="0.6", lw=1.6,
               label=f"template residual (rms {np.sqrt(np.mean(e_t ** 2)):.2g})")
        a.plot(t[sel], e_s[sel], color=color, lw=1.0, label=f"SUDS residual (rms {np.sqrt(np.mean(e_s ** 2)):.2g})")
        a.axhline(0, color="k", lw=0.4)
        g = res["gamma"][key]["per_component"][cols.index(c)]
        a.set_title(f"[{'B' if key == 'body_velocity' else 'C'}] {name}: {what} {names[c]} residuals, "
                    f"held out (Γ = {g:.2f})", fontsize=10)
        a.set_xlabel("time (s)")
        a.set_ylabel("prediction - truth")
        a.legend(fontsize=7, loc="upper right")
    labels = ["Γ body vel.", "Γ passive vel."]
    vals = [res["gamma"]["body_velocity"]["pooled"], res["gamma"]["passive_rdot"]["pooled"]]
    meas = [res["gamma_measured"]["body_velocity"]["pooled"], res["gamma_measured"]["passive_rdot"]["pooled"]]
    x = np.arange(2)
    ax[3].bar(x - 0.2, vals, 0.38, color=["tab:blue", "tab:red"], label="simulator velocities")
    ax[3].bar(x + 0.2, meas, 0.38, color=["tab:blue", "tab:red"], alpha=0.35, hatch="//",
              label="differentiated")
    for xi, v in zip(np.concatenate([x - 0.2, x + 0.2]), vals + meas):
        if v >= 0:
            ax[3].text(xi, v + 0.02, f"{v:.2f}", ha="center", fontsize=8)
    ax[3].axhline(THESIS_GAMMA, color="k", ls="--", lw=0.8, label="Γ = 0.5")
    ax[3].axhline(0, color="k", lw=0.5)
    ax[3].set_xticks(x, labels, fontsize=8)
    for xi, v in zip(np.concatenate([x - 0.2, x + 0.2]), vals + meas):
        if v < 0:
            ax[3].text(xi, max(v, -1.0) - 0.07, f"{v:.2f}", ha="center", fontsize=8)
    low = min(0.0, min(vals + meas) - 0.15)
    ax[3].set_ylim(max(low, -1.1), 1.45)
    ax[3].set_yticks(np.arange(np.ceil(max(low, -1.1) * 5) / 5, 1.01, 0.2))
    ax[3].set_title(f"[D] {name}: held-out Γ (eq. 4.32)", fontsize=10)
    ax[3].legend(fontsize=7, loc="upper center", ncol=2, columnspacing=0.8, handlelength=1.5)
