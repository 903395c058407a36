"""Fig. 2.5: data-driven and analytic models across noise levels.

The swimmers and gaits of Fig. 2.4 (:mod:`geogait.experiments.fig2_4`)
driven at noise 0.5 eta, eta and 2 eta (eta = 0.025, alpha = 0.05, 30
cycles), ``trials`` trial pairs each (full: 20, as the thesis; quick: 3,
3-link only). For every pair the data-driven model is fitted on the first
trial and both models are scored on the second against the ground truth
``A(r_n) rdot_n``: the RMS error of the x velocity (and of y and theta).
The plot shows, per noise level, the range (min–max bar) and median of the
x-velocity RMS error over the trials for each model.
"""

from __future__ import annotations

import time

import numpy as np

from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, parallel_map, task_rng, write_outputs
from geogait.experiments.fig2_4 import CASES, compare_models

NAME = "fig2_5"
NOISE = (0.5, 1.0, 2.0)
SIZES = {"quick": {"trials": 3, "systems": ("3-link",)}, "full": {"trials": 20, "systems": ("3-link", "9-link")}}


def _one(task):
    name, mult, seed, stream = task
    n_links, make_gait = CASES[name]
    res = compare_models(n_links, make_gait(), task_rng(seed, stream), eta=0.025 * mult)["held_out"]
    rms = lambda key: np.sqrt(np.mean((res[key] - res["truth"]) ** 2, axis=0))
    return {"data_driven": rms("dd"), "analytic": rms("an"), "template": rms("tp")}


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Run the study; write fig2_5.png and fig2_5.json; return the figures.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``fig2_5.png`` and ``fig2_5.json``; created if missing.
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
        The figures written to ``fig2_5.json``, with the paths ``png`` and ``json`` and the wall time
        ``wall_time_s`` (seconds) added.

    Raises
    ------
    ValueError
        If ``size`` is not ``"quick"`` or ``"full"``,
        ``jobs`` is not a positive integer or -1, or ``backend`` is not one of the above.
    """
    check_size(size)
    started = time.perf_counter()
    cfg = SIZES[size]
    cases = [(name, mult) for name in cfg["systems"] for mult in NOISE for _ in range(cfg["trials"])]
    tasks = [(name, mult, seed, stream) for stream, (name, mult) in enumerate(cases)]
    out = parallel_map(_one, tasks, jobs=jobs, backend=backend)
    figures = {"seed": seed, "size": size, "trials_per_level": cfg["trials"], "eta": 0.025, "alpha": 0.05,
               "noise_multipliers": list(NOISE), "cycles": 30,
               "units": "RMS velocity error, body lengths (rad) per unit time", "systems": {}}
    fig, axes = new_figure(1, len(cfg["systems"]), figsize=(6.5 * len(cfg["systems"]), 4.8), squeeze=False)
    for ax, name in zip(axes[0], cfg["systems"]):
        per_level = {}
        for j, mult in enumerate(NOISE):
            rows = [o for (nm, m), o in zip(cases, out) if nm == name and m == mult]
            dd = np.array([o["data_driven"] for o in rows])
            an = np.array([o["analytic"] for o in rows])
            per_level[str(mult)] = {
                "x_rms_data_driven": dd[:, 0], "x_rms_analytic": an[:, 0],
                "median_rms_data_driven": np.median(dd, 0), "median_rms_analytic": np.median(an, 0),
                "fraction_trials_data_driven_better_x": float(np.mean(dd[:, 0] < an[:, 0])),
            }
            for k, (vals, color, dx) in enumerate(((dd[:, 0], "teal", -0.06), (an[:, 0], "tab:red", 0.06))):
                x = j + dx
                ax.plot([x, x], [vals.min(), vals.max()], color=color, lw=6, alpha=0.5, solid_capstyle="butt")
                ax.plot(x, np.median(vals), "o", color=color, label=("data-driven" if k == 0 else "analytic") if j == 0 else None)
        figures["systems"][name] = per_level
        ax.set_xticks(range(len(NOISE)), [f"{m:g} eta" for m in NOISE])
        ax.set_xlabel("system noise (eta = 0.025)")
        ax.set_yscale("log")
        ax.set_ylabel("RMS x-velocity error (body lengths / time)")
        ax.set_title(f"{name}: {cfg['trials']} trials per level (bars min-max, dots median)")
        ax.legend()
    fig.tight_layout()
    return write_outputs(NAME, figures, fig, out_dir, started=started)
