"""geogait.sources.hardware.source, issue 11: plausibility bounds, the pre-trial ramp, the watchdog, fallback saves,
measurement sanity checks, and a property test that no sent set-point is unsafe.

No test reads the wall clock: trials run on a :class:`FakeClock` whose ``sleep`` advances simulated
time. Callbacks that "hang" block on a :class:`threading.Event` the test sets afterwards; the
watchdog measures their timeout on the fake clock (its real-time waits only keep a fast callback
from costing simulated time, they decide nothing).
"""

from __future__ import annotations

import math
import threading
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from fake_clock import FakeClock

from geogait.errors import GeogaitError, InputError
from geogait.sources.hardware.source import (
    GAIT_LIMIT_TOLERANCE,
    LIMIT_MARGIN,
    PLAUSIBLE_ANGLE,
    RATE_FACTOR,
    HardwareTrialSource,
    JointLimits,
    PlausibilityError,
    TrialAborted,
    TrialSaveWarning,
    check_plausible_gait,
    check_plausible_limits,
    limits_from_trajectory,
    setpoint_table,
)
from geogait.data.trajectory import Trajectory

PERIOD, RATE = 0.5, 100.0
LIMIT, MAX_RATE = 1.2, 10.0  # rad, rad/s


def sine_gait(a0=0.5, a1=0.4):
    """r = (a0 sin phi, a1 cos phi): starts at (0, a1), peak speeds a * 2 pi / period."""
    return lambda phi: np.stack([a0 * np.sin(phi), a1 * np.cos(phi)], axis=-1)


class Robot:
    """Reports, every 1/sample_rate of simulated time, its joint angles: ``r0`` until the first
    set-point arrives, then the last set-point (a perfect servo). ``glitch(k, sample)`` may rewrite
    the k-th sample."""

    def __init__(self, clk, r0, sample_rate=100.0, glitch=None):
        self.clk, self.r = clk, np.asarray(r0, dtype=float)
        self.sample_rate, self.next_t, self.glitch = sample_rate, 0.0, glitch
        self.received, self.samples = [], []

    def send_setpoint(self, t, r):
        self.received.append((t, np.array(r, dtype=float)))
        self.r = np.array(r, dtype=float)

    def read_state(self):
        if self.clk.now < self.next_t:
            return None
        t = self.next_t
        self.next_t += 1.0 / self.sample_rate
        s = (t, (0.1 * t, 0.0, 0.0), self.r.copy(), 1.0)
        if self.glitch is not None:
            s = self.glitch(len(self.samples), s)
        self.samples.append(s)
        return s


def _source(clk, robot, **kw):
    opts = dict(period=PERIOD, rate=RATE, joint_limits=LIMIT, max_rate=MAX_RATE, clock=clk.clock,
                sleep=clk.sleep)
    opts.update(kw)
    return HardwareTrialSource(robot.send_setpoint, robot.read_state, **opts)


def _sent(robot):
    return np.array([t for t, _ in robot.received]), np.array([r for _, r in robot.received])


# ------------------------------------------------------------------ item 5: the public plausibility API

def _recorded(commanded: bool):
    t = np.linspace(0.0, 2.0, 401)
    r = np.stack([0.6 * np.sin(2 * np.pi * t), -0.2 + 0.3 * np.cos(2 * np.pi * t), 0.1 * t], axis=-1)
    if commanded:
        return Trajectory(t, r, np.zeros((t.size, 3)), commanded=r[:, :2] * 1.1, actuated=[True, True, False])
    return Trajectory(t, r, np.zeros((t.size, 3)), actuated=[True, True, False])


