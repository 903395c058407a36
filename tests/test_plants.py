"""geogait.systems.plants: the stage between the set-point driver and the body.

Checked against exact solutions (linear test systems), physics (force balance, energy), limits
(infinitely stiff springs, vanishing inertia, infinitely fast servos) and the bit-identity of the
kinematic plant with the simulator that produced every figure so far.
"""

from __future__ import annotations

import numpy as np
import pytest

from geogait.errors import UnknownOptionError

from geogait.lie.groups import R1
from geogait.sources.runners import SimulatedTrialSource
from geogait.systems import (
    InertialPlant,
    KinematicPlant,
    NoisyGaitDriver,
    PassiveJointPlant,
    Plant,
    PlantError,
    PlantRecord,
    PurcellSwimmer,
    ServoPlant,
    StokesianSystem,
    purcell_x_extremal_gait,
    simulate,
)
from geogait.data.trajectory import Trajectory



class LinearSwimmer(StokesianSystem):
    """Constant connection (joint 0 pushes the body along x, joint 1 does nothing) and metric I."""

    shape_dim = 2

    def connection(self, r):
        r = np.asarray(r, dtype=float)
        A = np.zeros(r.shape[:-1] + (3, 2))
        A[..., 0, 0] = 1.0
        return A

    def metric(self, r):
        r = np.asarray(r, dtype=float)
        return np.broadcast_to(np.eye(2), r.shape[:-1] + (2, 2)).copy()


def one_joint(phi):
    return np.sin(np.asarray(phi))[..., None]


# ------------------------------------------------------------------ kinematic plant and the source

def test_kinematic_plant_and_source_are_bit_identical_to_the_simulator():
    sw, gait = PurcellSwimmer(3), purcell_x_extremal_gait()
    rec = NoisyGaitDriver(gait).sample(4, np.random.default_rng(5))
    sim = simulate(sw, rec.t, rec.r)
    out = KinematicPlant(sw).run(rec.t, rec.r)
    for name, ref in (("t", sim.t), ("r", sim.r), ("g", sim.g), ("cost_rate", sim.power)):
        np.testing.assert_array_equal(getattr(out, name), ref, err_msg=name)
    np.testing.assert_array_equal(out.commanded, rec.r)
    a = SimulatedTrialSource(sw).run(gait, 4, np.random.default_rng(5))
    b = SimulatedTrialSource(KinematicPlant(sw)).run(gait, 4, np.random.default_rng(5))
    ref = sim.trajectory()
    for traj in (a, b):
        for name in ("t", "r", "g", "cost_rate", "rdot", "body_velocity"):
            np.testing.assert_array_equal(getattr(traj, name), getattr(ref, name), err_msg=name)
    assert repr(SimulatedTrialSource(sw, eta=0.01)) == f"SimulatedTrialSource({sw!r}, {{'eta': 0.01}})"


@pytest.mark.slow
def test_trajectory_records_setpoints_and_joint_roles():
    sw = PurcellSwimmer(3)
    traj = SimulatedTrialSource(sw).run(purcell_x_extremal_gait(), 2, np.random.default_rng(0))
    np.testing.assert_array_equal(traj.commanded, traj.r)
    np.testing.assert_array_equal(traj.actuated_mask, [True, True])
    plant = PassiveJointPlant(sw, [False, True], stiffness=0.05)
    traj = SimulatedTrialSource(plant).run(one_joint, 2, np.random.default_rng(0))
    assert traj.commanded.shape == (traj.n_samples, 1) and traj.n_actuated == 1
    np.testing.assert_array_equal(traj.passive_mask, [True, False])
    np.testing.assert_array_equal(traj.r[:, 1], traj.commanded[:, 0])
    assert np.ptp(traj.r[:, 0]) > 1e-3  # the passive joint moved, driven by the other


class HalfwayPlant(Plant):
    """Test-only plant: the joints go half way to each set-point; poses by the kinematic plant."""

    def __init__(self, system):
        super().__init__(system.shape_dim)
        self.inner = KinematicPlant(system)

    def _run(self, t, commanded):
        record = self.inner.run(t, 0.5 * commanded)
        return PlantRecord(t=t, r=record.r, g=record.g, cost_rate=record.cost_rate, commanded=commanded,
                           actuated=self.actuated, group=self.group)


