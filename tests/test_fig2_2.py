"""Experiment fig2_2 (thesis Fig. 2.2): quick run writes a readable PNG and a JSON of its figures."""

import json

import numpy as np
import pytest

from geogait.experiments import run_experiment
from geogait.experiments.fig2_2 import hopf_true_phase, simulate_hopf


@pytest.mark.slow
def test_quick_run_writes_outputs(tmp_path):
    figures = run_experiment("fig2_2", "quick", out_dir=tmp_path, seed=3)
    png, js = tmp_path / "fig2_2.png", tmp_path / "fig2_2.json"
    assert png.exists() and js.exists()
    assert png.stat().st_size > 50_000  # six populated panels, not an empty canvas
    saved = json.loads(js.read_text())
    assert saved["seed"] == 3 and saved["size"] == "quick"
    assert saved["n_trajectories"] == 3 and saved["cycles_per_trajectory"] == 30
    assert saved["sigma"] == pytest.approx(0.1)
    assert saved["phase_rms_error_rad"] < 0.05
    assert saved["phase_rms_error_rad"] == pytest.approx(figures["phase_rms_error_rad"])
    assert -np.pi <= saved["phase_offset_rad"] <= np.pi
    assert saved["cycles_seen"] == pytest.approx(90, abs=1.5)
    assert saved["period_estimated_s"] == pytest.approx(1.0, rel=0.01)
    # estimated isochrons of the Hopf oscillator are radial (no systematic tilt)
    assert saved["isochron_rms_slope_rad_per_unit_radius"] < 0.15
    assert len(saved["isochron_slopes_rad_per_unit_radius"]) >= 10


def test_unknown_size_rejected(tmp_path):
    with pytest.raises(ValueError, match="size must be one of"):
        run_experiment("fig2_2", "huge", out_dir=tmp_path)


def test_hopf_simulator_converges_to_unit_cycle():
    t, Z = simulate_hopf(2, 10, np.random.default_rng(0), sigma=0.0, z0=[0.3, 1.7j])
    assert Z.shape == (1001, 2) and t[1] == pytest.approx(0.01)
    np.testing.assert_allclose(np.abs(Z[-100:]), 1.0, atol=1e-3)
    # noise-free: the true phase advances at omega = 2 pi rad/s exactly
    phase = hopf_true_phase(Z)
    np.testing.assert_allclose(np.diff(phase, axis=0), 2 * np.pi * 0.01, atol=1e-9)
