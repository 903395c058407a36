"""The README's Python code runs (issue 26, item 8).

Every fenced ````` ```python ````` block of ``README.md`` is executed as the
README shows it, each in its own fresh interpreter (a fresh namespace), in an
empty temporary folder, with a time limit. The code is compiled under the
README's file name with its own line numbers, so a failure's traceback points
at the README line that failed. The README's ``bash`` blocks are run by
``tests/test_cli.py`` (``_readme_chains``), not here.

A block that cannot run on a machine without the user's own hardware is
marked, on the line right above its fence, with ``<!-- not run: REASON -->``;
it is still compiled, the reason is required, and at least one block must
run. A README without any Python block fails (the library's main entry points
are to be shown from Python, issue 26).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: Seconds one README block may take (a block is an example: seconds, not minutes).
BLOCK_TIME_LIMIT_S = 180
NOT_RUN = re.compile(r"<!--\s*not run:\s*(?P<reason>.*?)\s*-->")

#: The child: compile the block under README.md with its README line numbers, run it in a fresh namespace.
RUNNER = """
import sys
path, first, code = sys.argv[1], int(sys.argv[2]), sys.stdin.read()
exec(compile("\\n" * (first - 1) + code, path, "exec"), {"__name__": "__main__"})
"""


def python_blocks(text: str) -> list[tuple[int, str, str | None]]:
    """The ```python blocks of ``text``: (line of the block's first code line, code, not-run reason or None)."""
    lines = text.splitlines()
    blocks, i = [], 0
    while i < len(lines):
        fence = re.fullmatch(r"(\s*)(`{3,}|~{3,})\s*(python|py|python3)\s*", lines[i])
        if not fence:
            i += 1
            continue
        indent, marks = fence.group(1), fence.group(2)
        start = i + 1
        j = start
        while j < len(lines) and not re.fullmatch(rf"\s*{re.escape(marks[0])}{{{len(marks)},}}\s*", lines[j]):
            j += 1
        code = "\n".join(ln.removeprefix(indent) for ln in lines[start:j])
        above = lines[i - 1] if i > 0 else ""
        mark = NOT_RUN.search(above)
        blocks.append((start + 1, code + "\n", mark.group("reason") if mark else None))
        i = j + 1
    return blocks


BLOCKS = python_blocks(README.read_text(encoding="utf-8"))


def test_the_readme_shows_python():
    """The README has Python blocks, and at least one of them is run (an empty set of examples cannot pass)."""
    assert BLOCKS, ("README.md has no ```python block: show the library's main entry points from Python "
                    "(ask/tell, propose, estimators), as issue 26 asks")
    assert any(reason is None for _, _, reason in BLOCKS), "every README python block is marked <!-- not run -->"
    for line, _, reason in BLOCKS:
        assert reason is None or reason.strip(), f"README.md:{line}: a <!-- not run: --> mark must say why"


@pytest.mark.parametrize("line, code", [(line, code) for line, code, _ in BLOCKS], ids=[f"line{b[0]}" for b in BLOCKS])
def test_every_readme_python_block_compiles(line, code):
    compile("\n" * (line - 1) + code, str(README), "exec")


@pytest.mark.slow
@pytest.mark.parametrize("line, code", [(line, code) for line, code, reason in BLOCKS if reason is None],
                         ids=[f"line{b[0]}" for b in BLOCKS if b[2] is None])
def test_every_readme_python_block_runs(line, code, tmp_path):
    """The block runs to its end, in a fresh interpreter in an empty folder, within the time limit."""
    env = {**os.environ, "MPLBACKEND": "Agg",
           "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    try:
        res = subprocess.run([sys.executable, "-c", RUNNER, str(README), str(line)], input=code, cwd=tmp_path,
                             env=env, capture_output=True, text=True, timeout=BLOCK_TIME_LIMIT_S, check=False)
    except subprocess.TimeoutExpired:
        pytest.fail(f"README.md:{line}: the python block did not finish in {BLOCK_TIME_LIMIT_S} s")
    if res.returncode != 0:
        pytest.fail(f"README.md:{line}: the python block failed:\n{res.stderr[-3000:]}", pytrace=False)


def test_the_block_reader_keeps_line_numbers_and_marks():
    """The reader finds python blocks only, with their first code line and their not-run reasons."""
    text = ("intro\n```bash\necho no\n```\n```python\nx = 1\n```\ntext\n<!-- not run: needs a robot -->\n"
            "```python\nrobot.go()\n```\n   ```py\n   y = 2\n   ```\n")
    assert python_blocks(text) == [(6, "x = 1\n", None), (11, "robot.go()\n", "needs a robot"), (14, "y = 2\n", None)]
