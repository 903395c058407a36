"""Pooled phase-local fits over a run's trials, the step rules, and steps that can be undone (issue 12)."""

import numpy as np
import pytest

from geogait.errors import InputError
from geogait.models import StokesConnectionModel
from geogait.optimize.objectives import Efficiency
from geogait.optimize.optimizer import THESIS_RULE, CheckpointError, GaitOptimizer, RunMemory
from geogait.optimize.parametrize import EllipseBumps
from geogait.sources.runners import SimulatedTrialSource
from geogait.optimize.steps import natural_step, parameter_metric, trust_region_step, whitening
from geogait.systems import PurcellSwimmer
from geogait.optimize.trials import POOL_MIN_WEIGHT, gait_distance, pool_weights, pooled_models


@pytest.fixture(scope="module")
def swimmer_trials():
    """Three noisy 10-cycle trials of the 3-link swimmer: two of one gait, one of a far-away gait."""
    sw = PurcellSwimmer(3)
    par = EllipseBumps(2, 6)
    opt = GaitOptimizer(SimulatedTrialSource(sw), par, Efficiency(), iterations=1, cycles=10, progress=False)
    p = par.pack(a=[1.0, 1.0], phase=[0.0, 1.2])
    far = par.pack(a=[0.3, 0.3], phase=[0.0, 2.5])
    rng = np.random.default_rng(0)
    trials = [opt._trial(q, 0, rng, RunMemory()) for q in (p, p, far)]
    return opt, par, trials


# -- weighted local fits ----------------------------------------------------------

@pytest.mark.slow
def test_sample_weights_are_row_weights(swimmer_trials):
    """Weighted least squares: a sample of weight 2 is the same sample twice; equal weights change nothing."""
    _, _, trials = swimmer_trials
    tr = trials[0]
    f = tr.fitted
    T = tr.trajectory.t.size
    args = (f.phase, tr.trajectory.r, tr.trajectory.rdot, tr.trajectory.body_velocity, f.gait)
    plain = StokesConnectionModel().fit_arrays(*args)
    equal = StokesConnectionModel().fit_arrays(*args, sample_weight=np.full(T, 3.0))
    np.testing.assert_allclose(equal.beta_, plain.beta_, rtol=1e-8, atol=1e-12)
    w = np.ones(T)
    w[::3] = 2.0
    weighted = StokesConnectionModel().fit_arrays(*args, sample_weight=w)
    assert not np.allclose(weighted.beta_, plain.beta_)  # the weights did enter the fit
    # on the solver level (the neighbourhoods count samples, not weights): weight k = the row k times
    from geogait.models._local import solve_local

    rng = np.random.default_rng(1)
    X, Y = rng.standard_normal((40, 5)), rng.standard_normal((40, 2))
    wt = rng.integers(1, 4, size=40).astype(float)
    rep = np.repeat(np.arange(40), wt.astype(int))
    b_w, _, _ = solve_local(X, Y, weight=wt)
    b_r, _, _ = solve_local(X[rep], Y[rep])
    np.testing.assert_allclose(b_w, b_r, rtol=1e-10, atol=1e-12)
    with pytest.raises(InputError, match="sample_weight"):
        StokesConnectionModel().fit_arrays(*args, sample_weight=-w)


# -- pooling -------------------------------------------------------------------------

def test_pool_weights_follow_the_gait_distance(swimmer_trials):
    _, _, (a, b, far) = swimmer_trials
    assert gait_distance(a, a) == pytest.approx(0.0, abs=1e-12)
    # the same commanded gait: estimation noise apart (10 cycles each), less than one step (Z = 9.5)
    assert gait_distance(b, a) < 9.5
    assert gait_distance(far, a) > 30 * gait_distance(b, a)
    chosen = pool_weights([a, b, far], a, pool=5, scale=9.5)
    assert [t for t, _ in chosen] == [a, b]  # far is beyond exp(-3)
    assert chosen[0][1] == 1.0 and POOL_MIN_WEIGHT < chosen[1][1] <= 1.0
    assert chosen[1][1] == pytest.approx(np.exp(-gait_distance(b, a) / 19.0))
    assert pool_weights([a, b, far], a, pool=0, scale=9.5) == [(a, 1.0)]


