"""geogait.experiments.fig4_1: the SUDS model-accuracy study of thesis Fig. 4.1."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from geogait.experiments import EXPERIMENTS
from geogait.experiments import fig4_1
from geogait.experiments._common import _to_jsonable
from geogait.models import n_unknowns
from geogait.sources.runners import SimulatedTrialSource
from geogait.systems.suds import SUDS_SYSTEMS


def _gammas(obj, path=""):
    """Every number under a key containing 'gamma' in a JSON tree: [(path, value)]."""
    found = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            sub = f"{path}/{k}"
            if "gamma" in k:
                found += [(sub, x) for x in _numbers(v)]
            else:
                found += _gammas(v, sub)
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            found += _gammas(v, f"{path}[{i}]")
    return found


def _numbers(obj):
    if isinstance(obj, dict):
        return [x for v in obj.values() for x in _numbers(v)]
    if isinstance(obj, list):
        return [x for v in obj for x in _numbers(v)]
    return [obj] if isinstance(obj, (int, float)) and not isinstance(obj, bool) or obj is None else []


def test_registered():
    assert EXPERIMENTS["fig4_1"] == "geogait.experiments.fig4_1"
    assert fig4_1.DRIVER["period"] == 2.0 and fig4_1.SIZES["full"]["cycles"] == 50


def test_trial_is_what_the_simulated_trial_source_records():
    case = SUDS_SYSTEMS["linear-passive"]()
    trial = fig4_1.simulate_case(case, 3, np.random.default_rng(7))
    traj = SimulatedTrialSource(case.plant, **fig4_1.DRIVER).run(case.actuated_gait, 3, np.random.default_rng(7))
    np.testing.assert_array_equal(trial.trajectory.r, traj.r)
    np.testing.assert_array_equal(trial.trajectory.g, traj.g)
    np.testing.assert_array_equal(trial.trajectory.actuated_mask, traj.actuated_mask)
    assert trial.n_train == 200  # 70 % of 3 cycles, whole cycles, 100 samples each
    # the record's exact velocities sit beside the differentiated ones
    assert trial.record.rdot.shape == traj.rdot.shape


def test_comparison_designs_count_their_unknowns():
    case = SUDS_SYSTEMS["purcell9-passive"]()
    designs = fig4_1.comparison_designs(case.plant.shape_dim, case.plant.actuated)
    counts = [n_unknowns(blocks, 8) for blocks, _ in designs.values()]
    assert counts == [27, 11, 81, 153, 66]
    assert [uses for _, uses in designs.values()] == [False, False, True, True, False]


@pytest.mark.slow
def test_one_system_row_scores_the_suds_model_on_held_out_cycles():
    res = fig4_1.study_case("linear-passive", 12, np.random.default_rng(3))
    f = res["figures"]
    json.dumps(_to_jsonable(f))  # what write_outputs stores
    assert f["unknowns_per_output"] == 6 and f["train_cycles"] == 8 and f["held_out_cycles"] == 4
    assert f["outputs"] == ["v_x", "rdot[r1]"]
    for key in ("gamma", "gamma_measured", "gamma_library_defaults", "gamma_in_sample"):
        for out in ("body_velocity", "passive_rdot"):
            assert math.isfinite(f[key][out]["pooled"])
    assert f["gamma"]["body_velocity"]["pooled"] > 0.9 and f["gamma"]["passive_rdot"]["pooled"] > 0.9
    assert f["thesis_claim_gamma_at_least_0_5"] is True
    # the template misses far more than the SUDS model does
    err = f["errors"]
    assert np.all(np.array(err["suds_error_rms"]) < 0.1 * np.array(err["template_error_rms"]))
    assert res["plot"]["suds"].shape == res["plot"]["truth"].shape


@pytest.mark.slow
def test_quick_run_writes_png_and_json_with_finite_gammas(tmp_path):
    figures = fig4_1.run("quick", out_dir=tmp_path, seed=0)
    png, js = tmp_path / "fig4_1.png", tmp_path / "fig4_1.json"
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads(js.read_text())
    assert set(data["systems"]) == set(fig4_1.SYSTEMS) == set(figures["systems"])
    values = _gammas(data["systems"])
    assert len(values) > 50
    bad = [(p, v) for p, v in values if v is None or not math.isfinite(v)]
    assert not bad, bad
    for name, row in data["systems"].items():
        assert row["gamma"]["body_velocity"]["pooled"] > 0.5, name
        assert row["gamma"]["passive_rdot"]["pooled"] > 0.5, name
    table = data["systems"]["purcell9-passive"]["model_comparison"]
    assert [r["unknowns_per_output"] for r in table] == [27, 11, 81, 153, 66]
    assert all(math.isfinite(r["fit_time_s"]) and r["fit_time_s"] > 0 for r in table)