@pytest.mark.parametrize("commanded", [False, True])
def test_limits_from_trajectory_are_the_range_plus_margin_and_the_peak_rate_times_factor(commanded):
    traj = _recorded(commanded)
    lim = limits_from_trajectory(traj)
    scale = 1.1 if commanded else 1.0  # the commanded channels are 1.1 x the measured ones
    # analytic range and peak speed of the two actuated joints (the passive one is ignored)
    lo = scale * np.array([-0.6, -0.5]) - LIMIT_MARGIN
    hi = scale * np.array([0.6, 0.1]) + LIMIT_MARGIN
    peak = scale * np.array([0.6, 0.3]) * 2 * np.pi
    assert lim.n_u == 2
    np.testing.assert_allclose(lim.lower, lo, atol=1e-3)
    np.testing.assert_allclose(lim.upper, hi, atol=1e-3)
    np.testing.assert_allclose(lim.max_rate, RATE_FACTOR * peak, rtol=2e-3)
    wide = limits_from_trajectory(traj, margin=0.3, rate_factor=2.0)
    np.testing.assert_allclose(wide.upper - lim.upper, 0.2)
    np.testing.assert_allclose(wide.max_rate / lim.max_rate, 2.0 / RATE_FACTOR)
    check_plausible_limits(lim, where="test")  # plausible: returns None, raises nothing


def test_limits_from_trajectory_refuses_bad_input():
    traj = _recorded(False)
    for kw in (dict(margin=-0.1), dict(margin=math.nan), dict(rate_factor=0.0), dict(rate_factor=True)):
        with pytest.raises(InputError):
            limits_from_trajectory(traj, **kw)
    t = np.linspace(0.0, 1.0, 50)
    still = Trajectory(t, np.zeros((50, 1)), np.zeros((50, 3)))
    with pytest.raises(InputError, match="never move"):
        limits_from_trajectory(still)
    with pytest.raises(TypeError, match="Trajectory"):
        limits_from_trajectory({"t": t})


def test_joint_limits_describe_and_round_trip():
    lim = JointLimits([-1.0, -0.5], [1.0, 0.25], 3.0)
    np.testing.assert_array_equal(lim.max_rate, [3.0, 3.0])
    text = lim.describe()
    assert "\n" not in text and "0.25" in text and "rad/s" in text and "r1" in text
    assert JointLimits.from_dict(lim.to_dict()) == lim and lim != JointLimits(-1.0, 1.0, 3.0)
    with pytest.raises(InputError, match="max_rate"):
        JointLimits.from_dict({"lower": [0.0], "upper": [1.0]})
    with pytest.raises(InputError, match="different lengths"):
        JointLimits([-1.0, -1.0], [1.0, 1.0, 1.0], 1.0)
    with pytest.raises(ValueError):
        lim.lower[0] = 5.0  # read-only


@pytest.mark.parametrize("lower,upper,rate,match", [
    (-50.2, 1.0, 1.0, r"-50\.2 rad, beyond the plausible"),  # the 50 rad amplitude
    (-1.0, 1166.0, 1.0, "1166 rad"),  # the issue's --threshold 1e12 table
    (-1.0, 1.0, 310.0, "310 rad/s"),
    (1.0, 1.0, 1.0, "not below the upper limit"),
    (0.5, -0.5, 1.0, "not below the upper limit"),
    (-1.0, math.nan, 1.0, "nan"),
    (-math.inf, 1.0, 1.0, "finite"),
    (-1.0, 1.0, 0.0, "positive"),
])
def test_check_plausible_limits_names_the_value_and_the_bound(lower, upper, rate, match):
    with pytest.raises(PlausibilityError, match=match) as info:
        check_plausible_limits(JointLimits([-1.0, lower], [1.0, upper], rate), where="propose --joint-limits")
    assert str(info.value).startswith("propose --joint-limits") and isinstance(info.value, InputError)


