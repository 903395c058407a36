"""Gait optimisation: prediction of candidates, objectives, gradient, step size, the loop, the oracle."""

import json

import numpy as np
import pytest

from geogait.errors import InputError, UnknownOptionError

from geogait.optimize.objectives import (
    CustomObjective,
    Efficiency,
    PenalizedDisplacement,
    StraightEfficiency,
    forward_objective,
    snake_objective,
)
from geogait.optimize.optimizer import GaitOptimizer, ModelObjective, finite_difference_gradient, mahalanobis_step
from geogait.optimize.oracle import optimize_oracle, true_objective
from geogait.optimize.parametrize import EllipseBumps
from geogait.models.fitting import fit_models
from geogait.optimize.predict import model_phases, predict_cycle
from geogait.sources.runners import SimulatedTrialSource
from geogait.systems import PurcellSwimmer, cycle_motion, gait_motion, purcell_x_extremal_gait


class TrueModel:
    """The simulator's own connection and power behind the models' predict() interface."""

    def __init__(self, system, kind):
        self.system, self.kind = system, kind

    def predict(self, phase, r, rdot):
        if self.kind == "connection":
            return self.system.body_velocity(r, rdot)
        return self.system.power(r, rdot)


def test_predict_cycle_with_true_fields_matches_exact_reconstruction():
    sw = PurcellSwimmer(4)
    par = EllipseBumps(3, 6)
    rng = np.random.default_rng(0)
    p = par.pack(a=[0.7, 0.5, 0.6], phase=[0, 1, 2], u=0.1 * rng.standard_normal((3, 6)))
    p = np.stack([p, 0.8 * p])  # two candidates at once
    phi = model_phases(2048)
    pred = predict_cycle(TrueModel(sw, "connection"), TrueModel(sw, "metric"), par.shapes(p, phi),
                         par.phase_derivative(p, phi), period=3.0)
    exact = cycle_motion(sw, par.shapes(p, phi))
    np.testing.assert_allclose(pred.net, exact.net, atol=2e-6)
    np.testing.assert_allclose(pred.cost, exact.length, rtol=1e-5)  # pacing-independent: any period


def test_objectives():
    net = np.array([[0.3, 0.1, 0.2], [0.1, 0.0, 0.0]])
    cost = np.array([2.0, 0.5])
    np.testing.assert_allclose(Efficiency()(net, cost), [0.15, 0.2])
    np.testing.assert_allclose(forward_objective()(net, cost), [0.3 - 0.01 - 0.04, 0.1])
    np.testing.assert_allclose(snake_objective(0.5)(net, cost), [0.3 - 2 * np.pi * 0.04, 0.1])
    np.testing.assert_allclose(CustomObjective(lambda n, c: n[..., 2] / c)(net, cost), [0.1, 0.0])
    np.testing.assert_allclose(StraightEfficiency(10)(net, cost), [0.15 - 10 * 0.05, 0.2])
    with pytest.raises(ValueError, match="weight"):
        StraightEfficiency(-1)
    with pytest.raises(ValueError, match="w_y"):
        PenalizedDisplacement(w_y=-1)
    with pytest.raises(TypeError, match="callable"):
        CustomObjective(3)


@pytest.mark.parametrize("n_links,shifted", [(3, False), (3, True), pytest.param(9, False, marks=pytest.mark.slow)])
def test_model_gradient_agrees_with_true_gradient(n_links, shifted):
    """Gradient through a model from a low-noise trial vs finite differences on the simulator.

    The shifted 3-link gait puts Phaser's zero phase ~1 rad away from the commanded one, so a
    wrong sign of the commanded-vs-estimated offset would be caught.
    """
    sw = PurcellSwimmer(n_links)
    par = EllipseBumps(n_links - 1, 30)
    if n_links == 3:
        p = par.pack(a=[0.8, 0.8], phase=[1.0, 2.2], c=[0.2, -0.1]) if shifted else par.pack(a=[0.8, 0.8], phase=[0, 1.2])
    else:
        p = par.pack(a=np.full(8, 0.4), phase=2 * np.pi * np.arange(8) * 0.7 / 8)
    g_true = finite_difference_gradient(true_objective(sw, par), p, 1e-5)
    trial = SimulatedTrialSource(sw, eta=0.005).run(par.gait(p), 30, np.random.default_rng(0))
    fitted = fit_models(trial)
    _, offset = fitted.gait.aligned_to(par.gait(p))
    model = ModelObjective(fitted, par, Efficiency(), offset=offset)
    g = finite_difference_gradient(model, p)
    cosine = g @ g_true / (np.linalg.norm(g) * np.linalg.norm(g_true))
    assert cosine >= 0.9
    true = true_objective(sw, par)(p[None])[0]
    assert abs(model(p[None])[0] - true) < 0.05 * abs(true)
    if shifted:
        assert abs(offset) > 0.5


