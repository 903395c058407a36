"""Strict JSON files: NumPy values converted, no NaN written, broken files named.

:func:`write_json` converts NumPy scalars and arrays and writes strict JSON
(RFC 8259 has no NaN or Infinity) atomically (:mod:`geogait.data.atomic`):
non-finite numbers are refused by default, or written as ``null`` with
``nonfinite="null"`` (what the experiment figures do). :func:`read_json`
checks the file's size against the read limit
(:func:`geogait.data.bounded.check_text_file`), names the file and says it is
corrupt or truncated instead of ``Expecting ',' delimiter``.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

from geogait.data.atomic import atomic_write
from geogait.data.bounded import check_text_file
from geogait.data.fileformat import FileFormatError, StateTypeError

__all__ = ["to_jsonable", "write_json", "read_json"]


def to_jsonable(obj, *, nonfinite: str = "error", where: str = "value"):
    """``obj`` with NumPy scalars and arrays turned into Python numbers and lists, for strict JSON.

    Dicts (keys become ``str``), lists and tuples are converted recursively,
    ``os.PathLike`` becomes ``str``; other objects are returned unchanged
    (``json`` then refuses what it cannot encode). A non-finite float (NaN,
    ±inf) raises :class:`StateTypeError` when ``nonfinite="error"`` and becomes
    ``None`` when ``nonfinite="null"``.

    Parameters
    ----------
    obj : object
        The value to convert.
    nonfinite : {"error", "null"}
        What to do with NaN and infinities.
    where : str
        What ``obj`` is, for the message.

    Returns
    -------
    object
        ``obj`` with plain Python numbers, lists and ``str`` keys.

    Raises
    ------
    StateTypeError
        A non-finite float with ``nonfinite="error"``.
    ValueError
        ``nonfinite`` is neither ``"error"`` nor ``"null"``.
    """
    if nonfinite not in ("error", "null"):
        raise ValueError(f"nonfinite must be 'error' or 'null', got {nonfinite!r}")
    return _jsonable(obj, nonfinite, where)


def _jsonable(obj, nonfinite, where):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v, nonfinite, f"{where}[{k!r}]") for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v, nonfinite, f"{where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist(), nonfinite, where)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        if math.isfinite(obj):
            return float(obj)
        if nonfinite == "null":
            return None
        raise StateTypeError(f"{where} is {float(obj)!r}; strict JSON has no NaN or infinity "
                             "(pass nonfinite='null' to write it as null)")
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return obj


def write_json(path, obj, *, indent: int | None = 2, nonfinite: str = "error", sort_keys: bool = False) -> None:
    """Write ``obj`` as strict JSON to ``path``, atomically (see :func:`atomic_writer`).

    NumPy values are converted with :func:`to_jsonable`; ``nonfinite`` says
    what to do with NaN and infinities: ``"error"`` (default) refuses them,
    ``"null"`` writes ``null``. The text is ``json.dumps(obj, indent=indent)``
    exactly (no trailing newline), so outputs match those written before this
    helper existed.

    Parameters
    ----------
    path : path-like
        The file to write (replaced atomically).
    obj : object
        The value (dicts, lists, numbers, strings, NumPy values).
    indent : int or None
        As for :func:`json.dumps` (default 2).
    nonfinite : {"error", "null"}
        What to do with NaN and infinities.
    sort_keys : bool
        As for :func:`json.dumps`.

    Raises
    ------
    StateTypeError
        A value JSON cannot hold, or a non-finite number with
        ``nonfinite="error"``.
    """
    data = to_jsonable(obj, nonfinite=nonfinite, where=f"write_json({os.fspath(path)!r})")
    try:
        text = json.dumps(data, indent=indent, allow_nan=False, sort_keys=sort_keys)
    except (TypeError, ValueError) as exc:
        raise StateTypeError(f"write_json: cannot write {os.fspath(path)!r} as JSON: {exc}") from None
    atomic_write(path, text)


def read_json(path, *, what: str = "JSON file"):
    """Parse the strict JSON file ``path``; a broken file raises :class:`FileFormatError` naming it.

    ``what`` says what the file is for the message (e.g. ``"checkpoint"``).
    NaN and Infinity literals are refused (not strict JSON). A file nested
    too deeply for the parser (``RecursionError``) or too large to hold in
    memory (``MemoryError``) is a corrupt file too: no geogait file is
    either. A UTF-8 byte-order mark at the start is skipped. A missing file
    raises ``FileNotFoundError`` as usual.

    Parameters
    ----------
    path : path-like
        The file.
    what : str
        What the file is, for messages.

    Returns
    -------
    object
        The parsed JSON value.

    Raises
    ------
    FileFormatError
        The file is not strict UTF-8 JSON, is nested too deeply, or is larger
        than the read limit :func:`max_read_bytes` (``GEOGAIT_MAX_READ_MB``).
    """
    path = os.fspath(path)
    check_text_file(path, where=f"{what} {path!r}")
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
        # utf-8-sig: a byte-order mark (some Windows editors write one) is skipped, as the CSV readers do
        return json.loads(raw.decode("utf-8-sig"), parse_constant=_refuse_constant)
    except RecursionError:
        raise FileFormatError(f"{what} {path!r} is corrupt or crafted (JSON nested too deeply to read); "
                              "restore or re-create it") from None
    except MemoryError:
        raise FileFormatError(f"{what} {path!r} is corrupt or crafted (too large to read into memory); "
                              "restore or re-create it") from None
    except UnicodeDecodeError as exc:
        raise FileFormatError(f"{what} {path!r} is not UTF-8 text (byte {exc.start}); "
                              "is it the right file?") from None
    except json.JSONDecodeError as exc:
        raise FileFormatError(f"{what} {path!r} is corrupt or truncated (invalid JSON at line {exc.lineno}, "
                              f"column {exc.colno}: {exc.msg}); restore or re-create it") from None
    except ValueError:  # an integer literal of more digits than int() converts (sys.get_int_max_str_digits)
        raise FileFormatError(f"{what} {path!r} is corrupt or crafted (a number with thousands of digits); "
                              "restore or re-create it") from None


def _refuse_constant(name):
    raise json.JSONDecodeError(f"{name} is not allowed in strict JSON", name, 0)