def test_check_plausible_gait_refuses_what_the_clamp_should_not_bend():
    lim = JointLimits(-1.0 * np.ones(2), np.ones(2), np.full(2, 5.0))
    check_plausible_gait(sine_gait(0.8, 0.8), lim, period=2.0, where="t")  # within: no error
    # a little outside (by less than the tolerance) passes: the clamp clips that
    check_plausible_gait(sine_gait(1.0 + 0.9 * GAIT_LIMIT_TOLERANCE, 0.5), lim, period=2.0, where="t")
    with pytest.raises(PlausibilityError, match=r"by 0\.7 rad \(reaching 1\.7 rad"):
        check_plausible_gait(sine_gait(1.7, 0.5), lim, period=2.0, where="t")
    # 50 rad amplitude: beyond PLAUSIBLE_ANGLE whatever the limits, also with none
    with pytest.raises(PlausibilityError, match="PLAUSIBLE_ANGLE"):
        check_plausible_gait(sine_gait(50.0, 0.5), None, period=2.0, where="t")
    # peak speed 0.8 * 2 pi / 0.3 = 16.8 rad/s: 3.4 x max_rate (tolerated 2 x)
    with pytest.raises(PlausibilityError, match=r"3\.35 times its max_rate"):
        check_plausible_gait(sine_gait(0.8, 0.1), lim, period=0.3, where="t")
    with pytest.raises(PlausibilityError, match="PLAUSIBLE_JOINT_RATE"):
        check_plausible_gait(sine_gait(0.8, 0.1), None, period=0.05, where="t")
    with pytest.raises(InputError, match="2 shape variables but the limits are for 3"):
        check_plausible_gait(sine_gait(), JointLimits(-np.ones(3), np.ones(3), 1.0), period=1.0, where="t")
    with pytest.raises(InputError, match="non-finite"):
        check_plausible_gait(lambda phi: np.full((phi.size, 2), np.nan), lim, period=1.0, where="t")


def test_source_checks_its_limits_at_construction_and_each_gait_at_run():
    with pytest.raises(PlausibilityError, match="PLAUSIBLE_ANGLE"):
        HardwareTrialSource(lambda t, r: None, lambda: None, period=1.0, joint_limits=100.0)
    with pytest.raises(PlausibilityError, match="PLAUSIBLE_JOINT_RATE"):
        HardwareTrialSource(lambda t, r: None, lambda: None, period=1.0, max_rate=500.0)
    clk = FakeClock()
    robot = Robot(clk, (0.0, 0.4))
    src = _source(clk, robot, joint_limits=JointLimits(-np.ones(2), np.ones(2), np.full(2, 4.0)),
                  max_rate=None)  # the JointLimits' max_rate is used
    with pytest.raises(PlausibilityError, match="max_rate 4 rad/s"):
        src.run(sine_gait(0.8, 0.4), 1, None)  # 10 rad/s
    assert robot.received == [] and robot.samples == []


def test_setpoint_table_takes_joint_limits_and_rate_limits_its_first_setpoint_from_start():
    lim = JointLimits(-np.ones(2), np.ones(2), np.full(2, 2.0))
    _, r = setpoint_table(sine_gait(1.5, 0.4), 1.0, 50.0, 1, joint_limits=lim, start=[-1.0, -1.0])
    step = 2.0 / 50.0
    assert np.all(np.abs(r) <= 1.0)
    np.testing.assert_allclose(r[0], [-1.0 + step, -1.0 + step])  # not gait(0) = (0, 0.4) at once
    assert np.abs(np.diff(r, axis=0)).max() <= step * (1 + 1e-9)


# ------------------------------------------------------------------ item 1: the pre-trial ramp

def test_robot_outside_its_limits_is_refused_or_brought_back_within_the_limits_and_the_rate(tmp_path):
    """Issue 11: a robot reporting 3.0 rad with limits +-1.2 used to be commanded 1.14 at once. No
    set-point can then be both inside the limits and within one rate step of the pose: nothing is sent.
    A pose less than one step outside is brought in: every set-point inside the limits and the rate."""
    clk = FakeClock()
    robot = Robot(clk, (3.0, 0.4))
    with pytest.raises(TrialAborted, match="outside its limits") as info:
        _source(clk, robot, save_dir=tmp_path).run(sine_gait(), 1, None)
    assert info.value.reason == "refused" and robot.received == []
    step = MAX_RATE / RATE
    near = (LIMIT + 0.5 * step, 0.4)
    robot = Robot(clk, near)
    src = _source(clk, robot, save_dir=tmp_path)
    src.run(sine_gait(), 1, None)
    t, r = _sent(robot)
    steps = np.abs(np.diff(np.vstack([near, r]), axis=0))
    assert steps.max() <= step * (1 + 1e-9)
    assert np.all(np.abs(r) <= LIMIT)  # the ramp too is inside the limits
    ramp = r[t < 0]
    assert ramp.shape[0] == src.last_report.n_ramp > 0 and np.all(np.diff(ramp[:, 0]) < 0)
    np.testing.assert_array_equal(r[t >= 0][0], [0.0, 0.4])  # the trial starts at gait(0)