def test_pooled_fit_is_the_fit_on_all_samples_in_the_base_phase(swimmer_trials):
    """Pooling = one weighted fit on every pooled sample, put in the base trial's phase through the commanded phase."""
    opt, _, (a, b, far) = swimmer_trials
    fitted, n, _, _ = pooled_models([a, b, far], a, pool=5, scale=9.5, ridge_fallback=1e-6)
    assert n == 2
    w = np.exp(-gait_distance(b, a) / 19.0)
    phase = np.concatenate([a.fitted.phase, b.fitted.phase + b.offset - a.offset])
    cat = lambda get: np.concatenate([get(a.trajectory), get(b.trajectory)])
    ref = StokesConnectionModel().fit_arrays(phase, cat(lambda t: t.r), cat(lambda t: t.rdot),
                                             cat(lambda t: t.body_velocity), a.fitted.gait,
                                             sample_weight=np.r_[np.ones(a.trajectory.t.size),
                                                                 np.full(b.trajectory.t.size, w)])
    np.testing.assert_allclose(fitted.connection.beta_, ref.beta_, rtol=1e-10, atol=1e-12)
    assert fitted.gait is a.fitted.gait  # the base's gait estimate defines the neighbourhoods
    # pooling two trials of one gait halves the residual noise of the template (the constant block)
    alone = a.fitted.connection
    phi = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    truth = PurcellSwimmer(3).body_velocity(a.fitted.gait(phi), a.fitted.gait.theta_dot(phi))
    err_alone = np.sqrt(np.mean((alone.template(phi) - truth) ** 2))
    err_pooled = np.sqrt(np.mean((fitted.connection.template(phi) - truth) ** 2))
    assert err_pooled < err_alone


# -- step rules ------------------------------------------------------------------------

def test_natural_step_solves_the_linear_subproblem():
    """max g^T dp s.t. dp^T M dp <= R: the value is sqrt(R g^T M^-1 g), and no feasible point does better."""
    rng = np.random.default_rng(2)
    A = rng.standard_normal((6, 6))
    M = A @ A.T + 0.1 * np.eye(6)
    g = rng.standard_normal(6)
    R = 2.5
    dp = natural_step(g, whitening(M), R)
    assert dp @ M @ dp == pytest.approx(R, rel=1e-9)
    assert g @ dp == pytest.approx(np.sqrt(R * g @ np.linalg.solve(M, g)), rel=1e-9)
    for _ in range(200):  # random feasible points on the boundary
        v = rng.standard_normal(6)
        v *= np.sqrt(R / (v @ M @ v))
        assert g @ v <= g @ dp + 1e-12


def test_trust_region_step_stops_at_an_interior_maximum_and_respects_the_region():
    rng = np.random.default_rng(3)
    H = np.diag([4.0, 1.0, 0.5])
    M = np.eye(3)

    def f(p):
        p = np.atleast_2d(p)
        return -0.5 * np.einsum("bi,ij,bj->b", p - star, H, p - star)

    grad = lambda p: -H @ (p - star)
    p0 = np.zeros(3)
    star = np.array([0.1, -0.2, 0.1])  # inside |dp|^2 <= 1
    dp, val = trust_region_step(f, grad, p0, float(f(p0)[0]), grad(p0), M, 1.0, iterations=30)
    assert dp @ dp <= 1.0 + 1e-12
    assert val > f(p0)[0]
    assert np.linalg.norm(dp - star) < 0.3 * np.linalg.norm(star)  # close to the model's maximum, not the boundary
    star = np.array([3.0, 0.0, 0.0]) + 0 * rng.standard_normal(3)  # outside: the step ends on the boundary
    dp, _ = trust_region_step(f, grad, p0, float(f(p0)[0]), grad(p0), M, 1.0)
    assert dp @ dp == pytest.approx(1.0, rel=1e-6)
    # a model with no gain anywhere along its gradient: no step
    dp, val = trust_region_step(lambda p: np.zeros(len(np.atleast_2d(p))), lambda p: np.zeros(3), p0, 0.0,
                                np.zeros(3), M, 1.0)
    assert not np.any(dp) and val == 0.0


