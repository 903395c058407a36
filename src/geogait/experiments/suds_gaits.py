"""Gaits for a SUDS from data (issue 15, item 4; beyond thesis §4.1): efficiency of swimmers with passive joints.

The optimiser (:class:`~geogait.optimize.optimizer.GaitOptimizer`, the project's
defaults) steps only the actuated joints' gait. Each trial's
:class:`~geogait.models.SUDSModel` (eq. 4.20) predicts the passive joints'
periodic response to a candidate (:func:`~geogait.optimize.predict.predict_suds_cycle`),
the body motion, and, through the metric model on the predicted whole shape,
the cost. The yardstick is the oracle on the true passive plant
(:func:`~geogait.optimize.oracle.optimize_passive_oracle`): the best efficiency the
same parametrization reaches on the noise-free periodic response.

Cases (:data:`CASES`), at the driver's 0.5 Hz (period 2 s, 100 samples per cycle):

* ``purcell3``: the 3-link Purcell swimmer of §4.1.5.3 with its *rear* joint
  driven and the front joint passive (driving the front joint makes it swim
  backwards, and then no gait has positive efficiency); ``r_u`` a first-order
  Fourier stroke, started at ``0.5 sin(phi)``;
* ``purcell9``: the 9-link swimmer with joints 0 and 1 driven
  (``[0.5 sin, 0.5 cos]`` to start) and a passive tail of six joints.

Both use torsional springs of :data:`STIFFNESS` = 0.1, not the thesis's 5 (see
its comment). The gaits run are measured on the plant, and every
recommended gait (the optimiser's best so far) is scored by the oracle's
true objective. Full size: 10 seeds of the 3-link swimmer and
:data:`FULL_NINE_LINK_SEEDS` of the 9-link, 30 iterations of 30 cycles each.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from geogait.optimize.objectives import Efficiency
from geogait.optimize.optimizer import GaitOptimizer
from geogait.optimize.oracle import optimize_passive_oracle, passive_true_objective
from geogait.optimize.parametrize import FourierStroke
from geogait.sources.runners import SimulatedTrialSource
from geogait.systems.suds import purcell3_passive_case, purcell9_passive_case
from geogait.experiments._common import DEFAULT_OUT, cached_run, check_size, new_figure, parallel_map, task_rng, write_outputs

NAME = "suds_gaits"
#: The drive's period (s): 0.5 Hz, as fig4_1.
PERIOD = 2.0
#: Spring constant of the passive joints. At the thesis's k = 5 a passive joint of the 3-link swimmer relaxes
#: at k / M_pp ~ 7e2 per second, 14 times faster than the 20 ms between samples: the central-difference
#: velocities of a trial cannot resolve it, and the fitted stiffness term of eq. 4.20 (d rdot_p / d r_p)
#: comes out at about half its true value already at k = 0.5 (-35 against -70, the plant's exact
#: velocities give -70), which turns the predicted gradient's sign. At k = 0.1 the relaxation takes
#: 0.07 s, 3.6 samples, and the passive joint swings 0.07 rad under the start gait.
STIFFNESS = 0.1
#: A second yardstick: the oracle with the actuated joints kept within +-2 rad (the Purcell model lets links
#: pass through each other; the 9-link's unconstrained optimum bends joint 1 to -4.2 rad).
MAX_ANGLE = 2.0
#: The issue's target: the best gait reaches this fraction of the oracle's efficiency.
TARGET_FRACTION = 0.85
#: Start amplitude of the actuated strokes (rad): 44 % of the oracle's efficiency on the 3-link swimmer.
START_AMPLITUDE = 0.5
FULL_NINE_LINK_SEEDS = 3

CASES = {
    "purcell3": {"factory": purcell3_passive_case, "links": 3, "actuated": (False, True), "harmonics": 1},
    "purcell9": {"factory": purcell9_passive_case, "links": 9, "actuated": (0, 1), "harmonics": 1},
}
SIZE = {
    "quick": {"purcell3": {"seeds": 1, "iterations": 3, "cycles": 10, "oracle_iterations": 40}},
    "full": {"purcell3": {"seeds": 10, "iterations": 30, "cycles": 30, "oracle_iterations": 300},
             "purcell9": {"seeds": FULL_NINE_LINK_SEEDS, "iterations": 30, "cycles": 30, "oracle_iterations": 200}},
}


def case_setup(name: str):
    """``(plant, parametrization, start)`` of a case of :data:`CASES`.

    Parameters
    ----------
    name : str
        A key of :data:`CASES` (``"purcell3"`` or ``"purcell9"``).

    Returns
    -------
    plant : object
        The case's plant, its passive joints' stiffness ``STIFFNESS``.
    parametrization : FourierStroke
        Fourier series of the actuated joints with the case's number of harmonics.
    start : numpy.ndarray
        Start parameters: ``START_AMPLITUDE`` (rad) times ``sin(phi)`` on the first actuated joint and
        ``cos(phi)`` on the second, if any.
    """
    spec = CASES[name]
    case = spec["factory"](stiffness=STIFFNESS, actuated=spec["actuated"])
    plant = case.plant
    par = FourierStroke(plant.n_actuated, spec["harmonics"])
    coef = np.zeros((1 + 2 * spec["harmonics"], plant.n_actuated))
    coef[1 + spec["harmonics"], 0] = START_AMPLITUDE  # sin(phi) on the first actuated joint
    if plant.n_actuated > 1:
        coef[1, 1] = START_AMPLITUDE  # cos(phi) on the second
    return plant, par, coef.reshape(-1)


def _oracle(task):
    plant, par, p0 = case_setup(task["case"])

    def compute():
        res = optimize_passive_oracle(plant, par, [p0], period=PERIOD, maxiter=task["oracle_iterations"],
                                      max_angle=task.get("max_angle"))
        f = passive_true_objective(plant, par, period=PERIOD)
        return {"efficiency": float(res.fun), "x": res.x, "net": res.net, "start_efficiency": float(f(p0[None])[0])}

    return cached_run(task["cache"], task, compute, NAME)


def _max_abs_angle(name, x):
    _, par, _ = case_setup(name)
    return float(np.abs(par.shapes(np.asarray(x, dtype=float), np.linspace(0, 2 * np.pi, 256, endpoint=False))).max())


def _seed_run(task):
    def compute():
        plant, par, p0 = case_setup(task["case"])
        source = SimulatedTrialSource(plant, period=PERIOD)
        opt = GaitOptimizer(source, par, Efficiency(), iterations=task["iterations"], cycles=task["cycles"],
                            progress=False)
        started = time.perf_counter()
        res = opt.run(p0, rng=task_rng(task["seed"], task["stream"]))
        wall = time.perf_counter() - started
        f = passive_true_objective(plant, par, period=PERIOD)
        recommended = np.stack([res.params[int(r["best"])] for r in res.records])
        return {"measured": res.measured_objective, "predicted": res.predicted_objective,
                "true_recommended": f(recommended), "true_run": f(res.params[:-1]), "x": res.x,
                "true_best": float(f(np.asarray(res.x)[None])[0]), "wall_time_s": wall,
                "unsettled_iterations": int(np.sum(~np.isfinite(res.predicted_objective)))}

    return cached_run(task["cache"], {k: v for k, v in task.items() if k != "cache"}, compute, NAME)


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Optimise the efficiency of the SUDS cases from data and compare with the oracle; PNG + JSON.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZE``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``suds_gaits.png`` and ``suds_gaits.json``; created if missing.
        Finished runs and the oracles are kept as JSON in ``<out_dir>/suds_gaits_<size>_cache``
        and reused by a later call with the same options, so an interrupted study resumes.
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
        The figures written to ``suds_gaits.json``, with the paths ``png`` and ``json`` and the wall time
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
    cache_dir = Path(out_dir) / f"{NAME}_{size}_cache"
    spec = SIZE[size]
    oracles = {name: _oracle({"case": name, "oracle_iterations": s["oracle_iterations"], "stiffness": STIFFNESS,
                              "period": PERIOD, "cache": str(cache_dir / f"oracle_{name}.json")})
               for name, s in spec.items()}
    bounded = {name: _oracle({"case": name, "oracle_iterations": s["oracle_iterations"], "stiffness": STIFFNESS,
                              "period": PERIOD, "max_angle": MAX_ANGLE,
                              "cache": str(cache_dir / f"oracle_{name}_bounded.json")})
               for name, s in spec.items()}
    tasks = []
    for ci, (name, s) in enumerate(spec.items()):
        for i in range(s["seeds"]):
            tasks.append({"case": name, "seed": int(seed), "stream": 1000 * ci + i, "iterations": s["iterations"],
                          "cycles": s["cycles"], "stiffness": STIFFNESS, "period": PERIOD,
                          "cache": str(cache_dir / f"{name}_{i}.json")})
    tasks.sort(key=lambda t: -CASES[t["case"]]["links"])  # the long runs start first
    runs = parallel_map(_seed_run, tasks, jobs=jobs, backend=backend)
    figures = {"size": size, "stiffness": STIFFNESS, "period": PERIOD, "target_fraction": TARGET_FRACTION,
               "start_amplitude": START_AMPLITUDE, "cases": {}}
    fig, axes = new_figure(1, len(spec), figsize=(5.5 * len(spec), 4.2), squeeze=False)
    for ax, (name, s) in zip(axes[0], spec.items()):
        oracle = oracles[name]["efficiency"]
        mine = [r for t, r in zip(tasks, runs) if t["case"] == name]
        frac = np.array([r["true_best"] / oracle for r in mine])
        lim = bounded[name]["efficiency"]
        figures["cases"][name] = {
            "oracle_efficiency": oracle, "oracle_x": oracles[name]["x"],
            "oracle_max_abs_angle": _max_abs_angle(name, oracles[name]["x"]),
            "bounded_oracle_efficiency": lim, "bounded_oracle_x": bounded[name]["x"],
            "bounded_best_fraction": [r["true_best"] / lim for r in mine],
            "seeds_reaching_target_bounded": int(sum(r["true_best"] / lim >= TARGET_FRACTION for r in mine)),
            "start_efficiency": oracles[name]["start_efficiency"],
            "start_fraction": oracles[name]["start_efficiency"] / oracle,
            "best_true_efficiency": [r["true_best"] for r in mine], "best_fraction": frac.tolist(),
            "seeds_reaching_target": int(np.sum(frac >= TARGET_FRACTION)), "seeds": len(mine),
            "iterations": s["iterations"], "cycles": s["cycles"],
            "wall_time_per_run_s": [r["wall_time_s"] for r in mine],
            "unsettled_iterations": [r["unsettled_iterations"] for r in mine],
            "runs": [{k: r[k] for k in ("measured", "predicted", "true_recommended", "true_run", "x")} for r in mine]}
        for r in mine:
            it = np.arange(1, len(r["true_recommended"]) + 1)
            ax.plot(it, np.asarray(r["true_recommended"], dtype=float) / oracle, color="C0", alpha=0.6, lw=1)
            ax.plot(it, np.asarray(r["measured"], dtype=float) / oracle, color="C1", alpha=0.25, lw=0.8)
        ax.axhline(1.0, color="k", lw=1, label="oracle (true plant)")
        if lim < 0.999 * oracle:
            ax.axhline(lim / oracle, color="0.5", lw=1, label=f"oracle within |r_u| <= {MAX_ANGLE:g} rad")
        ax.axhline(TARGET_FRACTION, color="k", ls="--", lw=1, label=f"{TARGET_FRACTION:.0%} of the oracle")
        ax.plot([], [], color="C0", label="true efficiency of the best gait so far")
        ax.plot([], [], color="C1", alpha=0.5, label="measured efficiency of the gait run")
        ax.set_xlabel("iteration (trials of %d cycles)" % s["cycles"])
        ax.set_ylabel("efficiency / oracle")
        ax.set_title(f"{name}: {int(np.sum(frac >= TARGET_FRACTION))} of {len(mine)} seeds reach "
                     f"{TARGET_FRACTION:.0%}")
        ax.legend(fontsize=7, loc="lower right")
    return write_outputs(NAME, figures, fig, out_dir, started=started)
