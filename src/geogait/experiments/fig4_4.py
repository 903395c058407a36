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
    """A closed loop of shapes (M, n) as a gait of phase: uniform speed along its length, linear in between."""

    def __init__(self, shapes):
        pts = np.asarray(shapes, dtype=float)
        closed = np.concatenate([pts, pts[:1]])
        length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
        self.knots, self.points = 2 * np.pi * length / length[-1], closed

    def __call__(self, phi):
        phi = np.mod(np.asarray(phi, dtype=float), 2 * np.pi)
        return np.stack([np.interp(phi, self.knots, self.points[:, j]) for j in range(self.points.shape[1])], -1)


def loop_gait(shapes) -> LoopGait:
    """:class:`LoopGait` of a closed loop of shapes."""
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


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    check_size(size)
    started = time.perf_counter()
    boat = PaddleBoat(1)
    spec = SIZES[size]
    figures = {"grid_points": spec["grid"], "gaits": {}}
    fig, axes = new_figure(2, 4, figsize=(22, 10))
    loops = {}
    for row, (comp, centre) in enumerate(CENTRES.items()):
        half = np.pi + MARGIN
        fields = slice_fields(boat, extent=(centre[0] - half, centre[0] + half),
                              extent_v=(centre[1] - half, centre[1] + half), n=SIZES[size]["grid"])
        eg = extremal_gait(fields, comp, seed=centre, part="dA")
        shapes = fields.plane.points(eg.loop[:, 0], eg.loop[:, 1])
        motion = cycle_motion(boat, shapes)
        a = row
        body_integral = float(np.sum(np.einsum("tj,tj->t", boat.connection(0.5 * (shapes + np.roll(shapes, -1, 0)))[:, a],
                                               np.roll(shapes, -1, 0) - shapes)))
        figures["gaits"][comp] = {"centre": centre, "enclosed_dA": eg.enclosed, "body_velocity_integral": body_integral,
                                  "net_pose": motion.net, "length": float(motion.length),
                                  "vertices_l1_radius": float(np.abs(eg.loop - np.asarray(centre)).sum(axis=1).mean())}
        plot_connection_field(axes[row, 0], fields, comp, gaits=[shapes])
        axes[row, 0].set_title(f"A^{comp} with the {comp}-extremal gait (∮A^{comp} dr = {body_integral:.4f})")
        plot_curvature(axes[row, 1], fields, comp, part="dA", gaits=[shapes])
        axes[row, 1].set_title(f"dA^{comp}: zero level set")
        loops[f"{comp}-extremal"] = loop_gait(shapes)
    eps = np.logspace(*EPSILON_DECADES, spec["epsilons"])
    cells = sweep(loops, n_segments=1, epsilons=eps, trials=spec["trials"], cycles=spec["cycles"], seed=seed,
                  cache_dir=Path(out_dir) / f"{NAME}_{size}_cache", jobs=jobs, backend=backend)
    figures["epsilon"], figures["gait_period"] = eps.tolist(), GAIT_PERIOD
    figures["trials"], figures["cycles"] = spec["trials"], spec["cycles"]
    inside, above1 = (eps >= REGIME[0]) & (eps <= REGIME[1]), eps > 1.0
    for row, comp in enumerate(CENTRES):
        name = f"{comp}-extremal"
        summary = summarise(cells[name])
        c = ("x", "y").index(comp)
        delta = np.asarray(summary["delta"]["mean"])
        gs, gp = np.asarray(summary["gamma_s"]["mean"]), np.asarray(summary["gamma_p"]["mean"])
        figures["gaits"][comp]["sweep"] = summary
        figures["gaits"][comp]["checks"] = {
            "min_delta_in_regime": float(np.nanmin(delta[inside, c])) if inside.any() else None,
            "delta_above_threshold_over_regime": bool(inside.any() and np.nanmin(delta[inside, c]) > DELTA_THRESHOLD),
            "delta_other_component_in_regime": float(np.nanmean(delta[inside, 1 - c])) if inside.any() else None,
            "delta_this_component_in_regime": float(np.nanmean(delta[inside, c])) if inside.any() else None,
            "min_gamma_eps_above_1": {"stokes": float(np.nanmin(gs[above1, :2])) if above1.any() else None,
                                      "perturbed": float(np.nanmin(gp[above1, :2])) if above1.any() else None}}
        for k, (label, colour) in enumerate((("x", "C0"), ("y", "C1"))):
            axes[row, 2].plot(eps, gp[:, k], color=colour, lw=1.5, label=f"Gamma_p^{label}")
            axes[row, 2].plot(eps, gs[:, k], color=colour, lw=1, ls="--", alpha=0.5, label=f"Gamma_s^{label}")
            sd = np.asarray(summary["delta"]["sd"])[:, k]
            axes[row, 3].plot(eps, delta[:, k], color=colour, lw=1.5, label=f"Delta^{label}")
            axes[row, 3].fill_between(eps, delta[:, k] - sd, delta[:, k] + sd, color=colour, alpha=0.15)
        for ax in axes[row, 2:]:
            ax.set_xscale("log")
            ax.axvspan(*REGIME, color="0.92", zorder=0)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
            ax.set_xlabel(EPSILON_LABEL)
        axes[row, 2].set_ylim(-0.5, 1.05)
        axes[row, 2].set_title(f"{comp}-extremal gait: Gamma (RMS)")
        axes[row, 3].set_ylim(max(-1.0, float(np.nanmin(delta[:, :2])) - 0.05), 0.6)  # the JSON has every value
        axes[row, 3].axhline(DELTA_THRESHOLD, color="k", ls=":", lw=0.8)
        axes[row, 3].axhline(0.0, color="k", lw=0.5)
        axes[row, 3].set_title(f"{comp}-extremal gait: Delta = Gamma_p - Gamma_s")
    fig.tight_layout()
    return write_outputs(NAME, figures, fig, out_dir, started=started)
