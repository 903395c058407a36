"""Readers of midline files: points (T, K, 2) and mode matrices from CSV, npz/npy and MATLAB v5 files.

:func:`read_points` reads the points of a midline or keypoint record
(:class:`PointRecord`: points, time stamps or frame rate, source);
:func:`read_modes` reads a mode matrix such as the eigenworms of Stephens et
al. (2008). The points go on to
:func:`geogait.data.pose_from_points.points_to_pose_shape` or
:func:`geogait.data.recording.recording_from_midline`.

Files are data, never code: npz/npy files are read with
``allow_pickle=False`` and MATLAB files with :func:`scipy.io.loadmat`
(MATLAB v5/v6/v7 files; v7.3 files are HDF5 and are refused with a hint).
Reads are bounded: before a file is loaded, the sizes it declares are
checked by :func:`geogait.data.fileio.check_numpy_file` or
:func:`geogait.data.fileio.check_matlab` (CSV: :func:`geogait.data.fileio.check_text_file`)
against the read limit (256 MiB of data per file, environment variable
``GEOGAIT_MAX_READ_MB``), so a decompression bomb is refused, not loaded.
CSV files are read with the bounded line reader of
:mod:`geogait.data.csvfile`.
"""

from __future__ import annotations

import os
import re
import zipfile
import zlib
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from geogait.data.checks import TrajectoryError
from geogait.data.csvfile import read_csv_rows
from geogait.data.fileio import check_matlab, check_numpy_file, check_text_file
from geogait.data.pose_from_points import MidlineError, _as_points, _real_array

__all__ = ["PointRecord", "read_points", "read_modes", "WT2_SKELETON", "WT2_FPS"]

#: Where a Worm Tracker 2 features file (Yemini et al. 2013, Nature Methods 10:877; the MRC LMB
#: single-worm database) keeps the skeleton: a struct with fields x and y of shape (49, T),
#: microns, head first.
WT2_SKELETON = "worm.posture.skeleton"
#: Where a WT2 features file keeps the video frame rate (frames per second).
WT2_FPS = "info.video.resolution.fps"
#: Other places a frame rate may be stored (top-level scalars), tried after :data:`WT2_FPS`.
_FPS_NAMES = ("fps", "frame_rate", "framerate")
#: Names of a time column / key / variable found without being asked for.
_TIME_NAMES = ("t", "time")
#: First bytes of a zip archive (npz) and of a .npy array.
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
_NPY_MAGIC = b"\x93NUMPY"
#: First bytes of a MATLAB v7.3 file (HDF5 container; the 128-byte text header comes first).
_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"


@dataclass(frozen=True)
class PointRecord:
    """Midline points read from a file by :func:`read_points`.

    Attributes
    ----------
    points : (T, K, 2) array
        ``(x, y)`` of the K points of each frame, in the file's units, in the
        file's order (e.g. head first); NaN for missing frames.
    t : (T,) array or None
        Time stamps in seconds when the file has them.
    fps : float or None
        Frame rate in frames per second when the file states it.
    source : str
        The file and the variable / columns read (for messages and records).
    """

    points: np.ndarray
    t: np.ndarray | None
    fps: float | None
    source: str

    def times(self) -> np.ndarray:
        """Time stamps (T,) in seconds: :attr:`t`, else ``arange(T) / fps``; raises if neither is known."""
        if self.t is not None:
            return self.t
        if self.fps is not None:
            return np.arange(self.points.shape[0]) / self.fps
        raise MidlineError(
            f"{self.source}: the file has neither time stamps nor a frame rate; build the times "
            f"yourself, e.g. numpy.arange(T) / fps with the recording's frame rate"
        )



# --------------------------------------------------------------------------
# readers
# --------------------------------------------------------------------------

_FORMATS = {".csv": "csv", ".txt": "csv", ".npz": "npz", ".npy": "npy", ".mat": "mat"}


def _format(path: str, fmt: str | None, where: str, allowed: Sequence[str]) -> str:
    if fmt is None:
        suffix = os.path.splitext(path)[1].lower()
        fmt = _FORMATS.get(suffix)
        if fmt is None or fmt not in allowed:
            raise MidlineError(
                f"{where}: cannot tell the format from the suffix {suffix!r}; pass fmt= one of "
                f"{list(allowed)}"
            )
        return fmt
    if fmt not in allowed:
        raise MidlineError(f"{where}: fmt must be one of {list(allowed)}, got {fmt!r}")
    return fmt


