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
:data:`PLAUSIBLE_TURN_PER_CYCLE`), as is ``true_nets`` when present. The
gaits themselves, ``parametrization`` (a description for
:func:`~geogait.optimize.parametrize.parametrization_from_dict`) and ``gaits`` (K
parameter vectors), are optional (``plan`` needs only the nets) but go
together, and are checked as the optimizer checks a gait before its trial:
a valid description of at most :data:`MAX_LIBRARY_SHAPE_DIM` joints and
:data:`MAX_LIBRARY_BUMPS` bumps, one finite parameter vector per net, each
parameter within :data:`geogait.optimize.parametrize.MAX_CHECKPOINT_PARAMETER`, and each
gait within the plausibility bounds of
:func:`geogait.sources.hardware.source.check_plausible_gait` at :data:`LIBRARY_GAIT_PERIOD`.
Every refusal is a :class:`~geogait.data.fileio.FileFormatError` (an input fault:
exit 2 on the command line) naming the file, the entry and the fix.
"""

from __future__ import annotations

import math
import os

import numpy as np

from geogait.data.fileio import FileFormatError, read_json

__all__ = ["LIBRARY_FORMAT", "LIBRARY_VERSION", "MAX_LIBRARY_GAITS", "PLAUSIBLE_NET_PER_CYCLE",
           "PLAUSIBLE_TURN_PER_CYCLE", "MAX_LIBRARY_SHAPE_DIM", "MAX_LIBRARY_BUMPS", "LIBRARY_GAIT_PERIOD",
           "read_library"]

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
#: Most joints (shape variables) of a library's parametrization: the bound of gait files
#: (``cli._read_params``: 1000, far beyond a robot's joint count); a description asking for 10^6 joints
#: would allocate before any other check.
MAX_LIBRARY_SHAPE_DIM = 1000
#: Most bumps per joint of a library's parametrization: ``cli.MAX_BUMPS`` (1000; the thesis's libraries
#: use 18, §3.7); a description asking for 10^9 bumps would exhaust memory building its basis.
MAX_LIBRARY_BUMPS = 1000
#: Period (time units per cycle) at which a library's gaits are judged for joint speed: the nominal period
#: of the simulated trials that ``optimize --objective coverage`` runs
#: (:data:`geogait.systems.driver.DEFAULT_PERIOD`, 2 pi), which is also what
#: :class:`~geogait.optimize.optimizer.GaitOptimizer` assumes for a source without a period. A library file does
#: not record its trials' period.
LIBRARY_GAIT_PERIOD = 2 * math.pi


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
        The file's JSON object, with ``"nets"`` (and ``"true_nets"``, when
        present) replaced by a float64 array of shape (K, 3): the net motion
        per cycle ``(x, y, theta)`` of each gait (body lengths, radians); and
        ``"gaits"``, when present, by a float64 array (K, P) of the gaits'
        parameters (``"parametrization"`` stays the JSON description).

    Raises
    ------
    FileFormatError
        If the file is not strict JSON, is not a geogait library (no
        ``"format": "geogait-library"``), has a version other than
        :data:`LIBRARY_VERSION` (missing, newer or not an integer), or its
        ``nets`` (or ``true_nets``) is not a list of 1 to
        :data:`MAX_LIBRARY_GAITS` triples of finite numbers within
        :data:`PLAUSIBLE_NET_PER_CYCLE` body lengths and
        :data:`PLAUSIBLE_TURN_PER_CYCLE` radians; or it has ``gaits`` without
        a ``parametrization`` (or the other way round), a parametrization
        description that is not valid or is too large
        (:data:`MAX_LIBRARY_SHAPE_DIM`, :data:`MAX_LIBRARY_BUMPS`), or gaits
        that are not one parameter vector per net of finite numbers the
        optimizer would run (:func:`_check_gaits`). The message names the
        file and the entry.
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
    nets = _check_nets(name, "nets", lib["nets"])
    out = {**lib, "nets": nets}
    if "true_nets" in lib:
        out["true_nets"] = _check_nets(name, "true_nets", lib["true_nets"])
        if out["true_nets"].shape != nets.shape:
            raise FileFormatError(f"library file {name}: 'true_nets' lists {len(out['true_nets'])} gaits but "
                                  f"'nets' {len(nets)}; restore the file or re-create it")
    if "gaits" in lib or "parametrization" in lib:
        out["gaits"] = _check_gaits(name, lib, len(nets))
    return out


def _check_nets(name: str, key: str, raw) -> np.ndarray:
    """The net motions ``lib[key]`` of library file ``name`` as a (K, 3) array, checked (see :func:`read_library`)."""
    if not (isinstance(raw, list) and raw and all(isinstance(row, list) and len(row) == 3 for row in raw)
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for row in raw for v in row)):
        raise FileFormatError(f"library file {name}: '{key}' must be a non-empty list of [x, y, theta] triples "
                              f"of numbers (one net motion per cycle per gait), got a JSON {_kind(raw)}"
                              + (f" of {len(raw)} entries" if isinstance(raw, list) else ""))
    if len(raw) > MAX_LIBRARY_GAITS:
        raise FileFormatError(f"library file {name}: '{key}' lists {len(raw)} gaits, more than the "
                              f"{MAX_LIBRARY_GAITS} a library may hold (coverage libraries have a few)")
    try:
        nets = np.array(raw, dtype=float)
    except OverflowError:  # a JSON integer beyond the float range (10**400)
        nets = np.full((len(raw), 3), np.inf)
    bad = ~np.isfinite(nets)
    if bad.any():
        i, j = (int(v) for v in np.argwhere(bad)[0])
        raise FileFormatError(f"library file {name}: {key}[{i}][{j}] is not a finite number (beyond the float "
                              "range); restore the file or re-create it")
    step = np.hypot(nets[:, 0], nets[:, 1])
    if step.max() > PLAUSIBLE_NET_PER_CYCLE:
        i = int(np.argmax(step))
        raise FileFormatError(f"library file {name}: gait {i + 1} moves {step[i]:.4g} body lengths per cycle "
                              f"({key}[{i}]), more than any gait can (PLAUSIBLE_NET_PER_CYCLE = "
                              f"{PLAUSIBLE_NET_PER_CYCLE:g}); net motions are in body lengths: check the units "
                              "or restore the file")
    turn = np.abs(nets[:, 2])
    if turn.max() > PLAUSIBLE_TURN_PER_CYCLE:
        i = int(np.argmax(turn))
        raise FileFormatError(f"library file {name}: gait {i + 1} turns {nets[i, 2]:.4g} rad per cycle "
                              f"({key}[{i}][2]), more than a full turn ({PLAUSIBLE_TURN_PER_CYCLE:.4g} rad): headings "
                              "are in radians (degrees?), or the file is damaged")
    return nets



def _check_description(name: str, desc, field: str = "parametrization") -> None:
    """Refuse a parametrization description (nested through ``base``) that is not an object or asks for too much."""
    if not isinstance(desc, dict):
        raise FileFormatError(f"library file {name}: '{field}' is a JSON {_kind(desc)}; expected the gaits' "
                              "parametrization, an object with type, shape_dim and n_bumps (or type "
                              "MaskedParametrization with base, free and values), as the optimizer writes it")
    for key, bound in (("shape_dim", MAX_LIBRARY_SHAPE_DIM), ("n_bumps", MAX_LIBRARY_BUMPS),
                       ("n_harmonics", MAX_LIBRARY_BUMPS)):
        if key not in desc:
            continue
        v = desc[key]
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= bound:
            shown = (f"an integer of {len(str(abs(v)))} digits" if isinstance(v, int) and abs(v) >= 10 ** 15
                     else repr(v)[:60])
            raise FileFormatError(f"library file {name}: {field}.{key} is {shown}, not an integer from 0 to "
                                  f"{bound} ({'MAX_LIBRARY_SHAPE_DIM' if key == 'shape_dim' else 'MAX_LIBRARY_BUMPS'})"
                                  "; restore the file or re-create it")
    if "base" in desc:
        _check_description(name, desc["base"], f"{field}.base")


def _check_gaits(name: str, lib: dict, n_gaits: int) -> np.ndarray:
    """The gaits ``lib["gaits"]`` (K, P) of library file ``name``, checked as data against ``lib["parametrization"]``.

    Parameters
    ----------
    name : str
        The library file, for messages.
    lib : dict
        Its JSON object (with ``"gaits"`` or ``"parametrization"``, which must come together).
    n_gaits : int
        The number K of its nets: one parameter vector per net.

    Returns
    -------
    numpy.ndarray
        The gaits' parameters, float64 of shape (K, P).

    Raises
    ------
    FileFormatError
        If one of ``gaits`` and ``parametrization`` is missing, the
        description is not valid (:func:`~geogait.optimize.parametrize.parametrization_from_dict`)
        or too large, the gaits are not K lists of P numbers, or a gait is one
        the optimizer would not run: a parameter beyond
        :data:`geogait.optimize.parametrize.MAX_CHECKPOINT_PARAMETER`, or a gait beyond the
        plausibility bounds of :func:`geogait.sources.hardware.source.check_plausible_gait`
        at :data:`LIBRARY_GAIT_PERIOD`. The message names the gait and the field.
    """
    from geogait.errors import GeogaitError
    from geogait.sources.hardware.source import check_plausible_gait
    from geogait.optimize.parametrize import MAX_CHECKPOINT_PARAMETER, parametrization_from_dict

    fix = "restore the file or re-create it with `geogait optimize --objective coverage`"
    for have, lack in (("gaits", "parametrization"), ("parametrization", "gaits")):
        if lack not in lib:
            raise FileFormatError(f"library file {name} has '{have}' but no '{lack}': a library's gaits (their "
                                  f"parameters) and their parametrization come together; {fix}")
    _check_description(name, lib["parametrization"])
    try:
        par = parametrization_from_dict(lib["parametrization"])
    except (GeogaitError, ValueError, TypeError, KeyError, IndexError, OverflowError) as exc:
        raise FileFormatError(f"library file {name}: its 'parametrization' is not a valid description "
                              f"({type(exc).__name__}: {str(exc)[:200]}); {fix}") from None
    raw = lib["gaits"]
    if not (isinstance(raw, list) and all(isinstance(row, list) for row in raw)
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for row in raw for v in row)):
        raise FileFormatError(f"library file {name}: 'gaits' must be a list of parameter vectors (lists of "
                              f"numbers), one per gait, got a JSON {_kind(raw)}"
                              + (" with non-numbers in it" if isinstance(raw, list) else "") + f"; {fix}")
    if len(raw) != n_gaits:
        raise FileFormatError(f"library file {name}: 'gaits' lists {len(raw)} gaits but there are {n_gaits} nets "
                              f"(one net motion per gait); {fix}")
    for k, row in enumerate(raw):
        if len(row) != par.n_params:
            raise FileFormatError(f"library file {name}: gait {k + 1} (gaits[{k}]) has {len(row)} numbers; its "
                                  f"parametrization ({type(par).__name__}, {par.shape_dim} joints) takes "
                                  f"{par.n_params}; {fix}")
        for j, v in enumerate(row):
            try:
                v = float(v)
            except OverflowError:  # a JSON integer beyond the float range (10**400)
                v = math.inf
            if not abs(v) <= MAX_CHECKPOINT_PARAMETER:
                shown = "a number beyond the float range" if math.isinf(v) else f"the parameter {v:.6g}"
                raise FileFormatError(f"library file {name}: gait {k + 1} (gaits[{k}][{j}]) holds {shown}, "
                                      f"beyond the plausible |parameter| <= MAX_CHECKPOINT_PARAMETER = "
                                      f"{MAX_CHECKPOINT_PARAMETER:g} rad of the optimizer; {fix}")
    gaits = np.array(raw, dtype=float).reshape(n_gaits, par.n_params)
    for k in range(n_gaits):
        try:
            check_plausible_gait(par.gait(gaits[k]), None, period=LIBRARY_GAIT_PERIOD,
                                 where=f"library file {name}: gait {k + 1} (gaits[{k}])")
        except (GeogaitError, ValueError) as exc:
            raise FileFormatError(f"{str(exc)[:400]}; it is not a gait the optimizer would run: {fix}") from None
    return gaits
