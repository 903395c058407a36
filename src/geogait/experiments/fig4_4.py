"""Fig. 4.4: the paddle boat's x and y connection vector fields, their extremal gaits, and Gamma and Delta over epsilon.

The one-segment paddle boat of §4.2.3 (:class:`~geogait.systems.PaddleBoat`)
in the Stokes limit. §4.2.4.2's goal functionals are ``∫ xi^x dt`` and
``∫ xi^y dt`` (body-frame velocity integrals), i.e. ``∮ A^x dr`` and
``∮ A^y dr``; by Stokes' theorem they equal the enclosed integral of
``dA^x`` and ``dA^y`` exactly, so each extremal gait is the zero level set
of that exterior derivative around its sign-definite region (``part="dA"``).
Both regions are diamonds ``|r - c|_1 <= pi``: the y region centred on the
shape origin (paddles across the body), the x region on ``(pi/2, pi/2)``
(paddles along the body axis, one pointing back and one forward). The
Gamma and Delta columns run each extremal gait (the loop at uniform speed
along its length, :func:`loop_gait`) on the inertial boat
(:mod:`geogait.experiments._perturbed`, x and y components as in the
thesis). ``quick``: 61-point grids, 3 values of epsilon, one 15-cycle trial;
``full``: 201-point grids, 25 values, 8 trials of 30 cycles.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from geogait.geometry import extremal_gait, slice_fields
from geogait.geometry.plots import plot_connection_field, plot_curvature
from geogait.systems import PaddleBoat, cycle_motion
from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, write_outputs
from geogait.experiments._perturbed import EPSILON_DECADES, EPSILON_LABEL, GAIT_PERIOD, summarise, sweep


class LoopGait:
    """A closed loop of shapes (M, n) as a gait of phase: uniform speed along its length, linear in between.

    Parameters
    ----------
    shapes : array_like, shape (M, n)
        The loop's points in order (radians for the paddle boat's angles), its closing point not
        repeated; phase 0 is the first point.
    """

    def __init__(self, shapes):
        pts = np.asarray(shapes, dtype=float)
        closed = np.concatenate([pts, pts[:1]])
        length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
        self.knots, self.points = 2 * np.pi * length / length[-1], closed

    def __call__(self, phi):
        """The loop's shapes at phases ``phi``: phase is proportional to the length along the loop.

        Parameters
        ----------
        phi : array_like
            Phases, radians (taken modulo ``2 pi``).

        Returns
        -------
        numpy.ndarray, shape ``phi.shape + (n,)``
            The shapes at those phases.
        """
        phi = np.mod(np.asarray(phi, dtype=float), 2 * np.pi)
        return np.stack([np.interp(phi, self.knots, self.points[:, j]) for j in range(self.points.shape[1])], -1)


def loop_gait(shapes) -> LoopGait:
    """:class:`LoopGait` of a closed loop of shapes.

    Parameters
    ----------
    shapes : array_like, shape (M, n)
        The loop's points in order, its closing point not repeated.

    Returns
    -------
    LoopGait
        The loop run at uniform speed along its length, one cycle per ``2 pi`` of phase.
    """
    return LoopGait(shapes)

NAME = "fig4_4"
SIZES = {"quick": {"grid": 61, "epsilons": 3, "trials": 1, "cycles": 15},
         "full": {"grid": 201, "epsilons": 25, "trials": 8, "cycles": 30}}
#: The thesis's claims (§4.2.4.2): Delta of the extremised component above DELTA_THRESHOLD over REGIME,
#: and Gamma above GAMMA_FLOOR for every epsilon > 1, both models.
REGIME, DELTA_THRESHOLD, GAMMA_FLOOR = (10 ** -0.5, 10 ** 1.5), 0.15, 0.1
#: Centre of each coordinate's sign-definite region of dA (shape radians), and the margin of the
#: grid beyond the region's reach (|r - centre|_1 <= pi).
CENTRES = {"x": (np.pi / 2, np.pi / 2), "y": (0.0, 0.0)}
MARGIN = 0.3


def _extremal_row(boat, axes_row, index, comp, centre, grid):
    """One component's extremal gait (component index ``index``): its figures and shapes, and its field plots.

    Plots ``A^comp`` and ``dA^comp`` with the gait on ``axes_row[0]`` and ``axes_row[1]``.
    """
    half = np.pi + MARGIN
    fields = slice_fields(boat, extent=(centre[0] - half, centre[0] + half),
                          extent_v=(centre[1] - half, centre[1] + half), n=grid)
    eg = extremal_gait(fields, comp, seed=centre, part="dA")
    shapes = fields.plane.points(eg.loop[:, 0], eg.loop[:, 1])
    motion = cycle_motion(boat, shapes)
    body_integral = float(np.sum(np.einsum("tj,tj->t", boat.connection(0.5 * (shapes + np.roll(shapes, -1, 0)))[:, index],
                                           np.roll(shapes, -1, 0) - shapes)))
    entry = {"centre": centre, "enclosed_dA": eg.enclosed, "body_velocity_integral": body_integral,
             "net_pose": motion.net, "length": float(motion.length),
             "vertices_l1_radius": float(np.abs(eg.loop - np.asarray(centre)).sum(axis=1).mean())}
    plot_connection_field(axes_row[0], fields, comp, gaits=[shapes])
    axes_row[0].set_title(f"A^{comp} with the {comp}-extremal gait (∮A^{comp} dr = {body_integral:.4f})")
    plot_curvature(axes_row[1], fields, comp, part="dA", gaits=[shapes])
    axes_row[1].set_title(f"dA^{comp}: zero level set")
    return entry, shapes


def _sweep_checks(summary, comp, eps) -> dict:
    """The thesis's claims on one extremal gait's sweep: Delta over REGIME, Gamma for epsilon > 1."""
    inside, above1 = (eps >= REGIME[0]) & (eps <= REGIME[1]), eps > 1.0
    c = ("x", "y").index(comp)
    delta = np.asarray(summary["delta"]["mean"])
    gs, gp = np.asarray(summary["gamma_s"]["mean"]), np.asarray(summary["gamma_p"]["mean"])
    return {
        "min_delta_in_regime": float(np.nanmin(delta[inside, c])) if inside.any() else None,
        "delta_above_threshold_over_regime": bool(inside.any() and np.nanmin(delta[inside, c]) > DELTA_THRESHOLD),
        "delta_other_component_in_regime": float(np.nanmean(delta[inside, 1 - c])) if inside.any() else None,
        "delta_this_component_in_regime": float(np.nanmean(delta[inside, c])) if inside.any() else None,
        "min_gamma_eps_above_1": {"stokes": float(np.nanmin(gs[above1, :2])) if above1.any() else None,
                                  "perturbed": float(np.nanmin(gp[above1, :2])) if above1.any() else None}}


def _plot_sweep(axes_row, comp, summary, eps):
    """Gamma (on ``axes_row[2]``) and Delta (on ``axes_row[3]``) of one extremal gait over epsilon."""
    delta = np.asarray(summary["delta"]["mean"])
    gs, gp = np.asarray(summary["gamma_s"]["mean"]), np.asarray(summary["gamma_p"]["mean"])
    for k, (label, colour) in enumerate((("x", "C0"), ("y", "C1"))):
        axes_row[2].plot(eps, gp[:, k], color=colour, lw=1.5, label=f"Gamma_p^{label}")
        axes_row[2].plot(eps, gs[:, k], color=colour, lw=1, ls="--", alpha=0.5, label=f"Gamma_s^{label}")
        sd = np.asarray(summary["delta"]["sd"])[:, k]
        axes_row[3].plot(eps, delta[:, k], color=colour, lw=1.5, label=f"Delta^{label}")
        axes_row[3].fill_between(eps, delta[:, k] - sd, delta[:, k] + sd, color=colour, alpha=0.15)
    for ax in axes_row[2:]:
        ax.set_xscale("log")
        ax.axvspan(*REGIME, color="0.92", zorder=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_xlabel(EPSILON_LABEL)
    axes_row[2].set_ylim(-0.5, 1.05)
    axes_row[2].set_title(f"{comp}-extremal gait: Gamma (RMS)")
    axes_row[3].set_ylim(max(-1.0, float(np.nanmin(delta[:, :2])) - 0.05), 0.6)  # the JSON has every value
    axes_row[3].axhline(DELTA_THRESHOLD, color="k", ls=":", lw=0.8)
    axes_row[3].axhline(0.0, color="k", lw=0.5)
    axes_row[3].set_title(f"{comp}-extremal gait: Delta = Gamma_p - Gamma_s")


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """The paddle boat's fields and extremal gaits, and the epsilon sweep of those gaits; PNG + JSON.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``fig4_4.png`` and ``fig4_4.json``; created if missing.
        Finished runs are kept as JSON in ``<out_dir>/fig4_4_<size>_cache`` and reused by a later call
        with the same options, so an interrupted study resumes.
    seed : int, default 0
        Seed of the study: each task draws from its own stream, ``task_rng(seed, stream)`` (a child of
        ``numpy.random.SeedSequence(seed)``), so the figures do not depend on ``jobs`` or ``backend``.
    jobs : int, default 1
        Number of workers for the study's independent tasks (joblib's ``n_jobs``; ``-1`` is one
        per core); with 1 and no ``backend`` the tasks run one after another in this process.
    backend : str or None, default None
        How the tasks are run (:func:`geogait.experiments._common.parallel_map`): ``"loky"``,
        ``"multiprocessing"``, ``"threading"``, ``"sequential"``, ``"dask"`` or ``"ray"``; None is
        joblib's default, loky.

    Returns
    -------
    dict
        The figures written to ``fig4_4.json``, with the paths ``png`` and ``json`` and the wall time
        ``wall_time_s`` (seconds) added.

    Raises
    ------
    ValueError
        If ``size`` is not ``"quick"`` or ``"full"``,
        ``jobs`` is not a positive integer or -1, or ``backend`` is not one of the above;
        or a cache file holds a run of other options (delete it or choose another ``out_dir``).
    """
    check_size(size)
    started = time.perf_counter()
    boat = PaddleBoat(1)
    spec = SIZES[size]
    figures = {"grid_points": spec["grid"], "gaits": {}}
    fig, axes = new_figure(2, 4, figsize=(22, 10))
    loops = {}
    for row, (comp, centre) in enumerate(CENTRES.items()):
        figures["gaits"][comp], shapes = _extremal_row(boat, axes[row], row, comp, centre, spec["grid"])
        loops[f"{comp}-extremal"] = loop_gait(shapes)
    eps = np.logspace(*EPSILON_DECADES, spec["epsilons"])
    cells = sweep(loops, n_segments=1, epsilons=eps, trials=spec["trials"], cycles=spec["cycles"], seed=seed,
                  cache_dir=Path(out_dir) / f"{NAME}_{size}_cache", jobs=jobs, backend=backend)
    figures["epsilon"], figures["gait_period"] = eps.tolist(), GAIT_PERIOD
    figures["trials"], figures["cycles"] = spec["trials"], spec["cycles"]
    for row, comp in enumerate(CENTRES):
        summary = summarise(cells[f"{comp}-extremal"])
        figures["gaits"][comp]["sweep"] = summary
        figures["gaits"][comp]["checks"] = _sweep_checks(summary, comp, eps)
        _plot_sweep(axes[row], comp, summary, eps)
    fig.tight_layout()
    return write_outputs(NAME, figures, fig, out_dir, started=started)
