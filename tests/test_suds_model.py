"""geogait.models.suds: the SUDS regression of thesis eq. 4.20, its comparison designs, Gamma and ground truth.

The fitted affine map is checked against the plants' own eq. 4.16 (computed from the metric, the
connection, the springs and dampers) as the driver noise shrinks; the held-out Gamma against the
template; the unknown counts against §4.1.4.1; model files against a round trip.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from geogait.errors import InputError
from geogait.phase.gait import phase_grid
from geogait.models import (MODEL_KINDS, PhaseAverageModel, PhaseLocalModel, SUDSModel, fit_template,
                            gamma_abs, gamma_by_output, gamma_split, general_first_order_blocks,
                            general_second_order_blocks, linear_blocks, model_from_state, n_unknowns,
                            suds_blocks, suds_torques, suds_unknowns, true_affine_map)
from geogait.models.blocks import Constant, Delta, DeltaDot, DeltaDotDelta
from geogait.models.fitting import fit_models, load_models, save_models
from geogait.systems import NoisyGaitDriver
from geogait.systems.suds import SUDS_SYSTEMS

PERIOD = 2.0  # 0.5 Hz, as geogait.experiments.fig4_1


def _trial(name, cycles, seed, *, eta=0.025):
    """A noisy trial of a SUDS case: the plant's record (exact velocities) and the sensor's trajectory."""
    case = SUDS_SYSTEMS[name]()
    rec = NoisyGaitDriver(case.actuated_gait, period=PERIOD, eta=eta).sample(cycles, np.random.default_rng(seed))
    record = case.plant.run(rec.t, rec.r)
    return case, record, dataclasses.replace(record.trajectory(), cost_rate=None)


def _exact_outputs(record, passive):
    return np.concatenate([record.body_velocity, record.rdot[:, passive]], axis=1)


def _phase_and_gait(traj, record, sl=slice(None)):
    """Phaser phase and gait of the observed shapes (the connection slot gets the phase-only constant)."""
    return fit_models(traj, rdot=record.rdot[sl], body_velocity=record.body_velocity[sl],
                      connection=PhaseLocalModel([Constant()], outputs="body_velocity"))


# ------------------------------------------------------------------ designs and unknowns

@pytest.mark.parametrize("n, actuated", [(2, [0]), (2, [1]), (3, [0, 2]), (8, [0, 1]), (8, [3])])
def test_unknowns_per_output_follow_eq_4_20(n, actuated):
    blocks = suds_blocks(n, actuated)
    n_u = len(actuated)
    assert n_unknowns(blocks, n) == (1 + n) + n_u * (1 + n) == suds_unknowns(n, n_u)
    assert [type(b) for b in blocks] == [Constant, Delta, DeltaDot, DeltaDotDelta]
    # every shape offset delta, only the actuated velocity offsets deltadot_u
    assert blocks[1].index is None and blocks[2].index == tuple(actuated) == blocks[3].index
    mask = np.zeros(n, dtype=bool)
    mask[actuated] = True
    assert suds_blocks(n, mask) == blocks  # a bool mask works the same
    # the general first-order model restricted to the actuated velocities is eq. 4.20
    assert general_first_order_blocks(actuated) == blocks
    assert n_unknowns(general_first_order_blocks(), n) == 1 + 2 * n + n * n
    assert n_unknowns(general_second_order_blocks(), n) == 1 + 2 * n + n * n + n * (n + 1)
    assert n_unknowns(linear_blocks(actuated), n) == 1 + n + n_u


def test_nine_link_suds_design_is_smaller_than_the_general_models():
    case = SUDS_SYSTEMS["purcell9-passive"]()
    n, act = case.plant.shape_dim, case.plant.actuated
    suds = n_unknowns(suds_blocks(n, act), n)
    first = n_unknowns(general_first_order_blocks(), n)
    second = n_unknowns(general_second_order_blocks(), n)
    assert (n, int(act.sum())) == (8, 2)
    assert (suds, first, second) == (27, 81, 153)
    assert suds < first < second


def test_bad_designs_are_refused():
    with pytest.raises(InputError, match="repeated"):
        suds_blocks(3, [0, 0])
    with pytest.raises(InputError, match="do not fit"):
        suds_blocks(2, [2])
    with pytest.raises(InputError, match="at least one"):
        suds_blocks(2, [False, False])
    with pytest.raises(TypeError, match="eq. 4.20"):
        SUDSModel(blocks=[Constant()])


def test_misspelt_options_are_refused_by_name():
    """SUDSModel's options, copies and fit_arrays refuse unknown keywords by name (issue 26, item 8)."""
    from geogait.errors import UnknownOptionError

    with pytest.raises(UnknownOptionError, match="SUDSModel.*did you mean 'actuated'"):
        SUDSModel(actuatd=[0])
    with pytest.raises(UnknownOptionError, match="SUDSModel.with_options.*did you mean 'ridge'"):
        SUDSModel(actuated=[0]).with_options(ridg=1e-6)
    assert SUDSModel(actuated=[0]).with_options(ridge=1e-6).actuated == (0,)
    with pytest.raises(UnknownOptionError, match="SUDSModel.fit_arrays.*did you mean 'group'"):
        SUDSModel(actuated=[0]).fit_arrays(None, None, None, None, None, grup="SE2")


