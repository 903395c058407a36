"""geogait.sources.hardware.source: the safety clamp, set-point tables, and HardwareTrialSource against stand-in robots.

No test here reads the wall clock: every trial runs on a :class:`FakeClock` whose ``sleep``
advances simulated time, injected through ``HardwareTrialSource(clock=, sleep=)``. Two stand-ins:

* :class:`SimulatedRobot`, a 3-link Purcell swimmer on the simulated clock: a first-order servo
  follows the received set-points, the pose integrates ``xi = A(r) rdot`` with exact SE(2) steps,
  and samples on the robot's own clock (offset by 1000 s) come back with 25-35 ms latency (so
  some arrive out of order), 10 % dropped and 3 % duplicated, all from a seeded generator;
* :class:`LoopbackRobot`, which reports the last set-point as its joint angles, for the
  abort/error paths that need exact control of when things happen.
"""

from __future__ import annotations

import heapq
import pickle
import threading
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fake_clock import FakeClock

from geogait.sources.hardware.source import (
    ABORTED_SUFFIX,
    HardwareTrialSource,
    PlausibilityError,
    SetpointClampWarning,
    TrialAborted,
    safety_clamp,
    setpoint_table,
    write_setpoint_table,
)
from geogait.lie.core import se2_compose, se2_exp, se2_inverse
from geogait.optimize.parametrize import EllipseBumps
from geogait.systems import PurcellSwimmer, gait_motion
from geogait.data.trajectory import Trajectory, TrajectoryError

PERIOD, RATE, CYCLES = 0.5, 100.0, 4
LIMIT, MAX_RATE = 1.5, 20.0  # rad, rad/s; the test gait peaks at 0.8 rad and 10 rad/s


def circle_gait():
    """r = 0.8 (sin phi, cos phi) as the optimizer would hand it over (EllipseBumps.gait)."""
    par = EllipseBumps(2, 10)
    return par.gait(par.pack(a=[0.8, 0.8], phase=[0.0, np.pi / 2]))


# ------------------------------------------------------------------ stand-in robot on simulated time

class SimulatedRobot:
    """A 3-link Purcell swimmer driven by a servo, sampled by a lossy sensor link, on ``clk``'s time.

    Its state is advanced to the clock's time whenever the trial source calls it, in sub-steps
    of ``substep`` seconds, each sample taken exactly at its own time on the robot's clock.
    """

    def __init__(self, clk, *, r0=(0.0, 0.0), seed=0, tau=0.01, sample_rate=100.0,
                 latency=(0.025, 0.035), drop=0.10, duplicate=0.03, clock_offset=1000.0,
                 substep=0.002, passive_gain=None):
        self.clk, self.system = clk, PurcellSwimmer(3)
        self.rng = np.random.default_rng(seed)
        self.r = np.asarray(r0, dtype=float).copy()
        self.setpoint, self.g, self.power = self.r.copy(), np.zeros(3), 0.0
        self.tau, self.sample_rate, self.latency = tau, sample_rate, latency
        self.drop, self.duplicate, self.offset, self.substep = drop, duplicate, clock_offset, substep
        self.passive_gain = passive_gain  # None: both joints driven; else joint 1 = gain * joint 0
        self.t_start = self.last = self.next_sample = clk.now
        self.pending, self.order, self.received = [], 0, []

    def _integrate(self, until):
        span = until - self.last
        if span <= 0:
            return
        steps = max(1, int(np.ceil(span / self.substep)))
        h = span / steps
        for _ in range(steps):
            r_new = self.r.copy()
            if self.passive_gain is None:
                r_new += (self.setpoint - self.r) * (1.0 - np.exp(-h / self.tau))
            else:  # one driven joint; the other follows it mechanically
                r_new[0] += (self.setpoint[0] - self.r[0]) * (1.0 - np.exp(-h / self.tau))
                r_new[1] = self.passive_gain * r_new[0]
            dr = r_new - self.r
            A, M = self.system.connection_and_metric(0.5 * (self.r + r_new))
            self.g = se2_compose(self.g, se2_exp(A @ dr))
            self.power = float(dr @ M @ dr) / h ** 2
            self.r = r_new
        self.last = until

    def _advance(self):
        now = self.clk.now
        while self.next_sample <= now:
            ts = self.next_sample
            self._integrate(ts)
            self.next_sample += 1.0 / self.sample_rate
            sample = (ts - self.t_start + self.offset, self.g.tolist(), self.r.tolist(), self.power)
            drop, lat, dup = self.rng.random(), self.rng.uniform(*self.latency), self.rng.random()
            if drop < self.drop:
                continue
            heapq.heappush(self.pending, (ts + lat, self.order, sample))
            self.order += 1
            if dup < self.duplicate:
                heapq.heappush(self.pending, (ts + lat + 0.001, self.order, sample))
                self.order += 1
        self._integrate(now)

    def send_setpoint(self, t, r):
        self._advance()
        self.received.append((t, [float(v) for v in r]))
        self.setpoint = np.array(r, dtype=float) if self.passive_gain is None else \
            np.array([float(r[0]), 0.0])

    def read_state(self):
        self._advance()
        if self.pending and self.pending[0][0] <= self.clk.now:
            return heapq.heappop(self.pending)[2]
        return None


