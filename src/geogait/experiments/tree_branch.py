"""§3.9 in simulation: a robot of three joints carrying random tree branches learns to walk and a library.

Each morphology is a seeded :class:`~geogait.systems.TreeBranchRobot` (the
optimiser is not told its geometry). Two studies per robot, as on the
thesis's hardware:

1. One gait for ``x - y^2 - theta^2`` per cycle (§3.9.1 goal 1): 15
   iterations of 20 noisy cycles from a sine on the middle joint
   (:class:`~geogait.optimize.parametrize.EllipseBumps`, 30 bumps), the default optimizer.
2. Three gaits for coverage of the §3.9.1 grid (theta in ±pi/2): 12
   exploratory gaits of one cycle each (random ellipses through the shared
   base point, :func:`~geogait.coverage.study.library_parametrization`), the
   3 of them with the best h_4 of their measured one-cycle motions as the
   start, then 5 iterations of 20 cycles per gait
   (:func:`~geogait.coverage.study.optimize_library`).

Scores are exact (the simulator's noise-free motions): the forward
objective of the start and of the recommended gait, and h_4 of the
exploratory triple and of the recommended library. The thesis's robot went
from h = 0.97 to 0.76. ``full``: 10 morphologies; ``quick``: 2, with 3 and 2
iterations. Runs are cached in ``<out>/tree_branch_<size>_runs``.
"""

from __future__ import annotations

import itertools
import time
from pathlib import Path

import numpy as np

from geogait.experiments._common import DEFAULT_OUT, cached_run, check_size, new_figure, parallel_map, task_rng, write_outputs

NAME = "tree_branch"
SIZES = {"quick": {"morphologies": 2, "forward_iterations": 3, "coverage_iterations": 2},
         "full": {"morphologies": 10, "forward_iterations": 15, "coverage_iterations": 5}}
#: §3.9.2: 20 cycles per trial, 12 one-cycle exploratory gaits, libraries of 3, words of 4 letters.
CYCLES, EXPLORATORY, N_GAITS, WORDS = 20, 12, 3, 4
#: Spread of the exploratory ellipses r_j = c_j (1 - cos phi) + a_j sin phi (rad): ours, the thesis
#: gives none; a_j ~ N(0, 0.8^2), c_j ~ U(-0.4, 0.4), about the amplitude of the Chapter II starts.
EXPLORE_AMPLITUDE, EXPLORE_OFFSET = 0.8, 0.4
#: Bumps per joint of the forward gait (Chapter II's parametrization).
FORWARD_BUMPS = 30


def _one_cycle_net(source, gait, rng):
    """Net motion of one noisy cycle, from the first and last recorded pose (no phase estimation)."""
    from geogait.lie.groups import SE2

    traj = source.run(gait, 1, rng)
    return SE2.between(traj.g[0], traj.g[-1])


def morphology_run(task: dict) -> dict:
    """Both studies on one robot; cached in ``task['cache']``.

    Parameters
    ----------
    task : dict
        ``morphology`` (the :class:`~geogait.systems.TreeBranchRobot` seed), ``seed`` (the study's;
        the robot's random stream is ``task_rng(seed, morphology)``), ``forward_iterations``,
        ``coverage_iterations`` and ``cache`` (a JSON path, or None for no cache).

    Returns
    -------
    dict
        ``forward`` (the forward objective at the start, the best and per iteration, and the net
        motions) and ``coverage`` (``h_4`` of the start and best libraries and their nets), plus ``task``.

    Raises
    ------
    ValueError
        If ``cache`` holds a run of another task.
    """
    key = {k: v for k, v in task.items() if k != "cache"}
    return cached_run(task["cache"], key, lambda: _morphology_studies(task), "tree_branch")


