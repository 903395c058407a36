"""Mutated inputs for the commands that read files other than trial CSVs (issue 25, item 6).

Shared by ``tests/test_fuzz_inputs.py`` (a few fixed seeds) and
``benchmarks/fuzz_inputs.py`` (thousands of seeded cases). Five *surfaces*:

``midline``
    a simulated 9-link swimmer's midline (10 points per frame, head first) as
    CSV, npz, npy or MATLAB v5 for ``geogait fit --midline --n-modes 2``;
``model``
    the ``model.npz`` of ``geogait fit`` for ``geogait geometry``;
``coverage``
    a ``library.json`` for ``geogait plan`` and a goal file for
    ``geogait optimize --objective coverage``;
``checkpoint``
    a one-iteration ``geogait optimize`` run (``run.json``, the checkpoint
    JSON, its ``.trials/*.npz``) resumed for one more iteration;
``csv``
    the trial CSV of ``benchmarks/fuzz_cli.py`` (``tests/csv_mutations.py``)
    through ``fit`` and ``propose``, so that every case is run and measured
    the same way.

A case is built from its surface and seed alone (:func:`build_case`), so any
case can be replayed. Each mutation is classified: ``"fault"`` (the input is
at fault: the command must exit 2) or ``"may"`` (the data may still fit: exit
0, 1 or 2 are all allowed; the other checks still apply). A case is a fault if
any of its mutations is, except that random byte flips (``flip_bytes``) make
the case ``"may"``, since they can undo another mutation. Mutations that could
undo a fault are applied before it.

:func:`run_isolated` runs one case in a forked process (one process per case,
so the peak resident memory, from ``os.wait4``, is the case's own) under an
address-space cap (so a decompression bomb cannot take the machine down) with
a SIGALRM timeout and a hard kill after a grace period.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import io
import json
import math
import os
import resource
import shutil
import signal
import struct
import sys
import tempfile
import time
import zlib
from pathlib import Path

import numpy as np

__all__ = ["SURFACES", "Case", "prepare", "build_case", "run_case", "run_isolated", "IsolatedCase",
           "violations", "write_npz", "write_mat_bomb", "write_mat_huge_dims", "BOMB_BYTES", "PEAK_MEMORY_LIMIT"]

#: The surfaces, in the order the benchmark runs them.
SURFACES = ("midline", "model", "coverage", "checkpoint", "csv")
#: Peak resident memory every case must stay under (issue 25: "peak memory under 1 GiB in every case").
PEAK_MEMORY_LIMIT = 2**30
#: Bytes a decompression bomb expands to: 1.5 GiB of zeros (about 1.5 MB on disk), beyond the 1 GiB target
#: so that an unbounded read is seen, and small enough that two workers cannot exhaust the machine.
BOMB_BYTES = 3 * 2**29
#: Address-space cap of a case's process (a safety net for bombs; far above the 1 GiB target).
DEFAULT_MEMORY_CAP = 8 * 2**30
#: Elements a crafted header declares while the file holds a few bytes (an 8 TB float64 array).
HUGE_ELEMENTS = 10**12
#: Joint-angle columns of the simulated 9-link swimmer's midline: 10 points per frame.
MIDLINE_LINKS = 9
#: ``fit --midline`` options of every midline case: two principal modes keep the fit small (9 tangent
#: angles would need ~100 unknowns per phase; see cli.MAX_MIDLINE_SHAPES).
MIDLINE_FIT = ["--midline", "--n-modes", "2"]
#: Frame rate passed with a .npy midline (a bare array has no time stamps); the simulator samples at 100 Hz.
NPY_FPS = "100"
#: The cheap checkpointed run (after tests/test_cli.py's resume test, with 8 cycles per trial, just above the
#: phase estimator's 7): one iteration, resumed for a second.
CHECKPOINT_RUN = ["optimize", "--cycles", "8", "--seed", "5", "--quiet", "--bumps", "6"]
#: The cheap coverage run a goal file is tried on.
COVERAGE_RUN = ["optimize", "--objective", "coverage", "--iterations", "1", "--cycles", "8", "--gaits", "2",
                "--words", "2", "--seed", "3", "--quiet"]
#: Goals of the base goal file: a few poses near the start (body lengths, radians).
BASE_GOALS = [[0.05, 0.0, 0.0], [0.0, 0.03, 0.2], [-0.04, 0.01, -0.3], [0.02, -0.02, 0.5]]
#: Prefixes of JSON keys whose null is a documented "not available", not a NaN written as null: those of
#: tests/csv_mutations.py (cost fields, no holdout, no params, no period), a coverage run's unlocked joint
#: (locked_joint, locked_value) and its unused --bumps in run.json (seen on the clean inputs).
NULL_OK = ("cost", "holdout", "params", "period", "locked", "bumps")


@dataclasses.dataclass
class Case:
    """One fuzz case: the command line, the outputs to scan, what was done to the input and what must follow.

    Attributes
    ----------
    surface : str
        One of :data:`SURFACES`.
    seed : int
        The seed the case was built from (replay with ``build_case(surface, base, seed, workdir)``).
    argv : list of list of str
        The command lines, run one after another.
    outputs : list of str
        Folders (scanned for ``*.json`` / ``*.csv``) or files written by the commands.
    mutations : list of str
        Names of the mutations applied, in order.
    expect : str
        ``"fault"`` (exit 2 required) or ``"may"`` (0, 1 or 2 allowed).
    """

    surface: str
    seed: int
    argv: list
    outputs: list
    mutations: list
    expect: str


# --------------------------------------------------------------------------
# low-level writers: npy / npz members, bombs, crafted headers, MATLAB v5
# --------------------------------------------------------------------------

def _npy_bytes(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, arr, allow_pickle=arr.dtype.hasobject)
    return buf.getvalue()


def _npy_header(shape, descr="<f8") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False, "shape": tuple(shape)})
    return buf.getvalue()


#: The time stamp of every zip member written here, so that a case's files are the same bytes on a replay.
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


#: Bytes of zeros deflated once and repeated in a bomb's stream (see :func:`_deflate_zeros`).
_ZERO_BLOCK = 1 << 24


def _deflate_zeros(prefix: bytes, n_zeros: int, checksum) -> tuple[bytes, int]:
    """A raw deflate stream of ``prefix`` then ``n_zeros`` zero bytes, and ``checksum`` of its data.

    The zeros are compressed one block at a time with a full flush, which ends
    each block on a byte boundary with no reference to what came before, so the
    compressed block can be repeated as often as needed: a valid stream of any
    length for the cost of compressing one block (the checksum still runs over
    every byte: crc32 for zip, adler32 for zlib).
    """
    comp = zlib.compressobj(9, zlib.DEFLATED, -15)
    parts = [comp.compress(prefix) + comp.flush(zlib.Z_FULL_FLUSH)]
    value = checksum(prefix, 0 if checksum is zlib.crc32 else 1)
    k, rest = divmod(n_zeros, _ZERO_BLOCK)
    if k:
        zeros = bytes(_ZERO_BLOCK)
        block = comp.compress(zeros) + comp.flush(zlib.Z_FULL_FLUSH)
        parts.append(block * k)
        for _ in range(k):
            value = checksum(zeros, value)
    parts.append(comp.compress(bytes(rest)) + comp.flush())
    return b"".join(parts), checksum(bytes(rest), value)


def _write_zip(path, entries) -> None:
    """A zip of ``(name, deflated, crc32, uncompressed size)`` entries (each under 4 GiB, no zip64)."""
    local, central, offset = [], [], 0
    dos_time, dos_date = 0, (_ZIP_TIME[0] - 1980) << 9 | _ZIP_TIME[1] << 5 | _ZIP_TIME[2]
    for name, comp, crc, size in entries:
        raw = name.encode()
        fields = struct.pack("<HHHHHIIIHH", 20, 0, 8, dos_time, dos_date, crc, len(comp), size, len(raw), 0)
        local.append(b"PK\x03\x04" + fields + raw)
        central.append(b"PK\x01\x02" + struct.pack("<H", 20) + fields + struct.pack("<HHHII", 0, 0, 0, 0, offset)
                       + raw)
        offset += len(local[-1]) + len(comp)
    cd = b"".join(central)
    end = b"PK\x05\x06" + struct.pack("<HHHHIIH", 0, 0, len(entries), len(entries), len(cd), offset, 0)
    with open(path, "wb") as fh:
        for head, (_, comp, _, _) in zip(local, entries):
            fh.write(head)
            fh.write(comp)
        fh.write(cd + end)


def _zip_member(key: str, data: bytes) -> tuple:
    comp = zlib.compressobj(9, zlib.DEFLATED, -15)
    return key + ".npy", comp.compress(data) + comp.flush(), zlib.crc32(data), len(data)


def write_npz(path, members: dict, *, bomb: tuple | None = None, raw: dict | None = None) -> None:
    """Write an npz archive (deflated) of arrays, optionally with a bomb member and hand-made members.

    Parameters
    ----------
    path : path-like
    members : dict of str to array
        Stored with :func:`numpy.lib.format.write_array` (object arrays as pickles).
    bomb : tuple, optional
        ``(key, shape)`` or ``(key, shape, descr)``: a member of that many zero bytes behind a valid
        header, a valid deflate stream with its true crc32 (never held in memory uncompressed).
    raw : dict of str to bytes, optional
        Members given as their .npy bytes (e.g. a crafted header with little data).

    Returns
    -------
    None
    """
    entries = [_zip_member(key, _npy_bytes(np.asarray(arr))) for key, arr in members.items()]
    entries += [_zip_member(key, data) for key, data in (raw or {}).items()]
    if bomb is not None:
        key, shape, descr = (*bomb, "<f8") if len(bomb) == 2 else bomb
        header = _npy_header(shape, descr)
        total = int(np.prod(shape)) * np.dtype(descr).itemsize
        comp, crc = _deflate_zeros(header, total, zlib.crc32)
        entries.append((key + ".npy", comp, crc, len(header) + total))
    _write_zip(path, entries)


def _read_npz(path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _mat_element(kind: int, payload: bytes) -> bytes:
    pad = (-len(payload)) % 8
    return struct.pack("<II", kind, len(payload)) + payload + bytes(pad)


def _mat_header() -> bytes:
    text = b"MATLAB 5.0 MAT-file, written by geogait's fuzz benchmark"
    return text.ljust(116, b" ") + bytes(8) + struct.pack("<H", 0x0100) + b"IM"


def _mat_matrix_prefix(name: str, dims, data_bytes: int) -> tuple[bytes, int]:
    """The bytes of a double matrix element up to its data, and the element's declared length."""
    flags = _mat_element(6, struct.pack("<II", 6, 0))  # miUINT32: mxDOUBLE_CLASS
    dim = _mat_element(5, struct.pack(f"<{len(dims)}i", *dims))  # miINT32
    nm = _mat_element(1, name.encode())  # miINT8
    real_tag = struct.pack("<II", 9, data_bytes)  # miDOUBLE
    body_len = len(flags) + len(dim) + len(nm) + 8 + data_bytes + (-data_bytes) % 8
    return struct.pack("<II", 14, body_len) + flags + dim + nm + real_tag, body_len


