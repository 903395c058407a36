"""The command line under bad input and faults (issue 11): safe set-point tables, clean refusals, no NaN
outputs, checked resumes, a lock on the output folder, one error path, exit 130 on SIGINT at start-up.

Each test is one class of fault, driven through ``geogait.cli.app.main`` in-process, or through a real
``python -m geogait`` process where the exit code or the absence of a traceback needs one.
"""

import copy
import json
import os
import select
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import geogait.cli.app as cli
from geogait.cli.app import LOCK_FILE_NAME, MAX_SETPOINT_RATE, MAX_TABLE_SETPOINTS, OutputLocked, main, output_lock
from geogait.sources.hardware.source import LIMIT_MARGIN, RATE_FACTOR, limits_from_trajectory
from geogait.optimize.parametrize import EllipseBumps, parametrization_to_dict

ROOT = Path(__file__).resolve().parents[1]
#: Guards against a hung child only (never what an assertion depends on).
HANG_GUARD_S = 120


def _no_traceback(err: str):
    assert "Traceback" not in err and 'File "' not in err, err[-3000:]


@pytest.fixture(scope="module")
def trial(tmp_path_factory):
    """A simulated 3-link trial (CSV with cost and commanded columns), as ``geogait simulate`` writes it."""
    path = tmp_path_factory.mktemp("trial") / "trial.csv"
    assert main(["simulate", "--out", str(path), "--cycles", "20", "--seed", "1", "--quiet"]) == 0
    return path


def _csv(path):
    lines = path.read_text().splitlines()
    return lines[0].split(","), np.array([ln.split(",") for ln in lines[1:]], dtype=float)


def _write_csv(path, header, rows):
    np.savetxt(path, rows, delimiter=",", header=",".join(header), comments="", fmt="%.17g")
    return path


# -- 1. set-point tables: clamped by default, limits printed and recorded, implausible asks refused ----------
@pytest.mark.slow
def test_propose_clamps_by_default_to_limits_from_the_trial(trial, tmp_path, capsys):
    out = tmp_path / "next"
    assert main(["propose", str(trial), "--out", str(out), "--rate", "40"]) == 0
    printed = capsys.readouterr().out
    assert "joint limits:" in printed and "set-points clamped" in printed  # the limits, one line
    spec = json.loads((out / "params.json").read_text())
    expected = limits_from_trajectory(cli.load_trial(trial), margin=LIMIT_MARGIN, rate_factor=RATE_FACTOR)
    for key in ("lower", "upper", "max_rate"):
        np.testing.assert_allclose(spec["limits"][key], getattr(expected, key))
    table = np.loadtxt(out / "setpoints.csv", delimiter=",", skiprows=1)[:, 1:]
    assert np.all(table >= expected.lower - 1e-12) and np.all(table <= expected.upper + 1e-12)
    assert np.all(np.abs(np.diff(table, axis=0)) <= expected.max_rate * (1 / 40) + 1e-12)


@pytest.mark.slow
def test_max_rate_override_is_applied_and_counted(trial, tmp_path):
    """--max-rate replaces the trial's rate limit: the table is rate-limited to it, and the clamp counted."""
    base = limits_from_trajectory(cli.load_trial(trial))
    slow = float(0.6 * (base.max_rate / RATE_FACTOR).min())  # below the trial's own peak speed: must clamp
    out = tmp_path / "slow"
    assert main(["propose", str(trial), "--out", str(out), "--quiet", "--rate", "40", "--max-rate", str(slow)]) == 0
    table = np.loadtxt(out / "setpoints.csv", delimiter=",", skiprows=1)[:, 1:]
    assert np.abs(np.diff(table, axis=0)).max() <= slow / 40 + 1e-12
    lim = json.loads((out / "params.json").read_text())["limits"]
    assert lim["max_rate"] == [slow] * table.shape[1] and lim["clamped_setpoints"] > 0
    assert "--max-rate" in lim["from"]


#: A rate limit under which the one-pass clamp of the default proposal from the ``trial`` fixture (40 Hz)
#: left a wrap-around step (last row -> row 0) of 16.5 rad/s, 2.7 times the limit.
WRAP_MAX_RATE, WRAP_RATE = 6.0, 40.0


