"""Ground-truth swimmers: physics checks against independent computations."""

import numpy as np
import pytest

from geogait.systems import (
    PurcellSwimmer,
    ThreeBranchSwimmer,
    TwoSliderSwimmer,
    cycle_motion,
    gait_motion,
    purcell_x_extremal_gait,
    serpenoid_gait,
    simulate,
)

SYSTEMS = {
    "purcell3": PurcellSwimmer(3),
    "purcell9": PurcellSwimmer(9),
    "two_slider": TwoSliderSwimmer(),
    "three_branch": ThreeBranchSwimmer(),
}


def _random_shapes(system, rng, size):
    r = rng.uniform(-1.2, 1.2, size=(size, system.shape_dim))
    if isinstance(system, TwoSliderSwimmer):
        r = np.abs(r) + 0.1  # its sliders have strictly positive displacements
    return r


# --- independent reference: resistive-force drag summed point by point -------------------

def _chain_points(r, lengths, n_quad=3):
    """Body-frame points, tangents and quadrature weights of a Purcell chain.

    Written independently of the library: an explicit loop over links from the tail,
    then a shift/rotation into the body frame of DESIGN.md §2.
    """
    N = len(lengths)
    angles = [0.0]
    for ri in r:
        angles.append(angles[-1] + ri)
    angles = np.array(angles)
    tails = [np.zeros(2, dtype=r.dtype)]
    for i in range(N):
        tails.append(tails[-1] + lengths[i] * np.array([np.cos(angles[i]), np.sin(angles[i])]))
    m = N // 2
    if N % 2:
        origin = tails[m] + 0.5 * lengths[m] * np.array([np.cos(angles[m]), np.sin(angles[m])])
        heading = angles[m]
    else:
        origin = tails[m]
        heading = 0.5 * (angles[m - 1] + angles[m])
    Rt = np.array([[np.cos(heading), np.sin(heading)], [-np.sin(heading), np.cos(heading)]])
    x, w = np.polynomial.legendre.leggauss(n_quad)
    pts, tans, wts = [], [], []
    for i in range(N):
        u = np.array([np.cos(angles[i]), np.sin(angles[i])])
        for xq, wq in zip(x, w):
            s = 0.5 * (xq + 1) * lengths[i]
            pts.append(Rt @ (tails[i] + s * u - origin))
            tans.append(Rt @ u)
            wts.append(0.5 * wq * lengths[i])
    return np.array(pts), np.array(tans), np.array(wts)


def _reference_A_M(r, lengths, k):
    """A and M from point drags: zero total force and moment, power summed over points."""
    n = len(r)
    pts, tans, wts = _chain_points(r.astype(float), lengths)
    tans = tans.real
    h = 1e-30
    # point velocities per unit shape velocity by complex-step differentiation (exact)
    dpts = np.stack([_chain_points(r + 1j * h * np.eye(n)[j], lengths)[0].imag / h for j in range(n)], -1)
    normals = np.stack([-tans[:, 1], tans[:, 0]], -1)
    C = tans[:, :, None] * tans[:, None, :] + k * normals[:, :, None] * normals[:, None, :]

    def point_velocities(xi, rdot):
        v, w = xi[:2], xi[2]
        return v + w * np.stack([-pts[:, 1], pts[:, 0]], -1) + dpts @ rdot

    def wrench(u):
        f = -np.einsum("pab,pb->pa", C, u) * wts[:, None]
        return np.array([f[:, 0].sum(), f[:, 1].sum(), (pts[:, 0] * f[:, 1] - pts[:, 1] * f[:, 0]).sum()])

    K = np.stack([wrench(point_velocities(e, np.zeros(n))) for e in np.eye(3)], -1)
    B = np.stack([wrench(point_velocities(np.zeros(3), e)) for e in np.eye(n)], -1)
    A = -np.linalg.solve(K, B)
    U = [point_velocities(A[:, j], np.eye(n)[j]) for j in range(n)]
    M = np.array([[np.sum(wts * np.einsum("pa,pab,pb->p", U[i], C, U[j])) for j in range(n)] for i in range(n)])
    return A, M


