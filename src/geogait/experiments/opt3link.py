"""The 3-link swimmer optimisation: the quick sanity case of §2.7's study.

The 3-link Purcell swimmer (2 joints x (3 + 30 bumps) = 66 parameters)
from the reciprocal stroke r1 = r2 = sin(phi), 30 iterations of 30 noisy
cycles, 10 seeds (``full``; ``quick``: 2 seeds x 6 iterations of 10
cycles). Reports each run's final efficiency on the true simulator against
the oracle (best straight efficiency of the same parametrization), and the
number of seeds reaching 90 % of it.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from geogait.experiments._common import DEFAULT_OUT, check_size, parallel_map
from geogait.experiments._optim import oracle, parametrization_for, run_once
from geogait.experiments.fig2_7 import summarize

NAME = "opt3link"
SIZES = {"quick": {"seeds": 2, "iterations": 6, "cycles": 10, "oracle_iter": 15},
         "full": {"seeds": 10, "iterations": 30, "cycles": 30, "oracle_iter": 400}}


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Run the study (resumable: finished runs are cached); write opt3link.png/json; return the figures.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``opt3link.png`` and ``opt3link.json``; created if missing.
        Finished runs are kept as JSON in ``<out_dir>/opt3link_<size>_runs`` and reused by a later call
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
        The figures written to ``opt3link.json``, with the paths ``png`` and ``json`` and the wall time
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
    tasks = [{"n_links": 3, "joints": [0, 1], "seed": seed, "stream": k, "eta_mult": 1.0,
              "iterations": cfg["iterations"], "cycles": cfg["cycles"], "cache": str(cache_dir / f"run_s{seed}_{k}.json")}
             for k in range(cfg["seeds"])]
    runs = parallel_map(run_once, tasks, jobs=jobs, backend=backend)
    par = parametrization_for(3)
    sym = par.pack(a=[1.0, 1.0], phase=[np.pi / 2 + 0.9, np.pi / 2 - 0.9])  # a symmetric, straight ellipse
    orc = oracle(3, [sym] + [r["params"][-1] for r in runs], out_dir=Path(out_dir) / size, maxiter=cfg["oracle_iter"])
    return summarize(NAME, runs, orc, cfg, size, seed, out_dir, started, per_start=False)
