"""The paddle boat with momentum (thesis §4.2.3, eq. 4.37): from the Stokes regime to the inertial one.

The central body (length L, mass m, moment of inertia ``m I_bar`` about its
centre) carries two massless paddles (:class:`~geogait.systems.PaddleBoat`:
geometry and Cox drag, eqs. 4.34-4.36). Eq. 4.37 is Newton's law in the world
frame, ``g_ddot = (1 / epsilon) diag(1, 1, 1 / I_bar) R(theta) F_bar`` with
``epsilon = m / c`` and ``F_bar`` the drag wrench divided by the drag factor
``c``. The drag on the whole boat is linear in the body velocity ``xi`` and
the shape velocity: ``F = -(K(r) xi + B(r) rdot)``
(:meth:`~geogait.systems.LinkedDragSwimmer.resistance`), which vanishes on the
Stokes connection ``xi = A(r) rdot``, ``A = -K^-1 B``. In the body frame
(``xi = (v_x, v_y, w)``, ``g_dot = R(theta) v``, so
``v_dot = R^T x_ddot - w J v`` with ``J`` the quarter turn), eq. 4.37 reads

    xi_dot = -(1 / epsilon) D K_bar (xi - A(r) rdot) + (w v_y, -w v_x, 0),   D = diag(1, 1, 1 / I_bar),

``K_bar = K / c``: a relaxation towards the Stokes connection at rates
``~ 1 / epsilon`` plus the rotation of the body frame.

Slow manifold (KBR19; the first order of Fenichel's expansion in
``epsilon``). Writing ``xi = A rdot + epsilon xi_1 + O(epsilon^2)`` and
matching orders, ``epsilon d(A rdot)/dt = -epsilon D K_bar xi_1 + epsilon
omega(A rdot)``, so

    xi_1 = (D K_bar)^-1 [ omega(A rdot) - (dA/dr . rdot) rdot - A rddot ]
         = Q(r)(rdot, rdot) + P(r) rddot,

with ``omega(xi) = (w v_y, -w v_x, 0)``: a quadratic form in the shape
velocity and a linear map of the shape acceleration
(:meth:`InertialPaddleBoat.first_order_correction`).

Integration. The actuated shapes follow the not-a-knot cubic spline through
the set-points (C^2, so ``rddot`` exists), refined ``substeps`` times per
sample. On each fine step ``K_bar`` is frozen at the chord's midpoint, so the
linear part ``L = -D K_bar / epsilon`` is integrated exactly by the
exponential-time-differencing Runge-Kutta scheme of Cox & Matthews (2002),
ETD2RK, with the forcing by the Stokes velocity ``A(r) rdot`` (evaluated at
the step's ends, on the spline: a chord velocity would lag by half a step,
an apparent inertia of ``h / 2``) and the rotation term as its nonlinearity:

    a = e^{Lh} xi_k + h phi_1(Lh) N(xi_k, t_k),
    xi_{k+1} = a + h phi_2(Lh) (N(a, t_{k+1}) - N(xi_k, t_k)),      N(xi, t) = -L A rdot (t) + omega(xi),

and the step's body displacement is the integral of the same interpolant,
``h phi_1 xi_k + h^2 phi_2 N_k + h^2 phi_3 (N(a, t_{k+1}) - N_k)``; poses are
the ordered product of their exponentials. The ``phi`` functions of every
step come from one batched symmetric eigendecomposition (``D K_bar`` is
similar to a symmetric positive definite matrix). The scheme is exact for
the linear part at any stiffness (``epsilon = 1e-3``, ``|Lh|`` ~ 50) and second
order in the rotation term, which dominates at large ``epsilon``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicSpline

from geogait.lie.groups import SE2
from geogait.systems.paddle import PaddleBoat
from geogait.systems.plants import Plant, PlantError, PlantRecord
from geogait.systems.simulate import poses_from_steps

__all__ = ["InertialPaddleBoat", "PADDLE_INERTIA", "INERTIAL_SUBSTEPS"]

#: Moment of inertia of the central body per unit mass, I_bar (thesis §4.2.4: 1).
PADDLE_INERTIA = 1.0
#: Fine steps per sample interval (the spline path is resolved between samples).
INERTIAL_SUBSTEPS = 4
#: phi_k(z) by its Taylor series (this many terms) where |z| is below _SERIES_BELOW: the closed forms cancel
#: there (phi_3 loses about eps / z^3), the series' truncation error is below |z|^12 / 15!.
_SERIES_TERMS, _SERIES_BELOW = 12, 0.5


def _rotation_term(xi):
    """``omega(xi) = (w v_y, -w v_x, 0)``: the body frame's rotation acting on the linear velocity."""
    out = np.zeros_like(xi)
    out[..., 0] = xi[..., 2] * xi[..., 1]
    out[..., 1] = -xi[..., 2] * xi[..., 0]
    return out


