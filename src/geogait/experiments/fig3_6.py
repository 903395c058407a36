"""Fig. 3.6: Purcell swimmers with 2 to 8 joints optimise three gaits for coverage, then lose a joint.

§3.7–3.8: for each swimmer, runs of 30 iterations of library optimisation
(:func:`geogait.coverage.study.optimize_library`: 3 gaits, each run for 30
noisy cycles per iteration, h_4 over the 125 goals of §3.6.1) from the §3.7
sines; then the largest-amplitude joint of the best library is locked at its
base-point value and the library is optimised 30 iterations more on the
remaining joints. h per iteration is the exact h_4 of the gaits run (the
simulator's noise-free net motions). The plot: mean and standard deviation
of h per iteration per swimmer, and box plots of h at the last iteration
before and after locking. The JSON holds the whole table and the checks of
the issue: mean h <= 0.4 by iteration 10 (3+ joints), the 2-joint swimmer
back at its no-motion h after locking (scallop theorem), 5+ joints within
one standard deviation of their pre-locking h by iteration 60; and the
planner (:func:`geogait.coverage.plan_word`) on a library of the study.

Sizes: ``full`` as the thesis (7 swimmers x 30 runs x (30 + 30)
iterations); ``quick`` 2 swimmers (2 and 3 joints) x 2 runs x (3 + 2)
iterations of 20 cycles. Runs are cached in ``<out>/fig3_6_<size>_runs``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, parallel_map, task_rng, write_outputs
from geogait.experiments._coverage import coverage_run

NAME = "fig3_6"
SIZES = {
    "quick": {"links": (3, 4), "runs": 2, "iterations": 3, "locked": 2, "cycles": 20, "planner_goals": 5},
    "full": {"links": (3, 4, 5, 6, 7, 8, 9), "runs": 30, "iterations": 30, "locked": 30, "cycles": 30,
             "planner_goals": 20},
}
#: The thesis's figure for 3+ joints by iteration 10 (§3.7: "reached h = 0.4 by the tenth trial").
THESIS_H_BY_10 = 0.4
#: Iteration (1-based) at which the thesis's convergence figure is read.
CHECK_ITERATION = 10
#: Distances (body lengths) of the planner's random goals (issue 14).
PLANNER_DISTANCES = (2.0, 5.0)
#: Tolerance of "h back at its no-motion value": the exact nets are integrated over 512 phase steps,
#: and a one-joint loop's round-trip residue there moved h by up to 7e-4 in the full run (bumpy
#: large-amplitude gaits), against the ~0.7 the library had gained before locking.
SCALLOP_ATOL = 1e-3
#: The same check with the final libraries' nets integrated over SCALLOP_FINE_STEPS phase steps: the
#: residue of a one-joint loop falls at second order in the step, so 8x finer is 64x smaller.
SCALLOP_FINE_STEPS, SCALLOP_FINE_ATOL = 4096, 1e-4
COLOURS = ("tab:blue", "tab:green", "tab:red", "tab:cyan", "tab:purple", "gold", "black")


def run_tasks(size: str, out_dir, seed: int, links=None) -> list[dict]:
    """The study's run tasks (one per swimmer and repeat), optionally for some swimmers only.

    Parameters
    ----------
    size : {"quick", "full"}
        The study's size (a key of ``SIZES``).
    out_dir : str or os.PathLike
        The study's output folder; each task's cache file is in ``<out_dir>/fig3_6_<size>_runs``.
    seed : int
        The study's seed; each task gets it with its own ``stream``.
    links : collection of int, optional
        Keep only the swimmers with these numbers of links; None keeps all of ``SIZES[size]["links"]``.

    Returns
    -------
    list of dict
        One task per repeat and swimmer, repeat-major, as
        :func:`geogait.experiments._coverage.coverage_run` takes them.
    """
    cfg = SIZES[size]
    cache_dir = Path(out_dir) / f"{NAME}_{size}_runs"
    tasks = []
    for rep in range(cfg["runs"]):  # repeat-major: an interrupted study has runs of every swimmer
        for i, n_links in enumerate(cfg["links"]):
            if links is not None and n_links not in links:
                continue
            tasks.append({"n_links": n_links, "seed": seed, "stream": 1000 * i + rep,
                          "iterations": cfg["iterations"], "locked_iterations": cfg["locked"],
                          "cycles": cfg["cycles"], "cache": str(cache_dir / f"{n_links}link_r{rep}_s{seed}.json")})
    return tasks


def _scallop_residue(runs) -> float:
    """Largest |h - h_none| of the 3-link runs' final (locked, one-joint) libraries, nets integrated finely."""
    from geogait.coverage import CoverageObjective, grid_goals
    from geogait.coverage.study import library_parametrization, true_library_nets
    from geogait.systems import LockedJointSystem, PurcellSwimmer

    goals = grid_goals()
    h4 = CoverageObjective(goals.goals, goals.weights, n_gaits=3, k=4)
    par = library_parametrization(1)
    worst = 0.0
    for r in runs:
        system = LockedJointSystem(PurcellSwimmer(3), r["locked_joint"], 0.0)
        q = par.restrict(np.asarray(r["params_after"], dtype=float))
        nets = true_library_nets(system, par, q, n_steps=SCALLOP_FINE_STEPS)
        worst = max(worst, abs(float(h4.cost(nets)) - float(r["h_none"])))
    return worst


