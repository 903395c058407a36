"""Tests for geogait.data.trajectory: differentiation, body velocities, validation, I/O."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from geogait.lie.core import se2_compose, se2_exp
from geogait.data.trajectory import (
    MIN_SAMPLES,
    CentralDifference,
    SavitzkyGolay,
    Trajectory,
    TrajectoryError,
    body_velocity_from_poses,
    differentiate,
    get_differentiation,
)


# ---------------------------------------------------------------- helpers

def alternating_grid(n: int, length: float = 2.0) -> np.ndarray:
    """Steps alternate between h/2 and 3h/2: non-uniform at first order in h."""
    h = length / n
    k = np.arange(n + 1)
    return h * (k + 0.25 * (-1.0) ** k)


def rate(err_coarse: float, err_fine: float) -> float:
    return float(np.log2(err_coarse / err_fine))


def world_motion(t):
    """Smooth non-constant-twist motion and its exact body velocity."""
    x = np.sin(t) + 0.3 * t
    y = np.cos(2 * t)
    th = 0.5 * np.sin(1.5 * t) + 2.0 * t
    xd = np.cos(t) + 0.3
    yd = -2 * np.sin(2 * t)
    thd = 0.75 * np.cos(1.5 * t) + 2.0
    c, s = np.cos(th), np.sin(th)
    xi = np.column_stack([c * xd + s * yd, -s * xd + c * yd, thd])
    wrapped = (th + np.pi) % (2 * np.pi) - np.pi
    return np.column_stack([x, y, wrapped]), xi


def simple_traj(T=20, n=3, cost=True, seed=0):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.5, 1.5, T)) * 0.01
    r = rng.normal(size=(T, n))
    g = rng.normal(size=(T, 3)) * 0.01 + np.arange(T)[:, None] * 0.01
    c = rng.uniform(0, 2, T) if cost else None
    return t, r, g, c


# ---------------------------------------------------------------- derivatives

def test_central_exact_for_quadratics_on_nonuniform_grid_including_ends():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.2, 2.0, 40)) * 0.05
    a, b, c = rng.normal(size=(3, 2, 2))  # trailing shape (2, 2)
    y = a + b * t[:, None, None] + c * t[:, None, None] ** 2
    d = differentiate(t, y)
    truth = b + 2 * c * t[:, None, None]
    assert d.shape == y.shape
    np.testing.assert_allclose(d, truth, rtol=0, atol=1e-10)
    # the ends specifically (one-sided formulas)
    np.testing.assert_allclose(d[[0, -1]], truth[[0, -1]], rtol=0, atol=1e-10)


@settings(max_examples=40, deadline=None)
@given(steps=st.lists(st.floats(0.1, 3.0), min_size=2, max_size=12),
       coef=st.tuples(*[st.floats(-5, 5)] * 3))
def test_central_exact_for_quadratics_property(steps, coef):
    t = np.concatenate([[0.0], np.cumsum(steps)])
    a, b, c = coef
    d = differentiate(t, a + b * t + c * t ** 2)
    np.testing.assert_allclose(d, b + 2 * c * t, rtol=0, atol=1e-9 * (1 + abs(b) + abs(c)) * 40)


def test_central_second_order_on_sin():
    errs, end_errs = [], []
    for n in (40, 80):
        t = alternating_grid(n)
        e = np.abs(differentiate(t, np.sin(t)) - np.cos(t))
        errs.append(e.max())
        end_errs.append(max(e[0], e[-1]))
    assert 1.8 < rate(*errs) < 2.2
    assert 1.8 < rate(*end_errs) < 2.2


def test_constant_twist_recovered_exactly_with_wrapping():
    rng = np.random.default_rng(2)
    t = np.cumsum(rng.uniform(0.5, 1.5, 400)) * 0.03   # non-uniform, ~12 s
    xi = np.array([0.4, -0.2, 2.5])                     # ~5 turns
    g0 = np.array([1.0, -2.0, 0.7])
    g = se2_compose(g0, se2_exp(t[:, None] * xi))
    assert g[:, 2].min() >= -np.pi and g[:, 2].max() < np.pi
    assert xi[2] * (t[-1] - t[0]) > 4 * 2 * np.pi
    tr = Trajectory(t, np.zeros(t.size), g)
    np.testing.assert_allclose(tr.body_velocity, np.broadcast_to(xi, g.shape), rtol=0, atol=1e-10)
    # unwrapped (or arbitrarily re-wrapped) headings give the same answer
    g_unwrapped = g.copy()
    g_unwrapped[:, 2] = np.unwrap(g[:, 2]) + 6 * np.pi
    np.testing.assert_allclose(body_velocity_from_poses(t, g_unwrapped),
                               np.broadcast_to(xi, g.shape), rtol=0, atol=1e-10)


@pytest.mark.parametrize("grid", ["uniform", "alternating"])
def test_body_velocity_second_order_for_nonconstant_twist(grid):
    errs = []
    for n in (100, 200):
        t = np.linspace(0, 4, n + 1) if grid == "uniform" else alternating_grid(n, 4.0)
        g, xi = world_motion(t)
        errs.append(np.abs(body_velocity_from_poses(t, g) - xi).max())
    assert 1.8 < rate(*errs) < 2.2


def test_savgol_beats_central_on_noisy_data():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 20, 2001)
    y = np.sin(t) + rng.normal(scale=1e-3, size=t.size)
    rms = lambda d: float(np.sqrt(np.mean((d - np.cos(t)) ** 2)))  # noqa: E731
    e_sg = rms(differentiate(t, y, "savgol", window=31, polyorder=3))
    e_cd = rms(differentiate(t, y))
    assert e_sg < 0.01
    assert e_sg < 0.2 * e_cd


def test_savgol_body_velocity_on_noisy_poses():
    rng = np.random.default_rng(4)
    t = np.linspace(0, 6, 1201)
    g, xi = world_motion(t)
    g = g + rng.normal(scale=1e-3, size=g.shape)
    g[:, 2] = (g[:, 2] + np.pi) % (2 * np.pi) - np.pi   # keep it wrapped
    rms = lambda b: float(np.sqrt(np.mean((b - xi) ** 2)))  # noqa: E731
    e_sg = rms(Trajectory(t, t, g, differentiation=SavitzkyGolay(window=41)).body_velocity)
    e_cd = rms(Trajectory(t, t, g).body_velocity)
    assert e_sg < 0.02
    assert e_sg < 0.2 * e_cd


def test_savgol_requires_uniform_sampling():
    t = np.linspace(0, 1, 50)
    t[20] += 1e-3
    with pytest.raises(TrajectoryError, match=r"uniform sampling.*sample 19 to 20.*method='central'"):
        differentiate(t, np.sin(t), "savgol")


def test_savgol_parameter_errors():
    with pytest.raises(TrajectoryError, match="window must be an odd"):
        SavitzkyGolay(window=10)
    with pytest.raises(TrajectoryError, match="polyorder"):
        SavitzkyGolay(window=5, polyorder=5)
    t = np.linspace(0, 1, 8)
    with pytest.raises(TrajectoryError, match="too few samples: got 8, need at least 11"):
        differentiate(t, t, "savgol")
    with pytest.raises(TypeError, match="unknown option"):
        differentiate(t, t, "savgol", widow=5)
    with pytest.raises(TrajectoryError, match="unknown differentiation method 'spline'"):
        differentiate(t, t, "spline")
    assert get_differentiation("savgol", window=7) == SavitzkyGolay(window=7)


# ---------------------------------------------------------------- Trajectory basics

def test_trajectory_fields_and_properties():
    t, r, g, c = simple_traj(T=30, n=2)
    tr = Trajectory(t, r[:, 0], g, c)       # 1-D r is promoted
    assert tr.r.shape == (30, 1) and tr.rdot.shape == (30, 1)
    assert tr.body_velocity.shape == (30, 3)
    assert (tr.n_samples, tr.shape_dim, len(tr)) == (30, 1, 30)
    assert tr.duration == pytest.approx(t[-1] - t[0])
    assert tr.differentiation == CentralDifference()
    np.testing.assert_array_equal(tr.rdot, differentiate(t, r[:, :1]))


def test_frozen_and_read_only():
    t, r, g, c = simple_traj()
    tr = Trajectory(t, r, g, c)
    with pytest.raises(dataclasses.FrozenInstanceError):
        tr.t = t
    with pytest.raises(dataclasses.FrozenInstanceError):
        tr.rdot = r
    with pytest.raises(ValueError):
        tr.r[0, 0] = 1.0
    r[0, 0] = 99.0                      # the trajectory holds its own copy
    assert tr.r[0, 0] != 99.0


def test_slicing():
    t = np.linspace(0, 1, 50)
    r = np.column_stack([t ** 2, 3 * t])
    g = np.column_stack([t, 0 * t, 0 * t])
    tr = Trajectory(t, r, g, cost_rate=t)
    sub = tr[10:30]
    assert sub.n_samples == 20
    np.testing.assert_array_equal(sub.t, t[10:30])
    np.testing.assert_array_equal(sub.cost_rate, t[10:30])
    # derivatives recomputed on the slice (exact for quadratics, ends too)
    np.testing.assert_allclose(sub.rdot[:, 0], 2 * t[10:30], atol=1e-12)
    np.testing.assert_array_equal(tr.slice(-8, None).t, t[-8:])
    with pytest.raises(TypeError, match="slices"):
        tr[3]
    with pytest.raises(TrajectoryError, match="too few samples"):
        tr.slice(0, 3)


# ---------------------------------------------------------------- validation errors

def test_error_is_value_error():
    assert issubclass(TrajectoryError, ValueError)


def test_nan_in_r_names_sample_and_column():
    t, r, g, _ = simple_traj(T=30, n=4)
    r[17, 2] = np.nan
    with pytest.raises(ValueError, match=r"r has a NaN at sample 17, column 2; remove or interpolate"):
        Trajectory(t, r, g)


def test_inf_in_g_names_pose_column():
    t, r, g, _ = simple_traj()
    g[5, 2] = np.inf
    with pytest.raises(TrajectoryError, match=r"g has an infinite value \(inf\) at sample 5, column 2 \(theta\)"):
        Trajectory(t, r, g)


def test_decreasing_time_names_index():
    t, r, g, _ = simple_traj()
    t[6] = t[5] - 1e-3
    with pytest.raises(TrajectoryError, match=r"not strictly increasing at sample 6"):
        Trajectory(t, r, g)
    t[6] = t[5]                                  # repeated time stamps too
    with pytest.raises(TrajectoryError, match=r"at sample 6"):
        Trajectory(t, r, g)


def test_too_few_samples():
    t, r, g, _ = simple_traj(T=MIN_SAMPLES - 1)
    with pytest.raises(TrajectoryError, match=rf"too few samples: got {MIN_SAMPLES - 1}, need at least {MIN_SAMPLES}"):
        Trajectory(t, r, g)
    t, r, g, _ = simple_traj(T=MIN_SAMPLES)
    Trajectory(t, r, g)                          # the minimum itself is fine


def test_mismatched_lengths():
    t, r, g, c = simple_traj(T=20)
    with pytest.raises(TrajectoryError, match=r"t has 20, r has 19, g has 20"):
        Trajectory(t, r[:-1], g)
    with pytest.raises(TrajectoryError, match=r"cost_rate has 18"):
        Trajectory(t, r, g, c[:-2])


def test_bad_shapes():
    t, r, g, _ = simple_traj()
    with pytest.raises(TrajectoryError, match=r"g must have shape \(T, 3\)"):
        Trajectory(t, r, g[:, :2])
    with pytest.raises(TrajectoryError, match=r"t must be 1-D"):
        Trajectory(t[:, None], r, g)


# ---------------------------------------------------------------- I/O

def test_npz_round_trip_exact(tmp_path):
    t, r, g, c = simple_traj(T=40, n=3)
    tr = Trajectory(t, r, g, c, differentiation=SavitzkyGolay(window=7, polyorder=2,
                                                              uniform_rtol=1.0))
    path = tmp_path / "trial.data"               # no suffix is appended
    tr.save_npz(path)
    back = Trajectory.load_npz(path)
    for name in ("t", "r", "g", "cost_rate", "rdot", "body_velocity"):
        np.testing.assert_array_equal(getattr(back, name), getattr(tr, name))
    assert back.differentiation == tr.differentiation
    # without a cost rate
    tr2 = Trajectory(t, r, g)
    tr2.save_npz(tmp_path / "b.npz")
    back2 = Trajectory.load_npz(tmp_path / "b.npz")
    assert back2.cost_rate is None and back2.differentiation == CentralDifference()


def test_csv_round_trip_exact(tmp_path):
    rng = np.random.default_rng(5)
    T = 60
    t = np.cumsum(rng.uniform(0.1, 1.0, T)) * 1e-2 + 1234.5
    r = rng.normal(size=(T, 3)) * 10.0 ** rng.uniform(-8, 8, size=(T, 3))
    g = rng.normal(size=(T, 3)) / 3.0
    c = rng.uniform(0, 1, T) ** 7
    tr = Trajectory(t, r, g, c)
    tr.to_csv(tmp_path / "a.csv")
    header = (tmp_path / "a.csv").read_text().splitlines()[0]
    assert header == "t,x,y,theta,r0,r1,r2,cost"
    back = Trajectory.from_csv(tmp_path / "a.csv", cost="cost")
    for name in ("t", "r", "g", "cost_rate"):
        np.testing.assert_array_equal(getattr(back, name), getattr(tr, name))
    # custom shape names, no cost
    Trajectory(t, r, g).to_csv(tmp_path / "b.csv", shape_names=["hip", "knee", "ankle"])
    back = Trajectory.from_csv(tmp_path / "b.csv", shape=["hip", "knee", "ankle"])
    np.testing.assert_array_equal(back.r, r)
    assert back.cost_rate is None
    with pytest.raises(TrajectoryError, match="shape_names has 2 names for 3"):
        tr.to_csv(tmp_path / "c.csv", shape_names=["a", "b"])


MOCAP = """\
time, yaw, alpha, px, beta, py, power
0.0, 3.1, 0.10, 1.0, -0.5, 2.0, 5.0
0.1, -3.1, 0.20, 1.1, -0.4, 2.1, 5.5

