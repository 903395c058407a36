"""The result of fitting one training trial: :class:`FittedModels`.

It lives in its own module so that the fit (:mod:`geogait.models.fitting`,
:mod:`geogait.models.estimator`) and the model files
(:mod:`geogait.models.modelfile`) both import it and neither imports the
other (issue 26, item 6).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from geogait.lie.groups import SE2, LieGroup
from geogait.models.local import PhaseLocalModel
from geogait.models.quality import PhaseAverageModel
from geogait.phase.gait import GaitEstimate
from geogait.phase.phaser import Phaser

__all__ = ["FittedModels"]


@dataclass(frozen=True, repr=False)
class FittedModels:
    """Everything estimated from one training trial.

    Built by :meth:`geogait.models.estimator.GaitModelEstimator.fit` (and
    :func:`geogait.models.fitting.fit_models`); written and read by
    :func:`~geogait.models.modelfile.save_models` /
    :func:`~geogait.models.modelfile.load_models`, which store every field.

    Parameters
    ----------
    phaser : Phaser
        The fitted phase estimator (Revzen & Guckenheimer 2008).
    channels : ndarray of int
        The shape channels (joint indices of the trajectory) the phaser uses.
    phase : ndarray (T,)
        Phase of each training sample, radians (unwrapped; joined over bouts).
    gait : GaitEstimate
        The gait as executed (thesis §2.3).
    connection : PhaseLocalModel
        Predicts the body velocity (in the algebra of ``group``), eq. 2.13.
    metric : PhaseLocalModel or None
        Predicts the cost rate (eq. 2.14); None without a cost channel.
    velocity_baseline : PhaseAverageModel
        Phase average of the body velocity (the Gamma baseline, eq. 4.32).
    cost_baseline : PhaseAverageModel or None
        Phase average of the cost rate.
    group : LieGroup
        The group the body moves on (default SE(2)).
    extra : dict
        Further fitted models by name (e.g. a SUDS model), on the same phase and gait.
    actuated : ndarray of bool (n,) or None
        The actuated-joint mask when some joints are passive (None: all actuated).
    """

    phaser: Phaser
    channels: np.ndarray  # shape channels the phaser uses
    phase: np.ndarray  # (T,) phase of each training sample, radians
    gait: GaitEstimate
    connection: PhaseLocalModel
    metric: PhaseLocalModel | None
    velocity_baseline: PhaseAverageModel  # phase average of the body velocity
    cost_baseline: PhaseAverageModel | None = field(default=None)
    group: LieGroup = field(default=SE2)
    extra: dict = field(default_factory=dict)
    actuated: np.ndarray | None = field(default=None)

    @property
    def command_gait(self) -> GaitEstimate:
        """The gait estimate of the actuated joints (:meth:`GaitEstimate.restrict`); all of it without passive
        joints."""
        if self.actuated is None or bool(np.all(self.actuated)):
            return self.gait
        return self.gait.restrict(np.asarray(self.actuated, dtype=bool))

    def phase_of(self, trajectory) -> np.ndarray:
        """Phases of another trial's samples, with the training Phaser.

        Parameters
        ----------
        trajectory : Trajectory
            A trial of the same robot (same joints).

        Returns
        -------
        ndarray (T,)
            Radians, unwrapped.
        """
        return np.asarray(self.phaser.phase(trajectory.r[:, self.channels]))

    def predict(self, trajectory):
        """Predicted body velocity and cost rate for another trial, from its own shape channels.

        Parameters
        ----------
        trajectory : Trajectory
            A trial of the same robot.

        Returns
        -------
        tuple
            ``(xi (T, d), cost (T,) or None)``. For the extra models and exact
            channels use :meth:`geogait.models.estimator.GaitModelEstimator.predict`.
        """
        phase = self.phase_of(trajectory)
        xi = self.connection.predict(phase, trajectory.r, trajectory.rdot)
        cost = None if self.metric is None else self.metric.predict(phase, trajectory.r, trajectory.rdot)
        return xi, cost

    def summary(self) -> str:
        """A few lines: joints, samples, gait period and cycles, the models (no coefficients).

        Returns
        -------
        str
        """
        n = self.gait.shape_dim
        passive = "" if self.actuated is None else f", actuated {np.flatnonzero(self.actuated).tolist()}"
        lines = [f"FittedModels: {n} joints{passive}, {self.phase.size} samples, group {self.group.name}",
                 f"  phase: Phaser on channels {np.asarray(self.channels).tolist()}; "
                 f"gait period {self.gait.period:.4g} s over {self.gait.n_cycles:.3g} cycles",
                 f"  connection: {type(self.connection).__name__}"
                 f"{'' if self.metric is None else f'; metric: {type(self.metric).__name__}'}"]
        if self.extra:
            lines.append("  extra: " + ", ".join(f"{k} ({type(v).__name__})" for k, v in self.extra.items()))
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"<{self.summary()}>"
