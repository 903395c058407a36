"""Bounded reads (issue 25, item 1): the sizes a file declares are checked before anything is read.

Every npz, npy and zip member geogait reads goes through :func:`check_archive`
or :func:`check_npy` (or :func:`check_numpy_file`, which picks one of the two
from the magic bytes) first, every MATLAB file through
:func:`geogait.data.bounded_matlab.check_matlab`, and every text file read
whole through :func:`check_text_file`: the sizes a file *declares* (a zip
member's uncompressed size, an ``.npy`` header's shape and dtype, a MATLAB
element's byte count and dimensions) are checked against each other, against
the file's real size and against one cap, :func:`max_read_bytes`
(:data:`DEFAULT_MAX_READ_MB` MiB per file, raised with the environment
variable :data:`MAX_READ_ENV`), before anything is decompressed into memory. A
decompression bomb is refused with a
:class:`~geogait.data.fileformat.FileFormatError` naming the file, the member,
the declared size, the cap and the variable, instead of filling the memory.
"""

from __future__ import annotations

import math
import os
import zipfile
import zlib

from geogait.data.fileformat import NPY_MAGIC, ZIP_MAGIC, FileFormatError
from geogait.errors import InputError

__all__ = [
    "DEFAULT_MAX_READ_MB", "MAX_READ_ENV", "MAX_COMPRESSION_RATIO", "RATIO_CHECK_MIN_BYTES",
    "max_read_bytes", "check_archive", "check_npy", "check_numpy_file", "check_text_file",
]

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

_MIB = 2**20
_FLOAT_BYTES = 8  # an element is counted as at least the float64 a reader turns it into
_CHUNK = 1 << 20  # decompression step: at most this many bytes of output at a time (1 MiB)
_FILE_CHUNK = 1 << 16  # bytes of a file read at a time while walking it (64 KiB)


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
