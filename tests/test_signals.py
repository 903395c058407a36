"""Tests that send SIGINT to a child pass when the parent process ignores SIGINT (issue 26, item 8).

A child inherits an ignored SIGINT (a shell's background job, ``nohup``, some CI
runners) and Python then keeps it ignored instead of raising KeyboardInterrupt,
so a test that interrupts a child must restore the default disposition in the
child before it runs (``preexec_fn`` calling ``signal.signal(SIGINT, SIG_DFL)``;
``subprocess``'s ``restore_signals`` does not cover SIGINT). Two checks: every
test file that sends SIGINT starts each of its children that way (read from
the source), and those tests pass in a pytest whose own SIGINT is ignored.
"""

from __future__ import annotations

import ast
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent


def _mentions_sigint(node) -> bool:
    return any(isinstance(n, ast.Attribute) and n.attr == "SIGINT" or isinstance(n, ast.Name) and n.id == "SIGINT"
               for n in ast.walk(node))


def _sends_sigint(call: ast.Call) -> bool:
    f = call.func
    name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
    return name in ("send_signal", "kill", "killpg") and any(_mentions_sigint(a) for a in call.args)


def _restores_default_sigint(fn: ast.FunctionDef) -> bool:
    """The function calls ``signal.signal(signal.SIGINT, signal.SIG_DFL)``."""
    for call in (n for n in ast.walk(fn) if isinstance(n, ast.Call)):
        f = call.func
        if (isinstance(f, ast.Attribute) and f.attr == "signal" and len(call.args) == 2
                and _mentions_sigint(call.args[0])
                and any(isinstance(n, (ast.Attribute, ast.Name)) and getattr(n, "attr", getattr(n, "id", None))
                        == "SIG_DFL" for n in ast.walk(call.args[1]))):
            return True
    return False


def sigint_senders_of(tree) -> list[str]:
    """The names of a module's test functions that send SIGINT."""
    tests = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name.startswith("test_")]
    return [t.name for t in tests if any(isinstance(c, ast.Call) and _sends_sigint(c) for c in ast.walk(t))]


def sigint_senders() -> dict[Path, list[str]]:
    """Test file -> the names of its test functions that send SIGINT."""
    found = {}
    for path in sorted(TESTS.glob("test_*.py")):
        senders = sigint_senders_of(ast.parse(path.read_text(encoding="utf-8")))
        if senders:
            found[path] = senders
    return found


def _reached(tree, start: str) -> list[ast.FunctionDef]:
    """The file's functions that ``start`` runs: itself and, transitively, the file's functions it calls."""
    functions = {n.name: n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    seen, todo = {}, [start]
    while todo:
        name = todo.pop()
        if name in seen or name not in functions:
            continue
        seen[name] = functions[name]
        calls = [c for c in ast.walk(functions[name]) if isinstance(c, ast.Call)]
        todo += [c.func.id for c in calls if isinstance(c.func, ast.Name)]
    return list(seen.values())


def unprotected_children(path: Path, tests=None) -> list[str]:
    """Where a SIGINT test of ``path`` starts a child (Popen) without a preexec_fn restoring SIGINT's default.

    ``tests``: the test functions to follow (default: those of ``path`` that send SIGINT); the Popen calls
    checked are those in the tests and in the file's functions they call.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"))
    functions = {n.name: n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    tests = sigint_senders_of(tree) if tests is None else tests
    bad, checked = [], set()
    for fn in (f for t in tests for f in _reached(tree, t)):
        for call in (n for n in ast.walk(fn) if isinstance(n, ast.Call)):
            f = call.func
            if (f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)) != "Popen" or call in checked:
                continue
            checked.add(call)
            pre = next((k.value for k in call.keywords if k.arg == "preexec_fn"), None)
            restorer = functions.get(pre.id) if isinstance(pre, ast.Name) else None
            if restorer is None or not _restores_default_sigint(restorer):
                bad.append(f"{path.name}:{call.lineno}: Popen without preexec_fn= restoring SIG_DFL for SIGINT")
    return bad


SENDERS = sigint_senders()


def test_the_suite_has_sigint_tests():
    """The scan finds the CLI's SIGINT test (so that an empty scan cannot pass the checks below)."""
    assert any(p.name == "test_cli_safety.py" for p in SENDERS), SENDERS


@pytest.mark.parametrize("path", sorted(SENDERS), ids=lambda p: p.name)
def test_every_child_that_may_get_sigint_restores_its_default(path):
    assert not unprotected_children(path), unprotected_children(path)


def _ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.slow
def test_sigint_tests_pass_when_the_parent_ignores_sigint(tmp_path):
    """The SIGINT tests, run by a pytest that ignores SIGINT itself (as under nohup), pass."""
    ids = [f"{path.relative_to(ROOT)}::{name}" for path, names in SENDERS.items() for name in names]
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST_XDIST", "PYTEST_CURRENT"))}
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts=",
                          "-p", "no:xdist", *ids], cwd=ROOT, env=env, preexec_fn=_ignore_sigint,
                         capture_output=True, text=True, timeout=600, check=False)
    assert res.returncode == 0, res.stdout[-3000:]
    assert " passed" in res.stdout and " failed" not in res.stdout and " skipped" not in res.stdout, res.stdout[-1000:]


def test_the_scan_tells_a_protected_child_from_an_unprotected_one(tmp_path):
    good = ("import signal, subprocess\n"
            "def _dfl():\n    signal.signal(signal.SIGINT, signal.SIG_DFL)\n"
            "def test_a():\n    p = subprocess.Popen(['x'], preexec_fn=_dfl)\n    p.send_signal(signal.SIGINT)\n")
    bad = good.replace("preexec_fn=_dfl", "restore_signals=True") + "def _other():\n    subprocess.Popen(['y'])\n"
    (tmp_path / "test_good.py").write_text(good)
    (tmp_path / "test_bad.py").write_text(bad)
    assert unprotected_children(tmp_path / "test_good.py") == []
    assert len(unprotected_children(tmp_path / "test_bad.py")) == 1
    assert _sends_sigint(ast.parse("p.send_signal(signal.SIGINT)").body[0].value)
    assert not _sends_sigint(ast.parse("p.send_signal(signal.SIGTERM)").body[0].value)
