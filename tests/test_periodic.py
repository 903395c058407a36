"""Periodic passive responses (geogait.phase.periodic, PassiveJointPlant.periodic_response) and GaitEstimate.restrict."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from geogait.phase.gait import GaitError
from geogait.phase.periodic import PeriodicSolveError, periodic_linear_response, periodic_response
from geogait.optimize.predict import model_phases
from geogait.systems.plants import PassiveJointPlant
from geogait.systems.suds import purcell3_passive_case, pushmepullyou_case


def _settled(rhs, y0, cycles=15, n=64):
    """A long adaptive integration's last cycle at n phases (the reference; transients decay by e^-15 and more)."""
    t = 2 * np.pi * (cycles - 1) + model_phases(n)
    sol = solve_ivp(rhs, (0.0, 2 * np.pi * cycles), y0, t_eval=t, rtol=1e-10, atol=1e-12, method="DOP853")
    return sol.y.T


@pytest.mark.parametrize("k", [1.0, 300.0])
def test_linear_scalar_response_is_exact_to_second_order(k):
    # y' = -k (y - sin phi): periodic solution (k^2 sin - k cos) / (k^2 + 1)
    errors = []
    for N in (32, 64, 128):
        phi = model_phases(N)
        y = periodic_linear_response((k * np.sin(phi))[:, None], np.full((N, 1, 1), -k))[:, 0]
        errors.append(np.abs(y - (k ** 2 * np.sin(phi) - k * np.cos(phi)) / (k ** 2 + 1)).max())
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(rates > 1.9), rates  # the trapezoid rule: second order, also when stiff
    assert errors[-1] < 2e-4


def test_coupled_phase_varying_system_matches_a_long_integration():
    def gamma(phi):
        return np.array([[-2.0 + np.sin(phi), 0.7], [-0.3, -1.0 - 0.5 * np.cos(2 * phi)]])

    def alpha(phi):
        return np.array([np.cos(phi), np.sin(3 * phi) + 0.2])

    N = 256
    phi = model_phases(N)
    y = periodic_linear_response(np.stack([alpha(p) for p in phi]), np.stack([gamma(p) for p in phi]))
    ref = _settled(lambda p, y: alpha(p) + gamma(p) @ y, [0.0, 0.0], n=N)
    assert np.abs(y - ref).max() < 1e-3 * np.abs(ref).max()  # second order at h = 2 pi / 256


def test_batched_candidates_are_solved_independently():
    N = 64
    phi = model_phases(N)
    a = np.stack([np.sin(phi), np.cos(2 * phi)])[:, :, None]  # two candidates
    g = np.stack([np.full((N, 1, 1), -1.0), np.full((N, 1, 1), -5.0)])
    both = periodic_linear_response(a, g)
    for i in range(2):
        assert np.allclose(both[i], periodic_linear_response(a[i], g[i]), atol=1e-14)


def test_a_response_that_does_not_settle_is_refused_or_nan():
    N = 32
    phi = model_phases(N)
    a = np.sin(phi)[:, None]
    for g in (0.0, 0.3):  # no restoring force; a growing response (an unstable periodic orbit exists)
        with pytest.raises(PeriodicSolveError, match="does not decay"):
            periodic_linear_response(a, np.full((N, 1, 1), g))
    batch = periodic_linear_response(np.stack([a, a, a]), np.stack([np.full((N, 1, 1), g) for g in (-1.0, 0.3, 0.0)]),
                                     invalid="nan")
    assert np.all(np.isnan(batch[1:])) and np.all(np.isfinite(batch[0]))
    np.testing.assert_allclose(batch[0], periodic_linear_response(a, np.full((N, 1, 1), -1.0)))


def test_nonlinear_newton_matches_a_long_integration():
    def f(p, y):
        return np.sin(p) - y - y ** 3

    N = 128
    phi = model_phases(N)
    y = periodic_response(lambda y: f(phi[:, None], y), np.zeros((N, 1)))
    ref = _settled(lambda p, y: f(p, y), [0.0], n=N)
    assert np.abs(y - ref).max() < 5e-4


@pytest.mark.slow
@pytest.mark.parametrize("stiffness", [5.0, 0.1])
def test_plant_periodic_response_is_the_settled_time_integration(stiffness):
    case = purcell3_passive_case(stiffness=stiffness)
    plant = case.plant
    period, N = 2.0, 128
    phi = model_phases(N)
    u = case.actuated_gait(phi)
    du = np.cos(phi)[:, None]
    r, rdot = plant.periodic_response(u, du, period)
    assert np.allclose(r[:, plant.actuated], u)
    # the reference: an adaptive solver run for many cycles (independent of the collocation)
    radau = PassiveJointPlant(plant.system, plant.actuated, stiffness=plant.stiffness, rest=plant.rest,
                              method="Radau", rtol=1e-10, atol=1e-12)
    cycles = 3  # the springs relax within a tenth of a cycle
    t = np.linspace(0.0, cycles * period, cycles * N + 1)
    rec = radau.run(t, case.actuated_gait(2 * np.pi * t / period))
    last = rec.r[-N - 1:-1]
    scale = np.ptp(last[:, plant.passive])
    assert np.abs(last - r).max() < 1e-3 * scale
    # the velocities are the balance's at the response: the passive rows of the ODE
    assert np.allclose(rdot[:, plant.passive], plant.passive_rate(r, du * 2 * np.pi / period))


def test_still_actuated_joints_leave_the_passive_ones_at_rest():
    case = pushmepullyou_case()
    N = 32
    u = np.full((N, 1), 2.1)
    r, rdot = case.plant.periodic_response(u, np.zeros_like(u), 2.0)
    assert np.allclose(r[:, case.plant.passive], case.plant.rest, atol=1e-12)
    assert np.allclose(rdot, 0.0, atol=1e-12)


def test_plant_periodic_response_refuses_bad_input():
    plant = purcell3_passive_case().plant
    with pytest.raises(Exception, match="shape"):
        plant.periodic_response(np.zeros((8, 2)), np.zeros((8, 2)), 2.0)
    with pytest.raises(Exception, match="period"):
        plant.periodic_response(np.zeros((8, 1)), np.zeros((8, 1)), -1.0)


def test_gait_restrict_is_the_marginal_of_the_selected_joints():
    from geogait.phase.gait import extract_gait

    rng = np.random.default_rng(3)
    t = np.linspace(0, 20 * 2 * np.pi, 4001)
    phase = t.copy()
    mix = rng.normal(size=(3, 3))
    r = np.stack([np.sin(t), np.cos(t), 0.3 * np.sin(2 * t)], axis=1) + 0.05 * rng.normal(size=(t.size, 3)) @ mix
    gait = extract_gait(phase, r, t=t)
    phi = np.linspace(0, 6, 9)
    for joints in ([2, 0], [1], np.array([True, False, True])):
        idx = np.flatnonzero(joints) if np.asarray(joints).dtype == bool else np.asarray(joints)
        sub = gait.restrict(joints)
        assert np.allclose(sub(phi), gait(phi)[:, idx])
        assert np.allclose(sub.covariance_at(phi), gait.covariance_at(phi)[:, idx][:, :, idx])
        assert np.allclose(sub.theta_dot(phi), gait.theta_dot(phi)[:, idx])
    for bad in ([0, 0], [3], [], np.array([True, False])):
        with pytest.raises(GaitError):
            gait.restrict(bad)
