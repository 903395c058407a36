"""Tests for geogait.optimize.parametrize (thesis eqs. 2.19-2.21 and 3.10-3.12).

The reference implementations here are written independently of the module:
scalar loops over batch entries, joints, phases and bumps, with the periodic
bump obtained by summing periodic images of the compactly supported
``w(x) = 1 + cos(x N_o / f)`` on ``|x N_o / f| < pi`` (not by wrapping the
distance, as the module does), and the base-point bumps left out chosen by an
integer rule (bump ``k`` covers phase 0 iff ``2 min(k, N_o - k) < f``).
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from geogait.optimize.parametrize import BasePointBumps, EllipseBumps, GaitParametrization, bump_basis

TWO_PI = 2 * math.pi


# ----------------------------------------------------------------------------------------------
# Independent reference implementations
# ----------------------------------------------------------------------------------------------


def w_ref(x, n_bumps, overlap):
    """Eq. 2.20 with the overlap convention: compact support, not periodic."""
    y = x * n_bumps / overlap
    return 1.0 + math.cos(y) if abs(y) < math.pi else 0.0


def w_periodic_ref(phi, k, n_bumps, overlap, images=6):
    """Bump k as a function on the circle: the sum of the periodic images of w."""
    centre = TWO_PI * k / n_bumps
    return sum(w_ref(phi - centre + TWO_PI * m, n_bumps, overlap) for m in range(-images, images + 1))


def ellipse_bumps_ref(p, phi, n, n_bumps, overlap):
    """Eq. 2.19 for one flat parameter vector, layout [c, a, phase, u (n, K) row by row]."""
    p = list(map(float, p))
    c, a, ph = p[:n], p[n:2 * n], p[2 * n:3 * n]
    u = [p[3 * n + i * n_bumps: 3 * n + (i + 1) * n_bumps] for i in range(n)]
    out = np.empty((len(phi), n))
    for j, t in enumerate(phi):
        for i in range(n):
            v = c[i] + a[i] * math.sin(t + ph[i])
            for k in range(n_bumps):
                v += u[i][k] * w_periodic_ref(t, k, n_bumps, overlap)
            out[j, i] = v
    return out


def kept_ref(n_bumps, overlap):
    """Bumps whose (open) support misses phase 0: wrapped centre distance >= pi f / N_o."""
    return [k for k in range(n_bumps) if not (2 * min(k, n_bumps - k) < overlap)]


def base_point_ref(p, phi, n, n_bumps, overlap):
    """Eq. 3.10 for one flat parameter vector, layout [c, b, a, u (n, K_kept) row by row]."""
    kept = kept_ref(n_bumps, overlap)
    K = len(kept)
    p = list(map(float, p))
    c, b, a = p[:n], p[n:2 * n], p[2 * n:3 * n]
    u = [p[3 * n + i * K: 3 * n + (i + 1) * K] for i in range(n)]
    out = np.empty((len(phi), n))
    for j, t in enumerate(phi):
        for i in range(n):
            v = c[i] + (b[i] - c[i]) * math.cos(t) + a[i] * math.sin(t)
            for slot, k in enumerate(kept):
                v += u[i][slot] * w_periodic_ref(t, k, n_bumps, overlap)
            out[j, i] = v
    return out


def central_difference(model, p, phi, h=1e-6):
    return (model.shapes(p, phi + h) - model.shapes(p, phi - h)) / (2 * h)


# ----------------------------------------------------------------------------------------------
# EllipseBumps: agreement with eq. 2.19
# ----------------------------------------------------------------------------------------------


ELLIPSE_CASES = [(1, 5, 2.0), (2, 7, 1.0), (3, 12, 2.0), (2, 9, 3.0), (3, 10, 1.5), (2, 0, 2.0)]


@pytest.mark.slow
@pytest.mark.parametrize("n, K, f", ELLIPSE_CASES)
def test_ellipse_bumps_matches_direct_loop_for_batch_and_phases_outside_one_turn(n, K, f):
    rng = np.random.default_rng(1000 * n + 10 * K + int(10 * f))
    model = EllipseBumps(n, K, overlap=f)
    p = rng.normal(size=(2, 3, model.n_params))
    # phases well outside [0, 2 pi), negative ones included, and bump centres / edges exactly
    phi = np.concatenate([rng.uniform(-3 * TWO_PI, 4 * TWO_PI, 25),
                          TWO_PI * np.arange(max(K, 1)) / max(K, 1) - TWO_PI,
                          [0.0, TWO_PI, -TWO_PI]])
    got = model.shapes(p, phi)
    assert got.shape == (2, 3, phi.size, n)
    for idx in np.ndindex(2, 3):
        np.testing.assert_allclose(got[idx], ellipse_bumps_ref(p[idx], phi, n, K, f), rtol=0, atol=1e-10)


@pytest.mark.parametrize("n, K, f", ELLIPSE_CASES)
def test_ellipse_bumps_is_2pi_periodic(n, K, f):
    rng = np.random.default_rng(7 + n + K)
    model = EllipseBumps(n, K, overlap=f)
    p = rng.normal(size=(4, model.n_params))
    phi = rng.uniform(0, TWO_PI, 40)
    base = model.shapes(p, phi)
    for m in (-3, -1, 1, 2, 5):
        np.testing.assert_allclose(model.shapes(p, phi + m * TWO_PI), base, rtol=0, atol=1e-11)
        np.testing.assert_allclose(model.phase_derivative(p, phi + m * TWO_PI),
                                   model.phase_derivative(p, phi), rtol=0, atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(batch=st.lists(st.integers(1, 3), min_size=0, max_size=3), n=st.integers(1, 4),
       K=st.integers(3, 12), f=st.sampled_from([1.0, 2.0, 3.0]), seed=st.integers(0, 2**32 - 1))
def test_ellipse_bumps_batch_entries_equal_unbatched_calls(batch, n, K, f, seed):
    """Any leading axes: each batch entry equals the single-vector evaluation."""
    rng = np.random.default_rng(seed)
    model = EllipseBumps(n, K, overlap=f)
    p = rng.normal(size=tuple(batch) + (model.n_params,))
    phi = rng.uniform(-TWO_PI, 2 * TWO_PI, 9)
    got, dgot = model.shapes(p, phi), model.phase_derivative(p, phi)
    assert got.shape == dgot.shape == tuple(batch) + (9, n)
    for idx in np.ndindex(*batch):
        np.testing.assert_allclose(got[idx], model.shapes(p[idx], phi), rtol=0, atol=1e-12)
        np.testing.assert_allclose(dgot[idx], model.phase_derivative(p[idx], phi), rtol=0, atol=1e-12)
    if not batch:  # the unbatched case itself against the loop
        np.testing.assert_allclose(got, ellipse_bumps_ref(p, phi, n, K, f), rtol=0, atol=1e-10)


# ----------------------------------------------------------------------------------------------
# Phase derivative
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("n, K, f", [(2, 7, 1.0), (3, 12, 2.0), (2, 9, 3.0), (1, 30, 2.0), (2, 6, 1.5)])
def test_ellipse_phase_derivative_matches_central_difference(n, K, f):
    rng = np.random.default_rng(31 + K)
    model = EllipseBumps(n, K, overlap=f)
    p = rng.normal(size=(2, model.n_params))
    phi = rng.uniform(-TWO_PI, 2 * TWO_PI, 60)
    d = model.phase_derivative(p, phi)
    fd = central_difference(model, p, phi)
    # bumps are C^1 only, so the difference is O(h (N_o/f)^2) near their edges
    scale = 1.0 + (K / f) ** 2 * np.abs(p).max()
    np.testing.assert_allclose(d, fd, rtol=0, atol=1e-5 * scale)
    # the derivative is not trivially small: a wrong factor would show
    assert np.abs(d).max() > 1.0


@pytest.mark.parametrize("n, K, f", [(2, 7, 1.0), (3, 12, 2.0), (2, 9, 3.0), (2, 6, 1.5)])
def test_phase_derivative_continuous_across_bump_edges(n, K, f):
    rng = np.random.default_rng(5 + K)
    for model in (EllipseBumps(n, K, overlap=f), BasePointBumps(n, K, overlap=f)):
        p = rng.normal(size=model.n_params)
        edges = (TWO_PI * np.arange(K) / K)[:, None] + np.array([-1, 1]) * math.pi * f / K
        edges = edges.ravel()
        eps = 1e-9
        left, right = model.phase_derivative(p, edges - eps), model.phase_derivative(p, edges + eps)
        np.testing.assert_allclose(left, right, rtol=0, atol=1e-5)
        np.testing.assert_allclose(model.shapes(p, edges - eps), model.shapes(p, edges + eps), rtol=0, atol=1e-7)


def test_bump_basis_derivative_matches_central_difference():
    phi = np.linspace(-1.0, 7.0, 301)
    for K, f in [(5, 1.0), (8, 2.0), (9, 3.0), (30, 2.0)]:
        h = 1e-6
        fd = (bump_basis(phi + h, K, f) - bump_basis(phi - h, K, f)) / (2 * h)
        d = bump_basis(phi, K, f, derivative=True)
        assert d.shape == (phi.size, K)
        np.testing.assert_allclose(d, fd, rtol=0, atol=1e-5 * (K / f) ** 2)


# ----------------------------------------------------------------------------------------------
# Counting, layout, reciprocal gait
# ----------------------------------------------------------------------------------------------


def test_n_params_ellipse():
    assert EllipseBumps(8, 30).n_params == 264  # the thesis's 8-joint swimmer
    for n, K in [(1, 0), (2, 5), (3, 17), (8, 30)]:
        assert EllipseBumps(n, K).n_params == n * (3 + K)
    m = EllipseBumps(3, 4)
    assert isinstance(m, GaitParametrization) and m.shape_dim == 3 and m.n_bumps == 4


def test_pack_unpack_round_trip_and_layout():
    rng = np.random.default_rng(2)
    n, K = 3, 5
    m = EllipseBumps(n, K)
    c, a, ph, u = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n), rng.normal(size=(n, K))
    p = m.pack(c=c, a=a, phase=ph, u=u)
    assert p.shape == (m.n_params,)
    # documented flat layout [c, a, phase, u row by row]
    np.testing.assert_array_equal(p, np.concatenate([c, a, ph, u.ravel()]))
    for got, want in zip(m.unpack(p), (c, a, ph, u)):
        np.testing.assert_array_equal(got, want)
    # unpack -> pack is the identity on random flat vectors, and unpack works batched
    q = rng.normal(size=(4, 2, m.n_params))
    parts = m.unpack(q)
    assert [x.shape for x in parts] == [(4, 2, n)] * 3 + [(4, 2, n, K)]
    for idx in np.ndindex(4, 2):
        np.testing.assert_array_equal(m.pack(*(x[idx] for x in parts)), q[idx])
    # omitted parts are zero
    np.testing.assert_array_equal(m.pack(a=a), np.concatenate([np.zeros(n), a, np.zeros(n + n * K)]))


def test_pack_layout_matches_semantics():
    """Each named part does what its name says in shapes()."""
    n, K = 2, 6
    m = EllipseBumps(n, K)
    phi = np.linspace(0, TWO_PI, 13)
    np.testing.assert_allclose(m.shapes(m.pack(c=[1.5, -2.0]), phi), np.tile([1.5, -2.0], (13, 1)))
    r = m.shapes(m.pack(a=[0.0, 2.0], phase=[0.0, 0.5]), phi)
    np.testing.assert_allclose(r[:, 1], 2 * np.sin(phi + 0.5), atol=1e-14)
    np.testing.assert_allclose(r[:, 0], 0.0)
    u = np.zeros((n, K))
    u[1, 2] = 1.0
    r = m.shapes(m.pack(u=u), phi)
    np.testing.assert_allclose(r[:, 1], [w_periodic_ref(t, 2, K, 2.0) for t in phi], atol=1e-14)
    np.testing.assert_allclose(r[:, 0], 0.0)


def test_reciprocal_gait():
    m = EllipseBumps(8, 30)
    joints = [1, 4, 6]
    p = m.reciprocal(joints)
    assert p.shape == (264,)
    phi = np.linspace(-1.0, 8.0, 50)
    r = m.shapes(p, phi)
    for j in range(8):
        want = np.sin(phi) if j in joints else np.zeros_like(phi)
        np.testing.assert_allclose(r[:, j], want, rtol=0, atol=1e-14)
    np.testing.assert_allclose(m.shapes(m.reciprocal([0], amplitude=0.3), phi)[:, 0], 0.3 * np.sin(phi), atol=1e-14)
    np.testing.assert_allclose(m.phase_derivative(p, phi)[:, 4], np.cos(phi), atol=1e-14)


def test_gait_callable():
    rng = np.random.default_rng(3)
    m = EllipseBumps(2, 6)
    p = rng.normal(size=m.n_params)
    g = m.gait(p)
    phi = np.linspace(0, 5, 7)
    np.testing.assert_array_equal(g(phi), m.shapes(p, phi))
    assert g(0.3).shape == (2,)


# ----------------------------------------------------------------------------------------------
# bump_basis
# ----------------------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("K, f", [(3, 1.0), (7, 2.0), (12, 2.0), (9, 3.0), (30, 2.0), (10, 1.5), (18, 2.0)])
def test_bump_basis_compact_support(K, f):
    M = 7919  # prime, so grid points do not land on support edges
    phi = (np.arange(M) + 0.5) * TWO_PI / M
    W = bump_basis(phi, K, f)
    assert W.shape == (M, K)
    half = math.pi * f / K
    for k in range(K):
        dist = np.abs(phi[:, None] - TWO_PI * k / K - TWO_PI * np.array([-1, 0, 1])).min(axis=1)
        inside = dist < half
        assert np.all(W[~inside, k] == 0.0), f"bump {k} non-zero outside its support"
        assert np.all(W[inside & (dist < half - 1e-6), k] > 0.0), f"bump {k} zero inside its support"
        # measure of the support: 2 pi f / N_o
        assert abs(np.count_nonzero(W[:, k]) * TWO_PI / M - TWO_PI * f / K) <= 2 * TWO_PI / M
        np.testing.assert_allclose(W[::37, k], [w_periodic_ref(t, k, K, f) for t in phi[::37]], rtol=0, atol=1e-12)


@pytest.mark.parametrize("K", [2, 3, 4, 5, 7, 18, 30, 31])
def test_bumps_with_overlap_2_sum_to_two(K):
    phi = np.concatenate([np.linspace(-TWO_PI, 2 * TWO_PI, 997), TWO_PI * np.arange(K) / K,
                          TWO_PI * (np.arange(K) + 0.5) / K])
    np.testing.assert_allclose(bump_basis(phi, K, 2.0).sum(axis=1), 2.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(bump_basis(phi, K, 2.0, derivative=True).sum(axis=1), 0.0, rtol=0, atol=1e-9 * K)


@pytest.mark.parametrize("K", [3, 5, 9])
def test_bumps_with_integer_overlap_sum_to_overlap(K):
    phi = np.linspace(0, TWO_PI, 501)
    np.testing.assert_allclose(bump_basis(phi, K, 3.0).sum(axis=1), 3.0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("K", [1, 2, 5, 18, 30])
def test_bumps_with_overlap_1_sum_to_one_plus_cos(K):
    phi = np.concatenate([np.linspace(-TWO_PI, 2 * TWO_PI, 997), TWO_PI * (np.arange(K) + 0.5) / K])
    W = bump_basis(phi, K, 1.0)
    np.testing.assert_allclose(W.sum(axis=1), 1.0 + np.cos(K * phi), rtol=0, atol=1e-10)
    # at most one bump is non-zero at each phase (they only touch)
    assert np.all(np.count_nonzero(W, axis=1) <= 1)


def test_bump_wider_than_the_circle_is_rejected_or_periodic():
    """overlap > n_bumps makes a bump's support (2 pi f / N_o) longer than the circle.

    Either reject it, or evaluate the periodic bump (sum of images, which is
    smooth); the wrapped-distance formula alone gives a kink at the antipode of
    the centre (dr/dphi jumps there) and breaks the partition of unity.
    """
    try:
        m = EllipseBumps(1, 1, overlap=2.0)
    except ValueError as e:
        assert "overlap" in str(e)
        return
    p = m.pack(u=[[1.0]])
    eps = 1e-7
    d = m.phase_derivative(p, np.array([math.pi - eps, math.pi + eps]))
    assert abs(d[0, 0] - d[1, 0]) < 1e-5, "dr/dphi jumps at phi = pi"
    phi = np.linspace(0, TWO_PI, 31)
    np.testing.assert_allclose(m.shapes(p, phi)[:, 0], [w_periodic_ref(t, 0, 1, 2.0) for t in phi], atol=1e-12)


# ----------------------------------------------------------------------------------------------
# Linearity in (c, a, u) at fixed ellipse phases
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("n, K, f", [(2, 7, 1.0), (3, 12, 2.0), (1, 5, 3.0)])
def test_shapes_affine_in_linear_parameters(n, K, f):
    rng = np.random.default_rng(11 + K)
    m = EllipseBumps(n, K, overlap=f)
    p1, p2 = rng.normal(size=(2, m.n_params))
    p2[2 * n:3 * n] = p1[2 * n:3 * n]  # same ellipse phases
    phi = rng.uniform(-3, 9, 30)
    r1, r2 = m.shapes(p1, phi), m.shapes(p2, phi)
    t = np.array([-1.7, -0.3, 0.25, 0.5, 1.0, 2.4])
    pt = p1 + t[:, None] * (p2 - p1)
    np.testing.assert_allclose(m.shapes(pt, phi), r1 + t[:, None, None] * (r2 - r1), rtol=0, atol=1e-11)
    d1, d2 = m.phase_derivative(p1, phi), m.phase_derivative(p2, phi)
    np.testing.assert_allclose(m.phase_derivative(pt, phi), d1 + t[:, None, None] * (d2 - d1),
                               rtol=0, atol=1e-9)
    # ... and not affine when the phases differ (the phase slots really are the phases)
    p3 = p2.copy()
    p3[2 * n:3 * n] += 1.0
    p3[n:2 * n] = 1.0 + np.abs(p3[n:2 * n])
    r3 = m.shapes(p3, phi)
    mid = m.shapes(0.5 * (p1 + p3), phi)
    assert np.abs(mid - 0.5 * (r1 + r3)).max() > 1e-3


# ----------------------------------------------------------------------------------------------
# BasePointBumps
# ----------------------------------------------------------------------------------------------


BASE_CASES = [(1, 6, 1.0), (3, 18, 2.0), (2, 18, 3.0), (2, 10, 1.5), (2, 9, 4.0), (3, 0, 2.0), (2, 12, 2.5)]


@pytest.mark.parametrize("n, K, f", BASE_CASES)
def test_base_point_n_params_and_layout(n, K, f):
    m = BasePointBumps(n, K, overlap=f)
    kept = kept_ref(K, f)
    assert m.n_kept == len(kept)
    assert m.n_params == n * (3 + len(kept))
    rng = np.random.default_rng(17)
    c, b, a, u = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n), rng.normal(size=(n, len(kept)))
    p = m.pack(c=c, b=b, a=a, u=u)
    np.testing.assert_array_equal(p, np.concatenate([c, b, a, u.ravel()]))
    for got, want in zip(m.unpack(p), (c, b, a, u)):
        np.testing.assert_array_equal(got, want)


def test_base_point_thesis_size():
    # N_o = 18 with the default overlap 2: only the bump centred on phase 0 covers it
    m = BasePointBumps(8, 18)
    assert m.n_kept == 17 and m.n_params == 8 * 20


@pytest.mark.parametrize("n, K, f", BASE_CASES)
def test_base_point_matches_direct_eq_3_10(n, K, f):
    rng = np.random.default_rng(23 + K + n)
    m = BasePointBumps(n, K, overlap=f)
    p = rng.normal(size=(2, 2, m.n_params))
    phi = np.concatenate([rng.uniform(-TWO_PI, 2 * TWO_PI, 30), [0.0, math.pi, -TWO_PI, TWO_PI]])
    got = m.shapes(p, phi)
    assert got.shape == (2, 2, phi.size, n)
    for idx in np.ndindex(2, 2):
        np.testing.assert_allclose(got[idx], base_point_ref(p[idx], phi, n, K, f), rtol=0, atol=1e-10)


@pytest.mark.parametrize("n, K, f", BASE_CASES)
def test_base_point_phase_derivative_matches_central_difference(n, K, f):
    rng = np.random.default_rng(29 + K)
    m = BasePointBumps(n, K, overlap=f)
    p = rng.normal(size=(3, m.n_params))
    phi = rng.uniform(-TWO_PI, 2 * TWO_PI, 50)
    scale = 1.0 + (max(K, 1) / f) ** 2 * np.abs(p).max()
    np.testing.assert_allclose(m.phase_derivative(p, phi), central_difference(m, p, phi), rtol=0, atol=1e-5 * scale)


@pytest.mark.parametrize("n, K, f", BASE_CASES)
def test_base_point_passes_exactly_through_b(n, K, f):
    """r(0) = b exactly (the module docstring's promise), for random parameters, also at 2 pi."""
    rng = np.random.default_rng(41 + K)
    m = BasePointBumps(n, K, overlap=f)
    p = rng.normal(size=(200, m.n_params))
    b = m.unpack(p)[1]
    r0 = m.shapes(p, np.array([0.0]))[..., 0, :]
    np.testing.assert_array_equal(r0, b)
    np.testing.assert_allclose(m.shapes(p, np.array([TWO_PI, -TWO_PI]))[..., 0, :], b, rtol=0, atol=1e-12)


def test_base_point_gaits_share_base_point():
    """Different gaits with the same b (and arbitrary c, a, u) meet at phase 0."""
    rng = np.random.default_rng(43)
    m = BasePointBumps(3, 18, overlap=2.0)
    b = rng.normal(size=3)
    ps = [m.pack(c=rng.normal(size=3), b=b, a=rng.normal(size=3), u=rng.normal(size=(3, m.n_kept)))
          for _ in range(3)]
    r0 = m.shapes(np.stack(ps), [0.0])[:, 0, :]
    np.testing.assert_allclose(r0, np.tile(b, (3, 1)), rtol=0, atol=1e-14)
    # ... while elsewhere they differ
    assert np.abs(np.diff(m.shapes(np.stack(ps), [1.0])[:, 0, :], axis=0)).max() > 1e-3


# ----------------------------------------------------------------------------------------------
# Input errors
# ----------------------------------------------------------------------------------------------


MODELS = [EllipseBumps(2, 5), BasePointBumps(2, 6)]


@pytest.mark.parametrize("model", MODELS, ids=repr)
def test_wrong_parameter_length_raises(model):
    P = model.n_params
    phi = np.linspace(0, 1, 3)
    for bad in (np.zeros(P - 1), np.zeros(P + 1), np.zeros((4, P + 2)), np.zeros(()), np.zeros((P, 1))):
        with pytest.raises(ValueError, match=rf"shape \(\.\.\., {P}\)"):
            model.shapes(bad, phi)
        with pytest.raises(ValueError, match="shape"):
            model.phase_derivative(bad, phi)
    with pytest.raises(ValueError, match="shape"):
        model.unpack(np.zeros(P - 1))
    with pytest.raises(ValueError, match="shape"):
        model.gait(np.zeros(P + 1))


@pytest.mark.parametrize("model", MODELS, ids=repr)
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_parameters_raise(model, value):
    p = np.zeros((3, model.n_params))
    p[1, 4] = value
    with pytest.raises(ValueError, match="NaN"):
        model.shapes(p, [0.1, 0.2])
    with pytest.raises(ValueError, match="NaN"):
        model.phase_derivative(p, [0.1, 0.2])


@pytest.mark.parametrize("model", MODELS, ids=repr)
def test_phases_must_be_one_dimensional(model):
    p = np.zeros(model.n_params)
    for bad in (np.zeros((3, 4)), np.zeros((1, 5)), np.float64(0.3)):
        with pytest.raises(ValueError, match="1-D"):
            model.shapes(p, bad)
        with pytest.raises(ValueError, match="1-D"):
            model.phase_derivative(p, bad)


@pytest.mark.parametrize("cls", [EllipseBumps, BasePointBumps])
def test_constructor_rejects_bad_sizes(cls):
    with pytest.raises(ValueError, match="shape_dim"):
        cls(0, 5)
    with pytest.raises(ValueError, match="shape_dim"):
        cls(2.5, 5)
    with pytest.raises(ValueError, match="n_bumps"):
        cls(2, -1)
    with pytest.raises(ValueError, match="n_bumps"):
        cls(2, 4.5)


@pytest.mark.parametrize("cls", [EllipseBumps, BasePointBumps])
@pytest.mark.parametrize("overlap", [0.0, -1.0, np.nan])
def test_constructor_rejects_bad_overlap(cls, overlap):
    with pytest.raises(ValueError, match="overlap"):
        cls(2, 6, overlap=overlap)


def test_ellipse_bumps_fit_recovers_a_gait():
    from geogait.optimize.parametrize import EllipseBumps

    par = EllipseBumps(3, 12)
    phi = np.linspace(0, 2 * np.pi, 240, endpoint=False)
    p = par.pack(c=[0.1, -0.2, 0.0], a=[0.5, 0.8, 0.3], phase=[0.0, 1.0, -2.0])
    q = par.fit(phi, par.shapes(p, phi))
    np.testing.assert_allclose(par.shapes(q, phi), par.shapes(p, phi), atol=1e-4)  # reproduced
    rng = np.random.default_rng(0)
    p2 = p + np.concatenate([np.zeros(9), 0.2 * rng.standard_normal(36)])
    r2 = par.shapes(p2, phi)
    err = np.abs(par.shapes(par.fit(phi, r2), phi) - r2).max()
    assert err < 1e-3 * np.abs(r2).max()
    with pytest.raises(ValueError, match="shape"):
        par.fit(phi, r2[:, :2])


def test_parametrization_description_round_trip():
    from geogait.optimize.parametrize import BasePointBumps, EllipseBumps, parametrization_from_dict, parametrization_to_dict

    for par in (EllipseBumps(4, 7, overlap=1.5), BasePointBumps(2, 9)):
        again = parametrization_from_dict(parametrization_to_dict(par))
        assert repr(again) == repr(par)
        p = np.linspace(-1, 1, par.n_params)
        phi = np.linspace(0, 6, 17)
        np.testing.assert_array_equal(again.shapes(p, phi), par.shapes(p, phi))
    with pytest.raises(ValueError, match="type"):
        parametrization_from_dict({"type": "Spline", "shape_dim": 2, "n_bumps": 3})


# ----------------------------------------------------------------------------------------------
# Parameter masks and locked joints (thesis §3.8)
# ----------------------------------------------------------------------------------------------

from geogait.optimize.parametrize import (  # noqa: E402
    MaskedParametrization,
    ParametrizationError,
    lock_joint,
    parametrization_from_dict,
    parametrization_to_dict,
)

FAMILIES = [EllipseBumps(3, 6), BasePointBumps(3, 8, overlap=3.0)]


@pytest.mark.parametrize("par", FAMILIES, ids=repr)
def test_joint_parameters_are_exactly_the_ones_that_move_that_joint(par):
    rng = np.random.default_rng(0)
    p = rng.normal(size=par.n_params)
    phi = np.linspace(0, TWO_PI, 23)
    base = par.shapes(p, phi)
    owned = [par.joint_parameters(i) for i in range(par.shape_dim)]
    assert sorted(np.concatenate(owned).tolist()) == list(range(par.n_params))  # a partition
    for i, idx in enumerate(owned):
        for k in range(par.n_params):  # perturbing one parameter moves its own joint only
            q = p.copy()
            q[k] += 0.5
            moved = np.abs(par.shapes(q, phi) - base).max(axis=0) > 0
            others = np.delete(moved, i)
            if k in idx:
                assert not others.any()
            else:
                assert not moved[i]
    with pytest.raises(ParametrizationError, match="joint"):
        par.joint_parameters(par.shape_dim)


@pytest.mark.parametrize("par", FAMILIES, ids=repr)
def test_masked_parametrization_is_the_base_at_the_expanded_parameters(par):
    rng = np.random.default_rng(1)
    values = rng.normal(size=par.n_params)
    free = rng.random(par.n_params) < 0.5
    free[0] = True
    masked = MaskedParametrization(par, free, values)
    assert masked.n_params == free.sum() and masked.shape_dim == par.shape_dim
    q = rng.normal(size=(4, 2, masked.n_params))  # batched over leading axes
    p = masked.expand(q)
    np.testing.assert_array_equal(p[..., ~free], np.broadcast_to(values[~free], p[..., ~free].shape))
    np.testing.assert_array_equal(masked.restrict(p), q)
    phi = np.linspace(-1, 7, 19)
    np.testing.assert_array_equal(masked.shapes(q, phi), par.shapes(p, phi))
    np.testing.assert_array_equal(masked.phase_derivative(q, phi), par.phase_derivative(p, phi))
    np.testing.assert_array_equal(masked.gait(q[0, 0])(phi), par.gait(p[0, 0])(phi))
    # the same mask by indices; and the description round trip
    again = MaskedParametrization(par, np.flatnonzero(free), values)
    np.testing.assert_array_equal(again.expand(q), p)
    back = parametrization_from_dict(parametrization_to_dict(masked))
    np.testing.assert_array_equal(back.shapes(q, phi), masked.shapes(q, phi))
    assert parametrization_to_dict(back) == parametrization_to_dict(masked)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., "):
        masked.shapes(np.zeros(masked.n_params + 1), phi)


def test_gradient_of_a_masked_objective_is_the_base_gradient_on_the_free_parameters():
    """Finite differences through the mask agree with the base's on the free coordinates."""
    from geogait.optimize.optimizer import finite_difference_gradient

    par = EllipseBumps(2, 5)
    rng = np.random.default_rng(2)
    values = rng.normal(size=par.n_params) * 0.3
    free = np.zeros(par.n_params, bool)
    free[[0, 3, 7, 12]] = True
    masked = MaskedParametrization(par, free, values)
    phi = np.linspace(0, TWO_PI, 64, endpoint=False)
    weight = np.array([1.0, -2.0])

    def f_base(p):  # a smooth nonlinear functional of the gait: mean of (w . r)^3 and |dr|^2
        r, dr = par.shapes(p, phi), par.phase_derivative(p, phi)
        return np.mean((r @ weight) ** 3 + (dr ** 2).sum(-1), axis=-1)

    def f_masked(q):
        return f_base(masked.expand(q))

    q = masked.restrict(values)
    g_masked = finite_difference_gradient(f_masked, q, step=1e-5)
    g_base = finite_difference_gradient(f_base, values, step=1e-5)
    np.testing.assert_allclose(g_masked, g_base[free], rtol=1e-7, atol=1e-9)
    # and an independent one-sided check in a random direction
    d = rng.normal(size=q.size)
    one_sided = (f_masked(q + 1e-6 * d) - f_masked(q)) / 1e-6
    assert abs(one_sided - g_masked @ d) < 1e-4 * max(1.0, abs(one_sided))


@pytest.mark.parametrize("par", FAMILIES, ids=repr)
def test_locked_joint_is_constant_at_its_phase_zero_value(par):
    rng = np.random.default_rng(3)
    p = rng.normal(size=par.n_params)
    phi = np.linspace(0, TWO_PI, 101)
    r0 = par.shapes(p, np.zeros(1))[0]
    locked = lock_joint(par, p, 1)
    q0 = locked.restrict(locked.values)
    assert locked.n_params == par.n_params - par.joint_parameters(1).size
    assert locked.joint_parameters(1).size == 0
    for q in (q0, q0 + rng.normal(size=q0.size)):  # wherever the free parameters go
        r = locked.shapes(q, phi)
        np.testing.assert_allclose(r[:, 1], r0[1], rtol=0, atol=1e-14)
        np.testing.assert_allclose(locked.phase_derivative(q, phi)[:, 1], 0.0, atol=1e-14)
    # the other joints keep their gait at the start
    np.testing.assert_array_equal(locked.shapes(q0, phi)[:, [0, 2]], par.shapes(p, phi)[:, [0, 2]])
    # lock another joint of the locked parametrization
    both = lock_joint(locked, q0, 2)
    r = both.shapes(both.restrict(both.values), phi)
    np.testing.assert_allclose(r[:, 1:], np.broadcast_to(r0[1:], (phi.size, 2)), atol=1e-14)
    np.testing.assert_array_equal(r[:, 0], par.shapes(p, phi)[:, 0])
    one = EllipseBumps(1, 4)
    with pytest.raises(ParametrizationError, match="no free parameter"):
        lock_joint(one, one.pack(a=[1.0]), 0)


def test_mask_input_is_checked():
    par = EllipseBumps(2, 3)
    with pytest.raises(ParametrizationError, match="no parameter is free"):
        MaskedParametrization(par, np.zeros(par.n_params, bool), np.zeros(par.n_params))
    with pytest.raises(ParametrizationError, match="shape"):
        MaskedParametrization(par, np.ones(3, bool), np.zeros(par.n_params))
    with pytest.raises(ParametrizationError, match="distinct"):
        MaskedParametrization(par, [0, 0], np.zeros(par.n_params))
    with pytest.raises(ParametrizationError, match="values"):
        MaskedParametrization(par, [0], np.zeros(par.n_params - 1))


def test_bump_basis_cache_returns_the_same_values_read_only():
    from geogait.optimize.parametrize import _bump_basis, bump_basis

    phi = np.linspace(0, 2 * np.pi, 128, endpoint=False)
    a = bump_basis(phi, 12)
    np.testing.assert_array_equal(a, _bump_basis(phi, 12, 2.0, False))
    assert bump_basis(phi, 12) is a  # the same grid: the cached array
    assert bump_basis(phi + 0.1, 12) is not a and not np.array_equal(bump_basis(phi + 0.1, 12), a)
    np.testing.assert_array_equal(bump_basis(phi, 12, derivative=True), _bump_basis(phi, 12, 2.0, True))
    with pytest.raises(ValueError):
        a[0, 0] = 1.0  # read-only: a caller cannot corrupt the cache