class IsotropicGait:
    def __init__(self, n, variance):
        self.n, self.variance = n, variance

    def covariance_at(self, phi):
        return np.broadcast_to(self.variance * np.eye(self.n), np.shape(phi) + (self.n, self.n))


def test_mahalanobis_step_hits_threshold():
    par = EllipseBumps(2, 8)
    p0 = par.pack(a=[0.5, 0.5], phase=[0, 1])
    rng = np.random.default_rng(1)
    d = rng.standard_normal(par.n_params)
    d[4:6] = 0  # no ellipse-phase component: shapes are linear in the step
    gait = IsotropicGait(2, 0.01)
    alpha, z = mahalanobis_step(par, p0, d, gait, threshold=9.5, rtol=0.05)
    assert abs(z / 9.5 - 1) <= 0.05
    # independent: Z is quadratic in alpha for a linear family, Z(alpha) = alpha^2 mean|dr|^2 / var
    phi = model_phases(128)
    dr = par.shapes(p0 + d, phi) - par.shapes(p0, phi)
    z_direct = alpha**2 * np.mean(np.sum(dr**2, axis=-1)) / 0.01
    assert z == pytest.approx(z_direct, rel=1e-9)
    # a noisier trial vouches for a longer step: alpha scales with the noise's standard deviation
    alpha4, _ = mahalanobis_step(par, p0, d, IsotropicGait(2, 0.04), threshold=9.5, rtol=0.001)
    alpha1, _ = mahalanobis_step(par, p0, d, gait, threshold=9.5, rtol=0.001)
    assert alpha4 / alpha1 == pytest.approx(2.0, rel=0.01)
    assert mahalanobis_step(par, p0, np.zeros(par.n_params), gait) == (0.0, 0.0)


def _optimizer(tmp_path, iterations, name="ck.json", **kw):
    sw = PurcellSwimmer(3)
    par = EllipseBumps(2, 10)
    return GaitOptimizer(SimulatedTrialSource(sw), par, Efficiency(), iterations=iterations, cycles=10,
                         checkpoint=tmp_path / name, progress=False, **kw), par


@pytest.mark.slow
def test_resume_gives_the_same_result(tmp_path):
    full, par = _optimizer(tmp_path, 3, "full.json")
    p0 = par.reciprocal([0, 1], 1.0)
    a = full.run(p0, seed=5)

    class Interrupt(Exception):
        pass

    def stop_after_first(k, record):
        if k == 0:
            raise Interrupt

    first, _ = _optimizer(tmp_path, 3, "part.json", callback=stop_after_first)
    with pytest.raises(Interrupt):
        first.run(p0, seed=5)
    saved = json.loads((tmp_path / "part.json").read_text())
    assert len(saved["history"]["records"]) == 1  # the completed iteration survived
    rest, _ = _optimizer(tmp_path, 3, "part.json")
    b = rest.run(p0, seed=999, resume=True)  # the seed is ignored: the saved random state is used
    np.testing.assert_array_equal(a.params, b.params)
    np.testing.assert_array_equal(a.measured_objective, b.measured_objective)
    assert b.nit == 3 and b.cycles_used[-1] == pytest.approx(a.cycles_used[-1])


@pytest.mark.slow
def test_optimizer_climbs_from_a_reciprocal_gait(tmp_path):
    """8 trials take the 3-link swimmer from a reciprocal stroke (no motion) to a gait better
    than 85 % of the best scaled copy of the thesis's x-extremal gait."""
    opt, par = _optimizer(tmp_path, 8)
    res = opt.run(par.reciprocal([0, 1], 1.0), seed=2)
    f = true_objective(PurcellSwimmer(3), par)
    eff = f(res.params)
    assert abs(eff[0]) < 1e-6  # scallop theorem: the reciprocal start goes nowhere
    best_scaled = max(gait_motion(PurcellSwimmer(3), purcell_x_extremal_gait(s)).efficiency
                      for s in np.linspace(0.4, 1.0, 13))
    assert eff[-1] > 0.85 * best_scaled
    # the model's predictions (at the incumbent) track what the accepted trials measured there
    acc = np.array([r.accepted for r in res.records])
    assert np.all(np.abs(res.predicted_objective[2:] - res.measured_objective[2:])[acc[2:]] < 0.02)


