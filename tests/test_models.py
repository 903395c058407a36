"""Phase-local connection and metric models (eqs. 2.12–2.14) and the reference models."""

import subprocess
import sys

import numpy as np
import pytest
from geogait.phase.gait import KnownGait

from geogait.models import (
    ModelFitError,
    PhaseAverageModel,
    StokesConnectionModel,
    StokesMetricModel,
    gamma_abs,
    gamma_delta,
    gamma_rms,
)
from geogait.models.reference import AnalyticTaylorModel, GroundTruthModel, TemplateModel, connection_derivative
from geogait.systems import NoisyGaitDriver, PurcellSwimmer, purcell_x_extremal_gait, simulate
from geogait.systems.base import StokesianSystem


class PolynomialSystem(StokesianSystem):
    """A(r) = A0 + A1[r] (+ A2[r, r]) and M(r) = M0 + M1[r]: the Taylor models are exact for it."""

    shape_dim = 2

    def __init__(self, quadratic=0.0, seed=0):
        rng = np.random.default_rng(seed)
        self.A0 = rng.standard_normal((3, 2))
        self.A1 = 0.3 * rng.standard_normal((3, 2, 2))  # A1[k, i, j]: d A^k_i / d r_j
        self.A2 = quadratic * rng.standard_normal((3, 2, 2, 2))
        self.M0 = np.array([[2.0, 0.3], [0.3, 1.0]])
        S = rng.standard_normal((2, 2, 2))
        self.M1 = 0.2 * (S + np.swapaxes(S, 0, 1))  # M1[a, b, j] symmetric in a, b

    def connection(self, r):
        r = np.asarray(r, dtype=float)
        return (self.A0 + np.einsum("kij,...j->...ki", self.A1, r)
                + np.einsum("kijl,...j,...l->...ki", self.A2, r, r))

    def metric(self, r):
        return self.M0 + np.einsum("abj,...j->...ab", self.M1, np.asarray(r, dtype=float))


def _record(system, gait, *, eta=0.025, cycles=30, seed=0):
    drv = NoisyGaitDriver(gait, eta=eta)
    rec = drv.sample(cycles, np.random.default_rng(seed))
    sim = simulate(system, rec.t, rec.r, phase=rec.phase)
    return rec, sim, KnownGait(gait, drv.stationary_variance)


def test_exact_recovery_for_affine_connection_and_metric():
    """Data that follow the first-order model exactly are fitted exactly (design and unpacking)."""
    sys_ = PolynomialSystem()
    gait = purcell_x_extremal_gait(0.5)
    rec, sim, known = _record(sys_, gait)
    cm = StokesConnectionModel(quadratic=False).fit_arrays(rec.phase, sim.r, sim.rdot, sim.body_velocity, known)
    theta_m = gait(cm.info_.phases)
    np.testing.assert_allclose(cm.local_.A, sys_.connection(theta_m), atol=1e-9)
    np.testing.assert_allclose(cm.local_.dA, np.broadcast_to(sys_.A1, cm.local_.dA.shape), atol=1e-9)
    np.testing.assert_allclose(cm.local_.C, np.einsum("mki,mi->mk", sys_.connection(theta_m),
                                                      known.theta_dot(cm.info_.phases)), atol=1e-9)
    mm = StokesMetricModel(derivative=True).fit_arrays(rec.phase, sim.r, sim.rdot, sim.power, known)
    np.testing.assert_allclose(mm.local_.M, sys_.metric(theta_m), atol=1e-9)
    np.testing.assert_allclose(mm.local_.dM, np.broadcast_to(sys_.M1, mm.local_.dM.shape), atol=1e-9)
    # between the phases, Fourier interpolation of the coefficients is nearly exact
    P = mm.predict(rec.phase, sim.r, sim.rdot)
    np.testing.assert_allclose(P, sim.power, rtol=2e-3)
    xi = cm.predict(rec.phase, sim.r, sim.rdot)
    np.testing.assert_allclose(xi, sim.body_velocity, atol=2e-3 * np.abs(sim.body_velocity).max())


