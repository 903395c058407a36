"""Suite-wide settings.

Under pytest-xdist (the README's test command runs ``-n auto``) each worker
keeps its BLAS to one thread, so that two workers on a 2-core machine do not
oversubscribe it. This is a speed setting only: no test depends on the
thread count. It must be set before NumPy loads its BLAS, hence here at import.
"""

import os

if os.environ.get("PYTEST_XDIST_WORKER"):
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")
