"""The noisy shape driver of eq. 2.18."""

import numpy as np
import pytest

from geogait import FourierSeries
from geogait.systems import NoisyGaitDriver, PurcellSwimmer, purcell_x_extremal_gait, simulate_gait


def test_noiseless_driver_reproduces_reference():
    gait = purcell_x_extremal_gait()
    drv = NoisyGaitDriver(gait, eta=0.0, period=3.0, samples_per_cycle=50)
    rec = drv.sample(4, np.random.default_rng(0))
    assert rec.t.shape == (201,)
    np.testing.assert_allclose(rec.phase, 2 * np.pi * rec.t / 3.0, atol=1e-12)
    np.testing.assert_allclose(rec.r, gait(2 * np.pi * rec.t / 3.0), atol=1e-12)
    np.testing.assert_allclose(rec.r[-1], rec.r[0], atol=1e-12)  # whole cycles close up


def test_delta_variance_matches_stationary_value():
    """Sample variance of delta over many independent runs vs eta^2 / (2 alpha)."""
    drv = NoisyGaitDriver(lambda p: np.zeros(p.shape + (3,)), alpha=0.05, eta=0.025)
    rng = np.random.default_rng(1)
    # the mean square of delta about zero is an unbiased estimate of the stationary variance
    # (runs start from the stationary law); its sampling error comes from the spread over runs
    about_zero = np.array([np.mean(drv.sample(10, rng).delta ** 2) for _ in range(300)])
    m0, s0 = about_zero.mean(), about_zero.std(ddof=1) / np.sqrt(about_zero.size)
    # each run's variance about its own mean is biased low (its mean is itself noisy over ~3 cycles)
    self_centred = np.mean([drv.sample(10, rng).delta.var(axis=0).mean() for _ in range(100)])
    target = drv.stationary_variance
    assert target == pytest.approx(0.025**2 / 0.1)
    assert abs(m0 - target) < 3 * s0, (m0, s0, target)
    assert self_centred < target  # the self-centred variance is biased low, as expected
    # a wrong attraction (alpha off by 2x) would be detected at this precision
    assert 3 * s0 < 0.5 * target


def test_delta_is_ornstein_uhlenbeck():
    """Lag-k autocorrelation of delta decays as exp(-alpha k dt)."""
    drv = NoisyGaitDriver(lambda p: np.zeros(p.shape + (1,)), alpha=0.5, eta=0.1)
    d = np.concatenate([drv.sample(200, np.random.default_rng(2)).delta[:, 0]])
    lag = 20
    rho = np.corrcoef(d[:-lag], d[lag:])[0, 1]
    assert rho == pytest.approx(np.exp(-0.5 * lag * drv.dt), abs=0.03)


def test_phase_noise_increments():
    drv = NoisyGaitDriver(lambda p: np.zeros(p.shape + (1,)), eta=0.2)
    rec = drv.sample(500, np.random.default_rng(3))
    inc = np.diff(rec.phase) - drv.dt
    assert inc.mean() == pytest.approx(0.0, abs=4 * 0.2 * np.sqrt(drv.dt / inc.size))
    assert inc.var() == pytest.approx(0.2**2 * drv.dt, rel=0.05)


def test_seeded_runs_are_reproducible_and_fourier_reference_works():
    ref = FourierSeries.from_cos_sin([0.1, -0.2], [[0.5, 0.0]], [[0.0, 0.5]])
    a = simulate_gait(PurcellSwimmer(3), ref, 3, np.random.default_rng(7))
    b = simulate_gait(PurcellSwimmer(3), ref, 3, np.random.default_rng(7))
    np.testing.assert_array_equal(a.g, b.g)
    assert a.phase is not None and a.r.shape == (301, 2)