def test_quadratic_term_recovers_second_derivative():
    sys_ = PolynomialSystem(quadratic=0.2, seed=1)
    gait = purcell_x_extremal_gait(0.5)
    rec, sim, known = _record(sys_, gait, eta=0.01, cycles=60)
    cm = StokesConnectionModel(quadratic=True).fit_arrays(rec.phase, sim.r, sim.rdot, sim.body_velocity, known)
    ph = cm.info_.phases
    # E = 1/2 d2A/dr2 thetadot, symmetric: E[k, a, b] = 1/2 sum_i (A2[k,i,a,b] + A2[k,i,b,a]) thetadot_i
    E_true = 0.5 * np.einsum("kiab,mi->mkab", sys_.A2 + np.swapaxes(sys_.A2, -1, -2), known.theta_dot(ph))
    assert np.sqrt(np.mean((cm.local_.E - E_true) ** 2)) < 0.1 * np.sqrt(np.mean(E_true**2))


@pytest.mark.slow
@pytest.mark.parametrize("quadratic", [True, False])
def test_connection_estimates_converge_to_analytic_values(quadratic):
    """As noise shrinks (and cycles grow), A and dA/dr at theta_m converge to the simulator's.

    With the default quadratic term the dA/dr error falls at about first order in eta or
    better; eq. 2.13 alone (quadratic=False) keeps an along-track bias (documented in
    geogait.models.stokes), so for it only A is required to converge. The simulator's
    own velocities are used: velocities differentiated from sampled poses carry an
    O(dt^2) discrepancy that does not shrink with the noise.
    """
    sw = PurcellSwimmer(3)
    gait = purcell_x_extremal_gait()
    etas = np.array([0.04, 0.02, 0.01])
    eA, edA = [], []
    for eta, cycles in zip(etas, (30, 60, 120)):
        rec, sim, known = _record(sw, gait, eta=eta, cycles=cycles, seed=3)
        cm = StokesConnectionModel(quadratic=quadratic).fit_arrays(rec.phase, sim.r, sim.rdot,
                                                                   sim.body_velocity, known)
        th = gait(cm.info_.phases)
        eA.append(np.sqrt(np.mean((cm.local_.A - sw.connection(th)) ** 2)))
        edA.append(np.sqrt(np.mean((cm.local_.dA - connection_derivative(sw, th)) ** 2)))
    rate_A = np.polyfit(np.log(etas), np.log(eA), 1)[0]  # error ~ eta^rate
    rate_dA = np.polyfit(np.log(etas), np.log(edA), 1)[0]
    assert rate_A > 1.0, eA
    if quadratic:
        assert rate_dA > 0.9, edA
        assert edA[-1] < 0.01 * np.abs(connection_derivative(sw, th)).max()
    else:
        assert rate_dA < 0.5, edA  # the documented bias of eq. 2.13: it does not go away


def test_metric_model_predicts_held_out_cost():
    sw = PurcellSwimmer(3)
    gait = purcell_x_extremal_gait()
    rec, sim, known = _record(sw, gait, seed=1)
    rec2, sim2, _ = _record(sw, gait, seed=2)
    mm = StokesMetricModel().fit(sim.trajectory(), rec.phase, known)
    tr2 = sim2.trajectory()
    base = PhaseAverageModel().fit(rec.phase, sim.power).predict(rec2.phase)
    g = gamma_abs(mm.predict(rec2.phase, tr2.r, tr2.rdot)[:, None], tr2.cost_rate[:, None], base[:, None])
    assert g[0] > 0.9
    M_true = sw.metric(gait(mm.info_.phases))
    rel = np.linalg.norm(mm.metric(mm.info_.phases) - M_true) / np.linalg.norm(M_true)
    assert rel < 0.2


def test_reference_models():
    sys_ = PolynomialSystem()
    r = np.array([0.3, -0.2])
    dA = connection_derivative(sys_, r)
    np.testing.assert_allclose(dA, sys_.A1, atol=1e-8)
    gait = purcell_x_extremal_gait(0.5)
    rec, sim, known = _record(sys_, gait)
    gt = GroundTruthModel(sys_).predict(rec.phase, sim.r, sim.rdot)
    ana = AnalyticTaylorModel(sys_, known).predict(rec.phase, sim.r, sim.rdot)
    np.testing.assert_allclose(ana, gt, atol=1e-10)  # Taylor model exact for affine A
    tmpl = TemplateModel(sys_, known).predict(rec.phase)
    on_gait = GroundTruthModel(sys_).predict(rec.phase, gait(rec.phase), known.theta_dot(rec.phase))
    np.testing.assert_allclose(tmpl, on_gait, atol=1e-12)


