"""Tests for geogait.data.midline: poses and shapes from midline points, and the midline file readers."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
import scipy.io

from geogait.errors import GeogaitError, InputError
from geogait.lie.core import se2_compose
from geogait.data.midline import (
    MIN_POINTS,
    MidlineError,
    points_to_pose_shape,
    read_modes,
    read_points,
    tangent_angles,
)
from geogait.systems import PurcellSwimmer
from geogait.systems.simulate import simulate

WORM_DIR = "/work/shared/data/wt2_cb4853_short"
WORM_FILE = os.path.join(WORM_DIR, "short_worm_features.mat")
EIGENWORM_FILE = os.path.join(WORM_DIR, "eigenWorms_N2.mat")
needs_worm = pytest.mark.skipif(not (os.path.exists(WORM_FILE) and os.path.exists(EIGENWORM_FILE)),
                                reason="the WT2 worm record is not available")


# ---------------------------------------------------------------- helpers

def angle_diff(a, b):
    """a - b wrapped to [-pi, pi)."""
    return (np.asarray(a) - np.asarray(b) + math.pi) % (2 * math.pi) - math.pi


def rotation(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def chain_points(angles, seg_lengths, start):
    """Points (T, K, 2) of polylines whose segments have the given world angles (T, K-1) and lengths."""
    steps = seg_lengths[..., None] * np.stack([np.cos(angles), np.sin(angles)], -1)
    return np.concatenate([start[:, None, :], start[:, None, :] + np.cumsum(steps, axis=1)], axis=1)


def wiggly_midlines(T=40, K=13, seed=0):
    """Smooth random midlines (T, K, 2): travelling-wave tangent angles, random pose and spacing."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0, 1, K - 1)
    t = np.linspace(0, 3, T)[:, None]
    rel = 1.1 * np.sin(2 * np.pi * (s - t)) + 0.3 * rng.standard_normal((T, 1)) * s
    angles = rel + rng.uniform(-np.pi, np.pi, (T, 1))
    lengths = rng.uniform(0.5, 1.5, (T, K - 1))
    return chain_points(angles, lengths, rng.normal(size=(T, 2)) * 5)


def swimmer_midline(n_links, lengths=None, T=150):
    """A simulated N-link swimmer: its world-frame link end points (T, N+1, 2) and the Simulation."""
    sw = PurcellSwimmer(n_links, lengths=lengths)
    t = np.linspace(0, 3 * 2 * np.pi, T)
    n = n_links - 1
    r = 0.9 * np.sin(t[:, None] - 0.8 * np.arange(n)) + 0.15 * np.cos(2 * t[:, None])
    sim = simulate(sw, t, r, g0=np.array([0.4, -0.3, 3.0]))  # theta starts near pi: it wraps
    ends = sw.link_endpoints(sim.r)  # body frame, (T, N, 2 ends, 2)
    body = np.concatenate([ends[:, :, 0, :], ends[:, -1:, 1, :]], axis=1)  # tails, then the last head
    world = np.einsum("tij,tkj->tki", rotation(sim.g[:, 2]), body) + sim.g[:, None, :2]
    return world, sim


def random_zero_mean_modes(m, n, seed=1, orthonormal=True):
    """m smooth modes (m, n) of n tangent angles, each orthogonal to the constant vector (like eigenworms).

    Random combinations of low-frequency sines and cosines along the body, so that
    successive angles of a midline built from them turn by much less than pi.
    """
    rng = np.random.default_rng(seed)
    s = (np.arange(n) + 0.5) / n
    k = np.arange(1, m + 2)
    basis = np.concatenate([np.cos(np.pi * k[None] * s[:, None]),
                            np.sin(np.pi * k[None] * s[:, None])], axis=1)
    a = basis @ rng.standard_normal((basis.shape[1], m))
    a -= a.mean(axis=0)
    if orthonormal:
        a, _ = np.linalg.qr(a)
    else:  # unit modes, not orthogonal
        a /= np.linalg.norm(a, axis=0)
    return a.T


# ---------------------------------------------------------------- the N-link swimmer's frame

@pytest.mark.parametrize("n_links, lengths", [
    (9, None), (8, None), (3, None), (2, None),
    (5, [0.1, 0.3, 0.15, 0.25, 0.2]), (4, [0.4, 0.1, 0.3, 0.2]),
])
def test_nlink_swimmer_frame_and_shape_are_reproduced(n_links, lengths):
    points, sim = swimmer_midline(n_links, lengths)
    if n_links > 2:  # (a symmetric 2-link swimmer does not turn)
        assert np.ptp(sim.g[:, 2]) > 0.3  # the body turns; theta starts near pi, so it wraps
    res = points_to_pose_shape(points, origin="middle", heading="middle", shape="joint",
                               length_scale=None)
    assert res.valid.all()
    np.testing.assert_allclose(res.g[:, :2], sim.g[:, :2], atol=1e-9)
    np.testing.assert_allclose(angle_diff(res.g[:, 2], sim.g[:, 2]), 0.0, atol=1e-9)
    np.testing.assert_allclose(res.r, sim.r, atol=1e-9)
    assert res.shape_names == tuple(f"joint_{i}" for i in range(n_links - 1))
    # the default length scale is the body length, 1 for the swimmer
    scaled = points_to_pose_shape(points, origin="middle", heading="middle", shape="joint")
    np.testing.assert_allclose(scaled.length_scale, 1.0, rtol=1e-12)
    np.testing.assert_allclose(scaled.g, res.g, atol=1e-9)
    np.testing.assert_allclose(res.body_length, 1.0, rtol=1e-12)
    # tangent angles relative to the heading = link angles in the body frame
    link = np.concatenate([np.zeros((sim.r.shape[0], 1)), np.cumsum(sim.r, axis=1)], axis=1)
    m = n_links // 2
    ref = link[:, m] if n_links % 2 else 0.5 * (link[:, m - 1] + link[:, m])
    tang = points_to_pose_shape(points, origin="middle", heading="middle", length_scale=None)
    np.testing.assert_allclose(tang.r, link - ref[:, None], atol=1e-9)