def _standin(r0=(0.0, 0.0), seed=0, warmup=0.05, **kw):
    """A fake clock and a simulated robot that has been running (and sampling) for ``warmup`` s."""
    clk = FakeClock()
    bot = SimulatedRobot(clk, r0=r0, seed=seed, **kw)
    clk.now = warmup
    return clk, bot


def _phase_fit(t, r, gait, period):
    """Best time shift tau with r(t) ~ gait(2 pi (t - tau) / period); returns (tau, RMS error)."""
    taus = np.linspace(0.0, period, 2001)[:-1]
    errs = [np.sqrt(np.mean((r - gait(2 * np.pi * (t - tau) / period)) ** 2)) for tau in taus]
    k = int(np.argmin(errs))
    return float(taus[k]), float(errs[k])


def _pose_at(traj, t):
    """Pose at time t, interpolated linearly in x, y and unwrapped theta."""
    th = np.unwrap(traj.g[:, 2])
    return np.array([np.interp(t, traj.t, traj.g[:, 0]), np.interp(t, traj.t, traj.g[:, 1]),
                     np.interp(t, traj.t, th)])


@pytest.mark.slow
def test_standin_robot_follows_the_gait_and_swims_as_geometry_predicts(tmp_path):
    gait = circle_gait()
    clk, robot = _standin(r0=(0.0, 0.0), seed=1)
    source = HardwareTrialSource(robot.send_setpoint, robot.read_state, period=PERIOD, rate=RATE,
                                 joint_limits=LIMIT, max_rate=MAX_RATE, save_dir=tmp_path,
                                 clock=clk.clock, sleep=clk.sleep)
    # the robot stands at r = (0, 0) and the gait starts at (0, 0.8): a pre-trial ramp brings it there
    # at max_rate (issue 11: the gait itself, within the limits, is then sent unclamped)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SetpointClampWarning)
        traj = source.run(gait, CYCLES, np.random.default_rng(0))
    received = robot.received
    rep = source.last_report

    # what the robot received: the ramp (negative t), then exactly the table
    t_tab, r_tab = setpoint_table(gait, PERIOD, RATE, CYCLES)
    ramp = [r for t, r in received if t < 0]
    trial = received[len(ramp):]
    assert rep.n_ramp == len(ramp) == 3  # 0.8 rad at 20 rad/s and 100 Hz: 0.2, 0.4, 0.6, then 0.8
    np.testing.assert_allclose(np.array(ramp)[:, 1], [0.2, 0.4, 0.6])
    assert len(trial) == rep.n_sent and rep.n_sent + rep.n_skipped == rep.n_setpoints == t_tab.size
    idx = np.rint(np.array([t for t, _ in trial]) * RATE).astype(int)
    assert np.all(np.diff(idx) > 0)
    np.testing.assert_array_equal(np.array([r for _, r in trial]), r_tab[idx])
    assert rep.n_clamped == 0

    # the samples: robot clock, lossy link handled, saved to disk
    assert traj.shape_dim == 2 and traj.cost_rate is not None
    assert traj.t[0] >= 1000.0 and traj.n_samples >= 100
    assert rep.n_duplicates >= 1  # duplicates and late (out-of-order) samples were dropped
    saved = Trajectory.load_npz(tmp_path / "trial_0000.npz")
    np.testing.assert_array_equal(saved.t, traj.t)
    np.testing.assert_array_equal(saved.r, traj.r)

    # joint angles follow the commanded gait (after the first cycle, before the robot holds the
    # last set-point), up to a time shift: servo lag, set-point hold and latency leave ~0.006 rad
    steady = (traj.t > traj.t[0] + PERIOD) & (traj.t < traj.t[0] + CYCLES * PERIOD)
    tau, rms = _phase_fit(traj.t[steady], traj.r[steady], gait, PERIOD)
    assert rms < 0.03, rms  # amplitude 0.8 rad; a wrong phase scale or joint order gives ~0.5

    # net motion over two steady cycles starting at the executed gait's phase 0 matches gait_motion
    t_a = tau + PERIOD * np.ceil((traj.t[0] + PERIOD - tau) / PERIOD)
    t_b = t_a + 2 * PERIOD
    assert t_b <= traj.t[-1]
    rel = se2_compose(se2_inverse(_pose_at(traj, t_a)), _pose_at(traj, t_b))
    net = gait_motion(PurcellSwimmer(3), gait).net
    expected = se2_compose(net, net)
    assert rel[0] * expected[0] > 0
    assert abs(rel[0] / expected[0] - 1) < 0.15, (rel, expected)
    assert abs(rel[1] - expected[1]) < 0.2 * abs(expected[0])
    assert abs(rel[2] - expected[2]) < 0.05


