"""Regressor blocks and the phase-local model: one solver, many designs (issue 10, item 2)."""

import numpy as np
import pytest

from geogait.errors import NotFittedError
from geogait.phase.fourier import FourierSeries
from geogait.phase.gait import KnownGait
from geogait.models import (PhaseLocalModel, StokesConnectionModel, StokesMetricModel, model_from_state,
                            stokes_connection_blocks)
from geogait.models.blocks import (Constant, Delta, DeltaDDot, DeltaDot, DeltaDotDelta, RegressorBlock,
                                   SymDeltaDelta, SymDeltaDotDeltaDot, block_from_dict)
from geogait.models.fitting import fit_models, score_models
from geogait.optimize.predict import predict_cycle
from geogait.systems import PurcellSwimmer, purcell_x_extremal_gait, simulate_gait
from geogait.data.trajectory import Trajectory


def _known_gait(n=2, sd=0.1):
    """An exact gait (two harmonics) with an isotropic offset covariance sd^2 I."""
    rng = np.random.default_rng(0)
    series = FourierSeries.from_cos_sin(rng.normal(size=n), rng.normal(size=(2, n)), rng.normal(size=(2, n)))
    return KnownGait(series, sd**2)


def _samples(gait, T=6000, seed=1):
    """Phases uniformly around the cycle and shapes scattered about the gait (no dynamics needed)."""
    rng = np.random.default_rng(seed)
    n = gait.shape_dim
    phase = np.sort(rng.uniform(0, 2 * np.pi * 30, T)) % (2 * np.pi)
    r = gait.theta(phase) + np.sqrt(gait.variance) * rng.standard_normal((T, n))
    rdot = gait.theta_dot(phase) + rng.standard_normal((T, n))
    rddot = rng.standard_normal((T, n))
    return phase, r, rdot, rddot


class CubeDelta(RegressorBlock):
    """A block the package does not have: delta_i^3. Defined here, used without editing geogait."""

    kind = "test_cube_delta"

    def n_columns(self, n):
        return self._m(n)

    def features(self, x):
        return self._pick(x.delta) ** 3

    def labels(self, names):
        return [f"delta[{a}]^3" for a in self._names(names)]


def test_a_new_block_needs_no_edit_of_the_model():
    """y = r0^3 + 2 r1 rdot1 is exactly [1, delta, deltadot, deltadot (x) delta, sym(delta delta), delta^3]
    around any gait point, so the per-phase fit recovers the cube's coefficient 1 exactly."""
    gait = _known_gait()
    phase, r, rdot, _ = _samples(gait)
    y = r[:, 0] ** 3 + 2 * r[:, 1] * rdot[:, 1]
    blocks = stokes_connection_blocks(quadratic=True) + (CubeDelta(index=[0]),)
    m = PhaseLocalModel(blocks).fit_arrays(phase, r, rdot, y, gait)  # 48 phases, order 12 >= 6 harmonics
    cube = m.block_coefficients(m.info_.phases)["CubeDelta(index=[0])"]
    np.testing.assert_allclose(cube[..., 0, 0], 1.0, atol=1e-8)
    assert m.feature_names_[-1] == "delta[r0]^3" and len(m.feature_names_) == m.info_.n_unknowns
    np.testing.assert_allclose(m.predict(phase, r, rdot), y, atol=1e-6)
    with pytest.raises(ValueError, match="unknown regressor block"):
        block_from_dict(CubeDelta().to_dict())  # not registered: a file cannot name it


