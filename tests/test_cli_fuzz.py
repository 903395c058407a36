"""Fuzzing the user's loop: mutated trial CSVs through `geogait fit` and `geogait propose` (issue 11).

Whatever the file holds, each command ends with a documented exit code (0 ok, 1 could not fit,
2 bad input), never lets an exception escape to a traceback, never reports an "internal error"
(the CLI's catch-all for an unexpected exception, also exit 1, so the exit code alone cannot tell a
bug from a clean "could not fit"), and writes no NaN. Hypothesis draws
the mutations (tests/csv_mutations.py); `benchmarks/fuzz_cli.py` runs thousands of them.
"""

import tempfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from csv_mutations import MUTATIONS, mutate, run_cli_case
from geogait.cli.app import main


@pytest.fixture(scope="module")
def base_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz") / "base.csv"
    assert main(["simulate", "--links", "3", "--cycles", "12", "--out", str(path), "--quiet"]) == 0
    return path.read_text()


def _check(base, seed, n=None):
    text, names = mutate(base, np.random.default_rng(seed), n)
    with tempfile.TemporaryDirectory() as d:
        res = run_cli_case(text, d)
    for cmd, r in res.items():
        context = f"{cmd} after {names} (seed {seed}): {r}"
        _assert_clean(r, context)


def _assert_clean(r, context):
    assert r["escaped"] is None and not r["traceback"], context
    assert r["exit"] in (0, 1, 2), context
    assert not r["internal"] and "internal error" not in r["stderr"], context  # exit 1 is not enough
    assert not r["nonfinite"], context


@pytest.mark.slow
def test_an_internal_error_is_not_a_clean_exit(base_csv, monkeypatch):
    """The fuzz check tells the catch-all "internal error" (exit 1) from a clean exit 1: an unexpected
    exception inside a command is flagged, even when stderr is longer than the 300 characters kept."""
    import geogait.cli.app as cli

    def broken(args):
        raise KeyError("x" * 1000)  # an unexpected exception, with a long message

    monkeypatch.setattr(cli.fit, "cmd_fit", broken)
    with tempfile.TemporaryDirectory() as d:
        res = run_cli_case(base_csv, d)
    assert res["fit"]["exit"] == 1 and res["fit"]["internal"], res["fit"]
    assert "internal error" not in res["fit"]["stderr"]  # beyond the last 300 characters: the flag is needed
    with pytest.raises(AssertionError):
        _assert_clean(res["fit"], "fit")
    _assert_clean(res["propose"], "propose")


@pytest.mark.slow
def test_the_clean_file_fits_and_proposes(base_csv):
    with tempfile.TemporaryDirectory() as d:
        res = run_cli_case(base_csv, d)
    assert res["fit"]["exit"] == 0 and res["propose"]["exit"] == 0, res


@pytest.mark.fuzz
@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(MUTATIONS))
def test_every_mutation_alone(base_csv, name):
    text = MUTATIONS[name](base_csv, np.random.default_rng(0))
    with tempfile.TemporaryDirectory() as d:
        res = run_cli_case(text, d)
    for cmd, r in res.items():
        _assert_clean(r, (name, cmd, r))


@pytest.mark.fuzz
@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**32 - 1))
@pytest.mark.slow
def test_mutated_files_end_cleanly(base_csv, seed):
    _check(base_csv, seed)


@pytest.mark.fuzz
@pytest.mark.slow
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**32 - 1))
def test_many_mutated_files_end_cleanly(base_csv, seed):
    _check(base_csv, seed)
