"""Midlines (K points per frame): body poses and shapes, their files, and the trial they make.

A tracked animal (a nematode's skeleton, a fish's or a snake's midline), a
motion-capture rig with markers along a robot, or a simulated chain gives,
at every frame, K points ordered along the body: ``points`` of shape
``(T, K, 2)``. This module gathers the three steps from such a record to a
trial:

* :func:`read_points` and :func:`read_modes` read the points and mode
  matrices (eigenworms) from CSV, npz/npy and MATLAB v5 files
  (:mod:`geogait.data.midline_io`);
* :func:`points_to_pose_shape` computes the body pose ``g = (x, y, theta)``
  and the shape variables ``r`` of every frame
  (:mod:`geogait.data.pose_from_points`, whose docstring describes the
  geometry and every option);
* :func:`trajectory_from_midline` and :func:`recording_from_midline` fill or
  split the gaps of lost frames and give a
  :class:`~geogait.data.trajectory.Trajectory` or a
  :class:`~geogait.data.recording.Recording`
  (:mod:`geogait.data.recording`). Their body x axis points toward the
  first point by default (``toward="first"``: a head-first worm crawling
  forward has positive forward speed, as with ``geogait fit --forward
  first``); :func:`points_to_pose_shape` keeps the N-link swimmer's
  ``toward="last"``.

Examples
--------
>>> import numpy as np
>>> from geogait.data.midline import points_to_pose_shape
>>> line = np.column_stack([np.linspace(0.0, 2.0, 5), np.zeros(5)])  # one straight frame along +x
>>> poses = points_to_pose_shape(line[None], length_scale=None)
>>> poses.g[0].tolist(), float(np.abs(poses.r).max())
([1.0, 0.0, 0.0], 0.0)
"""

from __future__ import annotations

from geogait.data.midline_io import WT2_FPS, WT2_SKELETON, PointRecord, read_modes, read_points
from geogait.data.pose_from_points import (
    MIN_POINTS,
    MODE_NORM_RANGE,
    POSE_OPTIONS,
    STEPHENS_N_MODES,
    MidlineError,
    MidlinePoses,
    points_to_pose_shape,
    tangent_angles,
)
from geogait.data.recording import recording_from_midline, trajectory_from_midline

__all__ = [
    "MidlineError",
    "MidlinePoses",
    "PointRecord",
    "points_to_pose_shape",
    "tangent_angles",
    "read_points",
    "read_modes",
    "trajectory_from_midline",
    "recording_from_midline",
    "MIN_POINTS",
    "STEPHENS_N_MODES",
    "MODE_NORM_RANGE",
    "POSE_OPTIONS",
    "WT2_SKELETON",
    "WT2_FPS",
]