def test_nlink_middle_options_differ_by_parity():
    """For odd N the origin is the middle link's centre, for even N the middle joint (a point)."""
    odd, _ = swimmer_midline(9, T=20)
    even, _ = swimmer_midline(8, T=20)
    res_odd = points_to_pose_shape(odd, origin="middle", heading="middle", length_scale=None)
    np.testing.assert_allclose(res_odd.g[:, :2], 0.5 * (odd[:, 4] + odd[:, 5]), atol=1e-12)
    seg4 = np.diff(odd, axis=1)[:, 4]
    np.testing.assert_allclose(angle_diff(res_odd.g[:, 2], np.arctan2(seg4[:, 1], seg4[:, 0])), 0,
                               atol=1e-12)
    res_even = points_to_pose_shape(even, origin="middle", heading="middle", length_scale=None)
    np.testing.assert_allclose(res_even.g[:, :2], even[:, 4], atol=1e-12)
    # the odd rule applied to an even chain is a different frame: the options matter
    wrong = points_to_pose_shape(even, origin=("segment", 4), heading=("segment", 4),
                                 length_scale=None)
    assert np.abs(wrong.g[:, :2] - res_even.g[:, :2]).max() > 1e-3


# ---------------------------------------------------------------- invariances

FRAMES = [
    dict(origin="centroid", heading="mean_tangent"),
    dict(origin="mean", heading="mean_angle"),
    dict(origin=3, heading=("segment", 5)),
    dict(origin=("segment", -1), heading=("segments", 2, 6)),
    dict(origin="middle", heading=("points", -1, 0)),
]


@pytest.mark.parametrize("frame", FRAMES)
def test_rigid_motion_moves_pose_by_same_element_and_keeps_shape(frame):
    pts = wiggly_midlines()
    h = np.array([3.0, -7.5, 2.4])
    moved = pts @ rotation(h[2]).T + h[:2]
    for shape in ("tangent", "joint"):
        a = points_to_pose_shape(pts, shape=shape, length_scale=None, **frame)
        b = points_to_pose_shape(moved, shape=shape, length_scale=None, **frame)
        expect = se2_compose(np.broadcast_to(h, a.g.shape), a.g)
        np.testing.assert_allclose(b.g[:, :2], expect[:, :2], atol=1e-9)
        np.testing.assert_allclose(angle_diff(b.g[:, 2], expect[:, 2]), 0, atol=1e-9)
        np.testing.assert_allclose(b.r, a.r, atol=1e-9)
    # with the body-length scale the translation is in body lengths
    a = points_to_pose_shape(pts, **frame)
    b = points_to_pose_shape(moved, **frame)
    h_scaled = np.array([h[0] / a.length_scale, h[1] / a.length_scale, h[2]])
    expect = se2_compose(np.broadcast_to(h_scaled, a.g.shape), a.g)
    np.testing.assert_allclose(b.g[:, :2], expect[:, :2], atol=1e-9)


def test_tangent_shape_has_no_jumps_and_relative_heading():
    pts = wiggly_midlines(K=30)
    # rotate every frame so that segment angles cross +-pi along the body
    pts = pts @ rotation(np.pi - 0.3).T
    res = points_to_pose_shape(pts, heading="mean_angle")
    assert np.abs(np.diff(res.r, axis=1)).max() < np.pi / 2
    np.testing.assert_allclose(res.r.mean(axis=1), 0, atol=1e-12)  # Stephens: relative to the mean
    seg = points_to_pose_shape(pts, heading=("segment", 7))
    np.testing.assert_allclose(seg.r[:, 7], 0, atol=1e-12)
    np.testing.assert_allclose(np.diff(seg.r, axis=1), np.diff(res.r, axis=1), atol=1e-12)
    phi = tangent_angles(pts)
    np.testing.assert_allclose(angle_diff(phi[:, 7], seg.g[:, 2]), 0, atol=1e-12)


@pytest.mark.parametrize("K", [12, 11])  # an odd and an even number of segments
@pytest.mark.parametrize("frame", [FRAMES[0], FRAMES[1], dict(origin="middle", heading="middle")])
def test_reversing_point_order_flips_heading_by_pi(frame, K):
    pts = wiggly_midlines(K=K)
    fwd = points_to_pose_shape(pts, **frame)
    rev = points_to_pose_shape(pts[:, ::-1], **frame)
    np.testing.assert_allclose(rev.g[:, :2], fwd.g[:, :2], atol=1e-12)
    np.testing.assert_allclose(angle_diff(rev.g[:, 2], fwd.g[:, 2] + np.pi), 0, atol=1e-9)
    np.testing.assert_allclose(rev.r, fwd.r[:, ::-1], atol=1e-9)  # tangent angles, tail first
    jf = points_to_pose_shape(pts, shape="joint", **frame)
    jr = points_to_pose_shape(pts[:, ::-1], shape="joint", **frame)
    np.testing.assert_allclose(jr.r, -jf.r[:, ::-1], atol=1e-9)
    # toward="first" turns the frame, not the shape
    first = points_to_pose_shape(pts, toward="first", **frame)
    np.testing.assert_allclose(angle_diff(first.g[:, 2], rev.g[:, 2]), 0, atol=1e-9)
    np.testing.assert_allclose(first.r, fwd.r, atol=0)


