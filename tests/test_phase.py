"""The Phaser phase estimator (Revzen & Guckenheimer 2008) against known true phases."""

import numpy as np
import pytest

from geogait.experiments.fig2_2 import circular_rms, hopf_true_phase, simulate_hopf
from geogait.phase.phaser import Phaser, PhaserError
from geogait.systems import NoisyGaitDriver, purcell_x_extremal_gait, serpenoid_gait

TWO_PI = 2 * np.pi


def _xy(Z):
    return [np.column_stack([Z[:, i].real, Z[:, i].imag]) for i in range(Z.shape[1])]


@pytest.fixture(scope="module")
def hopf():
    """Three noisy Hopf trajectories (30 cycles, 100 samples per cycle) started off the cycle."""
    t, Z = simulate_hopf(3, 30, np.random.default_rng(10), sigma=0.1)
    return Z, [hopf_true_phase(Z[:, i]) for i in range(3)]


@pytest.fixture(scope="module")
def hopf_fit(hopf):
    Z, truth = hopf
    trials = _xy(Z)
    return Phaser().fit(trials), trials, truth


# -- 1. accuracy on the Hopf oscillator of thesis Fig. 2.2 ------------------

@pytest.mark.slow
def test_hopf_radial_isochrons(hopf_fit):
    phaser, trials, truth = hopf_fit
    rms, _ = circular_rms(phaser.phase(trials), truth)
    assert rms < 0.05, rms


@pytest.mark.slow
def test_hopf_nonuniform_phase_speed():
    """Phase speed omega + 3 sin(angle): the protophase is ~0.18 rad off, the corrected phase is not."""
    shear = 3.0
    _, Z = simulate_hopf(3, 30, np.random.default_rng(11), sigma=0.1, shear=shear)
    truth = [hopf_true_phase(Z[:, i], shear=shear) for i in range(3)]
    trials = _xy(Z)
    phaser = Phaser().fit(trials)
    rms, _ = circular_rms(phaser.phase(trials), truth)
    raw = [p[:, 0] for p in phaser.channel_phases(trials, corrected=False)]
    raw_rms, _ = circular_rms(raw, truth)
    assert rms < 0.05, rms
    assert raw_rms > 0.12, raw_rms  # the test is hard: without the correction it fails


def test_nonsinusoidal_observation_correction_beats_raw(hopf):
    """Channels x, y, exp(x): the Fourier correction removes most of exp(x)'s protophase distortion."""
    Z, truth = hopf
    trials = [np.column_stack([xy, np.exp(xy[:, 0])]) for xy in _xy(Z)]
    phaser = Phaser().fit(trials)
    combined, _ = circular_rms(phaser.phase(trials), truth)
    raw_f, _ = circular_rms([p[:, 2] for p in phaser.channel_phases(trials, corrected=False)], truth)
    corrected_f, _ = circular_rms([p[:, 2] for p in phaser.channel_phases(trials)], truth)
    # the same channel alone through the whole estimator
    only_f = [tr[:, 2:] for tr in trials]
    alone, _ = circular_rms(Phaser().fit_phase(only_f), truth)
    assert combined < 0.05, combined
    assert raw_f > 0.15, raw_f
    assert corrected_f < 0.4 * raw_f, (corrected_f, raw_f)
    assert alone < 0.4 * raw_f, (alone, raw_f)
    # mean of the raw protophases (no correction) is clearly worse than the combination
    raw_all = phaser.channel_phases(trials, corrected=False)
    naive, _ = circular_rms([np.angle(np.exp(1j * p).sum(axis=1)) for p in raw_all], truth)
    assert combined < 0.5 * naive, (combined, naive)


def test_final_correction_refines_a_truncated_channel_correction():
    """At a low order one density correction leaves a residual; the final pass reduces it."""
    true = TWO_PI * np.arange(3037) / 100 + 0.3
    data = (np.cos(true) ** 3 + 0.5 * np.sin(true))[:, None]
    phaser = Phaser(order=5).fit(data)
    final, _ = circular_rms(phaser.phase(data), true)
    once, _ = circular_rms(phaser.channel_phases(data)[:, 0], true)
    raw, _ = circular_rms(phaser.channel_phases(data, corrected=False)[:, 0], true)
    assert once < 0.5 * raw and final < 0.85 * once, (raw, once, final)


