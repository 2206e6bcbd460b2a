"""Atomic writing of the output folder.

The whole folder is built in a temporary sibling (same file system), then swapped in
with renames. On any error before the swap the destination is untouched; an existing
destination is replaced only once the new folder is complete.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path

from codegen.errors import TflmError

__all__ = ["write_folder"]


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
