"""Benchmark: learning the commanded -> executed gait map (issue 12, item 2; :mod:`geogait.optimize.command_map`).

Run: ``python benchmarks/command_map.py`` (seeds 0-4, about two minutes on one core) or
``python benchmarks/command_map.py --quick`` (seeds 0-1, about 40 s). Prints the figures and
writes ``benchmarks/results/command_map.json`` (``command_map_quick.json`` for ``--quick``).

Set-up: the 3-link Purcell swimmer (2 actuated joints) behind
``ServoPlant(KinematicPlant(PurcellSwimmer(3)), time_constant=0.1 * 2 pi)``, trials of 30 cycles of
the noisy driver of eq. 2.18 at the thesis values (alpha = 0.05, eta = 0.025, 100 samples per
cycle, period 2 pi), the gaits sampled on the optimizer's grid of N = 128 commanded phases. Unless
a section says otherwise the trial's phase is the driver's (so phase estimation is kept out) and
the pair comes from :func:`geogait.optimize.command_map.observed_pair`. The servo's exact response at the
harmonics, as the plant samples it, is the discrete one ``(1 - a) / (1 - a exp(-i w h))``,
``a = exp(-h / tau)``, ``h = period / 100``: the continuous ``1 / (1 + i w tau)`` times the
half-sample advance of the plant's hold convention (set-point ``u_{k+1}`` held over the interval
that ends at its stamp), ``|difference|`` 0.026 at k = 1 and 0.049 at k = 10. Gains errors are
against the discrete response (and, for the record, the continuous one).

Sections (mean / max over seeds):
1. Gain error ``max_{k=1..10, joint} |G_k - G_exact|`` after 1, 2, 3 trials of the x-extremal gait
   (scale 0.5), for: gait pairs only with the nominal commanded gait; gait pairs only with the
   phase-averaged set-points (``observed_pair``); with the time-series estimate (default); and the
   cross-spectral H1 estimate (``scipy.signal.csd / welch``, Hann segments of 4 cycles, so the
   harmonics fall on bins) that the time-domain fit replaces.
2. Prediction of a new commanded gait (the reciprocal gait scaled 0.7 with EllipseBumps bumps,
   random amplitudes 0.1 rad): RMS error (rad) of ``predict`` against the plant's noise-free periodic
   response, against the identity's.
3. Identity plant (``KinematicPlant``): ``is_identity``, ``max |G - 1|``, and the RMS difference of
   ``predict_change`` from the plain commanded candidate, with and without the recorded set-points.
4. Rate-limited servo (``max_rate`` 0.6 rad per time unit: binds on 28 % of the cycle at scale 0.5):
   after trials at scales 0.4, 0.6 and 0.5, a small bump change of the scale-0.5 gait; RMS error
   (rad, harmonics k >= 1: the trial's mean offset is driver noise of std ~0.03 rad) of identity,
   LTI from scratch (``predict``), the executed gait plus the unmapped change, and ``predict_change``,
   against the average of 6 trials at the new gait.
5. Noise of the gait pairs: the RMS complex coefficient error of the executed estimate relative to
   the exact response of the commanded half, k = 0 and k = 1..8 (the basis of
   ``DEFAULT_GAIT_NOISE``), for the nominal and the phase-averaged commanded half.
6. The lead's pipeline: ``fit_models`` (Phaser phase) + ``CommandMap.add_trial``: gain error after 1
   trial and the phase offset error; and gait pairs alone at the gait's harmonics with the set-points'
   average, the nominal gait, and the nominal gait with the offset of ``GaitEstimate.aligned_to``
   (aligning the executed gait, as the optimizer does today, absorbs the lag into the offset).
7. Cost: ``update`` with a trial of the 9-link swimmer (8 joints) and ``predict_change`` of 300
   candidates (wall-clock seconds, one core; informative only).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, before NumPy loads its BLAS
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import platform
import time

import numpy as np
from _results import save
from scipy.signal import csd, welch

from geogait.optimize.command_map import CommandMap, harmonics, observed_pair
from geogait.phase.fourier import FourierSeries
from geogait.phase.gait import phase_grid
from geogait.optimize.parametrize import EllipseBumps
from geogait.models.fitting import fit_models
from geogait.systems import (KinematicPlant, NoisyGaitDriver, PurcellSwimmer, ServoPlant, purcell_x_extremal_gait,
                             reciprocal_gait, serpenoid_gait)

COMMAND = "python benchmarks/command_map.py"
PERIOD, SAMPLES, CYCLES, N = 2 * np.pi, 100, 30, 128
TAU = 0.1 * PERIOD
H = PERIOD / SAMPLES
K_SHOWN = np.arange(1, 11)
MAX_RATE = 0.6
PSI = phase_grid(N)


def exact_discrete(k):
    a = np.exp(-H / TAU)
    return (1 - a) / (1 - a * np.exp(-1j * 2 * np.pi * k / PERIOD * H))


def exact_continuous(k):
    return 1 / (1 + 1j * 2 * np.pi * k / PERIOD * TAU)


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def ac(x):
    return x - x.mean(axis=-2, keepdims=True)


def servo(max_rate=None):
    return ServoPlant(KinematicPlant(PurcellSwimmer(3)), time_constant=TAU, max_rate=max_rate)


def trial(plant, gait, rng):
    rec = NoisyGaitDriver(gait).sample(CYCLES, rng)
    return plant.run(rec.t, rec.r).trajectory(), rec.phase


def periodic_response(plant, gait, cycles=8):
    """The plant's noise-free response to the periodic gait: last cycle, on the grid (Fourier order 40)."""
    t = H * np.arange(cycles * SAMPLES + 1)
    y = plant.executed(t, gait(t))
    last = slice(-SAMPLES - 1, -1)
    return FourierSeries.fit(t[last] % PERIOD, y[last], 40)(PSI)