def _planner_check(nets, h4, n_goals, seed) -> dict:
    """The planner on one library: random goals 2–5 body lengths away, error below the library's h_4?"""
    from geogait.coverage import plan_word

    rng = task_rng(seed, 999)
    dist = rng.uniform(*PLANNER_DISTANCES, n_goals)
    ang = rng.uniform(-np.pi, np.pi, n_goals)
    goals = np.column_stack([dist * np.cos(ang), dist * np.sin(ang), rng.uniform(-np.pi, np.pi, n_goals)])
    plans = [plan_word(np.asarray(nets), g) for g in goals]
    errors = np.array([p.error for p in plans])
    return {"goals": goals.tolist(), "errors": errors.tolist(), "letters": [len(p.letters) for p in plans],
            "library_h4": float(h4), "reached_below_h4": int(np.sum(errors < h4)), "n_goals": int(n_goals)}


def _swimmer_row(n_links, tasks, runs, cfg):
    """One swimmer's row of the table, and its (h before locking, h of the runs with both stages, runs)."""
    n_before = cfg["iterations"]
    everyone = [r for t, r in zip(tasks, runs) if t["n_links"] == n_links]
    mine = [r for r in everyone if "failed" not in r]
    failed = [r["failed"] for r in everyone if "failed" in r]
    if not mine:
        raise RuntimeError(f"fig3_6: every run of the {n_links}-link swimmer failed: {failed[:3]}")
    n_total = n_before + cfg["locked"]
    complete = [r for r in mine if len(r["h_true"]) == n_total]
    hb = np.array([r["h_true"][:n_before] for r in mine])  # (runs, iterations before locking)
    ha = np.array([r["h_true"] for r in complete]).reshape(len(complete), n_total)  # runs with both stages
    at = min(CHECK_ITERATION, n_before) - 1
    mean_h = np.concatenate([hb.mean(axis=0), ha[:, n_before:].mean(axis=0) if len(ha) else
                             np.full(cfg["locked"], np.nan)])
    std_h = np.concatenate([hb.std(axis=0), ha[:, n_before:].std(axis=0) if len(ha) else
                            np.full(cfg["locked"], np.nan)])
    row = {"joints": n_links - 1, "links": n_links, "runs": len(mine), "failed_runs": failed,
           "locked_stage_failed": [r["after_failed"] for r in mine if "after_failed" in r],
           "runs_with_locked_stage": len(complete),
           "mean_h": mean_h.tolist(), "std_h": std_h.tolist(),
           "h_start": float(hb[:, 0].mean()), "h_none": float(mine[0]["h_none"]),
           f"mean_h_at_{at + 1}": float(hb[:, at].mean()),
           "mean_best_by_check": float(hb[:, :at + 1].min(axis=1).mean()),
           "mean_h_before_lock": float(hb[:, -1].mean()), "std_h_before_lock": float(hb[:, -1].std()),
           "mean_h_end": float(ha[:, -1].mean()) if len(ha) else None,
           "std_h_end": float(ha[:, -1].std()) if len(ha) else None,
           "h_before_lock": hb[:, -1].tolist(), "h_end": ha[:, -1].tolist() if len(ha) else [],
           "locked_joints": [r["locked_joint"] for r in mine]}
    row["check_by_10"] = bool(row[f"mean_h_at_{at + 1}"] <= THESIS_H_BY_10) if n_links >= 4 else None
    if n_links == 3 and len(ha):  # the scallop theorem after locking: one joint left, no motion
        row["check_scallop"] = bool(np.allclose(ha[:, n_before:], row["h_none"], atol=SCALLOP_ATOL))
        row["scallop_residue_fine"] = _scallop_residue(complete)
        row["check_scallop_fine"] = bool(row["scallop_residue_fine"] < SCALLOP_FINE_ATOL)
    if n_links >= 6 and len(ha):
        row["check_recovery"] = bool(row["mean_h_end"] <= row["mean_h_before_lock"] + row["std_h_before_lock"])
    return row, (hb, ha, mine)


