"""Fuzzing the inputs of issue 25 (item 6): midlines, model files, libraries and goals, checkpoints.

A few fixed seeds per surface of ``benchmarks/fuzz_inputs.py`` (mutations in tests/input_mutations.py),
each case in its own forked process: no traceback, hang, crash, "internal error", non-finite output or
peak memory over 1 GiB, and an exit code in 0/1/2; every decompression bomb and crafted size is refused
with exit 2 without the memory it declares.
"""

import json

import numpy as np
import pytest

from input_mutations import (PEAK_MEMORY_LIMIT, SURFACES, build_case, prepare, run_isolated, violations,
                             write_mat_bomb, write_mat_huge_dims, write_npz)

#: Seeds run per surface (fixed: a failure names its replay, ``--replay SURFACE:SEED``).
SEEDS = (0, 1, 2)
#: Seconds before a case counts as a hang (a resumed optimisation takes a few seconds on an idle core).
TIMEOUT = 120.0

#: Forced bomb and crafted-size cases (seed 0 of the npz bomb bursts the `t` member, seed 2 `points`).
BOMBS = [
    ("midline", ["npz", "bomb"], 0), ("midline", ["npz", "bomb"], 2), ("midline", ["mat", "bomb"], 0),
    ("midline", ["npy", "huge_header"], 0), ("midline", ["npz", "huge_header"], 1),
    ("midline", ["mat", "huge_header"], 0),
    ("model", ["bomb_member"], 0), ("model", ["bomb_json"], 0), ("model", ["huge_header_member"], 0),
    ("checkpoint", ["trial_bomb"], 0), ("checkpoint", ["trial_bomb"], 1), ("checkpoint", ["trial_huge_header"], 0),
]


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return prepare(tmp_path_factory.mktemp("fuzz-inputs"), SURFACES)


def _context(rec):
    keys = ("surface", "seed", "mutations", "expect", "exits", "escaped", "nonfinite", "peak_rss_mb", "stderr")
    return {k: rec.get(k) for k in keys}


@pytest.mark.fuzz
@pytest.mark.slow
@pytest.mark.parametrize("surface", SURFACES)
def test_fixed_seeds_end_cleanly(base, surface):
    for seed in SEEDS:
        rec = run_isolated(surface, seed, base, timeout=TIMEOUT)
        assert not violations(rec), (violations(rec), _context(rec))  # incl. exit 2 for an input fault


@pytest.mark.slow
@pytest.mark.parametrize("surface, mutations, seed", BOMBS)
def test_bombs_and_crafted_sizes_are_refused_within_the_memory_target(base, surface, mutations, seed):
    rec = run_isolated(surface, seed, base, timeout=TIMEOUT, mutations=mutations)
    assert rec["expect"] == "fault", _context(rec)
    assert rec["exits"] == [2], _context(rec)
    assert not violations(rec), _context(rec)
    assert rec["peak_rss_mb"] * 2**20 < PEAK_MEMORY_LIMIT, _context(rec)


@pytest.mark.slow
def test_a_case_is_rebuilt_from_its_seed(base, tmp_path):
    """Replays need determinism: the same surface and seed write the same files and command lines."""
    for surface, seed in [(s, k) for s in ("midline", "model", "coverage", "checkpoint") for k in (7, 8, 9)]:
        cases = []
        for run in ("a", "b"):
            d = tmp_path / f"{surface}{seed}-{run}"
            d.mkdir()
            case = build_case(surface, base, seed, d)
            files = {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}
            cases.append((case.mutations, case.expect, [[a.replace(str(d), "") for a in argv] for argv in case.argv],
                          files))
        assert cases[0][:3] == cases[1][:3]
        assert cases[0][3].keys() == cases[1][3].keys() and cases[0][3]
        for name, data in cases[0][3].items():
            skip = 116 if name.endswith(".mat") else 0  # scipy's text header holds the time of writing
            assert data[skip:] == cases[1][3][name][skip:], (surface, seed, name)


def test_violations_flag_each_criterion():
    clean = {"exit": 2, "exits": [2], "escaped": None, "traceback": False, "internal": False, "nonfinite": [],
             "memory_error": False, "peak_rss_mb": 150.0, "expect": "fault"}
    assert violations(clean) == []
    assert violations({**clean, "exits": [0], "exit": 0}) == ["exit code"]  # an input fault accepted
    assert violations({**clean, "exits": [1], "exit": 1, "expect": "may"}) == []
    assert violations({**clean, "exits": [2, 3], "exit": 3, "expect": "may"}) == ["exit code"]
    assert violations({**clean, "peak_rss_mb": 1100.0}) == ["memory"]
    assert violations({**clean, "memory_error": True}) == ["memory"]
    assert violations({**clean, "escaped": "hang", "exit": None, "exits": []}) == ["hang"]
    assert violations({**clean, "escaped": "ValueError: x", "exit": None, "exits": []}) == ["traceback"]
    assert violations({**clean, "internal": True, "exits": [1], "exit": 1, "expect": "may"}) == ["internal error"]
    assert violations({**clean, "exits": [0], "exit": 0, "expect": "may", "nonfinite": ["fit.json:gamma"]}) \
        == ["non-finite output"]
    assert violations({**clean, "signal": 9}) == ["crash"]


def test_bomb_writers_declare_what_they_hold(tmp_path):
    """The crafted files are what they claim: a small npz bomb expands to its declared zeros, the MATLAB
    writers give files scipy reads as the declared variable (small sizes here)."""
    import scipy.io

    write_npz(tmp_path / "b.npz", {"t": np.arange(3.0)}, bomb=("points", (50, 4, 2)))
    with np.load(tmp_path / "b.npz") as z:
        assert z["points"].shape == (50, 4, 2) and not z["points"].any() and z["t"].tolist() == [0, 1, 2]
    write_mat_bomb(tmp_path / "b.mat", "points", (6, 4, 2))
    assert scipy.io.loadmat(tmp_path / "b.mat")["points"].shape == (6, 4, 2)
    write_mat_huge_dims(tmp_path / "h.mat", "points", (3, 4), data=np.arange(12.0).tobytes())
    assert scipy.io.loadmat(tmp_path / "h.mat")["points"].shape == (3, 4)
    assert json.loads(json.dumps(violations({"harness": "KeyError"}))) == ["harness"]
