"""Geometry of the connection: brackets, curvature, frames, extremal gaits, data-driven curvature (issue 13)."""

import json

import numpy as np
import pytest

from geogait.cli.app import main
from geogait.phase.gait import KnownGait
from geogait.geometry import (ReframedSystem, ShapeSlice, connection_jacobian, curvature, enclosed_integral,
                              extremal_gait, minimum_perturbation_frame, reframe_fields, slice_fields)
from geogait.geometry.data import model_curvature
from geogait.geometry.extremal import ExtremalGaitError, grid_integral, zero_level_loop
from geogait.geometry.study import best_start_motion
from geogait.lie.groups import R1, SE2, SE3
from geogait.lie.core import se2_log
from geogait.models import StokesConnectionModel
from geogait.optimize.parametrize import FourierStroke, parametrization_from_dict, parametrization_to_dict
from geogait.systems import (NoisyGaitDriver, PaddleBoat, PurcellSwimmer, ThreeBranchSwimmer, TwoSliderSwimmer,
                             cycle_motion, purcell_x_extremal_gait, simulate)

RNG = np.random.default_rng(7)


# -- Lie brackets ---------------------------------------------------------------------------------
def _hat2(x):
    return np.array([[0, -x[2], x[0]], [x[2], 0, x[1]], [0, 0, 0.0]])


def _hat3(x):
    v, w = x[:3], x[3:]
    W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    return np.block([[W, v[:, None]], [np.zeros((1, 4))]])


@pytest.mark.parametrize("group, hat", [(SE2, _hat2), (SE3, _hat3)])
def test_bracket_is_the_matrix_commutator_and_satisfies_jacobi(group, hat):
    X, Y, Z = RNG.standard_normal((3, group.dim))
    b = group.bracket(X, Y)
    assert np.allclose(hat(b), hat(X) @ hat(Y) - hat(Y) @ hat(X), atol=1e-12)
    assert np.allclose(group.bracket(Y, X), -b)
    jac = group.bracket(X, group.bracket(Y, Z)) + group.bracket(Y, group.bracket(Z, X)) + group.bracket(Z, group.bracket(X, Y))
    assert np.allclose(jac, 0, atol=1e-12)


@pytest.mark.parametrize("group", [SE2, SE3])
def test_bracket_is_the_group_commutator_to_second_order(group):
    X, Y = RNG.standard_normal((2, group.dim))
    errs = []
    for s in (1e-2, 5e-3):
        e = group.exp
        c = group.compose(group.compose(e(s * X), e(s * Y)), group.compose(e(-s * X), e(-s * Y)))
        errs.append(np.abs(group.log(c) / s**2 - group.bracket(X, Y)).max())
    assert errs[1] < 0.6 * errs[0] and errs[1] < 0.05  # first-order convergence in s


def test_translations_commute_and_brackets_check_shapes():
    assert np.all(R1.bracket([1.0], [2.0]) == 0)
    with pytest.raises(ValueError):
        SE2.bracket(np.zeros(2), np.zeros(3))


# -- derivatives and curvature --------------------------------------------------------------------
@pytest.mark.parametrize("system", [PurcellSwimmer(3), PurcellSwimmer(5), TwoSliderSwimmer(), ThreeBranchSwimmer(),
                                    PaddleBoat(2)], ids=repr)
def test_central_differences_converge_to_the_complex_step_at_fourth_order(system):
    r = 0.4 * RNG.standard_normal((3, system.shape_dim))
    _, exact = connection_jacobian(system.connection, r, method="complex")
    errs = [np.abs(connection_jacobian(system.connection, r, method="central", step=h)[1] - exact).max()
            for h in (4e-2, 2e-2)]
    rate = np.log2(errs[0] / errs[1])
    assert 3.5 < rate < 4.5, errs
    _, auto = connection_jacobian(system.connection, r)  # auto picks the complex step here
    assert np.array_equal(auto, exact)


