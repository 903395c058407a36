"""Benchmark: the measured reasons behind four design defaults of the phase-local models.

Run: ``python benchmarks/model_design.py`` (full size: seeds 0-7, 7 timing
repeats; about a minute on one core) or ``python benchmarks/model_design.py
--quick`` (seeds 3 and 0, 3 repeats; about 10 s). Prints the figures and
writes ``benchmarks/results/model_design.json`` (``model_design_quick.json``
for ``--quick``) with the command, seeds, settings and the load average at
the start and end (other processes may be running; only section 5 is a
timing). One core: the BLAS thread variables are set to 1 before NumPy loads.

Every section is one function, and reports mean, standard deviation (over
seeds), min and max; ratios are taken seed by seed (the same training and
test trials for both variants) and then summarised. Training trials use
seed ``s``, held-out trials seed ``TEST_SEED_OFFSET + s``; all trials come
from the noisy driver of eq. 2.18 with the thesis values (alpha = 0.05,
eta = 0.025, 100 samples per cycle) unless a section says otherwise.
Held-out errors are RMS over the samples of a separate 30-cycle trial, per
body-velocity component ``(v_x, v_y, omega)`` (body lengths per time
unit, rad per time unit), of ``fitted.connection.predict(fitted.phase_of(test),
test.r, test.rdot)`` against ``test.body_velocity`` (the prediction of
:func:`geogait.models.fitting.score_models`; phases of the test trial come from
the training Phaser), where ``fitted = fit_models(train,
connection=StokesConnectionModel(...))``.

1. Quadratic term bias (justifies ``quadratic=True`` by default for
   ``shape_dim <= QUADRATIC_MAX_SHAPE_DIM`` in :mod:`geogait.models.stokes`).
   3-link Purcell swimmer, ``purcell_x_extremal_gait()``; eta = 0.04, 0.02,
   0.01 with 30, 60, 120 cycles; the connection model fitted with the
   simulator's own ``rdot`` and ``A(r) rdot`` and with the *known* gait
   (the driver's reference and its stationary offset covariance), as in
   ``tests/test_models.py::test_connection_estimates_converge_to_analytic_values``,
   so phase and gait estimation errors and the O(dt^2) error of
   velocities differentiated from poses are kept out. Reported: RMS error
   over the model's 48 phases of the local ``A`` and ``dA/dr`` against
   ``system.connection(theta_m)`` and
   :func:`geogait.models.reference.connection_derivative`, and the fitted
   log-log rate (error ~ eta^rate). Without the quadratic term eq. 2.13
   keeps a bias in ``dA/dr`` that does not shrink with the noise.
2. Quadratic term on 9 links (justifies ``QUADRATIC_MAX_SHAPE_DIM = 4``:
   off by default for the 8 shape variables of the 9-link swimmer). Held-out
   errors with ``quadratic=True`` and ``False`` on ``PurcellSwimmer(9)``,
   ``serpenoid_gait(8)``, training on 30 and on 120 cycles: with 8 shape
   variables the 36 extra unknowns per phase cost variance that only
   enough data repays.
3. Neighbourhood radius (justifies ``DEFAULT_RADIUS_SCALE = 2`` in
   :mod:`geogait.models.local`). Held-out errors with ``radius_scale=2``
   and ``3`` on the 3-link (x-extremal gait) and 9-link (serpenoid) swimmers,
   30-cycle training: a wider neighbourhood fits a secant further from the
   local connection.
4. Fourier order (justifies ``order = n_phases // 4 = 12``). Held-out omega
   error on the 3-link x-extremal gait (harmonics up to 5) with ``order=8``
   against the default, 30-cycle training.
5. Structured vs generic prediction (meant to justify the einsum contractions of
   ``StokesConnectionModel.predict`` and ``StokesMetricModel.predict``):
   best of ``repeats`` wall-clock times (:func:`_results.timings`) of the
   structured predictions against the generic design-matrix product
   ``PhaseLocalModel.predict(model, ...)`` (same numbers; the max abs
   difference is reported) on the default models fitted to a 30-cycle
   9-link trial, for 528 candidate gaits x 128 phases x 8 shapes (the size
   of what the optimizer's gradient evaluates), with one phase grid shared by
   the candidates as :func:`geogait.optimize.predict.predict_cycle` passes it. The time of
   ``coefficients(phase)`` (Fourier evaluation and unpacking into named
   tensors, part of the structured path) is reported beside it, and the
   larger designs (quadratic connection; metric with its dM/dr block) are
   timed for context, since the generic product grows with the unknowns.

Previously documented figures (from docstrings, one run each) are kept in
``PREVIOUS`` and printed beside the measured ones.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, before NumPy loads its BLAS
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import platform
import sys
import time

import numpy as np
from _results import save, timings
import scipy

from geogait.models import ModelFitError, PhaseLocalModel, StokesConnectionModel, StokesMetricModel
from geogait.phase.gait import KnownGait
from geogait.models.reference import connection_derivative
from geogait.models.fitting import fit_models
from geogait.systems import (NoisyGaitDriver, PurcellSwimmer, purcell_x_extremal_gait, serpenoid_gait, simulate,
                             simulate_gait)

COMMAND = "python benchmarks/model_design.py"
FULL = {"seeds": list(range(8)), "repeats": 7}
QUICK = {"seeds": [3, 0], "repeats": 3}
TEST_SEED_OFFSET = 1000
TRAIN_CYCLES, TEST_CYCLES = 30, 30
COMPONENTS = ("v_x", "v_y", "omega")
# Section 1 (as in tests/test_models.py)
BIAS_ETAS = (0.04, 0.02, 0.01)
BIAS_CYCLES = (30, 60, 120)
TEST_SEED = 3  # the seed of test_connection_estimates_converge_to_analytic_values
# Section 5: the optimizer gradient's evaluation size
N_CANDIDATES, N_PHASES_EVAL = 528, 128

PREVIOUS = {
    "quadratic_bias": {"dA_rms_without": [0.0245, 0.0221, 0.0235], "dA_rms_with": [0.0044, 0.0014, 0.0007],
                       "dA_rate_with": 1.3},
    "quadratic_9link_vx_rms": {"30": {"with": 1.19e-3, "without": 0.68e-3},
                               "120": {"with": 0.37e-3, "without": 0.47e-3}},
    "radius": "radius_scale 3 gave 10-30 % larger held-out errors than 2 (3- and 9-link)",
    "order": "order 8: held-out RMS omega error 2.7x the default order's (3-link x-extremal)",
    "predict_s": {"connection": {"structured": 0.10, "generic": 0.33},
                  "metric": {"structured": 0.023, "generic": 0.13}},
}


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

def _stats(values) -> dict:
    """Mean, standard deviation over seeds (ddof 1), min, max (per column for 2-D input)."""
    v = np.asarray(values, dtype=float)
    v = v[np.all(np.isfinite(v), axis=tuple(range(1, v.ndim)))] if v.ndim > 1 else v[np.isfinite(v)]
    if len(v) == 0:
        return {"mean": None, "sd": None, "min": None, "max": None, "n": 0}
    sd = v.std(axis=0, ddof=1) if len(v) > 1 else np.zeros_like(v[0])
    return {"mean": v.mean(axis=0).tolist(), "sd": np.asarray(sd).tolist(), "min": v.min(axis=0).tolist(),
            "max": v.max(axis=0).tolist(), "n": int(len(v))}


def _fmt(s: dict, scale: float = 1.0, digits: int = 3) -> str:
    """'mean +- sd [min, max]' of a scalar _stats entry."""
    if not s["n"]:
        return "n/a (every fit failed)"
    return (f"{s['mean'] * scale:.{digits}f} +- {s['sd'] * scale:.{digits}f} "
            f"[{s['min'] * scale:.{digits}f}, {s['max'] * scale:.{digits}f}]")


def _column(s: dict, k: int) -> dict:
    """The k-th component of a per-component _stats entry, as a scalar _stats entry."""
    if not s["n"]:
        return s
    return {key: (val[k] if isinstance(val, list) else val) for key, val in s.items()}


def _swimmer(n_links: int):
    if n_links == 3:
        return PurcellSwimmer(3), purcell_x_extremal_gait(), "purcell_x_extremal_gait()"
    return PurcellSwimmer(n_links), serpenoid_gait(n_links - 1), f"serpenoid_gait({n_links - 1})"


def _trial(system, gait, cycles, seed):
    return simulate_gait(system, gait, cycles, np.random.default_rng(seed)).trajectory()


def _held_out_rms(train, test, connection) -> np.ndarray:
    """Per-component held-out RMS error (3,) of ``fit_models(train, connection=...)`` on ``test``.

    NaN when the fit fails (a degenerate regression is reported, never saved as a number).
    """
    try:
        fitted = fit_models(train, connection=connection)
    except ModelFitError as exc:
        print(f"    fit failed ({connection!r}): {exc}", file=sys.stderr)
        return np.full(3, np.nan)
    xi = fitted.connection.predict(fitted.phase_of(test), test.r, test.rdot)
    return np.sqrt(np.mean((xi - test.body_velocity) ** 2, axis=0))


def _compare(n_links, variants: dict, seeds, train_cycles=TRAIN_CYCLES) -> dict:
    """Held-out RMS errors (seeds, 3) of each named connection-model variant, same trials for all."""
    system, gait, _ = _swimmer(n_links)
    errs = {name: [] for name in variants}
    for s in seeds:
        train = _trial(system, gait, train_cycles, s)
        test = _trial(system, gait, TEST_CYCLES, TEST_SEED_OFFSET + s)
        for name, make in variants.items():
            errs[name].append(_held_out_rms(train, test, make()))
    return {name: np.array(e) for name, e in errs.items()}


# --------------------------------------------------------------------------
# 1. quadratic term bias
# --------------------------------------------------------------------------

def quadratic_bias(seeds) -> dict:
    """RMS error of A and dA/dr at the model phases vs eta, with and without the quadratic term (3-link)."""
    system, gait, gait_name = _swimmer(3)
    etas = np.array(BIAS_ETAS)
    err = {q: {"A": [], "dA": []} for q in (True, False)}
    for s in seeds:
        per = {q: {"A": [], "dA": []} for q in (True, False)}
        for eta, cycles in zip(etas, BIAS_CYCLES):
            driver = NoisyGaitDriver(gait, eta=eta)
            rec = driver.sample(cycles, np.random.default_rng(s))
            sim = simulate(system, rec.t, rec.r, phase=rec.phase)
            known = KnownGait(gait, driver.stationary_variance)
            for q in (True, False):
                cm = StokesConnectionModel(quadratic=q).fit_arrays(rec.phase, sim.r, sim.rdot, sim.body_velocity,
                                                                   known)
                th = gait(cm.info_.phases)
                per[q]["A"].append(np.sqrt(np.mean((cm.local_.A - system.connection(th)) ** 2)))
                per[q]["dA"].append(np.sqrt(np.mean((cm.local_.dA - connection_derivative(system, th)) ** 2)))
        for q in (True, False):
            for key in ("A", "dA"):
                err[q][key].append(per[q][key])
    out = {"system": "PurcellSwimmer(3)", "gait": gait_name, "etas": etas.tolist(), "cycles": list(BIAS_CYCLES),
           "fit": "StokesConnectionModel(quadratic=q).fit_arrays(driver phase, sim.r, sim.rdot, "
                  "sim.body_velocity, known gait)", "seeds": list(seeds)}
    dA_scale = float(np.abs(connection_derivative(system, gait(np.linspace(0, 2 * np.pi, 48, endpoint=False)))).max())
    out["max_abs_true_dA"] = dA_scale
    for q in (True, False):
        res = {}
        for key in ("A", "dA"):
            e = np.array(err[q][key])  # (seeds, etas)
            rates = [np.polyfit(np.log(etas), np.log(row), 1)[0] for row in e]
            res[key] = {"rms_per_seed": e.tolist(), "rms": _stats(e), "rate_per_seed": rates,
                        "rate": _stats(rates),
                        "rate_of_mean": float(np.polyfit(np.log(etas), np.log(e.mean(axis=0)), 1)[0])}
        out["with_quadratic" if q else "without_quadratic"] = res

    print(f"\n1. quadratic term bias: {out['system']}, {gait_name}, simulator's velocities, known gait, "
          f"{len(seeds)} seeds")
    print(f"   RMS error at the 48 model phases (max |true dA/dr| = {dA_scale:.3f})")
    prev = PREVIOUS["quadratic_bias"]
    for label, key, prev_vals in (("without", "without_quadratic", prev["dA_rms_without"]),
                                  ("with", "with_quadratic", prev["dA_rms_with"])):
        r = out[key]
        for what in ("A", "dA"):
            m, sd = r[what]["rms"]["mean"], r[what]["rms"]["sd"]
            cells = ", ".join(f"{a:.4f}+-{b:.4f}" for a, b in zip(m, sd))
            print(f"   {label:>7} quadratic, {what + ':':<3} eta {', '.join(map(str, BIAS_ETAS))}: {cells};  "
                  f"rate eta^{_fmt(r[what]['rate'], digits=2)} (of the mean: {r[what]['rate_of_mean']:.2f})")
        if TEST_SEED in seeds:  # the seed of tests/test_models.py, for a like-for-like comparison
            i = list(seeds).index(TEST_SEED)
            print(f"           seed {TEST_SEED} dA: {', '.join(f'{v:.4f}' for v in r['dA']['rms_per_seed'][i])}, "
                  f"rate eta^{r['dA']['rate_per_seed'][i]:.2f}")
        print(f"           previously documented dA: {', '.join(f'{v:.4f}' for v in prev_vals)}")
    print(f"   previously documented rate with the quadratic term: eta^{prev['dA_rate_with']}")
    return out


# --------------------------------------------------------------------------
# 2. quadratic term on 9 links
# --------------------------------------------------------------------------

def quadratic_9link(seeds) -> dict:
    """Held-out errors with quadratic True/False on the 9-link swimmer, trained on 30 and 120 cycles."""
    _, _, gait_name = _swimmer(9)
    out = {"system": "PurcellSwimmer(9)", "gait": gait_name, "test_cycles": TEST_CYCLES, "seeds": list(seeds),
           "by_train_cycles": {}}
    print(f"\n2. quadratic term on 9 links: {gait_name}, held-out RMS error on a {TEST_CYCLES}-cycle trial, "
          f"{len(seeds)} seeds (x 1e-3)")
    for cycles in (30, 120):
        e = _compare(9, {"with": lambda: StokesConnectionModel(quadratic=True),
                         "without": lambda: StokesConnectionModel(quadratic=False)}, seeds, cycles)
        ratio = e["with"] / e["without"]
        res = {"rms_with_per_seed": e["with"].tolist(), "rms_without_per_seed": e["without"].tolist(),
               "rms_with": _stats(e["with"]), "rms_without": _stats(e["without"]),
               "ratio_with_over_without": _stats(ratio),
               "with_better_seeds": [int(np.sum(ratio[:, k] < 1)) for k in range(3)]}
        out["by_train_cycles"][str(cycles)] = res
        prev = PREVIOUS["quadratic_9link_vx_rms"][str(cycles)]
        print(f"   train {cycles} cycles:")
        for k, comp in enumerate(COMPONENTS):
            print(f"     {comp:<5} with {_fmt(_column(res['rms_with'], k), 1e3)}, "
                  f"without {_fmt(_column(res['rms_without'], k), 1e3)}; with/without "
                  f"{_fmt(_column(res['ratio_with_over_without'], k), digits=2)} "
                  f"(with better in {res['with_better_seeds'][k]}/{len(seeds)} seeds)")
        print(f"     previously documented v_x: with {prev['with'] * 1e3:.2f}, without {prev['without'] * 1e3:.2f}")
    return out


# --------------------------------------------------------------------------
# 3. neighbourhood radius
# --------------------------------------------------------------------------

def neighbourhood_radius(seeds) -> dict:
    """Held-out errors with radius_scale 2 vs 3 on the 3- and 9-link swimmers (30-cycle training)."""
    out = {"train_cycles": TRAIN_CYCLES, "test_cycles": TEST_CYCLES, "seeds": list(seeds), "cases": {}}
    print(f"\n3. neighbourhood radius: radius_scale 2 vs 3, held-out RMS error, train {TRAIN_CYCLES} cycles, "
          f"{len(seeds)} seeds (x 1e-3)")
    for n_links in (3, 9):
        _, _, gait_name = _swimmer(n_links)
        e = _compare(n_links, {"2": lambda: StokesConnectionModel(radius_scale=2.0),
                               "3": lambda: StokesConnectionModel(radius_scale=3.0)}, seeds)
        ratio = e["3"] / e["2"]
        res = {"gait": gait_name, "rms_2_per_seed": e["2"].tolist(), "rms_3_per_seed": e["3"].tolist(),
               "rms_2": _stats(e["2"]), "rms_3": _stats(e["3"]), "ratio_3_over_2": _stats(ratio),
               "ratio_of_means_3_over_2": (np.nanmean(e["3"], axis=0) / np.nanmean(e["2"], axis=0)).tolist()}
        out["cases"][f"{n_links}-link"] = res
        print(f"   {n_links}-link, {gait_name}:")
        _print_comparison(res, ("rms_2", "r=2"), ("rms_3", "r=3"), ("ratio_3_over_2", "3/2"))
    print(f"   previously documented: {PREVIOUS['radius']}")
    return out


def _print_comparison(res, first, second, ratio):
    """One line per velocity component: two errors (x 1e-3) and their ratio; each argument is (key, label)."""
    for k, comp in enumerate(COMPONENTS):
        print(f"     {comp:<5} {first[1]} {_fmt(_column(res[first[0]], k), 1e3)}, "
              f"{second[1]} {_fmt(_column(res[second[0]], k), 1e3)}; "
              f"{ratio[1]} {_fmt(_column(res[ratio[0]], k), digits=2)}")


# --------------------------------------------------------------------------
# 4. Fourier order
# --------------------------------------------------------------------------

def fourier_order(seeds) -> dict:
    """Held-out errors on the 3-link x-extremal gait with order 8 vs the default order."""
    default_order = StokesConnectionModel().order
    e = _compare(3, {"default": lambda: StokesConnectionModel(), "8": lambda: StokesConnectionModel(order=8)}, seeds)
    ratio = e["8"] / e["default"]
    res = {"system": "PurcellSwimmer(3)", "gait": "purcell_x_extremal_gait()", "default_order": default_order,
           "train_cycles": TRAIN_CYCLES, "test_cycles": TEST_CYCLES, "seeds": list(seeds),
           "rms_default_per_seed": e["default"].tolist(), "rms_8_per_seed": e["8"].tolist(),
           "rms_default": _stats(e["default"]), "rms_8": _stats(e["8"]), "ratio_8_over_default": _stats(ratio),
           "ratio_of_means_8_over_default": (np.nanmean(e["8"], axis=0) / np.nanmean(e["default"], axis=0)).tolist()}
    print(f"\n4. Fourier order: 3-link x-extremal gait, order 8 vs default {default_order}, held-out RMS error, "
          f"train {TRAIN_CYCLES} cycles, {len(seeds)} seeds (x 1e-3)")
    _print_comparison(res, ("rms_default", "default"), ("rms_8", "order 8"), ("ratio_8_over_default", "8/default"))
    print(f"   previously documented: {PREVIOUS['order']}")
    return res


# --------------------------------------------------------------------------
# 5. structured vs generic prediction
# --------------------------------------------------------------------------

def _time_predict(model, phase, r, rdot, repeats) -> dict:
    structured = model.predict(phase, r, rdot)  # warm-up, and the numbers compared
    generic = PhaseLocalModel.predict(model, phase, r, rdot)
    t_s = timings(lambda: model.predict(phase, r, rdot), repeats)
    t_g = timings(lambda: PhaseLocalModel.predict(model, phase, r, rdot), repeats)
    # where the structured time goes: the named coefficient tensors (Fourier evaluation + unpacking)
    t_c = timings(lambda: model.coefficients(phase), repeats)
    return {"model": repr(model), "n_unknowns_per_phase": int(model.info_.n_unknowns),
            "structured_best_s": min(t_s), "structured_median_s": float(np.median(t_s)),
            "generic_best_s": min(t_g), "generic_median_s": float(np.median(t_g)),
            "coefficients_best_s": min(t_c),
            "speedup_best_generic_over_structured": min(t_g) / min(t_s),
            "max_abs_difference": float(np.max(np.abs(structured - generic))),
            "max_abs_value": float(np.max(np.abs(generic)))}


def prediction_speed(repeats: int, seed: int = 0) -> dict:
    """Time the einsum predictions against the generic design-matrix product on a fitted 9-link model.

    The default models (quadratic and dM/dr blocks off for 8 shape variables) are
    the ones the optimizer uses; the larger designs (quadratic connection, 117
    unknowns; metric with dM/dr, 333 unknowns, ridge 1e-6 as 30 cycles do not
    determine it) are timed for context, since the generic cost grows with the
    number of unknowns.
    """
    system, gait, gait_name = _swimmer(9)
    train = _trial(system, gait, TRAIN_CYCLES, seed)
    fitted = fit_models(train)
    rich = fit_models(train, connection=StokesConnectionModel(quadratic=True),
                      metric=StokesMetricModel(derivative=True, ridge=1e-6))
    rng = np.random.default_rng(seed)
    # as geogait.optimize.predict.predict_cycle calls it: one phase grid (N,), shared by every candidate (B, N, n)
    phase = np.linspace(0, 2 * np.pi, N_PHASES_EVAL, endpoint=False)
    n = system.shape_dim
    # candidate gaits: the fitted gait with random offsets (the timing does not depend on their size)
    r = fitted.gait.theta(phase) + 0.1 * rng.standard_normal((N_CANDIDATES, N_PHASES_EVAL, n))
    rdot = fitted.gait.theta_dot(phase) + 0.1 * rng.standard_normal((N_CANDIDATES, N_PHASES_EVAL, n))
    out = {"system": "PurcellSwimmer(9)", "gait": gait_name, "train_cycles": TRAIN_CYCLES, "seed": seed,
           "evaluation_shape": [N_CANDIDATES, N_PHASES_EVAL, n], "repeats": repeats}
    print(f"\n5. structured vs generic prediction: models fitted to a {TRAIN_CYCLES}-cycle 9-link trial, "
          f"{N_CANDIDATES} candidates x {N_PHASES_EVAL} phases x {n} shapes, best of {repeats}")
    cases = (("connection", fitted.connection, "default"), ("metric", fitted.metric, "default"),
             ("connection_quadratic", rich.connection, "context"), ("metric_derivative", rich.metric, "context"))
    for name, model, role in cases:
        res = dict(_time_predict(model, phase, r, rdot, repeats), role=role)
        out[name] = res
        prev = PREVIOUS["predict_s"].get(name)
        seen = f"; seen once: {prev['structured']} vs {prev['generic']} s" if prev else ""
        print(f"   {name:<20} ({res['n_unknowns_per_phase']:>3} unknowns/phase): structured best "
              f"{res['structured_best_s']:.3f} s (median {res['structured_median_s']:.3f}; of it coefficients() "
              f"{res['coefficients_best_s']:.3f}), generic best {res['generic_best_s']:.3f} s (median "
              f"{res['generic_median_s']:.3f}); generic/structured {res['speedup_best_generic_over_structured']:.2f}; "
              f"max |diff| {res['max_abs_difference']:.1e} (max |value| {res['max_abs_value']:.1e}){seen}")
    return out


# --------------------------------------------------------------------------

def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="seeds 3 and 0, 3 timing repeats (about 10 s)")
    args = parser.parse_args(argv)
    size = QUICK if args.quick else FULL
    seeds, repeats = size["seeds"], size["repeats"]
    load_start = os.getloadavg()
    t0 = time.perf_counter()
    print(f"model design benchmark ({'quick' if args.quick else 'full'}): seeds {seeds}, "
          f"test seeds {TEST_SEED_OFFSET} + seed, timing repeats {repeats}")
    print(f"load average (1, 5, 15 min) at start: {', '.join(f'{x:.2f}' for x in load_start)}")
    sections = {
        "quadratic_bias": quadratic_bias(seeds),
        "quadratic_9link": quadratic_9link(seeds),
        "neighbourhood_radius": neighbourhood_radius(seeds),
        "fourier_order": fourier_order(seeds),
        "prediction_speed": prediction_speed(repeats),
    }
    load_end = os.getloadavg()
    elapsed = time.perf_counter() - t0
    print(f"\nload average at end: {', '.join(f'{x:.2f}' for x in load_end)}; {elapsed:.0f} s in all")
    results = {
        "benchmark": "design choices of the phase-local models: quadratic term (3- and 9-link), neighbourhood "
                     "radius, Fourier order, structured vs generic prediction",
        "command": COMMAND + (" --quick" if args.quick else ""),
        "size": "quick" if args.quick else "full",
        "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
        "machine": platform.machine(), "cpu_count": os.cpu_count(), "threads": os.environ.get("OMP_NUM_THREADS"),
        "settings": {"seeds": seeds, "test_seed": f"{TEST_SEED_OFFSET} + seed", "repeats": repeats,
                     "train_cycles": TRAIN_CYCLES, "test_cycles": TEST_CYCLES,
                     "driver": "NoisyGaitDriver defaults (alpha 0.05, eta 0.025, 100 samples per cycle) unless "
                               "a section says otherwise",
                     "held_out_error": "RMS over test samples of fitted.connection.predict(fitted.phase_of(test), "
                                       "test.r, test.rdot) - test.body_velocity, per component (v_x, v_y, omega)",
                     "spread": "mean, sd (ddof 1) over seeds, min, max; ratios seed by seed"},
        "loadavg_1_5_15_start": list(load_start), "loadavg_1_5_15_end": list(load_end), "elapsed_s": elapsed,
        "previously_documented": PREVIOUS,
        "sections": sections,
    }
    save("model_design_quick" if args.quick else "model_design", results)
    return results


if __name__ == "__main__":
    main()