@pytest.mark.slow
def test_oracle_finds_a_straight_gait_better_than_random_ones():
    sw = PurcellSwimmer(3)
    par = EllipseBumps(2, 0)  # ellipses only: 6 parameters
    start = par.pack(a=[1.0, 1.0], phase=[np.pi / 2 + 0.9, np.pi / 2 - 0.9])
    best = optimize_oracle(sw, par, [start], maxiter=200, straight=True)
    free = optimize_oracle(sw, par, [start, best.x], maxiter=200)
    assert free.objective_value >= best.objective_value  # the constraint can only cost efficiency
    f = true_objective(sw, par)
    rng = np.random.default_rng(0)
    random = rng.uniform([-0.3, -0.3, 0.2, 0.2, -3, -3], [0.3, 0.3, 1.5, 1.5, 3, 3], (200, 6))
    straight = np.abs(cycle_motion(sw, par.shapes(random, model_phases(128))).net[:, 2]) < 0.05
    assert best.objective_value > f(random[straight]).max()
    assert abs(best.net[2]) < 0.02 and abs(best.net[1]) < 0.02


def test_the_servo_oracle_refuses_an_option_it_would_forward():
    """The servo functions forward only servo_executed_shapes's keywords; any other is refused first."""
    from geogait.optimize.oracle import optimize_servo_oracle, servo_cycle_motion, servo_true_objective
    from geogait.systems import KinematicPlant, ServoPlant

    par = EllipseBumps(2, 0)
    servo = ServoPlant(KinematicPlant(PurcellSwimmer(3)), time_constant=0.1, max_rate=20.0)
    p = par.pack(a=[0.8, 0.8], phase=[0.0, 1.3])
    with pytest.raises(UnknownOptionError, match="servo_cycle_motion.*'substep' \\(did you mean 'substeps'"):
        servo_cycle_motion(servo, par, p, substep=1)
    with pytest.raises(UnknownOptionError, match="servo_true_objective.*periode"):
        servo_true_objective(servo, par, periode=1.0)
    with pytest.raises(UnknownOptionError, match="optimize_servo_oracle.*samples_per_cycle"):
        optimize_servo_oracle(servo, par, p, samples=64)
    assert np.isfinite(servo_true_objective(servo, par, samples_per_cycle=32, substeps=1)(p[None])).all()


def test_optimizer_validation(tmp_path):
    par = EllipseBumps(2, 4)
    with pytest.raises(TypeError, match="run"):
        GaitOptimizer(object(), par)
    with pytest.raises(ValueError, match="iterations"):
        GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, iterations=0)
    with pytest.raises(ValueError, match="parameters"):
        GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, progress=False).run(np.zeros(3), seed=0)
    with pytest.raises(ValueError, match="too few"):
        GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, cycles=3)
    with pytest.raises(ValueError, match="not both"):
        GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par).run(par.reciprocal([0, 1]), seed=0,
                                                                         rng=np.random.default_rng(0))


def test_adaptive_radius_follows_the_trust_region_rule(tmp_path):
    from geogait.optimize.optimizer import RADIUS_GROW, RADIUS_SHRINK

    opt, _ = _optimizer(tmp_path, 3, max_radius=2.0)
    prev = lambda radius: {"measured_objective": 0.10, "predicted_objective": 0.10, "predicted_next": 0.11,
                           "radius": radius}
    assert opt._radius(None, 0.1) == opt.initial_radius
    # the previous step predicted a gain of 0.01; this trial realised 0.0005 (rho 0.05): shrink
    assert opt._radius(prev(0.5), 0.1005) == pytest.approx(0.5 / RADIUS_SHRINK)
    # realised 0.009 (rho 0.9): grow, capped at max_radius
    assert opt._radius(prev(0.25), 0.109) == pytest.approx(0.25 * RADIUS_GROW)
    assert opt._radius(prev(2.0), 0.109) == pytest.approx(2.0)
    # in between (rho 0.2): unchanged
    assert opt._radius(prev(0.5), 0.102) == pytest.approx(0.5)
    # a step judged against the incumbent it came from, not the trial before (a rejected one)
    assert opt._radius(prev(0.5), 0.1085, reference=(0.108, 0.0)) == pytest.approx(0.5 / RADIUS_SHRINK)
    fixed, _ = _optimizer(tmp_path, 3, adaptive=False)
    assert fixed._radius(prev(1.0), 0.05) == 1.0