def test_auto_falls_back_to_central_differences_for_real_only_connections():
    sw = PurcellSwimmer(3)

    def real_only(r):
        return sw.connection(np.real(r))  # drops imaginary parts silently

    r = np.array([0.3, -0.5])
    _, d = connection_jacobian(real_only, r)
    _, exact = connection_jacobian(sw.connection, r, method="complex")
    assert np.allclose(d, exact, atol=1e-9)
    with pytest.raises(ValueError, match="complex arithmetic"):
        connection_jacobian(real_only, r, method="complex")


@pytest.mark.parametrize("system", [PurcellSwimmer(3), TwoSliderSwimmer()], ids=repr)
def test_small_loops_move_the_body_by_curvature_times_area(system):
    """Net motion of a circle of radius e about r0 is DA(r0) pi e^2 + O(e^3): the sign and the bracket term."""
    r0 = np.array([0.7, -0.4])
    DA = curvature(system, r0).component(0, 1)
    phi = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    errs = []
    for e in (0.08, 0.04):
        loop = r0 + e * np.stack([np.cos(phi), np.sin(phi)], -1)
        errs.append(np.abs(se2_log(cycle_motion(system, loop).net) / (np.pi * e**2) - DA).max())
    assert errs[1] < 0.6 * errs[0] and errs[1] < 0.05 * np.abs(DA).max()
    assert np.abs(curvature(system, r0).component(0, 1, "dA") - DA).max() > 4 * errs[1]  # the bracket matters


def test_curvature_two_forms_are_antisymmetric_and_three_branch_slices_pick_components():
    tb = ThreeBranchSwimmer()
    c = curvature(tb, 0.3 * RNG.standard_normal((4, 3)))
    for arr in (c.dA, c.bracket, c.total):
        assert np.allclose(arr, -np.swapaxes(arr, -1, -2))
    plane = ShapeSlice(np.array([0.1, -0.2, 0.3]), axes=(2, 0))
    f = slice_fields(tb, extent=0.5, n=5, plane=plane)
    full = curvature(tb, plane.points(0.25, -0.5))
    assert np.allclose(f.total[0, 3], full.total[:, 2, 0])
    assert np.allclose(f.A[0, 3], full.A[:, [2, 0]])


# -- body frames -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def purcell_mp():
    sw = PurcellSwimmer(3)
    return sw, minimum_perturbation_frame(sw, extent=3.0, n=41)


def test_total_lie_bracket_is_covariant_under_a_change_of_body_frame(purcell_mp):
    """DA' of the reframed connection (central differences) = Ad_{h^-1} DA; its rotation row is unchanged; dA is not."""
    sw, mp = purcell_mp
    reframed = ReframedSystem(sw, mp)
    r = RNG.uniform(-2, 2, (6, 2))
    new = curvature(reframed, r)  # the spline frame is real-only: auto falls back to central differences
    old = curvature(sw, r)
    assert np.allclose(new.total, mp.curvature(old.total, r), atol=2e-6 * np.abs(old.total).max())
    assert np.allclose(new.total[:, 2], old.total[:, 2], atol=2e-6 * np.abs(old.total).max())
    assert np.abs(new.dA[:, :2] - old.dA[:, :2]).max() > 100 * 2e-6 * np.abs(old.total).max()


def test_reframed_net_motion_is_the_conjugated_motion(purcell_mp):
    sw, mp = purcell_mp
    loop = purcell_x_extremal_gait(0.7)(np.linspace(0, 2 * np.pi, 800, endpoint=False))
    g = cycle_motion(sw, loop).net
    g_new = cycle_motion(ReframedSystem(sw, mp), loop).net
    assert np.allclose(g_new, mp.motion(g, loop[0]), atol=1e-5)
    assert np.allclose(ReframedSystem(sw, mp).metric(loop), sw.metric(loop))