@pytest.mark.slow
def test_abort_mid_trial_saves_samples_and_stops_sending(tmp_path):
    """Deterministic (simulated clock): it used to fail 1 time in 3 on a loaded machine on wall time."""
    gait = circle_gait()
    clk, robot = _standin(r0=gait(np.zeros(1))[0], seed=2)
    stop = threading.Event()
    log = []

    def send(t, r):
        log.append("send")
        robot.send_setpoint(t, r)
        if log.count("send") == 60:
            stop.set()  # e.g. the operator pressed the stop button

    source = HardwareTrialSource(send, robot.read_state, period=PERIOD, rate=RATE,
                                 joint_limits=LIMIT, max_rate=MAX_RATE, save_dir=tmp_path,
                                 abort=stop, on_abort=lambda: log.append("hold"),
                                 clock=clk.clock, sleep=clk.sleep)
    with pytest.raises(TrialAborted) as info:
        source.run(gait, CYCLES, np.random.default_rng(0))
    exc = info.value
    assert isinstance(exc, RuntimeError) and exc.reason == "abort"
    assert log.count("send") == 60 and log[-1] == "hold" and log.count("hold") == 1
    assert len(robot.received) == 60  # the robot got nothing after the abort
    assert exc.path == tmp_path / f"trial_0000{ABORTED_SUFFIX}" and exc.path.exists()
    partial = Trajectory.load_npz(exc.path)
    # 0.6 s of 100 Hz samples, 10 % dropped, the last ~30 ms still in flight: about 45 kept
    assert partial.n_samples == exc.n_samples == exc.trajectory.n_samples >= 30
    np.testing.assert_array_equal(partial.t, exc.trajectory.t)
    # the partial record is the robot's motion during the 0.6 s that ran, not padding
    assert partial.duration < 60 / RATE + 0.1
    assert source.last_report.aborted == "abort" and source.last_report.n_sent == 60
    # the next trial gets the next number; nothing is overwritten
    assert source._paths()[0] == tmp_path / "trial_0001.npz"