def _short(value: Any, limit: int = 120) -> str:
    text = str(value)
    return text if len(text) <= limit else text[:limit] + "..."


def _shown(names: Sequence[str], limit: int = 30) -> list[str]:
    names = list(names)
    return names[:limit] + (["..."] if len(names) > limit else [])


def _orient(x: np.ndarray, layout: str | None, what: str, where: str) -> np.ndarray:
    """A 2-D array of coordinates as (T, K): ``layout`` "TK" / "KT", or None: the longer axis is time."""
    if x.ndim == 1:  # one frame (MATLAB files squeeze a single column)
        return x[None, :]
    if x.ndim != 2:
        raise MidlineError(
            f"{where}: {what} must be a 2-D array (frames x points), got shape {x.shape}"
        )
    if layout == "TK":
        return x
    if layout == "KT":
        return x.T
    if x.shape[0] == x.shape[1]:
        raise MidlineError(
            f"{where}: {what} has shape {x.shape}, as many frames as points, so the layout "
            f"cannot be told; pass layout='KT' (points x frames, as MATLAB trackers store it) "
            f"or layout='TK' (frames x points)"
        )
    # records have more frames than points along the body (WT2: 49 points, thousands of frames)
    return x.T if x.shape[0] < x.shape[1] else x


def _check_layout(layout: Any, where: str) -> None:
    if layout not in (None, "TK", "KT"):
        raise MidlineError(
            f"{where}: layout must be None (automatic: the longer axis is time), 'TK' (frames x "
            f"points) or 'KT' (points x frames), got {layout!r}"
        )


def _coords(x: Any, y: Any, layout: str | None, names: tuple[str, str], where: str) -> np.ndarray:
    """Points (T, K, 2) from coordinate arrays ``x`` and ``y`` of the same shape."""
    xa = _real_array(x, names[0], where)
    ya = _real_array(y, names[1], where)
    if xa.shape != ya.shape:
        raise MidlineError(
            f"{where}: {names[0]} and {names[1]} must have the same shape, got {xa.shape} and "
            f"{ya.shape}"
        )
    pts = np.stack([_orient(xa, layout, names[0], where), _orient(ya, layout, names[1], where)],
                   axis=-1)
    return _as_points(pts, where)


def _points_array(a: Any, layout: str | None, name: str, where: str) -> np.ndarray:
    """Points (T, K, 2) from a stored 3-D array (T, K, 2) (or (K, T, 2) with layout='KT')."""
    arr = _real_array(a, name, where)
    if arr.ndim != 3 or arr.shape[-1] != 2:
        raise MidlineError(
            f"{where}: {name} must have shape (T, K, 2) (frames, points, x and y), got shape "
            f"{arr.shape}; store the points as (T, K, 2), or store x and y arrays"
        )
    if layout == "KT":
        arr = arr.transpose(1, 0, 2)
    return _as_points(arr, where)


def _check_times(t: Any, T: int, name: str, where: str) -> np.ndarray:
    ta = _real_array(t, name, where)
    if ta.size == T and sum(n > 1 for n in ta.shape) <= 1:  # (T,), (T, 1) or (1, T)
        ta = ta.reshape(-1)
    if ta.shape != (T,):
        raise MidlineError(
            f"{where}: the time stamps {name!r} must have one value per frame ({T}), got shape "
            f"{np.shape(t)}"
        )
    if not np.isfinite(ta).all():
        k = int(np.flatnonzero(~np.isfinite(ta))[0])
        raise MidlineError(
            f"{where}: the time stamps {name!r} are not finite at frame {k} ({ta[k]!r}); every "
            f"frame needs a time, even a missing one"
        )
    bad = np.flatnonzero(~(np.diff(ta) > 0))
    if bad.size:
        k = int(bad[0]) + 1
        raise MidlineError(
            f"{where}: the time stamps {name!r} are not strictly increasing at frame {k} "
            f"({ta[k - 1]!r} then {ta[k]!r}); sort the frames by time"
        )
    return ta


def _check_fps(value: Any, name: str, where: str) -> float:
    a = np.asarray(value)
    if a.size != 1 or a.dtype.kind not in "iuf" or not (np.isfinite(a).all() and float(a.reshape(-1)[0]) > 0):
        raise MidlineError(
            f"{where}: the frame rate {name!r} must be one positive finite number, got "
            f"{_short(repr(value), 60)}"
        )
    return float(a.reshape(-1)[0])


