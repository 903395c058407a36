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
* **Bounded reads** (issue 25, item 1). Every npz, npy, MATLAB and zip
  member geogait reads goes through :func:`check_archive`,
  :func:`check_npy`, :func:`check_matlab` (or :func:`check_numpy_file`,
  which picks one of the first two from the magic bytes) first, and every
  text file read whole through :func:`check_text_file`: the sizes a file
  *declares* (a zip member's uncompressed size, an ``.npy`` header's shape
  and dtype, a MATLAB element's byte count and dimensions) are checked
  against each other, against the file's real size and against one cap,
  :func:`max_read_bytes` (:data:`DEFAULT_MAX_READ_MB` MiB per file, raised
  with the environment variable :data:`MAX_READ_ENV`), before anything is
  decompressed into memory. A decompression bomb is refused with a
  :class:`FileFormatError` naming the file, the member, the declared size,
  the cap and the variable, instead of filling the memory.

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
import struct
import zipfile
import zlib
from pathlib import Path

import numpy as np

from geogait.errors import GeogaitError, InputError

__all__ = [
    "FileFormatError", "StateTypeError", "atomic_path", "atomic_writer", "atomic_write", "to_jsonable",
    "write_json", "read_json", "save_state", "load_state", "check_kind", "state_array", "state_value",
    "STATE_FORMAT", "STATE_VERSION", "PICKLE_MAGIC", "ZIP_MAGIC",
    "DEFAULT_MAX_READ_MB", "MAX_READ_ENV", "MAX_COMPRESSION_RATIO", "RATIO_CHECK_MIN_BYTES", "NPY_MAGIC",
    "max_read_bytes", "check_archive", "check_npy", "check_numpy_file", "check_matlab", "check_text_file",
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


# ---------------------------------------------------------------------------------------------
# bounded reads (issue 25, item 1): sizes a file declares are checked before anything is decompressed

#: Default cap, in MiB, on the data one file may hold once read: npz/npy, the sum over the members of
#: the larger of the bytes a member decompresses to and the memory of the array its header declares;
#: MATLAB, both the bytes read or decompressed and the memory of the arrays the elements declare; an
#: array element counts as at least 8 bytes (the float64 it becomes); CSV and JSON, the file's size.
#: Source: the 1 GiB peak-memory target of the fuzz benchmark of issue 25; a quarter of it leaves
#: room for the copies a reader makes.
DEFAULT_MAX_READ_MB = 256
#: Environment variable that overrides :data:`DEFAULT_MAX_READ_MB` (a positive number of MiB).
MAX_READ_ENV = "GEOGAIT_MAX_READ_MB"
#: Largest uncompressed-to-compressed size ratio of a zip member above :data:`RATIO_CHECK_MIN_BYTES`.
#: Measured data (float64 poses, shapes, times) deflate less than 3:1 and deflate itself cannot
#: exceed about 1032:1 (RFC 1951: a 258-byte match in at most 2 bits), which a constant fill nears;
#: 250:1 is far beyond real data and well below that.
MAX_COMPRESSION_RATIO = 250
#: Members that decompress to no more than this (16 MiB) are not held to the ratio: small constant
#: arrays (masks, zero covariances) compress very well and cost little.
RATIO_CHECK_MIN_BYTES = 16 * 2**20
#: First bytes of an ``.npy`` file or member (numpy.lib.format.MAGIC_PREFIX, NEP 1).
NPY_MAGIC = b"\x93NUMPY"

_MIB = 2**20
_FLOAT_BYTES = 8  # an element is counted as at least the float64 a reader turns it into
_CHUNK = 1 << 20  # decompression step: at most this many bytes of output at a time (1 MiB)
_FILE_CHUNK = 1 << 16  # bytes of a file read at a time while walking it (64 KiB)
#: Python memory of one MATLAB struct or cell element as scipy.io.loadmat returns it (measured with
#: tracemalloc, scipy 1.17: about 500 bytes per element of a struct array with one empty field).
_MAT_OBJECT_BYTES = 512
#: Cost charged for every MATLAB data element walked (a tag, at least one small Python object), so
#: that a file of millions of tiny elements is refused too, and the walk's work stays bounded.
_MAT_ELEMENT_BYTES = 128
#: Sizes of the MATLAB v5 data types (MAT-File Format, MathWorks 2013, table 1-1), by type number.
_MI_SIZES = {1: 1, 2: 1, 3: 2, 4: 2, 5: 4, 6: 4, 7: 4, 9: 8, 12: 8, 13: 8, 16: 1, 17: 2, 18: 4}
_MI_MATRIX, _MI_COMPRESSED = 14, 15
#: MATLAB array classes (MAT-File Format, table 1-3): numeric 6 (double) to 15 (uint64)
_MX_NUMERIC = range(6, 16)
_MX_CHAR, _MX_SPARSE = 4, 5
_MX_OBJECTS = (1, 2, 3, 16, 17)  # cell, struct, object, function, opaque: one Python object per element
_MX_OPAQUE = (16, 17)  # function handles and opaque objects: flags, then names and their contents
_MAX_MAT_DIMS_BYTES = 4 * 64  # a dims element of more than 64 dimensions is crafted
#: Characters a MATLAB character array may declare beyond the bytes of text it holds: MATLAB writes
#: a blank 1 x 1 array with no data (scipy's test file nasty_duplicate_fieldnames.mat), never more.
_MAT_CHAR_SLACK = 1024


def max_read_bytes() -> int:
    """The cap on the data one file may hold once read, in bytes (see :data:`DEFAULT_MAX_READ_MB`).

    Returns
    -------
    int
        ``DEFAULT_MAX_READ_MB`` MiB, or the number of MiB (2**20 bytes) in the
        environment variable :data:`MAX_READ_ENV` (``GEOGAIT_MAX_READ_MB``)
        when it is set; read on every call, so a change takes effect at once.

    Raises
    ------
    InputError
        The variable is set but is not a positive finite number.
    """
    text = os.environ.get(MAX_READ_ENV)
    if text is None:
        return DEFAULT_MAX_READ_MB * _MIB
    try:
        value = float(text.strip())
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0) or value * _MIB >= 2**63:
        raise InputError(f"the environment variable {MAX_READ_ENV} must be a positive number of megabytes "
                         f"(MiB), e.g. {4 * DEFAULT_MAX_READ_MB}, got {text[:40]!r}; fix it or unset it "
                         f"(the default is {DEFAULT_MAX_READ_MB})")
    return max(1, int(value * _MIB))


def _size(n: int) -> str:
    """A byte count for messages: '3.9 GiB (4,194,304,000 bytes)'."""
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", _MIB), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit} ({n:,} bytes)"
    return f"{n:,} bytes"


class _Budget:
    """The running total of one file's data, refused as soon as it passes the cap."""

    def __init__(self, where: str, error, limit: int | None):
        self.where, self.error = where, error
        self.cap = max_read_bytes() if limit is None else int(limit)
        self.total = 0

    def too_big(self, what: str, size: int, verb: str = "declares",
                why: str = "for its size it is corrupt or a decompression bomb") -> Exception:
        """The refusal of ``what``, which ``verb`` ``size`` bytes of data (``why`` says what that suggests)."""
        return self.error(
            f"{self.where}: {what} {verb} {_size(size)} of data, more than the read limit of "
            f"{_size(self.cap)} per file, so the file was not read ({why}); if it is genuine, raise the "
            f"limit with the environment variable {MAX_READ_ENV}=<MiB> (now {self.cap / _MIB:g})")

    def add(self, what: str, size: int, verb: str = "declares", own: int | None = None) -> None:
        """Charge ``size`` more bytes for ``what`` (``own`` bytes in all); refuse once the file passes the cap."""
        self.total += size
        if self.total > self.cap:
            own = size if own is None else own
            if own < self.total:
                what, verb = f"{what}, with what comes before it in the file,", "brings it to"
            raise self.too_big(what, self.total, verb)


class _MalformedHeader(Exception):
    """An .npy header numpy's parser fails on with something other than ValueError (tokenize.TokenError...)."""


def _npy_header(fh):
    """``(shape, dtype, header bytes)`` of the .npy stream ``fh`` at its magic; ValueError if malformed."""
    try:
        return _parse_npy_header(fh)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error, NotImplementedError, RuntimeError):
        raise  # what np.load raises too, and the readers report
    except Exception as exc:  # noqa: BLE001 - numpy's literal parser lets SyntaxError, TokenError... through
        raise _MalformedHeader(f"{type(exc).__name__}: {str(exc)[:80]}") from None