def test_minimum_perturbation_frame_shrinks_the_connection(purcell_mp):
    sw, mp = purcell_mp
    f = slice_fields(sw, extent=3.0, n=31)
    fm = reframe_fields(f, mp)
    assert np.sum(fm.A**2) < 0.5 * np.sum(f.A**2)
    assert np.allclose(mp(np.zeros(2)), 0, atol=1e-12)  # pinned to the body frame at the origin


@pytest.mark.slow
def test_extremal_gait_and_curvature_integral_on_the_3_link_swimmer(purcell_mp):
    """Issue 13: x-extremal net x within 2 % of 0.1035; MP curvature integral within 5 % and better than the body frame."""
    sw, mp = purcell_mp
    body = slice_fields(sw, extent=3.0, n=81)
    fields = reframe_fields(body, mp)
    eg = extremal_gait(fields, "x")
    pts = fields.plane.points(eg.loop[:, 0], eg.loop[:, 1])
    k, pose = best_start_motion(sw, pts, 0)
    assert abs(pose[0] / 0.1035 - 1) < 0.02 and abs(pose[2]) < 1e-6
    pts = np.roll(pts, -k, axis=0)
    g_body = cycle_motion(sw, pts).net
    errors = {}
    for name, f, exact in (("mp", fields, mp.motion(g_body, pts[0])[0]), ("body", body, g_body[0])):
        value = grid_integral(f.u, f.v, f.total[..., 0], pts)
        errors[name] = abs(value - exact) / abs(exact)
    assert errors["mp"] < 0.05 and errors["mp"] < errors["body"], errors


@pytest.mark.slow
def test_efficient_fourier_stroke_reaches_the_reference_efficiency():
    from geogait.optimize.oracle import optimize_oracle

    sw = PurcellSwimmer(3)
    par = FourierStroke(2, 5)
    phi = 2 * np.pi * np.arange(256) / 256
    res = optimize_oracle(sw, par, par.fit(phi, purcell_x_extremal_gait(0.8)(phi)), straight=True)
    m = cycle_motion(sw, par.shapes(res.x, phi))
    assert m.efficiency >= 0.99 * 0.1109
    assert m.efficiency > cycle_motion(sw, purcell_x_extremal_gait()(phi)).efficiency + 0.01


# -- enclosed integrals and level sets ---------------------------------------------------------------
def test_enclosed_integral_is_exact_for_polynomials_and_counts_winding():
    t = 2 * np.pi * np.arange(256) / 256
    ellipse = np.stack([0.5 + 2 * np.cos(t), -1 + np.sin(t)], -1)
    assert np.isclose(enclosed_integral(lambda q: np.ones(q.shape[:-1]), ellipse), 2 * np.pi, rtol=1e-12)
    # ∬ x^2 over the ellipse centred at (0.5, -1) with semi-axes 2, 1: pi a b (a^2/4 + 0.25)
    assert np.isclose(enclosed_integral(lambda q: q[..., 0] ** 2, ellipse), np.pi * 2 * (4 / 4 + 0.25), rtol=1e-10)
    assert np.isclose(enclosed_integral(lambda q: q[..., 0] ** 2, ellipse[::-1]), -np.pi * 2.5, rtol=1e-10)
    eight = np.stack([np.sin(t), np.sin(2 * t)], -1)  # lobes of opposite orientation
    assert abs(enclosed_integral(lambda q: np.ones(q.shape[:-1]), eight)) < 1e-12


