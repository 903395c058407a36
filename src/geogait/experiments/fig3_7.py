"""Fig. 3.7: the 4-step horizon of a 4-joint and a 5-joint library before locking, just after, and recovered.

One run of each swimmer from :mod:`fig3_6` (the 5- and 6-link Purcell
swimmers, repeat 0; at ``full`` size the runs of ``fig3_6 full`` are read from
its cache, or run if absent). For each: the words of 1–4 letters (black,
green, blue, magenta) of the best library before locking, of the same
library with its largest-amplitude joint locked (the start of recovery), and
of the best library after recovery; on the plane and in SE(2) (x, y, theta),
with the goal volume of §3.6.1 (|x|, |y| <= 1, |theta| <= pi) drawn.
``quick``: the same two swimmers with fig3_6's quick run lengths.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, parallel_map, write_outputs
from geogait.coverage.plots import plot_horizon
from geogait.experiments._coverage import coverage_run
from geogait.experiments.fig3_6 import SIZES as STUDY_SIZES
from geogait.experiments.fig3_6 import run_tasks

NAME = "fig3_7"
#: The two swimmers of the figure (4 and 5 joints) and the repeat shown.
LINKS, REPEAT = (5, 6), 0
STATES = (("nets_before", "before locking"), ("nets_locked", "joint locked"), ("nets_after", "recovered"))


def _tasks(size: str, out_dir, seed: int) -> list[dict]:
    if size == "full":  # the runs of fig3_6 full
        tasks = [t for t in run_tasks("full", out_dir, seed, links=LINKS) if t["cache"].endswith(f"_r{REPEAT}_s{seed}.json")]
        return sorted(tasks, key=lambda t: t["n_links"])
    cfg = STUDY_SIZES["quick"]
    cache = Path(out_dir) / f"{NAME}_quick_runs"
    return [{"n_links": n, "seed": seed, "stream": 1000 * (n - 3) + REPEAT, "iterations": cfg["iterations"],
             "locked_iterations": cfg["locked"], "cycles": cfg["cycles"],
             "cache": str(cache / f"{n}link_r{REPEAT}_s{seed}.json")} for n in LINKS]


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Run (resumably) the study; write fig3_7.png/json; return the figures.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``fig3_7.png`` and ``fig3_7.json``; created if missing.
        Finished runs are kept as JSON and reused by a later call with the same options: in
        ``<out_dir>/fig3_7_quick_runs`` at the quick size, and at the full size the runs of fig3_6
        ``full`` in ``<out_dir>/fig3_6_full_runs``.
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
        The figures written to ``fig3_7.json``, with the paths ``png`` and ``json`` and the wall time
        ``wall_time_s`` (seconds) added.

    Raises
    ------
    ValueError
        If ``size`` is not ``"quick"`` or ``"full"``,
        ``jobs`` is not a positive integer or -1, or ``backend`` is not one of the above;
        or a cache file holds a run of other options (delete it or choose another ``out_dir``).
    RuntimeError
        If one of the two library runs failed.
    """
    check_size(size)
    started = time.perf_counter()
    tasks = _tasks(size, out_dir, seed)
    runs = parallel_map(coverage_run, tasks, jobs=jobs, backend=backend)
    from geogait.coverage import CoverageObjective, grid_goals

    goals = grid_goals()
    h4 = CoverageObjective(goals.goals, n_gaits=3, k=4)
    fig, placeholder = new_figure(figsize=(18, 6.5))
    placeholder.remove()
    figures = {"size": size, "seed": seed, "runs": []}
    for row, (task, res) in enumerate(zip(tasks, runs)):
        if "failed" in res:
            raise RuntimeError(f"fig3_7: the run {task['cache']} failed: {res['failed']}")
        entry = {"joints": task["n_links"] - 1, "locked_joint": res["locked_joint"], "h": {}}
        for col, (key, label) in enumerate(STATES):
            nets = np.asarray(res[key])
            h = float(h4.cost(nets))
            entry["h"][label] = h
            entry[key] = nets.tolist()
            ax = fig.add_subplot(2, 6, 6 * row + 2 * col + 1)
            ax3 = fig.add_subplot(2, 6, 6 * row + 2 * col + 2, projection="3d")
            plot_horizon(ax, ax3, nets, 4, title=f"{task['n_links'] - 1} joints, {label}: h_4 = {h:.3f}")
        figures["runs"].append(entry)
    fig.suptitle("Fig. 3.7: words of 1-4 letters (black, green, blue, magenta) of the library before locking, "
                 "with the joint locked, and recovered; grey: the goal volume", fontsize=10)
    fig.tight_layout()
    return write_outputs(NAME, figures, fig, out_dir, started=started)