def test_scaling_points_scales_positions_by_length_scale_only():
    pts = wiggly_midlines()
    c = 37.5
    a = points_to_pose_shape(pts)
    b = points_to_pose_shape(c * pts)
    np.testing.assert_allclose(b.length_scale, c * a.length_scale, rtol=1e-12)
    np.testing.assert_allclose(b.g, a.g, atol=1e-12)  # body lengths: unchanged
    np.testing.assert_allclose(b.r, a.r, atol=1e-12)
    np.testing.assert_allclose(b.body_length, c * a.body_length, rtol=1e-12)
    raw_a = points_to_pose_shape(pts, length_scale=None)
    raw_b = points_to_pose_shape(c * pts, length_scale=None)
    assert raw_a.length_scale == 1.0
    np.testing.assert_allclose(raw_b.g[:, :2], c * raw_a.g[:, :2], rtol=1e-12)
    fixed = points_to_pose_shape(c * pts, length_scale=2.5)
    np.testing.assert_allclose(fixed.g[:, :2], c * raw_a.g[:, :2] / 2.5, rtol=1e-12)
    np.testing.assert_allclose(fixed.g[:, 2], raw_a.g[:, 2], atol=1e-12)
    # "body" is the median length over frames
    np.testing.assert_allclose(a.length_scale, np.median(a.body_length), rtol=0)


def test_centroid_is_arc_length_weighted_mean_is_plain():
    # an L-shaped midline: 1 long segment along x, 4 short ones along y
    pts = np.array([[[0, 0], [4, 0], [4, 1], [4, 2], [4, 3], [4, 4]]], dtype=float)
    cen = points_to_pose_shape(pts, origin="centroid", length_scale=None)
    mean = points_to_pose_shape(pts, origin="mean", length_scale=None)
    np.testing.assert_allclose(cen.g[0, :2], [(4 * 2 + 4 * 4) / 8, (4 * 0 + 4 * 2) / 8])
    np.testing.assert_allclose(mean.g[0, :2], pts[0].mean(axis=0))
    # denser sampling of a straight body does not move the centroid
    dense = np.array([[[0, 0], [0.5, 0], [1, 0], [1.5, 0], [2, 0], [6, 0]]], dtype=float)
    np.testing.assert_allclose(points_to_pose_shape(dense, length_scale=None).g[0], [3, 0, 0],
                               atol=1e-12)


def test_leading_axes_and_single_frame():
    pts = wiggly_midlines(T=12)
    flat = points_to_pose_shape(pts, length_scale=2.0)
    batched = points_to_pose_shape(pts.reshape(3, 4, *pts.shape[1:]), length_scale=2.0)
    assert batched.g.shape == (3, 4, 3) and batched.valid.shape == (3, 4)
    np.testing.assert_allclose(batched.r.reshape(flat.r.shape), flat.r)
    one = points_to_pose_shape(pts[5], length_scale=2.0)
    assert one.g.shape == (3,)
    np.testing.assert_allclose(one.g, flat.g[5])


# ---------------------------------------------------------------- NaN frames

def test_nan_frames_stay_nan_and_do_not_leak():
    pts = wiggly_midlines(T=30)
    bad = pts.copy()
    bad[[0, 7, 8, 29], 3, 1] = np.nan  # one NaN coordinate makes a frame invalid
    bad[12, :, :] = np.nan
    bad[15, 4] = bad[15, 5]  # two coincident points: no direction for that segment
    for kw in (dict(), dict(shape="joint"), dict(modes="pca", n_modes=3),
               dict(modes=random_zero_mean_modes(3, 12)), dict(heading=("points", 0, -1))):
        res = points_to_pose_shape(bad, **kw)
        invalid = np.array([0, 7, 8, 12, 15, 29])
        assert not res.valid[invalid].any() and res.valid.sum() == 30 - invalid.size
        assert np.isnan(res.g[invalid]).all() and np.isnan(res.r[invalid]).all()
        assert np.isnan(res.body_length[invalid]).all()
        assert np.isfinite(res.g[res.valid]).all() and np.isfinite(res.r[res.valid]).all()
        clean = points_to_pose_shape(pts[res.valid], **kw)  # the valid frames alone
        np.testing.assert_allclose(res.g[res.valid], clean.g, atol=1e-12)
        np.testing.assert_allclose(res.r[res.valid], clean.r, atol=1e-12)


def test_all_nan_record():
    pts = np.full((6, 5, 2), np.nan)
    res = points_to_pose_shape(pts, length_scale=None)
    assert not res.valid.any() and np.isnan(res.g).all() and res.r.shape == (6, 4)
    with pytest.raises(MidlineError, match="length_scale='body' needs at least one valid frame"):
        points_to_pose_shape(pts)
    with pytest.raises(MidlineError, match="at least 2 valid frames"):
        points_to_pose_shape(pts, modes="pca", length_scale=None)


def test_results_are_read_only():
    res = points_to_pose_shape(wiggly_midlines(T=5))
    with pytest.raises(ValueError):
        res.g[0, 0] = 1.0


# ---------------------------------------------------------------- modes

