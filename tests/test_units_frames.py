"""Issue 25, part C: one recording check for every command, the commanded columns, units and frames.

Every trial here is a clean `geogait simulate`-style trial (3-link Purcell swimmer, x-extremal gait,
period 1 s, 100 samples per cycle, with commanded set-points and the power), built with the library
and then mutated the way a recording lies: a one-sample heading glitch, columns swapped, a glitch in a
commanded column, time in ms or minutes, a mirrored or rotated frame, lengths or cost in other units.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from geogait.cli.app import main
from geogait.sources.hardware.source import limits_from_trajectory
from geogait.models.fitting import fit_models
from geogait.sources.runners import SimulatedTrialSource
from geogait.data.sanity import (PLAUSIBLE_PERIOD, MeasurementError, MeasurementWarning, check_recording,
                            limits_trajectory)
from geogait.systems import PurcellSwimmer, purcell_x_extremal_gait
from geogait.data.trajectory import Trajectory


@pytest.fixture(scope="module")
def clean():
    source = SimulatedTrialSource(PurcellSwimmer(3), period=1.0, samples_per_cycle=100)
    return source.run(purcell_x_extremal_gait(), 30, np.random.default_rng(0))


def mutate(tr, **fields):
    kw = dict(t=tr.t, r=tr.r, g=tr.g, cost_rate=tr.cost_rate, commanded=tr.commanded, actuated=tr.actuated)
    kw.update(fields)
    return Trajectory(**kw)


def silent(tr, **kw):
    """check_recording, failing on any MeasurementWarning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeasurementWarning)
        return check_recording(tr, **kw)


def findings(tr, **kw):
    return check_recording(tr, warn=False, **kw)


def run(capsys, args):
    code = main(args)
    return code, capsys.readouterr().err


def pose(tr, x=None, y=None, theta=None):
    g = tr.g.copy()
    for k, v in enumerate((x, y, theta)):
        if v is not None:
            g[:, k] = v
    return g


# ---------------------------------------------------------------- clean data

def test_clean_trial_raises_no_finding(clean):
    assert silent(clean) == []
    u, why = limits_trajectory(clean)
    assert why is None and u is clean  # its commands agree with the measured joints: they give the limits


@pytest.mark.slow
def test_clean_trial_passes_propose_without_a_warning(clean, tmp_path, capsys):
    path = tmp_path / "clean.csv"
    clean.to_csv(path)
    code, err = run(capsys, ["propose", str(path), "--out", str(tmp_path / "p"), "--quiet"])
    assert code == 0 and "warning" not in err, err


# ---------------------------------------------------------------- finding 2: fit and propose agree

def _heading_glitch(tr, tmp_path):
    theta = tr.g[:, 2].copy()
    theta[1500] *= 1e5
    path = tmp_path / "glitch.csv"
    mutate(tr, g=pose(tr, theta=theta)).to_csv(path)
    return path, theta


@pytest.mark.slow
def test_one_sample_heading_glitch_is_refused_by_fit_and_by_propose(clean, tmp_path, capsys):
    path, _ = _heading_glitch(clean, tmp_path)
    for command in ("fit", "propose"):
        code, err = run(capsys, [command, str(path), "--out", str(tmp_path / command), "--quiet"])
        assert code == 2, (command, err)
        assert "theta at sample 1500" in err and "glitch" in err, (command, err)


def test_heading_glitch_folded_back_by_unwrapping_is_refused_by_the_python_fit(clean, tmp_path):
    _, theta = _heading_glitch(clean, tmp_path)
    folded = mutate(clean, g=pose(clean, theta=np.unwrap(theta)))  # what the gap-aware CSV reader makes of it
    assert abs(folded.g[1500, 2] - clean.g[1500, 2]) > 0.3  # a spike under the turn-rate limit
    with pytest.raises(MeasurementError, match=r"theta at sample 1500 .* jumps by .* straight back"):
        fit_models(folded)


