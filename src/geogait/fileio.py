"""Every file geogait writes or reads back: atomic writes, strict JSON, pickle-free state files.

Why this module exists (issue 10, item 6):

* **Atomic writes.** A run that is interrupted, or fails half-way, must never
  leave a truncated result, checkpoint or model file behind (DESIGN.md §5: "a
  failed trial ... never corrupts saved results"). :func:`atomic_writer`,
  :func:`atomic_write` and :func:`atomic_path` write to a temporary file in the
  target's directory, flush and ``fsync`` it, and ``os.replace`` it onto the
  target, which is atomic on POSIX and Windows. On any error (including
  ``KeyboardInterrupt``) the target is left as it was and the temporary file
  is removed. Only a hard kill (SIGKILL, power loss) can leave a temporary file
  behind; it is a hidden file named ``.<stem>-<random>.tmp<suffix>``.
* **Strict JSON.** :func:`write_json` converts NumPy scalars and arrays and
  writes strict JSON (RFC 8259 has no NaN or Infinity): non-finite numbers are
  refused by default, or written as ``null`` with ``nonfinite="null"`` (what
  the experiment figures do). :func:`read_json` names the file and says it is
  corrupt or truncated instead of ``Expecting ',' delimiter``.
* **State files without pickle.** A model file from someone else must not be
  able to run code when loaded. :func:`save_state` stores a nested dict whose
  leaves are JSON scalars, lists, ``None`` or numeric/bool NumPy arrays as one
  ``.npz``: the arrays as ``.npy`` members and everything else as one JSON
  text member. :func:`load_state` reads it with ``np.load(allow_pickle=False)``
  only, after checking the zip magic bytes, the member names, a format tag and
  version, and the dtype of every array; anything else raises
  :class:`FileFormatError`.

The state protocol built on it: an object that can be stored implements
``to_state(self) -> dict`` (a nested dict as above, with a ``"kind"`` string)
and a classmethod ``from_state(cls, state)`` that validates what it reads with
:func:`check_kind`, :func:`state_array` and :func:`state_value`.
"""

from __future__ import annotations

import contextlib
import json
import math
import numbers
import os
import re
import secrets
import zipfile
from pathlib import Path

import numpy as np

from .errors import GeogaitError

__all__ = [
    "FileFormatError", "StateTypeError", "atomic_path", "atomic_writer", "atomic_write", "to_jsonable",
    "write_json", "read_json", "save_state", "load_state", "check_kind", "state_array", "state_value",
    "STATE_FORMAT", "STATE_VERSION", "PICKLE_MAGIC", "ZIP_MAGIC",
]

#: format tag stored in every state file (the JSON member's ``"format"`` entry)
STATE_FORMAT = "geogait-state"
#: version of the state-file layout; :func:`load_state` refuses newer versions
STATE_VERSION = 1
#: first byte of a pickle of protocol 2 or later (``pickle`` module, PROTO opcode)
PICKLE_MAGIC = b"\x80"
#: local-file-header and empty-archive signatures of a zip file (PKWARE APPNOTE 4.3.7, 4.3.16)
ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")

_JSON_MEMBER = "__state__"  # the npz key of the JSON text member
_ARRAY_KEY = "__ndarray__"  # {"__ndarray__": "a3"} stands for the array stored as member a3
_FLOAT_KEY = "__float__"  # {"__float__": "nan"} stands for a non-finite float scalar
_ARRAY_MEMBER = re.compile(r"a[0-9]+\Z")
_ARRAY_KINDS = "biufc"  # bool, signed and unsigned integers, floats, complex: what a state array may hold
_NONFINITE = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}


class FileFormatError(GeogaitError, ValueError):
    """A file is not what geogait expected: corrupt, truncated, foreign, an old pickle, or crafted."""


class StateTypeError(GeogaitError, TypeError):
    """A value handed to :func:`save_state` (or :func:`write_json`) cannot be stored."""


