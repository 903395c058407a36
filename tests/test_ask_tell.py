"""GaitOptimizer.ask / tell driven by a user's own loop (issue 26, item 1), seeds and BLAS threads (item 5)."""

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from geogait.data.trajectory import Trajectory
from geogait.errors import InputError, InputTypeError, UnknownOptionError
from geogait.optimize.asktell import AskTellError
from geogait.optimize.objectives import StraightEfficiency, SumOverGaits
from geogait.optimize.optimizer import GaitOptimizer
from geogait.optimize.parametrize import EllipseBumps
from geogait.optimize.result import Status
from geogait.sources.hardware.limits import JointLimits, PlausibilityError
from geogait.sources.runners import SimulatedTrialSource
from geogait.systems import KinematicPlant, NoisyGaitDriver, PurcellSwimmer

PAR = EllipseBumps(2, 4)
CYCLES = 10


def _optimizer(iterations, objective=None, **kw):
    return GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), PAR, objective or StraightEfficiency(),
                         iterations=iterations, cycles=CYCLES, progress=False, **kw)


def my_simulator(gait, rng, n_links=3):
    """The user's own simulator: a noisy driver (eq. 2.18) and the swimmer's plant, called directly."""
    recording = NoisyGaitDriver(gait).sample(CYCLES, rng)
    return KinematicPlant(PurcellSwimmer(n_links)).run(recording.t, recording.r).trajectory()


def _start():
    return PAR.reciprocal([0, 1], 1.0)


def _same_records(a, b):
    strip = lambda r: {k: v for k, v in r.items() if k != "wall_time_s"}
    return len(a) == len(b) and all(strip(r) == strip(s) for r, s in zip(a, b))


@pytest.mark.slow
def test_an_ask_tell_loop_with_its_own_simulator_reaches_the_result_of_run():
    reference = _optimizer(10).run(_start(), seed=5)
    opt = _optimizer(10).start(_start(), seed=5)
    rng = np.random.default_rng(5)  # the user's own generator, seeded like run()'s
    while not opt.done:
        proposal = opt.ask()
        opt.tell(my_simulator(proposal.gait, rng))
    mine = opt.result()
    np.testing.assert_array_equal(mine.params, reference.params)
    np.testing.assert_array_equal(mine.x, reference.x)
    assert mine.fun == reference.fun and mine.best_iteration == reference.best_iteration
    assert _same_records(mine.records, reference.records)
    assert mine.nit == 10 and mine.status == reference.status and mine.seed == 5


@pytest.mark.slow
def test_a_proposal_carries_the_gait_and_the_models_prediction():
    opt = _optimizer(3).start(_start(), seed=1)
    first = opt.ask()
    assert first.predicted is None and first.iteration == 0 and first.setpoints is None
    np.testing.assert_array_equal(first.params, _start())
    phi = np.linspace(0, 2 * np.pi, 7)
    np.testing.assert_array_equal(first.gait(phi), PAR.gait(_start())(phi))
    record = opt.tell(my_simulator(first.gait, opt.rng))
    second = opt.ask()
    assert second.iteration == 1 and second.predicted == record.predicted_next
    assert second.details["step_size"] == record.step_size
    np.testing.assert_array_equal(second.params, np.asarray(opt.result().x_last))


def test_ask_twice_returns_the_same_proposal_and_draws_nothing():
    opt = _optimizer(2).start(_start(), seed=2)
    state = opt.rng.bit_generator.state
    a = opt.ask()
    assert opt.ask() is a
    assert opt.rng.bit_generator.state == state


@pytest.mark.slow
def test_ask_and_tell_out_of_order_are_refused():
    opt = _optimizer(2)
    with pytest.raises(AskTellError, match="start"):
        opt.ask()
    opt.start(_start(), seed=3)
    trial = my_simulator(PAR.gait(_start()), np.random.default_rng(3))
    with pytest.raises(AskTellError, match="ask"):
        opt.tell(trial)
    # with the parameters of the gait that ran, a trial needs no ask
    record = opt.tell(trial, params=_start())
    assert record is not None and opt.nit == 1


