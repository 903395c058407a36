"""geogait.systems.suds: the shape-underactuated dissipative swimmers of thesis §4.1.5.

The two line swimmers are checked against their physics written out independently here (the bodies'
drag forces and dissipated power, the printed eqs. 4.27-4.28, a resistive-force link model built on
LinkedDragSwimmer), the passive joints against their force balances, and all four cases against
energy (dissipation >= 0), relaxation to the springs' equilibrium and the scallop theorem.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss
from scipy.integrate import quad

from geogait.lie.groups import R1, SE2
from geogait.sources.runners import SimulatedTrialSource
from geogait.systems import (LinkedDragSwimmer, LockedJointSystem, NoisyGaitDriver, PassiveJointPlant,
                             PurcellSwimmer, simulate)
from geogait.systems.suds import (
    SUDS_SYSTEMS,
    LinearPassiveSwimmer,
    PushmepullyouSwimmer,
    SudsCase,
    linear_passive_case,
    pushmepullyou_case,
)

LINE_SYSTEMS = {
    "linear-passive": LinearPassiveSwimmer(),
    "linear-passive-other": LinearPassiveSwimmer(paddle_length=1.7, payload_length=0.8, drag=1.3,
                                                 drag_ratio=1.6),
    "pushmepullyou": PushmepullyouSwimmer(),
    "pushmepullyou-other": PushmepullyouSwimmer(link_length=1.4, drag_ratio=1.7),
}


def _line_shapes(system, rng, size):
    """Random shapes where the model is valid (the paddle's stem 0 < a < L)."""
    if isinstance(system, LinearPassiveSwimmer):
        a = rng.uniform(0.05, 0.95, size) * system.paddle_length
        return np.column_stack([a, rng.uniform(0.3, 2.0, size)])
    return rng.uniform(-3.0, 3.0, (size, 2))


def _replant(plant, **changes):
    """The same passive-joint plant with some options changed (initial state, stiffness, integrator)."""
    options = dict(stiffness=plant.stiffness, rest=plant.rest, damping=plant.damping, method=plant.method,
                   substeps=plant.substeps)
    options.update(changes)
    return PassiveJointPlant(plant.system, plant.actuated, **options)


def _run_gait(case, plant=None, cycles=4, per_cycle=100):
    """Noise-free run of the thesis drive (t = phi); the record and the net motion of every cycle."""
    plant = case.plant if plant is None else plant
    t = np.linspace(0.0, 2 * np.pi * cycles, cycles * per_cycle + 1)
    rec = plant.run(t, case.actuated_gait(t))
    nets = np.array([case.group.between(rec.g[k * per_cycle], rec.g[(k + 1) * per_cycle])
                     for k in range(cycles)])
    return rec, nets


# ------------------------------------------------------------------ the registry

def test_registry_builds_the_four_thesis_cases():
    expected = {  # name: (group, shape_dim, actuated joints, stiffness, rest, damping)
        "linear-passive": (R1, 2, [0], 1.0, 1.0, 1.0),
        "pushmepullyou": (R1, 2, [0], 1.0, 0.5, 0.0),
        "purcell3-passive": (SE2, 2, [0], 5.0, 0.0, 0.0),
        "purcell9-passive": (SE2, 8, [0, 1], 5.0, 0.0, 0.0),
    }
    assert set(SUDS_SYSTEMS) == set(expected)
    phi = np.linspace(0, 2 * np.pi, 7)
    for name, (group, n, act, k, rest, d) in expected.items():
        case = SUDS_SYSTEMS[name]()
        assert isinstance(case, SudsCase) and case.name == name and case.description
        assert isinstance(case.plant, PassiveJointPlant) and case.group is group is case.plant.group
        assert case.plant.shape_dim == n and np.flatnonzero(case.plant.actuated).tolist() == act
        np.testing.assert_array_equal(np.diag(case.plant.stiffness), k)
        np.testing.assert_array_equal(case.plant.rest, rest)
        np.testing.assert_array_equal(np.diag(case.plant.damping), d)
        assert case.actuated_gait(phi).shape == (7, len(act))
        with pytest.raises(AttributeError):
            case.name = "other"  # frozen
    # the thesis's drives r_u(t), t = phi
    np.testing.assert_allclose(SUDS_SYSTEMS["linear-passive"]().actuated_gait(phi)[:, 0], 1 + np.sin(phi) / 2)
    np.testing.assert_allclose(SUDS_SYSTEMS["pushmepullyou"]().actuated_gait(phi)[:, 0], 2 + np.sin(phi) / 2)
    np.testing.assert_allclose(SUDS_SYSTEMS["purcell3-passive"]().actuated_gait(phi)[:, 0], np.sin(phi))
    np.testing.assert_allclose(SUDS_SYSTEMS["purcell9-passive"]().actuated_gait(phi),
                               np.column_stack([np.sin(phi), np.cos(phi)]))
    # Purcell: unit total length (links 1/N: "segment length 1/(2N)" is the half-length), drag ratio 2
    for name, N in (("purcell3-passive", 3), ("purcell9-passive", 9)):
        sw = SUDS_SYSTEMS[name]().plant.system
        assert isinstance(sw, PurcellSwimmer) and sw.n_links == N and sw.drag_ratio == 2.0
        np.testing.assert_allclose(sw.lengths, 1.0 / N)


# ------------------------------------------------------------------ connection and metric

@pytest.mark.parametrize("name", sorted(LINE_SYSTEMS))
def test_metric_is_symmetric_positive_definite(name):
    system = LINE_SYSTEMS[name]
    r = _line_shapes(system, np.random.default_rng(1), 200)
    A, M = system.connection_and_metric(r)
    assert A.shape == (200, 1, 2) and M.shape == (200, 2, 2) and system.group is R1
    np.testing.assert_array_equal(M, np.swapaxes(M, -1, -2))
    assert np.linalg.eigvalsh(M).min() > 1e-3 * np.linalg.eigvalsh(M).max()
    # batched over any leading axes, and the separate accessors agree
    np.testing.assert_allclose(system.metric(r.reshape(10, 20, 2)), M.reshape(10, 20, 2, 2), rtol=1e-15)
    np.testing.assert_allclose(system.connection(r[3]), A[3], rtol=1e-15)


@pytest.mark.parametrize("name", sorted(LINE_SYSTEMS))
def test_complex_step_matches_central_differences(name):
    system = LINE_SYSTEMS[name]
    r = _line_shapes(system, np.random.default_rng(2), 5)
    h_cs, h_fd = 1e-30, 1e-6
    A0, M0 = system.connection_and_metric(r)
    for j in range(2):
        e = np.eye(2)[j]
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # e.g. ComplexWarning: an imaginary part was dropped
            Ac, Mc = system.connection_and_metric(r + 1j * h_cs * e)
        assert Ac.dtype == Mc.dtype == np.complex128
        np.testing.assert_allclose(Ac.real, A0, rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(Mc.real, M0, rtol=1e-14, atol=1e-15)
        Ap, Mp = system.connection_and_metric(r + h_fd * e)
        Am, Mm = system.connection_and_metric(r - h_fd * e)
        np.testing.assert_allclose(Ac.imag / h_cs, (Ap - Am) / (2 * h_fd), rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(Mc.imag / h_cs, (Mp - Mm) / (2 * h_fd), rtol=1e-6, atol=1e-8)
    # the linear swimmer's fields do not depend on the spring's length; the pushmepullyou's do
    dA = system.connection_and_metric(r + 1j * h_cs * np.eye(2)[1])[0].imag
    assert (np.abs(dA).max() == 0) == isinstance(system, LinearPassiveSwimmer)


def _linear_swimmer_motion(sw, a, adot, sdot):
    """Independent model: payload, crossbar and stretching stem; xdot from zero net force, and the power."""
    c, L, l, rho = sw.drag, sw.paddle_length, sw.payload_length, sw.drag_ratio
    h, hdot = L - a, -adot
    # forces along x: payload -c l xdot; crossbar -rho c h (xdot + sdot); stem -c a (xdot + sdot + adot/2)
    xdot = -(rho * c * h * sdot + c * a * (sdot + adot / 2)) / (c * l + rho * c * h + c * a)
    vj = xdot + sdot
    nodes, weights = leggauss(6)  # exact for these quadratic integrands
    sig = 0.5 * (nodes + 1.0) * a  # along the stem, from the junction
    stem = 0.5 * a * np.sum(weights * c * (vj + sig / a * adot) ** 2)
    eta = 0.5 * nodes * h  # along the crossbar, from its centre: it stretches along y
    stretch = 0.5 * h * np.sum(weights * c * (eta / h * hdot) ** 2)
    power = c * l * xdot**2 + rho * c * h * vj**2 + stem + stretch
    return xdot, power


def test_linear_swimmer_connection_and_metric_come_from_the_bodies_drag():
    rng = np.random.default_rng(3)
    for sw in (LINE_SYSTEMS["linear-passive"], LINE_SYSTEMS["linear-passive-other"]):
        for r in _line_shapes(sw, rng, 20):
            A, M = sw.connection_and_metric(r)
            for rdot in rng.normal(size=(4, 2)):
                xdot, power = _linear_swimmer_motion(sw, r[0], *rdot)
                np.testing.assert_allclose(A[0] @ rdot, xdot, rtol=1e-12, atol=1e-14)
                np.testing.assert_allclose(rdot @ M @ rdot, power, rtol=1e-12)
    # an isotropic paddle (drag ratio 1) has constant total drag c L: its connection is exact (flat), no gait swims
    flat = LinearPassiveSwimmer(drag_ratio=1.0)
    r = _line_shapes(flat, rng, 10)
    dAp_da = flat.connection(r + 1j * 1e-30 * np.eye(2)[0]).imag[:, 0, 1] / 1e-30
    dAu_ds = flat.connection(r + 1j * 1e-30 * np.eye(2)[1]).imag[:, 0, 0] / 1e-30
    np.testing.assert_allclose(dAp_da - dAu_ds, 0.0, atol=1e-14)
    curved = LINE_SYSTEMS["linear-passive"].connection(r + 1j * 1e-30 * np.eye(2)[0]).imag[:, 0, 1] / 1e-30
    assert np.all(np.abs(curved) > 1e-2)


class _PushmepullyouLinks(LinkedDragSwimmer):
    """The pushmepullyou as five resistive-force links in the plane: central link, rear pair, front pair."""

    shape_dim = 2

    def __init__(self, L, drag_ratio):
        super().__init__(np.full(5, L), drag_ratio)
        self.L = L

    def link_frames(self, r):
        L, ru, rp = self.L, r[..., 0], r[..., 1]
        zero, one = np.zeros_like(ru), np.ones_like(ru)
        p, beta, dp, dbeta = [], [], [], []
        p.append(np.stack([zero, zero], -1)); beta.append(zero)
        dp.append(np.zeros(ru.shape + (2, 2), dtype=r.dtype)); dbeta.append(np.stack([zero, zero], -1))
        for side in (1.0, -1.0):
            # rear arm, hinged at (-L/2, 0), direction pi -+ r_p
            p.append(np.stack([-L / 2 - L / 2 * np.cos(rp), side * L / 2 * np.sin(rp)], -1))
            beta.append(np.pi - side * rp)
            d = np.zeros(ru.shape + (2, 2), dtype=r.dtype)
            d[..., 0, 1], d[..., 1, 1] = L / 2 * np.sin(rp), side * L / 2 * np.cos(rp)
            dp.append(d); dbeta.append(np.stack([zero, -side * one], -1))
            # front arm, hinged at (L/2, 0), direction +- r_u
            p.append(np.stack([L / 2 + L / 2 * np.cos(ru), side * L / 2 * np.sin(ru)], -1))
            beta.append(side * ru)
            d = np.zeros(ru.shape + (2, 2), dtype=r.dtype)
            d[..., 0, 0], d[..., 1, 0] = -L / 2 * np.sin(ru), side * L / 2 * np.cos(ru)
            dp.append(d); dbeta.append(np.stack([side * one, zero], -1))
        return np.stack(p, -2), np.stack(beta, -1), np.stack(dp, -3), np.stack(dbeta, -2)


def test_pushmepullyou_matches_eqs_4_27_4_28_and_a_planar_link_model():
    rng = np.random.default_rng(4)
    r = _line_shapes(PushmepullyouSwimmer(), rng, 50)
    ru, rp = r[:, 0], r[:, 1]  # thesis r_2 (front, actuated) and r_1 (rear, passive)
    for L in (1.0, 0.7):
        A = PushmepullyouSwimmer(link_length=L).connection(r)[:, 0]
        s1, c1, s2, c2 = np.sin(rp), np.cos(rp), np.sin(ru), np.cos(ru)
        alpha = 1.0 / (0.5 + c1**2 + 2 * s1**2 + c2**2 + 2 * s2**2)  # eq. 4.28
        # eq. 4.27: xdot = alpha [-L s_1, L s_2] (rdot_1, rdot_2), reordered to (r_u, r_p)
        np.testing.assert_allclose(A, np.column_stack([alpha * L * s2, -alpha * L * s1]), rtol=1e-13)
    for L, rho in ((1.0, 2.0), (1.4, 1.7)):
        mine = PushmepullyouSwimmer(link_length=L, drag_ratio=rho)
        A_links, M_links = _PushmepullyouLinks(L, rho).connection_and_metric(r)
        A, M = mine.connection_and_metric(r)
        np.testing.assert_allclose(A_links[:, 1:], 0.0, atol=1e-13)  # symmetry: no sideways or turning motion
        np.testing.assert_allclose(A_links[:, :1], A, rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(M_links, M, rtol=1e-11, atol=1e-13)


# ------------------------------------------------------------------ passive joints: force balance

def test_passive_rate_satisfies_the_derived_force_balances():
    rng = np.random.default_rng(5)
    # linear swimmer (non-thesis constants, so every term counts): the spring-damper tension T pulls the
    # payload forward (c l xdot = T) and the paddle back (its drag + T = 0)
    k, d, lk = 2.5, 0.3, 0.8
    case = linear_passive_case(stiffness=k, damping=d, rest=lk, paddle_length=1.7, payload_length=0.8,
                               drag=1.3, drag_ratio=1.6)
    sw = case.plant.system
    c, L, l, rho = sw.drag, sw.paddle_length, sw.payload_length, sw.drag_ratio
    r = _line_shapes(sw, rng, 30)
    adot = rng.normal(size=30)
    sdot = case.plant.passive_rate(r, adot[:, None])[:, 0]
    a, s = r[:, 0], r[:, 1]
    xdot = np.array([_linear_swimmer_motion(sw, a[i], adot[i], sdot[i])[0] for i in range(30)])
    tension = k * (s - lk) + d * sdot
    np.testing.assert_allclose(c * l * xdot, tension, rtol=1e-11, atol=1e-13)
    paddle = -rho * c * (L - a) * (xdot + sdot) - c * a * (xdot + sdot + adot / 2) - tension
    np.testing.assert_allclose(paddle, 0.0, atol=1e-12)
    assert np.abs(sdot).min() > 0  # not trivially zero

    # pushmepullyou (drag ratio 2): eq. 4.29 corrected, k (r_1 - r_k) + d rdot_1 = -2 L^2 s_1 xdot - 4/3 L^3 rdot_1
    k, rk, d, L = 1.7, 0.4, 0.2, 1.3
    case = pushmepullyou_case(stiffness=k, rest=rk, damping=d, link_length=L)
    r = _line_shapes(case.plant.system, rng, 30)
    r2dot = rng.normal(size=30)
    r1dot = case.plant.passive_rate(r, r2dot[:, None])[:, 0]
    r2, r1 = r[:, 0], r[:, 1]
    s1, c1, s2, c2 = np.sin(r1), np.cos(r1), np.sin(r2), np.cos(r2)
    alpha = 1.0 / (0.5 + c1**2 + 2 * s1**2 + c2**2 + 2 * s2**2)
    xdot = alpha * L * (-s1 * r1dot + s2 * r2dot)  # eq. 4.27
    np.testing.assert_allclose(k * (r1 - rk) + d * r1dot, -2 * L**2 * s1 * xdot - 4 / 3 * L**3 * r1dot,
                               rtol=1e-11, atol=1e-12)


# ------------------------------------------------------------------ energy

@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n.startswith("purcell9") else n
                                  for n in sorted(SUDS_SYSTEMS)])
@pytest.mark.slow
def test_dissipated_power_is_nonnegative_along_a_noisy_trial(name):
    case = SUDS_SYSTEMS[name]()
    traj = SimulatedTrialSource(case.plant).run(case.actuated_gait, 2, np.random.default_rng(6))
    assert traj.group is case.group and traj.n_actuated == case.plant.n_actuated
    assert np.all(traj.cost_rate >= 0) and traj.cost_rate.mean() > 0
    # the plant's cost is the bodies' dissipation plus the dampers': for the line swimmers, check it against
    # the power of the bodies' drag written out here, at the record's own shape velocities
    if name == "linear-passive":
        rng = np.random.default_rng(7)
        drv = NoisyGaitDriver(case.actuated_gait).sample(2, rng)
        rec = case.plant.run(drv.t, drv.r)
        d = case.plant.damping[0, 0]
        power = np.array([_linear_swimmer_motion(case.plant.system, r[0], *rd)[1]
                          for r, rd in zip(rec.r, rec.rdot)])
        np.testing.assert_allclose(rec.cost_rate, power + d * rec.rdot[:, 1] ** 2, rtol=1e-10)


# ------------------------------------------------------------------ relaxation with the actuators still

@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n.startswith("purcell9") else n
                                  for n in sorted(SUDS_SYSTEMS)])