@pytest.mark.slow
def test_stokes_theorem_on_the_paddle_boat_extremal_gaits():
    """∮ A dr = ∬ dA exactly (Stokes): the dA-extremal diamonds of Fig. 4.4 enclose what the loop integral gives."""
    boat = PaddleBoat(1)
    for comp, c in (("x", (np.pi / 2, np.pi / 2)), ("y", (0.0, 0.0))):
        f = slice_fields(boat, extent=(c[0] - 3.44, c[0] + 3.44), extent_v=(c[1] - 3.44, c[1] + 3.44), n=81)
        eg = extremal_gait(f, comp, seed=c, part="dA")
        pts = f.plane.points(eg.loop[:, 0], eg.loop[:, 1])
        a = {"x": 0, "y": 1}[comp]
        nxt = np.roll(pts, -1, 0)
        loop_integral = np.sum(np.einsum("tj,tj->t", boat.connection(0.5 * (pts + nxt))[:, a], nxt - pts))
        assert loop_integral > 0 and np.isclose(eg.enclosed, loop_integral, rtol=2e-3)
        # the loop hugs the diamond |r - c|_1 = pi (nudged inside at its corners) and gets what the diamond gets
        assert np.allclose(np.abs(eg.loop - np.asarray(c)).sum(axis=1), np.pi, atol=0.15)
        t = np.linspace(0, 1, 2000, endpoint=False)
        corners = np.asarray(c) + np.pi * np.array([[1, 0], [0, 1], [-1, 0], [0, -1], [1, 0]])
        diamond = np.concatenate([p + t[:, None] * (q - p) for p, q in zip(corners[:-1], corners[1:])])
        d_next = np.roll(diamond, -1, 0)
        whole = abs(np.sum(np.einsum("tj,tj->t", boat.connection(0.5 * (diamond + d_next))[:, a], d_next - diamond)))
        assert 0.99 * whole < loop_integral < whole * (1 + 1e-4), (loop_integral, whole)  # the diamond is extremal


def test_zero_level_loop_reports_an_open_region():
    u = v = np.linspace(-1, 1, 21)
    U, V = np.meshgrid(u, v)
    with pytest.raises(ExtremalGaitError, match="enlarge"):
        zero_level_loop(u, v, U, seed=(0.5, 0.0))  # the zero line x = 0 never closes
    loop = zero_level_loop(u, v, U**2 + V**2 - 0.25)
    assert np.allclose(np.hypot(loop[:, 0], loop[:, 1]), 0.5, atol=1e-2)
    area = 0.5 * np.sum(loop[:, 0] * np.roll(loop[:, 1], -1) - np.roll(loop[:, 0], -1) * loop[:, 1])
    assert area > 0  # counter-clockwise


def test_two_slider_quarter_disc_gaits_do_not_turn_by_symmetry():
    """Eq. 3.3 as printed gives dA^theta = 2 (r1^2 - r2^2) / (3 g^2), odd under the slider swap: gaits symmetric
    under the swap (§3.4.2.1's quarter discs) net no rotation; the curvature integral says so too."""
    from geogait.experiments.fig3_3 import quarter_disc_gait

    ts = TwoSliderSwimmer()
    r = RNG.uniform(-1, 1, (5, 2))
    g = 1 + 4 * np.sum(r**2, -1)  # 4 (r1^2 + r2^2 + d^2 / 4) with d = 1
    assert np.allclose(curvature(ts, r).dA[:, 2, 0, 1], 2 * (r[:, 0] ** 2 - r[:, 1] ** 2) / (3 * (g / 4) ** 2))
    net = cycle_motion(ts, quarter_disc_gait(1.0)).net
    assert abs(net[2]) < 1e-12 and np.hypot(net[0], net[1]) > 0.01


# -- data-driven curvature ---------------------------------------------------------------------------
def _trial_model(seed, cycles=30):
    sw, gait = PurcellSwimmer(3), purcell_x_extremal_gait()
    drv = NoisyGaitDriver(gait)
    rec = drv.sample(cycles, np.random.default_rng(seed))
    sim = simulate(sw, rec.t, rec.r, phase=rec.phase)
    return sw, StokesConnectionModel().fit(sim.trajectory(), rec.phase, KnownGait(gait, drv.stationary_variance))


