"""Reading what a command is given: trial files, midline files, data sets, gait files; and their checks."""

from __future__ import annotations

import re
import sys
import warnings
from pathlib import Path

from geogait.errors import GeogaitError, InputError
from geogait.cli.checks import _check_bumps, _finite, _json_kind, _short

__all__ = ['load_trial', 'MAX_MIDLINE_SHAPES']


def load_trial(path, *, time="t", x="x", y="y", theta="theta", shape=None, cost=None):
    """Read a trial from ``.npz`` (written by geogait) or CSV with a header line.

    In a CSV, a column named ``cost`` is taken as the cost rate unless
    ``cost`` names another; every column other than time, pose and cost is
    a joint angle unless ``shape`` lists them. The file is read, not checked:
    the commands also run :func:`geogait.data.sanity.check_trajectory` on it.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.npz`` written by geogait (the column options are then ignored) or a CSV file.
    time, x, y, theta : str, defaults "t", "x", "y", "theta"
        Names of the CSV's time-stamp column and pose columns.
    shape : str or sequence of str, optional
        The joint-angle columns, in the order wanted; None takes every other column.
    cost : str, optional
        The cost-rate column; None takes a column named ``cost`` if there is one.

    Returns
    -------
    Trajectory
        The trial, unchecked.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    InputError
        If ``path`` is a folder.
    TrajectoryError
        For a malformed file (:meth:`~geogait.data.trajectory.Trajectory.from_csv`).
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
