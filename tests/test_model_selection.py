"""Automatic model choice by held-out Gamma over folds of whole cycles (geogait.models.selection)."""

import copy
import json

import numpy as np
import pytest

from geogait.errors import InputError
from geogait.phase.fourier import FourierSeries
from geogait.phase.gait import extract_gait
from geogait.models import (ModelChoice, ModelFitError, PhaseAverageModel, PhaseLocalModel, StokesConnectionModel,
                            StokesMetricModel, choose_model, cycles_from_phase, default_candidates,
                            register_candidate)
from geogait.models import selection
from geogait.models.blocks import Constant, Delta, DeltaDDot, DeltaDot
from geogait.models.fitting import fit_models
from geogait.sources.runners import SimulatedTrialSource
from geogait.systems import NoisyGaitDriver, PurcellSwimmer, purcell_x_extremal_gait, serpenoid_gait
from geogait.data.trajectory import differentiate


@pytest.fixture(scope="module")
def purcell_trial():
    """A 12-cycle trial of the 3-link swimmer on its x-extremal gait, phased by Phaser."""
    sw = PurcellSwimmer(3)
    tr = SimulatedTrialSource(sw).run(purcell_x_extremal_gait(), 12, np.random.default_rng(3))
    return sw, tr, fit_models(tr)


def _rms(a, b):
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


# --------------------------------------------------------------------------
# cycles and folds
# --------------------------------------------------------------------------

def test_cycle_labels_from_a_phase_ramp():
    phase = 1.0 + np.linspace(0.0, 10 * 2 * np.pi, 2001)  # starts 1 rad past the section
    labels = cycles_from_phase(phase)
    # the section (phase 0 mod 2 pi) is crossed at 2 pi, 4 pi, ...: a new label at each crossing
    expected = np.searchsorted(2 * np.pi * np.arange(1, 12), phase, side="right")
    np.testing.assert_array_equal(labels, expected)
    assert labels[0] == 0 and labels[-1] == 10
    # a wrapped phase gives the same labels
    np.testing.assert_array_equal(cycles_from_phase(np.mod(phase, 2 * np.pi)), expected)


def test_cycle_labels_do_not_flip_when_the_phase_jitters_back_across_the_section():
    t = np.linspace(0.0, 6 * 2 * np.pi, 1201)
    phase = t + 0.08 * np.sin(37 * t)  # not monotone: goes back and forth across every crossing
    labels = cycles_from_phase(phase)
    assert np.all(np.diff(labels) >= 0)
    # label j starts at the first sample whose phase reaches 2 pi j, by a plain scan
    for j in range(1, labels[-1] + 1):
        first = np.argmax(phase >= 2 * np.pi * j)
        assert np.argmax(labels >= j) == first


def test_fewer_cycles_than_folds_is_a_clear_input_error(purcell_trial):
    sw, tr, fm = purcell_trial
    keep = cycles_from_phase(fm.phase) < 3  # three cycles only
    with pytest.raises(InputError, match=r"3 cycles, fewer than n_folds = 5"):
        choose_model(default_candidates(2), fm.phase[keep], tr.r[keep], tr.rdot[keep], tr.body_velocity[keep],
                     fm.gait)
    for bad in ({"n_folds": 1}, {"criterion": "gamma"}):
        with pytest.raises(InputError):
            choose_model(default_candidates(2), fm.phase, tr.r, tr.rdot, tr.body_velocity, fm.gait, **bad)
    with pytest.raises(InputError, match="cycle"):
        choose_model(default_candidates(2), fm.phase, tr.r, tr.rdot, tr.body_velocity, fm.gait,
                     cycle=np.zeros(len(fm.phase) - 1, dtype=int))


# --------------------------------------------------------------------------
# the scores are held-out Gamma
# --------------------------------------------------------------------------

