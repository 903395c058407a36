"""The paddle boat with momentum (eq. 4.37) and the perturbed-Stokes model (thesis §4.2)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from geogait.phase.gait import extract_gait
from geogait.models import PerturbedStokesModel, model_from_state
from geogait.systems import InertialPaddleBoat, KinematicPlant, NoisyGaitDriver, PaddleBoat
from geogait.systems.plants import PlantError



def _circle(phi):
    return np.stack([np.sin(phi), np.cos(phi)], -1)


def _world_frame_reference(plant, t, u, xi0):
    """Eq. 4.37 as printed, in the world frame (x, y, theta and their rates), by an adaptive implicit solver."""
    sp = CubicSpline(t, u, axis=0)
    eps, inertia, c = plant.epsilon, plant.inertia, plant.system.drag_coefficient

    def rhs(time, y):
        th, vx, vy, w = y[2], y[3], y[4], y[5]
        K, B = plant.system.resistance(sp(time))
        R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        body = np.array([*(R.T @ [vx, vy]), w])
        F = -(K @ body + B @ sp(time, 1)) / c
        acc = R @ F[:2] / eps
        return [vx, vy, w, acc[0], acc[1], F[2] / (eps * inertia)]

    th0 = 0.0
    v0 = [np.cos(th0) * xi0[0] - np.sin(th0) * xi0[1], np.sin(th0) * xi0[0] + np.cos(th0) * xi0[1]]
    sol = solve_ivp(rhs, (t[0], t[-1]), [0.0, 0.0, th0, v0[0], v0[1], xi0[2]], t_eval=t,
                    method="DOP853", rtol=1e-10, atol=1e-12)
    return sol.y[:3].T


@pytest.mark.slow
@pytest.mark.parametrize("eps", [0.1, 1.0, 1e2])
def test_poses_match_eq_4_37_integrated_in_the_world_frame(eps):
    d = NoisyGaitDriver(_circle).sample(1, np.random.default_rng(0))
    plant = InertialPaddleBoat(eps, substeps=8)
    rec = plant.run(d.t, d.r)
    ref = _world_frame_reference(plant, d.t, d.r, rec.body_velocity[0])
    scale = max(np.abs(ref[:, :2]).max(), 0.05)
    assert np.abs(rec.g - ref).max() < 1e-4 * scale + 1e-6


@pytest.mark.slow
def test_integration_converges_with_the_substeps():
    d = NoisyGaitDriver(_circle).sample(1, np.random.default_rng(1))
    finest = InertialPaddleBoat(1.0, substeps=32).run(d.t, d.r).g
    errors = [np.abs(InertialPaddleBoat(1.0, substeps=s).run(d.t, d.r).g - finest).max() for s in (2, 4, 8)]
    assert errors[0] / errors[1] > 3.5 and errors[1] / errors[2] > 3.5, errors  # at least second order


@pytest.mark.slow
def test_body_velocity_tends_to_the_stokes_connection_with_the_first_order_correction():
    """xi = A rdot + eps xi_1 + O(eps^2) on a smooth gait: the residual of the first-order expansion falls
    linearly in eps, and the Stokes velocity alone is off by O(eps)."""
    t = np.linspace(0.0, 2 * 2 * np.pi, 2 * 100 + 1)
    u = _circle(t)
    sp = CubicSpline(t, u, axis=0)
    r, rd, rdd = sp(t), sp(t, 1), sp(t, 2)
    settled = slice(100, None)  # the second cycle
    residual, lag = [], []
    for eps in (0.03, 0.01, 0.003):
        plant = InertialPaddleBoat(eps, substeps=8)
        xi = plant.run(t, u).body_velocity
        stokes = np.einsum("tij,tj->ti", plant.system.connection(r), rd)
        x1 = plant.first_order_correction(r, rd, rdd)
        lag.append(np.abs(xi - stokes)[settled].max())
        residual.append(np.abs(xi - stokes - eps * x1)[settled].max())
    assert lag[0] / lag[2] > 7  # O(eps): 10x smaller eps, ~10x smaller lag
    assert residual[0] / residual[2] > 30  # O(eps^2)
    assert residual[2] < 0.1 * lag[2]


@pytest.mark.slow
@pytest.mark.parametrize("eps", [0.01, 1.0])
def test_only_epsilon_per_period_matters(eps):
    """Eq. 4.37 has one time constant, epsilon: running the same shape path k times slower at k times the
    epsilon gives the same poses, and body velocities k times smaller. So the epsilon axis of Figs. 4.3-4.5
    is in units of the gait's period (ours: 2 pi time units; the thesis does not give its own)."""
    d = NoisyGaitDriver(_circle).sample(2, np.random.default_rng(3))
    k = 7.0
    fast = InertialPaddleBoat(eps).run(d.t, d.r)
    slow = InertialPaddleBoat(k * eps).run(k * d.t, d.r)
    assert np.abs(fast.g[-1, :2]).max() > 1e-2  # the boat moves
    np.testing.assert_allclose(slow.g, fast.g, atol=1e-9 * np.abs(fast.g).max())
    np.testing.assert_allclose(k * slow.body_velocity, fast.body_velocity,
                               atol=1e-9 * np.abs(fast.body_velocity).max())
    other = InertialPaddleBoat(eps).run(k * d.t, d.r)  # slower at the same epsilon: a different regime
    assert np.abs(other.g - fast.g).max() > 1e-4 * np.abs(fast.g).max()


