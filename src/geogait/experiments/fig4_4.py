"""Fig. 4.4 (left column): the paddle boat's x and y connection vector fields with their extremal gaits.

The one-segment paddle boat of §4.2.3 (:class:`~geogait.systems.PaddleBoat`)
in the Stokes limit. §4.2.4.2's goal functionals are ``∫ xi^x dt`` and
``∫ xi^y dt`` (body-frame velocity integrals), i.e. ``∮ A^x dr`` and
``∮ A^y dr``; by Stokes' theorem they equal the enclosed integral of
``dA^x`` and ``dA^y`` exactly, so each extremal gait is the zero level set
of that exterior derivative around its sign-definite region (``part="dA"``).
Both regions are diamonds ``|r - c|_1 <= pi``: the y region centred on the
shape origin (paddles across the body), the x region on ``(pi/2, pi/2)``
(paddles along the body axis, one pointing back and one forward). The
Gamma/Delta columns of the figure need the inertial boat (the perturbed-Stokes
study). ``quick``: 61-point grids; ``full``: 201.
"""

from __future__ import annotations

import time

import numpy as np

from ..geometry import extremal_gait, slice_fields
from ..geometry.plots import plot_connection_field, plot_curvature
from ..systems import PaddleBoat, cycle_motion
from ._common import DEFAULT_OUT, check_size, new_figure, write_outputs

NAME = "fig4_4"
SIZES = {"quick": {"grid": 61}, "full": {"grid": 201}}
#: Centre of each coordinate's sign-definite region of dA (shape radians), and the margin of the
#: grid beyond the region's reach (|r - centre|_1 <= pi).
CENTRES = {"x": (np.pi / 2, np.pi / 2), "y": (0.0, 0.0)}
MARGIN = 0.3


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    check_size(size)
    started = time.perf_counter()
    boat = PaddleBoat(1)
    figures = {"grid_points": SIZES[size]["grid"], "gaits": {}}
    fig, axes = new_figure(2, 2, figsize=(11, 10))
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
    fig.tight_layout()
    return write_outputs(NAME, figures, fig, out_dir, started=started)
