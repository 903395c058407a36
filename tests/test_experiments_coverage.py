"""The Chapter III reproductions at their quick sizes (issue 14): fig3_6, fig3_7 and tree_branch."""

import json

import numpy as np
import pytest

from geogait.experiments import run_experiment

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("coverage")
    return out, run_experiment("fig3_6", "quick", out_dir=out)


def test_fig3_6_quick_scallop_after_locking_and_planner(study):
    out, res = study
    assert (out / "fig3_6.png").stat().st_size > 10_000
    saved = json.loads((out / "fig3_6.json").read_text())
    two = next(r for r in saved["table"] if r["joints"] == 2)
    # the sines are reciprocal (no motion), and with one joint left after locking nothing moves again
    assert two["h_start"] == pytest.approx(two["h_none"], abs=1e-6)
    assert saved["checks"]["two_joint_scallop_after_locking"] is True
    for row in saved["table"]:
        assert min(row["mean_h"][:3]) < row["h_none"] - 0.05  # three iterations already cover better
    p = saved["planner"]
    assert p["reached_below_h4"] == p["n_goals"] and max(p["errors"]) < p["library_h4"]


def test_fig3_7_quick_locked_state_is_the_locked_robot_running_the_library(tmp_path):
    """The 'joint locked' horizon: the best pre-locking gaits, joint removed, on the locked robot (recomputed)."""
    from geogait.coverage.study import library_parametrization, true_library_nets
    from geogait.optimize.parametrize import drop_joint
    from geogait.systems import LockedJointSystem, PurcellSwimmer

    res = run_experiment("fig3_7", "quick", out_dir=tmp_path)
    cache = json.loads(next((tmp_path / "fig3_7_quick_runs").glob("5link_*.json")).read_text())
    base = library_parametrization(4).base
    joint = cache["locked_joint"]
    reduced, q_full, value = drop_joint(base, np.asarray(cache["params_before"]), joint)
    locked = LockedJointSystem(PurcellSwimmer(5), joint, value)
    par = library_parametrization(3)
    nets = true_library_nets(locked, par, par.restrict(q_full))
    np.testing.assert_allclose(res["runs"][0]["nets_locked"], nets, atol=1e-12)
    assert (tmp_path / "fig3_7.png").exists()


def test_tree_branch_quick_forward_gait_moves_and_coverage_improves(tmp_path):
    res = run_experiment("tree_branch", "quick", out_dir=tmp_path)
    f = res["forward"]
    assert np.allclose(f["start"], 0, atol=1e-12)  # one joint's sine: the scallop theorem
    assert all(b > 0.01 for b in f["best"])
    c = res["coverage"]
    assert c["improved"] == c["n"] and all(b < s for s, b in zip(c["h_start"], c["h_best"]))