def test_without_a_rate_limit_the_ramp_still_moves_slowly(tmp_path):
    """Review of issue 11: with max_rate=None there was no ramp, and a robot 1 rad from gait(0) jumped."""
    from geogait.sources.hardware.source import UNLIMITED_RAMP_RATE

    clk = FakeClock()
    robot = Robot(clk, (1.0, 0.4))
    _source(clk, robot, save_dir=tmp_path, max_rate=None).run(sine_gait(), 1, None)
    t, r = _sent(robot)
    ramp = np.vstack([[1.0, 0.4], r[t < 0], r[t >= 0][:1]])
    assert len(ramp) > 2 and np.abs(np.diff(ramp, axis=0)).max() <= UNLIMITED_RAMP_RATE / RATE * (1 + 1e-9)


@pytest.mark.parametrize("pose,match", [
    ((np.nan, 0.0), "1 with NaN/inf"),
    ((0.0, 50.0), "implausible"),
])
def test_no_motion_at_all_without_a_valid_reported_pose(tmp_path, pose, match):
    """Issue 11: with a NaN pose the first set-point used to jump 2 rad (33 allowed steps)."""
    clk = FakeClock()
    robot = Robot(clk, pose, sample_rate=1e-3)  # one (bad) sample, then silence
    src = _source(clk, robot, save_dir=tmp_path, timeout=0.5)
    with pytest.raises(TrialAborted, match=match) as info:
        src.run(sine_gait(), 1, None)
    exc = info.value
    assert exc.reason == "no state" and "nothing was sent" in str(exc)
    assert robot.received == [] and exc.path is None and list(tmp_path.iterdir()) == []
    assert isinstance(exc, GeogaitError) and src.last_report.aborted == "no state"


def test_wrong_length_pose_and_far_away_pose_are_refused():
    clk = FakeClock()
    robot = Robot(clk, (0.0, 0.0, 0.0))
    with pytest.raises(TrialAborted, match="3 values but the gait has 2") as info:
        _source(clk, robot).run(sine_gait(), 1, None)
    assert info.value.reason == "no state" and robot.received == []
    robot = Robot(clk, (1.1, 0.0))  # 1.1 rad away at 1e-3 rad/s: a ramp of 18 minutes
    with pytest.raises(TrialAborted, match="MAX_RAMP_DURATION") as info:
        _source(clk, robot, max_rate=1e-3).run(lambda phi: np.zeros((np.size(phi), 2)), 1, None)
    assert info.value.reason == "refused" and robot.received == []


# ------------------------------------------------------------------ item 2: the watchdog

class Blocking:
    """Wraps a callback: call number ``at`` blocks until ``release`` is set (at fake time ``t_blocked``)."""

    def __init__(self, fn, at, clk):
        self.fn, self.at, self.calls, self.clk = fn, at, 0, clk
        self.release, self.blocked = threading.Event(), threading.Event()
        self.t_blocked = None

    def __call__(self, *args):
        self.calls += 1
        if self.calls == self.at:
            self.t_blocked = self.clk.now
            self.blocked.set()
            assert self.release.wait(30), "the test never released the callback"
        return self.fn(*args)