def test_parameter_metric_is_the_mahalanobis_distance_of_a_small_step():
    from geogait.phase.gait import mahalanobis_distance
    from geogait.optimize.predict import model_phases
    from geogait.optimize.steps import shape_jacobian

    par = EllipseBumps(2, 6)
    p0 = par.pack(a=[1.0, 0.8], phase=[0.0, 1.0], u=np.full((2, 6), 0.05))
    psi = model_phases(64)
    rng = np.random.default_rng(4)
    L = rng.standard_normal((64, 2, 2)) * 0.1 + np.eye(2)
    prec = np.einsum("nij,nkj->nik", L, L)
    M = parameter_metric(shape_jacobian(lambda q: par.shapes(q, psi), p0, 1e-5), prec)
    dp = 1e-3 * rng.standard_normal(par.n_params)
    exact = mahalanobis_distance(par.shapes(p0 + dp, psi) - par.shapes(p0, psi), prec)
    assert dp @ M @ dp == pytest.approx(exact, rel=1e-2)


# -- the optimizer: rejection, the best gait, options ------------------------------------

class SabotagedSource:
    """A simulated robot whose ``bad``-th trial (1-based) draws ten times the power: it must measure worse."""

    def __init__(self, bad):
        self.inner, self.bad, self.n = SimulatedTrialSource(PurcellSwimmer(3)), bad, 0

    def run(self, gait, cycles, rng):
        self.n += 1
        traj = self.inner.run(gait, cycles, rng)
        if self.n == self.bad:
            from geogait.data.trajectory import Trajectory

            traj = Trajectory(traj.t, traj.r, traj.g, traj.cost_rate * 10.0, group=traj.group)
        return traj


@pytest.mark.slow
def test_a_worse_trial_is_rejected_and_the_next_step_restarts_from_the_incumbent():
    par = EllipseBumps(2, 6)
    opt = GaitOptimizer(SabotagedSource(bad=3), par, Efficiency(), iterations=4, cycles=10, progress=False)
    res = opt.run(par.reciprocal([0, 1], 1.0), seed=1)
    acc = [r.accepted for r in res.records]
    assert acc[2] is False and all(acc[:2])
    assert res.records[2].incumbent == 1  # the step after the sabotaged trial starts again from trial 2's gait
    np.testing.assert_array_equal(res.incumbents[3], res.params[1])
    assert res.records[2].radius < res.records[1].radius  # and it is shorter
    assert res.best_iteration != 2
    np.testing.assert_array_equal(res.x, res.params[res.best_iteration])
    assert res.best_objective == pytest.approx(np.max(res.measured_objective))
    assert res.best_se > 0
    np.testing.assert_array_equal(res.x_last, res.params[-1])
    # the thesis's rule keeps walking from the sabotaged trial
    thesis = GaitOptimizer(SabotagedSource(bad=3), par, Efficiency(), iterations=4, cycles=10, progress=False,
                           **THESIS_RULE)
    res_t = thesis.run(par.reciprocal([0, 1], 1.0), seed=1)
    assert all(r.accepted for r in res_t.records)
    assert [r.incumbent for r in res_t.records] == [0, 1, 2, 3]
    assert all(r.n_pooled == 1 for r in res_t.records)


@pytest.mark.slow
def test_pooling_grows_with_the_run_and_resume_needs_the_saved_trials(tmp_path):
    par = EllipseBumps(2, 6)
    ck = tmp_path / "ck.json"
    make = lambda it: GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, Efficiency(), iterations=it,
                                    cycles=10, progress=False, checkpoint=ck, threshold=2.0, initial_radius=1.0,
                                    max_radius=1.0)
    res = make(3).run(par.reciprocal([0, 1], 1.0), seed=2)
    assert res.records[0].n_pooled == 1 and max(r.n_pooled for r in res.records) >= 2
    assert len(list((tmp_path / "ck.json.trials").glob("*.npz"))) == 3
    again = make(4).run(par.reciprocal([0, 1], 1.0), seed=2, resume=True)
    assert again.nit == 4
    full = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, Efficiency(), iterations=4, cycles=10,
                         progress=False, threshold=2.0, initial_radius=1.0, max_radius=1.0).run(
        par.reciprocal([0, 1], 1.0), seed=2)
    np.testing.assert_array_equal(again.params, full.params)  # the pool survives the interruption
    for f in (tmp_path / "ck.json.trials").glob("*.npz"):
        f.unlink()
    with pytest.raises(CheckpointError, match="missing"):
        make(5).run(par.reciprocal([0, 1], 1.0), seed=2, resume=True)


@pytest.mark.parametrize("bad, match", [({"pool": -1}, "pool"), ({"pool": 1.5}, "pool"),
                                        ({"pool_scale": 0}, "pool_scale"), ({"step_rule": "newton"}, "step_rule")])
