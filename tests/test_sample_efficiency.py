"""Checks of the sample-efficiency benchmark's scoring path (benchmarks/sample_efficiency.py), not of its figures."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from geogait.experiments import _optim
from geogait.optimize.objectives import StraightEfficiency
from geogait.systems import PurcellSwimmer

PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "sample_efficiency.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("sample_efficiency_bench", PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _gait_3link():
    par = _optim.parametrization_for(3)
    p = par.pack(a=[0.9, 0.7], phase=[0.0, 1.3], u=0.05 * np.random.default_rng(3).standard_normal((2, 30)))
    return PurcellSwimmer(3), par, p


def test_robot_measurement_without_noise_equals_true_simulator(bench):
    """Per-cycle displacement and int sqrt(power) dt of a noiseless robot run give the true g_x / s."""
    system, par, p = _gait_3link()
    objective = StraightEfficiency()
    true = _optim.score_true(system, par, p[None], n_phases=1024)
    true_eff = float(true["efficiency"][0])
    true_obj = float(objective(np.asarray(true["net"]), true["cost"])[0])
    assert true_eff > 0.03  # a gait that swims, so the comparison means something
    # 1600 samples per cycle: the measured cost int sqrt(power) dt uses central-difference shape
    # velocities, which under-count the bumps' fast wiggles at the driver's 100 samples per cycle
    f, eff, charged = bench.robot_measure(system, par, p, 4, np.random.default_rng(0), objective,
                                          eta=0.0, samples_per_cycle=1600)
    assert eff == pytest.approx(true_eff, rel=1e-3)
    assert f == pytest.approx(true_obj, rel=1e-3, abs=1e-4)
    assert charged == pytest.approx(4.0, abs=1e-3)  # the robot is charged what it ran


@pytest.mark.slow
def test_random_search_never_lowers_the_noiseless_incumbent(bench):
    task = {"n_links": 3, "seed": 5, "joints": (0, 1), "eta": 0.0, "alpha": _optim.ALPHA, "cycles": 2,
            "budget": 120, "sigma0": 0.05}
    out = bench.run_random(task)
    assert out["accepted"] >= 1
    system, par, _ = bench._setup(task)
    measured = [bench.robot_measure(system, par, x, 2, np.random.default_rng(0), StraightEfficiency(), eta=0.0)[0]
                for x in out["params"]]
    assert np.all(np.diff(measured) >= -1e-12)
    assert np.all(out["accepted_measurement"] > out["measured"][:-1])
    assert np.all(np.diff(out["cycles"]) >= 0) and out["cycles"][-1] >= task["budget"]


@pytest.mark.slow
def test_cma_baseline_smoke(bench):
    pytest.importorskip("cma")
    task = {"n_links": 3, "seed": 1, "joints": (0, 1), "eta": _optim.ETA, "alpha": _optim.ALPHA, "cycles": 3,
            "budget": 100, "sigma0": 0.05}
    out = bench.run_cma(task)
    assert out["params"].shape == (out["cycles"].size, 66)
    assert np.all(np.diff(out["cycles"]) > 0) and out["cycles"][-1] >= 100
    np.testing.assert_array_equal(out["params"][0], bench._setup(task)[2])  # starts at the reciprocal gait


def test_cycles_to_reach_and_step_values(bench):
    cycles, frac = np.array([0.0, 30.0, 60.0]), np.array([0.0, 0.5, 0.95])
    assert bench.cycles_to_reach(cycles, frac, 0.9) == 60.0
    assert bench.cycles_to_reach(cycles, frac, 0.96) is None
    v = bench.step_values(cycles, frac, [10, 30, 59.9, 60.02, 100])
    np.testing.assert_allclose(v[:4], [0.0, 0.5, 0.5, 0.95])
    assert np.isnan(v[4])


# -- the servo test plant, its oracle and the new methods (issue 12) --------------------------------

from geogait.data.measure import per_cycle_motion  # noqa: E402
from geogait.optimize.oracle import (optimize_oracle, optimize_servo_oracle, servo_cycle_motion,  # noqa: E402
                            servo_true_objective, true_objective)
from geogait.optimize.parametrize import EllipseBumps  # noqa: E402
from geogait.systems import KinematicPlant, ServoPlant, cycle_motion  # noqa: E402
from geogait.systems.plants import PlantError, servo_periodic_steady_state  # noqa: E402

PERIOD = 2 * np.pi


def _servo_command(n=100):
    """A 3-link gait fast enough for the servo's rate limit, commanded at n samples per cycle."""
    system, par = PurcellSwimmer(3), _optim.parametrization_for(3)
    p = par.pack(a=[1.7, 1.5], phase=[0.0, 1.3], u=0.05 * np.random.default_rng(3).standard_normal((2, 30)))
    phi = 2 * np.pi * np.arange(n) / n
    return system, par, p, par.shapes(p, phi)


