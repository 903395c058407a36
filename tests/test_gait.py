"""Gait extraction, matched filter, noise covariance, Mahalanobis distance and phase alignment.

Conventions of these tests
--------------------------
* amplitude ``A`` of a reference gait: the largest excursion of any joint from
  its mean, ``max_{phi, i} |theta_ref,i(phi) - mean_i|`` on a fine grid
  (1.922 rad for the 3-link x-extremal gait, 0.6 rad for the serpenoid);
* RMS error of a gait: over 512 evenly spaced phases and all components;
* "executed gait" of a record: ``theta_ref(phi) + mean(delta)``. The driver's
  Ornstein-Uhlenbeck offsets decorrelate over 1/alpha = 20 time units (~3
  cycles), so over 30 cycles their time average is of order
  ``sigma sqrt(2 / (alpha T)) ~ 0.036`` rad per joint: the data really are
  centred there, and no estimator can recover the commanded mean better.
"""

import inspect

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.signal import lfilter

from geogait import FourierSeries, differentiate, fourier_basis
from geogait.phase.gait import (DEFAULT_ORDER, GaitEstimate, _hac_variance, extract_gait,
                          phase_grid, phase_offset)
from geogait.systems import NoisyGaitDriver, purcell_x_extremal_gait, serpenoid_gait

SEEDS = range(10)
GRID = phase_grid(512)
PHASE_JITTER = 0.05  # rad, white error of a phase *estimate* (stand-in for Phaser's)

GAITS = {"purcell3": purcell_x_extremal_gait(), "serpenoid9": serpenoid_gait(8)}


def amplitude(ref):
    return float(np.max(np.abs(ref(GRID) - ref.mean)))


def rms(f, g):
    return float(np.sqrt(np.mean((f(GRID) - g(GRID)) ** 2)))


def _runs(ref, jitter):
    """10 seeded 30-cycle records; extraction with the driver's phase (+ optional jitter)."""
    out = []
    for seed in SEEDS:
        rng = np.random.default_rng(seed)
        rec = NoisyGaitDriver(ref).sample(30, rng)
        phase = rec.phase + (jitter * rng.standard_normal(rec.phase.size) if jitter else 0.0)
        rdot = differentiate(rec.t, rec.r)
        out.append((rec, extract_gait(phase, rec.r, rdot, rec.t)))
    return out


_CACHE = {}


def runs(name, jitter=0.0):
    key = (name, jitter)
    if key not in _CACHE:
        _CACHE[key] = _runs(GAITS[name], jitter)
    return _CACHE[key]


def errors(name, jitter=0.0, against="reference"):
    """Per-seed RMS errors (in % of A) of theta, theta_0 and the integrated omega, (10, 3)."""
    ref = GAITS[name]
    A = amplitude(ref)
    out = []
    for rec, est in runs(name, jitter):
        target = ref if against == "reference" else (lambda p, m=rec.delta.mean(0): ref(p) + m)
        out.append((rms(est.theta, target) / A * 100, rms(est.theta0, target) / A * 100,
                    rms(est.omega_integral, target) / A * 100))
    return np.array(out)


# --------------------------------------------------------------------------
# recovery of the reference gait
# --------------------------------------------------------------------------

def test_recovers_purcell_x_extremal_gait_from_noisy_driver():
    e = errors("purcell3")
    # measured: mean 1.62 % (theta_0 alone: 1.62 %), worst seed 3.56 %; the worst
    # seeds are those whose noise has the largest 30-cycle time average (see the
    # module docstring)
    assert e[:, 0].mean() < 2.0, e[:, 0]
    # against the executed gait the error is an order of magnitude smaller (measured <= 0.29 %)
    ex = errors("purcell3", against="executed")
    assert np.all(ex[:, 0] < 0.5), ex[:, 0]


@pytest.mark.slow
def test_recovers_serpenoid_gait_of_nine_link_swimmer():
    ref = GAITS["serpenoid9"]
    ex = errors("serpenoid9", against="executed")
    assert np.all(ex[:, 0] < 1.0), ex[:, 0]  # measured <= 0.79 %
    # The error against the commanded gait (measured mean 5.7 % of 0.6 rad) is
    # the noise's time average: theta's mean equals mean(delta) to 1e-3 rad.
    for rec, est in runs("serpenoid9"):
        np.testing.assert_allclose(est.theta.mean - ref.mean, rec.delta.mean(0), atol=1e-3)
        np.testing.assert_allclose(est.theta.with_order(1).cos, ref.cos, atol=0.01)
        np.testing.assert_allclose(est.theta.with_order(1).sin, ref.sin, atol=0.01)