@pytest.mark.slow
def test_heading_and_joint_swapped_is_named_by_fit_and_by_propose(clean, tmp_path, capsys):
    """Both commands say the same: the theta column has lost the direction of travel (fit refused the
    swap on its cycle count, propose wrote a table; the count now ignores a joint's slow trend)."""
    g, r = clean.g.copy(), clean.r.copy()
    g[:, 2], r[:, 0] = clean.r[:, 0], clean.g[:, 2]
    path = tmp_path / "swap.csv"
    Trajectory(clean.t, r, g, clean.cost_rate).to_csv(path)
    for command in ("fit", "propose"):
        code, err = run(capsys, [command, str(path), "--out", str(tmp_path / command), "--quiet"])
        assert code == 0, (command, err)
        assert "is the theta column the body's heading?" in err and "swapped" in err, (command, err)


@pytest.mark.slow
def test_a_slowly_steered_swimmer_is_counted_by_its_strides(tmp_path, capsys):
    """A joint's slow steering offset (one slow wave per record) is not the gait: fit and propose count
    the strides (the floor counted 1 cycle and refused the trial)."""
    from geogait.data.spectra import TREND_CYCLES, spectral_cycles

    t = np.arange(4000) * 0.01  # 40 cycles of 1 s
    phase = 2 * np.pi * t
    steer = 0.3 * np.sin(2 * np.pi * t / t[-1])
    r = np.column_stack([0.5 * np.sin(phase - k) + (steer if k == 0 else 0.0) for k in range(3)])
    r[:, 0] = 0.05 * np.sin(phase) + steer  # a joint that mostly steers
    assert spectral_cycles([r]) == 1  # the trend wins the plain count
    assert spectral_cycles([r], slowest=TREND_CYCLES) == 40
    traj = SimulatedTrialSource(PurcellSwimmer(3), period=1.0, samples_per_cycle=100).run(
        purcell_x_extremal_gait(), 40, np.random.default_rng(3))
    rr = traj.r.copy()
    rr[:, 0] += 0.6 * np.sin(2 * np.pi * (traj.t - traj.t[0]) / (traj.t[-1] - traj.t[0]))
    path = tmp_path / "steer.csv"
    Trajectory(traj.t, rr, traj.g, traj.cost_rate).to_csv(path)
    code, err = run(capsys, ["propose", str(path), "--out", str(tmp_path / "p"), "--quiet"])
    assert code == 0 and "cycles" not in err, err


@pytest.mark.slow
@pytest.mark.parametrize("time_constant, max_rate", [(0.1, None), (0.02, 6.0)])
def test_the_commands_of_a_lagging_or_rate_limited_servo_give_the_limits(time_constant, max_rate):
    """A servo that lags (or cannot follow) differs from its commands as a whole: the commands are what
    the robot was asked to do, and they give the limits (setting them aside shrank each next gait)."""
    from geogait.systems import KinematicPlant, ServoPlant

    plant = ServoPlant(KinematicPlant(PurcellSwimmer(3)), time_constant=time_constant, max_rate=max_rate)
    trial = SimulatedTrialSource(plant, period=1.0, samples_per_cycle=100).run(
        purcell_x_extremal_gait(), 30, np.random.default_rng(0))
    assert np.all(np.ptp(trial.commanded, axis=0) > np.ptp(trial.r, axis=0) + 0.05)  # the servo lags behind
    kept, why = limits_trajectory(trial)
    assert why is None and kept.commanded is not None
    u = trial.commanded.copy()
    u[700, 1] += 0.6  # and a glitch in them is still found
    _, why = limits_trajectory(mutate(trial, commanded=u))
    assert why is not None and "cmd_r1" in why and "sample 700" in why, why


# ---------------------------------------------------------------- finding 3: commanded columns

def test_glitch_in_a_commanded_column_does_not_loosen_the_limits(clean):
    u = clean.commanded.copy()
    u[1500, 0] += 0.6
    glitched = mutate(clean, commanded=u)
    assert limits_from_trajectory(glitched).max_rate[0] > 1.5 * limits_from_trajectory(clean).max_rate[0]  # the bug
    source, why = limits_trajectory(glitched)
    assert source.commanded is None and "cmd_r0" in why and "--joint-limits" in why, why
    fixed, base = limits_from_trajectory(source), limits_from_trajectory(clean)
    np.testing.assert_allclose(fixed.max_rate, base.max_rate, rtol=0.05)
    np.testing.assert_allclose(fixed.upper, base.upper, atol=0.01)


