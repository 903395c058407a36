"""Fig. 3.3 (middle): the two-slider swimmer's rotational connection vector field and its hand-selected gaits.

§3.4.2.1: each gait starts at the shape origin, runs out along one slider's
axis to radius ``rho``, sweeps at constant radius to the other axis and
returns to the origin along it; "clockwise gaits yield positive rotation".
The thesis does not give the three radii; we take :data:`RADII`. Each gait is
scored by exact reconstruction (net x, y, theta per cycle), and the figure
checks the thesis's sign rule. It does not hold for eq. 3.3 as printed
(:class:`~geogait.systems.TwoSliderSwimmer`): there ``dA^theta =
2 (r1^2 - r2^2) / (3 (r1^2 + r2^2 + 1/4)^2)`` is odd under swapping the
sliders, and a quarter-disc gait is symmetric under the swap, so it nets
no rotation at all (``clockwise_turns_positive`` is False; it translates
diagonally). The printed equation is probably garbled (a sign in its third
row would make the rotation field a vortex). ``quick``: a 41-point grid;
``full``: 121.
"""

from __future__ import annotations

import time

import numpy as np

from geogait.geometry import slice_fields
from geogait.geometry.plots import plot_connection_field, plot_curvature
from geogait.systems import TwoSliderSwimmer, cycle_motion
from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, write_outputs

NAME = "fig3_3"
SIZES = {"quick": {"grid": 41}, "full": {"grid": 121}}
#: Radii of the three quarter-disc gaits (ours: the thesis shows three, unnamed).
RADII = (0.5, 1.0, 1.5)
#: Half-width of the plotted shape region.
EXTENT = 2.0
SAMPLES_PER_UNIT = 400  # samples per unit of path length (exact reconstruction by midpoint chords)


def quarter_disc_gait(rho: float, clockwise: bool = True) -> np.ndarray:
    """Closed path (N, 2): origin -> along one axis to radius rho -> arc to the other axis -> origin.

    Clockwise: out along r2, arc to r1, back along r1.

    Parameters
    ----------
    rho : float
        Radius of the quarter disc, in the two-slider swimmer's shape (length) units.
    clockwise : bool, default True
        Run the path clockwise (as described above); False runs it backwards from the origin.

    Returns
    -------
    numpy.ndarray, shape (N, 2)
        Shapes ``(r1, r2)`` along the path, starting at the origin, about ``SAMPLES_PER_UNIT`` (400)
        per unit of path length; the closing point is not repeated.
    """
    m = int(SAMPLES_PER_UNIT * rho)
    s = np.linspace(0.0, 1.0, m, endpoint=False)
    arc = np.linspace(0.5 * np.pi, 0.0, int(SAMPLES_PER_UNIT * rho * np.pi / 2), endpoint=False)
    out = np.stack([np.zeros(m), rho * s], -1)
    sweep = rho * np.stack([np.cos(arc), np.sin(arc)], -1)
    back = np.stack([rho * (1 - s), np.zeros(m)], -1)
    path = np.vstack([out, sweep, back])
    return path if clockwise else np.vstack([path[:1], path[:0:-1]])


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Draw the figure; write fig3_3.png and fig3_3.json; return the figures.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``fig3_3.png`` and ``fig3_3.json``; created if missing.
    seed : int, default 0
        Accepted for the common experiment signature; not used (nothing here is random).
    jobs : int, default 1
        Accepted for the common experiment signature; not used (nothing here is worth parallelising).
    backend : str or None, default None
        Accepted for the common experiment signature; not used (nothing here is worth parallelising).

    Returns
    -------
    dict
        The figures written to ``fig3_3.json``, with the paths ``png`` and ``json`` and the wall time
        ``wall_time_s`` (seconds) added.

    Raises
    ------
    ValueError
        If ``size`` is not ``"quick"`` or ``"full"``.
    """
    check_size(size)
    started = time.perf_counter()
    system = TwoSliderSwimmer()
    fields = slice_fields(system, extent=EXTENT, n=SIZES[size]["grid"])
    gaits = [quarter_disc_gait(rho) for rho in RADII]
    nets = np.array([cycle_motion(system, g).net for g in gaits])
    nets_ccw = np.array([cycle_motion(system, quarter_disc_gait(rho, clockwise=False)).net for rho in RADII])
    figures = {
        "radii": RADII, "net_clockwise": nets, "net_counter_clockwise": nets_ccw,
        "rotation_clockwise": nets[:, 2],
        "clockwise_turns_positive": bool(np.all(nets[:, 2] > 0)),
        "rotation_grows_with_radius": bool(np.all(np.diff(np.abs(nets[:, 2])) > 0)),
        "grid_points": SIZES[size]["grid"],
    }
    fig, axes = new_figure(1, 2, figsize=(12, 5.4))
    labels = [f"rho = {r:g}: dtheta = {n[2]:+.3f}" for r, n in zip(RADII, nets)]
    plot_connection_field(axes[0], fields, "theta", gaits=gaits, labels=labels)
    axes[0].legend(fontsize=8, loc="lower left")
    axes[0].set_title("two-slider: rotational connection vector field A^theta")
    plot_curvature(axes[1], fields, "theta", gaits=gaits)
    axes[1].set_title("DA^theta (= dA^theta): odd under the slider swap, so these gaits net no turn")
    fig.tight_layout()
    return write_outputs(NAME, figures, fig, out_dir, started=started)