def midlines_from_amplitudes(amps, modes, seed=3):
    """Points whose tangent angles are ``amps @ modes`` plus a random rotation, with random spacing and offset."""
    rng = np.random.default_rng(seed)
    T = amps.shape[0]
    angles = amps @ modes + rng.uniform(-np.pi, np.pi, (T, 1))
    lengths = np.full((T, modes.shape[1]), rng.uniform(10, 20))
    return chain_points(angles, lengths, rng.normal(size=(T, 2)) * 100)


def test_known_mode_amplitudes_round_trip():
    rng = np.random.default_rng(4)
    E = random_zero_mean_modes(5, 24)
    amps = rng.normal(scale=[2.0, 1.5, 1.0, 0.5, 0.2], size=(50, 5))
    pts = midlines_from_amplitudes(amps, E)
    for heading in ("mean_tangent", "mean_angle", ("segment", 0)):  # amplitudes ignore the heading
        res = points_to_pose_shape(pts, modes=E, heading=heading)
        assert res.shape_kind == "modes" and res.shape_names == tuple(f"mode_{i}" for i in range(1, 6))
        np.testing.assert_allclose(res.r, amps, atol=1e-9)
    # fewer modes: the leading ones (orthonormal modes: the others do not bleed in)
    np.testing.assert_allclose(points_to_pose_shape(pts, modes=E, n_modes=2).r, amps[:, :2],
                               atol=1e-9)
    # explained variance of exact, orthonormal modes sums to 1, in proportion to the amplitudes'
    res = points_to_pose_shape(pts, modes=E)
    np.testing.assert_allclose(res.explained_variance.sum(), 1.0, rtol=1e-9)
    np.testing.assert_allclose(res.explained_variance, amps.var(axis=0, ddof=1) / amps.var(axis=0, ddof=1).sum(),
                               rtol=1e-9)
    # non-orthonormal modes: least squares still recovers the amplitudes
    F = random_zero_mean_modes(3, 24, seed=9, orthonormal=False)
    pts2 = midlines_from_amplitudes(amps[:, :3], F)
    np.testing.assert_allclose(points_to_pose_shape(pts2, modes=F).r, amps[:, :3], atol=1e-9)


@needs_worm
def test_eigenworm_amplitudes_round_trip():
    E = read_modes(EIGENWORM_FILE)
    assert E.shape == (7, 48)
    np.testing.assert_allclose(E @ E.T, np.eye(7), atol=1e-9)  # orthonormal, as Stephens et al.'s
    amps = np.random.default_rng(5).normal(scale=[4, 4, 2, 1, 0.5, 0.3, 0.2], size=(40, 7))
    pts = midlines_from_amplitudes(amps, E)
    assert pts.shape == (40, 49, 2)
    np.testing.assert_allclose(points_to_pose_shape(pts, modes=E).r, amps, atol=1e-9)


def test_pca_modes_are_orthonormal_and_ordered():
    rng = np.random.default_rng(6)
    E = random_zero_mean_modes(2, 20, seed=7)
    amps = rng.normal(size=(400, 2)) * [2.0, 1.0]
    pts = midlines_from_amplitudes(amps, E)
    res = points_to_pose_shape(pts, modes="pca")  # default: 4 modes (Stephens et al. 2008)
    assert res.modes.shape == (4, 20) and res.r.shape == (400, 4)
    np.testing.assert_allclose(res.modes @ res.modes.T, np.eye(4), atol=1e-10)
    ev = res.explained_variance
    assert np.all(np.diff(ev) <= 1e-15) and ev.sum() <= 1 + 1e-12
    np.testing.assert_allclose(ev[:2].sum(), 1.0, atol=1e-9)  # two modes made the data
    a = amps - amps.mean(axis=0)
    lam = np.linalg.eigvalsh(np.cov(a.T))[::-1]
    np.testing.assert_allclose(ev[:2], lam / lam.sum(), rtol=1e-8)
    # the first two principal modes span the generating modes
    proj = res.modes[:2].T @ (res.modes[:2] @ E.T)
    np.testing.assert_allclose(proj, E.T, atol=1e-9)
    # the returned matrix, passed back, reproduces the amplitudes
    again = points_to_pose_shape(pts, modes=res.modes)
    np.testing.assert_allclose(again.r, res.r, atol=1e-10)
    # with a noisy third direction, every explained fraction is positive and decreasing
    noisy = midlines_from_amplitudes(np.c_[amps, 0.1 * rng.normal(size=400)],
                                     random_zero_mean_modes(3, 20, seed=7))
    ev3 = points_to_pose_shape(noisy, modes="pca", n_modes=3).explained_variance
    assert np.all(ev3 > 0) and np.all(np.diff(ev3) < 0)


# ---------------------------------------------------------------- readers: round trips

def test_csv_round_trip(tmp_path):
    pts = wiggly_midlines(T=15, K=7)
    pts[4] = np.nan
    t = 0.5 + np.arange(15) / 25.0
    K = pts.shape[1]
    header = ["time"] + [f"x{k}" for k in range(K)] + ["note"] + [f"y{k}" for k in range(K)]
    lines = [",".join(header)]
    for i in range(15):
        xs = ["" if np.isnan(v) else repr(float(v)) for v in pts[i, :, 0]]
        ys = ["nan" if np.isnan(v) else repr(float(v)) for v in pts[i, :, 1]]
        lines.append(",".join([repr(float(t[i]))] + xs + ["7"] + ys))
    path = tmp_path / "mid.csv"
    path.write_text("\n".join(lines) + "\n")
    rec = read_points(path)
    np.testing.assert_array_equal(rec.points, pts)
    np.testing.assert_array_equal(rec.t, t)
    assert rec.fps is None
    np.testing.assert_array_equal(rec.times(), t)
    # other prefixes, numbering from 1, no time column
    lines = ["px_1,px_2,px_3,py_1,py_2,py_3", "0,1,2,0,0,1", "0,1,2,1,1,1"]
    other = tmp_path / "other.txt"
    other.write_text("\n".join(lines))
    rec = read_points(other, x="px", y="py")
    assert rec.points.shape == (2, 3, 2) and rec.t is None
    np.testing.assert_array_equal(rec.points[0], [[0, 0], [1, 0], [2, 1]])
    with pytest.raises(MidlineError, match="neither time stamps nor a frame rate"):
        rec.times()