def test_driver_input_validation():
    gait = purcell_x_extremal_gait()
    with pytest.raises(ValueError, match="alpha"):
        NoisyGaitDriver(gait, alpha=0)
    with pytest.raises(ValueError, match="eta"):
        NoisyGaitDriver(gait, eta=-1)
    with pytest.raises(TypeError, match="callable"):
        NoisyGaitDriver(np.zeros(3))
    with pytest.raises(TypeError, match="Generator"):
        NoisyGaitDriver(gait).sample(2, rng=0)
    with pytest.raises(ValueError, match="shape variables"):
        simulate_gait(PurcellSwimmer(4), gait, 2, np.random.default_rng(0))


# -- typed options and unknown options (issue 26) ----------------------------------------------------------------

def test_driver_options_round_trip_and_give_the_same_samples_as_keywords():
    from geogait.systems.driver import DEFAULT_PERIOD, THESIS_ALPHA, THESIS_ETA, DriverOptions

    assert DriverOptions() == DriverOptions(THESIS_ALPHA, THESIS_ETA, DEFAULT_PERIOD, 100)
    opts = DriverOptions(eta=0.07, period=3.0, samples_per_cycle=40)
    assert DriverOptions.from_dict(opts.to_dict()) == opts
    assert opts.differences(DriverOptions()) == {"eta": (0.07, THESIS_ETA), "period": (3.0, DEFAULT_PERIOD),
                                                 "samples_per_cycle": (40, 100)}
    gait = purcell_x_extremal_gait()
    by_bag = NoisyGaitDriver(gait, options=opts).sample(3, np.random.default_rng(2))
    by_kw = NoisyGaitDriver(gait, eta=0.07, period=3.0, samples_per_cycle=40).sample(3, np.random.default_rng(2))
    np.testing.assert_array_equal(by_bag.r, by_kw.r)
    np.testing.assert_array_equal(by_bag.phase, by_kw.phase)
    assert by_bag.t.shape == (121,) and by_bag.t[1] == 3.0 / 40


def test_driver_options_are_checked_by_name():
    from geogait.errors import GeogaitError, UnknownOptionError
    from geogait.systems.driver import DriverOptions

    gait = purcell_x_extremal_gait()
    with pytest.raises(UnknownOptionError, match="etta") as info:
        NoisyGaitDriver(gait, etta=0.1)
    assert isinstance(info.value, GeogaitError)
    with pytest.raises(UnknownOptionError, match="colour"):
        DriverOptions.from_dict({"colour": 1})
    with pytest.raises(UnknownOptionError, match="phase_0"):
        NoisyGaitDriver(gait).sample(2, np.random.default_rng(0), phase_0=1.0)
    with pytest.raises(ValueError, match="samples_per_cycle"):
        DriverOptions(samples_per_cycle=2.5)
    with pytest.raises(ValueError, match="period"):
        DriverOptions(period=float("inf"))
    with pytest.raises(TypeError, match="DriverOptions"):
        NoisyGaitDriver(gait, options={"eta": 0.1})


def test_simulate_gait_refuses_unknown_options_and_takes_a_seed():
    from geogait.errors import UnknownOptionError
    from geogait.systems.simulate import simulate_gait as simulate_gait_new

    gait = purcell_x_extremal_gait()
    with pytest.raises(UnknownOptionError, match="etta"):
        simulate_gait(PurcellSwimmer(3), gait, 2, np.random.default_rng(0), etta=0.1)
    with pytest.raises(UnknownOptionError, match="etta"):
        simulate_gait_new(PurcellSwimmer(3), gait, 2, seed=0, etta=0.1)
    by_seed = simulate_gait_new(PurcellSwimmer(3), gait, 2, seed=9, eta=0.05)
    by_rng = simulate_gait(PurcellSwimmer(3), gait, 2, np.random.default_rng(9), eta=0.05)
    np.testing.assert_array_equal(by_seed.g, by_rng.g)
    with pytest.raises(ValueError, match="not both"):
        simulate_gait_new(PurcellSwimmer(3), gait, 2, np.random.default_rng(0), seed=0)
