"""Writing output folders and files: tflm-codegen owns only the files it wrote.

Every folder a command writes into gets a manifest, :data:`MANIFEST`
(``.tflm-codegen-manifest``): one line ``<SHA-256>  <path>`` per file written there, paths
relative to the folder (the ``sha256sum`` format: ``sha256sum -c .tflm-codegen-manifest``
checks them). It decides what a later run may touch:

* a file listed with its hash unchanged is tflm-codegen's: it is replaced, or removed
  when the new output no longer has it (stale);
* every other file is left alone: a user's own (``src/main.c`` of a firmware project the
  folder belongs to), and a generated file changed since it was written (it drops out of
  the manifest and is the user's from then on);
* a new file whose path is held by a file left alone (or by a folder) is refused, with
  one ``error:`` line naming it, and nothing is written; so is a file name that a
  manifest line cannot hold (a line break or other control character, leading space).

:func:`write_folder` writes one command's whole output (the set it owns in the folder
becomes exactly the new files); :func:`write_files` writes single files (their entries
join the folder's manifest, other entries are kept). :func:`check_output` runs the same
checks before a long computation, so a command refuses before it starts.

Atomic: a new folder is built as a temporary sibling and renamed into place. In an
existing folder, every new file is first written into a temporary folder inside it; then
the files to replace or remove are moved aside, the new ones moved in, the manifest last;
a failure moves everything back. Only then is the temporary folder deleted. On a refusal
or a failure nothing is changed.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path, PurePosixPath

from tflm_codegen.errors import ConfigError, TflmError

__all__ = ["MANIFEST", "check_output", "read_manifest", "write_files", "write_folder"]

MANIFEST = ".tflm-codegen-manifest"
"""File name of the manifest in every folder tflm-codegen writes into."""

_HEADER = (f"# Files written by tflm-codegen (SHA-256, path). It replaces or removes only "
           f"these, while unchanged. Check: sha256sum -c {MANIFEST}\n")
_LINE = re.compile(r"([0-9a-f]{64})  (\S.*)")


def _digest(content: bytes) -> str:
    return hashlib.sha256(content).hexdigest()


def _relative(text: str) -> str | None:
    """``text`` as a plain relative POSIX path inside the folder, or None."""
    path = PurePosixPath(text)
    if path.is_absolute() or not path.parts or any(p in ("..", ".", "") for p in path.parts):
        return None
    return path.as_posix()


def read_manifest(folder: Path, option: str = "-o") -> dict[str, str]:
    """The manifest of ``folder``: relative path -> SHA-256 (hex); empty when it has none.

    Raises
    ------
    ConfigError
        On ``option``: the manifest is not a file or has a line that is not
        ``<SHA-256>  <relative path>``.
    """
    path = Path(folder) / MANIFEST
    if not path.exists() and not path.is_symlink():
        return {}
    allowed = f"a manifest as tflm-codegen writes it, or none (delete {path}) is allowed"
    if path.is_symlink() or not path.is_file():
        raise ConfigError(option, f"{path} is not a file", allowed)
    entries: dict[str, str] = {}
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError):
        raise ConfigError(option, f"{path} cannot be read", allowed) from None
    for number, line in enumerate(lines, 1):
        if not line.strip() or line.startswith("#"):
            continue
        match = _LINE.fullmatch(line)
        relative = _relative(match.group(2)) if match else None
        if match is None or relative is None or relative == MANIFEST:
            raise ConfigError(option, f"{path} line {number} is not '<SHA-256>  <relative path>'",
                              allowed)
        entries[relative] = match.group(1)
    return entries


def _manifest_bytes(entries: Mapping[str, str]) -> bytes:
    return (_HEADER + "".join(f"{entries[p]}  {p}\n" for p in sorted(entries))).encode()


def _owned(folder: Path, manifest: Mapping[str, str]) -> dict[str, str]:
    """The manifest's entries whose file is still there, unchanged."""
    owned = {}
    for relative, digest in manifest.items():
        path = folder / relative
        with contextlib.suppress(OSError):  # unreadable: not provably unchanged, left alone
            if not path.is_symlink() and path.is_file() and _digest(path.read_bytes()) == digest:
                owned[relative] = digest
    return owned