def test_a_new_plant_needs_no_edit_of_existing_code():
    sw, gait = PurcellSwimmer(3), purcell_x_extremal_gait()
    traj = SimulatedTrialSource(HalfwayPlant(sw), eta=0.0).run(gait, 2, np.random.default_rng(0))
    phi = 2 * np.pi * traj.t / (2 * np.pi)
    np.testing.assert_allclose(traj.r, 0.5 * gait(phi), atol=1e-12)
    expected = simulate(sw, traj.t, 0.5 * gait(phi)).g
    np.testing.assert_allclose(traj.g, expected, atol=1e-12)
    np.testing.assert_allclose(traj.commanded, gait(phi), atol=1e-12)


def test_source_and_plant_input_errors_name_the_problem():
    sw = PurcellSwimmer(3)
    plant = PassiveJointPlant(sw, [True, False], stiffness=1.0)
    with pytest.raises(ValueError, match="1 actuated joints"):
        SimulatedTrialSource(plant).run(purcell_x_extremal_gait(), 1, np.random.default_rng(0))
    with pytest.raises(UnknownOptionError, match="unknown option 'sigma'.*alpha, eta"):
        SimulatedTrialSource(sw, sigma=1.0)
    with pytest.raises(TypeError, match="StokesianSystem or a Plant"):
        SimulatedTrialSource("purcell")
    t = np.linspace(0, 1, 10)
    with pytest.raises(PlantError, match=r"r_commanded \(T, 1\)"):
        plant.run(t, np.zeros((10, 2)))
    with pytest.raises(PlantError, match="not finite"):
        plant.run(t, np.full(10, np.nan))
    with pytest.raises(PlantError, match="strictly increasing"):
        plant.run(t[::-1], np.zeros(10))
    with pytest.raises(PlantError, match="every joint is actuated"):
        PassiveJointPlant(sw, [True, True], stiffness=1.0)
    with pytest.raises(PlantError, match="positive definite"):
        PassiveJointPlant(sw, [0], stiffness=0.0)
    with pytest.raises(PlantError, match="semidefinite"):
        PassiveJointPlant(sw, [0], stiffness=1.0, damping=-1.0)
    with pytest.raises(PlantError, match="distinct"):
        PassiveJointPlant(sw, [0, 0], stiffness=1.0)
    with pytest.raises(PlantError, match="epsilon"):
        InertialPlant(sw, -1.0)
    with pytest.raises(PlantError, match="time_constant"):
        ServoPlant(KinematicPlant(sw), time_constant=0.0)
    assert isinstance(PlantError("x"), ValueError)
    np.testing.assert_array_equal(PassiveJointPlant(sw, [-2], stiffness=1.0).actuated, [True, False])


class LineSwimmer(LinearSwimmer):
    """LinearSwimmer on the line R^1: joint 0 pushes the body along x."""

    group = R1

    def connection(self, r):
        return super().connection(r)[..., :1, :]


def test_plants_move_the_body_on_the_systems_group():
    t = np.linspace(0.0, 2.0, 41)
    u = np.sin(t)
    for plant in (KinematicPlant(LineSwimmer()), InertialPlant(LineSwimmer(), 0.0),
                  PassiveJointPlant(LineSwimmer(), [True, False], stiffness=1.0)):
        assert plant.group is R1
        rec = plant.run(t, u if plant.n_actuated == 1 else np.column_stack([u, np.zeros_like(u)]))
        assert rec.group is R1 and rec.g.shape == (41, 1)
        np.testing.assert_allclose(rec.g[:, 0], u - u[0], atol=1e-14)  # x = r_0 on every chord
        traj = rec.trajectory()
        assert isinstance(traj, Trajectory) and traj.group is R1


# ------------------------------------------------------------------ passive joints (thesis §4.1)

def test_passive_joint_stays_at_rest_while_the_actuated_joint_is_still():
    sw = PurcellSwimmer(3)
    t = np.linspace(0, 10, 101)
    rec = PassiveJointPlant(sw, [True, False], stiffness=0.5, rest=0.3, damping=0.1).run(t, np.full(101, 0.7))
    np.testing.assert_array_equal(rec.r, np.tile([0.7, 0.3], (101, 1)))
    np.testing.assert_array_equal(rec.g, np.zeros((101, 3)))
    np.testing.assert_array_equal(rec.cost_rate, np.zeros(101))