0.2, -3.0, 0.30, 1.2, -0.3, 2.2, 6.0
0.3, -2.9, 0.40, 1.3, -0.2, 2.3, 6.5
0.4, -2.8, 0.50, 1.4, -0.1, 2.4, 7.0
0.5, -2.7, 0.60, 1.5, 0.0, 2.5, 7.5
"""


def write(tmp_path, text, name="m.csv", encoding="utf-8"):
    p = tmp_path / name
    p.write_text(text, encoding=encoding)
    return p


def test_csv_custom_columns_and_order(tmp_path):
    p = write(tmp_path, MOCAP, encoding="utf-8-sig")   # Excel-style BOM
    kw = dict(time="time", x="px", y="py", theta="yaw")
    tr = Trajectory.from_csv(p, cost="power", **kw)
    np.testing.assert_array_equal(tr.t, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    np.testing.assert_array_equal(tr.r[:, 0], [0.1, 0.2, 0.3, 0.4, 0.5, 0.6])  # alpha
    np.testing.assert_array_equal(tr.r[:, 1], [-0.5, -0.4, -0.3, -0.2, -0.1, 0.0])  # beta
    np.testing.assert_array_equal(tr.g[:, 0], [1.0, 1.1, 1.2, 1.3, 1.4, 1.5])
    np.testing.assert_array_equal(tr.g[:, 2], [3.1, -3.1, -3.0, -2.9, -2.8, -2.7])
    np.testing.assert_array_equal(tr.cost_rate, [5.0, 5.5, 6.0, 6.5, 7.0, 7.5])
    # yaw wraps between the first two rows (3.1 -> -3.1 is a turn of 2 pi - 6.2 rad);
    # the yaw rate at row 1 averages the two adjacent one-step rates
    assert tr.body_velocity[1, 2] == pytest.approx(((2 * np.pi - 6.2) / 0.1 + 1.0) / 2, rel=1e-9)
    # explicit shape order
    tr2 = Trajectory.from_csv(p, shape=["beta", "alpha"], **kw)
    np.testing.assert_array_equal(tr2.r, tr.r[:, ::-1])
    assert tr2.cost_rate is None
    # shape=None without cost=: every remaining column, in file order
    tr3 = Trajectory.from_csv(p, **kw)
    np.testing.assert_array_equal(tr3.r, np.column_stack([tr.r, tr.cost_rate]))


def test_csv_semicolon_delimiter(tmp_path):
    p = write(tmp_path, MOCAP.replace(",", ";"))
    tr = Trajectory.from_csv(p, time="time", x="px", y="py", theta="yaw",
                             cost="power", delimiter=";")
    assert tr.shape_dim == 2
    with pytest.raises(TrajectoryError, match="is the delimiter right"):
        Trajectory.from_csv(p, time="time", x="px", y="py", theta="yaw")


def test_csv_missing_column_names_it_and_lists_present(tmp_path):
    p = write(tmp_path, MOCAP)
    with pytest.raises(TrajectoryError, match=r"missing column 'theta' \(for theta\).*'yaw'.*theta=<column name>"):
        Trajectory.from_csv(p, time="time", x="px", y="py")
    with pytest.raises(ValueError, match=r"missing column 'gamma' \(for shape\)"):
        Trajectory.from_csv(p, time="time", x="px", y="py", theta="yaw", shape=["alpha", "gamma"])


def test_csv_wrong_field_count_names_line(tmp_path):
    lines = MOCAP.splitlines()
    lines[4] += ", 9.9"                 # the 5th physical line (after the blank line)
    p = write(tmp_path, "\n".join(lines) + "\n")
    with pytest.raises(TrajectoryError, match=r"line 5 has 8 fields, expected 7"):
        Trajectory.from_csv(p, time="time", x="px", y="py", theta="yaw")


def test_csv_non_numeric_and_missing_values_name_line_and_column(tmp_path):
    p = write(tmp_path, MOCAP.replace("0.20", "n/a"))
    with pytest.raises(TrajectoryError, match=r"line 3, column 'alpha' holds 'n/a'"):
        Trajectory.from_csv(p, time="time", x="px", y="py", theta="yaw")
    p = write(tmp_path, MOCAP.replace("1.3,", " ,"))
    with pytest.raises(TrajectoryError, match=r"line 6, column 'px' holds an empty field"):
        Trajectory.from_csv(p, time="time", x="px", y="py", theta="yaw")
    p = write(tmp_path, MOCAP.replace("-0.4", "nan"))
    with pytest.raises(TrajectoryError, match=r"line 3, column 'beta' holds a NaN"):
        Trajectory.from_csv(p, time="time", x="px", y="py", theta="yaw")


def test_csv_time_and_length_errors(tmp_path):
    p = write(tmp_path, MOCAP.replace("0.3,", "0.1,"))
    with pytest.raises(TrajectoryError, match=r"not strictly increasing at sample 3 \(line 6"):
        Trajectory.from_csv(p, time="time", x="px", y="py", theta="yaw")
    p = write(tmp_path, "\n".join(MOCAP.splitlines()[:4]) + "\n")
    with pytest.raises(TrajectoryError, match=r"m.csv.*too few samples: got 2"):
        Trajectory.from_csv(p, time="time", x="px", y="py", theta="yaw")
    with pytest.raises(TrajectoryError, match="empty"):
        Trajectory.from_csv(write(tmp_path, "\n\n", name="e.csv"))


# ================================================================ groups, rddot, roles
# (issue 10: Trajectory on any group, second derivatives, commanded set-points)

from geogait.lie.groups import R1, SE2, SE3, Translations  # noqa: E402
from geogait.lie.core import se2_inverse, se2_log  # noqa: E402
from geogait.data.trajectory import COMMANDED_PREFIX, Differentiation  # noqa: E402


def three_point_reference(t, y):
    """The explicit unequal-step three-point formulas (interior and one-sided ends)."""
    h = np.diff(t)
    h0, h1 = h[:-1, None], h[1:, None]
    d = np.empty_like(y)
    d[1:-1] = (-h1 / (h0 * (h0 + h1)) * y[:-2] + (h1 - h0) / (h0 * h1) * y[1:-1]
               + h0 / (h1 * (h0 + h1)) * y[2:])
    a, b = h[0], h[1]
    d[0] = -(2 * a + b) / (a * (a + b)) * y[0] + (a + b) / (a * b) * y[1] - a / (b * (a + b)) * y[2]
    a, b = h[-2], h[-1]
    d[-1] = b / (a * (a + b)) * y[-3] - (a + b) / (a * b) * y[-2] + (a + 2 * b) / (b * (a + b)) * y[-1]
    return d


def test_central_derivative_is_the_three_point_formula_on_random_grids():
    # the strategy delegates to numpy.gradient(edge_order=2): same computation
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(50):
        T = int(rng.integers(3, 300))
        t = np.cumsum(rng.uniform(0.01, 1.0, T)) * 10.0 ** rng.uniform(-3, 2)
        y = rng.normal(size=(T, 3))
        ref = three_point_reference(t, y)
        scale = np.abs(ref).max()
        worst = max(worst, np.abs(CentralDifference().derivative(t, y) - ref).max() / scale)
    assert worst < 1e-14


def test_second_derivative_exact_for_quadratics_on_nonuniform_grid():
    rng = np.random.default_rng(2)
    t = np.cumsum(rng.uniform(0.2, 1.8, 30))
    y = np.column_stack([3.0 - 2.0 * t + 0.7 * t**2, -1.5 * t**2])
    d2 = differentiate(t, y, order=2)
    np.testing.assert_allclose(d2, np.broadcast_to([1.4, -3.0], d2.shape), rtol=1e-9)
    # the ends (four-point cubics) are also exact for cubics
    cubic = t**3 - t
    end = CentralDifference().second_derivative(t, cubic)
    np.testing.assert_allclose(end[[0, -1]], 6 * t[[0, -1]], rtol=1e-8)


def test_second_derivative_convergence_rates():
    f, f2 = np.sin, lambda s: -np.sin(s)
    # uniform grid: second order everywhere (interior and ends)
    errs = []
    for n in (50, 100, 200):
        t = np.linspace(0.0, 2.0, n + 1)
        e = np.abs(differentiate(t, f(t), order=2) - f2(t))
        errs.append((e[1:-1].max(), max(e[0], e[-1])))
    for (ci, ce), (fi, fe) in zip(errs[:-1], errs[1:]):
        assert rate(ci, fi) == pytest.approx(2.0, abs=0.2)
        assert rate(ce, fe) == pytest.approx(2.0, abs=0.3)
    # steps alternating h/2, 3h/2: interior first order (documented), ends second order
    errs = []
    for n in (50, 100, 200):
        t = alternating_grid(n) + 0.3
        e = np.abs(differentiate(t, f(t), order=2) - f2(t))
        errs.append((e[1:-1].max(), max(e[0], e[-1])))
    for (ci, ce), (fi, fe) in zip(errs[:-1], errs[1:]):
        assert rate(ci, fi) == pytest.approx(1.0, abs=0.2)
        assert rate(ce, fe) == pytest.approx(2.0, abs=0.3)


def test_savgol_second_derivative_exact_for_polynomials_and_needs_polyorder_2():
    t = np.linspace(0.0, 3.0, 61)
    y = 2.0 * t**3 - t**2 + 4.0
    d2 = differentiate(t, y, method="savgol", order=2, window=9, polyorder=3)
    np.testing.assert_allclose(d2, 12.0 * t - 2.0, atol=1e-9)
    with pytest.raises(TrajectoryError, match="polyorder >= 2"):
        differentiate(t, y, method="savgol", order=2, polyorder=1)
    with pytest.raises(TrajectoryError, match="order must be 1"):
        differentiate(t, y, order=3)


def test_rddot_lazy_cached_read_only():
    t = np.linspace(0.0, 1.0, 101)
    r = np.column_stack([t**2, np.sin(t)])
    tr = Trajectory(t, r, np.zeros((101, 3)))
    assert "rddot" not in vars(tr)      # not computed at construction
    first = tr.rddot
    assert tr.rddot is first             # cached
    assert not first.flags.writeable
    np.testing.assert_allclose(first[:, 0], 2.0, rtol=1e-9)
    np.testing.assert_allclose(first[:, 1], -np.sin(t), atol=1e-3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        tr.r = r


class _ZeroStrategy(Differentiation):
    """A user strategy: first derivative only (the generic second derivative), zero body velocity."""

    name = "zero"

    def __init__(self):
        self.groups = []

    def derivative(self, t, y):
        return np.gradient(y, t, axis=0)

    def body_velocity(self, t, g, group=SE2):
        self.groups.append(group)
        return np.zeros((t.shape[0], group.dim))


class _TwoArgumentStrategy(_ZeroStrategy):
    """A strategy written before groups existed: body_velocity(t, g) without the group."""

    def body_velocity(self, t, g):  # no group argument
        return np.zeros((t.shape[0], 3))


def test_user_strategies_get_the_group_and_a_generic_second_derivative():
    t = np.linspace(0.0, 1.0, 41)
    r = np.column_stack([t**3])
    strategy = _ZeroStrategy()
    tr = Trajectory(t, r, np.zeros((41, 3)), differentiation=strategy)
    np.testing.assert_array_equal(tr.body_velocity, 0.0)
    assert strategy.groups == [SE2]  # SE(2) is passed too, like every other group
    # generic second derivative: the derivative applied twice
    np.testing.assert_array_equal(tr.rddot, np.gradient(np.gradient(r, t, axis=0), t, axis=0))
    Trajectory(t, r, t, differentiation=strategy, group="R1")
    assert strategy.groups[-1].name == "R1"


def test_a_strategy_without_the_group_parameter_is_refused():
    t = np.linspace(0.0, 1.0, 41)
    with pytest.raises(TypeError, match="group"):
        Trajectory(t, t**3, np.zeros((41, 3)), differentiation=_TwoArgumentStrategy())


def test_se2_body_velocity_is_the_one_step_logs_interpolated_to_the_samples():
    # independent formulation: the exact one-step twists c_j live at the step mid
    # points m_j; the samples get their linear interpolation (np.interp) and, at
    # the two ends, the straight line through the first / last two mid points
    rng = np.random.default_rng(8)
    t = np.cumsum(rng.uniform(0.005, 0.02, 300))
    g, _ = world_motion(t)
    tr = Trajectory(t, rng.normal(size=(300, 2)), g)
    c = se2_log(se2_compose(se2_inverse(g[:-1]), g[1:])) / np.diff(t)[:, None]
    m = 0.5 * (t[1:] + t[:-1])
    ref = np.column_stack([np.interp(t, m, c[:, j]) for j in range(3)])
    for end, (i, k) in ((0, (0, 1)), (-1, (-2, -1))):
        ref[end] = c[i] + (t[end] - m[i]) * (c[k] - c[i]) / (m[k] - m[i])
    np.testing.assert_allclose(tr.body_velocity, ref, rtol=1e-12, atol=1e-12)
    # the group path of the array function gives the same numbers bit for bit
    np.testing.assert_array_equal(body_velocity_from_poses(t, g, group="SE2"), tr.body_velocity)
    assert tr.group is SE2


def test_r1_trajectory_accepts_1d_poses_and_differentiates_them():
    t = np.linspace(0.0, 2.0, 201)
    x = np.sin(3 * t)
    tr = Trajectory(t, np.cos(t), x, group="R1")
    assert tr.group == R1 and tr.g.shape == (201, 1) and tr.body_velocity.shape == (201, 1)
    # R^1: log is the identity, so this is a second-order derivative of x
    np.testing.assert_allclose(tr.body_velocity[:, 0], 3 * np.cos(3 * t), atol=5e-3)
    tr_fine = Trajectory(np.linspace(0, 2, 401), np.zeros(401), np.sin(3 * np.linspace(0, 2, 401)),
                         group=R1)
    e_c = np.abs(tr.body_velocity[:, 0] - 3 * np.cos(3 * t)).max()
    e_f = np.abs(tr_fine.body_velocity[:, 0] - 3 * np.cos(3 * np.linspace(0, 2, 401))).max()
    assert rate(e_c, e_f) == pytest.approx(2.0, abs=0.3)
    # savgol on R^k smooths and differentiates g directly
    sg = Trajectory(t, np.cos(t), x, group=R1, differentiation=SavitzkyGolay(window=7))
    np.testing.assert_allclose(sg.body_velocity,
                               differentiate(t, x[:, None], "savgol", window=7), rtol=0, atol=0)
    with pytest.raises(TrajectoryError, match=r"g must have shape \(T, 1\) \(or \(T,\)\)"):
        Trajectory(t, np.cos(t), np.zeros((201, 3)), group=R1)
    with pytest.raises(TrajectoryError, match="group='R1'"):
        Trajectory(t, np.cos(t), x)  # SE2 by default: a hint for 1-D poses


def test_se3_constant_twist_recovered_exactly_on_nonuniform_grid():
    rng = np.random.default_rng(4)
    t = np.cumsum(rng.uniform(0.01, 0.03, 120))
    xi = np.array([0.4, -0.1, 0.25, 0.9, -1.3, 2.2])  # turns well past pi in total
    g = SE3.compose(SE3.exp([1.0, 2.0, 3.0, 0.3, 0.2, 0.1]), SE3.exp(t[:, None] * xi))
    tr = Trajectory(t, np.zeros((120, 1)), g, group="SE3")
    assert tr.body_velocity.shape == (120, 6)
    np.testing.assert_allclose(tr.body_velocity, np.broadcast_to(xi, (120, 6)), atol=1e-12)
    np.testing.assert_allclose(body_velocity_from_poses(t, g, group=SE3), tr.body_velocity,
                               rtol=0, atol=0)
    with pytest.raises(TrajectoryError, match="savgol body velocities.*SE3.*central"):
        Trajectory(np.linspace(0, 1, 120), np.zeros(120), g, group=SE3, differentiation="savgol")
    bad = g.copy()
    bad[7, 0, 0] += 0.1
    with pytest.raises(TrajectoryError, match=r"batch index \(7,\) is not a rigid motion"):
        Trajectory(t, np.zeros(120), bad, group=SE3)
    with pytest.raises(TrajectoryError, match=r"g must have shape \(T, 4, 4\)"):
        Trajectory(t, np.zeros(120), np.zeros((120, 3)), group=SE3)
    with pytest.raises(TrajectoryError, match="unknown group 'SO3'"):
        Trajectory(t, np.zeros(120), g, group="SO3")


def test_commanded_and_actuated_roles():
    t, r, g, c = simple_traj(T=30, n=3)
    mask = np.array([True, False, True])
    cmd = r[:, mask] + 0.01
    tr = Trajectory(t, r, g, c, commanded=cmd, actuated=mask)
    assert tr.n_actuated == 2
    np.testing.assert_array_equal(tr.actuated_mask, mask)
    np.testing.assert_array_equal(tr.passive_mask, ~mask)
    np.testing.assert_array_equal(tr.commanded, cmd)
    assert not tr.commanded.flags.writeable and not tr.actuated.flags.writeable
    # defaults: every joint actuated, no commanded record
    plain = Trajectory(t, r, g)
    assert plain.actuated is None and plain.commanded is None and plain.n_actuated == 3
    np.testing.assert_array_equal(plain.actuated_mask, True)
    assert not plain.passive_mask.any()
    # one actuated joint: (T,) commanded is one column
    one = Trajectory(t, r, g, commanded=r[:, 1], actuated=np.array([False, True, False]))
    assert one.commanded.shape == (30, 1)
    # slicing carries everything
    part = tr[5:20]
    np.testing.assert_array_equal(part.commanded, cmd[5:20])
    np.testing.assert_array_equal(part.actuated, mask)
    assert part.group is tr.group


def test_commanded_and_actuated_validation():
    t, r, g, _ = simple_traj(T=30, n=3)
    with pytest.raises(TrajectoryError, match=r"commanded must have shape \(T, n_u\) = \(T, 2\)"):
        Trajectory(t, r, g, commanded=r, actuated=np.array([True, False, True]))
    with pytest.raises(TrajectoryError, match=r"\(T, 3\).*every joint is actuated"):
        Trajectory(t, r, g, commanded=r[:, :2])
    with pytest.raises(TrajectoryError, match="distinct.*for 0/1 flags pass a bool array"):
        Trajectory(t, r, g, actuated=[1, 0, 1])
    with pytest.raises(TrajectoryError, match="actuated must be a boolean mask"):
        Trajectory(t, r, g, actuated=[0.5, 1.0])
    with pytest.raises(TrajectoryError, match=r"actuated must have shape \(n,\) = \(3,\)"):
        Trajectory(t, r, g, actuated=np.array([True, False]))
    with pytest.raises(TrajectoryError, match="commanded has 29"):
        Trajectory(t, r, g, commanded=r[:-1])
    bad = r.copy()
    bad[4, 1] = np.nan
    with pytest.raises(TrajectoryError, match="commanded has a NaN at sample 4, column 1"):
        Trajectory(t, r, g, commanded=bad)
    with pytest.raises(TypeError):
        Trajectory(t, r, g, None, "central", SE2)  # the new fields are keyword-only


def test_npz_round_trip_groups_and_roles(tmp_path):
    rng = np.random.default_rng(9)
    t = np.cumsum(rng.uniform(0.01, 0.02, 40))
    r = rng.normal(size=(40, 2))
    mask = np.array([False, True])
    cases = [
        Trajectory(t, r, SE3.exp(t[:, None] * [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]), group=SE3,
                   commanded=r[:, 1] + 1, actuated=mask),
        Trajectory(t, r, np.sin(t), group=R1, cost_rate=r[:, 0] ** 2),
        Trajectory(t, r, rng.normal(size=(40, 3)), actuated=mask),
    ]
    for k, tr in enumerate(cases):
        path = tmp_path / f"case{k}.npz"
        tr.save_npz(path)
        back = Trajectory.load_npz(path)
        assert back.group == tr.group
        for name in ("t", "r", "g", "cost_rate", "commanded", "actuated", "body_velocity"):
            a, b = getattr(tr, name), getattr(back, name)
            assert (a is None) == (b is None)
            if a is not None:
                np.testing.assert_array_equal(b, a)
        with np.load(path, allow_pickle=False) as data:  # plain arrays only
            assert int(data["format_version"]) == 2


def test_npz_version_1_files_read_as_se2(tmp_path):
    t, r, g, c = simple_traj(T=20, n=2)
    path = tmp_path / "v1.npz"
    with open(path, "wb") as fh:  # the layout written before groups existed
        np.savez(fh, t=t, r=r, g=g, cost_rate=c, differentiation=np.array("central"),
                 differentiation_options=np.array("{}"), format_version=np.array(1))
    back = Trajectory.load_npz(path)
    assert back.group is SE2 and back.commanded is None and back.actuated is None
    np.testing.assert_array_equal(back.g, g)
    newer = tmp_path / "v9.npz"
    with open(newer, "wb") as fh:
        np.savez(fh, t=t, r=r, g=g, format_version=np.array(9))
    with pytest.raises(TrajectoryError, match="version 9 is newer"):
        Trajectory.load_npz(newer)


class _Boom:
    def __reduce__(self):
        return (pytest.fail, ("unpickled code ran",))


def test_npz_with_pickled_object_array_is_refused_without_running_it(tmp_path):
    t, r, g, _ = simple_traj(T=20, n=2)
    path = tmp_path / "evil.npz"
    evil = np.empty(1, dtype=object)
    evil[0] = _Boom()
    with open(path, "wb") as fh:
        np.savez(fh, t=t, r=r, g=g, group=evil, format_version=np.array(2))
    with pytest.raises(TrajectoryError, match="needs pickle"):
        Trajectory.load_npz(path)


def test_csv_r1_reads_x_only_and_commanded_columns_round_trip(tmp_path):
    rng = np.random.default_rng(12)
    t = np.cumsum(rng.uniform(0.01, 0.02, 30))
    r = rng.normal(size=(30, 3))
    mask = np.array([True, False, True])
    tr = Trajectory(t, r, rng.normal(size=30), rng.uniform(size=30), group=R1,
                    commanded=r[:, mask] * 0.9, actuated=mask)
    path = tmp_path / "r1.csv"
    tr.to_csv(path, shape_names=["a", "b", "c"])
    with open(path) as fh:
        assert fh.readline().strip() == "t,x,a,b,c,cost,cmd_a,cmd_c"
    back = Trajectory.from_csv(path, cost="cost", group="R1")
    assert back.group == R1
    for name in ("t", "r", "g", "cost_rate", "commanded", "actuated"):
        np.testing.assert_array_equal(getattr(back, name), getattr(tr, name))
    # a file with y/theta columns read as R1: only x is the pose
    se2_path = tmp_path / "se2.csv"
    Trajectory(t, r, rng.normal(size=(30, 3))).to_csv(se2_path)
    line = Trajectory.from_csv(se2_path, group=R1, shape=["r0", "r1"])
    with open(se2_path) as fh:
        rows = np.loadtxt(fh, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(line.g[:, 0], rows[:, 1])
    # SE(2) files without cmd_ columns are exactly as before
    with open(se2_path) as fh:
        assert fh.readline().strip() == "t,x,y,theta,r0,r1,r2"
    assert Trajectory.from_csv(se2_path).commanded is None
    assert COMMANDED_PREFIX == "cmd_"


def test_csv_errors_for_groups_and_commanded(tmp_path):
    rng = np.random.default_rng(13)
    t = np.cumsum(rng.uniform(0.01, 0.02, 20))
    se3 = Trajectory(t, np.zeros(20), SE3.identity((20,)), group=SE3)
    with pytest.raises(TrajectoryError, match="no CSV column form; use Trajectory.save_npz"):
        se3.to_csv(tmp_path / "x.csv")
    path = tmp_path / "stray.csv"
    Trajectory(t, rng.normal(size=(20, 2)), rng.normal(size=(20, 3))).to_csv(path)
    text = open(path).read().splitlines()
    text = [text[0] + ",cmd_q"] + [row + ",0.5" for row in text[1:]]
    open(path, "w").write("\n".join(text) + "\n")
    with pytest.raises(TrajectoryError, match=r"commanded column\(s\) \['cmd_q'\] name no shape column"):
        Trajectory.from_csv(path)
    # turning the convention off reads cmd_q as a shape column
    assert Trajectory.from_csv(path, commanded_prefix=None).shape_dim == 3
    with pytest.raises(TrajectoryError, match="no CSV column form"):
        Trajectory.from_csv(path, group=SE3)
    with pytest.raises(TrajectoryError, match=r"missing column 'x0' \(for pose x0\).*pose="):
        Trajectory.from_csv(path, group="R3")
    three = Trajectory.from_csv(path, group="R3", pose=["x", "y", "theta"], commanded_prefix=None)
    assert three.group == Translations(3) and three.g.shape == (20, 3)


def test_construction_time_not_much_slower_with_lazy_rddot():
    # rddot is lazy: constructing a Trajectory does not compute it (no timing asserted)
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.009, 0.011, 3000))
    tr = Trajectory(t, rng.normal(size=(3000, 8)), np.cumsum(rng.normal(size=(3000, 3)) * 0.01, 0))
    assert "rddot" not in vars(tr)
    assert tr.rddot.shape == (3000, 8)


def test_joint_mask_parses_masks_and_indices_with_clear_errors():
    from geogait.data.trajectory import joint_mask

    np.testing.assert_array_equal(joint_mask(None, 3), [True, True, True])
    np.testing.assert_array_equal(joint_mask([True, False, True], 3), [True, False, True])
    np.testing.assert_array_equal(joint_mask([2, 0], 3), [True, False, True])
    np.testing.assert_array_equal(joint_mask(np.array([-1]), 3), [False, False, True])
    np.testing.assert_array_equal(joint_mask([], 3), [False, False, False])
    np.testing.assert_array_equal(joint_mask(np.array([False, True]), None), [False, True])
    given_mask = np.array([True, False])
    out = joint_mask(given_mask, 2)
    out[1] = True  # a copy: the caller's array is not shared
    assert not given_mask[1]
    with pytest.raises(TrajectoryError, match=r"W: free must have shape \(n,\) = \(3,\)"):
        joint_mask([True, False], 3, what="free", where="W")
    with pytest.raises(TrajectoryError, match=r"indices \[0, 0\] must be distinct"):
        joint_mask([0, 0], 3)
    with pytest.raises(TrajectoryError, match=r"indices \[3\].*in \[0, 3\)"):
        joint_mask([3], 3)
    with pytest.raises(TrajectoryError, match="boolean mask of shape"):
        joint_mask([0.5], 3)
    with pytest.raises(TrajectoryError, match="1-D bool mask"):  # indices cannot fix the number of joints
        joint_mask([0, 1], None)


def test_check_uniform_step_returns_the_step_or_names_the_first_bad_one():
    from geogait.data.trajectory import check_uniform_step

    t = 0.1 * np.arange(50)
    assert check_uniform_step(t, 1e-9, "here") == pytest.approx(0.1, rel=1e-14)
    t[7] += 1e-4
    with pytest.raises(TrajectoryError, match=r"here requires uniform sampling, but the step from sample 6 "
                                              r"to 7.*rtol=1e-09\); resample"):
        check_uniform_step(t, 1e-9, "here")
    assert check_uniform_step(t, 1e-2, "here") == pytest.approx(0.1, rel=1e-14)


# ================================================================ issue 11: reading recordings safely

def csv_text(T=30, seed=21, header="t,x,y,theta,r0,r1,cost"):
    """A valid CSV (header + T rows) written by to_csv, with the header replaced."""
    rng = np.random.default_rng(seed)
    t = 0.01 * np.arange(T)
    tr = Trajectory(t, rng.normal(size=(T, 2)) * 0.3, rng.normal(size=(T, 3)) * 0.01,
                    rng.uniform(0.5, 1.0, T))
    import os
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "a.csv")
        tr.to_csv(path)
        with open(path) as fh:
            lines = fh.read().splitlines()
    return tr, "\n".join([header] + lines[1:]) + "\n"


@pytest.mark.parametrize("cost_name", ["\ufeffcost", '"cost"', ' "cost" ', "Cost", " cost ", "COST\t"])
def test_csv_cost_header_variants_map_to_the_cost_role(tmp_path, cost_name):
    tr, text = csv_text(header=f"t,x,y,theta,r0,r1,{cost_name}")
    p = write(tmp_path, text)
    for kw in ({}, {"cost": "cost"}):  # found by default (cost=None) and by name
        back = Trajectory.from_csv(p, **kw)
        assert back.shape_dim == 2, "the cost column must never become a joint"
        np.testing.assert_array_equal(back.cost_rate, tr.cost_rate)
        np.testing.assert_array_equal(back.r, tr.r)


def test_csv_role_and_shape_names_match_case_quotes_spaces_and_bom(tmp_path):
    tr, text = csv_text(header='\ufeff\ufeff"T", X ,"y",Theta,Hip,"KNEE",Power')
    p = write(tmp_path, text, encoding="utf-8-sig")  # a BOM at the start of the file too
    back = Trajectory.from_csv(p, shape=["hip", "knee"], cost="power")
    np.testing.assert_array_equal(back.t, tr.t)
    np.testing.assert_array_equal(back.g, tr.g)
    np.testing.assert_array_equal(back.r, tr.r)
    np.testing.assert_array_equal(back.cost_rate, tr.cost_rate)
    # commanded columns: the prefix and the joint name are matched the same way
    _, text = csv_text(header="t,x,y,theta,r0,r1,CMD_R1")
    cmd = Trajectory.from_csv(write(tmp_path, text, name="cmd.csv"))
    assert cmd.shape_dim == 2 and cmd.actuated.tolist() == [False, True]
    np.testing.assert_array_equal(cmd.commanded[:, 0], tr.cost_rate)


def test_csv_ambiguous_headers_are_refused(tmp_path):
    for header, pair in [("t,x,X,theta,r0,r1,cost", "'x' and 'X'"),
                         ('t,x,y,theta,r0,cost," cost"', "'cost' and 'cost'"),
                         ("t,x,y,theta,r0,r1,Cost,cost", "'Cost' and 'cost'")]:
        _, text = csv_text(header=header)
        if header.count(",") == 7:
            text = "\n".join([header] + [ln + ",1.0" for ln in text.splitlines()[1:]]) + "\n"
        with pytest.raises(TrajectoryError, match="names column .* twice"):
            Trajectory.from_csv(write(tmp_path, text))
    _, text = csv_text(header="t,x,X,theta,r0,r1,cost")
    with pytest.raises(TrajectoryError, match=r"'x' and 'X' differ only in case, quotes or spaces"):
        Trajectory.from_csv(write(tmp_path, text))


def test_csv_cost_column_is_never_silently_a_joint(tmp_path):
    tr, text = csv_text(header="t,x,y,theta,r0,cost,power")
    p = write(tmp_path, text)
    # cost= names another column: the column named cost would become a joint, so refuse
    with pytest.raises(TrajectoryError, match=r"column 'cost' would be read as a joint angle; pass shape="):
        Trajectory.from_csv(p, cost="power")
    both = Trajectory.from_csv(p, cost="power", shape=["r0"])
    np.testing.assert_array_equal(both.cost_rate, tr.cost_rate)
    # cost=False: explicitly no cost column, and 'cost' is an ordinary column
    assert Trajectory.from_csv(p, cost=False).shape_dim == 3
    assert Trajectory.from_csv(p, cost=False).cost_rate is None


def stray_quote_file(tmp_path, rows=3000):
    """A ~190 KB file with one opening quote on line 8, column 2 (x); nothing closes it."""
    _, text = csv_text(T=rows)
    lines = text.splitlines()
    lines[7] = lines[7].replace(",", ',"', 1)
    return write(tmp_path, "\n".join(lines) + "\n", name="stray.csv")


def test_csv_stray_quote_is_a_short_message_with_line_and_column(tmp_path):
    for rows in (3000, 12):  # a big file (csv's field limit) and a small one (echoed the file)
        p = stray_quote_file(tmp_path, rows)
        with pytest.raises(TrajectoryError) as info:
            Trajectory.from_csv(p)
        msg = str(info.value)
        assert "stray.csv" in msg and "line 8, column 2 ('x')" in msg and "unbalanced quote" in msg
        assert len(msg) < 400  # at most ~80 characters of the line are quoted
    # a quote in the header line
    _, text = csv_text(header='t,"x,y,theta,r0,r1,cost')
    with pytest.raises(TrajectoryError, match=r"line 1, column 2, character 3: unbalanced quote"):
        Trajectory.from_csv(write(tmp_path, text))


def test_csv_bounded_fields_and_lines(tmp_path):
    _, text = csv_text()
    lines = text.splitlines()
    lines[4] = lines[4].replace(",", "," + "1" * 1000 + "e-1000,", 1)[: len(lines[4]) + 1000]
    lines[4] = ",".join(f if len(f) < 300 else "2" * 300 for f in lines[4].split(",")[:7])
    with pytest.raises(TrajectoryError, match=r"line 5, column 2 \('x'\): a field of 300 characters") as info:
        Trajectory.from_csv(write(tmp_path, "\n".join(lines) + "\n"))
    assert len(str(info.value)) < 400
    from geogait.data.trajectory import MAX_CSV_LINE_CHARS
    p = tmp_path / "long.csv"
    p.write_text("t,x,y,theta,r0\n" + "9" * (MAX_CSV_LINE_CHARS + 10) + "\n")
    with pytest.raises(TrajectoryError, match=r"line 2 is longer than") as info:
        Trajectory.from_csv(p)
    assert len(str(info.value)) < 400


def test_csv_binary_and_encoding_faults_name_line_and_column(tmp_path):
    tr, text = csv_text()
    data = text.encode()
    lines = data.split(b"\n")
    bad = lines[:]
    bad[3] = bad[3][:5] + b"\xff" + bad[3][6:]
    p = tmp_path / "latin.csv"
    p.write_bytes(b"\n".join(bad))
    with pytest.raises(TrajectoryError, match=r"line 4, column 6: byte 0xff is not UTF-8"):
        Trajectory.from_csv(p)
    bad = lines[:]
    bad[2] = bad[2][:3] + b"\x00" + bad[2][3:]
    p.write_bytes(b"\n".join(bad))
    with pytest.raises(TrajectoryError, match=r"line 3, column 4: NUL byte"):
        Trajectory.from_csv(p)
    p.write_bytes(text.encode("utf-16"))
    with pytest.raises(TrajectoryError, match=r"line 1"):
        Trajectory.from_csv(p)
    # classic Mac (\r) and Windows (\r\n) line ends read the same
    for sep in (b"\r", b"\r\n"):
        p.write_bytes(sep.join(lines))
        np.testing.assert_array_equal(Trajectory.from_csv(p).r, tr.r)
    with pytest.raises(TrajectoryError, match="delimiter must be one character"):
        Trajectory.from_csv(p, delimiter=";;")


_VALID_CSV = csv_text(T=8)[1].encode()
_NASTY = [b'"', b",", b"\n", b"\r", b"\xef\xbb\xbf", b"\x00", b"\xff", b"nan", b"1e309", b" ", b"''", b"e"]


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.integers(0, len(_VALID_CSV)), st.integers(0, 3),
                          st.one_of(st.sampled_from(_NASTY), st.binary(max_size=3))),
                min_size=1, max_size=4))
@pytest.mark.slow
def test_csv_fuzzed_files_read_or_raise_trajectory_error(tmp_path_factory, edits):
    """Any mutation of a valid file gives a Trajectory or a short TrajectoryError, nothing else."""
    data = bytearray(_VALID_CSV)
    for pos, cut, ins in edits:
        pos = min(pos, len(data))
        data[pos:pos + cut] = ins
    p = tmp_path_factory.mktemp("fuzz") / "f.csv"
    p.write_bytes(bytes(data))
    try:
        tr = Trajectory.from_csv(p)
    except TrajectoryError as exc:
        assert len(str(exc)) < 1500
    else:
        assert np.all(np.isfinite(tr.r)) and np.all(np.isfinite(tr.g))


# ---------------------------------------------------------------- crafted npz files

def _savez(path, *arrays, **named):
    with open(path, "wb") as fh:
        np.savez(fh, *arrays, **named)


def _crafted_npz(tmp_path):
    """(name, writer, expected message) for files that are not what save_npz writes."""
    import os
    import pickle
    import zipfile

    t, r, g, c = simple_traj(T=20, n=2)
    good = dict(t=t, r=r, g=g)

    def zip_of(path, members):
        with zipfile.ZipFile(path, "w") as z:
            for name, data in members.items():
                z.writestr(name, data)

    return [
        ("npy.npz", lambda p: np.save(p, t) or os.replace(f"{p}.npy", p), r"holds a single array \(a .npy file\)"),
        ("one.npz", lambda p: _savez(p, t), r"missing array\(s\) \['t', 'r', 'g'\]; the file holds \['arr_0'\]"),
        ("zip.npz", lambda p: zip_of(p, {"readme.txt": "hi"}), r"missing array\(s\)"),
        ("junk.npz", lambda p: zip_of(p, {"t.npy": "x", "r.npy": "x", "g.npy": "x"}),
         r"member 't' is not a .npy array"),
        ("text.npz", lambda p: p.write_text("t,x\n1,2\n"), r"starts with the bytes b't,x"),
        ("empty.npz", lambda p: p.write_bytes(b""), r"the file is empty"),
        ("pickle.npz", lambda p: p.write_bytes(pickle.dumps([1, 2])), r"is a Python pickle"),
        ("trunc.npz", lambda p: (_savez(p, **good), p.write_bytes(p.read_bytes()[:200])), r"not an .npz archive"),
        ("strings.npz", lambda p: _savez(p, t=t.astype(str), r=r, g=g), r"'t' has dtype <U32, expected numbers"),
        ("shape.npz", lambda p: _savez(p, t=t, r=r[:, :, None], g=g), r"r must have shape \(T, n\)"),
        ("version.npz", lambda p: _savez(p, **good, format_version=np.array("2")),
         r"format_version must be a single integer"),
        ("version0.npz", lambda p: _savez(p, **good, format_version=np.array(0)), r"format_version 0 is not"),
        ("group.npz", lambda p: _savez(p, **good, format_version=np.array(2), group=np.array("[1, 2]")),
         r"stored group \[1, 2\] is not a group"),
        ("group_int.npz", lambda p: _savez(p, **good, format_version=np.array(2), group=np.array(3)),
         r"group must be a single text value"),
        ("diffopts.npz", lambda p: _savez(p, **good, differentiation_options=np.array("{bad")),
         r"differentiation_options is not valid JSON"),
        ("difflist.npz", lambda p: _savez(p, **good, differentiation_options=np.array("[1]")),
         r"differentiation_options must be a JSON object"),
        ("diffval.npz", lambda p: _savez(p, **good, differentiation=np.array("savgol"),
                                         differentiation_options=np.array('{"window": "w"}')),
         r"stored differentiation 'savgol' .* is invalid"),
        ("diffkey.npz", lambda p: _savez(p, **good, differentiation_options=np.array('{"w": 1}')),
         r"stored differentiation 'central' .* is invalid"),
        ("actuated.npz", lambda p: _savez(p, **good, format_version=np.array(2), actuated=np.array(["a", "b"])),
         r"'actuated' has dtype <U1, expected bool"),
    ]


def test_npz_crafted_files_give_clear_trajectory_errors(tmp_path):
    for name, make, pattern in _crafted_npz(tmp_path):
        path = tmp_path / name
        make(path)
        with pytest.raises(TrajectoryError, match=pattern) as info:
            Trajectory.load_npz(path)
        msg = str(info.value)
        assert name in msg, name
        assert "context manager" not in msg and "allow_pickle=" not in msg, name
        assert len(msg) < 600, name


def test_npz_missing_file_is_still_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        Trajectory.load_npz(tmp_path / "nope.npz")
    with pytest.raises(FileNotFoundError):
        Trajectory.from_csv(tmp_path / "nope.csv")


def test_csv_absurd_finite_cells_are_accepted_for_sanity_to_judge(tmp_path):
    tr, text = csv_text()
    lines = text.splitlines()
    cells = lines[5].split(",")
    cells[2] = "9.2e299"   # y
    cells[4] = "1e6"       # r0
    lines[5] = ",".join(cells)
    back = Trajectory.from_csv(write(tmp_path, "\n".join(lines) + "\n"))
    assert back.g[4, 1] == 9.2e299 and back.r[4, 0] == 1e6
    from geogait.data.sanity import MeasurementError, check_trajectory
    with pytest.raises(MeasurementError, match="sample 4"):
        check_trajectory(back)


# ---------------------------------------------------------------- typed CSV options, the split modules


def test_csv_columns_round_trip_and_read_the_same_trial_as_the_keywords(tmp_path):
    from geogait.data.csvfile import CsvColumns

    p = write(tmp_path, MOCAP)
    cols = CsvColumns(time="time", x="px", y="py", theta="yaw", cost="power", shape=["beta", "alpha"])
    assert cols.shape == ("beta", "alpha")  # lists are kept as tuples: the bag is hashable and frozen
    back = CsvColumns.from_dict(cols.to_dict())
    assert back == cols and back.to_dict()["shape"] == ["beta", "alpha"]
    by_bag = Trajectory.from_csv(p, columns=cols)
    by_dict = Trajectory.from_csv(p, columns=cols.to_dict())
    by_keywords = Trajectory.from_csv(p, time="time", x="px", y="py", theta="yaw", cost="power",
                                      shape=["beta", "alpha"])
    for tr in (by_bag, by_dict):
        for name in ("t", "r", "g", "cost_rate"):
            np.testing.assert_array_equal(getattr(tr, name), getattr(by_keywords, name))
    np.testing.assert_array_equal(by_bag.r[:, 1], [0.1, 0.2, 0.3, 0.4, 0.5, 0.6])  # alpha second, as asked


def test_csv_columns_refuse_unknown_names_bad_values_and_a_mix_with_keywords(tmp_path):
    from geogait.data.csvfile import CsvColumns
    from geogait.errors import GeogaitError, UnknownOptionError

    with pytest.raises(UnknownOptionError, match="'tme'.*did you mean 'time'"):
        CsvColumns.from_dict({"tme": "time"})
    assert issubclass(UnknownOptionError, GeogaitError) and issubclass(UnknownOptionError, TypeError)
    with pytest.raises(TrajectoryError, match="delimiter must be one character"):
        CsvColumns(delimiter=";;")
    with pytest.raises(TrajectoryError, match="cost must be a column name"):
        CsvColumns(cost=True)
    with pytest.raises(TrajectoryError, match="shape must be a column name"):
        CsvColumns(shape=[1, 2])
    with pytest.raises(TrajectoryError, match="commanded_prefix"):
        CsvColumns(commanded_prefix="")
    p = write(tmp_path, MOCAP)
    with pytest.raises(TrajectoryError, match="either as columns=.*not both.*'cost'"):
        Trajectory.from_csv(p, columns=CsvColumns(time="time"), cost="power")
    with pytest.raises(UnknownOptionError):
        Trajectory.from_csv(p, columns={"time": "time", "colour": "red"})


def test_differentiation_options_refuse_unknown_names_with_a_geogait_error():
    from geogait.errors import GeogaitError, UnknownOptionError

    t = np.linspace(0.0, 1.0, 20)
    with pytest.raises(UnknownOptionError, match="'widow'.*did you mean 'window'"):
        differentiate(t, t, "savgol", widow=5)
    with pytest.raises(GeogaitError):
        get_differentiation(CentralDifference(), window=3)  # options only with a name
    with pytest.raises(GeogaitError):
        get_differentiation(3)


def test_the_old_module_keeps_every_name_it_exported_and_they_are_the_new_objects():
    import geogait.data.checks as checks
    import geogait.data.csvfile as csvfile
    import geogait.data.differentiate as diff
    import geogait.data.trajectory as traj

    expected = {"MIN_SAMPLES", "COMMANDED_PREFIX", "INTERPOLATED_COLUMN", "MAX_CSV_LINE_CHARS",
                "MAX_CSV_FIELD_CHARS", "TrajectoryError", "Trajectory", "Differentiation", "CentralDifference",
                "SavitzkyGolay", "DIFFERENTIATION_METHODS", "get_differentiation", "differentiate",
                "body_velocity_from_poses", "joint_mask", "check_uniform_step"}
    assert expected <= set(traj.__all__)
    for name in traj.__all__:
        assert hasattr(traj, name), name
    assert traj.differentiate is diff.differentiate and traj.TrajectoryError is checks.TrajectoryError
    assert traj.COMMANDED_PREFIX == csvfile.COMMANDED_PREFIX and traj.CsvColumns is csvfile.CsvColumns
    assert not hasattr(traj.Trajectory, "from_midline")  # moved: geogait.data.midline.trajectory_from_midline


def test_the_trajectory_modules_import_nothing_of_midlines_recordings_or_later_stages():
    """The circle trajectory -> recording -> midline -> trajectory is broken at its cause (issue 26)."""
    import ast
    import pathlib

    import geogait.data

    root = pathlib.Path(geogait.data.__file__).parent
    for name in ("trajectory", "checks", "differentiate", "csvfile", "npzfile"):
        tree = ast.parse((root / f"{name}.py").read_text())
        imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
        imported |= {a.name for node in ast.walk(tree) if isinstance(node, ast.Import) for a in node.names}
        bad = {m for m in imported if m.startswith("geogait.") and not m.startswith(
            ("geogait.errors", "geogait.options", "geogait.lie", "geogait.data.checks", "geogait.data.csvfile",
             "geogait.data.differentiate", "geogait.data.npzfile", "geogait.data.fileio", "geogait.data.atomic",
             "geogait.data.bounded"))}
        assert not bad, (name, bad)
