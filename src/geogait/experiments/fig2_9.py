"""Fig. 2.9: the course of optimisation under different noise levels (9-link swimmer).

One initial gait (joints 1 and 6 active, Fig. 2.8), noise eta x 0.5, 1,
1.5, 2 (eta = 0.025, alpha = 0.05); ``full``: 48 runs per level of 60
iterations of 30 cycles (as the thesis — hours on two cores; finished runs
are cached, so it can be run in pieces); ``quick``: 1 run per level of 2
iterations of 10 cycles. Reports per level the final efficiency (mean,
spread) on the true simulator, and plots (cost, displacement) per iteration.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, parallel_map, write_outputs
from geogait.experiments._optim import run_once

NAME = "fig2_9"
NOISE = (0.5, 1.0, 1.5, 2.0)
SIZES = {"quick": {"runs": 1, "iterations": 2, "cycles": 10}, "full": {"runs": 48, "iterations": 60, "cycles": 30}}


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Run the study (resumable: finished runs are cached); write fig2_9.png/json; return the figures.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``fig2_9.png`` and ``fig2_9.json``; created if missing.
        Finished runs are kept as JSON in ``<out_dir>/fig2_9_<size>_runs`` and reused by a later call
        with the same options, so an interrupted study resumes.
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
        The figures written to ``fig2_9.json``, with the paths ``png`` and ``json`` and the wall time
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
    levels = [(m, k) for m in NOISE for k in range(cfg["runs"])]
    tasks = [{"n_links": 9, "joints": [1, 6], "seed": seed, "stream": stream, "eta_mult": m,
              "iterations": cfg["iterations"], "cycles": cfg["cycles"],
              "cache": str(cache_dir / f"eta{m}_r{k}_s{seed}.json")}
             for stream, (m, k) in enumerate(levels)]
    runs = parallel_map(run_once, tasks, jobs=jobs, backend=backend)
    figures = {"seed": seed, "size": size, **cfg, "noise_multipliers": list(NOISE), "eta": 0.025, "levels": {}}
    fig, (ax0, ax1) = new_figure(1, 2, figsize=(13, 5))
    for m, color in zip(NOISE, ("gold", "tab:red", "teal", "tab:green")):
        rs = [r for r, t in zip(runs, tasks) if t["eta_mult"] == m]
        eff = np.array([r["true_efficiency"] for r in rs])
        cost = np.array([r["true_cost"] for r in rs])
        disp = np.array([np.asarray(r["true_net"])[:, 0] for r in rs])
        steps = np.array([r["step_size"] for r in rs])
        figures["levels"][str(m)] = {"final_efficiency_mean": eff[:, -1].mean(), "final_efficiency_std": eff[:, -1].std(),
                                     "final_cost_of_transport_mean": float(np.mean(cost[:, -1] / disp[:, -1])),
                                     "mean_step_size": steps.mean(), "mean_efficiency_per_iteration": eff.mean(0)}
        ax0.plot(cost.mean(0), disp.mean(0), "o-", color=color, ms=3, lw=0.8, label=f"{m:g} eta")
        ax1.plot(eff.mean(0), color=color, label=f"{m:g} eta")
    ax0.set_xlabel("cost s per cycle")
    ax0.set_ylabel("displacement g_x per cycle (body lengths)")
    ax0.set_title(f"{NAME}: mean over runs, per iteration")
    ax0.legend()
    ax1.set_xlabel("iteration")
    ax1.set_ylabel("true efficiency g_x / s (mean over runs)")
    ax1.legend()
    fig.tight_layout()
    return write_outputs(NAME, figures, fig, out_dir, started=started)
