"""Coverage of gait libraries (issue 14): reduced words, the SE(2) closed form, goal designs, the chain-rule
gradient, joint locking, and a library optimisation that obeys the scallop theorem after locking."""


import numpy as np
import pytest

from geogait.coverage import (CoverageError, CoverageObjective, GoalSet, coverage_cost, custom_goals, goal_design,
                              grid_goals, hardware_grid_goals, lateral_goals, library_words, reduced_words,
                              wedge_goals)
from geogait.lie.groups import SE2, SE3
from geogait.optimize.optimizer import chain_gradient, finite_difference_gradient
from geogait.optimize.parametrize import BasePointBumps, EllipseBumps, drop_joint, largest_amplitude_joint
from geogait.systems import LockedJointSystem, PurcellSwimmer, gait_motion

from test_coverage import _brute_force, _random


def _se2_log_distance(G, W, w=1 / np.pi):
    """d(G, W) from the matrix form of SE(2), one pair at a time (independent of geogait's maps)."""
    def mat(g):
        c, s = np.cos(g[2]), np.sin(g[2])
        return np.array([[c, -s, g[0]], [s, c, g[1]], [0, 0, 1.0]])

    M = np.linalg.inv(mat(G)) @ mat(W)
    th = np.arctan2(M[1, 0], M[0, 0])
    t = M[:2, 2]
    if abs(th) < 1e-12:
        v = t
    else:  # V(th)^-1 t with V = (sin th / th) I + ((1 - cos th) / th) J
        V = np.array([[np.sin(th), -(1 - np.cos(th))], [1 - np.cos(th), np.sin(th)]]) / th
        v = np.linalg.solve(V, t)
    return float(np.sqrt(v @ v + (w * th) ** 2))