def write_mat_bomb(path, name: str, dims, *, fill_bytes: int | None = None) -> None:
    """Write a MATLAB v5 file with one compressed (miCOMPRESSED) double variable of zeros.

    Parameters
    ----------
    path : path-like
    name : str
        The variable's name.
    dims : sequence of int
        Its declared dimensions; the data (``prod(dims) * 8`` zero bytes) is streamed through zlib.
    fill_bytes : int, optional
        Write this many data bytes instead (fewer than declared: a crafted size).

    Returns
    -------
    None
    """
    n_bytes = int(np.prod(dims)) * 8
    prefix, _ = _mat_matrix_prefix(name, dims, n_bytes)
    body, adler = _deflate_zeros(prefix, n_bytes if fill_bytes is None else fill_bytes, zlib.adler32)
    data = b"\x78\xda" + body + struct.pack(">I", adler)  # a zlib stream: header, raw deflate, adler32
    with open(path, "wb") as fh:
        fh.write(_mat_header() + struct.pack("<II", 15, len(data)) + data)


def write_mat_huge_dims(path, name: str, dims, data: bytes = bytes(64)) -> None:
    """Write a MATLAB v5 file whose uncompressed double variable declares ``dims`` but holds ``data``.

    Parameters
    ----------
    path : path-like
    name : str
        The variable's name.
    dims : sequence of int
        The declared dimensions (e.g. 1e5 x 1e5).
    data : bytes
        The data actually stored (64 zero bytes by default).

    Returns
    -------
    None
    """
    prefix, _ = _mat_matrix_prefix(name, dims, len(data))
    with open(path, "wb") as fh:
        fh.write(_mat_header() + prefix + data + bytes((-len(data)) % 8))


# --------------------------------------------------------------------------
# base inputs (built once per run) and the bomb templates
# --------------------------------------------------------------------------

def _cli(argv):
    from geogait.cli.app import main

    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()) as err:
        code = main(list(argv))
    if code != 0:
        raise RuntimeError(f"building the fuzz base: {argv} exited {code}: {err.getvalue()[-500:]}")


def _swimmer_midline(csv_path):
    """World-frame link end points (T, 10, 2), head first, and times of a simulated 9-link swimmer."""
    from geogait.systems import PurcellSwimmer
    from geogait.data.trajectory import Trajectory

    tr = Trajectory.from_csv(csv_path)
    ends = PurcellSwimmer(MIDLINE_LINKS).link_endpoints(tr.r)  # body frame, (T, N, 2 ends, 2)
    body = np.concatenate([ends[:, :, 0, :], ends[:, -1:, 1, :]], axis=1)  # tails, then the last head
    c, s = np.cos(tr.g[:, 2]), np.sin(tr.g[:, 2])
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    world = np.einsum("tij,tkj->tki", rot, body) + tr.g[:, None, :2]
    return world[:, ::-1].copy(), np.asarray(tr.t, dtype=float)


