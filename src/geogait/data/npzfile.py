"""Trajectory npz files: every field of a trial, read back bit for bit and never unpickled.

:func:`write_trajectory_npz` stores ``t``, ``r``, ``g``, ``cost_rate``,
``commanded``, ``actuated`` and ``interpolated`` (each if set), the group
(JSON of :meth:`~geogait.lie.groups.LieGroup.to_dict`) and the
differentiation method's name and options (format version 2);
:func:`read_trajectory_npz` checks a file's signature and declared sizes
before anything is decompressed, reads only the members it knows, and
returns :class:`~geogait.data.trajectory.Trajectory` keywords. Version-1
files (written before groups existed) are read as SE(2) trials without
``commanded`` / ``actuated``.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from typing import Any

import numpy as np

from geogait.errors import GeogaitError
from geogait.data.checks import TrajectoryError
from geogait.data.differentiate import DIFFERENTIATION_METHODS, Differentiation, get_differentiation
from geogait.data.fileio import atomic_writer, check_numpy_file
from geogait.lie.groups import SE2, GroupError, GroupTypeError, get_group

__all__ = ["NPZ_FORMAT_VERSION", "read_trajectory_npz", "write_trajectory_npz"]

#: Version of the files :func:`write_trajectory_npz` writes. Version 2 adds the group (JSON of
#: ``LieGroup.to_dict``), ``commanded`` and ``actuated``; version-1 files are read as SE(2) with neither.
NPZ_FORMAT_VERSION = 2
_NPZ_FORMAT_VERSION = NPZ_FORMAT_VERSION
#: The arrays :func:`write_trajectory_npz` writes; others in a file are ignored
#: (and never read, so an archive with large foreign members costs nothing).
_NPZ_KEYS = ("t", "r", "g", "cost_rate", "commanded", "actuated", "interpolated", "group",
             "differentiation", "differentiation_options", "format_version")
#: File signatures: a zip archive (local file header, or an empty archive's
#: end record), a single .npy array, a pickle (protocol 2 and later).
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
_NPY_MAGIC = b"\x93NUMPY"
_PICKLE_MAGIC = b"\x80"


def _short(value: Any, limit: int = 120) -> str:
    text = str(value)
    return text if len(text) <= limit else text[:limit] + "..."


def _check_npz_signature(path: str | os.PathLike, where: str) -> None:
    """Refuse, by its first bytes, a file that is neither a zip archive nor a .npy array.

    Without this numpy reports any other file as "pickled data" and suggests
    loading it with ``allow_pickle=True``, the one thing never to do with an
    untrusted file. OSError (missing file, a directory) propagates.
    """
    with open(path, "rb") as fh:
        head = fh.read(8)
    if head.startswith(_ZIP_MAGIC) or head.startswith(_NPY_MAGIC):
        return
    if not head:
        what = "the file is empty"
    elif head.startswith(_PICKLE_MAGIC):
        what = "the file is a Python pickle (geogait never unpickles data)"
    else:
        what = f"the file starts with the bytes {head!r}, not an .npz (zip) signature"
    raise TrajectoryError(
        f"{where}: not an .npz archive written by Trajectory.save_npz: {what}; write the "
        f"trial with Trajectory.save_npz (or as CSV and read it with Trajectory.from_csv)"
    )


def _npz_member(data: Any, key: str, where: str) -> np.ndarray:
    """One array of an open npz archive, with a TrajectoryError for anything unreadable."""
    try:
        value = data[key]
    except ValueError as exc:  # numpy refuses object arrays without allow_pickle
        if "pickle" in str(exc).lower():
            raise TrajectoryError(
                f"{where}: the array {key!r} needs pickle to load ({_short(exc)}); geogait "
                f"never unpickles data; write the file with Trajectory.save_npz"
            ) from None
        raise TrajectoryError(
            f"{where}: the array {key!r} is not a readable .npy member ({_short(exc)}); the "
            f"file is corrupt: write it again with Trajectory.save_npz"
        ) from None
    except (OSError, EOFError, zipfile.BadZipFile, zlib.error, NotImplementedError) as exc:
        raise TrajectoryError(
            f"{where}: the array {key!r} cannot be read ({_short(exc)}); the file is corrupt "
            f"or truncated: write it again with Trajectory.save_npz"
        ) from None
    if not isinstance(value, np.ndarray):
        raise TrajectoryError(
            f"{where}: the member {key!r} is not a .npy array (a zip that is not an npz?); "
            f"write the file with Trajectory.save_npz"
        )
    return value


def _npz_scalar(stored: dict[str, np.ndarray], key: str, kind: str, where: str,
                default: Any = None) -> Any:
    """The 0-d ``integer`` or ``text`` array ``stored[key]`` as a Python value (``default`` if absent)."""
    if key not in stored:
        return default
    a = stored[key]
    ok = a.ndim == 0 and (np.issubdtype(a.dtype, np.integer) if kind == "integer"
                          else a.dtype.kind == "U")
    if not ok:
        raise TrajectoryError(
            f"{where}: {key} must be a single {kind} value, got an array of dtype {a.dtype} "
            f"and shape {a.shape}; write the file with Trajectory.save_npz"
        )
    return int(a) if kind == "integer" else str(a)


def _npz_json(text: str, key: str, where: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise TrajectoryError(
            f"{where}: the stored {key} is not valid JSON ({exc}); rewrite the file with "
            f"Trajectory.save_npz"
        ) from None



def _stored_members(path: str | os.PathLike, where: str) -> dict[str, np.ndarray]:
    """The known members of a trial's npz archive, after its signature and declared sizes are checked."""
    _check_npz_signature(path, where)
    check_numpy_file(path, where=where, error=TrajectoryError)  # declared sizes, before decompressing
    try:
        data = np.load(path, allow_pickle=False)
    except (ValueError, EOFError, zipfile.BadZipFile, NotImplementedError) as exc:  # an unknown zip version
        raise TrajectoryError(
            f"{where}: not an .npz archive written by Trajectory.save_npz "
            f"({_short(exc)}); write the file with Trajectory.save_npz"
        ) from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise TrajectoryError(
            f"{where}: holds a single array (a .npy file), not an .npz archive written "
            f"by Trajectory.save_npz; save the trial with Trajectory.save_npz"
        )
    with data:
        missing = [k for k in ("t", "r", "g") if k not in data.files]
        if missing:
            shown = data.files[:20] + (["..."] if len(data.files) > 20 else [])
            raise TrajectoryError(
                f"{where}: missing array(s) {missing}; the file holds {shown}, "
                f"expected t, r, g (and optionally cost_rate); write the file with "
                f"Trajectory.save_npz"
            )
        stored = {k: _npz_member(data, k, where) for k in _NPZ_KEYS if k in data.files}
    for key in ("t", "r", "g", "cost_rate", "commanded", "actuated", "interpolated"):
        flag = key in ("actuated", "interpolated")
        kinds = "biu" if flag else "iufc"
        if key in stored and stored[key].dtype.kind not in kinds:
            raise TrajectoryError(
                f"{where}: the array {key!r} has dtype {stored[key].dtype}, expected "
                + ("bool (or integer indices)" if flag else "numbers (integer or float)")
                + "; write the file with Trajectory.save_npz"
            )
    return stored


