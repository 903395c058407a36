"""One BLAS thread while geogait computes, so that results do not depend on the machine's thread count.

A multithreaded BLAS splits a matrix product or a least-squares solve over
threads and sums the pieces in an order that depends on their number; the
last bits of a fit then differ between a 1- and a 2-thread run, and the
comparisons downstream (accept or reject a trial, the nearest word of a
library, the best gait) turn those bits into different paths. geogait's
matrices are small (hundreds of rows of tens of regressors), so one thread
costs little (``benchmarks/optimizer_speed.py``).

The optimiser (``run``, ``tell``, ``step``), the model estimator, the command
line and :func:`geogait.experiments.run_experiment` compute inside
:func:`one_blas_thread`; a user's own code around them keeps its setting.
"""

from __future__ import annotations

__all__ = ["one_blas_thread"]


def one_blas_thread():
    """A context in which the BLAS uses one thread (nesting is harmless; the setting is restored on exit).

    Returns
    -------
    threadpoolctl.threadpool_limits
        A context manager.

    Examples
    --------
    >>> import numpy as np
    >>> from geogait.threads import one_blas_thread
    >>> with one_blas_thread():
    ...     x = np.linalg.lstsq(np.eye(3), np.ones(3), rcond=None)[0]
    >>> x.tolist()
    [1.0, 1.0, 1.0]
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")
