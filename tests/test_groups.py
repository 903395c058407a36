"""Tests for geogait.lie.groups: the Lie-group interface and its SE(2), SE(3), R^k implementations.

Property tests (hypothesis) draw batch shapes (including empty and 0-d
batches) and twists whose components are exactly zero, tiny (1e-12..1e-5) or
generic, so the Taylor branches near the identity are exercised. Checks are
the group axioms, exp/log round trips, the adjoint identity, left invariance
of the distance, agreement of SE(2) with geogait.lie.core (bit for bit) and of
SE(3) with independent computations (scipy.linalg.expm of the 4x4 hat matrix,
scipy's RigidTransform).
"""

import copy
import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import array_shapes, arrays
from scipy.spatial.transform import RigidTransform, Rotation

from geogait.lie import core as lie
from geogait.errors import GeogaitError
from geogait.lie.groups import (
    DEFAULT_ROTATION_WEIGHT,
    R1,
    SE2,
    SE3,
    GroupError,
    GroupTypeError,
    LieGroup,
    SE2Group,
    SE3Group,
    Translations,
    get_group,
)

FAST = settings(max_examples=25, deadline=None)
GROUPS = [SE2, SE3, R1, Translations(2), Translations(3)]
GROUP_IDS = [G.name for G in GROUPS]

# ---------------------------------------------------------------------------
# strategies
# ---------------------------------------------------------------------------

batch_shapes = array_shapes(min_dims=0, max_dims=2, min_side=0, max_side=3)
signs = st.sampled_from([-1.0, 1.0])
tiny = st.builds(lambda s, e: s * 10.0**e, signs, st.floats(-12.0, -5.0))
component = st.one_of(st.just(0.0), tiny, st.floats(-2.0, 2.0, allow_nan=False))
#: largest rotation angle drawn, below pi so that log(exp(xi)) = xi holds
MAX_ANGLE = 3.0


def _limit_rotation(G, xi):
    """Scale rotation parts so that |omega| <= MAX_ANGLE (principal branch of log)."""
    xi = np.array(xi, dtype=float)
    if G == SE3:
        w = xi[..., 3:]
        n = np.linalg.norm(w, axis=-1, keepdims=True)
        xi[..., 3:] = np.where(n > MAX_ANGLE, w * (MAX_ANGLE / np.maximum(n, 1e-300)), w)
    elif G == SE2:
        xi[..., 2] = np.clip(xi[..., 2], -MAX_ANGLE, MAX_ANGLE)
    return xi


@st.composite
def twists(draw, G, shape=None):
    if shape is None:
        shape = draw(batch_shapes)
    xi = draw(arrays(np.float64, tuple(shape) + (G.dim,), elements=component, fill=st.nothing()))
    return _limit_rotation(G, xi)


@st.composite
def group_and_twists(draw, n=1):
    G = draw(st.sampled_from(GROUPS))
    shape = draw(batch_shapes)
    return (G, *[draw(twists(G, shape)) for _ in range(n)])


def assert_same_pose(G, g, h, atol=1e-9):
    """g and h equal as group elements (angle wrapping does not matter)."""
    g, h = np.broadcast_arrays(np.asarray(g, float), np.asarray(h, float))
    np.testing.assert_allclose(G.log(G.between(g, h)), 0.0, atol=atol)


# ---------------------------------------------------------------------------
# attributes, identity, lookup
# ---------------------------------------------------------------------------

def test_attributes():
    assert (SE2.name, SE2.dim, SE2.pose_shape) == ("SE2", 3, (3,))
    assert SE2.pose_names == ("x", "y", "theta")
    assert SE2.velocity_names == ("v_x", "v_y", "omega")
    np.testing.assert_array_equal(SE2.rotation_mask, [False, False, True])
    assert (SE3.name, SE3.dim, SE3.pose_shape, SE3.pose_names) == ("SE3", 6, (4, 4), None)
    assert SE3.velocity_names == ("v_x", "v_y", "v_z", "omega_x", "omega_y", "omega_z")
    np.testing.assert_array_equal(SE3.rotation_mask, [False] * 3 + [True] * 3)
    assert (R1.name, R1.dim, R1.pose_shape, R1.pose_names, R1.velocity_names) == \
        ("R1", 1, (1,), ("x",), ("v_x",))
    assert Translations(2).pose_names == ("x", "y")
    assert Translations(4).pose_names == ("x0", "x1", "x2", "x3")
    assert Translations(4).velocity_names == ("v_x0", "v_x1", "v_x2", "v_x3")
    assert not Translations(3).rotation_mask.any()
    assert DEFAULT_ROTATION_WEIGHT == 1 / math.pi
    for G in GROUPS:
        assert isinstance(G, LieGroup)
        assert G.rotation_mask.shape == (G.dim,) and G.rotation_mask.dtype == bool
        assert len(G.velocity_names) == G.dim


