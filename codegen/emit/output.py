"""Atomic writing of the output folder (and of single output files).

The whole folder is built in a temporary sibling (same file system), then swapped in
with renames. On any error before the swap the destination is untouched; an existing
destination is replaced only once the new folder is complete. Single files
(:func:`write_files`) are each written to a temporary sibling and moved in with
``os.replace``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

from tflm_codegen.errors import ConfigError, TflmError

__all__ = ["check_replaceable", "write_files", "write_folder"]


def check_replaceable(out: Path, option: str, owns: Callable[[Path], bool], what: str,
                      kind: str) -> None:
    """Refuse an output folder that a command may not replace as a whole.

    ``out`` may be absent or a folder holding only entries ``owns(path)`` recognizes (a
    previous run's output); anything else is a one-line :class:`ConfigError` on
    ``option``, e.g. ``--out: build/x holds files that are not part of a replay (a.txt);
    a new folder or a previous replay folder is allowed``.
    """
    if out.exists() and not out.is_dir():
        raise ConfigError(option, f"{out} is a file", "a folder path is allowed")
    if out.is_dir():
        foreign = sorted(p.name for p in out.iterdir() if not owns(p))
        if foreign:
            raise ConfigError(option, f"{out} holds files that are not part of {what} "
                              f"({', '.join(foreign[:3])})",
                              f"a new folder or a previous {kind} folder is allowed")


def write_folder(out: Path, files: Mapping[str, bytes]) -> None:
    """Replace the folder ``out`` by exactly ``files`` (relative path -> bytes).

    Raises
    ------
    TflmError
        ``out`` exists and is not a folder, or it cannot be written.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise TflmError(f"{out}: exists and is not a folder; an output folder path is allowed")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    except OSError as exc:
        raise TflmError(f"{out}: cannot be created ({exc.strerror}); a writable folder "
                        "is allowed") from None
    try:
        for relative, content in files.items():
            path = staging / relative
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(content)
        staging.chmod(0o755)
        _swap(staging, out)
    except OSError as exc:
        raise TflmError(f"{out}: cannot be written ({exc.strerror}); a writable folder "
                        "is allowed") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _swap(staging: Path, out: Path) -> None:
    """Move ``staging`` to ``out``, keeping the old ``out`` until the new one is in place."""
    if not out.exists():
        os.rename(staging, out)
        return
    retired = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", dir=out.parent))
    os.rename(out, retired / out.name)
    try:
        os.rename(staging, out)
    except OSError:
        os.rename(retired / out.name, out)
        raise
    finally:
        shutil.rmtree(retired, ignore_errors=True)


def write_files(files: Mapping[Path, bytes]) -> None:
    """Write each ``path -> bytes`` atomically (temporary sibling, then ``os.replace``).

    Every file is complete on disk before the first one is moved in, so a failure while
    writing leaves all destinations as they were. Parent folders are created.

    Raises
    ------
    TflmError
        A destination cannot be written.
    """
    staged: list[tuple[Path, Path]] = []
    path = Path()
    try:
        for path, content in ((Path(p), c) for p, c in files.items()):
            path.parent.mkdir(parents=True, exist_ok=True)
            handle, temp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
            staged.append((Path(temp), path))
            with os.fdopen(handle, "wb") as stream:
                stream.write(content)
            os.chmod(temp, 0o644)
        for temp, path in staged:
            os.replace(temp, path)
    except OSError as exc:
        raise TflmError(f"{path}: cannot be written ({exc.strerror}); a writable file path "
                        "is allowed") from None
    finally:
        for temp, _ in staged:
            temp.unlink(missing_ok=True)
