"""The viscous-limit paddle boat (thesis §4.2.3): geometry, symmetries and physics checks."""

import numpy as np
import pytest

import geogait.systems as systems
from geogait.phase.fourier import FourierSeries
from geogait.lie.core import se2_compose, se2_inverse
from geogait.systems import PaddleBoat, cycle_motion, gait_motion, simulate
from geogait.systems.paddle import PADDLE_DRAG_RATIO

SEGMENTS = [1, 2, 3]


def _shapes(n_segments, rng, size, scale=1.0):
    return rng.uniform(-scale, scale, size=(size, 2 * n_segments))


def _mirror(n):
    """Reflection in the body x axis on shapes: (paddle 0, paddle 1) -> (-paddle 1, -paddle 0)."""
    eye = np.eye(n)
    zero = np.zeros((n, n))
    return -np.block([[zero, eye], [eye, zero]])


def _swap(n):
    """Half turn about the hinge on shapes: (paddle 0, paddle 1) -> (paddle 1, paddle 0)."""
    return -_mirror(n)


# --- an independent reference: resistive-force drag summed point by point ---------------

def _reference_points(r, n, body_length, paddle_length, n_quad=3):
    """Body-frame quadrature points, unit tangents and weights, written with explicit loops."""
    seg = paddle_length / n
    links = [(np.array([-0.5 * body_length, 0.0], dtype=r.dtype), 0.0 * r[0], body_length)]
    for k, start in ((0, np.pi / 2), (1, -np.pi / 2)):
        tail, angle = np.zeros(2, dtype=r.dtype), start
        for j in range(n):
            angle = angle + r[k * n + j]
            links.append((tail, angle, seg))
            tail = tail + seg * np.array([np.cos(angle), np.sin(angle)])
    x, w = np.polynomial.legendre.leggauss(n_quad)
    pts, tans, wts = [], [], []
    for tail, angle, length in links:
        u = np.array([np.cos(angle), np.sin(angle)])
        for xq, wq in zip(x, w):
            pts.append(tail + 0.5 * (xq + 1) * length * u)
            tans.append(u)
            wts.append(0.5 * wq * length)
    return np.array(pts), np.array(tans), np.array(wts)


def _reference_A_M(r, n, body_length=1.0, paddle_length=0.5, k=2.0, c=1.0):
    m = len(r)
    pts, tans, wts = _reference_points(r.astype(float), n, body_length, paddle_length)
    h = 1e-30  # point velocities per unit shape velocity (complex step on this reference geometry)
    dpts = np.stack([_reference_points(r + 1j * h * np.eye(m)[j], n, body_length, paddle_length)[0].imag / h
                     for j in range(m)], -1)
    normals = np.stack([-tans[:, 1], tans[:, 0]], -1)
    C = c * (tans[:, :, None] * tans[:, None, :] + k * normals[:, :, None] * normals[:, None, :])

    def velocities(xi, rdot):
        return xi[:2] + xi[2] * np.stack([-pts[:, 1], pts[:, 0]], -1) + dpts @ rdot

    def wrench(u):
        f = -np.einsum("pab,pb->pa", C, u) * wts[:, None]
        return np.array([f[:, 0].sum(), f[:, 1].sum(), (pts[:, 0] * f[:, 1] - pts[:, 1] * f[:, 0]).sum()])

    K = np.stack([wrench(velocities(e, np.zeros(m))) for e in np.eye(3)], -1)
    B = np.stack([wrench(velocities(np.zeros(3), e)) for e in np.eye(m)], -1)
    A = -np.linalg.solve(K, B)
    U = [velocities(A[:, j], np.eye(m)[j]) for j in range(m)]
    M = np.array([[np.sum(wts * np.einsum("pa,pab,pb->p", U[i], C, U[j])) for j in range(m)]
                  for i in range(m)])
    return A, M


@pytest.mark.parametrize("n", SEGMENTS)
def test_matches_pointwise_drag(n):
    rng = np.random.default_rng(10 + n)
    for kwargs in ({}, dict(body_length=1.7, paddle_length=0.8, drag_coefficient=2.5)):
        boat = PaddleBoat(n, **kwargs)
        r = _shapes(n, rng, 4, scale=1.5)
        A, M = boat.connection_and_metric(r)
        for i in range(len(r)):
            A_ref, M_ref = _reference_A_M(r[i], n, boat.body_length, boat.paddle_length,
                                          c=boat.drag_coefficient)
            np.testing.assert_allclose(A[i], A_ref, atol=1e-10, rtol=0)
            np.testing.assert_allclose(M[i], M_ref, atol=1e-10, rtol=0)


