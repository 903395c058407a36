"""Tests for geogait.data.measure and geogait.optimize.predict on SE(2), R^1 and SE(3).

Each test has an independent answer: the exact reconstruction formula of
DESIGN.md §2 for SE(2) (computed here from geogait.lie.core, the pre-group code
path), closed-form net motions for a constant-twist SE(3) motion and for a
1-D swimmer whose connection integrates to the enclosed area of its gait.
"""

import math

import numpy as np
import pytest

from geogait.errors import GeogaitError
from geogait.lie.groups import R1, SE2, SE3
from geogait.lie.core import se2_compose, se2_exp, se2_inverse, se2_product
from geogait.data.measure import CycleRecord, measure_cycles, per_cycle_motion
from geogait.optimize.predict import PredictionError, model_phases, predict_cycle
from geogait.data.trajectory import Trajectory


class LinearConnection:
    """Test double: xi = A(r) rdot with A(r) = A0 + sum_i r_i A_i, and optionally the group it was fitted on."""

    def __init__(self, A0, A1, group=None):
        self.A0, self.A1 = np.asarray(A0, float), np.asarray(A1, float)  # (m, n), (n, m, n)
        if group is not None:
            self.group_ = group  # as a fitted PhaseLocalModel records it

    def predict(self, phase, r, rdot):
        A = self.A0 + np.einsum("...i,imn->...mn", r, self.A1)
        return np.einsum("...mn,...n->...m", A, rdot)


class QuadraticMetric:
    def predict(self, phase, r, rdot):
        return np.sum(rdot**2, axis=-1)


def ellipse(N, a=0.5, b=0.3, batch=()):
    phi = model_phases(N)
    shapes = np.stack([a * np.cos(phi), b * np.sin(phi)], axis=-1)
    dshapes = np.stack([-a * np.sin(phi), b * np.cos(phi)], axis=-1)
    return np.broadcast_to(shapes, batch + shapes.shape), np.broadcast_to(dshapes, batch + dshapes.shape)


# ---------------------------------------------------------------- prediction

def test_predict_se2_bit_identical_to_the_pre_group_formula():
    rng = np.random.default_rng(0)
    conn = LinearConnection(rng.normal(size=(3, 2)), rng.normal(size=(2, 3, 2)))
    shapes = rng.normal(size=(4, 32, 2))
    dshapes = rng.normal(size=(4, 32, 2))
    period = 1.7
    pred = predict_cycle(conn, QuadraticMetric(), shapes, dshapes, period=period)
    # the computation before groups existed, step by step
    phi = model_phases(32)
    xi = conn.predict(phi, shapes, dshapes * (2 * np.pi / period))
    xi_mid = 0.5 * (xi + np.roll(xi, -1, axis=-2))
    np.testing.assert_array_equal(pred.net, se2_product(se2_exp(xi_mid * (period / 32)), axis=-2))
    np.testing.assert_array_equal(pred.body_velocity, xi)
    assert pred.net.shape == (4, 3) and pred.cost.shape == (4,)
    # the explicit group gives the same numbers
    np.testing.assert_array_equal(predict_cycle(conn, None, shapes, dshapes, period=period,
                                                group="SE2").net, pred.net)


def test_predict_r1_swimmer_net_is_the_enclosed_area():
    # A(r) = (-r_2/2, r_1/2) on R^1: the net motion per cycle is the signed area
    # enclosed by the gait (Stokes), pi a b for the ellipse, independent of period
    conn = LinearConnection(np.zeros((1, 2)), [[[0.0, 0.5]], [[-0.5, 0.0]]], group=R1)
    shapes, dshapes = ellipse(400, batch=(2,))
    pred = predict_cycle(conn, QuadraticMetric(), shapes, dshapes, period=3.0)
    assert pred.body_velocity.shape == (2, 400, 1) and pred.net.shape == (2, 1)
    np.testing.assert_allclose(pred.net, math.pi * 0.5 * 0.3, rtol=1e-12)
    # R^1 product is the sum of the steps: exact trapezoid-like sum
    xi = pred.body_velocity
    np.testing.assert_allclose(pred.net[..., 0], (0.5 * (xi + np.roll(xi, -1, axis=-2))).sum(axis=(-2, -1)) * 3.0 / 400)
    # metric length of the ellipse: sum of |dr/dphi| dphi -> perimeter (Ramanujan), rtol of the rule
    h = ((0.5 - 0.3) / (0.5 + 0.3)) ** 2
    perimeter = math.pi * (0.5 + 0.3) * (1 + 3 * h / (10 + math.sqrt(4 - 3 * h)))
    np.testing.assert_allclose(pred.cost, perimeter, rtol=1e-6)