def test_tell_refuses_wrong_shapes():
    opt = _optimizer(2).start(_start(), seed=4)
    proposal = opt.ask()
    trial = my_simulator(proposal.gait, np.random.default_rng(4))
    with pytest.raises(InputError, match=r"params must have shape \(14,\)"):
        opt.tell(trial, params=np.zeros(13))
    with pytest.raises(InputTypeError, match="Trajectory"):
        opt.tell({"t": trial.t, "r": trial.r})
    four_link = my_simulator(lambda phi: np.column_stack([np.sin(phi), np.cos(phi), np.sin(phi)]),
                             np.random.default_rng(4), n_links=4)
    with pytest.raises(InputError, match="3 actuated joints"):
        opt.tell(four_link)
    assert opt.nit == 0 and opt.ask() is proposal  # nothing of the refused trials was kept


def test_tell_raises_what_run_raises_for_a_trial_that_fails_the_checks():
    short = my_simulator(PAR.gait(_start()), np.random.default_rng(6))
    short = Trajectory(t=short.t[:60], r=short.r[:60], g=short.g[:60])  # half a cycle

    class Replay:
        period = 2 * np.pi

        def run(self, gait, cycles, rng):
            return short

    with pytest.raises(Exception) as by_run:
        GaitOptimizer(Replay(), PAR, StraightEfficiency(), iterations=1, progress=False).run(_start(), seed=6)
    opt = _optimizer(1).start(_start(), seed=6)
    opt.ask()
    with pytest.raises(type(by_run.value)) as by_tell:
        opt.tell(short)
    assert str(by_tell.value) == str(by_run.value)


@pytest.mark.slow
def test_an_interrupted_ask_tell_loop_resumes_from_its_checkpoint(tmp_path):
    reference = _optimizer(4).run(_start(), seed=7)
    first = _optimizer(4, checkpoint=tmp_path / "ck.json").start(_start(), seed=7)
    rng = np.random.default_rng(7)
    for _ in range(2):
        first.tell(my_simulator(first.ask().gait, rng))
    first.ask()  # asked, never told: the loop was interrupted here
    again = _optimizer(4, checkpoint=tmp_path / "ck.json").start(resume=True)
    assert again.nit == 2
    while not again.done:
        again.tell(my_simulator(again.ask().gait, rng))
    res = again.result()
    np.testing.assert_array_equal(res.params, reference.params)
    assert _same_records(res.records, reference.records) and res.seed == 7


@pytest.mark.slow
def test_a_library_asks_for_each_gait_of_a_round():
    library = SumOverGaits(StraightEfficiency(), 2)
    p0 = np.stack([_start(), PAR.pack(a=[0.8, 0.8], phase=[0.0, 1.0])])
    reference = _optimizer(2, library).run(p0, seed=8)
    opt = _optimizer(2, library).start(p0, seed=8)
    rng = np.random.default_rng(8)
    told = []
    while not opt.done:
        proposal = opt.ask()
        told.append((proposal.details["gait_index"], opt.tell(my_simulator(proposal.gait, rng)) is None))
    assert told == [(0, True), (1, False), (0, True), (1, False)]
    np.testing.assert_array_equal(opt.result().params, reference.params)


def test_a_proposal_has_a_clamped_repeatable_setpoint_table_when_the_limits_are_known():
    limits = JointLimits(lower=np.full(2, -0.9), upper=np.full(2, 0.9), max_rate=np.full(2, 3.0))
    p = PAR.pack(a=[0.85, 0.85], phase=[0.0, 1.2])
    opt = _optimizer(1, limits=limits).start(p, seed=9)
    proposal = opt.ask(rate=50.0)
    period = opt.source.period
    assert proposal.setpoints.shape == (len(proposal.times), 2) and proposal.times[0] == 0.0
    dt = proposal.times[1] - proposal.times[0]
    assert np.all(proposal.setpoints >= -0.9) and np.all(proposal.setpoints <= 0.9)
    steps = np.diff(np.vstack([proposal.setpoints, proposal.setpoints[:1]]), axis=0)  # with the wrap-around
    assert np.all(np.abs(steps) <= 3.0 * dt * (1 + 1e-6))
    assert len(proposal.times) * dt == pytest.approx(period)