def test_edges_are_as_accurate_as_the_middle():
    """A clean sinusoid with a non-integer number of cycles: no Hilbert edge error."""
    T = 3037
    true = TWO_PI * np.arange(T) / 100 + 0.7
    data = np.column_stack([np.cos(true), np.sin(2 * np.cos(true))])
    phase = Phaser().fit_phase(data)
    _, offset = circular_rms(phase, true)
    err = np.abs(np.angle(np.exp(1j * (phase - true - offset))))
    assert err[:100].max() < 0.01 and err[-100:].max() < 0.01, (err[:100].max(), err[-100:].max())
    assert err.max() < 0.01


# -- 2. robustness --------------------------------------------------------

@pytest.fixture(scope="module")
def five_channel(hopf):
    """Five phase-shifted quadratic observations u + 0.4 u^2 of the same Hopf trajectories."""
    Z, truth = hopf
    shifts = np.exp(-1j * TWO_PI * np.arange(5) / 5)
    trials = []
    for i in range(Z.shape[1]):
        u = (Z[:, i, None] * shifts).real
        trials.append(u + 0.4 * u**2)
    return trials, truth


@pytest.mark.slow
def test_noisy_channel_barely_degrades_the_combined_phase(five_channel):
    clean, truth = five_channel
    rng = np.random.default_rng(12)
    noisy = [tr.copy() for tr in clean]
    for tr in noisy:
        tr[:, 2] += 0.5 * clean[0][:, 2].std() * rng.standard_normal(tr.shape[0])
    fit_clean, fit_noisy = Phaser().fit(clean), Phaser().fit(noisy)
    comb_clean, _ = circular_rms(fit_clean.phase(clean), truth)
    comb_noisy, _ = circular_rms(fit_noisy.phase(noisy), truth)
    own_clean, _ = circular_rms([p[:, 2] for p in fit_clean.channel_phases(clean, corrected=False)], truth)
    own_noisy, _ = circular_rms([p[:, 2] for p in fit_noisy.channel_phases(noisy, corrected=False)], truth)
    assert own_noisy - own_clean > 0.2  # the noise really hurts that channel
    assert comb_noisy - comb_clean < (own_noisy - own_clean) / 3, (comb_clean, comb_noisy, own_clean, own_noisy)
    assert comb_noisy < 0.05
    # the noisy channel gets the smallest weight, and weighting beats plain PCA
    assert np.argmin(fit_noisy.channel_weights) == 2
    plain, _ = circular_rms(Phaser(weighted=False).fit_phase(noisy), truth)
    assert comb_noisy < 0.6 * plain, (comb_noisy, plain)


def test_slow_linear_drift_on_one_channel(five_channel):
    clean, truth = five_channel
    drifting = [tr.copy() for tr in clean]
    for tr in drifting:
        tr[:, 1] += 3.0 * tr[:, 1].std() * np.linspace(0, 1, tr.shape[0])
    rms, _ = circular_rms(Phaser().fit_phase(drifting), truth)
    assert rms < 0.1, rms


# -- 3. the noisy shape driver of eq. 2.18 -----------------------------------

@pytest.mark.parametrize("gait, n", [(purcell_x_extremal_gait(), 2), (serpenoid_gait(8), 8)],
                         ids=["purcell-3link", "serpenoid-9link"])
def test_noisy_gait_driver_phase(gait, n):
    rec = NoisyGaitDriver(gait).sample(30, np.random.default_rng(5))
    assert rec.r.shape[1] == n
    phaser = Phaser().fit(rec.r)
    rms, _ = circular_rms(phaser.phase(rec.r), rec.phase)
    assert rms < 0.03, rms  # issue 3 asks for < 0.05; measured ~0.015
    assert phaser.cycles_seen == pytest.approx((rec.phase[-1] - rec.phase[0]) / TWO_PI, abs=0.5)
    # removing the slow Ornstein-Uhlenbeck offsets (highpass) is what makes it this accurate
    plain, _ = circular_rms(Phaser(highpass=None).fit_phase(rec.r), rec.phase)
    assert rms < 0.7 * plain, (rms, plain)