@pytest.mark.slow
@pytest.mark.parametrize("which", ["send_setpoint", "read_state", "abort"])
def test_a_callback_that_blocks_beyond_the_timeout_aborts_cleanly(tmp_path, which):
    """Issue 11: a callback blocking 4 s against a 0.5 s timeout used to be waited for."""
    clk = FakeClock()
    robot = Robot(clk, sine_gait()(np.zeros(1))[0])
    held = []
    cbs = {"send_setpoint": robot.send_setpoint, "read_state": robot.read_state, "abort": lambda: False}
    cbs[which] = blocking = Blocking(cbs[which], at=30, clk=clk)
    src = HardwareTrialSource(cbs["send_setpoint"], cbs["read_state"], abort=cbs["abort"], period=PERIOD,
                              rate=RATE, joint_limits=LIMIT, max_rate=MAX_RATE, timeout=0.5,
                              clock=clk.clock, sleep=clk.sleep, save_dir=tmp_path,
                              on_abort=lambda: held.append(clk.now))
    try:
        with pytest.raises(TrialAborted, match=f"{which} did not return within the timeout of 0.5 s") as info:
            src.run(sine_gait(), 4, None)
        n_sent = len(robot.received)
        exc = info.value
        assert exc.reason == "timeout" and held and blocking.blocked.is_set()
        assert exc.path == tmp_path / "trial_0000.aborted.npz" and exc.path.exists()  # data saved
        assert 0.5 <= held[0] - blocking.t_blocked < 0.6  # measured on the fake clock
        assert exc.n_samples >= 3 and Trajectory.load_npz(exc.path).n_samples == exc.n_samples
        # while the call is blocked, the source refuses another trial without calling anything
        with pytest.raises(TrialAborted, match="still blocked") as again:
            src.run(sine_gait(), 1, None)
        assert again.value.reason == "hung" and len(robot.received) == n_sent
    finally:
        blocking.release.set()
    # once the call has returned, nothing more was sent by the abandoned trial, and trials work again
    for _ in range(1000):
        if src._hung is None or src._hung[1].done():
            break
        threading.Event().wait(0.01)  # a hang guard only: waits for the released thread to finish
    assert len(robot.received) == n_sent + (which == "send_setpoint")  # the blocked send completed late
    src.run(sine_gait(), 1, None)
    assert src.last_report.aborted is None


@pytest.mark.slow
def test_a_hanging_on_abort_does_not_lose_the_data(tmp_path):
    clk = FakeClock()
    robot = Robot(clk, sine_gait()(np.zeros(1))[0])
    hold = Blocking(lambda: None, at=1, clk=clk)
    stop = threading.Event()

    def send(t, r):
        robot.send_setpoint(t, r)
        if len(robot.received) == 20:
            stop.set()

    src = HardwareTrialSource(send, robot.read_state, period=PERIOD, rate=RATE, timeout=0.5,
                              clock=clk.clock, sleep=clk.sleep, save_dir=tmp_path, abort=stop,
                              on_abort=hold)
    try:
        with pytest.raises(TrialAborted, match="on_abort did not return") as info:
            src.run(sine_gait(), 2, None)
        assert info.value.reason == "abort" and info.value.path.exists()
    finally:
        hold.release.set()


# ------------------------------------------------------------------ item 3: fallback save

def test_a_failed_save_goes_to_the_fallback_location(tmp_path):
    """Issue 11: save_dir being a file used to raise a bare FileExistsError and lose the trajectory."""
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("a file in the way")
    fallback = tmp_path / "fallback"
    clk = FakeClock()
    robot = Robot(clk, sine_gait()(np.zeros(1))[0])
    src = _source(clk, robot, save_dir=blocker, fallback_dir=fallback)
    with pytest.warns(TrialSaveWarning, match=f"saved to {fallback}"):
        traj = src.run(sine_gait(), 1, None)
    rep = src.last_report
    assert rep.path == fallback / "trial_0000.npz" and "not_a_dir" in rep.save_error
    np.testing.assert_array_equal(Trajectory.load_npz(rep.path).t, traj.t)
    # an aborted trial keeps its suffix
    stop = threading.Event()
    src.abort = stop
    src.send_setpoint = lambda t, r: (robot.send_setpoint(t, r), stop.set() if t > 0.2 else None)
    with pytest.warns(TrialSaveWarning):
        with pytest.raises(TrialAborted, match="saved to .*fallback") as info:
            src.run(sine_gait(), 1, None)
    assert info.value.path == fallback / "trial_0001.aborted.npz" and info.value.path.exists()
    assert info.value.report.save_error and info.value.report.path == info.value.path


