"""The 3-link swimmer's geometry (thesis §2.2.1, Fig. 2.1; Hatton & Choset 2013): extremal and efficient strokes.

On the 3-link Purcell swimmer (drag ratio 2, DESIGN.md conventions):

* the minimum-perturbation frame over ``[-3, 3]^2``, and the x-extremal gait
  as the zero level set of ``DA^x`` in it, scored by exact reconstruction
  against the reference max-displacement stroke
  (:func:`~geogait.systems.purcell_x_extremal_gait`);
* the area integral of ``DA^x`` over that gait against its exact net x
  displacement, in the minimum-perturbation frame and in the middle-link frame;
* the efficiency-optimal smooth stroke (a 5-harmonic
  :class:`~geogait.optimize.parametrize.FourierStroke`, straight-swimming oracle)
  against the reference max-efficiency figure;
* the curvature a phase-local model fitted to noisy trials of the x-extremal
  gait implies along the gait, against the true curvature: the fraction of
  phases inside the 1.96 standard-error band.

``quick``: 81-point grids, 1 trial; ``full``: 201-point grids, 10 trials. 30
cycles per trial at the driver's defaults.
"""

from __future__ import annotations

import time

import numpy as np

from geogait.phase.gait import KnownGait
from geogait.geometry import curvature, extremal_gait, minimum_perturbation_frame, reframe_fields, slice_fields
from geogait.geometry.extremal import grid_integral
from geogait.geometry.data import model_curvature
from geogait.geometry.plots import plot_curvature, plot_model_curvature
from geogait.geometry.study import best_start_motion
from geogait.lie.core import se2_log
from geogait.models import StokesConnectionModel
from geogait.optimize.oracle import optimize_oracle
from geogait.optimize.parametrize import FourierStroke
from geogait.systems import NoisyGaitDriver, PurcellSwimmer, cycle_motion, purcell_x_extremal_gait, simulate
from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, task_rng, write_outputs

NAME = "geometry3link"
SIZES = {"quick": {"grid": 81, "trials": 1}, "full": {"grid": 201, "trials": 10}}
#: Half-width of the shape region analysed: holds the reference strokes (|r| < 2.5).
EXTENT = 3.0
#: Reference strokes of the 3-link swimmer (issue 13): the max-displacement stroke's net x per
#: cycle (purcell_x_extremal_gait, exact reconstruction) and the max-efficiency stroke's efficiency.
REFERENCE_DISPLACEMENT = 0.1035
REFERENCE_EFFICIENCY = 0.1109
#: Harmonics of the optimised smooth stroke, and the scale of the x-extremal gait it starts from.
STROKE_HARMONICS = 5
STROKE_START_SCALE = 0.8
TRIAL_CYCLES = 30
BAND = 1.96  # standard errors: a 95 % band


def _zero_level_set_gait(system, body, mp, fields):
    """The x-extremal gait (zero level set of DA^x, minimum-perturbation coordinates) and its area integrals.

    Returns its shapes from the best start, its net pose, the integrals of DA^x over it and the exact
    net x per frame, and their relative errors.
    """
    eg = extremal_gait(fields, "x")
    pts = fields.plane.points(eg.loop[:, 0], eg.loop[:, 1])
    k, pose = best_start_motion(system, pts, 0)
    pts = np.roll(pts, -k, axis=0)
    loop = pts[:, :2]
    g_body = cycle_motion(system, pts).net
    g_mp = mp.motion(g_body, pts[0])
    integral = {name: grid_integral(f.u, f.v, f.total[..., 0], loop)
                for name, f in (("minimum_perturbation", fields), ("body", body))}
    exact = {"minimum_perturbation": float(g_mp[0]), "body": float(g_body[0])}
    rel_error = {f: abs(integral[f] - exact[f]) / abs(exact[f]) for f in integral}
    return pts, pose, integral, exact, rel_error


def _efficient_stroke(system):
    """The efficiency-optimal smooth stroke on the model (the known connection and metric).

    Returns the optimiser's result, the stroke's shapes at 256 phases and its cycle motion.
    """
    par = FourierStroke(2, STROKE_HARMONICS)
    phi = 2 * np.pi * np.arange(256) / 256
    p0 = par.fit(phi, purcell_x_extremal_gait(STROKE_START_SCALE)(phi))
    res = optimize_oracle(system, par, p0, straight=True)
    stroke = par.shapes(res.x, phi)
    return res, stroke, cycle_motion(system, stroke)