def _check_listable(paths: Iterable[str], option: str) -> None:
    """Refuse a path that a manifest line cannot hold (a line break, a control character,
    leading white space): it would corrupt the manifest, or inject lines into it."""
    for relative in paths:
        if not relative.isprintable() or relative[:1].isspace():
            raise ConfigError(option, f"the file name {relative!r} has a line break, a control "
                              "character or leading white space",
                              "a name of printable characters is allowed")


def _check_paths(folder: Path, owned: Mapping[str, str], paths: Iterable[str],
                 option: str) -> None:
    """Refuse when a path to write is held by something that is not an owned file."""
    allowed = ("a folder where the output's paths are free or hold tflm-codegen's unchanged "
               "files is allowed (move that one away, or choose another folder)")
    for relative in paths:
        parts = PurePosixPath(relative).parts
        for depth in range(1, len(parts)):
            parent = folder.joinpath(*parts[:depth])
            if ((parent.exists() or parent.is_symlink()) and not parent.is_dir()
                    and "/".join(parts[:depth]) not in owned):
                raise ConfigError(option, f"{parent} is a file that tflm-codegen did not write "
                                  "(or changed since) where the output needs a folder", allowed)
        target = folder / relative
        if (target.exists() or target.is_symlink()) and relative not in owned:
            what = "a folder" if target.is_dir() and not target.is_symlink() else "a file"
            raise ConfigError(option, f"{target} is {what} that tflm-codegen did not write "
                              f"(or changed since; not in {folder / MANIFEST} with its hash)",
                              allowed)


def _existing_folder(out: Path, option: str) -> bool:
    """Whether ``out`` exists (as a folder); a file at ``out`` is a :class:`ConfigError`."""
    if out.is_dir():
        return True
    if out.exists() or out.is_symlink():
        raise ConfigError(option, f"{out} is a file", "a folder path is allowed")
    return False


def check_output(out: Path, paths: Iterable[str], option: str = "-o") -> None:
    """Refuse now what :func:`write_folder` would refuse for these relative ``paths``.

    For a command that computes for a while before it writes: ``out`` must be absent or a
    folder, its manifest readable, and none of ``paths`` held by a file left alone (see the
    module docstring). The write checks again (with every path).

    Raises
    ------
    ConfigError
        On ``option``, naming the file in the way.
    """
    out = Path(out)
    paths = list(paths)
    _check_listable(paths, option)
    if _existing_folder(out, option):
        _check_paths(out, _owned(out, read_manifest(out, option)), paths, option)


def write_folder(out: Path, files: Mapping[str, bytes], option: str = "-o") -> None:
    """Write one command's output ``files`` (relative POSIX path -> bytes) into ``out``.

    The files this command's previous run left unchanged in ``out`` are replaced or, when
    no longer produced, removed; every other file stays (module docstring). ``out`` and
    its parents are created when missing. The manifest lists exactly ``files`` afterwards.

    Raises
    ------
    ConfigError
        On ``option``: ``out`` is a file, its manifest is unreadable, or a path of
        ``files`` is held by a file tflm-codegen did not write.
    TflmError
        The folder cannot be written.
    """
    out = Path(out)
    _check_names(files)
    manifest = {relative: _digest(content) for relative, content in files.items()}
    content = {**files, MANIFEST: _manifest_bytes(manifest)}
    if not _existing_folder(out, option):
        _write_new_folder(out, content)
        return
    owned = _owned(out, read_manifest(out, option))
    _check_paths(out, owned, files, option)
    stale = sorted(set(owned) - set(files))
    _commit(out, content, stale)