def test_noise_aware_radius_judges_steps_against_the_trials_noise(tmp_path):
    opt, _ = _optimizer(tmp_path, 3)
    classic, _ = _optimizer(tmp_path, 3, noise_aware=False)
    prev = {"measured_objective": 0.10, "measured_se": 0.003, "predicted_objective": 0.10,
            "predicted_next": 0.101, "radius": 0.5}
    # a predicted gain of 0.001 under noise sigma ~0.004: the trial cannot judge it, so the radius grows
    # whatever was measured, unless the shortfall is significant (> 2 sigma)
    from geogait.optimize.optimizer import RADIUS_GROW, RADIUS_SHRINK

    assert opt._radius(prev, 0.098, 0.003) == pytest.approx(0.5 * RADIUS_GROW)
    assert classic._radius(prev, 0.098, 0.003) == pytest.approx(0.5 / RADIUS_SHRINK)
    assert opt._radius(prev, 0.09, 0.003) == pytest.approx(0.5 / RADIUS_SHRINK)  # 0.011 short: 2.6 sigma
    # a gain the trial can measure is judged by the classic rule
    big = dict(prev, predicted_next=0.13)
    assert opt._radius(big, 0.101, 0.003) == pytest.approx(0.5 / RADIUS_SHRINK)
    assert opt._radius(big, 0.126, 0.003) == pytest.approx(0.5 * RADIUS_GROW)


@pytest.mark.slow
def test_batch_standard_error_matches_the_spread_of_trial_means():
    """Over many simulated trials of independent cycles, the batch-means SE matches the scatter of the means."""
    from geogait.optimize.optimizer import _batch_standard_error

    rng = np.random.default_rng(1)
    obj = forward_objective()
    sd, k = 0.02, 30
    se, means = [], []
    for _ in range(400):
        net = np.column_stack([0.1 + sd * rng.standard_normal(k), np.zeros(k), np.zeros(k)])
        se.append(_batch_standard_error(obj, net, np.ones(k)))
        means.append(float(obj(net.mean(0), 1.0)))
    assert np.sqrt(np.mean(np.square(se))) == pytest.approx(np.std(means), rel=0.15)
    assert np.std(means) == pytest.approx(sd / np.sqrt(k), rel=0.15)
    assert _batch_standard_error(obj, net[:3], np.ones(3)) == 0.0


@pytest.mark.slow
def test_radius_of_each_step_reflects_the_trial_just_run(tmp_path):
    """In a run, record k's radius is judged by trial k's measurement of the step of record k-1."""
    opt, par = _optimizer(tmp_path, 4, reject=False)
    res = opt.run(par.reciprocal([0, 1], 1.0), seed=3)
    recs = res.records
    assert recs[0]["radius"] == opt.initial_radius
    for prev, rec in zip(recs, recs[1:]):
        assert rec["radius"] == pytest.approx(opt._radius(prev, rec["measured_objective"], rec["measured_se"]))


@pytest.mark.slow
def test_checkpoint_with_other_bit_generators(tmp_path):
    for bitgen in (np.random.MT19937, np.random.Philox, np.random.SFC64):
        full, par = _optimizer(tmp_path, 2, f"{bitgen.__name__}_a.json")
        a = full.run(par.reciprocal([0, 1], 1.0), rng=np.random.Generator(bitgen(4)))
        first, _ = _optimizer(tmp_path, 1, f"{bitgen.__name__}_b.json")
        first.run(par.reciprocal([0, 1], 1.0), rng=np.random.Generator(bitgen(4)))
        rest, _ = _optimizer(tmp_path, 2, f"{bitgen.__name__}_b.json")
        b = rest.run(par.reciprocal([0, 1], 1.0), rng=np.random.Generator(bitgen(0)), resume=True)
        np.testing.assert_array_equal(a.params, b.params)


@pytest.mark.slow
def test_rank_deficient_trial_is_refitted_with_a_ridge(tmp_path, monkeypatch):
    """A ModelFitError from the default models triggers one refit with ridge models; configured models re-raise."""
    import geogait.optimize.optimizer as optmod
    from geogait.models import ModelFitError

    calls = []
    real = optmod.fit_models

    def flaky(trajectory, **opts):
        calls.append(opts)
        if "connection" not in opts:
            raise ModelFitError("rank-deficient design at phases [1.0]")
        return real(trajectory, **opts)

    monkeypatch.setattr(optmod, "fit_models", flaky)
    opt, par = _optimizer(tmp_path, 1)
    _, rec = opt.step(par.reciprocal([0, 1], 1.0), np.random.default_rng(0))
    assert rec["regularised"] is True and np.isfinite(rec["predicted_next"])
    assert calls[-1]["connection"].ridge == optmod.RIDGE_FALLBACK == calls[-1]["metric"].ridge

    def always(trajectory, **opts):
        raise ModelFitError("rank-deficient")

    monkeypatch.setattr(optmod, "fit_models", always)
    from geogait.models import StokesConnectionModel

    configured, _ = _optimizer(tmp_path, 1, fit_options={"connection": StokesConnectionModel()})
    with pytest.raises(ModelFitError):
        configured.step(par.reciprocal([0, 1], 1.0), np.random.default_rng(0))