def _one_pass_table(trial, out):
    """The table the one-pass clamp (hardware.setpoint_table with the limits) makes of the proposal in ``out``."""
    from geogait.sources.hardware.source import setpoint_table
    from geogait.optimize.parametrize import parametrization_from_dict

    spec = json.loads((out / "params.json").read_text())
    par = parametrization_from_dict(spec["parametrization"])
    lim = spec["limits"]
    _, r = setpoint_table(par.gait(np.asarray(spec["params"])), period=spec["period_s"], rate=WRAP_RATE,
                          cycles=1.0, joint_limits=(np.asarray(lim["lower"]), np.asarray(lim["upper"])),
                          max_rate=np.asarray(lim["max_rate"]))
    return r


@pytest.mark.slow
def test_the_table_is_safe_when_repeated(trial, tmp_path, capsys):
    """The table is played cycle after cycle: repeated (three copies in a row), no step, including the one
    from the last row back to row 0, exceeds the rate, and no set-point leaves the limits (before: the
    wrap-around step was 16.5 rad/s against --max-rate 6)."""
    out = tmp_path / "wrap"
    assert main(["propose", str(trial), "--out", str(out), "--quiet", "--rate", str(WRAP_RATE),
                 "--max-rate", str(WRAP_MAX_RATE)]) == 0
    step = WRAP_MAX_RATE / WRAP_RATE
    one_pass = _one_pass_table(trial, out)
    assert np.abs(one_pass[0] - one_pass[-1]).max() > 2 * step  # the case is one the one-pass clamp got wrong
    spec = json.loads((out / "params.json").read_text())
    lim = spec["limits"]
    table = np.loadtxt(out / "setpoints.csv", delimiter=",", skiprows=1)[:, 1:]
    repeated = np.tile(table, (3, 1))
    assert np.abs(np.diff(repeated, axis=0)).max() <= step * (1 + 1e-9)
    assert np.all(repeated >= np.asarray(lim["lower"])) and np.all(repeated <= np.asarray(lim["upper"]))
    assert lim["periodic"] is True and "row 0" in lim["before_playing"]


def test_the_periodic_clamp_is_the_clamp_of_repeated_copies():
    """_periodic_clamp keeps the last of k copies clamped in a row (without holding them): the same numbers
    as safety_clamp over np.tile(raw, k), on a table that needs several copies to settle."""
    from geogait.sources.hardware.source import JointLimits, safety_clamp

    raw = np.column_stack([np.linspace(0.0, 1.0, 20), np.sin(np.linspace(0, 2 * np.pi, 20))])
    limits = JointLimits(lower=[-0.9, -0.8], upper=[0.9, 0.8], max_rate=[0.03, 0.5])
    got = cli._periodic_clamp(raw, 1.0, limits)
    settled = [k for k in range(2, 11)
               if np.array_equal(safety_clamp(np.tile(raw, (k, 1)), 1.0, limits.lower, limits.upper,
                                              limits.max_rate)[-20:], got)]
    assert settled and settled[0] > 2  # several copies were needed
    repeated = np.tile(got, (3, 1))
    assert np.all(np.abs(np.diff(repeated, axis=0)) <= limits.max_rate * (1 + 1e-9))
    assert np.all(repeated >= limits.lower) and np.all(repeated <= limits.upper)


@pytest.mark.slow
def test_a_table_that_never_settles_is_refused(trial, tmp_path, capsys, monkeypatch):
    """A table the limiter cannot make periodic within the copies allowed is refused (exit 2), with a
    message, and nothing is written."""
    from geogait.errors import InputError
    from geogait.sources.hardware.source import JointLimits

    raw = np.linspace(0.0, 1.0, 20)[:, None]  # a ramp 10 times faster than the rate limit: settles slowly
    with pytest.raises(InputError, match="cannot be made safe to repeat.*joint 0"):
        cli._periodic_clamp(raw, 1.0, JointLimits(lower=-2.0, upper=2.0, max_rate=0.005))
    import geogait.sources.hardware.setpoints as setpoints  # the clamp geogait.propose (and so the CLI) uses

    monkeypatch.setattr(setpoints, "PERIODIC_CLAMP_COPIES", 1)  # only the one-pass clamp, which is not periodic here
    out = tmp_path / "never"
    assert main(["propose", str(trial), "--out", str(out), "--quiet", "--rate", str(WRAP_RATE),
                 "--max-rate", str(WRAP_MAX_RATE)]) == 2
    err = capsys.readouterr().err
    assert "cannot be made safe to repeat" in err and "internal error" not in err, err
    _no_traceback(err)
    assert not (out / "setpoints.csv").exists() and not (out / "params.json").exists()


