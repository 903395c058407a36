"""The old home of the trial sources (before issue 26); kept so that old imports keep working.

The protocol is in :mod:`geogait.sources.base`, the simulated source in
:mod:`geogait.sources.simulated`, the recorded one in
:mod:`geogait.sources.recorded`; import them from :mod:`geogait.sources`.
"""

from geogait.sources.base import TrialSource
from geogait.sources.hardware.report import ABORTED_SUFFIX  # noqa: F401  (old name, shared with hardware)
from geogait.sources.recorded import RecordedTrialSource, RecordedTrialsExhausted, _natural_key  # noqa: F401
from geogait.sources.simulated import SimulatedTrialError, SimulatedTrialSource

__all__ = ["TrialSource", "SimulatedTrialSource", "SimulatedTrialError", "RecordedTrialSource",
           "RecordedTrialsExhausted"]