def test_npz_and_npy_round_trip(tmp_path):
    pts = wiggly_midlines(T=20, K=9)
    pts[3] = np.nan
    t = np.arange(20) / 10.0
    np.savez(tmp_path / "a.npz", points=pts, t=t, fps=10.0)
    rec = read_points(tmp_path / "a.npz")
    np.testing.assert_array_equal(rec.points, pts)
    np.testing.assert_array_equal(rec.t, t)
    assert rec.fps == 10.0
    # x and y keys, stored points x frames (MATLAB style): found by the longer-axis rule
    np.savez(tmp_path / "b.npz", mx=pts[..., 0].T, my=pts[..., 1].T)
    rec = read_points(tmp_path / "b.npz", x="mx", y="my")
    np.testing.assert_array_equal(rec.points, pts)
    # a named key holding (T, K, 2)
    np.savez(tmp_path / "c.npz", skeleton=pts, other=np.zeros(3))
    np.testing.assert_array_equal(read_points(tmp_path / "c.npz", variable="skeleton").points, pts)
    np.testing.assert_array_equal(read_points(tmp_path / "c.npz").points, pts)  # the only 3-D array
    np.save(tmp_path / "d.npy", pts)
    np.testing.assert_array_equal(read_points(tmp_path / "d.npy").points, pts)


def test_mat_round_trip(tmp_path):
    pts = wiggly_midlines(T=30, K=11)
    pts[[5, 6]] = np.nan
    path = tmp_path / "worm.mat"
    scipy.io.savemat(path, {
        "worm": {"posture": {"skeleton": {"x": pts[..., 0].T, "y": pts[..., 1].T}}, "n": 3},
        "info": {"video": {"resolution": {"fps": 25.0}}},
    })
    rec = read_points(path)  # the WT2 path is the default
    np.testing.assert_array_equal(rec.points, pts)
    assert rec.fps == 25.0 and rec.t is None
    np.testing.assert_allclose(rec.times(), np.arange(30) / 25.0)
    # another variable path, frames x points, with a time variable and a top-level fps
    other = tmp_path / "other.mat"
    t = np.linspace(0, 2, 30)
    scipy.io.savemat(other, {"track": {"mid": {"u": pts[..., 0], "v": pts[..., 1]}}, "time": t,
                             "fps": 15})
    rec = read_points(other, variable="track.mid", x="u", y="v")
    np.testing.assert_array_equal(rec.points, pts)
    np.testing.assert_allclose(rec.t, t)
    assert rec.fps == 15.0
    # a (T, K, 2) array variable
    arr = tmp_path / "arr.mat"
    scipy.io.savemat(arr, {"P": np.nan_to_num(pts)})
    np.testing.assert_array_equal(read_points(arr).points, np.nan_to_num(pts))


def test_layout_override_for_square_arrays(tmp_path):
    pts = wiggly_midlines(T=6, K=6)
    path = tmp_path / "sq.mat"
    scipy.io.savemat(path, {"s": {"x": pts[..., 0].T, "y": pts[..., 1].T}})
    with pytest.raises(MidlineError, match="layout='KT'"):
        read_points(path, variable="s")
    np.testing.assert_array_equal(read_points(path, variable="s", layout="KT").points, pts)
    # an explicit layout beats the longer-axis rule: 3 frames of 8 points stored (T, K)
    few = wiggly_midlines(T=3, K=8)
    scipy.io.savemat(path, {"s": {"x": few[..., 0], "y": few[..., 1]}})
    assert read_points(path, variable="s").points.shape == (8, 3, 2)  # the rule guesses wrong
    np.testing.assert_array_equal(read_points(path, variable="s", layout="TK").points, few)


def test_read_modes_formats(tmp_path):
    E = random_zero_mean_modes(3, 10)
    scipy.io.savemat(tmp_path / "m.mat", {"eigenWorms": E, "label": "x"})
    np.testing.assert_allclose(read_modes(tmp_path / "m.mat"), E)
    np.testing.assert_allclose(read_modes(tmp_path / "m.mat", n_angles=10), E)
    np.savez(tmp_path / "m.npz", modes=E.T)
    np.testing.assert_allclose(read_modes(tmp_path / "m.npz", n_angles=10), E)  # transposed back
    np.savetxt(tmp_path / "m.csv", E, delimiter=",", header="three modes")
    np.testing.assert_allclose(read_modes(tmp_path / "m.csv"), E, rtol=1e-15)
    with pytest.raises(MidlineError, match="neither axis has n_angles = 7"):
        read_modes(tmp_path / "m.mat", n_angles=7)


# ---------------------------------------------------------------- the real worm record

