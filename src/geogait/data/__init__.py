"""Recorded data in: trajectories, their files and readers, midlines, recordings, and their checks.

:mod:`~geogait.data.trajectory` (the :class:`Trajectory` container),
:mod:`~geogait.data.fileio` (bounded, safe reads and atomic writes),
:mod:`~geogait.data.midline` (poses and shapes from tracked points),
:mod:`~geogait.data.recording` (bouts of one gait), :mod:`~geogait.data.sanity`
(is this recording what it claims to be), :mod:`~geogait.data.spectra` and
:mod:`~geogait.data.measure` (what a trial achieved).
"""