def test_period_is_the_mean_phase_rate():
    for rec, est in runs("purcell3")[:3]:
        rate = (rec.phase[-1] - rec.phase[0]) / (rec.t[-1] - rec.t[0])
        assert est.period == pytest.approx(2 * np.pi / rate, rel=1e-12)
        assert est.period == pytest.approx(2 * np.pi, rel=0.01)  # the driver's nominal period
        assert est.n_cycles == pytest.approx(30, rel=0.01)


# --------------------------------------------------------------------------
# the matched filter
# --------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(GAITS))
def test_matched_filter_beats_theta0_with_estimated_phase(name):
    """With a phase *estimate* (driver phase + 0.05 rad white error) theta beats theta_0."""
    for against in ("reference", "executed"):
        e = errors(name, PHASE_JITTER, against)
        assert e[:, 0].mean() < e[:, 1].mean(), e
        assert np.sum(e[:, 0] < e[:, 1]) >= 8, e
    ex = errors(name, PHASE_JITTER, "executed")
    # the gain is material, not rounding (measured: 0.265 vs 0.316 %, 0.572 vs 0.654 %)
    assert ex[:, 0].mean() < 0.93 * ex[:, 1].mean()


@pytest.mark.slow
def test_matched_filter_with_the_drivers_exact_phase():
    """With the driver's own phase: the serpenoid gains; the 3-link gait does not, but is not hurt.

    With the exact phase the velocity fit carries the phase-rate noise
    theta'(phi) (dphi/dt - nu), which is large for the 3-link gait's large
    strokes, while its shape-noise part repeats theta_0's noise. Measured on
    these seeds (vs the executed gait): serpenoid 0.544 % (theta) vs 0.569 %
    (theta_0); 3-link 0.187 % vs 0.184 %, with the integrated velocity alone
    at 0.252 %.
    """
    s = errors("serpenoid9", against="executed")
    assert s[:, 0].mean() < s[:, 1].mean(), s
    assert np.sum(s[:, 0] < s[:, 1]) >= 6, s
    assert errors("serpenoid9")[:, 0].mean() < errors("serpenoid9")[:, 1].mean()
    p = errors("purcell3", against="executed")
    assert p[:, 0].mean() < 1.1 * p[:, 1].mean(), p
    # the weights lean on theta_0 where the integral is worse: theta is much
    # closer to theta_0 than the integral is
    assert p[:, 0].mean() < 0.5 * (p[:, 1].mean() + p[:, 2].mean())


def test_theta_dot_is_exact_time_derivative_of_theta():
    rec, est = runs("purcell3")[0]
    np.testing.assert_array_equal(
        est.theta_dot.coef, (est.theta.derivative() * (2 * np.pi / est.period)).coef)
    # numerically: d/dt theta(2 pi t / period)
    t = np.linspace(0.0, est.period, 97)
    h = 1e-6
    phi = lambda s: 2 * np.pi * s / est.period
    numeric = (est.theta(phi(t + h)) - est.theta(phi(t - h))) / (2 * h)
    np.testing.assert_allclose(est.theta_dot(phi(t)), numeric, atol=1e-7)
    # the raw fits are not self-consistent (that is why the filter exists) ...
    raw = est.theta0.derivative() * (2 * np.pi / est.period)
    assert np.max(np.abs(raw(GRID) - est.omega(GRID))) > 1e-3
    # ... and theta_dot is not simply omega
    assert np.max(np.abs(est.theta_dot(GRID) - est.omega(GRID))) > 1e-3


