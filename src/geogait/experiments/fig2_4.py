"""Fig. 2.4: accuracy of the data-driven model against the analytic and template models.

The 3-link swimmer follows its x-extremal gait (``purcell_x_extremal_gait``)
and the 9-link swimmer a serpenoid travelling wave (amplitude 0.6 rad, one
wave along the body, ``serpenoid_gait(8, 0.6, 1.0)``), each for 30 noisy
cycles (eq. 2.18, eta = 0.025, alpha = 0.05, 100 samples per cycle). The
data-driven model is fitted on one trial by the full estimation pipeline
(Phaser phase, gait extraction, eqs. 2.12–2.14). On the training trial (as
in the thesis's figure) and on a second, held-out trial phased by the same
Phaser, we compare with the ground truth ``A(r_n) rdot_n`` (eq. 2.15): the
data-driven model, the analytic Taylor model (eq. 2.16, on the same
estimated gait and phases) and the template (eq. 2.17). As in the thesis,
the models are fitted to the simulator's own velocities (``xi = A(r) rdot``
at the samples); the held-out Gamma scores (``held_out_gamma_*``) instead
come from a fit to velocities differentiated from the sampled poses and
shapes, as a robot's would be. The plots show the
training trial; the JSON has both (``in_sample`` and ``held_out``).

Panels per swimmer: [A] shapes on their first two principal components with
the gait; [B] cycles 13–18 of the x velocity beyond the template, for ground
truth, data-driven and analytic models; [C] the x-velocity errors against
phase, with their phase-binned mean (solid) and standard deviation (dashed).
``full`` repeats each swimmer over 10 trial pairs; ``quick`` uses one.
"""

from __future__ import annotations

import time

import numpy as np

from geogait.models.reference import AnalyticTaylorModel, GroundTruthModel, TemplateModel
from geogait.models.fitting import fit_models, score_models
from geogait.systems import PurcellSwimmer, purcell_x_extremal_gait, serpenoid_gait, simulate_gait
from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, parallel_map, task_rng, write_outputs

NAME = "fig2_4"
SIZES = {"quick": {"pairs": 1}, "full": {"pairs": 10}}
CASES = {
    "3-link": (3, lambda: purcell_x_extremal_gait()),
    "9-link": (9, lambda: serpenoid_gait(8, 0.6, 1.0)),
}
COMPONENTS = ("x", "y", "theta")


def compare_models(n_links, gait, rng, *, eta=0.025, cycles=30):
    """One trial pair: model predictions against ground truth on both trials.

    Returns ``{"in_sample": ..., "held_out": ...}``; each holds the phase,
    time, shapes and the predictions of ground truth, data-driven, analytic
    and template models on that trial, plus the held-out Gamma scores.

    Parameters
    ----------
    n_links : int
        Links of the :class:`~geogait.systems.PurcellSwimmer`.
    gait : callable
        The gait, phase (rad) to joint angles (rad).
    rng : numpy.random.Generator
        Draws both trials' noise.
    eta : float, default 0.025
        Noise magnitude of the driver's eq. 2.18, per square root of the driver's time unit
        (:class:`~geogait.systems.driver.DriverOptions`' ``eta``).
    cycles : int, default 30
        Cycles per trial.
    """
    system = PurcellSwimmer(n_links)
    sims = [simulate_gait(system, gait, cycles, rng, eta=eta) for _ in range(2)]
    train, test = (s.trajectory() for s in sims)
    # as in the thesis, the models learn the simulator's own velocities (xi = A(r) rdot)
    fitted = fit_models(train, rdot=sims[0].rdot, body_velocity=sims[0].body_velocity)

    def evaluate(sim, phase):
        return {"phase": phase, "t": sim.t, "r": sim.r, "gait": fitted.gait,
                "truth": GroundTruthModel(system).predict(phase, sim.r, sim.rdot),
                "dd": fitted.connection.predict(phase, sim.r, sim.rdot),
                "an": AnalyticTaylorModel(system, fitted.gait).predict(phase, sim.r, sim.rdot),
                "tp": TemplateModel(system, fitted.gait).predict(phase)}

    # held-out Gamma as a robot would measure it: velocities differentiated from the records
    held_out = score_models(fit_models(train), test)
    out = {"in_sample": evaluate(sims[0], fitted.phase), "held_out": evaluate(sims[1], held_out["phase"])}
    out["scores"] = {"gamma_abs": held_out["gamma_abs"], "gamma_rms": held_out["gamma_rms"],
                     "cost_gamma_abs": held_out["cost_gamma_abs"]}
    return out


def _errors(res):
    e_dd, e_an, e_tp = res["dd"] - res["truth"], res["an"] - res["truth"], res["tp"] - res["truth"]
    rms = lambda e: np.sqrt(np.mean(e**2, axis=0))
    return {"rms_error_data_driven": rms(e_dd), "rms_error_analytic": rms(e_an), "rms_error_template": rms(e_tp),
            "mean_error_data_driven": e_dd.mean(0), "mean_error_analytic": e_an.mean(0),
            "var_error_data_driven": e_dd.var(0), "var_error_analytic": e_an.var(0)}