@pytest.mark.parametrize("G", GROUPS, ids=GROUP_IDS)
def test_identity_is_neutral_and_exp_of_zero(G):
    e = G.identity((2, 3))
    assert e.shape == (2, 3, *G.pose_shape)
    np.testing.assert_array_equal(G.exp(np.zeros((2, 3, G.dim))), e)
    np.testing.assert_array_equal(G.log(e), 0.0)
    g = G.exp(np.linspace(-1, 1, 2 * 3 * G.dim).reshape(2, 3, G.dim))
    np.testing.assert_allclose(G.compose(e, g), g, atol=1e-15)
    np.testing.assert_allclose(G.compose(g, e), g, atol=1e-15)
    assert G.identity().shape == G.pose_shape


def test_immutable_hashable_equal_by_name():
    with pytest.raises(AttributeError, match="immutable"):
        SE2.dim = 4
    with pytest.raises(AttributeError, match="immutable"):
        del SE3.name
    with pytest.raises(ValueError):  # the mask is read-only
        SE2.rotation_mask[0] = True
    assert Translations(3) == Translations(3) and hash(Translations(3)) == hash(Translations(3))
    assert Translations(1) == R1 and Translations(2) != R1 and SE2 != SE3
    assert SE2Group() == SE2 and SE3Group() == SE3
    assert len({SE2, SE2Group(), SE3, R1, Translations(1), Translations(2)}) == 4
    assert copy.deepcopy(SE3) is SE3 and copy.copy(SE2) is SE2
    assert SE2 != "SE2"


@pytest.mark.parametrize("G", GROUPS, ids=GROUP_IDS)
def test_to_dict_round_trip(G):
    d = G.to_dict()
    import json
    assert get_group(json.loads(json.dumps(d))) == G
    assert get_group(G) is G
    assert get_group(G.name) == G


def test_get_group_names():
    assert get_group("SE2") is SE2 and get_group("se(2)") is SE2 and get_group(" SE3 ") is SE3
    assert get_group("R1") is R1 and get_group("R") is R1 and get_group("R^1") is R1
    assert get_group("R3") == Translations(3) and get_group("r^4").dim == 4
    for bad in ("SO3", "R0", "R-1", "", "SE4"):
        with pytest.raises(GroupError, match="unknown group"):
            get_group(bad)
    with pytest.raises(GroupTypeError, match="got int"):
        get_group(3)
    with pytest.raises(GroupError, match="'name'"):
        get_group({"dim": 3})
    with pytest.raises(GroupError, match="unknown key"):
        get_group({"name": "SE2", "x": 1})
    with pytest.raises(GroupError, match="positive integer"):
        Translations(0)
    with pytest.raises(GroupError, match="positive integer"):
        Translations(True)
    assert issubclass(GroupError, GeogaitError) and issubclass(GroupError, ValueError)
    assert issubclass(GroupTypeError, GeogaitError) and issubclass(GroupTypeError, TypeError)


# ---------------------------------------------------------------------------
# group axioms and maps (property tests)
# ---------------------------------------------------------------------------

@pytest.mark.slow
@FAST
@given(group_and_twists(n=3))
def test_associativity(args):
    G, a, b, c = args
    ga, gb, gc = G.exp(a), G.exp(b), G.exp(c)
    assert_same_pose(G, G.compose(G.compose(ga, gb), gc), G.compose(ga, G.compose(gb, gc)))