def test_fallback_files_are_never_overwritten(tmp_path):
    target = tmp_path / "a_directory.npz"
    target.mkdir()  # save_path names a directory: the rename onto it fails
    clk = FakeClock()
    robot = Robot(clk, sine_gait()(np.zeros(1))[0])
    src = _source(clk, robot, save_path=target, fallback_dir=tmp_path / "fb")
    with pytest.warns(TrialSaveWarning):
        first = src.run(sine_gait(), 1, None)
        p1 = src.last_report.path
        second = src.run(sine_gait(0.3, 0.4), 1, None)
        p2 = src.last_report.path
    assert (p1.name, p2.name) == ("a_directory.npz", "a_directory-1.npz")
    np.testing.assert_array_equal(Trajectory.load_npz(p1).r, first.r)
    np.testing.assert_array_equal(Trajectory.load_npz(p2).r, second.r)


def test_when_the_fallback_fails_too_the_trajectory_is_still_returned(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    clk = FakeClock()
    robot = Robot(clk, sine_gait()(np.zeros(1))[0])
    src = _source(clk, robot, save_dir=blocker, fallback_dir=blocker / "sub")
    with pytest.warns(TrialSaveWarning, match="NOT on disk"):
        traj = src.run(sine_gait(), 1, None)
    assert traj.n_samples > 10 and src.last_report.path is None and "fallback" in src.last_report.save_error


# ------------------------------------------------------------------ item 4: measurement sanity checks

def test_glitches_are_dropped_and_counted():
    """Issue 11: a 50 rad joint glitch or a 1e6 pose jump used to enter the trajectory."""
    def glitch(k, s):
        t, g, r, c = s
        if k == 20:
            r = r + np.array([50.0, 0.0])  # absurd angle
        if k == 30:
            r = r + np.array([0.0, 1.0])  # 1 rad in 10 ms: 100 rad/s against max_rate 10
        if k == 40:
            g = (1e6, 0.0, 0.0)
        if k == 50:
            g = (g[0], g[1], 2.0)  # 2 rad heading jump in 10 ms
        return (t, g, r, c)

    clk = FakeClock()
    robot = Robot(clk, sine_gait()(np.zeros(1))[0], glitch=glitch)
    src = _source(clk, robot)
    traj = src.run(sine_gait(), 1, None)
    bad_t = [robot.samples[k][0] for k in (20, 30, 40, 50)]
    assert not np.isin(bad_t, traj.t).any()
    assert src.last_report.n_implausible == 4
    assert np.abs(traj.r).max() <= LIMIT and np.abs(traj.g[:, 0]).max() < 1.0


def test_too_many_implausible_samples_in_a_row_abort_the_trial(tmp_path):
    # from sample 40 on, the sensor reports degrees: every sample jumps by tens of "radians"
    clk = FakeClock()
    robot = Robot(clk, sine_gait()(np.zeros(1))[0],
                  glitch=lambda k, s: s if k < 40 else (s[0], s[1], np.degrees(s[2]) + 30.0, s[3]))
    src = _source(clk, robot, save_dir=tmp_path)
    with pytest.raises(TrialAborted, match="implausible samples in a row") as info:
        src.run(sine_gait(), 2, None)
    assert info.value.reason == "implausible" and info.value.path.exists()
    assert info.value.report.n_implausible == 10 and len(robot.samples) == 50


# ------------------------------------------------------------------ item 6: the property

@st.composite
def fourier_gaits(draw, n):
    """r_j(phi) = c_j + sum_k a_jk cos(k phi) + b_jk sin(k phi), k = 1..3, modest amplitudes."""
    c = np.array(draw(st.lists(st.floats(-0.6, 0.6), min_size=n, max_size=n)))
    ab = np.array(draw(st.lists(st.floats(-0.5, 0.5), min_size=6 * n, max_size=6 * n))).reshape(n, 2, 3)
    ab[:, :, 1:] *= 0.3
    k = np.arange(1, 4)

    def gait(phi):
        phi = np.asarray(phi, dtype=float)[:, None]
        return c + np.cos(phi * k) @ ab[:, 0].T + np.sin(phi * k) @ ab[:, 1].T
    return gait


_PROPERTY_ARGS = dict(data=st.data(), n=st.integers(1, 3), rate=st.sampled_from([20.0, 50.0, 100.0]),
                      period=st.floats(1.0, 3.0))


@pytest.mark.slow
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**_PROPERTY_ARGS)
def test_no_sent_setpoint_leaves_the_limits_or_exceeds_the_rate(data, n, rate, period):
    _no_sent_setpoint_leaves_the_limits_or_exceeds_the_rate(data, n, rate, period)


