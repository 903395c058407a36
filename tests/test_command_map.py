"""The commanded -> executed gait map (geogait.optimize.command_map; issue 12, item 2).

Exact checks: a synthetic pure delay on the gait grid (posterior formula), a delay of whole samples in
the time series, a known FIR filter against scipy.signal.freqz, the identity bit for bit. Physics: the
first-order servo's exact sampled response, a new gait's executed shape against the plant's own
periodic response, the rate-limited servo's small changes against trials at the new gait.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import freqz, lfilter

from geogait.optimize.command_map import (PRIOR_STD, CommandMap, _interpolate_gait, fir_response, harmonics, observed_pair,
                                 phase_derivative)
from geogait.errors import InputError, InputTypeError
from geogait.data.fileio import FileFormatError, load_state, save_state
from geogait.phase.fourier import FourierSeries
from geogait.phase.gait import phase_grid
from geogait.optimize.parametrize import EllipseBumps
from geogait.systems import (KinematicPlant, NoisyGaitDriver, PurcellSwimmer, ServoPlant, purcell_x_extremal_gait,
                             reciprocal_gait)

N = 128
PSI = phase_grid(N)
PERIOD, SAMPLES = 2 * np.pi, 100
H = PERIOD / SAMPLES
TAU = 0.1 * PERIOD
GAIT = purcell_x_extremal_gait(0.5)


def exact_servo(k):
    """The ServoPlant's exact response at harmonic k as sampled: (1 - a) / (1 - a e^{-i w h})."""
    a = np.exp(-H / TAU)
    return (1 - a) / (1 - a * np.exp(-1j * 2 * np.pi * np.asarray(k) / PERIOD * H))


def servo(max_rate=None):
    return ServoPlant(KinematicPlant(PurcellSwimmer(3)), time_constant=TAU, max_rate=max_rate)


def run(plant, gait, seed, cycles=30):
    rec = NoisyGaitDriver(gait).sample(cycles, np.random.default_rng(seed))
    return plant.run(rec.t, rec.r).trajectory(), rec.phase


def periodic_response(plant, gait, cycles=8):
    """The plant's noise-free response to a periodic gait: its last cycle, on the grid."""
    t = H * np.arange(cycles * SAMPLES + 1)
    y = plant.executed(t, gait(t))
    return FourierSeries.fit(t[-SAMPLES - 1:-1] % PERIOD, y[-SAMPLES - 1:-1], 40)(PSI)


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def random_gait(rng, n=2, order=20, scale=0.1):
    return FourierSeries(rng.standard_normal((2 * order + 1, n)) * scale)


# ---------------------------------------------------------------------------------------------
# the identity


def test_unfitted_map_is_the_identity_bit_for_bit():
    m = CommandMap(2)
    c = GAIT(PSI)
    batch = np.stack([c, 2 * c, c + 0.3])
    assert m.is_identity
    out = m.predict(batch)
    assert np.array_equal(out, batch) and out is not batch
    e0 = c + 0.01
    np.testing.assert_array_equal(m.predict_change(c, e0, batch), e0 + (batch - c))
    np.testing.assert_array_equal(m.gain, np.ones_like(m.gain))


@pytest.mark.slow
def test_identity_plant_with_recorded_set_points_is_exactly_the_identity():
    plant = KinematicPlant(PurcellSwimmer(3))
    m = CommandMap(2)
    traj, phase = run(plant, GAIT, 0)
    pair = m.add_trial(traj, phase, GAIT)
    assert m.is_identity  # the time series gives 1 to ~1e-13, within IDENTITY_TOLERANCE
    cand = GAIT(PSI) + EllipseBumps(2, 10).shapes(EllipseBumps(2, 10).pack(u=np.full((2, 10), 0.05)), PSI)
    assert np.array_equal(m.predict(cand), cand)
    # the executed estimate equals the set-points' by the same estimator, so no noise floor at all
    assert rms(m.predict_change(pair.commanded, pair.executed, cand) - cand) < 1e-12


@pytest.mark.slow
def test_identity_plant_from_gait_pairs_alone_is_within_the_noise_floor():
    plant = KinematicPlant(PurcellSwimmer(3))
    m = CommandMap(2, use_series=False)
    for seed in range(3):
        traj, phase = run(plant, GAIT, seed)
        pair = observed_pair(traj, phase, GAIT)
        m.update(GAIT(PSI), pair.executed, executed_order=pair.order)  # the nominal commanded gait
    G = m.gain
    assert np.max(np.abs(G[[1, 3, 5]] - 1)) < 0.05  # measured 0.03 (the gait's harmonics)
    cand = 1.1 * GAIT(PSI)
    floor = rms(pair.executed - GAIT(PSI))  # the executed estimate's own noise, mostly its mean: 0.02-0.07 rad
    assert floor < 0.1
    assert rms(m.predict_change(GAIT(PSI), pair.executed, cand) - cand) < floor + 0.01