# -- 4. API -------------------------------------------------------------------

@pytest.mark.slow
def test_new_data_as_accurate_as_training_data(hopf_fit):
    phaser, trials, truth = hopf_fit
    train, _ = circular_rms(phaser.phase(trials), truth)
    _, Z = simulate_hopf(1, 20, np.random.default_rng(13), sigma=0.1)
    new = phaser.phase(_xy(Z)[0])
    test, _ = circular_rms(new, hopf_true_phase(Z[:, 0]))
    assert new.shape == (Z.shape[0],)
    assert test < max(0.05, 1.5 * train), (train, test)
    # the same constant offset holds on both (the zero of phase is a property of the fit)
    _, off_train = circular_rms(phaser.phase(trials), truth)
    _, off_test = circular_rms(new, hopf_true_phase(Z[:, 0]))
    assert abs(np.angle(np.exp(1j * (off_train - off_test)))) < 0.05


def test_short_new_record_warns(hopf_fit):
    phaser, trials, truth = hopf_fit
    with pytest.warns(UserWarning, match="less than 1.5 periods"):
        phaser.phase(trials[0][:100])
    rms, _ = circular_rms(phaser.phase(trials[0][:200]), truth[0][:200])  # 2 cycles: fine, no warning
    assert rms < 0.05


def test_list_of_trials_of_different_lengths(hopf):
    Z, truth = hopf
    lengths = [3001, 1800, 1234]
    trials = [xy[:m] for xy, m in zip(_xy(Z), lengths)]
    phaser = Phaser().fit(trials)
    phases = phaser.phase(trials)
    assert isinstance(phases, list) and [p.shape for p in phases] == [(m,) for m in lengths]
    rms, _ = circular_rms(phases, [tr[:m] for tr, m in zip(truth, lengths)])
    assert rms < 0.05, rms
    assert phaser.n_channels == 2
    assert phaser.cycles_seen == pytest.approx(sum(m - 1 for m in lengths) / 100, rel=0.02)
    single = phaser.phase(trials[1])
    assert isinstance(single, np.ndarray) and single.shape == (1800,)
    np.testing.assert_allclose(single, phases[1])


def test_phase_increases_at_two_pi_per_cycle(hopf_fit):
    phaser, trials, _ = hopf_fit
    for phase in phaser.phase(trials):
        rate = (phase[-1] - phase[0]) / (phase.size - 1)  # rad per sample; the true period is 100
        assert rate * 100 == pytest.approx(TWO_PI, rel=0.01)
        assert np.mean(np.diff(phase) < 0) < 0.005  # essentially monotone
    assert phaser.samples_per_cycle == pytest.approx(100, rel=0.01)
    assert phaser.cycles_seen == pytest.approx(90, abs=1)


def test_zero_phase_at_the_section(hopf_fit):
    phaser, trials, _ = hopf_fit
    x = trials[0][:, 0]
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    up = up[(up > 50) & (up < x.size - 50)]
    phase = phaser.phase(trials[0])
    mean_at_up = np.angle(np.mean(np.exp(1j * phase[up])))
    assert abs(mean_at_up) < 0.1, mean_at_up
    down = Phaser(section_direction="down").fit(trials).phase(trials[0])
    # on this near-sinusoidal cycle the down crossing is half a cycle after the up crossing
    assert abs(np.angle(np.mean(np.exp(1j * (phase - down - np.pi))))) < 0.1


