"""geogait.models.estimator: GaitModelEstimator, FitOptions, Score, and the wrappers fit_models/score_models.

The estimator must be the same computation as fit_models (bit for bit), its scores the Gamma of
eq. 4.32 / §4.2.4 computed independently here, and exact channels (a simulator's own velocities)
must reach every model, the extra ones (SUDS, perturbed Stokes) included.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from geogait.errors import GeogaitError, InputError, NotFittedError, UnknownOptionError
from geogait.models import (PerturbedStokesModel, PhaseLocalModel, SUDSModel, StokesConnectionModel, gamma_abs,
                            gamma_rms)
from geogait.models.blocks import Constant
from geogait.models.estimator import GaitModelEstimator
from geogait.models.fit_options import FitOptions
from geogait.models.fitted import FittedModels
from geogait.models.fitting import fit_models, score_models
from geogait.models.scoring import Score
from geogait.models.validation import validate
from geogait.phase.choice import phaser_candidates
from geogait.phase.phaser import Phaser
from geogait.systems import NoisyGaitDriver, PurcellSwimmer, purcell_x_extremal_gait, simulate_gait
from geogait.systems.suds import SUDS_SYSTEMS


@pytest.fixture(scope="module")
def trials():
    """Two noisy 20-cycle trials of the 3-link swimmer (the simulations keep the exact velocities)."""
    rng = np.random.default_rng(5)
    sims = [simulate_gait(PurcellSwimmer(3), purcell_x_extremal_gait(), 20, rng) for _ in range(2)]
    return sims, [s.trajectory() for s in sims]


@pytest.fixture(scope="module")
def estimator(trials):
    return GaitModelEstimator().fit(trials[1][0])


def _same_model(a, b):
    return np.array_equal(a.beta_, b.beta_) and np.array_equal(a.series_.coef, b.series_.coef)


@pytest.mark.slow
def test_fit_models_is_the_estimator_bit_for_bit(trials, estimator):
    fitted = fit_models(trials[1][0])
    est = estimator.fitted_
    assert isinstance(est, FittedModels)
    assert np.array_equal(fitted.phase, est.phase)
    assert np.array_equal(fitted.gait.theta.coef, est.gait.theta.coef)
    assert _same_model(fitted.connection, est.connection)
    assert _same_model(fitted.metric, est.metric)


def test_score_is_gamma_of_the_training_phase_predictions(trials, estimator):
    train, test = trials[1]
    score = estimator.score(test)
    fm = estimator.fitted_
    phase = fm.phaser.phase(test.r[:, fm.channels])  # independent path: the training Phaser, by hand
    pred = fm.connection.predict(phase, test.r, test.rdot)
    base = fm.velocity_baseline.predict(phase)
    np.testing.assert_array_equal(score.gamma_abs, gamma_abs(pred, test.body_velocity, base))
    np.testing.assert_array_equal(score.gamma_rms, gamma_rms(pred, test.body_velocity, base))
    cost = fm.metric.predict(phase, test.r, test.rdot)[:, None]
    want = gamma_rms(cost, test.cost_rate[:, None], fm.cost_baseline.predict(phase)[:, None])[0]
    assert score.cost_gamma_rms == want
    assert score.gamma_rms.min() > 0.8  # the Stokes model of the viscous swimmer predicts well (fig. 2.4)
    # the wrapper gives the same Score, and the old dict keys still answer
    old = score_models(fm, test)
    assert isinstance(old, Score)
    np.testing.assert_array_equal(old["gamma_abs"], score.gamma_abs)
    assert old["cost_gamma_abs"] == score.cost_gamma_abs and old.get("nothing", 3) == 3
    np.testing.assert_array_equal(old["phase"], phase)
    names = [c.name for c in score.components]
    assert names == ["v_x", "v_y", "omega", "cost_rate"]
    assert score["omega"].gamma_abs == score.gamma_abs[2]
    with pytest.raises(KeyError):
        score["v_z"]


def test_predict_matches_the_fitted_models(trials, estimator):
    test = trials[1][1]
    pred = estimator.predict(test)
    xi, cost = estimator.fitted_.predict(test)
    np.testing.assert_array_equal(pred.body_velocity, xi)
    np.testing.assert_array_equal(pred.cost_rate, cost)
    assert pred.body_velocity.shape == (test.n_samples, 3)


def test_stokes_model_fits_a_trajectory_alone(trials, estimator):
    """StokesConnectionModel().fit(traj) estimates phase and gait as fit_models does: same coefficients."""
    model = StokesConnectionModel().fit(trials[1][0])
    assert _same_model(model, estimator.fitted_.connection)
    with pytest.raises(InputError, match="both phase and gait"):
        StokesConnectionModel().fit(trials[1][0], estimator.fitted_.phase)


@pytest.mark.slow
def test_exact_channels_reach_the_perturbed_extra_model(trials):
    sims, trajs = trials
    sim, traj = sims[0], trajs[0]
    exact = {"rdot": sim.rdot, "body_velocity": sim.body_velocity}
    est = GaitModelEstimator(models={"perturbed": PerturbedStokesModel()}).fit(traj, **exact)
    fm = est.fitted_
    # independent: the same model on the exact arrays, at the estimator's phase and gait
    want = PerturbedStokesModel().fit_arrays(fm.phase, traj.r, sim.rdot, sim.body_velocity, fm.gait,
                                             rddot=traj.rddot, output_names=["v_x", "v_y", "omega"])
    assert _same_model(fm.extra["perturbed"], want)
    # fit_models keeps fitting extra models on the trajectory's own channels
    own = fit_models(traj, models={"perturbed": PerturbedStokesModel()}, **exact).extra["perturbed"]
    assert not np.allclose(own.beta_, want.beta_)
    assert _same_model(own, PerturbedStokesModel().fit(traj, fm.phase, fm.gait))
    # the extra model is scored too, against the exact body velocity of the held-out trial
    score = est.score(trajs[1], rdot=sims[1].rdot, body_velocity=sims[1].body_velocity)
    assert [c.name for c in score.extra["perturbed"]] == ["perturbed.v_x", "perturbed.v_y", "perturbed.omega"]
    assert min(c.gamma_rms for c in score.extra["perturbed"]) > 0.9  # exact velocities: near-perfect on a Stokes body


@pytest.mark.slow
def test_exact_channels_reach_a_suds_model():
    case = SUDS_SYSTEMS["linear-passive"]()
    rec = NoisyGaitDriver(case.actuated_gait, period=2.0, eta=0.025).sample(16, np.random.default_rng(2))
    record = case.plant.run(rec.t, rec.r)
    traj = dataclasses.replace(record.trajectory(), cost_rate=None)
    constant = PhaseLocalModel([Constant()], outputs="body_velocity")  # the connection slot: phase-only
    est = GaitModelEstimator(connection=constant, models={"suds": SUDSModel()})
    est.fit(traj, rdot=record.rdot, body_velocity=record.body_velocity)
    fm = est.fitted_
    passive = traj.passive_mask
    y = np.concatenate([record.body_velocity, record.rdot[:, passive]], axis=1)
    want = SUDSModel().fit_arrays(fm.phase, traj.r, record.rdot, y, fm.gait,
                                  actuated=np.flatnonzero(traj.actuated_mask), group=traj.group)
    assert _same_model(fm.extra["suds"], want)
    own = SUDSModel().fit(traj, fm.phase, fm.gait)  # the differentiated channels give another fit
    assert not np.allclose(own.beta_, want.beta_)


def test_fit_options_round_trip_and_refusals():
    opts = FitOptions(order=6, min_cycles=4.0, period=2.0)
    assert FitOptions.from_dict(opts.to_dict()) == opts
    assert opts.gait_kwargs() == {"order": 6, "n_bins": 32, "cov_order": 2, "period": 2.0, "bandwidth": 4.0,
                                  "floor": 1e-3, "differentiation": "central"}
    with pytest.raises(UnknownOptionError, match="did you mean 'order'"):
        FitOptions.from_dict({"ordr": 6})
    with pytest.raises(InputError, match="order"):
        FitOptions(order=0)
    with pytest.raises(InputError, match="period"):
        FitOptions(period=-1.0)
    with pytest.raises(UnknownOptionError):
        fit_models(None, gait_options={"ordr": 6})
    with pytest.raises(InputError, match="not both"):
        fit_models(None, options=FitOptions(), min_cycles=3)
    with pytest.raises(GeogaitError):
        GaitModelEstimator(options={"bandwith": 3})
    assert "order=6" in opts.summary()


def test_fit_options_are_the_gait_options(trials):
    traj = trials[1][0]
    a = fit_models(traj, gait_options={"order": 6})
    b = GaitModelEstimator(options=FitOptions(order=6)).fit(traj).fitted_
    assert a.gait.order == 6
    np.testing.assert_array_equal(a.gait.theta.coef, b.gait.theta.coef)
    assert _same_model(a.connection, b.connection)


def test_section_joint_is_a_joint_of_the_trajectory(trials):
    traj = trials[1][0]
    channels = next(iter(phaser_candidates(traj.r)))[1]
    joint = int(channels[-1])
    by_joint = GaitModelEstimator(options=FitOptions(section_joint=joint)).fit(traj).fitted_
    by_index = fit_models(traj, phaser=Phaser(section_channel=joint))  # a joint index, like section_joint
    np.testing.assert_array_equal(by_joint.phase, by_index.phase)
    with pytest.raises(InputError, match="oscillat"):
        GaitModelEstimator(options=FitOptions(section_joint=7)).fit(traj)


def test_short_reprs_and_summaries(trials, estimator):
    fm = estimator.fitted_
    score = estimator.score(trials[1][1])
    for obj in (fm, fm.gait, score, estimator, estimator.predict(trials[1][1])):
        text = repr(obj)
        assert 1 <= len(text.splitlines()) <= 8 and len(text) < 800, text
        assert obj.summary() in text
    assert f"{fm.gait.period:.4g}" in repr(fm.gait)
    assert "not fitted" in repr(GaitModelEstimator())


def test_not_fitted_and_bad_models():
    with pytest.raises(NotFittedError):
        GaitModelEstimator().score(None)
    with pytest.raises(GeogaitError, match="outputs"):
        GaitModelEstimator(connection=StokesConnectionModel(outputs="cost_rate"))
    with pytest.raises(GeogaitError, match="PhaseLocalModel"):
        GaitModelEstimator(models={"x": object()})


@pytest.mark.slow
def test_validation_scores_through_the_scoring_module(trials):
    val = validate(trials[1][0], scheme="kfold", folds=3)
    s = val.score
    np.testing.assert_array_equal(s.gamma_abs, val.gamma_abs)
    m = val.scored
    np.testing.assert_array_equal(val.gamma_rms, gamma_rms(val.prediction[m], val.truth[m], val.baseline[m]))
    assert s.n_scored == int(m.sum()) and "Validation" in repr(val)


def test_exact_channels_of_the_wrong_shape_are_refused_by_name(trials):
    """rdot= / body_velocity= with the wrong number of rows (or columns) name the expected shape; they used to
    raise a raw IndexError from the pooled boolean mask (or a GaitError about phase samples)."""
    trial = trials[1][0]
    T, n = trial.r.shape
    d = trial.body_velocity.shape[1]
    bad = [({"rdot": trial.rdot[:-3]}, rf"rdot must have the shape \({T}, {n}\)"),
           ({"rdot": trial.rdot[:, :1]}, rf"rdot must have the shape \({T}, {n}\)"),
           ({"rdot": trial.rdot.ravel()}, rf"rdot must have the shape \({T}, {n}\)"),
           ({"body_velocity": trial.body_velocity[:-3]}, rf"body_velocity must have the shape \({T}, {d}\)"),
           ({"body_velocity": trial.body_velocity[:, :2]}, rf"body_velocity must have the shape \({T}, {d}\)")]
    for kwargs, message in bad:
        with pytest.raises(InputError, match=message):
            GaitModelEstimator().fit(trial, **kwargs)
        with pytest.raises(InputError, match=message):
            fit_models(trial, **kwargs)


def test_unknown_keywords_are_refused_before_any_work(trials, estimator):
    """The constructor, fit, predict, score and fit_models refuse a misspelt keyword with UnknownOptionError
    (a GeogaitError naming the closest keyword), not a bare TypeError, fitted or not."""
    trial = trials[1][0]
    calls = [(lambda: GaitModelEstimator(phasor=None), "phasor", "phaser"),
             (lambda: GaitModelEstimator().fit(trial, body_velocities=None), "body_velocities", "body_velocity"),
             (lambda: GaitModelEstimator().predict(trial, r_dot=None), "r_dot", "rdot"),
             (lambda: estimator.predict(trial, r_dot=None), "r_dot", "rdot"),
             (lambda: GaitModelEstimator().score(trial, bodyvelocity=None), "bodyvelocity", "body_velocity"),
             (lambda: estimator.score(trial, bodyvelocity=None), "bodyvelocity", "body_velocity"),
             (lambda: fit_models(trial, min_cycle=5), "min_cycle", "min_cycles")]
    for call, name, close in calls:
        with pytest.raises(UnknownOptionError, match=rf"'{name}' \(did you mean '{close}'\?\)"):
            call()