def _aggregate(summaries):
    agg = {k: np.mean([s[k] for s in summaries], axis=0) for k in summaries[0]}
    agg["mean_error_ratio_dd_over_analytic"] = (np.abs(agg["mean_error_data_driven"])
                                                / np.abs(agg["mean_error_analytic"]))
    agg["data_driven_more_accurate"] = agg["rms_error_data_driven"] < agg["rms_error_analytic"]
    agg["per_pair_rms_x"] = {"data_driven": [s["rms_error_data_driven"][0] for s in summaries],
                             "analytic": [s["rms_error_analytic"][0] for s in summaries]}
    return agg


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Run the study; write fig2_4.png and fig2_4.json; return the figures.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``fig2_4.png`` and ``fig2_4.json``; created if missing.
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
        The figures written to ``fig2_4.json``, with the paths ``png`` and ``json`` and the wall time
        ``wall_time_s`` (seconds) added.

    Raises
    ------
    ValueError
        If ``size`` is not ``"quick"`` or ``"full"``,
        ``jobs`` is not a positive integer or -1, or ``backend`` is not one of the above.
    """
    check_size(size)
    started = time.perf_counter()
    pairs = SIZES[size]["pairs"]
    tasks = [(name, n, k) for name, (n, _) in CASES.items() for k in range(pairs)]
    results = parallel_map(lambda task: compare_models(task[1], CASES[task[0]][1](), task_rng(seed, task[3])),
                           [task + (i,) for i, task in enumerate(tasks)], jobs=jobs, backend=backend)
    figures = {"seed": seed, "size": size, "trial_pairs": pairs, "eta": 0.025, "alpha": 0.05, "cycles": 30,
               "samples_per_cycle": 100, "units": "velocities in body lengths (rad) per unit time",
               "gaits": {"3-link": "x-extremal (issue 4 Fourier form)", "9-link": "serpenoid, amplitude 0.6 rad, 1 wave"},
               "systems": {}}
    fig, axes = new_figure(2, 3, figsize=(16, 9))
    for row, name in enumerate(CASES):
        runs = [res for (nm, _, _), res in zip(tasks, results) if nm == name]
        figures["systems"][name] = {
            "in_sample": _aggregate([_errors(res["in_sample"]) for res in runs]),
            "held_out": _aggregate([_errors(res["held_out"]) for res in runs]),
            "held_out_gamma_abs": np.mean([res["scores"]["gamma_abs"] for res in runs], axis=0),
            "held_out_gamma_rms": np.mean([res["scores"]["gamma_rms"] for res in runs], axis=0),
            "held_out_cost_gamma_abs": float(np.mean([res["scores"]["cost_gamma_abs"] for res in runs])),
        }
        _plot_row(axes[row], name, runs[0]["in_sample"])
    fig.suptitle("Fig. 2.4: data-driven (teal) vs analytic (red) models against ground truth, training trial")
    fig.tight_layout()
    return write_outputs(NAME, figures, fig, out_dir, started=started)


def _plot_row(ax, name, res):
    r, gait = res["r"], res["gait"]
    phi = np.linspace(0, 2 * np.pi, 400)
    ref = gait(phi)
    mean = r.mean(0)
    _, _, vt = np.linalg.svd(r - mean, full_matrices=False)
    pc = (r - mean) @ vt[:2].T
    cyc = (res["phase"] - res["phase"][0]) / (2 * np.pi)
    sel = (cyc >= 12) & (cyc < 18)
    ax[0].plot(pc[:, 0], pc[:, 1], color="tab:blue", lw=0.4, alpha=0.5, label="30 noisy cycles")
    ax[0].plot(pc[sel, 0], pc[sel, 1], color="tab:red", lw=0.6, label="cycles 13-18")
    g = (ref - mean) @ vt[:2].T
    ax[0].plot(g[:, 0], g[:, 1], color="k", lw=2, label="estimated gait")
    ax[0].set_title(f"[A] {name}: shapes on first two PCs")
    ax[0].set_xlabel("PC 1 (rad)")
    ax[0].set_ylabel("PC 2 (rad)")
    ax[0].set_aspect("equal")
    ax[0].legend(fontsize=7)
    t = res["t"][sel]
    for key, label, color in (("truth", "ground truth", "k"), ("dd", "data-driven", "teal"), ("an", "analytic", "tab:red")):
        ax[1].plot(t, (res[key] - res["tp"])[sel, 0], color=color, lw=1.2 if key == "truth" else 0.9,
                   label=label, alpha=0.9)
    ax[1].set_title(f"[B] {name}: x velocity beyond the template, cycles 13-18")
    ax[1].set_xlabel("time (one cycle = 2 pi time units)")
    ax[1].set_ylabel("v_x - template (body lengths / time)")
    ax[1].legend(fontsize=7)
    wrapped = np.mod(res["phase"], 2 * np.pi)
    bins = np.linspace(0, 2 * np.pi, 25)
    centres = 0.5 * (bins[1:] + bins[:-1])
    which = np.digitize(wrapped, bins) - 1
    for key, label, color in (("dd", "data-driven", "teal"), ("an", "analytic", "tab:red")):
        err = (res[key] - res["truth"])[:, 0]
        ax[2].scatter(wrapped, err, s=1, color=color, alpha=0.25)
        m = np.array([err[which == b].mean() for b in range(len(centres))])
        s = np.array([err[which == b].std() for b in range(len(centres))])
        ax[2].plot(centres, m, color=color, lw=2, label=f"{label} mean")
        ax[2].plot(centres, m + s, color=color, lw=1, ls="--")
        ax[2].plot(centres, m - s, color=color, lw=1, ls="--", label=f"{label} ± std")
    ax[2].axhline(0, color="k", lw=0.5)
    ax[2].set_title(f"[C] {name}: x-velocity error against phase")
    ax[2].set_xlabel("phase (rad)")
    ax[2].set_ylabel("model - ground truth (body lengths / time)")
    ax[2].legend(fontsize=7)
