"""Benchmark: per-stage compute times of one optimizer iteration, and how each grows.

Run: ``python3 benchmarks/speed.py`` (about 15 s on one core; ``--quick``
for 2 instead of 9 repeats, ``--repeats N`` to choose). Prints tables and writes ``benchmarks/results/speed.json``.

Stages, as :meth:`geogait.optimize.optimizer.GaitOptimizer.step` runs them:

simulate
    one trial of 30 noisy cycles (eq. 2.18, eta = 0.025, alpha = 0.05,
    100 samples per cycle) of the Purcell swimmer along
    ``EllipseBumps(n - 1, 30).gait(p)``
    (``SimulatedTrialSource(...).run(gait, 30, rng)``). Robot time on a robot.
phase
    Phaser fit on the oscillating channels and the phase of every sample
    (what :func:`geogait.models.fitting.fit_models` does first, via :func:`geogait.phase.choice.phaser_candidates`).
    The whole ``fit_models`` call is timed too (``fit_models_whole`` in the
    JSON, printed beside ``phase + fit``) as a check that the two pieces
    cover it.
fit
    the rest of ``fit_models`` on those phases: gait extraction
    (:func:`geogait.phase.gait.extract_gait`), the Stokes connection and metric
    fits (``fit_arrays``) and the two phase-average baselines.
align
    the commanded-minus-estimated phase offset (``fitted.gait.aligned_to(gait)``).
gradient
    central finite differences of the model-predicted efficiency
    (``ModelObjective`` + ``finite_difference_gradient``: all 2 P perturbed
    candidates in one batch) at ``n_phases`` phases.
step
    the Mahalanobis step-size bisection (``mahalanobis_step``).

Cases: the 3-, 5- and 9-link swimmers with 30 bumps and 128 phases
(P = 33 (n - 1) parameters); then, on the 9-link swimmer's fitted model,
the gradient and step search at 64/128/256 phases (30 bumps) and at
10/30/60 bumps (P = 104/264/504; 128 phases). Growth exponents are the
least-squares slopes of log(best time) against log(links), log(phases) or
log(parameters) over those three points; the two pairwise slopes are given
too, so curvature is visible. Note that with more links the parameter count
grows as well (P is proportional to n - 1), so the gradient's growth in
links mixes both. Best and median of ``repeats`` timed calls after one
warm-up call, one thread (``OMP_NUM_THREADS=1``); the load average at the
start and end is recorded because other processes may share the machine.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, before NumPy loads its BLAS
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import platform
import time

import numpy as np
from _results import save, timings
import scipy

from geogait.phase.gait import extract_gait
from geogait.models import PhaseAverageModel, StokesConnectionModel, StokesMetricModel
from geogait.optimize.objectives import Efficiency
from geogait.optimize.optimizer import ModelObjective, finite_difference_gradient, mahalanobis_step
from geogait.optimize.parametrize import EllipseBumps
from geogait.models.fitting import FittedModels, fit_models
from geogait.phase.choice import phaser_candidates
from geogait.sources.runners import SimulatedTrialSource
from geogait.systems import PurcellSwimmer

LINKS, PHASES, BUMPS = (3, 5, 9), (64, 128, 256), (10, 30, 60)
BASE_BUMPS, BASE_PHASES, SCALING_LINKS = 30, 128, 9
CYCLES, SEED = 30, 0
STAGES = ("simulate", "phase", "fit", "align", "gradient", "step")
DRIVER = {"eta": 0.025, "alpha": 0.05}


def _measure(fn, repeats: int):
    """``fn``'s result (from a warm-up call) and its best and median wall times over ``repeats`` calls."""
    result = fn()
    times = timings(fn, repeats)
    return result, {"best_s": min(times), "median_s": float(np.median(times))}


def start_params(par: EllipseBumps, seed: int = SEED) -> np.ndarray:
    """A travelling-wave ellipse (amplitude 0.5 rad, 0.8 pi phase lag along the body) with small random bumps."""
    n = par.shape_dim
    return par.pack(a=np.full(n, 0.5), phase=2 * np.pi * np.arange(n) * 0.8 / n,
                    u=0.05 * np.random.default_rng(seed).standard_normal((n, par.n_bumps)))


def phase_stage(trajectory):
    """Phaser fit + phase of the training samples, as fit_models does it."""
    phaser, channels, phases = next(iter(phaser_candidates(trajectory.r)))  # the first candidate fit_models tries
    return phaser, channels, np.asarray(phases[0])