@pytest.mark.slow
def test_passive_joints_relax_to_rest_and_the_body_stops(name):
    case = SUDS_SYSTEMS[name]()
    plant0 = case.plant
    kick = 0.3 if plant0.group is R1 else 0.1
    initial = plant0.rest + kick * np.linspace(1.0, -0.5, plant0.rest.size)
    plant = _replant(plant0, initial=initial)
    T = 30.0 if plant0.group is R1 else 0.2  # the Purcell springs relax within ~1e-2 time units
    t = np.linspace(0.0, T, 3001 if plant0.group is R1 else 401)
    u = np.tile(case.actuated_gait(np.zeros(1)), (t.size, 1))
    rec = plant.run(t, u)
    passive = rec.r[:, plant.passive]
    np.testing.assert_array_equal(rec.r[:, plant.actuated], u)
    np.testing.assert_allclose(passive[-1], plant.rest, atol=1e-9)
    assert np.abs(passive[0] - plant.rest).max() > 0.05
    step = plant.group.between(rec.g[-2], rec.g[-1])
    assert np.abs(step).max() < 1e-10  # the body has stopped ...
    assert np.abs(plant.group.between(rec.g[0], rec.g[-1])).max() > 1e-4  # ... after moving
    sw, u0 = plant.system, u[0]
    if name == "linear-passive":
        # A and M do not depend on s: s - l_k decays as exp(-k t / (M_pp + d)); the body moves A_p (l_k - s_0)
        A, M = sw.connection_and_metric(np.array([u0[0], 1.0]))
        lam = plant.stiffness[0, 0] / (M[1, 1] + plant.damping[0, 0])
        np.testing.assert_allclose(passive[:, 0] - plant.rest[0], kick * np.exp(-lam * t), atol=2e-6)
        np.testing.assert_allclose(rec.g[-1, 0] - rec.g[0, 0], A[0, 1] * (plant.rest[0] - initial[0]), rtol=1e-7)
    if name == "pushmepullyou":
        # the body's displacement is the line integral of the connection along the passive path
        dx = quad(lambda q: sw.connection(np.array([u0[0], q]))[0, 1], initial[0], plant.rest[0],
                  epsabs=1e-13)[0]
        np.testing.assert_allclose(rec.g[-1, 0] - rec.g[0, 0], dx, rtol=1e-5)


