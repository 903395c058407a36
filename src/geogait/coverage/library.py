"""Library files: the ``library.json`` of ``geogait optimize --objective coverage``, read back as data.

A library file is a JSON object written by the coverage optimisation
(``cli._optimize_coverage``)::

    {"format": "geogait-library", "version": 1, "nets": [[x, y, theta], ...], ...}

``nets`` are the measured net motions per cycle of the K gaits (SE(2) poses:
body lengths and radians), which ``geogait plan`` chains into words.
:func:`read_library` checks the file before anything uses it: the format tag,
a version this geogait knows (:data:`LIBRARY_VERSION`; a library of a newer
layout is refused rather than misread), and that ``nets`` is a (K, 3) list of
finite numbers of a plausible size (:data:`PLAUSIBLE_NET_PER_CYCLE`,
:data:`PLAUSIBLE_TURN_PER_CYCLE`). Every refusal is a
:class:`~geogait.fileio.FileFormatError` (an input fault: exit 2 on the
command line) naming the file, the entry and the fix.
"""

from __future__ import annotations

import math
import os

import numpy as np

from ..fileio import FileFormatError, read_json

__all__ = ["LIBRARY_FORMAT", "LIBRARY_VERSION", "MAX_LIBRARY_GAITS", "PLAUSIBLE_NET_PER_CYCLE",
           "PLAUSIBLE_TURN_PER_CYCLE", "read_library"]

#: Format tag of a library file (its ``"format"`` entry).
LIBRARY_FORMAT = "geogait-library"
#: The library-file layouts this geogait reads: version 1, the only one written so far
#: (``geogait optimize --objective coverage`` writes ``"version": 1``).
LIBRARY_VERSION = 1
#: Most gaits a library file may hold: ``optimize --objective coverage`` builds at most
#: ``cli.MAX_GAITS`` = 10, and the planner's words grow as (2K)^H, so 100 is far beyond any real library.
MAX_LIBRARY_GAITS = 100
#: Largest translation per cycle of a library's gait, body lengths. The thesis's swimmers move
#: below 0.5 body lengths per cycle (Chapter III's libraries about 0.1-0.3); a fast runner covers a
#: few body lengths per stride; 100 is far beyond any gait, so a larger net motion is a wrong unit
#: (millimetres for body lengths) or a damaged file.
PLAUSIBLE_NET_PER_CYCLE = 100.0
#: Largest rotation per cycle of a library's gait, radians: net motions are SE(2) poses whose heading
#: is reported within one turn (the group's log map wraps it to (-pi, pi]); a value beyond a full turn,
#: 2 pi, is not a net motion per cycle (degrees for radians, or a damaged file).
PLAUSIBLE_TURN_PER_CYCLE = 2 * math.pi


def _kind(v) -> str:
    return {dict: "object", list: "list", str: "string", bool: "boolean", type(None): "null",
            int: "number", float: "number"}.get(type(v), type(v).__name__)


def read_library(path) -> dict:
    """Read and check a library file (``library.json`` of ``geogait optimize --objective coverage``).

    Parameters
    ----------
    path : str or os.PathLike
        The library file (strict JSON).

    Returns
    -------
    dict
        The file's JSON object, with ``"nets"`` replaced by a float64 array of
        shape (K, 3): the net motion per cycle ``(x, y, theta)`` of each gait
        (body lengths, radians).

    Raises
    ------
    FileFormatError
        If the file is not strict JSON, is not a geogait library (no
        ``"format": "geogait-library"``), has a version other than
        :data:`LIBRARY_VERSION` (missing, newer or not an integer), or its
        ``nets`` is not a list of 1 to :data:`MAX_LIBRARY_GAITS` triples of
        finite numbers within :data:`PLAUSIBLE_NET_PER_CYCLE` body lengths and
        :data:`PLAUSIBLE_TURN_PER_CYCLE` radians. The message names the file.
    FileNotFoundError
        If there is no such file.
    """
    name = os.fspath(path)
    lib = read_json(name, what="library file")
    expected = ("a geogait library file: a JSON object with \"format\": \"geogait-library\", \"version\": 1 and "
                "\"nets\" (the gaits' net motions per cycle, [[x, y, theta], ...]), as `geogait optimize "
                "--objective coverage` writes it (library.json)")
    if not isinstance(lib, dict) or lib.get("format") != LIBRARY_FORMAT:
        raise FileFormatError(f"{name} is not a geogait library file (it holds a JSON {_kind(lib)}"
                              + (f" with format {str(lib.get('format'))[:80]!r}" if isinstance(lib, dict)
                                 and "format" in lib else "") + f"); expected {expected}")
    version = lib.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version != LIBRARY_VERSION:
        shown = "no version" if "version" not in lib else f"version {str(version)[:40]}"
        raise FileFormatError(f"library file {name} has {shown}; this geogait reads library files of version "
                              f"{LIBRARY_VERSION} only (a newer geogait wrote it, or it was edited): re-create it "
                              "with `geogait optimize --objective coverage`, or upgrade geogait")
    if "nets" not in lib:
        raise FileFormatError(f"library file {name} has no 'nets'; expected {expected}")
    raw = lib["nets"]
    if not (isinstance(raw, list) and raw and all(isinstance(row, list) and len(row) == 3 for row in raw)
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for row in raw for v in row)):
        raise FileFormatError(f"library file {name}: 'nets' must be a non-empty list of [x, y, theta] triples "
                              f"of numbers (one net motion per cycle per gait), got a JSON {_kind(raw)}"
                              + (f" of {len(raw)} entries" if isinstance(raw, list) else ""))
    if len(raw) > MAX_LIBRARY_GAITS:
        raise FileFormatError(f"library file {name}: 'nets' lists {len(raw)} gaits, more than the "
                              f"{MAX_LIBRARY_GAITS} a library may hold (coverage libraries have a few)")
    try:
        nets = np.array(raw, dtype=float)
    except OverflowError:  # a JSON integer beyond the float range (10**400)
        nets = np.full((len(raw), 3), np.inf)
    bad = ~np.isfinite(nets)
    if bad.any():
        i, j = (int(v) for v in np.argwhere(bad)[0])
        raise FileFormatError(f"library file {name}: nets[{i}][{j}] is not a finite number (beyond the float "
                              "range); restore the file or re-create it")
    step = np.hypot(nets[:, 0], nets[:, 1])
    if step.max() > PLAUSIBLE_NET_PER_CYCLE:
        i = int(np.argmax(step))
        raise FileFormatError(f"library file {name}: gait {i + 1} moves {step[i]:.4g} body lengths per cycle "
                              f"(nets[{i}]), more than any gait can (PLAUSIBLE_NET_PER_CYCLE = "
                              f"{PLAUSIBLE_NET_PER_CYCLE:g}); net motions are in body lengths: check the units "
                              "or restore the file")
    turn = np.abs(nets[:, 2])
    if turn.max() > PLAUSIBLE_TURN_PER_CYCLE:
        i = int(np.argmax(turn))
        raise FileFormatError(f"library file {name}: gait {i + 1} turns {nets[i, 2]:.4g} rad per cycle "
                              f"(nets[{i}][2]), more than a full turn ({PLAUSIBLE_TURN_PER_CYCLE:.4g} rad): headings "
                              "are in radians (degrees?), or the file is damaged")
    return {**lib, "nets": nets}
