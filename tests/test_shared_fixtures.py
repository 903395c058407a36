"""The shared fixtures of tests/conftest.py are what the modules used to build, and each test gets its own copy."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import CHECKPOINT_SEED, RUN_ARGS, checkpoint_optimizer, swimmer_trial_fresh


def test_the_shared_trial_is_the_simulated_one_and_a_private_copy(swimmer_trial, _swimmer_trial_once):
    fresh = swimmer_trial_fresh()
    for name in ("t", "r", "g", "cost_rate", "rdot", "body_velocity"):
        np.testing.assert_array_equal(getattr(swimmer_trial, name), getattr(fresh, name), err_msg=name)
    assert swimmer_trial.r is not _swimmer_trial_once.r
    swimmer_trial.r[0, 0] += 1.0  # a test that changes its copy ...
    assert _swimmer_trial_once.r[0, 0] == fresh.r[0, 0]  # ... leaves the shared one alone


@pytest.mark.slow
def test_the_shared_fit_is_fit_models_of_the_trial_and_its_file_reloads_it(swimmer_fit, swimmer_model_file):
    from geogait.models.fitting import fit_models
    from geogait.models.modelfile import load_models

    trial = swimmer_trial_fresh()
    fresh = fit_models(trial)
    np.testing.assert_array_equal(swimmer_fit.phase, fresh.phase)
    predicted = swimmer_fit.connection.predict(swimmer_fit.phase, trial.r, trial.rdot)
    np.testing.assert_array_equal(predicted, fresh.connection.predict(fresh.phase, trial.r, trial.rdot))
    loaded = load_models(swimmer_model_file)
    np.testing.assert_allclose(loaded.connection.predict(fresh.phase, trial.r, trial.rdot), predicted,
                               rtol=0, atol=1e-12)


def test_the_shared_csv_is_what_geogait_simulate_writes(simulated_csv, _simulated_csv_once, tmp_path):
    from conftest import CSV_ARGS

    from geogait.cli.app import main

    again = tmp_path / "again.csv"
    assert main([*CSV_ARGS, "--out", str(again)]) == 0
    assert simulated_csv.read_bytes() == again.read_bytes()
    assert simulated_csv != _simulated_csv_once and simulated_csv.parent == tmp_path


@pytest.mark.slow
def test_the_shared_run_is_a_finished_one_iteration_run_in_a_private_folder(cli_optimize_run, tmp_path,
                                                                             _cli_optimize_run_once):
    assert cli_optimize_run.folder.parent == tmp_path and cli_optimize_run.argv == RUN_ARGS
    config = json.loads((cli_optimize_run.folder / "run.json").read_text())["config"]
    assert (config["cycles"], config["bumps"], config["seed"]) == (8, 4, 0)
    ck = json.loads((cli_optimize_run.folder / "checkpoint.json").read_text())
    assert len(ck["history"]["records"]) == 1
    (cli_optimize_run.folder / "checkpoint.json").write_text("{}")
    assert json.loads((_cli_optimize_run_once / "checkpoint.json").read_text()) == ck


@pytest.mark.slow
def test_the_shared_checkpoint_is_the_one_a_fresh_run_writes(optimizer_checkpoint, tmp_path):
    path, payload = optimizer_checkpoint
    opt, _, start = checkpoint_optimizer(tmp_path / "fresh.json")
    opt.run(start, seed=CHECKPOINT_SEED)
    fresh = json.loads((tmp_path / "fresh.json").read_text())

    def timeless(node):
        if isinstance(node, dict):
            return {k: timeless(v) for k, v in node.items() if k != "wall_time_s"}
        return [timeless(v) for v in node] if isinstance(node, list) else node

    assert path.parent == tmp_path
    assert timeless(payload) == timeless(fresh)