@pytest.mark.slow
def test_servo_steady_state_is_what_the_servo_plant_settles_into(bench):
    """Repeating one commanded cycle through ServoPlant.executed converges to the steady state, rate limit binding."""
    system, par, p, u = _servo_command()
    servo = bench.make_servo(system)
    frac = bench.servo_limit_fraction(servo, par, p)
    assert np.all(frac > 0.05) and np.all(frac < 0.95)  # the limit binds on part of the cycle, not all of it
    ys = servo_periodic_steady_state(servo, u, PERIOD)
    N = u.shape[0]
    t = np.arange(8 * N + 1) * PERIOD / N
    ye = servo.executed(t, np.concatenate([np.tile(u, (8, 1)), u[:1]]))
    np.testing.assert_allclose(ye[7 * N:8 * N], ys, atol=1e-9)
    assert np.max(np.abs(ys - u)) > 0.2  # the servo lags: the executed gait is not the commanded one
    # each interval is solved exactly, so sampling it more finely changes nothing at the samples
    np.testing.assert_allclose(servo_periodic_steady_state(servo, u, PERIOD, substeps=3)[::3], ys, atol=1e-12)
    # a batch of gaits is solved together, each as on its own
    both = servo_periodic_steady_state(servo, np.stack([u, 0.5 * u]), PERIOD)
    np.testing.assert_allclose(both[0], ys, atol=1e-12)
    np.testing.assert_allclose(both[1], servo_periodic_steady_state(servo, 0.5 * u, PERIOD), atol=1e-12)
    with pytest.raises(PlantError, match="commanded_cycle"):
        servo_periodic_steady_state(servo, u[:, :1], PERIOD)


def test_servo_cycle_motion_matches_a_noiseless_robot_run_through_the_plant(bench):
    """Net motion of the executed steady state = the last cycle of the servo plant driven by simulate's chords."""
    system, par, p, u = _servo_command()
    servo = bench.make_servo(system)
    N = u.shape[0]
    t = np.arange(6 * N + 1) * PERIOD / N
    record = servo.run(t, np.concatenate([np.tile(u, (6, 1)), u[:1]])).trajectory()
    net, _ = per_cycle_motion(record.t, record.g, record.cost_rate, 2 * np.pi * np.arange(t.size) / N + 1e-9)
    motion = servo_cycle_motion(servo, par, p, substeps=1)
    np.testing.assert_allclose(net[-1], motion.net, atol=1e-10)
    assert abs(net[-1][0]) > 0.01  # it swims
    kinematic = cycle_motion(system, u)  # the commanded gait, executed exactly, goes elsewhere
    assert abs(kinematic.net[0] - motion.net[0]) > 1e-3


@pytest.mark.slow
def test_servo_oracle_with_an_ideal_servo_is_the_kinematic_oracle():
    """An instantaneous, unlimited servo executes the set-points: its oracle is the plain oracle, step for step."""
    system, par = PurcellSwimmer(3), EllipseBumps(2, 0)
    ideal = ServoPlant(KinematicPlant(system), time_constant=1e-9)
    p0 = par.reciprocal((0, 1), 1.0)
    starts = np.stack([p0, par.pack(a=[0.8, 0.8], phase=[0.0, 1.0])])
    f_servo = servo_true_objective(ideal, par, straight=True, samples_per_cycle=64, substeps=1)
    f_kin = true_objective(system, par, n_phases=64)
    np.testing.assert_allclose(servo_true_objective(ideal, par, samples_per_cycle=64, substeps=1)(starts),
                               f_kin(starts), rtol=1e-10)
    a = optimize_servo_oracle(ideal, par, starts, maxiter=15, straight=True, samples_per_cycle=64, substeps=1)
    b = optimize_oracle(system, par, starts, maxiter=15, straight=True, n_phases=64)
    np.testing.assert_allclose(a.x, b.x, atol=1e-8)
    assert a.objective_value == pytest.approx(b.objective_value, rel=1e-9)
    assert a.fun > float(f_servo(p0[None])[0]) + 0.01  # and it climbed from the reciprocal (zero) start