@pytest.mark.slow
def test_se2_closed_form_matches_brute_force_at_k4_with_three_gaits():
    """The issue's size (3 gaits, words of 4 letters: 1554) against plain loops, goals spanning +-pi."""
    rng = np.random.default_rng(11)
    for _ in range(2):
        nets = np.column_stack([rng.normal(scale=0.4, size=(3, 2)), rng.uniform(-2.5, 2.5, 3)])
        goals = np.column_stack([rng.uniform(-1, 1, (6, 2)), rng.uniform(-np.pi, np.pi, 6)])
        goals[0, 2] = np.pi  # half a turn exactly: the wrap of the angle difference
        w = rng.uniform(0.2, 2, 6)
        words = library_words(nets, 4)
        best = [min(_se2_log_distance(g, wd) for wd in words) for g in goals]
        expect = float(np.sum(w * best) / w.sum())
        assert coverage_cost(words, goals, w) == pytest.approx(expect, abs=1e-12)
        assert CoverageObjective(goals, w, n_gaits=3, k=4).cost(nets) == pytest.approx(expect, abs=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("group", [SE2, SE3], ids=["SE2", "SE3"])
def test_reduced_words_reach_exactly_as_close_as_all_words(group):
    rng = np.random.default_rng(5)
    nets = _random(group, rng, 3)
    goals = _random(group, rng, 9)
    for k in (1, 2, 3):
        full, red = library_words(nets, k, group), reduced_words(nets, k, group)
        assert red.shape[0] == (1 if k >= 2 else 0) + sum(6 * 5 ** (l - 1) for l in range(1, k + 1))
        assert coverage_cost(red, goals, None, group) == pytest.approx(coverage_cost(full, goals, None, group),
                                                                       abs=1e-12)
    if group is SE2:  # the objective (reduced words, closed form) against plain loops over all words
        words = library_words(nets, 3)
        expect = np.mean([min(_se2_log_distance(g, wd) for wd in words) for g in goals])
        assert CoverageObjective(goals, n_gaits=3, k=3).cost(nets) == pytest.approx(expect, abs=1e-12)
    else:  # logm is slow: a smaller library
        h = CoverageObjective(goals[:4], n_gaits=2, k=2, group=group).cost(nets[:2])
        assert h == pytest.approx(_brute_force(group, nets[:2], goals[:4], np.ones(4), 2), abs=1e-12)


def test_coverage_cost_batches_over_candidate_libraries():
    rng = np.random.default_rng(2)
    libs = np.stack([_random(SE2, rng, 2) for _ in range(4)])
    goals = grid_goals().goals
    obj = CoverageObjective(goals, n_gaits=2, k=3)
    np.testing.assert_allclose(obj.cost(libs), [obj.cost(lib) for lib in libs], rtol=0, atol=1e-15)


def test_goal_designs_of_the_thesis():
    g = grid_goals()
    assert len(g) == 125 and np.allclose(g.weights, 1)
    assert set(np.round(g.goals[:, 0], 12)) == {-1, -0.5, 0, 0.5, 1}
    assert set(np.round(g.goals[:, 2], 12)) == set(np.round([-np.pi, -np.pi / 2, 0, np.pi / 2, np.pi], 12))
    assert len({tuple(x) for x in g.goals}) == 125
    hw = hardware_grid_goals()
    assert len(hw) == 125 and np.max(np.abs(hw.goals[:, 2])) == pytest.approx(np.pi / 2)
    assert np.allclose(hw.goals[:, :2], g.goals[:, :2])
    wedge = wedge_goals()
    assert np.max(np.abs(wedge.goals[:, 2])) < np.pi / 4 and not np.any(np.all(wedge.goals == 0, axis=1))
    right = lateral_goals(side="right")
    assert np.all(right.goals[:, 1] < 0) and np.all(lateral_goals(side="left").goals[:, 1] > 0)
    assert goal_design("grid").name == "grid"
    back = GoalSet.from_dict(right.to_dict())
    np.testing.assert_array_equal(back.goals, right.goals)


@pytest.mark.parametrize("goals, weights, match", [
    ([[0, 0]], None, "goals"), ([[0, 0, np.nan]], None, "finite"), ([[0, 0, 1]], [-1], "weights"),
    ([[0, 0, 1], [1, 0, 0]], [0, 0], "weights"), ([], None, "goals"), ([[0, 0, 1]], ["a"], "weights")])
def test_custom_goals_are_checked(goals, weights, match):
    with pytest.raises(CoverageError, match=match):
        custom_goals(goals, weights)
    with pytest.raises(CoverageError, match="unknown goal design"):
        goal_design("everywhere")


@pytest.mark.slow
def test_chain_gradient_equals_the_direct_finite_difference_gradient():
    """Through the nets (2 dim + 2 library evaluations) = through the parameters (2P), on a smooth
    (soft-minimum) and on the hard-minimum coverage cost, for a nonlinear stand-in of a gait model."""
    rng = np.random.default_rng(1)
    P = 7
    A, b = rng.normal(size=(P, 3)) * 0.3, rng.normal(size=P)

    def predict(c):
        c = np.atleast_2d(c)
        xi = np.column_stack([np.sin(c @ A[:, 0]), c @ A[:, 1] + 0.1 * (c @ A[:, 0]) ** 2, np.tanh(c @ A[:, 2])])
        return SE2.exp(xi), 1 + (c @ b) ** 2

    nets = np.column_stack([rng.normal(scale=0.3, size=(3, 2)), rng.uniform(-1, 1, 3)])
    costs = np.ones(3)
    p = rng.normal(size=P)
    nets[1], costs[1] = predict(p)[0][0], predict(p)[1][0]
    for temperature in (0.05, None):
        obj = CoverageObjective(grid_goals().goals, n_gaits=3, k=3, temperature=temperature)

        def f(c):
            n, s = predict(c)
            N = np.broadcast_to(nets, (len(c), 3, 3)).copy()
            N[:, 1] = n
            C = np.broadcast_to(costs, (len(c), 3)).copy()
            C[:, 1] = s
            return obj(N, C)

        direct = finite_difference_gradient(f, p, 1e-5)
        chained = chain_gradient(obj, predict, nets, costs, 1, p, 1e-5)
        assert np.abs(direct).max() > 1e-3
        np.testing.assert_allclose(chained, direct, rtol=0, atol=1e-8 * np.abs(direct).max() + 1e-10)


def test_locked_joint_system_is_the_full_system_with_the_joint_held():
    full = PurcellSwimmer(5)
    locked = LockedJointSystem(full, 1, 0.4)
    rng = np.random.default_rng(0)
    r = rng.normal(scale=0.5, size=(6, 3))
    r_full = np.insert(r, 1, 0.4, axis=1)
    np.testing.assert_allclose(locked.connection(r), full.connection(r_full)[..., [0, 2, 3]], rtol=0, atol=0)
    np.testing.assert_allclose(locked.metric(r), full.metric(r_full)[..., [0, 2, 3], :][..., [0, 2, 3]],
                               rtol=0, atol=0)
    # a loop of the locked robot moves it as the full robot moves along the same loop with the joint held
    loop = lambda phi: np.column_stack([0.6 * np.sin(phi), 0.5 * np.cos(phi), 0.3 * np.sin(2 * phi)])
    held = lambda phi: np.insert(loop(phi), 1, 0.4, axis=1)
    np.testing.assert_allclose(gait_motion(locked, loop).net, gait_motion(full, held).net, atol=1e-14)


def test_a_locked_three_link_swimmer_cannot_move_scallop():
    """One joint left: every gait is reciprocal and nets no motion at any locked angle; the chord
    integration's residue falls at second order in the phase step (a real motion would not)."""
    for value in (0.0, 0.7, -1.2):
        one = LockedJointSystem(PurcellSwimmer(3), 0, value)
        gait = lambda phi: (0.2 + 0.8 * np.sin(phi) + 0.3 * np.cos(3 * phi))[:, None]
        coarse, fine = (np.max(np.abs(gait_motion(one, gait, n).net)) for n in (256, 1024))
        assert fine < 1e-6 and fine < coarse / 10
    with pytest.raises(ValueError, match="leaves none"):
        LockedJointSystem(LockedJointSystem(PurcellSwimmer(3), 0, 0.0), 0, 0.0)
    with pytest.raises(ValueError, match="joint"):
        LockedJointSystem(PurcellSwimmer(3), 2, 0.0)


@pytest.mark.parametrize("par", [BasePointBumps(4, 18, 3), EllipseBumps(4, 10)], ids=["base-point", "ellipse"])
def test_drop_joint_keeps_the_other_joints_and_the_base_point_value(par):
    rng = np.random.default_rng(3)
    p = rng.normal(size=(3, par.n_params))
    reduced, q, value = drop_joint(par, p, 2)
    phi = np.linspace(0, 2 * np.pi, 37)
    np.testing.assert_array_equal(reduced.shapes(q, phi), np.delete(par.shapes(p, phi), 2, axis=-1))
    assert value == par.shapes(p[0], np.zeros(1))[0, 2] and reduced.shape_dim == 3


def test_largest_amplitude_joint():
    par = BasePointBumps(3, 18, 3)
    lib = np.stack([par.pack(a=[0.5, 0.2, 0.1]), par.pack(a=[0.1, 0.1, 0.9]), par.pack(c=[0.3, 0, 0])])
    assert largest_amplitude_joint(par, lib) == 2  # 0.9 peak-to-peak 1.8 beats 0.5's 1.0
    assert largest_amplitude_joint(par, lib[:1]) == 0


@pytest.mark.slow
def test_figure_eight_trials_are_phased_with_the_fundamental():
    """A joint at twice the gait's frequency bent the largest-swing Phaser (6.9 or 59.8 cycles of 30);
    the spectra-checked candidates recover the 30 cycles."""
    from geogait.models.fitting import fit_models
    from geogait.sources.runners import SimulatedTrialSource

    src = SimulatedTrialSource(PurcellSwimmer(4), record_cost=False)
    gait = lambda phi: np.column_stack([np.sin(phi), 0.5 * np.sin(2 * phi), 0.2 * np.sin(2 * phi)])
    for seed in range(3):
        fitted = fit_models(src.run(gait, 30, np.random.default_rng(seed)))
        assert np.ptp(fitted.phase) / (2 * np.pi) == pytest.approx(30, abs=1.0)


@pytest.mark.slow
def test_library_optimisation_improves_coverage_and_the_locked_three_link_cannot_move(tmp_path):
    from geogait.coverage.study import optimize_library

    goals = grid_goals()
    res = optimize_library(PurcellSwimmer(3), goals, iterations=3, locked_iterations=2, cycles=12, seed=4,
                           out=tmp_path)
    before, after = res["before"], res["after"]
    no_motion = CoverageObjective(goals.goals, n_gaits=3, k=4).cost(np.zeros((3, 3)))
    assert before.h_true[0] == pytest.approx(no_motion, abs=1e-6)  # the sines are reciprocal: no motion
    assert before.h_best < no_motion - 0.05
    assert np.allclose(after.h_true, no_motion, atol=1e-4)  # one joint left: the scallop theorem
    assert res["locked_joint"] in (0, 1) and after.parametrization.shape_dim == 1
    again = optimize_library(PurcellSwimmer(3), goals, iterations=3, locked_iterations=2, cycles=12, seed=4,
                             out=tmp_path)  # resumes from the finished checkpoints: same numbers, no new trials
    np.testing.assert_array_equal(again["before"].h_measured, before.h_measured)
    np.testing.assert_array_equal(again["after"].params, after.params)


class _TwoGaitsOneTarget:
    """A coupled library objective: the two gaits' x motions should add up to 1 (each alone wants all of it)."""

    from geogait.optimize.objectives import LibraryObjective as _Base

    class Objective(_Base):
        name = kind = "sum_to_one"

        def __init__(self):
            super().__init__(2)

        def __call__(self, nets, costs):
            return -(nets[..., 0, 0] + nets[..., 1, 0] - 1.0) ** 2


class _LinearModel:
    """predict(c): net x = sum of the parameters, no y or theta."""

    class _Pred:
        def __init__(self, net):
            self.net, self.cost = net, np.ones(net.shape[0])

    def predict(self, c):
        c = np.atleast_2d(c)
        return self._Pred(np.column_stack([c.sum(axis=1), np.zeros(len(c)), np.zeros(len(c))]))


def test_a_coupled_library_takes_the_fraction_of_its_combined_step_the_model_prefers():
    """Each gait stepping alone to x = 1 overshoots together (x = 2); half of both steps is exact."""
    from geogait.optimize.optimizer import LIBRARY_FRACTIONS, GaitOptimizer

    opt = object.__new__(GaitOptimizer)  # only the library step is exercised
    opt.library = _TwoGaitsOneTarget.Objective()
    P = np.zeros((2, 2))
    P_next = np.array([[0.5, 0.5], [0.5, 0.5]])  # each gait alone: x = 1, the target
    models = [_LinearModel(), _LinearModel()]
    got, alphas, zs = opt._library_fraction(P, P_next, models, [1.0, 1.0], [9.5, 9.5])
    assert 0.5 in LIBRARY_FRACTIONS
    np.testing.assert_allclose(got, 0.5 * P_next)
    assert alphas == [0.5, 0.5] and zs == [4.75, 4.75]
    same, *_ = opt._library_fraction(P, 0.5 * P_next, models, [1.0, 1.0], [9.5, 9.5])
    np.testing.assert_array_equal(same, 0.5 * P_next)  # already right: the whole step


def test_simulated_trials_without_the_cost_channel():
    from geogait.sources.runners import SimulatedTrialSource
    from geogait.systems import purcell_x_extremal_gait

    with_cost = SimulatedTrialSource(PurcellSwimmer(3)).run(purcell_x_extremal_gait(), 8, np.random.default_rng(0))
    without = SimulatedTrialSource(PurcellSwimmer(3), record_cost=False).run(purcell_x_extremal_gait(), 8,
                                                                              np.random.default_rng(0))
    assert with_cost.cost_rate is not None and without.cost_rate is None
    np.testing.assert_array_equal(with_cost.r, without.r)  # the same trial, one channel fewer
    np.testing.assert_array_equal(with_cost.g, without.g)


@pytest.mark.slow
def test_a_failed_locked_stage_keeps_the_first_stage_when_asked(monkeypatch):
    import geogait.coverage.study as study
    from geogait.errors import GeogaitError

    real = study._stage

    def flaky(system, *args, **kwargs):
        if isinstance(system, LockedJointSystem):
            raise GeogaitError("a trial of the locked robot could not be phased")
        return real(system, *args, **kwargs)

    monkeypatch.setattr(study, "_stage", flaky)
    kw = dict(iterations=1, locked_iterations=1, cycles=10, seed=0)
    res = study.optimize_library(PurcellSwimmer(3), grid_goals(), keep_first_stage=True, **kw)
    assert res["after"] is None and "could not be phased" in res["after_error"]
    assert len(res["before"].h_true) == 1 and res["locked_joint"] in (0, 1)
    with pytest.raises(GeogaitError, match="could not be phased"):
        study.optimize_library(PurcellSwimmer(3), grid_goals(), **kw)
