"""geogait.sources.recorded.RecordedTrialSource: trials replayed from CSV and npz files or from Trajectories, and
one offline step; the seeds every trial source records."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from geogait.optimize.objectives import StraightEfficiency
from geogait.optimize.optimizer import GaitOptimizer
from geogait.optimize.oracle import true_objective
from geogait.optimize.parametrize import EllipseBumps
from geogait.sources import RecordedTrialSource, RecordedTrialsExhausted, SimulatedTrialSource, TrialSource
from geogait.systems import PurcellSwimmer
from geogait.data.trajectory import SavitzkyGolay, Trajectory


def make_trial(seed, n=2, T=50):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.01, 0.02, T))
    r = rng.standard_normal((T, n))
    g = np.column_stack([np.cumsum(rng.uniform(0, 0.01, T)), rng.normal(0, 0.01, T), rng.normal(0, 0.1, T)])
    return Trajectory(t=t, r=r, g=g, cost_rate=rng.uniform(0.5, 1.0, T))


def two_joint_gait(phi):
    return np.stack([np.sin(phi), np.cos(phi)], axis=-1)


def assert_same(a: Trajectory, b: Trajectory):
    for name in ("t", "r", "g", "cost_rate"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_directory_of_csv_and_npz_in_natural_order_then_exhausted(tmp_path):
    trials = {name: make_trial(k) for k, name in enumerate(["trial_1.csv", "trial_2.npz", "trial_10.csv"])}
    for name, traj in trials.items():
        (traj.to_csv if name.endswith(".csv") else traj.save_npz)(tmp_path / name)
    (tmp_path / "trial_3.aborted.npz").write_bytes(b"partial")  # a partial hardware trial: skipped
    (tmp_path / "notes.txt").write_text("not a trial")
    src = RecordedTrialSource(tmp_path, cost="cost")
    assert isinstance(src, TrialSource) and len(src) == 3
    for name in ["trial_1.csv", "trial_2.npz", "trial_10.csv"]:  # trial_10 after trial_2
        traj = src.run(two_joint_gait, 30, np.random.default_rng(0))
        assert src.last_path.name == name
        assert_same(traj, trials[name])
    assert src.remaining == 0
    with pytest.raises(RecordedTrialsExhausted, match="all 3 recorded trials have been used"):
        src.run(two_joint_gait, 30, None)
    src.reset()
    assert_same(src.run(two_joint_gait, 30, None), trials["trial_1.csv"])


def test_list_order_and_glob(tmp_path):
    a, b = make_trial(1), make_trial(2)
    a.save_npz(tmp_path / "b_first.npz")
    b.save_npz(tmp_path / "a_second.npz")
    src = RecordedTrialSource([tmp_path / "b_first.npz", str(tmp_path / "a_second.npz")])
    assert_same(src.run(two_joint_gait, 30, None), a)
    assert_same(src.run(two_joint_gait, 30, None), b)
    globbed = RecordedTrialSource(str(tmp_path / "*_*.npz"))
    assert [p.name for p in globbed.paths] == ["a_second.npz", "b_first.npz"]
    single = RecordedTrialSource(tmp_path / "b_first.npz")
    assert_same(single.run(None), a)


def test_csv_column_mapping_is_passed_to_from_csv(tmp_path):
    traj = make_trial(3)
    path = tmp_path / "mocap.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["frame", "power", "j2", "time_s", "X", "Y", "yaw", "j1"])
        for k in range(traj.n_samples):
            values = [traj.cost_rate[k], traj.r[k, 1], traj.t[k], *traj.g[k], traj.r[k, 0]]
            w.writerow([k] + [repr(float(v)) for v in values])
    src = RecordedTrialSource([path], time="time_s", x="X", y="Y", theta="yaw", shape=["j1", "j2"],
                              cost="power", differentiation=SavitzkyGolay(window=7, uniform_rtol=0.5))
    got = src.run(two_joint_gait, 30, None)
    assert_same(got, traj)
    assert got.differentiation == SavitzkyGolay(window=7, uniform_rtol=0.5)


def test_shape_mismatch_names_the_file_and_the_fix(tmp_path):
    make_trial(4).to_csv(tmp_path / "t.csv")
    text = (tmp_path / "t.csv").read_text()  # a power channel under another name reads as a 3rd joint
    (tmp_path / "t.csv").write_text(text.replace(",cost", ",motor_power", 1))
    src = RecordedTrialSource(tmp_path)
    with pytest.raises(ValueError, match=r"t\.csv.* has 3 shape variables but the gait has 2.*cost="):
        src.run(two_joint_gait, 30, None)
    assert src.index == 0  # the trial is not consumed
    three = lambda phi: np.zeros((np.size(phi), 3))  # noqa: E731
    assert src.run(three, 30, None).shape_dim == 3


def test_bad_arguments(tmp_path):
    with pytest.raises(TypeError, match="unknown option.*colour"):
        RecordedTrialSource(tmp_path, colour="red")
    with pytest.raises(ValueError, match="no .csv or .npz files"):
        RecordedTrialSource(tmp_path)
    with pytest.raises(FileNotFoundError, match="missing.npz"):
        RecordedTrialSource([tmp_path / "missing.npz"])
    with pytest.raises(FileNotFoundError, match="nowhere"):
        RecordedTrialSource(tmp_path / "nowhere")
    with pytest.raises(ValueError, match="matches no files"):
        RecordedTrialSource(str(tmp_path / "*.npz"))
    (tmp_path / "x.json").write_text("{}")
    with pytest.raises(ValueError, match="neither .csv nor .npz"):
        RecordedTrialSource([tmp_path / "x.json"])
    with pytest.raises(ValueError, match="empty"):
        RecordedTrialSource([])


@pytest.mark.slow
def test_one_offline_step_from_a_recorded_trial(tmp_path):
    """Fit and propose from a saved trial: the same step as running the simulator live, and a better gait."""
    sw, par, objective = PurcellSwimmer(3), EllipseBumps(2, 10), StraightEfficiency()
    p0 = par.reciprocal((0, 1), 1.0)  # reciprocal: no net motion, objective ~0
    simulator = SimulatedTrialSource(sw, eta=0.02, alpha=0.05)
    traj = simulator.run(par.gait(p0), 30, np.random.default_rng(3))
    traj.save_npz(tmp_path / "trial_0.npz")
    traj.to_csv(tmp_path / "trial_1.csv")

    live_p, live = GaitOptimizer(simulator, par, objective, iterations=1, cycles=30, progress=False).step(
        p0, np.random.default_rng(3))
    source = RecordedTrialSource(tmp_path, cost="cost")
    offline = GaitOptimizer(source, par, objective, iterations=1, cycles=30, progress=False)
    for _ in range(2):  # from the npz, then from the CSV: both exact copies of the trial
        p1, record = offline.step(p0, np.random.default_rng(12345))
        np.testing.assert_array_equal(p1, live_p)
        assert record["predicted_next"] > record["predicted_objective"] + 0.01
    assert record["cycles"] == pytest.approx(30, rel=0.05)
    truth = true_objective(sw, par, objective)
    assert truth(p1[None])[0] > truth(p0[None])[0] + 0.01  # the proposed gait really swims better
    with pytest.raises(RecordedTrialsExhausted):
        offline.step(p0, np.random.default_rng(0))


@pytest.mark.slow
def test_recorded_trials_pass_through_setpoints_and_joint_roles(tmp_path):
    from geogait.systems import PassiveJointPlant

    plant = PassiveJointPlant(PurcellSwimmer(3), [True, False], stiffness=0.05)
    traj = SimulatedTrialSource(plant).run(lambda phi: np.sin(phi)[..., None], 2, np.random.default_rng(0))
    traj.save_npz(tmp_path / "trial_0.npz")
    back = RecordedTrialSource(tmp_path).run(lambda phi: np.sin(phi)[..., None], 2, None)
    assert_same(back, traj)
    np.testing.assert_array_equal(back.commanded, traj.commanded)
    np.testing.assert_array_equal(back.actuated_mask, [True, False])


def test_aborted_suffix_is_one_public_constant(tmp_path):
    import geogait.sources.hardware.source as hardware
    import geogait.sources.runners as runners

    assert runners.ABORTED_SUFFIX is hardware.ABORTED_SUFFIX
    make_trial(0).save_npz(tmp_path / "trial_0.npz")
    make_trial(1).save_npz(tmp_path / f"trial_1{hardware.ABORTED_SUFFIX}")
    assert [p.name for p in RecordedTrialSource(tmp_path).paths] == ["trial_0.npz"]


# -- trajectories in memory, seeds, unknown options (issue 26) --------------------------------------------------

def test_trajectories_in_memory_are_returned_as_given_and_mix_with_files(tmp_path):
    a, b, c = make_trial(1), make_trial(2), make_trial(3)
    b.save_npz(tmp_path / "b.npz")
    src = RecordedTrialSource([a, tmp_path / "b.npz", c])
    assert len(src) == 3 and src.paths == [None, tmp_path / "b.npz", None]
    assert "2 files" not in repr(src) and "1 files and 2 trajectories" in repr(src)
    assert src.run(two_joint_gait) is a and src.last_path is None
    assert_same(src.run(two_joint_gait), b)
    assert src.last_path == tmp_path / "b.npz"
    assert src.run() is c
    with pytest.raises(RecordedTrialsExhausted, match="a Trajectory"):
        src.run()
    one = RecordedTrialSource(a)  # a single Trajectory
    assert one.run(two_joint_gait, 30, np.random.default_rng(0)) is a


def test_a_trajectory_with_other_joints_is_refused_by_name():
    src = RecordedTrialSource([make_trial(0, n=3)])
    with pytest.raises(ValueError, match="the trajectory has 3 shape variables but the gait has 2"):
        src.run(two_joint_gait)
    with pytest.raises(TypeError, match="path or a Trajectory"):
        RecordedTrialSource([make_trial(0), 42])


def test_unknown_options_raise_a_geogait_error(tmp_path):
    from geogait.errors import GeogaitError, UnknownOptionError

    make_trial(0).save_npz(tmp_path / "t.npz")
    with pytest.raises(UnknownOptionError, match="colour") as info:
        RecordedTrialSource(tmp_path, colour="red")
    assert isinstance(info.value, GeogaitError) and isinstance(info.value, TypeError)
    with pytest.raises(UnknownOptionError, match="etta"):
        SimulatedTrialSource(PurcellSwimmer(3), etta=0.1)


def test_the_simulated_source_records_the_seed_and_a_seed_equals_its_generator():
    src = SimulatedTrialSource(PurcellSwimmer(3), eta=0.05)
    by_seed = src.run(two_joint_gait, 3, seed=11)
    assert src.last_seed == 11
    by_rng = src.run(two_joint_gait, 3, np.random.default_rng(11))
    assert src.last_seed is None  # a generator does not know its seed
    assert_same(by_seed, by_rng)
    fresh = src.run(two_joint_gait, 3)  # neither: a fresh seed, recorded, and the trial can be repeated
    assert isinstance(src.last_seed, int)
    assert_same(src.run(two_joint_gait, 3, seed=src.last_seed), fresh)
    with pytest.raises(ValueError, match="not both"):
        src.run(two_joint_gait, 3, np.random.default_rng(0), seed=0)
    with pytest.raises(TypeError, match="seed"):
        src.run(two_joint_gait, 3, seed=1.5)


def test_a_proposal_can_be_run_as_the_gait():
    from geogait.optimize.proposal import Proposal

    par = EllipseBumps(2, 4)
    p = par.reciprocal((0, 1), 0.5)
    src = SimulatedTrialSource(PurcellSwimmer(3))
    assert_same(src.run(Proposal(params=p, gait=par.gait(p)), 2, seed=4), src.run(par.gait(p), 2, seed=4))
    with pytest.raises(TypeError, match="Proposal"):
        src.run(p, 2, seed=4)  # parameters alone are not a gait


def test_driver_options_are_typed_and_the_source_uses_them():
    from geogait.systems.driver import DriverOptions

    opts = DriverOptions(eta=0.05, samples_per_cycle=50)
    a = SimulatedTrialSource(PurcellSwimmer(3), driver=opts)
    b = SimulatedTrialSource(PurcellSwimmer(3), eta=0.05, samples_per_cycle=50)
    assert a.driver == b.driver == DriverOptions.from_dict(opts.to_dict())
    assert_same(a.run(two_joint_gait, 2, seed=5), b.run(two_joint_gait, 2, seed=5))
    assert a.run(two_joint_gait, 2, seed=5).n_samples == 101  # 50 per cycle
    c = SimulatedTrialSource(PurcellSwimmer(3), driver=opts, eta=0.0)  # keywords override the bag
    assert c.driver.eta == 0.0 and c.driver.samples_per_cycle == 50
