"""MuJoCoTrialSource on an N-link swimmer written here, the eq. 2.18 set-point helper, and the experiment."""

import sys

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from geogait.errors import GeogaitError, InputError  # noqa: E402
from geogait.sources.hardware.source import PlausibilityError, SetpointClampWarning  # noqa: E402
from geogait.lie.core import se2_compose, se2_inverse, wrap_angle  # noqa: E402
from geogait.sources.mujoco import (MuJoCoNotInstalledError, MuJoCoSimulationError,  # noqa: E402
                                   MuJoCoTrialSource)
from geogait.sources import TrialSource  # noqa: E402
from geogait.systems import NoisyGaitDriver, noisy_setpoints, serpenoid_gait  # noqa: E402
from geogait.systems.driver import THESIS_ALPHA, THESIS_ETA  # noqa: E402
from geogait.data.trajectory import Trajectory  # noqa: E402

N_LINKS = 5
SEG = 1.0 / N_LINKS
JOINTS = [f"j{i}" for i in range(1, N_LINKS)]
LINKS = [f"link{i}" for i in range(N_LINKS)]


def swimmer(n=N_LINKS, *, joint_range=1.2, kp=200.0, kv=1.0, density=1000.0, viscosity=1e-3,
            timestep=0.002, actuators=True):
    """An N-link capsule swimmer, planar root (slide x, slide y, hinge z), ellipsoid fluid model, no gravity."""
    seg = 1.0 / n
    parts = []
    for i in range(n):
        pos = "-0.5 0 0" if i == 0 else f"{seg} 0 0"
        joint = ('<joint name="root_x" type="slide" axis="1 0 0"/><joint name="root_y" type="slide" axis="0 1 0"/>'
                 '<joint name="root_yaw" type="hinge" axis="0 0 1"/>') if i == 0 else \
            f'<joint name="j{i}" type="hinge" axis="0 0 1" limited="true" range="{-joint_range} {joint_range}"/>'
        parts.append(f'<body name="link{i}" pos="{pos}">{joint}<geom type="capsule" fromto="0 0 0 {seg} 0 0" '
                     f'size="0.02" fluidshape="ellipsoid"/><site name="mid{i}" pos="{seg / 2} 0 0"/>')
    acts = "".join(f'<position name="servo{i}" joint="j{i}" kp="{kp}" kv="{kv}"/>' for i in range(1, n))
    return (f'<mujoco><compiler angle="radian"/><option timestep="{timestep}" gravity="0 0 0" '
            f'density="{density}" viscosity="{viscosity}" integrator="implicitfast"/>'
            f'<worldbody>{"".join(parts)}{"</body>" * n}</worldbody>'
            f'<actuator>{acts if actuators else ""}</actuator></mujoco>')


def source(xml=None, **options):
    options.setdefault("eta", 0.0)
    if not any(k in options for k in ("body", "site", "chain")):
        options["chain"] = LINKS
    return MuJoCoTrialSource(swimmer() if xml is None else xml, JOINTS, **options)


def wave(amplitude, waves=1.0):
    return serpenoid_gait(N_LINKS - 1, amplitude, waves)


def cycle_nets(traj, per_cycle=100):
    g = traj.g[::per_cycle]
    return se2_compose(se2_inverse(g[:-1]), g[1:])


RNG = np.random.default_rng


# -- the protocol and the record ------------------------------------------------------

