"""parallel_map: joblib worker processes, a Dask cluster, clear errors; parallel experiments equal serial ones."""

import json
import os
import re
import sys
from functools import partial

import pytest

from geogait.experiments import run_experiment
from geogait.experiments._common import BACKENDS, parallel_map


def square_and_pid(x):
    """Module level, so worker processes can unpickle it; which process ran the item is part of the answer."""
    return x * x, os.getpid()


#: Seconds a worker waits at the rendezvous before giving up: a guard against a hang (a second
#: worker that never starts), not part of what the tests check.
RENDEZVOUS_TIMEOUT = 300.0

_MET = set()  # per process: the rendezvous this process has already been to


def square_after_meeting(x, barrier, name):
    """``square_and_pid(x)``; the first item a process runs waits at ``barrier`` (two parties).

    With two workers this makes both take items (trivial items could otherwise
    all go to the worker that started first): the first worker is held on its
    first item until the second one has one too, whatever the load. Only a
    second worker that never comes breaks the barrier (after
    :data:`RENDEZVOUS_TIMEOUT`), and the test then fails with that error.
    ``name`` tells the tests' rendezvous apart in a worker that serves several.
    """
    if name not in _MET:
        _MET.add(name)
        barrier.wait()
    return square_and_pid(x)


@pytest.fixture
def meeting(request):
    """A partial of :func:`square_after_meeting` with a two-party barrier shared across processes."""
    import multiprocessing

    with multiprocessing.Manager() as manager:
        barrier = manager.Barrier(2, timeout=RENDEZVOUS_TIMEOUT)
        yield partial(square_after_meeting, barrier=barrier, name=request.node.nodeid)


ITEMS = list(range(8))
SQUARES = [x * x for x in ITEMS]


def test_serial_map_runs_here_in_order():
    out = parallel_map(square_and_pid, ITEMS)
    assert [v for v, _ in out] == SQUARES
    assert {pid for _, pid in out} == {os.getpid()}


@pytest.mark.slow
def test_loky_uses_two_worker_processes_and_keeps_order(meeting):
    out = parallel_map(meeting, ITEMS, jobs=2)
    assert [v for v, _ in out] == SQUARES
    pids = {pid for _, pid in out}
    assert os.getpid() not in pids
    assert len(pids) == 2


def test_unknown_backend_is_named_with_the_choices():
    with pytest.raises(ValueError, match=r"unknown backend 'daks'.*loky.*dask.*ray"):
        parallel_map(square_and_pid, ITEMS, jobs=2, backend="daks")


@pytest.mark.parametrize("jobs", [0, -2, 1.5, 2.0, True, "2", None])
def test_bad_jobs(jobs):
    with pytest.raises(ValueError, match="jobs must be"):
        parallel_map(square_and_pid, ITEMS, jobs=jobs)


@pytest.mark.slow
@pytest.mark.parametrize("backend, module, extra", [("dask", "distributed", "geogait[dask]"),
                                                     ("ray", "ray", "geogait[ray]")])
def test_missing_cluster_package_says_what_to_install(monkeypatch, backend, module, extra):
    monkeypatch.setitem(sys.modules, module, None)  # makes `import <module>` raise ImportError
    with pytest.raises(ImportError, match=f'backend="{backend}".*pip install "{re.escape(extra)}"'):
        parallel_map(square_and_pid, ITEMS, jobs=2, backend=backend)


class _FakeRay:
    """Stands in for ``ray`` (not installed here): ``register_ray`` registers a joblib backend named "ray"
    that, like Ray's, initialises Ray when it is configured; here it runs items in threads of this process."""

    def __init__(self, initialized):
        import types

        from joblib._parallel_backends import ThreadingBackend

        self.initialized, self.shutdowns = initialized, 0
        fake = self

        class Backend(ThreadingBackend):
            def configure(self, *args, **kwargs):
                fake.initialized = True
                return super().configure(*args, **kwargs)

        def register_ray():
            from joblib import register_parallel_backend

            register_parallel_backend("ray", Backend)

        self.module = types.ModuleType("ray")
        self.module.is_initialized = lambda: fake.initialized
        self.module.shutdown = self._shutdown
        self.util = types.ModuleType("ray.util")
        self.joblib = types.ModuleType("ray.util.joblib")
        self.joblib.register_ray = register_ray
        self.module.util, self.util.joblib = self.util, self.joblib

    def _shutdown(self):
        self.initialized, self.shutdowns = False, self.shutdowns + 1

    def install(self, monkeypatch):
        import joblib.parallel

        for name, mod in (("ray", self.module), ("ray.util", self.util), ("ray.util.joblib", self.joblib)):
            monkeypatch.setitem(sys.modules, name, mod)
        monkeypatch.setitem(joblib.parallel.BACKENDS, "ray", None)  # the registration is undone afterwards


@pytest.mark.parametrize("initialized", [False, True])
def test_ray_backend_is_registered_and_only_a_ray_started_here_is_shut_down(monkeypatch, initialized):
    ray = _FakeRay(initialized)
    ray.install(monkeypatch)
    out = parallel_map(square_and_pid, ITEMS, jobs=2, backend="ray")
    assert [v for v, _ in out] == SQUARES
    assert ray.shutdowns == (0 if initialized else 1)  # a Ray the caller started stays up


