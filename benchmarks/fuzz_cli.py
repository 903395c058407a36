"""Fuzz run: mutated trial CSVs through ``geogait fit`` and ``geogait propose`` (issue 11).

Run: ``python benchmarks/fuzz_cli.py [--cases 1000] [--jobs 2] [--timeout 60]``. A clean
12-cycle 3-link trial from ``geogait simulate`` is mutated 1 to 3 times per case by
``tests/csv_mutations.py`` (absurd, textual and non-finite cells, stray quotes, columns in
degrees or rescaled, a byte-order mark, quoted / re-cased / padded / duplicated headers,
dropped or extra columns, truncation, dropped / duplicated / shuffled / blank lines, other
delimiters and line ends, binary bytes, too few rows, time running backwards), each case
seeded from ``--seed``. Both commands run in-process in worker processes; a case that does
not finish within ``--timeout`` seconds counts as a hang (SIGALRM in the worker). Prints and
writes (``benchmarks/results/fuzz_cli.json``) the count of each exit code per command, and the
cases with an escaped exception (a user would see a traceback), an "internal error" (the CLI's
catch-all for an unexpected exception), a hang, an exit code outside 0/1/2, or NaN in the outputs, each with its mutations and seed so it can be replayed.
"""

from __future__ import annotations

import argparse
import collections
import os
import signal
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _results import save  # noqa: E402
from csv_mutations import mutate, run_cli_case  # noqa: E402

COMMAND = "python benchmarks/fuzz_cli.py"


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang


def _case(args):
    base, seed, timeout = args
    text, names = mutate(base, np.random.default_rng(seed))
    signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(int(timeout))
    try:
        with tempfile.TemporaryDirectory() as d:
            res = run_cli_case(text, d)
    except _Hang:
        res = {cmd: {"exit": None, "escaped": "hang", "traceback": False, "internal": False, "nonfinite": [],
                     "stderr": ""}
               for cmd in ("fit", "propose")}
    finally:
        signal.alarm(0)
    return seed, names, res


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds per case before it counts as a hang")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    from geogait.cli.app import main as geogait_main

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "base.csv"
        assert geogait_main(["simulate", "--links", "3", "--cycles", "12", "--out", str(path), "--quiet"]) == 0
        base = path.read_text()
    seeds = np.random.SeedSequence(args.seed).generate_state(args.cases, dtype=np.uint32).tolist()
    started = time.perf_counter()
    counts = {cmd: collections.Counter() for cmd in ("fit", "propose")}
    problems = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for i, (seed, names, res) in enumerate(pool.map(_case, [(base, s, args.timeout) for s in seeds],
                                                        chunksize=4)):
            for cmd, r in res.items():
                label = ("hang" if r["escaped"] == "hang" else
                         "traceback" if (r["escaped"] or r["traceback"]) else
                         "internal error" if r.get("internal") else str(r["exit"]))
                counts[cmd][label] += 1
                if label in ("hang", "traceback", "internal error") or r["exit"] not in (0, 1, 2) or r["nonfinite"]:
                    problems.append({"seed": seed, "mutations": names, "command": cmd, **r})
            if (i + 1) % 100 == 0:
                print(f"{i + 1}/{args.cases} cases, {len(problems)} problems", file=sys.stderr, flush=True)
    elapsed = time.perf_counter() - started
    summary = {cmd: dict(sorted(c.items())) for cmd, c in counts.items()}
    print(f"\n{args.cases} mutated CSVs in {elapsed:.0f} s ({args.jobs} workers)")
    for cmd, c in summary.items():
        print(f"  {cmd:<8} " + ", ".join(f"exit {k}: {v}" if k.isdigit() else f"{k}: {v}" for k, v in c.items()))
    kinds = collections.Counter(("traceback" if p["escaped"] not in (None, "hang") or p["traceback"] else
                                 "hang" if p["escaped"] == "hang" else
                                 "internal error" if p.get("internal") else
                                 "NaN output" if p["nonfinite"] else "exit code") for p in problems)
    print(f"  problems: {dict(kinds) or 'none'}")
    for p in problems[:20]:
        print(f"    seed {p['seed']} {p['command']} {p['mutations']}: exit {p['exit']} {p['escaped'] or ''} "
              f"{p['nonfinite'] or ''}")
    results = {"command": COMMAND + " " + " ".join(argv or sys.argv[1:]), "cases": args.cases, "seed": args.seed,
               "jobs": args.jobs, "timeout_s": args.timeout, "elapsed_s": elapsed, "exit_counts": summary,
               "problem_kinds": dict(kinds), "problems": problems,
               "load_average": os.getloadavg()}
    save("fuzz_cli", results)
    return results


if __name__ == "__main__":
    main()