@pytest.mark.slow
def test_without_a_seed_one_is_drawn_and_recorded_so_the_run_can_be_repeated(tmp_path):
    opt = _optimizer(1, checkpoint=tmp_path / "ck.json")
    res = opt.run(_start())
    assert isinstance(res.seed, int) and res.seed > 0
    again = _optimizer(1).run(_start(), seed=res.seed)
    np.testing.assert_array_equal(again.params, res.params)
    import json

    assert json.loads((tmp_path / "ck.json").read_text())["seed"] == res.seed


@pytest.mark.slow
def test_the_result_reports_the_measured_objective_at_x_and_a_status():
    res = _optimizer(2).run(_start(), seed=10)
    best = res.best_iteration
    assert res.fun == res.best_objective == res.records[-1].best_objective
    np.testing.assert_array_equal(res.x, res.params[best])
    assert res.predicted_fun == [r.predicted_objective for r in res.records if r.incumbent == best][-1]
    assert isinstance(res.status, Status) and res.success and res.status.message in res.message
    assert len(repr(res).splitlines()) == 1 and len(res.summary().splitlines()) <= 6


@pytest.mark.slow
def test_a_step_is_the_same_with_one_and_with_two_blas_threads():
    """A multithreaded BLAS changes the last bits of the fits (and, unpinned, this step's predicted objective,
    its gradient and the radius rule's inputs); the optimizer pins the BLAS to one thread while it computes."""
    par = EllipseBumps(2, 10)
    p = par.reciprocal([0, 1], 1.0) + 0.3
    trial = my_simulator(par.gait(p), np.random.default_rng(0))
    out = []
    for threads in (1, 2):
        with threadpool_limits(limits=threads, user_api="blas"):
            opt = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, StraightEfficiency(), iterations=1,
                                progress=False).start(p, seed=0)
            out.append((opt.tell(trial, params=p), opt.result().x_last))
    (one, x_one), (two, x_two) = out
    np.testing.assert_array_equal(x_one, x_two)
    assert _same_records([one], [two])
    assert one.predicted_objective == two.predicted_objective and one.gradient_norm == two.gradient_norm


# -- review findings of issue 26 -------------------------------------------------------------------------------

@pytest.mark.slow
def test_a_trial_told_with_other_params_is_recorded_under_them_and_resumes(tmp_path):
    """The user's robot ran X, not the asked gait: memory, history, result and checkpoint all name X."""
    other = PAR.pack(a=[0.8, 0.8], phase=[0.0, 1.0])
    opt = _optimizer(3, checkpoint=tmp_path / "ck.json").start(_start(), seed=11)
    opt.ask()
    opt.tell(my_simulator(PAR.gait(other), np.random.default_rng(11)), params=other)
    res = opt.result()
    np.testing.assert_array_equal(res.params[0], other)
    np.testing.assert_array_equal(res.x, other)
    again = _optimizer(3, checkpoint=tmp_path / "ck.json").start(resume=True)  # replays the trial of X
    assert again.nit == 1
    np.testing.assert_array_equal(again.result().params, res.params)
    np.testing.assert_array_equal(again.ask().params, opt.ask().params)


@pytest.mark.slow
def test_a_tell_interrupted_in_its_step_keeps_nothing_and_can_be_told_again(monkeypatch):
    trial = my_simulator(PAR.gait(_start()), np.random.default_rng(12))
    reference = _optimizer(2).start(_start(), seed=12)
    expected = reference.tell(trial, params=_start())
    opt = _optimizer(2).start(_start(), seed=12)
    proposal = opt.ask()
    propose = opt._propose

    def interrupted(*args, **kwargs):
        monkeypatch.setattr(opt, "_propose", propose)
        raise KeyboardInterrupt

    monkeypatch.setattr(opt, "_propose", interrupted)
    with pytest.raises(KeyboardInterrupt):
        opt.tell(trial)
    memory = opt._state.memory
    assert opt.nit == 0 and memory.rounds == [] and memory.accepted == [] and memory.incumbent is None
    assert memory.command_map is None and not memory.precision and opt.ask() is proposal
    record = opt.tell(trial)  # told again, as if the interrupted tell never happened
    assert _same_records([record], [expected])
    np.testing.assert_array_equal(opt.result().x_last, reference.result().x_last)


