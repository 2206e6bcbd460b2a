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
existing folder, every new file is first written into a staging folder inside it
(``.tflm-codegen-XXXX``) with a journal of the renames to come; then the files to replace
or remove are moved aside, the new ones moved in, the manifest last; a failure moves
everything back. Only then is the staging folder deleted. A run killed on the way (power
loss, SIGKILL) leaves its staging folder: the next write into the folder reads its journal
and finishes the commit when the manifest was moved in, else moves everything back, so the
folder holds the old or the new output, never a mix. On a refusal or a failure nothing is
changed.

Safe: a path is never written, replaced or removed through a symbolic link inside the
folder (a link where the output needs a folder or a file is refused); one run at a time
writes a folder (a ``flock`` on it; a second run is refused with one line, as is a run
whose new folder another run created meanwhile); files and folders get the modes the
umask allows.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import glob
import hashlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path, PurePosixPath

from tflm_codegen.errors import ConfigError, TflmError

__all__ = ["MANIFEST", "check_output", "read_manifest", "settle_folder", "write_files",
           "write_folder"]

MANIFEST = ".tflm-codegen-manifest"
"""File name of the manifest in every folder tflm-codegen writes into."""

_HEADER = (f"# Files written by tflm-codegen (SHA-256, path). It replaces or removes only "
           f"these, while unchanged. Check: sha256sum -c {MANIFEST}\n")
_LINE = re.compile(r"([0-9a-f]{64})  (\S.*)")
_STAGING = ".tflm-codegen-"
"""Prefix of the staging folder of a commit inside an existing folder."""
_JOURNAL = "journal"
"""The staging folder's list of the commit's renames (JSON), written before the first."""
_STAGED = re.compile(r"(?:new|old|stale)[0-9]+|journal(?:\.tmp)?")
"""Names a staging folder holds (anything else: not a staging folder of ours)."""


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
            if (_link_on_the_way(folder, relative) is None and path.is_file()
                    and _digest(path.read_bytes()) == digest):
                owned[relative] = digest
    return owned


def _link_on_the_way(folder: Path, relative: str) -> Path | None:
    """The first symbolic link among ``folder/relative`` and its folders below ``folder``."""
    path = folder
    for part in PurePosixPath(relative).parts:
        path = path / part
        if path.is_symlink():
            return path
    return None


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
        link = _link_on_the_way(folder, relative)
        if link is not None:
            raise ConfigError(option, f"{link} is a symbolic link where the output needs a "
                              "folder or a file (tflm-codegen writes through no link)",
                              "a folder without links on the output's paths is allowed")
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
    else:
        _check_creatable(out)


def _check_creatable(out: Path) -> None:
    """Refuse now a folder that cannot be created: a probe folder is made (and removed) in
    its nearest existing parent."""
    ancestor = Path(os.path.abspath(out)).parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    try:
        os.rmdir(tempfile.mkdtemp(prefix=f"{_STAGING}probe-", dir=ancestor))
    except OSError as exc:
        raise TflmError(f"{out}: cannot be created ({exc.strerror} in {ancestor}); a "
                        "writable folder is allowed") from None