@pytest.mark.parametrize("n_links", [3, 4, 9])
def test_purcell_matches_pointwise_drag(n_links):
    rng = np.random.default_rng(n_links)
    for lengths in (None, rng.uniform(0.5, 1.5, n_links)):
        sw = PurcellSwimmer(n_links, drag_ratio=2.0, lengths=lengths)
        r = rng.uniform(-1.5, 1.5, size=(5, n_links - 1))
        A, M = sw.connection_and_metric(r)
        for k in range(len(r)):
            A_ref, M_ref = _reference_A_M(r[k], sw.lengths, 2.0)
            np.testing.assert_allclose(A[k], A_ref, atol=1e-8, rtol=0)
            np.testing.assert_allclose(M[k], M_ref, atol=1e-8, rtol=0)


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_metric_symmetric_positive_definite(name):
    sys_ = SYSTEMS[name]
    r = _random_shapes(sys_, np.random.default_rng(1), 50)
    M = sys_.metric(r)
    assert M.shape == (50, sys_.shape_dim, sys_.shape_dim)
    np.testing.assert_allclose(M, np.swapaxes(M, -1, -2), atol=1e-14)
    assert np.all(np.linalg.eigvalsh(M) > 0)


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_batching_over_leading_axes(name):
    sys_ = SYSTEMS[name]
    r = _random_shapes(sys_, np.random.default_rng(2), 12).reshape(3, 4, -1)
    A, M = sys_.connection_and_metric(r)
    assert A.shape == (3, 4, 3, sys_.shape_dim)
    np.testing.assert_allclose(A[1, 2], sys_.connection(r[1, 2]), atol=1e-14)
    np.testing.assert_allclose(M[2, 3], sys_.metric(r[2, 3]), atol=1e-14)


def test_wrong_shape_dimension_is_rejected():
    with pytest.raises(ValueError, match=r"\(\.\.\., 2\)"):
        PurcellSwimmer(3).connection(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="n_links"):
        PurcellSwimmer(1)


# --- symmetry -------------------------------------------------------------------------

@pytest.mark.parametrize("n_links", [2, 3, 4, 9])
def test_straight_purcell_has_zero_x_row(n_links):
    A = PurcellSwimmer(n_links).connection(np.zeros(n_links - 1))
    np.testing.assert_allclose(A[0], 0.0, atol=1e-15)
    assert np.abs(A[1:]).max() > 1e-3  # the other rows are not trivially zero


@pytest.mark.parametrize("n_links", [3, 4, 9])
def test_purcell_mirror_symmetry(n_links):
    """Reflection r -> -r maps (vx, vy, w) to (vx, -vy, -w): A(-r) = diag(-1, 1, 1) A(r)."""
    sw = PurcellSwimmer(n_links)
    r = np.random.default_rng(3).uniform(-1, 1, (10, n_links - 1))
    np.testing.assert_allclose(sw.connection(-r), np.diag([-1.0, 1, 1]) @ sw.connection(r), atol=1e-12)
    np.testing.assert_allclose(sw.metric(-r), sw.metric(r), atol=1e-12)


def test_three_branch_symmetries():
    tb = ThreeBranchSwimmer()
    r = np.random.default_rng(4).uniform(-1, 1, (10, 3))
    A = tb.connection(r)
    # 120 degree rotation: branch i takes branch i-1's place
    c, s = np.cos(2 * np.pi / 3), np.sin(2 * np.pi / 3)
    Rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    P = np.eye(3)[[2, 0, 1]]  # (P r)_i = r_{i-1}
    np.testing.assert_allclose(tb.connection(r @ P.T) @ P, Rot @ A, atol=1e-12)
    # mirror in the body x axis (through corner 0): r0 -> -r0, r1 <-> -r2
    Q = -np.eye(3)[[0, 2, 1]]
    np.testing.assert_allclose(tb.connection(r @ Q.T) @ Q, np.diag([1.0, -1, -1]) @ A, atol=1e-12)


