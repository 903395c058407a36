"""Real Fourier series on the circle."""

import numpy as np
import pytest

from geogait import FourierSeries, fourier_basis


def _random_series(rng, order=4, dim=3):
    return FourierSeries(rng.standard_normal((2 * order + 1, dim)))


def test_fit_recovers_series_from_irregular_phases():
    rng = np.random.default_rng(0)
    f = _random_series(rng)
    phi = rng.uniform(-10, 10, 60)
    g = FourierSeries.fit(phi, f(phi), order=6)
    np.testing.assert_allclose(g.with_order(4).coef, f.coef, atol=1e-10)
    np.testing.assert_allclose(g.coef[9:], 0.0, atol=1e-10)


def test_evaluation_matches_explicit_sum_and_broadcasts():
    rng = np.random.default_rng(1)
    f = _random_series(rng, order=3, dim=2)
    phi = rng.uniform(0, 7, (4, 5))
    expected = f.mean + sum(np.multiply.outer(np.cos(k * phi), f.cos[k - 1]) +
                            np.multiply.outer(np.sin(k * phi), f.sin[k - 1]) for k in range(1, 4))
    np.testing.assert_allclose(f(phi), expected, atol=1e-12)
    assert fourier_basis(phi, 3).shape == (4, 5, 7)


def test_derivative_and_integral():
    rng = np.random.default_rng(2)
    f = _random_series(rng)
    phi = np.linspace(0, 2 * np.pi, 50)
    h = 1e-6
    np.testing.assert_allclose(f.derivative()(phi), (f(phi + h) - f(phi - h)) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(f.derivative(2)(phi), f.derivative().derivative()(phi), atol=1e-12)
    F = f.integral()
    np.testing.assert_allclose(F.derivative()(phi), f(phi) - f.mean, atol=1e-12)
    np.testing.assert_allclose(F.mean, 0.0)


def test_shift_and_arithmetic():
    rng = np.random.default_rng(3)
    f, g = _random_series(rng, 3), _random_series(rng, 5)
    phi = rng.uniform(0, 6, 20)
    np.testing.assert_allclose(f.shifted(0.7)(phi), f(phi + 0.7), atol=1e-12)
    np.testing.assert_allclose((f + g)(phi), f(phi) + g(phi), atol=1e-12)
    np.testing.assert_allclose((2 * f)(phi), 2 * f(phi), atol=1e-12)


def test_fit_errors():
    with pytest.raises(ValueError, match="cannot determine"):
        FourierSeries.fit(np.arange(4.0), np.zeros((4, 1)), order=3)
    with pytest.raises(ValueError, match="2K\\+1"):
        FourierSeries(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="weights"):
        FourierSeries.fit(np.arange(9.0), np.zeros(9), order=1, weights=-np.ones(9))
    with pytest.raises(ValueError, match="non-negative integer"):
        fourier_basis(np.zeros(3), -1)


def test_state_round_trip_through_a_file_is_bit_identical(tmp_path):
    from geogait.data.fileio import load_state, save_state

    rng = np.random.default_rng(5)
    f = _random_series(rng, order=5, dim=3)
    save_state(tmp_path / "f.npz", f.to_state())
    g = FourierSeries.from_state(load_state(tmp_path / "f.npz"))
    phi = rng.uniform(-20, 20, (7, 11))  # new phases, not the ones the series came from
    assert np.array_equal(g(phi), f(phi))
    assert np.array_equal(g.derivative()(phi), f.derivative()(phi))
    assert np.array_equal(g.integral()(phi), f.integral()(phi))


def test_from_state_refuses_malformed_states():
    from geogait.errors import GeogaitError
    from geogait.data.fileio import FileFormatError

    good = np.zeros((5, 2))
    for state, match in [({"kind": "Phaser", "coef": good}, "kind 'Phaser'"),
                         ({"kind": "FourierSeries", "coef": np.zeros((4, 2))}, r"expected \(2K\+1, n\)"),
                         ({"kind": "FourierSeries", "coef": np.zeros(5)}, "2 dimensions"),
                         ({"kind": "FourierSeries", "coef": np.full((3, 1), np.nan)}, "NaN"),
                         ({"kind": "FourierSeries", "coef": np.zeros((3, 1), dtype=int)}, "dtype int"),
                         ({"kind": "FourierSeries", "coef": [[0.0]]}, "must be an array"),
                         ({"kind": "FourierSeries"}, "missing")]:
        with pytest.raises(FileFormatError, match=match) as exc:
            FourierSeries.from_state(state)
        assert isinstance(exc.value, GeogaitError)


def test_errors_are_geogait_errors_and_value_errors():
    from geogait.errors import GeogaitError
    from geogait.phase.fourier import FourierError

    with pytest.raises(FourierError) as exc:
        FourierSeries(np.zeros((2, 1)))
    assert isinstance(exc.value, GeogaitError) and isinstance(exc.value, ValueError)
