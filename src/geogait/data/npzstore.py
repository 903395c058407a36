"""State files without pickle: a nested dict of JSON values and NumPy arrays in one ``.npz``.

A model file from someone else must not be able to run code when loaded.
:func:`save_state` stores a nested dict whose leaves are JSON scalars, lists,
``None`` or numeric/bool NumPy arrays as one ``.npz``: the arrays as ``.npy``
members and everything else as one JSON text member. :func:`load_state` reads
it with ``np.load(allow_pickle=False)`` only, after checking the zip magic
bytes, the declared sizes (:func:`geogait.data.bounded.check_archive`), the
member names, a format tag and version, and the dtype of every array;
anything else raises :class:`~geogait.data.fileformat.FileFormatError`.

The state protocol built on it: an object that can be stored implements
``to_state(self) -> dict`` (a nested dict as above, with a ``"kind"`` string)
and a classmethod ``from_state(cls, state)`` that validates what it reads with
:func:`check_kind`, :func:`state_array` and :func:`state_value`.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import re
import zipfile
import zlib

import numpy as np

from geogait.data.atomic import atomic_writer
from geogait.data.bounded import check_archive
from geogait.data.fileformat import (
    PICKLE_MAGIC,
    ZIP_MAGIC,
    FileFormatError,
    StateTypeError,
)
from geogait.data.jsonio import _refuse_constant

__all__ = ["STATE_FORMAT", "STATE_VERSION", "save_state", "load_state", "check_kind", "state_array", "state_value"]

#: format tag stored in every state file (the JSON member's ``"format"`` entry)
STATE_FORMAT = "geogait-state"
#: version of the state-file layout; :func:`load_state` refuses newer versions
STATE_VERSION = 1

_JSON_MEMBER = "__state__"  # the npz key of the JSON text member
_ARRAY_KEY = "__ndarray__"  # {"__ndarray__": "a3"} stands for the array stored as member a3
_FLOAT_KEY = "__float__"  # {"__float__": "nan"} stands for a non-finite float scalar
_ARRAY_MEMBER = re.compile(r"a[0-9]+\Z")
_ARRAY_KINDS = "biufc"  # bool, signed and unsigned integers, floats, complex: what a state array may hold
_NONFINITE = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}


def save_state(path, state: dict) -> None:
    """Write the nested dict ``state`` to ``path`` as one ``.npz``, atomically, without pickle.

    Leaves may be ``None``, ``bool``, ``int``, ``float`` (NaN and ±inf are
    kept), ``str``, lists/tuples of those (tuples come back as lists), dicts
    with ``str`` keys, NumPy scalars (stored as Python numbers) and NumPy
    arrays of bool, integer, float or complex dtype (stored bit-exactly as
    ``.npy`` members, dtype and shape kept). Anything else — object or string
    arrays, arbitrary objects — raises :class:`StateTypeError`. The file is
    written at ``path`` exactly (no ``.npz`` is appended). Read it back with
    :func:`load_state`.

    Parameters
    ----------
    path : path-like
        The file to write (replaced atomically).
    state : dict
        The nested state (str keys; the reserved keys ``__ndarray__`` and
        ``__float__`` are refused).

    Raises
    ------
    StateTypeError
        ``state`` holds a value a state file cannot hold.
    """
    if not isinstance(state, dict):
        raise StateTypeError(f"save_state: state must be a dict, got {type(state).__name__}")
    arrays: dict[str, np.ndarray] = {}
    tree = _encode(state, arrays, "state")
    text = json.dumps({"format": STATE_FORMAT, "version": STATE_VERSION, "state": tree}, allow_nan=False)
    members = {_JSON_MEMBER: np.asarray(text, dtype=np.str_), **arrays}
    with atomic_writer(path, "wb") as fh:
        np.savez_compressed(fh, **members)


def _encode(obj, arrays, where):
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in _ARRAY_KINDS or obj.dtype.fields is not None:
            raise StateTypeError(f"save_state: {where} is an array of dtype {obj.dtype}; only bool and numeric "
                                 "arrays can be stored (use a list of str for names)")
        name = f"a{len(arrays)}"
        arrays[name] = obj  # np.save keeps dtype, shape (0-d too) and memory order
        return {_ARRAY_KEY: name}
    if isinstance(obj, np.generic):
        if obj.dtype.kind not in "biuf":
            raise StateTypeError(f"save_state: {where} is a NumPy {obj.dtype} scalar; store it as a 0-d array")
        obj = obj.item()
    if isinstance(obj, bool):
        return obj
    if isinstance(obj, numbers.Integral):
        return int(obj)
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else {_FLOAT_KEY: repr(obj)}
    if isinstance(obj, (list, tuple)):
        return [_encode(v, arrays, f"{where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise StateTypeError(f"save_state: {where} has a key {k!r} of type {type(k).__name__}; "
                                     "keys must be str")
            if k in (_ARRAY_KEY, _FLOAT_KEY):
                raise StateTypeError(f"save_state: {where} uses the reserved key {k!r}")
            out[k] = _encode(v, arrays, f"{where}[{k!r}]")
        return out
    raise StateTypeError(f"save_state: {where} is a {type(obj).__name__}, which a state file cannot hold; "
                         "convert it with its to_state() or to plain numbers, lists and arrays")


def load_state(path, *, what: str = "state file") -> dict:
    """Read a file written by :func:`save_state`; never unpickles, never runs code from the file.

    Checks, in order: the zip magic bytes (a pickle, e.g. an old
    ``model.pkl``, is named as such), the member names (one JSON text member
    plus ``a<N>.npy`` arrays, nothing else), the format tag and version, the
    types in the JSON, and that every array is bool or numeric and referenced
    exactly once. Any failure raises :class:`FileFormatError` naming the file
    (``what`` says what it is for the message). Before anything is
    decompressed, :func:`check_archive` checks the sizes the members declare
    against the read limit :func:`max_read_bytes` (``GEOGAIT_MAX_READ_MB``).

    Parameters
    ----------
    path : path-like
        The state file.
    what : str
        What the file is, for messages (e.g. ``"model file"``).

    Returns
    -------
    dict
        The state as :func:`save_state` was given it (tuples come back as lists).

    Raises
    ------
    FileFormatError
        The file is not a geogait state file, is corrupt or crafted, or holds
        more data than the read limit.
    """
    path = os.fspath(path)

    def bad(reason):
        return FileFormatError(f"{what} {path!r} {reason}")

    with open(path, "rb") as fh:
        head = fh.read(4)
    if not head.startswith(ZIP_MAGIC):
        if head.startswith(PICKLE_MAGIC):
            raise bad("is a pickle, not a geogait state file (.npz); it was not loaded, since loading a pickle "
                      "can run arbitrary code")
        raise bad("is not a geogait state file (not an .npz archive)" if head else "is empty")
    check_archive(path, where=f"{what} {path!r}")  # declared sizes, before anything is decompressed
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
    except (zipfile.BadZipFile, OSError, EOFError, NotImplementedError) as exc:  # NotImplemented: a zip version
        raise bad(f"is corrupt or truncated ({exc})") from None
    if len(set(names)) != len(names):
        raise bad("has duplicate members")
    keys = set()
    for name in names:
        key = name[:-4] if name.endswith(".npy") else None
        if key != _JSON_MEMBER and (key is None or not _ARRAY_MEMBER.match(key)):
            raise bad(f"has an unexpected member {name!r}; it was not written by geogait")
        keys.add(key)
    if _JSON_MEMBER not in keys:
        raise bad("has no geogait state (missing JSON member); it was not written by geogait")
    try:
        with np.load(path, allow_pickle=False) as npz:
            text = npz[_JSON_MEMBER]
            if text.dtype.kind != "U" or text.ndim != 0:
                raise bad(f"has a malformed state member (dtype {text.dtype}, shape {text.shape})")
            try:
                header = json.loads(str(text), parse_constant=_refuse_constant)
            except json.JSONDecodeError as exc:
                raise bad(f"has a corrupt state member (invalid JSON: {exc.msg})") from None
            if not isinstance(header, dict) or header.get("format") != STATE_FORMAT:
                raise bad(f"is not a geogait state file (format tag {STATE_FORMAT!r} missing)")
            version = header.get("version")
            if isinstance(version, bool) or not isinstance(version, int) or not 1 <= version <= STATE_VERSION:
                raise bad(f"has state-file version {version!r}; this geogait reads versions 1 to {STATE_VERSION} "
                          "(upgrade geogait or re-create the file)")
            if not isinstance(header.get("state"), dict):
                raise bad("has a malformed state (not a dict)")
            used: set[str] = set()
            state = _decode(header["state"], npz, used, bad, "state")
    except FileFormatError:
        raise
    except RecursionError:  # a crafted state nested deeper than the parser (or _decode) can follow
        raise bad("is corrupt or crafted (its state is nested too deeply to read)") from None
    except MemoryError:
        raise bad("is corrupt or crafted (a member too large to read into memory)") from None
    except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile, zlib.error, NotImplementedError) as exc:
        # np.load refuses object arrays with ValueError when allow_pickle=False; CRC errors of a damaged
        # archive surface as BadZipFile, short reads as EOFError or ValueError
        raise bad(f"is corrupt, truncated or crafted ({type(exc).__name__}: {exc})") from None
    unused = keys - used - {_JSON_MEMBER}
    if unused:
        raise bad(f"has unreferenced members {sorted(unused)}; it was not written by geogait")
    return state


def _decode(obj, npz, used, bad, where):
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    if isinstance(obj, list):
        return [_decode(v, npz, used, bad, f"{where}[{i}]") for i, v in enumerate(obj)]
    if not isinstance(obj, dict):  # pragma: no cover - json.loads returns nothing else
        raise bad(f"has a value of type {type(obj).__name__} at {where}")
    if _ARRAY_KEY in obj:
        name = obj[_ARRAY_KEY]
        if len(obj) != 1 or not isinstance(name, str) or not _ARRAY_MEMBER.match(name):
            raise bad(f"has a malformed array reference at {where}")
        if name in used:
            raise bad(f"references array member {name!r} twice")
        if name + ".npy" not in npz.files and name not in npz.files:
            raise bad(f"references a missing array member {name!r} at {where}")
        used.add(name)
        arr = npz[name]
        if arr.dtype.kind not in _ARRAY_KINDS or arr.dtype.fields is not None:
            raise bad(f"has an array of dtype {arr.dtype} at {where}; only bool and numeric arrays are allowed")
        return arr
    if _FLOAT_KEY in obj:
        value = obj[_FLOAT_KEY]
        if len(obj) != 1 or value not in _NONFINITE:
            raise bad(f"has a malformed float at {where}")
        return _NONFINITE[value]
    return {k: _decode(v, npz, used, bad, f"{where}[{k!r}]") for k, v in obj.items()}

# ---------------------------------------------------------------------------------------------
# validation helpers for from_state


def check_kind(state, kind: str) -> dict:
    """Return ``state`` after checking it is a dict whose ``"kind"`` is ``kind``; else :class:`FileFormatError`.

    Parameters
    ----------
    state : dict
        A state read by :func:`load_state`.
    kind : str
        The expected ``"kind"`` entry (the reader's class name).

    Returns
    -------
    dict
        ``state`` itself.

    Raises
    ------
    FileFormatError
        ``state`` is not a dict, or of another kind.
    """
    if not isinstance(state, dict):
        raise FileFormatError(f"{kind}.from_state: expected a dict, got {type(state).__name__}")
    if state.get("kind") != kind:
        raise FileFormatError(f"{kind}.from_state: the state is of kind {state.get('kind')!r}, not {kind!r}")
    return state


_DTYPES = {"f": np.float64, "i": np.int64, "b": np.bool_, "c": np.complex128}


def state_array(state: dict, key: str, *, what: str, kind: str = "f", ndim: int | None = None,
                shape: tuple | None = None, finite: bool = True, optional: bool = False):
    """``state[key]`` as a fresh NumPy array, checked; a mismatch raises :class:`FileFormatError`.

    ``kind`` is ``"f"`` (float64; ints and bools are refused), ``"i"``
    (int64, from any integer array), ``"b"`` (bool) or ``"c"`` (complex128,
    from float or complex). ``ndim`` and ``shape`` (``None`` entries are free)
    constrain the shape; ``finite`` refuses NaN and infinities. With
    ``optional=True`` a missing key or ``None`` gives ``None``. ``what`` names
    the reader for the message (e.g. ``"FourierSeries.from_state"``).

    Parameters
    ----------
    state : dict
        The state.
    key : str
        The entry to read.
    what : str
        The reader, for the message.
    kind : {"f", "i", "b", "c"}
        The dtype kind to return.
    ndim : int, optional
        The required number of dimensions.
    shape : tuple, optional
        The required shape (``None`` entries are free).
    finite : bool
        Refuse NaN and infinities (float and complex kinds).
    optional : bool
        A missing key or ``None`` gives ``None`` instead of an error.

    Returns
    -------
    ndarray or None
        A fresh array of the kind's dtype.

    Raises
    ------
    FileFormatError
        The entry is missing, not an array, or of the wrong dtype, shape or
        finiteness.
    """
    value = state.get(key) if isinstance(state, dict) else None
    if value is None:
        if optional:
            return None
        raise FileFormatError(f"{what}: missing array {key!r}")
    if not isinstance(value, np.ndarray):
        raise FileFormatError(f"{what}: {key!r} must be an array, got {type(value).__name__}")
    allowed = {"f": "f", "i": "iu", "b": "b", "c": "fc"}[kind]
    if value.dtype.kind not in allowed:
        raise FileFormatError(f"{what}: {key!r} has dtype {value.dtype}; expected {np.dtype(_DTYPES[kind])}")
    if ndim is not None and value.ndim != ndim:
        raise FileFormatError(f"{what}: {key!r} has shape {value.shape}; expected {ndim} dimensions")
    if shape is not None and (value.ndim != len(shape)
                              or any(s is not None and s != v for s, v in zip(shape, value.shape))):
        raise FileFormatError(f"{what}: {key!r} has shape {value.shape}; expected {shape}")
    if finite and value.dtype.kind in "fc" and not np.all(np.isfinite(value)):
        raise FileFormatError(f"{what}: {key!r} contains NaN or infinite values")
    return np.array(value, dtype=_DTYPES[kind], copy=True)


def state_value(state: dict, key: str, types, *, what: str, optional: bool = False, default=None,
                finite: bool = True):
    """``state[key]`` checked to be an instance of ``types`` (bools are not ints); else :class:`FileFormatError`.

    With ``optional=True`` a missing key gives ``default``. When ``types``
    includes ``float`` but not ``int``, an ``int`` is accepted and converted;
    a float must be finite unless ``finite=False``.

    Parameters
    ----------
    state : dict
        The state.
    key : str
        The entry to read.
    types : type or tuple of type
        The accepted types (``type(None)`` allows None).
    what : str
        The reader, for the message.
    optional : bool
        A missing key gives ``default`` instead of an error.
    default : object
        The value of a missing optional key.
    finite : bool
        Refuse a non-finite float.

    Returns
    -------
    object
        The value (an int converted to float when only float is accepted).

    Raises
    ------
    FileFormatError
        The entry is missing or of another type, or a float is not finite.
    """
    if not isinstance(state, dict) or key not in state:
        if optional:
            return default
        raise FileFormatError(f"{what}: missing entry {key!r}")
    value = state[key]
    types = types if isinstance(types, tuple) else (types,)
    if value is None and type(None) in types:
        return None
    if isinstance(value, bool) and bool not in types:
        raise FileFormatError(f"{what}: {key!r} must be {_names(types)}, got {value!r}")
    if float in types and isinstance(value, int) and not isinstance(value, bool) and int not in types:
        value = float(value)
    if not isinstance(value, types):
        raise FileFormatError(f"{what}: {key!r} must be {_names(types)}, got {type(value).__name__} {value!r}"[:300])
    if finite and isinstance(value, float) and not math.isfinite(value):
        raise FileFormatError(f"{what}: {key!r} must be finite, got {value!r}")
    return value


def _names(types):
    return " or ".join("None" if t is type(None) else t.__name__ for t in types)