def test_option_validation(bad, match):
    with pytest.raises(InputError, match=match):
        GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), EllipseBumps(2, 4), **bad)


def test_run_memory_counts_rounds():
    m = RunMemory()
    assert m.add(np.zeros((1, 3)), ["t"], 0.5, 0.1) == 0
    assert m.add(np.ones((1, 3)), ["u"], 0.7, 0.1) == 1
    assert m.measured == [0.5, 0.7] and m.incumbent is None


# -- commanded and executed gaits -------------------------------------------------------------

@pytest.mark.slow
def test_candidates_are_evaluated_at_the_gait_the_servo_will_execute():
    """Behind a first-order servo (tau = 0.1 period) the learned map predicts a candidate's executed gait
    (the servo's noise-free periodic steady state, computed independently) far better than the command does."""
    from geogait.optimize.optimizer import GaitModel
    from geogait.systems import KinematicPlant, ServoPlant
    from geogait.systems.plants import servo_periodic_steady_state

    period = 2 * np.pi
    servo = ServoPlant(KinematicPlant(PurcellSwimmer(3)), time_constant=0.1 * period)
    par = EllipseBumps(2, 6)
    opt = GaitOptimizer(SimulatedTrialSource(servo), par, Efficiency(), iterations=1, cycles=10, progress=False)
    memory = RunMemory()
    p = par.pack(a=[1.0, 0.9], phase=[0.0, 1.3])
    trial = opt._trial(p, 0, np.random.default_rng(0), memory)
    model = GaitModel(trial.fitted, par, offset=trial.offset, command=(memory.command_map, trial.params))
    assert model.command is not None
    q = par.pack(a=[0.7, 1.1], phase=[0.2, 1.9], u=0.1 * np.random.default_rng(1).standard_normal((2, 6)))
    psi = model.phases
    truth = servo_periodic_steady_state(servo, par.shapes(q, psi), period)
    predicted = model.shapes(q)[0]
    err_map = np.sqrt(np.mean((predicted - truth) ** 2))
    err_cmd = np.sqrt(np.mean((par.shapes(q, psi) - truth) ** 2))
    assert err_map < 0.2 * err_cmd, (err_map, err_cmd)
    # the step's Mahalanobis distance is that of the executed change: a commanded change the servo
    # filters away (a fast bump) costs less than it would unfiltered
    fast = np.zeros(par.n_params)
    _, _, _, u = par.unpack(fast)
    fast = par.pack(u=np.tile([0.02, -0.02, 0.02, -0.02, 0.02, -0.02], (2, 1)))
    executed_change = model.shapes(p + fast)[0] - model.shapes(p)[0]
    commanded_change = par.shapes(p + fast, psi) - par.shapes(p, psi)
    assert np.sqrt(np.mean(executed_change ** 2)) < 0.8 * np.sqrt(np.mean(commanded_change ** 2))


@pytest.mark.slow
def test_an_ideal_plant_learns_the_identity_and_changes_nothing():
    from geogait.optimize.optimizer import GaitModel

    par = EllipseBumps(2, 6)
    opt = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, Efficiency(), iterations=1, cycles=10, progress=False)
    memory = RunMemory()
    p = par.pack(a=[1.0, 0.9], phase=[0.0, 1.3])
    trial = opt._trial(p, 0, np.random.default_rng(0), memory)
    assert memory.command_map.is_identity
    model = GaitModel(trial.fitted, par, offset=trial.offset, command=(memory.command_map, trial.params))
    assert model.command is None
    np.testing.assert_array_equal(model.shapes(p)[0], par.shapes(p, model.phases))


@pytest.mark.slow
def test_model_choice_is_made_on_the_trial_and_recorded():
    """model_choice=True: the connection is the candidate with the best held-out Gamma, named in the record."""
    par = EllipseBumps(2, 6)
    opt = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, Efficiency(), iterations=2, cycles=10,
                        progress=False, model_choice=True)
    res = opt.run(par.pack(a=[1.0, 0.9], phase=[0.0, 1.3]), seed=4)
    for rec in res.records:
        choice = rec.model
        assert choice["name"] in ("stokes", "quadratic")
        assert set(choice["scores"]) >= {"stokes", "quadratic"}
        best = max(choice["scores"].values())
        assert choice["scores"][choice["name"]] >= best - 3 * max(choice["score_se"].values())  # within the 1-SE rule
