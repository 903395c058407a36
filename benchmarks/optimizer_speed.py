"""Benchmark: compute time of one optimizer iteration for the 9-link swimmer (264 parameters).

Run: ``python benchmarks/optimizer_speed.py`` (prints the figures, writes
``benchmarks/results/optimizer_speed.json``). Target (issue 5): fit +
gradient over 264 parameters + step search under 0.5 s on one core. The
trial itself (simulating 30 noisy cycles) is timed separately: on a robot it
is robot time, not compute.

It also justifies the gradient method: central finite differences with all
2 P = 528 perturbed candidates predicted in one vectorised batch, against the
same differences taken one candidate at a time (what a scalar objective
handed to a generic optimiser would do).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


import numpy as np
from _results import save, timings

from geogait.optimize.objectives import Efficiency
from geogait.optimize.optimizer import ModelObjective, finite_difference_gradient, mahalanobis_step
from geogait.optimize.parametrize import EllipseBumps
from geogait.models.fitting import fit_models
from geogait.sources.runners import SimulatedTrialSource
from geogait.systems import PurcellSwimmer

REPEATS = 5


def best_median(fn, repeats=REPEATS):
    """``fn``'s last result, and the best and median of its wall times over ``repeats`` calls."""
    result = []
    times = timings(lambda: result.append(fn()), repeats)
    return result[-1], min(times), float(np.median(times))


def main() -> dict:
    system = PurcellSwimmer(9)
    par = EllipseBumps(8, 30)
    p = par.pack(a=np.full(8, 0.5), phase=2 * np.pi * np.arange(8) * 0.8 / 8,
                 u=0.05 * np.random.default_rng(0).standard_normal((8, 30)))
    source = SimulatedTrialSource(system)
    rng = np.random.default_rng(1)
    trial, t_sim, m_sim = best_median(lambda: source.run(par.gait(p), 30, rng))
    fitted, t_fit, m_fit = best_median(lambda: fit_models(trial))
    (_, offset), t_align, m_align = best_median(lambda: fitted.gait.aligned_to(par.gait(p)))
    model = ModelObjective(fitted, par, Efficiency(), offset=offset)
    grad, t_grad, m_grad = best_median(lambda: finite_difference_gradient(model, p))
    (alpha, z), t_step, m_step = best_median(lambda: mahalanobis_step(par, p, grad, fitted.gait, offset=offset))
    fractions = 0.5 ** np.arange(7)
    _, t_line, m_line = best_median(lambda: model(p[None] + (alpha * fractions)[:, None] * grad))

    def one_at_a_time():
        E = 1e-4 * np.eye(p.size)
        return np.array([(model((p + e)[None])[0] - model((p - e)[None])[0]) / 2e-4 for e in E])

    g_loop, t_loop, _ = best_median(one_at_a_time, repeats=1)
    iteration = t_fit + t_align + t_grad + t_step + t_line
    results = {
        "benchmark": "one optimizer iteration, 9-link swimmer, ellipse + 30 bumps (264 parameters), 128 phases",
        "parameters": par.n_params, "candidates_per_gradient": 2 * par.n_params,
        "stages_best_s": {"simulate_30_cycles": t_sim, "fit_models": t_fit, "phase_alignment": t_align,
                          "gradient": t_grad, "step_search": t_step, "backtracking": t_line},
        "stages_median_s": {"simulate_30_cycles": m_sim, "fit_models": m_fit, "phase_alignment": m_align,
                            "gradient": m_grad, "step_search": m_step, "backtracking": m_line},
        "iteration_compute_best_s": iteration, "target_s": 0.5,
        "gradient_one_candidate_at_a_time_s": t_loop,
        "batched_speedup": t_loop / t_grad,
        "batched_equals_loop": bool(np.allclose(grad, g_loop, rtol=1e-6, atol=1e-9)),
        "load_average": os.getloadavg(),
    }
    for k, v in results["stages_best_s"].items():
        print(f"  {k:20s} best {v * 1e3:7.1f} ms, median {results['stages_median_s'][k] * 1e3:7.1f} ms")
    print(f"one iteration (fit + alignment + gradient + step + backtracking): {iteration * 1e3:.0f} ms "
          f"(target 500 ms)")
    print(f"gradient: batched {t_grad * 1e3:.0f} ms vs one candidate at a time {t_loop * 1e3:.0f} ms "
          f"({t_loop / t_grad:.0f}x)")
    save("optimizer_speed", results)
    return results


if __name__ == "__main__":
    main()