def write_files(files: Mapping[Path, bytes], option: str = "-o", record: bool = True) -> None:
    """Write each ``path -> bytes``; with ``record``, as tflm-codegen's own files.

    ``record``: the files join their folder's manifest (its other entries are kept); an
    existing file at a path is replaced only when the manifest lists it unchanged (module
    docstring). Without ``record`` (a file the user takes over, as ``tflm-codegen init``
    writes) existing files are replaced and no manifest is written. Either way every file
    is complete on disk before the first is moved in, and a failure leaves all
    destinations as they were (per folder). Parent folders are created.

    Raises
    ------
    ConfigError
        On ``option`` (``record``): a path is held by a file tflm-codegen did not write.
    TflmError
        A destination cannot be written.
    """
    groups: dict[Path, dict[str, bytes]] = {}
    for path, content in files.items():
        path = Path(path)
        groups.setdefault(path.parent, {})[path.name] = content
    merged: dict[Path, dict[str, bytes]] = {}
    for folder, group in groups.items():
        if record:
            _check_listable(group, option)
        if record and _existing_folder(folder, option):
            owned = _owned(folder, read_manifest(folder, option))
            _check_paths(folder, owned, group, option)
            manifest = {**owned, **{name: _digest(c) for name, c in group.items()}}
            group = {**group, MANIFEST: _manifest_bytes(manifest)}
        elif record:
            group = {**group, MANIFEST: _manifest_bytes(
                {name: _digest(c) for name, c in group.items()})}
        merged[folder] = group
    for folder, group in merged.items():
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise TflmError(f"{folder}: cannot be created ({exc.strerror}); a writable folder "
                            "is allowed") from None
        _commit(folder, group, [])


def _check_names(files: Mapping[str, bytes]) -> None:
    for relative in files:
        if _relative(relative) != relative or relative == MANIFEST:
            raise ValueError(f"not a plain relative output path: {relative!r}")


def _write_new_folder(out: Path, files: Mapping[str, bytes]) -> None:
    """Build ``out`` as a temporary sibling and rename it into place."""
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
        os.rename(staging, out)
    except OSError as exc:
        raise TflmError(f"{out}: cannot be written ({exc.strerror}); a writable folder "
                        "is allowed") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _commit(folder: Path, files: Mapping[str, bytes], remove: Iterable[str]) -> None:
    """Put ``files`` into the existing ``folder`` and take ``remove`` out, all or nothing.

    Every new file is written into a temporary folder inside ``folder`` first; then each
    file to replace or remove is renamed aside into it and each new one renamed into place
    (the manifest, last in ``files``, last). A failure renames everything back.
    """
    try:
        staging = Path(tempfile.mkdtemp(prefix=".tflm-codegen-", dir=folder))
    except OSError as exc:
        raise TflmError(f"{folder}: cannot be written ({exc.strerror}); a writable folder "
                        "is allowed") from None
    done: list[tuple[Path, Path]] = []
    created: list[Path] = []
    removed = [folder / relative for relative in remove]
    try:
        new = {}
        for index, (relative, content) in enumerate(files.items()):
            new[relative] = staging / f"new{index}"
            new[relative].write_bytes(content)
            new[relative].chmod(0o644)
        for index, path in enumerate(removed):
            _rename(path, staging / f"stale{index}", done)
        for index, (relative, staged) in enumerate(new.items()):
            target = folder / relative
            _make_parents(target.parent, folder, created)
            if target.exists():
                _rename(target, staging / f"old{index}", done)
            _rename(staged, target, done)
    except BaseException as exc:
        _undo(done, created)
        if isinstance(exc, OSError):
            raise TflmError(f"{folder}: cannot be written ({exc.strerror}); a writable "
                            "folder is allowed") from None
        raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    _prune(folder, removed)


def _undo(done: list[tuple[Path, Path]], created: list[Path]) -> None:
    """Rename back what :func:`_commit` renamed and remove the folders it created."""
    for source, target in reversed(done):
        with contextlib.suppress(OSError):
            os.rename(target, source)
    for path in reversed(created):
        with contextlib.suppress(OSError):
            path.rmdir()


def _rename(source: Path, target: Path, done: list[tuple[Path, Path]]) -> None:
    os.rename(source, target)
    done.append((source, target))


def _make_parents(parent: Path, folder: Path, created: list[Path]) -> None:
    """Create the missing folders from ``folder`` down to ``parent``, noting each one."""
    missing = []
    while parent != folder and not parent.is_dir():
        missing.append(parent)
        parent = parent.parent
    for path in reversed(missing):
        path.mkdir()
        created.append(path)


def _prune(folder: Path, removed: Iterable[Path]) -> None:
    """Remove the folders that removing stale files left empty (up to ``folder``)."""
    for path in removed:
        parent = path.parent
        while parent != folder and parent.is_dir() and not any(parent.iterdir()):
            parent.rmdir()
            parent = parent.parent