def write_folder(out: Path, files: Mapping[str, bytes], option: str = "-o") -> None:
    """Write one command's output ``files`` (relative POSIX path -> bytes) into ``out``.

    The files this command's previous run left unchanged in ``out`` are replaced or, when
    no longer produced, removed; every other file stays (module docstring). ``out`` and
    its parents are created when missing. The manifest lists exactly ``files`` afterwards.

    Raises
    ------
    ConfigError
        On ``option``: ``out`` is a file, its manifest is unreadable, a path of ``files``
        is held by a file tflm-codegen did not write or by a link, or another run is
        writing ``out``.
    TflmError
        The folder cannot be written.
    """
    out = Path(out)
    _check_names(files)
    manifest = {relative: _digest(content) for relative, content in files.items()}
    content = {**files, MANIFEST: _manifest_bytes(manifest)}
    if not _existing_folder(out, option):
        _write_new_folder(out, content, option)
        return
    with _locked(out, option):
        _recover(out)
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
        On ``option`` (``record``): a path is held by a file tflm-codegen did not write;
        (always) a link is on a path, or another run is writing the folder.
    TflmError
        A destination cannot be written.
    """
    groups: dict[Path, dict[str, bytes]] = {}
    for path, content in files.items():
        path = Path(path)
        groups.setdefault(path.parent, {})[path.name] = content
    for folder, group in groups.items():
        if record:
            _check_listable(group, option)
        if not _existing_folder(folder, option):
            try:
                folder.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise TflmError(f"{folder}: cannot be created ({exc.strerror}); a writable "
                                "folder is allowed") from None
        with _locked(folder, option):
            _recover(folder)
            owned = _owned(folder, read_manifest(folder, option)) if record else {}
            if record:
                _check_paths(folder, owned, group, option)
                manifest = {**owned, **{name: _digest(c) for name, c in group.items()}}
                group = {**group, MANIFEST: _manifest_bytes(manifest)}
            else:
                for name in group:
                    if (folder / name).is_symlink():
                        raise ConfigError(option, f"{folder / name} is a symbolic link "
                                          "(tflm-codegen writes through no link)",
                                          "a path that is no link is allowed")
            _commit(folder, group, [])


def _check_names(files: Mapping[str, bytes]) -> None:
    for relative in files:
        if _relative(relative) != relative or relative == MANIFEST:
            raise ValueError(f"not a plain relative output path: {relative!r}")


def _modes() -> tuple[int, int]:
    """(file, folder) modes the process's umask allows of 0o666 and 0o777."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask, 0o777 & ~mask


_ONE_RUN = "one run at a time per folder is allowed (run again when it has finished)"


@contextlib.contextmanager
def _locked(folder: Path, option: str) -> Iterator[None]:
    """Hold the lock of writes into the existing ``folder`` (an exclusive ``flock`` on
    it); another holder: a :class:`ConfigError` on ``option``. (Two runs creating the
    same new folder meet at its final rename, :func:`_write_new_folder`.)"""
    try:
        fd = _flock(folder)
    except OSError as exc:
        raise TflmError(f"{folder}: cannot be written ({exc.strerror}); a writable folder "
                        "is allowed") from None
    if fd is None:
        raise ConfigError(option, f"{folder} is being written by another tflm-codegen run",
                          _ONE_RUN)
    try:
        yield
    finally:
        os.close(fd)


def _flock(folder: Path) -> int | None:
    """An exclusive ``flock`` on the existing ``folder``: its descriptor, or None while
    another process holds it."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    return fd


def _write_new_folder(out: Path, files: Mapping[str, bytes], option: str) -> None:
    """Build ``out`` as a temporary sibling and rename it into place (refused when another
    run created ``out`` meanwhile). The sibling is locked while it is built, so the
    siblings of killed runs (no lock) are told from a live run's and removed."""
    file_mode, folder_mode = _modes()
    prefix = f".{out.name}{_STAGING}new-"
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        for stale in out.parent.glob(f"{glob.escape(prefix)}*"):
            if stale.is_dir() and not stale.is_symlink() and (fd := _flock(stale)) is not None:
                shutil.rmtree(stale, ignore_errors=True)
                os.close(fd)
        staging = Path(tempfile.mkdtemp(prefix=prefix, dir=out.parent))
        lock = _flock(staging)
    except OSError as exc:
        raise TflmError(f"{out}: cannot be created ({exc.strerror}); a writable folder "
                        "is allowed") from None
    try:
        for relative, content in files.items():
            path = staging / relative
            _make_parents(path.parent, staging, [], folder_mode)
            path.write_bytes(content)
            path.chmod(file_mode)
        staging.chmod(folder_mode)
        os.rename(staging, out)
    except OSError as exc:
        if exc.errno in (errno.EEXIST, errno.ENOTEMPTY) and out.is_dir():
            raise ConfigError(option, f"{out} was created by another tflm-codegen run "
                              "meanwhile", _ONE_RUN) from None
        raise TflmError(f"{out}: cannot be written ({exc.strerror}); a writable folder "
                        "is allowed") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if lock is not None:
            os.close(lock)


