"""Run commands inside User-Mode Linux with real kernel SocketCAN (the ``uml`` HIL lane).

Kernels without CAN support (``socket.AF_CAN`` fails with ``EAFNOSUPPORT``, ``ip link add
vcan0 type vcan`` is refused) cannot host the vcan tests. Debian's ``user-mode-linux``
package ships a Linux kernel that runs as an ordinary host process, with CAN, vcan and
CAN raw/BCM as modules. This module sets it up and runs commands inside it:

* :func:`ensure_uml` downloads the package with ``apt-get download`` (no install), pinned
  by version and SHA-256 (:data:`PACKAGE_VERSION`, :data:`PACKAGE_SHA256`), unpacks it with
  ``dpkg-deb -x`` into a cache folder (``$TFLM_UML_DIR``, default
  ``~/.cache/tflm-codegen/uml``), adds the ``lib/modules/<release>`` tree that
  ``modprobe -d`` expects and writes a manifest of every file's SHA-256. Later calls
  check the cache against the manifest (about 0.8 s for its 116 MB) and refuse a cache
  folder that another user could write: the kernel it holds runs with the caller's rights
  and the host's root file system.
* :func:`run_in_uml` boots the kernel with the host's ``/`` as its root file system
  (hostfs), an init script that mounts ``/proc``, ``/sys``, ``/dev``, ``/dev/pts`` and
  ``/dev/shm``, brings up ``lo``, loads the CAN modules, creates ``vcan0`` (up), then runs
  the command in the caller's working folder and environment. The command's standard
  output and error go to files on the shared root and come back in :class:`UmlResult`
  (the kernel's console log is kept apart); its exit status is written to a file too,
  since ``linux.uml`` itself always exits 0. Boot to power-off takes about 2 s.
* :func:`kernel_has_vcan` tells whether the running kernel already has ``vcan0``, and
  :func:`choose_lane` picks ``"vcan"`` (native) or ``"uml"``.

Command line (exit status = the command's)::

    python -m tflm_codegen.firmware_sim.hil.uml [--timeout S] [--console] -- COMMAND [ARG...]

Inside UML the host root is mounted read-write as root: run only the project's own
commands there. Interpreter start-up through a pyenv shim costs about 2.5 s in UML, so the
folder of the running interpreter is put before any ``.../shims`` entry of ``PATH``
(``python`` and ``pytest`` then resolve to the real binaries).
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import hashlib
import json
import os
import re
import shlex
import shutil
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import IO

from tflm_codegen.firmware_sim.hil.modes import Lane

__all__ = [
    "CACHE_ENV",
    "DEFAULT_INTERFACES",
    "DEFAULT_MODULES",
    "PACKAGE",
    "PACKAGE_SHA256",
    "PACKAGE_VERSION",
    "UmlError",
    "UmlInstall",
    "UmlResult",
    "UmlSetupError",
    "choose_lane",
    "default_cache_dir",
    "ensure_uml",
    "init_script",
    "kernel_has_vcan",
    "main",
    "run_in_uml",
    "setup_notice",
    "uml_command",
]

StrPath = str | PathLike[str]

PACKAGE = "user-mode-linux"
"""Debian package that provides ``linux.uml`` and its modules."""

PACKAGE_VERSION = "6.1um4+b13"
"""The package version the lane runs (Debian 12's; ``apt-get download PACKAGE=VERSION``)."""

PACKAGE_SHA256 = "0ce700f835c385ab09860ad33137817402403a29e424177510244bd75a81c687"
"""SHA-256 of ``user-mode-linux_6.1um4+b13_amd64.deb`` as the Debian archive lists it."""

CACHE_ENV = "TFLM_UML_DIR"
"""Environment variable overriding the cache folder of :func:`ensure_uml`."""

DEFAULT_MODULES: tuple[str, ...] = ("vcan", "can-raw", "can-bcm")
"""Kernel modules loaded at boot (``can`` and ``can-dev`` come in as dependencies)."""

DEFAULT_INTERFACES: tuple[str, ...] = ("vcan0",)
"""vcan interfaces created and brought up at boot."""

_KERNEL = Path("usr/bin/linux.uml")
_MODULES = Path("usr/lib/uml/modules")
_MARKER = ".tflm-uml-complete"
_SHADOWED = (Path("/proc"), Path("/sys"), Path("/dev"))
_IFF_UP = 0x1
_SETUP_FAILED = "setup-error"


class UmlError(RuntimeError):
    """User-Mode Linux could not run the command (boot failure, setup failure, timeout).

    Parameters
    ----------
    message : str
        What went wrong.
    console : str
        The kernel's console log up to then, appended to the message when not empty.
    """

    def __init__(self, message: str, console: str = ""):
        self.console = console
        tail = "\n".join(console.rstrip().splitlines()[-25:])
        super().__init__(message + (f"\nUML console (last lines):\n{tail}" if tail else ""))


class UmlSetupError(UmlError):
    """The UML kernel cannot be installed or found; the message names what to install."""


@dataclass(frozen=True)
class UmlInstall:
    """An unpacked UML kernel and its module tree.

    Attributes
    ----------
    kernel : Path
        The ``linux.uml`` executable.
    module_root : Path
        Folder for ``modprobe -d``: holds ``lib/modules/<release>``.
    release : str
        Kernel release (``uname -r`` inside UML), e.g. ``6.1.176``.
    cache_dir : Path
        Cache folder; per-run folders are made under ``<cache_dir>/runs``.
    """

    kernel: Path
    module_root: Path
    release: str
    cache_dir: Path


@dataclass(frozen=True)
class UmlResult:
    """Outcome of one command run inside UML.

    Attributes
    ----------
    returncode : int
        The command's exit status (128 + n when killed by signal n, 127 when not found).
    stdout, stderr : str
        The command's output.
    console : str
        Kernel console log of the whole boot.
    wall_time : float
        Host wall-clock time from start to power-off (s).
    """

    returncode: int
    stdout: str
    stderr: str
    console: str
    wall_time: float


# --------------------------------------------------------------------------- lane choice


def kernel_has_vcan(interface: str = "vcan0") -> bool:
    """Whether the running kernel has SocketCAN and ``interface`` exists and is up.

    Parameters
    ----------
    interface : str
        CAN interface name.

    Returns
    -------
    bool
        True when a raw CAN socket can be bound to ``interface`` and the link is up.
    """
    if not hasattr(socket, "AF_CAN"):
        return False
    try:
        with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as sock:
            sock.bind((interface,))
    except OSError:
        return False
    try:
        flags = Path(f"/sys/class/net/{interface}/flags").read_text()
    except OSError:
        return True
    return bool(int(flags, 16) & _IFF_UP)


def choose_lane(interface: str = "vcan0") -> Lane:
    """``"vcan"`` when the kernel has ``interface`` natively, else ``"uml"``."""
    return "vcan" if kernel_has_vcan(interface) else "uml"


# --------------------------------------------------------------------------- install


def default_cache_dir() -> Path:
    """``$TFLM_UML_DIR``, else ``$XDG_CACHE_HOME/tflm-codegen/uml`` (``~/.cache`` default)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "tflm-codegen" / "uml"


def setup_notice(cache_dir: StrPath | None = None) -> str | None:
    """What :func:`ensure_uml` would fetch and where, or None when the cache is complete.

    E.g. ``fetches Debian's user-mode-linux package (apt-get download; apt-get update
    first, as root, if apt has no list of it) and unpacks it into
    /root/.cache/tflm-codegen/uml (about 120 MB; $TFLM_UML_DIR moves it)``.
    """
    cache = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    if _manifest(cache.absolute() / "root") is not None:
        return None
    return (f"fetches Debian's {PACKAGE} package (apt-get download; apt-get update first, as "
            f"root, if apt has no list of it) and unpacks it into {cache.absolute()} (about "
            f"120 MB; ${CACHE_ENV} moves it)")


def ensure_uml(cache_dir: StrPath | None = None) -> UmlInstall:
    """Download and unpack Debian's UML kernel into a cache folder, once.

    Parameters
    ----------
    cache_dir : path, optional
        Cache folder; default :func:`default_cache_dir`. It must not lie under ``/proc``,
        ``/sys`` or ``/dev``, which UML mounts afresh.

    Returns
    -------
    UmlInstall
        Kernel, module tree and release.

    Raises
    ------
    UmlSetupError
        If apt-get or dpkg-deb is missing, the pinned package cannot be downloaded (even
        after ``apt-get update`` when running as root) or its SHA-256 is not the pinned one,
        a file of the cache no longer matches its manifest, the cache folder is writable
        by another user, or ``modprobe``/``ip`` are missing on the host (packages ``kmod``,
        ``iproute2``), which the guest runs from the shared root.
    """
    cache = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    cache = cache.absolute()
    _check_not_shadowed(cache, "UML cache folder")
    _require_guest_tools()
    cache.mkdir(mode=0o700, parents=True, exist_ok=True)
    _check_private(cache)
    root = cache / "root"
    with _locked(cache / ".lock"):
        manifest = _manifest(root)
        if manifest is None:
            _install(cache, root)
        else:
            _verify(root, manifest)
    return _install_of(cache, root)


def _check_private(folder: Path) -> None:
    """Refuse a cache folder (or one of its parents) that another user may write to.

    A parent with the sticky bit (``/tmp``) is fine: others cannot rename what is ours.
    """
    for path in (folder, *folder.parents):
        info = path.lstat()
        sticky = bool(info.st_mode & stat.S_ISVTX)
        foreign = info.st_uid not in (0, os.geteuid())
        writable = bool(info.st_mode & (stat.S_IWGRP | stat.S_IWOTH))
        if foreign or (writable and not (sticky and path != folder)):
            raise UmlSetupError(
                f"UML cache folder {folder}: {path} is "
                + ("owned by another user" if foreign else "writable by other users")
                + "; the kernel it holds runs with your rights, so a folder only you (or "
                f"root) can write is required (chmod go-w, or another ${CACHE_ENV})")


def _manifest(root: Path) -> dict[str, str] | None:
    """The file → SHA-256 manifest of a complete install, None when there is none (also
    for a cache of an earlier version of this module, whose marker held no manifest)."""
    try:
        record = json.loads((root / _MARKER).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("sha256") != PACKAGE_SHA256:
        return None
    files = record.get("files")
    return files if isinstance(files, dict) and files else None


def _tree_hashes(root: Path) -> dict[str, str]:
    """SHA-256 of every regular file under ``root`` (relative POSIX paths; the marker and
    the relative links of :func:`_link_module_tree` left out)."""
    hashes = {}
    for path in sorted(root.rglob("*")):
        if path.is_file() and not path.is_symlink() and path.name != _MARKER:
            with path.open("rb") as handle:
                hashes[path.relative_to(root).as_posix()] = hashlib.file_digest(
                    handle, "sha256").hexdigest()
    return hashes


def _verify(root: Path, manifest: dict[str, str]) -> None:
    found = _tree_hashes(root)
    changed = sorted(set(manifest) ^ set(found)
                     | {name for name in manifest if found.get(name) != manifest[name]})
    if changed:
        raise UmlSetupError(
            f"the UML cache {root} no longer matches the manifest of {PACKAGE} "
            f"{PACKAGE_VERSION} ({len(changed)} file(s) differ, e.g. {changed[0]}); delete "
            f"{root} to fetch it again")


def _check_not_shadowed(path: Path, what: str) -> None:
    for shadowed in _SHADOWED:
        if path == shadowed or shadowed in path.parents:
            raise UmlSetupError(f"{what} {path} lies under {shadowed}, which UML mounts afresh; "
                                f"choose another folder (e.g. via ${CACHE_ENV})")


def _require_guest_tools() -> None:
    for tool, package in (("modprobe", "kmod"), ("ip", "iproute2")):
        if _which(tool) is None:
            raise UmlSetupError(f"{tool} not found; the UML guest runs it from the host's root "
                                f"file system: install it with `apt-get install {package}`")


def _which(tool: str) -> str | None:
    path = os.pathsep.join([os.environ.get("PATH", ""), "/usr/sbin", "/sbin"])
    return shutil.which(tool, path=path)


@contextlib.contextmanager
def _locked(lock_file: Path) -> Iterator[None]:
    with lock_file.open("a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _install(cache: Path, root: Path) -> None:
    """Download, unpack and link the module tree; the finished tree replaces ``root``."""
    for tool, hint in (("apt-get", "apt"), ("dpkg-deb", "dpkg")):
        if _which(tool) is None:
            raise UmlSetupError(
                f"{tool} not found: the uml lane unpacks Debian's {PACKAGE} package and needs a "
                f"Debian/Ubuntu host with {hint} (or unpack {PACKAGE}'s .deb into {root} and "
                f"create {root / _MARKER} yourself)")
    with tempfile.TemporaryDirectory(prefix="download-", dir=cache) as tmp:
        deb = _download(Path(tmp))
        with deb.open("rb") as handle:
            digest = hashlib.file_digest(handle, "sha256").hexdigest()
        if digest != PACKAGE_SHA256:
            raise UmlSetupError(f"{deb.name} has SHA-256 {digest}, not the pinned "
                                f"{PACKAGE_SHA256} of {PACKAGE} {PACKAGE_VERSION}; refusing "
                                "to run it")
        staging = Path(tmp) / "root"
        _run(["dpkg-deb", "-x", str(deb), str(staging)], f"unpacking {deb.name}")
        _link_module_tree(staging)
        record = {"package": PACKAGE, "version": PACKAGE_VERSION, "sha256": digest,
                  "files": _tree_hashes(staging)}
        (staging / _MARKER).write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
        if root.exists():
            shutil.rmtree(root)
        staging.rename(root)


def _download(folder: Path) -> Path:
    """``apt-get download`` the pinned version into ``folder``; one ``apt-get update`` if
    needed."""
    cmd = ["apt-get", "download", "-q", f"{PACKAGE}={PACKAGE_VERSION}"]
    first = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, check=False)
    if first.returncode != 0:
        if os.geteuid() != 0:
            raise UmlSetupError(
                f"`apt-get download {PACKAGE}` failed (not root, so no `apt-get update` was "
                f"tried); run `apt-get update` as root, or install {PACKAGE}:\n"
                f"{first.stderr.strip()}")
        _run(["apt-get", "update", "-q"], "apt-get update")
        _run(cmd, f"apt-get download {PACKAGE}={PACKAGE_VERSION} (is that version in your "
                  f"apt sources? Debian 12 ships it for amd64)", cwd=folder)
    debs = sorted(folder.glob(f"{PACKAGE}_*.deb"))
    if not debs:
        raise UmlSetupError(f"apt-get download {PACKAGE} left no .deb in {folder}")
    return debs[-1]


def _run(cmd: Sequence[str], what: str, cwd: Path | None = None) -> None:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise UmlSetupError(f"{what} failed (exit status {proc.returncode}): "
                            f"{(proc.stderr or proc.stdout).strip()}")


def _link_module_tree(root: Path) -> None:
    """``root/lib/modules/<release>`` → ``root/usr/lib/uml/modules/<release>`` (relative)."""
    releases = _releases(root)
    target = root / "lib" / "modules"
    target.mkdir(parents=True, exist_ok=True)
    for release in releases:
        link = target / release
        if not link.exists():
            link.symlink_to(Path("..", "..", _MODULES, release))


def _releases(root: Path) -> list[str]:
    modules = root / _MODULES
    releases = sorted(p.name for p in modules.glob("*") if (p / "modules.dep").is_file())
    if not releases:
        raise UmlSetupError(f"no kernel modules found under {modules}: is {PACKAGE} unpacked?")
    return releases


def _install_of(cache: Path, root: Path) -> UmlInstall:
    kernel = root / _KERNEL
    if not os.access(kernel, os.X_OK):
        raise UmlSetupError(f"{kernel} is missing or not executable; delete {root} to retry")
    release = _releases(root)[-1]
    vcan = list((root / _MODULES / release).rglob("vcan.ko*"))
    if not vcan:
        raise UmlSetupError(f"the UML kernel {release} in {root} ships no vcan module")
    return UmlInstall(kernel=kernel, module_root=root, release=release, cache_dir=cache)


# --------------------------------------------------------------------------- run


def _q(value: StrPath) -> str:
    return shlex.quote(str(value))


def init_script(
    install: UmlInstall,
    run_dir: Path,
    command: Sequence[str],
    cwd: Path,
    env: Mapping[str, str],
    modules: Sequence[str] = DEFAULT_MODULES,
    interfaces: Sequence[str] = DEFAULT_INTERFACES,
) -> str:
    """The ``/bin/sh`` init script (PID 1 inside UML) for one command.

    Parameters
    ----------
    install : UmlInstall
        Kernel and module tree.
    run_dir : Path
        Folder on the shared root for the command's output and status files.
    command : sequence of str
        The command; it runs with ``env -i`` and exactly ``env``, stdin from /dev/null.
    cwd : Path
        Working folder of the command.
    env : mapping
        Its environment.
    modules, interfaces : sequence of str
        Kernel modules to load and vcan interfaces to create.

    Returns
    -------
    str
        Script text. A setup failure writes ``setup-error`` (with the log in ``setup.log``)
        instead of ``status``; either way the guest syncs and powers off.
    """
    log = _q(run_dir / "setup.log")
    setup = [
        "mount -t proc proc /proc",
        "mount -t sysfs sysfs /sys",
        "mountpoint -q /dev || mount -t devtmpfs devtmpfs /dev",
        "mkdir -p /dev/pts /dev/shm",
        "mount -t devpts devpts /dev/pts",
        "mount -t tmpfs tmpfs /dev/shm",
        "ip link set dev lo up",
        *(f"modprobe -d {_q(install.module_root)} {_q(m)}" for m in modules),
        *(f"ip link add dev {_q(i)} type vcan && ip link set dev {_q(i)} up" for i in interfaces),
    ]
    checked = "\n".join(f"{{ {step}; }} >>{log} 2>&1 || fail {_q(step)}" for step in setup)
    env_words = " ".join(_q(f"{k}={v}") for k, v in sorted(env.items()) if "=" not in k and k)
    run = (f"cd {_q(cwd)} >>{log} 2>&1 || fail {_q(f'cd {cwd}')}\n"
           f"env -i {env_words} {shlex.join(command)} </dev/null "
           f">{_q(run_dir / 'stdout')} 2>{_q(run_dir / 'stderr')}\n"
           f"echo $? >{_q(run_dir / 'status.tmp')} && mv {_q(run_dir / 'status.tmp')} "
           f"{_q(run_dir / 'status')}")
    return f"""#!/bin/sh