def test_predict_se3_constant_connection_gives_exp_of_the_twist():
    # shape velocity constant in phase along r_1 -> constant twist; net = exp(xi T)
    A0 = np.array([[0.2, 0.0], [0.0, 0.1], [0.1, 0.0], [0.3, 0.0], [0.0, 0.0], [0.5, 0.0]])
    conn = LinearConnection(A0, np.zeros((2, 6, 2)), group=SE3)
    N, period = 64, 2.0
    shapes = np.zeros((N, 2))
    dshapes = np.tile([1.0, 0.0], (N, 1))
    pred = predict_cycle(conn, None, shapes, dshapes, period=period)
    xi = A0[:, 0] * (2 * np.pi / period)
    np.testing.assert_allclose(pred.net, SE3.exp(xi * period), atol=1e-12)
    assert pred.net.shape == (4, 4)
    np.testing.assert_array_equal(pred.cost, 0.0)


def test_predict_rejects_a_connection_of_the_wrong_dimension():
    conn = LinearConnection(np.zeros((3, 2)), np.zeros((2, 3, 2)))
    shapes, dshapes = ellipse(16)
    with pytest.raises(PredictionError, match=r"group R1 needs 1 components"):
        predict_cycle(conn, None, shapes, dshapes, period=1.0, group="R1")
    assert issubclass(PredictionError, GeogaitError) and issubclass(PredictionError, ValueError)


# ---------------------------------------------------------------- measurement

def _cuts(phase):
    k = np.maximum.accumulate(np.floor(phase / (2 * np.pi)).astype(int))
    return np.flatnonzero(np.diff(k) > 0) + 1


def test_measure_se2_unchanged_on_random_data():
    rng = np.random.default_rng(1)
    T = 500
    t = np.cumsum(rng.uniform(0.005, 0.015, T))
    g = np.column_stack([np.cumsum(rng.normal(size=T)) * 0.01, np.cumsum(rng.normal(size=T)) * 0.01,
                         np.cumsum(rng.normal(size=T)) * 0.05])
    cost = rng.uniform(0.0, 2.0, T)
    phase = 2 * np.pi * t / 0.9 + 0.3
    net, length = per_cycle_motion(t, g, cost, phase)
    cuts = _cuts(phase)
    a, b = cuts[:-1], cuts[1:]
    np.testing.assert_array_equal(net, se2_compose(se2_inverse(g[a]), g[b]))
    s = np.sqrt(cost)
    ref = np.array([np.trapezoid(s[i:j + 1], t[i:j + 1]) for i, j in zip(a, b)])
    np.testing.assert_allclose(length, ref, rtol=1e-12)
    record = measure_cycles(Trajectory(t, np.zeros(T), g, cost), phase)
    np.testing.assert_array_equal(record.net, net)
    assert record.group is SE2 and record.n_cycles == len(a)
    assert record.efficiency == pytest.approx(net[:, 0].mean() / length.mean(), rel=1e-12)


def test_measure_r1_swimmer_net_per_cycle():
    # the swimmer of the prediction test driven along its ellipse at angular rate w:
    # xi = A(r) rdot = a b w / 2, so each cycle moves it by pi a b
    a, b, w = 0.5, 0.3, 2 * np.pi / 1.3
    t = np.linspace(0.0, 6.5, 2001)
    r = np.column_stack([a * np.cos(w * t), b * np.sin(w * t)])
    x = 0.5 * a * b * w * t
    tr = Trajectory(t, r, x, cost_rate=np.full(t.shape, 4.0), group="R1")
    np.testing.assert_allclose(tr.body_velocity[:, 0], 0.5 * a * b * w, rtol=1e-12)
    record = measure_cycles(tr, w * t)
    assert record.group == R1 and record.net.shape == (record.n_cycles, 1)
    np.testing.assert_allclose(record.net[:, 0], math.pi * a * b, rtol=1e-9)
    # sqrt(4) = 2 per second over one period of 1.3 s
    np.testing.assert_allclose(record.length, 2.0 * 1.3, rtol=1e-3)
    assert record.efficiency == pytest.approx(math.pi * a * b / record.mean_length, rel=1e-9)
    # 1-D poses straight into per_cycle_motion
    net, _ = per_cycle_motion(t, x, None, w * t, group=R1)
    np.testing.assert_array_equal(net, record.net)


def test_measure_se3_constant_twist_cycles():
    xi = np.array([0.3, 0.1, -0.2, 0.4, 0.7, -0.3])
    t = np.linspace(0.0, 5.0, 1001)
    g = SE3.exp(t[:, None] * xi)
    tr = Trajectory(t, np.zeros(1001), g, group=SE3)
    record = measure_cycles(tr, 2 * np.pi * t)  # period 1 s, cuts on the grid every 200 samples
    assert record.net.shape == (record.n_cycles, 4, 4) and record.group is SE3
    np.testing.assert_allclose(record.net, np.broadcast_to(SE3.exp(xi), record.net.shape), atol=1e-12)
    assert np.isnan(record.length).all()
    assert isinstance(record, CycleRecord)


def test_measure_requires_a_whole_cycle():
    t = np.linspace(0, 1, 50)
    with pytest.raises(ValueError, match="no whole cycle"):
        per_cycle_motion(t, np.zeros((50, 1)), None, t, group=R1)
