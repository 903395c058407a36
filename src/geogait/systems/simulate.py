"""Reconstruct body motion from shape change (thesis eq. 2.1) with exact SE(2) steps.

Between two shape samples the path is taken as the straight chord
``r_k -> r_{k+1}``; the pose advances by the exact group exponential of the
body displacement on that chord, with the connection at the chord's midpoint,

    g_{k+1} = g_k exp( A((r_k + r_{k+1}) / 2) (r_{k+1} - r_k) ),

which is second-order accurate in the step (the midpoint rule for the
integral of ``A dr`` along the curve). The metric length of a path
(eq. 2.2) is summed the same way, ``sum_k sqrt(dr^T M(r_mid) dr)``.
Everything is evaluated for all steps (and all candidate paths) at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geogait.lie.groups import SE2, LieGroup, get_group
from geogait.lie.core import se2_cumprod, se2_exp, se2_product
from geogait.data.trajectory import Trajectory, differentiate
from geogait.systems.base import StokesianSystem, check_shapes

__all__ = ["Simulation", "simulate", "CycleMotion", "cycle_motion", "gait_motion", "chord_steps",
           "poses_from_steps"]


@dataclass(frozen=True)
class Simulation:
    """Ground truth recorded by :func:`simulate`, all at the sample times.

    ``rdot`` is the second-order central difference of the sampled shapes,
    ``body_velocity = A(r) rdot`` and ``power = rdot^T M(r) rdot`` are
    evaluated with it at each sample; ``g`` comes from the exact chord
    reconstruction above, so it does not depend on ``rdot``. ``phase`` is the
    driver's (unwrapped, radians) phase when the shapes came from a driver.
    ``group`` is the Lie group of the poses (the one :func:`simulate` was given).
    """

    t: np.ndarray
    r: np.ndarray
    g: np.ndarray
    rdot: np.ndarray
    body_velocity: np.ndarray
    power: np.ndarray
    phase: np.ndarray | None = None
    group: LieGroup = SE2

    def trajectory(self) -> Trajectory:
        """What a sensor would record: time, shapes, poses (on :attr:`group`) and power."""
        return Trajectory(t=self.t, r=self.r, g=self.g, cost_rate=self.power, group=self.group)


def chord_steps(system: StokesianSystem, r: np.ndarray):
    """Body displacement ``A(r_mid) dr`` (..., T-1, dim) and metric length (..., T-1) of every chord of r (..., T, n).

    The midpoint rule of the module docstring; every plant of
    :mod:`geogait.systems.plants` reconstructs poses from these steps.
    """
    dr = np.diff(r, axis=-2)
    mid = 0.5 * (r[..., 1:, :] + r[..., :-1, :])
    A, M = system.connection_and_metric(mid)
    step = np.einsum("...ij,...j->...i", A, dr)
    ds2 = np.einsum("...i,...ij,...j->...", dr, M, dr)
    return step, np.sqrt(np.maximum(ds2, 0.0))


def poses_from_steps(steps, g0=None, *, group: LieGroup | str | dict = SE2) -> np.ndarray:
    """Poses ``g_0, g_0 exp(s_0), g_0 exp(s_0) exp(s_1), ...`` from algebra steps ``s`` (T-1, dim).

    Exact group reconstruction of a path whose body displacement over step
    ``k`` is ``s_k`` (DESIGN.md §2: the product of exponentials, never the sum
    of velocities). ``group`` is a :mod:`geogait.lie.groups` Lie group (or
    anything :func:`~geogait.lie.groups.get_group` accepts); SE(2) uses
    :func:`geogait.lie.core.se2_cumprod` (closed form, no loop).
    ``g0`` defaults to the identity. Returns (T, *pose_shape).
    """
    steps = np.asarray(steps, dtype=float)
    group = get_group(group)
    if group == SE2:
        start = np.zeros(3) if g0 is None else np.asarray(g0, dtype=float)
        return se2_cumprod(np.concatenate([start[None], se2_exp(steps)], axis=0), axis=0)
    start = group.identity() if g0 is None else np.asarray(g0, dtype=float)
    return group.cumprod(np.concatenate([start[None], group.exp(steps)], axis=0), axis=0)


def simulate(system: StokesianSystem, t, r, *, g0=None, phase=None,
             group: LieGroup | str | dict | None = None) -> Simulation:
    """Drive ``system`` through the sampled shapes ``r`` (T, n) at times ``t`` (T,).

    Returns a :class:`Simulation` with poses, body and shape velocities and
    dissipated power at every sample. ``g0`` is the first pose (default the
    identity, ``(0, 0, 0)`` on SE(2)); ``group`` the Lie group the body moves
    on (default: the system's :attr:`~geogait.systems.StokesianSystem.group`,
    SE(2) for the built-in swimmers; see :func:`poses_from_steps`). The
    :class:`Simulation` keeps the group, and its :meth:`~Simulation.trajectory`
    records the poses on it.
    """
    t = np.asarray(t, dtype=float)
    r = check_shapes(r, system.shape_dim, "simulate")
    if r.ndim != 2 or t.shape != r.shape[:1]:
        raise ValueError(f"simulate: t must have shape (T,) and r (T, n); got {t.shape} and {r.shape}")
    if t.size < 3 or np.any(np.diff(t) <= 0):
        raise ValueError("simulate: need at least 3 samples at strictly increasing times")
    group = get_group(system.group if group is None else group)
    step, _ = chord_steps(system, r)
    g = poses_from_steps(step, g0, group=group)
    rdot = differentiate(t, r)
    A, M = system.connection_and_metric(r)
    xi = np.einsum("tij,tj->ti", A, rdot)
    power = np.einsum("ti,tij,tj->t", rdot, M, rdot)
    return Simulation(t=t, r=r, g=g, rdot=rdot, body_velocity=xi, power=power,
                      phase=None if phase is None else np.asarray(phase, dtype=float), group=group)


@dataclass(frozen=True)
class CycleMotion:
    """Net motion (x, y, theta) of one cycle (body frame at its start) and its metric length s."""

    net: np.ndarray
    length: np.ndarray

    @property
    def efficiency(self) -> np.ndarray:
        """gamma = g_x / s (eq. 2.9 context; DESIGN.md §2)."""
        return self.net[..., 0] / self.length


def cycle_motion(system: StokesianSystem, r_cycle) -> CycleMotion:
    """Net motion and metric length of closed paths sampled at ``N`` points.

    ``r_cycle`` (..., N, n) holds one cycle without repeating the first point;
    the chord from the last point back to the first closes it. The error is
    second order in ``1/N`` for a smooth cycle.
    """
    r = check_shapes(r_cycle, system.shape_dim, "cycle_motion")
    if r.ndim < 2 or r.shape[-2] < 3:
        raise ValueError(f"cycle_motion: need (..., N>=3, n) samples of a cycle, got {r.shape}")
    closed = np.concatenate([r, r[..., :1, :]], axis=-2)
    step, ds = chord_steps(system, closed)
    return CycleMotion(net=se2_product(se2_exp(step), axis=-2), length=ds.sum(axis=-1))


def gait_motion(system: StokesianSystem, gait, n_steps: int = 256) -> CycleMotion:
    """Net motion and metric length of ``gait`` (a callable of phase in radians).

    The gait is sampled at ``n_steps`` uniformly spaced phases on [0, 2 pi).
    """
    if int(n_steps) != n_steps or n_steps < 3:
        raise ValueError(f"gait_motion: n_steps must be an integer >= 3, got {n_steps!r}")
    phi = 2 * np.pi * np.arange(int(n_steps)) / n_steps
    return cycle_motion(system, np.asarray(gait(phi), dtype=float))
