"""Alignment of gaits in phase: the constant offset between two phase estimates (thesis §2.6.2).

:func:`phase_offset` finds the constant ``c`` such that a reference gait at
``phase + c`` best matches samples; :meth:`geogait.phase.gait.GaitEstimate.aligned_to`
uses it to re-express an estimate in a reference gait's phase.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.optimize import minimize_scalar

from geogait.phase.gait_inputs import GaitError, GaitTypeError, _as_phase, _as_samples, _check_int

__all__ = ["phase_offset", "DEFAULT_GRID"]

#: Default number of candidate offsets of the coarse alignment search.
DEFAULT_GRID = 128


def phase_offset(reference: Callable, phase, r, *, grid: int = DEFAULT_GRID) -> float:
    """The constant phase offset ``c`` such that ``reference(phase + c)`` best matches ``r``.

    Minimises the mean squared mismatch ``J(c) = mean_n |r_n - reference(phase_n + c)|^2``:
    a coarse search over ``grid`` evenly spaced ``c`` in ``[0, 2 pi)``, then
    :func:`scipy.optimize.minimize_scalar` (bounded) within one grid step
    either side of the best candidate (the window may cross 0, as ``J`` is
    2 pi-periodic).

    Parameters
    ----------
    reference : callable
        A gait: maps phases (T,) to shapes (T, n) (a FourierSeries, a
        GaitEstimate, ...).
    phase : array_like (T,)
        Phases of the samples (radians; any offset, wrapped or unwrapped).
    r : array_like (T, n)
        Shapes at those phases (data, or another gait sampled on a grid).
    grid : int
        Number of candidate offsets of the coarse search (default 128, at
        least 8). It must resolve the gait's highest important harmonic.

    Returns
    -------
    float
        ``c`` wrapped to ``[-pi, pi)``. A phase estimate ``phase`` is turned
        into the reference's phase by ``phase + c``.
    """
    where = "phase_offset"
    if not callable(reference):
        raise GaitTypeError(f"{where}: reference must be a callable of phase, got "
                        f"{type(reference).__name__}")
    grid = _check_int("grid", grid, where, minimum=8)
    phase = _as_phase(phase, where)
    r = _as_samples("r", r, phase.size, where)
    probe = np.asarray(reference(phase[:2]), dtype=float)
    if probe.shape != (min(2, phase.size), r.shape[1]):
        raise GaitError(f"{where}: reference(phi) must map phases (T,) to shapes (T, "
                         f"{r.shape[1]}) like r; for 2 phases it gave shape {probe.shape}")

    def cost(c):
        return float(np.mean((np.asarray(reference(phase + c), dtype=float) - r) ** 2))

    candidates = 2 * np.pi * np.arange(grid) / grid
    costs = np.array([cost(c) for c in candidates])
    if not np.all(np.isfinite(costs)):
        raise GaitError(f"{where}: the reference gait gives NaN or inf values")
    best = candidates[int(np.argmin(costs))]
    step = 2 * np.pi / grid
    res = minimize_scalar(cost, bounds=(best - step, best + step), method="bounded",
                          options={"xatol": 1e-9})
    c = float(res.x) if res.fun <= costs.min() else float(best)
    return float(np.mod(c + np.pi, 2 * np.pi) - np.pi)