@pytest.mark.slow
def test_passive_joint_robot_records_setpoints_beside_the_measured_shape(tmp_path):
    """A robot with 2 joints, only joint 0 driven: limits and clamp act on it, commanded is recorded."""
    clk, robot = _standin(r0=(0.0, 0.0), seed=3, passive_gain=-0.5)
    sent = []

    def send(t, r):
        sent.append(np.array(r))
        robot.send_setpoint(t, r)

    one = lambda phi: 0.8 * np.sin(np.asarray(phi))[..., None]  # noqa: E731  the driven joint only
    source = HardwareTrialSource(send, robot.read_state, period=PERIOD, rate=RATE,
                                 actuated=np.array([True, False]), joint_limits=(-0.6, 0.6),
                                 max_rate=[MAX_RATE, 1e-9],  # per joint of the robot: only [0] used
                                 clock=clk.clock, sleep=clk.sleep)
    with pytest.warns(SetpointClampWarning):
        traj = source.run(one, 2, None)
    sent = np.array(sent)
    assert sent.shape[1] == 1 and np.abs(sent).max() <= 0.6 + 1e-15  # clipped: the gait reaches 0.8
    assert traj.shape_dim == 2 and traj.commanded.shape == (traj.n_samples, 1)
    np.testing.assert_array_equal(traj.actuated_mask, [True, False])
    # every recorded set-point is one that was sent (the one in force when the sample arrived)
    assert all(np.any(np.all(sent == c, axis=1)) for c in traj.commanded)
    # a set-point is recorded when a sample arrives, 25-35 ms (latency) after it was measured, and
    # the servo lags 10 ms more: shifted by that much, the commanded channel matches the measured one
    lags = np.linspace(0.0, 0.1, 101)
    t = traj.t
    rms = [np.sqrt(np.mean((traj.r[:, 0] - np.interp(t - lag, t, traj.commanded[:, 0])) ** 2))
           for lag in lags]
    best = int(np.argmin(rms))
    assert rms[best] < 0.05 and 0.02 <= lags[best] <= 0.06, (rms[best], lags[best])
    np.testing.assert_allclose(traj.r[:, 1], -0.5 * traj.r[:, 0], atol=1e-12)  # the passive joint
    with pytest.raises(ValueError, match="actuated marks 1"):
        source.run(circle_gait(), 1, None)


# ------------------------------------------------------------------ in-process stand-in

class LoopbackRobot:
    """Reports, every 1/sample_rate of simulated time, the last set-point as its joint angles."""

    def __init__(self, clock, r0, sample_rate=100.0, fail_after=None, interrupt_after=None):
        self.clock, self.r = clock, np.asarray(r0, dtype=float)
        self.sample_rate, self.next_t = sample_rate, 0.0
        self.received, self.samples = [], []
        self.fail_after, self.interrupt_after = fail_after, interrupt_after

    def send_setpoint(self, t, r):
        if self.interrupt_after is not None and len(self.received) >= self.interrupt_after:
            raise KeyboardInterrupt
        self.received.append((t, np.array(r)))
        self.r = np.array(r)

    def read_state(self):
        if self.fail_after is not None and len(self.samples) >= self.fail_after:
            raise OSError("link to robot lost")
        if self.clock.now < self.next_t:
            return None
        t = self.next_t
        self.next_t += 1.0 / self.sample_rate
        s = (t, (0.1 * t, 0.0, 0.0), self.r.copy(), 1.0)
        self.samples.append(s)
        return s


def _loopback_source(tmp_path, gait_r0=(0.0, 0.0), **kw):
    clk = FakeClock()
    bot = LoopbackRobot(clk, gait_r0, **{k: kw.pop(k) for k in ("fail_after", "interrupt_after") if k in kw})
    opts = dict(period=PERIOD, rate=RATE, joint_limits=LIMIT, max_rate=MAX_RATE, save_dir=tmp_path,
                clock=clk.clock, sleep=clk.sleep)
    opts.update(kw)
    return HardwareTrialSource(bot.send_setpoint, bot.read_state, **opts), bot, clk


def test_simulated_clock_trial_is_complete_and_exact(tmp_path):
    gait = circle_gait()
    src, bot, clk = _loopback_source(tmp_path, gait(np.zeros(1))[0])
    with warnings.catch_warnings():
        warnings.simplefilter("error", SetpointClampWarning)  # an in-range gait is never clamped
        traj = src.run(gait, CYCLES, None)
    t_tab, r_tab = setpoint_table(gait, PERIOD, RATE, CYCLES)
    np.testing.assert_array_equal(np.array([r for _, r in bot.received]), r_tab)
    np.testing.assert_allclose([t for t, _ in bot.received], t_tab)
    assert src.last_report.n_clamped == 0 and src.last_report.n_skipped == 0
    # every sample after the pre-trial one is kept, and the trial ran on simulated time
    kept_t = np.array([s[0] for s in bot.samples[1:]])
    np.testing.assert_array_equal(traj.t, kept_t)
    assert clk.now == pytest.approx(CYCLES * PERIOD + src.drain, abs=0.01)