def read_points(path: str | os.PathLike, *, fmt: str | None = None, variable: str | None = None,
                x: str = "x", y: str = "y", time: str | None = None,
                layout: str | None = None, delimiter: str = ",") -> PointRecord:
    """Read midline points (T, K, 2) from a CSV, npz, npy or MATLAB v5 file.

    Parameters
    ----------
    path : path-like
    fmt : {"csv", "npz", "npy", "mat"}, optional
        Default from the suffix (``.csv``/``.txt``, ``.npz``, ``.npy``, ``.mat``).
    variable : str, optional
        npz: the key of a (T, K, 2) array (default ``"points"`` if present,
        else the ``x`` and ``y`` keys, else the file's only 3-D array).
        mat: a dotted path to a struct with fields ``x`` and ``y``, or to a
        (T, K, 2) array (default :data:`WT2_SKELETON` if present, else the
        file's only top-level struct with ``x`` and ``y`` fields or only 3-D
        array). Not used for CSV and npy.
    x, y : str
        CSV: the column prefixes (columns ``x0 .. x{K-1}`` and ``y0 ..
        y{K-1}``; ``x_0`` and numbering from 1 are accepted; case is
        ignored). npz: the keys, mat: the struct fields of the coordinate
        arrays.
    time : str, optional
        The time column (CSV), key (npz) or variable (mat) in seconds.
        Default: a column / key / top-level variable named ``t`` or ``time``
        if there is one; none otherwise.
    layout : {None, "TK", "KT"}
        Layout of 2-D coordinate arrays (npz, mat): frames x points or
        points x frames. ``None``: the longer axis is time (a record has
        more frames than points; equal sizes must be told). For 3-D arrays,
        ``"KT"`` means (K, T, 2) instead of (T, K, 2).
    delimiter : str
        CSV field delimiter.

    Returns
    -------
    PointRecord
        ``points`` (T, K, 2) in the file's units and order, ``t`` when the
        file has time stamps, ``fps`` when it states a frame rate (npz: a
        ``fps`` key; mat: :data:`WT2_FPS` in a WT2 features file, or a
        top-level ``fps`` / ``frame_rate``), and ``source``.

    CSV cells that are empty or ``nan`` (any case) are missing values: the
    frame is then invalid for :func:`points_to_pose_shape`. Raises
    :class:`MidlineError` for a missing variable, key or column (listing
    what the file has), coordinates of the wrong shape or not numeric, too
    few points, bad time stamps or frame rate, and files that are not what
    their format says (pickles are never loaded), and for files that
    declare or decompress to more data than the read limit
    (:func:`geogait.data.fileio.max_read_bytes`, environment variable
    ``GEOGAIT_MAX_READ_MB``; CSV files larger than it). ``OSError`` (a
    missing file) propagates.
    """
    path = os.fspath(path)
    where = f"read_points({path!r})"
    f = _format(path, fmt, where, ("csv", "npz", "npy", "mat"))
    _check_layout(layout, where)
    for name, value in (("x", x), ("y", y)):
        if not isinstance(value, str) or not value:
            raise MidlineError(f"{where}: {name} must be a non-empty string, got {value!r}")
    if time is not None and (not isinstance(time, str) or not time):
        raise MidlineError(f"{where}: time must be a column/key name or None, got {time!r}")
    if f == "csv":
        return _read_points_csv(path, x, y, time, delimiter, where)
    if f in ("npz", "npy"):
        return _read_points_npz(path, variable, x, y, time, layout, where)
    return _read_points_mat(path, variable, x, y, time, layout, where)


# ---- CSV ----

def _csv_float(cells: np.ndarray, header: list[str], cols: list[int], lines: list[int],
               where: str) -> np.ndarray:
    """Text cells (T, C) as floats; empty and 'nan' cells are NaN; errors name the line and column."""
    stripped = np.char.strip(cells.astype(str))
    blank = stripped == ""
    filled = np.where(blank, "nan", stripped)
    try:
        vals = filled.astype(float)
    except ValueError:
        vals = None
    if vals is None:  # find the offending cell (error path only)
        for (i, j), text in np.ndenumerate(filled):
            try:
                float(text)
            except ValueError:
                raise MidlineError(
                    f"{where}: line {lines[i]}, column {cols[j] + 1} ({header[cols[j]]!r}): "
                    f"{_short(repr(str(text)), 60)} is not a number; write numbers (empty or "
                    f"nan for a missing value)"
                ) from None
    if np.isinf(vals).any():
        i, j = (int(k) for k in np.argwhere(np.isinf(vals))[0])
        raise MidlineError(
            f"{where}: line {lines[i]}, column {cols[j] + 1} ({header[cols[j]]!r}): infinite "
            f"value; mark missing values with nan or an empty cell"
        )
    return vals