def test_gamma_metrics():
    rng = np.random.default_rng(0)
    truth = rng.standard_normal((100, 3))
    base = truth + rng.standard_normal((100, 3))
    np.testing.assert_allclose(gamma_abs(truth, truth, base), 1.0)
    np.testing.assert_allclose(gamma_abs(base, truth, base), 0.0)
    half = truth + 0.5 * (base - truth)
    np.testing.assert_allclose(gamma_abs(half, truth, base), 0.5)
    np.testing.assert_allclose(gamma_rms(half, truth, base), 0.5)
    np.testing.assert_allclose(gamma_delta([0.9, 0.8], [0.7, 0.8]), [0.2, 0.0])
    with pytest.raises(ValueError, match="same shape"):
        gamma_abs(truth, truth[:5], base)


def test_fit_errors_are_explicit():
    sw = PurcellSwimmer(3)
    gait = purcell_x_extremal_gait()
    rec, sim, known = _record(sw, gait, eta=0.0, cycles=10)
    with pytest.raises(ModelFitError, match="rank"):
        StokesConnectionModel().fit(sim.trajectory(), rec.phase, known)
    ridge = StokesConnectionModel(ridge=1e-6).fit(sim.trajectory(), rec.phase, known)
    assert np.all(np.isfinite(ridge.predict(rec.phase, sim.r, sim.rdot)))
    rec, sim, known = _record(sw, gait, cycles=0.3)
    with pytest.raises(ModelFitError, match="phases"):
        StokesConnectionModel().fit(sim.trajectory(), rec.phase, known)
    tr = sim.trajectory()
    from geogait.data.trajectory import Trajectory

    with pytest.raises(ValueError, match="cost_rate"):
        StokesMetricModel().fit(Trajectory(t=tr.t, r=tr.r, g=tr.g), rec.phase, known)
    with pytest.raises(RuntimeError, match="not fitted"):
        StokesConnectionModel().predict(rec.phase, tr.r, tr.rdot)
    with pytest.raises(ValueError, match="n_phases"):
        StokesConnectionModel(n_phases=2)


def test_misspelt_options_are_refused_by_name():
    """Unknown keywords raise UnknownOptionError naming the closest option, before any work (issue 26, item 8)."""
    from geogait.errors import UnknownOptionError
    from geogait.models.validation import validate

    with pytest.raises(UnknownOptionError, match="did you mean 'ridge'"):
        StokesConnectionModel(ridg=1e-6)
    with pytest.raises(UnknownOptionError, match="did you mean 'derivative'"):
        StokesMetricModel(derivativ=False)
    with pytest.raises(UnknownOptionError, match="StokesConnectionModel.with_options.*'n_phase'"):
        StokesConnectionModel().with_options(n_phase=24)
    assert StokesConnectionModel().with_options(ridge=1e-6).ridge == 1e-6
    # fit_arrays refuses before it looks at the arrays
    with pytest.raises(UnknownOptionError, match="did you mean 'sample_weight'"):
        StokesConnectionModel().fit_arrays(None, None, None, None, None, sample_weights=None)
    with pytest.raises(UnknownOptionError, match="did you mean 'output_names'"):
        StokesMetricModel().fit_arrays(None, None, None, None, None, output_name=["P"])
    # validate refuses what fit_models would not take, before reading the data
    with pytest.raises(UnknownOptionError, match="validate.*did you mean 'connection'"):
        validate(None, conection=StokesConnectionModel())


@pytest.mark.slow
def test_estimation_side_never_imports_simulators():
    # the simulated trial source (geogait.sources.simulated, re-exported by the old geogait.sources.runners)
    # sits above the simulators by design; the sources that read recorded trials do not need them
    estimation = ["geogait", "geogait.models", "geogait.models.stokes", "geogait.data.trajectory",
                  "geogait.phase.fourier", "geogait.phase.phaser", "geogait.phase.gait", "geogait.phase.choice",
                  "geogait.models.fitting", "geogait.models.estimator", "geogait.models.scoring",
                  "geogait.optimize.predict", "geogait.optimize.optimizer", "geogait.optimize.objectives",
                  "geogait.optimize.parametrize", "geogait.data.measure", "geogait.sources.base",
                  "geogait.sources.recorded"]
    code = ("import sys, importlib\n"
            f"for m in {estimation!r}: importlib.import_module(m)\n"
            "bad = [m for m in sys.modules if m.startswith('geogait.systems') or m == 'geogait.models.reference']\n"
            "assert not bad, bad\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
