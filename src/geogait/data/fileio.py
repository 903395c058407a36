"""Every file geogait writes or reads back: atomic writes, strict JSON, bounded reads, pickle-free state files.

This module is the one import point of geogait's file layer (issue 10,
item 6; issue 25, item 1); since issue 26 each concept has its own module,
and every name is re-exported here unchanged:

* :mod:`geogait.data.fileformat`: :class:`FileFormatError` (a file that is
  corrupt, truncated, foreign, an old pickle, or crafted),
  :class:`StateTypeError` (a value that cannot be written) and the magic
  bytes the readers check (:data:`PICKLE_MAGIC`, :data:`ZIP_MAGIC`,
  :data:`NPY_MAGIC`).
* :mod:`geogait.data.atomic`: :func:`atomic_writer`, :func:`atomic_write`
  and :func:`atomic_path` write to a temporary file, ``fsync`` it and
  ``os.replace`` it onto the target, so an interrupted run never leaves a
  truncated result, checkpoint or model file behind (DESIGN.md §5).
* :mod:`geogait.data.jsonio`: :func:`write_json` / :func:`read_json` /
  :func:`to_jsonable`, strict JSON (RFC 8259: no NaN or Infinity) with
  messages that name a broken file.
* :mod:`geogait.data.bounded` and :mod:`geogait.data.bounded_matlab`: the
  bounded reads :func:`check_archive`, :func:`check_npy`,
  :func:`check_numpy_file`, :func:`check_matlab` and :func:`check_text_file`
  check the sizes a file *declares* against each other, against the file's
  real size and against one cap, :func:`max_read_bytes`
  (:data:`DEFAULT_MAX_READ_MB` MiB per file, raised with the environment
  variable :data:`MAX_READ_ENV`), before anything is decompressed.
* :mod:`geogait.data.npzstore`: :func:`save_state` / :func:`load_state`, a
  nested dict of JSON values and NumPy arrays as one ``.npz`` read with
  ``allow_pickle=False`` only, and the validation helpers of the state
  protocol (:func:`check_kind`, :func:`state_array`, :func:`state_value`).

The state protocol: an object that can be stored implements
``to_state(self) -> dict`` (a nested dict as above, with a ``"kind"`` string)
and a classmethod ``from_state(cls, state)`` that validates what it reads with
:func:`check_kind`, :func:`state_array` and :func:`state_value`.
"""

from __future__ import annotations

from geogait.data.atomic import atomic_path, atomic_write, atomic_writer
from geogait.data.bounded import (
    DEFAULT_MAX_READ_MB,
    MAX_COMPRESSION_RATIO,
    MAX_READ_ENV,
    RATIO_CHECK_MIN_BYTES,
    check_archive,
    check_npy,
    check_numpy_file,
    check_text_file,
    max_read_bytes,
)
from geogait.data.bounded_matlab import check_matlab
from geogait.data.fileformat import (
    NPY_MAGIC,
    PICKLE_MAGIC,
    ZIP_MAGIC,
    FileFormatError,
    StateTypeError,
)
from geogait.data.jsonio import read_json, to_jsonable, write_json
from geogait.data.npzstore import (
    STATE_FORMAT,
    STATE_VERSION,
    check_kind,
    load_state,
    save_state,
    state_array,
    state_value,
)

__all__ = [
    "FileFormatError", "StateTypeError", "atomic_path", "atomic_writer", "atomic_write", "to_jsonable",
    "write_json", "read_json", "save_state", "load_state", "check_kind", "state_array", "state_value",
    "STATE_FORMAT", "STATE_VERSION", "PICKLE_MAGIC", "ZIP_MAGIC",
    "DEFAULT_MAX_READ_MB", "MAX_READ_ENV", "MAX_COMPRESSION_RATIO", "RATIO_CHECK_MIN_BYTES", "NPY_MAGIC",
    "max_read_bytes", "check_archive", "check_npy", "check_numpy_file", "check_matlab", "check_text_file",
]
