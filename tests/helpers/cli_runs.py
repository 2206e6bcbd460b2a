"""The command line as the fuzzers run it: in this process, output captured, and the shape of
a refusal (exactly one ``error:`` line)."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Sequence

from tflm_codegen.cli import main


def run_quiet(argv: list[str]) -> tuple[int, str]:
    """``main(argv)`` with stdout and stderr captured; (status, stderr)."""
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        status = main(argv)
    return status, err.getvalue()


def assert_one_line_refusal(stderr: str, what: str,
                            other_lines: Sequence[str] = ("warning: ",)) -> None:
    """``stderr`` holds exactly one ``error:`` line, and otherwise only lines starting with
    one of ``other_lines`` (``what`` names the case in the failure)."""
    lines = stderr.strip().splitlines()
    errors = [line for line in lines if line.startswith("error: ")]
    assert len(errors) == 1, f"{what}: {stderr!r}"
    assert all(line.startswith(("error: ", *other_lines)) for line in lines), f"{what}: {stderr!r}"


def run_in_turn(argvs: Sequence[Sequence[str]]) -> list[tuple[int, str]]:
    """``main(argv)`` for each of ``argvs`` in turn, stdout captured; (status, stdout) each.

    A module-level function, so that a fixture can hand independent runs to the processes
    of a :class:`concurrent.futures.ProcessPoolExecutor`."""
    results = []
    for argv in argvs:
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            status = main(list(argv))
        results.append((status, out.getvalue()))
    return results