def _malformed(budget: "_Budget", label: str, exc: _MalformedHeader) -> Exception:
    return budget.error(f"{budget.where}: {label} has a malformed .npy header ({exc}), so it was not read (the "
                        f"file is corrupt or crafted); re-create it")


def _parse_npy_header(fh):
    from numpy.lib import format as npy_format

    version = npy_format.read_magic(fh)
    if version == (1, 0):
        shape, _, dtype = npy_format.read_array_header_1_0(fh)
        length = 10
    elif version in ((2, 0), (3, 0)):  # 3.0 differs only in the header's text encoding (UTF-8)
        shape, _, dtype = npy_format.read_array_header_2_0(fh)
        length = 12
    else:  # pragma: no cover - read_magic accepts other versions, read_array refuses them
        raise ValueError(f"unknown .npy format version {version}")
    return shape, dtype, length


def _array_bytes(shape, dtype) -> tuple[int, int]:
    """``(raw bytes, counted bytes)`` of an array of ``shape`` and ``dtype`` (counted: >= 8 per element)."""
    count = math.prod(int(n) for n in shape)
    return count * dtype.itemsize, count * max(dtype.itemsize, _FLOAT_BYTES)


def check_archive(path, *, where: str | None = None, error=FileFormatError, limit: int | None = None) -> int:
    """Check the sizes a zip (``.npz``) archive declares, before any member is decompressed.

    For every member: its declared uncompressed size and, for ``.npy``
    members, the shape times the item size its header declares (the header
    is read from the member's stream, which decompresses only its first
    bytes) are checked against the cap :func:`max_read_bytes` (summed over
    the members, each element counted as at least 8 bytes) and against each
    other (a header may not declare more data than the member holds), and a
    member larger than :data:`RATIO_CHECK_MIN_BYTES` may not expand more than
    :data:`MAX_COMPRESSION_RATIO` times. An archive that cannot be parsed is
    left to the reader, which refuses it with its own message (and cannot
    allocate more than the checked members either).

    Parameters
    ----------
    path : path-like
        The archive.
    where : str, optional
        Prefix of the messages, e.g. ``"read_points('a.npz')"``; default
        ``repr(path)``.
    error : type, optional
        The exception class raised (a :class:`GeogaitError` subclass taking a
        message); default :class:`FileFormatError`.
    limit : int, optional
        The cap in bytes; default :func:`max_read_bytes`.

    Returns
    -------
    int
        The bytes counted against the cap.

    Raises
    ------
    FileFormatError
        (or ``error``) A member declares more than the cap, more than it
        holds, or expands more than the ratio allows.
    InputError
        :data:`MAX_READ_ENV` is malformed.
    """
    path = os.fspath(path)
    budget = _Budget(where or repr(path), error, limit)
    try:
        zf = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, NotImplementedError):
        return 0  # not a readable zip: the reader refuses it (np.load parses it the same way)
    with zf:
        for info in zf.infolist():
            name, declared = info.filename, int(info.file_size)
            label = f"the member {name[:80]!r}"
            if declared > budget.cap:
                raise budget.too_big(label, declared)
            if (info.compress_type != zipfile.ZIP_STORED and declared > RATIO_CHECK_MIN_BYTES
                    and declared > MAX_COMPRESSION_RATIO * max(int(info.compress_size), 1)):
                raise budget.error(
                    f"{budget.where}: {label} declares {_size(declared)} from {_size(info.compress_size)} "
                    f"compressed, a ratio above {MAX_COMPRESSION_RATIO}:1 that no recorded data reaches, so "
                    f"it was not read (the file is corrupt or a decompression bomb); re-create it, or store "
                    f"it with numpy.savez (uncompressed) if it is genuine")
            header = None
            try:
                with zf.open(info) as fh:
                    if fh.read(len(NPY_MAGIC)) == NPY_MAGIC:  # numpy reads any member with this magic as .npy
                        fh.seek(0)
                        shape, dtype, _ = _npy_header(fh)
                        header = shape, dtype, fh.tell()
            except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error, NotImplementedError,
                    RuntimeError):
                pass  # a member numpy cannot parse either: the reader refuses it when it gets there
            except _MalformedHeader as exc:
                raise _malformed(budget, label, exc) from None
            counted = declared
            if header is not None:
                shape, dtype, start = header
                raw, counted = _array_bytes(shape, dtype)
                if counted > budget.cap:
                    raise budget.too_big(f"{label} (shape {shape}, dtype {dtype})", counted)
                if not dtype.hasobject and start + raw > declared:
                    raise budget.error(
                        f"{budget.where}: {label} declares an array of shape {shape} and dtype {dtype} "
                        f"({_size(raw)}) but holds only {_size(max(declared - start, 0))}, so it was "
                        f"not read (the file is corrupt or crafted); re-create it")
                counted = max(counted, declared)
            budget.add(label, counted)
    return budget.total


