"""Benchmark: sample efficiency of gait optimisation on the noisy 3- and 9-link swimmers.

Run: ``python3 benchmarks/sample_efficiency.py --jobs 2`` (3- and 9-link, 5
seeds; about 8 minutes on two cores), ``--quick`` for a small version (1
seed, geogait 300 cycles, baselines 3000, no 15-cycle variant; under a
minute), ``--links 3`` for one swimmer, ``--seeds N``,
``--pilot`` for the step-size pilot of the two baselines (see below). Prints
tables and writes ``benchmarks/results/sample_efficiency[_quick].json`` and a
PNG beside it (fraction of the oracle against cumulative cycles, log axis).
Needs ``cma``: ``pip install -e ".[bench]"``.

Question: how many cycles of robot data does each method need before the
gait it recommends reaches a given fraction of the best efficiency the
parametrization allows?

Setting (as in :mod:`geogait.experiments._optim`): Purcell swimmer
``PurcellSwimmer(n)``, gaits ``EllipseBumps(n - 1, 30)`` (P = 33 (n - 1)
parameters), the noisy robot of eq. 2.18 (``eta = 0.025``, ``alpha = 0.05``,
100 samples per cycle), start ``par.reciprocal(joints, 1.0)`` (3-link joints
(0, 1); 9-link one pair per seed from ``JOINTS_9``, the same start for every
method within a seed). Every method maximises
:class:`~geogait.objectives.StraightEfficiency` ``g_x / s - 10 (y^2 +
theta^2)`` as *measured* on the noisy robot. The score is the plain
efficiency ``g_x / s`` of each method's currently recommended gait on the
*true* (noiseless) simulator (``_optim.score_true``) as a fraction of the
oracle's (the best straight gait in the parametrization, ``_optim.oracle``:
loaded from ``--oracle-dir``, default ``benchmarks/results/``, or computed
there when absent: minutes for the 3-link, about half an hour for the
9-link).

Methods:

geogait
    :class:`~geogait.optimize.GaitOptimizer` (defaults; 30 cycles per
    trial; ``--geogait-cycles 30 15`` adds a variant with 15-cycle trials
    and as many iterations as fit the same ``--geogait-budget``, 900 cycles).
    Recommended gait after k trials: its k-th iterate, at ``cycles_used[k-1]``.
cma-es
    ``cma.CMAEvolutionStrategy(start, sigma0)`` with its default population
    (3-link 16, 9-link 20), ask/tell, minimising minus the measured
    objective. Each candidate is *run on the robot* for ``--cma-cycles``
    (3) whole cycles and measured as a robot would (see
    :func:`robot_measure`). Recommended gait: the distribution mean
    ``es.mean`` after each generation (scored on the true simulator, never
    on noisy data). Budget ``--baseline-budget`` (default 20 x geogait's).
random
    Random search: Gaussian perturbation of the incumbent (fixed scale
    ``--rs-scale``, 0.01 rad), each candidate measured like a CMA-ES
    candidate. The incumbent's *estimate* is the mean of all its
    measurements so far; after every ``RS_REMEASURE`` (4) candidates that
    did not replace it, the incumbent is run and measured once more, so a
    candidate accepted on a lucky measurement is pulled back towards its
    true value and soon replaced (against winner's-curse lock-in). A
    candidate whose measurement beats the estimate is run once more
    (confirmation) and accepted if the mean of its two measurements still
    beats it. (With single measurements, candidates slightly worse than the
    incumbent were accepted almost as often as better ones and the search
    drifted downhill faster: on the 3-link at scale 0.02 and 3000 cycles, two
    seeds ended at 0.22 / 0.11 of the oracle without confirmation, 0.37 /
    0.33 with it. It still drifts: the objective measured over 3 cycles is
    noisy, see the measurement noise figure.) All these runs count towards
    the budget.
    Recommended gait: the incumbent.

Robot-style measurement of a candidate: the driver starts half a sample
before commanded phase 0 and runs until the commanded phase completes the
requested number of cycles; cycles are cut at the commanded phase's
multiples of 2 pi (the robot's controller knows its own phase, so no Phaser
is needed) and :func:`geogait.measure.per_cycle_motion` gives each cycle's
net motion and metric length ``int sqrt(power) dt``; the measured objective
is that of the mean net motion and mean length, exactly as the optimizer
measures its trials. Every candidate starts with the driver's offset drawn
from its stationary law (a fresh trial), and the robot is charged the whole
duration it ran (``cycles + 0.01`` cycles), transitions between gaits free
(as they are for geogait's trials).

Figures: per method and swimmer, the fraction of the oracle against
cumulative cycles (median, min and max over seeds on a log grid); the
cycles at which the recommended gait first reaches 50/60/70/80/90/95 % of
the oracle (per seed, and the median over seeds with unreached seeds
counted as infinite; "> B" when the median is not reached within the
budget B); the ratios baseline / geogait of those medians (a lower bound
when the baseline's median is not reached); the fraction at geogait's
budget for every method (same-budget comparison); and the noise of one
``--cma-cycles`` measurement at the oracle's gait.

Step-size pilot (``--pilot``; ``--pilot-sigmas``, ``--pilot-budget``): CMA-ES
and random search for each step size, 2 seeds, median fraction of the
oracle at the pilot budget. Results that set the defaults (3-cycle
measurements):

* 3-link, 3000 cycles, sigma 0.02 / 0.05 / 0.1 / 0.2: CMA-ES 0.77 / 0.65 /
  0.49 / 0.18 (at 900 cycles 0.45 / 0.58 / 0.47 / 0.26); random search
  0.34 / 0.20 / 0.04 / -0.01.
* 3-link, 9000 cycles, sigma 0.01 / 0.02 / 0.05: CMA-ES 0.81 / 0.79 / 0.79;
  random search 0.44 / 0.31 / 0.14.
* 9-link, 3000 cycles, sigma 0.01 / 0.02 / 0.05 / 0.1: CMA-ES 0.09 / 0.20 /
  0.26 / 0.14; random search 0.09 / 0.12 / 0.07 / 0.00.
* CMA-ES on the 3-link, sigma 0.05, 9000 cycles, with 1 / 3 / 10 cycles per
  candidate: 0.73 / 0.79 / 0.69.

Hence ``sigma0 = 0.05`` for CMA-ES (best early on both swimmers, as good as
any later; it adapts its step anyway) and 0.01 for random search (best at
the longest pilot budget, 9000 cycles on the 3-link; 0.02 is better at 3000
cycles on both swimmers, but larger steps drift downhill sooner).

Caveat of the robot measurement: at the driver's 100 samples per cycle the
measured cost (central-difference shape velocities in the power) under-counts
the fast wiggles of strongly bumped gaits (by 7 % for random bumps of 0.05
rad on the 3-link); the smooth gaits the oracle finds measure within 0.3 % of the
truth. This is the same power channel geogait's trials carry.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from geogait.experiments import _optim
from geogait.experiments._common import _to_jsonable
from geogait.measure import per_cycle_motion
from geogait.objectives import StraightEfficiency
from geogait.optimize import GaitOptimizer
from geogait.runners import SimulatedTrialSource
from geogait.systems import NoisyGaitDriver, PurcellSwimmer, simulate

THRESHOLDS = (0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
JOINTS_3 = [(0, 1)]
JOINTS_9 = [(0, 1), (1, 6), (3, 4), (2, 5), (4, 7)]  # one per seed, cycled
DEFAULT_SIGMA0 = 0.05  # radians; CMA-ES: the best of the pilot on the 3- and 9-link (see the module docstring)
DEFAULT_RS_SCALE = 0.01  # radians; random search: the best of the pilot at its longest budget
PILOT_SIGMAS = (0.02, 0.05, 0.1, 0.2)
PILOT_BUDGET = 3000
RS_REMEASURE = 4  # random search re-measures its incumbent after every 4 candidates that did not replace it
SAMPLES_PER_CYCLE = 100
REPORT_CYCLES = (30, 90, 300, 900, 2700, 9000, 18000)  # cycle counts of the printed curve table
METHOD_ORDER = ("geogait", "geogait-*", "cma-es", "random")  # order of tables and legends
RESULTS_DIR = Path(__file__).parent / "results"


def _require_cma():
    try:
        import cma
    except ImportError:
        sys.exit("sample_efficiency: CMA-ES comes from the 'cma' package, which is not installed; "
                 'install the benchmark extra with  pip install -e ".[bench]"  (or pip install cma)')
    return cma


def joints_for(n_links: int, seed_index: int) -> tuple[int, int]:
    pairs = JOINTS_3 if n_links == 3 else JOINTS_9
    return pairs[seed_index % len(pairs)]


# -- the robot ---------------------------------------------------------------
def robot_measure(system, par, p, cycles: int, rng, objective, *, eta: float = _optim.ETA,
                  alpha: float = _optim.ALPHA, samples_per_cycle: int = SAMPLES_PER_CYCLE):
    """Run gait ``p`` on the noisy robot for ``cycles`` whole cycles and measure it.

    Returns ``(measured objective, measured efficiency, cycles charged)``; see
    the module docstring. With ``eta = 0`` this is a noiseless robot.
    """
    driver = NoisyGaitDriver(par.gait(p), eta=eta, alpha=alpha, samples_per_cycle=samples_per_cycle)
    half = 0.5 * 2 * np.pi / samples_per_cycle
    rec = driver.sample(cycles + 0.25, rng, phase0=-half)
    ends = np.flatnonzero(rec.phase >= 2 * np.pi * cycles)
    stop = int(ends[0]) + 1 if ends.size else rec.t.size  # the robot stops once the last cycle is complete
    t, r, phase = rec.t[:stop], rec.r[:stop], rec.phase[:stop]
    sim = simulate(system, t, r)
    net, length = per_cycle_motion(t, sim.g, sim.power, phase)
    mean_net, mean_len = net.mean(axis=0), length.mean()
    return float(objective(mean_net, mean_len)), float(mean_net[0] / mean_len), float(t[-1] / driver.period)


def _setup(task):
    n = task["n_links"]
    system, par = PurcellSwimmer(n), _optim.parametrization_for(n)
    return system, par, par.reciprocal(task["joints"], 1.0)


# -- the methods -------------------------------------------------------------
def run_geogait(task) -> dict:
    """GaitOptimizer from the reciprocal start; (cycles, parameters) of every iterate."""
    system, par, p0 = _setup(task)
    source = SimulatedTrialSource(system, eta=task["eta"], alpha=task["alpha"])
    iterations = int(round(task["budget"] / task["cycles"]))
    opt = GaitOptimizer(source, par, StraightEfficiency(), iterations=iterations, cycles=task["cycles"],
                        progress=False)
    res = opt.run(p0, seed=task["seed"])
    cycles = np.concatenate([[0.0], res.cycles_used])
    return {"cycles": cycles, "params": res.params, "measured": np.concatenate([[np.nan], res.measured_objective])}


def run_cma(task) -> dict:
    """CMA-ES on robot-measured objectives; (cycles, es.mean) after every generation."""
    cma = _require_cma()
    system, par, p0 = _setup(task)
    objective = StraightEfficiency()
    rng = np.random.default_rng([task["seed"], 2])
    es = cma.CMAEvolutionStrategy(p0, task["sigma0"], {"seed": 1 + task["seed"], "verbose": -9})
    used, cycles, means, best_measured = 0.0, [0.0], [p0.copy()], [np.nan]
    while used < task["budget"]:
        X = es.ask()
        values = []
        for x in X:
            f, _, c = robot_measure(system, par, np.asarray(x), task["cycles"], rng, objective,
                                    eta=task["eta"], alpha=task["alpha"])
            values.append(-f)
            used += c
        es.tell(X, values)
        cycles.append(used)
        means.append(np.array(es.mean, dtype=float))
        best_measured.append(-min(values))
    return {"cycles": np.array(cycles), "params": np.array(means), "measured": np.array(best_measured),
            "popsize": int(es.popsize), "final_sigma": float(es.sigma)}


def run_random(task) -> dict:
    """Random search with re-measured incumbent and confirmed acceptances; see the module docstring.

    Returns the cumulative cycles and the incumbent at every change, the
    incumbent estimate each accepted candidate had to beat (``measured``,
    last entry: the final incumbent's estimate) and the mean measurement
    it won with (``accepted_measurement``).
    """
    system, par, p0 = _setup(task)
    objective = StraightEfficiency()
    rng = np.random.default_rng([task["seed"], 3])
    measure = lambda p: robot_measure(system, par, p, task["cycles"], rng, objective,
                                      eta=task["eta"], alpha=task["alpha"])
    x = p0.copy()
    f, _, used = measure(x)
    samples = [f]  # every measurement of the incumbent
    cycles, params, estimate, won = [0.0], [x.copy()], [], []
    runs, since = 1, 0  # robot runs; candidates tried since the incumbent was last measured
    while used < task["budget"]:
        if since == RS_REMEASURE:
            f, _, c = measure(x)
            samples.append(f)
            used, runs, since = used + c, runs + 1, 0
            continue
        cand = x + task["sigma0"] * rng.standard_normal(x.size)
        f, _, c = measure(cand)
        used, runs, since = used + c, runs + 1, since + 1
        bar = float(np.mean(samples))
        cand_samples = [f]
        if f > bar and task.get("confirm", True) and used < task["budget"]:
            f2, _, c = measure(cand)  # confirmation run: accept on the mean of two measurements
            used, runs = used + c, runs + 1
            cand_samples.append(f2)
        if np.mean(cand_samples) > bar:
            estimate.append(bar)
            won.append(float(np.mean(cand_samples)))
            x, samples, since = cand, cand_samples, 0
            cycles.append(used)
            params.append(x.copy())
    cycles.append(used)
    params.append(x.copy())
    return {"cycles": np.array(cycles), "params": np.array(params),
            "measured": np.array(estimate + [float(np.mean(samples))]),
            "accepted_measurement": np.array(won), "accepted": len(won), "robot_runs": runs}


RUNNERS = {"geogait": run_geogait, "cma-es": run_cma, "random": run_random}


def run_task(task) -> dict:
    """Run one (swimmer, method, seed) and score its recommended gaits on the true simulator."""
    t0 = time.perf_counter()
    out = RUNNERS[task["runner"]](task)
    system, par, _ = _setup(task)
    params = out.pop("params")
    true = _optim.score_true(system, par, params)
    out["efficiency"] = np.asarray(true["efficiency"])
    out["straight"] = StraightEfficiency()(np.asarray(true["net"]), true["cost"])
    out["final_params"] = params[-1]
    out["wall_time_s"] = time.perf_counter() - t0
    out["task"] = task
    return out


# -- summaries ---------------------------------------------------------------
def step_values(cycles, values, grid, rtol=1e-3):
    """Value of the step curve (cycles_i, values_i) at each grid point: the last i with cycles_i <= c.

    ``rtol`` forgives the estimated cycle counts a little (geogait's 30 trials
    of 30 cycles may add up to 900.02); NaN before the first and after the last point.
    """
    cycles, grid = np.asarray(cycles, dtype=float), np.asarray(grid, dtype=float)
    idx = np.searchsorted(cycles, grid * (1 + rtol), side="right") - 1
    out = np.where(idx >= 0, np.asarray(values, dtype=float)[np.maximum(idx, 0)], np.nan)
    return np.where(grid > cycles[-1] * (1 + rtol), np.nan, out)


def cycles_to_reach(cycles, fraction, threshold):
    """First cumulative cycle count at which the recommended gait reaches ``threshold`` (None if never)."""
    hit = np.flatnonzero(np.asarray(fraction) >= threshold)
    return float(np.asarray(cycles)[hit[0]]) if hit.size else None


def _median_reach(values):
    arr = np.array([np.inf if v is None else v for v in values], dtype=float)
    m = float(np.median(arr))
    return None if not np.isfinite(m) else m


def _bands(key, curves):
    """Median, min and max over seeds (axis 0), NaN where no seed has a value (beyond every budget)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns
        return {f"{key}_median": np.nanmedian(curves, axis=0), f"{key}_min": np.nanmin(curves, axis=0),
                f"{key}_max": np.nanmax(curves, axis=0)}


def summarise(runs: list[dict], oracle_eff: float, geogait_budget: float, grid) -> dict:
    """Per-method curves, threshold cycles and same-budget fractions of one swimmer's runs."""
    out = {}
    names = {r["task"]["method"] for r in runs}
    rank = lambda m: (METHOD_ORDER.index(m) if m in METHOD_ORDER else 1, m)  # geogait variants after geogait
    for method in sorted(names, key=rank):
        mine = [r for r in runs if r["task"]["method"] == method]
        mine.sort(key=lambda r: r["task"]["seed_index"])
        fr = [r["efficiency"] / oracle_eff for r in mine]
        curves = np.array([step_values(r["cycles"], f, grid) for r, f in zip(mine, fr)])
        marks = np.array([step_values(r["cycles"], f, REPORT_CYCLES) for r, f in zip(mine, fr)])
        reach = {f"{th:g}": [cycles_to_reach(r["cycles"], f, th) for r, f in zip(mine, fr)] for th in THRESHOLDS}
        at_budget = [float(step_values(r["cycles"], f, [geogait_budget])[0]) for r, f in zip(mine, fr)]
        budgets = [float(r["cycles"][-1]) for r in mine]
        out[method] = {
            "seeds": [r["task"]["seed"] for r in mine], "joints": [list(r["task"]["joints"]) for r in mine],
            "cycles_per_trial": mine[0]["task"]["cycles"], "sigma0": mine[0]["task"].get("sigma0"),
            "budget_cycles": budgets,
            **_bands("fraction", curves), "fraction_per_seed": curves,
            "report_cycles": REPORT_CYCLES, **_bands("fraction_at_report_cycles", marks),
            "cycles_to_reach": reach,
            "cycles_to_reach_median": {k: _median_reach(v) for k, v in reach.items()},
            "fraction_at_geogait_budget": at_budget,
            "fraction_at_geogait_budget_median": float(np.median(at_budget)),
            "final_fraction": [float(f[-1]) for f in fr],
            "best_fraction": [float(np.max(f)) for f in fr],
            "final_true_straight_objective": [float(r["straight"][-1]) for r in mine],
            "wall_time_s": [r["wall_time_s"] for r in mine],
        }
        if method == "cma-es":
            out[method]["popsize"] = mine[0]["popsize"]
            out[method]["final_sigma"] = [r["final_sigma"] for r in mine]
        if method == "random":
            out[method]["accepted"] = [r["accepted"] for r in mine]
            out[method]["robot_runs"] = [r["robot_runs"] for r in mine]
            # winner's curse: the incumbent's measured estimate minus its true objective, at the end
            out[method]["final_estimate_minus_true"] = [float(r["measured"][-1] - r["straight"][-1]) for r in mine]
    ref = out.get("geogait")
    if ref is not None:
        for method, s in out.items():
            if method == "geogait":
                continue
            ratios = {}
            for th in (f"{t:g}" for t in THRESHOLDS):
                g, b = ref["cycles_to_reach_median"][th], s["cycles_to_reach_median"][th]
                if g is None:
                    ratios[th] = {"ratio": None, "lower_bound": None, "note": "geogait median not reached"}
                elif b is None:
                    ratios[th] = {"ratio": None, "lower_bound": min(s["budget_cycles"]) / max(g, 1e-9),
                                  "note": "baseline median not reached within its budget"}
                else:
                    ratios[th] = {"ratio": b / max(g, 1e-9), "lower_bound": None, "note": ""}
            s["ratio_to_geogait"] = ratios
    return out


def measurement_noise(n_links, oracle_params, cycles, *, eta, alpha, repeats=40, seed=12345) -> dict:
    """Spread of one ``cycles``-cycle robot measurement at the oracle's gait."""
    system, par = PurcellSwimmer(n_links), _optim.parametrization_for(n_links)
    rng = np.random.default_rng(seed)
    p = np.asarray(oracle_params, dtype=float)
    vals = np.array([robot_measure(system, par, p, cycles, rng, StraightEfficiency(), eta=eta, alpha=alpha)[:2]
                     for _ in range(repeats)])
    true = _optim.score_true(system, par, p[None])
    true_straight = float(StraightEfficiency()(np.asarray(true["net"]), true["cost"])[0])
    return {"cycles": cycles, "repeats": repeats,
            "straight_mean": float(vals[:, 0].mean()), "straight_sd": float(vals[:, 0].std(ddof=1)),
            "efficiency_mean": float(vals[:, 1].mean()), "efficiency_sd": float(vals[:, 1].std(ddof=1)),
            "true_straight": true_straight, "true_efficiency": float(true["efficiency"][0])}


# -- oracle ------------------------------------------------------------------
def load_or_compute_oracle(n_links: int, oracle_dir: Path, extra_starts=()) -> tuple[dict, str]:
    path = Path(oracle_dir) / f"oracle_straight_{n_links}link_30bumps.json"
    if path.exists():
        return json.loads(path.read_text()), f"loaded {path}"
    par = _optim.parametrization_for(n_links)
    starts = [par.reciprocal((0, 1), 1.0), _optim.serpenoid_start(par), *extra_starts]
    slow = "about half an hour" if n_links >= 9 else "a few minutes"
    print(f"oracle for the {n_links}-link swimmer not found at {path}; computing it now "
          f"(L-BFGS-B, 300 iterations from {len(starts)} starts: {slow}; cached for later runs)...", flush=True)
    t0 = time.perf_counter()
    out = _optim.oracle(n_links, np.array(starts), out_dir=oracle_dir, maxiter=300)
    return out, f"computed in {time.perf_counter() - t0:.0f} s, saved to {path}"


# -- output ------------------------------------------------------------------
_jsonable = _to_jsonable  # plain JSON types: arrays to lists, non-finite floats to None


def _fmt_cycles(v, budget=None):
    if v is None:
        return f"> {budget:.0f}" if budget is not None else "-"
    return f"{v:.0f}"


def print_tables(summary: dict, cfg: dict) -> None:
    for n_links, s in summary["swimmers"].items():
        methods = s["methods"]
        print(f"\n=== {n_links}-link swimmer: oracle efficiency {s['oracle_efficiency']:.4f} ({s['oracle_source']}) ===")
        noise = s["measurement_noise"]
        print(f"one {noise['cycles']}-cycle robot measurement at the oracle gait: straight objective "
              f"{noise['straight_mean']:.4f} +- {noise['straight_sd']:.4f} (true {noise['true_straight']:.4f}), "
              f"efficiency {noise['efficiency_mean']:.4f} +- {noise['efficiency_sd']:.4f} "
              f"(sd = {noise['straight_sd'] / s['oracle_efficiency'] * 100:.1f} % of the oracle)")
        print(f"{'method':11s} {'cyc/run':>7s} {'budget':>7s} {'@' + str(int(cfg['geogait_budget'])) + ' med [min,max]':>22s}"
              f" {'final med':>9s} {'best med':>9s}   cycles to reach (median over seeds)")
        head = "".join(f"{int(th * 100):>8d}%" for th in THRESHOLDS)
        print(f"{'':72s}{head}")
        for m, d in methods.items():
            at = d["fraction_at_geogait_budget"]
            reach = "".join(f"{_fmt_cycles(d['cycles_to_reach_median'][f'{th:g}'], min(d['budget_cycles'])):>9s}"
                            for th in THRESHOLDS)
            print(f"{m:11s} {d['cycles_per_trial']:>7g} {min(d['budget_cycles']):>7.0f} "
                  f"{np.median(at):>8.3f} [{min(at):.3f},{max(at):.3f}] {np.median(d['final_fraction']):>9.3f} "
                  f"{np.median(d['best_fraction']):>9.3f}  {reach}")
        print("fraction of the oracle at cumulative cycles, median [min, max] over seeds:")
        print(f"{'':11s}" + "".join(f"{c:>20d}" for c in REPORT_CYCLES))
        for m, d in methods.items():
            cells = []
            for med, lo, hi in zip(d["fraction_at_report_cycles_median"], d["fraction_at_report_cycles_min"],
                                   d["fraction_at_report_cycles_max"]):
                cells.append(f"{'-':>20s}" if not np.isfinite(med) else f"{f'{med:.3f} [{lo:.2f},{hi:.2f}]':>20s}")
            print(f"{m:11s}" + "".join(cells))
        print("per seed, cycles to reach (None = not within budget):")
        for m, d in methods.items():
            per = "  ".join(f"{int(float(th) * 100)}%: {[None if v is None else round(v) for v in vals]}"
                            for th, vals in d["cycles_to_reach"].items())
            print(f"  {m:11s} joints {d['joints']}: {per}")
        print("ratio of median cycles to reach, baseline / geogait:")
        for m, d in methods.items():
            if "ratio_to_geogait" not in d:
                continue
            cells = []
            for th, r in d["ratio_to_geogait"].items():
                if r["ratio"] is not None:
                    cells.append(f"{int(float(th) * 100)}%: {r['ratio']:.1f}x")
                elif r["lower_bound"] is not None:
                    cells.append(f"{int(float(th) * 100)}%: >= {r['lower_bound']:.1f}x")
                else:
                    cells.append(f"{int(float(th) * 100)}%: n/a")
            print(f"  {m:11s} " + "  ".join(cells))
        if "cma-es" in methods:
            d = methods["cma-es"]
            print(f"  cma-es: popsize {d['popsize']}, sigma0 {d['sigma0']}, final sigma "
                  f"{[round(v, 4) for v in d['final_sigma']]}")
        if "random" in methods:
            d = methods["random"]
            print(f"  random: scale {d['sigma0']}, accepted {d['accepted']} of {d['robot_runs']} robot runs, "
                  f"final incumbent estimate - true objective {[round(v, 4) for v in d['final_estimate_minus_true']]}")


def plot(summary: dict, grid, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sw = summary["swimmers"]
    fig, axes = plt.subplots(1, len(sw), figsize=(6.2 * len(sw), 4.4), squeeze=False)
    colours = {"geogait": "C0", "geogait-15": "C2", "cma-es": "C3", "random": "C7"}
    for ax, (n_links, s) in zip(axes[0], sw.items()):
        for m, d in s["methods"].items():
            med = np.asarray(d["fraction_median"], dtype=float)
            ok = np.isfinite(med)
            label = f"{m} ({d['cycles_per_trial']:g} cycles/run)"
            ax.plot(np.asarray(grid)[ok], med[ok], color=colours.get(m, "C1"), label=label)
            ax.fill_between(np.asarray(grid)[ok], np.asarray(d["fraction_min"], float)[ok],
                            np.asarray(d["fraction_max"], float)[ok], color=colours.get(m, "C1"), alpha=0.2, lw=0)
        for th in (0.9, 0.95):
            ax.axhline(th, color="k", ls=":", lw=0.8)
        ax.axvline(summary["config"]["geogait_budget"], color="k", ls="--", lw=0.8)
        ax.set_xscale("log")
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("cumulative cycles of robot data")
        ax.set_ylabel("true efficiency / oracle efficiency")
        ax.set_title(f"{n_links}-link swimmer (oracle {s['oracle_efficiency']:.4f}); "
                     f"median, min-max over {len(next(iter(s['methods'].values()))['seeds'])} seeds", fontsize=9)
        ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}")


# -- driver ------------------------------------------------------------------
def make_tasks(links, n_seeds, cfg) -> list[dict]:
    tasks = []
    for n in links:
        for i in range(n_seeds):
            base = {"n_links": n, "seed_index": i, "seed": 1000 * n + i, "joints": joints_for(n, i),
                    "eta": cfg["eta"], "alpha": cfg["alpha"]}
            for c in cfg["geogait_cycles"]:
                name = "geogait" if c == cfg["geogait_cycles"][0] else f"geogait-{c:g}"
                tasks.append({**base, "method": name, "runner": "geogait", "cycles": c, "budget": cfg["geogait_budget"]})
            for m in ("cma-es", "random"):
                tasks.append({**base, "method": m, "runner": m, "cycles": cfg["cma_cycles"],
                              "budget": cfg["baseline_budget"],
                              "sigma0": cfg["sigma0"] if m == "cma-es" else cfg["rs_scale"]})
    # longest first, for load balance across workers
    cost = lambda t: t["n_links"] * (t["budget"] / 900 if t["runner"] != "geogait" else 1.0)
    return sorted(tasks, key=cost, reverse=True)


def run_all(tasks, jobs: int) -> list[dict]:
    from joblib import Parallel, delayed

    t0 = time.perf_counter()
    out = []
    gen = Parallel(n_jobs=jobs, return_as="generator")(delayed(run_task)(t) for t in tasks)
    for k, r in enumerate(gen):
        t = r["task"]
        print(f"[{k + 1}/{len(tasks)}] {t['n_links']}-link {t['method']:10s} seed {t['seed']} joints {t['joints']}: "
              f"{r['cycles'][-1]:.0f} cycles, final true efficiency {r['efficiency'][-1]:.4f} "
              f"({r['wall_time_s']:.0f} s; {time.perf_counter() - t0:.0f} s elapsed)", flush=True)
        out.append(r)
    return out


def pilot(args) -> None:
    """Final and same-budget fractions of CMA-ES and random search for each sigma0 in PILOT_SIGMAS."""
    _require_cma()
    oracle_dir = Path(args.oracle_dir)
    cfg = {"eta": _optim.ETA, "alpha": _optim.ALPHA, "geogait_cycles": [], "geogait_budget": args.geogait_budget,
           "cma_cycles": args.cma_cycles, "baseline_budget": args.pilot_budget}
    tasks = []
    for sigma in args.pilot_sigmas:
        for t in make_tasks(args.links, args.seeds or 2, {**cfg, "sigma0": sigma, "rs_scale": sigma}):
            tasks.append({**t, "method": f"{t['method']}@{sigma:g}"})
    runs = run_all(tasks, args.jobs)
    print(f"\npilot: fraction of the oracle at {args.geogait_budget:g} and at {args.pilot_budget:g} cycles "
          "(median over seeds)")
    for n in args.links:
        oracle, _ = load_or_compute_oracle(n, oracle_dir)
        for name in sorted({r["task"]["method"] for r in runs if r["task"]["n_links"] == n}):
            mine = [r for r in runs if r["task"]["n_links"] == n and r["task"]["method"] == name]
            at = [step_values(r["cycles"], r["efficiency"], [args.geogait_budget])[0] / oracle["efficiency"] for r in mine]
            fin = [r["efficiency"][-1] / oracle["efficiency"] for r in mine]
            print(f"  {n}-link {name:14s} @{args.geogait_budget:g}: {np.median(at):.3f}   "
                  f"@{args.pilot_budget:g}: {np.median(fin):.3f}  (per seed {np.round(fin, 3).tolist()})")


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="1 seed, geogait 300 cycles, baselines 3000 (about a minute)")
    ap.add_argument("--links", type=int, nargs="+", default=[3, 9], help="swimmers (default: 3 9)")
    ap.add_argument("--seeds", type=int, default=None, help="seeds per swimmer and method (default 5; quick 1)")
    ap.add_argument("--jobs", type=int, default=1, help="joblib workers (default 1)")
    ap.add_argument("--oracle-dir", default=str(RESULTS_DIR), help="where oracle_straight_<n>link_30bumps.json "
                    "is read from, or computed into when absent (default: %(default)s)")
    ap.add_argument("--geogait-budget", type=float, default=None, help="geogait cycles (default 900 = 30 x 30; quick 300)")
    ap.add_argument("--geogait-cycles", type=float, nargs="+", default=None,
                    help="cycles per geogait trial; more than one value adds variants (default: 30 15; quick 30)")
    ap.add_argument("--baseline-budget", type=float, default=None,
                    help="cycles for CMA-ES and random search (default 20 x the geogait budget; quick 3000)")
    ap.add_argument("--cma-cycles", type=int, default=3, help="whole cycles per CMA-ES / random-search candidate (default 3)")
    ap.add_argument("--sigma0", type=float, default=DEFAULT_SIGMA0, help="CMA-ES initial step, radians (default %(default)s)")
    ap.add_argument("--rs-scale", type=float, default=DEFAULT_RS_SCALE,
                    help="random-search perturbation scale, radians (default %(default)s)")
    ap.add_argument("--pilot", action="store_true", help="compare step sizes of the baselines (2 seeds) and exit")
    ap.add_argument("--pilot-sigmas", type=float, nargs="+", default=list(PILOT_SIGMAS),
                    help="sigma0 / scale values of --pilot (default: %(default)s)")
    ap.add_argument("--pilot-budget", type=float, default=PILOT_BUDGET,
                    help="cycles per baseline run in --pilot (default: %(default)s)")
    args = ap.parse_args(argv)
    if args.geogait_budget is None:
        args.geogait_budget = 300.0 if args.quick else 900.0
    if args.geogait_cycles is None:
        args.geogait_cycles = [30.0] if args.quick else [30.0, 15.0]
    if args.baseline_budget is None:
        args.baseline_budget = 3000.0 if args.quick else 20 * args.geogait_budget
    for c in args.geogait_cycles:
        if c < 7:
            ap.error(f"--geogait-cycles {c:g}: Phaser needs at least 7 cycles per trial")
    if args.cma_cycles < 1:
        ap.error("--cma-cycles must be >= 1")
    bad = [n for n in args.links if n < 3]
    if bad:
        ap.error(f"--links {bad}: the Purcell swimmer needs at least 3 links")
    return args