@needs_worm
def test_worm_file_reads_with_its_gaps_and_frame_rate():
    rec = read_points(WORM_FILE, variable="worm.posture.skeleton")
    assert rec.points.shape == (706, 49, 2)
    missing = np.isnan(rec.points).any(axis=(1, 2))
    assert missing.sum() == 306  # README: 306 of 706 frames have no skeleton
    assert np.isnan(rec.points[missing]).all()  # whole frames, never single points
    assert not missing[-10:].any() or missing[-1]  # no skeleton after t = 16.6 s (README)
    assert missing[int(16.7 * 30.03):].all()
    # README: 706 frames at 30.03 fps (23.5 s); the file's info struct states it
    assert rec.fps == pytest.approx(30.03, abs=0.01)
    assert rec.times()[-1] == pytest.approx(23.5, abs=0.05)
    assert read_points(WORM_FILE).points.shape == (706, 49, 2)  # the WT2 path is the default


@needs_worm
def test_worm_eigenworms_carry_most_tangent_variance():
    rec = read_points(WORM_FILE)
    E = read_modes(EIGENWORM_FILE, n_angles=48)
    res = points_to_pose_shape(rec.points, modes=E)
    assert res.n_valid == 400
    # Stephens et al. 2008: four eigenworms carry most (~95 % for N2) of the variance
    assert res.explained_variance[:4].sum() > 0.8
    assert res.explained_variance.sum() <= 1 + 1e-9
    # the record's own principal modes do at least as well with as many modes
    pca = points_to_pose_shape(rec.points, modes="pca", n_modes=4)
    assert pca.explained_variance.sum() >= res.explained_variance[:4].sum() - 1e-9
    # a young adult C. elegans is about 1 mm long (units: microns)
    assert 500 < res.length_scale < 1500
    # the tracker's own eigenworm projection (WT2 features, 6 modes of a slightly different
    # basis) lies in the span of ours: same tangent angles, same sign and mean convention
    mat = scipy.io.loadmat(WORM_FILE, squeeze_me=True, struct_as_record=False)
    theirs = mat["worm"].posture.eigenProjection.T[res.valid][:, :3]
    coef, *_ = np.linalg.lstsq(res.r[res.valid], theirs, rcond=None)
    resid = theirs - res.r[res.valid] @ coef
    assert (resid ** 2).sum() < 1e-3 * (theirs ** 2).sum()


@needs_worm
def test_worm_crawls_forward_toward_its_head():
    """README: motion mode "forward" throughout; head first, so toward='first' points to the head."""
    rec = read_points(WORM_FILE)
    res = points_to_pose_shape(rec.points, toward="first")
    step = np.diff(res.g[:, :2], axis=0)
    th = res.g[:-1, 2]
    forward = np.cos(th) * step[:, 0] + np.sin(th) * step[:, 1]
    ok = np.isfinite(forward)
    assert ok.sum() > 300
    assert np.mean(forward[ok] > 0) > 0.9
    backward = points_to_pose_shape(rec.points)  # default: toward the tail
    np.testing.assert_allclose(angle_diff(backward.g[:, 2], res.g[:, 2] + np.pi)[res.valid], 0,
                               atol=1e-12)


# ---------------------------------------------------------------- bad inputs

@pytest.mark.parametrize("points, match", [
    (np.zeros((5, 2, 2)), "too few points per frame: got K = 2"),
    (np.zeros((5, 4, 3)), r"must have shape \(T, K, 2\)"),
    (np.zeros(4), r"must have shape \(T, K, 2\)"),
    (np.zeros((5, 4, 2), dtype=complex), "complex"),
    (np.array([[["a", "b"]] * 4]), "text"),
    ([[[0, 0], [1, 0], [2, np.inf]]], "infinite value"),
])
def test_bad_points_raise(points, match):
    with pytest.raises(MidlineError, match=match) as info:
        points_to_pose_shape(points)
    assert isinstance(info.value, InputError) and isinstance(info.value, ValueError)
    assert isinstance(info.value, GeogaitError)


@pytest.mark.parametrize("kw, match", [
    (dict(origin="head"), "origin must be"),
    (dict(origin=7), "point index 7 is out of range for 5 points"),
    (dict(origin=True), "origin must be"),
    (dict(origin=("segment", 4)), "segment index 4 is out of range for 4 segments"),
    (dict(heading=2), "heading must be"),
    (dict(heading=("segments", 3, 1)), "first <= last"),
    (dict(heading=("points", 2, -3)), "two different points"),
    (dict(shape="curvature"), "shape must be 'tangent' or 'joint'"),
    (dict(shape="joint", modes="pca"), "leave shape at 'tangent'"),
    (dict(modes="eigen"), "modes must be None, 'pca' or an array"),
    (dict(modes=np.eye(4)[:, :3]), r"it looks transposed: pass modes.T"),
    (dict(modes=np.ones((2, 4))), "linearly dependent"),
    (dict(modes="pca", n_modes=5), "only 4 tangent angles"),
    (dict(n_modes=2), "modes=None"),
    (dict(modes=np.eye(4)[:2], n_modes=3), "has only 2 modes"),
    (dict(length_scale=0.0), "length_scale must be"),
    (dict(length_scale="median"), "length_scale must be"),
    (dict(toward="head"), "toward must be"),
])
def test_bad_options_raise(kw, match):
    with pytest.raises(MidlineError, match=match):
        points_to_pose_shape(wiggly_midlines(T=5, K=5), **kw)


def test_min_points_constant():
    assert MIN_POINTS == 3
    points_to_pose_shape(np.array([[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]]), shape="joint")


