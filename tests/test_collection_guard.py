"""The collection guard (tests/helpers/collection_guard.py) fails a run that hides a test file.

Each case is a small project of its own, run by a fresh pytest in a subprocess with the
guard loaded the way tests/conftest.py loads it, and pytest's default ``norecursedirs``
(which skips ``build``).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

HELPERS_PARENT = Path(__file__).resolve().parent
"""The folder holding ``helpers/`` (pytest's ``pythonpath`` of this suite)."""

_PASSING = "def test_passes():\n    assert 1 + 1 == 2\n"


def _project(root: Path, files: dict[str, str]) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    (root / "pyproject.toml").write_text('[tool.pytest.ini_options]\ntestpaths = ["tests"]\n')
    (root / "tests").mkdir()
    (root / "tests" / "conftest.py").write_text('pytest_plugins = ["helpers.collection_guard"]\n')
    for name, text in files.items():
        path = root / "tests" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


def _pytest(root: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(HELPERS_PARENT)}
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args],
                          cwd=root, env=env, capture_output=True, text=True, timeout=120)


def test_a_folder_named_build_fails_the_run(tmp_path: Path) -> None:
    root = _project(tmp_path, {"ok/test_ok.py": _PASSING, "build/test_hidden.py": _PASSING})
    run = _pytest(root)
    assert run.returncode == 4, run.stdout + run.stderr
    assert "collection guard: 1 test file(s) collected no test: tests/build/test_hidden.py" \
        in run.stderr


def test_a_test_file_without_tests_fails_the_run(tmp_path: Path) -> None:
    root = _project(tmp_path, {"ok/test_ok.py": _PASSING, "empty/test_nothing.py": "X = 1\n"})
    run = _pytest(root)
    assert run.returncode == 4, run.stdout + run.stderr
    assert "tests/empty/test_nothing.py" in run.stderr


def test_a_complete_collection_passes_and_a_chosen_subset_is_not_guarded(tmp_path: Path) -> None:
    complete = _project(tmp_path / "complete", {"ok/test_ok.py": _PASSING,
                                                "more/test_more.py": _PASSING})
    run = _pytest(complete)
    assert run.returncode == 0 and "2 passed" in run.stdout, run.stdout + run.stderr
    hidden = _project(tmp_path / "hidden", {"ok/test_ok.py": _PASSING,
                                            "build/test_hidden.py": _PASSING})
    run = _pytest(hidden, "tests/ok")
    assert run.returncode == 0 and "1 passed" in run.stdout, run.stdout + run.stderr


def test_deselection_by_marker_is_not_a_miss(tmp_path: Path) -> None:
    marked = "import pytest\n\n@pytest.mark.slow\ndef test_slow():\n    pass\n"
    root = _project(tmp_path, {"ok/test_ok.py": _PASSING, "slow/test_slow.py": marked})
    (root / "pyproject.toml").write_text('[tool.pytest.ini_options]\ntestpaths = ["tests"]\n'
                                         'markers = ["slow: a slow test"]\n')
    run = _pytest(root, "-m", "not slow")
    assert run.returncode == 0 and "1 passed, 1 deselected" in run.stdout, \
        run.stdout + run.stderr
