"""Reproductions of the thesis's figures: one module per figure or study.

Every experiment module defines ``run(size="quick", *, out_dir=..., seed=0, jobs=1, backend=None)
-> dict`` that writes ``<name>.png`` and ``<name>.json`` into
``out_dir`` and returns the JSON's figures. ``size="quick"`` runs in seconds
(the test suite runs it); ``size="full"`` uses the thesis's trial counts.
Use :func:`run_experiment` to run one by name.
"""

from __future__ import annotations

import importlib

__all__ = ["EXPERIMENTS", "run_experiment"]

#: figure name -> module (imported only when run)
EXPERIMENTS: dict[str, str] = {
    "fig2_2": "geogait.experiments.fig2_2",
    "fig2_4": "geogait.experiments.fig2_4",
    "fig2_5": "geogait.experiments.fig2_5",
    "fig2_7": "geogait.experiments.fig2_7",
    "fig2_8": "geogait.experiments.fig2_8",
    "fig2_9": "geogait.experiments.fig2_9",
    "opt3link": "geogait.experiments.opt3link",
    "geometry3link": "geogait.experiments.geometry3link",
    "fig3_3": "geogait.experiments.fig3_3",
    "fig3_4": "geogait.experiments.fig3_4",
    "fig3_6": "geogait.experiments.fig3_6",
    "fig3_7": "geogait.experiments.fig3_7",
    "tree_branch": "geogait.experiments.tree_branch",
    "fig4_1": "geogait.experiments.fig4_1",
    "suds_gaits": "geogait.experiments.suds_gaits",
    "fig4_3": "geogait.experiments.fig4_3",
    "fig4_4": "geogait.experiments.fig4_4",
    "fig4_5": "geogait.experiments.fig4_5",
    "mujoco_swimmer": "geogait.experiments.mujoco_swimmer",
}


def run_experiment(name: str, size: str = "quick", **options) -> dict:
    """Run the experiment ``name`` (a key of :data:`EXPERIMENTS`) at ``size``.

    The experiment computes with one BLAS thread (:func:`geogait.threads.one_blas_thread`), so its numbers
    are the same for any thread count of the machine.

    Parameters
    ----------
    name : str
        A key of :data:`EXPERIMENTS`.
    size : {"quick", "full"}
        The quick size (seconds; the test suite runs it) or the thesis's trial counts.
    **options
        The experiment's ``run`` options: ``out_dir``, ``seed``, ``jobs``, ``backend``.

    Returns
    -------
    dict
        The figures the experiment wrote to its JSON.

    Raises
    ------
    InputError
        If ``name`` is not an experiment.
    UnknownOptionError
        If an option is not one of ``run``'s.
    """
    from geogait.errors import InputError, refuse_unknown
    from geogait.threads import one_blas_thread

    if name not in EXPERIMENTS:
        raise InputError(f"unknown experiment {name!r}; choose one of {sorted(EXPERIMENTS)}")
    refuse_unknown(f"run_experiment({name!r})", options, ("out_dir", "seed", "jobs", "backend"))
    module = importlib.import_module(EXPERIMENTS[name])
    with one_blas_thread():
        return module.run(size, **options)
