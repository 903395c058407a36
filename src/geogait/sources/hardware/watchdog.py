"""The watchdog of a hardware trial: the user's callbacks in a worker thread, timed by the injected clock.

A robot link can hang (a blocked socket, a serial read without timeout).
:class:`geogait.sources.hardware.source.HardwareTrialSource` runs every
callback through :class:`_Worker` and waits for it with :func:`_wait_watched`,
which gives up (``_Stop("timeout")``) once the call has blocked ``timeout``
seconds of the source's clock. Internal to the hardware source.
"""

from __future__ import annotations

import concurrent.futures
import queue
import threading

__all__ = ["WATCHDOG_GRACE", "WATCHDOG_SLICES"]

#: Real seconds the watchdog first waits for a callback before it starts to advance the
#: injected clock with ``sleep``: a callback that returns within it never costs host-clock
#: time in the watchdog, so simulated-clock trials stay deterministic.
WATCHDOG_GRACE = 0.2
#: Slices of the timeout in which the watchdog polls a slow callback (each ``sleep`` is
#: ``timeout / WATCHDOG_SLICES``).
WATCHDOG_SLICES = 20


class _Stop(Exception):
    """Internal: leave the streaming loop for ``reason``."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


class _Worker:
    """One daemon thread that runs the user's callbacks in turn (a daemon: a hung call never
    keeps the interpreter from exiting)."""

    def __init__(self):
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._loop, name="geogait-robot-callbacks", daemon=True)
        self._thread.start()

    def _loop(self):
        while True:
            item = self._queue.get()
            if item is None:
                return
            fut, fn, args = item
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                fut.set_result(fn(*args))
            except BaseException as exc:  # KeyboardInterrupt too: handed back to the caller
                fut.set_exception(exc)

    def submit(self, fn, *args) -> concurrent.futures.Future:
        fut: concurrent.futures.Future = concurrent.futures.Future()
        self._queue.put((fut, fn, args))
        return fut

    def close(self):
        self._queue.put(None)


def _wait_watched(fut: concurrent.futures.Future, name: str, timeout: float, clock, sleep):
    """The callback's result, or _Stop("timeout") once it blocked ``timeout`` s of ``clock``."""
    start = clock()
    concurrent.futures.wait([fut], timeout=min(WATCHDOG_GRACE, timeout))
    while not fut.done():
        if clock() - start >= timeout * (1 - 1e-9):  # (rounding of a simulated clock's sums)
            raise _Stop("timeout", f"{name} did not return within the timeout of {timeout:g} s; the "
                                   f"call is abandoned (a Python thread cannot be killed) and nothing "
                                   f"more is sent")
        sleep(timeout / WATCHDOG_SLICES)  # fixed slices: at most one slice late, never a Zeno loop
        concurrent.futures.wait([fut], timeout=0.01)
    return fut.result()
