"""Which cycle Phaser phases: expected_period, the harmonic check and fix, and the noisy-Hopf accuracy gap."""

import importlib.util
import warnings
from pathlib import Path

import numpy as np
import pytest

from geogait.experiments.fig2_2 import circular_rms
from geogait.phase.phaser import (FundamentalReport, PhaseHarmonicWarning, PhasePeriodWarning, Phaser, PhaserError,
                           fundamental_check)
from geogait.systems import NoisyGaitDriver, purcell_x_extremal_gait, serpenoid_gait

TWO_PI = 2 * np.pi
STRIDES, SAMPLES_PER_STRIDE = 30, 100


def _benchmark():
    """benchmarks/phaser_hopf.py: the paper's algorithm (the independent reference) and the Hopf data."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "phaser_hopf.py"
    spec = importlib.util.spec_from_file_location("phaser_hopf_benchmark", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def biped(seed, strides=STRIDES, weak=0.25, hip_noise=0.2, knee_noise=0.03):
    """A biped-like record: hips swing once per stride, knees flex twice (plus a weak stride component).

    Columns: left hip, right hip (half a stride apart; stride frequency), left
    knee, right knee (a strong component at twice the stride frequency, the
    same for both legs, and a weak one, ``weak`` times as large, at the
    stride frequency, opposite in the two legs). The stride phase diffuses
    slowly; measurement noise is white. Returns the record (T, 4) and the
    true stride phase (T,).
    """
    rng = np.random.default_rng(seed)
    T = strides * SAMPLES_PER_STRIDE + 1
    phi = (TWO_PI * np.arange(T) / SAMPLES_PER_STRIDE + rng.uniform(0, TWO_PI)
           + np.cumsum(0.01 * rng.standard_normal(T)))
    knee_step = 0.6 * np.cos(2 * phi + 0.8)
    x = np.column_stack([0.5 * np.cos(phi) + 0.05 * np.cos(2 * phi + 0.3),
                         0.5 * np.cos(phi + np.pi) + 0.05 * np.cos(2 * phi + 0.3),
                         knee_step + weak * 0.6 * np.cos(phi + 0.4),
                         knee_step + weak * 0.6 * np.cos(phi + 0.4 + np.pi)])
    x[:, :2] += hip_noise * rng.standard_normal((T, 2))
    x[:, 2:] += knee_noise * rng.standard_normal((T, 2))
    return x, phi


def _fit_quietly(phaser, x):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        phaser.fit(x)
    return phaser, [w for w in caught if issubclass(w.category, PhasePeriodWarning)]


# -- 1. the harmonic check ------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [0, 1])
def test_phase_locked_on_the_step_warns_and_names_channels_and_periods(seed):
    """Section on a knee: the phase runs twice per stride; the check says so and suggests the stride."""
    x, _ = biped(seed)
    with pytest.warns(PhaseHarmonicWarning, match=r"channels \[0, 1\] run at a period of .*once per step "
                                                  r"instead of once per stride.*candidate periods") as rec:
        phaser = Phaser(section_channel=2).fit(x)
    assert phaser.cycles_seen > 1.7 * STRIDES  # the bug: about two cycles per stride
    assert "Phaser.fit_fundamental" in str(rec[0].message) and "expected_period=" in str(rec[0].message)
    report = fundamental_check(x, phaser)
    assert isinstance(report, FundamentalReport) and not report.ok
    assert report.slow_channels == report.fundamental_channels == (0, 1)
    assert report.harmonic_channels == (2, 3)
    assert report.suggested_period == pytest.approx(SAMPLES_PER_STRIDE, rel=0.02)
    assert len(report.candidate_periods) == 2
    assert report.candidate_periods[0] == pytest.approx(SAMPLES_PER_STRIDE / 2, rel=0.02)
    assert report.suggested_section in (0, 1)  # a hip: crosses its mean once per stride
    assert report.fix_options == {"expected_period": report.suggested_period,
                                  "section_channel": report.suggested_section}
    with pytest.warns(PhaseHarmonicWarning):
        fundamental_check(x, phaser, warn=True)


def test_stride_phase_with_step_channels_warns_the_other_way_round():
    """Section on a hip, clean hips: the phase runs per stride but the knees move twice as fast: flagged."""
    x, _ = biped(0, hip_noise=0.1)
    with pytest.warns(PhaseHarmonicWarning, match=r"channels \[2, 3\] run at 2\.0x the rate of channels \[0, 1\]"):
        phaser = Phaser(section_channel=0).fit(x)
    assert phaser.cycles_seen == pytest.approx(STRIDES, abs=1)
    report = fundamental_check(x, phaser)
    assert report.fast_channels == (2, 3) and report.slow_channels == ()
    assert report.suggested_period == pytest.approx(SAMPLES_PER_STRIDE, rel=0.02)
    assert report.fix_options["section_channel"] == 0


def test_phase_bent_between_harmonics_warns():
    """Section on a hip, noisy hips: the combination mixes stride and step (neither 30 nor 60 cycles)."""
    x, _ = biped(0)
    with pytest.warns(PhaseHarmonicWarning, match="bent between them"):
        phaser = Phaser(section_channel=0).fit(x)
    assert 1.2 * STRIDES < phaser.cycles_seen < 1.8 * STRIDES
    assert fundamental_check(x, phaser).suggested_period == pytest.approx(SAMPLES_PER_STRIDE, rel=0.02)


# -- 2. the fix ----------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("seed, section, hip_noise", [(0, 2, 0.2), (1, 2, 0.2), (2, 2, 0.1), (0, 0, 0.2)],
                         ids=["step-locked-0", "step-locked-1", "first-fit-fails", "bent-by-knees"])
def test_fit_fundamental_phases_once_per_stride(seed, section, hip_noise):
    """Whether the first fit locks onto the step, fails, or is bent by the knees, the fix phases by stride."""
    x, stride = biped(seed, hip_noise=hip_noise)
    if section == 2 and hip_noise == 0.1:
        with pytest.raises(PhaserError, match="inconsistent phases"):  # the case the fallback is for
            _fit_quietly(Phaser(section_channel=2), x)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PhasePeriodWarning)  # the fixed fit warns of nothing
        phaser = Phaser.fit_fundamental(x, section_channel=section)
    assert phaser.cycles_seen == pytest.approx((stride[-1] - stride[0]) / TWO_PI, abs=0.5)
    assert phaser.samples_per_cycle == pytest.approx(SAMPLES_PER_STRIDE, rel=0.02)
    assert phaser.harmonic_channels.tolist() == [False, False, True, True]
    assert phaser.section_channel in (0, 1)
    phase = phaser.phase(x)
    rms, _ = circular_rms(phase, stride)
    assert rms < 0.1, rms
    assert fundamental_check(x, phaser).ok


def test_expected_period_alone_phases_by_stride_and_round_trips(tmp_path):
    from geogait.data.fileio import load_state, save_state

    x, stride = biped(3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PhasePeriodWarning)
        phaser = Phaser(expected_period=SAMPLES_PER_STRIDE).fit(x)
    assert phaser.cycles_seen == pytest.approx((stride[-1] - stride[0]) / TWO_PI, abs=0.5)
    save_state(tmp_path / "p.npz", phaser.to_state())
    restored = Phaser.from_state(load_state(tmp_path / "p.npz"))
    assert repr(restored) == repr(phaser) and restored.expected_period == SAMPLES_PER_STRIDE
    assert np.array_equal(restored.phase(x), phaser.phase(x))
    assert np.array_equal(restored.harmonic_channels, phaser.harmonic_channels)


def test_expected_period_guides_the_estimate_and_warns_when_no_channel_agrees():
    t = np.arange(3001)
    x = np.column_stack([np.cos(TWO_PI * t / 100), np.sin(TWO_PI * t / 100)])
    # a close guess is refined to the data's own period, silently
    with warnings.catch_warnings():
        warnings.simplefilter("error", PhasePeriodWarning)
        close = Phaser(expected_period=110).fit(x)
    assert close.samples_per_cycle == pytest.approx(100, rel=0.01)
    # a period no channel runs at is used as given, with a warning
    with pytest.warns(PhasePeriodWarning, match=r"no channel runs at expected_period=70 .*own estimate is 100\.0"):
        far = Phaser(expected_period=70, min_cycles=4).fit(x)
    assert far.samples_per_cycle == 70
    # without a time axis the period is in samples: 2 is too short, but only the fit can tell
    # (with dt or a Trajectory, 2 would be 2 seconds)
    with pytest.raises(PhaserError, match=r"expected_period=2 is read in samples.*>= 6 samples per cycle"):
        Phaser(expected_period=2).fit(x)
    with pytest.raises(PhaserError, match=r"expected_period=0\.05 s is 5 samples"):
        Phaser(expected_period=0.05, dt=0.01)
    for bad in (True, -1.0, float("nan"), "100"):
        with pytest.raises(PhaserError, match="expected_period"):
            Phaser(expected_period=bad)


@pytest.mark.slow
def test_the_suggested_fix_works_as_written_in_seconds_and_joint_indices():
    """The warning's ``Phaser(expected_period=..., section_channel=...)`` is in the user's units: pasted, it works.

    The record is a Trajectory at 100 Hz whose joint 0 is held still, so the
    Phaser reads joints 1-4 (hips 1, 2; knees 3, 4): the period must come in
    seconds and the section as a joint index, not a position among those read.
    """
    import re

    from geogait.data.trajectory import Trajectory

    x, stride = biped(0)
    dt = 0.01
    r = np.column_stack([0.2 + 1e-3 * np.random.default_rng(5).standard_normal(x.shape[0]), x])
    traj = Trajectory(np.arange(r.shape[0]) * dt, r, np.zeros((r.shape[0], 3)))
    joints = [1, 2, 3, 4]
    with pytest.warns(PhaseHarmonicWarning, match="once per step") as rec:
        Phaser(channels=joints, section_channel=3).fit(traj)  # section on a knee: locked on the step
    message = str(rec[0].message)
    assert "samples" not in message.split("Phaser(")[-1]
    call = re.search(r"Phaser\(expected_period=([0-9.]+), section_channel=(\d+)\)", message)
    assert call, message
    period, section = float(call.group(1)), int(call.group(2))
    assert period == pytest.approx(SAMPLES_PER_STRIDE * dt, rel=0.02)  # seconds, not samples
    assert section in (1, 2)  # a hip, named by its joint index
    with warnings.catch_warnings():
        warnings.simplefilter("error", PhasePeriodWarning)
        fixed = Phaser(channels=joints, expected_period=period, section_channel=section).fit(traj)
    assert fixed.period == pytest.approx(SAMPLES_PER_STRIDE * dt, rel=0.02)
    rms, _ = circular_rms(fixed.phase(traj), stride)
    assert rms < 0.1, rms
    report = fundamental_check(traj, fixed)
    assert report.ok and report.fundamental_channels == (1, 2) and report.expected_harmonics == (3, 4)
    # a pipeline that hands the Phaser the joints' columns gets the same phase from the same call
    piped = Phaser(expected_period=period, section_channel=section).for_channels(joints, dt=dt)
    assert np.array_equal(piped.fit(r[:, np.array(joints)]).phase(r[:, np.array(joints)]), fixed.phase(traj))
    # fix_options, in the same units, also work; and fit_fundamental finds the same stride by itself
    step_locked = _fit_quietly(Phaser(channels=joints, section_channel=3), traj)[0]
    options = fundamental_check(traj, step_locked).fix_options
    assert options["expected_period"] == pytest.approx(period, rel=0.01) and options["section_channel"] in (1, 2)
    again = Phaser.fit_fundamental(traj, channels=joints, section_channel=3)
    assert again.period == pytest.approx(SAMPLES_PER_STRIDE * dt, rel=0.02) and again.section_channel in (1, 2)


@pytest.mark.slow
@pytest.mark.parametrize("seed, section, hip_noise", [(0, 2, 0.2), (2, 2, 0.1)], ids=["report-fix", "cycles-fix"])
def test_joint_names_and_seconds_leave_the_fit_fundamental_numbers_bit_identical(seed, section, hip_noise):
    """A pipeline may label its columns (channels=, dt=): both refit paths of fit_fundamental give the same bits.

    The report's fix (the period in seconds when dt is known) and the cycle-count fix both refit with the
    period in samples exactly, so seconds -> samples never costs a last bit.
    """
    x, _ = biped(seed, hip_noise=hip_noise)
    joints = np.array([1, 2, 3, 4])
    dt = 0.013  # a sampling interval whose periods in seconds are not exact in binary
    plain = Phaser.fit_fundamental(x, section_channel=section)
    labelled = Phaser.fit_fundamental(x, section_channel=int(joints[section]), channels=joints, dt=dt)
    assert np.array_equal(labelled.phase(x), plain.phase(x))
    assert labelled.samples_per_cycle == plain.samples_per_cycle
    assert labelled.section_channel == joints[plain.section_channel]
    assert labelled.expected_period == pytest.approx(plain.expected_period * dt, rel=1e-12)


# -- 3. no false alarms on the project's ordinary data ------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("gait", [serpenoid_gait(8), purcell_x_extremal_gait()], ids=["serpenoid-9link", "purcell-3link"])
def test_single_frequency_driver_data_raise_no_warning(gait):
    for seed in (0, 1, 2):
        rec = NoisyGaitDriver(gait).sample(30, np.random.default_rng(seed))
        with warnings.catch_warnings():
            warnings.simplefilter("error", PhasePeriodWarning)
            phaser = Phaser().fit(rec.r)
            report = fundamental_check(rec.r, phaser, warn=True)
        assert report.ok and report.slow_channels == () and report.fast_channels == ()
        assert Phaser.fit_fundamental(rec.r).cycles_seen == pytest.approx(phaser.cycles_seen)


@pytest.mark.slow
def test_noisy_channel_is_no_false_alarm():
    """A channel drowned in measurement noise slips extra protophase turns but has no power at 2x."""
    bench = _benchmark()
    records, _ = bench.hopf_records(5, 0.3, 0.2, range(3), 30)
    for x in records:
        with warnings.catch_warnings():
            warnings.simplefilter("error", PhasePeriodWarning)
            assert fundamental_check(x, Phaser().fit(x)).ok


# -- 4. state protocol: old states still load --------------------------------------------------

def test_state_without_the_new_entries_loads_as_the_old_estimator():
    x, _ = biped(0)
    x = x[:, :2]  # the hips alone: an ordinary record
    old = Phaser(adaptive_highpass=False).fit(x)
    state = old.to_state()
    for key in ("highpass_floor", "harmonic_channels", "channel_cycles"):
        del state[key]
    state["config"] = {k: v for k, v in state["config"].items() if k not in ("expected_period", "adaptive_highpass")}
    restored = Phaser.from_state(state)
    assert restored.adaptive_highpass is False and restored.expected_period is None
    assert np.array_equal(restored.phase(x), old.phase(x))
    assert restored.channel_cycles is None and not restored.harmonic_channels.any()


# -- 5. the noisy-Hopf accuracy gap ------------------------------------------------------------

@pytest.mark.slow
def test_not_worse_than_the_paper_on_two_channel_hopf_and_better_on_five():
    """Mean RMS phase error over 10 seeds, 2 noise levels: Phaser <= 1.02 x the paper's algorithm (2 ch)
    and clearly below it (5 ch with one bad sensor). Measured (benchmarks/phaser_hopf.py): 2 ch
    0.84-0.97 after the adaptive high-pass (1.00 before it), 5 ch 0.24-0.74."""
    bench = _benchmark()
    ratios = {2: [], 5: []}
    for n_channels in (2, 5):
        for sigma, noise in ((0.1, 0.0), (0.3, 0.1)):
            records, truth = bench.hopf_records(n_channels, sigma, noise, range(10), 40)
            ours = np.mean([circular_rms(Phaser().fit_phase(x), t)[0] for x, t in zip(records, truth)])
            paper = np.mean([circular_rms(bench.paper_phase([x])[0], t)[0] for x, t in zip(records, truth)])
            ratios[n_channels].append(ours / paper)
    assert np.mean(ratios[2]) <= 1.02 and max(ratios[2]) <= 1.05, ratios
    assert np.mean(ratios[5]) <= 0.8 and max(ratios[5]) < 1.0, ratios


@pytest.mark.slow
def test_adaptive_highpass_keeps_the_slow_band_of_a_noise_driven_oscillator_only():
    bench = _benchmark()
    records, _ = bench.hopf_records(2, 0.3, 0.0, range(2), 40)
    for x in records:
        assert np.all(Phaser().fit(x).highpass_floor > 0.9)  # the Hopf's slow band is its own
    rec = NoisyGaitDriver(serpenoid_gait(8)).sample(30, np.random.default_rng(5))
    floor = Phaser().fit(rec.r).highpass_floor
    assert np.median(floor) < 0.1  # the driver's slow offsets are removed
    assert not Phaser(adaptive_highpass=False).fit(rec.r).highpass_floor.any()


@pytest.mark.slow
def test_a_joint_only_at_twice_the_rate_does_not_bend_the_fundamental_fit():
    """A figure-eight gait: one joint at 2x the gait's rate with no fundamental at all. Low-passed to the
    fundamental it is only noise, so fit_fundamental leaves it out of the combination (it bent the phase
    to 24-25 of 30 cycles when it was kept)."""
    import warnings

    from geogait.sources.runners import SimulatedTrialSource
    from geogait.systems import PurcellSwimmer

    src = SimulatedTrialSource(PurcellSwimmer(4), record_cost=False)
    gait = lambda phi: np.column_stack([np.sin(phi), 0.5 * np.sin(2 * phi), 0.2 * np.sin(2 * phi)])  # noqa: E731
    for seed in range(3):
        x = src.run(gait, 30, np.random.default_rng(seed)).r[:, :2]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            phaser = Phaser.fit_fundamental(x)
        assert np.ptp(phaser.phase(x)) / (2 * np.pi) == pytest.approx(30, abs=0.6)
