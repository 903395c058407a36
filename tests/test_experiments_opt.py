"""Quick sizes of the optimisation reproductions (Figs. 2.7–2.9, the 3-link sanity case)."""

import json

import numpy as np
import pytest

from geogait.experiments import run_experiment

pytestmark = pytest.mark.slow  # minutes: whole optimisation runs


def _png(path):
    data = path.read_bytes()
    return data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_opt3link_quick(tmp_path):
    f = run_experiment("opt3link", "quick", out_dir=tmp_path)
    assert _png(tmp_path / "opt3link.png")
    saved = json.loads((tmp_path / "opt3link.json").read_text())
    eff = np.array(saved["mean_efficiency_per_iteration"])
    assert abs(eff[0]) < 1e-9 and eff[-1] > 0.05  # from a reciprocal stroke to real swimming
    # the (straight-swimming) oracle goes straight
    assert abs(saved["oracle_net"][2]) < 0.05 and saved["oracle_efficiency"] > 0.05
    # resumable: a second call reuses the cached runs and gives the same figures
    again = run_experiment("opt3link", "quick", out_dir=tmp_path)
    np.testing.assert_array_equal(again["final_efficiency"]["all"], f["final_efficiency"]["all"])


def test_fig2_7_fig2_8_fig2_9_quick(tmp_path):
    f7 = run_experiment("fig2_7", "quick", out_dir=tmp_path)
    assert _png(tmp_path / "fig2_7.png")
    assert f7["runs"] == 2 and len(f7["final_efficiency_per_initial_gait"]) == 2
    assert all(e > 0.01 for e in f7["final_efficiency"]["all"])  # both reciprocal starts learned to swim
    f8 = run_experiment("fig2_8", "quick", out_dir=tmp_path)
    assert _png(tmp_path / "fig2_8.png")
    assert 0 < f8["final_pc_variance_fraction"] <= 1
    f9 = run_experiment("fig2_9", "quick", out_dir=tmp_path)
    assert _png(tmp_path / "fig2_9.png")
    steps = [f9["levels"][k]["mean_step_size"] for k in ("0.5", "2.0")]
    assert steps[0] > 0 and steps[1] > 0


def test_cached_run_is_reused_only_for_the_same_task_and_optimizer(tmp_path, monkeypatch):
    from geogait.experiments import _optim

    task = {"n_links": 3, "joints": (0, 1), "seed": 2, "eta_mult": 1.0, "iterations": 1, "cycles": 10,
            "n_bumps": 4, "cache": str(tmp_path / "run.json")}
    first = _optim.run_once(task)
    assert _optim.run_once(task)["true_efficiency"] == first["true_efficiency"]  # read back from the cache
    with pytest.raises(ValueError, match="holds a run"):
        _optim.run_once({**task, "seed": 3})
    # a cache written under other optimizer defaults (an older geogait) is not silently reused
    monkeypatch.setattr(_optim, "_optimizer_defaults", lambda: {"momentum": 0.0})
    with pytest.raises(ValueError, match="optimizer's defaults"):
        _optim.run_once(task)