def check_npy(path, *, where: str | None = None, error=FileFormatError, limit: int | None = None) -> int:
    """Check the array an ``.npy`` file declares against the cap and against the file's size.

    Parameters
    ----------
    path : path-like
        The ``.npy`` file.
    where, error, limit
        As for :func:`check_archive`.

    Returns
    -------
    int
        The bytes counted against the cap (each element at least 8).

    Raises
    ------
    FileFormatError
        (or ``error``) The header declares more than the cap, or more data
        than the file holds.
    InputError
        :data:`MAX_READ_ENV` is malformed.
    """
    path = os.fspath(path)
    budget = _Budget(where or repr(path), error, limit)
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        try:
            shape, dtype, _ = _npy_header(fh)
        except (ValueError, EOFError, OSError):
            return 0  # not a readable .npy header: np.load refuses it the same way
        except _MalformedHeader as exc:
            raise _malformed(budget, "the array", exc) from None
        start = fh.tell()
    raw, counted = _array_bytes(shape, dtype)
    label = f"the array (shape {shape}, dtype {dtype})"
    if counted > budget.cap:
        raise budget.too_big(label, counted)
    if not dtype.hasobject and start + raw > size:
        raise budget.error(f"{budget.where}: the header declares an array of shape {shape} and dtype {dtype} "
                           f"({_size(raw)}) but the file holds only {_size(max(size - start, 0))}, so it was not "
                           f"read (the file is truncated or crafted); re-create it")
    budget.add(label, max(counted, size))
    return budget.total


