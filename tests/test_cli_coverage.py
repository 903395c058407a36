"""`geogait optimize --objective coverage` and `geogait plan` (issue 14): outputs, resume, bad input."""

import json

import numpy as np
import pytest

from geogait.cli.app import main
from geogait.coverage import CoverageObjective, grid_goals
from geogait.lie.groups import SE2


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    out = tmp_path_factory.mktemp("lib") / "lib"
    assert main(["optimize", "--objective", "coverage", "--links", "4", "--iterations", "3",
                 "--locked-iterations", "1", "--cycles", "12", "--seed", "2", "--out", str(out), "--quiet"]) == 0
    return out


@pytest.mark.slow
def test_coverage_run_writes_a_library_the_planner_reads(library, capsys):
    summary = json.loads((library / "optimize.json").read_text())
    lib = json.loads((library / "library.json").read_text())
    assert len(summary["h_true"]) == 4 and summary["locked_joint"] in (0, 1, 2)
    nets = np.asarray(lib["true_nets"])
    h = CoverageObjective(grid_goals().goals, n_gaits=3, k=4).cost(nets)
    assert h == pytest.approx(summary["h_best_true"][-1], abs=1e-12)  # the file's library is the one scored
    assert lib["parametrization"]["base"]["shape_dim"] == 2  # a joint locked: two left
    plan_file = library / "plan.json"
    assert main(["plan", str(library / "library.json"), "--goal", "0.05", "-0.02", "0.1", "--out",
                 str(plan_file)]) == 0
    plan = json.loads(plan_file.read_text())
    g = np.zeros(3)  # recompose the letters from the library's measured nets
    letters = np.concatenate([np.asarray(lib["nets"]), SE2.inverse(np.asarray(lib["nets"]))])
    for a in plan["letters"]:
        g = SE2.compose(g, letters[a])
    np.testing.assert_allclose(g, plan["reached"], atol=1e-12)
    assert plan["error"] == pytest.approx(float(SE2.distance(np.array([0.05, -0.02, 0.1]), g)), abs=1e-12)
    assert "pose error" in capsys.readouterr().out


@pytest.mark.slow
def test_coverage_resume_refuses_another_configuration(library, capsys):
    argv = ["optimize", "--objective", "coverage", "--links", "4", "--iterations", "3", "--locked-iterations", "1",
            "--cycles", "12", "--seed", "2", "--out", str(library), "--quiet"]
    assert main(argv) == 2  # exists: needs --resume
    assert main(argv + ["--resume", "--gaits", "2"]) == 2
    assert "--gaits" in capsys.readouterr().err
    assert main(argv + ["--resume"]) == 0  # the same run, finished: nothing new


@pytest.mark.parametrize("extra, match", [
    (["--gaits", "0"], "--gaits"), (["--words", "9"], "--words"), (["--gaits", "8", "--words", "6"], "words per goal"),
    (["--bumps", "20"], "--bumps"), (["--start", "gait.json"], "--start"), (["--goals", "nowhere"], "--goals"),
    (["--locked-iterations", "-1"], "--locked-iterations")])
def test_coverage_bad_options_exit_2(tmp_path, capsys, extra, match):
    argv = ["optimize", "--objective", "coverage", "--iterations", "1", "--out", str(tmp_path / "x"), "--quiet"]
    assert main(argv + extra) == 2
    assert match in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_goal_file_is_data_and_checked(tmp_path, capsys):
    bad = tmp_path / "goals.json"
    bad.write_text(json.dumps({"goals": [[0, 0, 1], [1, 2]], "weights": [1, 1]}))
    argv = ["optimize", "--objective", "coverage", "--iterations", "1", "--out", str(tmp_path / "x"), "--quiet",
            "--goals", str(bad)]
    assert main(argv) == 2
    assert "goals.json" in capsys.readouterr().err
    bad.write_text('{"goals": [[0, 0, NaN]]}')
    assert main(argv) == 2


def test_plan_refuses_what_is_not_a_library(tmp_path, capsys):
    f = tmp_path / "lib.json"
    f.write_text(json.dumps({"nets": [[0.1, 0, 0]]}))
    assert main(["plan", str(f), "--goal", "1", "0", "0"]) == 2
    assert "not a geogait library" in capsys.readouterr().err
    f.write_text(json.dumps({"format": "geogait-library", "nets": [[0.1, 0]]}))
    assert main(["plan", str(f), "--goal", "1", "0", "0"]) == 2
    assert main(["plan", str(f), "--goal", "1", "nan", "0"]) == 2
