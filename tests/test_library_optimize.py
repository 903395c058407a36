"""The optimizer on gait libraries, its result and record types, callbacks and progress (issue 10, items 4-5)."""

import json

import numpy as np
import pytest
from scipy.optimize import OptimizeResult

from geogait.coverage import CoverageObjective
from geogait.optimize.objectives import StraightEfficiency, SumOverGaits
from geogait.optimize.optimizer import CheckpointError, GaitOptimizer, IterationRecord, OptimizationResult
from geogait.optimize.parametrize import EllipseBumps
from geogait.sources.runners import SimulatedTrialSource
from geogait.systems import PurcellSwimmer


class Replay:
    """A trial source that returns given trajectories in order, whatever gait it is asked for."""

    def __init__(self, trajectories):
        self.trajectories = list(trajectories)

    def run(self, gait, cycles, rng):
        return self.trajectories.pop(0)


def _trials(par, starts, seed=0):
    source = SimulatedTrialSource(PurcellSwimmer(3))
    rng = np.random.default_rng(seed)
    return [source.run(par.gait(p), 10, rng) for p in starts]


@pytest.mark.slow
def test_a_library_of_independent_gaits_steps_each_gait_as_alone():
    """With the sum of one objective over the gaits, each gait's gradient and Mahalanobis step are its own:
    the library step equals the single-gait steps on the same trials."""
    par = EllipseBumps(2, 10)
    starts = np.stack([par.reciprocal([0, 1], 1.0), par.reciprocal([0, 1], 0.7) + 0.05])
    trials = _trials(par, starts)
    obj = StraightEfficiency()
    lib = GaitOptimizer(Replay(trials), par, SumOverGaits(obj, 2), iterations=1, cycles=10, progress=False)
    p_lib, rec = lib.step(starts, np.random.default_rng(0))
    assert p_lib.shape == (2, par.n_params) and len(rec.step_size) == 2
    singles = []
    for k in range(2):
        one = GaitOptimizer(Replay([trials[k]]), par, obj, iterations=1, cycles=10, progress=False)
        singles.append(one.step(starts[k], np.random.default_rng(0)))
    np.testing.assert_allclose(p_lib, np.stack([s[0] for s in singles]), rtol=0, atol=1e-9)
    assert rec.measured_objective == pytest.approx(sum(s[1].measured_objective for s in singles), abs=1e-12)
    assert rec.step_size == pytest.approx([s[1].step_size for s in singles], abs=1e-12)
    assert rec.cycles == pytest.approx(sum(s[1].cycles for s in singles))


def _coverage_optimizer(tmp_path, iterations, name, **kw):
    goals = np.array([[0.05, 0, 0], [-0.05, 0, 0], [0, 0.03, 0.2], [0, -0.03, -0.2]])
    obj = CoverageObjective(goals, n_gaits=2, k=2)
    par = EllipseBumps(2, 10)
    opt = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, obj, iterations=iterations, cycles=10,
                        checkpoint=tmp_path / name, progress=False, **kw)
    return opt, np.stack([par.reciprocal([0, 1], 1.0), par.reciprocal([0, 1], 1.0) + 0.2]), par


@pytest.mark.slow
def test_coverage_library_runs_checkpoints_and_resumes(tmp_path):
    full, p0, par = _coverage_optimizer(tmp_path, 2, "full.json")
    a = full.run(p0, seed=3)
    assert isinstance(a, OptimizationResult) and a.x.shape == (2, par.n_params) and a.params.shape[:2] == (3, 2)
    assert a.step_size.shape == (2, 2) and np.all(a.step_size > 0)
    assert a.records[0].predicted_objective <= 0  # -h

    def stop(intermediate_result):
        raise StopIteration

    part, _, _ = _coverage_optimizer(tmp_path, 2, "part.json", callback=stop)
    b1 = part.run(p0, seed=3)
    assert b1.nit == 1 and not b1.success and "stopped" in b1.message
    rest, _, _ = _coverage_optimizer(tmp_path, 2, "part.json")
    b = rest.run(p0, seed=0, resume=True)  # the checkpoint's random state, not the seed
    np.testing.assert_array_equal(a.params, b.params)
    other, _, _ = _coverage_optimizer(tmp_path, 2, "part.json")
    other.objective.k = 3  # the same checkpoint for another objective is refused
    with pytest.raises(CheckpointError, match="objective"):
        other.run(p0, seed=0, resume=True)