def _commit(folder: Path, files: Mapping[str, bytes], remove: Iterable[str]) -> None:
    """Put ``files`` into the existing ``folder`` and take ``remove`` out, all or nothing.

    Every new file is written into a staging folder inside ``folder`` first, then the
    journal of the renames; then each file to replace or remove is renamed aside into it
    and each new one renamed into place (the manifest, last in ``files``, last). A failure
    renames everything back; a kill leaves the staging folder to :func:`_recover`.
    """
    file_mode, folder_mode = _modes()
    try:
        staging = Path(tempfile.mkdtemp(prefix=_STAGING, dir=folder))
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
            new[relative].chmod(file_mode)
        _write_journal(staging, [*(["stale", i, r] for i, r in enumerate(remove)),
                                 *(["new", i, r] for i, r in enumerate(files))])
        for index, path in enumerate(removed):
            _rename(path, staging / f"stale{index}", done)
        for index, (relative, staged) in enumerate(new.items()):
            target = folder / relative
            _make_parents(target.parent, folder, created, folder_mode)
            if target.exists() or target.is_symlink():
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


def _write_journal(staging: Path, plan: list[list]) -> None:
    """The plan of renames, on disk before the first rename (written whole, then renamed)."""
    draft = staging / f"{_JOURNAL}.tmp"
    with open(draft, "w", encoding="utf-8") as stream:
        json.dump(plan, stream)
        stream.flush()
        os.fsync(stream.fileno())
    os.rename(draft, staging / _JOURNAL)


def settle_folder(folder: Path, option: str) -> None:
    """Before a command reads a folder tflm-codegen wrote (``replay``'s firmware folder,
    ``hil --firmware``): finish or undo the commit of a run killed while writing it, under
    the folder's lock, so the reader sees the old output or the new one, never a mix.

    Raises
    ------
    ConfigError
        On ``option``: another run is writing the folder.
    TflmError
        The interrupted commit cannot be recovered here (e.g. a folder the reader may not
        write); the message says what to do.
    """
    folder = Path(folder)
    if not folder.is_dir() or not any(folder.glob(f"{glob.escape(_STAGING)}*")):
        return
    with _locked(folder, option):
        _recover(folder)


def _recover(folder: Path) -> None:
    """Finish or undo the commit of a killed run from each staging folder it left.

    Without a journal nothing was renamed yet: the staging folder goes. With one, the
    commit is finished when its last staged file (the manifest) was moved in, else each
    rename is undone in reverse; either way the staging folder goes. A folder whose name
    looks like ours but holds other names is not ours and stays.
    """
    for staging in sorted(folder.glob(f"{glob.escape(_STAGING)}*")):
        try:
            if (staging.is_symlink() or not staging.is_dir()
                    or not all(_STAGED.fullmatch(p.name) for p in staging.iterdir())):
                continue
            journal = staging / _JOURNAL
            plan = json.loads(journal.read_text(encoding="utf-8")) if journal.is_file() else []
            news = [index for kind, index, _ in plan if kind == "new"]
            if news and (staging / f"new{news[-1]}").exists():
                _roll_back(folder, staging, plan)
        except (OSError, ValueError) as exc:
            raise TflmError(f"{staging}: the staging folder of an interrupted run cannot be "
                            f"recovered ({exc}); moving it out of {folder} is required"
                            ) from None
        shutil.rmtree(staging, ignore_errors=True)


def _roll_back(folder: Path, staging: Path, plan: list[list]) -> None:
    """Undo the renames of ``plan`` that happened (the files' presence says which)."""
    for kind, index, relative in reversed(plan):
        if _relative(relative) != relative or _link_on_the_way(folder, relative) is not None:
            raise ValueError(f"its journal names {relative!r}, not a path inside the folder")
        target = folder / relative
        if kind == "new":
            staged, old = staging / f"new{index}", staging / f"old{index}"
            if not staged.exists() and (target.exists() or target.is_symlink()):
                os.rename(target, staged)                    # the new file goes back out
            if old.exists() or old.is_symlink():
                os.rename(old, target)
        elif (stale := staging / f"stale{index}").exists() or stale.is_symlink():
            os.rename(stale, target)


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


def _make_parents(parent: Path, folder: Path, created: list[Path], mode: int) -> None:
    """Create the missing folders from ``folder`` down to ``parent`` with ``mode``,
    noting each one."""
    missing = []
    while parent != folder and not parent.is_dir():
        missing.append(parent)
        parent = parent.parent
    for path in reversed(missing):
        path.mkdir()
        path.chmod(mode)
        created.append(path)


def _prune(folder: Path, removed: Iterable[Path]) -> None:
    """Remove the folders that removing files left empty (up to ``folder``; no link)."""
    for path in removed:
        parent = path.parent
        while (parent != folder and parent.is_dir() and not parent.is_symlink()
               and not any(parent.iterdir())):
            parent.rmdir()
            parent = parent.parent
