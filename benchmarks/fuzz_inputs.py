"""Fuzz run over the inputs of issue 25: midlines, model files, libraries and goals, checkpoints (and trial CSVs).

Run: ``python benchmarks/fuzz_inputs.py [--cases 250] [--csv-cases 1000] [--jobs 2] [--timeout 120]
[--seed 0] [--surfaces midline,model,coverage,checkpoint,csv]``; replay one case with
``--replay SURFACE:SEED`` (prints its whole record; ``--keep`` leaves its files in a temporary folder).

The mutations are in ``tests/input_mutations.py`` (the trial-CSV ones in ``tests/csv_mutations.py``, with
the seeds ``benchmarks/fuzz_cli.py`` would use for the same ``--seed``). Every case runs in its own forked
process (peak resident memory per case from ``os.wait4``; an address-space cap so that a decompression
bomb cannot exhaust the machine), the CLI in-process, SIGALRM after ``--timeout`` seconds (a hang) and a
hard kill 30 s later. A case breaks the criteria of issue 25 by a traceback, an "internal error", a hang,
a crash, an exit code other than 2 for an input fault (or outside 0/1/2 for data that may fit),
non-finite numbers in an output JSON/CSV, or a peak memory of 1 GiB or more (or an allocation failure).
Prints a table per surface and the distinct failure kinds with one replay seed each, and writes counts
and the failing cases (seed, mutations, exit, the end of stderr) to ``benchmarks/results/fuzz_inputs.json``.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # one core per case
    os.environ.setdefault(_var, "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import argparse  # noqa: E402
import collections  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import save  # noqa: E402
from input_mutations import (DEFAULT_MEMORY_CAP, SURFACES, IsolatedCase, build_case, prepare,  # noqa: E402
                             run_case, violations)

COMMAND = "python benchmarks/fuzz_inputs.py"
#: Failing cases kept in the JSON (the counts cover all of them).
MAX_KEPT = 100


def case_seeds(surface: str, n: int, seed: int) -> list[int]:
    """The case seeds of ``surface``: for ``csv`` those of ``benchmarks/fuzz_cli.py`` with the same ``seed``.

    Parameters
    ----------
    surface : str
        One of ``input_mutations.SURFACES``.
    n : int
        Number of cases.
    seed : int
        The run's seed.

    Returns
    -------
    list of int
    """
    entropy = seed if surface == "csv" else [seed, SURFACES.index(surface)]
    return np.random.SeedSequence(entropy).generate_state(n, dtype=np.uint32).tolist()


def _primary(rec) -> str:
    """The mutation a failure is filed under: the last one (the fault, when there is one)."""
    muts = [m for m in rec.get("mutations") or [] if m not in ("csv", "npz", "npy", "mat", "plan", "goals")]
    head = [m for m in rec.get("mutations") or [] if m in ("csv", "npz", "npy", "mat", "plan", "goals")]
    return ":".join(head + muts[-1:]) or "(none)"


def run(surfaces, n_cases, csv_cases, jobs, timeout, seed, memory_cap, progress=True) -> dict:
    """Run the fuzz cases of ``surfaces`` on ``jobs`` processes and summarise them.

    Parameters
    ----------
    surfaces : sequence of str
        Which surfaces to fuzz.
    n_cases : int
        Cases per surface other than ``csv``.
    csv_cases : int
        Cases of the ``csv`` surface.
    jobs : int
        Cases running at once.
    timeout : float
        Seconds before a case counts as a hang.
    seed : int
        The run's seed (each case's seed derives from it and the surface).
    memory_cap : int
        Address-space limit of a case's process (bytes).
    progress : bool
        Print a line per 50 finished cases on stderr.

    Returns
    -------
    dict
        The results written to ``benchmarks/results/fuzz_inputs.json``.
    """
    started = time.perf_counter()
    work = Path(tempfile.mkdtemp(prefix="fuzz-inputs-base-"))
    try:
        base = prepare(work, surfaces)
        prep_s = time.perf_counter() - started
        todo = [(s, k) for s in surfaces for k in case_seeds(s, csv_cases if s == "csv" else n_cases, seed)]
        todo.reverse()
        running, records = [], []
        seconds = collections.Counter()
        while todo or running:
            while todo and len(running) < jobs:
                s, k = todo.pop()
                running.append((IsolatedCase(s, k, base, timeout=timeout, memory_cap=memory_cap), time.monotonic()))
            still = []
            for job, t0 in running:
                rec = job.poll()
                if rec is None:
                    still.append((job, t0))
                    continue
                seconds[rec["surface"]] += time.monotonic() - t0
                rec["violations"] = violations(rec)
                records.append(rec)
                if progress and len(records) % 50 == 0:
                    bad = sum(bool(r["violations"]) for r in records)
                    print(f"{len(records)} cases, {bad} failing, {time.perf_counter() - started:.0f} s",
                          file=sys.stderr, flush=True)
            running = still
            if running:
                time.sleep(0.02)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    elapsed = time.perf_counter() - started
    return summarise(records, surfaces, elapsed, prep_s, dict(seconds))


def summarise(records, surfaces, elapsed, prep_s, seconds) -> dict:
    """Counts per surface, the distinct failure kinds (one replay seed each) and the failing cases.

    Parameters
    ----------
    records : list of dict
        Records of ``IsolatedCase.poll`` with their ``violations``.
    surfaces : sequence of str
    elapsed, prep_s : float
        Wall-clock seconds of the run and of building the base inputs.
    seconds : dict
        Summed case seconds per surface.

    Returns
    -------
    dict
    """
    table = {}
    for s in surfaces:
        rs = [r for r in records if r["surface"] == s]
        kinds = collections.Counter(v for r in rs for v in r["violations"])
        table[s] = {
            "cases": len(rs), "fault_cases": sum(r.get("expect") == "fault" for r in rs),
            "exit": dict(sorted(collections.Counter(str(r.get("exit")) for r in rs).items())),
            "violations": dict(sorted(kinds.items())), "failing_cases": sum(bool(r["violations"]) for r in rs),
            "foreign_messages": sum(bool(r.get("foreign")) for r in rs),
            "max_peak_rss_mb": round(max((r.get("peak_rss_mb", 0.0) for r in rs), default=0.0), 1),
            "case_seconds": round(seconds.get(s, 0.0), 1)}
    distinct = {}
    for r in records:
        for v in r["violations"]:
            key = (r["surface"], v, _primary(r))
            d = distinct.setdefault(key, {"surface": key[0], "violation": v, "mutation": key[2], "count": 0,
                                          "seed": r["seed"], "mutations": r.get("mutations"),
                                          "exit": r.get("exit"), "expect": r.get("expect"),
                                          "peak_rss_mb": round(r.get("peak_rss_mb", 0.0)),
                                          "stderr": (r.get("escaped") or r.get("stderr") or "")[-200:]})
            d["count"] += 1
    failing = [{k: r.get(k) for k in ("surface", "seed", "mutations", "expect", "exit", "exits", "violations",
                                      "escaped", "nonfinite", "signal", "harness")}
               | {"peak_rss_mb": round(r.get("peak_rss_mb", 0.0)), "stderr": (r.get("stderr") or "")[-200:]}
               for r in records if r["violations"]]
    return {"surfaces": table, "cases": len(records), "elapsed_s": round(elapsed, 1),
            "prepare_s": round(prep_s, 1), "failing_cases": len(failing),
            "distinct_failures": sorted(distinct.values(), key=lambda d: (d["surface"], d["violation"],
                                                                        -d["count"])),
            "failing": failing[:MAX_KEPT], "failing_left_off": max(0, len(failing) - MAX_KEPT)}


def print_table(results) -> None:
    """Print the per-surface table and the distinct failure kinds of :func:`run`'s results.

    Parameters
    ----------
    results : dict
    """
    cols = ["hang", "crash", "traceback", "internal error", "exit code", "non-finite output", "memory"]
    print(f"\n{results['cases']} cases in {results['elapsed_s']:.0f} s (base inputs {results['prepare_s']:.0f} s)")
    print(f"{'surface':<11}{'cases':>6}{'fault':>6}{'exit0':>6}{'exit1':>6}{'exit2':>6}{'other':>6} "
          + " ".join(f"{c[:9]:>9}" for c in cols) + f"{'failing':>8}{'maxMB':>7}{'case-s':>8}")
    for s, t in results["surfaces"].items():
        ex = t["exit"]
        other = t["cases"] - sum(ex.get(k, 0) for k in ("0", "1", "2"))
        print(f"{s:<11}{t['cases']:>6}{t['fault_cases']:>6}{ex.get('0', 0):>6}{ex.get('1', 0):>6}"
              f"{ex.get('2', 0):>6}{other:>6} " + " ".join(f"{t['violations'].get(c, 0):>9}" for c in cols)
              + f"{t['failing_cases']:>8}{t['max_peak_rss_mb']:>7.0f}{t['case_seconds']:>8.0f}")
    if results["distinct_failures"]:
        print("\ndistinct failures (surface, criterion, mutation filed under: count, a replay seed):")
        for d in results["distinct_failures"]:
            print(f"  {d['surface']:<10} {d['violation']:<17} {d['mutation']:<32} x{d['count']:<4} "
                  f"--replay {d['surface']}:{d['seed']}  exit {d['exit']} ({d['expect']}), "
                  f"{d['peak_rss_mb']} MB: {' '.join(str(d['stderr']).split())[-110:]}")
    else:
        print("no failures")


def replay(spec: str, timeout: float, memory_cap: int, keep: bool) -> dict:
    """Run one case (``SURFACE:SEED``) in-process and print its whole record.

    Parameters
    ----------
    spec : str
        ``SURFACE:SEED``.
    timeout : float
    memory_cap : int
        Address-space limit of this process (bytes).
    keep : bool
        Leave the case's files (their folder is printed).

    Returns
    -------
    dict
        The case's record.
    """
    import resource

    surface, seed = spec.split(":")
    work = Path(tempfile.mkdtemp(prefix="fuzz-inputs-replay-"))
    (work / "base").mkdir()
    (work / "case").mkdir()
    base = prepare(work / "base", [surface])
    case = build_case(surface, base, int(seed), work / "case")
    print(f"{surface}:{seed} {case.mutations} (expect {case.expect})\n  " + "\n  ".join(map(" ".join, case.argv)))
    resource.setrlimit(resource.RLIMIT_AS, (memory_cap, memory_cap))
    rec = run_case(case, timeout)
    rec.update(expect=case.expect, mutations=case.mutations,
               peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    rec["violations"] = violations(rec)
    print(json.dumps(rec, indent=1, default=str))
    if keep:
        print(f"files kept in {work}")
    else:
        shutil.rmtree(work, ignore_errors=True)
    return rec


def main(argv=None) -> dict:
    """Parse the options, run (or replay) and print; see the module docstring.

    Parameters
    ----------
    argv : list of str, optional

    Returns
    -------
    dict
        The results (or the replayed record).
    """
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", type=int, default=250, help="cases per surface other than csv (default 250)")
    parser.add_argument("--csv-cases", type=int, default=None, help="trial-CSV cases (default 4 x --cases)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds per case before it counts as a hang")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--surfaces", default=",".join(SURFACES), help="comma-separated, of " + ",".join(SURFACES))
    parser.add_argument("--memory-cap-mb", type=int, default=DEFAULT_MEMORY_CAP // 2**20,
                        help="address-space limit of a case's process (a safety net; default 8192)")
    parser.add_argument("--replay", metavar="SURFACE:SEED", help="run one case and print its record")
    parser.add_argument("--keep", action="store_true", help="with --replay: keep the case's files")
    args = parser.parse_args(argv)
    cap = args.memory_cap_mb * 2**20
    if args.replay:
        return replay(args.replay, args.timeout, cap, args.keep)
    surfaces = [s for s in args.surfaces.split(",") if s]
    unknown = sorted(set(surfaces) - set(SURFACES))
    if unknown:
        parser.error(f"unknown surfaces {unknown}; choose from {','.join(SURFACES)}")
    csv_cases = 4 * args.cases if args.csv_cases is None else args.csv_cases
    import geogait.cli.app  # noqa: F401 - imported once, before the cases are forked

    results = run(surfaces, args.cases, csv_cases, args.jobs, args.timeout, args.seed, cap)
    results = {"command": COMMAND + " " + " ".join(argv if argv is not None else sys.argv[1:]),
               "seed": args.seed, "jobs": args.jobs, "timeout_s": args.timeout,
               "cases_per_surface": args.cases, "csv_cases": csv_cases, **results,
               "load_average": os.getloadavg()}
    print_table(results)
    save("fuzz_inputs", results)
    return results


if __name__ == "__main__":
    main()