@pytest.mark.slow
def test_a_trial_with_other_joints_than_the_runs_is_refused_before_anything_is_kept(tmp_path):
    opt = GaitOptimizer(None, PAR, "straight", iterations=3, cycles=CYCLES, progress=False,
                        checkpoint=tmp_path / "ck.json").start(_start(), seed=13)
    rng = np.random.default_rng(13)
    opt.tell(my_simulator(opt.ask().gait, rng))
    gait = opt.ask().gait
    four = my_simulator(lambda phi: np.column_stack([gait(phi), 0.3 * np.sin(np.asarray(phi) + 1)]), rng, n_links=4)
    passive = Trajectory(four.t, four.r, four.g, four.cost_rate, actuated=[True, True, False])
    with pytest.raises(InputError, match=r"actuated joints \[0, 1\] of 3.*first trial has \[0, 1\] of 2"):
        opt.tell(passive)
    assert opt.nit == 1 and len(opt._state.memory.rounds) == 1 and opt._state.failure is None
    opt.tell(my_simulator(opt.ask().gait, rng))
    again = GaitOptimizer(None, PAR, "straight", iterations=3, cycles=CYCLES, progress=False,
                          checkpoint=tmp_path / "ck.json").start(resume=True)
    assert again.nit == 2


def test_ask_checks_the_gait_at_the_period_of_its_table():
    limits = JointLimits(lower=np.full(2, -1.2), upper=np.full(2, 1.2), max_rate=np.full(2, 1.0))
    p = PAR.pack(a=[0.8, 0.8], phase=[0.0, 1.2])
    opt = GaitOptimizer(None, PAR, "straight", limits=limits, progress=False).start(p, seed=0)
    with pytest.raises(PlausibilityError, match="period 1 s"):
        opt.ask(period=1.0)
    assert opt.ask(period=60.0).setpoints is not None  # slow enough


def test_asking_again_for_another_table_rebuilds_it_and_draws_nothing():
    limits = JointLimits(lower=np.full(2, -0.9), upper=np.full(2, 0.9), max_rate=np.full(2, 3.0))
    opt = _optimizer(1, limits=limits).start(PAR.pack(a=[0.5, 0.5], phase=[0.0, 1.2]), seed=14)
    state = opt.rng.bit_generator.state
    first = opt.ask(rate=50.0, period=20.0)
    second = opt.ask(rate=25.0, period=30.0)
    np.testing.assert_array_equal(second.params, first.params)
    assert len(first.times) == 1000 and len(second.times) == 750 and second.times[1] == pytest.approx(0.04)
    assert opt.ask(rate=25.0, period=30.0) is second and opt.rng.bit_generator.state == state


@pytest.mark.slow
def test_after_run_stops_the_result_says_stopped():
    def stop(intermediate_result):
        raise StopIteration

    opt = _optimizer(3, callback=stop)
    res = opt.run(_start(), seed=15)
    assert res.status == Status.STOPPED and res.nit == 1
    assert opt.result().status == Status.STOPPED


def test_start_names_itself_in_its_errors():
    with pytest.raises(InputError, match=r"GaitOptimizer\.start: give rng or seed"):
        _optimizer(1).start(_start(), seed=1, rng=np.random.default_rng(1))
    with pytest.raises(InputError, match=r"GaitOptimizer\.run: give rng or seed"):
        _optimizer(1).run(_start(), seed=1, rng=np.random.default_rng(1))


def test_start_ask_and_tell_refuse_unknown_keywords():
    opt = _optimizer(1)
    with pytest.raises(UnknownOptionError, match="'sed'.*did you mean 'seed'"):
        opt.start(_start(), sed=1)
    opt.start(_start(), seed=16)
    with pytest.raises(UnknownOptionError, match="'rates'"):
        opt.ask(rates=10.0)
    proposal = opt.ask()
    with pytest.raises(UnknownOptionError, match="'param'"):
        opt.tell(my_simulator(proposal.gait, np.random.default_rng(16)), param=_start())
    assert opt.nit == 0 and opt.ask() is proposal