def test_read_state_error_saves_what_was_recorded(tmp_path):
    gait = circle_gait()
    held = []
    src, bot, _ = _loopback_source(tmp_path, fail_after=41, on_abort=lambda: held.append(True))
    with pytest.raises(TrialAborted, match="OSError: link to robot lost") as info:
        src.run(gait, CYCLES, None)
    exc = info.value
    assert exc.reason == "error" and isinstance(exc.__cause__, OSError) and held == [True]
    saved = Trajectory.load_npz(exc.path)
    # 41 samples were read; the first predates the trial (flushed), those during the pre-trial ramp
    # (from (0, 0) to the gait's start (0, 0.8)) are not part of the trial
    n_ramp = src.last_report.n_ramp
    assert n_ramp == 3
    trial = [s for s in bot.samples if s[0] >= n_ramp / RATE - 1e-9]
    assert len(trial) == 41 - 3  # one before the trial, two during the ramp (at 0.01 s and 0.02 s)
    np.testing.assert_array_equal(saved.t, [s[0] for s in trial])
    np.testing.assert_array_equal(saved.r, np.array([s[2] for s in trial]))
    assert exc.n_samples == len(trial)


def test_keyboard_interrupt_saves_raw_file_when_too_few_samples(tmp_path):
    src, bot, _ = _loopback_source(tmp_path, interrupt_after=3)
    with pytest.raises(TrialAborted) as info:
        src.run(circle_gait(), CYCLES, None)
    exc = info.value
    assert exc.reason == "interrupted" and isinstance(exc.__cause__, KeyboardInterrupt)
    assert len(bot.received) == 3 and exc.trajectory is None and exc.n_samples < 5
    with np.load(exc.path) as raw:
        assert raw["t"].shape == (exc.n_samples,) and raw["r"].shape == (exc.n_samples, 2)
        assert raw["g"].shape == (exc.n_samples, 3)
    with pytest.raises(TrajectoryError, match="too few samples"):
        Trajectory.load_npz(exc.path)
    # it survives pickling (parallel workers hand exceptions back that way)
    back = pickle.loads(pickle.dumps(exc))
    assert (back.reason, back.path, back.n_samples, str(back)) == (exc.reason, exc.path, exc.n_samples, str(exc))


def test_silent_robot_is_refused_before_anything_is_sent(tmp_path):
    """Issue 11: a robot that never reports its pose used to be sent set-points from nowhere (a first
    set-point that was not rate-limited); now run waits `timeout` for a sample and sends nothing."""
    clk = FakeClock()
    sent = []
    src = HardwareTrialSource(lambda t, r: sent.append(t), lambda: None, period=PERIOD, rate=RATE,
                              timeout=0.3, clock=clk.clock, sleep=clk.sleep, save_path=tmp_path / "x.npz")
    with pytest.raises(TrialAborted, match="no valid joint angles") as info:
        src.run(circle_gait(), CYCLES, None)
    assert info.value.reason == "no state" and info.value.path is None
    assert 0.3 <= clk.now < 0.35 and sent == [] and list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="save_path"):
        HardwareTrialSource(lambda t, r: None, lambda: None, period=1.0, save_path="run_{n}.npz")


def test_robot_that_falls_silent_mid_trial_times_out(tmp_path):
    clk = FakeClock()
    bot = LoopbackRobot(clk, circle_gait()(np.zeros(1))[0])
    read = lambda: bot.read_state() if clk.now < 0.5 else None  # noqa: E731  the link dies at 0.5 s
    src = HardwareTrialSource(bot.send_setpoint, read, period=PERIOD, rate=RATE, timeout=0.3,
                              clock=clk.clock, sleep=clk.sleep, save_path=tmp_path / "x.npz")
    with pytest.raises(TrialAborted, match="no new sample") as info:
        src.run(circle_gait(), CYCLES, None)
    assert info.value.reason == "timeout" and info.value.path == tmp_path / "x.aborted.npz"
    assert 0.79 <= clk.now < 0.85 and max(t for t, _ in bot.received) < 0.85
    assert Trajectory.load_npz(info.value.path).t.max() < 0.5


def test_duplicates_out_of_order_and_invalid_samples_are_dropped(tmp_path):
    clk = FakeClock()
    r = [0.0, 0.8]
    script = [(5.0, (0, 0, 0), r), None,  # before the trial
              (5.0, (0, 0, 0), r), (5.01, (0, 0, 0), r), (5.01, (0, 0, 0), r),  # duplicate
              (5.03, (0, 0, 0), r), (5.02, (0, 0, 0), r),  # out of order
              (5.04, (np.nan, 0, 0), r), (5.05, (0, 0, 0), r), (5.06, (0, 0, 0), r, 2.0),
              (5.07, (0, 0, 0), r), (5.08, (1, 0, 0), r)]
    it = iter(script)
    src = HardwareTrialSource(lambda t, r: None, lambda: next(it, None), period=PERIOD, rate=RATE,
                              clock=clk.clock, sleep=clk.sleep, timeout=None, drain=0.0)
    traj = src.run(circle_gait(), 0.1, None)
    np.testing.assert_allclose(traj.t, [5.01, 5.03, 5.05, 5.06, 5.07, 5.08])
    rep = src.last_report
    assert (rep.n_duplicates, rep.n_invalid, rep.n_samples) == (3, 1, 6)
    assert traj.cost_rate is None  # only one sample had a cost rate