# --- geometry -----------------------------------------------------------------------------

@pytest.mark.parametrize("n", SEGMENTS)
def test_link_frame_derivatives_match_finite_differences(n):
    boat = PaddleBoat(n)
    r = _shapes(n, np.random.default_rng(n), 5, scale=2.0)
    p, beta, dp, dbeta = boat.link_frames(r)
    assert p.shape == (5, 2 * n + 1, 2) and beta.shape == (5, 2 * n + 1)
    assert dp.shape == (5, 2 * n + 1, 2, 2 * n) and dbeta.shape == (5, 2 * n + 1, 2 * n)
    h = 1e-6
    for j in range(2 * n):
        e = h * np.eye(2 * n)[j]
        pp, bp, _, _ = boat.link_frames(r + e)
        pm, bm, _, _ = boat.link_frames(r - e)
        np.testing.assert_allclose(dp[..., j], (pp - pm) / (2 * h), atol=1e-9, rtol=0)
        np.testing.assert_allclose(dbeta[..., j], (bp - bm) / (2 * h), atol=1e-9, rtol=0)
    # the body (link 0) is the body frame itself
    assert np.all(p[:, 0] == 0) and np.all(beta[:, 0] == 0)
    assert np.all(dp[:, 0] == 0) and np.all(dbeta[:, 0] == 0)


@pytest.mark.parametrize("n", SEGMENTS)
def test_paddles_are_chains_hinged_at_the_body_centre(n):
    boat = PaddleBoat(n, body_length=1.2, paddle_length=0.9)
    r = _shapes(n, np.random.default_rng(20 + n), 3, scale=2.0)
    ends = boat.link_endpoints(r)  # (3, 2n+1, 2, 2)
    np.testing.assert_allclose(ends[:, 0], [[-0.6, 0.0], [0.6, 0.0]] * np.ones((3, 1, 1)), atol=1e-15)
    for k in (0, 1):
        segs = ends[:, 1 + k * n:1 + (k + 1) * n]
        np.testing.assert_allclose(segs[:, 0, 0], 0.0, atol=1e-15)  # hinged at the origin
        np.testing.assert_allclose(segs[:, 1:, 0], segs[:, :-1, 1], atol=1e-14)  # joined end to end
        np.testing.assert_allclose(np.linalg.norm(segs[..., 1, :] - segs[..., 0, :], axis=-1), 0.9 / n)
        # absolute angle of segment j: +-pi/2 + sum of the paddle's first j+1 joint angles
        d = segs[..., 1, :] - segs[..., 0, :]
        angle = (1 - 2 * k) * np.pi / 2 + np.cumsum(r[:, k * n:(k + 1) * n], axis=-1)
        np.testing.assert_allclose(d / np.linalg.norm(d, axis=-1, keepdims=True),
                                   np.stack([np.cos(angle), np.sin(angle)], -1), atol=1e-14)
    # r = 0: both paddles straight, a quarter turn from the body, paddle 0 on +y
    tips = boat.link_endpoints(np.zeros(2 * n))[[n, 2 * n], 1]
    np.testing.assert_allclose(tips, [[0.0, 0.9], [0.0, -0.9]], atol=1e-15)


# --- symmetry -----------------------------------------------------------------------------

@pytest.mark.parametrize("n", SEGMENTS)
def test_symmetric_flap_moves_only_along_the_body_axis(n):
    """Bilaterally symmetric shapes and shape velocities give no sideways or turning velocity."""
    boat = PaddleBoat(n)
    rng = np.random.default_rng(30 + n)
    a, b = rng.uniform(-1.5, 1.5, (2, 20, n))
    r = np.concatenate([a, -a], -1)
    rdot = np.concatenate([b, -b], -1)
    xi = boat.body_velocity(r, rdot)
    np.testing.assert_allclose(xi[:, 1:], 0.0, atol=1e-13)
    assert np.abs(xi[:, 0]).max() > 1e-2
    # r0 = -r1 = sin(phi) (1 segment) at r = 0: the paddles sweep back, the boat goes forward
    if n == 1:
        assert boat.body_velocity([0.0, 0.0], [1.0, -1.0])[0] > 0.05


