"""Checks of the sample-efficiency benchmark's scoring path (benchmarks/sample_efficiency.py), not of its figures."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from geogait.experiments import _optim
from geogait.objectives import StraightEfficiency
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
