"""Benchmark: fit the phase-local connection and metric models on 30 cycles x 100 samples.

Run: ``python benchmarks/model_fit_speed.py`` (prints the figures and writes
``benchmarks/results/model_fit_speed.json``). Target (issue): under 0.2 s
for the connection + metric fits of the 9-link swimmer on one core, at 81
unknowns per phase and component (8 shape variables, first-order model of
eq. 2.13). The trial is the 9-link Purcell swimmer driven along the
serpenoid gait ``serpenoid_gait(8, 0.6, 1.0)`` by the noisy driver of
eq. 2.18 (thesis values). Phases and the gait estimate come once, outside
the timing, from :func:`geogait.models.fitting.fit_models`; the timed work is
``StokesConnectionModel().fit(trajectory, phase, gait)`` and
``StokesMetricModel().fit(trajectory, phase, gait)`` (neighbourhoods, the
local least-squares solves at every phase and the Fourier smoothing over
phase). For context the whole ``fit_models`` call (Phaser + gait extraction
+ both models + the phase-average baselines) is timed too, and the same for
the 3-link swimmer with ``purcell_x_extremal_gait()``. Best and median of
several repeats (``time.perf_counter``) on one core; the load average at
the start and end is recorded because other processes may be running.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, before NumPy loads its BLAS
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import platform

import numpy as np
from _results import save, timings
import scipy

from geogait.models import StokesConnectionModel, StokesMetricModel
from geogait.models.fitting import fit_models
from geogait.systems import PurcellSwimmer, purcell_x_extremal_gait, serpenoid_gait, simulate_gait

CYCLES, SAMPLES_PER_CYCLE, REPEATS, SEED = 30, 100, 9, 0
COMMAND = "python benchmarks/model_fit_speed.py"


def _summary(times: list[float]) -> dict:
    return {"best_s": min(times), "median_s": float(np.median(times))}


def _info(model) -> dict:
    n = model.info_.n_samples
    return {"n_unknowns_per_phase": int(model.info_.n_unknowns), "n_phases": int(len(n)),
            "samples_per_phase_min": int(n.min()), "samples_per_phase_max": int(n.max())}


def time_case(n_links: int) -> dict:
    system = PurcellSwimmer(n_links)
    if n_links == 3:
        gait_ref, gait_name = purcell_x_extremal_gait(), "purcell_x_extremal_gait()"
    else:
        gait_ref, gait_name = serpenoid_gait(n_links - 1, 0.6, 1.0), f"serpenoid_gait({n_links - 1}, 0.6, 1.0)"
    trajectory = simulate_gait(system, gait_ref, CYCLES, np.random.default_rng(SEED),
                               samples_per_cycle=SAMPLES_PER_CYCLE).trajectory()
    fitted = fit_models(trajectory)  # warm-up, and the phases and gait estimate used below
    phase, gait = fitted.phase, fitted.gait

    conn = StokesConnectionModel().fit(trajectory, phase, gait)  # warm-up
    met = StokesMetricModel().fit(trajectory, phase, gait)
    conn_times = timings(lambda: StokesConnectionModel().fit(trajectory, phase, gait), REPEATS)
    met_times = timings(lambda: StokesMetricModel().fit(trajectory, phase, gait), REPEATS)
    both_times = timings(lambda: (StokesConnectionModel().fit(trajectory, phase, gait),
                                 StokesMetricModel().fit(trajectory, phase, gait)), REPEATS)
    whole_times = timings(lambda: fit_models(trajectory), REPEATS)
    return {
        "n_links": n_links, "gait": gait_name, "samples": int(trajectory.n_samples),
        "shape_dim": int(trajectory.shape_dim),
        "connection": {**_info(conn), "quadratic": bool(conn.uses_quadratic_), **_summary(conn_times)},
        "metric": {**_info(met), "derivative": bool(met.uses_derivative_), **_summary(met_times)},
        # both fits timed back to back in one repeat (not the sum of the two bests)
        "connection_plus_metric": _summary(both_times),
        "fit_models": _summary(whole_times),
    }


def main() -> dict:
    load_start = os.getloadavg()
    cases = [time_case(n) for n in (9, 3)]
    load_end = os.getloadavg()
    results = {
        "benchmark": f"phase-local connection + metric fits on {CYCLES} noisy cycles x "
                     f"{SAMPLES_PER_CYCLE} samples (Purcell swimmer, noisy driver eq. 2.18)",
        "command": COMMAND,
        "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
        "machine": platform.machine(), "cpu_count": os.cpu_count(),
        "threads": os.environ.get("OMP_NUM_THREADS"), "repeats": REPEATS, "seed": SEED,
        "loadavg_1_5_15_start": list(load_start), "loadavg_1_5_15_end": list(load_end),
        "cases": cases,
        "target": "9-link connection + metric under 0.2 s on one core (81 unknowns per phase and component)",
    }
    print(results["benchmark"])
    print(f"  load average (1, 5, 15 min): start {', '.join(f'{x:.2f}' for x in load_start)}; "
          f"end {', '.join(f'{x:.2f}' for x in load_end)}")
    for c in cases:
        print(f"{c['n_links']}-link swimmer, {c['gait']}, {c['samples']} samples:")
        for key in ("connection", "metric"):
            m = c[key]
            print(f"  {key:<22} best {m['best_s'] * 1e3:7.1f} ms, median {m['median_s'] * 1e3:7.1f} ms "
                  f"({m['n_unknowns_per_phase']} unknowns/phase, {m['n_phases']} phases, "
                  f"{m['samples_per_phase_min']}-{m['samples_per_phase_max']} samples/phase)")
        for key, label in (("connection_plus_metric", "connection + metric"), ("fit_models", "whole fit_models")):
            m = c[key]
            print(f"  {label:<22} best {m['best_s'] * 1e3:7.1f} ms, median {m['median_s'] * 1e3:7.1f} ms")
    save("model_fit_speed", results)
    return results


if __name__ == "__main__":
    main()
