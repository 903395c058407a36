"""Measurement sanity checks (issue 11): impossible data raises, suspicious data warns, clean data is silent."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from geogait.errors import GeogaitError, InputError, InputTypeError
from geogait.lie.groups import SE3, Translations
from geogait.data.sanity import (MEASURED_MAX_ANGLE, PLAUSIBLE_BODY_SPEED, MEASURED_MAX_JOINT_RATE, MeasurementError,
                            MeasurementWarning, check_trajectory, looks_like_cost, looks_like_degrees)
from geogait.systems import (PurcellSwimmer, purcell_x_extremal_gait, reciprocal_gait, serpenoid_gait,
                             simulate_gait)
from geogait.data.trajectory import Trajectory


@pytest.fixture(scope="module")
def clean():
    """A `geogait simulate`-like trial: 3-link Purcell swimmer, 12 noisy cycles, with its power."""
    return simulate_gait(PurcellSwimmer(3), purcell_x_extremal_gait(), 12, np.random.default_rng(0)).trajectory()


def replace(tr: Trajectory, **fields) -> Trajectory:
    kw = dict(t=tr.t, r=tr.r, g=tr.g, cost_rate=tr.cost_rate)
    kw.update(fields)
    return Trajectory(kw["t"], kw["r"], kw["g"], kw["cost_rate"], group=tr.group)


def silent_check(tr, **kw):
    """check_trajectory, failing on any MeasurementWarning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeasurementWarning)
        return check_trajectory(tr, **kw)


# ---------------------------------------------------------------- clean data

@pytest.mark.parametrize("make", [
    lambda: simulate_gait(PurcellSwimmer(3), purcell_x_extremal_gait(), 12, np.random.default_rng(1)),
    lambda: simulate_gait(PurcellSwimmer(5), serpenoid_gait(4), 8, np.random.default_rng(2)),
    lambda: simulate_gait(PurcellSwimmer(5), reciprocal_gait(4, [1]), 8, np.random.default_rng(3)),
], ids=["purcell3", "serpenoid5", "reciprocal5"])
def test_simulated_trials_pass_without_error_or_warning(make):
    assert silent_check(make().trajectory()) == []


def test_clean_trial_on_other_groups_passes(clean):
    t = clean.t
    line = Trajectory(t, clean.r, clean.g[:, 0], clean.cost_rate, group=Translations(1))
    assert silent_check(line) == []
    spin = SE3.exp(t[:, None] * np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.5]))
    assert silent_check(Trajectory(t, clean.r, spin, clean.cost_rate, group=SE3)) == []


# ---------------------------------------------------------------- impossible poses

def test_absurd_pose_cell_raises_naming_sample_column_and_value(clean):
    g = clean.g.copy()
    g[50, 1] = 9.2e299  # the cell of issue 11
    with pytest.raises(MeasurementError, match=r"pose jumps by 9\.2e\+299 body lengths \(mostly in y\) from sample 49 to 50.*max_body_speed") as info:
        check_trajectory(replace(clean, g=g))
    assert isinstance(info.value, GeogaitError) and isinstance(info.value, ValueError)
    assert info.value.problems and "body lengths" in info.value.problems[0]


def test_pose_jump_beyond_body_speed_raises_and_a_fast_plausible_motion_does_not(clean):
    dt = float(np.diff(clean.t)[0])
    g = clean.g.copy()
    g[100:, 0] += 2.0 * PLAUSIBLE_BODY_SPEED * dt  # one step at twice the limit
    with pytest.raises(MeasurementError, match=r"sample 99 to 100"):
        check_trajectory(replace(clean, g=g))
    # the same jump passes when the limit is raised (or switched off)
    assert check_trajectory(replace(clean, g=g), max_body_speed=np.inf, warn=False) is not None
    # steady motion at half the limit is plausible
    t = clean.t
    fast = np.column_stack([0.5 * PLAUSIBLE_BODY_SPEED * t, np.zeros_like(t), np.zeros_like(t)])
    assert silent_check(replace(clean, g=fast)) == []


def test_absurd_heading_raises_while_wrapped_fast_turning_passes(clean):
    g = clean.g.copy()
    g[30, 2] = 1.0e6  # a step of 1e6 rad wraps to < pi: only the drift bound sees it
    with pytest.raises(MeasurementError, match=r"theta at sample 30 is 1e\+06"):
        check_trajectory(replace(clean, g=g))
    t = clean.t
    omega = 5.0  # rad/s: wraps every ~1.3 s
    wrapped = np.mod(omega * t + np.pi, 2 * np.pi) - np.pi
    turning = np.column_stack([np.cos(omega * t), np.sin(omega * t), wrapped])
    assert silent_check(replace(clean, g=turning)) == []