def _phi(k: int, z):
    """phi_k(z) = sum_j z^j / (j + k)! (the exponential-integrator functions) for real z <= 0, elementwise."""
    z = np.asarray(z, dtype=float)
    small = np.abs(z) < _SERIES_BELOW
    zs = np.where(small, z, 0.0)
    series = np.zeros_like(z)
    term = np.full_like(z, 1.0 / math.factorial(k))
    for j in range(_SERIES_TERMS):
        series = series + term
        term = term * zs / (j + k + 1)
    zb = np.where(small, -1.0, z)
    closed = np.expm1(zb)
    for j in range(1, k):  # subtract the first k terms of exp, then divide by z^k
        closed = closed - zb ** j / math.factorial(j)
    closed = closed / zb ** k if k else np.exp(zb)
    return np.where(small, series, closed)


def _phi_functions(K, scale, d):
    """``phi_0..3(L h)`` (each (S, 3, 3)) with ``L h = -scale D K``, by the symmetric eigenproblem.

    ``D K`` is similar to the symmetric positive definite ``S = D^1/2 K D^1/2``
    (``D`` diagonal positive, ``K`` symmetric positive definite), so with
    ``S = V diag(lam) V^T``, ``phi(L h) = D^1/2 V diag(phi(-scale lam)) V^T D^-1/2``:
    exact, vectorised over the steps, and stable at any stiffness.
    """
    root = np.sqrt(d)
    S = root[:, None] * K * root[None, :]
    lam, V = np.linalg.eigh(0.5 * (S + np.swapaxes(S, -1, -2)))
    z = -scale[:, None] * lam
    left = root[:, None] * V  # D^1/2 V
    right = np.swapaxes(V, -1, -2) / root[None, :]  # V^T D^-1/2
    return tuple((left * _phi(k, z)[:, None, :]) @ right for k in range(4))


def _etd2_recurrence(e0, hp1, hp2, h2p2, h2p3, Lf0, Lf1, xi0):
    """The ETD2RK steps of the module docstring, in plain floats (a sequential recurrence of 3-vectors).

    Returns the body velocities (S + 1, 3) at the step ends and the body displacements (S, 3).
    """
    S = e0.shape[0]
    mats = [m.reshape(S, 9).tolist() for m in (e0, hp1, hp2, h2p2, h2p3)]
    lf0, lf1 = Lf0.tolist(), Lf1.tolist()
    xs = [list(map(float, xi0))]
    ds = []

    def mv(m, v):
        return [m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
                m[6] * v[0] + m[7] * v[1] + m[8] * v[2]]

    x = xs[0]
    for k in range(S):  # a recurrence: each step starts from the last one's velocity
        E, P1, P2, Q2, Q3 = (m[k] for m in mats)
        f0, f1 = lf0[k], lf1[k]
        n0 = [f0[0] + x[2] * x[1], f0[1] - x[2] * x[0], f0[2]]
        ex, p1n = mv(E, x), mv(P1, n0)
        a = [ex[0] + p1n[0], ex[1] + p1n[1], ex[2] + p1n[2]]
        dn = [f1[0] + a[2] * a[1] - n0[0], f1[1] - a[2] * a[0] - n0[1], f1[2] - n0[2]]
        p2d = mv(P2, dn)
        disp1, disp2, disp3 = mv(P1, x), mv(Q2, n0), mv(Q3, dn)
        ds.append([disp1[i] + disp2[i] + disp3[i] for i in range(3)])
        x = [a[0] + p2d[0], a[1] + p2d[1], a[2] + p2d[2]]
        xs.append(x)
    return np.array(xs), np.array(ds)