def test_section_level_and_channel_move_zero_phase(hopf_fit):
    phaser, trials, _ = hopf_fit
    base = phaser.phase(trials[0])
    # x = cos(angle) rises through 0.5 arcsin(0.5) = pi/6 rad after it rises through 0
    shifted = Phaser(section_level=0.5).fit(trials).phase(trials[0])
    assert np.angle(np.mean(np.exp(1j * (base - shifted)))) == pytest.approx(np.arcsin(0.5), abs=0.08)
    # y = sin(angle) (channel 1) rises through 0 a quarter cycle after x = cos(angle) does
    other = Phaser(section_channel=1).fit(trials).phase(trials[0])
    assert np.angle(np.mean(np.exp(1j * (base - other)))) == pytest.approx(np.pi / 2, abs=0.08)


def test_lowpass_keeps_a_noisy_section_channel_from_chattering():
    true = TWO_PI * np.arange(3037) / 100 + 0.3
    rng = np.random.default_rng(14)
    data = np.column_stack([np.cos(true), np.sin(true), np.cos(true) + 0.3 * rng.standard_normal(true.size)])
    phaser = Phaser(section_channel=2).fit(data)
    assert phaser.section_events == 30  # one upward crossing per cycle
    rms, offset = circular_rms(phaser.phase(data), true)
    assert abs(offset - np.pi / 2) < 0.05 and rms < 0.05  # zero phase where cos rises through 0
    with pytest.raises(PhaserError, match="inconsistent phases"):
        Phaser(section_channel=2, lowpass=None).fit(data)


def test_fit_phase_is_fit_then_phase(hopf_fit):
    phaser, trials, _ = hopf_fit
    again = Phaser().fit_phase(trials)
    for a, b in zip(again, phaser.phase(trials)):
        np.testing.assert_allclose(a, b)


def test_fitted_attributes_reproduce_the_phase(hopf_fit):
    """The documented attributes are the whole fitted model: phase = steps 3-6 applied by hand."""
    phaser, trials, _ = hopf_fit
    raw = phaser.channel_phases(trials[0], corrected=False)
    corrected = np.column_stack([raw[:, c] + phaser.channel_corrections[c](raw[:, c])[:, 0]
                                 for c in range(2)]) - phaser.channel_offsets
    np.testing.assert_allclose(corrected, phaser.channel_phases(trials[0]), atol=1e-12)
    p = (np.column_stack([np.cos(corrected), np.sin(corrected)]) - phaser.principal_mean) @ phaser.principal_axes
    psi = np.unwrap(np.arctan2(p[:, 1], p[:, 0]))
    by_hand = psi + phaser.correction(psi)[:, 0] - phaser.offset
    np.testing.assert_allclose(by_hand, phaser.phase(trials[0]), atol=1e-10)


def test_every_option_is_documented():
    import inspect

    doc = Phaser.__doc__
    for name in inspect.signature(Phaser.__init__).parameters:
        if name != "self":
            assert f"{name} :" in doc, name
    assert "Phaser(order=10" in repr(Phaser())


def test_keyword_only_and_unknown_options_rejected():
    with pytest.raises(TypeError):
        Phaser(10)
    with pytest.raises(TypeError):
        Phaser(orders=10)


# -- error cases --------------------------------------------------------------

@pytest.fixture(scope="module")
def clean_trial():
    t = np.arange(3000)
    phase = TWO_PI * t / 100
    return np.column_stack([np.cos(phase), np.sin(phase)])


def test_errors_are_value_errors():
    assert issubclass(PhaserError, ValueError)


@pytest.mark.parametrize("options, match", [
    (dict(order=0), "order must be an integer >= 1"),
    (dict(order=2.5), "order must be an integer"),
    (dict(section_channel=-1), "section_channel must be a non-negative integer"),
    (dict(section_direction="sideways"), "section_direction must be 'up' or 'down'"),
    (dict(section_level=np.nan), "section_level must be a finite number"),
    (dict(lowpass=0), "lowpass must be a positive"),
    (dict(highpass=1.5), r"highpass must be a fraction .* in \(0, 1\)"),
    (dict(min_cycles=0.5), "min_cycles must be a number >= 1"),
])
def test_bad_options(options, match):
    with pytest.raises(PhaserError, match=match):
        Phaser(**options)


