"""What every geogait file reader refuses, and the signatures it tells files apart by.

:class:`FileFormatError` is raised for a file that is corrupt, truncated,
foreign, an old pickle, or crafted; :class:`StateTypeError` for a value that
cannot be written (:func:`geogait.data.npzstore.save_state`,
:func:`geogait.data.jsonio.write_json`). The magic bytes here are the ones the
readers check before they parse anything.
"""

from __future__ import annotations

from geogait.errors import GeogaitError

__all__ = ["FileFormatError", "StateTypeError", "PICKLE_MAGIC", "ZIP_MAGIC", "NPY_MAGIC"]

#: First byte of a pickle of protocol 2 or later (``pickle`` module, PROTO opcode)
PICKLE_MAGIC = b"\x80"
#: Local-file-header and empty-archive signatures of a zip file (PKWARE APPNOTE 4.3.7, 4.3.16)
ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
#: First bytes of an ``.npy`` file or member (numpy.lib.format.MAGIC_PREFIX, NEP 1).
NPY_MAGIC = b"\x93NUMPY"


class FileFormatError(GeogaitError, ValueError):
    """A file is not what geogait expected: corrupt, truncated, foreign, an old pickle, or crafted."""


class StateTypeError(GeogaitError, TypeError):
    """A value handed to :func:`~geogait.data.npzstore.save_state` (or :func:`~geogait.data.jsonio.write_json`) cannot be stored."""