def _morphology_studies(task: dict) -> dict:
    from geogait.coverage import CoverageObjective, hardware_grid_goals
    from geogait.coverage.study import library_parametrization, optimize_library, true_library_nets
    from geogait.optimize.objectives import forward_objective
    from geogait.optimize.optimizer import GaitOptimizer
    from geogait.optimize.parametrize import EllipseBumps
    from geogait.sources.runners import SimulatedTrialSource
    from geogait.systems import TreeBranchRobot, gait_motion

    robot = TreeBranchRobot(seed=task["morphology"])
    rng = task_rng(task["seed"], task["morphology"])
    # 1. forward
    par = EllipseBumps(robot.shape_dim, FORWARD_BUMPS)
    p0 = par.reciprocal([robot.shape_dim // 2], 1.0)
    objective = forward_objective()
    opt = GaitOptimizer(SimulatedTrialSource(robot), par, objective, iterations=task["forward_iterations"],
                        cycles=CYCLES, progress=False, command_map=False)
    res = opt.run(p0, rng=rng)

    def forward(p):
        m = gait_motion(robot, par.gait(p), 512)
        return float(objective(m.net, m.length)), m.net.tolist()

    f_start, net_start = forward(p0)
    f_best, net_best = forward(res.x)
    f_iter = [forward(p)[0] for p in res.params[:-1]]
    # 2. coverage
    goals = hardware_grid_goals()
    h4 = CoverageObjective(goals.goals, goals.weights, n_gaits=N_GAITS, k=WORDS)
    lib = library_parametrization(robot.shape_dim)
    n = robot.shape_dim
    explore = []
    for _ in range(EXPLORATORY):
        full = lib.base.pack(c=rng.uniform(-EXPLORE_OFFSET, EXPLORE_OFFSET, n),
                             a=rng.normal(scale=EXPLORE_AMPLITUDE, size=n))
        explore.append(lib.restrict(full))
    explore = np.array(explore)
    source = SimulatedTrialSource(robot, record_cost=False)
    measured = np.array([_one_cycle_net(source, lib.gait(q), rng) for q in explore])
    triples = np.array(list(itertools.combinations(range(EXPLORATORY), N_GAITS)))
    scores = h4.cost(measured[triples])
    best_triple = triples[int(np.argmin(scores))]
    start = explore[best_triple]
    nets_start = true_library_nets(robot, lib, start)
    h_start = float(h4.cost(nets_start))
    study = optimize_library(robot, goals, n_gaits=N_GAITS, k=WORDS, iterations=task["coverage_iterations"],
                             cycles=CYCLES, seed=int(rng.integers(2**31)), start=start)
    before = study["before"]
    return {"forward": {"start": f_start, "best": f_best, "per_iteration": f_iter,
                                    "net_start": net_start, "net_best": net_best},
           "coverage": {"h_exploratory_measured": float(scores.min()), "h_start": h_start,
                        "h_best": before.h_best, "h_true": before.h_true.tolist(),
                        "h_measured": before.h_measured.tolist(), "triple": best_triple.tolist(),
                        "nets_start": nets_start.tolist(), "nets_best": before.best_nets.tolist()}}


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Run (resumably) the study; write tree_branch.png/json; return the figures.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``tree_branch.png`` and ``tree_branch.json``; created if missing.
        Finished runs are kept as JSON in ``<out_dir>/tree_branch_<size>_runs`` and reused by a later call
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
        The figures written to ``tree_branch.json``, with the paths ``png`` and ``json`` and the wall time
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
    cache = Path(out_dir) / f"{NAME}_{size}_runs"
    tasks = [{"morphology": m, "seed": seed, "forward_iterations": cfg["forward_iterations"],
              "coverage_iterations": cfg["coverage_iterations"], "cache": str(cache / f"robot{m}_s{seed}.json")}
             for m in range(cfg["morphologies"])]
    runs = parallel_map(morphology_run, tasks, jobs=jobs, backend=backend)
    from geogait.coverage.plots import plot_horizon
    from geogait.systems import TreeBranchRobot

    h0 = np.array([r["coverage"]["h_start"] for r in runs])
    h1 = np.array([r["coverage"]["h_best"] for r in runs])
    f0 = np.array([r["forward"]["start"] for r in runs])
    f1 = np.array([r["forward"]["best"] for r in runs])
    improved = int(np.sum(h1 < h0))
    fig, axes = new_figure(2, 3, figsize=(15, 8.5))
    for m, ax in zip(range(min(3, len(runs))), axes[0]):
        robot = TreeBranchRobot(seed=m)
        ends = robot.link_endpoints(np.zeros(robot.shape_dim))
        for seg, body in zip(ends, robot.segment_body):
            ax.plot(seg[:, 0], seg[:, 1], color=f"C{body}", lw=2)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"robot {m} (r = 0): h_4 {h0[m]:.2f} -> {h1[m]:.2f}, forward {f0[m]:.3f} -> {f1[m]:.3f}",
                     fontsize=8)
    for ax in axes[0][len(runs):]:
        ax.axis("off")
    ax = axes[1][0]
    x = np.arange(len(runs))
    ax.bar(x - 0.2, h0, 0.4, label="exploratory triple (start)")
    ax.bar(x + 0.2, h1, 0.4, label=f"after {cfg['coverage_iterations']} iterations")
    ax.set_xlabel("morphology")
    ax.set_ylabel("h_4, §3.9.1 goals (exact)")
    ax.set_title(f"coverage improved in {improved} of {len(runs)} (thesis robot: 0.97 -> 0.76)", fontsize=9)
    ax.legend(fontsize=8)
    ax = axes[1][1]
    for r in runs:
        ax.plot(np.arange(1, len(r["forward"]["per_iteration"]) + 1), r["forward"]["per_iteration"], lw=1)
    ax.set_xlabel("iteration (20 cycles)")
    ax.set_ylabel("x - y^2 - theta^2 per cycle (exact)")
    ax.set_title("one forward gait per robot", fontsize=9)
    plot_horizon(axes[1][2], None, runs[0]["coverage"]["nets_best"], WORDS, goal_box=(1.0, np.pi / 2),
                 title=f"robot 0: words of 1-{WORDS} letters of its library (h_4 = {h1[0]:.3f})")
    fig.tight_layout()
    figures = {"size": size, "seed": seed, "config": cfg,
               "coverage": {"h_start": h0.tolist(), "h_best": h1.tolist(), "improved": improved,
                            "n": len(runs), "mean_start": float(h0.mean()), "mean_best": float(h1.mean()),
                            "check_improved_9_of_10": bool(improved >= 0.9 * len(runs))},
               "forward": {"start": f0.tolist(), "best": f1.tolist(),
                           "net_best": [r["forward"]["net_best"] for r in runs]}}
    return write_outputs(NAME, figures, fig, out_dir, started=started)
