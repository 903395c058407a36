"""Gaits for plants with passive joints: the SUDS prediction of a candidate's cycle, and the optimiser's use of it."""

import dataclasses

import numpy as np
import pytest

from geogait.experiments.suds_gaits import PERIOD, case_setup
from geogait.phase.gait import mahalanobis_distance
from geogait.data.measure import measure_cycles
from geogait.models import StokesConnectionModel, StokesMetricModel, SUDSModel
from geogait.optimize.objectives import Efficiency
from geogait.optimize.optimizer import SUDS_MODEL, GaitModel, GaitOptimizer
from geogait.optimize.oracle import passive_cycle_motion, passive_true_objective
from geogait.models.fitting import fit_models
from geogait.optimize.predict import model_phases, predict_suds_cycle
from geogait.sources.runners import SimulatedTrialSource
from geogait.systems import NoisyGaitDriver
from geogait.optimize.trials import TrialData, pooled_models

RIDGE = 1e-6


@pytest.fixture(scope="module")
def three_link():
    plant, par, p0 = case_setup("purcell3")
    driver = NoisyGaitDriver(par.gait(p0), period=PERIOD)
    rec = plant.run(*_sample(driver, 20, 0))
    return plant, par, p0, rec


def _sample(driver, cycles, seed):
    d = driver.sample(cycles, np.random.default_rng(seed))
    return d.t, d.r


def _fit(rec, exact: bool):
    """Models of one trial; ``exact`` fits the SUDS model to the plant's own velocities (no differentiation)."""
    traj = rec.trajectory()
    fm = fit_models(traj, connection=StokesConnectionModel(ridge=RIDGE), metric=StokesMetricModel(ridge=RIDGE),
                    models={SUDS_MODEL: SUDSModel(ridge=RIDGE)})
    if exact:
        y = np.concatenate([rec.body_velocity, rec.rdot[:, ~rec.actuated]], axis=1)
        suds = SUDSModel(ridge=RIDGE).fit_arrays(fm.phase, rec.r, rec.rdot, y, fm.gait,
                                                 actuated=np.flatnonzero(rec.actuated), group=fm.group)
        fm = dataclasses.replace(fm, extra={SUDS_MODEL: suds})
    return fm


@pytest.mark.slow
def test_suds_prediction_of_the_gait_run_matches_the_true_periodic_response(three_link):
    """On the gait it was fitted around, eq. 4.20 with the periodic passive solve reproduces the plant's steady
    state (the oracle's collocation of the true force balance): passive swing, net motion and cost."""
    plant, par, p0, rec = three_link
    fm = _fit(rec, exact=True)
    _, offset = fm.command_gait.aligned_to(par.gait(p0))
    psi = model_phases(128)
    pred, r, rdot = predict_suds_cycle(fm.extra[SUDS_MODEL], fm.metric, fm.gait, par.shapes(p0, psi),
                                       par.phase_derivative(p0, psi), period=fm.gait.period, phases=psi - offset)
    true_r, _ = plant.periodic_response(par.shapes(p0, psi), par.phase_derivative(p0, psi), PERIOD)
    swing = np.ptp(true_r[:, plant.passive])
    assert np.abs(r[:, plant.passive] - true_r[:, plant.passive]).max() < 0.05 * swing
    true = passive_cycle_motion(plant, par, p0, period=PERIOD)
    assert pred.net[0] == pytest.approx(true.net[0], rel=0.05)
    assert pred.cost == pytest.approx(true.length, rel=0.03)
    # the actuated part of the predicted shape is the candidate, its velocity the candidate's
    np.testing.assert_allclose(r[:, plant.actuated], par.shapes(p0, psi))
    np.testing.assert_allclose(rdot[:, plant.actuated], par.phase_derivative(p0, psi) * 2 * np.pi / fm.gait.period)


