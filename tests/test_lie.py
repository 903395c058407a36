"""Tests for geogait.lie.core (SE(2)/SE(3) exp, log, products, adjoint, distance).

Property-based tests draw random batch shapes (including empty and 0-d
batches) and deliberately sample rotations at exactly zero, at 1e-12..1e-5 rad,
generic angles and angles within 1e-10..1e-3 of +-pi.
"""

import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import array_shapes, arrays
from scipy.spatial.transform import RigidTransform

from geogait.lie import core as lie
from geogait.lie.core import (
    se2_adjoint,
    se2_compose,
    se2_cumprod,
    se2_distance,
    se2_exp,
    se2_from_matrix,
    se2_inverse,
    se2_log,
    se2_matrix,
    se2_product,
    se3_exp,
    se3_log,
    wrap_angle,
)

PI = math.pi
EPS = np.finfo(float).eps
FAST = settings(max_examples=50, deadline=None)

# ---------------------------------------------------------------------------
# strategies
# ---------------------------------------------------------------------------

# every element drawn on its own (by default `arrays` fills most of an array
# with one repeated value, which hides regimes such as |theta| > pi)
NOFILL = st.nothing()
batch_shapes = array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=3).filter(lambda s: math.prod(s) <= 12)
coords = st.floats(-3.0, 3.0, allow_nan=False)
signs = st.sampled_from([-1.0, 1.0])
tiny = st.builds(lambda s, e: s * 10.0**e, signs, st.floats(-12.0, -5.0))
near_pi = st.builds(lambda s, e: s * (PI - 10.0**e), signs, st.floats(-10.0, -3.0))


def angle_elements(max_abs=PI):
    """Angles in [-max_abs, max_abs) weighted towards 0 and +-pi."""
    generic = st.floats(-max_abs, max_abs, exclude_max=True, allow_nan=False)
    return st.one_of(st.just(0.0), tiny, generic, near_pi, st.just(-PI))


@st.composite
def se2_arrays(draw, shape=None, max_abs_angle=PI):
    """Arrays of shape (*shape, 3): SE(2) twists or poses (same layout)."""
    if shape is None:
        shape = draw(batch_shapes)
    v = draw(arrays(np.float64, tuple(shape) + (2,), elements=coords, fill=NOFILL))
    w = draw(arrays(np.float64, tuple(shape), elements=angle_elements(max_abs_angle), fill=NOFILL))
    return np.concatenate([v, w[..., None]], axis=-1)


magnitudes = st.one_of(
    st.just(0.0),
    st.builds(lambda e: 10.0**e, st.floats(-12.0, -5.0)),
    st.floats(0.0, PI, exclude_max=True),
    st.builds(lambda e: PI - 10.0**e, st.floats(-10.0, -3.0)),
)


@st.composite
def se3_twists(draw, shape=None):
    """(..., 6) twists (v, w) with rotation angle |w| < pi."""
    if shape is None:
        shape = draw(batch_shapes)
    shape = tuple(shape)
    v = draw(arrays(np.float64, shape + (3,), elements=coords, fill=NOFILL))
    d = draw(arrays(np.float64, shape + (3,), elements=st.floats(-1.0, 1.0), fill=NOFILL))
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    d = np.where(n > 1e-3, d / np.where(n > 0, n, 1.0), [1.0, 0.0, 0.0])
    mag = draw(arrays(np.float64, shape, elements=magnitudes, fill=NOFILL))
    return np.concatenate([v, mag[..., None] * d], axis=-1)


# ---------------------------------------------------------------------------
# independent reference helpers
# ---------------------------------------------------------------------------


def hat2(xi):
    xi = np.asarray(xi, float)
    m = np.zeros(xi.shape[:-1] + (3, 3))
    m[..., 0, 1] = -xi[..., 2]
    m[..., 1, 0] = xi[..., 2]
    m[..., 0, 2] = xi[..., 0]
    m[..., 1, 2] = xi[..., 1]
    return m


def hat3(w):
    m = np.zeros(w.shape[:-1] + (3, 3))
    m[..., 0, 1], m[..., 0, 2] = -w[..., 2], w[..., 1]
    m[..., 1, 0], m[..., 1, 2] = w[..., 2], -w[..., 0]
    m[..., 2, 0], m[..., 2, 1] = -w[..., 1], w[..., 0]
    return m


def hat6(xi):
    xi = np.asarray(xi, float)
    m = np.zeros(xi.shape[:-1] + (4, 4))
    m[..., :3, :3] = hat3(xi[..., 3:])
    m[..., :3, 3] = xi[..., :3]
    return m