def test_trajectory_fields_and_tracking():
    src = source()
    assert isinstance(src, TrialSource)
    gait = wave(0.4)
    traj = src.run(gait, 3, RNG(0))
    assert isinstance(traj, Trajectory)
    assert traj.r.shape == (301, 4) and traj.g.shape == (301, 3) and traj.cost_rate.shape == (301,)
    np.testing.assert_allclose(np.diff(traj.t), 0.01, atol=1e-12)  # 100 samples per 1 s cycle
    # without noise the commanded set-points are the gait at phase 2 pi t / period
    np.testing.assert_allclose(traj.commanded, gait(2 * np.pi * traj.t), atol=1e-12)
    err = traj.r - traj.commanded
    rep = src.last_report
    assert rep.tracking_rms == pytest.approx(np.sqrt(np.mean(err ** 2)))
    assert rep.clamped == 0 and rep.samples == 301 and rep.physics_steps == 1500
    # the executed shape follows the command: lag kv qdot / kp <= 1/200 * 0.4 * 2 pi ~ 0.013 rad
    assert rep.tracking_rms < 0.015, rep
    assert rep.tracking_max < 0.04, rep
    # and it is not trivially equal (the servo really is simulated)
    assert rep.tracking_rms > 1e-4


def test_pd_control_tracks_and_uses_no_actuators():
    xml = swimmer(actuators=False)
    src = source(xml, control="pd", kp=200.0, kv=0.2)  # explicit damping: kv h / I must stay small
    traj = src.run(wave(0.4), 2, RNG(0))
    assert src.last_report.tracking_rms < 0.02
    assert cycle_nets(traj)[-1, 0] > 0.02  # it swims forward (the wave runs head to tail)
    assert np.all(traj.cost_rate >= 0)


def test_noisy_setpoints_are_the_sources_commands():
    src = source(eta=None)  # the thesis's noise per cycle
    traj = src.run(wave(0.3), 3, RNG(5))
    t, r = noisy_setpoints(wave(0.3), 3, RNG(5), period=1.0, samples_per_cycle=100)
    np.testing.assert_array_equal(traj.commanded, r)  # within the limits: the clamp changed nothing
    np.testing.assert_allclose(traj.t, t, atol=1e-12)
    assert src.last_report.tracking_rms < 0.05


# -- the safety clamp --------------------------------------------------------------------

def test_setpoints_stay_within_model_joint_limits_and_warn():
    src = source(swimmer(joint_range=0.5))
    np.testing.assert_allclose(src.limits.upper, 0.5)
    with pytest.warns(SetpointClampWarning, match="safety clamp changed"):
        traj = src.run(wave(0.8), 2, RNG(0))  # asks for 0.8 rad on joints limited to 0.5 rad
    assert np.all(np.abs(traj.commanded) <= 0.5 + 1e-12)
    assert np.abs(traj.commanded).max() == pytest.approx(0.5)
    assert src.last_report.clamped > 0
    assert np.abs(traj.r).max() < 0.5 + 0.05  # the servo follows the clamped command


def test_given_limits_and_rate_limit_are_enforced():
    src = source(joint_limits=(-0.3, 0.25), max_rate=2.0)
    with pytest.warns(SetpointClampWarning):
        traj = src.run(wave(0.5), 2, RNG(0))
    c = traj.commanded
    assert c.min() >= -0.3 - 1e-12 and c.max() <= 0.25 + 1e-12
    assert np.abs(np.diff(c, axis=0)).max() <= 2.0 * 0.01 * (1 + 1e-9)  # max_rate * dt


def test_gait_far_beyond_limits_is_refused_before_simulating():
    src = source(swimmer(joint_range=0.3))
    with pytest.raises(PlausibilityError, match="leaves the joint limits"):
        src.run(wave(1.2), 2, RNG(0))
    assert src.last_report is None


def test_limits_read_from_compiled_model_in_radians():
    # MJCF angles default to degrees: range="-30 30" is 30 degrees, the clamp works in radians
    xml = swimmer().replace('<compiler angle="radian"/>', "").replace('range="-1.2 1.2"', 'range="-30 30"')
    src = source(xml)
    np.testing.assert_allclose(src.limits.upper, np.deg2rad(30))


# -- physics -----------------------------------------------------------------------------

