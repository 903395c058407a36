"""Bounded reads of MATLAB ``.mat`` files: declared sizes checked, compressed data inflated in bounded steps.

Part of the bounded reads of :mod:`geogait.data.bounded` (issue 25, item 1):
:func:`check_matlab` walks a v4 or v5/v7 file's data elements by their tags,
charging the bytes read or decompressed and the memory of the arrays their
dimensions declare against the cap :func:`geogait.data.bounded.max_read_bytes`,
before :func:`scipy.io.loadmat` would allocate them. Sizes and type numbers
follow the MAT-File Format (MathWorks 2013).
"""

from __future__ import annotations

import math
import os
import struct
import zlib

from geogait.data.bounded import _CHUNK, _FILE_CHUNK, _FLOAT_BYTES, _Budget
from geogait.data.fileformat import FileFormatError

__all__ = ["check_matlab"]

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