@pytest.mark.slow
def test_scores_equal_gamma_computed_by_hand_for_one_fold(purcell_trial):
    sw, tr, fm = purcell_trial
    xi = tr.body_velocity
    choice = choose_model(default_candidates(2), fm.phase, tr.r, tr.rdot, xi, fm.gait)
    abs_choice = choose_model(default_candidates(2), fm.phase, tr.r, tr.rdot, xi, fm.gait, criterion="gamma_abs")
    # fold 2 of 5 by hand: the cycles in 5 contiguous blocks, the first (n_cycles % 5) one longer
    labels = cycles_from_phase(fm.phase)
    assert labels.max() + 1 == choice.n_cycles
    sizes = [choice.n_cycles // 5 + (i < choice.n_cycles % 5) for i in range(5)]
    first = sizes[0]
    test = (labels >= first) & (labels < first + sizes[1])
    train = ~test
    for name, quadratic in (("stokes", False), ("quadratic", True)):
        model = StokesConnectionModel(quadratic=quadratic).fit_arrays(fm.phase[train], tr.r[train], tr.rdot[train],
                                                                      xi[train], fm.gait)
        pred = model.predict(fm.phase[test], tr.r[test], tr.rdot[test])
        base = PhaseAverageModel().fit(fm.phase[train], xi[train]).predict(fm.phase[test])
        truth = xi[test]
        rms = 1 - np.sqrt(np.sum((pred - truth) ** 2, axis=0) / np.sum((base - truth) ** 2, axis=0))
        absolute = 1 - np.sum(np.abs(pred - truth), axis=0) / np.sum(np.abs(base - truth), axis=0)
        np.testing.assert_allclose(choice.per_fold[name][1], rms, rtol=0, atol=1e-9)
        np.testing.assert_allclose(abs_choice.per_fold[name][1], absolute, rtol=0, atol=1e-9)
        assert choice.scores[name] == pytest.approx(np.mean(choice.per_fold[name]), abs=1e-12)
        np.testing.assert_allclose(choice.per_component[name], choice.per_fold[name].mean(axis=0), atol=1e-12)
        fold_means = choice.per_fold[name].mean(axis=1)
        assert choice.score_se[name] == pytest.approx(np.std(fold_means, ddof=1) / np.sqrt(5), abs=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("weighted", [False, True])
def test_shared_cross_validation_fits_equal_each_candidates_own_fit(purcell_trial, weighted):
    """The batched path gives the numbers of fit_arrays on the training folds (weights, ridge, radius, rddot)."""

    class OwnFit(PhaseLocalModel):  # not a FAST_PATH_TYPES class: fitted with its own fit_arrays per fold
        pass

    assert OwnFit not in selection.FAST_PATH_TYPES
    sw, tr, fm = purcell_trial
    rng = np.random.default_rng(0)
    weight = None
    if weighted:
        weight = rng.uniform(0.2, 1.0, len(fm.phase))
        weight[rng.random(len(weight)) < 0.2] = 0.0
    designs = {
        "quadratic": dict(blocks=StokesConnectionModel(quadratic=True).default_blocks(2)),
        "ridge_radius": dict(blocks=StokesConnectionModel(quadratic=False).default_blocks(2), ridge=1e-3,
                             delta_max=0.4, n_phases=24, phase_window=1.2),
        "acceleration": dict(blocks=[Constant(), Delta(), DeltaDot(), DeltaDDot()]),
    }
    cands = {}
    for name, options in designs.items():
        cands[name] = PhaseLocalModel(**options)
        cands["own_" + name] = OwnFit(**options)
    choice = choose_model(cands, fm.phase, tr.r, tr.rdot, tr.body_velocity, fm.gait, rddot=tr.rddot,
                          sample_weight=weight)
    assert not choice.failed
    for name in designs:
        np.testing.assert_allclose(choice.per_fold[name], choice.per_fold["own_" + name], rtol=0, atol=1e-9)


# --------------------------------------------------------------------------
# which model wins, against the independent truth
# --------------------------------------------------------------------------

_A0 = np.array([[0.8, -0.3], [0.2, 0.5], [-0.6, 0.4]])
_A1 = np.array([[[0.3, 0.1], [-0.2, 0.4], [0.5, -0.1]], [[-0.4, 0.2], [0.1, 0.3], [0.2, 0.6]]])


def _affine_connection(r):
    """A(r) = A0 + sum_j r_j A1[j], (..., 3, 2): exactly linear in the shape, so d^2A/dr^2 = 0."""
    return _A0 + np.einsum("...j,jki->...ki", r, _A1)


def _affine_trial(rng, noise, cycles=30):
    ellipse = FourierSeries.from_cos_sin(np.zeros(2), np.array([[1.0, 0.0]]), np.array([[0.0, 0.7]]))
    rec = NoisyGaitDriver(ellipse).sample(cycles, rng)
    rdot = differentiate(rec.t, rec.r)
    truth = np.einsum("tki,ti->tk", _affine_connection(rec.r), rdot)
    return rec, rdot, truth, truth + noise * rng.standard_normal(truth.shape)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_connection_linear_in_the_shape_chooses_eq_2_13(seed):
    """For A affine in r eq. 2.13 is exact; the quadratic term only adds variance, and truth agrees."""
    rng = np.random.default_rng(seed)
    rec, rdot, _, y = _affine_trial(rng, noise=0.02)  # a velocity sensor with noise 0.02
    gait = extract_gait(rec.phase, rec.r, rdot, rec.t)
    choice = choose_model(default_candidates(2), rec.phase, rec.r, rdot, y, gait)
    assert choice.name == "stokes"
    assert isinstance(choice.model, StokesConnectionModel) and not choice.model.uses_quadratic_
    # independent truth: noise-free A(r) rdot on a fresh trial
    fresh, rdot2, truth2, _ = _affine_trial(rng, noise=0.0)
    err = {name: _rms(m.fit_arrays(rec.phase, rec.r, rdot, y, gait).predict(fresh.phase, fresh.r, rdot2), truth2)
           for name, m in default_candidates(2).items()}
    assert err["stokes"] <= err["quadratic"]


def test_two_exact_models_tie_and_the_smaller_wins():
    """Noise-free data of an affine connection: both designs fit the local data exactly (E = 0), so they
    predict the same to rounding (Gamma just below 1: the gait's harmonics beyond the coefficients' Fourier
    order); a tie, which the smaller model wins."""
    rng = np.random.default_rng(4)
    rec, rdot, truth, _ = _affine_trial(rng, noise=0.0, cycles=15)
    gait = extract_gait(rec.phase, rec.r, rdot, rec.t)
    choice = choose_model(default_candidates(2), rec.phase, rec.r, rdot, truth, gait)
    assert min(choice.scores.values()) > 0.999
    assert abs(choice.scores["quadratic"] - choice.scores["stokes"]) < 1e-9
    assert choice.name == "stokes"


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_strong_curvature_of_the_purcell_connection_chooses_the_quadratic_model(seed):
    """3-link swimmer, x-extremal gait (2.4 rad strokes), velocities without sensor noise: eq. 2.13's
    neighbourhoods along the gait leave a bias the quadratic term removes; truth confirms it."""
    sw = PurcellSwimmer(3)
    source = SimulatedTrialSource(sw)
    rng = np.random.default_rng(seed)
    tr = source.run(purcell_x_extremal_gait(), 30, rng)
    fm = fit_models(tr)
    xi = sw.body_velocity(tr.r, tr.rdot)
    choice = choose_model(default_candidates(2), fm.phase, tr.r, tr.rdot, xi, fm.gait)
    assert choice.name == choice.best == "quadratic"
    assert choice.scores["quadratic"] - choice.scores["stokes"] > choice.diff_se["stokes"]
    fresh = source.run(purcell_x_extremal_gait(), 30, rng)
    phase2, truth2 = fm.phase_of(fresh), sw.body_velocity(fresh.r, fresh.rdot)
    err = {name: _rms(m.fit_arrays(fm.phase, tr.r, tr.rdot, xi, fm.gait).predict(phase2, fresh.r, fresh.rdot), truth2)
           for name, m in default_candidates(2).items()}
    assert err["quadratic"] < 0.5 * err["stokes"]
    np.testing.assert_allclose(choice.model.predict(phase2, fresh.r, fresh.rdot),
                               default_candidates(2)["quadratic"].fit_arrays(fm.phase, tr.r, tr.rdot, xi, fm.gait)
                               .predict(phase2, fresh.r, fresh.rdot), rtol=0, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("cycles, expected", [(30, "stokes"), (120, "quadratic")])
def test_nine_link_swimmer_keeps_eq_2_13_at_30_cycles_and_adds_the_quadratic_term_at_120(cycles, expected):
    """8 shape variables: at 30 cycles the quadratic term's 36 extra unknowns per phase cost more variance
    than they remove bias (as benchmarks/model_design.py measures), with 4 times the data they pay;
    the choice follows, and the independent truth agrees both times."""
    sw = PurcellSwimmer(9)
    source = SimulatedTrialSource(sw)
    rng = np.random.default_rng(0)
    gait = serpenoid_gait(8, 0.6, 1.0)
    tr = source.run(gait, cycles, rng)
    fm = fit_models(tr)
    choice = choose_model(default_candidates(8), fm.phase, tr.r, tr.rdot, tr.body_velocity, fm.gait)
    assert choice.name == choice.best == expected and set(choice.scores) == {"stokes", "quadratic"}
    fresh = source.run(gait, 30, rng)
    phase2, truth2 = fm.phase_of(fresh), sw.body_velocity(fresh.r, fresh.rdot)
    err = {name: _rms(m.fit_arrays(fm.phase, tr.r, tr.rdot, tr.body_velocity, fm.gait)
                      .predict(phase2, fresh.r, fresh.rdot), truth2)
           for name, m in default_candidates(8).items()}
    other = "quadratic" if expected == "stokes" else "stokes"
    assert err[expected] < err[other]


@pytest.mark.slow
def test_metric_candidates_choose_the_shape_dependent_metric_on_the_purcell_swimmer():
    """The 3-link swimmer's metric varies strongly over a 2.4 rad stroke: dM/dr pays, and truth agrees."""
    sw = PurcellSwimmer(3)
    source = SimulatedTrialSource(sw)
    rng = np.random.default_rng(5)
    tr = source.run(purcell_x_extremal_gait(), 30, rng)
    fm = fit_models(tr)
    choice = choose_model(default_candidates(2, "cost_rate"), fm.phase, tr.r, tr.rdot, tr.cost_rate, fm.gait)
    assert choice.name == "metric_derivative" and isinstance(choice.model, StokesMetricModel)
    assert choice.per_component["metric"].shape == (1,) and choice.output_names == ("cost_rate",)
    fresh = source.run(purcell_x_extremal_gait(), 30, rng)
    phase2, truth2 = fm.phase_of(fresh), sw.power(fresh.r, fresh.rdot)
    err = {name: _rms(m.fit_arrays(fm.phase, tr.r, tr.rdot, tr.cost_rate, fm.gait)
                      .predict(phase2, fresh.r, fresh.rdot), truth2)
           for name, m in default_candidates(2, "cost_rate").items()}
    assert err["metric_derivative"] < err["metric"]


def test_the_one_standard_error_rule():
    rule = selection.one_standard_error_choice
    sizes = {"small": 9, "big": 12, "bigger": 20}
    folds = np.arange(5.0)
    # the bigger model better by 0.01 on average but with fold-to-fold scatter 0.03: the small one
    scatter = np.array([0.05, -0.03, 0.04, -0.02, 0.01])
    chosen, best, se = rule({"small": 0.90 + 0.001 * folds, "big": 0.90 + 0.001 * folds + scatter}, sizes)
    assert best == "big" and chosen == "small"
    assert se["small"] == pytest.approx(np.std(scatter, ddof=1) / np.sqrt(5))
    # better on every fold by 0.01 +- 0.001: the big one, although its own scores scatter by 0.05
    common = np.array([0.05, -0.05, 0.03, -0.04, 0.01])
    steady = np.array([0.010, 0.011, 0.009, 0.010, 0.010])
    chosen, best, se = rule({"small": 0.9 + common, "big": 0.9 + common + steady}, sizes)
    assert chosen == best == "big" and se["small"] < 0.001
    # three candidates: the smallest within one SE of the best
    chosen, best, _ = rule({"small": np.full(5, 0.80), "big": 0.95 + 0.01 * np.array([1, -1, 1, -1, 0]),
                            "bigger": 0.955 + 0.01 * np.array([-1, 1, -1, 1, 0])}, sizes)
    assert best == "bigger" and chosen == "big"


# --------------------------------------------------------------------------
# failures, bookkeeping, candidates
# --------------------------------------------------------------------------

def test_a_failing_candidate_is_reported_and_the_others_still_chosen(purcell_trial):
    sw, tr, fm = purcell_trial
    cands = dict(default_candidates(2), broken=PhaseLocalModel(blocks=[Constant(), Delta(), Delta()]))
    choice = choose_model(cands, fm.phase, tr.r, tr.rdot, tr.body_velocity, fm.gait)
    assert list(choice.failed) == ["broken"] and "rank" in choice.failed["broken"]
    assert choice.failed["broken"].startswith("fold 1 of 5")
    assert choice.name in ("stokes", "quadratic") and "broken" not in choice.scores
    assert choice.to_dict()["failed"]["broken"] == choice.failed["broken"]


def test_all_candidates_failing_raises_a_clear_model_fit_error(purcell_trial):
    class OwnFit(PhaseLocalModel):  # the per-fold fit_arrays path fails the same way
        pass

    sw, tr, fm = purcell_trial
    cands = {"twice_delta": PhaseLocalModel(blocks=[Constant(), Delta(), Delta()]),
             "twice_deltadot": OwnFit(blocks=[Constant(), DeltaDot(), DeltaDot()])}
    with pytest.raises(ModelFitError, match="every candidate failed") as info:
        choose_model(cands, fm.phase, tr.r, tr.rdot, tr.body_velocity, fm.gait)
    assert "twice_delta:" in str(info.value) and "twice_deltadot:" in str(info.value)


def test_a_winner_that_fails_on_all_the_data_gives_way_to_the_next(purcell_trial):
    class FailsOnAllData(PhaseLocalModel):  # fits the folds (sample_weight given), not the whole trial
        def fit_arrays(self, *args, sample_weight=None, **kwargs):
            if sample_weight is None:
                raise ModelFitError("refused on purpose")
            return super().fit_arrays(*args, sample_weight=sample_weight, **kwargs)

    sw, tr, fm = purcell_trial
    xi = sw.body_velocity(tr.r, tr.rdot)  # exact velocities: the quadratic design is clearly better
    cands = {"stokes": StokesConnectionModel(quadratic=False),
             "picky": FailsOnAllData(blocks=StokesConnectionModel(quadratic=True).default_blocks(2))}
    choice = choose_model(cands, fm.phase, tr.r, tr.rdot, xi, fm.gait)
    assert choice.name == "stokes" and choice.model.is_fitted
    assert choice.failed["picky"] == "refit on all data: refused on purpose"
    assert set(choice.scores) == set(choice.per_fold) == {"stokes"}


def test_candidates_are_left_untouched_and_the_record_is_json(purcell_trial):
    sw, tr, fm = purcell_trial
    cands = default_candidates(2)
    before = {k: m.config() for k, m in cands.items()}
    choice = choose_model(cands, fm.phase, tr.r, tr.rdot, tr.body_velocity, fm.gait,
                          output_names=["vx", "vy", "omega"])
    assert isinstance(choice, ModelChoice)
    assert all(not m.is_fitted for m in cands.values()) and {k: m.config() for k, m in cands.items()} == before
    assert choice.model is not cands[choice.name] and choice.model.is_fitted
    assert choice.output_names == ("vx", "vy", "omega")
    # the winner is refitted on all the data
    refit = copy.deepcopy(cands[choice.name]).fit_arrays(fm.phase, tr.r, tr.rdot, tr.body_velocity, fm.gait)
    np.testing.assert_array_equal(choice.model.beta_, refit.beta_)
    record = json.loads(json.dumps(choice.to_dict()))
    assert record["name"] == choice.name and record["n_folds"] == 5 and record["criterion"] == "gamma_rms"
    assert record["sizes"] == {"stokes": 1 + 2 + 2 + 4, "quadratic": 1 + 2 + 2 + 4 + 3}
    assert np.array(record["per_fold"]["stokes"]).shape == (5, 3)
    with pytest.raises(AttributeError):
        choice.name = "other"  # frozen


def test_default_candidates_by_shape_dimension_and_the_registration_hook():
    assert {k: m.quadratic for k, m in default_candidates(2).items()} == {"stokes": False, "quadratic": True}
    assert set(default_candidates(selection.QUADRATIC_CANDIDATE_MAX_SHAPE_DIM)) == {"stokes", "quadratic"}
    assert set(default_candidates(selection.QUADRATIC_CANDIDATE_MAX_SHAPE_DIM + 1)) == {"stokes"}
    metric = default_candidates(2, "cost_rate")
    assert {k: m.derivative for k, m in metric.items()} == {"metric": False, "metric_derivative": True}
    assert set(default_candidates(8, "cost_rate")) == {"metric"}
    assert default_candidates(2) is not default_candidates(2)  # fresh unfitted objects every time
    with pytest.raises(InputError, match="no candidates"):
        default_candidates(2, "passive_rdot")
    with pytest.raises(InputError):
        default_candidates(0)
    register_candidate("perturbed_test", lambda n: PhaseLocalModel(blocks=[Constant(), DeltaDot(), DeltaDDot()]))
    try:
        assert set(default_candidates(2)) == {"stokes", "quadratic", "perturbed_test"}
        with pytest.raises(InputError, match="already"):
            register_candidate("perturbed_test", lambda n: None)
    finally:
        del selection.CANDIDATE_FACTORIES["body_velocity"]["perturbed_test"]


def test_a_candidate_needing_accelerations_without_rddot_is_refused(purcell_trial):
    sw, tr, fm = purcell_trial
    cands = dict(default_candidates(2), perturbed=PhaseLocalModel(blocks=[Constant(), DeltaDot(), DeltaDDot()]))
    with pytest.raises(InputError, match="rddot"):
        choose_model(cands, fm.phase, tr.r, tr.rdot, tr.body_velocity, fm.gait)
    choice = choose_model(cands, fm.phase, tr.r, tr.rdot, tr.body_velocity, fm.gait, rddot=tr.rddot)
    assert set(choice.scores) == {"stokes", "quadratic", "perturbed"}


def test_model_choice_repr_is_a_short_summary(purcell_trial):
    """The repr of a choice names the winner and each candidate's score, not the fitted coefficients."""
    _, tr, fm = purcell_trial
    cands = {"constant": PhaseLocalModel([Constant()]), "stokes": StokesConnectionModel()}
    choice = choose_model(cands, fm.phase, tr.r, tr.rdot, tr.body_velocity, fm.gait, n_folds=3)
    text = repr(choice)
    assert choice.summary() in text and len(text.splitlines()) == 3
    assert f"{choice.scores['stokes']:+.3f}" in text and repr(choice.name) in text