# ------------------------------------------------------------------ ground truth

@pytest.mark.slow
@pytest.mark.parametrize("name, cycles", [("linear-passive", 3), ("pushmepullyou", 3), ("purcell3-passive", 1)])
def test_true_affine_map_reproduces_the_plant(name, cycles):
    """Eq. 4.16 from the metric and springs gives the plant's own (xi, rdot_p) at every sample, and the
    torques of eqs. 4.3/4.8/4.15 balance the springs and dampers on the passive joints."""
    case, record, _ = _trial(name, cycles, 3)
    u, p = case.plant.actuated, case.plant.passive
    Ct, B = true_affine_map(case.plant, record.r)
    pred = Ct + np.einsum("tki,ti->tk", B, record.rdot[:, u])
    y = _exact_outputs(record, p)
    np.testing.assert_allclose(pred, y, rtol=1e-9, atol=1e-12 * np.abs(y).max())
    tq = suds_torques(case.plant, record.r, record.rdot)
    np.testing.assert_allclose(tq.balance, 0.0, atol=1e-9 * np.abs(tq.passive).max())
    M = case.plant.system.metric(record.r)
    np.testing.assert_allclose(tq.actuated, -(np.einsum("tij,tj->ti", M[:, u][:, :, u], record.rdot[:, u])
                                              + np.einsum("tij,tj->ti", M[:, u][:, :, p], record.rdot[:, p])))
    assert tq.fluid.shape == record.r.shape and tq.elastic.shape == tq.passive.shape
    # power balance: the actuators' work goes into the fluid, the dampers and the springs
    assert np.all(-np.einsum("ti,ti->t", tq.fluid, record.rdot) >= -1e-12)


# ------------------------------------------------------------------ convergence to eq. 4.16

@pytest.mark.slow
def test_fitted_affine_map_converges_to_the_truth_as_the_noise_shrinks():
    """On the noise-free linear passive swimmer (exact velocities) the fitted B and the intercept C of
    eq. 4.20 approach the plant's eq. 4.16 at the estimated gait as the driver noise eta halves.

    Measured (seed 0, 20 cycles): relative RMS error of B 2.0e-3, 5.7e-4, 2.0e-4 (slope ~1.7 per halving)
    and of C 2.4e-3, 6.0e-4, 1.5e-4 (slope ~2: the bias of the truncated Taylor series is O(delta^2)).
    """
    name = "linear-passive"
    phi = phase_grid(48)
    errors = []
    for eta in (0.04, 0.02, 0.01):
        case, record, traj = _trial(name, 20, 0, eta=eta)
        u = case.plant.actuated
        fm = _phase_and_gait(traj, record)
        model = SUDSModel().fit_arrays(fm.phase, record.r, record.rdot, _exact_outputs(record, ~u), fm.gait,
                                       actuated=u)
        theta, thetadot_u = model.gait_.theta(phi), model.gait_.theta_dot(phi)[:, u]
        Ct0, B0 = true_affine_map(case.plant, theta)
        C0 = Ct0 + np.einsum("mki,mi->mk", B0, thetadot_u)  # eq. 4.18
        coef = model.coefficients(phi)
        Ct, B = model.affine_map(phi)
        rel = lambda a, b: np.sqrt(np.mean((a - b) ** 2) / np.mean(b ** 2))  # noqa: E731
        errors.append((rel(B, B0), rel(coef.C, C0), rel(Ct, Ct0)))
        np.testing.assert_allclose(coef.B, B)  # on the gait, eq. 4.16's B is eq. 4.20's B
    e = np.array(errors)
    slopes = np.log2(e[:-1] / e[1:])
    assert np.all(slopes[:, :2] > 0.8), (e, slopes)  # B and C: each halving of eta cuts the error
    assert np.log2(e[0, 0] / e[-1, 0]) > 2.5  # B: rate > 1.25 over the two halvings
    assert np.log2(e[0, 1] / e[-1, 1]) > 3.0  # C: rate > 1.5
    assert e[-1, 0] < 1e-3 and e[-1, 1] < 1e-3
    assert np.all(e[:, 2] < 1e-2) and e[-1, 2] < e[0, 2]  # C~ = C - B thetadot_u: small, and smaller


# ------------------------------------------------------------------ held-out Gamma

