"""Benchmark: the coverage cost h_k and one library iteration (issue 14), on one core.

Run: ``python benchmarks/coverage_speed.py`` (about a minute) or ``--quick`` (fewer repeats). Prints
the figures and writes ``benchmarks/results/coverage_speed[_quick].json``. BLAS is limited to one
thread before NumPy loads, so the figures are one core's.

1. h_4 of a library of 3 gaits over the 125 goals of §3.6.1 (target: under 2 ms), and how it grows
   with the word length k (1..5) and the library size K (2..5 at k = 4); the words are built for
   every call (``CoverageObjective.cost``), and 300 candidate libraries in one call.
2. One library iteration of ``GaitOptimizer.step`` for 3 gaits on the 9-link swimmer (8 joints,
   the base-point gaits of eqs. 3.10–3.12: 18 x 8 - 8 = 136 free parameters per gait) on trials
   simulated beforehand (30 cycles each; the simulation is timed apart), target under 1 s:
   the three fits, pooling, the chain-rule gradients and the Mahalanobis steps. Also for K = 1, 2.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from _results import save, timings  # noqa: E402

from geogait.coverage import CoverageObjective, grid_goals  # noqa: E402
from geogait.coverage.study import COVERAGE_RULE, library_parametrization, sine_start  # noqa: E402
from geogait.optimize.optimizer import GaitOptimizer  # noqa: E402
from geogait.sources.runners import SimulatedTrialSource  # noqa: E402
from geogait.systems import PurcellSwimmer  # noqa: E402


class Replay:
    """Trials recorded beforehand, handed out in order (so that a step times everything but simulation)."""

    def __init__(self, trajectories):
        self.trajectories = list(trajectories)

    def run(self, gait, cycles, rng):
        return self.trajectories.pop(0)


def _library(rng, K):
    return np.column_stack([rng.normal(scale=0.3, size=(K, 2)), rng.uniform(-1.5, 1.5, K)])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    reps = 20 if args.quick else 100
    rng = np.random.default_rng(0)
    goals = grid_goals().goals
    out = {"repeats": reps}
    obj = CoverageObjective(goals, n_gaits=3, k=4)
    nets = _library(rng, 3)
    t = np.median(timings(lambda: obj.cost(nets), reps))
    out["h4_3gaits_125goals_ms"] = 1e3 * t
    print(f"h_4, 3 gaits, 125 goals: {1e3 * t:.3f} ms (target < 2 ms)")
    out["by_k"] = {}
    for k in range(1, 6):
        o = CoverageObjective(goals, n_gaits=3, k=k)
        t = np.median(timings(lambda: o.cost(nets), max(3, reps // (2 if k < 5 else 10))))
        out["by_k"][k] = 1e3 * t
        print(f"  k = {k}: {1e3 * t:.3f} ms")
    out["by_K"] = {}
    for K in range(2, 6):
        o = CoverageObjective(goals, n_gaits=K, k=4)
        lib = _library(rng, K)
        t = np.median(timings(lambda: o.cost(lib), max(3, reps // 5)))
        out["by_K"][K] = 1e3 * t
        print(f"  K = {K} gaits (k = 4): {1e3 * t:.3f} ms")
    batch = np.stack([_library(rng, 3) for _ in range(300)])
    t = np.median(timings(lambda: obj.cost(batch), 3))
    out["h4_300_libraries_ms"] = 1e3 * t
    print(f"  300 candidate libraries in one call: {1e3 * t:.1f} ms ({1e3 * t / 300:.3f} ms each)")

    system = PurcellSwimmer(9)
    par = library_parametrization(system.shape_dim)
    source = SimulatedTrialSource(system, record_cost=False)
    out["iteration"] = {}
    for K in (1, 2, 3):
        q0, _ = sine_start(par, K, np.random.default_rng(1))
        sim = np.random.default_rng(2)
        t0 = time.perf_counter()
        trials = [source.run(par.gait(q), 30, sim) for q in q0]
        t_sim = time.perf_counter() - t0
        objective = CoverageObjective(goals, n_gaits=K, k=4)
        steps = []
        for _ in range(2 if args.quick else 3):
            opt = GaitOptimizer(Replay(trials), par, objective, iterations=1, cycles=30, progress=False,
                                **COVERAGE_RULE)
            t0 = time.perf_counter()
            opt.step(q0, np.random.default_rng(0))
            steps.append(time.perf_counter() - t0)
        out["iteration"][K] = {"step_s": float(np.median(steps)), "simulate_s": t_sim, "params_per_gait": par.n_params}
        print(f"one library iteration, {K} gait(s), 9-link ({par.n_params} parameters each): "
              f"{np.median(steps):.3f} s excluding the trials (target < 1 s for 3); simulating the {K} "
              f"trials: {t_sim:.3f} s")
    save("coverage_speed_quick" if args.quick else "coverage_speed", out)


if __name__ == "__main__":
    main()