@pytest.mark.slow
def test_predicted_gradient_converges_to_the_true_plant_as_the_noise_shrinks():
    """A larger stroke swims more efficiently on the true plant. Fitted at a tenth of the driver's default
    noise (and the plant's own velocities), eq. 4.20 with the periodic passive solve predicts that change to
    within 15 %; the same fit at the default noise underpredicts it by about half (the local model is
    fitted across the noise cloud), and from differentiated velocities by more (see suds_gaits.STIFFNESS)."""
    plant, par, p0 = case_setup("purcell3")
    truth = passive_true_objective(plant, par, period=PERIOD)
    step = np.zeros_like(p0)
    step[-1] = 0.05  # the sine amplitude, 0.5 -> 0.55 rad
    true = truth(np.stack([p0, p0 + step]))
    assert true[1] > true[0]
    gains = {}
    for eta in (0.025, 0.0025):
        driver = NoisyGaitDriver(par.gait(p0), period=PERIOD, eta=eta)
        fm = _fit(plant.run(*_sample(driver, 30, 0)), exact=True)
        _, offset = fm.command_gait.aligned_to(par.gait(p0))
        pred = GaitModel(fm, par, offset=offset).predict(np.stack([p0, p0 + step]))
        predicted = Efficiency()(pred.net, pred.cost)
        gains[eta] = (predicted[1] - predicted[0]) / (true[1] - true[0])
    assert gains[0.0025] == pytest.approx(1.0, abs=0.15), gains
    assert abs(gains[0.0025] - 1.0) < abs(gains[0.025] - 1.0), gains


@pytest.mark.slow
def test_models_of_a_passive_plant_command_the_actuated_joints(three_link):
    plant, par, p0, rec = three_link
    fm = _fit(rec, exact=False)
    assert fm.actuated.tolist() == plant.actuated.tolist()
    assert fm.gait.shape_dim == 2 and fm.command_gait.shape_dim == 1
    model = GaitModel(fm, par)
    assert model.suds is fm.extra[SUDS_MODEL] and model.gait.shape_dim == 1
    psi = model_phases(16)
    np.testing.assert_allclose(model.gait.covariance_at(psi), fm.gait.covariance_at(psi)[:, 1:, 1:])


@pytest.mark.slow
def test_pooled_models_refit_the_suds_model_on_every_pooled_trial(three_link):
    """Pooling (geogait.optimize.trials) refits the extra models too: the pooled SUDS model is the weighted fit of the
    concatenated samples, recomputed here independently."""
    plant, par, p0, rec = three_link
    driver = NoisyGaitDriver(par.gait(p0), period=PERIOD)
    rec2 = plant.run(*_sample(driver, 10, 1))
    trials = []
    for r in (rec, rec2):
        fm = _fit(r, exact=False)
        _, off = fm.command_gait.aligned_to(par.gait(p0))
        m = measure_cycles(r.trajectory(), fm.phase + off)
        trials.append(TrialData(params=p0, trajectory=r.trajectory(), fitted=fm, offset=off, regularised=False,
                                nets=np.asarray(m.net), lengths=np.asarray(m.length)))
    fitted, n, _, _ = pooled_models(trials, trials[0], pool=5, scale=9.5, ridge_fallback=RIDGE)
    assert n == 2
    pooled = fitted.extra[SUDS_MODEL]
    base = trials[0]
    phase = np.concatenate([t.commanded_phase - base.offset for t in trials])
    r = np.concatenate([t.trajectory.r for t in trials])
    rdot = np.concatenate([t.trajectory.rdot for t in trials])
    y = np.concatenate([pooled.output_data(t.trajectory)[0] for t in trials])
    from geogait.optimize.trials import pool_weights

    w = np.concatenate([np.full(t.trajectory.t.size, wt) for t, wt in pool_weights(trials, base, pool=5, scale=9.5)])
    direct = SUDSModel(ridge=RIDGE).fit_arrays(phase, r, rdot, y, base.fitted.gait, actuated=[1],
                                              group=base.fitted.group, sample_weight=w)
    ph = model_phases(8)
    np.testing.assert_allclose(pooled.coefficients(ph).B, direct.coefficients(ph).B, rtol=1e-9, atol=1e-12)
    assert not np.allclose(pooled.coefficients(ph).B, base.fitted.extra[SUDS_MODEL].coefficients(ph).B)