# init of one tflm-codegen UML run (generated by tflm_codegen.firmware_sim.hil.uml)
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
halt_now() {{
    sync
    poweroff -f >/dev/null 2>&1
    echo o >/proc/sysrq-trigger
    sleep 60
}}
fail() {{
    echo "setup step failed: $1" >>{log}
    echo "$1" >{_q(run_dir / _SETUP_FAILED)}
    halt_now
}}
{checked}
{run}
halt_now
"""


def _guest_env(env: Mapping[str, str] | None) -> dict[str, str]:
    """The command's environment; pyenv-style shim folders on PATH lose to the interpreter's."""
    result = dict(os.environ if env is None else env)
    path = result.get("PATH", "")
    entries = path.split(os.pathsep) if path else []
    shims = [i for i, entry in enumerate(entries) if Path(entry).name == "shims"]
    interpreter_dir = str(Path(sys.executable).parent)
    if shims and interpreter_dir not in entries[: shims[0]]:
        entries.insert(shims[0], interpreter_dir)
        result["PATH"] = os.pathsep.join(entries)
    return result


def uml_command(install: UmlInstall, script: Path, run_dir: Path, mem: str = "1G") -> list[str]:
    """The ``linux.uml`` command line that boots the host root with ``script`` as init."""
    return [
        str(install.kernel), f"mem={mem}", "root=/dev/root", "rootfstype=hostfs", "rootflags=/",
        "rw", f"init={script}", "con0=fd:0,fd:1", "con=null", f"uml_dir={run_dir / 'uml'}",
        f"umid=tflm-{run_dir.name}",
    ]


def run_in_uml(
    command: Sequence[str],
    cwd: StrPath | None = None,
    env: Mapping[str, str] | None = None,
    timeout: float = 600.0,
    install: UmlInstall | None = None,
    stream: bool = False,
    mem: str = "1G",
    modules: Sequence[str] = DEFAULT_MODULES,
    interfaces: Sequence[str] = DEFAULT_INTERFACES,
) -> UmlResult:
    """Boot UML with vcan up, run ``command`` inside it and return its status and output.

    Parameters
    ----------
    command : sequence of str
        Program and arguments (no shell; use ``["sh", "-c", ...]`` for one).
    cwd : path, optional
        Working folder inside UML (the same path as on the host); default the current one.
    env : mapping, optional
        Environment of the command; default ``os.environ``. A pyenv ``shims`` folder on
        ``PATH`` gets the running interpreter's folder put before it.
    timeout : float
        Wall-clock limit for boot, command and power-off (s).
    install : UmlInstall, optional
        From :func:`ensure_uml`; default ``ensure_uml()``.
    stream : bool
        Also copy the command's output to ``sys.stdout``/``sys.stderr`` while it runs.
    mem : str
        Guest memory (``mem=``).
    modules, interfaces : sequence of str
        Kernel modules to load and vcan interfaces to create.

    Returns
    -------
    UmlResult
        Exit status, output and console log.

    Raises
    ------
    UmlError
        On a setup failure inside the guest (with its log), a guest that powered off without
        an exit status, or a timeout (the UML processes are killed).
    """
    if not command:
        raise ValueError("empty command")
    install = install or ensure_uml()
    workdir = Path(cwd if cwd is not None else os.getcwd()).absolute()
    _check_not_shadowed(workdir, "working folder")
    runs = install.cache_dir / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="run-", dir=runs) as tmp:
        run_dir = Path(tmp)
        script = run_dir / "init.sh"
        script.write_text(init_script(install, run_dir, command, workdir, _guest_env(env),
                                      modules, interfaces))
        script.chmod(0o755)
        start = time.monotonic()
        console = _boot(uml_command(install, script, run_dir, mem), run_dir, timeout, stream)
        return _collect(run_dir, console, time.monotonic() - start)


def _boot(cmd: Sequence[str], run_dir: Path, timeout: float, stream: bool) -> str:
    """Run ``linux.uml`` to power-off; returns its console log."""
    console_file = run_dir / "console.log"
    tails = [_Tail(run_dir / "stdout", sys.stdout), _Tail(run_dir / "stderr", sys.stderr)]
    deadline = time.monotonic() + timeout
    with console_file.open("wb") as console:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=console,
                                stderr=subprocess.STDOUT, start_new_session=True)
        try:
            while not _wait(proc, 0.1):
                if stream:
                    for tail in tails:
                        tail.forward()
                if time.monotonic() > deadline:
                    raise UmlError(f"UML run did not finish within {timeout} s",
                                   _read(console_file))
        finally:
            _kill_group(proc)
    if stream:
        for tail in tails:
            tail.forward()
    return _read(console_file)


def _wait(proc: subprocess.Popen[bytes], seconds: float) -> bool:
    try:
        proc.wait(timeout=seconds)
    except subprocess.TimeoutExpired:
        return False
    return True


def _kill_group(proc: subprocess.Popen[bytes]) -> None:
    """Kill the UML process group we started (UML forks helper processes)."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, 9)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=10)