def test_too_few_cycles(clean_trial):
    with pytest.raises(PhaserError, match=r"only about 5\.\d cycles .* min_cycles=7"):
        Phaser().fit(clean_trial[:501])
    Phaser(min_cycles=4).fit(clean_trial[:501])  # allowed when asked for


def test_flat_channel(clean_trial):
    data = np.column_stack([clean_trial, np.full(len(clean_trial), 2.5)])
    with pytest.raises(PhaserError, match="channel 2 does not oscillate .*near-zero variance"):
        Phaser().fit(data)


def test_channel_that_does_not_wind(clean_trial):
    ramp = np.linspace(0, 1, len(clean_trial)) ** 2
    data = np.column_stack([clean_trial, ramp])
    with pytest.raises(PhaserError, match="channel 2 does not oscillate with the others in trial 0"):
        Phaser().fit(data)


def test_section_never_crossed(clean_trial):
    with pytest.raises(PhaserError, match=r"section channel 1 never crosses section_level=5 .*range"):
        Phaser(section_channel=1, section_level=5.0).fit(clean_trial)


def test_section_crossed_at_inconsistent_phases(clean_trial):
    # channel 2 = cos(2 phase) crosses its mean upwards twice per cycle, half a cycle apart
    phase = TWO_PI * np.arange(len(clean_trial)) / 100
    data = np.column_stack([clean_trial, np.cos(2 * phase)])
    with pytest.raises(PhaserError, match="inconsistent phases"):
        Phaser(section_channel=2, weighted=False).fit(data)


def test_nan_and_inf(clean_trial):
    bad = clean_trial.copy()
    bad[123, 1] = np.nan
    with pytest.raises(PhaserError, match=r"trial 1 contains NaN or inf \(first at sample 123, channel 1\)"):
        Phaser().fit([clean_trial, bad])
    phaser = Phaser().fit(clean_trial)
    bad[123, 1] = np.inf
    with pytest.raises(PhaserError, match="NaN or inf"):
        phaser.phase(bad)


def test_mismatched_channels(clean_trial):
    with pytest.raises(PhaserError, match="trial 1 has 3 channels but trial 0 has 2"):
        Phaser().fit([clean_trial, np.column_stack([clean_trial, clean_trial[:, 0]])])
    phaser = Phaser().fit(clean_trial)
    with pytest.raises(PhaserError, match="trial 0 has 1 channels but the fitted Phaser has 2"):
        phaser.phase(clean_trial[:, :1])


def test_section_channel_out_of_range(clean_trial):
    with pytest.raises(PhaserError, match=r"section_channel=5 is out of range .* 2 channels"):
        Phaser(section_channel=5).fit(clean_trial)


def test_too_few_samples(clean_trial):
    with pytest.raises(PhaserError, match="trial 0 has only 10 samples"):
        Phaser().fit(clean_trial[:10])
    # many cycles but too coarsely sampled
    coarse = clean_trial[::25]  # 4 samples per cycle
    with pytest.raises(PhaserError, match="samples per cycle"):
        Phaser().fit(coarse)


def test_phase_before_fit(clean_trial):
    with pytest.raises(PhaserError, match=r"not fitted yet; call fit"):
        Phaser().phase(clean_trial)


def test_bad_container():
    with pytest.raises(PhaserError, match="expected an array"):
        Phaser().fit("data.csv")
    with pytest.raises(PhaserError, match="empty list"):
        Phaser().fit([])


# -- state protocol, errors, the minimum-cycles rule ----------------------------------------------

