"""geogait.optimize.propose: the next gait from one recorded trial, as Python and as ``geogait propose``.

The CLI and :func:`propose` must give the same table, bit for bit (``array_equal``, not ``allclose``): the
table a robot plays cannot depend on whether it came from a shell or from the user's own loop.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from geogait.data.trajectory import Trajectory
from geogait.errors import InputError, InputTypeError, UnknownOptionError
from geogait.optimize.parametrize import EllipseBumps
from geogait.optimize.propose import DEFAULT_BUMPS, MAX_SETPOINT_RATE, propose
from geogait.optimize.proposal import Proposal
from geogait.sources import SimulatedTrialSource
from geogait.sources.hardware import JointLimits, PlausibilityError, limits_from_trajectory
from geogait.systems import PurcellSwimmer

CYCLES = 16  # above the phase estimator's floor of 7, small enough to fit in a second or two


def _gait_params():
    par = EllipseBumps(2, 4)
    return par, par.pack(a=[0.6, 0.6], phase=[0.0, 1.2])


@pytest.fixture(scope="module")
def trial():
    par, p0 = _gait_params()
    return SimulatedTrialSource(PurcellSwimmer(3)).run(par.gait(p0), CYCLES, seed=3)


@pytest.fixture(scope="module")
def cli_run(trial, tmp_path_factory):
    """``geogait propose trial.csv`` (the gait as executed, the limits from the trial), in-process."""
    from geogait.cli.app import main

    root = tmp_path_factory.mktemp("propose")
    csv = root / "trial.csv"
    trial.to_csv(csv)
    out = root / "next"
    assert main(["propose", str(csv), "--out", str(out), "--quiet"]) == 0
    table = np.loadtxt(out / "setpoints.csv", delimiter=",", skiprows=1)
    spec = json.loads((out / "params.json").read_text())
    return csv, table, spec


@pytest.fixture(scope="module")
def from_csv(cli_run):
    csv, _, _ = cli_run
    return propose(Trajectory.from_csv(csv), EllipseBumps(2, DEFAULT_BUMPS), "straight", limits="trial")


@pytest.mark.slow
def test_propose_gives_the_table_geogait_propose_writes_bit_for_bit(cli_run, from_csv):
    _, table, spec = cli_run
    assert isinstance(from_csv, Proposal)
    np.testing.assert_array_equal(from_csv.times, table[:, 0])
    np.testing.assert_array_equal(from_csv.setpoints, table[:, 1:])
    np.testing.assert_array_equal(from_csv.params, np.asarray(spec["params"], dtype=float))
    assert from_csv.predicted == spec["predicted_next"]
    for key in ("measured_objective", "predicted_objective", "step_size"):
        assert from_csv.details[key] == spec[key]
    assert from_csv.details["limits"]["clamped_setpoints"] == spec["limits"]["clamped_setpoints"]
    assert from_csv.details["table"]["rows_per_cycle"] == spec["table"]["rows_per_cycle"]


def test_the_table_is_within_the_limits_and_repeatable(trial, from_csv):
    lim = from_csv.details["limits"]
    lo, hi, mr = (np.asarray(lim[k]) for k in ("lower", "upper", "max_rate"))
    # the limits are the trial's own: its commanded range +- 0.1 rad, 1.5 x its peak commanded speed
    assert JointLimits(lo, hi, mr) == limits_from_trajectory(trial)
    r = from_csv.setpoints
    assert np.all(r >= lo) and np.all(r <= hi)
    dt = from_csv.details["table"]["row_interval_s"]
    steps = np.abs(np.diff(np.vstack([r, r[:1]]), axis=0))  # every step, the wrap-around last -> first too
    assert np.all(steps <= mr * dt * (1 + 1e-9))
    # one whole cycle in whole rows: the rows play the period exactly
    rows = from_csv.details["table"]["rows_per_cycle"]
    assert r.shape[0] == rows and from_csv.times[1] * rows == pytest.approx(from_csv.details["period_s"])
    # the table is the proposed gait, except the rows the clamp changed (as many as the details say)
    raw = from_csv.gait(2 * np.pi * from_csv.times / from_csv.details["period_s"])
    assert int(np.count_nonzero(np.any(raw != r, axis=1))) == lim["clamped_setpoints"]


@pytest.mark.slow
def test_propose_from_a_trajectory_in_memory_equals_propose_from_its_csv(trial, cli_run, from_csv):
    csv, _, _ = cli_run
    back = Trajectory.from_csv(csv)
    np.testing.assert_array_equal(back.r, trial.r)  # the CSV holds the numbers exactly
    np.testing.assert_array_equal(back.commanded, trial.commanded)
    in_memory = propose(trial, EllipseBumps(2, DEFAULT_BUMPS), "straight", limits="trial")
    np.testing.assert_array_equal(in_memory.params, from_csv.params)
    np.testing.assert_array_equal(in_memory.setpoints, from_csv.setpoints)
    np.testing.assert_array_equal(in_memory.times, from_csv.times)


@pytest.mark.slow
def test_with_the_commanded_params_it_matches_geogait_propose_params(trial, cli_run, tmp_path):
    """The loop's next round: the gait that was commanded given as ``--params`` / ``params=``."""
    from geogait.cli.app import main
    from geogait.optimize.parametrize import parametrization_to_dict

    csv, _, _ = cli_run
    par, p0 = _gait_params()
    params_file = tmp_path / "params.json"
    params_file.write_text(json.dumps({"parametrization": parametrization_to_dict(par), "params": p0.tolist()}))
    out = tmp_path / "again"
    assert main(["propose", str(csv), "--params", str(params_file), "--out", str(out), "--quiet"]) == 0
    table = np.loadtxt(out / "setpoints.csv", delimiter=",", skiprows=1)
    got = propose(Trajectory.from_csv(csv), par, "straight", params=p0, limits="trial")
    np.testing.assert_array_equal(got.setpoints, table[:, 1:])
    np.testing.assert_array_equal(got.params, np.asarray(json.loads((out / "params.json").read_text())["params"]))
    assert got.details["started_from"] == "the gait of params"
    np.testing.assert_array_equal(got.details["start_params"], p0)


