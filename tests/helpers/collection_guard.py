"""A pytest plugin that fails a full run when a test file under the test paths is not collected.

pytest's default ``norecursedirs`` skips folders named ``build``, ``dist``, ``venv`` and
others without a word, so a test folder under such a name never runs (``tests/build/``
went uncollected for 84 commits). This guard compares what a run collected with what is
on disk: every ``test_*.py`` below each ``testpaths`` folder must contribute at least one
collected test (counted before ``-m``/``-k`` deselection, which is a choice of the run, not
of the layout). It acts only on runs that collect the ``testpaths`` themselves (a bare
``pytest``); a run of chosen files or folders is what its user asked for.

Loaded by ``tests/conftest.py`` (``pytest_plugins``); a miss ends the run at collection with
one ``ERROR:`` line per file and exit status 4 (a usage error).
"""

from __future__ import annotations

from pathlib import Path

import pytest

__all__ = ["uncollected_files"]

_COLLECTED = pytest.StashKey[set[Path]]()


def uncollected_files(roots: list[Path], collected: set[Path]) -> list[Path]:
    """The ``test_*.py`` files below ``roots`` (recursively) that are not in ``collected``."""
    on_disk = sorted(path.resolve() for root in roots for path in root.rglob("test_*.py")
                     if "__pycache__" not in path.parts)
    return [path for path in on_disk if path not in collected]


def pytest_configure(config: pytest.Config) -> None:
    config.stash[_COLLECTED] = set()


def pytest_itemcollected(item: pytest.Item) -> None:
    item.config.stash[_COLLECTED].add(Path(item.path).resolve())


def pytest_collection_finish(session: pytest.Session) -> None:
    config = session.config
    if config.args_source is not pytest.Config.ArgsSource.TESTPATHS:
        return
    roots = [config.rootpath / path for path in config.getini("testpaths")]
    missing = uncollected_files(roots, config.stash[_COLLECTED])
    if missing:
        names = ", ".join(str(path.relative_to(config.rootpath)) for path in missing)
        raise pytest.UsageError(
            f"collection guard: {len(missing)} test file(s) collected no test: {names}; "
            "every test_*.py under the testpaths must be collected (a folder that "
            "norecursedirs skips, such as one named build or dist, hides its tests)")