def fit_stage(trajectory, phaser, channels, phase) -> FittedModels:
    """The rest of fit_models: gait extraction, connection, metric and the baselines."""
    rdot, xi = trajectory.rdot, trajectory.body_velocity
    gait = extract_gait(phase, trajectory.r, rdot, trajectory.t)
    conn = StokesConnectionModel().fit_arrays(phase, trajectory.r, rdot, xi, gait)
    met = StokesMetricModel().fit_arrays(phase, trajectory.r, rdot, trajectory.cost_rate, gait)
    return FittedModels(phaser=phaser, channels=channels, phase=phase, gait=gait, connection=conn, metric=met,
                        velocity_baseline=PhaseAverageModel().fit(phase, xi),
                        cost_baseline=PhaseAverageModel().fit(phase, trajectory.cost_rate))


def gradient_stage(fitted, par, p, offset, n_phases):
    model = ModelObjective(fitted, par, Efficiency(), offset=offset, n_phases=n_phases)
    return finite_difference_gradient(model, p)


def step_stage(fitted, par, p, grad, offset, n_phases):
    return mahalanobis_step(par, p, grad, fitted.gait, offset=offset, n_phases=n_phases)


def time_links(n_links: int, repeats: int):
    """All stages for the ``n_links`` swimmer at 30 bumps and 128 phases; also returns what later cases reuse."""
    par = EllipseBumps(n_links - 1, BASE_BUMPS)
    p = start_params(par)
    gait = par.gait(p)
    source = SimulatedTrialSource(PurcellSwimmer(n_links), **DRIVER)
    rng = np.random.default_rng(SEED + n_links)
    trajectory, t_sim = _measure(lambda: source.run(gait, CYCLES, rng), repeats)
    (phaser, channels, phase), t_phase = _measure(lambda: phase_stage(trajectory), repeats)
    fitted, t_fit = _measure(lambda: fit_stage(trajectory, phaser, channels, phase), repeats)
    (_, offset), t_align = _measure(lambda: fitted.gait.aligned_to(gait), repeats)
    _, t_whole = _measure(lambda: fit_models(trajectory), repeats)  # cross-check: about phase + fit
    grad, t_grad = _measure(lambda: gradient_stage(fitted, par, p, offset, BASE_PHASES), repeats)
    (alpha, z), t_step = _measure(lambda: step_stage(fitted, par, p, grad, offset, BASE_PHASES), repeats)
    case = {"n_links": n_links, "shape_dim": n_links - 1, "parameters": par.n_params, "n_bumps": BASE_BUMPS,
            "n_phases": BASE_PHASES, "samples": int(trajectory.n_samples), "phaser_channels": int(len(channels)),
            "connection_unknowns_per_phase": int(fitted.connection.info_.n_unknowns),
            "step_size": float(alpha), "mahalanobis_z": float(z), "gradient_norm": float(np.linalg.norm(grad)),
            "stages": {"simulate": t_sim, "phase": t_phase, "fit": t_fit, "align": t_align,
                       "gradient": t_grad, "step": t_step}}
    case["fit_models_whole"] = t_whole
    case["iteration_compute_best_s"] = sum(case["stages"][s]["best_s"] for s in STAGES if s != "simulate")
    return case, (fitted, offset)


def time_optimizer_stages(n_links, fitted, offset, n_bumps, n_phases, repeats):
    """Gradient and step search for ``EllipseBumps(n_links - 1, n_bumps)`` at ``n_phases`` on one fitted model."""
    par = EllipseBumps(n_links - 1, n_bumps)
    p = start_params(par)
    grad, t_grad = _measure(lambda: gradient_stage(fitted, par, p, offset, n_phases), repeats)
    _, t_step = _measure(lambda: step_stage(fitted, par, p, grad, offset, n_phases), repeats)
    return {"n_links": n_links, "n_bumps": n_bumps, "parameters": par.n_params, "n_phases": n_phases,
            "stages": {"gradient": t_grad, "step": t_step}}


def growth(x, cases, stage) -> dict:
    """Log-log slope of best time against ``x``: least squares over all points and between neighbours."""
    lx = np.log(np.asarray(x, dtype=float))
    ly = np.log([c["stages"][stage]["best_s"] for c in cases])
    return {"exponent": float(np.polyfit(lx, ly, 1)[0]),
            "pairwise": [float(s) for s in np.diff(ly) / np.diff(lx)]}


def _ms(t) -> str:
    return f"{t['best_s'] * 1e3:8.1f}"