def test_wrong_sample_size_aborts_with_a_clear_message(tmp_path):
    clk = FakeClock()
    src = HardwareTrialSource(lambda t, r: None, lambda: (clk.now, (0, 0, 0), [0.0, 0.0, 0.0]),
                              period=PERIOD, rate=RATE, clock=clk.clock, sleep=clk.sleep)
    with pytest.raises(TrialAborted, match="3 values but the gait has 2") as info:
        src.run(circle_gait(), 1, None)
    assert isinstance(info.value.__cause__, ValueError)


@pytest.mark.slow
def test_clamp_in_run_never_sends_an_unsafe_setpoint(tmp_path):
    def wide(phi):  # out of range (within GAIT_LIMIT_TOLERANCE) and faster than max_rate (< 2x)
        return np.stack([1.3 * np.sin(phi), -0.9 * np.cos(phi)], axis=-1)

    src, bot, _ = _loopback_source(tmp_path, period=2.0, rate=50.0, joint_limits=(-1.0, [1.0, 0.5]),
                                   max_rate=3.0)
    with pytest.warns(SetpointClampWarning, match="changed"):
        src.run(wide, 3, None)
    sent = np.array([r for _, r in bot.received])
    assert np.all(sent >= -1.0) and np.all(sent <= [1.0, 0.5])
    steps = np.abs(np.diff(np.vstack([[0.0, 0.0], sent]), axis=0))
    assert steps.max() <= 3.0 / 50.0 + 1e-12
    # still a gait: it reaches the limits it is pushed against
    np.testing.assert_allclose(sent.max(axis=0), [1.0, 0.5])
    np.testing.assert_allclose(sent.min(axis=0), [-1.0, -0.9])
    assert src.last_report.n_clamped > 0.2 * len(sent)


def test_gait_beyond_the_tolerances_is_refused_before_anything_is_sent(tmp_path):
    """Issue 11: a square (discontinuous, 2-3 rad out of range) gait used to be bent by the clamp and
    run; it is now refused by check_plausible_gait, with a message, before any callback is called."""
    def square(phi):
        s = np.sign(np.sin(phi))
        return np.stack([2.0 * s, -3.0 * s], axis=-1)

    src, bot, _ = _loopback_source(tmp_path, period=2.0, rate=50.0, joint_limits=(-1.0, [1.0, 0.5]),
                                   max_rate=5.0)
    with pytest.raises(PlausibilityError, match="rad/s"):
        src.run(square, 3, None)
    with pytest.raises(PlausibilityError, match=r"leaves the joint limits .* by 1\.5"):
        src.run(lambda phi: np.stack([2.5 * np.ones_like(phi), np.zeros_like(phi)], axis=-1), 3, None)
    assert bot.received == [] and bot.samples == [] and list(tmp_path.iterdir()) == []


