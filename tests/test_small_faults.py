"""The smaller findings of issue 25 (item 7): each reproduced as it was reported, and what geogait does now.

plan: a missing --out folder, a goal beyond the library's reach, a library of an unknown version;
the exit code of input faults (a declared 1e12-element member, modes x 1e300); messages of other
libraries (SciPy's "`dydx` must contain only finite values", Python's 4300-digit limit, NumPy
overflow); temporary files left by interrupted runs; a hardware trial whose feedback is NaN; the
period a propose table plays. Then the fuzz findings on coverage goals and libraries: a goal heading of
1e308 rad, library gaits of 1e308, 1e17 or -50, and a byte-order mark on a JSON file.
"""

from __future__ import annotations

import io
import json
import math
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from numpy.lib import format as npf

from fake_clock import FakeClock

import geogait.cli.app as cli
from geogait.cli.app import main
from geogait.coverage import CoverageError, GoalSet, check_goal_reach, plan_reach, read_library
from geogait.data.fileio import FileFormatError, atomic_path
from geogait.sources.hardware.source import (MAX_INVALID_IN_A_ROW, HardwareTrialSource, TrialAborted, periodic_rows,
                              setpoint_table)
from geogait.optimize.parametrize import EllipseBumps

ROOT = Path(__file__).resolve().parents[1]
#: A small library: forward 0.3 with a slight turn, and two arcs (the test suite's "car").
NETS = [[0.3, 0.0, 0.1], [0.2, 0.05, 1.0], [0.2, -0.05, -1.0]]


def _library(path, **changes):
    lib = {"format": "geogait-library", "version": 1, "nets": NETS, **changes}
    path.write_text(json.dumps({k: v for k, v in lib.items() if v is not None}))
    return path


def _no_traceback(err: str) -> None:
    assert "Traceback" not in err and "internal error" not in err, err


# -- 1. plan --out DIR/plan.json with DIR missing ---------------------------------------------------
def test_plan_checks_its_output_folder_before_the_search(tmp_path, capsys, monkeypatch):
    """Before: the search ran, then "No such file or directory: nodir/.plan-9d2cd9ac836d.tmp.json" (exit 2
    after the work, naming a temporary file). Now the folder is checked first, and the message names it."""
    lib = _library(tmp_path / "lib.json")
    searched = []
    monkeypatch.setattr("geogait.coverage.plan_word", lambda *a, **k: searched.append(1))
    assert main(["plan", str(lib), "--goal", "1", "0", "0", "--out", str(tmp_path / "nodir" / "plan.json")]) == 2
    err = capsys.readouterr().err
    assert "nodir" in err and "does not exist" in err and ".tmp" not in err, err
    assert not searched  # refused before the search
    assert not (tmp_path / "nodir").exists()
    assert main(["plan", str(lib), "--goal", "1", "0", "0", "--out", str(tmp_path)]) == 2  # a folder, not a file
    assert "is a folder" in capsys.readouterr().err