# ------------------------------------------------------------------ scallop theorem

@pytest.mark.parametrize("name", ["linear-passive", "pushmepullyou", "purcell3-passive"])
def test_with_the_passive_joint_locked_one_shape_variable_cannot_move(name):
    """Locking the single passive joint leaves one shape variable: the thesis drive is reciprocal, no net motion."""
    case = SUDS_SYSTEMS[name]()
    p = int(np.flatnonzero(case.plant.passive)[0])
    locked = LockedJointSystem(case.plant.system, p, case.plant.rest[0])
    t = np.linspace(0.0, 2 * np.pi, 101)
    sim = simulate(locked, t, case.actuated_gait(t), group=case.group)
    span = np.abs(sim.g).max()
    assert span > 1e-3  # it moves during the cycle ...
    np.testing.assert_allclose(case.group.between(sim.g[0], sim.g[-1]), 0.0, atol=1e-13 * max(span, 1.0))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["linear-passive", "pushmepullyou"])
def test_stiffening_the_spring_makes_the_line_swimmers_reciprocal(name):
    """Net motion per cycle (periodic steady state) is positive and falls like 1/k as the spring stiffens.

    A rigid passive joint leaves a one-dimensional shape path (no net motion); a spring of stiffness k
    lets the passive coordinate lag the drive by O(1/k), enclosing an area of order 1/k.
    """
    make = SUDS_SYSTEMS[name]
    stiffness = [1.0, 10.0, 100.0, 1000.0]
    nets = []
    for k in stiffness:
        _, per_cycle = _run_gait(make(stiffness=k), cycles=5)
        assert np.all(per_cycle[1:, 0] > 0)  # a definite sign, every cycle
        np.testing.assert_allclose(per_cycle[-1], per_cycle[-2], rtol=1e-4)  # the steady state is reached
        nets.append(per_cycle[-1, 0])
    nets = np.array(nets)
    assert np.all(np.diff(nets) < 0) and nets[-1] < 0.01 * nets[0]
    kn = np.array(stiffness) * nets
    assert abs(kn[-1] / kn[-2] - 1.0) < 0.02  # net ~ C / k for stiff springs


