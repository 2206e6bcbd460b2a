"""The port programs of a generated folder, built and run on the host or the emulated MCU.

A generated folder ``OUT`` ships replay mains for the PC (``ports/host/<name>_<stem>.c``)
and for the emulated Cortex-M4 (``ports/baremetal/<name>_<stem>_bm.c``, semihosting): the
observer replay (:data:`OBSERVER_REPLAY`) and the CAN application replay
(:data:`CAN_REPLAY`). :func:`build_host` and :func:`build_arm` compile one with its
sources under the strict flags (:func:`build_host_once`: once per content in a process);
:func:`run_host` and :func:`run_arm` run it and return what it printed, which
:func:`tflm_codegen.firmware_sim.toolchain.replay.parse_output` and
:func:`tflm_codegen.firmware_sim.toolchain.can_app.parse_replay` read.
"""

from __future__ import annotations

import atexit
import hashlib
import json
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from os import PathLike
from pathlib import Path

from tflm_codegen.config.name import check_name
from tflm_codegen.firmware_sim.toolchain import qemu, toolchain

__all__ = [
    "CAN_REPLAY",
    "OBSERVER_REPLAY",
    "PortProgram",
    "app_sources",
    "build_arm",
    "build_host",
    "build_host_once",
    "core_sources",
    "folder_config_hash",
    "folder_name",
    "run_arm",
    "run_host",
]


def folder_name(out: Path) -> str:
    """The observer name of a generated folder (from its ``report.json``).

    Raises
    ------
    OSError, ValueError, KeyError
        No readable ``report.json``, or a name tflm-codegen does not write (a damaged or
        hostile folder: the name becomes file paths, ``../../x`` would leave the folder).
    """
    name = json.loads((Path(out) / "report.json").read_text())["name"]
    if not isinstance(name, str):
        raise ValueError(f"report.json: name {name!r} is not a string")
    check_name(name)
    return name


def folder_config_hash(out: Path) -> str:
    """The config hash (64 hex digits, SHA-256) a generated folder was made from (its
    ``report.json``).

    Raises
    ------
    OSError, ValueError, KeyError
        No readable ``report.json``, or no hash tflm-codegen writes in it.
    """
    found = json.loads((Path(out) / "report.json").read_text())["config_hash"]
    if not (isinstance(found, str) and len(found) == 64
            and all(c in "0123456789abcdef" for c in found)):
        raise ValueError(f"report.json: config_hash {found!r} is not a SHA-256 hex digest")
    return found


def core_sources(out: Path) -> list[Path]:
    """The portable observer sources of a generated folder."""
    name = folder_name(out)
    return [Path(out) / f"{name}.c", Path(out) / f"{name}_casadi.c"]


def app_sources(out: Path) -> list[Path]:
    """The portable core of the CAN application: observer, codecs, application."""
    name = folder_name(out)
    return [*core_sources(out), Path(out) / f"{name}_can.c", Path(out) / f"{name}_app.c"]


@dataclass(frozen=True)
class PortProgram:
    """One replay main of the ports, and the portable sources it is linked with.

    Attributes
    ----------
    stem : str
        ``ports/host/<name>_<stem>.c`` and ``ports/baremetal/<name>_<stem>_bm.c``.
    sources : callable
        ``sources(out)``: the core sources of the folder it needs.
    """

    stem: str
    sources: Callable[[Path], list[Path]]


OBSERVER_REPLAY = PortProgram("replay", core_sources)
"""The observer alone: float32 input records in, states and estimates out."""

CAN_REPLAY = PortProgram("can_replay", app_sources)
"""The CAN application: an event file of frames and ticks in, verdicts and frames out."""


def build_host(program: PortProgram, out: Path, build_dir: Path,
               extra_flags: Sequence[str] = ()) -> Path:
    """Compile the host main of ``program`` with the strict flags; returns the executable.

    ``extra_flags`` go to the compile and the link (e.g. sanitizers).
    """
    name = folder_name(out)
    return toolchain.host_build_executable(
        [*program.sources(out), Path(out) / "ports" / "host" / f"{name}_{program.stem}.c"],
        Path(build_dir) / f"{name}_{program.stem}", include_dirs=[out],
        extra_flags=extra_flags, libs=extra_flags)


_BUILT: dict[str, Path] = {}
"""The executables :func:`build_host_once` built in this process, by the digest of what
each was built from."""


def build_host_once(program: PortProgram, out: Path) -> Path:
    """:func:`build_host` of ``program`` into a private folder of this process, once per
    content: a later call on a folder whose sources, headers and port main are the same
    bytes returns the same executable (a script or test that replays many logs of one
    folder compiles it once; a folder generated again is built again). The folder goes
    when the process exits.

    Raises
    ------
    ToolchainError
        A file of the build cannot be read, or the build failed.
    """
    out = Path(out)
    host = out / "ports" / "host"
    files = [*program.sources(out), host / f"{folder_name(out)}_{program.stem}.c",
             *sorted(out.glob("*.h")), *sorted(host.glob("*.h"))]
    digest = hashlib.sha256(program.stem.encode())
    for path in files:
        try:
            content = path.read_bytes()
        except OSError as exc:
            raise toolchain.ToolchainError(f"reading {path}: {exc.strerror}") from None
        digest.update(str(path.relative_to(out)).encode() + b"\0" + content + b"\0")
    key = digest.hexdigest()
    built = _BUILT.get(key)
    if built is None or not built.is_file():
        built = build_host(program, out, _process_build_folder() / key[:16])
        _BUILT[key] = built
    return built


@cache
def _process_build_folder() -> Path:
    """This process's private build folder (made on first use, removed at exit)."""
    folder = Path(tempfile.mkdtemp(prefix="tflm-builds-"))
    atexit.register(shutil.rmtree, folder, True)
    return folder


def build_arm(program: PortProgram, out: Path, build_dir: Path) -> toolchain.ArmImage:
    """Cross-compile the bare-metal main of ``program`` for the emulated Cortex-M4F."""
    name = folder_name(out)
    port = Path(out) / "ports" / "baremetal"
    return toolchain.arm_build_semihosted(
        [*program.sources(out), port / f"{name}_{program.stem}_bm.c"],
        Path(build_dir) / f"{name}_{program.stem}_bm.elf", include_dirs=[out], port_dir=port)


def run_host(executable: Path, args: Sequence[str | PathLike[str]],
             timeout: float = 120.0) -> str:
    """Run a host program; returns its stdout (a failure raises ``CalledProcessError``)."""
    result = subprocess.run([str(executable), *map(str, args)], capture_output=True,
                            text=True, timeout=timeout, check=True)
    return result.stdout


def run_arm(elf: Path, args: Sequence[str | PathLike[str]], timeout: float = 300.0) -> str:
    """Run a bare-metal image under qemu (``-icount shift=0``: exact counts); its stdout."""
    return qemu.run_semihosted(elf, args=list(args), timeout=timeout, check=True).stdout