# ---------------------------------------------------------------------------------------------
# atomic writes


def _fsync_dir(directory: Path) -> None:
    """Make the rename itself durable (POSIX); a no-op where directories cannot be opened."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path):
    """Context manager yielding a temporary ``Path`` to write; on success it replaces ``path``.

    For writers that want a file name rather than a file object
    (``Figure.savefig``, which picks the format from the suffix, so the
    temporary name keeps ``path``'s suffix). The temporary file is created
    (empty, with the usual permissions under the umask, or the existing
    target's permissions) in ``path``'s directory, which must exist. On leaving
    the block normally it is fsynced and moved onto ``path`` with
    ``os.replace``; if the block raises, the target is untouched and the
    temporary file is removed. A symbolic link at ``path`` is followed (the file
    it points to is replaced).
    """
    path = Path(os.fspath(path))
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    directory = path.parent
    mode = None
    with contextlib.suppress(OSError):
        mode = os.stat(path).st_mode & 0o7777
    while True:
        tmp = directory / f".{path.stem}-{secrets.token_hex(6)}.tmp{path.suffix}"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:  # pragma: no cover - 48 random bits collided
            continue
        os.close(fd)
        break
    try:
        if mode is not None:
            os.chmod(tmp, mode)
        yield tmp
        fd = os.open(tmp, os.O_RDWR)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(directory)


@contextlib.contextmanager
def atomic_writer(path, mode: str = "w", *, encoding: str = "utf-8", newline: str | None = None):
    """Context manager yielding an open file whose content replaces ``path`` atomically on success.

    ``mode`` is ``"w"`` (text, ``encoding`` and ``newline`` as for ``open``)
    or ``"wb"`` (bytes). See :func:`atomic_path` for what happens on errors::

        with atomic_writer("out.csv", newline="") as fh:
            csv.writer(fh).writerows(rows)
    """
    if mode not in ("w", "wt", "wb"):
        raise ValueError(f"atomic_writer: mode must be 'w' (text) or 'wb' (bytes), got {mode!r}")
    with atomic_path(path) as tmp:
        if "b" in mode:
            with open(tmp, "wb") as fh:
                yield fh
        else:
            with open(tmp, "w", encoding=encoding, newline=newline) as fh:
                yield fh


def atomic_write(path, data: str | bytes, *, encoding: str = "utf-8") -> None:
    """Write ``data`` (text, encoded with ``encoding``, or bytes) to ``path`` atomically."""
    if isinstance(data, str):
        data = data.encode(encoding)
    elif not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"atomic_write: data must be str or bytes, got {type(data).__name__}")
    with atomic_writer(path, "wb") as fh:
        fh.write(data)


# ---------------------------------------------------------------------------------------------
# strict JSON


def to_jsonable(obj, *, nonfinite: str = "error", where: str = "value"):
    """``obj`` with NumPy scalars and arrays turned into Python numbers and lists, for strict JSON.

    Dicts (keys become ``str``), lists and tuples are converted recursively,
    ``os.PathLike`` becomes ``str``; other objects are returned unchanged
    (``json`` then refuses what it cannot encode). A non-finite float (NaN,
    ±inf) raises :class:`StateTypeError` when ``nonfinite="error"`` and becomes
    ``None`` when ``nonfinite="null"``.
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
    either. A missing file raises ``FileNotFoundError`` as usual.
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
        return json.loads(raw.decode("utf-8"), parse_constant=_refuse_constant)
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


def _refuse_constant(name):
    raise json.JSONDecodeError(f"{name} is not allowed in strict JSON", name, 0)


# ---------------------------------------------------------------------------------------------
# state files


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
    (``what`` says what it is for the message).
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
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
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
    except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile) as exc:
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
    """Return ``state`` after checking it is a dict whose ``"kind"`` is ``kind``; else :class:`FileFormatError`."""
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