def _amplitude_gait_file(path, amplitude):
    par = EllipseBumps(2, 6)
    p = par.reciprocal([0, 1], amplitude)
    path.write_text(json.dumps({"parametrization": parametrization_to_dict(par), "params": p.tolist()}))
    return path


@pytest.mark.slow
@pytest.mark.parametrize("case", ["threshold-huge", "threshold-zero", "threshold-nan", "rate-huge", "rate-zero",
                                  "table-too-long", "limits-huge", "max-rate-huge", "params-50-rad"])
def test_implausible_propose_requests_are_refused(case, trial, tmp_path, capsys):
    """Each way of asking for an unsafe or unbounded table is bad input (exit 2), refused with a message
    naming what was asked, and no table is written (before: tables up to 1166 rad, a MemoryError)."""
    args = {"threshold-huge": (["--threshold", "1e12"], "--threshold"),
            "threshold-zero": (["--threshold", "0"], "--threshold"),
            "threshold-nan": (["--threshold", "nan"], "--threshold"),
            "rate-huge": (["--rate", "1e9"], "--rate"),
            "rate-zero": (["--rate", "0"], "--rate"),
            "table-too-long": (["--rate", str(MAX_SETPOINT_RATE), "--period", "1",
                                "--table-cycles", str(2 * MAX_TABLE_SETPOINTS / MAX_SETPOINT_RATE)], "set-points"),
            "limits-huge": (["--joint-limits", "1e6"], "joint limit"),
            "max-rate-huge": (["--max-rate", "1e6"], "max_rate"),
            "params-50-rad": (["--params", str(_amplitude_gait_file(tmp_path / "big.json", 50.0))], "rad")}[case]
    out = tmp_path / "next"
    assert main(["propose", str(trial), "--out", str(out), "--quiet", *args[0]]) == 2
    err = capsys.readouterr().err
    assert args[1] in err, err
    _no_traceback(err)
    assert not (out / "setpoints.csv").exists()


# -- 2. gait files of the wrong structure -------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("content", ["[1, 2, 3]", '"a gait"', "null", "{}", '{"params": [0.1]}',
                                     '{"parametrization": [], "params": []}',
                                     '{"parametrization": {"type": "EllipseBumps", "shape_dim": 2, "n_bumps": 6}}',
                                     '{"parametrization": {"type": "EllipseBumps", "shape_dim": 2, "n_bumps": 6},'
                                     ' "params": ["x"]}',
                                     '{"parametrization": {"type": "EllipseBumps", "shape_dim": 2, "n_bumps": 6},'
                                     ' "params": [0.1, 0.2]}',
                                     '{"parametrization": {"type": "EllipseBumps", "shape_dim": 2, '
                                     '"n_bumps": 1000000000}, "params": []}',
                                     '{"parametrization": {"type": "Nope", "shape_dim": 2, "n_bumps": 6}, "params": []}'])
