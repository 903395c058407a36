"""Shared plumbing of the experiment modules: sizes, output files, JSON encoding.

Output files are written atomically through :mod:`geogait.data.fileio`, so an
interrupted reproduction never leaves a truncated PNG or JSON behind.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from geogait.data.fileio import to_jsonable, write_json
from geogait.viz.plotting import new_figure, save_figure  # noqa: F401  (new_figure: re-exported for the experiments)


def task_rng(seed: int, stream: int) -> np.random.Generator:
    """The random generator of task ``stream`` of a study seeded with ``seed``.

    It is child ``stream`` of ``numpy.random.SeedSequence(seed).spawn(...)``
    (the same state, built directly so a task needs only two integers):
    independent streams for the tasks, whatever their number, and the same
    streams in a worker process as in the parent.
    """
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(stream),)))

def cached_run(cache, task_key: dict, compute, who: str) -> dict:
    """``compute()``'s figures (a dict) with ``"task": task_key``, kept as JSON in ``cache`` (a path or None).

    A cache file is returned as it is if it was written for the same task;
    one of another task is refused (the study's options changed).
    """
    from geogait.data.fileio import read_json

    key = _to_jsonable(task_key)
    cache = None if cache is None else Path(cache)
    if cache is not None and cache.exists():
        saved = read_json(cache, what="study cache")
        if saved.get("task") != key:
            raise ValueError(f"{who}: {cache} holds a run of {saved.get('task')}, not {key}; "
                             "delete it or choose another out_dir")
        return saved
    out = {"task": key, **compute()}
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        write_json(cache, _to_jsonable(out), indent=None, nonfinite="null")
    return out


SIZES = ("quick", "full")
DEFAULT_OUT = Path("geogait-out") / "experiments"


def check_size(size: str) -> str:
    if size not in SIZES:
        raise ValueError(f"size must be one of {SIZES}, got {size!r}")
    return size


def _to_jsonable(obj):
    """Plain JSON types: arrays to lists, NumPy scalars to numbers, non-finite floats to ``None``.

    :func:`geogait.data.fileio.to_jsonable` with ``nonfinite="null"``, the
    convention of the experiments' figure files.
    """
    return to_jsonable(obj, nonfinite="null")


def write_outputs(name: str, figures: dict, fig, out_dir=DEFAULT_OUT, *, started: float | None = None) -> dict:
    """Save ``fig`` as ``<name>.png`` and ``figures`` as ``<name>.json``; return the figures.

    Adds ``png``, ``json`` and (when ``started`` is given) ``wall_time_s`` entries.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    png, js = out_dir / f"{name}.png", out_dir / f"{name}.json"
    save_figure(fig, png, dpi=110)
    figures = dict(figures)
    figures["png"], figures["json"] = str(png), str(js)
    if started is not None:
        figures["wall_time_s"] = time.perf_counter() - started
    write_json(js, figures, indent=2, nonfinite="null")  # NaN/inf become null, as before
    return figures


#: joblib backends parallel_map accepts; "dask" and "ray" need their optional packages
BACKENDS = ("loky", "multiprocessing", "threading", "sequential", "dask", "ray")


def parallel_map(func, items, *, jobs: int = 1, backend: str | None = None) -> list:
    """``[func(x) for x in items]``, in order, optionally in parallel through joblib.

    ``jobs`` is the number of workers (joblib's ``n_jobs``: ``-1`` means one
    per core). With ``jobs=1`` and no ``backend`` the items run one after
    another in this process. ``backend`` is one of :data:`BACKENDS`; ``None``
    means joblib's default, ``"loky"`` (worker processes on this machine).
    Each item should carry its own seed so results do not depend on
    scheduling, and ``func`` and the items must be picklable (joblib uses
    cloudpickle, so lambdas and closures are fine).

    ``backend="dask"`` (``pip install "geogait[dask]"``) runs the items as
    tasks on a Dask cluster, which is chosen in this order:

    1. the current ``distributed.Client``, if the caller made one (it is
       left open);
    2. otherwise the scheduler at Dask's ``scheduler-address`` setting,
       e.g. the environment variable ``DASK_SCHEDULER_ADDRESS=tcp://host:8786``
       (a client is connected for this call and closed afterwards; the
       cluster itself is left running; its workers need geogait installed);
    3. otherwise a ``LocalCluster`` of ``jobs`` worker processes with one
       thread each (``jobs=-1``: one per core), started for this call and
       shut down afterwards.

    On an existing cluster (1 or 2) every worker thread of the cluster is
    used and ``jobs`` has no effect; that is joblib's Dask backend.

    ``backend="ray"`` (``pip install "geogait[ray]"``) registers Ray's joblib
    backend (``ray.util.joblib.register_ray``) and runs on the Ray that is
    already initialised (left running), or else on the one ``ray.init()``
    finds: the cluster at the ``RAY_ADDRESS`` environment variable, or a
    local Ray; either is shut down (disconnected) after this call.

    Raises ``ValueError`` for an unknown ``backend`` or a bad ``jobs``, and
    ``ImportError`` (saying what to install) when the chosen backend's
    package is missing.
    """
    items = list(items)
    if backend is not None and backend not in BACKENDS:
        raise ValueError(f"parallel_map: unknown backend {backend!r}; choose one of {', '.join(BACKENDS)} "
                         "(or None for the default, loky)")
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or jobs == 0 or jobs < -1:
        raise ValueError(f"parallel_map: jobs must be a positive integer (workers) or -1 (one per core), "
                         f"got {jobs!r}")
    jobs = int(jobs)
    if jobs == 1 and backend is None:
        return [func(x) for x in items]
    if backend == "dask":
        return _dask_map(func, items, jobs)
    if backend == "ray":
        return _ray_map(func, items, jobs)
    from joblib import Parallel, delayed

    return Parallel(n_jobs=jobs, backend=backend)(delayed(func)(x) for x in items)


def _dask_map(func, items, jobs):
    try:
        import dask
        import distributed
    except ImportError as exc:
        raise ImportError('parallel_map: backend="dask" needs dask and distributed; '
                          'install them with: pip install "geogait[dask]"') from exc
    from joblib import Parallel, delayed, parallel_config

    opened = []  # what this call starts, closed in reverse order at the end
    try:
        try:
            client = distributed.Client.current()
        except ValueError:  # no current client
            address = dask.config.get("scheduler-address", None)
            if address:
                try:
                    client = distributed.Client(address, set_as_default=False)
                except (OSError, TimeoutError) as exc:
                    raise RuntimeError(f"parallel_map: could not connect to the Dask scheduler at {address!r} "
                                       "(Dask's scheduler-address setting, e.g. DASK_SCHEDULER_ADDRESS); "
                                       "is it running?") from exc
                opened.append(client)
            else:
                import logging

                workers = (os.cpu_count() or 1) if jobs == -1 else jobs
                cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                                   dashboard_address=None, silence_logs=logging.ERROR)
                opened.append(cluster)
                client = distributed.Client(cluster, set_as_default=False)
                opened.append(client)
        with parallel_config(backend="dask", client=client):
            return Parallel(n_jobs=jobs)(delayed(func)(x) for x in items)
    finally:
        for thing in reversed(opened):
            thing.close()


def _ray_map(func, items, jobs):
    try:
        import ray
        from ray.util.joblib import register_ray
    except ImportError as exc:
        raise ImportError('parallel_map: backend="ray" needs ray; install it with: pip install "geogait[ray]"') from exc
    from joblib import Parallel, delayed

    register_ray()
    started_here = not ray.is_initialized()
    try:
        return Parallel(n_jobs=jobs, backend="ray")(delayed(func)(x) for x in items)
    finally:
        if started_here and ray.is_initialized():
            ray.shutdown()
