"""Recorded data in: trajectories, their derivatives, files and readers, midlines, recordings, and their checks.

:mod:`~geogait.data.trajectory` (the :class:`~geogait.data.trajectory.Trajectory` container),
:mod:`~geogait.data.checks` (:class:`~geogait.data.checks.TrajectoryError` and the checks of sampled arrays),
:mod:`~geogait.data.differentiate` (shape and body velocities: central differences, Savitzky-Golay),
:mod:`~geogait.data.csvfile` and :mod:`~geogait.data.npzfile` (trial files; the column options
:class:`~geogait.data.csvfile.CsvColumns`),
:mod:`~geogait.data.midline` (midlines: :mod:`~geogait.data.pose_from_points` gives poses and shapes,
:mod:`~geogait.data.midline_io` reads the files),
:mod:`~geogait.data.recording` (gaps filled or split into bouts of one gait),
:mod:`~geogait.data.fileio` (bounded, safe reads and atomic writes), :mod:`~geogait.data.sanity`
(is this recording what it claims to be), :mod:`~geogait.data.spectra` and
:mod:`~geogait.data.measure` (what a trial achieved).
"""