# --- scallop theorem: reciprocal paths give no net motion -------------------------------

@pytest.mark.parametrize("name", list(SYSTEMS))
def test_scallop_theorem_reciprocal_path(name):
    """Out along a random curve quickly, back along it slowly: no net motion."""
    sys_ = SYSTEMS[name]
    rng = np.random.default_rng(5)
    start = _random_shapes(sys_, rng, 1)[0]
    walk = start + np.cumsum(0.02 * rng.standard_normal((400, sys_.shape_dim)), axis=0)
    path = np.concatenate([walk, walk[-2::-1]])
    t = np.concatenate([np.linspace(0, 1, 400), 1 + np.cumsum(rng.uniform(0.5, 3, 399))])
    out = simulate(sys_, t, path)
    assert np.abs(out.g[399]).max() > 1e-2  # it did move on the way out
    np.testing.assert_allclose(out.g[-1], 0.0, atol=1e-9)


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_scallop_theorem_reciprocal_gait_converges_to_zero(name):
    """A reciprocal gait sampled at distinct points out and back: the net motion is pure
    discretisation error, vanishing at second order."""
    sys_ = SYSTEMS[name]
    rng = np.random.default_rng(6)
    a, b = _random_shapes(sys_, rng, 2)
    gait = lambda phi: a + np.outer(np.sin(phi + 0.3) + 0.3 * np.sin(2 * phi), b - a) * 0.5

    nets = [np.abs(gait_motion(sys_, gait, n).net).max() for n in (301, 1201)]
    extremal = np.abs(gait_motion(sys_, lambda p: a + 0.5 * np.outer(np.sin(p), b - a)
                                  + 0.3 * np.outer(np.cos(p), np.ones(sys_.shape_dim)), 301).net).max()
    assert nets[1] < 1e-5 * max(extremal, 1e-3)
    assert nets[1] < nets[0] / 10  # ~16x for second order


# --- reconstruction accuracy ----------------------------------------------------------

def test_closed_gait_net_motion_converges_at_second_order():
    sw = PurcellSwimmer(3)
    gait = purcell_x_extremal_gait()
    ref = gait_motion(sw, gait, 2**14)
    ns = np.array([64, 128, 256, 512])
    err = np.array([np.linalg.norm(gait_motion(sw, gait, n).net - ref.net) for n in ns])
    err_s = np.array([abs(gait_motion(sw, gait, n).length - ref.length) for n in ns])
    rate = -np.polyfit(np.log(ns), np.log(err), 1)[0]
    rate_s = -np.polyfit(np.log(ns), np.log(err_s), 1)[0]
    assert 1.8 < rate < 2.3, err
    assert 1.8 < rate_s < 2.3, err_s


@pytest.mark.slow
def test_simulation_matches_ode_integration():
    """Poses from the chord reconstruction agree with an ODE solver on g-dot = g A(r) r-dot."""
    from scipy.integrate import solve_ivp

    sw = PurcellSwimmer(5)
    gait = serpenoid_gait(4, amplitude=0.7)
    dgait = gait.derivative()

    def rhs(t, g):
        xi = sw.connection(gait(t)) @ dgait(t)
        c, s = np.cos(g[2]), np.sin(g[2])
        return [c * xi[0] - s * xi[1], s * xi[0] + c * xi[1], xi[2]]

    t = np.linspace(0, 2 * np.pi * 2, 4001)
    ode = solve_ivp(rhs, (t[0], t[-1]), [0, 0, 0], t_eval=t, rtol=1e-11, atol=1e-12).y.T
    sim = simulate(sw, t, gait(t))
    np.testing.assert_allclose(sim.g, ode, atol=1e-6)
    # velocities and power recorded at samples
    np.testing.assert_allclose(sim.rdot[1:-1], dgait(t)[1:-1], atol=1e-4)
    xi_true = np.einsum("tij,tj->ti", sw.connection(gait(t)), dgait(t))
    np.testing.assert_allclose(sim.body_velocity[1:-1], xi_true[1:-1], atol=1e-4)
    p_true = sw.power(gait(t), dgait(t))
    np.testing.assert_allclose(sim.power[1:-1], p_true[1:-1], rtol=1e-3)