def test_zero_gait_gives_no_motion_and_no_power():
    src = source()
    traj = src.run(lambda phi: np.zeros((np.size(phi), 4)), 2, RNG(0))
    assert np.abs(traj.g - traj.g[0]).max() < 1e-9
    assert np.abs(traj.r).max() < 1e-9
    assert traj.cost_rate.max() < 1e-12


@pytest.mark.slow
def test_power_nonnegative_and_grows_with_amplitude():
    src = source()
    means = []
    for a in (0.1, 0.3, 0.6):
        traj = src.run(wave(a), 2, RNG(0))
        assert np.all(traj.cost_rate >= 0)
        means.append(traj.cost_rate[100:].mean())
    assert means[0] < means[1] < means[2], means
    # the positive part never exceeds the absolute value, and is not all of it for an inertial body
    pos = source(power="positive").run(wave(0.6), 2, RNG(0)).cost_rate[100:].mean()
    assert 0 < pos <= means[2] + 1e-12


def test_site_pose_matches_mujoco_and_the_body_frame():
    gait = wave(0.5)
    by_site = source(site="mid2").run(gait, 2, RNG(0))
    by_body = source(body="link2").run(gait, 2, RNG(0))
    # the site sits half a link along the body's x axis: g_site = g_body * (seg/2, 0, 0)
    expected = se2_compose(by_body.g, np.array([SEG / 2, 0.0, 0.0]))
    np.testing.assert_allclose(by_site.g[:, :2], expected[:, :2], atol=1e-12)
    np.testing.assert_allclose(wrap_angle(by_site.g[:, 2] - expected[:, 2]), 0, atol=1e-12)
    # sample 0 against MuJoCo's own site pose of the start state
    m = mujoco.MjModel.from_xml_string(swimmer())
    d = mujoco.MjData(m)
    for name, value in zip(JOINTS, gait(np.zeros(1))[0]):
        d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]] = value
    mujoco.mj_forward(m, d)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "mid2")
    R = d.site_xmat[sid].reshape(3, 3)
    np.testing.assert_allclose(by_site.g[0], [d.site_xpos[sid, 0], d.site_xpos[sid, 1],
                                              np.arctan2(R[1, 0], R[0, 0])], atol=1e-12)
    # a chain of one body is that body
    one = source(chain=["link2"]).run(gait, 2, RNG(0))
    np.testing.assert_allclose(one.g, by_body.g, atol=1e-12)


def test_chain_frame_is_mean_position_and_circular_mean_heading():
    traj = source(chain=LINKS, point="com").run(wave(0.5), 1, RNG(0))
    links = [source(body=b, point="com").run(wave(0.5), 1, RNG(0)).g for b in LINKS]
    xy = np.mean([g[:, :2] for g in links], axis=0)
    heading = np.arctan2(np.mean([np.sin(g[:, 2]) for g in links], 0), np.mean([np.cos(g[:, 2]) for g in links], 0))
    np.testing.assert_allclose(traj.g[:, :2], xy, atol=1e-12)
    np.testing.assert_allclose(wrap_angle(traj.g[:, 2] - heading), 0, atol=1e-12)


def test_mirror_symmetry_of_a_gait_and_its_negation():
    gait = wave(0.5)
    a = source().run(gait, 3, RNG(0))
    b = source().run(lambda phi: -gait(phi), 3, RNG(0))
    scale = np.abs(a.g[:, :2] - a.g[0, :2]).max()
    assert scale > 0.1  # it swims
    np.testing.assert_allclose(b.g[:, 0], a.g[:, 0], atol=1e-8)
    np.testing.assert_allclose(b.g[:, 1], -a.g[:, 1], atol=1e-8)
    np.testing.assert_allclose(b.g[:, 2], -a.g[:, 2], atol=1e-8)
    np.testing.assert_allclose(b.cost_rate, a.cost_rate, rtol=1e-6, atol=1e-9)
    na, nb = cycle_nets(a), cycle_nets(b)
    np.testing.assert_allclose(nb * [1, -1, -1], na, atol=1e-8)
    assert abs(na[-1, 1]) > 1e-3  # the test is not trivial: y motion exists and is mirrored