def fine_trial(group="SE2"):
    """A clean trial sampled at 100 Hz, where a half-turn in one step is beyond MEASURED_MAX_TURN_RATE."""
    t = 0.01 * np.arange(800)
    r = 0.5 * np.column_stack([np.sin(2 * np.pi * t), np.cos(2 * np.pi * t)])
    cost = 1.0 + np.cos(4 * np.pi * t) ** 2
    return t, r, cost


def test_heading_turning_faster_than_plausible_raises():
    t, r, cost = fine_trial()
    g = np.column_stack([0.1 * t, np.zeros_like(t), np.zeros_like(t)])
    assert silent_check(Trajectory(t, r, g, cost)) == []
    g[400:, 2] = 0.9 * np.pi  # 0.9 pi in 0.01 s: 283 rad/s
    with pytest.raises(MeasurementError, match=r"theta turns by 2\.82\d* rad from sample 399 to 400.*max_turn_rate"):
        check_trajectory(Trajectory(t, r, g, cost))
    assert isinstance(check_trajectory(Trajectory(t, r, g, cost), max_turn_rate=np.inf), list)


def test_se3_rotation_jump_raises():
    t, r, cost = fine_trial()
    twist = np.zeros((t.size, 6))
    twist[:, 0] = 0.1 * t
    assert silent_check(Trajectory(t, r, SE3.exp(twist), cost, group=SE3)) == []
    twist[300:, 5] = 3.0  # a sudden 3 rad turn about z
    with pytest.raises(MeasurementError, match=r"rotates by 3 rad from sample 299 to 300"):
        check_trajectory(Trajectory(t, r, SE3.exp(twist), cost, group=SE3))


# ---------------------------------------------------------------- impossible joints

def test_joint_glitch_raises_for_angle_and_rate_naming_column(clean):
    r = clean.r.copy()
    r[70, 1] = 50.0  # the 50 rad glitch of issue 11
    with pytest.raises(MeasurementError) as info:
        check_trajectory(replace(clean, r=r), shape_names=["hip", "knee"])
    text = str(info.value)
    assert "joint column 1 (knee) at sample 70" in text and "50 rad" in text and "max_angle" in text
    assert any("max_joint_rate" in p for p in info.value.problems)
    # below max_angle but a jump in one sample: the rate finds it
    r = clean.r.copy()
    r[70, 0] += 0.5 * MEASURED_MAX_ANGLE
    with pytest.raises(MeasurementError, match=r"joint column 0 \(r0\) jumps .* between samples 69 and 70"):
        check_trajectory(replace(clean, r=r))


def test_joint_limits_are_overridable_and_validated(clean):
    r = clean.r.copy()
    r[70, 0] = 30.0
    assert isinstance(check_trajectory(replace(clean, r=r), max_angle=np.inf, max_joint_rate=np.inf,
                                       warn=False), list)
    assert MEASURED_MAX_JOINT_RATE > np.abs(np.diff(clean.r, axis=0) / np.diff(clean.t)[:, None]).max()
    for bad in (0, -1.0, float("nan")):
        with pytest.raises(InputError, match="max_joint_rate must be positive"):
            check_trajectory(clean, max_joint_rate=bad)
    with pytest.raises(InputTypeError, match="max_angle must be a positive number"):
        check_trajectory(clean, max_angle="big")
    with pytest.raises(InputTypeError, match="must be a geogait Trajectory"):
        check_trajectory({"t": clean.t})
    with pytest.raises(InputError, match="shape_names has 1 names for 2"):
        check_trajectory(clean, shape_names=["a"])


# ---------------------------------------------------------------- impossible cost

@pytest.mark.parametrize("cost, pattern", [
    (lambda c: np.zeros_like(c), r"cost rate is constant \(0 at every sample, all zero\)"),
    (lambda c: np.full_like(c, 3.5), r"cost rate is constant \(3\.5 at every sample\)"),
    (lambda c: -c, r"negative-dominated .* sign flipped"),
    (lambda c: np.where(np.arange(c.size) == 80, 1e12, c), r"cost rate at sample 80 .* is 1e\+12"),
], ids=["zero", "constant", "negative", "spike"])
def test_impossible_cost_raises(clean, cost, pattern):
    with pytest.raises(MeasurementError, match=pattern):
        check_trajectory(replace(clean, cost_rate=cost(clean.cost_rate)))