def test_bad_csv_files(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("t,x0,x1,x2,y0,y1,y2\n0,1,2,3,0,0,0\n0.1,1,2,abc,0,0,0\n")
    with pytest.raises(MidlineError, match=r"line 3, column 4 \('x2'\): 'abc' is not a number"):
        read_points(p)
    p.write_text("t,a0,a1,a2\n0,1,2,3\n")
    with pytest.raises(MidlineError, match=r"no columns x0, x1, ... found; the header has \['t', 'a0'"):
        read_points(p)
    p.write_text("t,x0,x1,x3,y0,y1,y3\n0,1,2,3,0,0,0\n")
    with pytest.raises(MidlineError, match="without gaps"):
        read_points(p)
    p.write_text("t,x0,x1,y0,y1\n0,1,2,0,0\n")
    with pytest.raises(MidlineError, match="too few points per frame: got K = 2"):
        read_points(p)
    p.write_text("t,x0,x1,x2,y0,y1\n0,1,2,3,0,0\n")
    with pytest.raises(MidlineError, match="3 'x' columns but 2 'y' columns"):
        read_points(p)
    p.write_text("t,x0,x1,x2,y0,y1,y2\n0,1,2,3,0,0,0\n0,1,2,3,0,0,0\n")
    with pytest.raises(MidlineError, match="not strictly increasing at frame 1"):
        read_points(p)
    p.write_text("t,x0,x1,x2,y0,y1,y2\n0,1,2,inf,0,0,0\n")
    with pytest.raises(MidlineError, match="infinite value"):
        read_points(p)
    p.write_text("t,x0,x1,x2,y0,y1,y2\n0,1,2\n")
    with pytest.raises(MidlineError, match="line 2 has 3 fields"):
        read_points(p)
    p.write_text("")
    with pytest.raises(MidlineError, match="empty"):
        read_points(p)
    with pytest.raises(MidlineError, match="no time column 'stamp'"):
        p.write_text("t,x0,x1,x2,y0,y1,y2\n0,1,2,3,0,0,0\n")
        read_points(p, time="stamp")
    with pytest.raises(MidlineError, match="cannot tell the format from the suffix '.dat'"):
        read_points(tmp_path / "points.dat")


def test_bad_npz_files(tmp_path):
    # object arrays need pickle: refused, never loaded
    np.savez(tmp_path / "pickled.npz", points=np.array([object(), 1], dtype=object))
    with pytest.raises(MidlineError, match="pickle"):
        read_points(tmp_path / "pickled.npz")
    (tmp_path / "text.npz").write_text("points = [1, 2, 3]")
    with pytest.raises(MidlineError, match="not an .npz or .npy file"):
        read_points(tmp_path / "text.npz")
    np.savez(tmp_path / "keys.npz", a=np.zeros((3, 4)), b=np.zeros(2))
    with pytest.raises(MidlineError, match=r"the file holds \['a', 'b'\]"):
        read_points(tmp_path / "keys.npz")
    with pytest.raises(MidlineError, match=r"no array 'skeleton'; the file holds \['a', 'b'\]"):
        read_points(tmp_path / "keys.npz", variable="skeleton")
    np.savez(tmp_path / "shape.npz", points=np.zeros((10, 5, 3)))
    with pytest.raises(MidlineError, match=r"got shape \(10, 5, 3\)"):
        read_points(tmp_path / "shape.npz")
    np.savez(tmp_path / "xy.npz", x=np.zeros((10, 5)), y=np.zeros((10, 4)))
    with pytest.raises(MidlineError, match="must have the same shape"):
        read_points(tmp_path / "xy.npz")
    np.savez(tmp_path / "txt.npz", points=np.array([[["a", "b"]] * 3] * 4))
    with pytest.raises(MidlineError, match="text data"):
        read_points(tmp_path / "txt.npz")
    np.savez(tmp_path / "fps.npz", points=np.zeros((4, 3, 2)), fps=-3.0)
    with pytest.raises(MidlineError, match="frame rate 'fps' must be one positive"):
        read_points(tmp_path / "fps.npz")
    np.savez(tmp_path / "t.npz", points=np.zeros((4, 3, 2)), t=np.arange(5.0))
    with pytest.raises(MidlineError, match=r"one value per frame \(4\)"):
        read_points(tmp_path / "t.npz")


def test_bad_mat_files(tmp_path):
    path = tmp_path / "w.mat"
    scipy.io.savemat(path, {"worm": {"posture": {"skel": {"x": np.zeros((5, 20))}}}, "other": 1})
    with pytest.raises(MidlineError, match=r"'worm.posture' has no field 'skeleton'; its fields are \['skel'\]"):
        read_points(path, variable="worm.posture.skeleton")
    with pytest.raises(MidlineError, match=r"no variable 'track'; the file holds \['worm', 'other'\]"):
        read_points(path, variable="track.x")
    with pytest.raises(MidlineError, match=r"has no field\(s\) \['y'\]; its fields are \['x'\]"):
        read_points(path, variable="worm.posture.skel")
    with pytest.raises(MidlineError, match="cannot tell which variable holds the points"):
        read_points(path)
    with pytest.raises(MidlineError, match="'other' is not a struct"):
        read_points(path, variable="other.x")
    scipy.io.savemat(path, {"s": {"x": np.array([["a", "b"], ["c", "d"]]), "y": np.zeros((2, 2))}})
    with pytest.raises(MidlineError, match="text data"):
        read_points(path, variable="s")
    (tmp_path / "notmat.mat").write_bytes(b"just some bytes, not MATLAB")
    with pytest.raises(MidlineError, match="cannot read the file as a MATLAB v5 .mat file"):
        read_points(tmp_path / "notmat.mat")
    h5 = tmp_path / "v73.mat"
    h5.write_bytes(b"MATLAB 7.3 MAT-file".ljust(512, b" ") + b"\x89HDF\r\n\x1a\n" + bytes(100))
    with pytest.raises(MidlineError, match=r"v7.3 \(HDF5\)"):
        read_points(h5)
    with pytest.raises(MidlineError, match="2-D numeric variables"):
        scipy.io.savemat(path, {"a": np.zeros((2, 3)), "b": np.zeros((3, 3))})
        read_modes(path)
    scipy.io.savemat(path, {"a": np.array([[1.0, np.nan]])})
    with pytest.raises(MidlineError, match="NaN or infinite"):
        read_modes(path)


# ---------------------------------------------------------------- the trial of a midline (issue 26)


def _crawler(frames=60, speed=0.02, head_first=True):
    """Six points of a body crawling toward +x with its head (point 0 when ``head_first``) leading,
    an undulation running from head to tail; (frames, 6, 2) and the frame rate."""
    s = np.linspace(0.0, 1.0, 6)
    pts = np.array([np.column_stack([speed * k - s, 0.05 * np.sin(2 * np.pi * (s - 0.05 * k))])
                    for k in range(frames)])
    return (pts if head_first else pts[:, ::-1]), 10.0


def test_trajectory_from_midline_defaults_to_forward_toward_the_head_like_geogait_fit():
    from geogait.data.midline import trajectory_from_midline
    from geogait.data.recording import DEFAULT_TOWARD

    pts, fps = _crawler()
    assert DEFAULT_TOWARD == "first"  # the default of geogait fit --forward
    default = trajectory_from_midline(pts, fps=fps)
    explicit = trajectory_from_midline(pts, fps=fps, toward="first")
    last = trajectory_from_midline(pts, fps=fps, toward="last")
    np.testing.assert_array_equal(default.g, explicit.g)
    # the centroid moves at speed * fps = 0.2 per s along +x, which the head-first frame calls forward
    assert np.median(default.body_velocity[:, 0]) > 0.1
    np.testing.assert_allclose(last.body_velocity[:, :2], -default.body_velocity[:, :2], atol=1e-12)
    np.testing.assert_array_equal(last.r, default.r)  # the shape does not depend on the frame's direction
    # a tail-first skeleton crawls backwards in the default frame, forwards with toward="last"
    tail_first, _ = _crawler(head_first=False)
    assert np.median(trajectory_from_midline(tail_first, fps=fps).body_velocity[:, 0]) < -0.1
    assert np.median(trajectory_from_midline(tail_first, fps=fps, toward="last").body_velocity[:, 0]) > 0.1


@needs_worm
def test_the_real_worm_crawls_forward_in_the_default_frame():
    """The WT2 worm is in "forward" motion mode throughout (README): positive forward speed by default."""
    from geogait.data.midline import trajectory_from_midline

    rec = read_points(WORM_FILE)
    E = read_modes(EIGENWORM_FILE, n_angles=48)
    traj = trajectory_from_midline(rec.points, t=rec.times(), modes=E, n_modes=4)
    forward = traj.body_velocity[traj.measured_mask, 0]
    # C. elegans crawls at a few tenths of a body length per second; sideways drift is far smaller
    assert 0.1 < np.median(forward) < 0.6
    assert abs(np.median(traj.body_velocity[traj.measured_mask, 1])) < 0.2 * np.median(forward)
    backwards = trajectory_from_midline(rec.points, t=rec.times(), modes=E, n_modes=4, toward="last")
    np.testing.assert_allclose(np.median(backwards.body_velocity[backwards.measured_mask, 0]), -np.median(forward),
                               rtol=1e-9)


def test_midline_functions_take_their_options_by_name_and_refuse_misspellings():
    from geogait.data.midline import recording_from_midline, trajectory_from_midline

    pts, fps = _crawler()
    with pytest.raises(TypeError, match="lenght_scale"):
        trajectory_from_midline(pts, fps=fps, lenght_scale=None)
    with pytest.raises(TypeError, match="orgin"):
        recording_from_midline(pts, fps=fps, orgin="mean")
    # every pose option reaches points_to_pose_shape
    opts = dict(origin="mean", heading="mean_angle", shape="joint", length_scale=2.0)
    traj = trajectory_from_midline(pts, fps=fps, toward="last", **opts)
    poses = points_to_pose_shape(pts, toward="last", **opts)
    np.testing.assert_array_equal(traj.r, poses.r)
    np.testing.assert_allclose(traj.g[:, :2], poses.g[:, :2], rtol=0, atol=0)


def test_the_midline_module_gathers_the_pose_the_readers_and_the_trial():
    import geogait.data.midline as midline
    import geogait.data.midline_io as midline_io
    import geogait.data.pose_from_points as pose
    import geogait.data.recording as recording

    assert midline.points_to_pose_shape is pose.points_to_pose_shape
    assert midline.read_points is midline_io.read_points and midline.PointRecord is midline_io.PointRecord
    assert midline.trajectory_from_midline is recording.trajectory_from_midline
    for name in midline.__all__:
        assert hasattr(midline, name), name
    # the pose module stays below recordings: the recording imports it, never the reverse
    import ast
    import pathlib
    tree = ast.parse(pathlib.Path(pose.__file__).read_text())
    assert not any(isinstance(n, ast.ImportFrom) and n.module and n.module.startswith("geogait.data")
                   for n in ast.walk(tree))