def _stored_version(stored: dict[str, np.ndarray], where: str) -> int:
    version = _npz_scalar(stored, "format_version", "integer", where, default=1)
    if version < 1:
        raise TrajectoryError(
            f"{where}: format_version {version} is not a valid version (1 or "
            f"{_NPZ_FORMAT_VERSION}); write the file with Trajectory.save_npz"
        )
    if version > _NPZ_FORMAT_VERSION:
        raise TrajectoryError(
            f"{where}: file format version {version} is newer than this geogait "
            f"reads (up to {_NPZ_FORMAT_VERSION}); upgrade geogait"
        )
    return version


def _stored_group(stored: dict[str, np.ndarray], where: str) -> Any:
    text = _npz_scalar(stored, "group", "text", where)
    if text is None:
        return SE2
    spec = _npz_json(text, "group", where)
    try:
        return get_group(spec)
    except (GroupError, GroupTypeError) as exc:
        raise TrajectoryError(
            f"{where}: the stored group {_short(spec, 60)} is not a group "
            f"({_short(exc)}); rewrite the file with Trajectory.save_npz"
        ) from None


def _stored_differentiation(stored: dict[str, np.ndarray], where: str) -> Differentiation:
    name = _npz_scalar(stored, "differentiation", "text", where, default="central")
    opts = _npz_json(_npz_scalar(stored, "differentiation_options", "text", where,
                                 default="{}"), "differentiation_options", where)
    if not isinstance(opts, dict):
        raise TrajectoryError(
            f"{where}: the stored differentiation_options must be a JSON object, got "
            f"{type(opts).__name__}; pass differentiation=<strategy>, or rewrite the "
            f"file with Trajectory.save_npz"
        )
    if name not in DIFFERENTIATION_METHODS:
        raise TrajectoryError(
            f"{where}: stored differentiation method {name[:40]!r} is not one of "
            f"{list(DIFFERENTIATION_METHODS)}; pass differentiation=<strategy>"
        )
    try:
        return get_differentiation(name, **opts)
    except (TypeError, GeogaitError) as exc:
        raise TrajectoryError(
            f"{where}: the stored differentiation {name!r} with options "
            f"{_short(opts)} is invalid ({_short(exc)}); pass "
            f"differentiation=<strategy>, or rewrite the file with Trajectory.save_npz"
        ) from None


