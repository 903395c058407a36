"""Mutations of a recorded-trial CSV, as careless tools, hostile users and broken loggers make them.

Shared by ``tests/test_cli_fuzz.py`` (a few bounded hypothesis examples) and
``benchmarks/fuzz_cli.py`` (thousands of seeded ones). Each mutation takes the
file's text and a ``numpy.random.Generator`` and returns new text; a fuzz case
applies one to three of them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MUTATIONS", "mutate"]


def _lines(text):
    return text.split("\n")


def _join(lines):
    return "\n".join(lines)


def _cell(text, rng, value):
    lines = _lines(text)
    body = [i for i, s in enumerate(lines[1:], 1) if s]
    if not body:  # nothing left to corrupt
        return text
    i = int(rng.choice(body))
    cells = lines[i].split(",")
    cells[int(rng.integers(len(cells)))] = value
    lines[i] = ",".join(cells)
    return _join(lines)


def _column(text, rng, fn):
    lines = _lines(text)
    header = lines[0].split(",")
    j = int(rng.integers(len(header)))
    for i in range(1, len(lines)):
        if lines[i]:
            cells = lines[i].split(",")
            if j < len(cells):
                try:
                    cells[j] = repr(fn(float(cells[j])))
                except ValueError:
                    pass
            lines[i] = ",".join(cells)
    return _join(lines)


def _header(text, fn):
    lines = _lines(text)
    lines[0] = ",".join(fn(h) for h in lines[0].split(","))
    return _join(lines)


MUTATIONS = {
    "absurd_cell": lambda s, rng: _cell(s, rng, repr(float(rng.choice([9.2e299, -1e308, 1e6, 4e4])))),
    "text_cell": lambda s, rng: _cell(s, rng, str(rng.choice(["abc", "", " ", "1,2", "0x1F", "--", "1e999"]))),
    "nonfinite_cell": lambda s, rng: _cell(s, rng, str(rng.choice(["nan", "inf", "-inf", "NaN"]))),
    "stray_quote": lambda s, rng: _cell(s, rng, '"' + str(rng.integers(100))),
    "degrees_column": lambda s, rng: _column(s, rng, lambda v: v * 180 / np.pi),
    "scaled_column": lambda s, rng: _column(s, rng, lambda v: v * float(rng.choice([0.0, -1.0, 1e3, 1e-9]))),
    "bom": lambda s, rng: "\ufeff" + s,
    "quoted_header": lambda s, rng: _header(s, lambda h: f'"{h}"'),
    "header_case": lambda s, rng: _header(s, lambda h: h.capitalize() if rng.random() < 0.5 else h.upper()),
    "header_spaces": lambda s, rng: _header(s, lambda h: f" {h} "),
    "duplicate_header": lambda s, rng: _header(s, lambda h: "r0" if h == "r1" else h),
    "drop_column": lambda s, rng: _join([",".join(c for k, c in enumerate(line.split(",")) if k != 3)
                                         for line in _lines(s)]),
    "extra_column": lambda s, rng: _join([line + ("," + str(rng.random()) if i else ",extra") if line else line
                                          for i, line in enumerate(_lines(s))]),
    "truncate": lambda s, rng: s[: int(rng.integers(1, max(2, len(s))))] if s else s,
    "drop_lines": lambda s, rng: _join([line for i, line in enumerate(_lines(s))
                                        if i == 0 or rng.random() > 0.3]),
    "duplicate_lines": lambda s, rng: _join([line for line in _lines(s) for _ in range(2 if rng.random() < 0.1 else 1)]),
    "shuffle_lines": lambda s, rng: _join(_lines(s)[:1] + list(rng.permutation(_lines(s)[1:]))),
    "blank_lines": lambda s, rng: _join([line + ("\n" if rng.random() < 0.05 else "") for line in _lines(s)]),
    "semicolons": lambda s, rng: s.replace(",", ";"),
    "crlf": lambda s, rng: s.replace("\n", "\r\n"),
    "header_only": lambda s, rng: _lines(s)[0] + "\n",
    "empty": lambda s, rng: "",
    "binary": lambda s, rng: s[:200] + "\x00\x01\x02" + s[200:],
    "few_rows": lambda s, rng: _join(_lines(s)[: int(rng.integers(2, 60))]),
    "truncate_rows": lambda s, rng: _join(_lines(s)[: max(2, len(_lines(s)) // int(rng.integers(2, 6)))]),
    "time_backwards": lambda s, rng: _column(s, rng, lambda v: -v),
}


def mutate(text: str, rng: np.random.Generator, n: int | None = None) -> tuple[str, list[str]]:
    """``text`` with ``n`` (default 1 to 3) random mutations applied; returns the text and their names."""
    names = list(MUTATIONS)
    k = int(rng.integers(1, 4)) if n is None else n
    chosen = [str(x) for x in rng.choice(names, size=k)]
    for name in chosen:
        text = MUTATIONS[name](text, rng)
    return text, chosen


# --------------------------------------------------------------------------
# running a case through the command line, in-process
# --------------------------------------------------------------------------

def _nonfinite_leaves(obj, key=""):
    """Keys of JSON leaves that are null (NaN written as null) or non-finite, except optional cost fields."""
    if isinstance(obj, dict):
        return [k for kk, v in obj.items() for k in _nonfinite_leaves(v, kk)]
    if isinstance(obj, list):
        return [k for v in obj for k in _nonfinite_leaves(v, key)]
    if obj is None:
        return [] if key.startswith("cost") or key in ("holdout", "params", "period") else [key]
    if isinstance(obj, float) and not np.isfinite(obj):
        return [key]
    return []


def run_cli_case(text: str, workdir) -> dict:
    """Write ``text`` as a trial CSV and run ``geogait fit`` and ``geogait propose`` on it in-process.

    Returns per command the exit code, whether an exception escaped ``main``
    (a traceback a user would see) or "Traceback" was printed, whether the
    CLI reported an "internal error" (its catch-all for an unexpected
    exception, exit 1: a bug, not a clean refusal) anywhere on stderr, the
    output fields that are NaN/null, and the last 300 characters of stderr.
    """
    import contextlib
    import io
    import json
    from pathlib import Path

    from geogait.cli.app import main

    workdir = Path(workdir)
    data = workdir / "trial.csv"
    data.write_text(text, encoding="utf-8", errors="surrogatepass")
    out = {}
    for cmd in ("fit", "propose"):
        dest = workdir / cmd
        buf_out, buf_err = io.StringIO(), io.StringIO()
        escaped = None
        with contextlib.redirect_stdout(buf_out), contextlib.redirect_stderr(buf_err):
            try:
                code = main([cmd, str(data), "--out", str(dest), "--quiet"])
            except SystemExit as exc:  # argparse
                code = exc.code
            except BaseException as exc:  # noqa: BLE001 (anything escaping main is a traceback for the user)
                code, escaped = None, f"{type(exc).__name__}: {exc}"[:300]
        printed = buf_out.getvalue() + buf_err.getvalue()
        bad = []
        if code == 0:
            for f in sorted(dest.glob("*.json")):
                try:
                    bad += [f"{f.name}:{k}" for k in _nonfinite_leaves(json.loads(f.read_text()))]
                except ValueError:
                    bad.append(f"{f.name}: not strict JSON")
            table = dest / "setpoints.csv"
            if table.exists():
                values = np.loadtxt(table, delimiter=",", skiprows=1, ndmin=2)
                if not np.all(np.isfinite(values)):
                    bad.append("setpoints.csv: non-finite")
        out[cmd] = {"exit": code, "escaped": escaped, "traceback": "Traceback" in printed, "nonfinite": bad,
                    "internal": "internal error" in buf_err.getvalue(), "stderr": buf_err.getvalue()[-300:]}
    return out