def test_filter_is_the_documented_combination_of_the_two_fits():
    _, est = runs("purcell3", PHASE_JITTER)[0]
    w = est.filter_weight
    assert w.shape == est.theta.coef.shape
    assert np.all((w >= 0) & (w <= 1)) and np.all(w[0] == 1)
    assert 0.05 < w[1:].mean() < 0.95  # both fits contribute
    np.testing.assert_allclose(est.theta.coef,
                               w * est.theta0.coef + (1 - w) * est.omega_integral.coef, atol=1e-15)
    # theta_0 and omega are the ordinary least-squares fits (checked on an unjittered record)
    rec0, est0 = runs("purcell3")[0]
    rdot = differentiate(rec0.t, rec0.r)
    np.testing.assert_allclose(est0.theta0.coef,
                               FourierSeries.fit(rec0.phase, rec0.r, DEFAULT_ORDER).coef, atol=1e-10)
    np.testing.assert_allclose(est0.omega.coef,
                               FourierSeries.fit(rec0.phase, rdot, DEFAULT_ORDER).coef, atol=1e-10)
    # the integral of omega: its time derivative equals omega without its mean
    d = est0.omega_integral.derivative() * (2 * np.pi / est0.period)
    np.testing.assert_allclose(d.coef[1:], est0.omega.coef[1:], atol=1e-12)
    np.testing.assert_array_equal(est0.omega_integral.mean, est0.theta0.mean)


def test_filter_weights_follow_the_variance_formula_on_white_noise():
    """Independent white noise of known size: on r, s0; on rdot, s1(phi) = s1 sqrt(2) |cos phi|.

    With White's estimator (bandwidth=0) the weights must equal
    w = V1 / (V0 + V1) with V0_j = sum_n G_jn^2 s0^2 and
    V1[a_k] = (period / 2 pi k)^2 sum_n G_{b_k, n}^2 s1(phi_n)^2 (and a <-> b),
    G = (X^T X)^-1 X^T. The phase-dependent velocity noise makes the cos and
    sin coefficients' variances differ (by 3x at k = 1).
    """
    rng = np.random.default_rng(5)
    ref = purcell_x_extremal_gait()
    period, N, s0, s1 = 3.0, 6000, 0.05, 0.15
    t = np.sort(rng.uniform(0, 30 * period, N))
    phase = 2 * np.pi * t / period
    s1n = s1 * np.sqrt(2) * np.abs(np.cos(phase))
    r = ref(phase) + s0 * rng.standard_normal((N, 2))
    rdot = (ref.derivative()(phase) * (2 * np.pi / period)
            + s1n[:, None] * rng.standard_normal((N, 2)))
    est = extract_gait(phase, r, rdot, period=period, order=6, bandwidth=0)
    X = fourier_basis(phase, 6)
    G = np.linalg.solve(X.T @ X, X.T)
    v0 = np.sum(G**2, axis=1) * s0**2
    vw = np.sum(G**2 * s1n**2, axis=1)
    k = np.repeat(np.arange(1, 7), 2)
    partner = np.arange(1, 13) + np.where(np.arange(12) % 2 == 0, 1, -1)
    v1 = (period / (2 * np.pi * k)) ** 2 * vw[partner]
    expected = v1 / (v0[1:] + v1)
    assert abs(expected[1] - expected[0]) > 0.2  # cos and sin differ at k = 1
    np.testing.assert_allclose(est.filter_weight[1:], np.repeat(expected[:, None], 2, 1), atol=0.05)
    # the combination is better than either fit
    e = [rms(f, ref) for f in (est.theta, est.theta0, est.omega_integral)]
    assert e[0] < min(e[1], e[2]), e


def test_hac_variance_is_the_tapered_lag_window_sum():
    """V = sum_l kappa(l) sum_n s_n s_{n+l}, kappa = normalised autocorrelation of the Hann taper."""
    rng = np.random.default_rng(3)
    T = 40
    G, e = rng.standard_normal((3, T)), rng.standard_normal((T, 2))
    s = G.T[:, :, None] * e[:, None, :]
    for L in (1, 5, 13):
        h = np.sin(np.pi * (np.arange(L) + 1) / (L + 1)) ** 2
        kappa = np.correlate(h, h, "full") / np.sum(h**2)  # lags -(L-1) .. L-1
        expected = sum(kappa[lag + L - 1] * np.sum(s[max(0, -lag):T - max(0, lag)]
                                                   * s[max(0, lag):T - max(0, -lag)], axis=0)
                       for lag in range(-L + 1, L))
        np.testing.assert_allclose(_hac_variance(G, e, L), expected, rtol=1e-10, atol=1e-12)


