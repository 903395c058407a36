"""A robot as a trial source: joint limits, set-point tables, the watchdog and the trial loop.

The modules, bottom to top: :mod:`.limits` (JointLimits, the safety clamp and the plausibility checks),
:mod:`.setpoints` (set-point tables, periodic rows and the periodic clamp, writing tables), :mod:`.report`
(the trial report and the abort exception), :mod:`.samples` and :mod:`.watchdog` (internal to the trial
loop) and :mod:`.source` (:class:`HardwareTrialSource`). Every public name is importable from here, and
from :mod:`geogait.sources.hardware.source`, its old home.
"""

from geogait.sources.hardware.limits import *  # noqa: F401,F403
from geogait.sources.hardware.limits import __all__ as _limits_all
from geogait.sources.hardware.setpoints import *  # noqa: F401,F403
from geogait.sources.hardware.setpoints import __all__ as _setpoints_all
from geogait.sources.hardware.source import *  # noqa: F401,F403
from geogait.sources.hardware.source import __all__ as _source_all

__all__ = list(dict.fromkeys([*_source_all, *_limits_all, *_setpoints_all]))