def test_forward_gaits_move_forward():
    """The thesis's x-extremal gait and our serpenoid move the swimmers towards +x."""
    net3 = gait_motion(PurcellSwimmer(3), purcell_x_extremal_gait()).net
    assert net3[0] > 0.05 and abs(net3[1]) < 1e-6 and abs(net3[2]) < 1e-6
    net9 = gait_motion(PurcellSwimmer(9), serpenoid_gait(8)).net
    assert net9[0] > 0.02 and abs(net9[0]) > 10 * abs(net9[2])


def test_cycle_motion_batched_over_candidates():
    sw = PurcellSwimmer(3)
    gait = purcell_x_extremal_gait()
    phi = 2 * np.pi * np.arange(128) / 128
    scales = np.array([0.3, 0.6, 1.0])
    batch = cycle_motion(sw, scales[:, None, None] * gait(phi))
    for k, sc in enumerate(scales):
        one = cycle_motion(sw, sc * gait(phi))
        np.testing.assert_allclose(batch.net[k], one.net, atol=1e-14)
        np.testing.assert_allclose(batch.length[k], one.length, atol=1e-14)
    # small strokes: displacement ~ area ~ scale^2, length ~ scale, so efficiency grows ~ scale
    assert batch.efficiency[0] < batch.efficiency[1]


def test_poses_from_steps_on_se2_and_on_a_translation_group():
    """The chord reconstruction is the product of exponentials in whichever group the body moves on."""
    from geogait.lie.core import se2_compose, se2_exp
    from geogait.systems import poses_from_steps

    rng = np.random.default_rng(4)
    steps = rng.normal(scale=0.3, size=(20, 3))
    g = poses_from_steps(steps, g0=(0.1, -0.2, 0.3))
    ref = [np.array([0.1, -0.2, 0.3])]
    for s in steps:  # an independent, step-by-step composition
        ref.append(se2_compose(ref[-1], se2_exp(s)))
    np.testing.assert_allclose(g, np.array(ref), atol=1e-12)
    from geogait.lie.groups import SE2, Translations

    np.testing.assert_array_equal(poses_from_steps(steps, group=SE2), poses_from_steps(steps))
    R2 = Translations(2)
    flat = rng.normal(size=(10, 2))
    np.testing.assert_allclose(poses_from_steps(flat, group=R2),
                               np.vstack([np.zeros(2), np.cumsum(flat, axis=0)]), atol=1e-14)


def test_simulation_keeps_the_group_of_the_system_or_of_the_call():
    """simulate() reconstructs poses on the system's group (or the one given) and records trials on it."""
    from geogait.lie.groups import R1, SE2
    from geogait.systems import StokesianSystem

    class Slider(StokesianSystem):
        """A body on a line: joint 0 pushes it, joint 1 does nothing; metric I."""

        shape_dim = 2
        group = R1

        def connection(self, r):
            r = np.asarray(r, dtype=float)
            A = np.zeros(r.shape[:-1] + (1, 2))
            A[..., 0, 0] = 1.0
            return A

        def metric(self, r):
            r = np.asarray(r, dtype=float)
            return np.broadcast_to(np.eye(2), r.shape[:-1] + (2, 2)).copy()

    t = np.linspace(0.0, 1.0, 21)
    r = np.column_stack([np.sin(t), t])
    sim = simulate(Slider(), t, r)
    assert sim.group is R1 and sim.g.shape == (21, 1)
    np.testing.assert_allclose(sim.g[:, 0], np.sin(t), atol=1e-15)  # x = r_0 exactly (chords of a line)
    traj = sim.trajectory()
    assert traj.group is R1
    np.testing.assert_array_equal(traj.g, sim.g)
    sw = PurcellSwimmer(3)
    assert simulate(sw, t, r).group is SE2 and simulate(sw, t, r).trajectory().group is SE2
    assert simulate(sw, t, r, group="SE2").trajectory().group is SE2