def _sine_run(plant, period=2 * np.pi, cycles=3, per_cycle=100):
    t = np.linspace(0, cycles * period, cycles * per_cycle + 1)
    return plant.run(t, np.sin(2 * np.pi * t / period))


@pytest.mark.slow
def test_passive_dynamics_follow_their_rate_and_balance_energy_over_a_cycle():
    sw = PurcellSwimmer(3)
    K, D = 0.02, 0.005
    plant = PassiveJointPlant(sw, [True, False], stiffness=K, damping=D, substeps=4)
    rec = _sine_run(plant)
    u, p = rec.r[:, 0], rec.r[:, 1]
    ud, pd = rec.rdot[:, 0], rec.rdot[:, 1]
    M = sw.metric(rec.r)
    # the force balance itself is the plant's own formula for rdot_p at the samples, so restating it
    # here would prove nothing: test_passive_plant_converges_at_second_order_to_an_independent_integration
    # checks the motion against the ODE written out independently.
    # The integrated passive angle is the integral of the recorded rate (not just any curve)
    np.testing.assert_allclose(np.gradient(p, rec.t, edge_order=2)[5:-5], pd[5:-5], atol=2e-3 * np.abs(pd).max())
    # actuator power (joint torque times rate) = body + damper dissipation + rate of spring energy
    actuator_power = ud * (M[:, 0, 0] * ud + M[:, 0, 1] * pd)
    assert np.all(rec.cost_rate >= 0) and rec.cost_rate.sum() > 0
    # over the last (periodic) cycle the spring gives back what it stored: work in = dissipation
    last = rec.t >= rec.t[-1] - 2 * np.pi
    work = np.trapezoid(actuator_power[last], rec.t[last])
    dissipated = np.trapezoid(rec.cost_rate[last], rec.t[last])
    assert work > 0 and abs(work - dissipated) < 1e-3 * dissipated


def _reference_passive_motion(system, K, D, period, t):
    """Passive angle, poses and cost rate by scipy's Radau on the ODE written out here from M(r), A(r).

    The actuated joint is ``u = sin(2 pi t / period)`` exactly (not the plant's spline); the
    passive row of the balance, ``M_10 udot + (M_11 + D) pdot = -K p``, gives ``pdot``; the pose
    (x, y, theta) follows ``xi = A(r) rdot`` rotated into the world frame. Nothing here calls
    the plant.
    """
    from scipy.integrate import solve_ivp

    w = 2 * np.pi / period

    def rates(time, p):
        r = np.array([np.sin(w * time), p])
        ud = w * np.cos(w * time)
        M = system.metric(r)
        pd = -(M[1, 0] * ud + K * p) / (M[1, 1] + D)
        return r, np.array([ud, pd]), M

    def rhs(time, y):
        _, rdot, _ = rates(time, y[0])
        xi = system.connection(np.array([np.sin(w * time), y[0]])) @ rdot
        c, s = np.cos(y[3]), np.sin(y[3])
        return [rdot[1], c * xi[0] - s * xi[1], s * xi[0] + c * xi[1], xi[2]]

    sol = solve_ivp(rhs, (t[0], t[-1]), np.zeros(4), method="Radau", t_eval=t, rtol=1e-10, atol=1e-12)
    assert sol.success, sol.message
    p, g = sol.y[0], sol.y[1:].T
    cost = np.empty_like(t)
    for k, time in enumerate(t):
        _, rdot, M = rates(time, p[k])
        cost[k] = rdot @ M @ rdot + D * rdot[1] ** 2
    return p, g, cost