@pytest.mark.slow
def test_fitted_phaser_round_trip_through_a_file_is_bit_identical(hopf_fit, tmp_path):
    from geogait.data.fileio import load_state, save_state

    phaser, trials, _ = hopf_fit
    save_state(tmp_path / "phaser.npz", phaser.to_state())
    restored = Phaser.from_state(load_state(tmp_path / "phaser.npz"))
    assert repr(restored) == repr(phaser)
    # new data the phaser has not seen: a fresh Hopf record, and a slice of a training trial
    _, Z = simulate_hopf(1, 12, np.random.default_rng(99), sigma=0.1)
    new = _xy(Z)[0]
    assert np.array_equal(restored.phase(new), phaser.phase(new))
    assert np.array_equal(restored.phase(trials[1][500:]), phaser.phase(trials[1][500:]))
    assert np.array_equal(restored.channel_phases(new, corrected=False), phaser.channel_phases(new, corrected=False))
    for name in ("n_channels", "cycles_seen", "samples_per_cycle", "offset", "section_events"):
        assert getattr(restored, name) == getattr(phaser, name)


def test_unfitted_phaser_round_trip_keeps_the_configuration(tmp_path):
    from geogait.data.fileio import load_state, save_state
    from geogait.errors import NotFittedError

    phaser = Phaser(order=6, section_channel=1, section_direction="down", section_level=0.25, lowpass=None,
                    highpass=0.2, weighted=False, min_cycles=9)
    save_state(tmp_path / "p.npz", phaser.to_state())
    restored = Phaser.from_state(load_state(tmp_path / "p.npz"))
    assert repr(restored) == repr(phaser)
    with pytest.raises(NotFittedError):
        restored.phase(np.zeros((100, 2)))


def test_phaser_from_state_refuses_malformed_states(hopf_fit):
    from geogait.data.fileio import FileFormatError

    good = hopf_fit[0].to_state()
    cases = [
        (dict(config={**good["config"], "order": 0}), "invalid configuration.*order"),
        (dict(config={**good["config"], "exec": "x"}), "unknown configuration entries"),
        (dict(mean=np.zeros(3)), r"'mean' has shape \(3,\)"),
        (dict(scale=-np.ones(2)), "'scale' must be positive"),
        (dict(principal_axes=np.zeros((4, 3))), "principal_axes"),
        (dict(channel_corrections=np.zeros((2, 4))), r"expected \(n, 2K\+1\)"),
        (dict(offset="0"), "'offset' must be float"),
        (dict(n_channels=True), "'n_channels' must be int"),
        (dict(correction={"kind": "FourierSeries", "coef": np.zeros((3, 2))}), "scalar series"),
        (dict(principal_mean=np.full(4, np.inf)), "NaN or infinite"),
    ]
    for change, match in cases:
        with pytest.raises(FileFormatError, match=match):
            Phaser.from_state({**good, **change})


def test_not_fitted_is_the_shared_error_and_a_phaser_error():
    from geogait.errors import GeogaitError, NotFittedError
    from geogait.phase.phaser import PhaserNotFittedError

    with pytest.raises(PhaserNotFittedError) as exc:
        Phaser().channel_phases(np.zeros((100, 2)))
    assert isinstance(exc.value, NotFittedError) and isinstance(exc.value, PhaserError)
    assert isinstance(exc.value, GeogaitError) and issubclass(PhaserError, GeogaitError)


def test_min_cycles_default_is_the_public_constant(clean_trial):
    from geogait.phase.phaser import PHASER_MIN_CYCLES

    assert Phaser().min_cycles == PHASER_MIN_CYCLES == 7
    cycle = int(round(Phaser().fit(clean_trial).samples_per_cycle))
    just_under = clean_trial[: int((PHASER_MIN_CYCLES - 0.6) * cycle)]
    with pytest.raises(PhaserError, match=f"min_cycles={PHASER_MIN_CYCLES}"):
        Phaser().fit(just_under)
    Phaser().fit(clean_trial[: int((PHASER_MIN_CYCLES + 0.6) * cycle)])


# -- physical units: seconds and the user's joint indices --------------------------------------

def _with_still_first_joint(x, seed=0):
    """``x`` (T, m) behind a first joint that barely moves (a joint held still, as in §2.7's gaits)."""
    rng = np.random.default_rng(seed)
    still = 0.3 + 1e-3 * rng.standard_normal(x.shape[0])
    return np.column_stack([still, x])


