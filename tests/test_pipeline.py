"""The estimation pipeline end to end: Phaser phase -> gait -> models, on the noisy swimmers."""

import numpy as np
import pytest

from geogait.models.fitting import fit_models, oscillating_channels, score_models
from geogait.systems import (
    NoisyGaitDriver,
    PurcellSwimmer,
    purcell_x_extremal_gait,
    reciprocal_gait,
    serpenoid_gait,
    simulate,
    simulate_gait,
)


def _rms_vs(reference, series, phi):
    return np.sqrt(np.mean((series(phi) - reference(phi)) ** 2))


@pytest.mark.slow
def test_gait_from_phaser_phases_recovers_the_reference():
    """30 cycles of the 3-link driver, phased by Phaser, aligned to the commanded phase.

    The extracted gait matches the gait as executed (reference + the record's mean offset,
    which over 30 cycles of the OU noise of eq. 2.18 is ~0.036 rad per joint, i.e. ~2 % of
    the amplitude by itself) to within 1 % of the amplitude; the matched filter beats
    theta_0 in most seeds.
    """
    sw = PurcellSwimmer(3)
    ref = purcell_x_extremal_gait()
    phi = np.linspace(0, 2 * np.pi, 512, endpoint=False)
    amplitude = np.abs(ref(phi)).max()
    errors, better = [], 0
    driver = NoisyGaitDriver(ref)
    for seed in range(10):
        rec = driver.sample(30, np.random.default_rng(seed))
        fitted = fit_models(simulate(sw, rec.t, rec.r).trajectory())
        aligned, _ = fitted.gait.aligned_to(ref)
        executed = lambda p: ref(p) + rec.delta.mean(axis=0)
        err = _rms_vs(executed, aligned.theta, phi)
        errors.append(err)
        better += err < _rms_vs(executed, aligned.theta0, phi)
    assert max(errors) < 0.01 * amplitude
    assert better >= 6


@pytest.mark.parametrize("n_links", [3, pytest.param(9, marks=pytest.mark.slow)])
def test_held_out_gamma(n_links):
    sw = PurcellSwimmer(n_links)
    gait = purcell_x_extremal_gait() if n_links == 3 else serpenoid_gait(8, 0.6, 1.0)
    rng = np.random.default_rng(11)
    train, test = (simulate_gait(sw, gait, 30, rng).trajectory() for _ in range(2))
    scores = score_models(fit_models(train), test)
    assert scores["gamma_abs"].min() >= (0.85 if n_links == 3 else 0.8)
    assert scores["cost_gamma_abs"] >= 0.8
    # phases of the held-out trial advance by about 2 pi per cycle
    cycles = (scores["phase"][-1] - scores["phase"][0]) / (2 * np.pi)
    assert cycles == pytest.approx(30, abs=1)


@pytest.mark.slow
def test_reciprocal_gaits_are_phased_on_their_moving_joints():
    """A gait that holds most joints still (the optimizer's reciprocal starts) still gets a phase."""
    sw = PurcellSwimmer(9)
    gait = reciprocal_gait(8, [1, 6], amplitude=1.0)
    tr = simulate_gait(sw, gait, 30, np.random.default_rng(0)).trajectory()
    assert list(oscillating_channels(tr.r)) == [1, 6]
    fitted = fit_models(tr)
    assert np.all(np.diff(fitted.phase) > -0.5)  # a usable, essentially increasing phase
    assert (fitted.phase[-1] - fitted.phase[0]) / (2 * np.pi) == pytest.approx(30, abs=1)


def test_fit_models_rejects_non_trajectories():
    with pytest.raises(TypeError, match="Trajectory"):
        fit_models(np.zeros((100, 3)))


@pytest.mark.slow
def test_a_weak_irregular_channel_is_dropped_rather_than_failing_the_trial():
    """A joint that swings enough to pass the first threshold but winds irregularly."""
    from geogait.data.trajectory import Trajectory

    sw = PurcellSwimmer(3)
    tr = simulate_gait(sw, purcell_x_extremal_gait(), 30, np.random.default_rng(0)).trajectory()
    rng = np.random.default_rng(1)
    r = tr.r.copy()
    walk = np.cumsum(rng.standard_normal(len(r))) * 0.05  # a slow random walk: no rhythm
    r = np.column_stack([r, 0.6 * np.std(r[:, 0]) * walk / np.std(walk)])
    weird = Trajectory(t=tr.t, r=r, g=tr.g, cost_rate=tr.cost_rate)
    fitted = fit_models(weird)
    assert 2 not in fitted.channels
    assert (fitted.phase[-1] - fitted.phase[0]) / (2 * np.pi) == pytest.approx(30, abs=1)
