"""The ``geogait`` command line: the user's loop from a trial to the next gait.

Commands (``geogait COMMAND --help`` for each):

* ``demo`` — the main job: optimise the 3-link swimmer's gait in simulation.
* ``simulate`` — record a noisy simulated trial to CSV or ``.npz`` (example data).
* ``fit DATA`` — phase a recorded trial, fit the connection and metric models,
  score them on held-out data, save them.
* ``propose DATA`` — from a recorded trial, the next gait as a set-point table
  a robot can play (one offline step of the optimiser).
* ``optimize`` — a whole optimisation run against a simulated swimmer, with
  ``--resume``.
* ``geometry SYSTEM|MODEL`` — connection vector fields, curvature and extremal
  gaits of a built-in system, or the curvature a fitted model implies along its gait.
* ``reproduce FIGURE`` — a reproduction of one of the thesis's figures.

Exit codes a script can rely on: 0 success; 1 the computation failed on valid
input (phase or model could not be estimated from the data, a fit gave a
non-finite number), or an unexpected internal error; 2 bad usage or invalid
input (message on stderr); 130 interrupted (an optimisation's checkpoint is
kept; ``--resume`` continues it); 143 terminated (SIGTERM, handled like an interrupt). Every failure is one short message on
stderr, never a traceback; the global option ``--debug`` adds the traceback.

Safety of what is written for a robot (``propose``): the set-point table is
always clamped, by default to limits taken from the recorded trial (each
joint's recorded range widened by :data:`geogait.sources.hardware.source.LIMIT_MARGIN`
radians, its peak recorded speed times :data:`geogait.sources.hardware.source.RATE_FACTOR`),
printed and written to ``params.json``; ``--joint-limits`` / ``--max-rate``
override them. The table is clamped as a periodic table (:func:`_periodic_clamp`:
the step from its last row back to row 0 is within the limits and the rate
too), so it may be repeated cycle after cycle; its first row is not
rate-limited from wherever the robot stands, so the robot must be brought to
row 0 at no more than the rate limit before the table is played
(:class:`geogait.sources.hardware.source.HardwareTrialSource` ramps there itself). Limits
and gaits beyond physical plausibility (:func:`geogait.sources.hardware.source.check_plausible_limits`,
:func:`geogait.sources.hardware.source.check_plausible_gait`) are refused (exit 2), as are
set-point rates above :data:`MAX_SETPOINT_RATE` and tables longer than
:data:`MAX_TABLE_SETPOINTS`.

Recorded trials are checked by :func:`geogait.data.sanity.check_recording` after
reading, the same check in ``fit`` and ``propose`` (impossible data: exit 2;
suspicious data, such as angles that look like degrees, time that looks like
milliseconds or a mirrored frame: a warning on stderr naming the fix, e.g.
``--time-scale``, ``--length-scale``, ``--cost-scale``). ``propose`` takes its
default limits from the ``cmd_`` columns only if they pass the same checks and
hold no isolated glitch (:func:`geogait.data.sanity.limits_trajectory`). No output file holds NaN: a number that
could not be computed is exit 1.

Every file the commands write goes through :mod:`geogait.data.fileio` (atomic:
an interrupted command never leaves a half-written file); the model file of
``fit`` is ``model.npz``, arrays plus JSON without pickle
(:mod:`geogait.models.modelfile`), so a model file from someone else cannot run code.
A command that writes into an output folder holds the lock file
``<out>/.geogait.lock`` (its pid) while it runs, so two runs cannot mix their
files; ``optimize`` records its configuration in ``<out>/run.json`` and
``--resume`` refuses a different one.

Module-level imports are the standard library only: the numerical stack is
imported inside :func:`main`, so an interrupt during start-up is handled
(exit 130) like one during the computation.

Internal test hook: :data:`STARTUP_HANDSHAKE_ENV` (``GEOGAIT_STARTUP_HANDSHAKE``).
When that environment variable is set to ``"R,W"`` (two inherited file
descriptors), :func:`main` first writes a line to W and waits for a byte on R,
before anything else is imported, so that the tests can interrupt start-up at a
known point without relying on timing. It is honoured only when the variable is
set; nothing sets it outside the tests, and it is not a user setting.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import numbers
import os
import re
import signal
import socket
import sys
import traceback
import warnings
from pathlib import Path

from geogait.errors import GeogaitError, InputError

__all__ = ["main", "load_trial", "OBJECTIVES", "CommandFailed", "OutputLocked", "output_lock",
           "MAX_SETPOINT_RATE", "MAX_TABLE_SETPOINTS", "MIN_THRESHOLD", "MAX_THRESHOLD", "MAX_BUMPS",
           "MIN_BUMPS", "LOCK_FILE_NAME", "RUN_FILE_NAME", "STARTUP_HANDSHAKE_ENV", "Terminated",
           "remove_stale_temp_files", "EXIT_TERMINATED"]

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
#: Exit code after SIGTERM: 128 + 15, what a shell reports for a process that SIGTERM ended.
EXIT_TERMINATED = 128 + int(signal.SIGTERM)

#: Highest set-point rate ``propose --rate`` accepts, Hz. Joint servo loops of robot controllers run at
#: 1-10 kHz (hobby servos take 50-330 Hz, EtherCAT drives typically 1-8 kHz); a table faster than
#: the servo loop only repeats set-points, and 1e9 Hz asked for 13.6 GB (issue 11).
MAX_SETPOINT_RATE = 10_000.0
#: Most set-points ``propose`` writes in one table: 10^7 rows is 1000 s at the 10 kHz maximum, or
#: over two days at the 50 Hz default, and some 200-600 MB of CSV for 2-5 joints; a robot plays a
#: longer run by repeating the one-cycle table.
MAX_TABLE_SETPOINTS = 10_000_000
#: Bounds of the Mahalanobis step threshold (thesis §2.6.2 uses 9.5, a mean squared distance of
#: about 3 noise standard deviations). Beyond 100 (10 standard deviations) the step leaves the
#: region the trial explored and the local model is extrapolated (``--threshold 1e12`` proposed
#: 1166 rad, issue 11); below 1e-6 the step is lost in rounding.
MIN_THRESHOLD, MAX_THRESHOLD = 1e-6, 100.0
#: Most bumps per joint of a gait (``--bumps`` or a gait file); the thesis uses 30, and a crafted
#: gait file asking for 10^9 would exhaust memory before any check.
MAX_BUMPS = 1000
#: Fewest bumps per joint of ``--bumps``: the gaits of the commands are ellipse + bumps with the default
#: overlap 2 (each phase covered by two bumps, thesis eq. 2.20), which needs at least two bumps.
MIN_BUMPS = 2
#: Most copies of a set-point table ``propose`` clamps in a row to reach a table that is safe when repeated
#: (:func:`_periodic_clamp`), and the relative tolerance of its wrap-around step (rounding of ``max_rate * dt``).
PERIODIC_CLAMP_COPIES, PERIODIC_RATE_RTOL = 10, 1e-9
#: What a robot must do before it plays a table (in ``propose --help`` and ``params.json``'s ``limits``): the
#: first set-point is only clipped into the limits, not rate-limited from wherever the robot stands.
BEFORE_PLAYING = ("bring the robot to row 0 of setpoints.csv at no more than max_rate before playing the table "
                  "(geogait.sources.hardware.source.HardwareTrialSource ramps there itself); the table may then be repeated "
                  "cycle after cycle, its wrap-around from the last row to row 0 is within the limits and the rate")
#: Longest error message printed (characters): a message is one paragraph, never a chunk of a file.
MAX_MESSAGE_CHARS = 1200
#: Lock file of an output folder in use (holds the writer's pid and host).
LOCK_FILE_NAME = ".geogait.lock"
#: The configuration of an ``optimize`` run, beside its checkpoint.
RUN_FILE_NAME = "run.json"
RUN_FORMAT, RUN_VERSION = "geogait-run", 1
#: What an ``optimize --resume`` must repeat exactly (``--iterations`` may grow, ``--quiet`` differ).
RUN_KEYS = ("system", "links", "eta", "alpha", "objective", "start", "bumps", "cycles", "seed")
#: Internal test hook, not a user setting. Only honoured when the environment variable is set (and
#: non-empty); nothing in geogait sets it, only ``tests/test_cli_safety.py`` does, in the environment of
#: a child process. Its value is ``"R,W"``, two file descriptors the child inherited: at the very start
#: of :func:`main`, before the numerical stack is imported, ``main`` writes one line to W, closes it,
#: and blocks reading one byte from R, so the test can send SIGINT at a point of start-up it knows,
#: without timing (and check the exit code 130). A malformed value is bad input (exit 2). Unset, the
#: hook costs one ``os.environ`` lookup and does nothing.
STARTUP_HANDSHAKE_ENV = "GEOGAIT_STARTUP_HANDSHAKE"

EPILOG = """\
the loop on your own robot:
  geogait simulate --out trial.csv          # or record a CSV: t,x,y,theta,<joint columns>[,cost]
  geogait fit trial.csv --out fit/          # phase, models, held-out Gamma, fit/model.npz
  geogait propose trial.csv --out next/     # next/setpoints.csv: the next gait to play
  ... run next/setpoints.csv on the robot, record, propose again with --params next/params.json

safety: propose always clamps the set-point table, by default to the trial's own joint range
  +- {margin:g} rad and {factor:g} x its peak joint speed (printed; --joint-limits/--max-rate override);
  implausible limits or gaits are refused. Trials are sanity-checked when read.

exit codes: 0 ok, 1 the data could not be fitted (or an internal error), 2 bad usage or input,
  130 interrupted (143 on SIGTERM). --debug (before or after COMMAND) prints the traceback of a failure.
"""


def _objective_table():
    from geogait.optimize.objectives import Efficiency, StraightEfficiency, forward_objective, snake_objective

    return {
        "straight": (StraightEfficiency, "efficiency g_x/s of gaits that swim straight: g_x/s - 10 (y^2 + theta^2)"),
        "efficiency": (Efficiency, "plain efficiency g_x/s (eq. 2.9; rewards spinning gaits, see docs)"),
        "snake": (snake_objective, "displacement per cycle with the five-link snake penalties (thesis §2.9.1)"),
        "forward": (forward_objective, "x - y^2 - theta^2 per cycle (thesis §3.9.1)"),
        "coverage": (None, "a library of --gaits gaits whose words of up to --words letters cover --goals "
                           "(h_k of eq. 3.2, thesis Ch. III); --locked-iterations locks the largest joint "
                           "afterwards and recovers (§3.8)"),
    }


OBJECTIVES = ("straight", "efficiency", "snake", "forward", "coverage")
#: Bumps per joint of the single-gait ``optimize`` runs when --bumps is not given.
DEFAULT_OPTIMIZE_BUMPS = 30
#: What a coverage ``optimize --resume`` must repeat too.
COVERAGE_RUN_KEYS = ("gaits", "goals", "words", "locked_iterations")
#: Largest library and longest words ``optimize --objective coverage`` accepts: (2K)^k words per goal
#: and candidate; 6 gaits of 6 letters would be 3e9.
MAX_GAITS, MAX_WORDS_LENGTH, MAX_LIBRARY_WORDS = 10, 8, 2_000_000


def make_objective(name: str):
    return _objective_table()[name][0]()


class CommandFailed(GeogaitError):
    """The computation failed on input that was read correctly (exit code 1)."""


class OutputLocked(GeogaitError, RuntimeError):
    """Another geogait process is writing into the same output folder (exit code 2)."""


# -- checks of numbers on the command line -------------------------------------
def _finite(name: str, value, *, low=None, high=None, low_open=True, what="") -> float:
    """``value`` as a finite float within (low, high]; InputError naming the option otherwise."""
    v = float(value)
    ok = math.isfinite(v)
    if ok and low is not None:
        ok = v > low if low_open else v >= low
    if ok and high is not None:
        ok = v <= high
    if not ok:
        rng = (f"{'above' if low_open else 'at least'} {low:g}" if low is not None else "") + \
              (" and " if low is not None and high is not None else "") + \
              (f"at most {high:g}" if high is not None else "")
        raise InputError(f"{name} must be a finite number{' ' + rng if rng else ''}{what}, got {_num(value)}")
    return v


def _num(value) -> str:
    """A number for a message: ``{:.6g}`` (never a NumPy repr such as ``np.float64(0.5)``); others as repr."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return _short(repr(value), 200)
    return f"{float(value):.6g}"


def _require_finite(values: dict, what: str) -> None:
    """Refuse (exit 1) to write ``values`` if a number in them is NaN or infinite.

    ``None`` is allowed (a quantity that does not exist, e.g. the cost model
    of a trial without cost); NaN means the data could not be fitted, and an
    output file must never carry it silently.
    """
    bad = []

    def walk(v, key):
        if isinstance(v, dict):
            for k, x in v.items():
                walk(x, f"{key}.{k}" if key else str(k))
        elif isinstance(v, (list, tuple)):
            for i, x in enumerate(v):
                walk(x, f"{key}[{i}]")
        elif isinstance(v, (int, float)) and not isinstance(v, bool) or hasattr(v, "dtype"):
            import numpy as np

            arr = np.asarray(v, dtype=float) if not isinstance(v, (int, float)) else np.asarray(float(v))
            if not np.all(np.isfinite(arr)):
                bad.append(key)

    walk(values, "")
    if bad:
        shown = ", ".join(bad[:6]) + (f" and {len(bad) - 6} more" if len(bad) > 6 else "")
        raise CommandFailed(f"{what}: {shown} came out NaN or infinite; the data could not be fitted "
                            "(too few or too irregular cycles, an absurd value, a constant cost?). "
                            "Nothing was written")


# -- input -------------------------------------------------------------------
def load_trial(path, *, time="t", x="x", y="y", theta="theta", shape=None, cost=None):
    """Read a trial from ``.npz`` (written by geogait) or CSV with a header line.

    In a CSV, a column named ``cost`` is taken as the cost rate unless
    ``cost`` names another; every column other than time, pose and cost is
    a joint angle unless ``shape`` lists them. The file is read, not checked:
    the commands also run :func:`geogait.data.sanity.check_trajectory` on it.
    """
    from geogait.data.trajectory import Trajectory

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    if path.is_dir():
        raise InputError(f"{path} is a folder; give a trial file (CSV or a geogait .npz)")
    if path.suffix == ".npz":
        return Trajectory.load_npz(path)
    return Trajectory.from_csv(path, time=time, x=x, y=y, theta=theta, shape=shape,
                               cost=_cost_column(path, cost))