def test_symmetric_flap_moves_the_boat_along_its_axis_only():
    d = NoisyGaitDriver(lambda phi: np.stack([np.sin(phi), -np.sin(phi)], -1), eta=0.0).sample(3, np.random.default_rng(0))
    rec = InertialPaddleBoat(1.0).run(d.t, d.r)
    assert np.abs(rec.g[:, 1:]).max() < 1e-10
    assert np.abs(rec.g[-1, 0]) > 1e-3


def test_a_tiny_epsilon_is_the_kinematic_boat():
    d = NoisyGaitDriver(_circle).sample(3, np.random.default_rng(2))
    inertial = InertialPaddleBoat(1e-6).run(d.t, d.r)
    kinematic = KinematicPlant(PaddleBoat()).run(d.t, d.r)
    assert np.abs(inertial.g - kinematic.g).max() < 2e-3 * np.abs(kinematic.g[:, :2]).max()


def test_bad_parameters_are_refused():
    for kwargs in ({"epsilon": 0.0}, {"epsilon": -1.0}, {"epsilon": float("nan")}, {"epsilon": 1.0, "inertia": 0.0},
                   {"epsilon": 1.0, "substeps": 0}, {"epsilon": 1.0, "initial": "moving"},
                   {"epsilon": 1.0, "boat": "boat"}):
        with pytest.raises(PlantError):
            InertialPaddleBoat(**kwargs)


@pytest.mark.slow
def test_fitted_acceleration_coefficients_tend_to_eps_times_the_true_map():
    """On the simulator, excited by slow smooth offsets about the circle gait (the slow manifold's expansion
    needs inputs slower than 1 / eps), the perturbed-Stokes model's deltaddot coefficients are eps P(theta)
    of the first-order correction, ever closer as eps shrinks."""
    rng = np.random.default_rng(0)
    t = np.arange(30 * 100 + 1) * 2 * np.pi / 100
    w, ph, a = rng.uniform(0.3, 3.0, (12, 2)), rng.uniform(0, 2 * np.pi, (12, 2)), rng.uniform(0.01, 0.04, (12, 2))
    u = _circle(t) + (a * np.sin(w * t[:, None, None] + ph)).sum(axis=1)
    rdd = CubicSpline(t, u, axis=0)(t, 2)
    phi = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    errors = {}
    for eps in (0.03, 0.01):
        plant = InertialPaddleBoat(eps)
        rec = plant.run(t, u)
        gait = extract_gait(t, rec.r, rec.rdot, t)
        model = PerturbedStokesModel(quadratic=True).fit_arrays(t, rec.r, rec.rdot, rec.body_velocity, gait, rddot=rdd)
        _, P = model.correction(phi)
        r = gait(phi)
        true = plant.first_order_correction(r, np.zeros_like(r), np.broadcast_to(np.eye(2), (8, 2, 2)).swapaxes(0, 1))
        true = np.moveaxis(true, 0, -1)  # (8, 3, 2): P applied to each unit acceleration
        errors[eps] = float(np.mean(np.linalg.norm(P / eps - true, axis=(1, 2)) / np.linalg.norm(true, axis=(1, 2))))
    assert errors[0.01] < 0.1 and errors[0.01] < errors[0.03], errors


