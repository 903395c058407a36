"""Tests of geogait.coverage.planner (plan_word: letters of a gait library that reach a goal pose).

Reference computations here use plain homogeneous matrices (3x3 for SE(2),
4x4 for SE(3)), scipy's matrix exponential / logarithm (slow: ~50 ms a call) and a
closed-form SE(2) logarithm written in this file and checked against logm,
never geogait's group maps.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import warnings

import numpy as np
import pytest
import scipy.linalg

from geogait.coverage.cost import CoverageError
from geogait.coverage import planner
from geogait.coverage.planner import MAX_WORDS, Plan, plan_word
from geogait.lie.groups import R1, SE3

RW = 1.0 / math.pi


# ---------------------------------------------------------------------------
# independent SE(2) / SE(3) helpers
# ---------------------------------------------------------------------------

def mat(p):
    """3x3 homogeneous matrix of a pose (x, y, theta)."""
    x, y, t = p
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def pose(m):
    return np.array([m[0, 2], m[1, 2], math.atan2(m[1, 0], m[0, 0])])


def twist_pose(vx, vy, w):
    """The pose exp of the body twist (vx, vy, w), via scipy's matrix exponential."""
    return pose(scipy.linalg.expm(np.array([[0.0, -w, vx], [w, 0.0, vy], [0.0, 0.0, 0.0]])))


def letter_mats(nets):
    ms = [mat(p) for p in nets]
    return ms + [np.linalg.inv(m) for m in ms]


def se2_dist_logm(goal_m, m):
    """sqrt(|v|^2 + (omega/pi)^2) from scipy's logm of goal^-1 m."""
    lg = np.real(scipy.linalg.logm(np.linalg.inv(goal_m) @ m))
    return math.sqrt(lg[0, 2] ** 2 + lg[1, 2] ** 2 + (lg[1, 0] * RW) ** 2)


def se2_dist_batch(goal_m, ms):
    """Closed-form left-invariant distances from goal to matrices (N, 3, 3)."""
    rel = np.linalg.inv(goal_m) @ ms
    th = np.arctan2(rel[:, 1, 0], rel[:, 0, 0])
    small = np.abs(th) < 1e-6
    ts = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th ** 2 / 6, np.sin(ts) / ts)            # V = [[a, -b], [b, a]]
    b = np.where(small, th / 2, (1.0 - np.cos(ts)) / ts)
    tx, ty = rel[:, 0, 2], rel[:, 1, 2]
    det = a * a + b * b
    vx, vy = (a * tx + b * ty) / det, (-b * tx + a * ty) / det           # V^-1 t
    return np.sqrt(vx ** 2 + vy ** 2 + (RW * th) ** 2)


def recompose(start_m, letters, mats):
    out, m = [], start_m
    for a in letters:
        m = m @ mats[a]
        out.append(m)
    return out


def brute_best(nets, start_m, goal_m, horizon):
    """Exhaustive best distance over all words of 1..horizon letters (and the empty word)."""
    mats = letter_mats(nets)
    words = [functools.reduce(np.matmul, (mats[a] for a in w), start_m)
             for l in range(1, horizon + 1) for w in itertools.product(range(len(mats)), repeat=l)]
    d = se2_dist_batch(goal_m, np.array(words))
    return min(float(d.min()), float(se2_dist_batch(goal_m, start_m[None])[0]))


def random_library(rng, k=3):
    return np.array([twist_pose(*rng.uniform(-0.3, 0.3, 2), rng.uniform(-1.0, 1.0)) for _ in range(k)])


#: Car-like library: forward 0.3 with a slight left turn, an arc left, an arc right (plus inverses).
CAR = np.array([twist_pose(0.3, 0.0, 0.1), twist_pose(0.3, 0.0, 1.0), twist_pose(0.3, 0.0, -1.0)])