@pytest.mark.slow
def test_without_limits_there_is_no_table_and_the_step_is_the_same(trial):
    from geogait.optimize.objectives import StraightEfficiency

    par, p0 = _gait_params()
    bare = propose(trial, par, StraightEfficiency(), params=p0)  # an Objective, or its registered name:
    tabled = propose(trial, par, "straight", params=p0, limits=limits_from_trajectory(trial), rate=100.0)
    assert bare.setpoints is None and bare.times is None and bare.details["limits"] is None
    np.testing.assert_array_equal(bare.params, tabled.params)  # the same step: the limits shape the table only
    assert tabled.details["table"]["rate_hz"] >= 100.0
    # the model predicts a gain over the gait that was run
    assert bare.predicted > bare.details["predicted_objective"]


# -- input faults: refused before anything is fitted ---------------------------------------------------------------

def test_wrong_types_are_refused(trial):
    with pytest.raises(InputTypeError, match="Trajectory"):
        propose({"t": [0, 1]}, None)
    with pytest.raises(InputTypeError, match="GaitParametrization"):
        propose(trial, "ellipse")
    with pytest.raises(InputTypeError, match="objective"):
        propose(trial, None, 3.5)
    with pytest.raises(InputTypeError, match="limits"):
        propose(trial, None, limits=[1.0, 2.0])
    with pytest.raises(InputTypeError, match="rate"):
        propose(trial, None, rate="fast")


def test_bad_values_are_refused(trial):
    with pytest.raises(InputError, match="2 joints|drives 2"):
        propose(trial, None, limits=JointLimits([-1, -1, -1], [1, 1, 1], [5, 5, 5]))
    with pytest.raises(InputError, match="3 joints"):
        propose(trial, EllipseBumps(3, 4))
    with pytest.raises(InputError, match="rate"):
        propose(trial, None, rate=2 * MAX_SETPOINT_RATE)
    with pytest.raises(InputError, match="threshold"):
        propose(trial, None, threshold=0.0)
    with pytest.raises(InputError, match="unknown objective"):
        propose(trial, None, "fastest")
    with pytest.raises(InputError, match="limits must be"):
        propose(trial, None, limits="robot")
    with pytest.raises(PlausibilityError, match="max_rate"):
        propose(trial, None, limits=JointLimits(-1.0, 1.0, 1e4))
    with pytest.raises(UnknownOptionError, match="treshold"):
        propose(trial, None, treshold=9.5)


def test_a_trajectory_too_short_is_refused():
    par, p0 = _gait_params()
    short = SimulatedTrialSource(PurcellSwimmer(3)).run(par.gait(p0), 3, seed=0)
    with pytest.raises(InputError, match="cycles"):
        propose(short, par, params=p0)


def test_an_objective_that_needs_a_cost_rate_refuses_a_trial_without_one(trial):
    import dataclasses

    without = dataclasses.replace(trial, cost_rate=None)
    with pytest.raises(InputError, match="cost rate"):
        propose(without, None, "straight")


def test_a_library_objective_by_name_is_refused_with_its_own_message(trial):
    """``"coverage"`` is registered but needs goals: propose names it a library objective, before building it
    (it used to raise CoverageObjective's raw TypeError for the missing ``goals``)."""
    with pytest.raises(InputError, match="cannot propose one gait") as exc:
        propose(trial, None, "coverage")
    assert "CoverageObjective" in str(exc.value) and not isinstance(exc.value, TypeError)