# ---------------------------------------------------------------------------------------------
# exact linear filters


def test_pure_delay_on_the_grid_matches_the_posterior_formula():
    rng = np.random.default_rng(3)
    d = 0.3  # phase delay: executed(psi) = commanded(psi - d), G_k = exp(-i k d)
    m = CommandMap(2, use_series=False)
    S = np.zeros((N // 2, 2))
    num = np.zeros((N // 2, 2), complex)
    for _ in range(3):
        g = random_gait(rng)
        c, e = g(PSI), g(PSI - d)
        m.update(c, e)
        C = harmonics(c, axis=0)[:N // 2]
        noise = np.where(np.arange(N // 2) == 0, m.mean_noise, m.gait_noise)[:, None] ** 2
        S += np.abs(C) ** 2 / noise
        num += np.exp(-1j * np.arange(N // 2) * d)[:, None] * np.abs(C) ** 2 / noise
    w0 = 1 / PRIOR_STD**2
    expected = (num + w0) / (S + w0)
    expected[0] = expected[0].real
    np.testing.assert_allclose(m.gain, expected, rtol=1e-10, atol=1e-14)
    k = np.arange(21)
    # shrinkage towards 1 by about w0 / S ~ 1e-3 at these amplitudes (|C_k| ~ 0.05)
    np.testing.assert_allclose(m.gain[k], np.exp(-1j * k * d)[:, None] * np.ones((1, 2)), atol=5e-3)
    assert np.all(m.gain[21:] == 1)  # never excited: the prior, exactly
    new = random_gait(rng)
    assert rms(m.predict(new(PSI)) - new(PSI - d)) < 1e-3 * rms(new(PSI))


def test_time_series_identifies_a_delay_of_whole_samples_exactly():
    rng = np.random.default_rng(1)
    t = H * np.arange(20 * SAMPLES)
    u = np.cumsum(rng.standard_normal((t.size, 2)), axis=0) * 0.01 + np.sin(t)[:, None]
    for D in (3, -1):  # -1: the executed joint leads its set-point by one sample (a late time stamp)
        y = np.roll(u, D, axis=0)
        y[:max(D, 0)] = u[0]
        if D < 0:
            y[D:] = u[-1]
        G, var = fir_response(t, u, y, period=PERIOD, n_harmonics=30)
        k = np.arange(31)
        np.testing.assert_allclose(G, np.exp(-1j * 2 * np.pi * k / PERIOD * D * H)[:, None] * np.ones((1, 2)),
                                   atol=1e-9)


def test_time_series_matches_freqz_of_a_known_filter():
    rng = np.random.default_rng(2)
    b = np.array([0.5, 0.3, -0.1, 0.2, 0.1])  # a causal FIR filter: within the fitted taps
    t = H * np.arange(10 * SAMPLES)
    u = rng.standard_normal((t.size, 1))
    y = lfilter(b, [1.0], u, axis=0)
    G, var = fir_response(t, u, y, period=PERIOD, n_harmonics=49)
    _, expected = freqz(b, worN=2 * np.pi * np.arange(50) / PERIOD * H)  # independent: scipy's response
    np.testing.assert_allclose(G[:, 0], expected, atol=1e-9)
    assert np.all(np.isinf(var[50:])) if var.shape[0] > 50 else True
    G2, var2 = fir_response(t, u, y, period=PERIOD, n_harmonics=50)  # k = 50 is the sampling Nyquist
    assert np.isinf(var2[50, 0]) and np.all(np.isfinite(var2[:50]))


@pytest.mark.slow
def test_time_series_error_variance_is_calibrated_under_sensor_noise():
    plant = servo()
    z = []
    for seed in range(3):
        traj, _ = run(plant, GAIT, seed)
        rng = np.random.default_rng(100 + seed)
        y = traj.r[:, traj.actuated_mask] + 1e-3 * rng.standard_normal(traj.r.shape)
        G, var = fir_response(traj.t, traj.commanded, y, period=PERIOD, n_harmonics=40)
        z.append(np.abs(G - exact_servo(np.arange(41))[:, None]) / np.sqrt(var))
    z = np.concatenate(z)
    assert 0.7 < np.sqrt(np.mean(z**2)) < 1.4  # measured 1.02
    assert np.mean(z > 4) < 0.02


def test_time_series_on_jittered_time_stamps_is_resampled():
    rng = np.random.default_rng(12)
    rec = NoisyGaitDriver(GAIT).sample(30, rng)
    t = rec.t + rng.uniform(-0.1, 0.1, rec.t.size) * H  # steps vary by +-20 %: resampled before the fit
    y = servo().executed(t, rec.r)  # the servo's exact response to the set-points at those times
    G, _ = fir_response(t, rec.r, y, period=PERIOD, n_harmonics=10)
    np.testing.assert_allclose(G, exact_servo(np.arange(11))[:, None] * np.ones((1, 2)), atol=1e-2)  # 3e-3


# ---------------------------------------------------------------------------------------------
# the first-order servo


@pytest.mark.slow
def test_first_order_servo_gains_after_one_and_three_trials():
    plant = servo()
    k = np.arange(1, 11)
    series, pairs = CommandMap(2), CommandMap(2, use_series=False)
    errors = []
    for seed in range(3):
        traj, phase = run(plant, GAIT, seed)
        pair = series.add_trial(traj, phase, GAIT)
        pairs.update(pair.commanded, pair.executed, executed_order=pair.order)
        errors.append(np.max(np.abs(series.gain[k] - exact_servo(k)[:, None])))
    assert errors[0] < 5e-4 and errors[-1] < 5e-4  # measured 8e-5 after 1 and 3 (the start-up transient)
    assert np.max(np.abs(series.linear_gain[k] - exact_servo(k)[:, None])) < 5e-4
    report = series.summary()
    np.testing.assert_allclose(report["magnitude"][1][1], abs(exact_servo(1)), atol=1e-3)
    np.testing.assert_allclose(report["phase_lag"][0][1], -np.angle(exact_servo(1)), atol=1e-3)  # lags: > 0
    # the continuous-time 1 / (1 + i w tau) in magnitude (the plant's hold adds a half-sample advance)
    np.testing.assert_allclose(np.abs(series.gain[k]), np.abs(1 / (1 + 1j * k * TAU))[:, None] * np.ones((1, 2)),
                               rtol=0.02)
    # gait pairs alone: the gait's own harmonics 1, 3, 5 only
    excited = np.abs(pairs.gain[[1, 3, 5]] - exact_servo([1, 3, 5])[:, None])
    assert np.max(excited[:2]) < 0.01 and np.max(excited) < 0.3  # measured 0.0006, 0.002, 0.1
    assert np.all(pairs.gain[9:] == 1)  # above the estimates' Fourier order (8): the prior, exactly


@pytest.mark.slow
def test_servo_map_predicts_a_new_gait_far_better_than_the_identity():
    plant = servo()
    m = CommandMap(2)
    traj, phase = run(plant, GAIT, 7)
    m.add_trial(traj, phase, GAIT)
    bumps = EllipseBumps(2, 10)
    u = np.random.default_rng(8).standard_normal((2, 10)) * 0.1

    def new(phi):
        return (reciprocal_gait(2, [0, 1], 0.7)(phi)
                + bumps.shapes(bumps.pack(u=u), np.ravel(phi)).reshape(np.shape(phi) + (2,)))

    truth = periodic_response(plant, new)
    err_map, err_identity = rms(m.predict(new(PSI)) - truth), rms(new(PSI) - truth)
    assert err_identity > 0.2 and err_map < 1e-3  # measured 0.29 and 6e-5
    # and its phase derivative, against the derivative of the plant's response
    d_truth = phase_derivative(truth)
    d_pred = m.predict_change_derivative(phase_derivative(GAIT(PSI)), m.predict(phase_derivative(GAIT(PSI))),
                                         bumps.phase_derivative(bumps.pack(u=u), PSI)
                                         + reciprocal_gait(2, [0, 1], 0.7).derivative()(PSI))
    # the plant's 100 samples per cycle alias the bumps' harmonics above 50 onto 30-50: compare k <= 20
    low = np.arange(N // 2 + 1) <= 20
    d_pred, d_truth = (np.fft.irfft(np.fft.rfft(x, axis=0) * low[:, None], n=N, axis=0) for x in (d_pred, d_truth))
    assert rms(d_pred - d_truth) < 3e-3 * rms(d_truth)  # measured 1.1e-3 (the gains' 1e-4 errors times k)


# ---------------------------------------------------------------------------------------------
# the rate-limited servo


@pytest.mark.slow
def test_rate_limited_servo_predict_change_beats_identity_and_scratch():
    plant = servo(max_rate=0.6)  # binds on 28 % of the cycle at scale 0.5

    def scaled(s):
        return lambda phi: s * purcell_x_extremal_gait(1.0)(phi)

    m = CommandMap(2)
    for seed, s in enumerate((0.4, 0.6, 0.5)):
        traj, phase = run(plant, scaled(s), seed)
        pair = m.add_trial(traj, phase, scaled(s))
    bumps = EllipseBumps(2, 10)
    u = np.random.default_rng(9).standard_normal((2, 10)) * 0.005

    def new(phi):
        return scaled(0.5)(phi) + bumps.shapes(bumps.pack(u=u), np.ravel(phi)).reshape(np.shape(phi) + (2,))

    truth = np.mean([observed_pair(*run(plant, new, 20 + i), new).executed for i in range(4)], axis=0)

    def err(x):  # harmonics k >= 1: the trial's mean offset is driver noise (~0.03 rad)
        return rms((x - x.mean(0)) - (truth - truth.mean(0)))

    c1 = new(PSI)
    change = err(m.predict_change(pair.commanded, pair.executed, c1))
    assert change < 0.5 * err(m.predict(c1))  # measured 0.0023 vs 0.028
    assert change < 0.5 * err(pair.executed + (c1 - pair.commanded))  # unmapped change: 0.0063
    assert err(c1) > 0.3  # identity


# ---------------------------------------------------------------------------------------------
# pooling, derivatives, batches, state


def test_pool_joints_shares_one_gain_and_unpooled_keeps_them_apart():
    rng = np.random.default_rng(4)
    G_true = np.array([0.8 - 0.2j, 0.5 - 0.4j])
    pooled, apart = CommandMap(2, pool_joints=True, use_series=False), CommandMap(2, use_series=False)
    S = np.zeros((N // 2, 2))
    for _ in range(2):
        c = random_gait(rng, scale=0.5)(PSI)
        C = np.fft.rfft(c, axis=0)
        C[1:N // 2] *= G_true
        e = np.fft.irfft(C, n=N, axis=0)
        pooled.update(c, e)
        apart.update(c, e)
        S += np.abs(harmonics(c, axis=0)[:N // 2]) ** 2 / apart.gait_noise**2
    np.testing.assert_allclose(apart.gain[1:20], np.broadcast_to(G_true, (19, 2)), atol=1e-3)
    assert np.array_equal(pooled.gain[:, 0], pooled.gain[:, 1])
    w0 = 1 / PRIOR_STD**2  # one prior, and each joint's information weighted by its excitation
    expected = (S[1:20] @ G_true + w0) / (S[1:20].sum(axis=1) + w0)
    np.testing.assert_allclose(pooled.gain[1:20, 0], expected, rtol=1e-10)


def test_phase_derivative_and_interpolation_are_exact_on_trigonometric_polynomials():
    x = np.column_stack([np.sin(3 * PSI) + 0.2, np.cos(PSI) - 0.5 * np.sin(7 * PSI)])
    phi = np.random.default_rng(0).uniform(-20, 20, 50)  # unwrapped phases of samples
    np.testing.assert_allclose(_interpolate_gait(x, phi),
                               np.column_stack([np.sin(3 * phi) + 0.2, np.cos(phi) - 0.5 * np.sin(7 * phi)]),
                               atol=1e-12)
    dx = np.column_stack([3 * np.cos(3 * PSI), -np.sin(PSI) - 3.5 * np.cos(7 * PSI)])
    np.testing.assert_allclose(phase_derivative(x), dx, atol=1e-12)
    m = CommandMap(2, use_series=False)
    rng = np.random.default_rng(5)
    g = random_gait(rng)
    m.update(g(PSI), g(PSI - 0.2) * 0.9)
    c0, e0, c1 = g(PSI), g(PSI - 0.2) * 0.9, random_gait(rng)(PSI)
    np.testing.assert_allclose(m.predict_change_derivative(phase_derivative(c0), phase_derivative(e0),
                                                           phase_derivative(c1)),
                               phase_derivative(m.predict_change(c0, e0, c1)), atol=1e-12)


def test_predictions_are_batched_over_leading_axes():
    rng = np.random.default_rng(6)
    m = CommandMap(2, use_series=False)
    g = random_gait(rng)
    m.update(g(PSI), g(PSI - 0.1))
    batch = np.stack([[random_gait(rng)(PSI) for _ in range(3)] for _ in range(2)])  # (2, 3, N, 2)
    out = m.predict(batch)
    changed = m.predict_change(g(PSI), g(PSI - 0.1), batch)
    assert out.shape == changed.shape == batch.shape
    for i in range(2):
        for j in range(3):
            np.testing.assert_allclose(out[i, j], m.predict(batch[i, j]), rtol=0, atol=1e-15)
            np.testing.assert_allclose(changed[i, j], m.predict_change(g(PSI), g(PSI - 0.1), batch[i, j]),
                                       rtol=0, atol=1e-15)


def test_state_round_trip_through_a_state_file(tmp_path):
    m = CommandMap(2, forgetting=0.9)
    traj, phase = run(servo(), GAIT, 11, cycles=10)
    pair = m.add_trial(traj, phase, GAIT)
    path = tmp_path / "map.npz"
    save_state(path, {"map": m.to_state()})
    back = CommandMap.from_state(load_state(path)["map"])
    cand = 1.2 * GAIT(PSI)
    assert np.array_equal(back.predict(cand), m.predict(cand))
    assert np.array_equal(back.predict_change(pair.commanded, pair.executed, cand),
                          m.predict_change(pair.commanded, pair.executed, cand))
    assert back.summary() == m.summary() and back.history == m.history
    unfitted = CommandMap.from_state(CommandMap(3).to_state())
    assert unfitted.is_identity and unfitted.n_joints == 3
    with pytest.raises(FileFormatError):
        CommandMap.from_state({**m.to_state(), "kind": "Other"})
    with pytest.raises(FileFormatError):
        CommandMap.from_state({**m.to_state(), "den_pair": -m.to_state()["den_pair"] - 1})


def test_forgetting_weighs_the_newest_trial_more():
    rng = np.random.default_rng(7)
    g = random_gait(rng)
    c = g(PSI)
    old, new = 0.5 * c, 0.9 * c  # two plants in turn: gain 0.5, then 0.9
    keep, forget = CommandMap(2, use_series=False), CommandMap(2, use_series=False, forgetting=0.1)
    for m in (keep, forget):
        m.update(c, old).update(c, new)
    assert abs(keep.gain[1, 0] - 0.7) < 1e-3
    assert abs(forget.gain[1, 0] - (0.1 * 0.5 + 0.9) / 1.1) < 1e-3


# ---------------------------------------------------------------------------------------------
# input validation


def test_bad_inputs_are_refused_with_clear_messages():
    m = CommandMap(2)
    c = GAIT(PSI)
    with pytest.raises(InputError, match="even number"):
        m.update(c[:-1], c[:-1])
    with pytest.raises(InputError, match=r"\(N, 2\)"):
        m.update(np.zeros((N, 3)), np.zeros((N, 3)))
    bad = c.copy()
    bad[5, 1] = np.nan
    with pytest.raises(InputError, match="not finite"):
        m.update(c, bad)
    with pytest.raises(InputError, match="same grid"):
        m.update(c, c[::2])
    with pytest.raises(InputError, match="give the trajectory"):
        m.update(c, c, phase=np.zeros(10))
    with pytest.raises(InputError, match="same phase grid"):
        m.predict_change(c, c, c[::2])
    with pytest.raises(InputError, match="broadcast"):
        m.predict_change(c, np.stack([c, c]), np.stack([c, c, c]))
    with pytest.raises(InputTypeError):
        CommandMap(2.5)
    with pytest.raises(InputError):
        CommandMap(2, forgetting=1.5)
    with pytest.raises(InputTypeError):
        CommandMap(2, pool_joints="yes")
    with pytest.raises(InputError):
        CommandMap(2, gait_noise=-1)
    traj, phase = run(servo(), GAIT, 0, cycles=5)
    with pytest.raises(InputError, match="phase must be"):
        m.update(c, c, trajectory=traj, phase=phase[:-1])
    assert m.n_trials == 0 and m.max_harmonic is None and m.is_identity  # a refused trial changes nothing
    with pytest.raises(InputError, match="3 joints"):
        CommandMap(3).update(np.zeros((N, 3)), np.zeros((N, 3)), trajectory=traj)
    with pytest.raises(InputTypeError):
        m.update(c, c, trajectory="trial.csv")
    short, _ = run(servo(), GAIT, 0, cycles=2)  # under MIN_SERIES_PERIODS: the pair only, and said so
    m2 = CommandMap(2).update(c, c, trajectory=short)
    assert m2.history[-1]["series"] is False
