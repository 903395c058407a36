"""Benchmark: Phaser fit and phase evaluation on 30 cycles x 100 samples x 8 channels.

Run: ``PYTHONPATH=src python benchmarks/phaser_speed.py`` (prints the figures
and writes ``benchmarks/results/phaser_speed.json``). The data are the shape
of the 9-link swimmer's serpenoid gait (8 joints) from the noisy driver of
eq. 2.18 (thesis values alpha = 0.05, eta = 0.025). ``fit`` is timed on the
one trial; ``phase`` is timed on the same trial (a new Hilbert transform and
the fitted corrections). Best and median of several repeats
(``time.perf_counter``) on one core. The phase error against the driver's
own phase is reported as a sanity check.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, before NumPy loads its BLAS
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import platform

import numpy as np
from _results import save, timings
import scipy

from geogait.phase.phaser import Phaser
from geogait.systems import NoisyGaitDriver, serpenoid_gait

CYCLES, SAMPLES_PER_CYCLE, N_JOINTS, REPEATS = 30, 100, 8, 15


def main() -> dict:
    rec = NoisyGaitDriver(serpenoid_gait(N_JOINTS), samples_per_cycle=SAMPLES_PER_CYCLE).sample(
        CYCLES, np.random.default_rng(0))
    data = rec.r
    phaser = Phaser()
    phaser.fit(data)  # warm-up (imports, FFT plans)
    fit_times = timings(lambda: phaser.fit(data), REPEATS)
    phase_times = timings(lambda: phaser.phase(data), REPEATS)
    diff = phaser.phase(data) - rec.phase
    offset = np.angle(np.mean(np.exp(1j * diff)))
    rms = float(np.sqrt(np.mean(np.angle(np.exp(1j * (diff - offset))) ** 2)))
    results = {
        "benchmark": f"Phaser on {CYCLES} cycles x {SAMPLES_PER_CYCLE} samples x {N_JOINTS} channels "
                     "(9-link serpenoid gait, noisy driver eq. 2.18)",
        "command": "PYTHONPATH=src python benchmarks/phaser_speed.py",
        "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
        "machine": platform.machine(), "threads": os.environ.get("OMP_NUM_THREADS"),
        "samples": int(data.shape[0]), "channels": int(data.shape[1]), "repeats": REPEATS,
        "fit_best_s": min(fit_times), "fit_median_s": float(np.median(fit_times)),
        "phase_best_s": min(phase_times), "phase_median_s": float(np.median(phase_times)),
        "phase_rms_error_rad": rms, "phaser": repr(phaser),
    }
    print(results["benchmark"])
    print(f"  fit:   best {results['fit_best_s'] * 1e3:.1f} ms, median {results['fit_median_s'] * 1e3:.1f} ms")
    print(f"  phase: best {results['phase_best_s'] * 1e3:.1f} ms, median {results['phase_median_s'] * 1e3:.1f} ms")
    print(f"  phase error vs the driver's phase: {rms:.4f} rad RMS")
    save("phaser_speed", results)
    return results


if __name__ == "__main__":
    main()
