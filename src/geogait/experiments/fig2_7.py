"""Fig. 2.7: optimisation is insensitive to the initial gait (9-link swimmer).

Initial gaits: every pair of the 8 joints driven by the same sine (amplitude
1 rad), the others held at 0 — 28 reciprocal strokes that, by the scallop
theorem, go nowhere. Each is optimised 3 times (84 runs) for 30 iterations
of 30 noisy cycles (eq. 2.18, eta = 0.025, alpha = 0.05) with the
ellipse + 30 bumps parametrization (264 parameters) and the
straight-swimming efficiency objective (:class:`~geogait.optimize.objectives.StraightEfficiency`;
see :mod:`geogait.experiments._optim` for why). Every iterate's commanded gait is scored on the true simulator.

The plot: per iteration, the mean (dots) and 1-sigma covariance ellipse of
the runs' (cost s, displacement g_x) per cycle, with lines of constant cost
of transport s / g_x; the oracle's gait for reference; and the final gaits'
efficiencies per initial gait. Sizes: ``full`` as the thesis; ``quick``
2 initial gaits x 1 run x 3 iterations of 10 cycles, and its "oracle" only
scores its starts (no optimisation), so quick fractions of the oracle mean
nothing.
"""

from __future__ import annotations

import itertools
import time
from pathlib import Path

import numpy as np

from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, parallel_map, write_outputs
from geogait.experiments._optim import oracle, parametrization_for, run_once, serpenoid_start