def _cost_column(path, cost):
    """The cost column of a CSV: ``cost`` if given, else a column named 'cost' if there is one.

    Header names are compared as the CSV reader compares them: without a
    byte-order mark, surrounding blanks or quotes, and ignoring case; the
    name is returned as the header spells it.
    """
    if cost is not None or Path(path).suffix == ".npz":
        return cost
    with open(path, newline="", encoding="utf-8", errors="replace") as fh:
        line = fh.readline(1 << 16)  # the header; a bounded read (a file with no newline is not read whole)
    for raw in line.split(","):
        name = raw.lstrip("\ufeff").strip().strip('"').strip("'").strip()
        if name.lower() == "cost":
            return name
    return None


def _read_trial(path, args, *, check: bool = True):
    """Read a trial, apply ``--time-scale`` / ``--cost-scale`` / ``--length-scale``, and check it (:func:`_check_read`).

    Impossible data raises :class:`geogait.data.sanity.MeasurementError` (exit 2);
    the softer findings (angles that look like degrees, a joint that looks
    like a cost, time that looks like milliseconds, a mirrored frame, ...)
    are printed to stderr as warnings, once each, and the command goes on.
    ``check=False`` only reads (the caller scales and checks, as ``fit`` does).

    Reading and checking run with NumPy's floating-point warnings off: an
    absurd cell (say 1e308) overflows the derivative of its column, and the
    check then refuses that cell by name; a NumPy ``RuntimeWarning`` on
    stderr (or, where warnings are errors, an "internal error") would only
    hide that message.
    """
    import numpy as np

    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        traj = load_trial(path, cost=args.cost)
    if not check:
        return traj
    (traj,) = _scaled_units([traj], args, length=True)
    _check_read([traj], path, args)
    return traj


def _scaled_units(bouts, args, *, length: bool = False):
    """The bouts with ``--time-scale`` (seconds per time unit) and ``--cost-scale`` applied, and with
    ``length``, ``--length-scale`` (file length units per body length; a number) too."""
    import dataclasses

    import numpy as np

    time_scale, cost_scale = getattr(args, "time_scale", None), getattr(args, "cost_scale", None)
    for name, v in (("--time-scale", time_scale), ("--cost-scale", cost_scale)):
        if v is not None:
            _finite(name, v, low=0.0, what=" (a positive factor)")
    scale = _length_scale(getattr(args, "length_scale", None)) if length else None
    if scale in ("body", "none"):
        raise InputError(f"--length-scale {scale} applies to midline files; give the file's length unit per body "
                         "length as a number")
    out = []
    for b in bouts:
        changes = {}
        if time_scale is not None:
            changes["t"] = np.asarray(b.t, dtype=float) * float(time_scale)
        if cost_scale is not None and b.cost_rate is not None:
            changes["cost_rate"] = np.asarray(b.cost_rate, dtype=float) * float(cost_scale)
        if scale is not None:
            changes["g"] = np.column_stack([b.g[:, :2] / scale, b.g[:, 2]])
        out.append(dataclasses.replace(b, **changes) if changes else b)
    return out


