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
from geogait.errors import InputError, InputTypeError
from geogait.systems.base import StokesianSystem, check_shapes
from geogait.systems.driver import DriverOptions, NoisyGaitDriver
from geogait.systems.driver import driver_options as _driver_options

__all__ = ["Simulation", "simulate", "simulate_gait", "CycleMotion", "cycle_motion", "gait_motion", "chord_steps",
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

    Attributes
    ----------
    t : ndarray, shape (T,)
        Sample times.
    r : ndarray, shape (T, n)
        Shapes, radians.
    g : ndarray, shape (T, *pose_shape)
        World poses of the body frame (SE(2): ``(x, y, theta)``, body lengths and radians).
    rdot : ndarray, shape (T, n)
        Shape velocities (central differences).
    body_velocity : ndarray, shape (T, dim)
        ``A(r) rdot``, body frame.
    power : ndarray, shape (T,)
        ``rdot^T M(r) rdot``.
    phase : ndarray, shape (T,), optional
        The driver's unwrapped phase, radians; None without a driver.
    group : LieGroup
        The group of the poses (default SE(2)).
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

    Parameters
    ----------
    system : StokesianSystem
        Gives ``A(r)`` and ``M(r)`` at the chords' midpoints.
    r : ndarray, shape (..., T, n)
        Sampled shapes, radians; the chords join consecutive samples.

    Returns
    -------
    step : ndarray, shape (..., T-1, dim)
        Body displacement ``A(r_mid) (r_{k+1} - r_k)`` of each chord.
    length : ndarray, shape (..., T-1)
        Metric length ``sqrt(dr^T M(r_mid) dr)`` of each chord.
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

    Parameters
    ----------
    steps : array_like, shape (T-1, dim)
        Body displacements (Lie algebra elements; SE(2): ``(x, y, theta)``, body lengths and radians).
    g0 : array_like, shape pose_shape, optional
        The first pose (default the group's identity).
    group : LieGroup, str or dict, keyword-only
        The Lie group (default SE(2)).

    Returns
    -------
    ndarray, shape (T, *pose_shape)
        The poses.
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

    Parameters
    ----------
    system : StokesianSystem
        The swimmer.
    t : array_like, shape (T,)
        Sample times, strictly increasing, T >= 3.
    r : array_like, shape (T, n)
        Shapes at those times, radians.
    g0 : array_like, keyword-only, optional
        The first pose (default the identity).
    phase : array_like, shape (T,), keyword-only, optional
        The driver's phase (radians), stored in the result (default None).
    group : LieGroup, str or dict, keyword-only, optional
        The group of the poses (default: the system's).

    Returns
    -------
    Simulation

    Raises
    ------
    ValueError
        For shapes that do not match, fewer than 3 samples or times not strictly increasing.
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
    """Net motion (x, y, theta) of one cycle (body frame at its start) and its metric length s.

    Attributes
    ----------
    net : ndarray, shape (..., 3)
        Net displacement ``(x, y, theta)`` over the cycle in the body frame at its start
        (body lengths, radians).
    length : ndarray, shape (...)
        The cycle's metric length ``s = sum sqrt(dr^T M(r_mid) dr)`` (eq. 2.2).
    """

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

    Parameters
    ----------
    system : StokesianSystem
        The swimmer (its poses on SE(2)).
    r_cycle : array_like, shape (..., N, n)
        One cycle of shapes (radians), N >= 3, the first point not repeated.

    Returns
    -------
    CycleMotion
        Net motion and metric length of each cycle of the batch.

    Raises
    ------
    ValueError
        For a wrong shape or N < 3.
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

    Parameters
    ----------
    system : StokesianSystem
        The swimmer.
    gait : callable
        Phase in radians (N,) -> shapes (N, n), radians.
    n_steps : int, optional
        Phases sampled over the cycle (an integer >= 3; default 256).

    Returns
    -------
    CycleMotion
        As :func:`cycle_motion` of the sampled cycle.

    Raises
    ------
    ValueError
        For a bad ``n_steps``.
    """
    if int(n_steps) != n_steps or n_steps < 3:
        raise ValueError(f"gait_motion: n_steps must be an integer >= 3, got {n_steps!r}")
    phi = 2 * np.pi * np.arange(int(n_steps)) / n_steps
    return cycle_motion(system, np.asarray(gait(phi), dtype=float))


def simulate_gait(system: StokesianSystem, reference, cycles: float, rng: np.random.Generator | None = None, *,
                  seed: int | None = None, options: DriverOptions | None = None, **driver_options) -> Simulation:
    """Drive ``system`` along a noisy copy of ``reference`` (eq. 2.18) for ``cycles`` cycles.

    The shapes are sampled by :class:`~geogait.systems.driver.NoisyGaitDriver`
    and the body's motion reconstructed by :func:`simulate` (exact SE(2)
    steps, eq. 2.1).

    Parameters
    ----------
    system : StokesianSystem
        The swimmer; every joint follows the reference.
    reference : callable
        Phase in radians (T,) -> shapes (T, n), one column per joint of ``system``.
    cycles : float
        Nominal cycles of the driver.
    rng : numpy.random.Generator, optional
        The driver's noise. Give ``rng`` or ``seed`` (neither: ``numpy.random.default_rng()``, fresh entropy).
    seed : int, optional, keyword-only
        The seed of a fresh generator, instead of ``rng``.
    options : DriverOptions, optional, keyword-only
        The driver's options (default: the thesis's).
    **driver_options
        Fields of :class:`~geogait.systems.driver.DriverOptions` replacing those of ``options``
        (``alpha``, ``eta``, ``period``, ``samples_per_cycle``).

    Returns
    -------
    Simulation
        Ground truth at the sample times, with the driver's phase.

    Raises
    ------
    UnknownOptionError
        For a driver option that is not a field of DriverOptions.
    InputError
        If the reference's number of shape variables is not the system's, or both ``rng`` and ``seed``
        are given.
    InputTypeError
        If ``rng`` is not a Generator.

    Examples
    --------
    >>> import numpy as np
    >>> from geogait.systems import PurcellSwimmer, serpenoid_gait
    >>> sim = simulate_gait(PurcellSwimmer(3), serpenoid_gait(2, 1.0), 2, seed=0)
    >>> sim.r.shape
    (201, 2)
    """
    opts = _driver_options("simulate_gait", options, **driver_options)
    if rng is not None and seed is not None:
        raise InputError("simulate_gait: give rng or seed, not both")
    if rng is None:
        rng = np.random.default_rng(seed)
    elif not isinstance(rng, np.random.Generator):
        raise InputTypeError(f"simulate_gait: rng must be a numpy.random.Generator, got {type(rng).__name__}")
    driver = NoisyGaitDriver(reference, options=opts)
    if driver.shape_dim != system.shape_dim:
        raise InputError(
            f"simulate_gait: the reference gait has {driver.shape_dim} shape variables "
            f"but {system!r} has {system.shape_dim}"
        )
    rec = driver.sample(cycles, rng)
    return simulate(system, rec.t, rec.r, phase=rec.phase)