def test_a_wrong_gait_file_is_bad_input_naming_the_file(content, trial, tmp_path, capsys):
    bad = tmp_path / "params.json"
    bad.write_text(content)
    assert main(["propose", str(trial), "--params", str(bad), "--out", str(tmp_path / "n"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err, err
    _no_traceback(err)
    for internal in ("object has no attribute", "KeyError", "not subscriptable", "could not convert",
                     "list indices"):
        assert internal not in err, err


def test_an_absurdly_nested_gait_file_is_bad_input_not_an_internal_error(trial, tmp_path, capsys):
    """A JSON file nested 100000 levels deep is a corrupt file naming it (before: RecursionError, reported
    as an internal error, exit 1)."""
    bad = tmp_path / "params.json"
    bad.write_text("[" * 100_000 + "]" * 100_000)
    assert main(["propose", str(trial), "--params", str(bad), "--out", str(tmp_path / "n"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "nested too deeply" in err and "internal error" not in err, err
    _no_traceback(err)


# -- 3. measurement checks after reading; no NaN in any output ----------------------------------------------
@pytest.mark.parametrize("command", ["fit", "propose"])
def test_an_impossible_measurement_is_bad_input(command, trial, tmp_path, capsys):
    """One absurd cell (y = 9.2e299) gave exit 0 and NaN in fit.json; now it is refused when read."""
    header, rows = _csv(trial)
    rows[len(rows) // 2, header.index("y")] = 9.2e299
    bad = _write_csv(tmp_path / "glitch.csv", header, rows)
    out = tmp_path / "o"
    assert main([command, str(bad), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "glitch.csv" in err or "implausible" in err
    _no_traceback(err)
    assert not out.exists()  # nothing written, not even an empty folder


@pytest.mark.slow
@pytest.mark.parametrize("command, column", [("fit", "r0"), ("propose", "r0"), ("propose", "cmd_r1")])
def test_an_overflowing_cell_is_a_clean_refusal(command, column, trial, tmp_path, capsys):
    """A cell of -1e308 overflows the derivative of its column (a NumPy RuntimeWarning: an error under this
    test suite's filter, so before the fix "internal error", exit 1; a stray NumPy warning on stderr
    otherwise): now the trial is refused by the measurement check, or its limits by the plausibility check,
    with one message (exit 2)."""
    header, rows = _csv(trial)
    rows[len(rows) // 2, header.index(column)] = -1e308
    bad = _write_csv(tmp_path / "overflow.csv", header, rows)
    assert main([command, str(bad), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "internal error" not in err and "RuntimeWarning" not in err, err
    assert "implausible" in err, err  # the commanded columns are checked like the measured ones (issue 25)
    _no_traceback(err)


@pytest.mark.slow
def test_angles_in_degrees_are_reported_on_stderr(trial, tmp_path, capsys):
    header, rows = _csv(trial)
    joints = [j for j, h in enumerate(header) if h.startswith("r") or h.startswith("cmd_")]
    rows[:, joints] = np.rad2deg(rows[:, joints])
    deg = _write_csv(tmp_path / "deg.csv", header, rows)
    main(["fit", str(deg), "--out", str(tmp_path / "f"), "--quiet"])
    err = capsys.readouterr().err
    assert "warning" in err and "degree" in err and "deg.csv" in err


@pytest.mark.slow
def test_a_fit_that_gives_nan_is_exit_1_and_writes_nothing(trial, tmp_path, capsys, monkeypatch):
    """A non-finite Gamma (the data could not be fitted) was written as null with exit 0."""
    import dataclasses

    import geogait.models.validation as validation

    real = validation.validate

    def nan_scores(*args, **kwargs):
        v = real(*args, **kwargs)
        return dataclasses.replace(v, gamma_abs=np.full_like(v.gamma_abs, np.nan))

    monkeypatch.setattr(validation, "validate", nan_scores)
    out = tmp_path / "fit"
    assert main(["fit", str(trial), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "NaN" in err and "gamma_abs" in err
    assert not (out / "fit.json").exists() and not (out / "model.npz").exists()


@pytest.mark.slow
def test_a_proposal_with_a_nan_number_is_exit_1_and_writes_nothing(trial, tmp_path, capsys, monkeypatch):
    from geogait.optimize.optimizer import GaitOptimizer

    real = GaitOptimizer.step

    def nan_step(self, p, rng, *a, **k):
        p1, rec = real(self, p, rng, *a, **k)
        return p1, {**rec.to_dict(), "measured_objective": float("nan")}

    monkeypatch.setattr(GaitOptimizer, "step", nan_step)
    out = tmp_path / "next"
    assert main(["propose", str(trial), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "measured_objective" in err and "NaN" in err
    assert not (out / "setpoints.csv").exists() and not (out / "params.json").exists()


@pytest.mark.slow
def test_an_objective_returning_nan_is_reported_as_such(trial, tmp_path, capsys, monkeypatch):
    from geogait.optimize.objectives import PenalizedDisplacement

    class NanObjective(PenalizedDisplacement):
        def __call__(self, net, length):
            return np.full(np.shape(length), np.nan)

    monkeypatch.setattr(cli.propose, "make_objective", lambda name: NanObjective())
    assert main(["propose", str(trial), "--objective", "forward", "--out", str(tmp_path / "n"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "nan" in err.lower() and "objective" in err and "parameters contain NaN" not in err


# -- 4. optimize --resume: the run's configuration, damaged checkpoints; the output lock ---------------------
OPT = ["optimize", "--cycles", "12", "--bumps", "6", "--seed", "3", "--quiet"]


@pytest.fixture(scope="module")
def optimize_run(tmp_path_factory):
    """A finished one-iteration run: its folder (checkpoint.json and run.json)."""
    out = tmp_path_factory.mktemp("opt") / "run"
    assert main(OPT + ["--iterations", "1", "--out", str(out)]) == 0
    assert (out / "run.json").exists() and (out / "checkpoint.json").exists()
    return out


def _copy_run(src, dst):
    dst.mkdir()
    for name in ("checkpoint.json", "run.json"):
        (dst / name).write_bytes((src / name).read_bytes())
    return dst


@pytest.mark.slow
@pytest.mark.parametrize("change", [("--cycles", "13"), ("--system", "two-slider"), ("--seed", "4"),
                                    ("--objective", "forward"), ("--bumps", "7"), ("--eta", "0.05")])
def test_resume_with_another_configuration_is_refused_naming_both(change, optimize_run, tmp_path, capsys):
    run = _copy_run(optimize_run, tmp_path / "run")
    argv = OPT + ["--iterations", "2", "--out", str(run), "--resume"]
    i = argv.index(change[0]) if change[0] in argv else None
    argv = argv[:i] + argv[i + 2:] if i is not None else argv
    assert main(argv + list(change)) == 2
    err = capsys.readouterr().err
    saved = json.loads((optimize_run / "run.json").read_text())["config"][change[0][2:]]
    assert change[0] in err and repr(saved) in err and change[1] in err, err
    assert json.loads((run / "checkpoint.json").read_text()) == json.loads(
        (optimize_run / "checkpoint.json").read_text())  # untouched


def test_resume_without_the_run_configuration_is_refused(optimize_run, tmp_path, capsys):
    run = _copy_run(optimize_run, tmp_path / "run")
    (run / "run.json").unlink()
    assert main(OPT + ["--iterations", "2", "--out", str(run), "--resume"]) == 2
    assert "run.json" in capsys.readouterr().err


def _crafted(payload):
    """Structurally wrong checkpoints of every kind the optimizer's loader and the run stumbled on."""
    cases = {}
    cases["list"] = [1, 2]
    cases["history-string"] = {**payload, "history": "x"}
    p = copy.deepcopy(payload)
    p["history"]["params"] = [[0.1, "x"]] * len(p["history"]["params"])
    cases["params-strings"] = p
    p = copy.deepcopy(payload)
    p["history"]["params"] = [[0.1]] * len(p["history"]["params"])
    cases["params-short"] = p
    p = copy.deepcopy(payload)
    p["history"]["records"] = ["x"]
    cases["record-string"] = p
    p = copy.deepcopy(payload)
    p["history"]["records"][0]["cycles"] = "many"
    cases["record-cycles-string"] = p
    p = copy.deepcopy(payload)
    p["rng_state"] = "x"
    cases["rng-string"] = p
    p = copy.deepcopy(payload)
    p["rng_state"] = {"bit_generator": "PCG64", "state": 5}
    cases["rng-state-int"] = p
    p = copy.deepcopy(payload)
    del p["rng_state"]
    cases["rng-missing"] = p
    return cases


def test_damaged_or_crafted_checkpoints_are_bad_input_naming_the_file(optimize_run, tmp_path, capsys):
    payload = json.loads((optimize_run / "checkpoint.json").read_text())
    texts = {name: json.dumps(v) for name, v in _crafted(payload).items()}
    texts["truncated"] = (optimize_run / "checkpoint.json").read_text()[:200]
    for name, text in texts.items():
        run = _copy_run(optimize_run, tmp_path / name)
        (run / "checkpoint.json").write_text(text)
        code = main(OPT + ["--iterations", "2", "--out", str(run), "--resume"])
        err = capsys.readouterr().err
        assert code == 2, (name, err)
        assert "checkpoint.json" in err, (name, err)
        _no_traceback(err)
        assert "internal error" not in err, (name, err)


def _lock_holder(folder):
    """A child process that holds ``folder``'s output lock (through :func:`output_lock`) until its stdin is
    closed; returns once the child says it holds it."""
    code = ("import sys; from geogait.cli.output import output_lock\n"
            f"with output_lock({str(folder)!r}, note=lambda m: None):\n"
            "    print('held', flush=True); sys.stdin.read()\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    holder = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
    ready, _, _ = select.select([holder.stdout], [], [], HANG_GUARD_S)
    assert ready and holder.stdout.readline() == b"held\n"
    return holder


@pytest.mark.slow
def test_a_second_writer_on_one_output_folder_is_refused(trial, tmp_path, capsys):
    """Another process holding the folder's OS lock (a real geogait lock, not a file that says so) refuses this run,
    naming its pid; its lock file is left alone; once it ends, the folder is free again."""
    out = tmp_path / "next"
    holder = _lock_holder(out)
    try:
        assert main(["propose", str(trial), "--out", str(out), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert str(holder.pid) in err and LOCK_FILE_NAME in err
        assert not (out / "setpoints.csv").exists()
        assert (out / LOCK_FILE_NAME).read_text().split()[0] == str(holder.pid)  # the other run's lock is left alone
    finally:
        holder.stdin.close()
        holder.wait(timeout=HANG_GUARD_S)
    assert holder.returncode == 0
    with output_lock(out, note=lambda m: pytest.fail(m)):  # released on a normal exit: no note, not refused
        pass


def test_a_lock_of_a_killed_run_does_not_block_the_next(tmp_path):
    """A run killed with SIGKILL (no cleanup at all) leaves its lock file; the OS lock died with the process, so the
    next run takes the folder with a note naming the dead process, and removes the file when it is done."""
    holder = _lock_holder(tmp_path)
    holder.kill()
    holder.wait(timeout=HANG_GUARD_S)
    assert (tmp_path / LOCK_FILE_NAME).read_text().split()[0] == str(holder.pid)  # left behind
    notes = []
    with output_lock(tmp_path, note=notes.append) as lock:
        assert lock.read_text().split()[0] == str(os.getpid())
        assert notes and str(holder.pid) in notes[0]
        with pytest.raises(OutputLocked, match=str(os.getpid())):  # held: a second writer is refused, even here
            with output_lock(tmp_path):
                pass
        assert lock.read_text().split()[0] == str(os.getpid())  # the refused writer changed nothing
    assert not (tmp_path / LOCK_FILE_NAME).exists()


def test_the_lock_is_an_os_lock(tmp_path):
    """The lock is ``flock`` on the lock file (through filelock), not the file's existence: a lock file that
    merely exists, naming a live process, does not block; the lock held by :func:`output_lock` does block a
    plain ``flock`` of another open file description."""
    import fcntl

    (tmp_path / LOCK_FILE_NAME).write_text(f"{os.getppid()} {__import__('socket').gethostname()}\n")  # alive
    with output_lock(tmp_path, note=lambda m: None) as lock:
        fd = os.open(lock, os.O_RDWR)
        try:
            with pytest.raises(BlockingIOError):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)
    assert not lock.exists()
    with output_lock(tmp_path, note=lambda m: pytest.fail(m)):  # released: free again, nothing left to note
        pass


# -- 5. one error path: expected failures, unexpected ones, --debug, interrupts ------------------------------
def test_an_unexpected_exception_is_a_short_message_pointing_to_debug(trial, tmp_path, capsys, monkeypatch):
    def broken(args):
        raise AttributeError("'NoneType' object has no attribute 'shape'")

    monkeypatch.setattr(cli.fit, "cmd_fit", broken)
    assert main(["fit", str(trial), "--out", str(tmp_path / "f")]) == 1
    err = capsys.readouterr().err
    assert "--debug" in err and "AttributeError" in err
    _no_traceback(err)
    assert main(["--debug", "fit", str(trial), "--out", str(tmp_path / "f")]) == 1
    assert "Traceback" in capsys.readouterr().err
    assert main(["fit", str(trial), "--out", str(tmp_path / "f"), "--debug"]) == 1  # after COMMAND too
    assert "Traceback" in capsys.readouterr().err


def test_an_interrupt_during_a_command_is_130(trial, tmp_path, capsys, monkeypatch):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli.propose, "cmd_propose", interrupted)
    assert main(["propose", str(trial), "--out", str(tmp_path / "n")]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert not (tmp_path / "n").exists()  # the lock is released, the empty folder removed


def _child(argv, **kw):
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.update(kw.pop("env", {}))
    return subprocess.Popen([sys.executable, "-m", "geogait", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env, preexec_fn=_default_sigint, **kw)


def _default_sigint():
    """In the child before exec: SIGINT back to its default, so Python installs its handler.

    A child inherits an ignored SIGINT (a shell's background job, nohup, some CI runners), and
    Python keeps it ignored; the tests that send SIGINT must not depend on how the shell that
    started pytest handles signals.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
@pytest.mark.parametrize("when", ["blocked at start-up", "released: importing and computing"])
def test_sigint_at_start_up_exits_130_without_a_traceback(when, tmp_path):
    """SIGINT before the numerical stack is imported exited -2 (killed) with a traceback; now 130.

    The child stops at a known point of its start-up (the test hook of STARTUP_HANDSHAKE_ENV): it
    writes a line and waits for one byte, so the signal arrives there, or, once released, while it
    imports and starts a run far too long to finish first (400 iterations): either way before the end.
    """
    go_r, go_w = os.pipe()
    ready_r, ready_w = os.pipe()
    child = _child(["optimize", "--iterations", "400", "--out", str(tmp_path / "o")],
                   env={cli.STARTUP_HANDSHAKE_ENV: f"{go_r},{ready_w}"}, pass_fds=(go_r, ready_w))
    os.close(go_r)
    os.close(ready_w)
    try:
        with os.fdopen(ready_r, "rb") as ready:
            assert select.select([ready], [], [], HANG_GUARD_S)[0], "the child never reached the start-up hook"
            assert ready.readline() == b"starting\n"  # the child is at the hook
        if when.startswith("released"):
            os.write(go_w, b"x")
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=HANG_GUARD_S)
    finally:
        os.close(go_w)
        if child.poll() is None:
            child.kill()
            child.wait()
    text = err.decode()
    assert child.returncode == 130, text[-2000:]
    assert "interrupted" in text
    _no_traceback(text)


@pytest.mark.slow
def test_bad_input_in_a_real_process_is_one_message_and_exit_2(tmp_path):
    """Through ``python -m geogait``: a wrong gait file is exit 2 with a short message, no traceback."""
    bad = tmp_path / "params.json"
    bad.write_text("[1, 2]")
    trial = tmp_path / "trial.npz"
    child = _child(["simulate", "--gait", str(bad), "--out", str(trial)])
    out, err = child.communicate(timeout=HANG_GUARD_S)
    text = err.decode()
    assert child.returncode == 2, text
    assert str(bad) in text and len(text) < 2000
    assert "list indices" not in text and "TypeError" not in text  # not Python-internal text
    _no_traceback(text)


# -- 6. the help texts state the safety defaults -------------------------------------------------------------
def test_help_states_the_safety_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["propose", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for needle in (f"{LIMIT_MARGIN:g} rad", f"{RATE_FACTOR:g} times", "--joint-limits", "--max-rate",
                   "ALWAYS clamped", f"{MAX_SETPOINT_RATE:g} Hz", "--limit-margin", "--rate-factor"):
        assert needle in text, needle
    with pytest.raises(SystemExit):
        main(["optimize", "--help"])
    assert "run.json" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "--debug" in capsys.readouterr().out


def test_help_says_how_to_start_and_repeat_the_table(capsys):
    """The table's first row is only clipped, not ramped to: --help says to bring the robot to row 0 at the
    rate limit first (HardwareTrialSource does it itself), and that the table may be repeated."""
    with pytest.raises(SystemExit):
        main(["propose", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for needle in ("bring the robot to row 0 at no more than the rate limit", "HardwareTrialSource",
                   "repeated cycle after cycle", "last row back to row 0"):
        assert needle in text, needle


def test_the_command_line_and_python_propose_share_their_bounds():
    """The bounds ``geogait propose`` states and checks before anything is read are those of
    :func:`geogait.optimize.propose.propose`, which computes its step and table (the CLI keeps its own copy
    only so that its start-up imports no NumPy)."""
    import geogait.optimize.propose as python_propose
    from geogait import registry

    for name in ("MAX_SETPOINT_RATE", "MAX_TABLE_SETPOINTS", "MIN_THRESHOLD", "MAX_THRESHOLD"):
        assert getattr(cli, name) == getattr(python_propose, name), name
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices["propose"]
    defaults = {a.dest: a.default for a in sub._actions}
    assert defaults["rate"] == python_propose.DEFAULT_RATE and defaults["bumps"] == python_propose.DEFAULT_BUMPS
    assert defaults["objective"] == registry.DEFAULT_OBJECTIVE


# -- options with bounds that must be stated and checked, in messages that name them -------------------------
@pytest.mark.parametrize("command", ["propose", "optimize"])
def test_one_bump_per_joint_is_refused_naming_the_option(command, trial, tmp_path, capsys):
    """--bumps 1 cannot make an ellipse + bumps gait (overlap 2): refused (exit 2) by a message naming
    --bumps and its bounds (before: EllipseBumps's own message about 'overlap', from inside the fit)."""
    args = {"propose": ["propose", str(trial)], "optimize": ["optimize", "--iterations", "1", "--cycles", "8"]}
    assert main([*args[command], "--out", str(tmp_path / "o"), "--quiet", "--bumps", "1"]) == 2
    err = capsys.readouterr().err
    assert f"--bumps: bumps per joint must be an integer from {cli.MIN_BUMPS} to {cli.MAX_BUMPS}" in err, err
    assert "overlap" in err and "EllipseBumps" not in err, err
    with pytest.raises(SystemExit):
        main([command, "--help"])
    assert f"{cli.MIN_BUMPS} to {cli.MAX_BUMPS}" in " ".join(capsys.readouterr().out.split())


@pytest.mark.slow
@pytest.mark.parametrize("fraction, code", [("0.999", 2), ("1e-5", 2), ("1", 2), ("0", 2), ("0.95", 1)])
def test_holdout_fraction_messages_name_the_option(fraction, code, trial, tmp_path, capsys):
    """Out of range, leaving too few samples to fit or to score (before: 'Trajectory: too few samples'), or
    too few cycles for the phase estimator: each message names --holdout-fraction."""
    assert main(["fit", str(trial), "--out", str(tmp_path / "f"), "--quiet", "--holdout-fraction", fraction]) == code
    err = capsys.readouterr().err
    assert "--holdout-fraction" in err, err
    _no_traceback(err)
    assert not (tmp_path / "f" / "fit.json").exists()


def test_numbers_in_messages_are_not_numpy_reprs():
    """A NumPy number in a refusal is printed as a number (before: 'got np.float64(nan)')."""
    for value in (np.float64("nan"), np.float64(1e300), np.float32(-0.25)):
        with pytest.raises(cli.InputError) as exc:
            cli._finite("--x", value, low=0.0, high=1.0)
        assert "np.float" not in str(exc.value) and f"got {float(value):.6g}" in str(exc.value), str(exc.value)