def test_acceleration_and_velocity_product_blocks_recover_a_perturbed_stokes_like_law():
    """y = A rdot + eps (P rddot + rdot^T Q rdot): the perturbed-Stokes block list recovers P and Q."""
    gait = _known_gait()
    phase, r, rdot, rddot = _samples(gait)
    P, Q = np.array([0.3, -0.2]), np.array([[0.5, 0.1], [0.1, -0.4]])
    y = rdot @ np.array([1.0, 2.0]) + rddot @ P + np.einsum("ti,ij,tj->t", rdot, Q, rdot)
    blocks = (Constant(), Delta(), DeltaDot(), DeltaDDot(), SymDeltaDotDeltaDot())
    m = PhaseLocalModel(blocks, n_phases=12).fit_arrays(phase, r, rdot, y, gait, rddot=rddot)
    c = m.block_coefficients(m.info_.phases)
    np.testing.assert_allclose(c["DeltaDDot()"][:, 0], np.broadcast_to(P, (12, 2)), atol=1e-8)
    np.testing.assert_allclose(c["SymDeltaDotDeltaDot()"][:, 0], np.broadcast_to([0.5, 0.2, -0.4], (12, 3)),
                               atol=1e-8)
    with pytest.raises(ValueError, match="accelerations"):
        PhaseLocalModel(blocks, n_phases=12).fit_arrays(phase, r, rdot, y, gait)
    with pytest.raises(ValueError, match="rddot"):
        m.predict(phase, r, rdot)


def test_stokes_models_are_block_lists_over_the_generic_solver():
    """StokesConnectionModel's structured prediction equals the generic design product of the same blocks,
    and a PhaseLocalModel given eq. 2.13's blocks fits the same coefficients."""
    traj = simulate_gait(PurcellSwimmer(3), purcell_x_extremal_gait(), 20, np.random.default_rng(0)).trajectory()
    fitted = fit_models(traj)
    conn, met = fitted.connection, fitted.metric
    phase = fitted.phase
    np.testing.assert_allclose(conn.predict(phase, traj.r, traj.rdot),
                               PhaseLocalModel.predict(conn, phase, traj.r, traj.rdot), rtol=0, atol=1e-12)
    np.testing.assert_allclose(met.predict(phase, traj.r, traj.rdot),
                               PhaseLocalModel.predict(met, phase, traj.r, traj.rdot), rtol=0, atol=1e-12)
    generic = PhaseLocalModel(stokes_connection_blocks(quadratic=True)).fit_arrays(
        phase, traj.r, traj.rdot, traj.body_velocity, fitted.gait)
    np.testing.assert_array_equal(generic.beta_, conn.beta_)
    assert conn.output_names_ == ["v_x", "v_y", "omega"]


def test_model_state_round_trip_and_not_fitted():
    traj = simulate_gait(PurcellSwimmer(3), purcell_x_extremal_gait(), 15, np.random.default_rng(1)).trajectory()
    fitted = fit_models(traj)
    for m in (fitted.connection, fitted.metric, fitted.velocity_baseline):
        back = model_from_state(m.to_state())
        np.testing.assert_array_equal(back.predict(fitted.phase, traj.r, traj.rdot),
                                      m.predict(fitted.phase, traj.r, traj.rdot))
    for m in (StokesConnectionModel(), StokesMetricModel(), PhaseLocalModel([Constant()])):
        with pytest.raises(NotFittedError, match="not fitted"):
            m.predict(np.zeros(3), np.zeros((3, 2)), np.zeros((3, 2)))
        assert type(model_from_state(m.to_state())) is type(m)
    with pytest.raises(ValueError, match="unknown model kind"):
        model_from_state({"kind": "os.system"})


def test_block_validation():
    with pytest.raises(ValueError, match="index"):
        Delta(index=[0, 0])
    with pytest.raises(TypeError, match="RegressorBlock"):
        PhaseLocalModel([Constant(), "delta"])
    with pytest.raises(ValueError, match="output"):
        PhaseLocalModel([Constant()], outputs="torque")
    with pytest.raises(TypeError, match="blocks"):
        StokesConnectionModel(blocks=[Constant()])
    names = ["a", "b"]
    for b in (Constant(), Delta(), DeltaDot(), DeltaDotDelta(), SymDeltaDelta(), SymDeltaDotDeltaDot(),
              DeltaDotDelta(index=[1])):
        assert len(b.labels(names)) == b.n_columns(2)
        assert block_from_dict(b.to_dict()) == b


# --------------------------------------------------------------------------
# a 1-D swimmer on R: x-dot = c (r1 r0-dot - r0 r1-dot) / 2, so one cycle moves c * (enclosed area)
# --------------------------------------------------------------------------

C_AREA = 0.8