def pose_matrix(g):
    """Homogeneous matrix of poses, written independently of the module."""
    g = np.asarray(g, float)
    c, s = np.cos(g[..., 2]), np.sin(g[..., 2])
    m = np.zeros(g.shape[:-1] + (3, 3))
    m[..., 0, 0], m[..., 0, 1], m[..., 0, 2] = c, -s, g[..., 0]
    m[..., 1, 0], m[..., 1, 1], m[..., 1, 2] = s, c, g[..., 1]
    m[..., 2, 2] = 1.0
    return m


def assert_same_pose(a, b, atol=1e-12):
    """Poses equal as group elements (angles compared modulo 2 pi)."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    np.testing.assert_allclose(a[..., :2], b[..., :2], rtol=0, atol=atol)
    dth = np.angle(np.exp(1j * (a[..., 2] - b[..., 2])))
    np.testing.assert_allclose(dth, 0.0, rtol=0, atol=atol)


def assert_in_range(theta):
    theta = np.asarray(theta)
    assert np.all(theta >= -PI) and np.all(theta < PI), theta


# ---------------------------------------------------------------------------
# wrap_angle
# ---------------------------------------------------------------------------


@FAST
@given(arrays(np.float64, batch_shapes, elements=st.floats(-1e6, 1e6), fill=NOFILL))
def test_wrap_angle_range_and_congruence(theta):
    out = wrap_angle(theta)
    assert out.shape == theta.shape and out.dtype == np.float64
    assert_in_range(out)
    turns = (theta - out) / (2 * PI)
    np.testing.assert_allclose(turns, np.round(turns), rtol=0, atol=1e-9)
    inside = (theta >= -PI) & (theta < PI)
    assert np.array_equal(out[inside], theta[inside])  # bit for bit, keeps tiny angles


def test_wrap_angle_boundaries_and_tiny():
    assert wrap_angle(PI) == -PI
    assert wrap_angle(-PI) == -PI
    assert wrap_angle(1e-300) == 1e-300
    assert wrap_angle(-1e-20) == -1e-20
    out = wrap_angle([3 * PI, -3 * PI, 2 * PI, -2 * PI, 7.0, -7.0, np.nextafter(PI, 0)])
    assert_in_range(out)
    np.testing.assert_allclose(out, [-PI, -PI, 0, 0, 7 - 2 * PI, -7 + 2 * PI, PI], atol=1e-15)


# ---------------------------------------------------------------------------
# SE(2) exp / log
# ---------------------------------------------------------------------------


@pytest.mark.slow
@FAST
@given(se2_arrays())
def test_se2_log_exp_round_trip(xi):
    g = se2_exp(xi)
    assert g.shape == xi.shape and g.dtype == np.float64
    assert_in_range(g[..., 2])
    back = se2_log(g)
    np.testing.assert_allclose(back[..., :2], xi[..., :2], rtol=0, atol=1e-12)
    # the angle survives bit for bit, so tiny rotations keep full relative accuracy
    assert np.array_equal(back[..., 2], xi[..., 2])


@pytest.mark.slow
@FAST
@given(se2_arrays(max_abs_angle=50.0))
def test_se2_exp_log_round_trip_and_wrapping(g):
    xi = se2_log(g)
    assert_in_range(xi[..., 2])
    assert_same_pose(se2_exp(xi), g)


@pytest.mark.slow
@FAST
@given(se2_arrays(max_abs_angle=3 * PI))
def test_se2_exp_matches_matrix_exponential(xi):
    expected = scipy.linalg.expm(hat2(xi)) if xi.size else np.zeros(xi.shape[:-1] + (3, 3))
    # (expm itself loses ~1e-13 at |omega| ~ 3 pi)
    np.testing.assert_allclose(se2_matrix(se2_exp(xi)), expected, rtol=0, atol=1e-12)


def test_se2_exp_wraps_angle_and_known_values():
    np.testing.assert_allclose(se2_exp([0.0, 0.0, 1.5 * PI]), [0, 0, -0.5 * PI], atol=1e-15)
    # quarter turn at unit forward speed: arc of radius 2/pi
    r = 2 / PI
    np.testing.assert_allclose(se2_exp([1.0, 0.0, PI / 2]), [r, r, PI / 2], atol=1e-15)
    # pure translation
    np.testing.assert_array_equal(se2_exp([[0.25, -2.0, 0.0]]), [[0.25, -2.0, 0.0]])


@pytest.mark.parametrize("w", [1e-9, -1e-9, 3e-12, 0.0])
def test_se2_exp_log_first_order_near_zero(w):
    v = np.array([[1.0, -2.0], [0.7, 0.3], [-1.5, 2.5]])
    xi = np.column_stack([v, np.full(3, w)])
    first_order = np.column_stack([v[:, 0] - 0.5 * w * v[:, 1], v[:, 1] + 0.5 * w * v[:, 0], np.full(3, w)])
    np.testing.assert_allclose(se2_exp(xi), first_order, rtol=1e-15, atol=0)
    np.testing.assert_allclose(se2_log(first_order), xi, rtol=1e-15, atol=0)


# where the coefficient functions switch from series to direct formulas
# ((1 - cos t)/t^2 is evaluated through sin(t/2)/(t/2), hence 2e-4)
SWITCH_POINTS = [1e-4, 2e-4, 1.0]


@pytest.mark.parametrize("t0", SWITCH_POINTS)
def test_se2_continuous_across_series_switch(t0):
    """Just below/above each switch point the maps agree with expm and are smooth."""
    ts = t0 * (1 + np.array([-1e-9, -1e-13, 0.0, 1e-13, 1e-9]))
    xi = np.column_stack([np.full(5, 0.8), np.full(5, -1.3), ts])
    g = se2_exp(xi)
    np.testing.assert_allclose(se2_matrix(g), scipy.linalg.expm(hat2(xi)), rtol=0, atol=4 * EPS)
    # a smooth function of t: second differences are at rounding level
    second = g[:-2, :2] - 2 * g[1:-1, :2] + g[2:, :2]
    assert np.all(np.abs(second[1]) < 8 * EPS)  # the three central points
    np.testing.assert_allclose(se2_log(g)[:, :2], xi[:, :2], rtol=0, atol=4 * EPS)


def test_se2_exp_log_high_precision_reference():
    mpmath = pytest.importorskip("mpmath")
    mpf = mpmath.mpf
    v = (0.8, -1.3)
    with mpmath.workdps(40):
        for t in np.concatenate([[0.0], np.logspace(-12, math.log10(3.1), 23), SWITCH_POINTS]):
            tm = mpf(float(t))
            a, b = (mpf(1), mpf(0)) if t == 0 else (mpmath.sin(tm) / tm, (1 - mpmath.cos(tm)) / tm)
            ref = [float(a * v[0] - b * v[1]), float(b * v[0] + a * v[1])]
            got = se2_exp([v[0], v[1], t])[:2]
            np.testing.assert_allclose(got, ref, rtol=2 * EPS, atol=0, err_msg=f"t={t}")
            # log of the (float) reference pose, with c = (t/2) cot(t/2)
            c = mpf(1) if t == 0 else (tm / 2) * mpmath.cot(tm / 2)
            ref_log = [float(c * ref[0] + tm / 2 * ref[1]), float(-tm / 2 * ref[0] + c * ref[1])]
            got_log = se2_log([ref[0], ref[1], t])[:2]
            np.testing.assert_allclose(got_log, ref_log, rtol=2 * EPS, atol=0, err_msg=f"t={t}")


def mixture_angles(rng, n, max_abs):
    """n angles: a fifth each exactly 0, 1e-12..1e-5, generic, near +-pi, -pi."""
    kind = rng.integers(0, 5, n)
    sign = rng.choice([-1.0, 1.0], n)
    return np.select(
        [kind == 0, kind == 1, kind == 2, kind == 3],
        [0.0, sign * 10.0 ** rng.uniform(-12, -5, n), rng.uniform(-max_abs, max_abs, n),
         sign * (PI - 10.0 ** rng.uniform(-10, -3, n))],
        -PI,
    )


def test_se2_dense_random_sweep():
    """Deterministic companion of the property tests, on many samples at once."""
    rng = np.random.default_rng(12345)
    n = 4000
    xi = np.column_stack([rng.uniform(-3, 3, (n, 2)), mixture_angles(rng, n, PI)])
    xi[xi[:, 2] >= PI, 2] = -PI
    g = se2_exp(xi).reshape(40, 100, 3)
    assert_in_range(g[..., 2])
    back = se2_log(g).reshape(n, 3)
    np.testing.assert_allclose(back[:, :2], xi[:, :2], rtol=0, atol=1e-12)
    assert np.array_equal(back[:, 2], xi[:, 2])
    np.testing.assert_allclose(
        se2_matrix(se2_exp(xi[:60])), scipy.linalg.expm(hat2(xi[:60])), rtol=0, atol=1e-13
    )
    # poses with angles far outside [-pi, pi)
    g = np.column_stack([rng.uniform(-3, 3, (n, 2)), mixture_angles(rng, n, 40.0)])
    lg = se2_log(g)
    assert_in_range(lg[:, 2])
    assert_same_pose(se2_exp(lg), g)
    assert_same_pose(se2_from_matrix(se2_matrix(g)), g, atol=1e-14)
    assert_in_range(se2_compose(g, g[::-1])[:, 2])
    assert_in_range(se2_inverse(g)[:, 2])


def test_se2_from_matrix_half_turn_is_wrapped():
    m = np.diag([-1.0, -1.0, 1.0])  # atan2(+0, -1) = +pi
    assert se2_from_matrix(m)[2] == -PI
    assert se2_inverse([0.0, 0.0, -PI])[2] == -PI


# ---------------------------------------------------------------------------
# SE(2) group structure
# ---------------------------------------------------------------------------


@pytest.mark.slow
@FAST
@given(st.data())
def test_se2_group_axioms(data):
    shape = data.draw(batch_shapes)
    g, h, k = (data.draw(se2_arrays(shape)) for _ in range(3))
    # compose agrees with the product of homogeneous matrices (pins the convention)
    np.testing.assert_allclose(se2_matrix(se2_compose(g, h)), pose_matrix(g) @ pose_matrix(h), atol=1e-12)
    assert_in_range(se2_compose(g, h)[..., 2])
    assert_same_pose(se2_compose(se2_compose(g, h), k), se2_compose(g, se2_compose(h, k)))
    e = np.zeros(3)
    assert_same_pose(se2_compose(g, e), g, atol=0)
    assert_same_pose(se2_compose(e, g), g, atol=0)
    gi = se2_inverse(g)
    assert_in_range(gi[..., 2])
    assert_same_pose(se2_compose(g, gi), np.zeros_like(g))
    assert_same_pose(se2_compose(gi, g), np.zeros_like(g))
    assert_same_pose(se2_inverse(gi), g)


def test_se2_compose_broadcasts_and_known_value():
    g = np.array([1.0, 2.0, PI / 2])
    h = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, PI / 2]])
    np.testing.assert_allclose(se2_compose(g, h), [[1.0, 3.0, PI / 2], [0.0, 2.0, -PI]], atol=1e-15)
    out = se2_compose(np.zeros((4, 1, 3)), np.zeros((5, 3)))
    assert out.shape == (4, 5, 3)
    np.testing.assert_allclose(se2_inverse([1.0, 2.0, PI / 2]), [-2.0, 1.0, -PI / 2], atol=1e-15)


@pytest.mark.slow
@FAST
@given(se2_arrays(max_abs_angle=10.0))
def test_se2_matrix_round_trip(g):
    m = se2_matrix(g)
    assert m.shape == g.shape + (3,)
    np.testing.assert_allclose(m, pose_matrix(g), rtol=0, atol=0)
    back = se2_from_matrix(m)
    assert_in_range(back[..., 2])
    assert_same_pose(back, g, atol=1e-14)


# ---------------------------------------------------------------------------
# SE(2) adjoint
# ---------------------------------------------------------------------------


@pytest.mark.slow
@FAST
@given(st.data())
def test_se2_adjoint_conjugation(data):
    shape = data.draw(batch_shapes)
    g = data.draw(se2_arrays(shape))
    xi = data.draw(se2_arrays(shape))
    ad = se2_adjoint(g)
    assert ad.shape == shape + (3, 3)
    ad_xi = (ad @ xi[..., None])[..., 0]
    # infinitesimal form: hat(Ad_g xi) = G hat(xi) G^-1
    G = pose_matrix(g)
    np.testing.assert_allclose(hat2(ad_xi), G @ hat2(xi) @ np.linalg.inv(G), atol=1e-12)
    # group form: exp(Ad_g xi) = g exp(xi) g^-1
    rhs = se2_compose(se2_compose(g, se2_exp(xi)), se2_inverse(g))
    assert_same_pose(se2_exp(ad_xi), rhs, atol=1e-11)


@pytest.mark.slow
@FAST
@given(st.data())
def test_se2_adjoint_is_homomorphism(data):
    shape = data.draw(batch_shapes)
    g, h = data.draw(se2_arrays(shape)), data.draw(se2_arrays(shape))
    np.testing.assert_allclose(se2_adjoint(se2_compose(g, h)), se2_adjoint(g) @ se2_adjoint(h), atol=1e-12)
    np.testing.assert_allclose(se2_adjoint(se2_inverse(g)), np.linalg.inv(se2_adjoint(g)), atol=1e-11)


def test_se2_adjoint_known_value():
    np.testing.assert_allclose(
        se2_adjoint([2.0, 3.0, PI / 2]), [[0, -1, 3.0], [1, 0, -2.0], [0, 0, 1]], atol=1e-15
    )


# ---------------------------------------------------------------------------
# SE(2) running products
# ---------------------------------------------------------------------------


def sequential_cumprod(steps, axis):
    s = np.moveaxis(steps, axis, 0)
    out = np.empty_like(s)
    if len(s):
        out[0] = s[0]
    for k in range(1, len(s)):
        out[k] = se2_compose(out[k - 1], s[k])
    return np.moveaxis(out, 0, axis)


@pytest.mark.slow
@FAST
@given(st.data())
def test_se2_cumprod_matches_sequential_loop(data):
    shape = data.draw(array_shapes(min_dims=1, max_dims=3, min_side=0, max_side=6))
    axis = data.draw(st.integers(-len(shape) - 1, len(shape) - 1).filter(lambda a: a != -1))
    steps = data.draw(se2_arrays(shape, max_abs_angle=PI))
    got = se2_cumprod(steps, axis=axis)
    assert got.shape == steps.shape
    assert_in_range(got[..., 2])
    expected = sequential_cumprod(steps, axis)
    assert_same_pose(got, expected, atol=1e-11)
    total = se2_product(steps, axis=axis)
    ax = axis % steps.ndim
    assert total.shape == steps.shape[:ax] + steps.shape[ax + 1:]
    if steps.shape[ax]:
        assert_same_pose(total, np.take(expected, -1, axis=ax), atol=1e-11)
    else:
        np.testing.assert_array_equal(total, 0.0)


def test_se2_cumprod_known_square():
    # four "forward 1 then turn left a quarter" steps close the unit square
    steps = np.tile([1.0, 0.0, PI / 2], (4, 1))
    cp = se2_cumprod(steps)
    np.testing.assert_allclose(cp[:, :2], [[1, 0], [1, 1], [0, 1], [0, 0]], atol=1e-15)
    assert_same_pose(se2_product(steps), np.zeros(3), atol=1e-15)
    # along axis 1 of a (2, 4, 3) batch, with the mirror-image (right-turning) square
    batch = np.stack([steps, steps * [1, -1, -1]])
    out = se2_cumprod(batch, axis=1)
    assert out.shape == (2, 4, 3)
    np.testing.assert_allclose(out[0], cp, atol=0)
    np.testing.assert_allclose(out[1, :, :2], [[1, 0], [1, -1], [0, -1], [0, 0]], atol=1e-15)
    np.testing.assert_allclose(se2_cumprod(batch.swapaxes(0, 1), axis=0), out.swapaxes(0, 1), atol=0)


@pytest.mark.slow
@FAST
@given(se2_arrays(shape=(), max_abs_angle=2.0), st.integers(1, 200), st.floats(1e-3, 0.1))
def test_se2_product_of_constant_twist_is_exp(xi, n, dt):
    steps = np.broadcast_to(se2_exp(xi * dt), (n, 2, 3))  # also a batch axis
    assert_same_pose(se2_product(steps), np.broadcast_to(se2_exp(n * dt * xi), (2, 3)), atol=1e-11)
    assert_same_pose(se2_product(steps.swapaxes(0, 1), axis=1), np.broadcast_to(se2_exp(n * dt * xi), (2, 3)), atol=1e-11)


# ---------------------------------------------------------------------------
# SE(2) distance
# ---------------------------------------------------------------------------


@pytest.mark.slow
@FAST
@given(st.data())
def test_se2_distance_properties(data):
    shape = data.draw(batch_shapes)
    g, h, k = (data.draw(se2_arrays(shape)) for _ in range(3))
    d = se2_distance(g, h)
    assert np.shape(d) == shape
    assert np.all(d >= 0)
    np.testing.assert_allclose(se2_distance(se2_compose(k, g), se2_compose(k, h)), d, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(se2_distance(h, g), d, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(se2_distance(g, g), 0.0, atol=1e-14)
    # it is the weighted norm of the relative twist
    xi = se2_log(se2_compose(se2_inverse(g), h))
    expected = np.sqrt(xi[..., 0] ** 2 + xi[..., 1] ** 2 + (xi[..., 2] / PI) ** 2)
    np.testing.assert_allclose(d, expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(
        se2_distance(g, h, angle_weight=2.0),
        np.sqrt(xi[..., 0] ** 2 + xi[..., 1] ** 2 + (2 * xi[..., 2]) ** 2),
        rtol=1e-12, atol=1e-15,
    )


def test_se2_distance_half_turn_weighs_one_body_length():
    e = np.zeros(3)
    np.testing.assert_allclose(se2_distance(e, [0.0, 0.0, PI]), 1.0, rtol=1e-15)
    np.testing.assert_allclose(se2_distance(e, [0.0, 0.0, -PI / 2]), 0.5, rtol=1e-15)
    np.testing.assert_allclose(se2_distance(e, [1.0, 0.0, 0.0]), 1.0, rtol=1e-15)
    np.testing.assert_allclose(se2_distance(e, [0.0, 0.0, 2 * PI + 0.1]), 0.1 / PI, rtol=1e-12)
    np.testing.assert_allclose(se2_distance(e, [0.0, 0.0, PI], angle_weight=1.0), PI, rtol=1e-15)
    np.testing.assert_allclose(se2_distance(e, [0.0, 0.0, PI], angle_weight=0.0), 0.0, atol=0)
    # not right-invariant: the distance is measured in the body frame of g
    g, h, k = np.array([0.0, 0, 0]), np.array([0.0, 0, 1.0]), np.array([3.0, 0, 0])
    assert abs(se2_distance(se2_compose(g, k), se2_compose(h, k)) - se2_distance(g, h)) > 0.5


# ---------------------------------------------------------------------------
# SE(3)
# ---------------------------------------------------------------------------


@pytest.mark.slow
@FAST
@given(se3_twists())
def test_se3_exp_matches_expm_and_scipy(xi):
    T = se3_exp(xi)
    assert T.shape == xi.shape[:-1] + (4, 4) and T.dtype == np.float64
    if xi.size:
        np.testing.assert_allclose(T, scipy.linalg.expm(hat6(xi)), rtol=0, atol=1e-13)
        flat = xi.reshape(-1, 6)
        ref = RigidTransform.from_exp_coords(np.concatenate([flat[:, 3:], flat[:, :3]], axis=1))
        np.testing.assert_allclose(T.reshape(-1, 4, 4), ref.as_matrix(), rtol=0, atol=1e-13)


@pytest.mark.slow
@FAST
@given(se3_twists())
def test_se3_log_exp_round_trip(xi):
    back = se3_log(se3_exp(xi))
    assert back.shape == xi.shape
    np.testing.assert_allclose(back[..., :3], xi[..., :3], rtol=0, atol=1e-11)
    # the rotation part is recovered to relative accuracy even for tiny angles
    w, wb = xi[..., 3:], back[..., 3:]
    err = np.linalg.norm(wb - w, axis=-1)
    assert np.all(err <= 1e-14 * np.linalg.norm(w, axis=-1))


@pytest.mark.slow
@FAST
@given(se3_twists(), st.sampled_from([1.0, -1.0, 2.0, 1.5]))
def test_se3_exp_log_round_trip_any_angle(xi, scale):
    # angles up to 2 pi, including exactly pi: log picks |w| <= pi, exp undoes it
    xi = xi * [1, 1, 1, scale, scale, scale]
    T = se3_exp(xi)
    back = se3_log(T)
    assert np.all(np.linalg.norm(back[..., 3:], axis=-1) <= PI + 1e-12)
    np.testing.assert_allclose(se3_exp(back), T, rtol=0, atol=1e-12)
    if xi.size:
        scipy_log = RigidTransform.from_matrix(T.reshape(-1, 4, 4)).as_exp_coords()
        ok = np.linalg.norm(back.reshape(-1, 6)[:, 3:], axis=-1) < PI - 1e-6  # unique there
        np.testing.assert_allclose(back.reshape(-1, 6)[ok][:, 3:], scipy_log[ok][:, :3], atol=1e-12)
        np.testing.assert_allclose(back.reshape(-1, 6)[ok][:, :3], scipy_log[ok][:, 3:], atol=1e-12)


def test_se3_exactly_half_turn_and_zero():
    xi = np.array([[0.3, -1.0, 2.0, 0.0, 0.0, PI], [0.3, -1.0, 2.0, 0, PI / math.sqrt(2), PI / math.sqrt(2)]])
    T = se3_exp(xi)
    back = se3_log(T)
    np.testing.assert_allclose(np.linalg.norm(back[:, 3:], axis=-1), PI, rtol=1e-15)
    np.testing.assert_allclose(se3_exp(back), T, atol=1e-14)
    np.testing.assert_array_equal(se3_exp(np.zeros(6)), np.eye(4))
    np.testing.assert_array_equal(se3_log(np.eye(4)), np.zeros(6))


def test_se3_dense_random_sweep():
    rng = np.random.default_rng(54321)
    n = 3000
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    mag = np.abs(mixture_angles(rng, n, PI))
    mag = np.minimum(mag, PI - 1e-10)  # at |w| = pi the sign of w is arbitrary
    xi = np.column_stack([rng.uniform(-3, 3, (n, 3)), mag[:, None] * d]).reshape(30, 100, 6)
    T = se3_exp(xi)
    np.testing.assert_allclose(T[0, :60], scipy.linalg.expm(hat6(xi[0, :60])), rtol=0, atol=1e-13)
    back = se3_log(T)
    np.testing.assert_allclose(back[..., :3], xi[..., :3], rtol=0, atol=1e-11)
    err = np.linalg.norm(back[..., 3:] - xi[..., 3:], axis=-1)
    assert np.all(err <= 1e-14 * np.linalg.norm(xi[..., 3:], axis=-1))


@pytest.mark.parametrize("w", [1e-9, -1e-9, 2.5e-12])
def test_se3_exp_series_near_zero(w):
    # second order in w: the neglected terms are O(w^2) relative to those kept
    xi = np.array([1.0, -2.0, 0.5, w, -2 * w, 0.5 * w])
    v, om = xi[:3], xi[3:]
    K = hat3(om)
    T = se3_exp(xi)
    np.testing.assert_allclose(T[:3, :3], np.eye(3) + K + 0.5 * K @ K, rtol=1e-15, atol=0)
    np.testing.assert_allclose(T[:3, 3], v + 0.5 * K @ v + K @ K @ v / 6, rtol=1e-15, atol=0)
    np.testing.assert_allclose(se3_log(T), xi, rtol=1e-15, atol=0)


@pytest.mark.parametrize("t0", SWITCH_POINTS)
def test_se3_continuous_across_series_switch(t0):
    d = np.array([0.6, -0.48, 0.64])
    ts = t0 * (1 + np.array([-1e-9, -1e-13, 0.0, 1e-13, 1e-9]))
    xi = np.column_stack([np.tile([0.8, -1.3, 0.4], (5, 1)), ts[:, None] * d])
    T = se3_exp(xi)
    np.testing.assert_allclose(T, scipy.linalg.expm(hat6(xi)), rtol=0, atol=4 * EPS)
    second = T[:-2] - 2 * T[1:-1] + T[2:]
    assert np.all(np.abs(second[1]) < 8 * EPS)
    np.testing.assert_allclose(se3_log(T), xi, rtol=0, atol=4 * EPS)


def test_se3_exp_high_precision_reference():
    mpmath = pytest.importorskip("mpmath")
    d = np.array([0.6, -0.48, 0.64])
    off = ~np.eye(3, dtype=bool)  # off-diagonal rotation entries are O(t): checked relatively
    with mpmath.workdps(40):
        for t in np.concatenate([np.logspace(-12, math.log10(3.1), 12), SWITCH_POINTS]):
            xi = np.concatenate([[0.8, -1.3, 0.4], t * d])
            ref = np.array(mpmath.expm(mpmath.matrix(hat6(xi).tolist())).tolist(), dtype=float)
            got = se3_exp(xi)
            np.testing.assert_allclose(got[:3, 3], ref[:3, 3], rtol=3 * EPS, atol=0, err_msg=f"t={t}")
            np.testing.assert_allclose(got[:3, :3][off], ref[:3, :3][off], rtol=3 * EPS, atol=0)


# ---------------------------------------------------------------------------
# input handling
# ---------------------------------------------------------------------------

BAD_SHAPES = [
    (se2_exp, "xi", np.zeros((4, 2)), "(..., 3)"),
    (se2_log, "g", np.zeros((2, 4)), "(..., 3)"),
    (se2_inverse, "g", np.zeros(()), "(..., 3)"),
    (se2_adjoint, "g", np.zeros((3, 3, 2)), "(..., 3)"),
    (se2_matrix, "g", np.zeros(6), "(..., 3)"),
    (se2_from_matrix, "m", np.zeros((2, 3)), "(..., 3, 3)"),
    (se2_from_matrix, "m", np.zeros((5, 3, 4)), "(..., 3, 3)"),
    (se2_cumprod, "steps", np.zeros((10, 2)), "(..., 3)"),
    (se2_product, "steps", np.zeros((10, 4)), "(..., 3)"),
    (se3_exp, "xi", np.zeros((2, 3)), "(..., 6)"),
    (se3_log, "T", np.zeros((3, 3)), "(..., 4, 4)"),
    (se3_log, "T", np.zeros((2, 4, 3)), "(..., 4, 4)"),
]


@pytest.mark.parametrize("func,name,arg,expected", BAD_SHAPES, ids=lambda x: getattr(x, "__name__", None))
def test_bad_shapes_raise_helpful_value_error(func, name, arg, expected):
    with pytest.raises(ValueError) as info:
        func(arg)
    msg = str(info.value)
    assert msg == f"{func.__name__}: {name} must have shape {expected}, got {arg.shape}"


def test_two_argument_functions_check_each_argument():
    ok, bad = np.zeros(3), np.zeros((2, 2))
    for func in (se2_compose, se2_distance):
        with pytest.raises(ValueError, match=r"h must have shape \(\.\.\., 3\), got \(2, 2\)"):
            func(ok, bad)
        with pytest.raises(ValueError, match=r"g must have shape \(\.\.\., 3\), got \(2, 2\)"):
            func(bad, ok)
        with pytest.raises(ValueError, match=r"\(2, 3\).*\(4, 3\).*broadcast"):
            func(np.zeros((2, 3, 3)), np.zeros((4, 3, 3)))


def test_se2_exp_message_example_from_spec():
    with pytest.raises(ValueError, match=r"^se2_exp: xi must have shape \(\.\.\., 3\), got \(4, 2\)$"):
        se2_exp(np.ones((4, 2)))


def test_cumprod_axis_errors():
    steps = np.zeros((5, 4, 3))
    for func in (se2_cumprod, se2_product):
        with pytest.raises(ValueError, match="component axis"):
            func(steps, axis=-1)
        with pytest.raises(ValueError, match="component axis"):
            func(steps, axis=2)
        with pytest.raises(ValueError, match="out of range"):
            func(steps, axis=3)
        with pytest.raises(ValueError, match=r"at least one axis.*got \(3,\)"):
            func(np.zeros(3))
        with pytest.raises(TypeError, match="axis must be an integer"):
            func(steps, axis=0.5)


def test_distance_rejects_bad_angle_weight():
    for w in (-1.0, np.nan, np.inf):
        with pytest.raises(ValueError, match="angle_weight"):
            se2_distance(np.zeros(3), np.zeros(3), angle_weight=w)


def test_non_numeric_input_raises_type_error():
    with pytest.raises(TypeError, match="se2_exp: xi must be a real numeric array"):
        se2_exp(np.array([1, 2, 3j]))
    with pytest.raises(TypeError, match="wrap_angle: theta"):
        wrap_angle(["a"])


def test_array_likes_give_float_arrays():
    for out in (
        se2_exp([1, 0, 0]), se2_log([[1, 2, 0]]), se2_compose([1, 2, 3], (0, 0, 0)),
        se2_inverse([1, 0, 0]), se2_adjoint([0, 0, 0]), se2_matrix([0, 0, 0]),
        se2_from_matrix(np.eye(3, dtype=int)), se2_cumprod([[1, 0, 0]]), se2_product([[1, 0, 0]]),
        se3_exp([0, 0, 0, 0, 0, 1]), se3_log(np.eye(4, dtype=int)), wrap_angle(7),
    ):
        assert np.asarray(out).dtype == np.float64
    np.testing.assert_array_equal(se2_cumprod([[1, 0, 0], [1, 0, 0]]), [[1, 0, 0], [2, 0, 0]])


def test_public_api():
    expected = {
        "wrap_angle", "se2_exp", "se2_log", "se2_compose", "se2_inverse", "se2_adjoint",
        "se2_matrix", "se2_from_matrix", "se2_cumprod", "se2_product", "se2_distance",
        "se3_exp", "se3_log", "se3_compose", "se3_inverse", "se3_adjoint", "se3_product",
        "se3_cumprod", "so3_hat", "checked_array", "time_axis", "checked_weight",
    }
    assert set(lie.__all__) == expected | {"GroupError", "GroupTypeError"}
    for name in expected:
        assert callable(getattr(lie, name)) and getattr(lie, name).__doc__
    from geogait.errors import GeogaitError
    assert issubclass(lie.GroupError, GeogaitError) and issubclass(lie.GroupError, ValueError)
    assert issubclass(lie.GroupTypeError, GeogaitError) and issubclass(lie.GroupTypeError, TypeError)


def test_se3_product_functions_edge_cases():
    # empty products are the identity; batch shapes that do not broadcast are named
    np.testing.assert_array_equal(lie.se3_product(np.zeros((0, 2, 4, 4))), np.broadcast_to(np.eye(4), (2, 4, 4)))
    assert lie.se3_cumprod(np.zeros((0, 4, 4))).shape == (0, 4, 4)
    with pytest.raises(ValueError, match=r"se3_compose: the batch .*\(2,\).*\(3,\).*broadcast"):
        lie.se3_compose(np.zeros((2, 4, 4)), np.zeros((3, 4, 4)))
    with pytest.raises(ValueError, match="pose-component axis"):
        lie.se3_product(np.zeros((5, 4, 4)), axis=-2)
    with pytest.raises(ValueError, match=r"se3_inverse: g must have shape \(\.\.\., 4, 4\)"):
        lie.se3_inverse(np.zeros((3, 3)))
    # hat(w) u = w x u
    w, u = np.array([0.3, -1.2, 2.0]), np.array([1.0, 0.5, -0.7])
    np.testing.assert_allclose(lie.so3_hat(w) @ u, np.cross(w, u))