@pytest.mark.slow
def test_perturbed_model_round_trips_through_its_state():
    d = NoisyGaitDriver(_circle).sample(8, np.random.default_rng(3))
    rec = InertialPaddleBoat(0.3).run(d.t, d.r)
    traj = rec.trajectory()
    gait = extract_gait(d.phase, traj.r, traj.rdot, traj.t)
    model = PerturbedStokesModel().fit_arrays(d.phase, traj.r, traj.rdot, traj.body_velocity, gait, rddot=traj.rddot)
    back = model_from_state(model.to_state())
    assert isinstance(back, PerturbedStokesModel)
    np.testing.assert_allclose(back.predict(d.phase, traj.r, traj.rdot, traj.rddot),
                               model.predict(d.phase, traj.r, traj.rdot, traj.rddot))
    with pytest.raises(Exception, match="acceleration"):
        model.predict(d.phase, traj.r, traj.rdot)


def test_delta_run_finds_the_run_of_epsilons_above_the_threshold_nearest_one():
    from geogait.experiments._perturbed import delta_run

    eps = np.logspace(-3, 3, 25)
    delta = np.where((eps > 0.05) & (eps < 5.0), 0.2, 0.0)
    delta[2] = 0.3  # an isolated value far from epsilon = 1
    run = delta_run(eps, delta, 0.05)
    assert run["contains_around"] and run["from"] > 0.05 and run["to"] < 5.0
    assert run["decades"] == pytest.approx(np.log10(run["to"] / run["from"]))
    assert delta_run(eps, np.zeros(25), 0.05)["decades"] == 0.0
    far = delta_run(eps, np.where(eps > 100, 0.1, 0.0), 0.05)
    assert not far["contains_around"] and far["from"] > 100


@pytest.mark.slow
def test_fig4_3_quick_is_accurate_in_the_stokes_limit(tmp_path):
    from geogait.experiments import run_experiment

    out = run_experiment("fig4_3", "quick", out_dir=tmp_path)
    assert (tmp_path / "fig4_3.png").exists() and (tmp_path / "fig4_3.json").exists()
    for name, g in out["gaits"].items():
        assert g["failed_trials"] == 0
        for key in ("gamma_s", "gamma_p"):  # epsilon = 1e-3: both models near the Stokes connection's accuracy
            assert min(g[key]["mean"][0]) > 0.75, (name, key, g[key]["mean"][0])
        np.testing.assert_allclose(np.asarray(g["delta"]["mean"]),
                                   np.asarray(g["gamma_p"]["mean"]) - np.asarray(g["gamma_s"]["mean"]), atol=1e-12)


def test_fig4_5_flap_sums_each_paddles_joints_to_amplitude_pi():
    from geogait.experiments.fig4_5 import symmetric_flap

    phi = np.linspace(0, 2 * np.pi, 9)
    for n in (1, 2, 3):
        r = symmetric_flap(phi, n)
        assert r.shape == (9, 2 * n)
        np.testing.assert_allclose(r[:, :n].sum(axis=1), np.pi * np.sin(phi), atol=1e-12)
        np.testing.assert_allclose(r[:, n:], -r[:, :n])


@pytest.mark.slow
def test_fig4_5_quick_runs_every_boat(tmp_path):
    from geogait.experiments import run_experiment

    out = run_experiment("fig4_5", "quick", out_dir=tmp_path)
    assert [b["shape_dim"] for b in out["boats"].values()] == [2, 4, 6]
    for b in out["boats"].values():
        assert b["failed_trials"] == 0
        dx = np.asarray(b["delta"]["mean"])[:, 0]
        assert b["peak_delta_x"] == pytest.approx(np.nanmax(dx))


def test_loop_gait_runs_the_loop_at_uniform_speed():
    from geogait.experiments.fig4_4 import loop_gait

    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    gait = loop_gait(square)
    phi = np.linspace(0, 2 * np.pi, 4, endpoint=False)
    np.testing.assert_allclose(gait(phi), square, atol=1e-12)  # equal sides: a quarter cycle each
    np.testing.assert_allclose(gait(np.pi / 4), [0.5, 0.0])
    np.testing.assert_allclose(gait(2 * np.pi + 0.3), gait(0.3))  # periodic
    fine = gait(np.linspace(0, 2 * np.pi, 401))
    speed = np.linalg.norm(np.diff(fine, axis=0), axis=1)
    assert np.ptp(speed) < 1e-9