def _numbered_columns(header: list[str], prefix: str, where: str) -> list[int]:
    """Column indices of ``prefix0 .. prefix{K-1}`` (or ``prefix_0``, or numbered from 1), in order."""
    pattern = re.compile(re.escape(prefix.casefold()) + r"_?(\d+)$")
    found: dict[int, int] = {}
    for j, name in enumerate(header):
        m = pattern.match(name.strip().casefold())
        if m:
            k = int(m.group(1))
            if k in found:
                raise MidlineError(
                    f"{where}: columns {header[found[k]]!r} and {name!r} both number point {k} "
                    f"of {prefix!r}; rename one"
                )
            found[k] = j
    if not found:
        raise MidlineError(
            f"{where}: no columns {prefix}0, {prefix}1, ... found; the header has "
            f"{_shown(header)}; pass x= and y= with the column prefixes"
        )
    numbers = sorted(found)
    start = numbers[0]
    if start not in (0, 1) or numbers != list(range(start, start + len(numbers))):
        raise MidlineError(
            f"{where}: the {prefix!r} columns are numbered {numbers[:10]}"
            f"{'...' if len(numbers) > 10 else ''}; they must run without gaps from 0 (or 1)"
        )
    return [found[k] for k in numbers]


def _read_points_csv(path: str, x: str, y: str, time: str | None, delimiter: str,
                     where: str) -> PointRecord:
    try:
        header, rows, lines = read_csv_rows(path, delimiter, where)  # bounded, line by line
    except TrajectoryError as exc:
        raise MidlineError(str(exc)) from None
    if header is None:
        raise MidlineError(
            f"{where}: the file is empty; expected a header line such as "
            f"t,{x}0,...,{x}{{K-1}},{y}0,...,{y}{{K-1}}"
        )
    if x.casefold() == y.casefold():
        raise MidlineError(f"{where}: x and y name the same columns ({x!r}); pass different prefixes")
    xc = _numbered_columns(header, x, where)
    yc = _numbered_columns(header, y, where)
    if len(xc) != len(yc):
        raise MidlineError(
            f"{where}: {len(xc)} {x!r} columns but {len(yc)} {y!r} columns; every point needs "
            f"both coordinates"
        )
    if not rows:
        raise MidlineError(f"{where}: the file has a header but no data lines")
    cells = np.array(rows, dtype=object)
    xy = _csv_float(cells[:, xc + yc], header, xc + yc, lines, where)
    K = len(xc)
    pts = _as_points(np.stack([xy[:, :K], xy[:, K:]], axis=-1), where)
    keys = {name.strip().casefold(): j for j, name in enumerate(header)}
    t = None
    if time is not None:
        if time.casefold() not in keys:
            raise MidlineError(
                f"{where}: no time column {time!r}; the header has {_shown(header)}; pass "
                f"time=None to read no times"
            )
        tcol = keys[time.casefold()]
    else:
        tcol = next((keys[n] for n in _TIME_NAMES if n in keys), None)
    if tcol is not None:
        tv = _csv_float(cells[:, [tcol]], header, [tcol], lines, where)[:, 0]
        t = _check_times(tv, pts.shape[0], header[tcol], where)
    return PointRecord(points=pts, t=t, fps=None,
                       source=f"{path} (columns {header[xc[0]]}.., {header[yc[0]]}..)")


# ---- npz / npy ----