@pytest.mark.slow
@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**_PROPERTY_ARGS)
def test_many_starts_no_sent_setpoint_leaves_the_limits_or_exceeds_the_rate(data, n, rate, period):
    _no_sent_setpoint_leaves_the_limits_or_exceeds_the_rate(data, n, rate, period)


def _no_sent_setpoint_leaves_the_limits_or_exceeds_the_rate(data, n, rate, period):
    lo = np.array(data.draw(st.lists(st.floats(-2.0, -0.2), min_size=n, max_size=n)))
    hi = np.array(data.draw(st.lists(st.floats(0.2, 2.0), min_size=n, max_size=n)))
    mr = np.array(data.draw(st.lists(st.floats(2.0, 20.0), min_size=n, max_size=n)))
    # any reported start: often outside the limits, sometimes NaN, inf or absurd
    start = np.array(data.draw(st.lists(st.floats(-3.0, 3.0), min_size=n, max_size=n)))
    if data.draw(st.integers(0, 4)) == 0:
        start[data.draw(st.integers(0, n - 1))] = data.draw(st.sampled_from([math.nan, math.inf, -40.0]))
    gait = data.draw(fourier_gaits(n))
    clk = FakeClock()
    robot = Robot(clk, start)
    src = HardwareTrialSource(robot.send_setpoint, robot.read_state, period=period, rate=rate,
                              joint_limits=(lo, hi), max_rate=mr, clock=clk.clock, sleep=clk.sleep,
                              timeout=0.5)
    valid_start = bool(np.isfinite(start).all() and np.abs(start).max() <= PLAUSIBLE_ANGLE)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SetpointClampWarning: expected for these gaits
        try:
            src.run(gait, 1.0, None)
        except PlausibilityError:
            assert robot.received == [] and robot.samples == []  # refused before anything happened
            event("gait refused")
            return
        except TrialAborted as exc:
            outside = np.maximum(lo - start, start - hi) if valid_start else None
            if valid_start and exc.reason == "refused":  # reported further outside than one rate step
                assert np.any(outside > mr / rate) and robot.received == []
                event("start outside the limits by more than a step: refused")
                return
            assert exc.reason == "no state" and not valid_start
    if not valid_start:
        assert robot.received == []
        event("no valid start: nothing sent")
        return
    event("ran" + (" from outside the limits" if np.any((start < lo) | (start > hi)) else ""))
    assert robot.received, "a valid start and an accepted gait must run"
    t, r = _sent(robot)
    step = mr / rate
    prev = np.vstack([start[None], r[:-1]])
    assert np.all(np.abs(r - prev) <= step * (1 + 1e-9) + 1e-12), "rate limit broken"
    assert np.all(np.diff(t) > 0)
    trial = t >= 0
    assert np.all((r >= lo) & (r <= hi)), "a set-point (ramp or trial) left the limits"
    ramp = r[~trial]
    rep = src.last_report
    assert rep.n_ramp == ramp.shape[0] and rep.n_sent == int(trial.sum()) and rep.aborted is None