def test_wave_direction_sets_swimming_direction():
    fwd = cycle_nets(source().run(wave(0.5), 3, RNG(0)))[-1, 0]
    back = cycle_nets(source().run(lambda phi: wave(0.5)(-phi), 3, RNG(0)))[-1, 0]
    assert fwd > 0.05 and back < -0.05


# -- the set-point noise of eq. 2.18 -------------------------------------------------------

def test_noise_helper_is_the_driver_in_source_time_units():
    gait = wave(0.5)
    rec = NoisyGaitDriver(gait).sample(20, RNG(3))  # thesis units: period 2 pi
    t, r = noisy_setpoints(gait, 20, RNG(3), period=0.8)  # same noise per cycle, seconds
    np.testing.assert_allclose(r, rec.r, rtol=0, atol=1e-12)
    np.testing.assert_allclose(t, rec.t * 0.8 / (2 * np.pi), atol=1e-12)
    # explicit values at the driver's own period: the driver itself
    t2, r2 = noisy_setpoints(gait, 20, RNG(3), period=2 * np.pi, alpha=0.05, eta=0.025)
    np.testing.assert_array_equal(r2, rec.r)
    # eta = 0: the gait itself
    t3, r3 = noisy_setpoints(gait, 2, RNG(3), period=1.0, eta=0.0)
    np.testing.assert_allclose(r3, gait(2 * np.pi * t3), atol=1e-12)


def test_noise_helper_statistics_in_seconds():
    period = 0.5
    zero = lambda phi: np.zeros((np.size(phi), 2))
    t, r = noisy_setpoints(zero, 3000, RNG(11), period=period, samples_per_cycle=20)
    var = THESIS_ETA ** 2 / (2 * THESIS_ALPHA)  # stationary offset variance, rad^2, whatever the period
    assert r.var(axis=0) == pytest.approx([var, var], rel=0.2)
    # one cycle later the offset has decayed by exp(-alpha 2 pi): the thesis's decay per cycle
    lag = 20
    rho = np.mean([np.corrcoef(r[:-lag, j], r[lag:, j])[0, 1] for j in range(2)])
    assert rho == pytest.approx(np.exp(-THESIS_ALPHA * 2 * np.pi), abs=0.08)


# -- validation ------------------------------------------------------------------------------

def test_unknown_names_list_the_models_names():
    with pytest.raises(InputError, match=r"no joint named 'tail'.*'j1'"):
        MuJoCoTrialSource(swimmer(), ["tail"], chain=LINKS)
    with pytest.raises(InputError, match=r"no body named 'head'.*'link0'"):
        MuJoCoTrialSource(swimmer(), JOINTS, body="head")
    with pytest.raises(InputError, match=r"no site named 'tip'.*'mid0'"):
        MuJoCoTrialSource(swimmer(), JOINTS, site="tip")


@pytest.mark.parametrize("options, match", [
    ({"control": "pd"}, "needs kp"),
    ({"control": "pd", "kp": -1.0, "kv": 1.0}, "kp must be finite and > 0"),
    ({"control": "pd", "kp": 10.0, "kv": np.nan}, "kv must be finite"),
    ({"control": "pd", "kp": [1.0, 2.0], "kv": 1.0}, "one value or 4 values"),
    ({"kp": 10.0}, "gains of control='pd'"),
    ({"control": "torque"}, "control must be one of"),
    ({"power": "mean"}, "power must be one of"),
    ({"period": 0.0}, "period must be a positive"),
    ({"samples_per_cycle": 1000}, "less than the model's timestep"),
    ({"joint_limits": (0.5, -0.5)}, "empty range|lower limit"),
    ({"body": "link0"}, "exactly one of body=, site= or chain="),
])
def test_bad_options_raise_input_errors(options, match):
    opts = {"chain": LINKS, **options}
    with pytest.raises(InputError, match=match):
        MuJoCoTrialSource(swimmer(), JOINTS, **opts)