def test_plan_writes_where_the_folder_exists(tmp_path, capsys):
    lib = _library(tmp_path / "lib.json")
    out = tmp_path / "plan.json"
    assert main(["plan", str(lib), "--goal", "1", "0", "0", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["error"] < 0.1
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file left


# -- 2. a goal far beyond the library's reach ----------------------------------------------------------
def test_a_goal_beyond_reach_is_refused_up_front(tmp_path, capsys, monkeypatch):
    """Before: (1e6, 1e6, 0) ran 500 letters and said "no letter improves on the start ... cannot approach
    this goal" with exit 0. Now: exit 2, the distance against the motion per cycle and the plan's limit."""
    lib = _library(tmp_path / "lib.json")
    monkeypatch.setattr("geogait.coverage.plan_word", lambda *a, **k: pytest.fail("searched"))
    assert main(["plan", str(lib), "--goal", "1e6", "1e6", "0"]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert "1.414e+06 body lengths" in err and "0.3 body lengths per cycle" in err and "500 cycles" in err, err
    assert "--max-letters" in err


def test_the_reach_is_the_longest_motion_times_the_letters():
    step = max(math.hypot(x, y) for x, y, _ in NETS)
    assert plan_reach(np.array(NETS), 40) == pytest.approx(40 * step, rel=1e-12)
    check_goal_reach(np.array(NETS), np.array([11.9, 0.0, 0.0]), max_letters=40)  # within 12: accepted
    with pytest.raises(CoverageError, match="at least 41 cycles"):
        check_goal_reach(np.array(NETS), np.array([12.2, 0.0, 0.0]), max_letters=40)


def test_max_letters_lets_a_far_goal_be_planned(tmp_path, capsys):
    lib = _library(tmp_path / "lib.json", nets=[[0.5, 0.0, 0.0], [0.0, 0.0, 0.5]])
    assert main(["plan", str(lib), "--goal", "20", "0", "0", "--max-letters", "10"]) == 2
    assert main(["plan", str(lib), "--goal", "20", "0", "0", "--max-letters", "60"]) == 0
    assert "40 cycles" in capsys.readouterr().out


# -- 3. a library of an unknown version --------------------------------------------------------------
@pytest.mark.parametrize("version", [99, 0, "1", None, True])
def test_a_library_of_an_unknown_version_is_refused(tmp_path, capsys, version):
    """Before: a library with version 99 was planned with (exit 0)."""
    lib = _library(tmp_path / "lib.json", version=version)
    with pytest.raises(FileFormatError, match="version"):
        read_library(lib)
    assert main(["plan", str(lib), "--goal", "1", "0", "0"]) == 2
    err = capsys.readouterr().err
    assert "lib.json" in err and "version 1" in err, err


@pytest.mark.parametrize("nets, match", [
    ([[1e300, 0.0, 0.0]], "body lengths per cycle"), ([[0.1, 0.0, 90.0]], "full turn"), ([], "non-empty"),
    ([[0.1, 0.0]], "triples"), ([[0.1, 0.0, None]], "triples")])
def test_library_nets_are_checked_as_data(tmp_path, nets, match):
    with pytest.raises(FileFormatError, match=match):
        read_library(_library(tmp_path / "lib.json", nets=nets))


def test_the_library_the_optimizer_writes_is_version_1():
    """The writer and the reader agree (``cli._optimize_coverage`` writes the format tag and version 1)."""
    from geogait.coverage import LIBRARY_FORMAT, LIBRARY_VERSION

    src = "".join(f.read_text() for f in sorted((ROOT / "src" / "geogait" / "cli").glob("*.py")))
    assert f'"format": "{LIBRARY_FORMAT}", "version": {LIBRARY_VERSION}' in src


# -- 4. input faults are exit 2, in geogait's words ----------------------------------------------------
def _bomb_npz(path, n=10 ** 12):
    """An npz trial whose 't' member declares ``n`` float64 values and holds 64 bytes."""
    def member(shape):
        buf = io.BytesIO()
        npf.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
        buf.write(b"\0" * 64)
        return buf.getvalue()

    with zipfile.ZipFile(path, "w") as z:
        z.writestr("t.npy", member((n,)))
        z.writestr("r.npy", member((4, 2)))
        z.writestr("g.npy", member((4, 3)))
    return path


def test_out_of_memory_while_reading_a_file_is_bad_input(tmp_path, capsys, monkeypatch):
    """Before: "failed: out of memory ... Unable to allocate 7.28 TiB" with exit 1 (the bounded readers of
    Part A refuse such a member first; the CLI's mapping must not turn one that slips through into exit 1)."""
    from geogait.data.trajectory import Trajectory

    bomb = _bomb_npz(tmp_path / "bomb.npz")
    monkeypatch.setattr(Trajectory, "load_npz", staticmethod(lambda path: np.load(path)["t"]))  # unbounded
    assert main(["fit", str(bomb), "--out", str(tmp_path / "fit")]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert "bomb.npz" in err and "more memory" in err and "crafted or damaged" in err, err


def test_out_of_memory_in_a_computation_stays_exit_1():
    try:
        np.ones((10 ** 7, 10 ** 7))
    except MemoryError as exc:
        assert cli._input_fault(exc) is None
        assert cli._classify(exc)[0] == 1


def test_modes_of_absurd_size_are_refused_as_input():
    """Before: modes x 1e300 gave mode amplitudes of 1e-300, and the fit failed with "channel 0 does not
    oscillate" (exit 1). Now the mode matrix is refused (MidlineError, exit 2 through fit)."""
    from geogait.data.midline import MidlineError, points_to_pose_shape

    T, K = 60, 9
    s = np.linspace(0, 1, K)
    phase = 2 * np.pi * np.arange(T)[:, None] / 20
    angles = 0.6 * np.sin(2 * np.pi * s[:-1][None] - phase)
    steps = np.stack([np.cos(angles), np.sin(angles)], axis=-1) / (K - 1)
    pts = np.concatenate([np.zeros((T, 1, 2)), np.cumsum(steps, axis=1)], axis=1)
    E = np.linalg.qr(np.random.default_rng(0).normal(size=(K - 1, 2)))[0].T  # two orthonormal modes
    assert points_to_pose_shape(pts, modes=E).r.std() > 1e-3  # the plain modes work
    for scale in (1e300, 1e-300):
        with pytest.raises(MidlineError, match="norm"):
            points_to_pose_shape(pts, modes=E * scale)


def test_a_number_of_thousands_of_digits_is_a_broken_file(tmp_path, capsys):
    """Before: "Exceeds the limit (4300 digits) for integer string conversion ... sys.set_int_max_str_digits()"."""
    f = tmp_path / "lib.json"
    f.write_text('{"format": "geogait-library", "version": 1, "nets": [[' + "9" * 5000 + ', 0, 0]]}')
    assert main(["plan", str(f), "--goal", "1", "0", "0"]) == 2
    err = capsys.readouterr().err
    assert "lib.json" in err and "digits" in err and "set_int_max_str_digits" not in err, err


def test_an_integer_beyond_the_float_range_in_a_gait_file_is_bad_input(tmp_path, capsys):
    """Before: "internal error: OverflowError: int too large to convert to float" (exit 1)."""
    from geogait.optimize.parametrize import parametrization_to_dict

    par = EllipseBumps(2, 4)
    text = json.dumps({"parametrization": parametrization_to_dict(par), "params": [0.5] * par.n_params})
    big = tmp_path / "gait.json"
    big.write_text(text.replace("0.5", "1" + "0" * 400, 1))
    assert main(["optimize", "--start", str(big), "--iterations", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert "gait.json" in err and "float range" in err, err
    big.write_text(text.replace('"n_bumps": 4', '"n_bumps": 1' + "0" * 400))
    assert main(["optimize", "--start", str(big), "--iterations", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "401 digits" in err and len(err) < 400, err


def test_a_gap_beside_an_absurd_value_is_named_not_a_scipy_message():
    """Before: "`dydx` must contain only finite values." (SciPy's CubicSpline on overflowing slopes)."""
    from geogait.errors import InputError
    from geogait.data.recording import split_into_bouts

    t = np.arange(200) * 0.01
    r = np.column_stack([np.sin(2 * np.pi * t), np.cos(2 * np.pi * t)])
    g = np.zeros((200, 3))
    r[100, 0] = np.nan  # a missing frame ...
    r[120, 0] = 1e308  # ... and an absurd cell near it
    with pytest.raises(InputError, match="joint angles around the missing frames at t = 1 s.*1e\\+308"):
        split_into_bouts(t, r, g)


def test_absurd_coverage_goals_are_refused_without_numpy_warnings(recwarn):
    """Before: goals at 1e300 body lengths went into the coverage cost: "overflow encountered in multiply"."""
    with pytest.raises(CoverageError, match="body lengths from the start"):
        GoalSet.from_dict({"goals": [[1e300, 1e300, 0.0]], "weights": [1.0]})
    with pytest.raises(CoverageError, match="float range"):
        GoalSet.from_dict({"goals": [[10 ** 400, 0, 0]], "weights": [1.0]})
    with pytest.raises(CoverageError, match="weights"):
        GoalSet.from_dict({"goals": [[1.0, 0.0, 0.0]] * 3, "weights": [1e308] * 3})  # the sum overflows
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


# -- 5. temporary files of interrupted runs ---------------------------------------------------------------
def test_stale_temporary_files_are_removed_by_the_next_run(tmp_path):
    """Before: a run killed while saving its plot left ``.optimize-XXXX.tmp.png`` in --out for good.

    Now the next run that takes the folder's lock removes geogait's own temporary files that are older than
    the lock, in the folder and its stage and trial folders, and says so; nothing else is touched."""
    old = time.time() - 3600
    stale = [tmp_path / ".optimize-0123456789ab.tmp.png", tmp_path / "before" / ".checkpoint-a1b2c3d4e5f6.tmp.json",
             tmp_path / "before" / "checkpoint.json.trials" / ".trial_0001-00ff00ff00ff.tmp.npz"]
    kept = [tmp_path / "optimize.png", tmp_path / ".optimize-0123.tmp.png", tmp_path / "notes-0123456789ab.tmp.png",
            tmp_path / ".optimize-0123456789ab.tmp.png.keep"]
    for f in stale + kept:
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_bytes(b"x")
        os.utime(f, (old, old))
    notes = []
    with cli.output_lock(tmp_path, note=notes.append):
        pass
    assert not any(f.exists() for f in stale)
    assert all(f.exists() for f in kept)
    assert notes and "removed 3 temporary files" in notes[0]


def test_a_temporary_file_newer_than_the_lock_is_kept(tmp_path):
    """A temporary file written after the lock was taken belongs to this run (or a writer without the lock)."""
    with cli.output_lock(tmp_path, note=lambda m: pytest.fail(m)):
        fresh = tmp_path / ".plot-0123456789ab.tmp.png"
        fresh.write_bytes(b"x")
        assert cli.remove_stale_temp_files(tmp_path, before=os.stat(tmp_path / cli.LOCK_FILE_NAME).st_mtime) == []
    assert fresh.exists()


def test_termination_unwinds_an_atomic_write(tmp_path):
    """SIGTERM is handled like Ctrl-C (``Terminated`` is a KeyboardInterrupt): a write in progress removes
    its temporary file instead of the process dying with it on disk."""
    with pytest.raises(cli.Terminated):
        with atomic_path(tmp_path / "optimize.png") as tmp:
            tmp.write_bytes(b"half a png")
            raise cli.Terminated("terminated by signal 15")
    assert list(tmp_path.iterdir()) == []


def test_sigterm_exits_143_with_a_message():
    """Before: SIGTERM ended the process at once (-15), skipping every cleanup; now it unwinds and exits 143.
    The start-up handshake of the CLI (tests/test_cli_safety.py) stops the child at a known point: no timing."""
    rfd, wfd = os.pipe()  # parent -> child: release
    crfd, cwfd = os.pipe()  # child -> parent: "starting"
    env = {**os.environ, cli.STARTUP_HANDSHAKE_ENV: f"{rfd},{cwfd}",
           "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    child = subprocess.Popen([sys.executable, "-m", "geogait", "simulate", "--quiet"], env=env,
                             pass_fds=(rfd, cwfd), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    os.close(rfd)
    os.close(cwfd)
    try:
        with os.fdopen(crfd, "rb") as fh:
            assert fh.readline() == b"starting\n"
        child.send_signal(signal.SIGTERM)
        _, err = child.communicate(timeout=60)
    finally:
        os.close(wfd)
        if child.poll() is None:
            child.kill()
    assert child.returncode == 143, err
    assert b"terminated" in err and b"Traceback" not in err


# -- 6. a hardware trial whose feedback is NaN ------------------------------------------------------------
def test_nan_feedback_stops_the_trial_and_holds_the_robot(tmp_path):
    """Before: with timeout=None all 101 of 101 set-points were sent while read_state returned NaN, and the
    trial ended "too few samples". Now MAX_INVALID_IN_A_ROW unusable samples in a row abort it: sending
    stops, on_abort is called, the data is saved."""
    clk = FakeClock()
    sent, held = [], []
    last = [None]

    def read_state():  # one new sample per tick of the clock: a valid pre-trial sample, then NaN feedback
        if last[0] is not None and clk.now <= last[0]:
            return None
        first, last[0] = last[0] is None, clk.now
        if first:
            return clk.now, (0.0, 0.0, 0.0), [0.0, 0.8]
        return clk.now, (np.nan, 0.0, 0.0), [np.nan, np.nan]

    par = EllipseBumps(2, 10)
    gait = par.gait(par.pack(a=[0.8, 0.8], phase=[0.0, np.pi / 2]))
    src = HardwareTrialSource(lambda t, r: sent.append(t), read_state, period=1.0, rate=100.0,
                              joint_limits=1.5, max_rate=20.0, clock=clk.clock, sleep=clk.sleep, timeout=None,
                              on_abort=lambda: held.append(1), save_dir=tmp_path)
    with pytest.raises(TrialAborted, match="unusable samples in a row") as info:
        src.run(gait, 1.0)
    assert info.value.reason == "invalid"
    rep = src.last_report
    assert rep.n_invalid == MAX_INVALID_IN_A_ROW and rep.n_sent < 10 < 101  # stopped, not played to the end
    assert held == [1]
    assert rep.path is not None and rep.path.exists()


def test_isolated_nan_samples_are_dropped_not_fatal():
    """Fewer than MAX_INVALID_IN_A_ROW NaN samples between good ones are dropped and counted, as before."""
    clk = FakeClock()
    k, last = [0], [None]

    def read_state():
        if last[0] is not None and clk.now <= last[0]:
            return None
        last[0] = clk.now
        k[0] += 1
        bad = k[0] % 5 == 0
        phi = 2 * np.pi * clk.now
        return clk.now, (np.nan if bad else 0.0, 0.0, 0.0), [0.8 * np.sin(phi), 0.8 * np.cos(phi)]

    par = EllipseBumps(2, 10)
    gait = par.gait(par.pack(a=[0.8, 0.8], phase=[0.0, np.pi / 2]))
    src = HardwareTrialSource(lambda t, r: None, read_state, period=1.0, rate=100.0, joint_limits=1.5,
                              max_rate=20.0, clock=clk.clock, sleep=clk.sleep, timeout=None, drain=0.0)
    traj = src.run(gait, 1.0)
    assert src.last_report.n_invalid > 10 and traj.t.size > 50


# -- 7. the period a propose table plays ------------------------------------------------------------------
@pytest.mark.parametrize("period, rate", [(1.2195, 50.0), (1.2, 50.0), (0.37, 40.0), (2.0, 7.3)])
def test_a_periodic_table_spans_the_period_in_whole_rows(period, rate):
    """Before: rows 1/rate apart, so the repeated table played ceil(period x rate) / rate, up to 1.7 % (one
    row) longer than proposed. Now N = ceil(period x rate) rows of period / N seconds span the period."""
    gait = EllipseBumps(2, 6).gait(EllipseBumps(2, 6).pack(a=[0.5, 0.4], phase=[0.0, 1.0]))
    old_t, _ = setpoint_table(gait, period, rate, 1.0)
    old_played = len(old_t) / rate  # the old table's rows, repeated 1/rate apart (its last row at t <= period)
    t, r = setpoint_table(gait, period, rate, 1.0, periodic=True)
    n = periodic_rows(period, rate)
    assert n == math.ceil(period * rate - 1e-9) and len(t) == n
    dt = np.diff(t)
    assert np.allclose(dt, period / n, rtol=1e-12) and dt[0] <= 1 / rate * (1 + 1e-12)
    assert len(t) * dt[0] == pytest.approx(period, rel=1e-12)  # the period played, repeated
    np.testing.assert_allclose(r, gait(2 * np.pi * t / period))
    assert abs(old_played - period) > 1e-4 * period  # the old table did not play the period (1.7 % at 1.2 s, 50 Hz)
    t2, _ = setpoint_table(gait, period, rate, 3.0, periodic=True)
    assert len(t2) == 3 * n  # whole cycles, without the closing row (row 0 of the next repetition)


@pytest.mark.slow
def test_propose_records_the_period_and_rate_it_plays(tmp_path, capsys):
    trial = tmp_path / "trial.npz"
    assert main(["simulate", "--out", str(trial), "--cycles", "12", "--seed", "1", "--quiet"]) == 0
    out = tmp_path / "next"
    assert main(["propose", str(trial), "--out", str(out), "--quiet", "--rate", "50"]) == 0
    spec = json.loads((out / "params.json").read_text())
    table = np.loadtxt(out / "setpoints.csv", delimiter=",", skiprows=1)
    info = spec["table"]
    n, period = info["rows_per_cycle"], spec["period_s"]
    assert len(table) == n == math.ceil(period * 50 - 1e-9)
    assert np.allclose(np.diff(table[:, 0]), period / n) and n * np.diff(table[:, 0]).mean() == \
        pytest.approx(period, rel=1e-9)
    assert info["played_period_s"] == pytest.approx(period, rel=1e-12)
    assert info["rate_hz"] == pytest.approx(n / period) and info["rate_hz"] >= 50 and info["requested_rate_hz"] == 50
    repeated = np.tile(table[:, 1:], (3, 1))  # still safe when repeated (the periodic clamp, at the rows' interval)
    lim = spec["limits"]
    assert np.abs(np.diff(repeated, axis=0)).max() <= max(lim["max_rate"]) * period / n * (1 + 1e-9)


# -- 8. coverage goals and libraries the fuzz benchmark found accepted (benchmarks/fuzz_inputs.py) ---------
def _valid_library(path, gaits=None, **changes):
    """A library as ``optimize --objective coverage`` writes it: base-point gaits (§3.7 sines) with their nets."""
    from geogait.coverage.study import library_parametrization, sine_start
    from geogait.optimize.parametrize import parametrization_to_dict

    par = library_parametrization(3)
    q, _ = sine_start(par, len(NETS), np.random.default_rng(0))
    lib = {"format": "geogait-library", "version": 1, "group": "SE2", "parametrization": parametrization_to_dict(par),
           "gaits": q.tolist() if gaits is None else gaits, "nets": NETS, "true_nets": NETS, **changes}
    path.write_text(json.dumps({k: v for k, v in lib.items() if v is not None}))
    return path, q


@pytest.mark.parametrize("theta", [1e308, -1e17, 700.0])
def test_a_goal_heading_beyond_the_bound_is_refused(tmp_path, capsys, monkeypatch, theta):
    """Before (fuzz case coverage:793990322): a goal file with a heading of 1e308 rad ran `optimize --objective
    coverage` to exit 0 (x or y of 1e308 were refused, theta was not). Now: exit 2 naming the goal and the bound,
    before the optimisation; the bound is the one `plan --goal` applies."""
    with pytest.raises(CoverageError, match=r"goal 1 .*heading .*MAX_GOAL_HEADING"):
        GoalSet.from_dict({"goals": [[0.1, 0.0, 0.0], [0.1, 0.0, theta]], "weights": [1.0, 1.0]})
    goals = tmp_path / "goals.json"
    goals.write_text(json.dumps({"goals": [[0.1, 0.0, 0.0], [0.0, 0.1, theta]]}))
    monkeypatch.setattr("geogait.coverage.study.optimize_library", lambda *a, **k: pytest.fail("optimised"))
    assert main(["optimize", "--objective", "coverage", "--goals", str(goals), "--out", str(tmp_path / "cov"),
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert "goals.json" in err and "heading" in err and "radians" in err, err
    assert main(["plan", str(_library(tmp_path / "lib.json")), "--goal", "0", "0", str(abs(theta))]) == 2
    plan_err = capsys.readouterr().err
    assert "heading" in plan_err and "MAX_GOAL_HEADING" in plan_err and "MAX_GOAL_HEADING" in err  # one bound


def test_goal_headings_within_the_bound_are_kept():
    from geogait.coverage.goals import MAX_GOAL_HEADING

    g = GoalSet.from_dict({"goals": [[0.1, 0.0, 3 * np.pi], [0.0, 0.0, -MAX_GOAL_HEADING]], "weights": [1, 1]})
    assert g.goals[:, 2].tolist() == [3 * np.pi, -MAX_GOAL_HEADING]


@pytest.mark.parametrize("value", [1e308, 1e17, -50.0])
def test_library_gaits_are_checked_as_data(tmp_path, capsys, value):
    """Before (fuzz case coverage:2147031839): `plan` accepted a library whose gaits held 1e308, 1e17 or -50
    (exit 0). Now the gaits must be gaits the optimizer would run: exit 2 naming the file, gait and field."""
    path, q = _valid_library(tmp_path / "lib.json")
    gaits = q.copy()
    gaits[1, 4] = value
    path, _ = _valid_library(tmp_path / "lib.json", gaits=gaits.tolist())
    with pytest.raises(FileFormatError, match=r"lib\.json.*gait 2.*gaits\[1\]"):
        read_library(path)
    assert main(["plan", str(path), "--goal", "1", "0", "0"]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert "lib.json" in err and "gaits[1]" in err, err


def test_a_library_the_optimizer_writes_is_read_with_its_gaits(tmp_path):
    path, q = _valid_library(tmp_path / "lib.json")
    lib = read_library(path)
    assert lib["gaits"].shape == q.shape and np.array_equal(lib["gaits"], q)
    assert np.array_equal(lib["nets"], np.array(NETS))


#: Changes to a valid library (``_valid_library``), each a function of the number Q of free parameters of
#: its gaits, and what the refusal names.
_LIBRARY_FAULTS = {
    "unknown type": (lambda Q: {"parametrization": {"type": "NoSuchGaits", "shape_dim": 3}}, "parametrization"),
    "1e9 bumps": (lambda Q: {"parametrization": {"type": "BasePointBumps", "shape_dim": 3, "n_bumps": 10 ** 9}},
                  "n_bumps"),
    "1e6 joints": (lambda Q: {"parametrization": {"type": "BasePointBumps", "shape_dim": 10 ** 6, "n_bumps": 18}},
                   "shape_dim"),
    "not an object": (lambda Q: {"parametrization": [1, 2]}, "parametrization"),
    "gaits alone": (lambda Q: {"parametrization": "drop"}, "parametrization"),
    "parametrization alone": (lambda Q: {"gaits": "drop"}, "gaits"),
    "short gaits": (lambda Q: {"gaits": [[0.0] * 5] * 3}, r"gaits\[0\]\) has 5 numbers.* takes {Q}"),
    "two gaits, three nets": (lambda Q: {"gaits": [[0.0] * Q] * 2}, "3 nets"),
    "text": (lambda Q: {"gaits": "abc"}, "gaits"),
    "a text entry": (lambda Q: {"gaits": [[0.0] * (Q - 1) + ["x"]] * 3}, "gaits"),
    "beyond the float range": (lambda Q: {"gaits": [[0.0] * (Q - 1) + [10 ** 400]] * 3}, "float range"),
    "true_nets absurd": (lambda Q: {"true_nets": [[1e300, 0.0, 0.0]] * 3}, "true_nets"),
}


@pytest.mark.parametrize("fault", sorted(_LIBRARY_FAULTS))
def test_library_parametrization_and_gaits_are_checked(tmp_path, fault):
    path, q = _valid_library(tmp_path / "lib.json")
    make, match = _LIBRARY_FAULTS[fault]
    lib = json.loads(path.read_text())
    for key, value in make(q.shape[1]).items():
        if value == "drop":
            lib.pop(key)
        else:
            lib[key] = value
    path.write_text(json.dumps(lib))
    with pytest.raises(FileFormatError, match=match.replace("{Q}", str(q.shape[1]))):
        read_library(path)


@pytest.mark.parametrize("what", ["library", "goals"])
def test_a_byte_order_mark_is_accepted_in_json_files(tmp_path, capsys, what):
    """Before: a UTF-8 byte-order mark on library.json or a goal file was refused ("Unexpected UTF-8 BOM"),
    while the CSV readers accept one. Now JSON files are read as utf-8-sig."""
    from geogait.data.fileio import read_json

    if what == "library":
        path, _ = _valid_library(tmp_path / "lib.json")
        path.write_text("\ufeff" + path.read_text(), encoding="utf-8")
        assert path.read_bytes()[:3] == b"\xef\xbb\xbf"
        assert read_json(path)["format"] == "geogait-library"
        assert main(["plan", str(path), "--goal", "0.6", "0", "0.2"]) == 0
        assert "cycles" in capsys.readouterr().out
    else:
        path = tmp_path / "goals.json"
        path.write_text("\ufeff" + json.dumps({"goals": [[0.1, 0.0, 0.0]], "weights": [1.0]}), encoding="utf-8")
        goals = cli._read_goals(str(path))
        assert goals.goals.tolist() == [[0.1, 0.0, 0.0]] and goals.name == "goals"