def test_data_driven_curvature_agrees_with_the_truth_within_its_uncertainty():
    """Issue 13: along a 30-cycle trial's gait, the true DA lies in the 1.96 s.e. band at >= 90 % of the phases."""
    sw, model = _trial_model(0)
    mc = model_curvature(model)
    true = curvature(sw, mc.curvature.r).total
    inside = np.abs(mc.total - true)[:, :, 0, 1] <= 1.96 * mc.total_se[:, :, 0, 1]
    assert np.all(inside.mean(axis=0) >= 0.9), inside.mean(axis=0)
    # and the band is informative: narrower than the curvature's own range for x and theta
    rng_ = np.ptp(true[:, :, 0, 1], axis=0)
    assert np.all(np.median(mc.total_se[:, [0, 2], 0, 1], axis=0) < 0.2 * rng_[[0, 2]])


@pytest.mark.slow
def test_data_driven_curvature_bands_are_calibrated_over_trials():
    """Over 8 trials the 1-s.e. band holds the truth at about 68 % of phases, the 1.96 band at about 95 %."""
    one, two = [], []
    for seed in range(8):
        sw, model = _trial_model(100 + seed)
        mc = model_curvature(model)
        z = np.abs(mc.total - curvature(sw, mc.curvature.r).total)[:, :, 0, 1] / mc.total_se[:, :, 0, 1]
        one.append(np.mean(z < 1))
        two.append(np.mean(z < 1.96))
    assert 0.58 < np.mean(one) < 0.8 and np.mean(two) > 0.9, (np.mean(one), np.mean(two))


@pytest.mark.slow
def test_model_curvature_survives_the_model_file_and_the_cli(tmp_path):
    from geogait.models.modelfile import load_models, save_models
    from geogait.models.fitting import fit_models

    sw, gait = PurcellSwimmer(3), purcell_x_extremal_gait()
    rec = NoisyGaitDriver(gait).sample(20, np.random.default_rng(3))
    traj = simulate(sw, rec.t, rec.r, phase=rec.phase).trajectory()
    fitted = fit_models(traj)
    save_models(fitted, tmp_path / "model.npz")
    loaded = load_models(tmp_path / "model.npz")
    a, b = model_curvature(fitted.connection), model_curvature(loaded.connection)
    assert np.array_equal(a.total, b.total) and np.array_equal(a.total_se, b.total_se)
    assert main(["geometry", str(tmp_path / "model.npz"), "--out", str(tmp_path / "g"), "--quiet"]) == 0
    js = json.loads((tmp_path / "g" / "model_geometry.json").read_text())
    assert np.allclose(np.array(js["curvature"]["01"]), a.total[:, :, 0, 1])


@pytest.mark.slow
def test_geometry_cli_systems_and_errors(tmp_path, capsys):
    assert main(["geometry", "purcell", "--frame", "minimum-perturbation", "--grid", "61",
                 "--out", str(tmp_path / "p"), "--quiet"]) == 0
    js = json.loads((tmp_path / "p" / "geometry.json").read_text())
    assert abs(js["components"]["v_x"]["exact_net_pose"][0] / 0.1035 - 1) < 0.02
    assert (tmp_path / "p" / "geometry.png").stat().st_size > 10_000
    assert main(["geometry", "three-branch", "--axes", "0", "2", "--grid", "21", "--out", str(tmp_path / "t"),
                 "--quiet"]) == 0
    for bad in (["nosuch"], ["purcell", "--grid", "3"], ["three-branch", "--center", "0", "0"],
                ["purcell", "--axes", "0", "0"], ["purcell", "--extent", "-1"]):
        assert main(["geometry", *bad, "--out", str(tmp_path / "x")]) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err and "error" in err


def test_fourier_stroke_round_trips():
    par = FourierStroke(3, 4)
    p = RNG.standard_normal(par.n_params)
    phi = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    assert np.allclose(par.fit(phi, par.shapes(p, phi)), p)
    h = 1e-6
    fd = (par.shapes(p, phi + h) - par.shapes(p, phi - h)) / (2 * h)
    assert np.allclose(par.phase_derivative(p, phi), fd, atol=1e-6)
    again = parametrization_from_dict(parametrization_to_dict(par))
    assert repr(again) == repr(par)
    assert np.all(par.joint_parameters(1) % 3 == 1) and len(par.joint_parameters(1)) == 9
