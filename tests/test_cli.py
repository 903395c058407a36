"""The command line end to end: every command of the README, --help, exit codes, the user's loop."""

import csv
import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from geogait.cli.app import build_parser, load_trial, main
from geogait.sources.hardware.source import safety_clamp
from geogait.data.measure import per_cycle_motion
from geogait.optimize.parametrize import parametrization_from_dict
from geogait.models.modelfile import load_models
from geogait.models.fitting import score_models
from geogait.systems import NoisyGaitDriver, PurcellSwimmer, cycle_motion, purcell_x_extremal_gait, simulate
from geogait.optimize.predict import model_phases

ROOT = Path(__file__).resolve().parents[1]


def _png_ok(path):
    path = Path(path)
    return path.stat().st_size > 20_000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_demo_improves_the_true_efficiency(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--iterations", "5", "--cycles", "20", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    assert "true efficiency" in out and "wrote" in out
    figures = json.loads((tmp_path / "demo.json").read_text())
    assert _png_ok(tmp_path / "demo.png")
    eff = figures["true_efficiency"]
    assert len(eff) == 6 and abs(eff[0]) < 1e-6  # reciprocal start: no net motion (scallop theorem)
    assert eff[-1] > 0.04  # five steps already swim: about half of the thesis's x-extremal gait
    assert figures["cycles_used"] == pytest.approx(100, rel=0.05)


def _readme_commands():
    """The shell commands in the README's ```bash blocks, one per line (continuations joined)."""
    text = (ROOT / "README.md").read_text()
    cmds = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split(" #")[0].strip()
            if line and not line.startswith("#"):
                cmds.append(line)
    return cmds


def test_readme_starts_with_the_two_commands():
    cmds = _readme_commands()
    assert cmds[0] == 'python3 -m pip install -e ".[test]" && geogait demo'
    assert cmds[1] == "python3 -m pytest -q -n auto"
    ci = (ROOT / ".ci" / "run").read_text()
    assert "python3 -m pytest -q -n auto" in ci


def _readme_chains():
    """The README's geogait commands in independent chains, in order within each.

    A command joins the chain of every earlier command whose output (the first
    path component of its ``--out``) it names; the chains run as separate tests,
    so that pytest-xdist can spread them over the cores.
    """
    cmds = _readme_commands()
    paths = dict(re.fullmatch(r"([A-Z_]+)=(\S+)", c).groups() for c in cmds if re.fullmatch(r"[A-Z_]+=\S+", c))
    geo = [c.split("&&")[-1].strip() for c in cmds if "geogait " in c]
    chains, owner = [], {}  # owner: an output's first path component -> its chain's index
    for cmd in geo:
        argv = shlex.split(cmd)
        out = argv[argv.index("--out") + 1] if "--out" in argv[:-1] else None
        used = {owner[Path(a).parts[0]] for a in argv[2:] if a != out and Path(a).parts and Path(a).parts[0] in owner}
        if used:
            first = min(used)
            for other in sorted(used - {first}, reverse=True):  # commands joining two chains merge them
                chains[first] = sorted(chains[first] + chains.pop(other), key=geo.index)
                owner = {k: (first if v == other else v - (v > other)) for k, v in owner.items()}
            chains[first].append(cmd)
            index = first
        else:
            chains.append([cmd])
            index = len(chains) - 1
        if out is not None:
            owner[Path(out).parts[0]] = index
    return paths, chains


def test_readme_chains_cover_every_command_once_in_order():
    """Splitting the README into chains loses, repeats and reorders no command."""
    paths, chains = _readme_chains()
    geo = [c.split("&&")[-1].strip() for c in _readme_commands() if "geogait " in c]
    assert sorted(c for ch in chains for c in ch) == sorted(geo)
    for ch in chains:
        assert [geo.index(c) for c in ch] == sorted(geo.index(c) for c in ch)
    fit = next(ch for ch in chains if any(c.startswith("geogait fit trial.csv") for c in ch))
    assert any(c.startswith("geogait simulate") for c in fit) and any(c.startswith("geogait propose") for c in fit)


@pytest.mark.slow
@pytest.mark.parametrize("chain", range(len(_readme_chains()[1])))
def test_every_readme_command_runs(chain, tmp_path):
    """Each geogait command the README shows runs, in order within its chain, in a fresh folder."""
    paths, chains = _readme_chains()
    paths = {k: (ROOT / v).resolve() for k, v in paths.items()}
    geo = [c for ch in chains for c in ch]
    assert any(c.startswith("geogait fit") for c in geo) and any(c.startswith("geogait propose") for c in geo)
    for cmd in chains[chain]:
        used = [k for k in paths if f"${k}" in cmd]
        if any(not paths[k].exists() for k in used):
            continue  # a command on shared data this machine does not have
        for k in used:
            cmd = cmd.replace(f"${k}", str(paths[k]))
        argv = shlex.split(cmd)
        assert argv[0] == "geogait"
        if argv[1] == "reproduce":
            argv = [a if a != "full" else "quick" for a in argv]  # full sizes belong to benchmarks, not tests
        if argv[1] == "demo" and "--iterations" not in argv:
            argv += ["--iterations", "3"]  # the full demo's figures are test_demo_improves_the_true_efficiency's
        res = subprocess.run([sys.executable, "-m", "geogait", *argv[1:]], cwd=tmp_path,
                             capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, f"{cmd}\n{res.stderr[-2000:]}"


@pytest.mark.parametrize("command", [None, "demo", "simulate", "fit", "propose", "optimize", "reproduce"])
def test_help_teaches(command, capsys):
    argv = ["--help"] if command is None else [command, "--help"]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "usage: geogait" in text
    expected = {None: ["propose", "exit codes", "fit"], "fit": ["Gamma", "held"], "propose": ["setpoints.csv", "--params"],
                "optimize": ["--resume", "checkpoint"], "simulate": ["cost"], "demo": ["3-link"],
                "reproduce": ["--jobs", "full"]}[command]
    for word in expected:
        assert word in text, (command, word)


@pytest.mark.slow
def test_installed_command_help():
    res = subprocess.run([sys.executable, "-m", "geogait", "--help"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and "COMMAND" in res.stdout


@pytest.mark.slow
def test_simulate_fit_propose_loop(tmp_path, capsys):
    """A user's loop on a CSV: record, fit (held-out Gamma, saved model), propose the next gait."""
    trial = tmp_path / "trial.csv"
    assert main(["simulate", "--out", str(trial), "--cycles", "30", "--seed", "1", "--quiet"]) == 0
    header = trial.read_text().splitlines()[0].split(",")
    assert header[:7] == ["t", "x", "y", "theta", "r0", "r1", "cost"]
    assert header[7:] in ([], ["cmd_r0", "cmd_r1"])  # the commanded set-points, when the source records them

    assert main(["fit", str(trial), "--out", str(tmp_path / "fit")]) == 0
    fit = json.loads((tmp_path / "fit" / "fit.json").read_text())
    assert fit["cycles"] == pytest.approx(30, abs=0.5) and fit["has_cost"]
    assert min(fit["gamma_abs"].values()) > 0.8 and fit["cost_gamma_abs"] > 0.8
    assert _png_ok(tmp_path / "fit" / "fit.png")
    assert fit["model"] == str(tmp_path / "fit" / "model.npz") and not (tmp_path / "fit" / "model.pkl").exists()
    fitted = load_models(tmp_path / "fit" / "model.npz")  # the saved model (no pickle) predicts a new trial
    other = tmp_path / "other.npz"
    assert main(["simulate", "--out", str(other), "--cycles", "12", "--seed", "9", "--quiet"]) == 0
    assert score_models(fitted, load_trial(other))["gamma_abs"].min() > 0.8

    next_dir = tmp_path / "next"
    assert main(["propose", str(trial), "--out", str(next_dir), "--rate", "40"]) == 0
    assert "wrote" in capsys.readouterr().out
    rows = list(csv.reader(open(next_dir / "setpoints.csv")))
    assert rows[0][:3] == ["t", "r0", "r1"]
    table = np.array(rows[1:], dtype=float)
    spec = json.loads((next_dir / "params.json").read_text())
    # whole rows span one period (issue 25: rows 1/40 s apart stretched the repeated cycle by up to a row):
    # N = ceil(period x 40) rows per cycle, period / N apart, at least 40 Hz
    rows, dt = spec["table"]["rows_per_cycle"], spec["period_s"] / spec["table"]["rows_per_cycle"]
    assert rows == int(np.ceil(spec["period_s"] * 40 - 1e-9)) and len(table) == rows
    assert np.allclose(np.diff(table[:, 0]), dt) and 1 / 40 - 1 / (40 * rows) < dt <= 1 / 40
    assert spec["predicted_next"] > spec["predicted_objective"]
    par = parametrization_from_dict(spec["parametrization"])
    # the table plays the proposed gait: its samples are the gait at phase 2 pi t / period
    # (clamped, always, to the limits recorded in params.json: those taken from the trial by default)
    phi = 2 * np.pi * table[:, 0] / spec["period_s"]
    lim = spec["limits"]
    expected = safety_clamp(par.gait(spec["params"])(phi), dt, lim["lower"], lim["upper"], lim["max_rate"])
    np.testing.assert_allclose(table[:, 1:], expected, atol=1e-9)

    # a second step from the proposed gait, now with its parameters known, after running it
    trial2 = tmp_path / "trial2.csv"
    assert main(["simulate", "--gait", str(next_dir / "params.json"), "--out", str(trial2), "--seed", "2",
                 "--quiet"]) == 0
    assert main(["propose", str(trial2), "--params", str(next_dir / "params.json"),
                 "--out", str(tmp_path / "next2"), "--quiet"]) == 0
    spec2 = json.loads((tmp_path / "next2" / "params.json").read_text())
    assert spec2["started_from"].startswith("the gait in")

    # a table for a robot with joint limits and a speed limit respects both (limits the clamp only trims:
    # a proposal far outside them is refused since issue 11, see tests/test_cli_safety.py)
    peak = np.abs(table[:, 1:]).max()
    speed = np.abs(np.diff(table[:, 1:], axis=0)).max() * 40
    L, R = peak - 0.2, 0.7 * speed
    assert main(["propose", str(trial), "--out", str(tmp_path / "safe"), "--quiet", "--rate", "40",
                 "--joint-limits", str(L), "--max-rate", str(R)]) == 0
    safe = np.loadtxt(tmp_path / "safe" / "setpoints.csv", delimiter=",", skiprows=1)[:, 1:]
    assert np.abs(safe).max() <= L + 1e-12 and np.abs(np.diff(safe, axis=0)).max() <= R / 40 + 1e-12
    assert json.loads((tmp_path / "safe" / "params.json").read_text())["limits"]["clamped_setpoints"] > 0


@pytest.mark.slow
def test_proposed_gait_is_better_on_the_true_swimmer(tmp_path):
    """One offline step from a recorded trial of a poor gait improves its true (noiseless) objective."""
    from geogait.optimize.objectives import StraightEfficiency

    trial = tmp_path / "poor.npz"
    assert main(["simulate", "--gait", "reciprocal", "--amplitude", "0.8", "--out", str(trial), "--quiet"]) == 0
    # the in-phase reciprocal gait barely swims; fitting it and stepping must give a gait that swims
    assert main(["propose", str(trial), "--out", str(tmp_path / "n"), "--quiet"]) == 0
    spec = json.loads((tmp_path / "n" / "params.json").read_text())
    par = parametrization_from_dict(spec["parametrization"])
    system = PurcellSwimmer(3)
    motion = cycle_motion(system, par.shapes(np.asarray(spec["params"]), model_phases(256)))
    obj = StraightEfficiency()
    assert float(obj(motion.net, motion.length)) > 0.01


@pytest.mark.slow
def test_python_propose_on_the_trajectory_gives_the_table_of_the_cli(tmp_path):
    """``geogait.optimize.propose.propose`` on the in-memory trajectory of a CSV gives the very table, gait and
    limits that ``geogait propose`` writes for that CSV (one path for both), to the last bit."""
    from geogait.optimize.parametrize import EllipseBumps
    from geogait.optimize.propose import propose

    trial = tmp_path / "trial.csv"
    assert main(["simulate", "--out", str(trial), "--cycles", "20", "--seed", "4", "--quiet"]) == 0
    assert main(["propose", str(trial), "--out", str(tmp_path / "n"), "--quiet"]) == 0
    spec = json.loads((tmp_path / "n" / "params.json").read_text())
    with open(tmp_path / "n" / "setpoints.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    table = np.array(rows[1:], dtype=float)  # written in their shortest exact form: read back exactly
    traj = load_trial(trial)
    nxt = propose(traj, EllipseBumps(traj.shape_dim, 30), "straight", limits="trial")
    np.testing.assert_array_equal(table[:, 0], nxt.times)
    np.testing.assert_array_equal(table[:, 1:], nxt.setpoints)
    np.testing.assert_array_equal(np.asarray(spec["params"]), nxt.params)
    for key in ("lower", "upper", "max_rate"):
        np.testing.assert_array_equal(np.asarray(spec["limits"][key]), np.asarray(nxt.details["limits"][key]))
    assert spec["limits"]["clamped_setpoints"] == nxt.details["limits"]["clamped_setpoints"]
    assert spec["predicted_next"] == nxt.predicted and spec["table"] == nxt.details["table"]


@pytest.mark.slow
def test_optimize_resume_equals_uninterrupted(tmp_path):
    common = ["optimize", "--cycles", "12", "--seed", "5", "--quiet", "--bumps", "6"]
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(common + ["--iterations", "3", "--out", str(a)]) == 0
    assert main(common + ["--iterations", "2", "--out", str(b)]) == 0
    assert main(common + ["--iterations", "3", "--out", str(b)]) == 2  # exists: refuse without --resume
    assert main(common + ["--iterations", "3", "--out", str(b), "--resume"]) == 0
    ra, rb = (json.loads((d / "optimize.json").read_text()) for d in (a, b))
    assert ra["iterations"] == rb["iterations"] == 3
    np.testing.assert_array_equal(ra["measured_objective"], rb["measured_objective"])
    fa, fb = (json.loads((d / "final_gait.json").read_text())["params"] for d in (a, b))
    np.testing.assert_array_equal(fa, fb)
    assert _png_ok(a / "optimize.png")


def test_exit_codes(tmp_path, capsys):
    assert main([]) == 2
    with pytest.raises(SystemExit) as exc:
        main(["demo", "--iterations", "x"])
    assert exc.value.code == 2
    assert main(["fit", str(tmp_path / "missing.csv")]) == 2
    assert "no such file" in capsys.readouterr().err
    # a readable trial with no rhythm in it: valid input the computation cannot use -> 1
    # (noise small enough to be physically possible: since issue 11 unit noise at 100 Hz, joints
    # moving at over 100 rad/s, is refused when read, exit 2, by geogait.data.sanity)
    rng = np.random.default_rng(0)
    t = np.arange(2000) * 0.01
    noise = tmp_path / "noise.csv"
    with open(noise, "w") as fh:
        fh.write("t,x,y,theta,r0,r1\n")
        for k in range(t.size):
            fh.write(",".join(f"{v:.6f}" for v in [t[k], 0.0, 0.0, 0.0, *rng.normal(scale=0.05, size=2)]) + "\n")
    code = main(["fit", str(noise), "--out", str(tmp_path / "f")])
    err = capsys.readouterr().err
    assert code == 1, err
    assert "failed" in err
    assert main(["propose", str(noise), "--objective", "straight", "--out", str(tmp_path / "p")]) == 2  # no cost column
    assert "cost" in capsys.readouterr().err


@pytest.mark.slow
def test_reproduce_command(tmp_path, capsys):
    assert main(["reproduce", "fig2_2", "--size", "quick", "--out", str(tmp_path)]) == 0
    assert "fig2_2 (quick): wrote" in capsys.readouterr().out
    saved = json.loads((tmp_path / "fig2_2.json").read_text())
    assert saved["phase_rms_error_rad"] < 0.05
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "fig9_9"])
    assert exc.value.code == 2


def test_parser_lists_every_command():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert set(sub.choices) == {"demo", "simulate", "fit", "propose", "optimize", "plan", "geometry", "reproduce"}


def test_per_cycle_motion_of_noiseless_gait_matches_exact_cycles():
    """Cut at phase crossings, each cycle of a noiseless run has the gait's exact motion."""
    sw = PurcellSwimmer(3)
    gait = purcell_x_extremal_gait()
    rec = NoisyGaitDriver(gait, eta=0.0, samples_per_cycle=400).sample(3, np.random.default_rng(0), phase0=1e-9)
    sim = simulate(sw, rec.t, rec.r)
    net, s = per_cycle_motion(sim.t, sim.g, sim.power, rec.phase)
    assert len(s) == 2
    from geogait.systems import gait_motion

    exact = gait_motion(sw, gait, 400)
    np.testing.assert_allclose(net, np.tile(exact.net, (2, 1)), atol=1e-9)
    np.testing.assert_allclose(s, exact.length, rtol=1e-3)


def test_per_cycle_motion_ignores_phase_dither():
    """A phase that steps back across a multiple of 2 pi and forward again cuts only once."""
    t = np.linspace(0, 3, 301)
    phase = 2 * np.pi * t
    phase[99:102] = 2 * np.pi * np.array([1.001, 0.999, 1.002])  # dither across the cut at 2 pi
    g = np.stack([t, np.zeros_like(t), np.zeros_like(t)], -1)
    net, s = per_cycle_motion(t, g, np.ones_like(t), phase)
    assert len(s) == 2
    np.testing.assert_allclose(s, 1.0, atol=0.02)


@pytest.mark.slow
def test_fit_writes_a_pickle_free_model_that_reproduces_the_fit(tmp_path):
    """``geogait fit`` writes model.npz (no pickle, nothing half-written) that predicts like a fresh fit."""
    from geogait.models.fitting import fit_models

    trial, other = tmp_path / "trial.npz", tmp_path / "other.npz"
    assert main(["simulate", "--out", str(trial), "--cycles", "15", "--seed", "4", "--quiet"]) == 0
    assert main(["simulate", "--out", str(other), "--cycles", "8", "--seed", "5", "--quiet"]) == 0
    out = tmp_path / "fit"
    assert main(["fit", str(trial), "--out", str(out), "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["fit.json", "fit.png", "model.npz"]  # no temp files left
    model = out / "model.npz"
    assert model.read_bytes()[:4] == b"PK\x03\x04"  # a zip of .npy arrays, not a pickle (b"\x80...")
    with np.load(model, allow_pickle=False) as npz:  # readable without enabling pickle
        assert all(npz[k].dtype != object for k in npz.files)
    loaded = load_models(model)
    direct = fit_models(load_trial(trial))  # fit refits on the whole trial for the saved model
    test = load_trial(other)
    xi_a, cost_a = loaded.predict(test)
    xi_b, cost_b = direct.predict(test)
    np.testing.assert_array_equal(xi_a, xi_b)
    np.testing.assert_array_equal(cost_a, cost_b)


def test_a_truncated_gait_file_is_bad_input_naming_the_file(tmp_path, capsys):
    trial = tmp_path / "trial.npz"
    assert main(["simulate", "--out", str(trial), "--cycles", "10", "--quiet"]) == 0
    bad = tmp_path / "params.json"
    bad.write_text('{"parametrization": {"kind": "EllipseBumps", "n"')
    assert main(["propose", str(trial), "--params", str(bad), "--out", str(tmp_path / "n"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "corrupt or truncated" in err