def test_joint_without_servo_and_bad_model():
    with pytest.raises(InputError, match=r"joint 'j1' has no actuator.*control='pd'"):
        MuJoCoTrialSource(swimmer(actuators=False), JOINTS, chain=LINKS)
    with pytest.raises(InputError, match="only hinge and slide"):
        MuJoCoTrialSource('<mujoco><worldbody><body name="b"><freejoint name="free"/><geom size=".1"/></body>'
                          '</worldbody></mujoco>', ["free"], body="b")
    with pytest.raises(InputError, match="could not compile"):
        MuJoCoTrialSource("<mujoco><worldbody><body><geom/></wrong></mujoco>", JOINTS, chain=LINKS)
    with pytest.raises(InputError, match="neither an MJCF string"):
        MuJoCoTrialSource("/nonexistent/swimmer.xml", JOINTS, chain=LINKS)


def test_bad_run_arguments():
    src = source()
    with pytest.raises(InputError, match="4 joints"):
        src.run(serpenoid_gait(3, 0.3), 2, RNG(0))
    with pytest.raises(InputError, match="non-finite"):
        src.run(lambda phi: np.full((np.size(phi), 4), np.nan), 2, RNG(0))
    with pytest.raises(InputError, match="cycles"):
        src.run(wave(0.3), -1, RNG(0))
    with pytest.raises(TypeError, match="Generator"):
        src.run(wave(0.3), 2, 0)


def test_unknown_options_are_refused_by_name_and_the_seed_is_recorded():
    from geogait.errors import UnknownOptionError

    with pytest.raises(UnknownOptionError, match="sample_per_cycle"):
        source(sample_per_cycle=50)
    src = source(eta=0.05)
    gait = wave(0.3)
    a = src.run(gait, 1, seed=21)
    assert src.last_seed == 21
    b = src.run(gait, 1, RNG(21))  # the same noise from the same seed
    assert src.last_seed is None
    np.testing.assert_array_equal(a.commanded, b.commanded)
    np.testing.assert_array_equal(a.r, b.r)


def test_unstable_simulation_is_a_clear_error(tmp_path, monkeypatch):
    # explicit PD with a stiff gain on light links and a coarse timestep diverges
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning log MUJOCO_LOG.TXT into the working folder
    xml = swimmer(actuators=False, timestep=0.01)
    src = source(xml, control="pd", kp=1e4, kv=0.0)
    with pytest.raises(MuJoCoSimulationError, match="unstable.*Lower the servo gains"):
        src.run(wave(0.3), 2, RNG(0))
    assert src.last_report is None


def test_missing_mujoco_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    with pytest.raises(MuJoCoNotInstalledError, match=r"pip install geogait\[mujoco\]") as info:
        MuJoCoTrialSource(swimmer(), JOINTS, chain=LINKS)
    assert isinstance(info.value, GeogaitError) and isinstance(info.value, ImportError)


# -- the experiment ----------------------------------------------------------------------------

@pytest.mark.slow
def test_mujoco_swimmer_quick(tmp_path):
    from geogait.experiments import run_experiment

    fig = run_experiment("mujoco_swimmer", "quick", out_dir=tmp_path)
    assert (tmp_path / "mujoco_swimmer.png").exists() and (tmp_path / "mujoco_swimmer.json").exists()
    speed = fig["speed"]
    # the hand-set serpenoid (0.6 rad) swims faster than the small start wave (0.25 rad) on this model
    assert speed["serpenoid"] > speed["start"] > 0
    # three optimiser steps of 10 cycles already speed up the start gait
    assert speed["optimised"] > speed["start"]
    assert max(fig["trial_tracking_rms"]) < 0.03
    assert all(p > 0 for p in fig["trial_mean_power"])