def test_nothing_is_sent_when_the_gait_or_limits_are_invalid(tmp_path):
    sent = []
    src = HardwareTrialSource(lambda t, r: sent.append(r), lambda: None, period=PERIOD, rate=RATE,
                              joint_limits=([-1, -1, -1], [1, 1, 1]), save_dir=tmp_path)
    with pytest.raises(ValueError, match=r"joint_limits lower must be a scalar or have shape \(2,\)"):
        src.run(circle_gait(), 1, None)
    with pytest.raises(ValueError, match="gait"):
        src.run(lambda phi: np.zeros((3, 3)), 1, None)
    with pytest.raises(ValueError, match="non-finite"):
        src.run(lambda phi: np.full((phi.size, 3), np.nan), 1, None)
    with pytest.raises(TypeError, match="gait must be a callable"):
        src.run(None, 1, None)
    assert sent == [] and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kwargs,exc,match", [
    (dict(period=0.0), ValueError, "period"),
    (dict(period=1.0, rate=-5), ValueError, "rate"),
    (dict(period=1.0, rate="fast"), TypeError, "rate"),
    (dict(period=1.0, joint_limits=(1.0, -1.0)), ValueError, "lower limit"),
    (dict(period=1.0, joint_limits=-2.0), ValueError, "joint_limits"),
    (dict(period=1.0, joint_limits=(1, 2, 3)), ValueError, "joint_limits"),
    (dict(period=1.0, max_rate=0.0), ValueError, "max_rate"),
    (dict(period=1.0, joint_limits=([-1, -1], [1, 1]), max_rate=[1, 2, 3]), ValueError, "max_rate"),
    (dict(period=1.0, abort=3), TypeError, "abort"),
    (dict(period=1.0, on_abort="stop"), TypeError, "on_abort"),
    (dict(period=1.0, save_dir=".", save_path="x.npz"), ValueError, "save_dir or save_path"),
    (dict(period=1.0, timeout=0), ValueError, "timeout"),
    (dict(period=1.0, drain=-1), ValueError, "drain"),
    (dict(period=1.0, actuated=[0, 1]), ValueError, "actuated must be a 1-D bool mask"),
    (dict(period=1.0, actuated=np.array([[True]])), ValueError, r"actuated must have shape \(n,\)"),
    (dict(period=1.0, actuated=[False, False]), ValueError, "at least one joint"),
])
def test_constructor_validates_arguments(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        HardwareTrialSource(lambda t, r: None, lambda: None, **kwargs)
    with pytest.raises(TypeError, match="read_state"):
        HardwareTrialSource(lambda t, r: None, 5, period=1.0)


def test_abort_callable_and_save_path_template(tmp_path):
    clk = FakeClock()
    bot = LoopbackRobot(clk, (0.0, 0.8))
    src = HardwareTrialSource(bot.send_setpoint, bot.read_state, period=PERIOD, rate=RATE,
                              clock=clk.clock, sleep=clk.sleep, abort=lambda: clk.now >= 0.2,
                              save_path=tmp_path / "gait_{trial:02d}.npz")
    with pytest.raises(TrialAborted) as info:
        src.run(circle_gait(), CYCLES, None)
    assert info.value.path == tmp_path / "gait_00.aborted.npz"
    assert max(t for t, _ in bot.received) < 0.2
    src.abort = None
    src.run(circle_gait(), 1, None)
    assert (tmp_path / "gait_01.npz").exists()


# ------------------------------------------------------------------ the clamp, as a pure function

limits = st.tuples(st.floats(-3, 0), st.floats(0, 3))


@settings(max_examples=200, deadline=None)
@given(data=st.data(), n=st.integers(1, 3), T=st.integers(1, 40), dt=st.floats(1e-3, 0.1),
       rate=st.floats(0.1, 50), with_start=st.booleans())
@pytest.mark.slow
def test_safety_clamp_never_exceeds_limits_or_rate(data, n, T, dt, rate, with_start):
    x = np.array(data.draw(st.lists(st.lists(st.floats(-10, 10), min_size=n, max_size=n),
                                    min_size=T, max_size=T)))
    lo, hi = zip(*data.draw(st.lists(limits, min_size=n, max_size=n)))
    lo, hi = np.array(lo), np.array(hi)
    start = np.array(data.draw(st.lists(st.floats(-10, 10), min_size=n, max_size=n))) if with_start else None
    y = safety_clamp(x, dt, lo, hi, rate, start=start)
    assert y.shape == x.shape
    assert np.all(y >= lo) and np.all(y <= hi)
    prev = y[:1] if start is None else np.clip(start, lo, hi)[None]
    steps = np.abs(np.diff(np.vstack([prev, y]), axis=0))
    assert np.all(steps <= rate * dt * (1 + 1e-9) + 1e-12)
    # it is the fastest safe follower: where the clipped target is reachable in one step, it is reached
    target = np.clip(x, lo, hi)
    prior = np.vstack([prev, y[:-1]])
    reachable = np.abs(target - prior) <= rate * dt
    np.testing.assert_allclose(y[reachable], target[reachable], atol=1e-12)


@pytest.mark.slow
@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), T=st.integers(2, 60), n=st.integers(1, 4))
def test_safety_clamp_passes_slow_in_range_setpoints_unchanged(seed, T, n):
    rng = np.random.default_rng(seed)
    d = 0.05  # max_rate * dt
    x = np.clip(np.cumsum(rng.uniform(-d, d, (T, n)), axis=0), -0.9, 0.9)
    start = x[0] - rng.uniform(-d, d, n)
    np.testing.assert_array_equal(safety_clamp(x, 0.01, -1.0, 1.0, d / 0.01, start=start), x)
    np.testing.assert_array_equal(safety_clamp(x, 0.01, -1.0, 1.0, None), x)


