"""geogait.data.fileio: atomic writes, strict JSON, and pickle-free state files that crafted input cannot abuse."""

import io
import json
import os
import pickle
import stat
import zipfile

import numpy as np
import pytest

from geogait.errors import GeogaitError
from geogait.data.fileio import (
    FileFormatError,
    StateTypeError,
    atomic_path,
    atomic_write,
    atomic_writer,
    check_kind,
    load_state,
    read_json,
    save_state,
    state_array,
    state_value,
    to_jsonable,
    write_json,
)


class Boom(Exception):
    pass


class MakesMarker:
    """Unpickling this object creates the directory ``path``: a stand-in for arbitrary code."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (os.mkdir, (self.path,))


def _listing(directory):
    return sorted(p.name for p in directory.iterdir())


# -- atomic writes ------------------------------------------------------------------------------

def test_atomic_write_creates_and_replaces_leaving_no_temp_file(tmp_path):
    target = tmp_path / "out.txt"
    atomic_write(target, "first")
    assert target.read_text() == "first"
    atomic_write(target, b"\x00second")
    assert target.read_bytes() == b"\x00second"
    assert _listing(tmp_path) == ["out.txt"]


@pytest.mark.parametrize("error", [Boom, KeyboardInterrupt])
def test_a_failed_write_leaves_the_target_untouched_and_removes_the_temp_file(tmp_path, error):
    target = tmp_path / "result.json"
    target.write_text("old content")
    with pytest.raises(error):
        with atomic_writer(target) as fh:
            fh.write("half of the new cont")
            raise error()
    assert target.read_text() == "old content"
    assert _listing(tmp_path) == ["result.json"]


def test_a_failed_write_of_a_new_file_creates_nothing(tmp_path):
    with pytest.raises(StateTypeError):
        write_json(tmp_path / "new.json", {"x": object()})
    assert _listing(tmp_path) == []


def test_atomic_path_keeps_the_suffix_so_writers_can_pick_the_format(tmp_path):
    from matplotlib.figure import Figure

    target = tmp_path / "plot.png"
    with atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".png" and tmp != target
        assert not target.exists()  # nothing visible under the target name until the block succeeds
        Figure(figsize=(1, 1)).savefig(tmp)
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert _listing(tmp_path) == ["plot.png"]


def test_permissions_are_those_of_a_plain_open_or_of_the_replaced_file(tmp_path):
    plain = tmp_path / "plain.txt"
    with open(plain, "w") as fh:
        fh.write("x")
    atomic_write(tmp_path / "atomic.txt", "x")
    mode = lambda p: stat.S_IMODE(os.stat(p).st_mode)  # noqa: E731
    assert mode(tmp_path / "atomic.txt") == mode(plain)  # umask applies, not mkstemp's 0600
    os.chmod(plain, 0o640)
    atomic_write(plain, "y")
    assert mode(plain) == 0o640 and plain.read_text() == "y"


def test_atomic_writer_text_mode_and_bad_arguments(tmp_path):
    with atomic_writer(tmp_path / "a.csv", newline="") as fh:
        fh.write("t,r0\r\n0,1\r\n")
    assert (tmp_path / "a.csv").read_bytes() == b"t,r0\r\n0,1\r\n"
    with pytest.raises(ValueError, match="mode"):
        with atomic_writer(tmp_path / "b", "a"):
            pass
    with pytest.raises(TypeError, match="str or bytes"):
        atomic_write(tmp_path / "c", 3)
    with pytest.raises(FileNotFoundError):  # the directory is not created behind the caller's back
        atomic_write(tmp_path / "missing" / "d.txt", "x")


# -- strict JSON --------------------------------------------------------------------------------

def _strict_loads(text):
    def refuse(name):
        raise AssertionError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def test_write_json_converts_numpy_and_is_strict(tmp_path):
    obj = {"a": np.arange(3), "b": np.float32(0.5), "c": (np.int64(2), np.bool_(True)), 4: tmp_path / "p",
           "m": np.eye(2)}
    write_json(tmp_path / "x.json", obj)
    back = _strict_loads((tmp_path / "x.json").read_text())
    assert back == {"a": [0, 1, 2], "b": 0.5, "c": [2, True], "4": str(tmp_path / "p"), "m": [[1.0, 0.0], [0.0, 1.0]]}
    assert read_json(tmp_path / "x.json") == back


def test_write_json_refuses_non_finite_numbers_unless_asked_for_null(tmp_path):
    target = tmp_path / "x.json"
    with pytest.raises(StateTypeError, match=r"\['v'\]\[1\] is nan.*nonfinite='null'"):
        write_json(target, {"v": [1.0, np.nan]})
    assert not target.exists()
    write_json(target, {"v": [1.0, np.nan, -np.inf], "w": np.array([np.inf])}, nonfinite="null")
    assert _strict_loads(target.read_text()) == {"v": [1.0, None, None], "w": [None]}
    assert to_jsonable(float("nan"), nonfinite="null") is None
    with pytest.raises(ValueError, match="nonfinite"):
        to_jsonable(1.0, nonfinite="zero")


def test_write_json_text_is_exactly_json_dumps(tmp_path):
    obj = {"x": [1, 2.5], "y": {"z": None}}
    write_json(tmp_path / "x.json", obj)
    assert (tmp_path / "x.json").read_text() == json.dumps(obj, indent=2)


@pytest.mark.parametrize("text", ['{"a": 1,', '{"a": [1, 2', '', '{"a": NaN}'])
def test_read_json_names_a_corrupt_or_truncated_file(tmp_path, text):
    bad = tmp_path / "checkpoint.json"
    bad.write_text(text)
    with pytest.raises(FileFormatError, match=r"checkpoint .*checkpoint\.json' is corrupt or truncated") as exc:
        read_json(bad, what="checkpoint")
    assert isinstance(exc.value, GeogaitError) and isinstance(exc.value, ValueError)


def test_read_json_refuses_binary_and_reports_missing_files(tmp_path):
    (tmp_path / "bin.json").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(FileFormatError, match="not UTF-8"):
        read_json(tmp_path / "bin.json")
    with pytest.raises(FileNotFoundError):
        read_json(tmp_path / "none.json")


#: Deeper than any JSON parser's recursion allows (a crafted file: before, RecursionError escaped read_json).
DEEP = 100_000


@pytest.mark.parametrize("text", ["[" * DEEP + "]" * DEEP, '{"a": ' * DEEP + "1" + "}" * DEEP],
                         ids=["lists", "objects"])
def test_read_json_refuses_absurdly_nested_files_naming_them(tmp_path, text):
    bad = tmp_path / "deep.json"
    bad.write_text(text)
    with pytest.raises(FileFormatError, match=r"gait file .*deep\.json' is corrupt or crafted .*nested too deeply"):
        read_json(bad, what="gait file")


def test_read_json_refuses_a_file_too_large_for_memory_naming_it(tmp_path, monkeypatch):
    """A file whose parse runs out of memory is a corrupt file, not an internal error (stands in for an
    absurd file: json.loads raises MemoryError)."""
    big = tmp_path / "big.json"
    big.write_text("[1, 2, 3]")

    def out_of_memory(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(json, "loads", out_of_memory)
    with pytest.raises(FileFormatError, match=r"checkpoint .*big\.json' is corrupt or crafted .*too large"):
        read_json(big, what="checkpoint")


# -- state files --------------------------------------------------------------------------------

def _example_state():
    rng = np.random.default_rng(1)
    return {
        "kind": "Example",
        "f64": rng.standard_normal((3, 4)),
        "f32": rng.standard_normal(5).astype(np.float32),
        "int": np.array([-3, 7], dtype=np.int8),
        "uint": np.arange(4, dtype=np.uint16).reshape(2, 2),
        "bool": np.array([True, False, True]),
        "complex": np.array([1 + 2j, -0.5j]),
        "zero_d": np.array(2.5),
        "empty": np.zeros((0, 3)),
        "nan_array": np.array([np.nan, np.inf, -0.0]),
        "nested": {"list": [1, "two", None, True, {"deep": np.array([[1.5]])}], "tuple": (1, 2)},
        "scalars": {"nan": float("nan"), "inf": float("inf"), "ninf": -float("inf"), "np": np.float64(0.1),
                    "npint": np.int32(5), "npbool": np.bool_(False), "big": 2**70},
        "none": None,
    }


def _assert_same(a, b):
    if isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape
        assert a.tobytes() == b.tobytes()  # bit-identical, NaN payloads and signed zeros included
    elif isinstance(a, dict):
        assert set(a) == set(b)
        for k in a:
            _assert_same(a[k], b[k])
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, list) and len(a) == len(b)
        for x, y in zip(a, b):
            _assert_same(x, y)
    elif isinstance(a, float) and np.isnan(a):
        assert isinstance(b, float) and np.isnan(b)
    else:
        assert a == b and type(b) is type(a.item() if isinstance(a, np.generic) else a)


def test_state_round_trip_is_exact(tmp_path):
    state = _example_state()
    save_state(tmp_path / "s.npz", state)
    _assert_same(state, load_state(tmp_path / "s.npz"))
    assert _listing(tmp_path) == ["s.npz"]


def test_save_state_writes_exactly_the_given_path(tmp_path):
    save_state(tmp_path / "model.bin", {"a": 1})  # np.savez would append .npz to a file name
    assert _listing(tmp_path) == ["model.bin"]
    assert load_state(tmp_path / "model.bin") == {"a": 1}


@pytest.mark.parametrize("bad, match", [
    ({"a": np.array([object()], dtype=object)}, "dtype object"),
    ({"a": np.array(["x"])}, "dtype <U1"),
    ({"a": {1: 2}}, "keys must be str"),
    ({"a": {"__ndarray__": "a0"}}, "reserved key"),
    ({"a": [1, {2, 3}]}, r"state\['a'\]\[1\] is a set"),
    ({"a": np.datetime64("2020-01-01")}, "NumPy datetime64"),
])
def test_save_state_refuses_what_it_cannot_store_and_writes_nothing(tmp_path, bad, match):
    with pytest.raises(StateTypeError, match=match) as exc:
        save_state(tmp_path / "s.npz", bad)
    assert isinstance(exc.value, TypeError) and isinstance(exc.value, GeogaitError)
    assert _listing(tmp_path) == []


def test_a_pickle_renamed_npz_is_refused_without_running_it(tmp_path):
    payload = pickle.dumps(MakesMarker(tmp_path / "proof"))
    pickle.loads(payload)  # the payload really does run code when unpickled ...
    assert (tmp_path / "proof").is_dir()
    marker = tmp_path / "marker"
    crafted = tmp_path / "model.npz"
    crafted.write_bytes(pickle.dumps(MakesMarker(marker)))
    with pytest.raises(FileFormatError, match=r"model\.npz' is a pickle"):
        load_state(crafted)
    assert not marker.exists()  # ... but load_state never unpickles it


def _crafted_npz(path, members: dict, *, raw_members=None):
    """A zip holding ``members`` (name -> array, saved with pickle allowed) and ``raw_members`` bytes."""
    with zipfile.ZipFile(path, "w") as zf:
        for name, arr in members.items():
            buf = io.BytesIO()
            np.save(buf, arr, allow_pickle=True)
            zf.writestr(name + ".npy", buf.getvalue())
        for name, data in (raw_members or {}).items():
            zf.writestr(name, data)


def _header(state, **over):
    head = {"format": "geogait-state", "version": 1, "state": state, **over}
    return np.asarray(json.dumps(head))


def test_an_object_array_inside_a_valid_looking_state_file_is_refused_without_running_it(tmp_path):
    marker = tmp_path / "marker"
    evil = np.empty(1, dtype=object)
    evil[0] = MakesMarker(marker)
    crafted = tmp_path / "s.npz"
    _crafted_npz(crafted, {"__state__": _header({"kind": "X", "coef": {"__ndarray__": "a0"}}), "a0": evil})
    with pytest.raises(FileFormatError, match="s.npz"):
        load_state(crafted)
    assert not marker.exists()


def test_an_object_json_member_is_refused_without_running_it(tmp_path):
    marker = tmp_path / "marker"
    evil = np.empty((), dtype=object)
    evil[()] = MakesMarker(marker)
    crafted = tmp_path / "s.npz"
    _crafted_npz(crafted, {"__state__": evil})
    with pytest.raises(FileFormatError):
        load_state(crafted)
    assert not marker.exists()


@pytest.mark.parametrize("members, raw, match", [
    ({"__state__": _header({})}, {"evil.py": b"import os"}, "unexpected member 'evil.py'"),
    ({"__state__": _header({}), "a0": np.zeros(2)}, None, "unreferenced members"),
    ({"__state__": _header({"x": {"__ndarray__": "a1"}})}, None, "missing array member 'a1'"),
    ({"__state__": _header({"x": {"__ndarray__": "a0"}, "y": {"__ndarray__": "a0"}}), "a0": np.zeros(2)}, None,
     "twice"),
    ({"__state__": _header({"x": {"__ndarray__": 5}})}, None, "malformed array reference"),
    ({"__state__": _header({"x": {"__float__": "1e400"}})}, None, "malformed float"),
    ({"__state__": _header({}, format="other")}, None, "format tag"),
    ({"__state__": _header({}, version=99)}, None, "version 99"),
    ({"__state__": _header([])}, None, "not a dict"),
    ({"__state__": np.asarray('{"format": "geogait-state", "version": 1, "state": {"a": NaN}}')}, None,
     "invalid JSON"),
    ({"__state__": np.zeros(3)}, None, "malformed state member"),
    ({}, None, "missing JSON member"),
    ({"__state__": _header({"x": {"__ndarray__": "a0"}}), "a0": np.array(["text"])}, None, "dtype <U4"),
])
def test_crafted_state_files_are_refused(tmp_path, members, raw, match):
    crafted = tmp_path / "s.npz"
    _crafted_npz(crafted, members, raw_members=raw)
    with pytest.raises(FileFormatError, match=match):
        load_state(crafted)


def test_an_absurdly_nested_state_file_is_refused_naming_it(tmp_path):
    crafted = tmp_path / "s.npz"
    deep = '{"format": "geogait-state", "version": 1, "state": {"x": ' + "[" * DEEP + "]" * DEEP + "}}"
    _crafted_npz(crafted, {"__state__": np.asarray(deep)})
    with pytest.raises(FileFormatError, match=r"s\.npz' is corrupt or crafted .*nested too deeply"):
        load_state(crafted)


@pytest.mark.parametrize("keep", [0.3, 0.6, 0.95])
def test_a_truncated_state_file_is_refused_naming_it(tmp_path, keep):
    good = tmp_path / "good.npz"
    save_state(good, _example_state())
    data = good.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(FileFormatError, match=r"cut\.npz' is (corrupt|not)"):
        load_state(cut)


def test_non_zip_files_are_refused(tmp_path):
    (tmp_path / "e.npz").write_bytes(b"")
    with pytest.raises(FileFormatError, match="is empty"):
        load_state(tmp_path / "e.npz")
    np.save(tmp_path / "plain.npy", np.zeros(3))
    with pytest.raises(FileFormatError, match="not an .npz archive"):
        load_state(tmp_path / "plain.npy")


# -- validation helpers -------------------------------------------------------------------------

def test_state_array_checks_dtype_shape_and_finiteness():
    state = {"kind": "K", "a": np.ones((2, 3)), "i": np.array([1, 2], dtype=np.uint8), "n": np.array([np.nan])}
    out = state_array(state, "a", what="K.from_state", shape=(2, None))
    assert out.dtype == np.float64 and out is not state["a"]  # a fresh copy
    assert state_array(state, "i", what="w", kind="i").dtype == np.int64
    for kwargs, match in [(dict(key="a", ndim=1), "expected 1 dimensions"), (dict(key="a", shape=(3, 2)), "expected"),
                          (dict(key="i"), "dtype uint8"), (dict(key="n"), "NaN"), (dict(key="z"), "missing")]:
        with pytest.raises(FileFormatError, match=match):
            state_array(state, what="K.from_state", **kwargs)
    assert state_array(state, "z", what="w", optional=True) is None
    assert np.isnan(state_array(state, "n", what="w", finite=False)[0])


def test_state_value_and_check_kind():
    state = {"kind": "K", "n": 3, "b": True, "x": 2, "nan": float("nan"), "s": "up"}
    assert check_kind(state, "K") is state
    with pytest.raises(FileFormatError, match="kind 'K', not 'L'"):
        check_kind(state, "L")
    with pytest.raises(FileFormatError, match="expected a dict"):
        check_kind([1], "K")
    assert state_value(state, "n", int, what="w") == 3
    assert state_value(state, "x", float, what="w") == 2.0 and isinstance(state_value(state, "x", float, what="w"), float)
    with pytest.raises(FileFormatError, match="must be int"):
        state_value(state, "b", int, what="w")  # a bool is not an int
    with pytest.raises(FileFormatError, match="finite"):
        state_value(state, "nan", float, what="w")
    assert np.isnan(state_value(state, "nan", float, what="w", finite=False))
    with pytest.raises(FileFormatError, match="must be float"):
        state_value(state, "s", float, what="w")
    assert state_value(state, "missing", int, what="w", optional=True, default=7) == 7


# ---- the layout: one module per concept, fileio the one import point ----------------------------

#: Each concept module of the file layer and the public names it holds (issue 26, item 6).
CONCEPT_MODULES = {
    "fileformat": {"FileFormatError", "StateTypeError", "PICKLE_MAGIC", "ZIP_MAGIC", "NPY_MAGIC"},
    "atomic": {"atomic_path", "atomic_writer", "atomic_write"},
    "jsonio": {"to_jsonable", "write_json", "read_json"},
    "bounded": {"DEFAULT_MAX_READ_MB", "MAX_READ_ENV", "MAX_COMPRESSION_RATIO", "RATIO_CHECK_MIN_BYTES",
                "max_read_bytes", "check_archive", "check_npy", "check_numpy_file", "check_text_file"},
    "bounded_matlab": {"check_matlab"},
    "npzstore": {"STATE_FORMAT", "STATE_VERSION", "save_state", "load_state", "check_kind", "state_array",
                 "state_value"},
}


def test_fileio_re_exports_every_name_of_the_concept_modules_as_the_same_object():
    import importlib

    import geogait.data.fileio as fileio

    seen = set()
    for leaf, names in CONCEPT_MODULES.items():
        module = importlib.import_module(f"geogait.data.{leaf}")
        assert set(module.__all__) == names, leaf
        for name in names:
            assert getattr(fileio, name) is getattr(module, name), f"fileio.{name}"
        seen |= names
    assert set(fileio.__all__) == seen  # nothing lost in the split, nothing only in the facade


@pytest.mark.slow
def test_file_modules_import_only_errors_and_each_other_without_circles():
    import ast
    import graphlib
    import importlib

    graph = {}
    leaves = set(CONCEPT_MODULES) | {"fileio"}
    for leaf in leaves:
        source = importlib.util.find_spec(f"geogait.data.{leaf}").origin
        with open(source, encoding="utf-8") as fh:
            tree = ast.parse(fh.read())
        deps = {node.module for node in ast.walk(tree)  # function-level imports count too
                if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("geogait")}
        allowed = {"geogait.errors"} | {f"geogait.data.{x}" for x in leaves}
        assert deps <= allowed, (leaf, deps - allowed)
        graph[leaf] = {d.rpartition(".")[2] for d in deps if d.startswith("geogait.data.")}
    order = list(graphlib.TopologicalSorter(graph).static_order())  # raises CycleError on a circle
    assert order[-1] == "fileio"  # the facade imports every concept module, none imports it

