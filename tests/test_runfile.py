"""run.json: the options an ``optimize --resume`` must repeat, compared as one option bag (issue 26, item 4)."""

import json

import pytest

from geogait.cli.runfile import NOT_RECORDED, RUN_FORMAT, RUN_KEYS, RunConfig, _check_run_config
from geogait.errors import InputError

SINGLE = dict(system="purcell", links=3, eta=0.025, alpha=0.05, objective="straight", start="reciprocal",
              bumps=30, cycles=10, seed=0)


def _run_file(tmp_path, config):
    path = tmp_path / "run.json"
    path.write_text(json.dumps({"format": RUN_FORMAT, "version": 1, "command": "optimize", "config": config}))
    return path


def test_a_single_gait_run_writes_the_keys_it_wrote_before():
    config = RunConfig(**SINGLE)
    assert tuple(config.to_json()) == RUN_KEYS
    coverage = RunConfig(**dict(SINGLE, objective="coverage"), gaits=3, goals="grid", words=2, locked_iterations=0)
    assert set(coverage.to_json()) == set(RUN_KEYS) | {"gaits", "goals", "words", "locked_iterations"}
    assert RunConfig.from_dict(coverage.to_dict()) == coverage


def test_resume_accepts_the_same_options_and_names_every_difference(tmp_path):
    mine = RunConfig(**SINGLE)
    _check_run_config(_run_file(tmp_path, mine.to_json()), mine)  # the same run: no complaint
    other = dict(mine.to_json(), cycles=20, eta=0.5)
    with pytest.raises(InputError) as info:
        _check_run_config(_run_file(tmp_path, other), mine)
    message = str(info.value)
    assert "--eta 0.5 (checkpoint) vs 0.025 (now)" in message and "--cycles 20 (checkpoint) vs 10 (now)" in message
    assert "--seed" not in message


def test_an_option_the_file_did_not_record_is_named_as_such(tmp_path):
    mine = RunConfig(**SINGLE)
    older = {k: v for k, v in mine.to_json().items() if k != "bumps"}
    assert mine.recorded(older).bumps == NOT_RECORDED
    with pytest.raises(InputError, match=r"--bumps '\(not recorded\)' \(checkpoint\) vs 30 \(now\)"):
        _check_run_config(_run_file(tmp_path, older), mine)
    # entries a newer geogait wrote are not this run's options, and do not block it
    _check_run_config(_run_file(tmp_path, dict(mine.to_json(), newer_option=1)), mine)