def check_numpy_file(path, *, where: str | None = None, error=FileFormatError, limit: int | None = None) -> int:
    """:func:`check_archive` or :func:`check_npy`, chosen by the file's magic bytes (else nothing).

    Parameters
    ----------
    path : path-like
        An ``.npz`` or ``.npy`` file; a file with neither signature is left
        to the reader (which refuses it).
    where, error, limit
        As for :func:`check_archive`.

    Returns
    -------
    int
        The bytes counted against the cap (0 for a file of neither kind).

    Raises
    ------
    FileFormatError
        (or ``error``) As :func:`check_archive` and :func:`check_npy`.
    InputError
        :data:`MAX_READ_ENV` is malformed.
    """
    with open(path, "rb") as fh:
        head = fh.read(len(NPY_MAGIC))
    if head.startswith(ZIP_MAGIC):
        return check_archive(path, where=where, error=error, limit=limit)
    if head == NPY_MAGIC:
        return check_npy(path, where=where, error=error, limit=limit)
    return 0


def check_text_file(path, *, where: str | None = None, error=FileFormatError, limit: int | None = None) -> int:
    """Check that a text file read whole (CSV, JSON) is no larger than the cap.

    Parameters
    ----------
    path : path-like
        The file.
    where, error, limit
        As for :func:`check_archive`.

    Returns
    -------
    int
        The file's size in bytes.

    Raises
    ------
    FileFormatError
        (or ``error``) The file is larger than :func:`max_read_bytes`.
    InputError
        :data:`MAX_READ_ENV` is malformed.
    """
    path = os.fspath(path)
    budget = _Budget(where or repr(path), error, limit)
    size = os.path.getsize(path)
    if size > budget.cap:
        raise budget.too_big("the file", size, "holds", "it is read whole into memory, as text")
    return size