def gain_error(G, exact, k=K_SHOWN):
    return float(np.max(np.abs(G[k] - exact[:, None])))


EXCITED = np.array([1, 3, 5])  # the harmonics of the x-extremal gait


def welch_h1(traj):
    """Cross-spectral H1 = S_uy / S_uu at the harmonics (Hann, 4-cycle segments, half overlap)."""
    u, y = traj.commanded, traj.r[:, traj.actuated_mask]
    fs, nper = 1 / H, 4 * SAMPLES
    out = np.empty((K_SHOWN.size, u.shape[1]), complex)
    for j in range(u.shape[1]):
        f, Suy = csd(u[:, j], y[:, j], fs=fs, nperseg=nper)
        _, Suu = welch(u[:, j], fs=fs, nperseg=nper)
        idx = [int(np.argmin(np.abs(f - k / PERIOD))) for k in K_SHOWN]
        out[:, j] = (Suy / Suu)[idx]
    # csd's convention is conj(U) Y, the response u -> y
    return out


def summary(values):
    v = np.asarray(values, dtype=float)
    return {"mean": float(v.mean()), "max": float(v.max()), "min": float(v.min())}


def section_gains(seeds):
    plant, gait = servo(), purcell_x_extremal_gait(0.5)
    variants = ("pairs_nominal", "pairs_observed", "time_series", "welch_h1")
    err = {v: {n: [] for n in (1, 2, 3)} for v in variants}
    err_excited = {v: {n: [] for n in (1, 2, 3)} for v in variants[:3]}
    err_cont = {n: [] for n in (1, 2, 3)}
    new_err = {v: {n: [] for n in (1, 2, 3)} for v in ("identity",) + variants[:3]}
    bumps = EllipseBumps(2, 10)
    exact = exact_discrete(K_SHOWN)
    for s in seeds:
        rng = np.random.default_rng(s)
        maps = {"pairs_nominal": CommandMap(2, use_series=False), "pairs_observed": CommandMap(2, use_series=False),
                "time_series": CommandMap(2)}
        u = np.random.default_rng(1000 + s).standard_normal((2, 10)) * 0.1
        new = lambda phi, u=u: (reciprocal_gait(2, [0, 1], 0.7)(phi)  # noqa: E731
                                + bumps.shapes(bumps.pack(u=u), np.ravel(phi)).reshape(np.shape(phi) + (2,)))
        truth = periodic_response(plant, new)
        h1 = []
        for n in (1, 2, 3):
            traj, phase = trial(plant, gait, rng)
            pair = observed_pair(traj, phase, gait)
            maps["pairs_nominal"].update(gait(PSI), pair.executed, executed_order=pair.order)
            maps["pairs_observed"].update(pair.commanded, pair.executed, executed_order=pair.order)
            maps["time_series"].update(pair.commanded, pair.executed, trajectory=traj, phase=pair.phase,
                                       executed_order=pair.order)
            for v, m in maps.items():
                err[v][n].append(gain_error(m.gain, exact))
                err_excited[v][n].append(gain_error(m.gain, exact_discrete(EXCITED), EXCITED))
                new_err[v][n].append(rms(m.predict(new(PSI)) - truth))
            new_err["identity"][n].append(rms(new(PSI) - truth))
            err_cont[n].append(float(np.max(np.abs(maps["time_series"].gain[K_SHOWN]
                                                   - exact_continuous(K_SHOWN)[:, None]))))
            h1.append(welch_h1(traj))
            err["welch_h1"][n].append(float(np.max(np.abs(np.mean(h1, axis=0) - exact[:, None]))))
    return {"gain_error_vs_discrete": {v: {str(n): summary(x) for n, x in d.items()} for v, d in err.items()},
            "gain_error_at_gait_harmonics_1_3_5": {v: {str(n): summary(x) for n, x in d.items()}
                                                   for v, d in err_excited.items()},
            "gain_error_vs_continuous_time_series": {str(n): summary(x) for n, x in err_cont.items()},
            "new_gait_rms_error": {v: {str(n): summary(x) for n, x in d.items()} for v, d in new_err.items()}}