def _held_out_gammas(name, cycles, seed):
    case, record, traj = _trial(name, cycles, seed)
    nt = int(0.7 * cycles) * 100
    tr, te = slice(0, nt + 1), slice(nt, None)
    train, test = traj.slice(0, nt + 1), traj.slice(nt, None)
    u = case.plant.actuated
    y = _exact_outputs(record, ~u)
    fm = _phase_and_gait(train, record, tr)
    model = SUDSModel(ridge=1e-6).fit_arrays(fm.phase, record.r[tr], record.rdot[tr], y[tr], fm.gait, actuated=u)
    template = PhaseAverageModel().fit(fm.phase, y[tr])
    ph = fm.phase_of(test)
    sizes = {"body_velocity": case.group.dim, "passive_rdot": int((~u).sum())}
    return gamma_split(model.predict(ph, record.r[te], record.rdot[te]), y[te], template.predict(ph), sizes)


@pytest.mark.slow
@pytest.mark.parametrize("name, cycles", [("linear-passive", 20), ("purcell3-passive", 12)])
def test_suds_model_beats_the_template_on_held_out_cycles(name, cycles):
    g = _held_out_gammas(name, cycles, 5)
    for out in ("body_velocity", "passive_rdot"):
        assert g[out]["pooled"] > 0.8, g  # thesis: Gamma >= 0.5; measured ~0.99 on both
        assert min(g[out]["per_component"]) > 0.5, g


def test_gamma_split_is_eq_4_32_per_output():
    rng = np.random.default_rng(0)
    truth = rng.normal(size=(50, 4))
    base = truth + rng.normal(size=(50, 4))
    pred = truth + 0.3 * rng.normal(size=(50, 4))
    g = gamma_split(pred, truth, base, {"body_velocity": (3, ["x", "y", "w"]), "passive_rdot": 1})
    np.testing.assert_allclose(g["body_velocity"]["per_component"], gamma_abs(pred[:, :3], truth[:, :3], base[:, :3]))
    pooled = 1 - np.abs(pred[:, :3] - truth[:, :3]).sum() / np.abs(base[:, :3] - truth[:, :3]).sum()
    assert g["body_velocity"]["pooled"] == pytest.approx(pooled)
    assert g["body_velocity"]["names"] == ["x", "y", "w"] and g["passive_rdot"]["names"] == ["passive_rdot[0]"]
    assert g["passive_rdot"]["pooled"] == pytest.approx(g["passive_rdot"]["per_component"][0])
    with pytest.raises(InputError, match="add up"):
        gamma_split(pred, truth, base, {"body_velocity": 3})


# ------------------------------------------------------------------ the trajectory API, model files

@pytest.mark.slow
def test_fit_from_trajectory_via_pipeline_and_model_file_round_trip(tmp_path):
    """fit_models fits a SUDSModel from the trajectory's own channels (actuated joints from its roles); the
    model survives a model file; predictions, coefficients and the actuated joints are restored."""
    case, record, traj = _trial("linear-passive", 16, 2)
    train, test = traj.slice(0, 1101), traj.slice(1100, None)
    fm = fit_models(train, models={"suds": SUDSModel()})
    model = fm.extra["suds"]
    assert isinstance(model, SUDSModel) and model.actuated_ == (0,) and model.actuated is None
    assert model.output_names_ == ["v_x", "rdot[r1]"] and model.info_.n_unknowns == suds_unknowns(2, 1)
    assert model.beta_.shape == (model.n_phases, 2, 6)
    template = fit_template(fm.phase, train)
    g = gamma_by_output(model, template, test, fm.phase_of(test))
    assert set(g) == {"body_velocity", "passive_rdot"}
    assert g["body_velocity"]["pooled"] > 0.8 and g["passive_rdot"]["pooled"] > 0.8, g  # differentiated: ~0.97

    json.dumps(model.config())  # JSON-describable
    assert MODEL_KINDS["SUDSModel"] is SUDSModel
    back = model_from_state(model.to_state())
    ph = fm.phase_of(test)
    np.testing.assert_allclose(back.predict(ph, test.r, test.rdot), model.predict(ph, test.r, test.rdot))
    assert back.actuated_ == (0,)
    np.testing.assert_allclose(back.affine_map(ph[:5])[1], model.affine_map(ph[:5])[1])
    save_models(fm, tmp_path / "model.npz")
    loaded = load_models(tmp_path / "model.npz").extra["suds"]
    assert isinstance(loaded, SUDSModel)
    np.testing.assert_allclose(loaded.predict(ph, test.r, test.rdot), model.predict(ph, test.r, test.rdot))
    # configured actuated joints must agree with the trajectory's
    with pytest.raises(InputError, match="actuated"):
        SUDSModel(actuated=[1]).fit(train, fm.phase, fm.gait)
    with pytest.raises(InputError, match="actuated joints are unknown"):
        SUDSModel().fit_arrays(fm.phase, train.r, train.rdot, np.zeros((len(train.t), 2)), fm.gait)