class _MatWalk:
    """Walks the data elements of one MATLAB v5 variable as its bytes arrive, charging a :class:`_Budget`.

    It follows the tags only (8 bytes each; data it does not need is skipped
    by counting), so it holds O(1) memory: every element must fit in the
    matrix that contains it, a numeric part may not hold more elements than
    the matrix's dimensions, and each matrix is charged the memory of the
    array its dimensions declare (:data:`_MAT_OBJECT_BYTES` per struct or
    cell element) before the reader could allocate it.
    """

    def __init__(self, budget: _Budget, order: str, label: str):
        self.budget, self.order, self.label = budget, order, label  # budget: the arrays' memory
        self.pos = 0  # bytes of the variable consumed
        self.stack: list[dict] = []  # open matrices: end, child, cls, complex, count
        self.skip = 0  # data bytes still to skip
        self.need = 8  # bytes to collect before the next decision
        self.buf = bytearray()
        self.state = "tag"  # what the collected bytes are: "tag", "flags" (array flags) or "dims"
        self.pad = self.rest = 0  # of the element being read: its padding, its data after what is collected
        self.done = False
        self.started = False

    def bad(self, reason: str) -> Exception:
        return self.budget.error(f"{self.budget.where}: {self.label} {reason}, so it was not read (the file is "
                                 f"corrupt or crafted); save it again with MATLAB's save(..., '-v7')")

    def feed(self, data) -> None:
        view = memoryview(data)
        i, n = 0, len(view)
        while i < n and not self.done:
            if self.skip:
                step = min(self.skip, n - i)
                self.skip -= step
                i += step
                self.pos += step
                if not self.skip:
                    self._next()
                continue
            step = min(self.need - len(self.buf), n - i)
            self.buf += view[i:i + step]
            i += step
            self.pos += step
            if len(self.buf) == self.need:
                chunk, self.buf = bytes(self.buf), bytearray()
                self._collected(chunk)

    def _next(self) -> None:
        """Close the matrices that end here and get ready for the next tag (or padding)."""
        while self.stack and self.pos >= self.stack[-1]["end"]:
            self._close(self.stack.pop())
        if not self.stack:
            self.done = self.started
            self.state, self.need = "tag", 8
            return
        left = self.stack[-1]["end"] - self.pos
        if left < 8:  # the padding at the end of a matrix
            self.skip = left
            return
        self.state, self.need = "tag", 8

    def _collected(self, chunk: bytes) -> None:
        if self.state == "tag":
            self._tag(chunk)
        elif self.state == "flags":
            top = self.stack[-1]
            (word,) = struct.unpack(self.order + "I", chunk[:4])
            top["cls"], top["complex"] = word & 0xFF, bool(word & 0x0800)
            self._after_data()
        elif self.state == "dims":
            self._dims(chunk)
            self._after_data()

    def _tag(self, chunk: bytes) -> None:
        first, second = struct.unpack(self.order + "II", chunk)
        small = first >> 16
        mdtype, nbytes = (first & 0xFFFF, small) if small else (first, second)
        if small > 4:  # a small element's data are the tag's last 4 bytes
            raise self.bad(f"holds a small data element declaring {small} bytes")
        self.budget.add(f"{self.label} (its data elements)", _MAT_ELEMENT_BYTES)
        if not self.stack:  # the variable's own tag
            self.started = True
            if mdtype != _MI_MATRIX or small:
                self.done = True  # not a matrix: scipy refuses it ("Expecting miMATRIX type here")
                return
            if nbytes > self.budget.cap:
                raise self.budget.too_big(self.label, nbytes)
            self._open(nbytes)
            return
        top = self.stack[-1]
        left = top["end"] - self.pos
        if not small and nbytes > left:
            raise self.bad(f"declares an element of {nbytes:,} bytes inside a matrix with {max(left, 0):,} "
                           f"bytes left")
        if mdtype not in _MI_SIZES and (mdtype != _MI_MATRIX or small):  # scipy 1.17 crashes (SIGSEGV) on some
            raise self.bad(f"holds a data element of type {mdtype}, which MATLAB files do not have")
        child = top["child"]
        top["child"] += 1
        opaque = top["cls"] in _MX_OPAQUE  # function handles and objects: no dimensions, their own layout
        header = ("array flags", "dimensions", "name")[child] if child < 3 and not (opaque and child) else None
        if mdtype == _MI_MATRIX and not small:
            if header is not None or top["cls"] in _MX_NUMERIC or top["cls"] in (_MX_CHAR, _MX_SPARSE):
                # scipy 1.17 crashes (SIGSEGV) reading a matrix as an array's flags, dimensions or data
                raise self.bad(f"holds a matrix where its {header or 'data'} should be")
            self._open(nbytes)
            return
        data = chunk[4:4 + nbytes] if small else None
        if child == 0 and top["cls"] is None:
            if data is not None or nbytes < 4:
                raise self.bad("has malformed array flags")
            self._data(nbytes, "flags", 4)
            return
        if child == 1 and top["count"] is None and not opaque:
            if small:
                self._dims(data)
                self._after_data(small=True)
                return
            if nbytes > _MAX_MAT_DIMS_BYTES:
                raise self.bad(f"declares {nbytes // 4:,} dimensions")
            self._data(nbytes, "dims", nbytes)
            return
        if top["cls"] == _MX_CHAR and child == 3 and (top["count"] or 0) > nbytes + _MAT_CHAR_SLACK:
            # scipy sizes a character array by its dimensions, whatever its data hold
            raise self.bad(f"holds {nbytes:,} bytes of text in an array whose dimensions declare "
                           f"{top['count']:,} characters")
        if top["cls"] in _MX_NUMERIC and child >= 3 and top["count"] is not None:
            held = nbytes // _MI_SIZES.get(mdtype, 1)
            if held > top["count"]:
                raise self.bad(f"holds {held:,} numbers in an array whose dimensions declare {top['count']:,}")
        if small:
            self._after_data(small=True)
        else:
            self._data(nbytes, None, 0)

    def _close(self, frame: dict) -> None:
        """A matrix ends: it must hold the parts its class and flags promise (scipy reads past it otherwise)."""
        cls = frame["cls"]
        if cls is None:
            return  # an empty element (0 bytes): scipy reads it as an empty array
        parts = {_MX_CHAR: 4, _MX_SPARSE: 6}.get(cls, 4 if cls in _MX_NUMERIC else 0) + (
            frame["complex"] and (cls == _MX_SPARSE or cls in _MX_NUMERIC))
        if frame["child"] < parts:
            kind = "complex " if frame["complex"] else ""
            raise self.bad(f"holds a {kind}array with {frame['child']} of its {parts} parts (flags, dimensions, "
                           f"name, data)")

    def _open(self, nbytes: int) -> None:
        self.budget.add(f"{self.label} (its arrays)", _MAT_OBJECT_BYTES)
        self.stack.append({"end": self.pos + nbytes, "child": 0, "cls": None, "complex": False, "count": None})
        self._next()

    def _data(self, nbytes: int, kind: str | None, keep: int) -> None:
        """The data of the element whose tag was just read: collect ``keep`` bytes, skip the rest."""
        self.pad = (-nbytes) % 8
        self.rest = nbytes - keep
        if kind is None:
            self.skip = nbytes + self.pad
            self.skip = min(self.skip, self.stack[-1]["end"] - self.pos)
            if not self.skip:
                self._next()
            return
        self.state, self.need = kind, keep

    def _after_data(self, small: bool = False) -> None:
        if not small:
            self.skip = min(self.rest + self.pad, self.stack[-1]["end"] - self.pos)
            if self.skip:
                return
        self._next()

    def _dims(self, data: bytes) -> None:
        top = self.stack[-1]
        dims = struct.unpack(f"{self.order}{len(data) // 4}i", data[:len(data) // 4 * 4])
        if any(d < 0 for d in dims):
            raise self.bad(f"declares the dimensions {dims[:8]}")
        count = math.prod(dims)
        top["count"] = count
        cls = top["cls"]
        if cls in _MX_NUMERIC:
            size = count * _FLOAT_BYTES * (2 if top["complex"] else 1)
        elif cls == _MX_CHAR:
            size = count * 8  # one UCS-4 character each, twice (scipy joins the characters into strings)
        elif cls in _MX_OBJECTS:
            size = count * _MAT_OBJECT_BYTES
        else:  # sparse: stored as its non-zeros, which are data this walk charges as they arrive
            size = 0
        if size > self.budget.cap:
            raise self.budget.too_big(f"{self.label} (an array of dimensions {dims[:8]})", size)
        self.budget.add(f"{self.label} (an array of dimensions {dims[:8]})", size)

    def finish(self, complete: bool) -> None:
        """End of the variable's bytes; ``complete`` is False when the stream could not be read on."""
        if complete and self.stack and not self.done:
            end = self.stack[0]["end"]
            raise self.bad(f"declares {end:,} bytes but holds only {self.pos:,}")


def check_matlab(path, *, where: str | None = None, error=FileFormatError, limit: int | None = None) -> int:
    """Check the sizes a MATLAB v4–v7 ``.mat`` file declares, decompressing with bounded memory.

    MATLAB v5/v7 files: the top-level data elements are walked; a compressed
    element (miCOMPRESSED) is stream-decompressed with
    :func:`zlib.decompressobj` in 1 MiB steps, counting the bytes and stopping
    as soon as the file's total passes the cap, so a bomb costs at most about
    the cap of work and O(1 MiB) of memory; an uncompressed element must fit
    in the file. Inside each variable every element must fit in its matrix,
    and the arrays the dimensions declare are charged against the cap
    (each element at least 8 bytes; struct and cell elements
    :data:`_MAT_OBJECT_BYTES`). MATLAB v4 files: each matrix must fit in the
    file. HDF5 (v7.3) and unknown files are left to the reader.

    Parameters
    ----------
    path : path-like
        The ``.mat`` file.
    where, error, limit
        As for :func:`check_archive`.

    Returns
    -------
    int
        The bytes counted against the cap.

    Raises
    ------
    FileFormatError
        (or ``error``) The file declares or decompresses to more than the
        cap, or declares elements that do not fit where they are.
    InputError
        :data:`MAX_READ_ENV` is malformed.
    """
    path = os.fspath(path)
    budget = _Budget(where or repr(path), error, limit)  # bytes read and decompressed
    memory = _Budget(budget.where, error, limit)  # memory of the arrays the elements declare
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        head = fh.read(128)
        if len(head) < 4 or head.count(0) == len(head):
            return 0  # scipy refuses it as truncated or corrupt
        if 0 in head[:4]:
            _check_mat4(fh, size, budget)
        elif len(head) == 128 and head[124 + (head[126] == ord("I"))] == 1:  # v5, as scipy tells it
            _check_mat5(fh, size, budget, memory, "<" if head[126:128] == b"IM" else ">")
    return max(budget.total, memory.total)


def _check_mat5(fh, size: int, budget: _Budget, memory: _Budget, order: str) -> None:
    """MATLAB v5: walk the top-level elements from byte 128 (the header's end)."""
    pos = 128
    number = 0
    while pos + 8 <= size:
        fh.seek(pos)
        tag = fh.read(8)
        first, nbytes = struct.unpack(order + "II", tag)
        number += 1
        if first >> 16:  # a small element at the top level: 8 bytes, nothing to allocate
            pos += 8
            continue
        label = f"the variable number {number} (a MATLAB element at byte {pos:,})"
        if nbytes > size - pos - 8:
            raise budget.error(f"{budget.where}: {label} declares {nbytes:,} bytes but the file has only "
                               f"{size - pos - 8:,} after it, so it was not read (the file is truncated or "
                               f"crafted); save it again with MATLAB's save(..., '-v7')")
        walk = _MatWalk(memory, order, label)
        if first == _MI_COMPRESSED:
            _inflate_element(fh, nbytes, budget, walk, label)
        elif first == _MI_MATRIX:
            budget.add(label, nbytes)
            walk.feed(tag)
            left = nbytes
            while left and not walk.done:
                data = fh.read(min(_FILE_CHUNK, left))
                if not data:
                    break
                left -= len(data)
                walk.feed(data)
            walk.finish(True)
        pos += 8 + nbytes


def _inflate_element(fh, nbytes: int, budget: _Budget, walk: _MatWalk, label: str) -> None:
    """Stream-decompress one miCOMPRESSED element, charging every output byte as it comes."""
    inflater = zlib.decompressobj()
    left = nbytes
    inflated = 0
    complete = True
    try:
        while left and not inflater.eof:
            data = fh.read(min(_FILE_CHUNK, left))
            if not data:
                break
            left -= len(data)
            while data and not inflater.eof:
                out = inflater.decompress(data, _CHUNK)
                data = inflater.unconsumed_tail
                if out:
                    inflated += len(out)
                    budget.add(label, len(out), "decompresses to at least", own=inflated)
                    walk.feed(out)
    except zlib.error:
        complete = False  # corrupt data: scipy cannot read past it either
    walk.finish(complete and inflater.eof)


def _check_mat4(fh, size: int, budget: _Budget) -> None:
    """MATLAB v4: every matrix's name and data (as scipy's reader sizes them) must fit in the file, under the cap."""
    fh.seek(0)
    (mopt,) = struct.unpack("<i", fh.read(4))
    order = "<" if 0 <= mopt <= 5000 else ">"  # as scipy's MatFile4Reader.guess_byte_order
    itemsize = {0: 8, 1: 4, 2: 4, 3: 2, 4: 2, 5: 1}  # the P digit of the type code (MAT-File Format, v4)
    pos, number = 0, 0
    while pos + 20 <= size:
        fh.seek(pos)
        mopt, rows, cols, imag, namlen = struct.unpack(order + "5i", fh.read(20))
        number += 1
        label = f"the matrix number {number} (at byte {pos:,})"
        left = size - pos - 20
        if not 0 <= namlen <= left:  # scipy reads the name before it checks anything else
            raise budget.error(f"{budget.where}: {label} declares a name of {namlen:,} bytes but the file has "
                               f"{left:,} after its header, so it was not read (the file is truncated or "
                               f"crafted); re-create it")
        precision, kind = (mopt % 100) // 10, mopt % 10
        if not 0 <= mopt <= 5000 or mopt % 1000 >= 100 or precision not in itemsize or kind > 2:
            return  # scipy refuses this header (after reading the name, which fits)
        if rows < 0 or cols < 0:
            raise budget.error(f"{budget.where}: {label} declares the dimensions {rows:,} x {cols:,}, so it was not "
                               f"read (the file is corrupt or crafted); re-create it")
        count = rows * cols * (2 if imag == 1 and kind == 0 else 1)  # as scipy: complex only if imagf is 1
        raw = count * itemsize[precision]
        if namlen + raw > left:
            raise budget.error(f"{budget.where}: {label} declares {rows:,} x {cols:,} values ({raw:,} bytes) but "
                               f"the file has only {left - namlen:,} bytes after its header and name, so it was "
                               f"not read (the file is truncated or crafted); re-create it")
        budget.add(label, max(raw, count * _FLOAT_BYTES))
        pos += 20 + namlen + raw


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
