"""Quick sizes of the geometry reproductions (issue 13): the figures' numbers, not only that they run."""

import json

import numpy as np
import pytest

from geogait.experiments import run_experiment

pytestmark = pytest.mark.slow


def test_geometry3link_quick(tmp_path):
    f = run_experiment("geometry3link", "quick", out_dir=tmp_path)
    assert abs(f["extremal_displacement_ratio"] - 1) < 0.02
    assert f["stroke_efficiency_ratio"] >= 0.99
    err = f["curvature_integral_rel_error"]
    assert err["minimum_perturbation"] < 0.05 < err["body"]
    assert f["data_curvature_min_fraction"] >= 0.9
    on_disk = json.loads((tmp_path / "geometry3link.json").read_text())
    assert np.isclose(on_disk["stroke_efficiency"], f["stroke_efficiency"])
    assert (tmp_path / "geometry3link.png").stat().st_size > 20_000


def test_fig3_3_quick(tmp_path):
    f = run_experiment("fig3_3", "quick", out_dir=tmp_path)
    net, back = np.array(f["net_clockwise"]), np.array(f["net_counter_clockwise"])
    # a gait run backwards along the same path is the inverse motion (no rotation: the negated translation)
    assert np.allclose(back, -net, atol=1e-12)
    assert np.all(np.diff(np.hypot(net[:, 0], net[:, 1])) > 0)  # bigger discs move further
    assert not f["clockwise_turns_positive"]  # eq. 3.3 as printed: no net rotation (tests/test_geometry.py)


@pytest.mark.slow
def test_fig4_4_quick(tmp_path):
    f = run_experiment("fig4_4", "quick", out_dir=tmp_path)
    for comp in ("x", "y"):
        g = f["gaits"][comp]
        assert np.isclose(g["enclosed_dA"], g["body_velocity_integral"], rtol=2e-3)  # Stokes' theorem
        assert abs(g["vertices_l1_radius"] - np.pi) < 0.05  # diamonds
        sweep = g["sweep"]
        assert sweep["failed_trials"] == 0 and len(sweep["delta"]["mean"]) == len(f["epsilon"])
        # epsilon = 1e-3: the Stokes regime, where both models predict the extremal gait's body velocity well
        assert min(sweep["gamma_s"]["mean"][0][:2]) > 0.7 and min(sweep["gamma_p"]["mean"][0][:2]) > 0.7