def test_filter_weights_account_for_autocorrelated_shape_noise():
    """Ornstein-Uhlenbeck shape noise (PSD eta^2 / (alpha^2 + w^2)) and white velocity noise s1:
    V0[a_k] = 2 eta^2 / ((alpha^2 + k^2) T_rec), V1[a_k] = 2 s1^2 / (N k^2), so the weight
    w = V1 / (V0 + V1) is the same at every harmonic (0.69 here). White's estimator
    (bandwidth=0) treats the red noise as white and drives the high-harmonic weights to ~0.1."""
    ref = purcell_x_extremal_gait()
    eta, alpha, dt, N, s1 = 0.025, 0.05, 2 * np.pi / 100, 6000, 0.15
    t = dt * np.arange(N)
    k = np.repeat(np.arange(1, 7), 2)[:, None]
    v0 = 2 * eta**2 / (alpha**2 + k**2) / (N * dt)
    v1 = 2 * s1**2 / N / k**2
    predicted = float(np.mean(v1 / (v0 + v1)))
    hac, white = [], []
    for seed in range(3):
        rng = np.random.default_rng(seed)
        c = np.exp(-alpha * dt)
        d = lfilter([eta * np.sqrt(-np.expm1(-2 * alpha * dt) / (2 * alpha))], [1.0, -c],
                    rng.standard_normal((N, 2)), axis=0)
        r = ref(t) + d
        rdot = ref.derivative()(t) + s1 * rng.standard_normal((N, 2))
        hac.append(extract_gait(t, r, rdot, t, order=6).filter_weight[1:])
        white.append(extract_gait(t, r, rdot, t, order=6, bandwidth=0).filter_weight[1:])
    hac, white = np.mean(hac, axis=(0, 2)), np.mean(white, axis=(0, 2))
    assert predicted == pytest.approx(0.69, abs=0.01)
    np.testing.assert_allclose(hac, predicted, atol=0.1)  # measured 0.65 .. 0.71
    assert abs(hac.mean() - predicted) < 0.04
    assert white[-2:].mean() < 0.2 < 0.6 < white[:2].mean()


# --------------------------------------------------------------------------
# noise covariance C(phi)
# --------------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(GAITS))
def test_covariance_is_spd_and_matches_the_realised_noise(name):
    for rec, est in runs(name)[:4]:
        n = est.shape_dim
        C = est.covariance_at(GRID)
        assert C.shape == (GRID.size, n, n)
        np.testing.assert_array_equal(C, np.swapaxes(C, -1, -2))
        assert np.linalg.eigvalsh(C).min() > 0
        # averaged over phase, C equals the realised covariance of the true
        # offsets (about their time average, which the gait absorbs) to ~1 %
        d = rec.delta - rec.delta.mean(0)
        S = d.T @ d / d.shape[0]
        assert np.linalg.norm(C.mean(0) - S) < 0.03 * np.linalg.norm(S)


def test_covariance_averages_to_the_stationary_variance():
    """Over 10 seeds, mean_phi C ~ (1 - b) eta^2 / (2 alpha) I, where b = Var(time average) / sigma^2
    is the part of the noise that the gait estimate absorbs (b = 0.19 for 30 cycles)."""
    drv = NoisyGaitDriver(GAITS["serpenoid9"])
    s2 = drv.stationary_variance
    aT = drv.alpha * 30 * drv.period
    b = 2 / aT * (1 - (1 - np.exp(-aT)) / aT)
    diag, off = [], []
    for rec, est in runs("serpenoid9"):
        Cm = est.covariance_at(GRID).mean(0) / s2
        diag.append(np.diag(Cm))
        off.append(Cm[np.triu_indices(8, 1)])
    diag, off = np.concatenate(diag), np.concatenate(off)
    sem = diag.std(ddof=1) / np.sqrt(diag.size)
    assert abs(diag.mean() - (1 - b)) < 3 * sem, (diag.mean(), 1 - b, sem)
    assert 3 * sem < 0.2  # precise enough to catch e.g. a factor 2 or the missing bias
    assert abs(off.mean()) < 3 * off.std(ddof=1) / np.sqrt(off.size)