def _trajectory(r, dt):
    from geogait.data.trajectory import Trajectory

    return Trajectory(np.arange(r.shape[0]) * dt, r, np.zeros((r.shape[0], 3)))


def test_section_channel_is_a_joint_index_when_the_phaser_reads_a_subset(clean_trial):
    """Joint 0 is still; the Phaser reads joints 1, 2; section_channel=2 is joint 2, the subset's column 1."""
    noisy = clean_trial + 0.05 * np.random.default_rng(3).standard_normal(clean_trial.shape)
    r = _with_still_first_joint(noisy)
    sub = r[:, [1, 2]]  # the columns a pipeline hands over (numpy's layout of a fancy index, as r[:, channels])
    by_position = Phaser(section_channel=1).fit(sub)  # the old way: an index into the subset
    by_joint = Phaser(channels=[1, 2], section_channel=2).fit(sub)
    assert np.array_equal(by_joint.phase(sub), by_position.phase(sub))
    # the subset's first column differs: the joint index really is read as a joint, not a position
    first = Phaser(section_channel=0).fit(sub).phase(sub)
    assert not np.allclose(first, by_position.phase(sub), atol=0.1)
    # a Trajectory holds every joint: the Phaser takes its columns 1, 2
    traj = _trajectory(r, 0.01)
    from_traj = Phaser(channels=[1, 2], section_channel=2).fit(traj)
    assert np.array_equal(from_traj.phase(traj), by_position.phase(sub))
    # for_channels: what a pipeline that keeps the oscillating joints does with the user's Phaser
    piped = Phaser(section_channel=2).for_channels([1, 2]).fit(sub)
    assert np.array_equal(piped.phase(sub), by_position.phase(sub))
    assert piped.section_channel == 2 and piped.channels == (1, 2)
    assert "section_channel=2" in repr(piped) and "channels=(1, 2)" in repr(piped)
    # the default section is the first joint read
    assert np.array_equal(Phaser().for_channels([1, 2]).fit(sub).phase(sub), first)
    with pytest.raises(PhaserError, match=r"section_channel=0 is not among the joints .*channels=\[1, 2\]"):
        Phaser(section_channel=0).for_channels([1, 2])
    with pytest.raises(PhaserError, match=r"reads 2 joints \(channels=\[1, 2\]\); pass those columns"):
        Phaser(channels=[1, 2]).fit(r)
    with pytest.raises(PhaserError, match="distinct non-negative joint indices"):
        Phaser(channels=[1, 1])


def test_messages_name_the_users_joints(clean_trial):
    """A channel that does not oscillate is named by its joint index, not its position among those read."""
    r = _with_still_first_joint(clean_trial)
    r[:, 2] = 0.7  # joint 2 is flat too
    with pytest.raises(PhaserError, match="channel 2 does not oscillate"):
        Phaser(channels=[1, 2]).fit(r[:, 1:])
    with pytest.raises(PhaserError, match="channel 1 does not oscillate"):
        Phaser().fit(r[:, 1:])  # without channels the columns are the joints


def test_expected_period_is_in_seconds_with_a_time_axis(clean_trial):
    """With dt (or a Trajectory) expected_period is seconds; bare arrays keep samples, bit for bit."""
    dt = 0.01
    in_samples = Phaser(expected_period=1.1 / dt).fit(clean_trial)   # a 100-sample (1 s) cycle, guessed 1.1 s
    with_dt = Phaser(expected_period=1.1, dt=dt).fit(clean_trial)
    assert np.array_equal(with_dt.phase(clean_trial), in_samples.phase(clean_trial))
    assert with_dt.samples_per_cycle == in_samples.samples_per_cycle == pytest.approx(100, rel=0.01)
    assert with_dt.period == pytest.approx(1.0, rel=0.01) and in_samples.period is None
    assert with_dt.sampling_interval == dt
    traj = _trajectory(clean_trial, dt)
    step = float(np.median(np.diff(traj.t)))  # the sampling interval the Phaser reads off the time axis
    from_traj = Phaser(expected_period=1.1).fit(traj)
    assert np.array_equal(from_traj.phase(traj), Phaser(expected_period=1.1 / step).fit(clean_trial).phase(clean_trial))
    assert from_traj.sampling_interval == step and from_traj.period == pytest.approx(1.0, rel=0.01)
    # a trajectory at another rate than the Phaser's dt is refused, at fit and at phase
    with pytest.raises(PhaserError, match=r"sampled every 0\.02 s but the Phaser's dt is 0\.01 s"):
        Phaser(dt=dt).fit(_trajectory(clean_trial, 0.02))
    with pytest.raises(PhaserError, match="sampled every 0.02 s"):
        from_traj.phase(_trajectory(clean_trial, 0.02))
    with pytest.raises(PhaserError, match=r"expected_period=0\.03 s is 3 samples at dt=0\.01 s"):
        Phaser(expected_period=0.03, dt=dt)
    with pytest.raises(PhaserError, match="dt must be the sampling interval in seconds"):
        Phaser(dt=0.0)