@pytest.mark.slow
def test_servo_oracle_improves_on_the_executed_objective(bench):
    system, par = PurcellSwimmer(3), EllipseBumps(2, 0)
    servo = bench.make_servo(system)
    p0 = par.pack(a=[0.9, 0.9], phase=[0.0, 1.2])
    f = servo_true_objective(servo, par, straight=True)
    res = optimize_servo_oracle(servo, par, p0, maxiter=10, straight=True)
    assert res.fun >= float(f(p0[None])[0]) + 1e-3
    assert res.fun == pytest.approx(float(f(res.x[None])[0]), rel=1e-12)
    motion = servo_cycle_motion(servo, par, res.x)
    assert res.objective_value == pytest.approx(float(motion.net[0] / motion.length), rel=1e-12)


def test_ellipse_parameters_score_as_their_30_bump_embedding(bench):
    """cma-es-ellipse is scored in its own parametrization: the same gait as its zero-bump embedding."""
    ell, full = _optim.parametrization_for(3, 0), _optim.parametrization_for(3)
    q = ell.pack(c=[0.1, -0.2], a=[0.9, 0.7], phase=[0.0, 1.3])
    p = bench.convert_params(q, ell, full)
    assert p.size == 66 and not np.any(full.unpack(p)[3])
    for plant in ("kinematic", "servo"):
        a = bench.score_gaits({"n_links": 3, "plant": plant}, ell, q[None])
        b = bench.score_gaits({"n_links": 3, "plant": plant}, full, p[None])
        np.testing.assert_allclose(a["efficiency"], b["efficiency"], rtol=1e-12)
    s = bench.score_gaits({"n_links": 3, "plant": "servo"}, full, p[None])
    k = bench.score_gaits({"n_links": 3, "plant": "kinematic"}, full, p[None])
    assert abs(s["efficiency"][0] - k["efficiency"][0]) > 1e-3  # the servo plant scores the executed gait


def test_variant_option_parsing(bench):
    args = bench.parse_args(["--variant", 'ell={"n_bumps": 0, "cycles": 10, "momentum": 0.0}', "--links", "3"])
    assert args.variants == {"ell": {"n_bumps": 0, "cycles": 10, "momentum": 0.0}}
    rows = {name: (family, fields) for name, family, fields in bench.geogait_rows(
        {"geogait_cycles": [30.0], "methods": ["geogait", "thesis"], "variants": args.variants})}
    assert rows["ell"] == ("geogait", {"cycles": 10, "n_bumps": 0, "options": {"momentum": 0.0}})
    from geogait.optimize.optimizer import THESIS_RULE
    assert rows["thesis"] == ("baseline", {"cycles": 30.0, "n_bumps": 30, "options": dict(THESIS_RULE)})
    for bad in ('x={"no_such_option": 1}', 'x=[1]', 'x={"cycles": 3}', "geogait={}", "x"):
        with pytest.raises(SystemExit):
            bench.parse_args(["--variant", bad])


def test_ratio_bounds(bench):
    assert bench.ratio(300.0, 100.0, 900, 900)["ratio"] == pytest.approx(3.0)
    assert bench.ratio(None, 100.0, 1800, 900)["lower_bound"] == pytest.approx(18.0)  # baseline never got there
    assert bench.ratio(300.0, None, 1800, 900)["upper_bound"] == pytest.approx(1 / 3)  # geogait never got there
    assert bench.ratio(None, None, 1800, 900)["ratio"] is None
    assert bench.ratio(0.0, 0.0, 1800, 900)["note"] == "reached at the start"  # no 0 / 0


