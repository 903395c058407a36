"""Benchmark: fitting the SUDS model of eq. 4.20 to the 9-link swimmer with a passive tail (issue 15), on one core.

Run: ``python benchmarks/suds_fit.py`` (about a minute, most of it simulating the trial) or ``--quick``
(fewer repeats). Prints the figures and writes ``benchmarks/results/suds_fit[_quick].json``. BLAS is
limited to one thread before NumPy loads.

One 50-cycle trial of the thesis's 9-link case (joints 0, 1 driven with ``[sin, cos]``, six passive joints
with k = 5, 100 samples per cycle at 0.5 Hz) is simulated once; then, from its phase and gait:

1. the SUDS model (eq. 4.20, 27 unknowns per output, 9 outputs) with the library's defaults plus the ridge
   the quasi-static tail needs (target: under 0.3 s), and with fig4_1's options (96 phases, order 47);
2. for comparison, the linear model in ``(delta, deltadot_u)`` and the general second-order model of
   §4.1.4.1 in ``(delta, deltadot_u)`` (66 unknowns), with the same options;
3. the optimiser's prediction of one candidate cycle through the fitted model
   (:func:`~geogait.optimize.predict.predict_suds_cycle`, 128 phases, the periodic passive solve) for a batch of
   1 and of 20 candidates (the central differences of a 10-parameter gait).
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

from geogait.experiments.fig4_1 import LIBRARY_OPTIONS, MODEL_OPTIONS  # noqa: E402
from geogait.models import PhaseLocalModel, StokesConnectionModel, StokesMetricModel, SUDSModel  # noqa: E402
from geogait.models.suds import general_second_order_blocks, linear_blocks, n_unknowns, suds_blocks  # noqa: E402
from geogait.optimize.parametrize import FourierStroke  # noqa: E402
from geogait.models.fitting import fit_models  # noqa: E402
from geogait.optimize.predict import model_phases, predict_suds_cycle  # noqa: E402
from geogait.sources.runners import SimulatedTrialSource  # noqa: E402
from geogait.systems.suds import purcell9_passive_case  # noqa: E402

TARGET_S = 0.3


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    reps = 3 if args.quick else 10
    case = purcell9_passive_case()
    t0 = time.perf_counter()
    traj = SimulatedTrialSource(case.plant, period=2.0).run(case.actuated_gait, 50, np.random.default_rng(0))
    sim = time.perf_counter() - t0
    t0 = time.perf_counter()
    fm = fit_models(traj, connection=StokesConnectionModel(ridge=1e-6), metric=StokesMetricModel(ridge=1e-6))
    pipeline = time.perf_counter() - t0
    act = np.flatnonzero(traj.actuated_mask)
    y = np.concatenate([traj.body_velocity, traj.rdot[:, ~traj.actuated_mask]], axis=1)
    n = traj.shape_dim
    out = {"cycles": 50, "samples": int(traj.t.size), "repeats": reps, "simulate_s": sim,
           "phase_gait_and_stokes_models_s": pipeline, "target_s": TARGET_S, "models": {}}
    print(f"simulated 50 cycles of the 9-link SUDS in {sim:.1f} s; Phaser, gait and Stokes models {pipeline:.2f} s")

    def fitter(options, blocks=None):
        def fit():
            if blocks is None:
                return SUDSModel(**options).fit_arrays(fm.phase, traj.r, traj.rdot, y, fm.gait, actuated=act,
                                                       group=traj.group)
            return PhaseLocalModel(blocks, outputs=("body_velocity", "passive_rdot"), **options).fit_arrays(
                fm.phase, traj.r, traj.rdot, y, fm.gait, group=traj.group)
        return fit

    rows = [("suds (eq. 4.20), library defaults + ridge", LIBRARY_OPTIONS, None, suds_blocks(n, act)),
            ("suds (eq. 4.20), fig4_1 options", MODEL_OPTIONS, None, suds_blocks(n, act)),
            ("linear in (delta, deltadot_u)", LIBRARY_OPTIONS, linear_blocks(act), linear_blocks(act)),
            ("second order in (delta, deltadot_u)", LIBRARY_OPTIONS, general_second_order_blocks(act),
             general_second_order_blocks(act))]
    fitted = None
    for label, options, blocks, design in rows:
        fit = fitter(options, blocks)
        model = fit()
        t = float(np.median(timings(fit, reps)))
        out["models"][label] = {"unknowns_per_output": n_unknowns(design, n), "fit_s": t, "options": options}
        print(f"{label:45s} {n_unknowns(design, n):3d} unknowns/output  fit {t * 1e3:7.1f} ms")
        if fitted is None:
            fitted = model
    par = FourierStroke(2, 1)
    p0 = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 0.0])  # [sin, cos]
    psi = model_phases(128)
    for batch in (1, 20):
        P = p0 + np.random.default_rng(1).normal(scale=1e-3, size=(batch, p0.size))
        u, du = par.shapes(P, psi), par.phase_derivative(P, psi)
        t = float(np.median(timings(lambda: predict_suds_cycle(fitted, fm.metric, fm.gait, u, du, period=fm.gait.period,
                                                               phases=psi), reps)))
        out[f"predict_{batch}_candidates_s"] = t
        print(f"predict_suds_cycle, {batch:2d} candidates x 128 phases: {t * 1e3:7.1f} ms")
    main_fit = out["models"]["suds (eq. 4.20), library defaults + ridge"]["fit_s"]
    print(f"SUDS fit from 50 cycles: {main_fit:.3f} s (target < {TARGET_S} s): "
          f"{'met' if main_fit < TARGET_S else 'MISSED'}")
    save("suds_fit_quick" if args.quick else "suds_fit", out)


if __name__ == "__main__":
    main()