class InertialPaddleBoat(Plant):
    """The paddle boat of eq. 4.37: a massive central body, massless paddles; see the module docstring.

    Parameters
    ----------
    epsilon : float
        Inertia-to-damping ratio ``m / c`` (> 0, time units); the thesis spans
        1e-3 .. 1e3. (``epsilon -> 0`` is the Stokes boat, a
        :class:`~geogait.systems.KinematicPlant` of :class:`PaddleBoat`.)
    boat : PaddleBoat, optional
        Geometry and drag (default ``PaddleBoat(n_segments)``).
    n_segments : int
        Segments per paddle when ``boat`` is not given (default 1).
    inertia : float
        ``I_bar`` (default :data:`PADDLE_INERTIA`).
    initial : ``"stokes"`` or ``"rest"``
        The first sample's body velocity: on the Stokes connection (default)
        or zero.
    substeps : int
        Fine steps per sample interval (default :data:`INERTIAL_SUBSTEPS`).

    Every joint is actuated and follows the set-points exactly. The record's
    cost rate is the Stokes power ``rdot^T M(r) rdot`` of the shape change
    (as :class:`~geogait.systems.InertialPlant`), its ``body_velocity`` the
    true one.
    """

    def __init__(self, epsilon: float, *, boat: PaddleBoat | None = None, n_segments: int = 1,
                 inertia: float = PADDLE_INERTIA, initial: str = "stokes", substeps: int = INERTIAL_SUBSTEPS):
        who = "InertialPaddleBoat"
        if isinstance(epsilon, bool) or not (np.isfinite(epsilon) and epsilon > 0):
            raise PlantError(f"{who}: epsilon must be a positive finite number (time units), got {epsilon!r}; "
                             "for epsilon = 0 use KinematicPlant(PaddleBoat(...))")
        if boat is None:
            boat = PaddleBoat(n_segments)
        if not isinstance(boat, PaddleBoat):
            raise PlantError(f"{who}: boat must be a PaddleBoat, got {type(boat).__name__}")
        if isinstance(inertia, bool) or not (np.isfinite(inertia) and inertia > 0):
            raise PlantError(f"{who}: inertia (I_bar) must be positive, got {inertia!r}")
        if initial not in ("stokes", "rest"):
            raise PlantError(f"{who}: initial must be 'stokes' or 'rest', got {initial!r}")
        if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
            raise PlantError(f"{who}: substeps must be a positive integer, got {substeps!r}")
        super().__init__(boat.shape_dim, None, SE2)
        self.system = boat
        self.epsilon, self.inertia, self.initial, self.substeps = float(epsilon), float(inertia), initial, int(substeps)
        self._D = np.array([1.0, 1.0, 1.0 / self.inertia])

    def __repr__(self):
        return (f"InertialPaddleBoat(epsilon={self.epsilon:g}, boat={self.system!r}, inertia={self.inertia:g}, "
                f"substeps={self.substeps})")

    def _resistance(self, r):
        """``K_bar = K / c`` (..., 3, 3) and the Stokes connection ``A = -K^-1 B`` (..., 3, n) at shapes r."""
        K, B = self.system.resistance(r)
        return K / self.system.drag_coefficient, -np.linalg.solve(K, B)

    def body_acceleration(self, r, rdot, xi):
        """``xi_dot`` of the module docstring's body-frame form of eq. 4.37, at (..., n), (..., n), (..., 3).

        Parameters
        ----------
        r : array_like, shape (..., n)
            Paddle joint angles, radians.
        rdot : array_like, shape (..., n)
            Their rates, rad per time unit.
        xi : array_like, shape (..., 3)
            Body velocity ``(v_x, v_y, w)`` in the body frame (body lengths and radians per time unit).

        Returns
        -------
        ndarray, shape (..., 3)
            ``xi_dot = -(1 / epsilon) D K_bar (xi - A(r) rdot) + (w v_y, -w v_x, 0)``.
        """
        K, A = self._resistance(np.asarray(r, dtype=float))
        lag = np.asarray(xi, dtype=float) - np.einsum("...ij,...j->...i", A, np.asarray(rdot, dtype=float))
        return (-self._D * np.einsum("...ij,...j->...i", K, lag) / self.epsilon
                + _rotation_term(np.asarray(xi, dtype=float)))

    def first_order_correction(self, r, rdot, rddot) -> np.ndarray:
        """``xi_1 = Q(r)(rdot, rdot) + P(r) rddot`` (..., 3): the slow manifold ``xi = A rdot + epsilon xi_1 + O(eps^2)``.

        Parameters
        ----------
        r : array_like, shape (..., n)
            Paddle joint angles, radians.
        rdot : array_like, shape (..., n)
            Their rates, rad per time unit.
        rddot : array_like, shape (..., n)
            Their accelerations, rad per time unit squared.

        Returns
        -------
        ndarray, shape (..., 3)
            The first-order correction ``xi_1`` (multiply by ``epsilon`` for the velocity change).
        """
        from geogait.models.derivatives import connection_jacobian  # geometry imports systems: resolved at call time

        r, rdot, rddot = (np.asarray(v, dtype=float) for v in (r, rdot, rddot))
        K, _ = self._resistance(r)
        A, dA = connection_jacobian(self.system.connection, r)  # dA[..., a, i, j] = d A^a_i / d r_j
        stokes = np.einsum("...ij,...j->...i", A, rdot)
        rhs = (_rotation_term(stokes) - np.einsum("...aij,...i,...j->...a", dA, rdot, rdot)
               - np.einsum("...ij,...j->...i", A, rddot))
        return np.linalg.solve(self._D[:, None] * K, rhs[..., None])[..., 0]

    def _run(self, t, commanded):
        s = self.substeps
        spline = CubicSpline(t, commanded, axis=0)
        h_coarse = np.diff(t)
        fine = np.concatenate([(t[:-1, None] + h_coarse[:, None] * np.arange(s) / s).reshape(-1), t[-1:]])
        rf = spline(fine)
        rf[::s] = commanded  # the set-points exactly
        h = np.diff(fine)
        K, _ = self._resistance(0.5 * (rf[1:] + rf[:-1]))  # frozen on each chord, at its midpoint
        _, A_nodes = self._resistance(rf)
        f = np.einsum("kij,kj->ki", A_nodes, spline(fine, 1))  # the Stokes velocity A(r) rdot at the nodes
        minus_L = self._D[:, None] * K / self.epsilon  # D K_bar / epsilon
        Lf0 = np.einsum("kij,kj->ki", minus_L, f[:-1])  # the forcing part of N at each chord's start ...
        Lf1 = np.einsum("kij,kj->ki", minus_L, f[1:])  # ... and end (linear in time in between)
        e0, p1, p2, p3 = _phi_functions(K, h / self.epsilon, self._D)
        hp1, hp2, h2p2, h2p3 = h[:, None, None] * p1, h[:, None, None] * p2, h[:, None, None] ** 2 * p2, \
            h[:, None, None] ** 2 * p3
        xi, steps = _etd2_recurrence(e0, hp1, hp2, h2p2, h2p3, Lf0, Lf1,
                                     f[0] if self.initial == "stokes" else np.zeros(3))
        g = poses_from_steps(steps, group=self.group)[::s]
        r = rf[::s]
        rdot = spline(t, 1)
        M = self.system.metric(r)
        power = np.einsum("ti,tij,tj->t", rdot, M, rdot)
        return PlantRecord(t=t, r=r, g=g, cost_rate=power, commanded=commanded, actuated=self.actuated,
                           group=self.group, rdot=rdot, body_velocity=xi[::s])
