"""Gait optimisation from phase-local models (thesis §2.5, §3.3, §4.3).

:mod:`~geogait.optimize.optimizer` holds :class:`GaitOptimizer` (its run loop,
and :meth:`GaitOptimizer.ask` / :meth:`GaitOptimizer.tell` for a user's own
robot loop, :mod:`~geogait.optimize.asktell`); its pieces are modules of their
own: :mod:`~geogait.optimize.gradient` (predictions, gradients, the
Mahalanobis step), :mod:`~geogait.optimize.stepper` (one iteration's step and
the trust radius), :mod:`~geogait.optimize.steps` (the step rules and their
options, :class:`StepRule`), :mod:`~geogait.optimize.trials` (the run's trials,
pooling and its options, :class:`Pooling`), :mod:`~geogait.optimize.result`
(records, :class:`Status`, :class:`OptimizationResult`) and
:mod:`~geogait.optimize.checkpoint`. The gait parametrizations, objectives,
predictions of nearby gaits and the command map are modules here too.
"""

from geogait.optimize.optimizer import *  # noqa: F401,F403
from geogait.optimize.optimizer import __all__  # noqa: F401