@pytest.mark.slow
def test_passive_plant_converges_at_second_order_to_an_independent_integration():
    """The default (midpoint, one step per sample) plant against Radau on the ODE written out in the test."""
    sw = PurcellSwimmer(3)
    K, D, period, cycles = 0.02, 0.005, 2 * np.pi, 2
    finest = np.linspace(0, cycles * period, cycles * 100 + 1)
    p_ref, g_ref, cost_ref = _reference_passive_motion(sw, K, D, period, finest)  # once, on the finest grid
    errors = []
    for every in (4, 2, 1):  # 25, 50 and 100 samples per cycle
        rec = _sine_run(PassiveJointPlant(sw, [True, False], stiffness=K, damping=D), period, cycles,
                        100 // every)
        np.testing.assert_allclose(rec.t, finest[::every], rtol=0, atol=1e-14)
        p, g, cost = p_ref[::every], g_ref[::every], cost_ref[::every]
        np.testing.assert_allclose(rec.r[:, 0], np.sin(2 * np.pi * rec.t / period), atol=1e-15)
        errors.append([np.abs(rec.r[:, 1] - p).max(), np.abs(rec.g - g).max(), np.abs(rec.cost_rate - cost).max()])
    errors = np.array(errors)
    ratios = errors[:-1] / errors[1:]  # halving the step: 4 times smaller errors at second order
    assert np.all((3.2 < ratios) & (ratios < 4.8)), (errors, ratios)
    assert np.ptp(p) > 0.1 and np.abs(g).max() > 0.01  # the passive joint and the body really move
    assert np.all(errors[-1] < 1e-3 * np.array([np.ptp(p), np.abs(g).max(), cost.max()])), errors


@pytest.mark.slow
def test_infinitely_stiff_passive_joint_is_a_locked_joint():
    """K -> inf: the joint stays at rest (deviation ~ 1/K) and the motion is the kinematic one."""
    sw = PurcellSwimmer(3)
    t = np.linspace(0, 4 * np.pi, 201)
    u = np.sin(t)
    locked = KinematicPlant(sw).run(t, np.column_stack([u, np.full_like(u, 0.4)]))
    dev, pose = [], []
    for K in (1e2, 1e3, 1e4):
        rec = PassiveJointPlant(sw, [True, False], stiffness=K, rest=0.4).run(t, u)
        dev.append(np.abs(rec.r[:, 1] - 0.4).max())
        pose.append(np.abs(rec.g - locked.g).max())
    assert dev[0] > 0 and 7 < dev[0] / dev[1] < 13 and 7 < dev[1] / dev[2] < 13  # first order in 1/K
    assert 7 < pose[0] / pose[1] < 13 and pose[2] < 1e-6
    # the locked 3-link swimmer sways within a cycle (so the pose check has teeth) but, with one
    # joint left, cannot move over whole cycles: the scallop theorem (thesis §3.8)
    assert np.abs(locked.g).max() > 1e-3 and np.abs(locked.g[-1]).max() < 1e-12


@pytest.mark.slow
def test_passive_plant_is_rate_independent():
    """Running the same path twice as slowly with half the stiffness gives the same motion."""
    sw = PurcellSwimmer(3)
    fast = _sine_run(PassiveJointPlant(sw, [True, False], stiffness=0.04, damping=0.01), period=2.0)
    slow = _sine_run(PassiveJointPlant(sw, [True, False], stiffness=0.02, damping=0.01), period=4.0)
    np.testing.assert_allclose(slow.r, fast.r, atol=1e-13)
    np.testing.assert_allclose(slow.g, fast.g, atol=1e-13)
    np.testing.assert_allclose(slow.cost_rate, fast.cost_rate / 4, rtol=1e-9, atol=1e-16)
    assert np.ptp(fast.r[:, 1]) > 0.01


@pytest.mark.slow
def test_midpoint_scheme_converges_at_second_order_to_an_adaptive_solution():
    sw = PurcellSwimmer(3)
    t = np.linspace(0, 2 * np.pi, 41)
    u = np.sin(t)
    kw = dict(stiffness=0.05, damping=0.01)
    ref = PassiveJointPlant(sw, [True, False], method="Radau", rtol=1e-11, atol=1e-13, **kw).run(t, u)
    err = [np.abs(PassiveJointPlant(sw, [True, False], substeps=s, **kw).run(t, u).r[:, 1] - ref.r[:, 1]).max()
           for s in (1, 2, 4)]
    assert 3.2 < err[0] / err[1] < 4.8 and 3.2 < err[1] / err[2] < 4.8, err


# ------------------------------------------------------------------ inertia (thesis §4.2)

@pytest.mark.parametrize("grid", ["uniform", "nonuniform"])
def test_inertial_plant_matches_the_exact_solution(grid):
    """Joint 0 ramps at speed c: the Stokes velocity is constant, xi(t) = f (1 - exp(-t/eps))."""
    eps, c = 0.3, 0.5
    t = np.linspace(0, 3, 61)
    if grid == "nonuniform":
        t = t + 0.01 * np.sin(7 * t)
    r = np.column_stack([c * t, np.zeros_like(t)])
    rec = InertialPlant(LinearSwimmer(), eps, initial="rest").run(t, r)
    np.testing.assert_allclose(rec.body_velocity[:, 0], c * -np.expm1(-t / eps), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(rec.g[:, 0], c * (t + eps * np.expm1(-t / eps)), rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(rec.g[:, 1:], 0.0)
    stokes = InertialPlant(LinearSwimmer(), eps).run(t, r)  # started on the slow manifold: no lag
    np.testing.assert_allclose(stokes.g[:, 0], c * t, rtol=1e-12)


def test_vanishing_inertia_recovers_the_kinematic_plant_at_first_order():
    sw, gait = PurcellSwimmer(3), purcell_x_extremal_gait()
    rec = NoisyGaitDriver(gait).sample(3, np.random.default_rng(2))
    kin = KinematicPlant(sw).run(rec.t, rec.r)
    np.testing.assert_array_equal(InertialPlant(sw, 0.0).run(rec.t, rec.r).g, kin.g)
    errs = [np.abs(InertialPlant(sw, eps).run(rec.t, rec.r).g - kin.g).max() for eps in (0.02, 0.01, 0.005)]
    assert errs[0] > 1e-4  # inertia does change the motion
    assert 1.8 < errs[0] / errs[1] < 2.2 and 1.8 < errs[1] / errs[2] < 2.2, errs


# ------------------------------------------------------------------ servo

def test_servo_step_response_is_exact_and_fast_servo_is_transparent():
    sw = LinearSwimmer()
    t = np.linspace(0, 1, 101)
    u = np.zeros((101, 2))
    u[1:, 0] = 1.0  # a step at the first interval
    tau = 0.1
    rec = ServoPlant(KinematicPlant(sw), time_constant=tau).run(t, u)
    np.testing.assert_allclose(rec.r[:, 0], -np.expm1(-t / tau), rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(rec.commanded, u)
    # the non-uniform-grid path (a loop) agrees with the uniform one (an IIR filter)
    tn = t.copy()
    tn[50:] += 1e-9
    np.testing.assert_allclose(ServoPlant(KinematicPlant(sw), time_constant=tau).run(tn, u).r[:, 0],
                               -np.expm1(-tn / tau), rtol=1e-9)
    fast = ServoPlant(KinematicPlant(sw), time_constant=1e-6).run(t, u)
    np.testing.assert_allclose(fast.r, u, atol=1e-300)


def test_rate_limited_servo_ramps_then_decays():
    sw = LinearSwimmer()
    t = np.linspace(0, 2, 201)
    u = np.zeros((201, 2))
    u[1:, 0] = 1.0
    tau, R = 0.1, 2.0
    rec = ServoPlant(KinematicPlant(sw), time_constant=tau, max_rate=R).run(t, u)
    # exact: y = R t until the error is tau R (t1 = (1 - tau R) / R), then exponential decay
    t1 = (1 - tau * R) / R
    exact = np.where(t <= t1, R * t, 1 - tau * R * np.exp(-(t - t1) / tau))
    np.testing.assert_allclose(rec.r[:, 0], exact, atol=1e-12)
    assert np.abs(np.diff(rec.r[:, 0])).max() <= R * 0.01 * (1 + 1e-12)
    np.testing.assert_allclose(rec.g[:, 0], rec.r[:, 0], atol=1e-12)  # A = e_x for joint 0


def test_servo_lag_shows_in_a_simulated_trial():
    sw, gait = PurcellSwimmer(3), purcell_x_extremal_gait()
    plant = ServoPlant(KinematicPlant(sw), time_constant=0.3)
    rec = NoisyGaitDriver(gait, eta=0.0).sample(3, np.random.default_rng(0))
    out = plant.run(rec.t, rec.r)
    lags = np.linspace(0, 1, 201)
    # the servo with step input held over (t_k, t_{k+1}] lags by tau - h/2 for a smooth input
    rms = [np.sqrt(np.mean((out.r[100:] - np.array([np.interp(rec.t[100:] - lag, rec.t, rec.r[:, i])
                                                      for i in range(2)]).T) ** 2)) for lag in lags]
    h = rec.t[1] - rec.t[0]
    assert abs(lags[int(np.argmin(rms))] - (0.3 - h / 2)) <= 0.01