def _read_points_npz(path: str, variable: str | None, x: str, y: str, time: str | None,
                     layout: str | None, where: str) -> PointRecord:
    with open(path, "rb") as fh:
        head = fh.read(8)
    if not (head.startswith(_ZIP_MAGIC) or head.startswith(_NPY_MAGIC)):
        what = "empty" if not head else f"starts with {head!r}"
        raise MidlineError(
            f"{where}: not an .npz or .npy file (the file is {what}); save the points with "
            f"numpy.savez(path, points=points) (pickled data is never loaded)"
        )
    check_numpy_file(path, where=where, error=MidlineError)  # declared sizes, before decompressing
    try:
        data = np.load(path, allow_pickle=False)
    except (ValueError, EOFError, OSError, zipfile.BadZipFile, zlib.error, NotImplementedError) as exc:
        raise MidlineError(
            f"{where}: cannot read the file as npz/npy ({_short(exc)}); geogait never unpickles "
            f"data: save plain numeric arrays with numpy.savez"
        ) from None
    if isinstance(data, np.ndarray):  # .npy: one (T, K, 2) array
        if variable is not None:
            raise MidlineError(f"{where}: a .npy file holds one array; do not pass variable=")
        return PointRecord(points=_points_array(data, layout, "the array", where), t=None,
                           fps=None, source=path)
    with data:
        files = list(data.files)

        def member(key: str) -> np.ndarray:
            try:
                return data[key]
            except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error, NotImplementedError) as exc:
                raise MidlineError(
                    f"{where}: the array {key!r} cannot be read ({_short(exc)}); it needs pickle "
                    f"or the file is corrupt: store plain numeric arrays"
                ) from None

        if variable is not None:
            if variable not in files:
                raise MidlineError(
                    f"{where}: no array {variable!r}; the file holds {_shown(files)}"
                )
            pts = _points_array(member(variable), layout, repr(variable), where)
            used = variable
        elif "points" in files:
            pts = _points_array(member("points"), layout, "'points'", where)
            used = "points"
        elif x in files and y in files:
            pts = _coords(member(x), member(y), layout, (repr(x), repr(y)), where)
            used = f"{x}, {y}"
        else:
            three = [k for k in files if member(k).ndim == 3]
            if len(three) != 1:
                raise MidlineError(
                    f"{where}: cannot tell which arrays hold the points: no 'points' array, no "
                    f"{x!r} and {y!r} arrays, and {len(three)} 3-D arrays; the file holds "
                    f"{_shown(files)}; pass variable=<key> or x=, y="
                )
            used = three[0]
            pts = _points_array(member(used), layout, repr(used), where)
        t = None
        tkey = time if time is not None else next((k for k in _TIME_NAMES if k in files), None)
        if tkey is not None:
            if tkey not in files:
                raise MidlineError(
                    f"{where}: no time array {tkey!r}; the file holds {_shown(files)}"
                )
            t = _check_times(member(tkey), pts.shape[0], tkey, where)
        fkey = next((k for k in _FPS_NAMES if k in files), None)
        fps = None if fkey is None else _check_fps(member(fkey), fkey, where)
    return PointRecord(points=pts, t=t, fps=fps, source=f"{path} ({used})")


# ---- MATLAB ----

def _load_mat(path: str, where: str, squeeze: bool = True) -> dict[str, Any]:
    """The variables of a MATLAB v4-v7 file (structs as ``mat_struct``; ``squeeze`` drops unit axes)."""
    import scipy.io

    with open(path, "rb") as fh:
        head = fh.read(520)
    if head[512:520] == _HDF5_MAGIC or head.startswith(_HDF5_MAGIC):
        raise MidlineError(
            f"{where}: this is a MATLAB v7.3 (HDF5) file, which scipy.io.loadmat cannot read; "
            f"save it in MATLAB with save(..., '-v7'), or export the points to CSV or npz"
        )
    check_matlab(path, where=where, error=MidlineError)  # declared and decompressed sizes, with bounded memory
    try:
        return scipy.io.loadmat(path, squeeze_me=squeeze, struct_as_record=False)
    except Exception as exc:  # noqa: BLE001 - a parser of untrusted bytes fails in many ways
        raise MidlineError(
            f"{where}: cannot read the file as a MATLAB v5 .mat file ({_short(exc)}); save it "
            f"with MATLAB's save(..., '-v7') or export the points to CSV or npz"
        ) from None


def _top_names(mat: dict[str, Any]) -> list[str]:
    return [k for k in mat if not k.startswith("__")]


def _fields(obj: Any) -> list[str] | None:
    names = getattr(obj, "_fieldnames", None)
    return list(names) if names is not None else None