def main(argv=None) -> dict:
    args = parse_args(argv)
    if args.pilot:
        pilot(args)
        return {}
    _require_cma()
    from _results import save

    n_seeds = args.seeds or (1 if args.quick else 5)
    cfg = {"eta": _optim.ETA, "alpha": _optim.ALPHA, "geogait_budget": args.geogait_budget,
           "geogait_cycles": args.geogait_cycles, "baseline_budget": args.baseline_budget,
           "cma_cycles": args.cma_cycles, "sigma0": args.sigma0, "rs_scale": args.rs_scale,
           "rs_remeasure_every": RS_REMEASURE, "seeds": n_seeds, "links": args.links, "quick": args.quick,
           "samples_per_cycle": SAMPLES_PER_CYCLE, "thresholds": THRESHOLDS, "jobs": args.jobs,
           "command": " ".join(["python3", "benchmarks/sample_efficiency.py", *(sys.argv[1:] if argv is None else argv)])}
    oracle_dir = Path(args.oracle_dir)
    # the 9-link oracle takes half an hour: say so before anything else runs
    for n in args.links:
        if not (oracle_dir / f"oracle_straight_{n}link_30bumps.json").exists() and n >= 9:
            print(f"note: no cached {n}-link oracle in {oracle_dir}; it will be computed after the runs "
                  "(about half an hour); pass --oracle-dir to use a cached one", flush=True)
    t0 = time.perf_counter()
    tasks = make_tasks(args.links, n_seeds, cfg)
    print(f"{len(tasks)} runs on {args.jobs} worker(s): geogait {args.geogait_budget:g} cycles "
          f"({', '.join(f'{c:g}' for c in args.geogait_cycles)} per trial), CMA-ES and random search "
          f"{args.baseline_budget:g} cycles ({args.cma_cycles} per candidate, sigma0 {args.sigma0:g}, "
          f"scale {args.rs_scale:g})", flush=True)
    runs = run_all(tasks, args.jobs)
    grid = np.unique(np.concatenate([np.geomspace(10, max(args.baseline_budget, args.geogait_budget) * 1.02, 90),
                                     [args.geogait_budget]]))
    summary = {"benchmark": "sample efficiency: true efficiency / oracle vs cumulative cycles of noisy robot data",
               "config": cfg, "grid_cycles": grid, "swimmers": {}}
    for n in args.links:
        mine = [r for r in runs if r["task"]["n_links"] == n]
        geo = [r for r in mine if r["task"]["method"] == "geogait"]
        best = max(geo, key=lambda r: r["straight"][-1]) if geo else None
        extra = [] if best is None else [best["final_params"]]  # the best geogait final is one more oracle start
        oracle, source = load_or_compute_oracle(n, oracle_dir, extra)
        noise = measurement_noise(n, oracle["params"], args.cma_cycles, eta=cfg["eta"], alpha=cfg["alpha"])
        summary["swimmers"][str(n)] = {
            "oracle_efficiency": float(oracle["efficiency"]), "oracle_source": source,
            "measurement_noise": noise,
            "methods": summarise(mine, float(oracle["efficiency"]), args.geogait_budget, grid)}
    summary["wall_time_s"] = time.perf_counter() - t0
    summary["load_average"] = os.getloadavg()
    print_tables(summary, cfg)
    print(f"\ntotal {summary['wall_time_s']:.0f} s on {args.jobs} worker(s); command: {cfg['command']}")
    name = "sample_efficiency_quick" if args.quick else "sample_efficiency"
    out = save(name, _jsonable(summary))
    plot(summary, grid, out.with_suffix(".png"))
    return summary


if __name__ == "__main__":
    main()
