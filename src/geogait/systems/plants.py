"""Plants: the stage between the commanded set-points and the body.

A simulated trial is ``driver -> plant -> body``: the noisy set-point driver
(thesis eq. 2.18) produces the commanded shapes of the *actuated* joints, and
a :class:`Plant` turns them into what the robot executes: the full shape
``r`` (actuated and passive joints), the body's poses ``g`` and a cost rate.
Splitting the plant from the driver lets a study change the physics (passive
joints, inertia, a servo's lag) without touching the driver, the estimator or
the optimizer, which only see the recorded :class:`~geogait.data.trajectory.Trajectory`.

Every plant answers one method, :meth:`Plant.run`, with a :class:`PlantRecord`
(a frozen dataclass). A new plant subclasses :class:`Plant` and implements
``_run(t, commanded)`` on validated arrays; nothing else in geogait needs an
edit (``tests/test_plants.py`` shows it).

Implementations
---------------
:class:`KinematicPlant`
    Today's behaviour: every joint actuated, ``r = commanded``, poses by the
    chord rule of :func:`geogait.systems.simulate` (bit-identical to it).
:class:`PassiveJointPlant`
    Some joints passive, moved by the actuated ones through the quasi-static
    force balance of a shape-underactuated dissipative system (thesis §4.1.3,
    eqs. 4.8-4.14, with linear springs and dampers in the form of eq. 4.10).
:class:`InertialPlant`
    The body velocity relaxes to the Stokes connection with a time constant
    ``epsilon``: a plant with momentum (the perturbed-Stokes regime of §4.2).
:class:`ServoPlant`
    A first-order position servo (optionally rate limited) between the
    set-points and a downstream plant: the executed shape lags the commanded one.

Units: times in the units of ``t`` (seconds for a robot, the driver's time
units for a simulator); shapes in radians; poses in body lengths and radians.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from geogait.data.trajectory import differentiate
from geogait.systems.base import StokesianSystem
from geogait.systems.plant_base import (UNIFORM_STEP_RTOL, Plant, PlantError, PlantIntegrationError,  # noqa: F401
                                        PlantRecord, _check_system, _linear_recursion, _uniform)
from geogait.systems.simulate import chord_steps, poses_from_steps, simulate

__all__ = [
    "Plant", "PlantRecord", "PlantError", "KinematicPlant", "PassiveJointPlant", "InertialPlant",
    "ServoPlant",
]

#: Fixed-point iterations of one implicit-midpoint step of :class:`PassiveJointPlant` (the metric at
#: the unknown midpoint), and their relative tolerance; the stiff spring term is solved exactly.
MIDPOINT_MAX_ITERATIONS = 20
MIDPOINT_TOLERANCE = 1e-14

#: Integrators of :class:`PassiveJointPlant`: its own fixed-step rule, or a solve_ivp method.
PASSIVE_METHODS = ("midpoint", "Radau", "BDF", "LSODA", "RK45", "RK23", "DOP853")


class KinematicPlant(Plant):
    """Every joint actuated and executed exactly: ``r = commanded`` (today's simulated robot).

    Poses, shape velocities and power come from :func:`geogait.systems.simulate`
    (chord rule, second-order central differences), so a trial through this
    plant is bit-identical to ``simulate(system, t, r)``.

    Parameters
    ----------
    system : StokesianSystem
        Gives ``A(r)`` and ``M(r)``; its ``shape_dim`` and ``group`` are the plant's.

    Raises
    ------
    PlantError
        If ``system`` lacks ``connection_and_metric``, ``shape_dim`` or ``group``.
    """

    def __init__(self, system: StokesianSystem):
        self.system = _check_system("KinematicPlant", system)
        super().__init__(system.shape_dim, None, system.group)

    def __repr__(self):
        return f"KinematicPlant({self.system!r})"

    def _run(self, t, commanded):
        sim = simulate(self.system, t, commanded, group=self.group)
        return PlantRecord(t=sim.t, r=sim.r, g=sim.g, cost_rate=sim.power, commanded=commanded,
                           actuated=self.actuated, group=self.group, rdot=sim.rdot,
                           body_velocity=sim.body_velocity)


def _spd_matrix(who: str, name: str, value, m: int, *, allow_zero: bool) -> np.ndarray:
    """A scalar, (m,) diagonal or (m, m) symmetric matrix, checked positive (semi)definite."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(m, float(a))
    if a.ndim == 1:
        if a.shape != (m,):
            raise PlantError(f"{who}: {name} must be a scalar, ({m},) or ({m}, {m}), got shape {a.shape}")
        a = np.diag(a)
    if a.shape != (m, m) or not np.all(np.isfinite(a)):
        raise PlantError(f"{who}: {name} must be a finite scalar, ({m},) or ({m}, {m}) (one per passive "
                         f"joint), got {value!r}")
    if not np.allclose(a, a.T, rtol=1e-12, atol=0):
        raise PlantError(f"{who}: {name} must be symmetric, got {a.tolist()}")
    low = np.linalg.eigvalsh(a).min() if m else 1.0
    if low < 0 or (not allow_zero and low <= 0):
        kind = "positive semidefinite (>= 0)" if allow_zero else "positive definite (> 0)"
        raise PlantError(f"{who}: {name} must be {kind}, got eigenvalue {low!r}")
    return 0.5 * (a + a.T)


class PassiveJointPlant(Plant):
    """Actuated joints follow the set-points; passive joints follow the force balance (thesis §4.1.3).

    With the system's metric ``M(r)`` (power ``rdot^T M rdot``, so the fluid's
    generalized force on the joints is ``-M rdot``, eq. 4.3), linear torsional
    springs ``-K (r_p - rest)`` and dampers ``-D rdot_p`` on the passive
    joints (the affine form of eq. 4.10 with ``f_o = K (r_p - rest)``,
    ``F_u = 0``, ``F_p = D``), the passive rows of the quasi-static balance
    (eqs. 4.8-4.12) read

        M_pu(r) rdot_u + (M_pp(r) + D) rdot_p = -K (r_p - rest),

    an ODE for ``r_p`` driven by ``r_u(t)`` (eq. 4.14; ``M_pp + D`` is
    positive definite, so it is never singular).

    Parameters
    ----------
    system : StokesianSystem
        Gives ``A(r)`` and ``M(r)`` of the whole body.
    actuated : bool mask (n,) or indices
        The joints driven by the set-points; the others are passive.
    stiffness : float, (n_p,) or (n_p, n_p)
        Spring constant(s) K > 0 of the passive joints (thesis §4.1.5.3 uses 5).
    rest : float or (n_p,)
        Rest angles of the springs (default 0).
    damping : float, (n_p,) or (n_p, n_p)
        Joint damping D >= 0 (default 0).
    initial : (n_p,), optional
        Passive joint angles at the first sample (default: ``rest``).
    method : str
        ``"midpoint"`` (default): the implicit midpoint rule on the sample grid
        (refined ``substeps`` times), see the notes; or the name of a
        :func:`scipy.integrate.solve_ivp` method (``"Radau"``, ``"LSODA"``,
        ...) with ``rtol`` / ``atol`` (default 1e-8 / 1e-10), evaluated at the
        same grid. Midpoint is the default because the trial is recorded on
        the sample grid anyway: one second-order step per sample, the same
        chords as the poses, no step-size control.
    rtol, atol : float
        Relative and absolute (radians) tolerances (> 0) of a ``solve_ivp`` method
        (default 1e-8 and 1e-10); unused by ``"midpoint"``.
    substeps : int
        Steps per sample interval (default 1). The poses use the chords of the
        same grid.

    Notes
    -----
    The actuated joints' path between the samples is the not-a-knot cubic
    spline through the set-points (:class:`scipy.interpolate.CubicSpline`):
    it passes through every set-point, and ``rdot_u`` is its derivative, so
    the input is C^2 and consistent with the samples (a piecewise-linear
    path would make the right-hand side jump at every sample and stall an
    adaptive solver). The spline gives ``rdot_u`` at the samples (for the
    cost) and the set-points between samples when ``substeps > 1`` or an
    adaptive solver is used.

    The default scheme is the balance written on each chord of the grid, at
    the chord's midpoint (the implicit midpoint rule, second order, A-stable),

        M_pu(r_mid) du + (M_pp(r_mid) + D) dp = -h K (p_mid - rest),

    solved for ``dp`` with the spring term implicit (so a stiff spring needs
    no small steps) and the metric at the midpoint by fixed-point iteration.
    It is the same chord the pose reconstruction uses, so with one step per
    sample a locked (infinitely stiff) joint gives exactly the kinematic
    plant's poses. The rule is A-stable but not L-stable: where ``h K`` far
    exceeds ``M_pp + D`` a displaced passive joint is not damped by the
    scheme (it alternates about its rest angle); refine with ``substeps`` or
    use ``method="Radau"`` there. Poses are the exact product of
    exponentials of the chord displacements ``A(r_mid) dr``
    (:func:`~geogait.systems.simulate.chord_steps`). The cost rate is the
    power dissipated by the body and the dampers,
    ``rdot^T M rdot + rdot_p^T D rdot_p``, with the ODE's own ``rdot_p``; the
    actuators' work also stores energy in the springs, which the cost does
    not count. The map from set-points to motion is rate independent when
    ``K`` scales with the speed: running the same path ``s`` times slower
    with ``K / s`` gives the same shapes and poses (the balance is
    homogeneous of degree one in the rates).
    """

    def __init__(self, system: StokesianSystem, actuated, *, stiffness, rest=0.0, damping=0.0,
                 initial=None, method: str = "midpoint", rtol: float = 1e-8, atol: float = 1e-10,
                 substeps: int = 1):
        who = "PassiveJointPlant"
        self.system = _check_system(who, system)
        if actuated is None:
            raise PlantError(f"{who}: actuated must name the actuated joints (a bool mask or indices); "
                             f"for a fully actuated robot use KinematicPlant")
        super().__init__(system.shape_dim, actuated, system.group)
        m = int(np.count_nonzero(self.passive))
        if m == 0:
            raise PlantError(f"{who}: every joint is actuated (actuated={self.actuated.tolist()}); "
                             f"use KinematicPlant, or mark the passive joints False")
        self.stiffness = _spd_matrix(who, "stiffness", stiffness, m, allow_zero=False)
        self.damping = _spd_matrix(who, "damping", damping, m, allow_zero=True)
        rest = np.asarray(rest, dtype=float)
        self.rest = np.full(m, float(rest)) if rest.ndim == 0 else rest.copy()
        if self.rest.shape != (m,) or not np.all(np.isfinite(self.rest)):
            raise PlantError(f"{who}: rest must be a finite scalar or {m} numbers, got {rest!r}")
        if initial is None:
            self.initial = self.rest.copy()
        else:
            self.initial = np.asarray(initial, dtype=float).reshape(-1)
            if self.initial.shape != (m,) or not np.all(np.isfinite(self.initial)):
                raise PlantError(f"{who}: initial must be {m} finite passive joint angles, got {initial!r}")
        for name, value in (("rtol", rtol), ("atol", atol)):
            if not (np.isfinite(value) and value > 0):
                raise PlantError(f"{who}: {name} must be positive, got {value!r}")
        if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
            raise PlantError(f"{who}: substeps must be a positive integer, got {substeps!r}")
        if method not in PASSIVE_METHODS:
            raise PlantError(f"{who}: method must be one of {list(PASSIVE_METHODS)}, got {method!r}")
        self.method, self.rtol, self.atol, self.substeps = method, float(rtol), float(atol), int(substeps)

    def __repr__(self):
        return (f"PassiveJointPlant({self.system!r}, actuated={self.actuated.tolist()}, "
                f"stiffness={np.diag(self.stiffness).tolist()}, rest={self.rest.tolist()}, "
                f"damping={np.diag(self.damping).tolist()})")

    def passive_rate(self, r, rdot_u) -> np.ndarray:
        """rdot_p from the passive force balance at shapes r (..., n) and actuated rates (..., n_u).

        Parameters
        ----------
        r : array_like, shape (..., n)
            Full shapes (actuated and passive joints), radians.
        rdot_u : array_like, shape (..., n_u)
            Rates of the actuated joints, rad per time unit.

        Returns
        -------
        ndarray, shape (..., n_p)
            The passive joints' rates solving
            ``M_pu rdot_u + (M_pp + D) rdot_p = -K (r_p - rest)``.
        """
        M = self.system.metric(r)
        p, u = self.passive, self.actuated
        Mpp = M[..., p, :][..., :, p] + self.damping
        Mpu = M[..., p, :][..., :, u]
        force = np.einsum("...ij,...j->...i", Mpu, rdot_u) + (r[..., p] - self.rest) @ self.stiffness.T
        return -np.linalg.solve(Mpp, force[..., None])[..., 0]

    def periodic_response(self, u, du, period: float):
        """The noise-free periodic steady state of one repeating cycle of the actuated joints.

        ``u`` (..., N, n_u) are the actuated joints at ``N`` evenly spaced
        phases ``2 pi j / N`` and ``du`` their phase derivatives; ``period`` is
        the cycle's duration (the passive response is not rate independent).
        The passive balance ``rdot_p = passive_rate(r, rdot_u)`` becomes
        ``dr_p/dphi = passive_rate / omega``, ``omega = 2 pi / period``, solved
        periodically by the trapezoid rule (:func:`geogait.phase.periodic.periodic_response`).
        Returns the full shapes and shape velocities ``(r, rdot)``, each (..., N, n).

        Parameters
        ----------
        u : array_like, shape (..., N, n_u)
            Actuated joint angles at the phases ``2 pi j / N`` (radians), N >= 3.
        du : array_like, shape (..., N, n_u)
            Their derivatives with respect to phase (radians per radian of phase).
        period : float
            Duration of one cycle, time units (> 0).

        Returns
        -------
        r : ndarray, shape (..., N, n)
            Full shapes of the periodic steady state, radians.
        rdot : ndarray, shape (..., N, n)
            Full shape velocities, rad per time unit.

        Raises
        ------
        PlantError
            For mismatched shapes, N < 3 or a bad ``period``.
        """
        from geogait.phase.periodic import periodic_response

        who = "PassiveJointPlant.periodic_response"
        u, du = np.asarray(u, dtype=float), np.asarray(du, dtype=float)
        if u.ndim < 2 or u.shape != du.shape or u.shape[-1] != self.n_actuated or u.shape[-2] < 3:
            raise PlantError(f"{who}: u and du must both have shape (..., N >= 3, {self.n_actuated}), "
                             f"got {u.shape} and {du.shape}")
        if isinstance(period, bool) or not (np.isfinite(period) and period > 0):
            raise PlantError(f"{who}: period must be a positive finite number (time units), got {period!r}")
        omega = 2 * np.pi / float(period)
        rdot_u = du * omega
        start = np.broadcast_to(self.rest, u.shape[:-1] + self.rest.shape)
        y = periodic_response(lambda y: self.passive_rate(self._full_shape(u, y), rdot_u) / omega, start)
        r = self._full_shape(u, y)
        return r, self._full_shape(rdot_u, self.passive_rate(r, rdot_u))

    def _midpoint(self, t, u):
        """Passive angles (T, n_p) by the implicit midpoint rule on the grid ``t`` (see the class notes)."""
        p, act = self.passive, self.actuated
        K, D, rest = self.stiffness, self.damping, self.rest
        y = np.empty((t.size, K.shape[0]))
        y[0] = self.initial
        du = np.diff(u, axis=0)
        h = np.diff(t)
        step = np.zeros(K.shape[0])
        for k in range(h.size):  # an ODE: each step starts where the last one ended
            hk, guess = h[k], y[k] + step
            force = h[k] * (y[k] - rest) @ K.T
            for _ in range(MIDPOINT_MAX_ITERATIONS):
                mid = self._full_shape(0.5 * (u[k] + u[k + 1]), 0.5 * (y[k] + guess))
                M = self.system.metric(mid)
                lhs = M[p][:, p] + D + 0.5 * hk * K
                new = np.linalg.solve(lhs, -(M[p][:, act] @ du[k]) - force)
                converged = np.max(np.abs(new - step), initial=0.0) <= MIDPOINT_TOLERANCE * (
                    1.0 + np.max(np.abs(y[k]), initial=0.0))
                step = new
                guess = y[k] + step
                if converged:
                    break
            y[k + 1] = guess
        return y

    def _run(self, t, commanded):
        spline = CubicSpline(t, commanded, axis=0)
        dspline = spline.derivative()
        s = self.substeps
        if s > 1:
            h = np.diff(t)
            fine = np.concatenate([(t[:-1, None] + h[:, None] * np.arange(s) / s).reshape(-1), t[-1:]])
            u_fine = spline(fine)
            u_fine[::s] = commanded  # the set-points exactly
        else:
            fine, u_fine = t, commanded
        if self.method == "midpoint":
            y_fine = self._midpoint(fine, u_fine)
        else:
            def rhs(time, y):
                return self.passive_rate(self._full_shape(spline(time), y), dspline(time))

            sol = solve_ivp(rhs, (t[0], t[-1]), self.initial, method=self.method, t_eval=fine,
                            rtol=self.rtol, atol=self.atol)
            if not sol.success:
                raise PlantIntegrationError(f"PassiveJointPlant.run: the passive-joint ODE failed "
                                            f"({sol.message}); try method='midpoint' or looser tolerances")
            y_fine = sol.y.T
        r_fine = self._full_shape(u_fine, y_fine)
        r = r_fine[::s]
        rdot_u = dspline(t)
        rdot_p = self.passive_rate(r, rdot_u)
        rdot = self._full_shape(rdot_u, rdot_p)
        A, M = self.system.connection_and_metric(r)
        g = poses_from_steps(chord_steps(self.system, r_fine)[0], group=self.group)[::s]
        cost = (np.einsum("ti,tij,tj->t", rdot, M, rdot)
                + np.einsum("ti,ij,tj->t", rdot_p, self.damping, rdot_p))
        return PlantRecord(t=t, r=r, g=g, cost_rate=cost, commanded=commanded, actuated=self.actuated,
                           group=self.group, rdot=rdot, body_velocity=np.einsum("tij,tj->ti", A, rdot))


class InertialPlant(Plant):
    """A body whose velocity lags the Stokes connection: the simplest plant with momentum.

        epsilon d(xi)/dt = A(r) rdot - xi,

    a first-order relaxation in the body frame: Newton's law for a body whose
    inertia and damping are isotropic and proportional, without the shape-body
    inertial coupling and the coadjoint (Coriolis) terms of a full Lagrangian
    model, so its first-order correction to the Stokes velocity is
    ``-epsilon d(A(r) rdot)/dt`` only. It is a test plant for lagging bodies;
    the paddle boat of thesis §4.2.3 (eq. 4.37) is a separate, full inertial plant.

    ``epsilon`` in the time units of ``t`` (seconds on a robot; for the
    default driver, ``period = 2 pi`` time units per cycle), the ratio of the
    body's inertia to its damping. Every joint is actuated and ``r`` is the
    commanded shape. ``epsilon = 0`` is the kinematic plant.

    Over each sample interval the forcing ``A(r) rdot`` is the interval's
    chord velocity ``A(r_mid) (r_{k+1} - r_k) / h_k`` (the chord rule of
    :func:`~geogait.systems.simulate.simulate`), and the linear ODE is
    solved exactly over the step (an exponential integrator: stable and
    stiffly accurate for any ``h / epsilon``):

        xi_{k+1} = a xi_k + (1 - a) f_k,      a = exp(-h_k / epsilon),
        Delta_k  = s_k + epsilon (1 - a) (xi_k - f_k),

    with ``s_k = h_k f_k`` the chord's Stokes displacement and ``Delta_k =
    int xi dt`` the body's; poses are ``g_{k+1} = g_k exp(Delta_k)``. As
    ``epsilon -> 0`` the poses tend to the kinematic plant's at rate
    ``O(epsilon)``. ``initial="stokes"`` (default) starts on the slow
    manifold, ``xi_0 = f_0``; ``"rest"`` starts with ``xi_0 = 0``. The cost
    rate is the Stokes power of the shape change, ``rdot^T M rdot`` (central
    differences, as the kinematic plant): the extra dissipation of the body's
    lag is of order ``epsilon`` and not modelled.

    Parameters
    ----------
    system : StokesianSystem
        Gives ``A(r)`` and ``M(r)``; its ``shape_dim`` and ``group`` are the plant's.
    epsilon : float
        The relaxation time, time units of ``t`` (finite, >= 0; 0 is the kinematic plant).
    initial : {"stokes", "rest"}, keyword-only
        The first body velocity: on the Stokes connection (default) or zero.

    Raises
    ------
    PlantError
        For a bad ``system``, ``epsilon`` or ``initial``.
    """

    def __init__(self, system: StokesianSystem, epsilon: float, *, initial: str = "stokes"):
        who = "InertialPlant"
        self.system = _check_system(who, system)
        if isinstance(epsilon, bool) or not (np.isfinite(epsilon) and epsilon >= 0):
            raise PlantError(f"{who}: epsilon must be a finite number >= 0 (time units), got {epsilon!r}")
        if initial not in ("stokes", "rest"):
            raise PlantError(f"{who}: initial must be 'stokes' or 'rest', got {initial!r}")
        super().__init__(system.shape_dim, None, system.group)
        self.epsilon, self.initial = float(epsilon), initial

    def __repr__(self):
        return f"InertialPlant({self.system!r}, epsilon={self.epsilon})"

    def _run(self, t, commanded):
        r, eps = commanded, self.epsilon
        s, _ = chord_steps(self.system, r)  # (T-1, dim)
        h = np.diff(t)
        f = s / h[:, None]
        if eps == 0.0:
            a = np.zeros_like(h)
        else:
            a = np.exp(-h / eps)
        one_minus_a = -np.expm1(-h / eps) if eps > 0 else np.ones_like(h)
        xi0 = f[0] if self.initial == "stokes" else np.zeros(f.shape[1])
        if _uniform(t):
            a, one_minus_a = np.full_like(a, a[0]), np.full_like(a, one_minus_a[0])
        xi = _linear_recursion(a, one_minus_a[:, None] * f, xi0)
        delta = s + (eps * one_minus_a)[:, None] * (xi[:-1] - f)
        g = poses_from_steps(delta, group=self.group)
        rdot = differentiate(t, r)
        M = self.system.metric(r)
        power = np.einsum("ti,tij,tj->t", rdot, M, rdot)
        return PlantRecord(t=t, r=r, g=g, cost_rate=power, commanded=commanded, actuated=self.actuated,
                           group=self.group, rdot=rdot, body_velocity=xi)


class ServoPlant(Plant):
    """A first-order position servo between the set-points and a downstream plant.

    The executed actuated shape ``y`` follows the set-points ``u`` with time
    constant ``tau`` and, optionally, at most ``max_rate`` per joint:

        dy/dt = clip((u - y) / tau, -max_rate, max_rate).

    Set-point ``u_{k+1}`` is the servo's target over the interval
    ``(t_k, t_{k+1}]`` that ends at its time stamp (a step input held for one
    sample, streamed one sample ahead), so an infinitely fast servo executes
    exactly the set-points. Each interval is solved exactly: without a rate
    limit ``y_{k+1} = u_{k+1} + (y_k - u_{k+1}) exp(-h / tau)``; with one, the
    joint first moves at ``max_rate`` until its error is ``tau max_rate``,
    then decays exponentially. ``y_0 = u_0``. The downstream plant executes
    ``y``; the record's ``commanded`` is the set-points ``u``, its ``r`` what
    was executed.

    Parameters
    ----------
    plant : Plant
        What the servo drives (e.g. a :class:`KinematicPlant`).
    time_constant : float
        tau > 0, time units of ``t``.
    max_rate : float, (n_u,) or None
        Joint-rate limit (rad per time unit); None: unlimited.
    """

    def __init__(self, plant: Plant, *, time_constant: float, max_rate=None):
        who = "ServoPlant"
        if not isinstance(plant, Plant):
            raise PlantError(f"{who}: plant must be a Plant (e.g. KinematicPlant(system)), "
                             f"got {type(plant).__name__}")
        if isinstance(time_constant, bool) or not (np.isfinite(time_constant) and time_constant > 0):
            raise PlantError(f"{who}: time_constant must be a positive finite number, got {time_constant!r}")
        super().__init__(plant.shape_dim, plant.actuated, plant.group)
        self.plant, self.time_constant = plant, float(time_constant)
        if max_rate is None:
            self.max_rate = None
        else:
            mr = np.asarray(max_rate, dtype=float)
            mr = np.full(self.n_actuated, float(mr)) if mr.ndim == 0 else mr
            if mr.shape != (self.n_actuated,) or not np.all(mr > 0):
                raise PlantError(f"{who}: max_rate must be positive, a scalar or {self.n_actuated} values "
                                 f"(one per actuated joint), got {max_rate!r}")
            self.max_rate = mr

    def __repr__(self):
        return f"ServoPlant({self.plant!r}, time_constant={self.time_constant}, max_rate={self.max_rate})"

    def executed(self, t, commanded) -> np.ndarray:
        """The servo's output y (T, n_u) for set-points ``commanded`` (T, n_u) at times ``t``.

        Parameters
        ----------
        t : ndarray, shape (T,)
            Sample times, time units of ``time_constant``, strictly increasing (not checked here;
            :meth:`run` checks them).
        commanded : ndarray, shape (T, n_u)
            Set-points of the actuated joints, radians.

        Returns
        -------
        ndarray, shape (T, n_u)
            The executed shapes, starting at ``commanded[0]`` (see the class docstring).
        """
        tau = self.time_constant
        h = np.diff(t)
        if self.max_rate is None:
            a = np.exp(-h / tau)
            if _uniform(t):
                a = np.full_like(a, a[0])
            return _linear_recursion(a, (1.0 - a)[:, None] * commanded[1:], commanded[0])
        R = self.max_rate
        y = np.empty_like(commanded)
        y[0] = commanded[0]
        for k in range(h.size):  # the rate limit makes each step depend nonlinearly on the last
            e = commanded[k + 1] - y[k]
            ramp = np.maximum(np.abs(e) - tau * R, 0.0) / R  # time spent at the rate limit
            ramping = ramp >= h[k]
            decay = np.exp(-np.maximum(h[k] - ramp, 0.0) / tau)
            tail = np.where(np.abs(e) > tau * R, np.sign(e) * tau * R, e) * decay
            y[k + 1] = np.where(ramping, y[k] + np.sign(e) * R * h[k], commanded[k + 1] - tail)
        return y

    def _run(self, t, commanded):
        record = self.plant.run(t, self.executed(t, commanded))
        return dataclasses.replace(record, commanded=commanded)


#: Cycles :func:`servo_periodic_steady_state` runs at most, and the change of the servo's state over
#: one cycle (radians) below which the start-up transient counts as gone.
STEADY_STATE_MAX_CYCLES = 200
STEADY_STATE_TOLERANCE = 1e-12


def servo_periodic_steady_state(servo: ServoPlant, commanded_cycle, period: float, *, substeps: int = 1,
                                tol: float = STEADY_STATE_TOLERANCE,
                                max_cycles: int = STEADY_STATE_MAX_CYCLES) -> np.ndarray:
    """The executed cycle a :class:`ServoPlant` settles into when one commanded cycle repeats, noise-free.

    ``commanded_cycle`` (..., N, n_u) holds the set-points of one cycle at
    times ``k period / N``, k = 0..N-1 (the cycle repeats; the first point is
    not repeated at the end); any leading axes are a batch of gaits, solved
    together. The servo runs the set-points exactly as :meth:`ServoPlant.executed`
    does (set-point ``u_{k+1}`` is the target over ``(t_k, t_{k+1}]``, each
    interval solved exactly, with the rate limit), cycle after cycle from
    ``y = u_0`` until the state at the start of a cycle changes by less than
    ``tol`` (the servo contracts: the transient decays by ``exp(-t/tau)``
    while the rate limit is not active). With ``substeps = s`` each interval
    is also sampled at ``s - 1`` interior times (the target is unchanged
    within it), so the executed path can be integrated more finely than the
    set-points are streamed.

    Returns the executed shapes (..., N s, n_u) at times ``j period / (N s)``,
    j = 0..N s - 1: one cycle of the periodic steady state, starting at the
    commanded cycle's phase 0. Raises :class:`PlantError` if it does not
    settle within ``max_cycles`` cycles.
    """
    who = "servo_periodic_steady_state"
    if not isinstance(servo, ServoPlant):
        raise PlantError(f"{who}: servo must be a ServoPlant, got {type(servo).__name__}")
    u = np.asarray(commanded_cycle, dtype=float)
    if u.ndim < 2 or u.shape[-1] != servo.n_actuated or u.shape[-2] < 3 or not np.all(np.isfinite(u)):
        raise PlantError(f"{who}: commanded_cycle must be finite with shape (..., N >= 3, {servo.n_actuated}) "
                         f"(one cycle, one column per actuated joint), got {u.shape}")
    if isinstance(period, bool) or not (np.isfinite(period) and period > 0):
        raise PlantError(f"{who}: period must be a positive finite number (time units), got {period!r}")
    if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
        raise PlantError(f"{who}: substeps must be a positive integer, got {substeps!r}")
    s, N, tau = int(substeps), u.shape[-2], servo.time_constant
    h = period / (N * s)
    targets = np.roll(u, -1, axis=-2)  # interval k (after sample k) heads for set-point k + 1
    out = np.empty(u.shape[:-2] + (N * s,) + u.shape[-1:])
    y = u[..., 0, :].copy()
    if servo.max_rate is None:
        a = np.exp(-h / tau)

        def advance(y, target):
            return target + (y - target) * a
    else:
        R = servo.max_rate

        def advance(y, target):  # the rule of ServoPlant.executed, on a whole batch
            e = target - y
            ramp = np.maximum(np.abs(e) - tau * R, 0.0) / R  # time spent at the rate limit
            decay = np.exp(-np.maximum(h - ramp, 0.0) / tau)
            tail = np.where(np.abs(e) > tau * R, np.sign(e) * tau * R, e) * decay
            return np.where(ramp >= h, y + np.sign(e) * R * h, target - tail)

    for _ in range(int(max_cycles)):
        start = y.copy()
        for k in range(N):  # one cycle: each interval starts where the last one ended
            target = targets[..., k, :]
            for j in range(s):
                out[..., k * s + j, :] = y
                y = advance(y, target)
        if np.max(np.abs(y - start), initial=0.0) <= tol:
            return out
    raise PlantError(f"{who}: the servo did not settle within {max_cycles} cycles (last change "
                     f"{np.max(np.abs(y - start)):.3g} rad > tol {tol:g}); raise max_cycles or tol")