def test_cost_with_small_regenerative_dips_passes(clean):
    c = clean.cost_rate - 1.2 * clean.cost_rate.min()  # dips below zero, net positive
    assert c.min() < 0 < np.sum(0.5 * (c[1:] + c[:-1]) * np.diff(clean.t))
    assert silent_check(replace(clean, cost_rate=c)) == []


def test_several_problems_are_all_listed(clean):
    r = clean.r.copy()
    r[10, 0] = 40.0
    g = clean.g.copy()
    g[20, 0] = 1e9
    with pytest.raises(MeasurementError) as info:
        check_trajectory(replace(clean, r=r, g=g, cost_rate=np.zeros_like(clean.cost_rate)))
    kinds = " ".join(info.value.problems)
    assert "pose jumps" in kinds and "joint column 0" in kinds and "constant" in kinds


# ---------------------------------------------------------------- degrees

def test_joints_in_degrees_warn_and_are_judged_in_degrees(clean):
    deg = replace(clean, r=np.rad2deg(clean.r))
    with pytest.warns(MeasurementWarning) as record:
        found = check_trajectory(deg)
    assert [str(w.message) for w in record] == found
    assert len(found) == 2 and all("deg2rad" in f for f in found)
    assert found[0].startswith("joint column 0 (r0) looks like degrees")
    assert check_trajectory(deg, warn=False) == found
    # a real glitch in a degree column is still an error, in degrees
    r = np.rad2deg(clean.r)
    r[40, 0] = 5000.0
    with pytest.raises(MeasurementError, match=r"5000 deg, beyond the plausible \|angle\| of 1440 deg"):
        check_trajectory(replace(clean, r=r), warn=False)


def test_theta_in_degrees_warns(clean):
    t = clean.t
    wobble = replace(clean, g=np.column_stack([clean.g[:, :2], 20.0 * np.sin(t)]))  # +-20 deg heading
    with pytest.warns(MeasurementWarning, match="theta looks like degrees"):
        check_trajectory(wobble)
    heading = np.mod(30.0 * t + 180.0, 360.0) - 180.0  # turning at 30 deg/s, wrapped in degrees
    turning = replace(clean, g=np.column_stack([clean.g[:, :2], heading]))
    with pytest.warns(MeasurementWarning, match="theta looks like degrees"):
        check_trajectory(turning)


def test_looks_like_degrees_rule():
    phi = np.linspace(0, 12 * np.pi, 1200)
    assert looks_like_degrees(60.0 * np.sin(phi))             # +-60 deg stroke
    assert looks_like_degrees(90.0 + 45.0 * np.sin(phi))      # offset stroke in degrees
    assert not looks_like_degrees(1.0 * np.sin(phi))          # +-1 rad stroke
    assert not looks_like_degrees(0.3 * phi)                  # a continuously rotating joint (ramp)
    assert not looks_like_degrees(200.0 * np.sin(phi))        # span 400: beyond a full turn in degrees too
    glitch = np.sin(phi)
    glitch[5] = 50.0                                          # one glitch is not a unit
    assert not looks_like_degrees(glitch)
    assert not looks_like_degrees(2.0 * np.sin(phi))          # +-2 deg cannot be told from radians
    assert not looks_like_degrees(3.5 * np.sin(phi))          # modal amplitudes (eigenworms) span ~7 rad
    with pytest.raises(InputError, match="1-D"):
        looks_like_degrees(np.zeros((3, 2)))
    with pytest.raises(InputError, match="NaN"):
        looks_like_degrees([0.0, np.nan, 1.0])


# ---------------------------------------------------------------- cost read as a joint

def test_cost_read_as_a_joint_warns(clean):
    as_joint = Trajectory(clean.t, np.column_stack([clean.r, clean.cost_rate]), clean.g)
    with pytest.warns(MeasurementWarning, match=r"joint column 2 \(r2\) looks like a cost rate"):
        found = check_trajectory(as_joint)
    assert len(found) == 1 and "oscillates 2 times as fast" in found[0]
    # by name alone, even for a column with joint-like values
    with pytest.warns(MeasurementWarning, match=r"joint column 1 \(Power\) looks like a cost"):
        check_trajectory(clean, shape_names=["alpha", "Power"])


