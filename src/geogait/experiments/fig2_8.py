"""Fig. 2.8: one optimisation's gaits, projected on the principal components of its final gait.

One 9-link run from the reciprocal gait with joints 1 and 6 active (two
links in from each end, the thesis's highlighted start), 30 iterations of
30 cycles. Every iterate's gait (a closed curve in the 8-D shape space) is
projected on the first two principal components of the final gait, over
the projection of the x row of the true connection, ``A_x(r)`` restricted to
that plane (arrows, at shapes ``mean + u1 e1 + u2 e2``). The initial gait is
a line (reciprocal), later ones open into an ellipse. ``quick``: 4 iterations
of 10 cycles.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from geogait.systems import PurcellSwimmer
from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, write_outputs
from geogait.experiments._optim import parametrization_for, run_once

NAME = "fig2_8"
SIZES = {"quick": {"iterations": 4, "cycles": 10}, "full": {"iterations": 30, "cycles": 30}}


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Run the study; write fig2_8.png and fig2_8.json; return the figures.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``fig2_8.png`` and ``fig2_8.json``; created if missing.
        The finished run is kept as JSON in ``<out_dir>/fig2_8_<size>_runs`` and reused by a later
        call with the same options.
    seed : int, default 0
        Seed of the one optimisation run, whose random generator is ``task_rng(seed, 0)``
        (a child of ``numpy.random.SeedSequence(seed)``).
    jobs : int, default 1
        Accepted for the common experiment signature; not used (the study is one sequential optimisation).
    backend : str or None, default None
        Accepted for the common experiment signature; not used (the study is one sequential optimisation).

    Returns
    -------
    dict
        The figures written to ``fig2_8.json``, with the paths ``png`` and ``json`` and the wall time
        ``wall_time_s`` (seconds) added.

    Raises
    ------
    ValueError
        If ``size`` is not ``"quick"`` or ``"full"``;
        or a cache file holds a run of other options (delete it or choose another ``out_dir``).
    """
    check_size(size)
    started = time.perf_counter()
    cfg = SIZES[size]
    task = {"n_links": 9, "joints": [1, 6], "seed": seed, "stream": 0, "eta_mult": 1.0, **cfg,
            "cache": str(Path(out_dir) / f"{NAME}_{size}_runs" / f"run_s{seed}.json")}
    res = run_once(task)
    par = parametrization_for(9)
    phi = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    params = np.asarray(res["params"])
    curves = par.shapes(params, phi)  # (k, 200, 8)
    final = curves[-1]
    mean = final.mean(0)
    _, sv, vt = np.linalg.svd(final - mean, full_matrices=False)
    E = vt[:2]  # (2, 8)
    proj = (curves - mean) @ E.T  # (k, 200, 2)
    lim = 1.2 * np.abs(proj).max()
    u = np.linspace(-lim, lim, 15)
    U1, U2 = np.meshgrid(u, u)
    shapes = mean + U1[..., None] * E[0] + U2[..., None] * E[1]
    Ax = PurcellSwimmer(9).connection(shapes)[..., 0, :]  # (15, 15, 8)
    arrows = Ax @ E.T  # the x-connection's components along the plane
    fig, ax = new_figure(1, 1, figsize=(7, 6.5))
    ax.quiver(U1, U2, arrows[..., 0], arrows[..., 1], color="0.6", width=0.003)
    k = len(curves)
    for j, c in enumerate(proj):
        color = "k" if j in (0, k - 1) else (0.8, 0.2 * (1 - j / k), 0.2)
        ax.plot(*np.vstack([c, c[:1]]).T, color=color, lw=2 if j in (0, k - 1) else 0.8,
                ls="--" if j == 0 else "-",
                label="initial (reciprocal)" if j == 0 else ("final" if j == k - 1 else None))
    ax.set_aspect("equal")
    ax.set_xlabel("PC 1 of the final gait (rad)")
    ax.set_ylabel("PC 2 of the final gait (rad)")
    ax.set_title(f"{NAME}: gaits of one run over the x-connection (arrows)")
    ax.legend()
    fig.tight_layout()
    figures = {"seed": seed, "size": size, **cfg, "initial_joints": [1, 6],
               "final_pc_variance_fraction": (sv[:2] ** 2).sum() / (sv ** 2).sum(),
               "true_efficiency_per_iteration": res["true_efficiency"],
               "final_amplitude_per_joint_rad": np.ptp(final, axis=0) / 2, "units": "radians"}
    return write_outputs(NAME, figures, fig, out_dir, started=started)