def _checks(table, planner) -> dict:
    """The issue's checks, read off the table and the planner's result."""
    return {"mean_h_le_0.4_by_iteration_10": {r["joints"]: r["check_by_10"] for r in table
                                              if r["check_by_10"] is not None},
            "two_joint_scallop_after_locking": next((r.get("check_scallop") for r in table
                                                     if r["links"] == 3), None),
            "two_joint_scallop_after_locking_fine": next((r.get("check_scallop_fine") for r in table
                                                          if r["links"] == 3), None),
            "recovery_within_1sd_5plus_joints": {r["joints"]: r["check_recovery"] for r in table
                                                 if "check_recovery" in r},
            "planner_reached_below_h4": f"{planner['reached_below_h4']} of {planner['n_goals']}"}


def _figure(cfg, table, per_swimmer, lib, big):
    """The plot: h per iteration per swimmer, box plots before locking and at the end, the planner's library."""
    n_before = cfg["iterations"]
    fig, placeholder = new_figure(figsize=(12, 8))
    placeholder.remove()
    ax = fig.add_subplot(2, 1, 1)
    for n_links, colour in zip(cfg["links"], COLOURS):
        row = next(r for r in table if r["links"] == n_links)
        m, s = np.asarray(row["mean_h"], dtype=float), np.asarray(row["std_h"], dtype=float)
        it = np.arange(1, m.size + 1)
        ax.plot(it, m, color=colour, lw=1.5, label=f"{n_links - 1} joints")
        ax.fill_between(it, m - s, m + s, color=colour, alpha=0.15, lw=0)
    ax.axvline(n_before + 0.5, color="0.6", lw=1)
    ax.axhline(THESIS_H_BY_10, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("iteration (3 trials of %g cycles each)" % cfg["cycles"])
    ax.set_ylabel("h_4 (exact, 125 goals of §3.6.1)")
    ax.set_title(f"Fig. 3.6: coverage optimisation, joint locked after iteration {n_before} "
                 f"({cfg['runs']} runs per swimmer; bands: 1 s.d.)", fontsize=10)
    ax.legend(fontsize=8, ncol=4)
    ax2 = fig.add_subplot(2, 2, 4)
    pos = np.arange(len(cfg["links"]))
    b1 = ax2.boxplot([per_swimmer[n][0][:, -1] for n in cfg["links"]], positions=pos - 0.18,
                     widths=0.3, patch_artist=True)
    b2 = ax2.boxplot([per_swimmer[n][1][:, -1] if len(per_swimmer[n][1]) else [np.nan] for n in cfg["links"]],
                     positions=pos + 0.18, widths=0.3, patch_artist=True)
    for b, c in ((b1, "tab:blue"), (b2, "tab:green")):
        for patch in b["boxes"]:
            patch.set_facecolor(c)
            patch.set_alpha(0.5)
    ax2.set_xticks(pos, [str(n - 1) for n in cfg["links"]])
    ax2.set_xlabel("joints")
    ax2.set_ylabel("h_4")
    ax2.set_title("before locking (blue) and at the end (green)", fontsize=9)
    ax3 = fig.add_subplot(2, 2, 3)
    from geogait.coverage.plots import plot_horizon

    plot_horizon(ax3, None, lib["nets_before"], 4, title=f"{big - 1} joints, run 0: the 4-step horizon of its "
                 f"best library (h_4 = {lib['h_before_best']:.3f})")
    fig.tight_layout()
    return fig


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Run (resumably) the study; write fig3_6.png/json; return the figures.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``fig3_6.png`` and ``fig3_6.json``; created if missing.
        Finished runs are kept as JSON in ``<out_dir>/fig3_6_<size>_runs`` and reused by a later call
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
        The figures written to ``fig3_6.json``, with the paths ``png`` and ``json`` and the wall time
        ``wall_time_s`` (seconds) added.

    Raises
    ------
    ValueError
        If ``size`` is not ``"quick"`` or ``"full"``,
        ``jobs`` is not a positive integer or -1, or ``backend`` is not one of the above;
        or a cache file holds a run of other options (delete it or choose another ``out_dir``).
    RuntimeError
        If every run of one of the swimmers failed.
    """
    check_size(size)
    started = time.perf_counter()
    cfg = SIZES[size]
    tasks = run_tasks(size, out_dir, seed)
    runs = parallel_map(coverage_run, tasks, jobs=jobs, backend=backend)
    table, per_swimmer = [], {}
    for n_links in cfg["links"]:
        row, per_swimmer[n_links] = _swimmer_row(n_links, tasks, runs, cfg)
        table.append(row)
    # the planner, on the best pre-locking library of the largest swimmer's first run
    big = max(cfg["links"])
    lib = per_swimmer[big][2][0]
    planner = _planner_check(lib["nets_before"], lib["h_before_best"], cfg["planner_goals"], seed)
    planner["library"] = f"{big}-link run 0, best library before locking"

    fig = _figure(cfg, table, per_swimmer, lib, big)
    figures = {"size": size, "seed": seed, "config": cfg, "table": table, "planner": planner,
               "checks": _checks(table, planner)}
    return write_outputs(NAME, figures, fig, out_dir, started=started)