def _check_read(bouts, path, args, *, midline: bool = False) -> None:
    """The one recording check (:func:`geogait.data.sanity.check_recording`) of what a command read from ``path``.

    Impossible data raises :class:`geogait.data.sanity.MeasurementError` (exit 2);
    each soft finding (units, frames, degrees, ...) is printed once to stderr
    as ``geogait CMD: warning: PATH: ...``, and the command goes on. Run with
    NumPy's floating-point warnings off (an absurd cell is refused by name).
    """
    import numpy as np

    from geogait.data.sanity import MeasurementWarning, check_recording

    with np.errstate(over="ignore", invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", MeasurementWarning)  # printed below, as the command's own lines
        findings = check_recording(bouts, forward=getattr(args, "travel", "forward") == "forward",
                                   midline=midline, warn=False)
    for msg in findings:
        print(f"geogait {args.command}: warning: {path}: {_short(str(msg))}", file=sys.stderr, flush=True)


def _system(name: str, links: int):
    from geogait.systems import PurcellSwimmer, ThreeBranchSwimmer, TwoSliderSwimmer

    if name == "purcell":
        if not 2 <= links <= 50:
            raise InputError(f"--links must be between 2 and 50 (links of the Purcell swimmer), got {links}")
        return PurcellSwimmer(links)
    return {"two-slider": TwoSliderSwimmer, "three-branch": ThreeBranchSwimmer}[name]()


def _check_bumps(where: str, n_bumps, low: int = 1) -> None:
    """Refuse a number of bumps per joint outside ``low .. MAX_BUMPS`` (``--bumps``: ``low=MIN_BUMPS``)."""
    if isinstance(n_bumps, bool) or not isinstance(n_bumps, int) or not low <= n_bumps <= MAX_BUMPS:
        why = (f" (the bumps of the ellipse + bumps gait overlap {MIN_BUMPS}-fold, so each joint needs at least "
               f"{MIN_BUMPS})" if low == MIN_BUMPS else "")
        shown = (f"an integer of {len(str(abs(n_bumps)))} digits" if isinstance(n_bumps, int)
                 and abs(n_bumps) >= 10 ** 15 else _short(repr(n_bumps), 60))
        raise InputError(f"{where}: bumps per joint must be an integer from {low} to {MAX_BUMPS}{why}, "
                         f"got {shown}")


def _read_params(path):
    """Read a gait file: ``(parametrization, params, spec)``; a wrong file is bad input naming it.

    A gait file (written by ``propose`` and ``optimize``) is a JSON object
    with ``parametrization`` (an object with ``type``, ``shape_dim`` and
    ``n_bumps``) and ``params`` (a list of finite numbers, as many as the
    parametrization has).
    """
    import numpy as np

    from geogait.data.fileio import read_json
    from geogait.optimize.parametrize import parametrization_from_dict

    expected = ("a geogait gait file: a JSON object with 'parametrization' (an object with type, shape_dim, "
                "n_bumps) and 'params' (a list of numbers), as propose and optimize write it")
    spec = read_json(path, what="gait file")
    if not isinstance(spec, dict):
        raise InputError(f"{path} holds a JSON {_json_kind(spec)}, not {expected}")
    missing = [k for k in ("parametrization", "params") if k not in spec]
    if missing:
        raise InputError(f"{path} lacks {' and '.join(map(repr, missing))}; expected {expected}")
    desc = spec["parametrization"]
    if not isinstance(desc, dict):
        raise InputError(f"{path}: 'parametrization' is a JSON {_json_kind(desc)}; expected {expected}")
    for key in ("shape_dim", "n_bumps"):
        v = desc.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
            raise InputError(f"{path}: parametrization {key} must be a positive integer, got {_short(repr(v), 60)}")
    if isinstance(desc.get("shape_dim"), int) and desc["shape_dim"] > 1000:
        raise InputError(f"{path}: parametrization shape_dim is {_short(str(desc['shape_dim']), 20)}, not a robot's "
                         "joint count")
    if isinstance(desc.get("n_bumps"), int):
        _check_bumps(str(path), desc["n_bumps"])
    try:
        par = parametrization_from_dict(desc)
    except (GeogaitError, ValueError, TypeError, KeyError) as exc:
        raise InputError(f"{path}: its parametrization cannot be read ({_short(str(exc), 300)}); "
                         f"expected {expected}") from None
    raw = spec["params"]
    if not isinstance(raw, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in raw):
        raise InputError(f"{path}: 'params' must be a list of numbers, got a JSON {_json_kind(raw)}"
                         + ("" if not isinstance(raw, list) else " with non-numbers in it"))
    try:
        p = np.asarray(raw, dtype=float)
    except OverflowError:  # a JSON integer beyond the float range (10**400)
        raise InputError(f"{path}: 'params' holds a number beyond the float range (about 1.8e308); restore the "
                         "gait file or write a new one with propose or optimize") from None
    if p.shape != (par.n_params,):
        raise InputError(f"{path}: 'params' has {p.size} numbers; its parametrization ({type(par).__name__}, "
                         f"{par.shape_dim} joints) takes {par.n_params}")
    if not np.all(np.isfinite(p)):
        raise InputError(f"{path}: 'params' contains a non-finite number")
    return par, par.check(p), spec


def _json_kind(v) -> str:
    return {dict: "object", list: "list", str: "string", bool: "boolean", type(None): "null",
            int: "number", float: "number"}.get(type(v), type(v).__name__)


def _short(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``text`` cut to ``limit`` characters (a message never carries a chunk of a file)."""
    text = str(text)
    return text if len(text) <= limit else text[:limit] + f"... [{len(text) - limit} more characters]"


def _write_gait(path, par, p, **extra):
    """Write a gait file (JSON: parametrization, params and ``extra`` notes), atomically.

    The parameters and every number in ``extra`` must be finite: a gait file
    with NaN could not be played, and a NaN note is a result that could not
    be computed (:class:`CommandFailed`, exit 1, nothing written).
    """
    import numpy as np

    from geogait.data.fileio import write_json
    from geogait.optimize.parametrize import parametrization_to_dict

    p = np.asarray(p, dtype=float)
    if not np.all(np.isfinite(p)):
        raise CommandFailed(f"cannot write the gait file {path}: the computed gait parameters came out NaN or "
                            "infinite (the model of the trial gave no usable step)")
    _require_finite(extra, f"cannot write the gait file {path}")
    spec = {"parametrization": parametrization_to_dict(par), "params": p.tolist(), **extra}
    write_json(path, spec, indent=1, nonfinite="error")


def _gait_for(args, system):
    """The gait to drive: a named reference gait or a gait file."""
    from geogait.systems import purcell_x_extremal_gait, reciprocal_gait, serpenoid_gait

    n = system.shape_dim
    if args.gait == "auto":
        args.gait = "x-extremal" if n == 2 else "serpenoid"
    if args.gait == "x-extremal":
        if n != 2:
            raise InputError(f"--gait x-extremal is the 3-link swimmer's gait; this system has {n} joints")
        return purcell_x_extremal_gait()
    if args.gait in ("serpenoid", "reciprocal"):
        _finite("--amplitude", args.amplitude, low=0.0, high=2 * math.pi, what=" (radians)")
    if args.gait == "serpenoid":
        return serpenoid_gait(n, amplitude=args.amplitude)
    if args.gait == "reciprocal":
        return reciprocal_gait(n, range(n), amplitude=args.amplitude)
    par, p, _ = _read_params(args.gait)
    if par.shape_dim != n:
        raise InputError(f"{args.gait} is a gait for {par.shape_dim} joints; the system has {n}")
    return par.gait(p)


@contextlib.contextmanager
def _computing(what: str):
    """Report estimation failures on valid input as :class:`CommandFailed` (exit 1), not as bad input.

    Errors that say the input is bad (a wrong argument, a malformed file, an
    implausible measurement, a checkpoint of another run) pass through
    unchanged: they are exit 2.
    """
    import numpy as np

    from geogait.data.fileio import FileFormatError

    passthrough = (InputError, FileFormatError, _measurement_error(), _checkpoint_error(), _trajectory_error())
    try:
        yield
    except passthrough:
        raise
    except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
        raise CommandFailed(f"{what}: {exc}") from exc


def _measurement_error():
    from geogait.data.sanity import MeasurementError

    return MeasurementError


def _checkpoint_error():
    from geogait.optimize.optimizer import CheckpointError

    return CheckpointError


def _trajectory_error():
    from geogait.data.trajectory import TrajectoryError

    return TrajectoryError


def _print(msg, quiet=False):
    if not quiet:
        print(msg, flush=True)


# -- the output folder: a lock, and the configuration of a run --------------------
def _pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists on this machine (a process of another user counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:  # pragma: no cover - e.g. a pid out of range: not a live process
        return False
    return True


def _read_lock(lock: Path):
    """``(pid, host)`` recorded in a lock file, or ``(None, None)`` if it is empty or unreadable."""
    try:
        with open(lock, encoding="utf-8", errors="replace") as fh:
            fields = fh.read(256).split()
        return int(fields[0]), (fields[1] if len(fields) > 1 else None)
    except (OSError, ValueError, IndexError):
        return None, None


#: The name :func:`geogait.data.fileio.atomic_path` gives a temporary file: ``.<stem>-<12 hex digits>.tmp<suffix>``.
TEMP_FILE_PATTERN = re.compile(r"\A\..*-[0-9a-f]{12}\.tmp(\.[^./\\]+)?\Z")
#: Folder levels below an output folder searched for stale temporary files: the output folder, its stage
#: folders (``before/``, ``after/`` of a coverage run) and their checkpoints' ``.trials/`` folders.
TEMP_SEARCH_DEPTH = 3
#: Most directory entries looked at in that search (a huge folder is not walked whole at every run).
TEMP_SEARCH_ENTRIES = 100_000


def remove_stale_temp_files(folder, *, before: float) -> list:
    """Delete geogait's own temporary files in ``folder`` that are older than ``before``; returns their paths.

    A write through :mod:`geogait.data.fileio` goes to a temporary file that is
    renamed onto the target, or removed if the write fails or is interrupted;
    only a hard kill (SIGKILL, a power cut) leaves one behind. The next run
    that takes the folder's lock (:func:`output_lock`) calls this: no other
    geogait run can be writing there then, so a temporary file last modified
    before the lock was taken is stale. Only regular files whose names match
    :data:`TEMP_FILE_PATTERN` are removed (never a symbolic link, never
    another program's file), in ``folder`` and up to
    :data:`TEMP_SEARCH_DEPTH` levels below it (looking at no more than
    :data:`TEMP_SEARCH_ENTRIES` entries).

    Parameters
    ----------
    folder : str or os.PathLike
        The output folder.
    before : float
        A time (``time.time()`` seconds): files modified at or after it are kept.

    Returns
    -------
    list of Path
        The files removed.

    Raises
    ------
    None
        Files that cannot be read or removed are left alone.
    """
    import stat

    removed, seen = [], 0
    pending = [(Path(folder), 0)]
    while pending and seen < TEMP_SEARCH_ENTRIES:
        here, depth = pending.pop()
        try:
            entries = list(os.scandir(here))
        except OSError:
            continue
        for entry in entries:
            seen += 1
            if seen > TEMP_SEARCH_ENTRIES:
                break
            try:
                info = entry.stat(follow_symlinks=False)
            except OSError:
                continue
            if stat.S_ISDIR(info.st_mode):
                if depth + 1 <= TEMP_SEARCH_DEPTH:
                    pending.append((Path(entry.path), depth + 1))
            elif stat.S_ISREG(info.st_mode) and TEMP_FILE_PATTERN.match(entry.name) and info.st_mtime < before:
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)
                    removed.append(Path(entry.path))
    return removed


@contextlib.contextmanager
def output_lock(folder, *, command: str = "geogait", note=None):
    """Hold ``folder/.geogait.lock`` while the block runs; :class:`OutputLocked` if another run holds it.

    The lock file is created with ``O_CREAT | O_EXCL`` (atomic: of two
    processes exactly one creates it) and holds ``"<pid> <host>"``. A lock
    whose process no longer exists on this host (a run that was killed) is
    stale: it is taken over, and ``note`` (default: a line on stderr) says
    so. A lock of a live process, of another host, or one that cannot be
    read (being written, or damaged) is refused with a message saying how to
    clear it if no run is really there. On leaving, the lock is removed if it
    is still ours, and the folder too if this call created it and it is empty. Two runs that both find the same stale lock at the same
    instant could both take it over (the unlink and the create are two
    steps); a live lock is never taken. Once the lock is taken, the
    temporary files of earlier runs that were killed before they could
    remove them are deleted (:func:`remove_stale_temp_files`), with a note.
    """
    import time

    folder = Path(folder)
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    lock = folder / LOCK_FILE_NAME
    me = f"{os.getpid()} {socket.gethostname()}\n"
    note = note or (lambda msg: print(f"geogait {command}: note: {msg}", file=sys.stderr, flush=True))
    for _ in range(3):  # at most: stale lock removed, created; a race lost; refused
        try:
            fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            pid, host = _read_lock(lock)
            here = host is None or host == socket.gethostname()
            if pid is not None and here and pid != os.getpid() and not _pid_alive(pid):
                note(f"took over the stale lock {lock} of process {pid}, which no longer runs")
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(lock)
                continue
            who = ("a process whose lock cannot be read" if pid is None else
                   f"process {pid}" + ("" if here else f" on host {host}"))
            raise OutputLocked(f"{folder} is in use by another geogait run ({who}; lock file {lock}). Wait for it "
                               f"to finish or choose another --out; if no geogait run is writing there, delete "
                               f"{lock}") from None
        except OSError as exc:
            raise InputError(f"cannot create the lock file {lock} in the output folder: {exc.strerror}; "
                             "choose a writable --out") from None
        try:
            os.write(fd, me.encode())
        finally:
            os.close(fd)
        break
    else:  # pragma: no cover - three lost races in a row
        raise OutputLocked(f"{folder} is being taken by other geogait runs; try again or choose another --out")
    try:
        taken = os.stat(lock).st_mtime  # the file system's clock, as the temporary files' times
    except OSError:  # pragma: no cover - the lock file vanished at once
        taken = time.time()
    stale = remove_stale_temp_files(folder, before=min(taken, time.time()))
    if stale:
        shown = ", ".join(p.name for p in stale[:3]) + (f" and {len(stale) - 3} more" if len(stale) > 3 else "")
        note(f"removed {len(stale)} temporary file{'s' if len(stale) > 1 else ''} that an interrupted earlier run "
             f"left in {folder} ({shown})")
    try:
        yield lock
    finally:
        pid, _ = _read_lock(lock)
        if pid == os.getpid():
            with contextlib.suppress(OSError):
                os.unlink(lock)
        if created:  # a command that failed before writing leaves no empty folder behind
            with contextlib.suppress(OSError):
                folder.rmdir()


def _output_folder(args):
    """The folder a command writes into (and locks), or None (``simulate`` and ``plan`` write one file atomically)."""
    return None if args.command in ("simulate", "plan") or not getattr(args, "out", None) else Path(args.out)


def _run_config(args) -> dict:
    """What identifies an ``optimize`` run (see :data:`RUN_KEYS`, :data:`COVERAGE_RUN_KEYS`), from its command line."""
    start = args.start if args.start == "reciprocal" else str(Path(args.start).resolve())
    config = {"system": args.system, "links": args.links if args.system == "purcell" else None, "eta": args.eta,
              "alpha": args.alpha, "objective": args.objective, "start": start, "bumps": args.bumps,
              "cycles": args.cycles, "seed": args.seed}
    if args.objective == "coverage":
        goals = args.goals if args.goals in _goal_designs() else str(Path(args.goals).resolve())
        config.update(gaits=args.gaits, goals=goals, words=args.words, locked_iterations=args.locked_iterations)
    return config


def _goal_designs():
    from geogait.coverage import GOAL_DESIGNS

    return GOAL_DESIGNS


def _check_run_config(run_file: Path, mine: dict) -> None:
    """Refuse ``--resume`` when ``run_file`` records another configuration, naming both values."""
    from geogait.data.fileio import read_json

    saved = read_json(run_file, what="run configuration")
    if not (isinstance(saved, dict) and saved.get("format") == RUN_FORMAT and isinstance(saved.get("config"), dict)):
        raise InputError(f"{run_file} is not a geogait run configuration (a JSON object with format "
                         f"{RUN_FORMAT!r} and 'config'); it may be damaged: start again in another --out")
    version = saved.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or not 1 <= version <= RUN_VERSION:
        raise InputError(f"{run_file} has run-configuration version {_short(repr(version), 40)}; this geogait "
                         f"reads versions 1 to {RUN_VERSION} (written by a newer geogait, or altered): resume it "
                         "with the geogait that wrote it, or start again in another --out")
    cfg = saved["config"]
    diffs = []
    for key in RUN_KEYS + tuple(k for k in COVERAGE_RUN_KEYS if k in mine):
        if cfg.get(key, "(not recorded)") != mine[key]:
            diffs.append(f"--{key} {_short(repr(cfg.get(key, '(not recorded)')), 200)} (checkpoint) "
                         f"vs {mine[key]!r} (now)")
    if diffs:
        raise InputError(f"--resume: the run in {run_file.parent} was started with another configuration: "
                         + "; ".join(diffs) + ". Repeat the original options to continue it, or choose "
                         "another --out for a new run")


# -- commands ----------------------------------------------------------------
def _check_cycles(cycles, name="--cycles"):
    from geogait.phase.phaser import PHASER_MIN_CYCLES

    if not (math.isfinite(cycles) and PHASER_MIN_CYCLES <= cycles <= 1e6):
        raise InputError(f"{name} must be between {PHASER_MIN_CYCLES} (Phaser needs them) and 1e6, "
                         f"got {_num(cycles)}")


def cmd_demo(args):
    from geogait.cli.demo import run_demo

    if args.iterations < 1:
        raise InputError(f"--iterations must be at least 1, got {args.iterations}")
    _check_cycles(args.cycles)
    run_demo(args.out, iterations=args.iterations, cycles=args.cycles, seed=args.seed)


def cmd_simulate(args):
    import numpy as np

    from geogait.sources.runners import SimulatedTrialSource

    _finite("--cycles", args.cycles, low=0.0, high=1e6)
    _finite("--period", args.period, low=0.0, high=1e6, what=" (seconds)")
    if not 2 <= args.samples_per_cycle <= 100_000:
        raise InputError(f"--samples-per-cycle must be between 2 and 100000, got {args.samples_per_cycle}")
    if args.cycles * args.samples_per_cycle > MAX_TABLE_SETPOINTS:
        raise InputError(f"--cycles {args.cycles:g} x --samples-per-cycle {args.samples_per_cycle} is more than "
                         f"{MAX_TABLE_SETPOINTS:.0e} samples; record fewer")
    _finite("--eta", args.eta, low=0.0, low_open=False, high=10.0)
    _finite("--alpha", args.alpha, low=0.0, low_open=False, high=1e3)
    system = _system(args.system, args.links)
    gait = _gait_for(args, system)
    source = SimulatedTrialSource(system, eta=args.eta, alpha=args.alpha, period=args.period,
                                  samples_per_cycle=args.samples_per_cycle)
    traj = source.run(gait, args.cycles, np.random.default_rng(args.seed))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix == ".npz":
        traj.save_npz(out)
    else:
        traj.to_csv(out)
    d = traj.g[-1] - traj.g[0]
    _print(f"simulated {system!r}, {args.cycles} cycles of the {Path(str(args.gait)).name} gait "
           f"(eta={args.eta}, seed={args.seed}): {len(traj.t)} samples, moved "
           f"({d[0]:+.3f}, {d[1]:+.3f}) body lengths; wrote {out}", args.quiet)


def _length_scale(text):
    """``--length-scale``: "body", "none" or a positive number (None: the reader's default)."""
    if text is None or text in ("body", "none"):
        return text
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"--length-scale must be 'body', 'none' or a positive number, got {text!r}") from None
    _finite("--length-scale", value, low=0.0, what=" (the length unit of the file, per body length)")
    if not value > 0:
        raise InputError(f"--length-scale must be positive, got {value:.6g}")
    return value


def _differentiation(args):
    from geogait.data.trajectory import SavitzkyGolay

    if args.differentiation == "central":
        if args.savgol_window is not None:
            raise InputError("--savgol-window applies to --differentiation savgol only")
        return "central"
    window = 11 if args.savgol_window is None else args.savgol_window
    try:
        return SavitzkyGolay(window=window)
    except ValueError as exc:
        raise InputError(f"--savgol-window {window}: {exc}") from None


def _is_midline(path, args) -> bool:
    return bool(args.midline) or Path(str(path)).suffix.lower() == ".mat"


#: Most shape variables a midline import may give without --modes: a K-point worm skeleton gives K-1 = 48
#: tangent angles, and the connection model needs ~n^2 unknowns per phase (2401 at n = 48), far beyond a
#: few dozen cycles; 12 angles (~150 unknowns) still fit from ~30 cycles.
MAX_MIDLINE_SHAPES = 12


#: The keywords of geogait.data.midline that ``geogait fit`` sets through options, for its messages.
_MIDLINE_OPTIONS = {"variable=": "--variable ", "n_modes=": "--n-modes ", "modes=": "--modes ",
                    "length_scale=": "--length-scale ", "heading=": "--heading ", "origin=": "--origin ",
                    "toward=": "--forward ", "fps=": "--fps ", "n_modes <=": "--n-modes <="}


def _read_midline(path, args):
    """A :class:`geogait.data.recording.Recording` of a midline / keypoint file, its messages in option names."""
    from geogait.data.midline import MidlineError

    try:
        return _read_midline_file(path, args)
    except MidlineError as exc:
        text = str(exc)
        for keyword, option in _MIDLINE_OPTIONS.items():
            text = re.sub(rf"(?<![A-Za-z_]){re.escape(keyword)}", option, text)
        raise InputError(text) from None


def _read_midline_file(path, args):
    import numpy as np

    from geogait.data.midline import read_modes, read_points
    from geogait.data.recording import recording_from_midline

    rec = read_points(path, variable=args.variable)
    if args.fps is not None:
        _finite("--fps", args.fps, low=0.0, what=" (frames per second)")
        if not args.fps > 0:
            raise InputError(f"--fps must be positive, got {args.fps:.6g}")
        t = np.arange(rec.points.shape[0]) / float(args.fps)
    else:
        t = rec.times()
    modes, n_modes = None, args.n_modes
    if args.modes is None and n_modes is None and rec.points.shape[1] - 1 > MAX_MIDLINE_SHAPES:
        raise InputError(f"{path}: {rec.points.shape[1]} points per frame give {rec.points.shape[1] - 1} tangent "
                         f"angles, too many shape variables to fit (at most {MAX_MIDLINE_SHAPES}); project them on "
                         "modes: --modes FILE (e.g. eigenworms) or --modes pca, with --n-modes 4")
    if args.modes is not None:
        modes = "pca" if args.modes == "pca" else read_modes(args.modes, n_angles=rec.points.shape[1] - 1)
    elif n_modes is not None:
        modes = "pca"
    scale = _length_scale(args.length_scale)
    scale = "body" if scale is None else None if scale == "none" else scale
    return recording_from_midline(rec.points, t=t, max_gap=args.max_gap, differentiation=_differentiation(args),
                                  origin=args.origin, heading=args.heading, modes=modes, n_modes=n_modes,
                                  length_scale=scale, toward=args.forward)


def _read_dataset(args, paths=None):
    """The bouts of DATA (one or more files of one gait) and what reading them did, for ``fit``.

    Trial files (CSV, npz) are read as :func:`_read_trial` reads them and
    checked; blank or ``nan`` cells in a CSV are gaps (:mod:`geogait.data.recording`:
    runs up to ``--max-gap`` frames filled in and left out of the fit, longer
    ones split the record into bouts). Midline files (``--midline``, or any
    ``.mat``) become poses and shapes (:mod:`geogait.data.midline`), with the same
    gap handling.
    """
    import dataclasses

    import numpy as np

    from geogait.data.recording import as_bouts, recording_from_csv

    if args.max_gap < 0:
        raise InputError(f"--max-gap must be a number of frames >= 0, got {args.max_gap}")
    diff = _differentiation(args)
    scale = _length_scale(args.length_scale)
    bouts, notes, named = [], [], None
    for path in (args.data if paths is None else paths):
        names = None
        if _is_midline(path, args):
            recording = _read_midline(path, args)
            notes.append(f"{path}: midline of {recording.info.get('shape_kind')} shape "
                         f"{', '.join(recording.shape_names[:8])}{' ...' if len(recording.shape_names) > 8 else ''}; "
                         + recording.describe())
            found, names = list(recording.bouts), recording.shape_names
        else:
            if not Path(path).exists():
                raise FileNotFoundError(f"no such file: {path}")
            if Path(path).suffix == ".npz" or Path(path).is_dir():
                found = [_read_trial(path, args, check=False)]  # checked below, with the others
                if found[0].interpolated is not None:
                    notes.append(f"{path}: {int(found[0].interpolated.sum())} samples flagged as filled in")
            else:
                with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                    recording = recording_from_csv(path, max_gap=args.max_gap, cost=_cost_column(path, args.cost),
                                                   differentiation=diff)
                found, names = list(recording.bouts), recording.shape_names
                if recording.report["missing"]:
                    notes.append(f"{path}: " + recording.describe())
            if scale not in (None, "none", "body"):
                found = [dataclasses.replace(b, g=np.column_stack([b.g[:, :2] / scale, b.g[:, 2]]))
                         for b in found]
            elif scale == "body":
                raise InputError("--length-scale body applies to midline files; give the file's length unit per "
                                 "body length as a number")
            if diff != "central" and Path(path).suffix == ".npz":  # CSV bouts were built with it
                found = [dataclasses.replace(b, differentiation=diff) for b in found]
        if names is not None:  # files of one data set must name the same joints in the same order
            if named is not None and tuple(names) != tuple(named[1]):
                raise InputError(f"{path} has the shape columns {list(names)} but {named[0]} has {list(named[1])}; "
                                 "the files of one data set must record the same joints in the same order")
            named = named or (path, tuple(names))
        found = _scaled_units(found, args)  # --time-scale, --cost-scale (the length scale is applied above)
        _check_read(found, path, args, midline=_is_midline(path, args))
        bouts.extend(found)
    bouts = as_bouts(bouts, "geogait fit")  # same joints and channels in every file and bout
    bouts, dropped = _drop_short_bouts(bouts)
    if dropped:
        notes.append(dropped)
    return bouts, {"gaps": "; ".join(notes)} if notes else {}


def _drop_short_bouts(bouts):
    """Leave out bouts shorter than the phase estimator can phase (:data:`geogait.phase.phaser.SHORT_RECORD_PERIODS`
    periods of the longest bout's rhythm); returns ``(bouts, note)``."""
    from geogait.phase.phaser import SHORT_RECORD_PERIODS

    if len(bouts) < 2:
        return bouts, ""
    longest = max(bouts, key=lambda b: b.n_samples)
    period = longest.duration / max(_count_cycles([longest]), 1.0)
    keep = [b for b in bouts if b.duration >= SHORT_RECORD_PERIODS * period]
    if len(keep) == len(bouts):
        return bouts, ""
    if not keep:
        keep = [longest]
    gone = [b for b in bouts if not any(b is k for k in keep)]
    return keep, (f"{len(gone)} bout(s) shorter than {SHORT_RECORD_PERIODS:g} cycles of about {period:.3g} s left out "
                  f"({sum(b.n_samples for b in gone)} samples; a bout this short cannot be phased)")


def _command_warning(command: str):
    """``warnings.showwarning`` for a command: a warning is one line on stderr, ``geogait CMD: warning: ...``."""
    from geogait.phase.phaser import PhasePeriodWarning

    def show(message, category, filename, lineno, file=None, line=None):
        hint = (" (here: --expected-period with the cycle's period in seconds, and --section-channel on a joint "
                "at that period)" if issubclass(category, PhasePeriodWarning) else "")
        print(f"geogait {command}: warning: {_short(str(message), 600)}{hint}", file=sys.stderr, flush=True)
    return show


def _count_cycles(bouts) -> float:
    """Cycles in a data set by its shapes' spectra (:func:`geogait.data.spectra.spectral_cycles`), for refusals."""
    from geogait.data.spectra import TREND_CYCLES, spectral_cycles

    return float(spectral_cycles([b.r for b in bouts], slowest=TREND_CYCLES))


def _require_cycles(bouts, name: str, floor: float, lower: str = "", *, midline: bool = False) -> None:
    """Refuse (exit 2) a data set whose shapes' spectra count fewer than ``floor`` cycles; ``fit`` and
    ``propose`` both run it, so that a trial one refuses the other does too. ``lower`` names the option
    that lowers the floor, where there is one; ``midline`` (shapes computed from points) leaves out the
    hint about mislabelled columns."""
    counted = _count_cycles(bouts)
    if counted < floor:
        hint = ("" if midline else "; if the trial has more, check that its columns are what their names say "
                "(a joint column that drifts instead of oscillating is counted by its drift)")
        raise InputError(f"{name} holds about {counted:.1f} cycles ({sum(b.n_samples for b in bouts)} samples in "
                         f"{len(bouts)} bout(s)); fitting needs at least {floor:g}: record more cycles{lower}"
                         f"{hint}")


def _fit_phaser(args, bouts):
    """A configured Phaser from --section-channel / --expected-period, or None (the pipeline's own choice)."""
    import numpy as np

    from geogait.phase.phaser import Phaser
    from geogait.data.spectra import oscillating_channels

    if args.section_channel is None and args.expected_period is None:
        return None
    r = np.concatenate([b.r for b in bouts])
    channels = oscillating_channels(r)
    options = {}
    if args.section_channel is not None:
        n = r.shape[1]
        if not 0 <= args.section_channel < n:
            raise InputError(f"--section-channel must be a shape column index from 0 to {n - 1}, got "
                             f"{args.section_channel}")
        if args.section_channel not in channels:
            raise InputError(f"--section-channel {args.section_channel}: that joint barely moves (its swing is "
                             f"under a quarter of the largest); choose one of {channels.tolist()}")
        options["section_channel"] = int(np.flatnonzero(channels == args.section_channel)[0])
    if args.expected_period is not None:
        from geogait.phase.phaser import MIN_SAMPLES_PER_CYCLE

        _finite("--expected-period", args.expected_period, low=0.0, what=" (seconds)")
        dt = float(np.median(np.concatenate([np.diff(b.t) for b in bouts])))
        if not args.expected_period >= MIN_SAMPLES_PER_CYCLE * dt:
            raise InputError(f"--expected-period {args.expected_period:g} s is under {MIN_SAMPLES_PER_CYCLE} samples "
                             f"({MIN_SAMPLES_PER_CYCLE * dt:.4g} s at this sampling): give the cycle's period in seconds")
        options["expected_period"] = float(args.expected_period) / dt
    return Phaser(**options)


def cmd_fit(args):
    from geogait.data.fileio import write_json
    from geogait.models.modelfile import MODEL_FILE_NAME, save_models
    from geogait.phase.phaser import PHASER_MIN_CYCLES, PhaserError
    from geogait.models.fitting import fit_models, score_models
    from geogait.viz.report import model_report, validation_report
    from geogait.data.trajectory import MIN_SAMPLES
    from geogait.models.validation import DEFAULT_TAIL_FRACTION, validate

    frac = args.holdout_fraction
    if frac is not None:
        _finite("--holdout-fraction", frac, what=" (the share of DATA held out for scoring)")
        if not 0 < frac < 1:
            raise InputError(f"--holdout-fraction must be above 0 and below 1 (the share of DATA held out for "
                             f"scoring), got {frac:.6g}")
    min_cycles = None
    if args.holdout and (args.holdout_scheme != "auto" or args.folds is not None or frac is not None):
        raise InputError("--holdout scores the fit on another trial; --holdout-scheme, --folds and "
                         "--holdout-fraction choose held-out cycles of DATA instead: give one or the other")
    if args.holdout_scheme == "kfold" and frac is not None:
        raise InputError("--holdout-fraction is the share the tail scheme holds out; the kfold scheme holds out "
                         "every cycle once (--folds)")
    folds = 5 if args.folds is None else args.folds
    if args.min_cycles is not None:
        _finite("--min-cycles", args.min_cycles, low=0.0, what=" (cycles)")
        if args.min_cycles < 1:
            raise InputError(f"--min-cycles must be at least 1, got {args.min_cycles:.6g}")
        min_cycles = float(args.min_cycles)
        if min_cycles < PHASER_MIN_CYCLES:
            print(f"geogait fit: warning: --min-cycles {min_cycles:g} is below the {PHASER_MIN_CYCLES} cycles the "
                  "phase estimator needs to correct its phase reliably; expect a noisier phase and model",
                  file=sys.stderr, flush=True)
    if folds < 2:
        raise InputError(f"--folds must be at least 2, got {folds}")
    bouts, reading = _read_dataset(args)
    name = ", ".join(str(d) for d in args.data)
    floor = PHASER_MIN_CYCLES if min_cycles is None else min_cycles
    _require_cycles(bouts, name, floor, ", or lower the floor with --min-cycles (at the cost of accuracy)",
                    midline=any(_is_midline(d, args) for d in args.data))
    phaser = _fit_phaser(args, bouts)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    failing = f"could not fit models to {name}"
    validation = None
    if args.holdout:
        tests, test_reading = _read_dataset(args, [args.holdout])  # gaps as in DATA: bouts, scored together
        if test_reading.get("gaps"):
            reading["holdout_gaps"] = test_reading["gaps"]
        if tests[0].shape_dim != bouts[0].shape_dim:
            raise InputError(f"--holdout {args.holdout} has {tests[0].shape_dim} joints but DATA has "
                             f"{bouts[0].shape_dim}; score on a trial of the same robot and gait")
        test = max(tests, key=lambda b: b.n_samples)  # the plot shows the longest bout
        held = f"held-out trial {args.holdout}" + (f" ({len(tests)} bouts)" if len(tests) > 1 else "")
        with _computing(failing):
            fitted = fit_models(bouts, phaser=phaser, min_cycles=min_cycles)
            scores = score_models(fitted, tests)
            if len(tests) > 1:  # the plot's own scores, of the bout it shows
                plot_scores = score_models(fitted, test)
        final = fitted
    else:
        scheme = args.holdout_scheme
        if scheme == "auto" and frac is not None:
            scheme = "tail"  # a fraction was asked for: hold out the last part
        frac = DEFAULT_TAIL_FRACTION if frac is None else frac
        n = sum(b.n_samples for b in bouts)
        cut = int(round(n * (1 - frac)))
        if scheme != "kfold" and min(cut, n - cut) < MIN_SAMPLES:
            raise InputError(f"--holdout-fraction {frac:.6g} of the {n} samples of {name} leaves {cut} to fit "
                             f"and {n - cut} to score; each part needs at least {MIN_SAMPLES} samples (and the fit "
                             "several cycles): choose a fraction nearer 0.3, or give --holdout")
        if scheme == "tail":
            failing += f" (fitted on the first {100 * (1 - frac):.0f} % of the cycles, --holdout-fraction {frac:.6g})"
        try:
            with _computing(failing):
                validation = validate(bouts, scheme=scheme, folds=folds, fraction=frac, min_cycles=min_cycles,
                                      phaser=phaser)
        except InputError as exc:
            for word, option in (("fraction", "--holdout-fraction"), ("folds", "--folds")):
                if word in str(exc):
                    raise InputError(f"{option}: {exc}") from None
            raise
        except CommandFailed as exc:
            cause = exc.__cause__
            if isinstance(cause, PhaserError) and "min_cycles" in str(cause):
                raise InputError(f"{name}: {cause} (the floor: --min-cycles)") from None
            raise
        final = validation.fitted
        held = validation.describe()
        scores = {"gamma_abs": validation.gamma_abs, "gamma_rms": validation.gamma_rms,
                  "cost_gamma_abs": validation.cost_gamma_abs}
    total = float(sum(b.duration for b in bouts))
    cycles = total / final.gait.period
    numbers = {"cycles": cycles, "period_s": final.gait.period,
               "gamma_abs": dict(zip(final.group.velocity_names, map(float, scores["gamma_abs"]), strict=True)),
               "gamma_rms": dict(zip(final.group.velocity_names, map(float, scores["gamma_rms"]), strict=True)),
               "cost_gamma_abs": scores["cost_gamma_abs"]}
    _require_finite(numbers, f"could not fit models to {name}")  # before anything is written
    model_file = out / MODEL_FILE_NAME
    save_models(final, model_file)
    title = f"model fitted to {', '.join(Path(str(d)).name for d in args.data)}"
    if validation is None:
        png = model_report(fitted, test, scores if len(tests) == 1 else plot_scores, out / "fit.png", title=title)
    else:
        png = validation_report(validation, out / "fit.png", title=title)
    summary = {"data": [str(d) for d in args.data] if len(args.data) > 1 else str(args.data[0]),
               "samples": int(sum(b.n_samples for b in bouts)), "bouts": len(bouts), "cycles": cycles,
               "period_s": final.gait.period, "shape_dim": bouts[0].r.shape[1],
               "phase_channels": final.channels.tolist(), "has_cost": bouts[0].cost_rate is not None,
               "held_out": held, "holdout_scheme": "file" if validation is None else validation.scheme,
               "gamma_abs": numbers["gamma_abs"], "gamma_rms": numbers["gamma_rms"],
               "cost_gamma_abs": scores["cost_gamma_abs"], "reading": reading, "model": str(model_file),
               "plot": png}
    write_json(out / "fit.json", summary, nonfinite="error")
    g = summary["gamma_abs"]
    gaps = "" if not reading.get("gaps") else "\n  " + reading["gaps"]
    _print(f"fitted {summary['shape_dim']} joints, {cycles:.1f} cycles in {len(bouts)} bout(s), period "
           f"{final.gait.period:.4g} s{gaps}\n"
           f"  held-out Gamma ({held}): " + ", ".join(f"{k} {v:.3f}" for k, v in g.items())
           + ("" if scores["cost_gamma_abs"] is None else f", cost {scores['cost_gamma_abs']:.3f}")
           + f"\n  wrote {model_file}, {out / 'fit.json'}, {png}", args.quiet)


def _propose_limits(args, traj, n: int):
    """The limits of the set-point table: from the trial, with ``--joint-limits`` / ``--max-rate`` overriding.

    Returns ``(limits, origin)``; ``limits`` is a :class:`geogait.sources.hardware.source.JointLimits`
    of ``n`` joints, ``origin`` says where each part came from (printed).
    """
    import dataclasses

    import numpy as np

    from geogait.sources.hardware.source import limits_from_trajectory

    need_trial = args.joint_limits is None or args.max_rate is None
    base = None
    if need_trial:
        from geogait.data.sanity import limits_trajectory

        traj, why = limits_trajectory(traj)  # commanded set-points only if they hold no glitch
        if why:
            print(f"geogait {args.command}: warning: {args.data}: {_short(why)}", file=sys.stderr, flush=True)
        # an absurd commanded set-point overflows its rate: the limits come out huge or infinite, and
        # check_plausible_limits refuses them with a message (not a NumPy RuntimeWarning)
        with np.errstate(over="ignore", invalid="ignore"):
            base = limits_from_trajectory(traj, margin=args.limit_margin, rate_factor=args.rate_factor)
        if np.asarray(base.lower).shape != (n,):
            raise InputError(f"{args.data} has {np.asarray(base.lower).size} actuated joints but the gait drives "
                             f"{n}; give both --joint-limits and --max-rate (they apply to every joint)")
    parts = []
    if args.joint_limits is None:
        lower, upper = np.asarray(base.lower, dtype=float), np.asarray(base.upper, dtype=float)
        parts.append(f"joint range of the trial +- {args.limit_margin:g} rad")
    else:
        lim = args.joint_limits
        lo, hi = (-abs(lim[0]), abs(lim[0])) if len(lim) == 1 else (lim[0], lim[1])
        for name, v in (("--joint-limits", lo), ("--joint-limits", hi)):
            _finite(name, v)
        if len(lim) == 1 and not lim[0] > 0:
            raise InputError(f"--joint-limits L means (-L, L) and must be positive, got {lim[0]:.6g}")
        if not lo < hi:
            raise InputError(f"--joint-limits LOW HIGH needs LOW < HIGH, got {lo:.6g} {hi:.6g}")
        lower, upper = np.full(n, float(lo)), np.full(n, float(hi))
        parts.append("--joint-limits")
    if args.max_rate is None:
        max_rate = np.asarray(base.max_rate, dtype=float)
        parts.append(f"{args.rate_factor:g} x the trial's peak joint speed")
    else:
        _finite("--max-rate", args.max_rate, low=0.0, what=" (rad/s)")
        max_rate = np.full(n, float(args.max_rate))
        parts.append("--max-rate")
    if base is not None:
        limits = dataclasses.replace(base, lower=lower, upper=upper, max_rate=max_rate)
    else:
        from geogait.sources.hardware.source import JointLimits

        limits = JointLimits(lower=lower, upper=upper, max_rate=max_rate)
    return limits, "; ".join(parts)


def cmd_propose(args):
    import numpy as np

    from geogait.sources.hardware.source import (check_plausible_gait, check_plausible_limits, periodic_rows, setpoint_table,
                           write_setpoint_table)
    from geogait.optimize.objectives import PenalizedDisplacement
    from geogait.optimize.optimizer import GaitOptimizer
    from geogait.optimize.parametrize import EllipseBumps
    from geogait.models.fitting import fit_models
    from geogait.optimize.predict import model_phases

    # every number first: a bad option is refused before the trial is read or anything is fitted
    if args.joint_limits is not None and len(args.joint_limits) not in (1, 2):
        raise InputError(f"--joint-limits takes L or LOW HIGH, got {len(args.joint_limits)} numbers")
    _finite("--threshold", args.threshold, low=MIN_THRESHOLD, low_open=False, high=MAX_THRESHOLD,
            what=" (the Mahalanobis step threshold; the thesis uses 9.5)")
    _finite("--rate", args.rate, low=0.0, high=MAX_SETPOINT_RATE, what=" Hz")
    _finite("--table-cycles", args.table_cycles, low=0.0)
    if args.period is not None:
        _finite("--period", args.period, low=0.0, what=" (seconds)")
    _finite("--limit-margin", args.limit_margin, low=0.0, low_open=False, high=math.pi, what=" rad")
    _finite("--rate-factor", args.rate_factor, low=0.0, high=100.0)
    _check_bumps("--bumps", args.bumps, low=MIN_BUMPS)
    if args.period is not None:
        _check_table_size(args, args.period)

    traj = _read_trial(args.data, args)  # scaled and checked as fit reads and checks its trials
    from geogait.phase.phaser import PHASER_MIN_CYCLES

    _require_cycles([traj], str(args.data), PHASER_MIN_CYCLES)  # the floor fit applies: both refuse alike
    n = traj.r.shape[1]
    objective = make_objective(args.objective)
    if not isinstance(objective, PenalizedDisplacement) and traj.cost_rate is None:
        raise InputError(f"--objective {args.objective} needs a cost-rate column (e.g. 'cost', the power); "
                         f"{args.data} has none. Give --cost COLUMN or use --objective forward")
    limits, limits_origin = _propose_limits(args, traj, n)
    check_plausible_limits(limits, where=f"the set-point limits ({limits_origin})")
    if args.params:
        par, p0, _ = _read_params(args.params)
        if par.shape_dim != n:
            raise InputError(f"{args.params} is a gait for {par.shape_dim} joints; {args.data} has {n}")
        origin = f"the gait in {args.params}"
        # the gait that was commanded must be one a robot can play (an amplitude of 50 rad is not); it
        # is judged by the absolute bounds only, since the robot's own clamp may have bent it on the trial
        period0 = args.period if args.period else _trial_period(traj)
        check_plausible_gait(par.gait(p0), None, period=period0,
                             where=f"the gait in --params {args.params}")
    else:  # the gait as executed, estimated from the trial, in the bump parametrization
        par = EllipseBumps(n, args.bumps)
        with _computing(f"could not estimate the gait of {args.data}"):
            gait = fit_models(traj).gait
        phi = model_phases(256)
        p0 = par.fit(phi, gait.theta(phi))
        origin = "the gait as executed (estimated from the trial)"
    source = _ReadTrialSource(traj)  # the trial as read, scaled and checked (not the file read again)
    opt = GaitOptimizer(source, par, objective, iterations=1, progress=False, threshold=args.threshold,
                        adaptive=False, backtrack=True)
    with _computing(f"could not propose a gait from {args.data}"):
        p1, rec = opt.step(p0, np.random.default_rng(0))
    if rec.get("step_note"):  # the model's predicted gain was implausible: the step was shortened (issue 25)
        print(f"geogait propose: warning: {args.data}: {rec['step_note']}", file=sys.stderr, flush=True)
    numbers = {k: rec[k] for k in ("measured_objective", "predicted_objective", "predicted_next", "step_size",
                                   "mahalanobis_limit", "cycles")}
    _require_finite(numbers, f"could not propose a gait from {args.data} (objective {args.objective})")
    _require_finite({"next parameters": np.asarray(p1, dtype=float)}, f"could not propose a gait from {args.data}")
    period = args.period if args.period else float(traj.duration / rec["cycles"])
    _finite("the period of the trial", period, low=0.0, what=" (seconds; give --period)")
    _check_table_size(args, period)
    gait1 = par.gait(p1)
    # the proposal must be one the clamp only trims (within the tolerances of check_plausible_gait, as
    # HardwareTrialSource demands before it sends anything): a runaway step is refused, not flattened
    check_plausible_gait(gait1, limits, period=period, where="the proposed gait")
    # whole rows span exactly one period (periodic_rows: the played rate is rows / period, at least --rate), so
    # the repeated table plays the proposed period, not one rounded up to whole rows of 1 / --rate (issue 25)
    rows = periodic_rows(period, args.rate)
    t, raw = setpoint_table(gait1, period=period, rate=args.rate, cycles=args.table_cycles, periodic=True)
    r = _periodic_clamp(raw, period / rows, limits)  # the table is played over and over: safe when repeated
    clamped = int(np.count_nonzero(np.any(r != raw, axis=1)))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    limits_note = {**limits.to_dict(), "from": limits_origin, "clamped_setpoints": clamped,
                   "setpoints": int(len(t)), "periodic": True, "before_playing": BEFORE_PLAYING}
    table_note = {"rate_hz": rows / period, "requested_rate_hz": float(args.rate), "row_interval_s": period / rows,
                  "rows_per_cycle": rows, "played_period_s": rows * (period / rows), "cycles": len(t) / rows}
    extra = dict(objective=args.objective, period_s=period, table=table_note,
                 measured_objective=rec["measured_objective"],
                 predicted_objective=rec["predicted_objective"], predicted_next=rec["predicted_next"],
                 step_size=rec["step_size"], source=str(args.data), started_from=origin, limits=limits_note,
                 step_note=rec.get("step_note", ""))
    _require_finite(extra, f"could not propose a gait from {args.data}")
    write_setpoint_table(out / "setpoints.csv", t, r)
    _write_gait(out / "params.json", par, p1, **extra)
    _print(f"from {origin}:\n  {args.objective} measured on the trial {rec['measured_objective']:.4g}, "
           f"model {rec['predicted_objective']:.4g}; proposed gait predicted {rec['predicted_next']:.4g} "
           f"(step {rec['step_size']:.3g}; the full step reaches Mahalanobis distance {rec['mahalanobis_limit']:.3g})\n"
           f"  {limits.describe()} ({limits_origin}); {clamped} of {len(t)} set-points clamped\n"
           f"  wrote {out / 'setpoints.csv'} ({len(t)} set-points at {rows / period:.6g} Hz, {rows} per cycle "
           f"of {period:.6g} s) "
           f"and {out / 'params.json'} (pass it as --params next time)", args.quiet)


class _ReadTrialSource:
    """A trial source that returns the trial ``propose`` has read, scaled and checked (a recorded trial
    cannot be commanded: the gait given to :meth:`run` is ignored, as
    :class:`geogait.sources.runners.RecordedTrialSource` ignores it)."""

    def __init__(self, trajectory):
        self.trajectory = trajectory

    def run(self, gait, cycles, rng):
        """Return the trial (``gait``, ``cycles`` and ``rng`` are not used)."""
        return self.trajectory


def _periodic_clamp(raw, dt: float, limits, *, max_copies: int | None = None):
    """The set-point table ``raw`` clamped so that it is safe when played over and over.

    :func:`geogait.sources.hardware.source.safety_clamp` limits the rate from one row to the
    next, but not from the last row back to the first, where a repeated table
    continues. So the clamp is run over ``k = 2 .. max_copies`` copies of the
    table in a row (the clamp of copy ``k`` starting from the last row of copy
    ``k - 1``, which is the clamp of the concatenation, without holding it) and
    the last copy is kept as soon as its wrap-around step (last row -> first
    row) is within ``max_rate * dt`` (relative tolerance
    :data:`PERIODIC_RATE_RTOL`) and its rows within the limits: the limiter has
    reached a periodic steady state, and every step of the repeated table is
    within the limits and the rate. If it has not after ``max_copies`` copies,
    the table is refused (:class:`~geogait.errors.InputError`, exit 2).
    ``max_copies`` defaults to :data:`PERIODIC_CLAMP_COPIES`.
    """
    import numpy as np

    from geogait.sources.hardware.source import safety_clamp

    max_copies = PERIODIC_CLAMP_COPIES if max_copies is None else int(max_copies)
    lo, hi, mr = (np.asarray(getattr(limits, k), dtype=float) for k in ("lower", "upper", "max_rate"))
    step = mr * dt
    y = safety_clamp(raw, dt, lo, hi, mr)
    wrap = np.abs(y[0] - y[-1])
    for _ in range(2, max_copies + 1):
        y = safety_clamp(raw, dt, lo, hi, mr, start=y[-1])
        wrap = np.abs(y[0] - y[-1])
        if np.all(wrap <= step * (1 + PERIODIC_RATE_RTOL)) and np.all(y >= lo) and np.all(y <= hi):
            return y
    j = int(np.argmax(wrap / step))
    raise InputError(f"the set-point table cannot be made safe to repeat: after clamping {max_copies} copies in a "
                     f"row, joint {j} still steps {wrap[j]:.6g} rad from the last set-point back to the first "
                     f"(at most {step[j]:.6g} rad, {mr[j]:.6g} rad/s x {dt:.6g} s, allowed); lengthen --period, "
                     "raise --max-rate if the robot is that fast, or take a smaller --threshold")


def _trial_period(traj) -> float:
    """The trial's mean period from its estimated phase (for checks before the step)."""
    from geogait.models.fitting import fit_models

    with _computing("could not estimate the period of the trial"):
        return float(fit_models(traj).gait.period)


def _check_table_size(args, period: float) -> None:
    k = args.table_cycles * period * args.rate
    if not k + 1 <= MAX_TABLE_SETPOINTS:
        raise InputError(f"--table-cycles {args.table_cycles:g} x period {period:.4g} s x --rate {args.rate:g} Hz "
                         f"is {k:.3g} set-points, more than the {MAX_TABLE_SETPOINTS:.0e} a table may hold; lower "
                         f"--rate or --table-cycles (a robot repeats a one-cycle table)")


def _check_checkpoint(opt, checkpoint: Path, seed) -> None:
    """Read ``checkpoint`` as ``--resume`` will (:meth:`GaitOptimizer.load_checkpoint`), so that a damaged or
    crafted file is bad input naming it.

    ``load_checkpoint`` validates the file whole and raises
    :class:`~geogait.optimize.optimizer.CheckpointError` or
    :class:`~geogait.data.fileio.FileFormatError` with a message that already
    names the file; those pass through as they are (exit 2). Any other error
    of a malformed file is reported the same way, once, naming the file.
    """
    import numpy as np

    from geogait.optimize.optimizer import CheckpointError

    try:
        opt.load_checkpoint(np.random.default_rng(seed))
    except GeogaitError:  # CheckpointError, FileFormatError: they name the file already
        raise
    except (KeyError, IndexError, AttributeError, TypeError, ValueError, OverflowError) as exc:
        raise CheckpointError(f"checkpoint {checkpoint} is damaged or not a geogait checkpoint "
                              f"({type(exc).__name__}: {_short(str(exc), 200)}); restore it, or start again "
                              "without --resume in another --out") from None


def cmd_optimize(args):
    from geogait.data.fileio import write_json
    from geogait.optimize.optimizer import GaitOptimizer
    from geogait.optimize.parametrize import EllipseBumps
    from geogait.viz.report import optimization_report, run_summary
    from geogait.sources.runners import SimulatedTrialSource

    if args.iterations < 1:
        raise InputError(f"--iterations must be at least 1, got {args.iterations}")
    _check_cycles(args.cycles)
    _finite("--eta", args.eta, low=0.0, low_open=False, high=10.0)
    _finite("--alpha", args.alpha, low=0.0, low_open=False, high=1e3)
    system = _system(args.system, args.links)
    n = system.shape_dim
    out = Path(args.out)
    if args.objective == "coverage":
        return _optimize_coverage(args, system, out)
    if args.bumps is None:
        args.bumps = DEFAULT_OPTIMIZE_BUMPS
    _check_bumps("--bumps", args.bumps, low=MIN_BUMPS)
    checkpoint, run_file = out / "checkpoint.json", out / RUN_FILE_NAME
    if checkpoint.exists() and not args.resume:
        raise InputError(f"{checkpoint} exists: pass --resume to continue that run, or choose another --out")
    config = _run_config(args)
    if args.resume and checkpoint.exists():
        if not run_file.exists():
            raise InputError(f"--resume: {checkpoint} has no {RUN_FILE_NAME} beside it, so its --system, --cycles, "
                             "... cannot be checked against this command; start again in another --out")
        _check_run_config(run_file, config)
    elif args.resume and run_file.exists():  # interrupted before its first checkpoint: still the same run
        _check_run_config(run_file, config)
    if args.start == "reciprocal":
        par = EllipseBumps(n, args.bumps)
        p0 = par.reciprocal(range(min(n, 2)), 1.0)
    else:
        par, p0, _ = _read_params(args.start)
        if par.shape_dim != n:
            raise InputError(f"{args.start} is a gait for {par.shape_dim} joints; the system has {n}")
    objective = make_objective(args.objective)
    source = SimulatedTrialSource(system, eta=args.eta, alpha=args.alpha)
    out.mkdir(parents=True, exist_ok=True)
    opt = GaitOptimizer(source, par, objective, iterations=args.iterations, cycles=args.cycles,
                        checkpoint=checkpoint, progress=not args.quiet)
    if args.resume and checkpoint.exists():
        _check_checkpoint(opt, checkpoint, args.seed)
    else:
        write_json(run_file, {"format": RUN_FORMAT, "version": RUN_VERSION, "command": "optimize",
                              "config": config}, indent=1)
    with _computing("the optimisation failed (the checkpoint keeps the iterations done)"):
        res = opt.run(p0, seed=args.seed, resume=args.resume)
    summary = run_summary(system, par, objective, res)
    summary.update(system=repr(system), objective=args.objective, seed=args.seed)
    _require_finite({k: summary[k] for k in ("true_efficiency", "true_objective", "cycles_used")},
                    f"the optimisation in {out} (the checkpoint keeps the iterations done)")
    png = optimization_report(res, par, out / "optimize.png", title=f"{system!r}: {args.objective}",
                              true_objective=summary["true_efficiency"])
    _write_gait(out / "final_gait.json", par, res.x, objective=args.objective)
    summary.update(plot=png, final_gait=str(out / "final_gait.json"))
    write_json(out / "optimize.json", summary, nonfinite="null")  # a trial's NaN measurement is recorded as null
    _print(f"{res.nit} iterations, {summary['cycles_used']:.0f} cycles: true efficiency "
           f"{summary['true_efficiency'][0]:.4f} -> {summary['true_efficiency'][-1]:.4f}; "
           f"wrote {png}, {out / 'optimize.json'}, {out / 'final_gait.json'}", args.quiet)


def _read_goals(spec: str):
    """A built-in goal design by name, or a goal file (JSON: ``goals`` [[x, y, theta], ...], ``weights``)."""
    from geogait.coverage import CoverageError, GoalSet, goal_design
    from geogait.data.fileio import read_json

    if spec in _goal_designs():
        return goal_design(spec)
    path = Path(spec)
    if not path.is_file():
        raise InputError(f"--goals {spec!r} is neither a built-in design ({', '.join(sorted(_goal_designs()))}) "
                         "nor a goal file")
    data = read_json(path, what="goal file")
    if not isinstance(data, dict):
        raise InputError(f"{path} is not a goal file: expected a JSON object with 'goals' (a list of "
                         "[x, y, theta]) and 'weights'")
    data.setdefault("weights", [1.0] * len(data.get("goals", []) or []))
    try:
        return GoalSet.from_dict({**data, "name": str(data.get("name", path.stem))})
    except CoverageError as exc:
        raise InputError(f"{path}: {exc}") from None


def _optimize_coverage(args, system, out: Path):
    """``optimize --objective coverage``: a gait library for coverage (Ch. III), optionally with a locked joint."""
    import numpy as np

    from geogait.coverage.plots import library_report
    from geogait.coverage.study import optimize_library
    from geogait.data.fileio import write_json
    from geogait.optimize.parametrize import parametrization_to_dict

    if args.start != "reciprocal":
        raise InputError("--objective coverage starts from the thesis's sines (§3.7: each gait a sine on its own "
                         "random joint); --start FILE is for the single-gait objectives")
    if args.bumps is not None:
        raise InputError("--objective coverage uses the base-point gaits of eqs. 3.10-3.12 (N_o = 18, f = 3); "
                         "leave out --bumps")
    for name, v, low, high in (("--gaits", args.gaits, 1, MAX_GAITS), ("--words", args.words, 1, MAX_WORDS_LENGTH),
                               ("--locked-iterations", args.locked_iterations, 0, 10_000)):
        if not low <= v <= high:
            raise InputError(f"{name} must be an integer from {low} to {high}, got {v}")
    n_words = sum((2 * args.gaits) ** k for k in range(1, args.words + 1))
    if n_words > MAX_LIBRARY_WORDS:
        raise InputError(f"--gaits {args.gaits} with --words {args.words} makes {n_words:.3g} words per goal, more "
                         f"than {MAX_LIBRARY_WORDS:.0e}; take fewer gaits or shorter words (the thesis: 3 and 4)")
    if args.locked_iterations and system.shape_dim < 2:
        raise InputError(f"--locked-iterations: {system!r} has one joint; locking it leaves none")
    goals = _read_goals(args.goals)
    first, run_file = out / "before" / "checkpoint.json", out / RUN_FILE_NAME
    if first.exists() and not args.resume:
        raise InputError(f"{first} exists: pass --resume to continue that run, or choose another --out")
    config = _run_config(args)
    if args.resume and run_file.exists():
        _check_run_config(run_file, config)
    elif args.resume and first.exists():
        raise InputError(f"--resume: {first} has no {RUN_FILE_NAME} beside it, so its options cannot be checked "
                         "against this command; start again in another --out")
    out.mkdir(parents=True, exist_ok=True)
    if not run_file.exists():
        write_json(run_file, {"format": RUN_FORMAT, "version": RUN_VERSION, "command": "optimize",
                              "config": config}, indent=1)
    with _computing("the library optimisation failed (the checkpoints in --out keep the iterations done)"):
        res = optimize_library(system, goals, n_gaits=args.gaits, k=args.words, iterations=args.iterations,
                               locked_iterations=args.locked_iterations, cycles=args.cycles, seed=args.seed,
                               out=out, progress=not args.quiet, eta=args.eta, alpha=args.alpha)
    stages = [st for st in (res["before"], res["after"]) if st is not None]
    last = stages[-1]
    best_record = last.result.records[int(last.result.best_iteration)]
    library = {"format": "geogait-library", "version": 1, "group": goals.group.name, "goals": goals.name,
               "words": args.words, "system": repr(last.system),
               "parametrization": parametrization_to_dict(last.parametrization),
               "gaits": np.asarray(last.best).tolist(),
               "nets": best_record["measured_net"], "true_nets": last.best_nets.tolist(),
               "locked_joint": res["locked_joint"], "locked_value": res["locked_value"]}
    _require_finite({"nets": library["nets"], "gaits": library["gaits"]},
                    f"the library optimisation in {out} (the checkpoints keep the iterations done)")
    write_json(out / "library.json", library, indent=1, nonfinite="error")
    png = library_report(stages, out / "optimize.png", title=f"{system!r}\ncoverage of {goals.name} "
                         f"({len(goals)} goals), {args.gaits} gaits, words of <= {args.words}", k=args.words)
    summary = {"system": repr(system), "objective": "coverage", "goals": goals.name, "n_goals": len(goals),
               "gaits": args.gaits, "words": args.words, "seed": args.seed,
               "h_measured": np.concatenate([st.h_measured for st in stages]).tolist(),
               "h_true": np.concatenate([st.h_true for st in stages]).tolist(),
               "h_best_true": [st.h_best for st in stages], "locked_joint": res["locked_joint"],
               "plot": png, "library": str(out / "library.json")}
    write_json(out / "optimize.json", summary, nonfinite="null")
    h = summary["h_true"]
    _print(f"{len(h)} iterations of {args.gaits} trials: exact h_{args.words} {h[0]:.4f} -> "
           f"{stages[-1].h_best:.4f} (recommended library)"
           + (f"; joint {res['locked_joint']} locked after iteration {args.iterations}" if res["after"] else "")
           + f"; wrote {png}, {out / 'optimize.json'}, {out / 'library.json'}", args.quiet)


#: Longest plan ``plan --max-letters`` accepts (cycles): each letter is one search step over the words of
#: --horizon letters (~1000 words for 3 gaits and 4 letters, well under a millisecond), so 10^5 letters stay
#: within a minute, and no robot runs 10^5 cycles toward one goal without replanning.
MAX_PLAN_LETTERS = 100_000


def _check_output_file(option: str, out) -> Path:
    """The output file ``out`` of ``option``, checked before the command computes anything.

    Its folder must exist and be writable, and ``out`` must not be a folder, so
    that a long computation never ends in "No such file or directory" naming
    a temporary file. Returns ``out`` as a ``Path``; raises
    :class:`~geogait.errors.InputError` naming the option and the fix.
    """
    out = Path(out)
    folder = out.parent
    if out.is_dir():
        raise InputError(f"{option} {out} is a folder; give a file name (e.g. {out / 'plan.json'})")
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise InputError(f"{option} {out}: the folder {folder} {what}; create it first (mkdir -p {folder}) "
                         f"or choose another {option}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{option} {out}: the folder {folder} is not writable; choose another {option}")
    return out


def cmd_plan(args):
    """``plan LIBRARY --goal X Y THETA``: the letters of a library that reach a distant pose.

    The output file, the goal and the library are checked before the search:
    a missing ``--out`` folder, a library of an unknown version or with
    implausible nets or gaits (:func:`geogait.coverage.read_library`), a goal
    heading beyond :data:`geogait.coverage.goals.MAX_GOAL_HEADING` and a goal
    beyond the library's reach (:func:`geogait.coverage.check_goal_reach`:
    further than ``--max-letters`` cycles of the library's longest motion per
    cycle) are input faults (exit 2).
    """
    import numpy as np

    from geogait.coverage import CoverageError, check_goal_reach, plan_word, read_library
    from geogait.coverage.goals import MAX_GOAL_HEADING  # the bound of goal files too (one bound for both)
    from geogait.data.fileio import write_json

    if not all(math.isfinite(x) for x in args.goal):
        raise InputError(f"--goal must be three finite numbers x y theta, got {args.goal}")
    if abs(args.goal[2]) > MAX_GOAL_HEADING:
        raise InputError(f"--goal theta {args.goal[2]:.6g} rad is more than {MAX_GOAL_HEADING / (2 * math.pi):.0f} "
                         "turns (MAX_GOAL_HEADING); give the goal heading in radians (within a turn)")
    if not 1 <= args.horizon <= 8:
        raise InputError(f"--horizon must be an integer from 1 to 8, got {args.horizon}")
    if not 1 <= args.max_letters <= MAX_PLAN_LETTERS:
        raise InputError(f"--max-letters must be an integer from 1 to {MAX_PLAN_LETTERS}, got {args.max_letters}")
    out = _check_output_file("--out", args.out) if args.out else None
    lib = read_library(args.library)
    goal = np.asarray(args.goal, dtype=float)
    try:
        check_goal_reach(lib["nets"], goal, max_letters=args.max_letters)
        plan = plan_word(lib["nets"], goal, horizon=args.horizon, max_letters=args.max_letters)
    except CoverageError as exc:
        raise InputError(f"{args.library}: {exc}" + (" (--max-letters)" if "longer plan" in str(exc) else ""))\
            from None
    result = {"goal": list(args.goal), "letters": list(plan.letters), "labels": list(plan.labels),
              "reached": np.asarray(plan.reached).tolist(), "error": float(plan.error),
              "converged": bool(plan.converged), "message": plan.message}
    if out is not None:
        write_json(out, result, indent=1, nonfinite="null")
    print(f"{len(plan.letters)} cycles: {' '.join(plan.labels) or '(none)'}\nreaches "
          f"{np.round(np.asarray(plan.reached), 4).tolist()}, pose error {plan.error:.4f} ({plan.message})"
          + (f"\nwrote {out}" if out is not None else ""), flush=True)


#: Grid points per axis that ``geometry`` accepts (the fields are evaluated at n^2 shapes).
GEOMETRY_GRID_RANGE = (11, 401)


def cmd_geometry(args):
    import numpy as np

    from geogait.geometry.fields import ShapeSlice
    from geogait.geometry.study import GEOMETRY_SYSTEMS, geometry_system, model_geometry, system_geometry

    out = Path(args.out)
    if args.target not in GEOMETRY_SYSTEMS:
        path = Path(args.target)
        if not path.is_file():
            raise InputError(f"{args.target!r} is neither a built-in system ({', '.join(sorted(GEOMETRY_SYSTEMS))}) "
                             "nor a model file")
        from geogait.models.modelfile import load_models

        fitted = load_models(path)
        with _computing(f"could not compute the curvature of the model in {path}"):
            summary = model_geometry(fitted.connection, out, name="model_geometry")
        _print(f"curvature along the gait of {path} at {len(summary['phases'])} phases; wrote {summary['png']}, "
               f"{summary['json']}", args.quiet)
        return
    lo, hi = GEOMETRY_GRID_RANGE
    if not lo <= args.grid <= hi:
        raise InputError(f"--grid must be between {lo} and {hi} points per axis, got {args.grid}")
    system, extent = geometry_system(args.target)
    if args.extent is not None:
        _finite("--extent", args.extent, low=0.0, high=100.0, what=" (half-width of the shape region, radians "
                "or body lengths)")
        extent = args.extent
    n = system.shape_dim
    axes = tuple(args.axes) if args.axes is not None else (0, 1)
    if any(not 0 <= a < n for a in axes) or axes[0] == axes[1]:
        raise InputError(f"--axes must be two different shape indices in 0..{n - 1}, got {list(axes)}")
    center = np.zeros(n) if args.center is None else np.asarray(args.center, dtype=float)
    if center.shape != (n,) or not np.all(np.isfinite(center)):
        raise InputError(f"--center must give {n} finite shape values, got {args.center}")
    with _computing(f"could not compute the geometry of {args.target}"):
        summary = system_geometry(system, out, extent=extent, n=args.grid, frame=args.frame,
                                  plane=ShapeSlice(center, axes), part=args.part)
    found = [k for k, v in summary["components"].items() if v.get("enclosed_integral") is not None]
    _print(f"{args.target}: fields and curvature over [{-extent:.3g}, {extent:.3g}]^2 ({args.frame} frame); "
           f"extremal gaits for {', '.join(found) or 'no component'}; wrote {summary['png']}, {summary['json']}",
           args.quiet)


def cmd_reproduce(args):
    from geogait.experiments import run_experiment

    if args.jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {args.jobs}")
    figures = run_experiment(args.figure, args.size, out_dir=args.out, seed=args.seed,
                             jobs=args.jobs, backend=args.backend)
    print(f"{args.figure} ({args.size}): wrote {figures['png']} and {figures['json']} "
          f"in {figures.get('wall_time_s', float('nan')):.1f} s")


# -- parser ------------------------------------------------------------------
def _add_csv_options(p):
    p.add_argument("--cost", default=None,
                   help="CSV column with the cost rate (power); default: a column named 'cost' if present "
                   "(any case, quotes and a byte-order mark ignored)")


def _add_unit_options(p, *, length: bool = False):
    """``--time-scale``, ``--cost-scale`` and ``--travel`` (and with ``length``, ``--length-scale``): the units
    and the direction of travel of a trial file."""
    p.add_argument("--time-scale", type=float, default=None,
                   help="seconds per time unit of the file (e.g. 0.001 for milliseconds; default: seconds)")
    p.add_argument("--cost-scale", type=float, default=None,
                   help="factor on the cost column (e.g. 0.001 for mW, to W; default: as recorded)")
    p.add_argument("--travel", choices=("forward", "any"), default="forward",
                   help="how the body moves: 'forward' (default) warns when it travels sideways or backwards "
                   "to its heading (a rotated frame or a tail-first midline); 'any' for bodies that move "
                   "sideways on purpose (no front, a sidewinder)")
    if length:
        p.add_argument("--length-scale", default=None,
                       help="the file's length unit per body length, a number (x and y are divided by it; "
                       "default: poses in body lengths)")


def _add_output_options(p, default, what, *, quiet="print nothing on success"):
    p.add_argument("--out", default=default, help=f"{what} (default: %(default)s); locked by "
                   f"{LOCK_FILE_NAME} while the command runs")
    p.add_argument("--quiet", action="store_true", help=quiet)


def _add_seed(p):
    p.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")


def _add_debug(p, default=argparse.SUPPRESS):
    p.add_argument("--debug", action="store_true", default=default,
                   help="on a failure, print the Python traceback too (for bug reports)")


def _add_system_options(p):
    p.add_argument("--system", choices=("purcell", "two-slider", "three-branch"), default="purcell",
                   help="simulated swimmer (default: %(default)s)")
    p.add_argument("--links", type=int, default=3, help="links of the Purcell swimmer (default: %(default)s)")
    p.add_argument("--eta", type=float, default=0.025, help="driver noise eta of eq. 2.18 (default: %(default)s)")
    p.add_argument("--alpha", type=float, default=0.05, help="driver noise decay alpha (default: %(default)s)")


def _paragraphs(*texts, width: int = 92) -> str:
    """Help text of several paragraphs, each wrapped (for ``RawDescriptionHelpFormatter``)."""
    import textwrap

    return "\n\n".join(textwrap.fill(t.strip(), width) for t in texts)


def build_parser() -> argparse.ArgumentParser:
    from geogait.experiments import EXPERIMENTS
    from geogait.sources.hardware.source import (GAIT_LIMIT_TOLERANCE, GAIT_RATE_TOLERANCE, LIMIT_MARGIN, PLAUSIBLE_ANGLE,
                           PLAUSIBLE_JOINT_RATE, RATE_FACTOR)
    from geogait.optimize.optimizer import DEFAULT_THRESHOLD

    parser = argparse.ArgumentParser(
        prog="geogait", formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=EPILOG.format(margin=LIMIT_MARGIN, factor=RATE_FACTOR),
        description="Data-driven geometric gait optimisation: from a few dozen noisy cycles of one gait, "
        "estimate phase, fit a phase-local model of the connection and cost, and propose a better gait.")
    _add_debug(parser, default=False)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    objectives = "; ".join(f"{k}: {v[1]}" for k, v in _objective_table().items())
    checked = ("The trial is checked when read, by the same check in fit and propose "
               "(geogait.data.sanity.check_recording), commanded cmd_ columns included: impossible data (jumps beyond "
               "a physical speed, absurd values, a one-sample heading glitch, a constant cost, fewer than 7 "
               "cycles) is refused (exit 2); suspicious data (angles that look like degrees, a joint column that "
               "looks like a cost, a period that suggests time in ms or minutes, poses not in body lengths, a "
               "mirrored or rotated frame, a cost in other units) is reported on stderr as a warning naming the "
               "fix (--time-scale, --length-scale, --cost-scale, ...).")

    p = sub.add_parser("demo", help="the main job: optimise the 3-link swimmer in simulation (under a minute)",
                       description="Optimise the gait of a noisy simulated 3-link Purcell swimmer from a "
                       "reciprocal start (no net motion, the scallop theorem) for a few iterations, printing "
                       "progress, and write demo.png (report) and demo.json into --out.")
    p.add_argument("--out", default="geogait-out", help="output folder (default: %(default)s)")
    p.add_argument("--iterations", type=int, default=30, help="optimiser iterations (default: %(default)s)")
    p.add_argument("--cycles", type=int, default=10, help="cycles per trial (default: %(default)s)")
    _add_seed(p)
    _add_debug(p)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("simulate", help="record a noisy simulated trial to CSV or .npz",
                       description="Drive a simulated swimmer along a noisy copy of a gait (eq. 2.18) and "
                       "write what a motion-capture rig would record: t, x, y, theta, joint angles r0.., and "
                       "the dissipated power as 'cost'. Use it as example data for fit and propose.")
    _add_system_options(p)
    p.add_argument("--gait", default="auto",
                   help="x-extremal (the 3-link swimmer's), serpenoid (a travelling wave), reciprocal, or a "
                   "gait file written by propose/optimize; auto: x-extremal for 2 joints, else serpenoid "
                   "(default: %(default)s)")
    p.add_argument("--amplitude", type=float, default=0.6, help="joint amplitude of named gaits, rad (default: %(default)s)")
    p.add_argument("--cycles", type=float, default=30, help="cycles to record (default: %(default)s)")
    p.add_argument("--period", type=float, default=1.0, help="seconds per cycle (default: %(default)s)")
    p.add_argument("--samples-per-cycle", type=int, default=100, help="default: %(default)s")
    _add_seed(p)
    p.add_argument("--out", default="trial.csv", help="output file, .csv or .npz (default: %(default)s)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    _add_debug(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("fit", help="phase a trial, fit the models, score them on held-out data, save them",
                       description="Estimate the phase of every sample (Phaser), the gait as executed, and "
                       "the phase-local models of the connection (eqs. 2.12-2.13) and, with a cost column, "
                       "the metric (eq. 2.14). Gamma (1 perfect, 0 no better than the phase average) is measured on held-out data: "
                       "--holdout, or the last --holdout-fraction of DATA. Writes model.npz (the fitted models as "
                       "arrays and JSON, no pickle; geogait.models.modelfile.load_models reads it), "
                       "fit.json and fit.png into --out. " + checked + " A fit whose Gamma or period comes out "
                       "NaN writes nothing and exits 1.")
    p.add_argument("data", nargs="+", help="trial(s) of one gait: CSV with header t,x,y,theta,<joints>[,cost] "
                   "(blank or nan cells are gaps), a geogait .npz, or with --midline (any .mat) a midline / "
                   "keypoint file; several files are one data set")
    p.add_argument("--holdout", default=None, help="a second trial of the same gait to score on")
    p.add_argument("--holdout-scheme", choices=("auto", "tail", "kfold"), default="auto",
                   help="after phasing the whole record: hold out its last cycles (tail), or cross-validate by "
                   "whole cycles (kfold); auto: kfold below 20 cycles (default: %(default)s)")
    p.add_argument("--holdout-fraction", type=float, default=None,
                   help="share of the cycles the tail scheme holds out (default 0.3; giving it selects tail)")
    p.add_argument("--folds", type=int, default=None, help="folds of the kfold scheme (default: 5)")
    p.add_argument("--min-cycles", type=float, default=None,
                   help="the floor of cycles below which the fit is refused (default 7, what the phase estimator "
                   "needs; lowering it warns)")
    p.add_argument("--section-channel", type=int, default=None,
                   help="shape column whose crossings of its mean are zero phase (default: the pipeline's choice)")
    p.add_argument("--expected-period", type=float, default=None,
                   help="the gait's period in seconds, to guide the phase estimator (e.g. the stride, where a "
                   "joint moves twice per stride)")
    p.add_argument("--differentiation", choices=("central", "savgol"), default="central",
                   help="how velocities are computed (default: %(default)s; savgol smooths measurement noise, "
                   "but biases a cost that is quadratic in rough joint motion: check the cost Gamma)")
    p.add_argument("--savgol-window", type=int, default=None, help="Savitzky-Golay window in samples (odd; "
                   "default 11)")
    p.add_argument("--max-gap", type=int, default=10,
                   help="longest run of missing frames filled in (default: %(default)s); longer runs split the "
                   "record into bouts")
    p.add_argument("--length-scale", default=None,
                   help="the files' length unit per body length (a number), or for midlines 'body' (default: "
                   "the median midline length) or 'none'")
    _add_unit_options(p)
    g = p.add_argument_group("midline and keypoint files (--midline; .mat files always)")
    g.add_argument("--midline", action="store_true", help="DATA holds midline points (T frames x K points)")
    g.add_argument("--variable", default=None, help="MATLAB variable (dotted path, e.g. worm.posture.skeleton) "
                   "or npz key of the points")
    g.add_argument("--fps", type=float, default=None, help="frame rate, when the file has neither times nor a rate")
    g.add_argument("--modes", default=None, help="project the tangent angles on modes: a file (e.g. eigenworms "
                   ".mat) or 'pca' (the record's own principal modes)")
    g.add_argument("--n-modes", type=int, default=None, help="how many modes (default: 4 for pca, all of a file)")
    g.add_argument("--origin", choices=("centroid", "mean", "middle"), default="centroid",
                   help="body position (default: %(default)s)")
    g.add_argument("--heading", choices=("mean_tangent", "mean_angle", "middle"), default="mean_tangent",
                   help="body direction (default: %(default)s)")
    g.add_argument("--forward", choices=("first", "last"), default="first",
                   help="which end of the midline the body x axis points to (default: %(default)s, the head of "
                   "a head-first skeleton)")
    _add_csv_options(p)
    _add_output_options(p, "geogait-out/fit", "output folder")
    _add_debug(p)
    p.set_defaults(func=cmd_fit)

    p = sub.add_parser("propose", help="the next gait from a recorded trial, as a clamped set-point table",
                       description=_paragraphs("One offline step of the optimiser: fit the models to DATA, take the "
                       "gradient of the objective through them and step as far as the trial's own noise "
                       "explored (Mahalanobis threshold, eq. 2.22), halving the step until the model "
                       "predicts a gain. Writes setpoints.csv (t, r0, r1, ...: "
                       "play it on the robot) and params.json (the gait; pass it as --params with the "
                       f"next trial). Objectives: {objectives}.",
                       "Safety: setpoints.csv is ALWAYS clamped (clipped to joint limits, its speed "
                       "rate-limited). By default the limits come from the recorded trial: each joint's "
                       f"recorded range widened by {LIMIT_MARGIN:g} rad on both sides, and {RATE_FACTOR:g} "
                       "times its peak recorded speed (rad/s); --limit-margin and --rate-factor change those "
                       "two numbers, --joint-limits and --max-rate replace them. The limits are printed, "
                       "written to params.json ('limits', with how many set-points were clamped), and "
                       f"refused (exit 2) when physically implausible (beyond {PLAUSIBLE_ANGLE:.4g} rad or "
                       f"{PLAUSIBLE_JOINT_RATE:g} rad/s), as is a gait (--params, or the proposal) beyond "
                       "those bounds, and a proposal the clamp would have to bend into another gait (more "
                       f"than {GAIT_LIMIT_TOLERANCE:g} rad outside the limits or over {GAIT_RATE_TOLERANCE:g} "
                       "times too fast: take a smaller --threshold, or widen the limits if the robot can go "
                       f"there). --rate is at most {MAX_SETPOINT_RATE:g} Hz, a table at most "
                       f"{MAX_TABLE_SETPOINTS:.0e} set-points, --threshold between {MIN_THRESHOLD:g} and "
                       f"{MAX_THRESHOLD:g}.",
                       "Playing the table: setpoints.csv is clamped as a table that is played over and over (the "
                       "step from its last row back to row 0 is within the limits and the rate too), so it may "
                       "be repeated cycle after cycle; a table the clamp cannot make so is refused (exit 2). "
                       "Its first row is not rate-limited from wherever the robot stands: "
                       "bring the robot to row 0 at no more than the rate limit before playing it "
                       "(geogait.sources.hardware.source.HardwareTrialSource ramps there itself).", checked),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("data", help="trial: CSV with header t,x,y,theta,<joints>[,cost] or a geogait .npz")
    p.add_argument("--objective", choices=OBJECTIVES, default="straight", help="default: %(default)s")
    p.add_argument("--params", default=None,
                   help="params.json of the gait that was commanded (default: fit the gait as executed)")
    p.add_argument("--bumps", type=int, default=30,
                   help=f"bumps per joint when fitting the gait, {MIN_BUMPS} to {MAX_BUMPS} "
                   "(default: %(default)s)")
    p.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD,
                   help=f"Mahalanobis step threshold, {MIN_THRESHOLD:g} to {MAX_THRESHOLD:g} "
                   "(default: %(default)s, the thesis's)")
    p.add_argument("--rate", type=float, default=50.0,
                   help=f"set-point rate, Hz, at most {MAX_SETPOINT_RATE:g} (default: %(default)s); the rows are "
                   "period / N apart with N = ceil(period x rate) per cycle, so that the repeated table plays the "
                   "period exactly (the rate played is in params.json's table.rate_hz)")
    p.add_argument("--period", type=float, default=None, help="seconds per cycle (default: as recorded)")
    p.add_argument("--table-cycles", type=float, default=1.0, help="cycles in the table (default: %(default)s)")
    p.add_argument("--joint-limits", type=float, nargs="+", default=None, metavar="LIMIT",
                   help="joint limits of the table, radians: L for (-L, L), or LOW HIGH, for every joint "
                   "(default: each joint's range in the trial +- --limit-margin)")
    p.add_argument("--max-rate", type=float, default=None,
                   help="largest joint speed of the table, rad/s, for every joint (default: --rate-factor "
                   "times each joint's peak speed in the trial)")
    p.add_argument("--limit-margin", type=float, default=LIMIT_MARGIN,
                   help="radians added on both sides of the trial's joint range for the default joint "
                   "limits (default: %(default)s)")
    p.add_argument("--rate-factor", type=float, default=RATE_FACTOR,
                   help="multiple of the trial's peak joint speed for the default --max-rate "
                   "(default: %(default)s)")
    _add_unit_options(p, length=True)
    _add_csv_options(p)
    _add_output_options(p, "geogait-out/next", "output folder")
    _add_debug(p)
    p.set_defaults(func=cmd_propose)

    p = sub.add_parser("optimize", help="a whole optimisation run against a simulated swimmer (--resume)",
                       description="Iterate trial -> phase -> model -> gradient -> step against a noisy "
                       "simulated swimmer. A checkpoint is written to --out after every iteration; after an "
                       "interruption, the same command with --resume continues where it stopped. The run's "
                       f"options are recorded in --out/{RUN_FILE_NAME}; --resume with another --system, "
                       "--links, --eta, --alpha, --objective, --start, --bumps, --cycles or --seed is refused "
                       "(--iterations may grow). Writes "
                       f"optimize.png, optimize.json and final_gait.json. Objectives: {objectives}.")
    _add_system_options(p)
    p.add_argument("--objective", choices=OBJECTIVES, default="straight", help="default: %(default)s")
    p.add_argument("--start", default="reciprocal",
                   help="'reciprocal' (the first two joints in phase; for coverage the §3.7 sines) or a gait "
                        "file (default: %(default)s)")
    p.add_argument("--bumps", type=int, default=None,
                   help=f"bumps per joint, {MIN_BUMPS} to {MAX_BUMPS} (default: {DEFAULT_OPTIMIZE_BUMPS}; coverage "
                        "uses the base-point gaits of eqs. 3.10-3.12)")
    p.add_argument("--iterations", type=int, default=30, help="default: %(default)s")
    p.add_argument("--cycles", type=float, default=10, help="cycles per trial (default: %(default)s)")
    p.add_argument("--gaits", type=int, default=3, help="coverage: gaits in the library (default: %(default)s)")
    p.add_argument("--goals", default="grid",
                   help="coverage: a goal design (grid: the 125 goals of §3.6.1; hardware-grid: §3.9.1; wedge; "
                        "lateral-right; lateral-left) or a JSON goal file {\"goals\": [[x, y, theta], ...], "
                        "\"weights\": [...]} (default: %(default)s)")
    p.add_argument("--words", type=int, default=4,
                   help="coverage: longest word, k of h_k (default: %(default)s)")
    p.add_argument("--locked-iterations", type=int, default=0,
                   help="coverage: afterwards lock the joint of largest amplitude at its base-point value and "
                        "optimise this many iterations more (§3.8; default: %(default)s)")
    _add_seed(p)
    p.add_argument("--resume", action="store_true", help="continue the run checkpointed in --out")
    _add_output_options(p, "geogait-out/optimize", "output folder", quiet="no progress lines")
    _add_debug(p)
    p.set_defaults(func=cmd_optimize)

    p = sub.add_parser("plan", help="the sequence of a library's gaits that reaches a distant pose",
                       description="Read a library (library.json of `geogait optimize --objective coverage`) and "
                       "find the cycles of its gaits (g1, g1^-1 = g1 run backwards, ...) whose composed net "
                       "motions reach the goal pose best: a receding-horizon search over the words of up to "
                       "--horizon letters. Prints the letters, the pose reached and the pose error (the "
                       "left-invariant distance of §3.3).")
    p.add_argument("library", help="a library.json")
    p.add_argument("--goal", type=float, nargs=3, required=True, metavar=("X", "Y", "THETA"),
                   help="goal pose in the start's body frame (body lengths, radians)")
    p.add_argument("--horizon", type=int, default=4, help="letters looked ahead (default: %(default)s)")
    p.add_argument("--max-letters", type=int, default=500,
                   help=f"longest plan, cycles, at most {MAX_PLAN_LETTERS} (default: %(default)s); a goal further "
                   "than this many cycles of the library's longest motion per cycle is refused")
    p.add_argument("--out", default=None, help="also write the plan as JSON here")
    _add_debug(p)
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("geometry", help="connection vector fields, curvature and extremal gaits of a system or model",
                       description="For a built-in system: every body coordinate's connection vector field and "
                       "curvature (DA = dA + [A_i, A_j], or dA with --part dA) over a 2-D slice of its shape space, "
                       "in the body frame or Hatton & Choset's minimum-perturbation frame, with the extremal gait "
                       "(zero level set around the slice centre) scored by exact reconstruction. For a model file "
                       "of `geogait fit`: the curvature the model implies along its gait, with 1.96 standard-error "
                       "bands. Writes geometry.png and geometry.json (model_geometry.* for a model).")
    p.add_argument("target", help="a built-in system (purcell, two-slider, three-branch, paddle-boat) or a model.npz")
    p.add_argument("--frame", choices=("body", "minimum-perturbation"), default="body", help="default: %(default)s")
    p.add_argument("--part", choices=("total", "dA"), default="total",
                   help="curvature whose zero level set gives the extremal gait (default: %(default)s)")
    p.add_argument("--extent", type=float, default=None,
                   help="half-width of the shape region (default: the system's, holding its extremal gaits)")
    p.add_argument("--grid", type=int, default=81, help="grid points per axis (default: %(default)s)")
    p.add_argument("--axes", type=int, nargs=2, default=None, help="the two shape axes of the slice (default: 0 1)")
    p.add_argument("--center", type=float, nargs="+", default=None,
                   help="the slice's centre, one value per shape variable (default: the origin)")
    _add_output_options(p, "geogait-out/geometry", "output folder")
    _add_debug(p)
    p.set_defaults(func=cmd_geometry)

    p = sub.add_parser("reproduce", help="reproduce a figure of the thesis (PNG + JSON of its numbers)",
                       description="Run one reproduction at its quick size (seconds to a minute) or full size "
                       "(the thesis's trial counts; minutes to hours). Optimisation studies cache every "
                       "finished run in the output folder, so an interrupted full run resumes where it stopped.")
    p.add_argument("figure", choices=sorted(EXPERIMENTS), help="which reproduction")
    p.add_argument("--size", choices=("quick", "full"), default="quick", help="default: %(default)s")
    p.add_argument("--jobs", type=int, default=1, help="parallel workers through joblib (default: %(default)s)")
    p.add_argument("--backend", default=None, help="joblib backend: loky (default), dask or ray for a cluster")
    _add_seed(p)
    p.add_argument("--out", default="geogait-out/experiments", help="output folder (default: %(default)s)")
    _add_debug(p)
    p.set_defaults(func=cmd_reproduce)
    return parser


# -- the one error path ---------------------------------------------------------
def _startup_handshake() -> None:
    """The test hook of :data:`STARTUP_HANDSHAKE_ENV` (no effect unless it is set)."""
    spec = os.environ.get(STARTUP_HANDSHAKE_ENV)
    if not spec:
        return
    try:
        rfd, wfd = (int(v) for v in spec.split(","))
    except ValueError:
        raise InputError(f"{STARTUP_HANDSHAKE_ENV} must be two file descriptors 'R,W', got {spec!r}") from None
    os.write(wfd, b"starting\n")
    os.close(wfd)
    os.read(rfd, 1)  # blocks until the test writes a byte or closes its end
    os.close(rfd)


#: Functions that read input files: a MemoryError or OverflowError raised under one of them comes from
#: what a file declares (a crafted size, an absurd number), so it is an input fault (exit 2), not a
#: computation that failed. geogait's readers by name, and the NumPy, SciPy and standard-library
#: modules that parse npy/npz, MATLAB, zip, JSON and CSV files by the ends of their file names.
_READER_FUNCTIONS = frozenset({
    "read_json", "load_state", "load_npz", "from_csv", "load_trial", "_read_trial", "read_points", "read_modes",
    "read_library", "load_models", "_read_params", "_read_goals", "_read_midline", "_read_midline_file",
    "_read_dataset", "load_checkpoint", "_check_checkpoint", "_check_run_config", "read_bounded"})
_READER_MODULES = (("numpy", "format.py"), ("numpy", "npyio.py"), ("numpy", "_npyio_impl.py"),
                   ("scipy", "io"), ("", "zipfile.py"), ("json", "decoder.py"), ("", "csv.py"))
#: Names of a reader's argument that hold the file read (for the message).
_PATH_LOCALS = ("path", "file", "filename", "fname", "checkpoint", "run_file", "spec")


def _input_fault(exc: BaseException):
    """An :class:`InputError` for a MemoryError / OverflowError raised while a file was read, else None.

    "Unable to allocate 713 TiB" while NumPy reads a member that declares 10^12
    elements is the file's fault, not a computation that ran out of memory:
    it is reported as bad input (exit 2) naming the file when the reader's
    frame says which, never as exit 1.
    """
    if not isinstance(exc, (MemoryError, OverflowError)):
        return None
    reading, where = False, None
    tb = exc.__traceback__
    while tb is not None:
        code = tb.tb_frame.f_code
        parts = Path(code.co_filename).parts
        if code.co_name in _READER_FUNCTIONS and "geogait" in parts:
            reading = True
            if where is None:
                for name in _PATH_LOCALS:
                    value = tb.tb_frame.f_locals.get(name)
                    if isinstance(value, (str, os.PathLike)) and not isinstance(value, bool):
                        where = os.fspath(value)
                        break
        elif any((not pkg or pkg in parts) and (code.co_filename.endswith(os.sep + end) or end in parts)
                 for pkg, end in _READER_MODULES):
            reading = True
        tb = tb.tb_next
    if not reading:
        return None
    what = f"reading {where}" if where else "reading the input"
    if isinstance(exc, MemoryError):
        text = f"{what} asks for more memory than this machine has ({_short(str(exc) or 'MemoryError', 200)})"
        why = "the file declares an absurd size: it is crafted or damaged; check or re-create it"
    else:
        text = f"{what} met a number beyond the float range ({_short(str(exc), 200)})"
        why = "the file holds an absurd value: it is crafted or damaged; check or re-create it"
    err = InputError(f"{text}; {why}")
    err.__cause__ = exc
    return err


def _classify(exc: BaseException):
    """``(exit code, label, expected)`` of an exception that ended a command."""
    failed = [CommandFailed, FloatingPointError, MemoryError]
    with contextlib.suppress(Exception):
        from geogait.models import ModelFitError
        from geogait.phase.phaser import PhaserError

        failed += [ModelFitError, PhaserError]
    if isinstance(exc, MemoryError):
        return EXIT_FAILED, "failed: out of memory (ask for less: fewer cycles, a lower rate)", True
    if isinstance(exc, OutputLocked):
        return EXIT_USAGE, "error", True
    if isinstance(exc, tuple(failed)):
        return EXIT_FAILED, "failed", True
    if isinstance(exc, GeogaitError):
        return (EXIT_FAILED, "failed", True) if isinstance(exc, RuntimeError) else (EXIT_USAGE, "error", True)
    if isinstance(exc, (ValueError, TypeError, OSError)):
        return EXIT_USAGE, "error", True
    return EXIT_FAILED, "internal error", False


def _describe(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror and not str(exc).startswith("no such file"):
        where = exc.filename if exc.filename is not None else ""
        return f"{exc.strerror}{': ' + str(where) if where else ''}"
    text = str(exc).strip() or type(exc).__name__
    return _short(" ".join(text.split("\n\n")[:1]).strip())


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived while a command ran (exit code 143).

    A subclass of ``KeyboardInterrupt``, so a termination unwinds like Ctrl-C:
    an atomic write in progress removes its temporary file, the optimizer
    keeps its checkpoint, a hardware trial stops sending and holds the robot,
    and the output folder's lock is released. (Without a handler SIGTERM
    ends the process at once and leaves those behind.)
    """


def _on_sigterm(signum, frame):
    raise Terminated(f"terminated by signal {signum}")


def _install_sigterm():
    """Turn SIGTERM into :class:`Terminated` while :func:`main` runs; returns the previous handler (or None)."""
    try:
        return signal.signal(signal.SIGTERM, _on_sigterm)
    except (ValueError, OSError, AttributeError):  # not the main thread, or no SIGTERM on this platform
        return None


def main(argv=None) -> int:
    """Run the command line; returns the exit code (see the module docstring).

    Every failure ends here, in one place: a short message on stderr and the
    documented exit code (2 bad usage or input, 1 could not fit or compute,
    130 interrupted); an exception that is not one of the expected kinds is
    reported as an internal error with a pointer to ``--debug``, which prints
    the traceback too. Argument errors of argparse (and ``--help``) raise
    ``SystemExit`` as usual. SIGTERM unwinds like Ctrl-C (:class:`Terminated`:
    temporary files removed, checkpoint kept, lock released) and exits 143.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    command, debug = None, "--debug" in argv
    previous = _install_sigterm()
    try:
        _startup_handshake()
        parser = build_parser()
        args = parser.parse_args(argv)
        command, debug = args.command, bool(getattr(args, "debug", False))
        if args.command is None:
            parser.print_help()
            return EXIT_USAGE
        folder = _output_folder(args)
        with (output_lock(folder, command=f"{args.command}") if folder is not None else contextlib.nullcontext()), \
                warnings.catch_warnings():
            warnings.showwarning = _command_warning(args.command)
            args.func(args)
        return EXIT_OK
    except KeyboardInterrupt as exc:
        terminated = isinstance(exc, Terminated)
        print(f"geogait{' ' + command if command else ''}: {'terminated' if terminated else 'interrupted'}"
              + (" (the checkpoint is kept; rerun with --resume)" if command == "optimize" else ""),
              file=sys.stderr, flush=True)
        return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
    except SystemExit:
        raise
    except Exception as exc:  # the one error path: classify, one message, the documented code
        exc = _input_fault(exc) or exc  # out of memory or overflow while a file was read: the file's fault
        code, label, expected = _classify(exc)
        if debug:
            traceback.print_exception(type(exc), exc, exc.__traceback__, file=sys.stderr)
        name = f"geogait {command}" if command else "geogait"
        msg = _describe(exc)
        if not expected:
            msg = f"{type(exc).__name__}: {msg}. This is a bug in geogait" + (
                "" if debug else "; rerun with --debug for the traceback and report it")
        print(f"{name}: {label}: {msg}", file=sys.stderr, flush=True)
        return code
    finally:
        if previous is not None:
            with contextlib.suppress(ValueError, OSError):
                signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