class _Tail:
    """Copy what a growing file gets appended to a text stream."""

    def __init__(self, path: Path, sink: IO[str]):
        self.path, self.sink, self.offset = path, sink, 0

    def forward(self) -> None:
        try:
            with self.path.open("rb") as handle:
                handle.seek(self.offset)
                data = handle.read()
        except FileNotFoundError:
            return
        if data:
            self.offset += len(data)
            self.sink.write(data.decode(errors="replace"))
            self.sink.flush()


def _read(path: Path) -> str:
    try:
        return path.read_bytes().decode(errors="replace")
    except FileNotFoundError:
        return ""


def _collect(run_dir: Path, console: str, wall_time: float) -> UmlResult:
    if (run_dir / _SETUP_FAILED).is_file():
        raise UmlError(f"UML guest set-up failed:\n{_read(run_dir / 'setup.log').rstrip()}",
                       console)
    status = _read(run_dir / "status").strip()
    if not re.fullmatch(r"\d+", status):
        raise UmlError("UML powered off without the command's exit status "
                       "(kernel panic or init failure?)", console)
    return UmlResult(int(status), _read(run_dir / "stdout"), _read(run_dir / "stderr"),
                     console, wall_time)


# --------------------------------------------------------------------------- CLI


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m tflm_codegen.firmware_sim.hil.uml", allow_abbrev=False,
        description="Run COMMAND inside User-Mode Linux with kernel SocketCAN (vcan0 up); "
                    "the exit status is the command's.")
    parser.add_argument("--timeout", type=float, default=600.0, help="wall-clock limit, s")
    parser.add_argument("--cache-dir", help=f"UML cache folder (default ${CACHE_ENV} or "
                                            "~/.cache/tflm-codegen/uml)")
    parser.add_argument("--mem", default="1G", help="guest memory (default 1G)")
    parser.add_argument("--console", action="store_true",
                        help="print the kernel console log to stderr afterwards")
    parser.add_argument("command", nargs=argparse.REMAINDER, help="-- COMMAND [ARG...]")
    return parser


def _exit_on_signal(signum: int, _frame: object) -> None:
    raise SystemExit(128 + signum)


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point; returns the command's exit status (2 for usage or set-up errors)."""
    parser = _parser()
    args = parser.parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        parser.error("no command given: python -m tflm_codegen.firmware_sim.hil.uml -- COMMAND "
                     "[ARG...]")
    # SIGTERM (e.g. from `timeout` or a CI runner) must unwind like Ctrl-C, so that
    # run_in_uml's cleanup kills the guest's process group instead of orphaning it.
    signal.signal(signal.SIGTERM, _exit_on_signal)
    setup = setup_notice(args.cache_dir)
    if setup is not None:
        print(f"uml: first time: the project {setup}", file=sys.stderr)
    try:
        install = ensure_uml(args.cache_dir)
        result = run_in_uml(command, timeout=args.timeout, install=install, stream=True,
                            mem=args.mem)
    except UmlError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.console:
        sys.stderr.write(result.console)
    return result.returncode


if __name__ == "__main__":
    sys.exit(main())
