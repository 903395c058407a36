"""Fig. 4.5: the symmetric flap on paddle boats with 1, 2 and 3 segments per paddle, over six decades of epsilon.

Shape dimension 2, 4 and 6; every joint of paddle 0 at ``(pi / N) sin phi`` and of paddle 1 at
``-(pi / N) sin phi`` (N segments), so each paddle's joint angles sum to a sinusoid of amplitude pi
(the thesis's caption). The sweep and the scores are :mod:`geogait.experiments._perturbed`'s; the
figure shows Gamma_s and Gamma_p of the x component (left) and Delta_x (right) per boat.
"""

from __future__ import annotations

import time
from functools import partial
from pathlib import Path

import numpy as np

from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, write_outputs
from geogait.experiments._perturbed import EPSILON_DECADES, EPSILON_LABEL, GAIT_PERIOD, summarise, sweep

NAME = "fig4_5"
SEGMENTS = (1, 2, 3)
SIZES = {"quick": {"epsilons": 3, "trials": 1, "cycles": 15},
         "full": {"epsilons": 25, "trials": 8, "cycles": 30}}
#: The perturbed-Stokes regime of the thesis's caption, where Delta is compared across the boats.
REGIME = (10 ** -0.5, 10 ** 1.5)
COLOURS = {1: "#7fb8e6", 2: "C0", 3: "C4"}


def symmetric_flap(phi, n_segments: int):
    """Paddle 0's joints at ``(pi / N) sin phi``, paddle 1's at minus that: (..., 2 N).

    Parameters
    ----------
    phi : array_like
        Phases, radians.
    n_segments : int
        Joints per paddle, ``N``.

    Returns
    -------
    numpy.ndarray, shape ``phi.shape + (2 N,)``
        Joint angles, radians: paddle 0's ``N`` joints, then paddle 1's.
    """
    s = (np.pi / n_segments) * np.sin(np.asarray(phi, dtype=float))[..., None]
    return np.concatenate([np.repeat(s, n_segments, axis=-1), -np.repeat(s, n_segments, axis=-1)], axis=-1)


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Sweep epsilon for the three boats; PNG + JSON (means, sds, peak Delta_x per boat).

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``fig4_5.png`` and ``fig4_5.json``; created if missing.
        Finished runs are kept as JSON in ``<out_dir>/fig4_5_<size>_cache`` and reused by a later call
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
        The figures written to ``fig4_5.json``, with the paths ``png`` and ``json`` and the wall time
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
    spec = SIZES[size]
    eps = np.logspace(*EPSILON_DECADES, spec["epsilons"])
    gaits = {f"{n} segment(s)": partial(symmetric_flap, n_segments=n) for n in SEGMENTS}
    cells = sweep(gaits, n_segments={f"{n} segment(s)": n for n in SEGMENTS}, epsilons=eps, trials=spec["trials"],
                  cycles=spec["cycles"], seed=seed, cache_dir=Path(out_dir) / f"{NAME}_{size}_cache", jobs=jobs,
                  backend=backend)
    figures = {"size": size, "epsilon": eps.tolist(), "gait_period": GAIT_PERIOD, "trials": spec["trials"],
               "cycles": spec["cycles"],
               "regime": list(REGIME), "boats": {}}
    fig, (ax_g, ax_d) = new_figure(1, 2, figsize=(13, 4.8))
    inside = (eps >= REGIME[0]) & (eps <= REGIME[1])
    for n, (name, _) in zip(SEGMENTS, gaits.items()):
        summary = summarise(cells[name])
        dx = np.asarray(summary["delta"]["mean"])[:, 0]
        figures["boats"][name] = {**summary, "shape_dim": 2 * n, "peak_delta_x": float(np.nanmax(dx)),
                                  "epsilon_of_peak": float(eps[int(np.nanargmax(dx))]),
                                  "mean_delta_x_in_regime": float(np.nanmean(dx[inside])) if inside.any() else None}
        for key, style in (("gamma_p", dict(lw=1.5)), ("gamma_s", dict(lw=1, ls="--", alpha=0.6))):
            ax_g.plot(eps, np.asarray(summary[key]["mean"])[:, 0], color=COLOURS[n],
                      label=f"{key.replace('gamma_', 'Gamma_')}^x, {name}", **style)
        sd = np.asarray(summary["delta"]["sd"])[:, 0]
        ax_d.plot(eps, dx, color=COLOURS[n], lw=1.5, label=f"Delta^x, {name} (peak {np.nanmax(dx):.3f})")
        ax_d.fill_between(eps, dx - sd, dx + sd, color=COLOURS[n], alpha=0.15)
    peaks = [figures["boats"][f"{n} segment(s)"]["peak_delta_x"] for n in SEGMENTS]
    figures["peak_delta_x_grows_with_segments"] = bool(np.all(np.diff(peaks) > 0))
    for ax in (ax_g, ax_d):
        ax.set_xscale("log")
        ax.axvspan(*REGIME, color="0.9", zorder=0)
        ax.set_xlabel(EPSILON_LABEL)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    ax_g.set_ylim(-0.5, 1.05)
    ax_g.set_ylabel("Gamma^x (RMS)")
    ax_d.set_ylabel("Delta^x = Gamma_p^x - Gamma_s^x")
    ax_d.axhline(0.0, color="k", lw=0.5)
    ax_g.set_title("symmetric flap: boats with 1, 2, 3 segments per paddle")
    fig.tight_layout()
    return write_outputs(NAME, figures, fig, out_dir, started=started)