def test_units_survive_a_round_trip_through_a_file(clean_trial, tmp_path):
    from geogait.data.fileio import load_state, save_state

    r = _with_still_first_joint(clean_trial)
    phaser = Phaser(channels=[1, 2], section_channel=2, expected_period=1.1).fit(_trajectory(r, 0.01))
    save_state(tmp_path / "p.npz", phaser.to_state())
    restored = Phaser.from_state(load_state(tmp_path / "p.npz"))
    assert restored.channels == (1, 2) and restored.section_channel == 2 and restored.dt is None
    assert restored.sampling_interval == phaser.sampling_interval and restored.period == phaser.period
    assert np.array_equal(restored.phase(r[:, [1, 2]]), phaser.phase(r[:, [1, 2]]))
    legacy = {k: v for k, v in phaser.to_state().items() if k != "sampling_interval"}
    legacy["config"] = {k: v for k, v in legacy["config"].items() if k not in ("channels", "dt")}
    legacy["config"]["section_channel"] = 1  # an old state: the columns are the joints
    old = Phaser.from_state(legacy)
    assert old.channels is None and old.sampling_interval is None
    assert np.array_equal(old.phase(r[:, [1, 2]]), phaser.phase(r[:, [1, 2]]))


def test_fit_fundamental_refuses_unknown_options(clean_trial):
    from geogait.errors import UnknownOptionError

    with pytest.raises(UnknownOptionError, match="did you mean 'section_channel'"):
        Phaser.fit_fundamental(clean_trial, section_chanel=0)


# -- the periodogram (scipy.signal.periodogram) ----------------------------------------------

@pytest.mark.parametrize("T", [257, 300])
def test_periodogram_is_the_hann_windowed_power_spectrum(T):
    """Against the definition, from numpy's FFT: c_k |FFT(w (z - mean))|^2 / (sum w)^2, w = numpy's Hann."""
    from geogait.phase.spectrum import periodogram

    rng = np.random.default_rng(T)
    t = np.arange(T)
    z = np.column_stack([np.cos(TWO_PI * 7 * t / T) + 0.1 * rng.standard_normal(T), 3.0 + rng.standard_normal(T)])
    w = np.hanning(T)[:, None]
    by_hand = np.abs(np.fft.rfft((z - z.mean(axis=0)) * w, axis=0)) ** 2 / w.sum() ** 2
    by_hand[1:T // 2 + (T % 2)] *= 2  # one-sided: every bin but zero frequency and (even T) Nyquist counts twice
    power = periodogram(z)
    assert power.shape == (T // 2 + 1, 2)
    np.testing.assert_allclose(power, by_hand, rtol=1e-10, atol=1e-14 * by_hand.max())
    assert int(np.argmax(power[:, 0])) == 7  # the cosine's bin
    # Parseval: the one-sided powers hold the whole energy of the windowed, mean-removed record
    windowed = (z - z.mean(axis=0)) * w
    np.testing.assert_allclose(power.sum(axis=0) * w.sum() ** 2, T * np.sum(windowed ** 2, axis=0), rtol=1e-10)