def _linear_swimmer_trial(cycles, seed, noise=0.05):
    rng = np.random.default_rng(seed)
    T = 100 * cycles
    t = np.linspace(0, 2 * np.pi * cycles, T)
    ph = t + np.cumsum(rng.normal(scale=noise * np.sqrt(t[1]), size=T))
    r = np.column_stack([np.cos(ph), 0.5 * np.sin(ph)]) + noise * rng.standard_normal((T, 2)).cumsum(0) / 30
    rdot = np.gradient(r, t, axis=0, edge_order=2)
    xdot = C_AREA * 0.5 * (r[:, 1] * rdot[:, 0] - r[:, 0] * rdot[:, 1])
    x = np.concatenate([[0.0], np.cumsum(0.5 * (xdot[1:] + xdot[:-1]) * np.diff(t))])
    return Trajectory(t, r, x[:, None], group="R1")


def test_a_model_is_fitted_and_scored_on_a_1d_swimmer():
    train, test = _linear_swimmer_trial(30, 0), _linear_swimmer_trial(15, 1)
    fitted = fit_models(train)
    assert fitted.group.name == "R1" and fitted.connection.output_names_ == ["v_x"]
    scores = score_models(fitted, test)
    assert scores["gamma_rms"].shape == (1,) and scores["gamma_rms"][0] > 0.5  # phase average: Gamma 0
    # the model's net displacement of the ellipse gait vs the area rule: c * pi * a * b per cycle
    phi = 2 * np.pi * np.arange(256) / 256
    shapes = np.column_stack([np.cos(phi), 0.5 * np.sin(phi)])
    dshapes = np.column_stack([-np.sin(phi), 0.5 * np.cos(phi)])
    _, offset = fitted.gait.aligned_to(lambda p: np.stack([np.cos(p), 0.5 * np.sin(p)], -1))
    pred = predict_cycle(fitted.connection, None, shapes, dshapes, period=fitted.gait.period,
                         phases=phi - offset, group=fitted.group)
    assert pred.net.shape == (1,)
    assert pred.net[0] == pytest.approx(-C_AREA * np.pi * 0.5, rel=0.05)


@pytest.mark.slow
def test_the_optimizer_steps_a_1d_swimmer_and_refuses_a_mismatched_objective():
    from geogait.optimize.objectives import Efficiency
    from geogait.optimize.optimizer import GaitOptimizer
    from geogait.optimize.parametrize import EllipseBumps

    class Replay:
        def __init__(self, trajectory):
            self.trajectory = trajectory

        def run(self, gait, cycles, rng):
            return self.trajectory

    par = EllipseBumps(2, 6)
    p0 = par.pack(a=[1.0, 0.5], phase=[np.pi / 2, 0.0])  # r = (cos, 0.5 sin): the recorded ellipse
    trial = _linear_swimmer_trial(30, 2)
    trial = Trajectory(trial.t, trial.r, trial.g, cost_rate=np.sum(trial.rdot**2, axis=1), group="R1")
    opt = GaitOptimizer(Replay(trial), par, Efficiency(group="R1"), iterations=1, progress=False)
    p1, rec = opt.step(p0, np.random.default_rng(0))
    assert len(rec.measured_net) == 1 and rec.measured_net[0] < 0  # the ellipse runs clockwise in (r0, r1)
    assert np.all(np.isfinite(p1)) and rec.predicted_objective == pytest.approx(rec.measured_objective, rel=0.1)
    wrong = GaitOptimizer(Replay(trial), par, Efficiency(), iterations=1, progress=False)
    with pytest.raises(ValueError, match="group='R1'"):
        wrong.step(p0, np.random.default_rng(0))


@pytest.mark.slow
def test_a_crafted_model_state_is_refused_with_a_file_format_error():
    from geogait.data.fileio import FileFormatError

    traj = simulate_gait(PurcellSwimmer(3), purcell_x_extremal_gait(), 15, np.random.default_rng(1)).trajectory()
    state = fit_models(traj).connection.to_state()
    del state["fitted"]["local"]
    with pytest.raises(FileFormatError, match="'fitted.local' must be an array"):
        model_from_state(state)
    state = fit_models(traj).connection.to_state()
    state["fitted"]["blocks"] = [{"kind": "os.system", "index": None}]
    with pytest.raises(FileFormatError):
        model_from_state(state)