@pytest.mark.parametrize("n", SEGMENTS)
def test_mirror_and_half_turn_equivariance(n):
    """A(P r) P = S A(r), P^T M(P r) P = M(r) for the mirror in the body x axis, the half
    turn about the hinge and the mirror in the body y axis (r -> -r, fore-aft)."""
    boat = PaddleBoat(n)
    r = _shapes(n, np.random.default_rng(40 + n), 10, scale=1.5)
    A, M = boat.connection_and_metric(r)
    for P, S in ((_mirror(n), np.diag([1.0, -1, -1])), (_swap(n), np.diag([-1.0, -1, 1])),
                 (-np.eye(2 * n), np.diag([-1.0, 1, -1]))):
        AP, MP = boat.connection_and_metric(r @ P.T)
        np.testing.assert_allclose(AP @ P, S @ A, atol=1e-13)
        np.testing.assert_allclose(P.T @ MP @ P, M, atol=1e-13)


@pytest.mark.parametrize("n", SEGMENTS)
def test_twist_turns_in_place(n):
    """In-phase paddle angles with equal rates: point symmetry about the hinge, so no translation."""
    boat = PaddleBoat(n)
    rate = np.concatenate([np.ones(1), np.zeros(n - 1)] * 2)
    xi0 = boat.body_velocity(np.zeros(2 * n), rate)
    np.testing.assert_allclose(xi0[:2], 0.0, atol=1e-15)
    assert xi0[2] < -0.1  # the paddles turn one way, the body the other
    rng = np.random.default_rng(50 + n)
    a, b = rng.uniform(-1.5, 1.5, (2, 20, n))
    xi = boat.body_velocity(np.concatenate([a, a], -1), np.concatenate([b, b], -1))
    np.testing.assert_allclose(xi[:, :2], 0.0, atol=1e-13)
    assert np.abs(xi[:, 2]).max() > 1e-2


# --- net motion over cycles ---------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2])
def test_scallop_theorem_reciprocal_stroke(n):
    boat = PaddleBoat(n)
    rng = np.random.default_rng(60 + n)
    flap = np.concatenate([np.ones(n), -np.ones(n)])
    twist = np.concatenate([np.ones(n), np.ones(n)])
    for v in (flap, twist, rng.uniform(-1, 1, 2 * n)):
        stroke = lambda phi, v=v: 0.8 * np.outer(np.sin(phi), v)
        # half a stroke does move the boat ...
        t = np.linspace(0.0, np.pi / 2, 200)
        assert np.abs(simulate(boat, t, stroke(t)).g[-1]).max() > 1e-3
        # ... but the full reciprocal cycle does not
        assert np.abs(gait_motion(boat, stroke, 256).net).max() < 1e-10


def _circle(amplitude=1.0):
    """r0 = sin(phi), r1 = cos(phi) ("circle, amplitude 1", one segment per paddle)."""
    return FourierSeries.from_cos_sin([0.0, 0.0], [[0.0, amplitude]], [[amplitude, 0.0]])


def test_circle_gait_moves_and_its_reverse_is_the_group_inverse():
    boat = PaddleBoat()
    gait = _circle()
    np.testing.assert_allclose(gait(np.array([0.3])), [[np.sin(0.3), np.cos(0.3)]], atol=1e-15)
    net = gait_motion(boat, gait, 256).net
    assert np.hypot(net[0], net[1]) > 1e-2
    # the circle about r = 0 is invariant under the paddle swap (half turn), whose rotation row
    # changes sign: the net rotation vanishes, the translation does not
    assert abs(net[2]) < 1e-12
    back = gait_motion(boat, lambda phi: gait(-phi), 256).net
    np.testing.assert_allclose(back, se2_inverse(net), atol=1e-12)
    np.testing.assert_allclose(se2_compose(net, back), 0.0, atol=1e-12)
    # the same gait with an offset does turn
    off = gait_motion(boat, lambda phi: gait(phi) + [0.5, 0.0], 256).net
    assert abs(off[2]) > 1e-3


def test_two_segment_symmetric_flap_swims_straight():
    """Symmetric, non-reciprocal flapping (2 segments, cf. §4.2.4.3) moves along x only."""
    boat = PaddleBoat(2)
    phi = 2 * np.pi * np.arange(256) / 256
    a = np.stack([0.6 + 0.8 * np.sin(phi), 0.8 * np.cos(phi)], -1)
    motion = cycle_motion(boat, np.concatenate([a, -a], -1))
    np.testing.assert_allclose(motion.net[1:], 0.0, atol=1e-13)
    assert abs(motion.net[0]) > 1e-3
    # centred on r = 0 the loop is fore-aft symmetric (r -> -r), and the net motion vanishes
    centred = cycle_motion(boat, np.concatenate([a - [0.6, 0.0], [0.6, 0.0] - a], -1))
    np.testing.assert_allclose(centred.net, 0.0, atol=1e-13)