def prepare(workdir, surfaces=SURFACES, *, bombs: bool = True) -> dict:
    """Build the clean inputs of ``surfaces`` (and, with ``bombs``, the bomb templates) in ``workdir``.

    Parameters
    ----------
    workdir : path-like
        An existing folder; the files stay there for the cases to copy.
    surfaces : sequence of str
        Which of :data:`SURFACES` to build for.
    bombs : bool
        Also write the decompression-bomb templates (about 1.5 MB each on disk, a few seconds each).

    Returns
    -------
    dict
        Paths (strings) of the base files, keyed by role; pass it to :func:`build_case`.

    Raises
    ------
    RuntimeError
        When a command that builds a base input fails (the code under test is broken at its clean input).
    """
    w = Path(workdir)
    base: dict = {"dir": str(w)}
    csv = w / "base.csv"
    _cli(["simulate", "--links", "3", "--cycles", "12", "--out", str(csv), "--quiet"])
    base["csv"] = str(csv)
    bomb_dir = w / "bombs"
    bomb_dir.mkdir(exist_ok=True)
    if "midline" in surfaces:
        sw = w / "swimmer9.csv"
        _cli(["simulate", "--links", str(MIDLINE_LINKS), "--cycles", "12", "--out", str(sw), "--quiet"])
        pts, t = _swimmer_midline(sw)
        np.savez(w / "midline_base.npz", points=pts, t=t)
        base["midline"] = str(w / "midline_base.npz")
        if bombs:
            frames = BOMB_BYTES // (pts.shape[1] * 2 * 8)
            write_npz(bomb_dir / "midline_points.npz", {"t": t}, bomb=("points", (frames, pts.shape[1], 2)))
            write_npz(bomb_dir / "midline_t.npz", {"points": pts}, bomb=("t", (BOMB_BYTES // 8,)))
            write_mat_bomb(bomb_dir / "midline.mat", "points", (frames, pts.shape[1], 2))
    if "model" in surfaces:
        _cli(["fit", str(csv), "--out", str(w / "fit"), "--quiet"])
        base["model"] = str(w / "fit" / "model.npz")
        if bombs:
            members = _read_npz(base["model"])
            refs = _model_refs(json.loads(str(members["__state__"])))
            cov = max((k for k in refs if refs[k]["cov"]), key=lambda k: members[k].size)
            rest = {k: v for k, v in members.items() if k != cov}
            write_npz(bomb_dir / "model_member.npz", rest,
                      bomb=(cov, (BOMB_BYTES // (8 * int(np.prod(members[cov].shape[1:]))),)
                            + members[cov].shape[1:]))
            rest = {k: v for k, v in members.items() if k != "__state__"}
            write_npz(bomb_dir / "model_json.npz", rest, bomb=("__state__", (), f"<U{BOMB_BYTES // 4}"))
    if "coverage" in surfaces:
        _cli(["optimize", "--objective", "coverage", "--links", "4", "--iterations", "1", "--cycles", "12",
              "--seed", "2", "--out", str(w / "library"), "--quiet"])
        base["library"] = str(w / "library" / "library.json")
        goals = w / "goals.json"
        goals.write_text(json.dumps({"goals": BASE_GOALS, "weights": [1.0] * len(BASE_GOALS)}))
        base["goals"] = str(goals)
    if "checkpoint" in surfaces:
        run = w / "run"
        _cli(CHECKPOINT_RUN + ["--iterations", "1", "--out", str(run)])
        base["run"] = str(run)
        if bombs:
            trial = sorted((run / "checkpoint.json.trials").glob("*.npz"))[0]
            members = _read_npz(trial)
            for key in ("g", "t"):
                shape = (BOMB_BYTES // (8 * int(np.prod(members[key].shape[1:]))),) + members[key].shape[1:]
                write_npz(bomb_dir / f"trial_{key}.npz", {k: v for k, v in members.items() if k != key},
                          bomb=(key, shape))
    base["bombs"] = str(bomb_dir) if bombs else None
    return base


# --------------------------------------------------------------------------
# mutation helpers
# --------------------------------------------------------------------------

def _pick(rng, seq):
    return seq[int(rng.integers(len(seq)))]


def _flip_bytes(path, rng):
    data = bytearray(Path(path).read_bytes())
    if data:
        for _ in range(int(rng.integers(1, 8))):
            data[int(rng.integers(len(data)))] ^= 1 << int(rng.integers(8))
    Path(path).write_bytes(bytes(data))


def _truncate(path, rng):
    data = Path(path).read_bytes()
    Path(path).write_bytes(data[: int(rng.integers(0, max(1, len(data))))])


def _compose(rng, table, force=None, n_may=(0, 3), p_fault=0.75):
    """Names from ``table`` (name -> (stage, expect, fn)): 0-2 "may" mutations and, usually, one fault
    (or the names ``force``), sorted by stage so that nothing applied later can undo a fault."""
    may = [k for k, v in table.items() if v[1] == "may"]
    fault = [k for k, v in table.items() if v[1] == "fault"]
    if force is not None:
        unknown = [k for k in force if k not in table]
        if unknown:
            raise KeyError(f"unknown mutations {unknown}; this surface has {sorted(table)}")
        names = list(force)
    else:
        names = [_pick(rng, may) for _ in range(int(rng.integers(*n_may)))] if may else []
        if fault and rng.random() < p_fault:
            names.append(_pick(rng, fault))
    order = {"array": 0, "json": 0, "argv": 0, "trial": 0, "file": 1, "final": 2}
    names.sort(key=lambda k: (order[table[k][0]], table[k][1] == "fault"))
    return names


def _labels(names, details):
    """Mutation names with what each changed, e.g. ``order_absurd[config.order=1e+308]``, for replays."""
    return [f"{k}[{details[k]}]" if details.get(k) else k for k in names]


def _update(d, **values):
    d.update(values)
    return ",".join(f"{k}={v!r}" for k, v in values.items())


def _ref_name(refs, key):
    """A model member's JSON path (its last two keys) and name, e.g. ``fitted.coef_cov:a20``."""
    path = refs.get(key, {}).get("path", ())
    return ".".join(str(q) for q in path[-3:-1]) + f":{key}"


def _expect(names, table):
    if "flip_bytes" in names:
        return "may"
    return "fault" if any(table[k][1] == "fault" for k in names) else "may"


# JSON text helpers: NaN / Infinity tokens (not strict JSON), deep nesting, an integer of 5000 digits
_NAN_TOKENS = ("NaN", "Infinity", "-Infinity")
_DEEP = "[" * 100_000 + "]" * 100_000
_HUGE_INT = "9" * 5000


def _json_with_token(obj, setter, token):
    """JSON text of ``obj`` after ``setter(obj, marker)``, with the marker replaced by the raw ``token``."""
    marker = "__FUZZ_TOKEN__"
    setter(obj, marker)
    return json.dumps(obj).replace(json.dumps(marker), token)


def _leaf_paths(obj, path=()):
    """(path, value) of every numeric leaf of a JSON tree."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaf_paths(v, path + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _leaf_paths(v, path + (i,))
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        yield path, obj


def _set_path(obj, path, value):
    for p in path[:-1]:
        obj = obj[p]
    obj[path[-1]] = value


def _key_paths(obj, key, path=()):
    """Paths of every value stored under ``key`` in a JSON tree."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k == key:
                yield path + (k,)
            yield from _key_paths(v, key, path + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _key_paths(v, key, path + (i,))


# --------------------------------------------------------------------------
# midline files
# --------------------------------------------------------------------------

def _m_nan_frames(d, rng, fmt):
    idx = rng.choice(d["points"].shape[0], size=min(d["points"].shape[0], int(rng.integers(1, 6))), replace=False)
    d["points"] = d["points"].astype(float)
    d["points"][idx] = np.nan


def _m_one_cell(value):
    def fn(d, rng, fmt):
        p = np.array(d["points"], dtype=float)
        if p.size:
            p.reshape(-1)[int(rng.integers(p.size))] = value
        d["points"] = p
    return fn


def _m_dtype(kind):
    def fn(d, rng, fmt):
        p = d["points"]
        if kind == "complex":
            d["points"] = p.astype(complex) + 1j
        elif kind == "text":
            d["points"] = p.astype(str)
            if fmt == "csv" and p.size:  # numbers as text are just a CSV: make one cell words
                d["points"].reshape(-1)[int(rng.integers(p.size))] = "abc"
        elif kind == "bool":
            d["points"] = p > p.mean()
        elif kind == "object":
            d["points"] = p.astype(object)
        elif kind in ("int", "float32"):
            with np.errstate(invalid="ignore", over="ignore"):  # NaN frames / absurd values cast as they come
                d["points"] = np.round(p * 1000).astype(np.int32) if kind == "int" else p.astype(np.float32)
    return fn


def _m_time(fn_t):
    def fn(d, rng, fmt):
        d["t"] = fn_t(np.asarray(d["t"], dtype=float), rng)
    return fn


def _t_repeat(t, rng):
    t = t.copy()
    i = int(rng.integers(1, t.size))
    t[i] = t[i - 1]
    return t


MIDLINE = {
    # stage, expect, fn(data, rng, fmt)
    "nan_frames": ("array", "may", _m_nan_frames),
    "scaled_mm": ("array", "may", lambda d, rng, f: d.update(points=d["points"] * 1000.0)),
    "swap_xy": ("array", "may", lambda d, rng, f: d.update(points=d["points"][..., ::-1].copy())),
    "tail_first": ("array", "may", lambda d, rng, f: d.update(points=d["points"][:, ::-1].copy())),
    "time_ms": ("array", "may", _m_time(lambda t, rng: t * 1000.0)),
    "few_frames": ("array", "may", lambda d, rng, f: d.update(
        points=d["points"][: (n := int(rng.integers(30, 400)))], t=d["t"][:n])),
    "jitter": ("array", "may", lambda d, rng, f: d.update(
        points=d["points"] + 1e-3 * rng.standard_normal(d["points"].shape))),
    "int_dtype": ("array", "may", _m_dtype("int")),
    "float32": ("array", "may", _m_dtype("float32")),
    "inf_cell": ("array", "fault", _m_one_cell(np.inf)),
    "absurd_cell": ("array", "may", _m_one_cell(9.2e299)),  # a frame that far off is a gap (and is noted)
    "complex_dtype": ("array", "fault", _m_dtype("complex")),
    "text_dtype": ("array", "fault", _m_dtype("text")),
    "bool_dtype": ("array", "fault", _m_dtype("bool")),
    "object_dtype": ("array", "fault", _m_dtype("object")),
    "drop_coordinate": ("array", "fault", lambda d, rng, f: d.update(points=d["points"][..., 0])),
    "transpose_TK": ("array", "fault", lambda d, rng, f: d.update(points=d["points"].transpose(1, 0, 2).copy())),
    "two_points": ("array", "fault", lambda d, rng, f: d.update(points=d["points"][:, :2].copy())),
    "one_frame": ("array", "fault", lambda d, rng, f: d.update(points=d["points"][:1], t=d["t"][:1])),
    "time_repeat": ("array", "fault", _m_time(_t_repeat)),
    "time_nan": ("array", "fault", _m_time(lambda t, rng: np.where(np.arange(t.size) == t.size // 2, np.nan, t))),
    "time_short": ("array", "fault", _m_time(lambda t, rng: t[:-7])),
    "flip_bytes": ("file", "may", lambda p, rng, f, base: _flip_bytes(p, rng)),
    "truncate_file": ("file", "fault", lambda p, rng, f, base: _truncate(p, rng)),
    "empty_file": ("file", "fault", lambda p, rng, f, base: Path(p).write_bytes(b"")),
    "wrong_format": ("file", "fault", lambda p, rng, f, base: Path(p).write_bytes(
        b"t,x0,y0\n1,2,3\n" if f != "csv" else b"PK\x03\x04" + bytes(200))),
    "huge_header": ("file", "fault", None),
    "bomb": ("file", "fault", None),
}
#: Mutations that do not apply to a format (a CSV has no dtype; a .npy no time stamps and no compression).
_MIDLINE_SKIP = {
    "csv": {"object_dtype", "huge_header", "bomb", "truncate_file", "flip_bytes", "time_short"},
    "npy": {"time_ms", "time_repeat", "time_nan", "time_short", "bomb"},
    "npz": set(),
    "mat": {"object_dtype", "text_dtype", "bool_dtype"},
}


def _midline_csv(path, pts, t):
    pts = np.asarray(pts)
    if pts.ndim != 3:  # a wrong shape: write what there is, one frame per line
        flat = pts.reshape(pts.shape[0], -1) if pts.ndim > 1 else pts[:, None]
        lines = [",".join(f"c{j}" for j in range(flat.shape[1]))] + [",".join(map(str, r)) for r in flat]
    else:
        K, d = pts.shape[1], pts.shape[2]
        names = [f"{'xyz'[c] if c < 3 else f'w{c}'}{i}" for c in range(d) for i in range(K)]
        tt = list(t) + [""] * max(0, pts.shape[0] - len(t))
        lines = [",".join(["t"] + names)] + [
            ",".join([repr(float(tt[i])) if tt[i] != "" else ""]
                     + [str(v) if not isinstance(v, (float, np.floating)) else repr(float(v))
                        for v in pts[i].T.reshape(-1)])
            for i in range(pts.shape[0])]
    Path(path).write_text("\n".join(lines) + "\n")


def _midline_case(base, seed, w: Path, force=None) -> Case:
    rng = np.random.default_rng(seed)
    fmt = _pick(rng, ("csv", "npz", "npy", "mat"))
    if force and force[0] in _MIDLINE_SKIP:
        fmt, force = force[0], force[1:]
    table = {k: v for k, v in MIDLINE.items() if k not in _MIDLINE_SKIP[fmt]}
    names = _compose(rng, table, force)
    with np.load(base["midline"]) as z:
        d = {"points": z["points"].copy(), "t": z["t"].copy()}
    for k in names:
        if table[k][0] == "array":
            table[k][2](d, rng, fmt)
    path = w / f"midline.{fmt}"
    if fmt == "csv":
        _midline_csv(path, d["points"], d["t"])
    elif fmt == "npz":
        write_npz(path, {"t": d["t"]}, raw={"points": _npy_bytes(d["points"])})  # (object arrays pickled)
    elif fmt == "npy":
        np.save(path, d["points"], allow_pickle=d["points"].dtype.hasobject)
    else:
        import scipy.io

        scipy.io.savemat(path, {"points": d["points"], "t": d["t"]}, do_compression=bool(rng.random() < 0.5))
    for k in names:
        stage, _, fn = table[k]
        if stage != "file":
            continue
        if k == "huge_header":
            shape = (HUGE_ELEMENTS // 20, 10, 2) if rng.random() < 0.5 else (3 * 10**7, 10, 2)
            if fmt == "npy":
                path.write_bytes(_npy_header(shape) + bytes(64))
            elif fmt == "npz":
                write_npz(path, {"t": d["t"]}, raw={"points": _npy_header(shape) + bytes(64)})
            else:
                # MATLAB dimensions are int32: 1e5 x 1e5, or 2e9 frames of 10 points
                write_mat_huge_dims(path, "points", (10**5, 10**5) if rng.random() < 0.5 else (2 * 10**9, 10, 2))
        elif k == "bomb":
            src = {"npz": _pick(rng, ("midline_points.npz", "midline_t.npz")), "mat": "midline.mat"}[fmt]
            shutil.copyfile(Path(base["bombs"]) / src, path)
            names[names.index(k)] = f"bomb:{src}"
            table[f"bomb:{src}"] = table[k]
        else:
            fn(path, rng, fmt, base)
    argv = ["fit", str(path), *MIDLINE_FIT, "--out", str(w / "fit"), "--quiet"]
    if fmt == "npy":
        argv += ["--fps", NPY_FPS]
    names = [f"{fmt}"] + names
    table[fmt] = ("final", "may", None)
    return Case("midline", seed, [argv], [str(w / "fit")], names, _expect(names, table))


# --------------------------------------------------------------------------
# model files
# --------------------------------------------------------------------------

def _model_refs(state) -> dict:
    """Member name -> {"path": JSON path of its reference, "cov": whether it is a covariance}."""
    out = {}
    for path in _key_paths(state, "__ndarray__"):
        node = state
        for p in path:
            node = node[p]
        out[node] = {"path": path, "cov": any(isinstance(p, str) and "cov" in p for p in path)}
    return out


def _arr_target(rng, refs, members, cov: bool, square: bool = False):
    keys = [k for k, v in refs.items() if v["cov"] == cov and k in members and members[k].size > 1
            and members[k].dtype.kind == "f"
            and (not square or (members[k].ndim >= 2 and members[k].shape[-1] == members[k].shape[-2]))]
    return _pick(rng, sorted(keys)) if keys else None


def _mm_cov(op):
    def fn(m, rng, refs, st):
        key = _arr_target(rng, refs, m, cov=True, square=op == "asymmetric")
        if key is None:
            return
        a = m[key].copy()
        if op == "nan":
            a.reshape(-1)[int(rng.integers(a.size))] = np.nan
        elif op == "inf":
            a.reshape(-1)[int(rng.integers(a.size))] = np.inf
        elif op == "negate":
            square = a.ndim >= 2 and a.shape[-1] == a.shape[-2]
            a = -np.abs(a) - (np.eye(a.shape[-1]) if square else 1.0)
        elif op == "complex":
            a = a.astype(complex) * (1 + 1j)
        elif op == "scale":
            a = a * 1e300
        elif op == "asymmetric":
            a[..., 0, -1] += 1.0 + abs(a).max()
        m[key] = a
        return _ref_name(refs, key)
    return fn


def _mm_arr(op):
    def fn(m, rng, refs, st):
        key = _arr_target(rng, refs, m, cov=False) if op != "drop" else _pick(rng, sorted(refs))
        if key is None:
            return
        a = m[key]
        if op == "nan":
            a = a.copy()
            a.reshape(-1)[int(rng.integers(a.size))] = np.nan
        elif op == "inf":
            a = a.copy()
            a.reshape(-1)[int(rng.integers(a.size))] = -np.inf
        elif op == "shape":
            a = a[:-1] if a.shape[0] > 1 else a.reshape(-1)[:-1]
        elif op == "text":
            a = a.astype(str)
        elif op == "object":
            a = a.astype(object)
        elif op == "complex":
            a = a.astype(complex) + 1j
        elif op == "float32":
            a = a.astype(np.float32)
        elif op == "scale":
            a = a * 1e6
        elif op == "drop":
            del m[key]
            return _ref_name(refs, key)
        m[key] = a
        return _ref_name(refs, key)
    return fn


def _mj_set(key, values):
    def fn(m, rng, refs, st):
        paths = list(_key_paths(st, key))
        if paths:
            path, value = _pick(rng, paths), _pick(rng, values)
            _set_path(st, path, value)
            return f"{'.'.join(str(q) for q in path[-4:])}={value!r}"
    return fn


def _mj_remove(m, rng, refs, st):
    fields = st["state"]["fields"]
    del fields[_pick(rng, sorted(k for k in ("gait", "connection", "phaser") if k in fields))]


def _mj_bad_ref(m, rng, refs, st):
    _set_path(st, refs[_pick(rng, sorted(refs))]["path"], "a99999")


MODEL = {
    # stage, expect, fn(members, rng, refs, state)
    "cov_nan": ("array", "fault", _mm_cov("nan")),
    "cov_inf": ("array", "fault", _mm_cov("inf")),
    "cov_negative_definite": ("array", "fault", _mm_cov("negate")),
    "cov_complex": ("array", "fault", _mm_cov("complex")),
    "cov_x1e300": ("array", "fault", _mm_cov("scale")),
    "cov_asymmetric": ("array", "fault", _mm_cov("asymmetric")),
    "array_nan": ("array", "may", _mm_arr("nan")),
    "array_scaled": ("array", "may", _mm_arr("scale")),
    "array_float32": ("array", "may", _mm_arr("float32")),
    "array_inf": ("array", "fault", _mm_arr("inf")),
    "array_shape": ("array", "fault", _mm_arr("shape")),
    "array_text": ("array", "fault", _mm_arr("text")),
    "array_object": ("array", "fault", _mm_arr("object")),
    "array_complex": ("array", "fault", _mm_arr("complex")),
    "member_missing": ("array", "fault", _mm_arr("drop")),
    "member_extra": ("array", "may", lambda m, rng, refs, st: m.update(extra=np.zeros(3))),
    "order_absurd": ("json", "fault", _mj_set("order", [1e308, -3, 10**6, 2.5, "ten", None])),
    "n_phases_absurd": ("json", "fault", _mj_set("n_phases", [0, -1, 10**9, 2.5])),
    "period_absurd": ("json", "fault", _mj_set("period", [-1.0, 0.0, 1e308])),
    "version_unknown": ("json", "fault", lambda m, rng, refs, st: _set_path(
        st, _pick(rng, [("version",), ("state", "version")]), 99)),
    "format_wrong": ("json", "fault", lambda m, rng, refs, st: _set_path(st, ("state", "format"), "geogait-x")),
    "field_missing": ("json", "fault", _mj_remove),
    "reference_missing": ("json", "fault", _mj_bad_ref),
    "json_key_extra": ("json", "may", lambda m, rng, refs, st: st["state"].update(fuzz_extra=[1, 2])),
    # raw-text JSON mutations (applied when the state is serialised)
    "json_nan_token": ("json", "fault", "token"),
    "json_huge_int": ("json", "fault", "huge_int"),
    "json_nesting": ("json", "fault", "deep"),
    "json_truncated": ("json", "fault", "truncate"),
    "flip_bytes": ("file", "may", None),
    "truncate_file": ("file", "fault", None),
    "not_zip": ("file", "fault", None),
    "huge_header_member": ("file", "fault", None),
    "bomb_member": ("file", "fault", None),
    "bomb_json": ("file", "fault", None),
}


def _state_text(st, names, rng):
    text = json.dumps(st)
    for k in names:
        if k in ("json_nan_token", "json_huge_int", "json_nesting"):
            leaves = [p for p, _ in _leaf_paths(st)]
            path = _pick(rng, leaves)
            token = {"json_nan_token": _pick(rng, _NAN_TOKENS), "json_huge_int": _HUGE_INT,
                     "json_nesting": _DEEP}[k]
            st2 = copy.deepcopy(st)
            text = _json_with_token(st2, lambda o, mk: _set_path(o, path, mk), token)
            st = st2  # later token mutations start from this tree (the token marker is replaced in text)
        elif k == "json_truncated":
            text = text[: int(rng.integers(1, len(text)))]
    return text


def _model_case(base, seed, w: Path, force=None) -> Case:
    rng = np.random.default_rng(seed)
    names = _compose(rng, MODEL, force)
    members = _read_npz(base["model"])
    st = json.loads(str(members["__state__"]))
    refs = _model_refs(st)
    details = {}
    for k in names:
        stage, _, fn = MODEL[k]
        if stage in ("array", "json") and callable(fn):
            details[k] = fn(members, rng, refs, st)
    members["__state__"] = np.array(_state_text(st, names, rng))
    path = w / "model.npz"
    raw = {k: _npy_bytes(v) for k, v in members.items() if v.dtype.hasobject}
    write_npz(path, {k: v for k, v in members.items() if not v.dtype.hasobject}, raw=raw)
    for k in names:
        if k == "flip_bytes":
            _flip_bytes(path, rng)
        elif k == "truncate_file":
            _truncate(path, rng)
        elif k == "not_zip":
            path.write_bytes(_pick(rng, [b"", b"\x80\x04\x95 pickle", b"hello, this is text\n", bytes(1000)]))
        elif k == "huge_header_member":
            key = _pick(rng, sorted(refs))
            shape = _pick(rng, [(HUGE_ELEMENTS,), (10**6, 10**6), (2 * 10**8,)])
            write_npz(path, {kk: v for kk, v in members.items() if kk != key and not v.dtype.hasobject},
                      raw={key: _npy_header(shape) + bytes(64)})
        elif k in ("bomb_member", "bomb_json"):
            shutil.copyfile(Path(base["bombs"]) / ("model_member.npz" if k == "bomb_member" else "model_json.npz"),
                            path)
    argv = ["geometry", str(path), "--out", str(w / "geo"), "--quiet"]
    return Case("model", seed, [argv], [str(w / "geo")], _labels(names, details), _expect(names, MODEL))


# --------------------------------------------------------------------------
# libraries and goals (plan, optimize --objective coverage)
# --------------------------------------------------------------------------

def _lib_nets(fn):
    def f(lib, rng, argv):
        lib["nets"] = fn(np.asarray(lib["nets"], dtype=float), rng)
    return f


def _one(a, rng, v):
    a = np.array(a, dtype=object if isinstance(v, str) else float)
    a.reshape(-1)[int(rng.integers(a.size))] = v
    return a.tolist()


LIBRARY = {
    # stage, expect, fn(library dict, rng, argv)  (argv: [goal x, y, theta, horizon, out])
    "nets_scaled": ("json", "may", _lib_nets(lambda a, rng: (a * 10.0).tolist())),
    "nets_zero": ("json", "may", _lib_nets(lambda a, rng: np.zeros_like(a).tolist())),
    "nets_many_gaits": ("json", "may", _lib_nets(lambda a, rng: np.tile(a, (int(rng.integers(20, 200)), 1)).tolist())),
    "extra_key": ("json", "may", lambda lib, rng, argv: lib.update(fuzz=1)),
    "bom": ("final", "may", None),
    "goal_far": ("argv", "may", lambda lib, rng, argv: argv.__setitem__(slice(0, 3), ["1e6", "1e6", "0"])),
    "goal_behind": ("argv", "may", lambda lib, rng, argv: argv.__setitem__(slice(0, 3), ["-0.5", "0.2", "3.1"])),
    "nets_absurd": ("json", "fault", _lib_nets(lambda a, rng: _one(a, rng, float(_pick(rng, [1e308, -1e300, 1e6]))))),
    "nets_text": ("json", "fault", _lib_nets(lambda a, rng: _one(a, rng, "abc"))),
    "nets_wrong_shape": ("json", "fault", _lib_nets(lambda a, rng: a[:, :2].tolist())),
    "nets_empty": ("json", "fault", _lib_nets(lambda a, rng: [])),
    "nets_ragged": ("json", "fault", _lib_nets(lambda a, rng: [a[0].tolist(), a[1, :2].tolist()])),
    "gaits_absurd": ("json", "fault", lambda lib, rng, argv: lib.update(
        gaits=_one(lib["gaits"], rng, float(_pick(rng, [1e308, 1e17, -50.0]))))),
    "version_unknown": ("json", "fault", lambda lib, rng, argv: lib.update(version=99)),
    "format_missing": ("json", "fault", lambda lib, rng, argv: lib.pop("format")),
    "nets_nan_token": ("json", "fault", "token"),
    "json_huge_int": ("json", "fault", "huge_int"),
    "json_nesting": ("json", "fault", "deep"),
    "json_truncated": ("json", "fault", "truncate"),
    "goal_nan": ("argv", "fault", lambda lib, rng, argv: argv.__setitem__(int(rng.integers(3)),
                                                                          _pick(rng, ["nan", "inf", "-inf"]))),
    "horizon_bad": ("argv", "fault", lambda lib, rng, argv: argv.__setitem__(3, _pick(rng, ["0", "-2", "99"]))),
    "out_missing_dir": ("argv", "fault", lambda lib, rng, argv: argv.__setitem__(4, "missing")),
}

GOALS = {
    # stage, expect, fn(goal-file dict, rng)
    "goals_far": ("json", "may", lambda g, rng: g.update(goals=(np.asarray(g["goals"]) * 1e6).tolist())),
    "goals_many": ("json", "may", lambda g, rng: g.update(
        goals=(rng.uniform(-0.1, 0.1, (n := int(rng.integers(200, 2000)), 3))).tolist(), weights=[1.0] * n)),
    "weights_uneven": ("json", "may", lambda g, rng: g.update(weights=rng.uniform(0.1, 5, len(g["goals"])).tolist())),
    "weights_missing": ("json", "may", lambda g, rng: g.pop("weights", None)),
    "extra_key": ("json", "may", lambda g, rng: g.update(fuzz=[1])),
    "bom": ("final", "may", None),
    "goals_absurd": ("json", "fault", lambda g, rng: g.update(goals=_one(g["goals"], rng, 1e308))),
    "goals_text": ("json", "fault", lambda g, rng: g.update(goals=_one(g["goals"], rng, "x"))),
    "goals_wrong_length": ("json", "fault", lambda g, rng: g.update(goals=[p[:2] for p in g["goals"]])),
    "goals_empty": ("json", "fault", lambda g, rng: g.update(goals=[], weights=[])),
    "goals_not_list": ("json", "fault", lambda g, rng: g.update(goals={"x": 1})),
    "weights_negative": ("json", "fault", lambda g, rng: g.update(weights=_one(g.get("weights", [1.0] * len(
        g["goals"])), rng, -1.0))),
    "weights_zero": ("json", "fault", lambda g, rng: g.update(weights=[0.0] * len(g["goals"]))),
    "weights_count": ("json", "fault", lambda g, rng: g.update(weights=[1.0] * (len(g["goals"]) + 1))),
    "not_object": ("json", "fault", lambda g, rng: (g.clear(), g.update(__list__=True))),
    "goals_nan_token": ("json", "fault", "token"),
    "json_huge_int": ("json", "fault", "huge_int"),
    "json_nesting": ("json", "fault", "deep"),
    "json_truncated": ("json", "fault", "truncate"),
}


def _json_text(obj, names, table, rng, key):
    """Serialise ``obj`` with the raw-text mutations of ``names`` (tokens put under ``key`` when present)."""
    if obj.get("__list__"):
        return "[1, 2, 3]"
    text = json.dumps(obj)
    for k in names:
        how = table[k][2]
        if how in ("token", "huge_int", "deep"):
            leaves = [p for p, _ in _leaf_paths(obj) if p and p[0] == key] or [p for p, _ in _leaf_paths(obj)]
            if not leaves:
                continue
            path = _pick(rng, leaves)
            token = {"token": _pick(rng, _NAN_TOKENS), "huge_int": _HUGE_INT, "deep": _DEEP}[how]
            text = _json_with_token(copy.deepcopy(obj), lambda o, mk: _set_path(o, path, mk), token)
        elif how == "truncate":
            text = text[: int(rng.integers(1, len(text)))]
    if "bom" in names:
        text = "\ufeff" + text
    return text


def _coverage_case(base, seed, w: Path, force=None) -> Case:
    rng = np.random.default_rng(seed)
    plan = rng.random() < 0.6
    if force and force[0] in ("plan", "goals"):
        plan, force = force[0] == "plan", force[1:]
    if plan:  # plan LIBRARY --goal X Y THETA
        names = _compose(rng, LIBRARY, force)
        lib = json.loads(Path(base["library"]).read_text())
        argv = ["0.05", "-0.02", "0.1", "4", str(w / "plan.json")]
        for k in names:
            stage, _, fn = LIBRARY[k]
            if callable(fn):
                fn(lib, rng, argv)
        path = w / "library.json"
        path.write_text(_json_text(lib, names, LIBRARY, rng, "nets"), encoding="utf-8")
        out = argv[4] if argv[4] != "missing" else str(w / "missing" / "plan.json")
        cmd = ["plan", str(path), "--goal", *argv[:3], "--horizon", argv[3], "--out", out]
        return Case("coverage", seed, [cmd], [out], ["plan"] + names, _expect(names, LIBRARY))
    names = _compose(rng, GOALS, force)
    goals = json.loads(Path(base["goals"]).read_text())
    for k in names:
        fn = GOALS[k][2]
        if callable(fn):
            fn(goals, rng)
    path = w / "goals.json"
    path.write_text(_json_text(goals, names, GOALS, rng, "goals"), encoding="utf-8")
    cmd = COVERAGE_RUN + ["--goals", str(path), "--out", str(w / "cov")]
    return Case("coverage", seed, [cmd], [str(w / "cov")], ["goals"] + names, _expect(names, GOALS))


# --------------------------------------------------------------------------
# checkpoints
# --------------------------------------------------------------------------

def _ck_params(value):
    def fn(run, ck, rng):
        params = ck["history"]["params"]
        i = int(rng.integers(max(1, len(params) - 1)))  # a finished iteration's parameters
        j = int(rng.integers(len(params[i])))
        params[i][j] = value if not isinstance(value, list) else _pick(rng, value)
        return f"params[{i}][{j}]={params[i][j]!r}"
    return fn


def _ck_record(key, values):
    def fn(run, ck, rng):
        rec = _pick(rng, ck["history"]["records"])
        if key in rec:
            rec[key] = _pick(rng, values)
            return f"{key}={rec[key]!r}"
    return fn


def _trial(op):
    def fn(members, rng):
        if op == "degrees":
            members["r"] = members["r"] * 180.0 / math.pi
        elif op == "nan":
            k = _pick(rng, ["g", "r", "t"])
            a = members[k].astype(float).copy()
            a.reshape(-1)[int(rng.integers(a.size))] = np.nan
            members[k] = a
        elif op == "inf":
            k = _pick(rng, ["g", "r", "cost_rate"])
            a = members[k].astype(float).copy()
            a.reshape(-1)[int(rng.integers(a.size))] = np.inf
            members[k] = a
        elif op == "t_reversed":
            members["t"] = members["t"][::-1].copy()
        elif op == "shape":
            members["r"] = members["r"][:, :1].copy()
        elif op == "object":
            members["g"] = members["g"].astype(object)
        elif op == "group":
            members["group"] = np.array(json.dumps({"name": "SE3"}))
        elif op == "format_version":
            members["format_version"] = np.array(99)
        elif op == "lengths_x10":
            members["g"] = members["g"] * np.array([10.0, 10.0, 1.0])
        elif op == "commanded_glitch":
            c = members["commanded"].copy()
            c[int(rng.integers(c.shape[0])), 0] += 0.6
            members["commanded"] = c
        elif op == "extra":
            members["fuzz"] = np.zeros(2)
    return fn


CHECKPOINT = {
    # stage, expect, fn(run dict, checkpoint dict, rng) or ("trial", fn(members, rng))
    "rng_state_other": ("json", "may", lambda run, ck, rng: ck["rng_state"]["state"].update(
        state=int(rng.integers(1, 2**62)) * 12345)),
    "extra_key": ("json", "may", lambda run, ck, rng: ck.update(fuzz=1)),
    "trial_lengths_x10": ("trial", "may", _trial("lengths_x10")),
    "trial_commanded_glitch": ("trial", "may", _trial("commanded_glitch")),
    "trial_extra_member": ("trial", "may", _trial("extra")),
    "params_absurd": ("json", "fault", _ck_params([50.0, 1e6, 1e17, -1e17])),
    "params_text": ("json", "fault", _ck_params("abc")),
    "params_wrong_length": ("json", "fault", lambda run, ck, rng: ck["history"]["params"][0].pop()),
    "params_dropped": ("json", "fault", lambda run, ck, rng: ck["history"]["params"].pop(0)),
    "records_dropped": ("json", "fault", lambda run, ck, rng: ck["history"]["records"].pop()),
    "phase_offset_null": ("json", "fault", _ck_record("phase_offset", [None, "x"])),
    "record_absurd": ("json", "fault", lambda run, ck, rng: _ck_record(
        _pick(rng, ["step_size", "mahalanobis_limit", "measured_objective", "cycles", "radius"]),
        [1e300, -1.0, -1e300])(run, ck, rng)),
    "net_wrong_length": ("json", "fault", lambda run, ck, rng: _pick(rng, ck["history"]["records"])[
        "measured_net"].pop()),
    "checkpoint_version": ("json", "fault", lambda run, ck, rng: ck.update(version=99)),
    "checkpoint_format": ("json", "fault", lambda run, ck, rng: ck.update(format="geogait-x")),
    "checkpoint_config": ("json", "fault", lambda run, ck, rng: _update(
        ck["config"]["parametrization"], n_bumps=_pick(rng, [7, 0, -1, 10**9]))),
    "rng_state_text": ("json", "fault", lambda run, ck, rng: ck["rng_state"].update(bit_generator="Pickle")),
    "run_config": ("json", "fault", lambda run, ck, rng: _update(
        run["config"], **_pick(rng, [{"seed": 6}, {"cycles": 13.0}, {"links": 5}, {"bumps": 7}]))),
    "run_version": ("json", "fault", lambda run, ck, rng: run.update(version=99)),
    "run_format": ("json", "fault", lambda run, ck, rng: run.update(format="geogait-x")),
    "checkpoint_nan_token": ("json", "fault", "token"),
    "checkpoint_huge_int": ("json", "fault", "huge_int"),
    "checkpoint_nesting": ("json", "fault", "deep"),
    "checkpoint_truncated": ("json", "fault", "truncate"),
    "run_truncated": ("file", "fault", None),
    "run_missing": ("file", "fault", None),
    "trial_degrees": ("trial", "fault", _trial("degrees")),
    "trial_nan": ("trial", "fault", _trial("nan")),
    "trial_inf": ("trial", "fault", _trial("inf")),
    "trial_t_reversed": ("trial", "fault", _trial("t_reversed")),
    "trial_shape": ("trial", "fault", _trial("shape")),
    "trial_object": ("trial", "fault", _trial("object")),
    "trial_group": ("trial", "fault", _trial("group")),
    "trial_format_version": ("trial", "fault", _trial("format_version")),
    "trial_missing": ("file", "fault", None),
    "trial_truncated": ("file", "fault", None),
    "trial_huge_header": ("file", "fault", None),
    "trial_bomb": ("file", "fault", None),
}


def _checkpoint_case(base, seed, w: Path, force=None) -> Case:
    rng = np.random.default_rng(seed)
    names = _compose(rng, CHECKPOINT, force)
    run_dir = w / "run"
    shutil.copytree(base["run"], run_dir)
    ck_path, run_path = run_dir / "checkpoint.json", run_dir / "run.json"
    trials = sorted((run_dir / "checkpoint.json.trials").glob("*.npz"))
    ck, run = json.loads(ck_path.read_text()), json.loads(run_path.read_text())
    trial = _pick(rng, trials)
    members = _read_npz(trial)
    touched, details = False, {}
    for k in names:
        stage, _, fn = CHECKPOINT[k]
        if stage == "json" and callable(fn):
            details[k] = fn(run, ck, rng)
        elif stage == "trial":
            fn(members, rng)
            touched = True
    run_path.write_text(json.dumps(run, indent=1))
    ck_path.write_text(_json_text(ck, names, {k: (s, e, f) for k, (s, e, f) in CHECKPOINT.items()}, rng,
                                  "history"))
    if touched:
        write_npz(trial, {k: v for k, v in members.items() if not v.dtype.hasobject},
                  raw={k: _npy_bytes(v) for k, v in members.items() if v.dtype.hasobject})
    for k in names:
        if k == "run_truncated":
            _truncate(run_path, rng)
        elif k == "run_missing":
            run_path.unlink()
        elif k == "trial_missing":
            trial.unlink()
        elif k == "trial_truncated":
            _truncate(trial, rng)
        elif k == "trial_huge_header":
            key = _pick(rng, ["t", "g", "r"])
            shape = _pick(rng, [(HUGE_ELEMENTS,), (10**6, 10**6), (2 * 10**8, 3)])
            write_npz(trial, {kk: v for kk, v in members.items() if kk != key and not v.dtype.hasobject},
                      raw={key: _npy_header(shape) + bytes(64)})
        elif k == "trial_bomb":
            shutil.copyfile(Path(base["bombs"]) / _pick(rng, ["trial_g.npz", "trial_t.npz"]), trial)
    cmd = CHECKPOINT_RUN + ["--iterations", "2", "--out", str(run_dir), "--resume"]
    return Case("checkpoint", seed, [cmd], [str(run_dir)], _labels(names, details), _expect(names, CHECKPOINT))


# --------------------------------------------------------------------------
# trial CSVs (the mutations of tests/csv_mutations.py)
# --------------------------------------------------------------------------

#: csv_mutations whose result, when applied last, is no trial at all: an input fault.
CSV_FAULTS = ("empty", "header_only")


def _csv_case(base, seed, w: Path, force=None) -> Case:
    from csv_mutations import MUTATIONS, mutate

    text = Path(base["csv"]).read_text()
    if force is None:
        text, names = mutate(text, np.random.default_rng(seed))
    else:
        rng, names = np.random.default_rng(seed), list(force)
        for k in names:
            text = MUTATIONS[k](text, rng)
    data = w / "trial.csv"
    data.write_text(text, encoding="utf-8", errors="surrogatepass")
    argv = [[cmd, str(data), "--out", str(w / cmd), "--quiet"] for cmd in ("fit", "propose")]
    expect = "fault" if names and names[-1] in CSV_FAULTS else "may"
    return Case("csv", seed, argv, [str(w / "fit"), str(w / "propose")], list(names), expect)


_BUILDERS = {"midline": _midline_case, "model": _model_case, "coverage": _coverage_case,
             "checkpoint": _checkpoint_case, "csv": _csv_case}


def build_case(surface: str, base: dict, seed: int, workdir, mutations=None) -> Case:
    """Write the mutated input of case ``seed`` of ``surface`` into ``workdir`` and return the case.

    Parameters
    ----------
    surface : str
        One of :data:`SURFACES`.
    base : dict
        What :func:`prepare` returned (it must have built ``surface``).
    seed : int
        The case's seed: the same seed gives the same files and command.
    workdir : path-like
        An empty folder for the case's inputs and outputs.
    mutations : list of str, optional
        Apply these mutations (by name) instead of drawing them; for ``midline`` the first may be a format
        (``"csv"``, ``"npz"``, ``"npy"``, ``"mat"``), for ``coverage`` ``"plan"`` or ``"goals"``.

    Returns
    -------
    Case

    Raises
    ------
    KeyError
        For an unknown surface or mutation, or a base that was not prepared for the surface.
    """
    if surface not in _BUILDERS:
        raise KeyError(f"unknown surface {surface!r}; choose from {SURFACES}")
    return _BUILDERS[surface](base, int(seed), Path(workdir), mutations)


# --------------------------------------------------------------------------
# running a case
# --------------------------------------------------------------------------

class _Hang(BaseException):  # not an Exception: the CLI's catch-all must not swallow it
    pass


def _alarm(signum, frame):
    raise _Hang


def _nonfinite_leaves(obj, key=""):
    if isinstance(obj, dict):
        return [k for kk, v in obj.items() for k in _nonfinite_leaves(v, kk)]
    if isinstance(obj, list):
        return [k for v in obj for k in _nonfinite_leaves(v, key)]
    if obj is None:
        return [] if any(str(key).startswith(p) for p in NULL_OK) else [key]
    if isinstance(obj, float) and not math.isfinite(obj):
        return [key]
    return []


def _scan_outputs(outputs) -> list:
    bad = []
    files = []
    for o in outputs:
        p = Path(o)
        if p.is_dir():
            files += sorted(p.glob("*.json")) + sorted(p.glob("*.csv"))
        elif p.is_file():
            files.append(p)
    for f in files:
        if f.suffix == ".json":
            try:
                bad += [f"{f.name}:{k}" for k in _nonfinite_leaves(json.loads(f.read_text()))]
            except ValueError:
                bad.append(f"{f.name}: not strict JSON")
        else:
            try:
                values = np.loadtxt(f, delimiter=",", skiprows=1, ndmin=2)
            except ValueError:
                bad.append(f"{f.name}: not numeric")
                continue
            if not np.all(np.isfinite(values)):
                bad.append(f"{f.name}: non-finite")
    return bad


def run_case(case: Case, timeout: float | None = None) -> dict:
    """Run the commands of ``case`` in-process and record what a user would see.

    Parameters
    ----------
    case : Case
    timeout : float, optional
        Seconds before SIGALRM stops the case (a hang); main thread only.

    Returns
    -------
    dict
        ``exits`` (every command's exit code; all commands run, as in
        tests/csv_mutations.py), ``exit`` (the first non-zero one, else 0;
        None after an escaped exception or a hang), ``escaped`` (an exception
        that left ``main``, or ``"hang"``), ``traceback`` ("Traceback" printed),
        ``internal`` ("internal error" printed), ``foreign`` (a NumPy/Python
        warning text printed), ``memory_error`` (an allocation failure
        printed), ``nonfinite`` (non-finite output fields after exit 0),
        ``stderr`` (its last 300 characters) and ``seconds``.
    """
    from geogait.cli.app import main

    rec = {"exit": None, "exits": [], "escaped": None, "traceback": False, "internal": False, "foreign": False,
           "memory_error": False, "nonfinite": [], "stderr": ""}
    started = time.perf_counter()
    if timeout:
        signal.signal(signal.SIGALRM, _alarm)
        signal.setitimer(signal.ITIMER_REAL, float(timeout))
    err_all = []
    try:
        for argv in case.argv:
            buf_out, buf_err = io.StringIO(), io.StringIO()
            with contextlib.redirect_stdout(buf_out), contextlib.redirect_stderr(buf_err):
                try:
                    code = main(list(argv))
                except SystemExit as exc:  # argparse
                    code = exc.code
                except _Hang:
                    raise
                except BaseException as exc:  # noqa: BLE001 - anything escaping main is a traceback for the user
                    code, rec["escaped"] = None, f"{type(exc).__name__}: {exc}"[:300]
            printed = buf_out.getvalue() + buf_err.getvalue()
            err_all.append(buf_err.getvalue())
            rec["traceback"] |= "Traceback" in printed
            rec["internal"] |= "internal error" in buf_err.getvalue()
            rec["foreign"] |= any(s in printed for s in ("RuntimeWarning", "encountered in", "ComplexWarning"))
            rec["memory_error"] |= any(s in printed for s in ("Unable to allocate", "MemoryError"))
            rec["exits"].append(code)
            if rec["exit"] in (None, 0):
                rec["exit"] = code
            if rec["escaped"]:
                break
    except _Hang:
        rec.update(exit=None, escaped="hang")
    finally:
        if timeout:
            signal.setitimer(signal.ITIMER_REAL, 0)
    if rec["exit"] == 0:
        rec["nonfinite"] = _scan_outputs(case.outputs)
    rec["stderr"] = "\n".join(err_all)[-300:]
    rec["seconds"] = time.perf_counter() - started
    return rec


def _child(surface, seed, base, workdir, timeout, memory_cap, result_path, mutations=None):
    try:
        if memory_cap:
            resource.setrlimit(resource.RLIMIT_AS, (int(memory_cap), int(memory_cap)))
        try:
            case = build_case(surface, base, seed, workdir, mutations)
        except Exception as exc:  # noqa: BLE001 - a harness bug, reported as such
            rec = {"harness": f"{type(exc).__name__}: {exc}"[:300], "mutations": [], "expect": "may"}
        else:
            rec = run_case(case, timeout)
            rec.update(mutations=case.mutations, expect=case.expect, argv=case.argv)
        rec["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        Path(result_path).write_text(json.dumps(rec, default=str))
    finally:
        os._exit(0)


class IsolatedCase:
    """One case running in a forked process; :meth:`poll` returns its record when it has ended.

    Parameters
    ----------
    surface, seed, base
        As for :func:`build_case`.
    timeout : float
        Seconds of SIGALRM in the case; the process is killed ``grace`` seconds later if still alive.
    memory_cap : int or None
        Address-space limit (bytes) of the case's process.
    grace : float
        Seconds after ``timeout`` before the hard kill.
    mutations : list of str, optional
        As for :func:`build_case`.
    """

    def __init__(self, surface, seed, base, *, timeout=60.0, memory_cap=DEFAULT_MEMORY_CAP, grace=30.0,
                 mutations=None):
        self.surface, self.seed = surface, int(seed)
        self.dir = tempfile.mkdtemp(prefix=f"fuzz-{surface}-")
        self.result = os.path.join(self.dir, "result.json")
        work = os.path.join(self.dir, "case")
        os.mkdir(work)
        sys.stdout.flush()
        sys.stderr.flush()
        self.pid = os.fork()
        if self.pid == 0:
            _child(surface, self.seed, base, work, timeout, memory_cap, self.result, mutations)
        self.deadline = time.monotonic() + timeout + grace
        self.killed = False

    def poll(self) -> dict | None:
        """The case's record if its process has ended (killing it past the deadline), else None.

        Returns
        -------
        dict or None
            :func:`run_case`'s record with ``surface``, ``seed``, ``mutations``,
            ``expect``, ``peak_rss_mb`` (from ``os.wait4``) and ``signal`` (the
            signal that ended the process, if any).
        """
        pid, status, usage = os.wait4(self.pid, os.WNOHANG)
        if pid == 0:
            if time.monotonic() > self.deadline and not self.killed:
                os.kill(self.pid, signal.SIGKILL)
                self.killed = True
            return None
        try:
            rec = json.loads(Path(self.result).read_text())
        except (OSError, ValueError):
            rec = {"exit": None, "escaped": "hang" if self.killed else "crash", "traceback": False,
                   "internal": False, "foreign": False, "memory_error": False, "nonfinite": [], "stderr": "",
                   "mutations": [], "expect": "may"}
        rec.update(surface=self.surface, seed=self.seed,
                   peak_rss_mb=max(rec.get("peak_rss_mb", 0.0), usage.ru_maxrss / 1024),
                   signal=os.WTERMSIG(status) if os.WIFSIGNALED(status) else None)
        shutil.rmtree(self.dir, ignore_errors=True)
        return rec


def run_isolated(surface, seed, base, *, timeout=60.0, memory_cap=DEFAULT_MEMORY_CAP, mutations=None) -> dict:
    """Run one case in its own forked process and wait for its record (see :class:`IsolatedCase`).

    Parameters
    ----------
    surface, seed, base
        As for :func:`build_case`.
    timeout : float
        Seconds before the case counts as a hang.
    memory_cap : int or None
        Address-space limit (bytes) of the case's process.
    mutations : list of str, optional
        As for :func:`build_case`.

    Returns
    -------
    dict
        The record of :meth:`IsolatedCase.poll`.
    """
    job = IsolatedCase(surface, seed, base, timeout=timeout, memory_cap=memory_cap, mutations=mutations)
    while (rec := job.poll()) is None:
        time.sleep(0.02)
    return rec


def violations(rec: dict) -> list:
    """The criteria of issue 25 that a case's record breaks (an empty list: a clean case).

    Parameters
    ----------
    rec : dict
        A record of :func:`run_isolated` (or :func:`run_case` plus ``expect`` and ``peak_rss_mb``).

    Returns
    -------
    list of str
        Among ``"harness"`` (the case could not be built: a bug of this module), ``"hang"``,
        ``"crash"`` (the process died of a signal), ``"traceback"``, ``"internal error"``,
        ``"exit code"`` (outside 0/1/2, or not 2 for an input fault), ``"non-finite output"``,
        ``"memory"`` (peak over :data:`PEAK_MEMORY_LIMIT`, or an allocation failure printed).
    """
    out = []
    if rec.get("harness"):
        return ["harness"]
    if rec.get("escaped") == "hang":
        out.append("hang")
    elif rec.get("escaped") == "crash" or rec.get("signal"):
        out.append("crash")
    elif rec.get("escaped") or rec.get("traceback"):
        out.append("traceback")
    if rec.get("internal"):
        out.append("internal error")
    if rec.get("escaped") is None:
        allowed = (2,) if rec.get("expect") == "fault" else (0, 1, 2)
        if any(code not in allowed for code in rec.get("exits") or [rec.get("exit")]):
            out.append("exit code")
    if rec.get("nonfinite"):
        out.append("non-finite output")
    if rec.get("peak_rss_mb", 0.0) * 2**20 > PEAK_MEMORY_LIMIT or rec.get("memory_error"):
        out.append("memory")
    return out
