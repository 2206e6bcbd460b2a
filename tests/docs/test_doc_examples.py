"""Every ```python block of README.md and docs/ runs, with the installed package.

The blocks of one Markdown file run in order as one session (later blocks use the names
earlier ones defined, as a reader pasting them into one interpreter would), in a fresh
process of this interpreter (``sys.executable``) whose working folder is an empty
temporary folder outside the checkout: an example may use only what an installed
package has. A block that is not meant to run carries the marker ``<!-- not run: REASON
-->`` on the line before its fence; it must give a reason, and such blocks stay rare.
A failing block is reported with its file and line (the traceback's lines are the
Markdown file's).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCUMENTS = sorted([ROOT / "README.md", *(ROOT / "docs").rglob("*.md")])
NOT_RUN = re.compile(r"^<!-- not run: (?P<reason>\S.*?) -->$")
FENCE = re.compile(r"^(?P<indent>\s*)```(?:python|python3|py)\s*$")
MAX_NOT_RUN = 3
"""Blocks marked not run, over all documents: the marker is for the exception."""

_RUNNER = r"""
import json, sys, traceback
path, blocks = sys.argv[1], json.loads(sys.stdin.read())
session = {"__name__": "__main__"}
for line, code in blocks:
    try:
        exec(compile("\n" * line + code, path, "exec"), session)
    except BaseException:
        traceback.print_exc()
        print(f"DOC-EXAMPLE-FAILED {path}:{line}", file=sys.stderr)
        sys.exit(1)
"""


@dataclass(frozen=True)
class Block:
    """One fenced ```python block: its code and the line (0-based) of its first code line."""

    line: int
    code: str
    not_run: str | None


def python_blocks(text: str) -> list[Block]:
    """The ```python blocks of a Markdown text, with the ``not run`` marker's reason."""
    lines = text.splitlines()
    blocks = []
    i = 0
    while i < len(lines):
        fence = FENCE.match(lines[i])
        if fence:
            previous = next((s.strip() for s in reversed(lines[:i]) if s.strip()), "")
            marker = NOT_RUN.match(previous)
            start = i + 1
            end = start
            while end < len(lines) and lines[end].strip() != "```":
                end += 1
            if end == len(lines):
                raise ValueError(f"line {i + 1}: a ```python block is never closed")
            indent = len(fence["indent"])          # a block inside a list item
            code = "\n".join(line[indent:] for line in lines[start:end]) + "\n"
            blocks.append(Block(start, code, marker["reason"] if marker else None))
            i = end
        i += 1
    return blocks


def run_blocks(path: Path, blocks: list[Block], cwd: Path) -> subprocess.CompletedProcess[str]:
    """Run ``blocks`` of ``path`` as one session in a fresh interpreter in ``cwd``.

    The environment is a clean one (no PYTHONPATH into the checkout): PATH has the
    interpreter's folder (its ``tflm-codegen`` script) and the system's, HOME is ``cwd``.
    """
    payload = json.dumps([(b.line, b.code) for b in blocks if b.not_run is None])
    return subprocess.run([sys.executable, "-c", _RUNNER, str(path)], input=payload,
                          cwd=cwd, capture_output=True, text=True, timeout=600,
                          env={"PATH": f"{Path(sys.executable).parent}:/usr/bin:/bin",
                               "MPLBACKEND": "Agg", "HOME": str(cwd)})


def _documents_with_blocks() -> list[Path]:
    return [p for p in DOCUMENTS if python_blocks(p.read_text(encoding="utf-8"))]


def test_the_documents_have_examples() -> None:
    """The test below has something to run: docs/api.md's examples at least."""
    assert ROOT / "docs" / "api.md" in _documents_with_blocks()
    assert len(python_blocks((ROOT / "docs" / "api.md").read_text(encoding="utf-8"))) >= 6


@pytest.mark.parametrize("path", _documents_with_blocks(),
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_every_python_example_runs(path: Path, tmp_path: Path) -> None:
    blocks = python_blocks(path.read_text(encoding="utf-8"))
    result = run_blocks(path, blocks, tmp_path)
    assert result.returncode == 0, (
        f"{result.stderr.strip().splitlines()[-1] if result.stderr.strip() else path}: "
        f"a python example of {path.relative_to(ROOT)} failed\n{result.stderr}")


def test_not_run_markers_are_rare_and_give_a_reason() -> None:
    marked = [(path, block) for path in DOCUMENTS
              for block in python_blocks(path.read_text(encoding="utf-8")) if block.not_run]
    assert len(marked) <= MAX_NOT_RUN, [f"{p.name}:{b.line}" for p, b in marked]
    for path in DOCUMENTS:
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if line.startswith("<!-- not run"):
                assert NOT_RUN.match(line.strip()), f"{path.name}:{number}: marker without " \
                                                    "a reason"


def test_every_python_fence_is_found() -> None:
    """``py``/``python3`` fences and blocks indented in a list count too, not only a
    ```python at the start of a line; other languages do not."""
    text = ("- item\n\n  ```py\n  a = 1\n  ```\n\n```python3\nb = 2\n```\n"
            "```sh\nls\n```\n```text\nf(x) -> y\n```\n")
    assert [(b.line, b.code) for b in python_blocks(text)] == [(3, "a = 1\n"), (7, "b = 2\n")]


def test_a_failing_example_names_its_file_and_line(tmp_path: Path) -> None:
    """The runner fails on a raising block, at the block's line of the Markdown file, and
    skips a marked one."""
    text = ("# doc\n\n```python\nx = 1\n```\n\n<!-- not run: needs a drive controller -->\n"
            "```python\nraise SystemExit(3)\n```\n\n```python\nassert x == 1\n"
            "1 / 0\n```\n")
    doc = tmp_path / "doc.md"
    doc.write_text(text, encoding="utf-8")
    blocks = python_blocks(text)
    assert [b.not_run for b in blocks] == [None, "needs a drive controller", None]
    result = run_blocks(doc, blocks, tmp_path)
    assert result.returncode == 1
    assert f"DOC-EXAMPLE-FAILED {doc}:12" in result.stderr
    assert f'File "{doc}", line 14' in result.stderr and "ZeroDivisionError" in result.stderr


def test_examples_run_outside_the_checkout(tmp_path: Path) -> None:
    """The working folder has no examples/ and the package is the installed one."""
    doc = tmp_path / "doc.md"
    doc.write_text("```python\nimport os, tflm_codegen\nprint(os.getcwd())\n"
                   "print(tflm_codegen.__file__)\nassert not os.path.exists('examples')\n```\n",
                   encoding="utf-8")
    result = run_blocks(doc, python_blocks(doc.read_text(encoding="utf-8")), tmp_path)
    assert result.returncode == 0, result.stderr
    cwd, _package = result.stdout.splitlines()
    assert Path(cwd).resolve() == tmp_path.resolve()
    assert not Path(cwd).resolve().is_relative_to(ROOT)
