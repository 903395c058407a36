"""A robot as a trial source: joint limits, set-point tables, the watchdog and the trial loop."""

from geogait.sources.hardware.source import *  # noqa: F401,F403
from geogait.sources.hardware.source import __all__  # noqa: F401