def report(results) -> None:
    print(results["benchmark"])
    print(f"  repeats {results['repeats']} (+1 warm-up), threads {results['threads']}, load average "
          f"{results['loadavg_1_5_15_start'][0]:.2f} at start, {results['loadavg_1_5_15_end'][0]:.2f} at end")
    print("\nPer stage, best of repeats (ms); median in JSON:")
    print(f"  {'links':>5} {'P':>4} " + " ".join(f"{s:>8}" for s in STAGES) + f" {'fit..step':>9}")
    for c in results["links"]:
        print(f"  {c['n_links']:>5} {c['parameters']:>4} " + " ".join(_ms(c['stages'][s]) for s in STAGES)
              + f" {c['iteration_compute_best_s'] * 1e3:9.1f}")
    print("  whole fit_models vs phase + fit (ms): " + ", ".join(
        f"{c['n_links']}-link {c['fit_models_whole']['best_s'] * 1e3:.1f} vs "
        f"{(c['stages']['phase']['best_s'] + c['stages']['fit']['best_s']) * 1e3:.1f}" for c in results["links"]))
    print(f"  growth exponent in links ({', '.join(map(str, LINKS))}): "
          + ", ".join(f"{s} {results['growth']['links'][s]['exponent']:.2f}" for s in STAGES))
    print(f"  growth exponent in shape variables ({', '.join(str(n - 1) for n in LINKS)}): "
          + ", ".join(f"{s} {results['growth']['shape_dim'][s]['exponent']:.2f}" for s in STAGES))
    for key, label, col in (("phases", f"{SCALING_LINKS}-link, {BASE_BUMPS} bumps", "n_phases"),
                            ("bumps", f"{SCALING_LINKS}-link, {BASE_PHASES} phases", "parameters")):
        print(f"\nGradient and step search vs {'phases' if key == 'phases' else 'parameters'} ({label}), ms:")
        print(f"  {'phases' if key == 'phases' else 'bumps':>6} {'P':>4} {'gradient':>9} {'step':>8}")
        for c in results[key]:
            first = c["n_phases"] if key == "phases" else c["n_bumps"]
            print(f"  {first:>6} {c['parameters']:>4} {_ms(c['stages']['gradient']):>9} {_ms(c['stages']['step'])}")
        g = results["growth"][key]
        print(f"  growth exponent in {col}: gradient {g['gradient']['exponent']:.2f} "
              f"(pairwise {', '.join(f'{s:.2f}' for s in g['gradient']['pairwise'])}), "
              f"step {g['step']['exponent']:.2f} (pairwise {', '.join(f'{s:.2f}' for s in g['step']['pairwise'])})")


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 repeats instead of 9 (a rougher, faster run)")
    parser.add_argument("--repeats", type=int, default=None, help="timed repeats per measurement (default 9; 2 with --quick)")
    args = parser.parse_args(argv)
    repeats = args.repeats if args.repeats is not None else (2 if args.quick else 9)
    if repeats < 1:
        parser.error(f"--repeats must be at least 1, got {repeats}")

    started, load_start = time.perf_counter(), os.getloadavg()
    links, reuse = [], {}
    for n in LINKS:
        case, reuse[n] = time_links(n, repeats)
        links.append(case)
    fitted, offset = reuse[SCALING_LINKS]
    phases = [time_optimizer_stages(SCALING_LINKS, fitted, offset, BASE_BUMPS, m, repeats) for m in PHASES]
    bumps = [time_optimizer_stages(SCALING_LINKS, fitted, offset, k, BASE_PHASES, repeats) for k in BUMPS]
    results = {
        "benchmark": f"per-stage optimizer times, Purcell swimmers {LINKS} links, {CYCLES} noisy cycles x 100 "
                     f"samples (eta {DRIVER['eta']}, alpha {DRIVER['alpha']}), EllipseBumps",
        "command": "python3 benchmarks/speed.py" + (" --quick" if args.quick else ""),
        "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
        "machine": platform.machine(), "cpu_count": os.cpu_count(), "threads": os.environ.get("OMP_NUM_THREADS"),
        "repeats": repeats, "seed": SEED, "units": "seconds",
        "loadavg_1_5_15_start": list(load_start),
        "links": links, "phases": phases, "bumps": bumps,
        "growth": {
            "links": {s: growth(LINKS, links, s) for s in STAGES},
            "shape_dim": {s: growth([n - 1 for n in LINKS], links, s) for s in STAGES},
            "phases": {s: growth(PHASES, phases, s) for s in ("gradient", "step")},
            "bumps": {s: growth([c["parameters"] for c in bumps], bumps, s) for s in ("gradient", "step")},
        },
        "growth_note": "exponent b of time ~ x^b, least squares on log(best time) vs log(x); 'bumps' is "
                       "against the parameter count P = 8 (3 + bumps)",
    }
    results["loadavg_1_5_15_end"] = list(os.getloadavg())
    results["wall_time_s"] = time.perf_counter() - started
    report(results)
    print(f"\nwall time {results['wall_time_s']:.0f} s")
    save("speed", results)
    return results


if __name__ == "__main__":
    main()
