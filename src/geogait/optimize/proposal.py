"""A proposed gait: what :meth:`GaitOptimizer.ask` and :func:`geogait.propose` return.

A proposal is everything a user's own robot loop needs to run the next trial:
the gait's parameters, the gait itself as a function of phase, what the model
predicts it will achieve, and — when the robot's joint limits are known — the
set-point table to play, already clamped to the limits and repeatable (its
last row leads into its first within the rate limit).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

__all__ = ["Proposal"]


@dataclass(frozen=True, repr=False)
class Proposal:
    """The next gait to run.

    Parameters
    ----------
    params : ndarray, shape (n_params,)
        The gait's parameters in the optimiser's parametrization.
    gait : callable
        Phase in radians, shape ``(K,)`` -> joint angles, shape ``(K, n_joints)`` (radians).
    predicted : float or None
        The model's predicted objective of the gait (None before any model exists).
    times : ndarray, shape (n_rows,), or None
        Seconds of the set-point rows, when a table was made.
    setpoints : ndarray, shape (n_rows, n_joints), or None
        Joint set-points (radians) within the joint and rate limits, when the limits are known.
    iteration : int or None
        The optimiser's iteration this proposal is for (None for :func:`geogait.propose`).
    details : dict
        Anything else the proposer knows (step size, the predicted net motion per cycle, notes).
    """

    params: np.ndarray
    gait: Callable[[np.ndarray], np.ndarray]
    predicted: float | None = None
    times: np.ndarray | None = None
    setpoints: np.ndarray | None = None
    iteration: int | None = None
    details: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> str:
        """A few lines describing the proposal.

        Returns
        -------
        str
        """
        lines = [f"Proposal{'' if self.iteration is None else f' for iteration {self.iteration}'}: "
                 f"{np.size(self.params)} parameters"]
        if self.predicted is not None:
            lines.append(f"  predicted objective {self.predicted:.6g}")
        if self.setpoints is not None:
            lines.append(f"  set-point table {np.shape(self.setpoints)[0]} rows x {np.shape(self.setpoints)[1]} joints")
        for key, value in self.details.items():
            if isinstance(value, (int, float, str, bool)):
                lines.append(f"  {key}: {value}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        pred = "None" if self.predicted is None else f"{self.predicted:.4g}"
        table = "none" if self.setpoints is None else f"{np.shape(self.setpoints)[0]} rows"
        return (f"Proposal(n_params={np.size(self.params)}, predicted={pred}, table={table}, "
                f"iteration={self.iteration})")
