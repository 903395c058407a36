"""Shared machinery of the optimisation studies (Figs. 2.7–2.9 and the 3-link sanity case).

One *run* optimises a swimmer's gait from a reciprocal start with the
data-driven optimizer against the noisy simulator, then scores on the true
simulator (noiseless cost ``s``, forward displacement ``g_x``, efficiency
``g_x / s``) the gait the optimizer recommends after each trial
(``result.incumbents``: ``true_*``) and the gait each trial ran
(``result.params``: ``true_efficiency_proposed``). The objective of the
optimizer and of the oracle is
:class:`~geogait.optimize.objectives.StraightEfficiency` (weight 10): plain
efficiency rewards gaits that spin in place (see that class), which is not
what these studies are after; the reported figures are the plain
efficiency ``g_x / s`` of the gaits found. Runs are cached one
JSON file each under ``<out_dir>/<study>_runs/`` so an interrupted study
resumes where it stopped. The oracle (best straight efficiency reachable in
the parametrization, :mod:`geogait.optimize.oracle`) is cached the same way.
"""

from __future__ import annotations

import inspect
import shutil
from pathlib import Path

import numpy as np

from geogait.optimize.objectives import StraightEfficiency
from geogait.optimize.optimizer import GaitOptimizer
from geogait.optimize.oracle import optimize_oracle
from geogait.optimize.parametrize import EllipseBumps
from geogait.optimize.predict import model_phases
from geogait.sources.runners import SimulatedTrialSource
from geogait.systems import PurcellSwimmer, cycle_motion
from geogait.data.fileio import read_json, write_json
from geogait.experiments._common import _to_jsonable, task_rng

ETA, ALPHA = 0.025, 0.05


def parametrization_for(n_links: int, n_bumps: int = 30) -> EllipseBumps:
    return EllipseBumps(n_links - 1, n_bumps)


def score_true(system, par, params, n_phases: int = 256) -> dict:
    """Noiseless net motion, cost and efficiency of every parameter vector (k, P)."""
    motion = cycle_motion(system, par.shapes(np.asarray(params), model_phases(n_phases)))
    return {"net": motion.net, "cost": motion.length, "efficiency": motion.efficiency}


def _optimizer_defaults() -> dict:
    """The GaitOptimizer defaults that shape a run (step rule, radius, direction), for the cache key."""
    keep = ("threshold", "rtol", "n_phases", "fd_step", "backtrack", "adaptive", "noise_aware", "min_radius", "momentum",
            "max_radius", "pool", "pool_scale", "reject", "step_rule", "command_map", "model_choice")
    params = inspect.signature(GaitOptimizer.__init__).parameters
    return {k: params[k].default for k in keep if k in params}


def _cache_key(task: dict) -> dict:
    """What a cached run must match: its task and the optimizer defaults it ran with."""
    return {**{k: v for k, v in task.items() if k != "cache"}, "optimizer": _optimizer_defaults()}


def run_once(task: dict) -> dict:
    """One optimisation run; ``task`` has n_links, joints, seed, eta_mult, iterations, cycles, cache, and
    optionally ``stream`` (default 0): the run's random generator is :func:`task_rng(seed, stream) <task_rng>`."""
    cache = Path(task["cache"]) if task.get("cache") else None
    if cache is not None and cache.exists():
        saved = read_json(cache, what="study cache")
        wanted = _to_jsonable(_cache_key(task))
        if saved["task"] != wanted:
            raise ValueError(f"run_once: {cache} holds a run of {saved['task']}, not {wanted} (the task or "
                             "the optimizer's defaults differ); "
                             "delete it or use another out_dir")
        return saved
    n_links = task["n_links"]
    system = PurcellSwimmer(n_links)
    par = parametrization_for(n_links, task.get("n_bumps", 30))
    source = SimulatedTrialSource(system, eta=ETA * task["eta_mult"], alpha=ALPHA)
    opt = GaitOptimizer(source, par, StraightEfficiency(), iterations=task["iterations"], cycles=task["cycles"],
                        progress=False,
                        checkpoint=None if cache is None else cache.with_suffix(".checkpoint.json"))
    res = opt.run(par.reciprocal(task["joints"], 1.0), rng=task_rng(task["seed"], task.get("stream", 0)), resume=True)
    true = score_true(system, par, res.incumbents)  # the gait recommended after each trial
    proposed = score_true(system, par, res.params)  # the gait each trial ran
    out = {"task": _cache_key(task), "params": res.params, "recommended_params": res.incumbents,
           "measured_objective": res.measured_objective, "predicted_objective": res.predicted_objective,
           "step_size": res.step_size, "cycles_used": res.cycles_used,
           "wall_time_s": [r["wall_time_s"] for r in res.records],
           "accepted": [bool(r["accepted"]) for r in res.records],
           "true_efficiency": true["efficiency"], "true_cost": true["cost"], "true_net": true["net"],
           "true_efficiency_proposed": proposed["efficiency"]}
    out = _to_jsonable(out)
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        write_json(cache, out, indent=None, nonfinite="null")
        ck = cache.with_suffix(".checkpoint.json")
        if ck.exists():
            ck.unlink()
        trials = ck.with_name(ck.name + ".trials")  # the optimizer's saved trials (GaitOptimizer.trials_dir)
        if trials.is_dir():
            shutil.rmtree(trials)
    return out


def oracle(n_links: int, starts, *, out_dir, n_bumps: int = 30, maxiter: int = 300) -> dict:
    """Best straight efficiency of the parametrization on the true swimmer (cached in out_dir)."""
    path = Path(out_dir) / f"oracle_straight_{n_links}link_{n_bumps}bumps.json"
    if path.exists():
        return read_json(path, what="oracle cache")
    system = PurcellSwimmer(n_links)
    par = parametrization_for(n_links, n_bumps)
    res = optimize_oracle(system, par, np.asarray(starts), maxiter=maxiter, straight=True)
    out = _to_jsonable({"efficiency": res.objective_value, "net": res.net, "params": res.x,
                        "iterations": res.nit, "message": str(res.message),
                        "starts_efficiency": [float(r.fun) for r in res.all]})
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, out, indent=None, nonfinite="null")
    return out


def serpenoid_start(par: EllipseBumps, amplitude: float = 0.6, waves: float = 1.0) -> np.ndarray:
    """A travelling-wave start for the oracle: r_i = amplitude sin(phi + 2 pi waves i / n)."""
    n = par.shape_dim
    return par.pack(a=np.full(n, amplitude), phase=2 * np.pi * waves * np.arange(n) / n)
