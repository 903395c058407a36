"""Bounded reads (issue 25, item 1 and finding 1): decompression bombs and crafted sizes are refused, exit 2.

Each bomb is built small: either with the cap lowered through ``GEOGAIT_MAX_READ_MB`` (a few MB of
data, a few KB compressed), or as a real high-ratio bomb whose deflate stream repeats one
fully-flushed block of zeros (a few MB on disk declaring GiBs), refused with the default cap while
peak memory (tracemalloc) stays far below the declared size.
"""

from __future__ import annotations

import io
import json
import re
import struct
import tracemalloc
import zipfile
import zlib

import numpy as np
import pytest
import scipy.io

from geogait.cli.app import main
from geogait.errors import InputError
from geogait.data.fileio import (
    DEFAULT_MAX_READ_MB, MAX_COMPRESSION_RATIO, MAX_READ_ENV, FileFormatError, check_archive, check_matlab,
    check_npy, check_numpy_file, load_state, max_read_bytes, read_json, save_state,
)
from geogait.data.midline import MidlineError, read_modes, read_points
from geogait.data.trajectory import Trajectory, TrajectoryError

MiB = 2**20
GiB = 2**30


# ---- builders ----------------------------------------------------------------------------------

def npy_header(shape, descr="<f8") -> bytes:
    """The magic and version-1.0 header of an .npy array of ``shape`` (no data)."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False, "shape": tuple(shape)})
    return buf.getvalue()


def npy_bytes(array) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.asarray(array), allow_pickle=False)
    return buf.getvalue()


def deflate_zeros(prefix: bytes, n_zeros: int, wbits: int = -15) -> bytes:
    """A deflate (raw, or zlib with wbits=15) stream of ``prefix`` then ``n_zeros`` zero bytes, built cheaply.

    After a full flush the compressor starts afresh, so the compressed form of one MiB of zeros can be
    repeated: compressing only one MiB makes a stream that inflates to GiBs (the check sums in it are
    not those of the data: the stream is never inflated to its end).
    """
    c = zlib.compressobj(9, zlib.DEFLATED, wbits)
    head = c.compress(prefix) + c.flush(zlib.Z_FULL_FLUSH)
    k, rest = divmod(n_zeros, MiB)
    block = c.compress(bytes(MiB)) + c.flush(zlib.Z_FULL_FLUSH) if k else b""
    return head + block * k + c.compress(bytes(rest)) + c.flush()


def write_zip(path, members) -> None:
    """A zip of ``members``: (name, data) stored deflated, or (name, deflated, uncompressed size)."""
    local, central, offset = [], [], 0
    for member in members:
        if len(member) == 2:
            name, data = member
            c = zlib.compressobj(6, zlib.DEFLATED, -15)
            comp, size, crc = c.compress(data) + c.flush(), len(data), zlib.crc32(data)
        else:
            (name, comp, size), crc = member, 0
        raw = name.encode()
        fields = struct.pack("<HHHHHIIIHH", 20, 0, 8, 0, 0x21, crc, len(comp), size, len(raw), 0)
        local.append(b"PK\x03\x04" + fields + raw + comp)
        central.append(b"PK\x01\x02" + struct.pack("<H", 20) + fields + struct.pack("<HHHII", 0, 0, 0, 0, offset) + raw)
        offset += len(local[-1])
    cd = b"".join(central)
    end = b"PK\x05\x06" + struct.pack("<HHHHIIH", 0, 0, len(members), len(members), len(cd), offset, 0)
    with open(path, "wb") as fh:
        fh.write(b"".join(local) + cd + end)


def npz_bomb(path, name: str, shape, others=()) -> int:
    """An npz whose member ``name`` declares zeros of ``shape`` (float64) and really inflates to them."""
    header = npy_header(shape)
    n = int(np.prod(shape)) * 8
    write_zip(path, [*others, (name, deflate_zeros(header, n), len(header) + n)])
    return n


def mat_v5_header() -> bytes:
    return b"MATLAB 5.0 MAT-file, geogait test".ljust(116, b" ") + bytes(8) + struct.pack("<H", 0x0100) + b"IM"


def mi(mdtype: int, data: bytes) -> bytes:
    """One MATLAB v5 data element: tag, data, padding to 8 bytes."""
    return struct.pack("<II", mdtype, len(data)) + data + bytes(-len(data) % 8)


def mat_matrix_head(name: str, dims, data_bytes: int, cls: int = 6, data_type: int = 9) -> bytes:
    """The miMATRIX tag, flags, dims, name and real-part tag of a numeric array whose data follow."""
    body = (mi(6, struct.pack("<II", cls, 0)) + mi(5, struct.pack(f"<{len(dims)}i", *dims)) + mi(1, name.encode())
            + struct.pack("<II", data_type, data_bytes))
    return struct.pack("<II", 14, len(body) + data_bytes + (-data_bytes % 8)) + body


def trial(n: int = 400) -> Trajectory:
    t = np.arange(n) * 0.01
    phase = 2 * np.pi * t
    g = np.stack([0.01 * t, np.zeros(n), np.zeros(n)], axis=1)
    return Trajectory(t=t, r=np.stack([0.5 * np.sin(phase), 0.5 * np.cos(phase)], axis=1), g=g)


@pytest.fixture
def low_cap(monkeypatch):
    """The cap lowered to 1 MiB, so that a bomb of a few MB is one."""
    monkeypatch.setenv(MAX_READ_ENV, "1")
    return MiB


def peak_memory(fn, *args, **kwargs):
    """``(exception raised by fn, peak traced memory in bytes)``."""
    tracemalloc.start()
    try:
        fn(*args, **kwargs)
    except Exception as exc:  # noqa: BLE001 - returned for the test to check
        raised = exc
    else:
        raised = None
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return raised, peak


# ---- the cap and its variable --------------------------------------------------------------------

def test_the_cap_defaults_to_256_mib_and_the_variable_sets_it(monkeypatch):
    monkeypatch.delenv(MAX_READ_ENV, raising=False)
    assert max_read_bytes() == DEFAULT_MAX_READ_MB * MiB == 256 * MiB
    monkeypatch.setenv(MAX_READ_ENV, " 1024 ")
    assert max_read_bytes() == GiB
    monkeypatch.setenv(MAX_READ_ENV, "0.5")
    assert max_read_bytes() == MiB // 2


@pytest.mark.parametrize("value", ["", "lots", "-5", "0", "nan", "inf", "1e400", "64MB"])
def test_a_malformed_cap_is_an_input_error_naming_the_variable(monkeypatch, tmp_path, value, capsys):
    monkeypatch.setenv(MAX_READ_ENV, value)
    with pytest.raises(InputError, match=MAX_READ_ENV):
        max_read_bytes()
    path = tmp_path / "trial.npz"
    trial().save_npz(path)
    with pytest.raises(InputError, match=MAX_READ_ENV):
        Trajectory.load_npz(path)
    assert main(["fit", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert MAX_READ_ENV in capsys.readouterr().err


# ---- midlines ----------------------------------------------------------------------------------

def test_npz_midline_points_bomb_is_refused_and_loads_with_a_raised_cap(tmp_path, monkeypatch, low_cap):
    path = tmp_path / "points.npz"
    np.savez_compressed(path, points=np.zeros((12000, 30, 2)))  # 5.5 MiB of data, a few KiB on disk
    assert path.stat().st_size < 100_000
    with pytest.raises(MidlineError, match=r"'points\.npy'.*5\.5 MiB.*1\.0 MiB.*GEOGAIT_MAX_READ_MB") as exc:
        read_points(path)
    assert str(path) in str(exc.value)
    monkeypatch.setenv(MAX_READ_ENV, "8")  # the documented way to read a genuine large file
    assert read_points(path).points.shape == (12000, 30, 2)


def test_npz_midline_time_bomb_is_refused(tmp_path, low_cap):
    path = tmp_path / "points.npz"
    pts = np.random.default_rng(0).normal(size=(50, 5, 2))
    np.savez_compressed(path, points=pts, t=np.zeros(700_000))
    with pytest.raises(MidlineError, match=r"'t\.npy'.*read limit"):
        read_points(path)
    np.savez_compressed(path, points=pts, t=np.arange(50) * 0.1)  # the same file, honest, still loads
    rec = read_points(path)
    np.testing.assert_array_equal(rec.points, pts)
    np.testing.assert_array_equal(rec.t, np.arange(50) * 0.1)


def test_a_real_npz_bomb_is_refused_with_the_default_cap_without_inflating_it(tmp_path, monkeypatch):
    monkeypatch.delenv(MAX_READ_ENV, raising=False)
    path = tmp_path / "bomb.npz"
    declared = npz_bomb(path, "points.npy", (2**21, 64, 2))  # 2 GiB of zeros in about 2 MB
    assert path.stat().st_size < declared / 500
    raised, peak = peak_memory(read_points, path)
    assert isinstance(raised, MidlineError) and "2.0 GiB" in str(raised) and "256.0 MiB" in str(raised)
    assert peak < 32 * MiB, peak


def test_a_member_expanding_beyond_the_ratio_is_refused(tmp_path, monkeypatch):
    monkeypatch.delenv(MAX_READ_ENV, raising=False)
    path = tmp_path / "ratio.npz"
    npz_bomb(path, "points.npy", (2**18, 32, 2))  # 128 MiB, under the cap, from about 130 KB: ~1000:1
    with pytest.raises(FileFormatError, match=f"ratio above {MAX_COMPRESSION_RATIO}:1"):
        check_archive(path)
    with pytest.raises(MidlineError, match="ratio above"):
        read_points(path)


def test_npy_midline_bomb_and_a_declared_1e12_elements_are_refused(tmp_path, low_cap):
    path = tmp_path / "points.npy"
    np.save(path, np.zeros((9000, 40, 2)))  # an honest 5.5 MiB .npy: over the lowered cap
    with pytest.raises(MidlineError, match="read limit"):
        read_points(path)
    huge = tmp_path / "huge.npy"
    huge.write_bytes(npy_header((10**12,)) + bytes(64))
    with pytest.raises(MidlineError, match="7.3 TiB"):
        read_points(huge)
    with pytest.raises(FileFormatError, match="holds only 64 bytes"):
        check_npy(huge, limit=10**14)  # within a cap, the header still may not promise more than the file holds


def test_npz_member_declaring_1e12_elements_is_exit_2_not_unable_to_allocate(tmp_path, capsys):
    path = tmp_path / "points.npz"
    write_zip(path, [("points.npy", npy_header((10**12 // 2, 1, 2)) + bytes(64))])
    with pytest.raises(MidlineError, match="7.3 TiB"):
        read_points(path)
    assert main(["fit", str(path), "--midline", "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "read limit" in err and "Unable to allocate" not in err and "Traceback" not in err
    # within the cap, a header declaring more than its member holds is refused before numpy allocates
    write_zip(path, [("points.npy", npy_header((1000, 10, 2)) + bytes(64))])
    with pytest.raises(FileFormatError, match=r"shape \(1000, 10, 2\).*holds only 64 bytes"):
        check_archive(path)


def mat_bomb(path, n_zeros: int, dims, trailing: int = 0) -> None:
    """A v5 .mat file whose one compressed variable 'points' (double, ``dims``) inflates to n_zeros of data."""
    head = mat_matrix_head("points", dims, n_zeros)
    stream = deflate_zeros(head, n_zeros + trailing, wbits=15)
    with open(path, "wb") as fh:
        fh.write(mat_v5_header() + struct.pack("<II", 15, len(stream)) + stream)


def test_a_real_matlab_bomb_is_refused_with_bounded_memory(tmp_path, monkeypatch):
    monkeypatch.delenv(MAX_READ_ENV, raising=False)
    path = tmp_path / "bomb.mat"
    mat_bomb(path, 2**31 - 2**20, (49, (2**31 - 2**20) // 8 // 49))  # ~2 GiB of doubles in ~2 MB
    raised, peak = peak_memory(read_points, path)
    assert isinstance(raised, MidlineError), raised
    assert "read limit of 256.0 MiB" in str(raised) and MAX_READ_ENV in str(raised)
    assert peak < 32 * MiB, peak


def test_a_matlab_stream_inflating_past_what_it_declares_stops_at_the_cap(tmp_path, monkeypatch):
    """A small declared matrix followed by a GiB of zeros in the same stream: the inflating is counted."""
    monkeypatch.setenv(MAX_READ_ENV, "16")
    path = tmp_path / "long.mat"
    mat_bomb(path, 49 * 8 * 10, (49, 10), trailing=GiB)
    raised, peak = peak_memory(check_matlab, path)
    assert isinstance(raised, FileFormatError), raised
    assert re.search(r"variable number 1 .* decompresses to at least 1[67]\.\d MiB .* read limit of 16\.0 MiB",
                     str(raised)), raised
    assert peak < 8 * MiB, peak


def test_matlab_midline_over_the_lowered_cap_is_refused_and_loads_when_raised(tmp_path, monkeypatch, low_cap):
    path = tmp_path / "worm.mat"
    rng = np.random.default_rng(1)
    x, y = rng.normal(size=(49, 2000)), rng.normal(size=(49, 2000))  # 2 x 0.75 MiB of doubles
    scipy.io.savemat(path, {"skeleton": {"x": x, "y": y}}, do_compression=True)
    with pytest.raises(MidlineError, match="read limit of 1.0 MiB"):
        read_points(path)
    monkeypatch.setenv(MAX_READ_ENV, "4")
    rec = read_points(path)
    np.testing.assert_array_equal(rec.points[..., 0], x.T)
    np.testing.assert_array_equal(rec.points[..., 1], y.T)


def test_a_struct_array_of_a_hundred_million_elements_in_a_tiny_file_is_refused(tmp_path):
    """scipy would build one Python object per element (about 50 GB) from these 200 bytes."""
    body = (mi(6, struct.pack("<II", 2, 0)) + mi(5, struct.pack("<2i", 1, 10**8)) + mi(1, b"s")
            + mi(5, struct.pack("<i", 32)) + mi(1, b""))
    path = tmp_path / "structs.mat"
    path.write_bytes(mat_v5_header() + struct.pack("<II", 14, len(body)) + body)
    assert path.stat().st_size < 300
    with pytest.raises(MidlineError, match=r"dimensions \(1, 100000000\).*read limit"):
        read_points(path)


def test_matlab_elements_that_do_not_fit_are_refused(tmp_path):
    path = tmp_path / "short.mat"
    head = mat_matrix_head("points", (49, 1000), 49 * 1000 * 8)
    path.write_bytes(mat_v5_header() + head + bytes(100))  # declares 392 KB, holds 100 bytes
    with pytest.raises(MidlineError, match="declares .* bytes but the file has only"):
        read_points(path)
    inner = tmp_path / "inner.mat"  # a real part declaring more than its matrix holds
    head = bytearray(mat_matrix_head("points", (49, 10), 49 * 10 * 8))
    head[-4:] = struct.pack("<I", 10**9)
    inner.write_bytes(mat_v5_header() + bytes(head) + bytes(49 * 80))
    with pytest.raises(MidlineError, match="element of 1,000,000,000 bytes inside a matrix"):
        read_points(inner)
    text = tmp_path / "text.mat"  # a character array of 10^6 characters holding none: scipy would make them all
    body = mi(6, struct.pack("<II", 4, 0)) + mi(5, struct.pack("<2i", 1, 10**6)) + mi(1, b"s") + mi(4, b"")
    text.write_bytes(mat_v5_header() + mi(14, body))
    with pytest.raises(MidlineError, match="0 bytes of text in an array whose dimensions declare 1,000,000"):
        read_points(text)
    v4 = tmp_path / "v4.mat"  # MATLAB v4: 1e5 x 1e5 doubles declared, 16 bytes held
    v4.write_bytes(struct.pack("<5i", 0, 10**5, 10**5, 0, 2) + b"a\x00" + bytes(16))
    with pytest.raises(MidlineError, match="100,000 x 100,000 values"):
        read_points(v4, variable="a")


def test_a_complex_flag_without_an_imaginary_part_is_refused_before_scipy_reads_past_the_array(tmp_path):
    """scipy.io.loadmat (1.17) crashes the interpreter (SIGSEGV) on this one-bit change of a saved file."""
    path = tmp_path / "worm.mat"
    rng = np.random.default_rng(3)
    scipy.io.savemat(path, {"skeleton": {"x": rng.normal(size=(9, 60)), "y": rng.normal(size=(9, 60))}})
    read_points(path)  # the file as saved reads
    data = bytearray(path.read_bytes())
    at = data.find(struct.pack("<III", 6, 8, 6))  # the array flags of the first double array: skeleton.x
    assert at > 128
    data[at + 9] |= 0x08  # its complex bit: the imaginary part it now promises is not there
    path.write_bytes(bytes(data))
    with pytest.raises(MidlineError, match="complex array with 4 of its 5 parts"):
        read_points(path)


def test_a_data_element_of_an_unknown_type_is_refused_before_scipy_reads_it(tmp_path):
    """A real part of type 0 (no MATLAB type) also crashes scipy.io.loadmat 1.17 (SIGSEGV)."""
    path = tmp_path / "points.mat"
    path.write_bytes(mat_v5_header() + mat_matrix_head("points", (3, 4, 2), 24 * 8, data_type=0) + bytes(24 * 8))
    with pytest.raises(MidlineError, match="data element of type 0"):
        read_points(path)
    path.write_bytes(mat_v5_header() + mat_matrix_head("points", (3, 4, 2), 24 * 8) + np.arange(24.0).tobytes())
    assert read_points(path).points.shape == (3, 4, 2)  # the same array with its type (miDOUBLE) reads
    cell = mi(14, mi(6, struct.pack("<II", 6, 0)) + mi(5, struct.pack("<2i", 1, 1)) + mi(1, b"") + mi(9, bytes(8)))
    body = mi(6, struct.pack("<II", 14, 0)) + mi(5, struct.pack("<2i", 1, 1)) + mi(1, b"points") + cell
    path.write_bytes(mat_v5_header() + mi(14, body))  # an int64 array whose data is a matrix: crashes scipy too
    with pytest.raises(MidlineError, match="matrix where its data should be"):
        read_points(path)


def test_modes_files_are_bounded_in_every_format(tmp_path, low_cap):
    big = np.zeros((7, 100_000))  # 5.3 MiB
    for name, write in (("modes.npz", lambda p: np.savez_compressed(p, E=big)), ("modes.npy", lambda p: np.save(p, big)),
                        ("modes.mat", lambda p: scipy.io.savemat(p, {"E": big}, do_compression=True)),
                        ("modes.csv", lambda p: p.write_text("0," * 600_000 + "0\n"))):
        path = tmp_path / name
        write(path)
        with pytest.raises(MidlineError, match="read limit"):
            read_modes(path)
    small = tmp_path / "small.npz"
    E = np.random.default_rng(2).normal(size=(4, 12))
    np.savez_compressed(small, eigenWorms=E)
    np.testing.assert_array_equal(read_modes(small), E)


def test_a_csv_larger_than_the_cap_is_refused_before_it_is_read(tmp_path, monkeypatch):
    monkeypatch.setenv(MAX_READ_ENV, "0.01")  # 10 KiB
    path = tmp_path / "trial.csv"
    lines = ["t,x,y,theta,r0"] + [f"{k * 0.01:.2f},0,0,0,{np.sin(k / 10):.6f}" for k in range(1000)]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(TrajectoryError, match="the file holds .* read limit of 10.2 KiB"):
        Trajectory.from_csv(path)
    monkeypatch.setenv(MAX_READ_ENV, "1")
    assert Trajectory.from_csv(path).t.size == 1000


def test_a_json_file_larger_than_the_cap_is_refused(tmp_path, monkeypatch):
    path = tmp_path / "goal.json"
    path.write_text(json.dumps({"goals": [[0.1, 0.2, 0.3]] * 2000}))
    monkeypatch.setenv(MAX_READ_ENV, "0.01")
    with pytest.raises(FileFormatError, match="goal file .*read limit"):
        read_json(path, what="goal file")
    monkeypatch.delenv(MAX_READ_ENV)
    assert len(read_json(path)["goals"]) == 2000


# ---- trials, model files, checkpoints ------------------------------------------------------------

def trial_bomb(path, tmp_path, member="r", rows=400_000) -> None:
    """A trial .npz as save_npz writes it, with one member replaced by compressed zeros (6 MiB)."""
    honest = tmp_path / "honest.npz"
    trial().save_npz(honest)
    with zipfile.ZipFile(honest) as zf:
        members = [(name, zf.read(name)) for name in zf.namelist() if name != f"{member}.npy"]
    write_zip(path, [*members, (f"{member}.npy", npy_bytes(np.zeros((rows, 2))))])


@pytest.mark.parametrize("member", ["t", "r", "g"])
def test_trial_npz_bomb_is_refused_by_load_npz(tmp_path, low_cap, member):
    path = tmp_path / "trial.npz"
    trial_bomb(path, tmp_path, member)
    assert path.stat().st_size < 200_000
    with pytest.raises(TrajectoryError, match=rf"Trajectory.load_npz.*'{member}\.npy'.*read limit"):
        Trajectory.load_npz(path)


def test_trial_files_still_round_trip_bit_for_bit_under_a_low_cap(tmp_path, low_cap):
    tr = trial()
    tr = Trajectory(t=tr.t, r=tr.r, g=tr.g, cost_rate=np.full(tr.t.size, 2.0), commanded=tr.r + 0.01)
    tr.save_npz(tmp_path / "trial.npz")
    back = Trajectory.load_npz(tmp_path / "trial.npz")
    for key in ("t", "r", "g", "cost_rate", "commanded"):
        np.testing.assert_array_equal(getattr(back, key), getattr(tr, key))
    assert check_numpy_file(tmp_path / "trial.npz") >= tr.t.size * 8 * 8  # t, r (2), g (3), cost, commanded (2)


def test_fit_refuses_a_trial_bomb_with_exit_2(tmp_path, low_cap, capsys):
    path = tmp_path / "trial.npz"
    trial_bomb(path, tmp_path, "r")
    assert main(["fit", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "'r.npy'" in err and MAX_READ_ENV in err and "Traceback" not in err


def test_fit_refuses_a_trial_declaring_1e12_samples_with_exit_2(tmp_path, capsys):
    path = tmp_path / "trial.npz"
    honest = tmp_path / "honest.npz"
    trial().save_npz(honest)
    with zipfile.ZipFile(honest) as zf:
        members = [(n, zf.read(n)) for n in zf.namelist() if n != "t.npy"]
    write_zip(path, [*members, ("t.npy", npy_header((10**12,)) + bytes(800))])
    assert main(["fit", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "7.3 TiB" in err and "Unable to allocate" not in err


def with_method(data: bytes, method: int) -> bytes:
    """A zip whose every member claims the compression ``method`` (in its local and central headers)."""
    out = bytearray(data)
    for sig, at in ((b"PK\x03\x04", 8), (b"PK\x01\x02", 10)):
        k = out.find(sig)
        while k >= 0:
            out[k + at:k + at + 2] = struct.pack("<H", method)
            k = out.find(sig, k + 4)
    return bytes(out)


def test_unsupported_or_corrupt_compression_is_a_clear_refusal_not_a_traceback(tmp_path):
    """NotImplementedError (an unknown zip method) and zlib.error (a corrupt stream) escaped some readers."""
    tr = tmp_path / "trial.npz"
    trial().save_npz(tr)
    tr.write_bytes(with_method(tr.read_bytes(), 99))
    with pytest.raises(TrajectoryError, match="cannot be read"):
        Trajectory.load_npz(tr)
    pts = tmp_path / "points.npz"
    np.savez(pts, points=np.random.default_rng(4).normal(size=(20, 5, 2)))
    pts.write_bytes(with_method(pts.read_bytes(), 99))
    with pytest.raises(MidlineError, match="cannot be read"):
        read_points(pts)
    trial().save_npz(tmp_path / "v.npz")  # a zip version no reader knows
    versioned = bytearray((tmp_path / "v.npz").read_bytes())
    at = versioned.find(b"PK\x01\x02")
    versioned[at + 6:at + 8] = struct.pack("<H", 255)
    (tmp_path / "v.npz").write_bytes(bytes(versioned))
    with pytest.raises(TrajectoryError, match="not an .npz archive"):
        Trajectory.load_npz(tmp_path / "v.npz")
    save_state(tmp_path / "vs.npz", {"kind": "x"})
    versioned = bytearray((tmp_path / "vs.npz").read_bytes())
    at = versioned.find(b"PK\x01\x02")
    versioned[at + 6:at + 8] = struct.pack("<H", 255)
    (tmp_path / "vs.npz").write_bytes(bytes(versioned))
    with pytest.raises(FileFormatError, match="corrupt"):
        load_state(tmp_path / "vs.npz")
    state = tmp_path / "state.npz"
    save_state(state, {"kind": "x", "a": np.random.default_rng(5).normal(size=400)})
    with zipfile.ZipFile(state) as zf:
        members = [(n, zf.read(n)) for n in zf.namelist()]
    deflated = zlib.compressobj(6, zlib.DEFLATED, -15)
    bad = bytearray(deflated.compress(members[1][1]) + deflated.flush())
    bad[len(bad) // 2] ^= 0xFF  # a corrupt deflate stream
    write_zip(state, [members[0], (members[1][0], bytes(bad), len(members[1][1]))])
    with pytest.raises(FileFormatError, match="corrupt"):
        load_state(state)
    write_zip(pts, [("points.npy", bytes(bad), len(members[1][1]))])
    with pytest.raises(MidlineError, match="cannot be read"):
        read_points(pts)


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    from geogait.models.modelfile import save_models
    from geogait.models.fitting import fit_models
    from geogait.systems import PurcellSwimmer, purcell_x_extremal_gait, simulate_gait

    traj = simulate_gait(PurcellSwimmer(3), purcell_x_extremal_gait(), 8, np.random.default_rng(0)).trajectory()
    path = tmp_path_factory.mktemp("model") / "model.npz"
    save_models(fit_models(traj), path)
    return path


def test_geometry_refuses_a_model_file_bomb_with_exit_2(tmp_path, model_file, monkeypatch, capsys):
    with zipfile.ZipFile(model_file) as zf:
        members = [(n, zf.read(n)) for n in zf.namelist()]
    name, data = max(members[1:], key=lambda m: len(m[1]))  # the largest array member, replaced by 2 GiB
    declared = (2 * GiB - len(npy_header((2**28,)))) // 8
    header = npy_header((declared,))
    path = tmp_path / "model.npz"
    write_zip(path, [m for m in members if m[0] != name] + [(name, deflate_zeros(header, declared * 8),
                                                            len(header) + declared * 8)])
    monkeypatch.delenv(MAX_READ_ENV, raising=False)
    assert main(["geometry", str(path), "--out", str(tmp_path / "geo"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"'{name}'" in err and "2.0 GiB" in err and MAX_READ_ENV in err
    with pytest.raises(FileFormatError, match="model file"):
        from geogait.models.modelfile import load_models

        load_models(path)


def test_model_and_state_files_load_under_a_low_cap(tmp_path, model_file, monkeypatch):
    from geogait.models.modelfile import load_models

    monkeypatch.setenv(MAX_READ_ENV, "1")
    assert load_models(model_file).connection is not None
    state = {"kind": "x", "a": np.arange(12.0).reshape(3, 4), "flags": np.zeros(50, dtype=bool), "n": 3}
    save_state(tmp_path / "s.npz", state)
    back = load_state(tmp_path / "s.npz")
    np.testing.assert_array_equal(back["a"], state["a"])
    np.testing.assert_array_equal(back["flags"], state["flags"])
    big = {"kind": "x", "a": np.zeros(200_000)}  # 1.5 MiB: over the lowered cap
    save_state(tmp_path / "big.npz", big)
    with pytest.raises(FileFormatError, match=r"state file .*'a0\.npy'.*read limit of 1\.0 MiB"):
        load_state(tmp_path / "big.npz")


@pytest.mark.slow
def test_optimize_resume_refuses_a_checkpoint_trial_bomb_with_exit_2(tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    common = ["optimize", "--cycles", "8", "--seed", "1", "--quiet", "--bumps", "2", "--out", str(out)]
    assert main(common + ["--iterations", "1"]) == 0
    (saved,) = (out / "checkpoint.json.trials").glob("*.npz")
    with zipfile.ZipFile(saved) as zf:
        members = [(n, zf.read(n)) for n in zf.namelist() if n != "r.npy"]
        r = np.load(saved)["r"]
    header = npy_header((r.shape[0] * 10**5, r.shape[1]))
    n = r.shape[0] * 10**5 * r.shape[1] * 8  # about 1.6 GB of zeros in a trial of a few MB
    write_zip(saved, [*members, ("r.npy", deflate_zeros(header, n), len(header) + n)])
    monkeypatch.delenv(MAX_READ_ENV, raising=False)
    assert main(common + ["--iterations", "2", "--resume"]) == 2
    err = capsys.readouterr().err
    assert saved.name in err and "'r.npy'" in err and MAX_READ_ENV in err