# ---------------------------------------------------------------------------
# 1. optimality on short horizons
# ---------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("horizon", [2, 4])
def test_plan_at_least_as_good_as_best_single_word(horizon):
    """For goals within reach of one word, the plan is no worse than the exhaustive best word of
    <= H letters (brute force over itertools.product, 3x3 matrices), and hits word goals exactly."""
    rng = np.random.default_rng(10 + horizon)
    for _ in range(4):
        nets = random_library(rng)
        start = np.array([*rng.uniform(-2, 2, 2), rng.uniform(-math.pi, math.pi)])
        s_m, mats = mat(start), letter_mats(nets)
        word = rng.integers(0, 6, size=horizon)
        goals = [s_m @ functools.reduce(np.matmul, (mats[a] for a in word)),       # exactly a word
                 s_m @ mat([*rng.uniform(-0.5, 0.5, 2), rng.uniform(-math.pi, math.pi)]),
                 s_m @ mat([*rng.uniform(-0.5, 0.5, 2), rng.uniform(-math.pi, math.pi)])]
        for j, g_m in enumerate(goals):
            best = brute_best(nets, s_m, g_m, horizon)
            plan = plan_word(nets, pose(g_m), start=start, horizon=horizon, max_letters=200)
            got = se2_dist_batch(g_m, np.array(recompose(s_m, plan.letters, mats)[-1:] or [s_m]))[0]
            assert got <= best + 1e-9, (j, got, best, plan)
            assert plan.error <= best + 1e-9
            if j == 0:
                assert best < 1e-9 and plan.error < 1e-9, (best, plan)
                assert len(plan) <= horizon


@pytest.mark.slow
@pytest.mark.parametrize("chunk", [None, 37])
def test_converged_plan_is_a_local_optimum_of_the_look_ahead(chunk, monkeypatch):
    """A converged plan with horizon H ends where no word of <= H + 2 letters gets closer
    (the planner's final two-word look-ahead), checked by brute force from the reached pose;
    also when the look-ahead is scored in many small batches."""
    if chunk is not None:
        monkeypatch.setattr(planner, "_POLISH_CHUNK", chunk)
    rng = np.random.default_rng(7)
    mats = letter_mats(CAR)
    for _ in range(3):
        goal = np.array([*rng.uniform(-3, 3, 2), rng.uniform(-math.pi, math.pi)])
        plan = plan_word(CAR, goal, horizon=2)
        assert plan.converged
        assert brute_best(CAR, mat(plan.reached), mat(goal), 4) >= plan.error - 1e-9, plan


# ---------------------------------------------------------------------------
# 2. the letters produce the returned pose and error
# ---------------------------------------------------------------------------

def test_letters_recompose_to_reached_and_error_is_the_distance():
    rng = np.random.default_rng(2)
    start = np.array([0.4, -1.0, 2.5])
    goal = np.array([3.0, 2.0, -2.0])
    plan = plan_word(CAR, goal, start=start)
    assert isinstance(plan, Plan) and len(plan) > 10
    mats = letter_mats(CAR)
    ms = recompose(mat(start), plan.letters, mats)
    assert plan.poses.shape == (len(plan), 3)
    for m, p in zip(ms, plan.poses):
        np.testing.assert_allclose(mat(p), m, atol=1e-9)
    np.testing.assert_allclose(mat(plan.reached), ms[-1], atol=1e-9)
    np.testing.assert_allclose(plan.poses[-1], plan.reached)
    assert plan.error == pytest.approx(se2_dist_logm(mat(goal), ms[-1]), abs=1e-9)
    assert plan.error == pytest.approx(se2_dist_batch(mat(goal), ms[-1][None])[0], abs=1e-9)
    names = ["g1", "g2", "g3", "g1^-1", "g2^-1", "g3^-1"]
    assert plan.labels == tuple(names[a] for a in plan.letters)
    assert all(isinstance(a, int) and 0 <= a < 6 for a in plan.letters)
    assert plan.converged and "converged" in plan.message
    # the plan is immutable
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.error = 0.0
    with pytest.raises(ValueError):
        plan.reached[0] = 1.0
    # the closed-form log of this file agrees with scipy's logm (it is the brute force's yardstick)
    for _ in range(3):
        a, b = mat(rng.uniform(-3, 3, 3)), mat(rng.uniform(-3, 3, 3))
        assert se2_dist_batch(a, b[None])[0] == pytest.approx(se2_dist_logm(a, b), abs=1e-9)