def section_identity(seeds):
    plant, gait = KinematicPlant(PurcellSwimmer(3)), purcell_x_extremal_gait(0.5)
    out = {"series": {"is_identity": [], "max_dev": [], "change_vs_commanded": []},
           "pairs_nominal": {"is_identity": [], "max_dev": [], "change_vs_commanded": []}}
    bumps = EllipseBumps(2, 10)
    for s in seeds:
        rng = np.random.default_rng(s)
        m_series, m_pairs = CommandMap(2), CommandMap(2, use_series=False)
        for _ in range(3):
            traj, phase = trial(plant, gait, rng)
            pair = m_series.add_trial(traj, phase, gait)
            m_pairs.update(gait(PSI), pair.executed, executed_order=pair.order)
        cand = gait(PSI) + bumps.shapes(bumps.pack(u=rng.standard_normal((2, 10)) * 0.05), PSI)
        for name, m, now in (("series", m_series, pair.commanded), ("pairs_nominal", m_pairs, gait(PSI))):
            out[name]["is_identity"].append(bool(m.is_identity))
            out[name]["max_dev"].append(float(np.max(np.abs(m.gain - 1))))
            out[name]["change_vs_commanded"].append(rms(m.predict_change(now, pair.executed, cand) - cand))
    return {name: {"is_identity_all": all(d["is_identity"]), "max_abs_gain_minus_1": summary(d["max_dev"]),
                   "rms_predict_change_minus_commanded": summary(d["change_vs_commanded"])}
            for name, d in out.items()}


def section_rate_limited(seeds, truth_trials=6):
    plant = servo(MAX_RATE)
    scaled = lambda s: (lambda phi: s * purcell_x_extremal_gait(1.0)(phi))  # noqa: E731
    y = plant.executed(H * np.arange(6 * SAMPLES + 1), scaled(0.5)(H * np.arange(6 * SAMPLES + 1)))
    saturated = float(np.mean(np.abs(np.abs(np.diff(y[-SAMPLES:], axis=0)) / H - MAX_RATE) < 1e-9))
    bumps = EllipseBumps(2, 10)
    names = ("identity", "lti_scratch", "unmapped_change", "predict_change", "predict_change_full_gain")
    res = {size: {nm: [] for nm in names} for size in (0.005, 0.02)}
    for s in seeds:
        rng = np.random.default_rng(s)
        m = CommandMap(2)
        for scale in (0.4, 0.6, 0.5):
            traj, phase = trial(plant, scaled(scale), rng)
            pair = m.add_trial(traj, phase, scaled(scale))
        for size in res:
            u = rng.standard_normal((2, 10)) * size
            new = lambda phi, u=u: (scaled(0.5)(phi)  # noqa: E731
                                    + bumps.shapes(bumps.pack(u=u), np.ravel(phi)).reshape(np.shape(phi) + (2,)))
            c1 = new(PSI)
            truth = np.mean([observed_pair(*trial(plant, new, rng), new).executed for _ in range(truth_trials)], axis=0)
            cands = {"identity": c1, "lti_scratch": m.predict(c1),
                     "unmapped_change": pair.executed + (c1 - pair.commanded),
                     "predict_change": m.predict_change(pair.commanded, pair.executed, c1),
                     "predict_change_full_gain": pair.executed + m.apply(c1 - pair.commanded)}
            for nm, v in cands.items():
                res[size][nm].append(rms(ac(v) - ac(truth)))
    return {"max_rate": MAX_RATE, "saturated_fraction_of_cycle": saturated, "truth_trials": truth_trials,
            "rms_error_k_ge_1": {str(size): {nm: summary(v) for nm, v in d.items()} for size, d in res.items()}}


