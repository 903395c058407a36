"""Fig. 4.3: Stokes against perturbed-Stokes models of the one-segment paddle boat over six decades of epsilon.

Three gaits of §4.2.4.1 with paddle angles between -1 and 1 rad: "twist in place"
(``r0 = r1 = sin phi``), "symmetric flap" (``r0 = -r1 = sin phi``) and "circle, amplitude 1"
(``r0 = sin phi``, ``r1 = cos phi``). For each of :data:`N_EPSILON` log-spaced values of epsilon,
``trials`` noisy trials (:mod:`geogait.experiments._perturbed`: 30 training cycles and 10 held out
at full size); the figure shows the mean and standard deviation over trials of Delta (top) and of
Gamma_s (pale, dashed) and Gamma_p (saturated) per body-velocity component (bottom).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, write_outputs
from geogait.experiments._perturbed import COMPONENTS, EPSILON_DECADES, EPSILON_LABEL, GAIT_PERIOD, delta_run, summarise, sweep

NAME = "fig4_3"
N_EPSILON = 25
SIZES = {"quick": {"epsilons": 3, "trials": 1, "cycles": 15},
         "full": {"epsilons": N_EPSILON, "trials": 8, "cycles": 30}}
#: The thesis's claim: Delta above this over at least a decade of epsilon around 1, every gait and component.
DELTA_THRESHOLD = 0.05
COLOURS = {"x": "C0", "y": "C1", "theta": "C3"}


def twist(phi):
    """The "twist in place" gait: ``r0 = r1 = sin phi``.

    Parameters
    ----------
    phi : array_like
        Phases, radians.

    Returns
    -------
    numpy.ndarray, shape ``phi.shape + (2,)``
        Paddle angles ``(r0, r1)``, radians.
    """
    phi = np.asarray(phi, dtype=float)
    return np.stack([np.sin(phi), np.sin(phi)], axis=-1)


def flap(phi):
    """The "symmetric flap" gait: ``r0 = -r1 = sin phi``.

    Parameters
    ----------
    phi : array_like
        Phases, radians.

    Returns
    -------
    numpy.ndarray, shape ``phi.shape + (2,)``
        Paddle angles ``(r0, r1)``, radians.
    """
    phi = np.asarray(phi, dtype=float)
    return np.stack([np.sin(phi), -np.sin(phi)], axis=-1)


def circle(phi):
    """The "circle, amplitude 1" gait: ``r0 = sin phi``, ``r1 = cos phi``.

    Parameters
    ----------
    phi : array_like
        Phases, radians.

    Returns
    -------
    numpy.ndarray, shape ``phi.shape + (2,)``
        Paddle angles ``(r0, r1)``, radians.
    """
    phi = np.asarray(phi, dtype=float)
    return np.stack([np.sin(phi), np.cos(phi)], axis=-1)


GAITS = {"twist in place": twist, "symmetric flap": flap, "circle, amplitude 1": circle}


def plot_sweep(axes_delta, axes_gamma, epsilons, summary, title):
    """Delta above, Gamma_s and Gamma_p below, per component, mean +- sd over trials.

    Parameters
    ----------
    axes_delta : matplotlib.axes.Axes
        Axes for Delta.
    axes_gamma : matplotlib.axes.Axes
        Axes for Gamma_s and Gamma_p.
    epsilons : array_like, shape (E,)
        The values of epsilon swept (dimensionless; a log axis).
    summary : dict
        :func:`geogait.experiments._perturbed.summarise` of the gait's cells: ``mean`` and ``sd``
        (E, 3) per ``delta``, ``gamma_s`` and ``gamma_p``.
    title : str
        Title of the Delta axes.
    """
    for c, comp in enumerate(COMPONENTS):
        colour = COLOURS[comp]
        for key, ax, style in (("delta", axes_delta, dict(lw=1.5)), ("gamma_p", axes_gamma, dict(lw=1.5)),
                               ("gamma_s", axes_gamma, dict(lw=1, ls="--", alpha=0.5))):
            m = np.asarray(summary[key]["mean"])[:, c]
            s = np.asarray(summary[key]["sd"])[:, c]
            label = {"delta": f"Delta^{comp}", "gamma_p": f"Gamma_p^{comp}", "gamma_s": f"Gamma_s^{comp}"}[key]
            ax.plot(epsilons, m, color=colour, label=label, **style)
            ax.fill_between(epsilons, m - s, m + s, color=colour, alpha=0.12)
    for ax in (axes_delta, axes_gamma):
        ax.set_xscale("log")
        ax.grid(alpha=0.3)
    axes_delta.axhline(DELTA_THRESHOLD, color="k", lw=0.8, ls=":")
    axes_delta.axhline(0.0, color="k", lw=0.5)
    axes_gamma.set_ylim(-0.5, 1.05)
    axes_delta.set_title(title)
    axes_delta.set_ylabel("Delta = Gamma_p - Gamma_s")
    axes_gamma.set_ylabel("Gamma (RMS)")
    axes_gamma.set_xlabel(EPSILON_LABEL)
    axes_delta.legend(fontsize=7)
    axes_gamma.legend(fontsize=6, ncol=2)


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Sweep epsilon for the three gaits; PNG + JSON (means, sds, and the claim's checks).

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``fig4_3.png`` and ``fig4_3.json``; created if missing.
        Finished runs are kept as JSON in ``<out_dir>/fig4_3_<size>_cache`` and reused by a later call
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
        The figures written to ``fig4_3.json``, with the paths ``png`` and ``json`` and the wall time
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
    cells = sweep(GAITS, n_segments=1, epsilons=eps, trials=spec["trials"], cycles=spec["cycles"], seed=seed,
                  cache_dir=Path(out_dir) / f"{NAME}_{size}_cache", jobs=jobs, backend=backend)
    figures = {"size": size, "epsilon": eps.tolist(), "gait_period": GAIT_PERIOD, "trials": spec["trials"],
               "cycles": spec["cycles"],
               "delta_threshold": DELTA_THRESHOLD, "gaits": {}}
    fig, axes = new_figure(2, 3, figsize=(16, 8.5))
    for col, (name, _) in enumerate(GAITS.items()):
        summary = summarise(cells[name])
        checks = {}
        for c, comp in enumerate(COMPONENTS):
            dm = np.asarray(summary["delta"]["mean"])[:, c]
            run_ = delta_run(eps, dm, DELTA_THRESHOLD)
            checks[comp] = {"delta_run": run_, "decade_around_1": bool(run_["contains_around"] and run_["decades"] >= 1.0),
                            "peak_delta": float(np.nanmax(dm)), "epsilon_of_peak": float(eps[int(np.nanargmax(dm))]),
                            "gamma_s_smallest_eps": float(summary["gamma_s"]["mean"][0][c]),
                            "gamma_p_smallest_eps": float(summary["gamma_p"]["mean"][0][c])}
        figures["gaits"][name] = {**summary, "checks": checks}
        plot_sweep(axes[0, col], axes[1, col], eps, summary, name)
    fig.tight_layout()
    return write_outputs(NAME, figures, fig, out_dir, started=started)