@pytest.mark.slow
@FAST
@given(group_and_twists(n=1))
def test_inverse(args):
    G, a = args
    g = G.exp(a)
    e = G.identity(a.shape[:-1])
    assert_same_pose(G, G.compose(g, G.inverse(g)), e, atol=1e-12)
    assert_same_pose(G, G.compose(G.inverse(g), g), e, atol=1e-12)
    # inverse of exp is exp of the negative twist
    assert_same_pose(G, G.inverse(g), G.exp(-a), atol=1e-12)


@FAST
@given(group_and_twists(n=1))
def test_exp_log_round_trip(args):
    G, xi = args
    g = G.exp(xi)
    assert g.shape == xi.shape[:-1] + G.pose_shape
    out = G.log(g)
    assert out.shape == xi.shape
    # relative accuracy near the identity: tiny twists keep their digits
    np.testing.assert_allclose(out, xi, rtol=1e-9, atol=1e-12)
    assert_same_pose(G, G.exp(out), g, atol=1e-12)


@pytest.mark.slow
@FAST
@given(group_and_twists(n=2))
def test_adjoint_identity(args):
    G, a, xi = args
    g = G.exp(a)
    Ad = G.adjoint(g)
    assert Ad.shape == a.shape[:-1] + (G.dim, G.dim)
    lhs = G.compose(G.compose(g, G.exp(xi)), G.inverse(g))
    rhs = G.exp(np.einsum("...ij,...j->...i", Ad, xi))
    assert_same_pose(G, lhs, rhs, atol=1e-9)


