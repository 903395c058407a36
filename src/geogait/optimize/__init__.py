"""Gait optimisation from phase-local models (thesis §2.5, §3.3, §4.3).

:mod:`~geogait.optimize.optimizer` holds :class:`GaitOptimizer`; the gait
parametrizations, objectives, predictions of nearby gaits, step rules, pooled
trials and the command map are modules of their own here.
"""

from geogait.optimize.optimizer import *  # noqa: F401,F403
from geogait.optimize.optimizer import __all__  # noqa: F401