@pytest.mark.slow
def test_scipy_style_callback_progress_and_records(tmp_path):
    par = EllipseBumps(2, 10)
    p0 = par.reciprocal([0, 1], 1.0)
    seen, events = [], []

    class Recorder:
        def start(self, total, description):
            events.append(("start", total))

        def update(self, done, message):
            events.append(("update", done))

        def close(self):
            events.append(("close",))

    def callback(intermediate_result):
        seen.append(intermediate_result)
        if intermediate_result.nit == 2:
            raise StopIteration

    opt = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, StraightEfficiency(), iterations=3,
                        cycles=10, checkpoint=tmp_path / "ck.json", progress=Recorder(), callback=callback)
    res = opt.run(p0, seed=1)
    assert isinstance(res, OptimizeResult) and res.nit == 2 and not res.success
    assert [r.nit for r in seen] == [1, 2] and isinstance(seen[-1].records[-1], IterationRecord)
    assert events == [("start", 3), ("update", 1), ("update", 2), ("close",)]
    rec = res.records[-1]
    assert rec["radius"] == rec.radius and "cycles_used" in rec and rec.cycles_used == pytest.approx(res.cycles_used[-1])
    saved = json.loads((tmp_path / "ck.json").read_text())
    assert len(saved["history"]["records"]) == 2 and saved["config"]["objective"]["kind"] == "straight_efficiency"
    back = IterationRecord.from_dict(saved["history"]["records"][-1])
    assert back == IterationRecord.from_dict(rec.to_dict())
    with pytest.raises(CheckpointError, match="lacks"):
        IterationRecord.from_dict({"radius": 1.0})


def test_library_parameters_are_checked():
    par = EllipseBumps(2, 10)
    opt = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, SumOverGaits(StraightEfficiency(), 3),
                        progress=False)
    with pytest.raises(ValueError, match=r"library of 3 gaits needs parameters of shape \(3, 26\)"):
        opt.run(np.zeros((2, par.n_params)), seed=0)


@pytest.mark.slow
def test_callbacks_of_every_form_and_stop_iteration_stops_cleanly(tmp_path):
    """A one-argument callback gets the result positionally; the legacy (iteration, record) form too may stop
    the run with StopIteration, which ends it cleanly with the checkpoint of the iterations done."""
    par = EllipseBumps(2, 10)
    p0 = par.reciprocal([0, 1], 1.0)
    seen = []
    plain = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, StraightEfficiency(), iterations=2,
                          cycles=10, progress=False, callback=lambda res: seen.append(res.nit))
    plain.run(p0, seed=4)
    assert seen == [1, 2]

    def legacy(k, record):
        if k == 0:
            raise StopIteration

    stopper = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, StraightEfficiency(), iterations=3,
                            cycles=10, progress=False, callback=legacy, checkpoint=tmp_path / "ck.json")
    res = stopper.run(p0, seed=4)
    assert res.nit == 1 and not res.success
    assert len(json.loads((tmp_path / "ck.json").read_text())["history"]["records"]) == 1


def test_checkpoints_of_another_format_are_refused(tmp_path):
    par = EllipseBumps(2, 10)
    ck = tmp_path / "old.json"
    ck.write_text(json.dumps({"version": 1, "parametrization": repr(par), "objective": "StraightEfficiency()",
                              "history": {"params": [par.reciprocal([0, 1]).tolist()], "records": []},
                              "rng_state": {}}))
    opt = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, StraightEfficiency(), iterations=1,
                        cycles=10, progress=False, checkpoint=ck)
    with pytest.raises(CheckpointError, match="version 1"):
        opt.run(par.reciprocal([0, 1]), seed=0, resume=True)
