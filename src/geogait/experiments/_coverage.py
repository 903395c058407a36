"""Shared plumbing of the Chapter III library studies (fig3_6, fig3_7): one cached library run.

A run is one :func:`geogait.coverage.study.optimize_library` of a Purcell
swimmer on the §3.6.1 goals, cached as JSON (the figures of the run and the
exact net motions of its libraries before locking, just after and after
recovery), so that an interrupted study resumes with the runs it finished.
Runs are not checkpointed mid-way: their trials would fill gigabytes.
"""

from __future__ import annotations

import numpy as np

from geogait.coverage import grid_goals
from geogait.coverage.study import (COVERAGE_RULE, LIBRARY_BUMPS, LIBRARY_OVERLAP, SINE_AMPLITUDE, optimize_library,
                              true_library_nets)
from geogait.errors import GeogaitError
from geogait.systems import PurcellSwimmer
from geogait.experiments._common import cached_run, task_rng

def _key(task: dict) -> dict:
    return {**{k: v for k, v in task.items() if k != "cache"}, "rule": COVERAGE_RULE,
            "bumps": [LIBRARY_BUMPS, LIBRARY_OVERLAP], "amplitude": SINE_AMPLITUDE}


def coverage_run(task: dict) -> dict:
    """One library run; ``task``: n_links, seed, stream, iterations, locked_iterations, cycles, cache."""
    return cached_run(task.get("cache") or None, _key(task), lambda: _library_run(task), "coverage_run")


def _library_run(task: dict) -> dict:
    seed = int(task_rng(task["seed"], task["stream"]).integers(2**31))
    try:
        res = optimize_library(PurcellSwimmer(task["n_links"]), grid_goals(), iterations=task["iterations"],
                               locked_iterations=task["locked_iterations"], cycles=task["cycles"], seed=seed,
                               keep_first_stage=True)
    except GeogaitError as exc:  # a trial that cannot be phased or fitted ends this run, not the study
        return {"failed": f"{type(exc).__name__}: {exc}"}
    before, after = res["before"], res["after"]
    objective = res["objective"]
    out = {"start_joints": res["start_joints"], "locked_joint": res["locked_joint"],
           "h_true": before.h_true.tolist(), "h_measured": before.h_measured.tolist(),
           "nets_before": before.best_nets.tolist(), "h_before_best": before.h_best,
           "params_before": before.to_dict()["best_full"],
           "h_none": float(objective.cost(np.zeros((objective.n_gaits, 3))))}
    if "after_error" in res:
        out["after_failed"] = res["after_error"]
    if after is not None:
        locked_start = true_library_nets(after.system, after.parametrization, after.params[0])
        out.update(h_true=out["h_true"] + after.h_true.tolist(),
                   h_measured=out["h_measured"] + after.h_measured.tolist(),
                   nets_locked=locked_start.tolist(), nets_after=after.best_nets.tolist(),
                   h_after_best=after.h_best, params_after=after.to_dict()["best_full"])
    return out