@pytest.mark.slow
def test_momentum_direction_adds_the_previous_step(tmp_path):
    """With momentum b the gradient rule steps along unit(gradient) + b unit(previous step); b = 0 is the plain
    gradient."""
    par = EllipseBumps(2, 10)
    p = par.reciprocal([0, 1], 1.0)
    plain, _ = _optimizer(tmp_path, 1, momentum=0.0, step_rule="gradient")
    heavy, _ = _optimizer(tmp_path, 1, momentum=0.5, step_rule="gradient")
    prev = np.random.default_rng(4).standard_normal(par.n_params)
    d0 = plain.step(p, np.random.default_rng(0), None, prev)[0] - p  # momentum 0 ignores the previous step
    d1 = heavy.step(p, np.random.default_rng(0), None, prev)[0] - p  # same trial, same model, same gradient
    unit = lambda v: v / np.linalg.norm(v)
    np.testing.assert_allclose(unit(d1), unit(unit(d0) + 0.5 * unit(prev)), atol=1e-9)
    assert np.dot(unit(d0), unit(d1)) < 0.999  # the previous step really changed the direction
    with pytest.raises(ValueError, match="momentum"):
        _optimizer(tmp_path, 1, momentum=-1)


# -- typed options, the registry's objectives, unknown keywords (issue 26, items 3 and 4) ------------------

def test_step_and_pooling_bags_are_the_keywords_they_replace():
    from geogait.optimize import StepRule

    source, par = SimulatedTrialSource(PurcellSwimmer(3)), EllipseBumps(2, 4)
    by_keywords = GaitOptimizer(source, par, Efficiency(), threshold=5.0, momentum=0.0, pool=3, progress=False)
    by_bags = GaitOptimizer(source, par, Efficiency(), step=StepRule(threshold=5.0, momentum=0.0),
                            pooling={"pool": 3}, progress=False)
    assert by_keywords.step_options == by_bags.step_options and by_keywords.pooling == by_bags.pooling
    assert by_bags.threshold == 5.0 and by_bags.pool == 3 and by_bags.config() == by_keywords.config()
    with pytest.raises(InputError, match="threshold inside step=StepRule"):
        GaitOptimizer(source, par, Efficiency(), step=StepRule(), threshold=4.0)
    with pytest.raises(InputError, match="StepRule: rtol must be positive"):
        StepRule(rtol=0.0)
    with pytest.raises(UnknownOptionError, match="did you mean 'threshold'"):
        GaitOptimizer(source, par, Efficiency(), treshold=4.0)
    with pytest.raises(UnknownOptionError, match="seeds"):
        GaitOptimizer(source, par, Efficiency(), progress=False).run(par.reciprocal([0, 1]), seeds=1)


def test_an_objective_by_name_and_the_default_come_from_the_registry():
    from geogait import registry
    from geogait.registry import UnknownNameError

    source, par = SimulatedTrialSource(PurcellSwimmer(3)), EllipseBumps(2, 4)
    named = GaitOptimizer(source, par, "straight")
    default = GaitOptimizer(source, par)
    assert registry.DEFAULT_OBJECTIVE == "straight"
    assert named.objective.to_dict() == default.objective.to_dict() == StraightEfficiency().to_dict()
    assert GaitOptimizer(source, par, "efficiency").objective.to_dict() == Efficiency().to_dict()
    with pytest.raises(UnknownNameError, match="did you mean 'straight'"):
        GaitOptimizer(source, par, "straigth")


@pytest.mark.slow
def test_resuming_with_other_step_options_names_each_difference(tmp_path):
    from geogait.optimize.optimizer import CheckpointError

    opt, par = _optimizer(tmp_path, 1)
    opt.run(par.reciprocal([0, 1], 1.0), seed=2)
    other, _ = _optimizer(tmp_path, 2, threshold=5.0, pool=2)
    with pytest.raises(CheckpointError, match=r"threshold = 9.5 \(this optimizer: 5.0\).*pool = 10 \(this optimizer: 2\)"):
        other.run(par.reciprocal([0, 1], 1.0), seed=2, resume=True)
