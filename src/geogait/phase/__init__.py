"""Phase of every sample and the gait as executed (thesis §2.4.1).

:mod:`~geogait.phase.phaser` estimates phase, :mod:`~geogait.phase.gait`
the executed gait and its noise, :mod:`~geogait.phase.fourier` the Fourier
series over phase, :mod:`~geogait.phase.periodic` periodic solutions over phase.
"""

from geogait.phase.phaser import *  # noqa: F401,F403
from geogait.phase.phaser import __all__  # noqa: F401