def test_cancel_stops_a_running_trial_and_saves_its_data(tmp_path):
    """What the optimizer calls when its trial_timeout runs out: the trial aborts at its next set-point."""
    clk = FakeClock()
    robot = Robot(clk, sine_gait()(np.zeros(1))[0])
    holder = {}

    def send(t, r):
        robot.send_setpoint(t, r)
        if len(robot.received) == 20:
            holder["src"].cancel()  # from the optimizer's thread, in real use

    holder["src"] = src = HardwareTrialSource(send, robot.read_state, period=PERIOD, rate=RATE,
                                              clock=clk.clock, sleep=clk.sleep, save_dir=tmp_path)
    with pytest.raises(TrialAborted, match="abort was signalled") as info:
        src.run(sine_gait(), 2, None)
    assert info.value.reason == "abort" and info.value.path.exists() and len(robot.received) == 20
    robot2 = Robot(clk, sine_gait()(np.zeros(1))[0])  # the request does not outlive the trial
    src2 = HardwareTrialSource(robot2.send_setpoint, robot2.read_state, period=PERIOD, rate=RATE,
                               clock=clk.clock, sleep=clk.sleep)
    src2.cancel()
    src2.run(sine_gait(), 1, None)
    assert src2.last_report.aborted is None


# ------------------------------------------------------------------ the periodic clamp (issue 26: public, in setpoints)

def test_the_periodic_clamp_is_the_clamp_of_repeated_copies_and_safe_to_repeat():
    """periodic_clamp keeps the last of k copies clamped in a row: the same numbers as safety_clamp over
    np.tile(raw, k), on a table that needs several copies to settle; and the repeated table is safe."""
    from geogait.sources.hardware import periodic_clamp, safety_clamp

    raw = np.column_stack([np.linspace(0.0, 1.0, 20), np.sin(np.linspace(0, 2 * np.pi, 20))])
    limits = JointLimits(lower=[-0.9, -0.8], upper=[0.9, 0.8], max_rate=[0.03, 0.5])
    got = periodic_clamp(raw, 1.0, limits)
    settled = [k for k in range(2, 11)
               if np.array_equal(safety_clamp(np.tile(raw, (k, 1)), 1.0, limits.lower, limits.upper,
                                              limits.max_rate)[-20:], got)]
    assert settled and settled[0] > 2  # several copies were needed
    repeated = np.tile(got, (3, 1))
    assert np.all(np.abs(np.diff(repeated, axis=0)) <= limits.max_rate * (1 + 1e-9))
    assert np.all(repeated >= limits.lower) and np.all(repeated <= limits.upper)
    # a table already safe to repeat is returned unchanged, exactly
    smooth = 0.5 * np.sin(np.linspace(0, 2 * np.pi, 50, endpoint=False))[:, None]
    np.testing.assert_array_equal(periodic_clamp(smooth, 1.0, JointLimits(-1.0, 1.0, 1.0)), smooth)


def test_a_table_that_never_settles_is_refused_by_the_periodic_clamp(monkeypatch):
    import geogait.sources.hardware.setpoints as setpoints
    from geogait.errors import InputTypeError
    from geogait.sources.hardware import periodic_clamp

    raw = np.linspace(0.0, 1.0, 20)[:, None]  # a ramp 10 times faster than the rate limit: settles slowly
    with pytest.raises(InputError, match="cannot be made safe to repeat.*joint 0"):
        periodic_clamp(raw, 1.0, JointLimits(lower=-2.0, upper=2.0, max_rate=0.005))
    fast = np.linspace(0.0, 0.1, 20)[:, None]
    periodic_clamp(fast, 1.0, JointLimits(-2.0, 2.0, 0.05))  # settles within the default copies
    monkeypatch.setattr(setpoints, "PERIODIC_CLAMP_COPIES", 1)  # the one-pass clamp only: not periodic here
    with pytest.raises(InputError, match="after clamping 1 copies"):
        periodic_clamp(fast, 1.0, JointLimits(-2.0, 2.0, 0.05))
    with pytest.raises(InputTypeError, match="JointLimits"):
        periodic_clamp(fast, 1.0, (-2.0, 2.0))


def test_the_split_modules_keep_every_old_name():
    """geogait.sources.hardware.source (the old module) and the package export the same public names."""
    import geogait.sources.hardware as hardware
    import geogait.sources.hardware.source as source

    for name in source.__all__:
        assert getattr(hardware, name) is getattr(source, name), name
    from geogait.sources.hardware.limits import safety_clamp
    from geogait.sources.hardware.report import TrialAborted as Aborted

    assert source.safety_clamp is safety_clamp and source.TrialAborted is Aborted