def test_backends_listed():
    assert {"loky", "dask", "ray"} <= set(BACKENDS)


# -- Dask -----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def dask_cluster():
    """A 2-process local Dask cluster (1 thread each) without a client; shut down after the module's tests."""
    distributed = pytest.importorskip("distributed")
    import logging

    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=logging.ERROR)
    yield cluster
    cluster.close()


def _worker_pids(cluster):
    import distributed

    with distributed.Client(cluster, set_as_default=False) as client:
        return set(client.run(os.getpid).values())


def _no_current_client():
    import distributed

    try:
        distributed.Client.current()
    except ValueError:
        return True
    return False


@pytest.mark.slow
def test_dask_starts_and_closes_its_own_local_cluster(meeting):
    pytest.importorskip("distributed")
    import dask

    with dask.config.set({"scheduler-address": None}):  # not a cluster from the environment
        out = parallel_map(meeting, ITEMS, jobs=2, backend="dask")
    assert [v for v, _ in out] == SQUARES  # same as the serial map, in order
    pids = {pid for _, pid in out}
    assert os.getpid() not in pids and len(pids) == 2  # jobs=2 worker processes
    assert _no_current_client()  # nothing left behind as the default client
    # the worker processes are gone (closed, not leaked): closing the LocalCluster joins (and so
    # reaps) its worker processes before parallel_map returns, so there is nothing to wait for
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)  # signal 0: only asks whether the process exists


@pytest.mark.slow
def test_dask_uses_the_scheduler_address_setting_and_leaves_the_cluster_running(dask_cluster):
    import dask

    workers = _worker_pids(dask_cluster)
    with dask.config.set({"scheduler-address": dask_cluster.scheduler_address}):
        out = parallel_map(square_and_pid, ITEMS, jobs=2, backend="dask")
    assert [v for v, _ in out] == SQUARES
    assert {pid for _, pid in out} <= workers  # ran on that cluster's workers, not on a new one
    assert _worker_pids(dask_cluster) == workers  # the cluster was not shut down
    assert _no_current_client()


@pytest.mark.slow
def test_dask_uses_the_current_client_and_leaves_it_open(dask_cluster):
    import distributed

    workers = _worker_pids(dask_cluster)
    with distributed.Client(dask_cluster) as client:
        out = parallel_map(square_and_pid, ITEMS, jobs=2, backend="dask")
        assert client.status == "running"
        assert client.submit(square_and_pid, 3).result()[0] == 9
    assert [v for v, _ in out] == SQUARES
    assert {pid for _, pid in out} <= workers


@pytest.mark.slow
def test_dask_unreachable_scheduler_is_a_clear_error():
    pytest.importorskip("distributed")
    import socket

    import dask

    with socket.socket() as s:  # a local port with nothing listening on it
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with dask.config.set({"scheduler-address": f"tcp://127.0.0.1:{port}",
                          "distributed.comm.timeouts.connect": "1s"}):
        with pytest.raises(RuntimeError, match=rf"could not connect to the Dask scheduler at 'tcp://127.0.0.1:{port}'"):
            parallel_map(square_and_pid, ITEMS, jobs=2, backend="dask")


# -- an experiment end to end ---------------------------------------------------------------------

_RUN_SPECIFIC = {"png", "json", "wall_time_s"}  # output paths and wall time differ between runs


def _numbers(path):
    data = json.loads(path.read_text())
    return {k: v for k, v in data.items() if k not in _RUN_SPECIFIC}


def _assert_same_numbers(a, b, where="figures"):
    """Same structure, same non-float values, floats equal to 1e-12 relative.

    Not bit-equal: loky limits each worker's BLAS to cpu_count // jobs threads,
    and OpenBLAS with another thread count rounds some reductions differently
    (seen: relative differences of 1e-15 in a 9-link mean). Anything scheduling
    could really change (seeds, order, which task gave which result) shows up
    far above 1e-12.
    """
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), where
        for k in a:
            _assert_same_numbers(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same_numbers(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert b == pytest.approx(a, rel=1e-12, abs=1e-300), where
    else:
        assert type(a) is type(b) and a == b, where


@pytest.mark.slow
def test_fig2_4_with_two_jobs_gives_the_serial_numbers(tmp_path):
    from threadpoolctl import threadpool_limits

    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    # the serial run with one BLAS thread, as loky gives each of 2 workers on 2 cores: a near-zero mean
    # (-2.4e-7) of the fits' errors otherwise differs by 1.5e-11 relative with 2 BLAS threads
    with threadpool_limits(limits=max(1, (os.cpu_count() or 2) // 2), user_api="blas"):
        run_experiment("fig2_4", "quick", out_dir=serial, jobs=1)
    run_experiment("fig2_4", "quick", out_dir=parallel, jobs=2)
    a, b = _numbers(serial / "fig2_4.json"), _numbers(parallel / "fig2_4.json")
    assert set(a["systems"]) == {"3-link", "9-link"}
    # the two systems differ, so a swap of the two tasks' results would be caught
    assert a["systems"]["3-link"]["held_out_gamma_abs"] != pytest.approx(a["systems"]["9-link"]["held_out_gamma_abs"])
    _assert_same_numbers(a, b)
