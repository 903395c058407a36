"""Experiment fig3_4 (thesis Fig. 3.4): reachable motions and coverage of the two-slider and three-branch swimmers."""

import contextlib
import ctypes
import json
from pathlib import Path

import numpy as np
import pytest
import scipy
from scipy.linalg import logm

from geogait.coverage import grid_goals
from geogait.experiments import run_experiment
from geogait.experiments.fig3_4 import backwards, three_branch_cycles, three_branch_gait, two_slider_cycles
from geogait.systems import ThreeBranchSwimmer, TwoSliderSwimmer, cycle_motion

SYSTEMS = ("two_slider", "three_branch")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig3_4")
    figures = run_experiment("fig3_4", "quick", out_dir=out)
    return out, figures


@pytest.mark.slow
def test_quick_run_writes_outputs_and_h_k_non_increasing(quick):
    out, figures = quick
    png, js = out / "fig3_4.png", out / "fig3_4.json"
    assert png.exists() and js.exists()
    assert png.stat().st_size > 50_000  # three populated panels, not an empty canvas
    saved = json.loads(js.read_text())
    assert saved["size"] == "quick" and saved["k_max"] == 4 and saved["n_goals"] == 125
    for name in SYSTEMS:
        s = saved[name]
        h = np.array(s["h_k"])
        assert h.shape == (4,) and np.all(np.isfinite(h))
        assert np.all(np.diff(h) <= 1e-12), f"{name}: h_k increased: {h}"
        assert h[-1] < h[0]  # longer words do help
        assert h[0] < saved["h_identity_only"]
        assert s["words_per_length"] == [6, 36, 216, 1296]
        assert np.array(s["letters"]).shape == (6, 3)
        np.testing.assert_allclose(s["h_k"], figures[name]["h_k"])
    assert saved["h_k_non_increasing"] is True
    # the two-slider's gaits net no rotation (fig3_3's finding), reported honestly
    ts = saved["two_slider"]
    assert ts["gaits_net_no_rotation"] is True and np.all(np.abs(ts["rotation"]) < 1e-9)
    assert min(ts["h_k"]) >= saved["h_floor_without_rotation"] - 1e-12
    assert saved["h_floor_without_rotation"] == pytest.approx(0.6)
    # its words commute, so the distinct poses within k letters are the integer points
    # n of Z^3 with |n|_1 <= k (the identity first appears at k = 2): 6, 25, 63, 129
    octahedral = [(2 * k + 1) * (2 * k * k + 2 * k + 3) // 3 for k in (2, 3, 4)]
    assert ts["distinct_poses_within_k"] == [6] + octahedral
    assert ts["distinct_poses"] == 129
    # the three-branch swimmer's words do not commute: only the 6 cancelling pairs coincide at k = 2
    assert saved["three_branch"]["distinct_poses_within_k"][:2] == [6, 6 + 30 + 1]
    assert any("theta = 0" in note for note in saved["notes"])


def test_three_branch_gaits_follow_eqs_3_4_to_3_6():
    phi = np.array([0.0, 0.3, 2.0])
    r = three_branch_gait(1, phi)  # k = 1: r_2 = sin, r_3 = 1 - cos, r_1 = -1 + cos (1-based)
    np.testing.assert_allclose(r[:, 1], np.sin(phi))
    np.testing.assert_allclose(r[:, 2], 1 - np.cos(phi))
    np.testing.assert_allclose(r[:, 0], -1 + np.cos(phi))
    np.testing.assert_array_equal(three_branch_gait(3, phi)[:, 0], np.sin(phi))
    for k in (1, 2, 3):  # all three share the base point r = 0 at phi = 0
        np.testing.assert_array_equal(three_branch_gait(k, 0.0), np.zeros(3))


@pytest.mark.slow
def test_three_branch_gaits_related_by_threefold_symmetry(quick):
    """Gait k+1 is gait k with each branch's angle handed to the next branch, i.e. gait k seen from a
    body turned by 120 degrees: equal rotation and translation length, directions 120 degrees apart."""
    _, figures = quick
    system = ThreeBranchSwimmer()
    nets = np.array([cycle_motion(system, c).net for c in three_branch_cycles(96)])
    np.testing.assert_allclose(three_branch_cycles(96)[1], three_branch_cycles(96)[0][:, [2, 0, 1]])
    assert np.all(np.abs(nets[:, 2]) > 0.1) and np.all(np.hypot(nets[:, 0], nets[:, 1]) > 0.01)  # not trivial
    c, s = np.cos(2 * np.pi / 3), np.sin(2 * np.pi / 3)
    rot = np.array([[c, -s], [s, c]])
    for i in range(3):
        j = (i + 1) % 3
        np.testing.assert_allclose(nets[j, :2], rot @ nets[i, :2], atol=1e-13)
        assert nets[j, 2] == pytest.approx(nets[i, 2], abs=1e-13)
        assert np.hypot(*nets[j, :2]) == pytest.approx(np.hypot(*nets[i, :2]), abs=1e-13)
        turn = np.degrees(np.arctan2(nets[j, 1], nets[j, 0]) - np.arctan2(nets[i, 1], nets[i, 0]))
        assert (turn - 120.0 + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-9)
    # the experiment's own nets (another sampling) obey the same relation
    tb = figures["three_branch"]
    assert tb["symmetry_error"] < 1e-12
    np.testing.assert_allclose(np.diff(tb["translation_direction_deg"]) % 360, 120.0, atol=1e-9)


@pytest.mark.parametrize("name", SYSTEMS)
def test_running_a_gait_backwards_inverts_its_net(name, quick):
    system, cycles = ((TwoSliderSwimmer(), two_slider_cycles(3)) if name == "two_slider"
                      else (ThreeBranchSwimmer(), three_branch_cycles(128)))
    for cyc in cycles:
        back = backwards(cyc)
        np.testing.assert_array_equal(back[0], cyc[0])  # same base point
        fwd_net, back_net = cycle_motion(system, cyc).net, cycle_motion(system, back).net
        assert np.hypot(*fwd_net[:2]) > 5e-3  # the gait does move the body
        # forward then backward: (x_f + R(th_f) p_b, th_f + th_b) must be the identity
        cf, sf = np.cos(fwd_net[2]), np.sin(fwd_net[2])
        p = fwd_net[:2] + np.array([[cf, -sf], [sf, cf]]) @ back_net[:2]
        np.testing.assert_allclose(np.r_[p, fwd_net[2] + back_net[2]], 0.0, atol=1e-13)
    _, figures = quick
    assert figures[name]["forward_backward_error"] < 1e-13


def _homogeneous(x, y, theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def _log_distance(m):
    """sqrt(|v|^2 + (omega/pi)^2) of the real matrix logarithm [[0, -omega, v], [omega, 0], [0, 0, 0]] of m."""
    xi = logm(m)
    if np.iscomplexobj(xi):
        assert np.abs(xi.imag).max() < 1e-9, "logm has no real value here"
        xi = xi.real
    assert np.abs(xi[2]).max() < 1e-9 and abs(xi[0, 0]) < 1e-9 and abs(xi[0, 1] + xi[1, 0]) < 1e-9
    return np.sqrt(xi[0, 2] ** 2 + xi[1, 2] ** 2 + (xi[1, 0] / np.pi) ** 2)


def _distance(m, step=1e-5):
    """Distance of m from the identity. At a rotation of exactly pi (a two-slider letter against a goal
    with theta = +-pi) the principal logm is complex; the two real logarithms (omega = +-pi) have the same
    norm, which is the limit of the distance as the rotation tends to pi: take it by Richardson
    extrapolation from rotations pi - step and pi - 2 step."""
    if abs(abs(np.arctan2(m[1, 0], m[0, 0])) - np.pi) > 1e-6:
        return _log_distance(m)
    f1, f2 = (_log_distance(m @ _homogeneous(0.0, 0.0, a * step)) for a in (1, 2))
    return 2 * f1 - f2


@contextlib.contextmanager
def _one_blas_thread():
    """Run scipy's OpenBLAS on one thread: logm of a 3x3 does tiny triangular solves, which on a busy
    machine take milliseconds each when OpenBLAS hands them to its thread pool (a no-op if not found)."""
    libs = sorted((Path(scipy.__file__).parent.parent / "scipy.libs").glob("libscipy_openblas*.so"))
    try:
        lib = ctypes.CDLL(str(libs[0]))
        get, put = lib.scipy_openblas_get_num_threads, lib.scipy_openblas_set_num_threads
    except (IndexError, OSError, AttributeError):
        yield
        return
    before = get()
    put(1)
    try:
        yield
    finally:
        put(before)


@pytest.mark.slow
@pytest.mark.parametrize("name", SYSTEMS)
def test_h1_matches_independent_logm_evaluation(name, quick):
    """h_1 by plain loops: goals x the 6 letters as 3x3 homogeneous matrices, distances from scipy's logm."""
    _, figures = quick
    nets = np.asarray(figures[name]["nets"])
    letters = [_homogeneous(*n) for n in nets]
    letters += [np.linalg.inv(m) for m in letters]  # the gaits run backwards
    goals = grid_goals()
    total = 0.0
    with _one_blas_thread():
        for goal, weight in zip(goals.goals, goals.weights):
            g_inv = np.linalg.inv(_homogeneous(*goal))
            total += weight * min(_distance(g_inv @ m) for m in letters)
    h1 = total / goals.weights.sum()
    assert figures[name]["h_k"][0] == pytest.approx(h1, rel=1e-9)


def test_unknown_size_rejected(tmp_path):
    with pytest.raises(ValueError, match="size must be one of"):
        run_experiment("fig3_4", "huge", out_dir=tmp_path)