@pytest.mark.slow
@FAST
@given(group_and_twists(n=3), st.sampled_from([0.0, 1 / math.pi, 1.0, 2.5]))
def test_distance_left_invariant_symmetric_and_weighted(args, w):
    G, a, b, k = args
    g, h, kk = G.exp(a), G.exp(b), G.exp(k)
    d = G.distance(g, h, rotation_weight=w)
    assert d.shape == a.shape[:-1]
    assert np.all(d >= 0)
    np.testing.assert_allclose(G.distance(G.compose(kk, g), G.compose(kk, h), rotation_weight=w),
                               d, rtol=1e-8, atol=1e-10)
    # the distance is the weighted norm of the body-frame log (definition, eq. 3.2)
    xi = G.log(G.between(g, h))
    weights = np.where(G.rotation_mask, w, 1.0)
    np.testing.assert_allclose(d, np.linalg.norm(weights * xi, axis=-1), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(G.distance(g, g), 0.0, atol=1e-12)


def test_distance_half_turn_weighs_one_body_length():
    # thesis §3.3: pi rad of rotation counts like one body length
    np.testing.assert_allclose(SE2.distance(SE2.identity(), [0.0, 0.0, math.pi - 1e-12]), 1.0)
    rot = SE3.exp([0, 0, 0, 0, 0, math.pi - 1e-12])
    np.testing.assert_allclose(SE3.distance(SE3.identity(), rot), 1.0)
    np.testing.assert_allclose(SE3.distance(SE3.identity(), SE3.exp([0.0, 3.0, 4.0, 0, 0, 0])), 5.0)
    np.testing.assert_allclose(Translations(2).distance([1.0, 1.0], [4.0, 5.0]), 5.0)
    np.testing.assert_allclose(R1.distance([2.0], [-1.0]), 3.0)
    for G in GROUPS:
        with pytest.raises(GroupError, match="rotation_weight|angle_weight"):
            G.distance(G.identity(), G.identity(), rotation_weight=-1.0)


@pytest.mark.slow
@FAST
@given(st.sampled_from(GROUPS), st.integers(0, 7), st.integers(0, 3), st.data())
def test_product_and_cumprod_equal_sequential_composition(G, T, m, data):
    steps = data.draw(twists(G, (T, m)))
    g = G.exp(0.7 * steps)
    # independent reference: left-to-right composition, one factor at a time
    ref = [G.identity((m,))]
    for k in range(T):
        ref.append(G.compose(ref[-1], g[k]))
    cum = G.cumprod(g, axis=0)
    assert cum.shape == g.shape
    for k in range(T):
        assert_same_pose(G, cum[k], ref[k + 1], atol=1e-12)
    prod = G.product(g, axis=0)
    assert prod.shape == (m, *G.pose_shape)
    assert_same_pose(G, prod, ref[-1], atol=1e-12)
    # another axis: same numbers
    moved = np.moveaxis(g, 0, 1)
    assert_same_pose(G, G.product(moved, axis=1), prod, atol=1e-12)
    assert_same_pose(G, np.moveaxis(G.cumprod(moved, axis=1), 1, 0), cum, atol=1e-12)


@pytest.mark.parametrize("G", GROUPS, ids=GROUP_IDS)
def test_product_axis_errors(G):
    steps = G.identity((4, 2))
    with pytest.raises(GroupError, match="component axis"):
        G.product(steps, axis=-1)
    with pytest.raises(GroupError, match="out of range"):
        G.cumprod(steps, axis=7)
    with pytest.raises(GroupTypeError, match="axis must be an integer"):
        G.product(steps, axis=0.5)


# ---------------------------------------------------------------------------
# SE(2): the group object is geogait.lie.core, bit for bit
# ---------------------------------------------------------------------------

@pytest.mark.slow
@FAST
@given(batch_shapes, st.data())
def test_se2_bit_identical_to_lie(shape, data):
    a = data.draw(twists(SE2, shape)) * 1.5  # also beyond pi for exp (wrapping)
    b = data.draw(twists(SE2, shape))
    g, h = lie.se2_exp(a), lie.se2_exp(b)
    np.testing.assert_array_equal(SE2.exp(a), lie.se2_exp(a))
    np.testing.assert_array_equal(SE2.log(g), lie.se2_log(g))
    np.testing.assert_array_equal(SE2.compose(g, h), lie.se2_compose(g, h))
    np.testing.assert_array_equal(SE2.inverse(g), lie.se2_inverse(g))
    np.testing.assert_array_equal(SE2.adjoint(g), lie.se2_adjoint(g))
    np.testing.assert_array_equal(SE2.between(g, h), lie.se2_compose(lie.se2_inverse(g), h))
    np.testing.assert_array_equal(SE2.distance(g, h), lie.se2_distance(g, h))
    np.testing.assert_array_equal(SE2.distance(g, h, rotation_weight=0.3),
                                  lie.se2_distance(g, h, angle_weight=0.3))
    steps = np.stack([g, h, g], axis=0)
    np.testing.assert_array_equal(SE2.product(steps, axis=0), lie.se2_product(steps, axis=0))
    np.testing.assert_array_equal(SE2.cumprod(steps, axis=0), lie.se2_cumprod(steps, axis=0))


def test_se2_checks_poses():
    ok = SE2.check_poses([[0, 1, 2]], "here")
    assert ok.dtype == np.float64
    with pytest.raises(GroupError, match=r"here: SE2 poses must have shape \(\.\.\., 3\).*got shape \(2, 2\)"):
        SE2.check_poses(np.zeros((2, 2)), "here")
    with pytest.raises(GroupError, match=r"non-finite value \(nan\) at index \(1, 2\)"):
        SE2.check_poses([[0, 0, 0], [0, 0, np.nan]], "here")
    with pytest.raises(GroupTypeError, match="real numeric"):
        SE2.check_poses(np.array(["a", "b", "c"]), "here")


# ---------------------------------------------------------------------------
# SE(3) against independent computations
# ---------------------------------------------------------------------------

def _hat_se3(xi):
    v, w = xi[:3], xi[3:]
    m = np.zeros((4, 4))
    m[:3, :3] = [[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]
    m[:3, 3] = v
    return m


@pytest.mark.slow
@FAST
@given(twists(SE3, shape=(4,)))
def test_se3_exp_matches_matrix_exponential(xi):
    got = SE3.exp(xi)
    for k in range(xi.shape[0]):
        np.testing.assert_allclose(got[k], scipy.linalg.expm(_hat_se3(xi[k])), atol=1e-13)


@pytest.mark.slow
@FAST
@given(twists(SE3, shape=(3,)), twists(SE3, shape=(3,)))
def test_se3_compose_inverse_match_scipy_rigid_transform(a, b):
    g, h = SE3.exp(a), SE3.exp(b)
    ref = (RigidTransform.from_matrix(g) * RigidTransform.from_matrix(h)).as_matrix()
    np.testing.assert_allclose(SE3.compose(g, h), ref, atol=1e-13)
    np.testing.assert_allclose(SE3.inverse(g), RigidTransform.from_matrix(g).inv().as_matrix(),
                               atol=1e-13)
    np.testing.assert_array_equal(SE3.compose(g, h)[..., 3, :], [[0, 0, 0, 1]] * 3)


def test_se3_adjoint_matches_conjugation_of_hat_matrices():
    rng = np.random.default_rng(3)
    for _ in range(5):
        g = SE3.exp(rng.normal(size=6))
        xi = rng.normal(size=6)
        conj = g @ _hat_se3(xi) @ np.linalg.inv(g)
        ad = SE3.adjoint(g) @ xi
        np.testing.assert_allclose(_hat_se3(ad), conj, atol=1e-12)


def test_se3_check_poses_rejects_non_rigid_matrices():
    good = SE3.exp(np.array([[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]] * 2))
    assert SE3.check_poses(good, "g").shape == (2, 4, 4)
    shear = good.copy()
    shear[1, 0, 1] += 0.01
    with pytest.raises(GroupError, match=r"g: the SE3 pose at batch index \(1,\) is not a rigid motion"):
        SE3.check_poses(shear, "g")
    reflect = good.copy()
    reflect[0, :3, :3] = -reflect[0, :3, :3]
    with pytest.raises(GroupError, match="det R = -1"):
        SE3.check_poses(reflect, "g")
    bottom = good.copy()
    bottom[0, 3, 0] = 0.5
    with pytest.raises(GroupError, match="bottom row"):
        SE3.check_poses(bottom, "g")
    with pytest.raises(GroupError, match=r"\(\.\.\., 4, 4\)"):
        SE3.check_poses(np.zeros((3, 3)), "g")
    # rotations re-orthonormalised in single precision are accepted
    single = good.astype(np.float32).astype(np.float64)
    SE3.check_poses(single, "g")


def test_se3_long_cumprod_stays_a_rigid_motion():
    # a constant twist applied 2000 times: the running product is exp(k xi)
    xi = np.array([0.01, -0.02, 0.005, 0.003, 0.004, -0.005])
    steps = np.broadcast_to(SE3.exp(xi), (2000, 4, 4))
    cum = SE3.cumprod(steps)
    k = np.arange(1, 2001)[:, None]
    np.testing.assert_allclose(cum, SE3.exp(k * xi), atol=1e-11)
    SE3.check_poses(cum, "cumprod")
    r = Rotation.from_matrix(cum[-1, :3, :3])
    np.testing.assert_allclose(r.as_rotvec(), SE3.log(cum[-1])[3:], atol=1e-11)


# ---------------------------------------------------------------------------
# R^k: the trivial group
# ---------------------------------------------------------------------------

@pytest.mark.slow
@FAST
@given(st.integers(1, 4), st.data())
def test_translations_are_vector_addition(k, data):
    G = Translations(k)
    a = data.draw(twists(G, (3,)))
    b = data.draw(twists(G, (3,)))
    np.testing.assert_array_equal(G.exp(a), a)
    np.testing.assert_array_equal(G.log(a), a)
    np.testing.assert_array_equal(G.compose(a, b), a + b)
    np.testing.assert_array_equal(G.inverse(a), -a)
    np.testing.assert_array_equal(G.between(a, b), b - a)
    np.testing.assert_array_equal(G.adjoint(a), np.broadcast_to(np.eye(k), (3, k, k)))
    np.testing.assert_allclose(G.product(a, axis=0), a.sum(axis=0))
    np.testing.assert_allclose(G.cumprod(a, axis=0), np.cumsum(a, axis=0))
    np.testing.assert_allclose(G.distance(a, b), np.linalg.norm(b - a, axis=-1))
    # exp returns a copy, never a view of the caller's array
    out = G.exp(a)
    out[...] = 99.0
    assert not np.any(a == 99.0)


def test_translations_shape_errors():
    with pytest.raises(GroupError, match=r"R2.compose: h must have shape \(\.\.\., 2\)"):
        Translations(2).compose(np.zeros(2), np.zeros(3))
    with pytest.raises(GroupError, match=r"R1 poses must have shape \(\.\.\., 1\) as \('x',\)"):
        R1.check_poses(np.zeros((4, 2)), "traj")


# --------------------------------------------------------------------------
# means of poses (the mean net motion of a trial's cycles)
# --------------------------------------------------------------------------

def test_se3_mean_is_the_karcher_mean_and_a_rigid_motion():
    from scipy.linalg import expm, logm

    rng = np.random.default_rng(7)

    def hat(v):
        X = np.zeros((4, 4))
        X[:3, 3] = v[:3]
        X[:3, :3] = [[0, -v[5], v[4]], [v[5], 0, -v[3]], [-v[4], v[3], 0]]
        return X

    G = np.stack([expm(hat(rng.normal(scale=0.4, size=6))) for _ in range(15)])
    m = SE3.mean(G)
    SE3.check_poses(m)  # a rigid motion, unlike the entrywise mean of the matrices
    # the defining property, with an independent logarithm: sum_i log(m^-1 g_i) = 0
    tangent = sum(np.real(logm(np.linalg.solve(m, g))) for g in G)
    np.testing.assert_allclose(tangent, 0.0, atol=1e-10)
    with pytest.raises(GroupError):  # why the entrywise mean will not do
        SE3.check_poses(G.mean(axis=0))


def test_se2_mean_unwraps_angles_about_the_first_and_keeps_small_spreads_bit_for_bit():
    rng = np.random.default_rng(8)
    g = np.column_stack([rng.normal(size=(9, 2)), rng.normal(scale=0.3, size=9)])
    np.testing.assert_array_equal(SE2.mean(g), g.mean(axis=0))
    turning = np.array([[0.1, 0.0, np.pi - 0.05], [0.1, 0.0, -np.pi + 0.05]])  # 0.1 rad apart across the cut
    m = SE2.mean(turning)
    assert abs(abs(m[2]) - np.pi) < 1e-12  # half a turn, not the 0 of the plain average
    np.testing.assert_allclose(Translations(2).mean(g[:, :2]), g[:, :2].mean(axis=0), rtol=0, atol=0)


# ---------------------------------------------------------------------------
# SE(3) against scipy's RigidTransform, through the group object
# ---------------------------------------------------------------------------

def _scipy_coords(xi):
    """geogait's twist (v, w) as scipy's exponential coordinates (w, v).

    Convention difference: geogait orders an SE(3) twist translation first,
    ``(v_x, v_y, v_z, w_x, w_y, w_z)``, like SE(2)'s ``(v_x, v_y, omega)``;
    ``RigidTransform.from_exp_coords`` / ``as_exp_coords`` order it rotation
    first, ``[rx, ry, rz, vx, vy, vz]``. Apart from the order both are the
    coordinates of the same 4x4 algebra element, ``[[hat(w), v], [0, 0]]``,
    so after the swap the two exponentials must agree to rounding; and
    ``v`` is the twist's linear part, not the matrix's translation ``p``
    (``p = V(w) v``), in both libraries.
    """
    xi = np.asarray(xi, dtype=float)
    return np.concatenate([xi[..., 3:], xi[..., :3]], axis=-1)


@FAST
@given(twists(SE3))
def test_se3_group_exp_and_log_match_scipy_rigid_transform(xi):
    # twists(SE3) draws exact zeros and 1e-12..1e-5 components too, so the
    # Taylor branches of both maps are compared with scipy's own series
    T = SE3.exp(xi)
    assert T.shape == xi.shape[:-1] + (4, 4)
    if not xi.size:
        return
    flat = xi.reshape(-1, 6)
    ref = RigidTransform.from_exp_coords(_scipy_coords(flat))
    np.testing.assert_allclose(T.reshape(-1, 4, 4), ref.as_matrix(), rtol=0, atol=1e-13)
    # log: |w| <= MAX_ANGLE = 3 < pi, where the logarithm is unique, so both libraries must
    # return the twist drawn (scipy's coordinates swapped back)
    back = SE3.log(T).reshape(-1, 6)
    np.testing.assert_allclose(_scipy_coords(back), ref.as_exp_coords(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(back, flat, rtol=0, atol=1e-11)


def test_se3_twist_linear_part_is_not_the_translation_in_either_library():
    # a quarter turn about z with linear part v = (1, 0, 0): the matrix's translation is
    # p = V(w) v = (sin(t)/t, (1 - cos t)/t, 0) with t = pi/2, i.e. (2/pi, 2/pi, 0)
    xi = np.array([1.0, 0.0, 0.0, 0.0, 0.0, np.pi / 2])
    T = SE3.exp(xi)
    np.testing.assert_allclose(T[:3, 3], [2 / np.pi, 2 / np.pi, 0.0], rtol=0, atol=1e-15)
    scipy_T = RigidTransform.from_exp_coords(_scipy_coords(xi))
    np.testing.assert_allclose(scipy_T.translation, T[:3, 3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(scipy_T.as_exp_coords()[3:], xi[:3], rtol=0, atol=1e-15)  # v, not p
    np.testing.assert_allclose(SE3.log(T), xi, rtol=0, atol=1e-15)


def test_se3_product_of_exponentials_matches_scipy_composition():
    rng = np.random.default_rng(26)
    xi = rng.normal(scale=0.7, size=(9, 6))
    ref = RigidTransform.from_exp_coords(_scipy_coords(xi[0]))
    for k in range(1, 9):
        ref = ref * RigidTransform.from_exp_coords(_scipy_coords(xi[k]))  # ref = exp(xi_0) ... exp(xi_k)
    np.testing.assert_allclose(SE3.product(SE3.exp(xi)), ref.as_matrix(), rtol=0, atol=1e-13)


# ---------------------------------------------------------------------------
# the layout: one module per group, the package re-exports everything
# ---------------------------------------------------------------------------

def test_each_group_lives_in_its_own_module():
    import geogait.lie.se2 as se2
    import geogait.lie.se3 as se3
    import geogait.lie.translations as translations

    assert type(SE2).__module__ == "geogait.lie.se2" and se2.SE2 is SE2
    assert type(SE3).__module__ == "geogait.lie.se3" and se3.SE3 is SE3
    assert Translations.__module__ == "geogait.lie.translations" and translations.R1 is R1
    assert LieGroup.__module__ == "geogait.lie.base"
    # each group's array maps sit beside its object, and the object returns them (bit for bit)
    assert se2.SE2Group._maps["exp"] is se2.se2_exp and se3.SE3Group._maps["log"] is se3.se3_log
    assert lie.se2_exp is se2.se2_exp and lie.se3_log is se3.se3_log and lie.wrap_angle is se2.wrap_angle


def test_the_lie_package_re_exports_every_public_name_of_every_module():
    import importlib

    import geogait.lie

    for leaf in ("core", "groups", "base", "se2", "se3", "translations"):
        module = importlib.import_module(f"geogait.lie.{leaf}")
        for name in module.__all__:
            assert getattr(geogait.lie, name) is getattr(module, name), f"geogait.lie.{name} ({leaf})"
    assert len(geogait.lie.__all__) == len(set(geogait.lie.__all__))
    assert importlib.import_module("geogait.lie.taylor").__all__ == []  # private coefficient functions only


def test_lie_modules_import_only_errors_and_each_other_without_circles():
    import ast
    import graphlib
    import pathlib

    import geogait.lie

    folder = pathlib.Path(geogait.lie.__file__).parent
    graph = {}
    for path in folder.glob("*.py"):
        name = "geogait.lie" if path.stem == "__init__" else f"geogait.lie.{path.stem}"
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):  # function-level imports count too
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("geogait"):
                deps.add(node.module)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names if a.name.startswith("geogait"))
        assert deps <= {"geogait.errors"} | {f"geogait.lie.{p.stem}" for p in folder.glob("*.py")}, (name, deps)
        graph[name] = deps - {"geogait.errors"}
    order = list(graphlib.TopologicalSorter(graph).static_order())  # raises CycleError on a circle
    assert order.index("geogait.lie.base") < order.index("geogait.lie.se2") < order.index("geogait.lie.groups")