# --- metric -------------------------------------------------------------------------------

@pytest.mark.parametrize("n", SEGMENTS)
def test_metric_symmetric_positive_definite_and_scales_with_c(n):
    r = _shapes(n, np.random.default_rng(70 + n), 30, scale=2.0)
    A, M = PaddleBoat(n).connection_and_metric(r)
    assert M.shape == (30, 2 * n, 2 * n)
    np.testing.assert_allclose(M, np.swapaxes(M, -1, -2), atol=1e-15)
    assert np.all(np.linalg.eigvalsh(M) > 1e-6)
    A3, M3 = PaddleBoat(n, drag_coefficient=3.5).connection_and_metric(r)
    np.testing.assert_allclose(A3, A, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(M3, 3.5 * M, rtol=1e-12, atol=1e-15)


# --- multi-segment paddles ----------------------------------------------------------------

@pytest.mark.parametrize("n", [2, 3])
def test_straight_segmented_paddle_matches_the_single_segment_boat(n):
    boat, one = PaddleBoat(n), PaddleBoat(1)
    assert boat.shape_dim == 2 * n
    rng = np.random.default_rng(80 + n)
    first, rate = rng.uniform(-1.5, 1.5, (2, 10, 2))
    pad = np.zeros((10, n - 1))
    r = np.concatenate([first[:, :1], pad, first[:, 1:], pad], -1)
    rdot = np.concatenate([rate[:, :1], pad, rate[:, 1:], pad], -1)
    np.testing.assert_allclose(boat.body_velocity(r, rdot), one.body_velocity(first, rate), atol=1e-13)
    np.testing.assert_allclose(boat.power(r, rdot), one.power(first, rate), rtol=1e-12)


# --- API ----------------------------------------------------------------------------------

def test_exported_with_thesis_defaults():
    assert "PaddleBoat" in systems.__all__ and systems.PaddleBoat is PaddleBoat
    boat = PaddleBoat()
    assert (boat.n_segments, boat.shape_dim, boat.body_length, boat.paddle_length) == (1, 2, 1.0, 0.5)
    assert boat.drag_ratio == PADDLE_DRAG_RATIO == 2.0 and boat.drag_coefficient == 1.0
    np.testing.assert_allclose(boat.lengths, [1.0, 0.5, 0.5])
    b3 = PaddleBoat(3, body_length=2.0, paddle_length=0.9)
    np.testing.assert_allclose(b3.lengths, [2.0] + [0.3] * 6)
    again = eval(repr(b3), {"PaddleBoat": PaddleBoat})
    assert repr(again) == repr(b3)


def test_batching_over_leading_axes():
    boat = PaddleBoat(2)
    r = _shapes(2, np.random.default_rng(90), 12).reshape(3, 4, 4)
    A, M = boat.connection_and_metric(r)
    assert A.shape == (3, 4, 3, 4) and M.shape == (3, 4, 4, 4)
    np.testing.assert_allclose(A[1, 2], boat.connection(r[1, 2]), atol=1e-15)
    np.testing.assert_allclose(M[2, 3], boat.metric(r[2, 3]), atol=1e-15)
    assert boat.link_endpoints(r).shape == (3, 4, 5, 2, 2)


@pytest.mark.parametrize("kwargs, match", [
    (dict(n_segments=0), "n_segments"),
    (dict(n_segments=1.5), "n_segments"),
    (dict(n_segments=True), "n_segments"),
    (dict(n_segments="2"), "n_segments"),
    (dict(body_length=0.0), "body_length"),
    (dict(body_length=-1.0), "body_length"),
    (dict(body_length=float("nan")), "body_length"),
    (dict(paddle_length=float("inf")), "paddle_length"),
    (dict(paddle_length="0.5"), "paddle_length"),
    (dict(drag_ratio=0.0), "drag_ratio"),
    (dict(drag_coefficient=-2.0), "drag_coefficient"),
])
def test_rejects_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PaddleBoat(**kwargs)


def test_rejects_wrong_shape_dimension():
    with pytest.raises(ValueError, match=r"\(\.\.\., 4\)"):
        PaddleBoat(2).connection(np.zeros((5, 2)))
    with pytest.raises(ValueError, match=r"\(\.\.\., 2\)"):
        PaddleBoat().link_frames(np.zeros(3))