def section_pair_noise(seeds):
    plant, gait = servo(), purcell_x_extremal_gait(0.5)
    k = np.arange(N // 2 + 1)
    G = exact_discrete(k)[:, None]
    noise = {"nominal": {"k0": [], "k1_8": []}, "observed": {"k0": [], "k1_8": []}}
    for s in seeds:
        rng = np.random.default_rng(s)
        for _ in range(3):
            traj, phase = trial(plant, gait, rng)
            pair = observed_pair(traj, phase, gait)
            E = harmonics(pair.executed, axis=0)
            for name, c in (("nominal", gait(PSI)), ("observed", pair.commanded)):
                d = np.abs(E - G * harmonics(c, axis=0))
                noise[name]["k0"].append(float(np.sqrt(np.mean(d[0] ** 2))))
                noise[name]["k1_8"].append(float(np.sqrt(np.mean(d[1:9] ** 2))))
    return {name: {key: summary(v) for key, v in d.items()} for name, d in noise.items()}


def section_pipeline(seeds):
    plant, gait = servo(), purcell_x_extremal_gait(0.5)
    exact = exact_discrete(K_SHOWN)
    err, offset_err, pairs_err = [], [], {"observed": [], "nominal": [], "nominal_aligned_executed": []}
    for s in seeds:
        rng = np.random.default_rng(s)
        rec = NoisyGaitDriver(gait).sample(CYCLES, rng)
        traj = plant.run(rec.t, rec.r).trajectory()
        fitted = fit_models(traj)
        m = CommandMap(2)
        pair = m.add_trial(traj, fitted.phase, gait)
        err.append(gain_error(m.gain, exact))
        offset_err.append(float(np.abs(np.angle(np.mean(np.exp(1j * (rec.phase - pair.phase)))))))
        # gait pairs alone, at the gait's harmonics: set-points' average, nominal gait, and the nominal gait
        # with the offset found by aligning the *executed* gait (GaitEstimate.aligned_to, today's optimizer)
        _, off_exec = fitted.gait.aligned_to(gait)
        executed_aligned = fitted.gait.theta(PSI - off_exec)
        for name, c, e in (("observed", pair.commanded, pair.executed), ("nominal", gait(PSI), pair.executed),
                           ("nominal_aligned_executed", gait(PSI), executed_aligned)):
            pm = CommandMap(2, use_series=False).update(c, e, executed_order=pair.order)
            pairs_err[name].append(gain_error(pm.gain, exact_discrete(EXCITED), EXCITED))
    return {"gain_error_after_1_trial": summary(err), "phase_offset_error_rad": summary(offset_err),
            "pairs_only_gain_error_at_1_3_5": {k: summary(v) for k, v in pairs_err.items()}}


def section_cost():
    plant = ServoPlant(KinematicPlant(PurcellSwimmer(9)), time_constant=TAU)
    gait = serpenoid_gait(8)
    traj, phase = trial(plant, gait, np.random.default_rng(0))
    m = CommandMap(8)
    t0 = time.perf_counter()
    pair = m.add_trial(traj, phase, gait)
    t_update = time.perf_counter() - t0
    cands = gait(PSI) + 0.01 * np.random.default_rng(1).standard_normal((300, N, 8))
    t0 = time.perf_counter()
    m.predict_change(pair.commanded, pair.executed, cands)
    t_change = time.perf_counter() - t0
    return {"add_trial_9link_s": t_update, "predict_change_300_candidates_s": t_change,
            "gain_error_9link": gain_error(m.gain, exact_discrete(K_SHOWN))}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="seeds 0-1 (about 40 s)")
    args = parser.parse_args(argv)
    seeds = [0, 1] if args.quick else [0, 1, 2, 3, 4]
    t0 = time.perf_counter()
    results = {"benchmark": "command map (issue 12 item 2)", "command": COMMAND + (" --quick" if args.quick else ""),
               "seeds": seeds, "python": platform.python_version(), "numpy": np.__version__,
               "settings": {"tau": TAU, "period": PERIOD, "samples_per_cycle": SAMPLES, "cycles": CYCLES,
                            "n_phases": N, "eta": 0.025, "alpha": 0.05},
               "exact_discrete_minus_continuous": np.abs(exact_discrete(K_SHOWN) - exact_continuous(K_SHOWN)).tolist()}
    results["gains"] = section_gains(seeds)
    g = results["gains"]
    print("1. servo gain error max_{k=1..10} |G - exact discrete| (mean / max over seeds), after 1, 2, 3 trials")
    for v, d in g["gain_error_vs_discrete"].items():
        print(f"   {v:16s} " + "  ".join(f"{d[n]['mean']:.2e}/{d[n]['max']:.2e}" for n in ("1", "2", "3")))
    print("   at the gait's own harmonics 1, 3, 5:")
    for v, d in g["gain_error_at_gait_harmonics_1_3_5"].items():
        print(f"   {v:16s} " + "  ".join(f"{d[n]['mean']:.2e}/{d[n]['max']:.2e}" for n in ("1", "2", "3")))
    d = g["gain_error_vs_continuous_time_series"]
    print("   time_series vs continuous 1/(1+i w tau): " + "  ".join(f"{d[n]['mean']:.3f}" for n in ("1", "2", "3")))
    print("2. new gait (reciprocal 0.7 + bumps): RMS error of predict (rad), after 1, 2, 3 trials")
    for v, d in g["new_gait_rms_error"].items():
        print(f"   {v:16s} " + "  ".join(f"{d[n]['mean']:.2e}/{d[n]['max']:.2e}" for n in ("1", "2", "3")))
    results["identity_plant"] = section_identity(seeds)
    print("3. identity plant after 3 trials")
    for name, d in results["identity_plant"].items():
        print(f"   {name:14s} is_identity {d['is_identity_all']}  max|G-1| {d['max_abs_gain_minus_1']['max']:.2e}  "
              f"RMS(predict_change - commanded) {d['rms_predict_change_minus_commanded']['mean']:.2e}"
              f"/{d['rms_predict_change_minus_commanded']['max']:.2e}")
    results["rate_limited"] = section_rate_limited(seeds)
    r = results["rate_limited"]
    print(f"4. rate-limited servo (max_rate {r['max_rate']}, saturated {100 * r['saturated_fraction_of_cycle']:.0f} % "
          f"of the cycle): RMS error k>=1 (rad) of a small bump change")
    for size, d in r["rms_error_k_ge_1"].items():
        print(f"   bumps {size}: " + "  ".join(f"{nm} {v['mean']:.4f}/{v['max']:.4f}" for nm, v in d.items()))
    results["pair_noise"] = section_pair_noise(seeds)
    print("5. RMS coefficient error of the executed estimate vs exact response of the commanded half")
    for name, d in results["pair_noise"].items():
        print(f"   {name:9s} k=0 {d['k0']['mean']:.4f}  k=1..8 {d['k1_8']['mean']:.5f} (max {d['k1_8']['max']:.5f})")
    results["pipeline"] = section_pipeline(seeds)
    p = results["pipeline"]
    print(f"6. fit_models + add_trial: gain error {p['gain_error_after_1_trial']['mean']:.2e}/"
          f"{p['gain_error_after_1_trial']['max']:.2e}, offset error {p['phase_offset_error_rad']['max']:.4f} rad")
    print("   gait pairs alone, error at harmonics 1, 3, 5: " + "  ".join(
        f"{k} {v['mean']:.3f}/{v['max']:.3f}" for k, v in p["pairs_only_gain_error_at_1_3_5"].items()))
    results["cost"] = section_cost()
    c = results["cost"]
    print(f"7. 9-link: add_trial {c['add_trial_9link_s']:.2f} s, predict_change of 300 candidates "
          f"{c['predict_change_300_candidates_s'] * 1e3:.1f} ms, gain error {c['gain_error_9link']:.1e}")
    results["wall_time_s"] = time.perf_counter() - t0
    save("command_map_quick" if args.quick else "command_map", results)
    return results


if __name__ == "__main__":
    main()
