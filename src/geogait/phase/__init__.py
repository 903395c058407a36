"""Phase of every sample and the gait as executed (thesis §2.4.1).

:mod:`~geogait.phase.phaser` estimates phase (the Phaser of Revzen &
Guckenheimer 2008), from its pieces: :mod:`~geogait.phase.protophase`
(protophases and their Fourier corrections), :mod:`~geogait.phase.sections`
(Poincaré section and the combination of channels), :mod:`~geogait.phase.spectrum`
(periodograms), :mod:`~geogait.phase.period` (the mean period),
:mod:`~geogait.phase.harmonics` (does the phase run once per stride?),
:mod:`~geogait.phase.phaser_input` (errors, limits, input checks) and
:mod:`~geogait.phase.phaser_state` (saving and loading).
:mod:`~geogait.phase.choice` decides which Phaser phases a trial,
:mod:`~geogait.phase.gait` the executed gait and its noise, :mod:`~geogait.phase.fourier` the Fourier
series over phase, :mod:`~geogait.phase.periodic` periodic solutions over phase.
"""

from geogait.phase.phaser import *  # noqa: F401,F403
from geogait.phase.phaser import __all__  # noqa: F401