def read_trajectory_npz(path: str | os.PathLike, *, differentiation: str | Differentiation | None = None,
                        where: str | None = None) -> dict[str, Any]:
    """The fields of a trial written by :func:`write_trajectory_npz`, as Trajectory keywords.

    Parameters
    ----------
    path : path-like
        The ``.npz`` file.
    differentiation : str or Differentiation, optional
        Overrides the stored differentiation method (needed for custom
        strategies, which are not in
        :data:`~geogait.data.differentiate.DIFFERENTIATION_METHODS`).
    where : str, optional
        What is reading, for messages (default ``read_trajectory_npz(path)``).

    Returns
    -------
    dict
        ``t``, ``r``, ``g``, ``cost_rate``, ``differentiation``, ``group``,
        ``commanded``, ``actuated`` and ``interpolated``.

    Raises
    ------
    TrajectoryError
        The file is not a trial written by :func:`write_trajectory_npz`, is
        corrupt or crafted, or declares more data than the read limit
        (:func:`geogait.data.fileio.max_read_bytes`, ``GEOGAIT_MAX_READ_MB``).
    """
    where = f"read_trajectory_npz({os.fspath(path)!r})" if where is None else where
    stored = _stored_members(path, where)
    version = _stored_version(stored, where)
    group: Any = SE2
    commanded = actuated = None
    if version >= 2:
        group = _stored_group(stored, where)
        commanded = stored.get("commanded")
        actuated = stored.get("actuated")
    if differentiation is None:
        differentiation = _stored_differentiation(stored, where)
    return {"t": stored["t"], "r": stored["r"], "g": stored["g"], "cost_rate": stored.get("cost_rate"),
            "differentiation": differentiation, "group": group, "commanded": commanded, "actuated": actuated,
            "interpolated": stored.get("interpolated")}


def write_trajectory_npz(traj: Any, path: str | os.PathLike) -> None:
    """Write every field of ``traj`` to ``path`` exactly (no ``.npz`` suffix is added).

    Only plain arrays and strings are written, so the file loads with
    ``allow_pickle=False``; the write is atomic (an interrupted save leaves
    any old file intact).

    Parameters
    ----------
    traj : Trajectory
        The trial.
    path : path-like
        The file to write.
    """
    arrays = {
        "t": traj.t, "r": traj.r, "g": traj.g,
        "group": np.array(json.dumps(traj.group.to_dict(), sort_keys=True)),
        "differentiation": np.array(traj.differentiation.name),
        "differentiation_options": np.array(
            json.dumps(traj.differentiation.options(), sort_keys=True)),
        "format_version": np.array(_NPZ_FORMAT_VERSION),
    }
    if traj.cost_rate is not None:
        arrays["cost_rate"] = traj.cost_rate
    if traj.commanded is not None:
        arrays["commanded"] = traj.commanded
    if traj.actuated is not None:
        arrays["actuated"] = traj.actuated
    if traj.interpolated is not None:
        arrays["interpolated"] = traj.interpolated
    with atomic_writer(path, "wb") as fh:  # an interrupted save leaves any old file intact
        np.savez(fh, **arrays)