def test_covariance_follows_phase_dependent_noise():
    """White offsets of phase-dependent size s(phi) = 0.1 (1 + 0.5 cos(phi - 1)): C(phi) ~ s(phi)^2 I.

    Sampling is irregular in time (and so in phase), so the phase bins hold
    very different numbers of samples; the phase advances uniformly in time
    (it is a phase, not a protophase)."""
    rng = np.random.default_rng(11)
    ref = purcell_x_extremal_gait()
    u = np.linspace(0, 40 * 2 * np.pi, 8000, endpoint=False)
    t = u - 0.6 * np.cos(u)  # time steps proportional to 1 + 0.6 sin u
    phase = t.copy()  # period 2 pi
    size = 0.1 * (1 + 0.5 * np.cos(phase - 1.0))
    r = ref(phase) + size[:, None] * rng.standard_normal((u.size, 2))
    est = extract_gait(phase, r, t=t)
    counts = np.bincount((np.mod(phase, 2 * np.pi) / (2 * np.pi / 32)).astype(int), minlength=32)
    assert counts.max() > 2.5 * counts.min()
    phi = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    expected = (0.1 * (1 + 0.5 * np.cos(phi - 1.0))) ** 2
    C = est.covariance_at(phi)
    np.testing.assert_allclose(C[:, 0, 0], expected, rtol=0.15)
    np.testing.assert_allclose(C[:, 1, 1], expected, rtol=0.15)
    np.testing.assert_allclose(C[:, 0, 1], 0.0, atol=0.1 * expected.mean())
    assert np.argmax(C[:, 0, 0] + C[:, 1, 1]) in range(8, 13)  # the peak at phi = 1 rad