def test_se3_plans_recompose_with_4x4_matrices():
    """On SE(3): a goal that is a word is hit exactly, and a nearby goal is approached; both plans
    recompose with 4x4 matrix products to the returned pose and error (scipy logm)."""
    rng = np.random.default_rng(3)

    def hat(v):
        w = v[3:]
        out = np.zeros((4, 4))
        out[:3, :3] = [[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]
        out[:3, 3] = v[:3]
        return out

    nets = np.array([scipy.linalg.expm(hat(rng.uniform(-0.4, 0.4, 6))) for _ in range(3)])
    mats = list(nets) + [np.linalg.inv(m) for m in nets]
    word_goal = mats[0] @ mats[4] @ mats[2]
    near_goal = word_goal @ scipy.linalg.expm(hat(rng.normal(0, 0.1, 6)))
    for goal, exact in ((word_goal, True), (near_goal, False)):
        plan = plan_word(nets, goal, group=SE3, horizon=3, max_letters=60)
        ms = recompose(np.eye(4), plan.letters, mats)
        reached = ms[-1] if ms else np.eye(4)
        np.testing.assert_allclose(plan.reached, reached, atol=1e-9)
        lg = np.real(scipy.linalg.logm(np.linalg.inv(goal) @ reached))
        d = math.sqrt(np.sum(lg[:3, 3] ** 2) + RW ** 2 * (lg[2, 1] ** 2 + lg[0, 2] ** 2 + lg[1, 0] ** 2))
        assert plan.error == pytest.approx(d, abs=1e-7)
        assert plan.poses.shape == (len(plan), 4, 4)
        if exact:
            assert plan.error < 1e-9 and len(plan) <= 3
        else:
            lg0 = np.real(scipy.linalg.logm(np.linalg.inv(goal)))
            d0 = math.sqrt(np.sum(lg0[:3, 3] ** 2) + RW ** 2 * (lg0[2, 1] ** 2 + lg0[0, 2] ** 2 + lg0[1, 0] ** 2))
            assert plan.error < 0.5 * d0


def test_translation_group_r1():
    """On the line: steps of +-0.3, +-0.7 reach every multiple of 0.1, so 2.05 is missed by 0.05."""
    plan = plan_word([[0.3], [0.7]], [2.05], group=R1, horizon=3)
    assert plan.error == pytest.approx(0.05, abs=1e-9)
    assert plan.reached[0] == pytest.approx(sum([0.3, 0.7, -0.3, -0.7][a] for a in plan.letters))


# ---------------------------------------------------------------------------
# 3. left invariance
# ---------------------------------------------------------------------------

#: Pure translations: they commute, so many words are equal group elements (ties up to rounding).
SLIDES = np.array([[0.3, 0.0, 0.0], [0.0, 0.25, 0.0], [0.2, -0.1, 0.0]])


@pytest.mark.slow
@pytest.mark.parametrize("nets, goal", [(CAR, [0.3, -0.4, 2.0]), (CAR, [2.5, 3.0, -1.0]),
                                        (CAR, [-4.0, 0.5, 3.0]), (SLIDES, [1.3, -0.6, 0.0]),
                                        (SLIDES, [-2.1, 1.7, 0.5])])
def test_left_invariance(nets, goal):
    """plan(s -> s G) has the same letters as plan(I -> G), for near and distant goals, also when
    words tie as group elements (commuting translations)."""
    rng = np.random.default_rng(4)
    base = plan_word(nets, goal)
    for _ in range(3):
        s = np.array([*rng.uniform(-5, 5, 2), rng.uniform(-math.pi, math.pi)])
        moved = plan_word(nets, pose(mat(s) @ mat(goal)), start=s)
        assert moved.letters == base.letters
        np.testing.assert_allclose(mat(moved.reached), mat(s) @ mat(base.reached), atol=1e-9)
        assert moved.error == pytest.approx(base.error, abs=1e-9)


# ---------------------------------------------------------------------------
# 4. distant goals
# ---------------------------------------------------------------------------

@pytest.mark.slow
def test_distant_goals_are_reached():
    """20 random goals 2-5 body lengths away with random heading, car-like library.

    Required: error < 0.3 for at least 18 of 20. Measured: 20 of 20, max error 0.033,
    median 0.025, 14-44 letters (see the planner's module docstring for 100-goal figures).
    """
    rng = np.random.default_rng(5)
    r, bearing, heading = rng.uniform(2, 5, 20), rng.uniform(-math.pi, math.pi, 20), rng.uniform(-math.pi, math.pi, 20)
    goals = np.stack([r * np.cos(bearing), r * np.sin(bearing), heading], axis=-1)
    errors = np.array([plan_word(CAR, g).error for g in goals])
    assert np.sum(errors < 0.3) >= 18, errors
    assert np.median(errors) < 0.1, errors


# ---------------------------------------------------------------------------
# 5. libraries that cannot reach the goal
# ---------------------------------------------------------------------------

def test_library_of_translations_cannot_rotate():
    nets = SLIDES
    start = np.array([0.5, 0.5, 0.7])
    goal = np.array([1.3, -0.6, 0.7 + 2.0])
    plan = plan_word(nets, goal, start=start)
    assert len(plan) > 0
    assert np.allclose(plan.poses[:, 2], 0.7)              # the heading never changes
    assert plan.error >= RW * 2.0 - 1e-12                    # at least the weighted rotation error
    assert plan.error < se2_dist_logm(mat(goal), mat(start))  # but the translation is fixed
    assert plan.error == pytest.approx(se2_dist_logm(mat(goal), mat(plan.reached)), abs=1e-9)
    assert plan.error < RW * 2.0 + 0.05


def test_scallop_library_stays_put():
    """Zero net motions: an empty plan, error d(start, goal), converged=True (nothing improves)."""
    start, goal = np.array([0.2, -0.3, 0.4]), np.array([1.0, 0.5, -0.3])
    plan = plan_word(np.zeros((2, 3)), goal, start=start)
    assert plan.letters == () and plan.labels == ()
    assert plan.poses.shape == (0, 3)
    np.testing.assert_array_equal(plan.reached, start)
    assert plan.error == pytest.approx(se2_dist_logm(mat(goal), mat(start)), abs=1e-9)
    assert plan.converged is True
    assert "cannot approach" in plan.message


@pytest.mark.slow
def test_budget_is_respected_and_reported():
    goal = np.array([4.0, -3.0, 1.0])
    d0 = se2_dist_batch(mat(goal), np.eye(3)[None])[0]
    plan = plan_word(CAR, goal, max_letters=5)
    assert len(plan) <= 5 and plan.converged is False
    assert "max_letters=5" in plan.message and plan.error < d0
    for budget in range(1, 30):  # a cut-off search returns its best prefix, never a worse pose
        plan = plan_word(CAR, goal, max_letters=budget)
        ms = [np.eye(3)] + recompose(np.eye(3), plan.letters, letter_mats(CAR))
        assert len(plan) <= budget and plan.error <= se2_dist_batch(mat(goal), np.array(ms)).min() + 1e-9
    empty = plan_word(CAR, goal, max_letters=0)
    assert empty.letters == () and empty.converged is False
    assert empty.error == pytest.approx(d0, abs=1e-9)


# ---------------------------------------------------------------------------
# 6. input validation
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, match", [
    (dict(nets=np.zeros((3, 2))), "nets"),
    (dict(nets=np.zeros(3)), r"nets must have shape \(K, 3\)"),
    (dict(nets=np.zeros((2, 3, 3))), r"nets must have shape \(K, 3\)"),
    (dict(nets=np.zeros((0, 3))), "K >= 1"),
    (dict(nets=np.array([[0.3, 0.0, np.nan], [0.0, 0.3, 0.0]])), "non-finite"),
    (dict(goal=np.array([1.0, 2.0])), "goal"),
    (dict(goal=np.zeros((2, 3))), r"goal must be one SE2 pose of shape \(3,\)"),
    (dict(goal=np.array([1.0, np.inf, 0.0])), "non-finite"),
    (dict(start=np.array([0.0, 0.0])), "start"),
    (dict(horizon=0), "horizon must be a positive integer.*got 0"),
    (dict(horizon=2.5), "horizon must be a positive integer.*got 2.5"),
    (dict(horizon=True), "horizon must be a positive integer"),
    (dict(horizon=9), "12,093,234 candidate words.*limit of 2,000,000.*smaller horizon"),
    (dict(max_letters=-1), "max_letters.*got -1"),
    (dict(rotation_weight=float("nan")), "rotation_weight.*got nan"),
])
def test_bad_inputs_raise_coverage_error(kwargs, match):
    args = dict(nets=CAR, goal=np.array([1.0, 1.0, 0.0]))
    args.update(kwargs)
    nets, goal = args.pop("nets"), args.pop("goal")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(CoverageError, match=match) as info:
            plan_word(nets, goal, **args)
    assert isinstance(info.value, ValueError)
    assert MAX_WORDS == 2_000_000
