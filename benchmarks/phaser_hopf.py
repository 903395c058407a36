"""Benchmark: Phaser against the paper's algorithm on noisy Hopf oscillators (2 and 5 channels).

Run: ``python benchmarks/phaser_hopf.py`` (about 30 s) or ``--quick`` (fewer seeds and
conditions, ~8 s). Prints the figures and writes ``benchmarks/results/phaser_hopf[_quick].json``.

Data: the Hopf normal form ``dz = ((1 + i omega) z - |z|^2 z) dt + sigma dW`` (limit cycle of
radius 1, period 1, isotropic additive process noise ``sigma``; simulated by
:func:`geogait.experiments.fig2_2.simulate_hopf`, 100 samples per cycle), started on the cycle at a
random angle, one record of ``--cycles`` cycles per seed. For this oscillator with isotropic noise
the true asymptotic phase is the polar angle ``arg z`` of the noise-free state
(:func:`~geogait.experiments.fig2_2.hopf_true_phase`). Observations:

* **2 channels**: ``(Re z, Im z)``, each plus white measurement noise of s.d. ``noise``;
* **5 channels**: five phase-shifted quadratic read-outs ``u_k + 0.4 u_k^2`` with
  ``u_k = Re(z exp(-2 pi i k / 5))``, each plus measurement noise ``noise``, and channel 2 with
  extra noise of half its standard deviation (a bad sensor), as in ``tests/test_phase.py``.

Estimators, each scored by the circular RMS of (estimate - truth - best constant offset), radians:

* ``paper``: :func:`paper_phase`, the algorithm of Revzen & Guckenheimer, Phys. Rev. E 78:051907
  (2008) as the paper describes it, written here independently of :mod:`geogait.phase.phaser`;
* ``before``: ``Phaser(adaptive_highpass=False)`` (the full high-pass gain on every channel);
* ``after``: ``Phaser()`` (the default: the high-pass floor of
  :func:`geogait.phase.phaser._slow_band_floor`);
* ``no_highpass``: ``Phaser(highpass=None)``, which isolates what the high-pass costs (the
  diagnosis: on these records ``before`` minus ``no_highpass`` is the whole gap to the paper).

Also reported, for the noisy shape driver of eq. 2.18 (which the high-pass is for), the phase error
of ``before``, ``after`` and ``Phaser(highpass=None)`` against the driver's own phase (30 cycles,
Purcell 3-link and 9-link serpenoid gaits), so that closing the Hopf gap is seen not to cost the
driver its accuracy. The ratios are ``mean over seeds of Phaser's error / mean of the paper's``,
per condition, and their average over conditions.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.signal import hilbert  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from _results import save  # noqa: E402

from geogait.experiments.fig2_2 import circular_rms, hopf_true_phase, simulate_hopf  # noqa: E402
from geogait.phase.phaser import Phaser  # noqa: E402

TWO_PI = 2.0 * np.pi
#: order of the paper-algorithm corrections (the same as Phaser's default, for a like-for-like comparison)
PAPER_ORDER = 10
#: process noise sigma x measurement noise s.d. (state units) of the full run
CONDITIONS = [(0.1, 0.0), (0.1, 0.05), (0.3, 0.0), (0.3, 0.1), (0.2, 0.2)]
QUICK_CONDITIONS = [(0.1, 0.05), (0.3, 0.1)]
#: quadratic distortion and the bad sensor of the 5-channel read-out (tests/test_phase.py)
QUADRATIC, BAD_CHANNEL, BAD_NOISE = 0.4, 2, 0.5


# ---------------------------------------------------------------------------
# the paper's algorithm, as an independent reference
# ---------------------------------------------------------------------------

def _fourier_design(theta: np.ndarray, order: int) -> np.ndarray:
    k = np.arange(1, order + 1)
    return np.concatenate([np.ones((theta.size, 1)), np.cos(theta[:, None] * k), np.sin(theta[:, None] * k)],
                          axis=1)


def _rate_correction(thetas: list[np.ndarray], order: int, grid_size: int = 4096):
    """The paper's correction of one protophase: ``theta -> phi``, advancing uniformly in time.

    The protophase's rate ``d theta / dt`` (central differences, per sample)
    is fitted by least squares as a Fourier series ``f(theta)`` of order
    ``order`` in ``theta (mod 2 pi)``; on the cycle ``dt = d theta / f``, so
    ``phi(theta) = 2 pi int_0^theta ds / f(s) / int_0^{2 pi} ds / f(s)``
    (evaluated on a grid by the trapezoid rule, with ``f`` floored at 5 % of
    its mean so a noisy fit cannot divide by zero).
    """
    th = np.concatenate([t[1:-1] for t in thetas])
    rate = np.concatenate([(t[2:] - t[:-2]) / 2.0 for t in thetas])
    coef, *_ = np.linalg.lstsq(_fourier_design(np.mod(th, TWO_PI), order), rate, rcond=None)
    grid = np.linspace(0.0, TWO_PI, grid_size + 1)
    inverse_rate = 1.0 / np.maximum(_fourier_design(grid, order) @ coef, 0.05 * coef[0])
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (inverse_rate[1:] + inverse_rate[:-1]) * np.diff(grid))])
    cum *= TWO_PI / cum[-1]

    def apply(theta):
        turns = np.floor(theta / TWO_PI)
        return TWO_PI * turns + np.interp(theta - TWO_PI * turns, grid, cum)

    return apply


def _up_crossings(x: np.ndarray) -> np.ndarray:
    k = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    return k + x[k] / (x[k] - x[k + 1])


def _at(phi: np.ndarray, events: np.ndarray) -> np.ndarray:
    k = np.minimum(np.floor(events).astype(int), phi.shape[0] - 2)
    f = (events - k).reshape((-1,) + (1,) * (phi.ndim - 1))
    return (1 - f) * phi[k] + f * phi[k + 1]


def paper_phase(trials, order: int = PAPER_ORDER) -> list[np.ndarray]:
    """Phase of ``trials`` (list of (T_i, n) arrays) by the paper's algorithm, fitted and applied to them.

    Revzen & Guckenheimer (2008): z-score every channel (pooled over
    trials); protophase of each channel = unwrapped angle of its analytic
    signal (plain FFT Hilbert transform, :func:`scipy.signal.hilbert`, no
    edge treatment, no filtering); per channel the Fourier-series
    correction of :func:`_rate_correction`; align the channels' offsets at a
    Poincaré section (upward zero crossings of channel 0, unfiltered);
    combine the phasors ``(cos phi_c, sin phi_c)`` by an unweighted PCA and
    take the angle in the leading principal plane; correct that protophase
    once more the same way and set its zero at the section.
    """
    trials = [np.asarray(t, dtype=float).reshape(len(t), -1) for t in trials]
    pooled = np.concatenate(trials)
    zs = [(t - pooled.mean(axis=0)) / pooled.std(axis=0) for t in trials]
    n = zs[0].shape[1]
    thetas = [np.unwrap(np.angle(hilbert(z - z.mean(axis=0), axis=0)), axis=0) for z in zs]
    phis = [np.empty_like(t) for t in thetas]
    for c in range(n):
        correct = _rate_correction([t[:, c] for t in thetas], order)
        for phi, theta in zip(phis, thetas):
            phi[:, c] = correct(theta[:, c])
    events = [_up_crossings(z[:, 0]) for z in zs]
    offsets = np.angle(np.mean(np.exp(1j * np.concatenate([_at(p, e) for p, e in zip(phis, events)])), axis=0))
    phasors = [np.concatenate([np.cos(p - offsets), np.sin(p - offsets)], axis=1) for p in phis]
    allp = np.concatenate(phasors)
    centre = allp.mean(axis=0)
    _, _, vt = np.linalg.svd(allp - centre, full_matrices=False)
    projected = [(p - centre) @ vt[:2].T for p in phasors]
    psis = [np.unwrap(np.arctan2(q[:, 1], q[:, 0])) for q in projected]
    if sum(s[-1] - s[0] for s in psis) < 0:
        psis = [-s for s in psis]
    correct = _rate_correction(psis, order)
    final = [correct(s) for s in psis]
    zero = np.angle(np.mean(np.exp(1j * np.concatenate([_at(f, e) for f, e in zip(final, events)]))))
    return [f - zero for f in final]


# ---------------------------------------------------------------------------
# data
# ---------------------------------------------------------------------------

def hopf_records(n_channels: int, sigma: float, noise: float, seeds, cycles: float):
    """Observed records (list of (T, n)) and true phases (list of (T,)), one per seed.

    The trajectories of all seeds are simulated in one vectorised call with
    ``numpy.random.default_rng([n_channels, round(1000 sigma), round(1000
    noise), seed0])``, started on the unit circle at random angles.
    """
    seeds = list(seeds)
    rng = np.random.default_rng([n_channels, int(round(1000 * sigma)), int(round(1000 * noise)), seeds[0]])
    _, Z = simulate_hopf(len(seeds), cycles, rng, sigma=sigma, z0=np.exp(1j * rng.uniform(0, TWO_PI, len(seeds))))
    truth = [hopf_true_phase(Z[:, i]) for i in range(len(seeds))]
    records = []
    for i in range(len(seeds)):
        if n_channels == 2:
            x = np.column_stack([Z[:, i].real, Z[:, i].imag])
        else:
            u = (Z[:, i, None] * np.exp(-1j * TWO_PI * np.arange(n_channels) / n_channels)).real
            x = u + QUADRATIC * u**2
        x = x + noise * rng.standard_normal(x.shape)
        if n_channels > 2:
            x[:, BAD_CHANNEL] += BAD_NOISE * x[:, BAD_CHANNEL].std() * rng.standard_normal(x.shape[0])
        records.append(x)
    return records, truth


def errors(records, truth) -> dict:
    """Circular RMS phase errors (rad) of the three estimators on each record."""
    out = {"paper": [], "before": [], "after": [], "no_highpass": []}
    for x, true in zip(records, truth):
        out["paper"].append(circular_rms(paper_phase([x])[0], true)[0])
        out["before"].append(circular_rms(Phaser(adaptive_highpass=False).fit_phase(x), true)[0])
        out["after"].append(circular_rms(Phaser().fit_phase(x), true)[0])
        out["no_highpass"].append(circular_rms(Phaser(highpass=None).fit_phase(x), true)[0])
    return out


def driver_errors(seeds) -> dict:
    """Phase errors (rad) on the noisy shape driver (eq. 2.18), 30 cycles, per gait and seed."""
    from geogait.systems import NoisyGaitDriver, purcell_x_extremal_gait, serpenoid_gait

    out = {}
    for name, gait in (("purcell-3link", purcell_x_extremal_gait()), ("serpenoid-9link", serpenoid_gait(8))):
        rows = {"before": [], "after": [], "no_highpass": []}
        for seed in seeds:
            rec = NoisyGaitDriver(gait).sample(30, np.random.default_rng(seed))
            for key, phaser in (("before", Phaser(adaptive_highpass=False)), ("after", Phaser()),
                                ("no_highpass", Phaser(highpass=None))):
                rows[key].append(circular_rms(phaser.fit_phase(rec.r), rec.phase)[0])
        out[name] = {k: float(np.mean(v)) for k, v in rows.items()}
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer seeds and conditions")
    ap.add_argument("--seeds", type=int, default=None, help="seeds per condition (default 12, quick 6)")
    ap.add_argument("--cycles", type=float, default=60.0, help="cycles per record (default 60)")
    args = ap.parse_args(argv)
    n_seeds = args.seeds or (6 if args.quick else 12)
    conditions = QUICK_CONDITIONS if args.quick else CONDITIONS
    seeds = range(n_seeds)
    t0 = time.perf_counter()
    rows = []
    print(__doc__.splitlines()[0])
    print(f"  {n_seeds} seeds x {args.cycles:g} cycles x 100 samples; RMS phase error (rad), ratio to the paper")
    print(f"  {'ch':>2} {'sigma':>5} {'noise':>5} {'paper':>7} {'before':>7} {'after':>7} {'no-hp':>7} "
          f"{'before/paper':>12} {'after/paper':>11} {'no-hp/paper':>11}")
    for n_channels in (2, 5):
        for sigma, noise in conditions:
            records, truth = hopf_records(n_channels, sigma, noise, seeds, args.cycles)
            e = errors(records, truth)
            mean = {k: float(np.mean(v)) for k, v in e.items()}
            row = {"channels": n_channels, "sigma": sigma, "noise": noise, **{f"{k}_rms_rad": v for k, v in mean.items()},
                   "before_ratio": mean["before"] / mean["paper"], "after_ratio": mean["after"] / mean["paper"],
                   "no_highpass_ratio": mean["no_highpass"] / mean["paper"],
                   "after_not_worse_fraction": float(np.mean(np.array(e["after"]) <= np.array(e["paper"])))}
            rows.append(row)
            print(f"  {n_channels:>2} {sigma:>5.2f} {noise:>5.2f} {mean['paper']:>7.4f} {mean['before']:>7.4f} "
                  f"{mean['after']:>7.4f} {mean['no_highpass']:>7.4f} {row['before_ratio']:>12.3f} "
                  f"{row['after_ratio']:>11.3f} {row['no_highpass_ratio']:>11.3f}", flush=True)
    summary = {}
    for n_channels in (2, 5):
        sel = [r for r in rows if r["channels"] == n_channels]
        summary[f"{n_channels}ch_before_ratio"] = float(np.mean([r["before_ratio"] for r in sel]))
        summary[f"{n_channels}ch_after_ratio"] = float(np.mean([r["after_ratio"] for r in sel]))
        print(f"  {n_channels} channels, mean ratio over conditions: before {summary[f'{n_channels}ch_before_ratio']:.3f}, "
              f"after {summary[f'{n_channels}ch_after_ratio']:.3f}")
    driver = driver_errors(range(5, 5 + (2 if args.quick else 4)))
    print("  noisy shape driver (eq. 2.18), RMS phase error (rad): before / after / no high-pass")
    for name, d in driver.items():
        print(f"    {name:<16} {d['before']:.4f} / {d['after']:.4f} / {d['no_highpass']:.4f}")
    results = {
        "benchmark": __doc__.splitlines()[0],
        "command": "python benchmarks/phaser_hopf.py" + (" --quick" if args.quick else ""),
        "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
        "seeds": n_seeds, "cycles": args.cycles, "samples_per_cycle": 100, "paper_order": PAPER_ORDER,
        "units": "radians (circular RMS after removing one constant offset); ratios are Phaser / paper",
        "conditions": rows, "summary": summary, "shape_driver": driver,
        "elapsed_s": time.perf_counter() - t0,
    }
    save("phaser_hopf_quick" if args.quick else "phaser_hopf", results)
    return results


if __name__ == "__main__":
    main()