def _mat_get(mat: dict[str, Any], dotted: str, where: str, required: bool = True) -> Any:
    """The value at a dotted path ``a.b.c`` of a loaded MATLAB file (structs as mat_struct)."""
    parts = dotted.split(".")
    if not all(parts):
        raise MidlineError(f"{where}: {dotted!r} is not a dotted variable path such as 'worm.posture.skeleton'")
    if parts[0] not in _top_names(mat):
        if not required:
            return None
        raise MidlineError(
            f"{where}: no variable {parts[0]!r}; the file holds {_shown(_top_names(mat))}"
        )
    obj = mat[parts[0]]
    for k, part in enumerate(parts[1:], start=1):
        if isinstance(obj, np.ndarray) and obj.dtype == object and obj.size == 1:
            obj = obj.reshape(-1)[0]
        fields = _fields(obj)
        if fields is None or part not in fields:
            if not required:
                return None
            at = ".".join(parts[:k])
            if fields is None:
                size = f" ({obj.size} elements: struct arrays are not supported)" \
                    if isinstance(obj, np.ndarray) and obj.dtype == object else ""
                raise MidlineError(
                    f"{where}: {at!r} is not a struct{size}, so it has no field {part!r}"
                )
            raise MidlineError(
                f"{where}: {at!r} has no field {part!r}; its fields are {_shown(fields)}"
            )
        obj = getattr(obj, part)
    return obj


def _read_points_mat(path: str, variable: str | None, x: str, y: str, time: str | None,
                     layout: str | None, where: str) -> PointRecord:
    mat = _load_mat(path, where)
    names = _top_names(mat)
    if variable is None:
        if _mat_get(mat, WT2_SKELETON, where, required=False) is not None:
            variable = WT2_SKELETON
        else:
            cands = [k for k in names
                     if (_fields(mat[k]) is not None and {x, y} <= set(_fields(mat[k])))
                     or (isinstance(mat[k], np.ndarray) and mat[k].ndim == 3)]
            if len(cands) != 1:
                raise MidlineError(
                    f"{where}: cannot tell which variable holds the points ({len(cands)} "
                    f"candidates: structs with fields {x!r} and {y!r}, or 3-D arrays); the file "
                    f"holds {_shown(names)}; pass variable='a.b.c'"
                )
            variable = cands[0]
    obj = _mat_get(mat, variable, where)
    if isinstance(obj, np.ndarray) and obj.dtype == object and obj.size == 1:
        obj = obj.reshape(-1)[0]
    fields = _fields(obj)
    if fields is not None:
        missing = [f for f in (x, y) if f not in fields]
        if missing:
            raise MidlineError(
                f"{where}: the struct {variable!r} has no field(s) {missing}; its fields are "
                f"{_shown(fields)}; pass x= and y= with the coordinate fields"
            )
        pts = _coords(getattr(obj, x), getattr(obj, y), layout,
                      (f"{variable}.{x}", f"{variable}.{y}"), where)
    else:
        pts = _points_array(obj, layout, repr(variable), where)
    t = None
    tname = time if time is not None else next((n for n in _TIME_NAMES if n in names), None)
    if tname is not None:
        t = _check_times(_mat_get(mat, tname, where), pts.shape[0], tname, where)
    fps = None
    for fname in (WT2_FPS, *_FPS_NAMES):
        value = _mat_get(mat, fname, where, required=False)
        if value is not None:
            fps = _check_fps(value, fname, where)
            break
    return PointRecord(points=pts, t=t, fps=fps, source=f"{path} ({variable})")


# ---- modes ----

def _read_modes_mat(path: str, variable: str | None, where: str) -> tuple[str, Any]:
    """The variable name and value of a mode matrix in a MATLAB file."""
    mat = _load_mat(path, where, squeeze=False)  # keep a single mode (1, K-1) 2-D
    if variable is not None:
        value = _mat_get(mat, variable, where)
    else:
        cands = [k for k in _top_names(mat)
                 if isinstance(mat[k], np.ndarray) and mat[k].ndim == 2
                 and mat[k].dtype.kind in "iuf" and max(mat[k].shape) >= 2]
        if len(cands) != 1:
            raise MidlineError(
                f"{where}: {len(cands)} 2-D numeric variables, cannot tell which holds the "
                f"modes; the file holds {_shown(_top_names(mat))}; pass variable="
            )
        variable, value = cands[0], mat[cands[0]]
    return variable, value