@pytest.mark.slow
def test_optimiser_steps_within_the_actuated_joints_noise_and_predicts_what_it_measures():
    """Two iterations on the passive 3-link plant: the optimiser fits the SUDS model by itself, predicts the
    efficiency of the gait it ran close to what the trial measured, and its step's Mahalanobis distance,
    recomputed from the actuated joints' covariance, is the one it recorded."""
    plant, par, p0 = case_setup("purcell3")
    source = SimulatedTrialSource(plant, period=PERIOD)
    steps = []

    class Spy(GaitOptimizer):
        def _propose(self, P, models, radius, prev_steps, pooled=None):
            out = super()._propose(P, models, radius, prev_steps, pooled)
            steps.append((P[0].copy(), out[0][0].copy(), models[0]))
            return out

    opt = Spy(source, par, Efficiency(), iterations=2, cycles=12, progress=False)
    res = opt.run(p0, seed=4)
    rec0 = res.records[0]
    assert rec0["predicted_objective"] == pytest.approx(rec0["measured_objective"], rel=0.1)
    for (p, p_next, model), rec in zip(steps, res.records):
        assert model.suds is not None
        psi = model.phases
        d = par.shapes(p_next, psi) - par.shapes(p, psi)
        precision = np.linalg.inv(model.fitted.command_gait.covariance_at(psi - model.offset))
        assert mahalanobis_distance(d, precision) == pytest.approx(rec["mahalanobis_limit"], rel=1e-6)
        assert rec["mahalanobis_limit"] <= opt.threshold * rec["radius"] * (1 + opt.rtol)


@pytest.mark.slow
def test_suds_gaits_quick_experiment_is_consistent_with_its_oracle(tmp_path):
    """The quick size of experiments.suds_gaits: the oracle bounds every gait run (its true efficiency), the
    bounded oracle is below the unconstrained one, and what the noisy trials measured agrees with the true
    periodic steady state of the gaits run."""
    from geogait.experiments import run_experiment

    out = run_experiment("suds_gaits", "quick", out_dir=tmp_path)
    assert (tmp_path / "suds_gaits.png").stat().st_size > 0 and (tmp_path / "suds_gaits.json").exists()
    case = out["cases"]["purcell3"]
    oracle = case["oracle_efficiency"]
    assert case["bounded_oracle_efficiency"] <= oracle * (1 + 1e-9)
    assert case["start_efficiency"] < oracle
    for run in case["runs"]:
        true_run = np.asarray(run["true_run"], dtype=float)
        assert np.all(true_run <= oracle * (1 + 1e-6))
        np.testing.assert_allclose(run["measured"], true_run, rtol=0.15)  # 10-cycle trials: within ~5 %


@pytest.mark.slow
def test_a_suds_model_whose_passive_joints_do_not_settle_repeats_the_gait(monkeypatch):
    """When the fitted passive dynamics do not settle on the gait run (predict_suds_cycle gives NaN), no step
    is taken: the next trial repeats the gait (its data pool into the models), and the record says so."""
    import geogait.optimize.gradient as optimize  # GaitModel predicts through this module's predict_suds_cycle

    real = optimize.predict_suds_cycle

    def unsettled(*args, **kwargs):
        pred, r, rdot = real(*args, **kwargs)
        return type(pred)(body_velocity=pred.body_velocity * np.nan, cost_rate=pred.cost_rate * np.nan,
                          net=pred.net * np.nan, cost=pred.cost * np.nan), r, rdot

    monkeypatch.setattr(optimize, "predict_suds_cycle", unsettled)
    plant, par, p0 = case_setup("purcell3")
    opt = GaitOptimizer(SimulatedTrialSource(plant, period=PERIOD), par, Efficiency(), iterations=2, cycles=10,
                        progress=False)
    res = opt.run(p0, seed=1)
    np.testing.assert_array_equal(res.params[1], res.params[0])
    np.testing.assert_array_equal(res.params[2], res.params[0])
    assert np.all(np.isnan(res.predicted_objective)) and np.all(res.step_size == 0)
    assert res.records[1]["n_pooled"] == 2  # the repeated trial pooled with the first


def test_finite_rows_scores_only_the_candidates_with_finite_predictions():
    from geogait.optimize.objectives import as_library
    from geogait.optimize.optimizer import _finite_rows

    lib = as_library(Efficiency())
    nets = np.array([[[0.2, 0.0, 0.0]], [[np.nan, 0.0, 0.0]], [[0.1, 0.0, 0.0]]])
    costs = np.array([[2.0], [1.0], [np.nan]])
    out = _finite_rows(lib, nets, costs)
    assert out[0] == pytest.approx(0.1) and np.isnan(out[1]) and np.isnan(out[2])