def test_safety_clamp_ramps_to_a_step_at_max_rate():
    y = safety_clamp(np.full((8, 2), [0.5, -2.0]), 0.1, -1.0, 1.0, [1.0, 3.0], start=[0.0, 0.0])
    np.testing.assert_allclose(y[:, 0], [0.1, 0.2, 0.3, 0.4, 0.5, 0.5, 0.5, 0.5])
    np.testing.assert_allclose(y[:, 1], [-0.3, -0.6, -0.9, -1.0, -1.0, -1.0, -1.0, -1.0])
    np.testing.assert_array_equal(safety_clamp([0.0, 2.0, -2.0], 1.0, -1, 1, None), [0.0, 1.0, -1.0])
    with pytest.raises(ValueError, match="not finite"):
        safety_clamp([[0.0], [np.nan]], 0.1, None, None, 1.0)
    with pytest.raises(ValueError, match="dt"):
        safety_clamp([[0.0]], 0.0, None, None, 1.0)
    with pytest.raises(ValueError, match="start"):
        safety_clamp([[0.0, 0.0]], 0.1, None, None, 1.0, start=[0.0])


# ------------------------------------------------------------------ set-point tables

def test_setpoint_table_samples_the_gait_and_round_trips_through_csv(tmp_path):
    gait = circle_gait()
    t, r = setpoint_table(gait, 2.0, 25.0, 3)
    assert t.shape == (151,) and t[-1] == pytest.approx(6.0)
    np.testing.assert_allclose(np.diff(t), 0.04)
    np.testing.assert_array_equal(r, gait(2 * np.pi * t / 2.0))
    path = write_setpoint_table(tmp_path / "table.csv", t, r)
    with open(path) as fh:
        assert fh.readline().strip() == "t,r0,r1"
    back = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(back[:, 0], t)
    np.testing.assert_array_equal(back[:, 1:], r)
    # the clamped table a robot can play
    _, rc = setpoint_table(gait, 0.2, 25.0, 2, joint_limits=0.5, max_rate=10.0)
    assert np.abs(rc).max() <= 0.5 and np.abs(np.diff(rc, axis=0)).max() <= 0.4 + 1e-12
    with pytest.raises(ValueError, match="rate"):
        setpoint_table(gait, 1.0, 0.0, 1)
    with pytest.raises(ValueError, match="strictly increasing"):
        write_setpoint_table(tmp_path / "bad.csv", [0.0, 0.0], [[1.0], [2.0]])


# ------------------------------------------------------------------ options and seeds (issue 26)

@pytest.mark.slow
def test_unknown_options_are_refused_and_a_proposal_runs_with_its_seed_recorded():
    from geogait.errors import UnknownOptionError
    from geogait.optimize.proposal import Proposal

    clk, robot = _standin(r0=(0.0, 0.8), seed=2)
    with pytest.raises(UnknownOptionError, match="max_rates"):
        HardwareTrialSource(robot.send_setpoint, robot.read_state, period=PERIOD, max_rates=MAX_RATE)
    source = HardwareTrialSource(robot.send_setpoint, robot.read_state, period=PERIOD, rate=RATE,
                                 joint_limits=LIMIT, max_rate=MAX_RATE, clock=clk.clock, sleep=clk.sleep)
    par = EllipseBumps(2, 10)
    p = par.pack(a=[0.8, 0.8], phase=[0.0, np.pi / 2])
    traj = source.run(Proposal(params=p, gait=par.gait(p)), 1, seed=5)
    assert source.last_seed == 5 and source.last_report.aborted is None
    # the proposal's gait is what was played: the trial's commands are the gait at phase 2 pi t / period
    sent = np.array([r for t, r in robot.received if t >= 0])
    t_sent = np.array([t for t, r in robot.received if t >= 0])
    np.testing.assert_array_equal(sent, par.gait(p)(2 * np.pi * t_sent / PERIOD))
    assert traj.commanded.shape[1] == 2