def test_covariance_at_clips_indefinite_interpolation():
    """An entry series that goes negative gives indefinite matrices; covariance_at clips them."""
    theta = purcell_x_extremal_gait()
    # entries (c00, c01, c11): c00 = 1 + 1.5 cos(phi) is negative near phi = pi
    cov = FourierSeries(np.array([[1.0, 0.2, 1.0], [1.5, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    est = GaitEstimate(theta=theta, period=2 * np.pi, covariance=cov, theta0=theta,
                       omega=theta.derivative(), order=5,
                       filter_weight=np.ones_like(theta.coef), covariance_floor=1e-3)
    C = est.covariance_at(GRID)
    assert np.linalg.eigvalsh(C).min() == pytest.approx(1e-3)
    # where the interpolated matrix is already positive definite (eigenvalues
    # above the floor) it is returned unchanged; elsewhere only clipped
    c00 = 1 + 1.5 * np.cos(GRID)
    raw = np.zeros((GRID.size, 2, 2))
    raw[:, 0, 0], raw[:, 0, 1], raw[:, 1, 0], raw[:, 1, 1] = c00, 0.2, 0.2, 1.0
    raw_min = np.linalg.eigvalsh(raw)[:, 0]
    fine = raw_min > 1e-3
    assert 0.2 < fine.mean() < 0.9
    np.testing.assert_allclose(C[fine], raw[fine], atol=1e-12)
    np.testing.assert_allclose(np.linalg.eigvalsh(C[~fine])[:, 1], np.linalg.eigvalsh(raw[~fine])[:, 1],
                               atol=1e-12)
    assert np.isfinite(est.mahalanobis(lambda p: theta(p) + 0.1))


# --------------------------------------------------------------------------
# Mahalanobis distance (eq. 2.22)
# --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def serp_estimate():
    return runs("serpenoid9")[0][1]


def test_mahalanobis_of_the_gait_itself_is_zero(serp_estimate):
    est = serp_estimate
    assert est.mahalanobis(est) == pytest.approx(0.0, abs=1e-20)
    assert est.mahalanobis(est.theta) == pytest.approx(0.0, abs=1e-20)
    assert est.mahalanobis(est.theta(phase_grid(64))) == pytest.approx(0.0, abs=1e-20)


def test_mahalanobis_of_a_constant_shift_matches_direct_integral(serp_estimate):
    est = serp_estimate
    b = np.linspace(-0.05, 0.08, est.shape_dim)

    def integrand(p):
        return b @ np.linalg.solve(est.covariance_at(p), b)

    direct = quad(integrand, 0, 2 * np.pi, limit=200)[0] / (2 * np.pi)
    z = est.mahalanobis(lambda p: est.theta(p) + b)
    assert z == pytest.approx(direct, rel=1e-8)
    # size: Z is of order |b|^2 / sigma^2 (a missing 1 / 2 pi would make it 2 pi times that)
    s2 = NoisyGaitDriver(GAITS["serpenoid9"]).stationary_variance
    assert 0.3 < z / (b @ b / s2) < 3


def test_mahalanobis_is_quadratic_in_the_step_and_vectorised(serp_estimate):
    est = serp_estimate
    phi = phase_grid(128)
    d = 0.03 * np.stack([np.cos(phi + i) for i in range(est.shape_dim)], axis=-1)
    z1 = est.mahalanobis(est.theta(phi) + d)
    assert z1 > 0
    steps = np.array([0.5, 2.0, 3.0])
    batch = est.theta(phi) + steps[:, None, None] * d  # (3, N, n)
    zs = est.mahalanobis(batch)
    assert zs.shape == (3,)
    np.testing.assert_allclose(zs, steps**2 * z1, rtol=1e-10)
    # a callable with the same phases agrees with the array form
    f = lambda p: est.theta(p) + 0.03 * np.stack([np.cos(p + i) for i in range(est.shape_dim)], -1)
    assert est.mahalanobis(f, n_phases=128) == pytest.approx(z1, rel=1e-12)


def test_mahalanobis_rejects_bad_input(serp_estimate):
    est = serp_estimate
    with pytest.raises(ValueError, match=r"shapes \(\.\.\., 64, 8\)"):
        est.mahalanobis(np.zeros((64, 3)))
    with pytest.raises(ValueError, match="n_phases=32 but the samples have N = 64"):
        est.mahalanobis(np.zeros((64, 8)), n_phases=32)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., N, n\)"):
        est.mahalanobis(np.zeros(8))


# --------------------------------------------------------------------------
# alignment
# --------------------------------------------------------------------------

def _circ(a, b):
    return abs(np.angle(np.exp(1j * (a - b))))


@pytest.mark.slow
@pytest.mark.parametrize("true", [1.3, -0.003, -0.02, 2 * np.pi - 0.004, np.pi - 0.002,
                                  np.pi + 0.002, 7.5, -4.0])
def test_phase_offset_recovers_known_offsets_including_wraps(true):
    rec, _ = runs("purcell3")[0]
    ref = GAITS["purcell3"]
    c = phase_offset(ref, rec.phase - true, rec.r)
    assert -np.pi <= c < np.pi
    assert _circ(c, true) < 0.01, (c, true)


def test_phase_offset_on_serpenoid_and_precision():
    rec, _ = runs("serpenoid9")[1]
    ref = GAITS["serpenoid9"]
    c = phase_offset(ref, rec.phase + 1.3, rec.r)
    assert _circ(c, -1.3) < 0.01
    # noiseless data: essentially exact
    p = np.linspace(0, 12, 300)
    for true in (0.7, -0.02, 0.02, np.pi + 0.01):
        assert _circ(phase_offset(ref, p - true, ref(p)), true) < 1e-6


def test_aligned_to_expresses_the_estimate_in_reference_phase():
    rec, _ = runs("purcell3")[2]
    ref = GAITS["purcell3"]
    est = extract_gait(rec.phase + 2.0, rec.r, t=rec.t)  # an estimator's phase, 2 rad ahead
    assert rms(est.theta, ref) > 0.5  # unaligned, it is far from the reference
    aligned, c = est.aligned_to(ref)
    assert _circ(c, -2.0) < 0.01
    assert rms(aligned.theta, ref) / amplitude(ref) < 0.04
    assert _circ(c, phase_offset(ref, rec.phase + 2.0, rec.r)) < 0.01
    # every series moved together; the data's phase + c is the reference's phase
    psi = rec.phase + 2.0 + c
    np.testing.assert_allclose(aligned.offsets(psi, rec.r), est.offsets(rec.phase + 2.0, rec.r),
                               atol=1e-12)
    np.testing.assert_allclose(aligned.covariance_at(GRID), est.covariance_at(GRID - c), atol=1e-12)
    np.testing.assert_allclose(aligned.theta_dot(GRID), est.theta_dot(GRID - c), atol=1e-12)
    np.testing.assert_allclose(aligned.theta0(GRID), est.theta0(GRID - c), atol=1e-12)


# --------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def small_record():
    return NoisyGaitDriver(GAITS["purcell3"]).sample(6, np.random.default_rng(0))


def test_offsets_and_input_validation(small_record):
    rec = small_record
    est = extract_gait(rec.phase, rec.r, t=rec.t)
    np.testing.assert_allclose(est.offsets(rec.phase, rec.r), rec.r - est.theta(rec.phase))
    with pytest.raises(ValueError, match=r"r must have shape \(601, 2\)"):
        est.offsets(rec.phase, rec.r[:, :1])

    ph, r, t = rec.phase, rec.r, rec.t
    cases = [
        (dict(phase=ph, r=r[:-1], t=t), r"r must have shape \(601, n\)"),
        (dict(phase=ph, r=r, rdot=r[:, :1], t=t), r"rdot must have shape \(601, 2\)"),
        (dict(phase=ph, r=r, t=t[:-1]), r"t must have shape \(601,\)"),
        (dict(phase=ph, r=np.where(np.arange(601)[:, None] == 7, np.nan, r), t=t),
         "r has NaN or inf at sample 7"),
        (dict(phase=np.where(np.arange(601) == 3, np.nan, ph), r=r, t=t),
         "phase has NaN or inf at sample 3"),
        (dict(phase=ph[:201], r=r[:201], t=t[:201]), r"only [\d.]+ cycles .* at least 3 cycles"),
        (dict(phase=ph, r=r, t=t, order=60), r"order=60 is too high for the data"),
        (dict(phase=ph, r=r, t=t, order=2.5), "order must be an integer"),
        (dict(phase=-ph, r=r, t=t), "the phase must advance"),
        (dict(phase=ph, r=r), "give rdot .* or t"),
        (dict(phase=ph, r=r, rdot=r), "t .* is needed to estimate the period"),
        (dict(phase=ph, r=r, t=t, n_bins=2000), "phase bins receive no samples"),
        (dict(phase=ph, r=r, t=t, n_bins=4, cov_order=2), "cov_order=2 needs at least 5 phase bins"),
        (dict(phase=ph, r=r, t=t[::-1].copy()), "t is not strictly increasing"),
        (dict(phase=ph, r=r, t=t, bandwidth=-1), "bandwidth must be finite and >= 0"),
        (dict(phase=ph, r=r, t=t, period=0.0), "period must be positive"),
    ]
    for kwargs, match in cases:
        with pytest.raises(ValueError, match=match):
            extract_gait(**kwargs)
    # with rdot and a known period, t is not needed
    est2 = extract_gait(ph, r, differentiate(t, r), period=2 * np.pi)
    assert est2.period == 2 * np.pi
    # a gap in phase coverage limits the order
    keep = np.mod(ph, 2 * np.pi) < 5.0
    with pytest.raises(ValueError, match="leave a gap of"):
        extract_gait(ph[keep], r[keep], t=t[keep])


def test_phase_offset_validation(small_record):
    rec = small_record
    ref = GAITS["purcell3"]
    with pytest.raises(ValueError,
                       match=r"reference\(phi\) must map phases \(T,\) to shapes \(T, 3\)"):
        phase_offset(ref, rec.phase, np.zeros((rec.phase.size, 3)))
    with pytest.raises(ValueError, match="grid must be >= 8"):
        phase_offset(ref, rec.phase, rec.r, grid=4)
    with pytest.raises(TypeError, match="reference must be a callable"):
        phase_offset(np.zeros(3), rec.phase, rec.r)


def test_every_parameter_is_documented():
    for fn in (extract_gait, phase_offset, GaitEstimate.mahalanobis, GaitEstimate.aligned_to):
        doc = inspect.getdoc(fn)
        for name in inspect.signature(fn).parameters:
            if name != "self":
                assert name in doc, (fn.__name__, name)
    with pytest.raises(TypeError):
        extract_gait(np.zeros(10), np.zeros((10, 2)), orders=3)


# -- the one Mahalanobis distance, the state protocol, errors -----------------------------------

def test_mahalanobis_distance_matches_an_explicit_loop_and_is_what_the_estimate_uses(serp_estimate):
    from geogait.phase.gait import mahalanobis_distance

    est = serp_estimate
    rng = np.random.default_rng(3)
    N, n = 64, est.shape_dim
    phi = phase_grid(N)
    precision = np.linalg.inv(est.covariance_at(phi))
    deltas = 0.02 * rng.standard_normal((2, 3, N, n))
    loop = np.array([[np.mean([d[j] @ precision[j] @ d[j] for j in range(N)]) for d in row] for row in deltas])
    z = mahalanobis_distance(deltas, precision)
    assert z.shape == (2, 3)
    np.testing.assert_allclose(z, loop, rtol=1e-12)
    assert isinstance(mahalanobis_distance(deltas[0, 0], precision), float)
    # GaitEstimate.mahalanobis is this function with C^-1 from the clipped eigendecomposition
    np.testing.assert_allclose(est.mahalanobis(est.theta(phi) + deltas[0]), loop[0], rtol=1e-10)
    np.testing.assert_allclose(est.precision_at(phi) @ est.covariance_at(phi), np.broadcast_to(np.eye(n), (N, n, n)),
                               atol=1e-8)
    # isotropic noise: Z is the mean squared offset over sigma^2
    iso = np.broadcast_to(np.eye(n) / 0.04, (N, n, n))
    assert mahalanobis_distance(deltas[0, 0], iso) == pytest.approx(np.mean(np.sum(deltas[0, 0] ** 2, -1)) / 0.04,
                                                                     rel=1e-12)


def test_mahalanobis_distance_rejects_mismatched_shapes():
    from geogait.phase.gait import GaitError, mahalanobis_distance

    with pytest.raises(GaitError, match=r"precision must have shape \(\.\.\., 8, 2, 2\)"):
        mahalanobis_distance(np.zeros((8, 2)), np.zeros((8, 3, 3)))
    with pytest.raises(ValueError, match=r"delta must have shape \(\.\.\., N, n\)"):
        mahalanobis_distance(np.zeros(8), np.zeros((8, 1, 1)))


def test_gait_estimate_round_trip_through_a_file_is_bit_identical(serp_estimate, tmp_path):
    from geogait.data.fileio import load_state, save_state

    est = serp_estimate
    save_state(tmp_path / "gait.npz", est.to_state())
    back = GaitEstimate.from_state(load_state(tmp_path / "gait.npz"))
    phi = np.random.default_rng(8).uniform(-30, 30, 300)  # new phases
    assert np.array_equal(back(phi), est(phi))
    assert np.array_equal(back.theta_dot(phi), est.theta_dot(phi))
    assert np.array_equal(back.covariance_at(phi), est.covariance_at(phi))
    assert np.array_equal(back.omega_integral(phi), est.omega_integral(phi))
    assert np.array_equal(back.filter_weight, est.filter_weight)
    other = est.theta(phase_grid(64)) + 0.01
    assert back.mahalanobis(other) == est.mahalanobis(other)
    assert (back.period, back.order, back.covariance_floor, back.n_cycles) == (
        est.period, est.order, est.covariance_floor, est.n_cycles)


def test_gait_estimate_from_state_refuses_malformed_states(serp_estimate):
    from geogait.data.fileio import FileFormatError

    good = serp_estimate.to_state()
    nan_cycles = GaitEstimate.from_state({**good, "n_cycles": float("nan")})  # unknown cycle count is allowed
    assert np.isnan(nan_cycles.n_cycles)
    bad_cov = {"kind": "FourierSeries", "coef": np.zeros((5, 3))}
    for change, match in [({"period": -1.0}, "period must be positive"),
                          ({"covariance": bad_cov}, "n\\(n\\+1\\)/2"),
                          ({"filter_weight": np.zeros((3, 8))}, "filter_weight must have the shape"),
                          ({"order": 8.0}, "'order' must be int"),
                          ({"theta": None}, "expected a dict"),
                          ({"kind": "Phaser"}, "not 'GaitEstimate'")]:
        with pytest.raises(FileFormatError, match=match):
            GaitEstimate.from_state({**good, **change})


def test_gait_errors_are_geogait_errors_and_the_cycle_rule_is_named(small_record):
    from geogait.errors import GeogaitError
    from geogait.phase.gait import GAIT_MIN_CYCLES, GaitError, GaitTypeError

    assert GAIT_MIN_CYCLES == 3.0
    rec = small_record
    cut = int(rec.t.size * (GAIT_MIN_CYCLES - 0.5) / 6)  # 2.5 of the record's 6 cycles
    with pytest.raises(GaitError, match="at least 3 cycles") as exc:
        extract_gait(rec.phase[:cut], rec.r[:cut], t=rec.t[:cut])
    assert isinstance(exc.value, GeogaitError) and isinstance(exc.value, ValueError)
    with pytest.raises(GaitTypeError) as exc:
        phase_offset(np.zeros(3), rec.phase, rec.r)
    assert isinstance(exc.value, GeogaitError) and isinstance(exc.value, TypeError)
