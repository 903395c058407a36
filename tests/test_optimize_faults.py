"""The optimizer under faults: hung trial sources, damaged checkpoints, objectives that return NaN (issue 11)."""

import json
import threading

import numpy as np
import pytest

from geogait.data.fileio import FileFormatError
from geogait.optimize.objectives import CustomObjective, StraightEfficiency
from geogait.optimize.optimizer import CheckpointError, GaitOptimizer, NonFiniteStepError, TrialTimeoutError
from geogait.optimize.parametrize import EllipseBumps
from geogait.sources.runners import SimulatedTrialSource
from geogait.systems import PurcellSwimmer

PAR = EllipseBumps(2, 10)
P0 = PAR.reciprocal([0, 1], 1.0)


class HangsOnSecondTrial:
    """A simulated robot whose second trial never returns (until the test releases it)."""

    def __init__(self):
        self.inner, self.calls, self.release = SimulatedTrialSource(PurcellSwimmer(3)), 0, threading.Event()

    def run(self, gait, cycles, rng):
        self.calls += 1
        if self.calls == 2:
            self.release.wait()  # blocks for as long as the test wants: the outcome does not depend on timing
        return self.inner.run(gait, cycles, rng)


@pytest.mark.slow
def test_a_hung_trial_source_stops_the_run_and_keeps_the_checkpoint(tmp_path):
    source = HangsOnSecondTrial()
    opt = GaitOptimizer(source, PAR, StraightEfficiency(), iterations=3, cycles=10, progress=False,
                        checkpoint=tmp_path / "ck.json", trial_timeout=2.0)  # >> the first trial (tens of ms)
    try:
        with pytest.raises(TrialTimeoutError, match="did not return within trial_timeout"):
            opt.run(P0, seed=0)
    finally:
        source.release.set()
    saved = json.loads((tmp_path / "ck.json").read_text())
    assert len(saved["history"]["records"]) == 1  # the completed iteration survived; nothing of the hung one
    with pytest.raises(ValueError, match="trial_timeout"):
        GaitOptimizer(source, PAR, trial_timeout=0)


@pytest.mark.parametrize("damage", ["params_strings", "params_short", "rng_garbage", "records_not_dicts",
                                    "history_list", "truncated"])
@pytest.mark.slow
def test_damaged_checkpoints_are_refused_with_a_message_naming_the_file(optimizer_checkpoint, damage):
    path, payload = optimizer_checkpoint  # a one-iteration run of PAR from P0, seed 0 (tests/conftest.py)
    if damage == "params_strings":
        payload["history"]["params"][-1] = ["a"] * PAR.n_params
    elif damage == "params_short":
        payload["history"]["params"][-1] = [0.0, 1.0]
    elif damage == "rng_garbage":
        payload["rng_state"] = {"bit_generator": "PCG64", "state": "nonsense"}
    elif damage == "records_not_dicts":
        payload["history"]["records"] = [3]
    elif damage == "history_list":
        payload["history"] = []
    text = json.dumps(payload)
    path.write_text(text[: len(text) // 2] if damage == "truncated" else text)
    opt = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), PAR, StraightEfficiency(), iterations=2,
                        cycles=10, progress=False, checkpoint=path)
    with pytest.raises((CheckpointError, FileFormatError), match="ck.json"):
        opt.run(P0, seed=0, resume=True)


@pytest.mark.slow
def test_an_objective_that_returns_nan_is_named_as_the_culprit():
    nan = CustomObjective(lambda net, cost: np.full(np.shape(cost), np.nan), name="broken")
    opt = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), PAR, nan, iterations=1, cycles=10, progress=False)
    with pytest.raises(NonFiniteStepError, match="objective 'broken' returned nan"):
        opt.step(P0, np.random.default_rng(0))


def test_an_implausible_or_out_of_limits_gait_is_refused_before_its_trial():
    from geogait.sources.hardware.source import JointLimits, PlausibilityError

    class Recorder:
        calls = 0

        def run(self, gait, cycles, rng):
            Recorder.calls += 1
            raise AssertionError("the trial must not run")

    wild = PAR.pack(a=[50.0, 1.0], phase=[0.0, 1.0])  # 50 rad amplitude
    opt = GaitOptimizer(Recorder(), PAR, StraightEfficiency(), iterations=1, cycles=10, progress=False)
    with pytest.raises(PlausibilityError, match="rad"):
        opt.step(wild, np.random.default_rng(0))
    tight = JointLimits(lower=[-0.2, -0.2], upper=[0.2, 0.2], max_rate=[10.0, 10.0])
    fenced = GaitOptimizer(Recorder(), PAR, StraightEfficiency(), iterations=1, cycles=10, progress=False,
                           limits=tight)
    with pytest.raises(PlausibilityError):
        fenced.step(P0, np.random.default_rng(0))  # a 1 rad stroke against +-0.2 rad limits
    assert Recorder.calls == 0


@pytest.mark.slow
def test_a_timed_out_trial_is_cancelled_so_the_robot_stops():
    """Review of issue 11: after the optimizer gave up on a trial the robot kept moving. A source with
    cancel() is asked to stop, and the message says it did."""

    class RunsUntilCancelled:
        def __init__(self):
            self.cancelled, self.stopped = threading.Event(), threading.Event()

        def cancel(self):
            self.cancelled.set()

        def run(self, gait, cycles, rng):
            while not self.cancelled.wait(0.001):  # a trial that would never end by itself
                pass
            self.stopped.set()
            raise RuntimeError("trial aborted: cancelled")

    source = RunsUntilCancelled()
    opt = GaitOptimizer(source, PAR, StraightEfficiency(), iterations=1, cycles=10, progress=False,
                        trial_timeout=0.2)
    with pytest.raises(TrialTimeoutError, match="cancelled and stopped"):
        opt.step(P0, np.random.default_rng(0))
    assert source.stopped.is_set()


@pytest.mark.slow
def test_resuming_with_other_cycles_per_trial_is_refused(optimizer_checkpoint):
    path, _ = optimizer_checkpoint
    other = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), PAR, StraightEfficiency(), iterations=2,
                          cycles=20, progress=False, checkpoint=path)
    with pytest.raises(CheckpointError, match="cycles"):
        other.run(P0, seed=0, resume=True)