def test_looks_like_cost_rule(clean):
    joints = clean.r
    assert looks_like_cost(clean.cost_rate, reference=joints)             # power at twice the rhythm
    assert not looks_like_cost(joints[:, 0], reference=joints[:, 1])      # a joint at the rhythm
    offset_joint = 1.0 + joints[:, 0] / np.abs(joints[:, 0]).max()        # non-negative joint
    assert offset_joint.min() >= 0
    assert not looks_like_cost(offset_joint, reference=joints[:, 1])
    assert not looks_like_cost(offset_joint)
    assert not looks_like_cost(clean.cost_rate)                           # without a rhythm, smooth power is unknown
    pulses = np.zeros(500)
    pulses[::50] = 3.0
    pulses += 0.01
    assert looks_like_cost(pulses)                                        # non-negative and spiky
    assert not looks_like_cost(pulses - 1.0)                              # not non-negative
    for name in ("cost", ' "Cost" ', "\ufeffcost", "motor_power", "Energy_J"):
        assert looks_like_cost(joints[:, 0], name)
    assert not looks_like_cost(joints[:, 0], "knee")
    with pytest.raises(InputError, match="reference must have shape"):
        looks_like_cost(clean.cost_rate, reference=joints[:-1])


# ---------------------------------------------------------------- order of the rules, options, layout

def test_findings_come_in_the_order_of_the_rules(clean):
    # pose, heading, joints, commanded set-points, cost: the order of the messages users see
    g = clean.g.copy()
    g[20, 0] = 1e9                       # pose jump at sample 19 -> 20
    g[40, 2] = g[39, 2] + 3.0            # heading turn at 39 -> 40 (and back: a one-sample glitch)
    r = clean.r.copy()
    r[60, 1] = 40.0                      # joint 1 beyond max_angle
    u = clean.r.copy()
    u[80, 0] = 50.0                      # commanded set-point of joint 0 beyond max_angle
    bad = Trajectory(clean.t, r, g, np.zeros_like(clean.cost_rate), commanded=u)
    with pytest.raises(MeasurementError) as info:
        check_trajectory(bad)
    problems = info.value.problems
    expected = ["the pose jumps", "theta at sample 40", "joint column 1 (r1) at sample 60", "joint column 1 (r1) jumps",
                "commanded column 0 (cmd_r0) at sample 80", "commanded column 0 (cmd_r0) jumps",
                "the cost rate is constant"]
    starts = [next(i for i, p in enumerate(problems) if p.startswith(e)) for e in expected]
    assert starts == sorted(starts), problems
    assert str(info.value).startswith("implausible measurements: the pose jumps") and "; and " in str(info.value)


def test_check_recording_refuses_an_unknown_limit_and_passes_known_ones_on(clean):
    from geogait.data.sanity import check_recording
    from geogait.errors import UnknownOptionError

    with pytest.raises(UnknownOptionError, match=r"check_recording: unknown option 'max_angel' \(did you mean "
                                                 r"'max_angle'\?\)") as info:
        check_recording(clean, max_angel=1.0)
    assert isinstance(info.value, GeogaitError) and isinstance(info.value, TypeError)
    with pytest.raises(MeasurementError, match=r"beyond the plausible \|angle\| of 0\.01 rad"):
        check_recording(clean, max_angle=0.01, warn=False)


def test_sanity_re_exports_the_names_of_its_rule_modules():
    import importlib

    import geogait.data.sanity as sanity

    names = set()
    for leaf in ("sanity_channels", "sanity_trial", "sanity_plausibility"):
        module = importlib.import_module(f"geogait.data.{leaf}")
        for name in module.__all__:
            assert getattr(sanity, name) is getattr(module, name), f"sanity.{name}"
        names |= set(module.__all__)
    own = {"COMMAND_GLITCH_FACTOR", "COMMAND_GLITCH_MIN", "check_recording", "ensure_checked", "limits_trajectory"}
    assert set(sanity.__all__) == names | own


def test_sanity_modules_stay_in_the_data_layer_without_circles():
    import ast
    import graphlib
    import importlib

    leaves = ("sanity", "sanity_channels", "sanity_trial", "sanity_plausibility")
    graph = {}
    for leaf in leaves:
        with open(importlib.util.find_spec(f"geogait.data.{leaf}").origin, encoding="utf-8") as fh:
            tree = ast.parse(fh.read())
        deps = {node.module for node in ast.walk(tree)  # function-level imports count too
                if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("geogait")}
        assert all(d == "geogait.errors" or d.startswith("geogait.data.") for d in deps), (leaf, deps)
        graph[leaf] = {d.rpartition(".")[2] for d in deps if d.rpartition(".")[2] in leaves}
        # the rule modules never import the recording checks that gather them
        assert leaf == "sanity" or "sanity" not in graph[leaf]
    list(graphlib.TopologicalSorter(graph).static_order())  # raises CycleError on a circle
