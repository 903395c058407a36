"""Benchmark: simulating the inertial paddle boat of eq. 4.37 (issue 16), on one core.

Run: ``python benchmarks/paddle_speed.py`` (under a minute) or ``--quick``. Prints the figures and writes
``benchmarks/results/paddle_speed[_quick].json``. BLAS is limited to one thread before NumPy loads.

30 noisy cycles at 100 samples per cycle of the symmetric flap (every joint ``pi / (2 N) sin(phi)``, so each
paddle's angles sum to an amplitude of pi / 2) on the boats with 1, 2 and 3 segments per paddle, at
epsilon = 1e-3, 1 and 1e3 (target: under 1 s each for the 3-segment boat), with the default substeps (4).
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from _results import save, timings  # noqa: E402

from geogait.systems import InertialPaddleBoat, NoisyGaitDriver, PaddleBoat  # noqa: E402

TARGET_S = 1.0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    reps = 2 if args.quick else 5
    out = {"cycles": 30, "samples_per_cycle": 100, "repeats": reps, "target_s": TARGET_S, "runs": {}}
    for n in (1, 2, 3):
        amp = np.pi / (2 * n)

        def flap(phi, n=n, amp=amp):
            s = amp * np.sin(np.asarray(phi, dtype=float))[..., None]
            return np.concatenate([np.repeat(s, n, axis=-1), -np.repeat(s, n, axis=-1)], axis=-1)

        d = NoisyGaitDriver(flap).sample(30, np.random.default_rng(0))
        for eps in (1e-3, 1.0, 1e3):
            plant = InertialPaddleBoat(eps, boat=PaddleBoat(n))
            t = float(np.median(timings(lambda: plant.run(d.t, d.r), reps)))
            out["runs"][f"{n} segments, eps={eps:g}"] = t
            print(f"{n} segment(s) per paddle, epsilon = {eps:7g}: {t:.3f} s for 30 cycles")
    worst = max(v for k, v in out["runs"].items() if k.startswith("3"))
    print(f"slowest 3-segment run: {worst:.3f} s (target < {TARGET_S} s): {'met' if worst < TARGET_S else 'MISSED'}")
    save("paddle_speed_quick" if args.quick else "paddle_speed", out)


if __name__ == "__main__":
    main()
