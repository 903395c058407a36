"""Reference gaits used by the demo, the tests and the reproductions.

All are :class:`~geogait.phase.fourier.FourierSeries` of phase in radians, in the
DESIGN.md conventions (shape = relative joint angles, body frame at the middle
link or joint).
"""

from __future__ import annotations

import numpy as np

from geogait.phase.fourier import FourierSeries

__all__ = ["purcell_x_extremal_gait", "serpenoid_gait", "reciprocal_gait"]

#: (a1, b1, a3, b3, a5, b5) of the 3-link x-extremal gait (thesis Fig. 2.4 set-up)
PURCELL_X_EXTREMAL = (2.017956, 1.353385, 0.013113, 0.263824, -0.031456, -0.003626)


def purcell_x_extremal_gait(scale: float = 1.0) -> FourierSeries:
    """The 3-link Purcell swimmer's x-extremal gait (maximal forward motion per cycle).

    stroke(t) = R(45 deg) [a1 cos t + a3 cos 3t + a5 cos 5t; b1 sin t + b3 sin 3t + b5 sin 5t],
    evaluated at ``-t`` so that it runs in the direction that moves the swimmer
    towards +x. ``scale`` shrinks it about the origin (``scale < 1`` gives a
    smaller, more efficient-per-effort stroke).

    Parameters
    ----------
    scale : float, optional
        Factor on every Fourier coefficient (the joint angles, radians); default 1,
        the thesis's gait.

    Returns
    -------
    FourierSeries
        The gait, phase in radians -> shapes (..., 2), radians.
    """
    a1, b1, a3, b3, a5, b5 = PURCELL_X_EXTREMAL
    cos = np.zeros((5, 2))
    sin = np.zeros((5, 2))
    cos[[0, 2, 4], 0] = a1, a3, a5
    sin[[0, 2, 4], 1] = -b1, -b3, -b5  # evaluated at -t: sin terms change sign
    c = s = np.sqrt(0.5)
    rot = np.array([[c, -s], [s, c]])
    return FourierSeries.from_cos_sin(np.zeros(2), scale * cos @ rot.T, scale * sin @ rot.T)


def serpenoid_gait(n_joints: int, amplitude: float = 0.6, waves: float = 1.0) -> FourierSeries:
    """A travelling wave of curvature: r_i(phi) = amplitude * sin(phi + 2 pi waves i / n_joints).

    ``waves`` is the number of body waves along the body (wave number).
    The last link of the chain is at the body frame's +x end (the head); the
    wave travels from the head (last joint) to the tail (joint 0), which
    pushes the swimmer towards +x.

    Parameters
    ----------
    n_joints : int
        Number of joints (shape variables).
    amplitude : float, optional
        Amplitude of every joint's sine, radians (default 0.6).
    waves : float, optional
        Body waves along the body: the phase lag between consecutive joints is
        ``2 pi waves / n_joints`` (default 1).

    Returns
    -------
    FourierSeries
        The gait, phase in radians -> shapes (..., n_joints), radians.
    """
    i = np.arange(n_joints)
    lag = 2 * np.pi * waves * i / n_joints
    cos = (amplitude * np.sin(lag))[None]
    sin = (amplitude * np.cos(lag))[None]
    return FourierSeries.from_cos_sin(np.zeros(n_joints), cos, sin)


def reciprocal_gait(n_joints: int, joints, amplitude: float = 0.5) -> FourierSeries:
    """The same sine on the given joints, the others held at 0 (a reciprocal stroke).

    Parameters
    ----------
    n_joints : int
        Number of joints (shape variables).
    joints : iterable of int
        Indices of the joints that move, all with ``amplitude * sin(phi)``.
    amplitude : float, optional
        Amplitude, radians (default 0.5).

    Returns
    -------
    FourierSeries
        The gait, phase in radians -> shapes (..., n_joints), radians.
    """
    sin = np.zeros((1, n_joints))
    sin[0, list(joints)] = amplitude
    return FourierSeries.from_cos_sin(np.zeros(n_joints), np.zeros((1, n_joints)), sin)