# ------------------------------------------------------------------ the thesis drives

@pytest.mark.slow
def test_net_motion_per_cycle_agrees_with_an_adaptive_integrator():
    """The thesis drives move the body: the default (midpoint) plant's steady net motion per cycle equals
    that of the same plant integrated by Radau (an independent scheme) to 1 %, and the passive joints move."""
    from geogait.systems import PassiveJointPlant

    for name in ("linear-passive", "pushmepullyou", "purcell3-passive", "purcell9-passive"):
        case = SUDS_SYSTEMS[name]()
        p = case.plant
        radau = PassiveJointPlant(p.system, p.actuated, stiffness=p.stiffness, rest=p.rest, damping=p.damping,
                                  method="Radau")
        rec, nets = _run_gait(case, cycles=3)
        _, ref = _run_gait(case, plant=radau, cycles=3)
        scale = np.abs(ref[-1][:2]).max()
        assert scale > 1e-5
        np.testing.assert_allclose(nets[-1], ref[-1], rtol=0, atol=1e-2 * scale)
        if case.group is SE2:
            assert abs(nets[-1][2]) < 1e-7  # symmetric drives: no net rotation
            assert np.abs(rec.r[:, case.plant.passive]).max() > 1e-4  # the passive joints do move


def test_the_line_cases_refuse_an_unknown_keyword_naming_it_and_the_options():
    """A misspelt option of linear_passive_case / pushmepullyou_case is refused (UnknownOptionError, not
    the swimmer's bare TypeError), naming it, the closest option and every option the case takes."""
    from geogait.errors import UnknownOptionError

    with pytest.raises(UnknownOptionError, match=r"'padle_length' \(did you mean 'paddle_length'\?\)") as info:
        linear_passive_case(padle_length=1.7)
    for name in ("stiffness", "damping", "rest", "paddle_length", "payload_length", "drag", "drag_ratio"):
        assert name in str(info.value)
    with pytest.raises(UnknownOptionError, match=r"'link_lenght' \(did you mean 'link_length'\?\)") as info:
        pushmepullyou_case(link_lenght=1.3)
    for name in ("stiffness", "rest", "damping", "link_length", "drag_ratio"):
        assert name in str(info.value)
    assert linear_passive_case(drag=1.3).plant.system.drag == 1.3  # known options still pass through
    assert pushmepullyou_case(link_length=1.3).plant.system.link_length == 1.3