@pytest.mark.slow
def test_propose_warns_and_keeps_the_limits_of_the_measured_shapes(clean, tmp_path, capsys):
    limits = {}
    for name, shift in (("clean", 0.0), ("glitch", 0.6)):
        u = clean.commanded.copy()
        u[1500, 0] += shift
        path = tmp_path / f"{name}.csv"
        mutate(clean, commanded=u).to_csv(path)
        code, err = run(capsys, ["propose", str(path), "--out", str(tmp_path / name), "--quiet"])
        assert code == 0, err
        assert ("commanded set-points are not used" in err) == (name == "glitch"), err
        limits[name] = json.loads((tmp_path / name / "params.json").read_text())["limits"]
    np.testing.assert_allclose(limits["glitch"]["max_rate"], limits["clean"]["max_rate"], rtol=0.05)
    np.testing.assert_allclose(limits["glitch"]["upper"], limits["clean"]["upper"], atol=0.01)


def test_commanded_columns_pass_the_same_hard_checks(clean):
    u = clean.commanded.copy()
    u[700, 1] = 50.0
    with pytest.raises(MeasurementError, match=r"commanded column 1 \(cmd_r1\) at sample 700"):
        check_recording(mutate(clean, commanded=u))


# ---------------------------------------------------------------- finding 4: units and frames

def test_time_in_milliseconds_warns_naming_time_scale(clean):
    (msg,) = findings(mutate(clean, t=clean.t * 1000.0))
    assert "period is about 1000 s" in msg and "milliseconds" in msg and "--time-scale" in msg, msg
    assert PLAUSIBLE_PERIOD[1] < 1000.0


def test_time_in_milliseconds_warns_through_fit_models(clean):
    with pytest.warns(MeasurementWarning, match="milliseconds.*--time-scale"):
        fitted = fit_models(mutate(clean, t=clean.t * 1000.0))
    assert fitted.gait.period > PLAUSIBLE_PERIOD[1]  # it still fits, as given, but not silently


def test_time_in_minutes_is_refused_with_the_time_hint(clean):
    with pytest.raises(MeasurementError, match=r"is time in minutes\? .*--time-scale"):
        check_recording(mutate(clean, t=clean.t / 60.0))


@pytest.mark.slow
def test_time_scale_option_repairs_milliseconds(clean, tmp_path, capsys):
    path = tmp_path / "ms.csv"
    mutate(clean, t=clean.t * 1000.0).to_csv(path)
    code, err = run(capsys, ["propose", str(path), "--out", str(tmp_path / "a"), "--quiet"])
    assert code == 0 and "milliseconds" in err and "--time-scale" in err, err
    code, err = run(capsys, ["propose", str(path), "--time-scale", "0.001", "--out", str(tmp_path / "b"), "--quiet"])
    assert code == 0 and "warning" not in err, err
    params = json.loads((tmp_path / "b" / "params.json").read_text())
    assert abs(params["period_s"] - 1.0) < 0.05  # seconds again, not a 1000 s table


@pytest.mark.parametrize("name, g", [
    ("x and y swapped", lambda tr: pose(tr, x=tr.g[:, 1], y=tr.g[:, 0])),
    ("y negated", lambda tr: pose(tr, y=-tr.g[:, 1])),
])
def test_mirrored_frame_warns_left_handed(clean, name, g):
    (msg,) = findings(mutate(clean, g=g(clean)))
    assert "turns opposite to the heading" in msg and "left-handed" in msg and "negate y" in msg, (name, msg)