@pytest.mark.slow
def test_tiny_servo_run_of_every_new_path(bench, tmp_path, monkeypatch):
    """geogait, thesis, a variant and cma-es-ellipse behind the servo from the reference start, end to end."""
    pytest.importorskip("cma")
    import sys
    import types

    saved = {}

    def save(name, results):
        saved[name] = results
        return tmp_path / f"{name}.json"

    monkeypatch.setitem(sys.modules, "_results", types.SimpleNamespace(save=save))
    monkeypatch.setattr(bench, "plot", lambda *a, **k: None)
    system, par, p = _gait_3link()
    # stand-in oracles (the real ones take minutes): the reference stroke is the test gait
    import json
    (tmp_path / "oracle_straight_3link_30bumps.json").write_text(json.dumps({"efficiency": 0.1, "params": p.tolist()}))
    servo = bench.make_servo(system)
    executed = servo_cycle_motion(servo, par, p)
    (tmp_path / "oracle_straight_servo_3link_30bumps.json").write_text(json.dumps(
        {"efficiency": 0.1, "params": p.tolist(), "servo": bench._jsonable(bench.servo_config(3))}))
    summary = bench.main(["--links", "3", "--seeds", "1", "--methods", "geogait", "thesis", "cma-es-ellipse",
                          "--variant", 'ell={"n_bumps": 0, "cycles": 10}', "--plant", "servo", "--start", "reference",
                          "--geogait-budget", "20", "--geogait-cycles", "10", "--baseline-budget", "40",
                          "--oracle-dir", str(tmp_path)])
    assert "sample_efficiency_servo_reference" in saved
    methods = summary["swimmers"]["3"]["methods"]
    assert set(methods) == {"geogait", "thesis", "ell", "cma-es-ellipse"}
    start = float(StraightEfficiency()(executed.net, executed.length))
    for m in ("geogait", "thesis"):  # the reference start, scored on the executed gait
        assert methods[m]["start_true_straight_objective"][0] == pytest.approx(start, rel=1e-9)
        assert methods[m]["n_params"] == 66 and min(methods[m]["budget_cycles"]) >= 19.9
    assert methods["ell"]["n_params"] == 6 and methods["cma-es-ellipse"]["n_params"] == 6
    assert methods["cma-es-ellipse"]["popsize"] == 9  # pycma's default for 6 parameters: 4 + floor(3 ln 6)
    # the ellipse methods start from the reference stroke's best ellipse, which is not the stroke itself
    assert methods["ell"]["start_true_straight_objective"][0] != pytest.approx(start, rel=1e-3)
    table = summary["swimmers"]["3"]["ratios"]
    assert table["best_geogait"] in ("geogait", "ell") and set(table["vs"]) == {"geogait", "ell"}
    assert set(table["vs"]["geogait"]) == {"thesis", "cma-es-ellipse"}
    targets = [t for t in summary["targets"] if t["target"].startswith("never ends worse")]
    assert {t["method"].split()[0] for t in targets} == {"geogait", "ell"}
    for t in targets:
        row = methods[t["method"].split()[0]]
        ok = row["final_true_straight_objective"][0] >= row["start_true_straight_objective"][0]
        assert t["status"] == ("PASS" if ok else "MISS")


@pytest.mark.slow
def test_free_lead_in_lets_the_servo_settle_before_a_measurement(bench):
    """After the lead-in a short noiseless measurement reads the executed steady state; without it, the transient."""
    system, par, p, _ = _servo_command()
    servo = bench.make_servo(system)
    motion = servo_cycle_motion(servo, par, p)
    steady = float(motion.net[0] / motion.length)
    rng = np.random.default_rng(0)
    f2, eff2, charged = bench.robot_measure(system, par, p, 3, rng, StraightEfficiency(), eta=0.0, plant=servo,
                                            settle=bench.SERVO_SETTLE_CYCLES)
    # within the robot's 100-samples-per-cycle cost quadrature (0.4 % here) of the steady state
    assert eff2 == pytest.approx(steady, rel=1e-2)
    assert f2 == pytest.approx(float(StraightEfficiency()(motion.net, motion.length)), abs=3e-3)
    assert charged == pytest.approx(3.0, abs=0.02)  # the lead-in is not charged
    _, eff4, _ = bench.robot_measure(system, par, p, 3, rng, StraightEfficiency(), eta=0.0, plant=servo, settle=4)
    assert eff4 == pytest.approx(eff2, rel=1e-5)  # settled: a longer lead-in changes nothing
    _, eff0, _ = bench.robot_measure(system, par, p, 3, rng, StraightEfficiency(), eta=0.0, plant=servo)
    assert abs(eff0 - steady) > 0.1 * steady  # without it, the start-up transient is a third of the data
    # the optimizer's trials get the same lead-in, cut from what it sees, and are charged what is left
    from geogait.sources.runners import SimulatedTrialSource
    source = bench.ChargingSource(SimulatedTrialSource(servo, eta=0.0), settle=2)
    tr = source.run(par.gait(p), 7, np.random.default_rng(1))
    assert tr.t[0] == pytest.approx(2 * source.period) and source.charged == [pytest.approx(7.0)]
    assert tr.commanded is not None and tr.commanded.shape == tr.r.shape