def _read_modes_npz(path: str, variable: str | None, where: str) -> tuple[str | None, Any]:
    """The key (None for .npy) and value of a mode matrix in an npz/npy file."""
    with open(path, "rb") as fh:
        head = fh.read(8)
    if not (head.startswith(_ZIP_MAGIC) or head.startswith(_NPY_MAGIC)):
        raise MidlineError(f"{where}: not an .npz or .npy file; save the modes with numpy.savez")
    check_numpy_file(path, where=where, error=MidlineError)
    try:
        data = np.load(path, allow_pickle=False)
        if isinstance(data, np.ndarray):
            value = data
        else:
            with data:
                files = list(data.files)
                if variable is None:
                    if len(files) != 1:
                        raise MidlineError(
                            f"{where}: the file holds {_shown(files)}; pass variable=<key>"
                        )
                    variable = files[0]
                if variable not in files:
                    raise MidlineError(f"{where}: no array {variable!r}; the file holds {_shown(files)}")
                value = data[variable]
    except (ValueError, EOFError, OSError, zipfile.BadZipFile, zlib.error, NotImplementedError) as exc:
        if isinstance(exc, MidlineError):
            raise
        raise MidlineError(
            f"{where}: cannot read the modes ({_short(exc)}); geogait never unpickles data: "
            f"store a plain numeric array"
        ) from None
    return variable, value


def read_modes(path: str | os.PathLike, variable: str | None = None, *, fmt: str | None = None,
               n_angles: int | None = None) -> np.ndarray:
    """Read a mode matrix (m, K-1), one mode of the tangent angles per row, e.g. eigenworms.

    ``variable`` names the MATLAB variable (a dotted path) or npz key; by
    default the file's only 2-D numeric array (the canonical N2 eigenworm
    file of Brown et al. 2013 holds ``eigenWorms``, 7 x 48; Stephens et al.
    2008). CSV / text files hold the matrix itself (comma separated, ``#``
    comments). ``n_angles`` (K-1), when given, orients the matrix so that
    its rows have that many entries (transposing a (K-1, m) matrix) and
    refuses it otherwise. Pass the result as ``modes=`` to
    :func:`~geogait.data.pose_from_points.points_to_pose_shape`.

    Parameters
    ----------
    path : path-like
        The file.
    variable : str, optional
        The MATLAB variable (dotted path) or npz key.
    fmt : {"csv", "npz", "npy", "mat"}, optional
        Default from the suffix.
    n_angles : int, optional
        The number of tangent angles K-1 each mode must have.

    Returns
    -------
    ndarray, shape (m, K-1)

    Raises
    ------
    MidlineError
        A missing variable (listing what the file has), a non-numeric,
        non-finite or non-2-D matrix, a file that is not what its format
        says, or a file holding more data than the read limit
        (``GEOGAIT_MAX_READ_MB``, see :func:`geogait.data.fileio.max_read_bytes`).
    """
    path = os.fspath(path)
    where = f"read_modes({path!r})"
    f = _format(path, fmt, where, ("csv", "npz", "npy", "mat"))
    if n_angles is not None and (isinstance(n_angles, bool) or not isinstance(n_angles, (int, np.integer))
                                 or n_angles < 2):
        raise MidlineError(f"{where}: n_angles must be an integer >= 2 or None, got {n_angles!r}")
    if f == "mat":
        variable, value = _read_modes_mat(path, variable, where)
    elif f in ("npz", "npy"):
        variable, value = _read_modes_npz(path, variable, where)
    else:
        check_text_file(path, where=where, error=MidlineError)  # np.loadtxt reads the file whole
        try:
            value = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
        except ValueError as exc:
            raise MidlineError(
                f"{where}: not a numeric comma-separated matrix ({_short(exc)}); write one mode "
                f"per line"
            ) from None
    name = variable or "the matrix"
    E = _real_array(value, name, where)
    if E.ndim != 2:
        raise MidlineError(f"{where}: {name} must be a 2-D matrix (modes x angles), got shape {E.shape}")
    if not np.isfinite(E).all():
        raise MidlineError(f"{where}: {name} has NaN or infinite entries")
    if n_angles is not None:
        if E.shape[1] != n_angles:
            if E.shape[0] != n_angles:
                raise MidlineError(
                    f"{where}: {name} has shape {E.shape}, neither axis has n_angles = {n_angles} "
                    f"entries"
                )
            E = E.T.copy()
    return E