NAME = "fig2_7"
PAIRS = list(itertools.combinations(range(8), 2))
SIZES = {
    "quick": {"pairs": [(1, 6), (0, 3)], "repeats": 1, "iterations": 3, "cycles": 10, "oracle_iter": 0},
    "full": {"pairs": PAIRS, "repeats": 3, "iterations": 30, "cycles": 30, "oracle_iter": 300},
}


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Run the study (resumable: finished runs are cached); write fig2_7.png/json; return the figures.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``fig2_7.png`` and ``fig2_7.json``; created if missing.
        Finished runs are kept as JSON in ``<out_dir>/fig2_7_<size>_runs`` and reused by a later call
        with the same options, so an interrupted study resumes;
        the oracle's optimum is kept in ``<out_dir>/<size>``.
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
        The figures written to ``fig2_7.json``, with the paths ``png`` and ``json`` and the wall time
        ``wall_time_s`` (seconds) added.

    Raises
    ------
    ValueError
        If ``size`` is not ``"quick"`` or ``"full"``,
        ``jobs`` is not a positive integer or -1, or ``backend`` is not one of the above;
        or a cache file holds a run of other options (delete it or choose another ``out_dir``).
    """
    check_size(size)
    started = time.perf_counter()
    cfg = SIZES[size]
    cache_dir = Path(out_dir) / f"{NAME}_{size}_runs"
    starts = [(pair, rep) for pair in cfg["pairs"] for rep in range(cfg["repeats"])]
    tasks = [{"n_links": 9, "joints": list(pair), "seed": seed, "stream": stream,
              "eta_mult": 1.0, "iterations": cfg["iterations"], "cycles": cfg["cycles"],
              "cache": str(cache_dir / f"j{pair[0]}{pair[1]}_r{rep}_s{seed}.json")}
             for stream, (pair, rep) in enumerate(starts)]
    runs = parallel_map(run_once, tasks, jobs=jobs, backend=backend)
    par = parametrization_for(9)
    finals = np.array([r["params"][-1] for r in runs])
    order = np.argsort([-r["true_efficiency"][-1] for r in runs])
    starts = [finals[i] for i in order[:2]] + [serpenoid_start(par)]
    orc = oracle(9, starts, out_dir=Path(out_dir) / size, maxiter=cfg["oracle_iter"])
    return summarize(NAME, runs, orc, cfg, size, seed, out_dir, started, per_start=True)


def summarize(name, runs, orc, cfg, size, seed, out_dir, started, *, per_start: bool, label_key="joints"):
    """Figures and plot shared by the optimisation studies.

    Parameters
    ----------
    name : str
        The study's name, used in the plot's title and the output files' names.
    runs : list of dict
        The optimisation runs, as :func:`geogait.experiments._optim.run_once` returns them.
    orc : dict
        The oracle's optimum (:func:`geogait.experiments._optim.oracle`): ``efficiency`` and ``net``.
    cfg : dict
        The study's settings at this size; ``iterations`` and ``cycles`` (per trial) are read.
    size : {"quick", "full"}
        The size, recorded in the figures.
    seed : int
        The study's seed, recorded in the figures.
    out_dir : str or os.PathLike
        Folder that receives ``<name>.png`` and ``<name>.json``.
    started : float
        ``time.perf_counter()`` at the start of the study, for ``wall_time_s``.
    per_start : bool
        Also report the final efficiency per initial gait and its spread across them.
    label_key : str, default "joints"
        The task entry that names a run's initial gait, when ``per_start``.

    Returns
    -------
    dict
        The figures written to ``<name>.json`` (with ``png``, ``json`` and ``wall_time_s`` added).
    """
    eff = np.array([r["true_efficiency"] for r in runs])  # (runs, iterations + 1)
    cost = np.array([r["true_cost"] for r in runs])
    disp = np.array([np.asarray(r["true_net"])[:, 0] for r in runs])
    final = eff[:, -1]
    # the gait a user would keep: the trial with the best *measured* objective (params[k] ran at trial k)
    ran = [np.asarray(r.get("true_efficiency_proposed", r["true_efficiency"])) for r in runs]
    kept = np.array([e[int(np.argmax(r["measured_objective"]))] for r, e in zip(runs, ran)])
    turning = np.array([np.asarray(r["true_net"])[-1, 2] for r in runs])
    oracle_eff = orc["efficiency"]
    cycles = np.array([r["cycles_used"][-1] for r in runs])

    def first_reaching(frac):
        hit = eff[:, 1:] >= frac * oracle_eff
        return [float(r["cycles_used"][int(np.argmax(h))]) if h.any() else None for r, h in zip(runs, hit)]

    figures = {
        "seed": seed, "size": size, "runs": len(runs), "iterations": cfg["iterations"],
        "cycles_per_trial": cfg["cycles"], "eta": 0.025, "alpha": 0.05,
        "units": "efficiency in body lengths per unit metric length; cost s per cycle; displacement g_x per cycle",
        "oracle_efficiency": oracle_eff, "oracle_net": orc["net"],
        "final_efficiency": {"mean": final.mean(), "std": final.std(), "min": final.min(), "max": final.max(),
                             "all": final},
        "final_fraction_of_oracle": {"mean": final.mean() / oracle_eff, "min": final.min() / oracle_eff},
        "best_measured_gait_efficiency": {"mean": kept.mean(), "min": kept.min(), "all": kept,
                                          "runs_at_least_90pct": int(np.sum(kept >= 0.9 * oracle_eff))},
        "final_net_rotation_per_cycle_rad": {"mean_abs": np.abs(turning).mean(), "all": turning},
        "runs_at_least_90pct": int(np.sum(final >= 0.9 * oracle_eff)),
        "runs_at_least_95pct": int(np.sum(final >= 0.95 * oracle_eff)),
        "cycles_used_per_run": cycles.mean(),
        "cycles_to_90pct": first_reaching(0.9), "cycles_to_95pct": first_reaching(0.95),
        "mean_efficiency_per_iteration": eff.mean(0), "final_cost_of_transport_mean": float(np.mean(cost[:, -1] / disp[:, -1])),
        "mean_wall_time_per_iteration_s": float(np.mean([np.mean(r["wall_time_s"]) for r in runs])),
    }
    if per_start:
        figures.update(_per_start_figures(runs, final, label_key))
    fig, (ax0, ax1) = new_figure(1, 2, figsize=(13, 5.2))
    _plot_ensemble(ax0, name, cost, disp, eff)
    _plot_efficiency(ax1, eff, oracle_eff, cfg["cycles"])
    fig.tight_layout()
    return write_outputs(name, figures, fig, out_dir, started=started)


def _per_start_figures(runs, final, label_key) -> dict:
    """The final efficiency per initial gait (named by the task entry ``label_key``) and its spread across them."""
    labels = sorted({tuple(r["task"][label_key]) for r in runs})
    per = {str(lbl): float(np.mean([f for r, f in zip(runs, final) if tuple(r["task"][label_key]) == lbl]))
           for lbl in labels}
    vals = np.array(list(per.values()))
    return {"final_efficiency_per_initial_gait": per,
            "spread_across_initial_gaits": {"std": vals.std(), "min": vals.min(), "max": vals.max(),
                                            "relative_std": vals.std() / vals.mean()}}


def _plot_ensemble(ax0, name, cost, disp, eff):
    """Per iteration, the runs' mean (cost, displacement) and 1-sigma covariance ellipse, with lines of constant COT."""
    colors = np.linspace(0.15, 0.95, eff.shape[1])
    for k in range(eff.shape[1]):
        pts = np.stack([cost[:, k], disp[:, k]], -1)
        m = pts.mean(0)
        ax0.plot(*m, "o", color=(1 - colors[k], 0.2, colors[k]), ms=4)
        if len(pts) > 2:
            C = np.cov(pts.T)
            w, V = np.linalg.eigh(C)
            t = np.linspace(0, 2 * np.pi, 60)
            ell = m + (V @ (np.sqrt(np.maximum(w, 0))[:, None] * np.stack([np.cos(t), np.sin(t)]))).T
            ax0.plot(ell[:, 0], ell[:, 1], color=(1 - colors[k], 0.2, colors[k]), lw=0.6, alpha=0.7)
    smax = cost.max() * 1.1
    for cot in (5, 7, 10, 20, 40):
        ax0.plot([0, smax], [0, smax / cot], color="0.8", lw=0.6, zorder=0)
        ax0.text(smax, smax / cot, f"COT {cot}", fontsize=7, color="0.5")
    ax0.plot(cost[:, -1].mean(), disp[:, -1].mean(), "ko", ms=7, label="final mean")
    ax0.set_xlabel("cost s per cycle")
    ax0.set_ylabel("displacement g_x per cycle (body lengths)")
    ax0.set_title(f"{name}: ensemble of {len(cost)} runs per iteration (red -> blue: later)")
    ax0.legend(fontsize=8)


def _plot_efficiency(ax1, eff, oracle_eff, cycles):
    """Each run's true efficiency per iteration, their mean, and the oracle's efficiency and 90 % of it."""
    it = np.arange(eff.shape[1])
    for row in eff:
        ax1.plot(it, row, color="tab:blue", lw=0.5, alpha=0.4)
    ax1.plot(it, eff.mean(0), color="k", lw=2, label="mean over runs")
    ax1.axhline(oracle_eff, color="tab:red", ls="--", label=f"oracle {oracle_eff:.4f}")
    ax1.axhline(0.9 * oracle_eff, color="tab:red", ls=":", lw=0.8, label="90 % of oracle")
    ax1.set_xlabel("iteration (trials of %d cycles)" % cycles)
    ax1.set_ylabel("true efficiency g_x / s")
    ax1.set_title("efficiency of each run's gait (scored on the true simulator)")
    ax1.legend(fontsize=8)
