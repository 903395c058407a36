"""Digests of every thesis reproduction at quick size, to show a refactoring changed no number.

Runs each experiment of :data:`geogait.experiments.EXPERIMENTS` at ``size="quick"``
with a fixed seed, reads the JSON it writes (its figures and optimiser
histories), drops the wall-clock fields, and prints one SHA-256 per
experiment of the remaining numbers written with ``repr`` (so a change in the
last bit shows). Run it before and after a change and compare the JSON files::

    python benchmarks/experiment_digests.py --out before.json
    python benchmarks/experiment_digests.py --out after.json --compare before.json

Experiments whose optional extra is missing (MuJoCo) are recorded as skipped.

``--legacy-periodogram`` puts back the Phaser's hand-written Hann periodogram of
before issue 26 (``|rfft((z - mean) * hanning)|^2``) in place of
``scipy.signal.periodogram``: the two differ in the last bits, which the
seeded optimisers amplify, so the digests of a refactoring are compared with
the old formula and the periodogram's own effect is measured apart.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import sys
import tempfile
import time
from pathlib import Path

#: JSON keys that hold wall-clock measurements or machine facts, not results of the method.
CLOCK_KEYS = ("seconds", "time", "elapsed", "wall", "duration", "per_s", "machine", "cpu", "threads", "version")


#: Output folders (temporary directories) written into an experiment's JSON: replaced by ``<out>``.
OUT_DIR = re.compile(re.escape(tempfile.gettempdir()) + r"/[^/\"]+")


def _strip(value):
    """The JSON value without wall-clock keys or output folders; floats as their exact ``repr``."""
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in sorted(value.items())
                if not any(c in k.lower() for c in CLOCK_KEYS)}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return OUT_DIR.sub("<out>", value)
    return value


def _sha(payload) -> str:
    return hashlib.sha256(json.dumps(_strip(payload), sort_keys=True).encode()).hexdigest()


def digest(name: str, seed: int) -> dict:
    """Run experiment ``name`` at quick size and return its digest record."""
    from geogait.experiments import run_experiment

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        try:
            run_experiment(name, "quick", out_dir=tmp, seed=seed)
        except ImportError as exc:  # an optional extra is absent
            return {"skipped": str(exc)}
        seconds = time.perf_counter() - start
        written = sorted(Path(tmp).rglob("*.json"))
        payload = {p.name: _strip(json.loads(p.read_text())) for p in written}
    return {"sha256": _sha(payload), "files": sorted(payload),
            "seconds": round(seconds, 2), "numbers": payload}


def _legacy_periodogram(z):
    """The Phaser's periodogram before issue 26: ``|rfft((z - mean) * hanning)|^2``, unscaled."""
    import numpy as np

    window = np.hanning(z.shape[0])[:, None]
    return np.abs(np.fft.rfft((z - z.mean(axis=0)) * window, axis=0)) ** 2


def _use_legacy_periodogram() -> None:
    import geogait.phase.spectrum as spectrum

    spectrum._periodogram = _legacy_periodogram  # the Phaser's steps look the name up at call time


def main(argv=None) -> int:
    from geogait.experiments import EXPERIMENTS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benchmarks/results/experiment_digests.json")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", nargs="*", default=None, help="experiment names (default: all)")
    parser.add_argument("--compare", default=None, help="an earlier output to compare digests with")
    parser.add_argument("--legacy-periodogram", action="store_true",
                        help="the Phaser's periodogram of before issue 26 instead of scipy's")
    args = parser.parse_args(argv)
    if args.legacy_periodogram:
        _use_legacy_periodogram()
    names = args.only or list(EXPERIMENTS)
    records = {}
    for name in names:
        records[name] = digest(name, args.seed)
        rec = records[name]
        print(f"{name:16s} {rec.get('sha256', 'skipped: ' + rec.get('skipped', ''))[:64]} "
              f"{rec.get('seconds', '')}", flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"seed": args.seed, "experiments": records}, indent=1))
    if args.compare:
        before = json.loads(Path(args.compare).read_text())["experiments"]
        # digests recomputed from the stored numbers, so an older file's normalisation does not matter
        changed = [n for n in names if n in before and "numbers" in before[n]
                   and _sha(before[n]["numbers"]) != records[n]["sha256"]]
        print(f"{len(names) - len(changed)} of {len(names)} identical; changed: {changed or 'none'}")
        return 1 if changed else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