def test_heading_offset_by_90_degrees_warns(clean):
    (msg,) = findings(mutate(clean, g=pose(clean, theta=clean.g[:, 2] + np.pi / 2)))
    assert "-89 degrees to its heading" in msg or "-90 degrees to its heading" in msg, msg
    assert "theta offset by +90 degrees" in msg and "add pi/2 to theta" in msg, msg
    assert findings(mutate(clean, g=pose(clean, theta=clean.g[:, 2] + np.pi / 2)), forward=False) == []


def test_heading_reversed_warns_backwards(clean):
    (msg,) = findings(mutate(clean, g=pose(clean, theta=clean.g[:, 2] + np.pi)))
    assert "travels backwards" in msg and "add pi to theta" in msg, msg


def test_lengths_too_large_warn_naming_length_scale(clean):
    scaled = mutate(clean, g=pose(clean, x=60 * clean.g[:, 0], y=60 * clean.g[:, 1]))
    (msg,) = findings(scaled)
    assert "body lengths per radian of joint motion" in msg and "--length-scale" in msg, msg


def test_cost_in_milliwatts_warns_naming_cost_scale(clean):
    (msg,) = findings(mutate(clean, cost_rate=clean.cost_rate * 1000.0))
    assert "implied metric" in msg and "mW" in msg and "--cost-scale" in msg, msg
    assert findings(mutate(clean, cost_rate=clean.cost_rate * 10.0)) == []  # within the stated range


@pytest.mark.slow
def test_units_options_are_applied_before_the_check(clean, tmp_path, capsys):
    path = tmp_path / "mw.csv"
    mutate(clean, cost_rate=clean.cost_rate * 1000.0).to_csv(path)
    code, err = run(capsys, ["propose", str(path), "--cost-scale", "0.001", "--out", str(tmp_path / "c"), "--quiet"])
    assert code == 0 and "warning" not in err, err


def test_a_gait_that_hardly_moves_is_not_judged_for_its_frame():
    source = SimulatedTrialSource(PurcellSwimmer(3), period=1.0, samples_per_cycle=100)
    still = source.run(lambda phi: np.stack([0.5 * np.sin(phi), 0 * phi], -1), 12, np.random.default_rng(1))
    assert silent(still) == []  # a reciprocal gait: no net motion, no direction to judge


# ---------------------------------------------------------------- midlines

def _worm_midline():
    import os

    from geogait.data.midline import read_points

    path = "/work/shared/data/wt2_cb4853_short/short_worm_features.mat"
    if not os.path.exists(path):
        pytest.skip("the worm recording is absent")
    return read_points(path)


def _worm(points, t):
    from geogait.data.recording import recording_from_midline

    return recording_from_midline(points, t=t, modes="pca", n_modes=4, length_scale="body", toward="first")


def test_real_worm_recording_raises_no_finding():
    rec = _worm_midline()
    assert silent(_worm(rec.points, rec.times()), midline=True) == []


def test_midline_tail_first_warns_naming_forward_last():
    rec = _worm_midline()
    (msg,) = findings(_worm(rec.points[:, ::-1], rec.times()), midline=True)
    assert "travels backwards" in msg and "--forward last" in msg, msg


def test_midline_times_in_milliseconds_warn_naming_fps():
    rec = _worm_midline()
    (msg,) = findings(_worm(rec.points, rec.times() * 1000.0), midline=True)
    assert "milliseconds" in msg and "--fps" in msg, msg


@pytest.mark.slow
def test_a_body_that_moves_sideways_on_purpose_can_say_so(tmp_path, capsys):
    """The three-branch swimmer has no front: its travel at an angle to the heading is no frame mistake,
    and --travel any says so (the warning names the option)."""
    path = tmp_path / "tb.csv"
    assert main(["simulate", "--system", "three-branch", "--seed", "1", "--cycles", "30", "--out", str(path),
                 "--quiet"]) == 0
    code, err = run(capsys, ["fit", str(path), "--out", str(tmp_path / "f"), "--quiet"])
    assert code == 0 and "degrees to its heading" in err and "--travel any" in err, err
    code, err = run(capsys, ["fit", str(path), "--out", str(tmp_path / "g"), "--quiet", "--travel", "any"])
    assert code == 0 and "heading" not in err, err