def _data_curvature(system, trials, seed):
    """The data-driven curvature along the x-extremal gait, from ``trials`` noisy trials.

    Returns the gait, the fraction of phases inside the band per trial and component, and the
    first trial's (model curvature, true curvature) for the plot.
    """
    gait = purcell_x_extremal_gait()
    coverage, example = [], None
    for trial in range(trials):
        drv = NoisyGaitDriver(gait)
        rec = drv.sample(TRIAL_CYCLES, task_rng(seed, trial))
        sim = simulate(system, rec.t, rec.r, phase=rec.phase)
        model = StokesConnectionModel().fit(sim.trajectory(), rec.phase, KnownGait(gait, drv.stationary_variance))
        mc = model_curvature(model)
        true = curvature(system, mc.curvature.r).total
        inside = np.abs(mc.total[:, :, 0, 1] - true[:, :, 0, 1]) <= BAND * mc.total_se[:, :, 0, 1]
        coverage.append(inside.mean(axis=0))
        if example is None:
            example = (mc, true)
    return gait, np.array(coverage), example


def _figure(figures, body, fields, pts, gait, stroke, integral, exact, example, coverage):
    """The plot: DA^x in both frames with the gaits, the ratios to the reference strokes, the data curvature."""
    fig, axes = new_figure(2, 3, figsize=(15, 9))
    plot_curvature(axes[0, 0], body, "x", gaits=[pts, gait], labels=["zero-level-set gait", "reference"])
    axes[0, 0].set_title(f"DA^x, middle-link frame: integral {integral['body']:.4f} vs exact {exact['body']:.4f}")
    plot_curvature(axes[0, 1], fields, "x", gaits=[pts, stroke], labels=["x-extremal", "efficient stroke"])
    axes[0, 1].set_title(f"DA^x, min.-perturbation: integral {integral['minimum_perturbation']:.4f} "
                         f"vs exact {exact['minimum_perturbation']:.4f}")
    axes[0, 1].legend(fontsize=8, loc="lower right")
    ax = axes[0, 2]
    ax.bar(["x-extremal\nnet x", "efficient\nstroke gamma"],
           [figures["extremal_displacement_ratio"], figures["stroke_efficiency_ratio"]], color=["tab:red", "tab:green"])
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_ylim(0.9, 1.05)
    ax.set_title("against the reference strokes (exact reconstruction)")
    mc, true = example
    for a, name in enumerate(("x", "y", "theta")):
        plot_model_curvature(axes[1, a], mc, a, true=true, band=BAND)
        axes[1, a].set_title(f"DA^{name} along the gait from {TRIAL_CYCLES} noisy cycles "
                             f"({100 * coverage[0, a]:.0f} % in band)")
    fig.tight_layout()
    return fig


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Run the study; write geometry3link.png and geometry3link.json; return the figures.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``geometry3link.png`` and ``geometry3link.json``; created if missing.
    seed : int, default 0
        Seed of the noisy trials of the data-driven curvature: trial ``k`` draws from
        ``task_rng(seed, k)`` (a child of ``numpy.random.SeedSequence(seed)``).
    jobs : int, default 1
        Accepted for the common experiment signature; not used (the trials run one after another).
    backend : str or None, default None
        Accepted for the common experiment signature; not used (the trials run one after another).

    Returns
    -------
    dict
        The figures written to ``geometry3link.json``, with the paths ``png`` and ``json`` and the wall time
        ``wall_time_s`` (seconds) added.

    Raises
    ------
    ValueError
        If ``size`` is not ``"quick"`` or ``"full"``.
    """
    check_size(size)
    started = time.perf_counter()
    cfg = SIZES[size]
    system = PurcellSwimmer(3)
    body = slice_fields(system, extent=EXTENT, n=cfg["grid"])
    mp = minimum_perturbation_frame(system, extent=EXTENT)
    fields = reframe_fields(body, mp)
    pts, pose, integral, exact, rel_error = _zero_level_set_gait(system, body, mp, fields)
    res, stroke, stroke_motion = _efficient_stroke(system)
    gait, coverage, example = _data_curvature(system, cfg["trials"], seed)

    figures = {
        "extremal_net_pose": pose, "extremal_net_log": se2_log(pose),
        "extremal_displacement": float(pose[0]), "reference_displacement": REFERENCE_DISPLACEMENT,
        "extremal_displacement_ratio": float(pose[0] / REFERENCE_DISPLACEMENT),
        "curvature_integral": integral, "exact_net_x": exact, "curvature_integral_rel_error": rel_error,
        "stroke_efficiency": float(stroke_motion.efficiency), "stroke_net_pose": stroke_motion.net,
        "reference_efficiency": REFERENCE_EFFICIENCY,
        "stroke_efficiency_ratio": float(stroke_motion.efficiency / REFERENCE_EFFICIENCY),
        "stroke_params": res.x,
        "data_curvature_fraction_within_band": coverage, "band_standard_errors": BAND,
        "data_curvature_min_fraction": float(coverage.min()),
        "data_curvature_mean_fraction": coverage.mean(axis=0),
        "grid_points": cfg["grid"], "trials": cfg["trials"], "cycles_per_trial": TRIAL_CYCLES,
    }
    fig = _figure(figures, body, fields, pts, gait, stroke, integral, exact, example, coverage)
    return write_outputs(NAME, figures, fig, out_dir, started=started)
