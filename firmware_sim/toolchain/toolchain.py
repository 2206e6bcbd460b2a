"""Build and inspect C for verification rungs L1 (host) and L2 (Cortex-M4F).

The same strict flag set is used everywhere C is compiled, so a warning in generated code
fails the build on the host and on the target alike:

* :data:`COMMON_FLAGS` — C99, all warnings as errors, ``-ffp-contract=off`` (no fused
  multiply-add, so host and target round identically);
* :data:`HOST_FLAGS` — host optimization;
* :data:`ARM_FLAGS` — Cortex-M4F, hard-float single-precision FPU, size optimization;
* :data:`ARM_ANALYSIS_FLAGS` — per-function sections and ``.su`` stack-usage files.

Inspection helpers wrap binutils for the target: section sizes (``arm-none-eabi-size``),
symbol tables (``arm-none-eabi-nm``), soft-float double helpers that must never appear in
float32 code, per-function stack usage from ``-fstack-usage``, and the ``#include`` lines of
a C file for the allowed-includes check.

Every missing tool raises :class:`ToolNotFoundError` naming the Debian package that provides
it; every failed command raises :class:`ToolchainError` carrying the command and its stderr.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from collections.abc import Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import NamedTuple

from tflm_codegen.emit.resources import template_dir

__all__ = [
    "ALLOWED_SYSTEM_INCLUDES",
    "ARM_ANALYSIS_FLAGS",
    "ARM_FLAGS",
    "ARM_LINK_FLAGS",
    "COMMON_FLAGS",
    "DEBIAN_PACKAGES",
    "HOST_FLAGS",
    "ArmImage",
    "Include",
    "Instruction",
    "Symbol",
    "ToolNotFoundError",
    "ToolchainError",
    "arm_build_semihosted",
    "arm_compile_objects",
    "arm_link_semihosted",
    "arm_size",
    "baremetal_port_dir",
    "baremetal_sources",
    "defined_symbols",
    "disallowed_includes",
    "disassemble",
    "dynamic_stack_functions",
    "forbidden_double_symbols",
    "host_build_executable",
    "host_build_shared_library",
    "host_compile_objects",
    "includes_of",
    "require_tool",
    "stack_usage",
    "symbol_table",
    "undefined_symbols",
]

StrPath = str | PathLike[str]

COMMON_FLAGS: tuple[str, ...] = (
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Wpedantic",
    "-Wconversion",
    "-Wdouble-promotion",
    "-Wshadow",
    "-Wstrict-prototypes",
    "-Wmissing-prototypes",
    "-Wundef",
    "-Werror",
    "-ffp-contract=off",
)
"""Flags of every C compile, host and target."""

HOST_FLAGS: tuple[str, ...] = ("-O2",)
"""Extra flags of host (L1) compiles."""

ARM_FLAGS: tuple[str, ...] = (
    "-mcpu=cortex-m4",
    "-mthumb",
    "-mfloat-abi=hard",
    "-mfpu=fpv4-sp-d16",
    "-Os",
)
"""Extra flags of Cortex-M4F (L2/L3) compiles."""

ARM_ANALYSIS_FLAGS: tuple[str, ...] = (
    "-ffunction-sections",
    "-fdata-sections",
    "-fstack-usage",
)
"""Extra flags of the analysis build: per-function sections and ``.su`` files."""

ARM_LINK_FLAGS: tuple[str, ...] = ("-nostdlib", "-nostartfiles", "-Wl,--gc-sections")
"""Link flags of a bare-metal image (no libc, no crt0; the port provides the startup)."""

ALLOWED_SYSTEM_INCLUDES: frozenset[str] = frozenset({"stdint.h", "stddef.h", "stdbool.h"})
"""System headers generated code may include (everything else must be a quoted own header)."""

DEBIAN_PACKAGES: dict[str, str] = {
    "gcc": "gcc",
    "arm-none-eabi-gcc": "gcc-arm-none-eabi",
    "arm-none-eabi-size": "binutils-arm-none-eabi",
    "arm-none-eabi-nm": "binutils-arm-none-eabi",
    "arm-none-eabi-objdump": "binutils-arm-none-eabi",
    "qemu-system-arm": "qemu-system-arm",
    "cppcheck": "cppcheck",
    "clang-tidy": "clang-tidy",
}
"""Debian package providing each external tool (named in :class:`ToolNotFoundError`)."""

HOST_CC = "gcc"
ARM_CC = "arm-none-eabi-gcc"
ARM_SIZE = "arm-none-eabi-size"
ARM_NM = "arm-none-eabi-nm"
ARM_OBJDUMP = "arm-none-eabi-objdump"

_DOUBLE_HELPER = re.compile(
    r"^__(aeabi_(d\w+|cd\w+|\w+2d)"
    r"|(add|sub|mul|div|neg|cmp|eq|ne|lt|le|gt|ge|unord)df\d"
    r"|extendsfdf2|truncdfsf2|float(un)?[sdt]idf|fix(uns)?df[sdt]i)$"
)
_DISASM_FUNCTION = re.compile(r"^[0-9a-f]+ <(?P<name>[^>]+)>:$")
_INCLUDE = re.compile(r'^[ \t]*#[ \t]*include[ \t]*([<"])([^>"\n]+)[>"]', re.MULTILINE)
_BLOCK_COMMENT = re.compile(r"/\*.*?\*/", re.DOTALL)
_LINE_COMMENT = re.compile(r"//[^\n]*")


class ToolchainError(RuntimeError):
    """An external build or inspection command failed.

    Parameters
    ----------
    message : str
        What was being done.
    cmd : Sequence[str]
        The command line that failed.
    stderr : str
        The tool's standard error (the compiler's diagnostics), verbatim.
    """

    def __init__(self, message: str, cmd: Sequence[str] = (), stderr: str = "") -> None:
        self.cmd = list(cmd)
        self.stderr = stderr
        text = message
        if self.cmd:
            text += "\ncommand: " + " ".join(self.cmd)
        if stderr:
            text += "\n" + stderr.rstrip()
        super().__init__(text)


class ToolNotFoundError(ToolchainError):
    """An external tool is not on PATH; the message names its Debian package."""


class Instruction(NamedTuple):
    """One disassembled instruction.

    Attributes
    ----------
    address : int
        Address (bytes; section-relative in an object file).
    mnemonic : str
        E.g. ``vldmia`` or ``bne.n``.
    operands : str
        Operand text as printed by objdump (comments after ``@``/``;`` dropped).
    """

    address: int
    mnemonic: str
    operands: str


class Symbol(NamedTuple):
    """A defined symbol of an ELF.

    Attributes
    ----------
    address : int
        Its value: the address (bytes), or the value of an absolute symbol.
    size : int
        Its size in bytes (0 when the symbol has none, e.g. a linker-script symbol).
    """

    address: int
    size: int


class Include(NamedTuple):
    """One ``#include`` line of a C file.

    Attributes
    ----------
    name : str
        Header name as written, e.g. ``stdint.h`` or ``observer.h``.
    system : bool
        True for ``<...>``, False for ``"..."``.
    line : int
        1-based line number.
    """

    name: str
    system: bool
    line: int


@dataclass(frozen=True)
class ArmImage:
    """A linked semihosted Cortex-M4F image and the artifacts of its build.

    Attributes
    ----------
    elf : Path
        The linked ELF, loadable with ``qemu-system-arm -kernel``.
    objects : list[Path]
        Object files linked into it (caller's sources first, then the port).
    su_files : list[Path]
        ``-fstack-usage`` files, one per object.
    """

    elf: Path
    objects: list[Path]
    su_files: list[Path]


def require_tool(name: str) -> str:
    """Return the full path of an external tool, or fail naming its Debian package.

    Parameters
    ----------
    name : str
        Executable name, e.g. ``arm-none-eabi-gcc``.

    Returns
    -------
    str
        Absolute path of the executable.

    Raises
    ------
    ToolNotFoundError
        If the tool is not on PATH.
    """
    path = shutil.which(name)
    if path is None:
        package = DEBIAN_PACKAGES.get(name, name)
        raise ToolNotFoundError(
            f"{name} not found on PATH; install the Debian package {package} "
            f"(apt-get install {package})"
        )
    return path


def _run(cmd: Sequence[str], what: str) -> str:
    """Run a tool, returning its stdout; raise :class:`ToolchainError` on failure."""
    exe = require_tool(cmd[0])
    proc = subprocess.run([exe, *cmd[1:]], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise ToolchainError(f"{what} failed (exit status {proc.returncode})", cmd, proc.stderr)
    return proc.stdout


def _include_flags(include_dirs: Iterable[StrPath]) -> list[str]:
    return [f"-I{Path(d)}" for d in include_dirs]


def _object_names(sources: Sequence[Path], out_dir: Path) -> list[Path]:
    """One object path per source in ``out_dir``, unique even for equal file stems."""
    seen: set[str] = set()
    names = []
    for src in sources:
        stem, suffix = src.stem, 1
        while stem in seen:
            stem, suffix = f"{src.stem}_{suffix}", suffix + 1
        seen.add(stem)
        names.append(out_dir / f"{stem}.o")
    return names


def _compile_objects(
    cc: str,
    flags: Sequence[str],
    sources: Iterable[StrPath],
    out_dir: StrPath,
    include_dirs: Iterable[StrPath],
) -> list[Path]:
    srcs = [Path(s) for s in sources]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    objects = _object_names(srcs, out)
    incs = _include_flags(include_dirs)
    # one compiler process per CPU at a time (a replay's build is most of its run time);
    # list() raises the first failure in source order, as one after the other did
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        list(pool.map(lambda job: _run([cc, *flags, *incs, "-c", str(job[0]), "-o",
                                        str(job[1])], f"compiling {job[0]}"),
                      zip(srcs, objects, strict=True)))
    return objects


def host_compile_objects(
    sources: Iterable[StrPath],
    out_dir: StrPath,
    include_dirs: Iterable[StrPath] = (),
    extra_flags: Sequence[str] = (),
) -> list[Path]:
    """Compile C files for the host with the strict flags (L1).

    Parameters
    ----------
    sources : iterable of path
        C files, each compiled separately.
    out_dir : path
        Folder for the objects (created if needed); ``<stem>.o`` per source.
    include_dirs : iterable of path
        ``-I`` folders.
    extra_flags : sequence of str
        Appended after :data:`COMMON_FLAGS` and :data:`HOST_FLAGS`, e.g. ``("-fPIC",)``.

    Returns
    -------
    list[Path]
        The object files, in source order.

    Raises
    ------
    ToolchainError
        On any compile error or warning, with the compiler's stderr.
    """
    flags = [*COMMON_FLAGS, *HOST_FLAGS, *extra_flags]
    return _compile_objects(HOST_CC, flags, sources, out_dir, include_dirs)


def host_build_executable(
    sources: Iterable[StrPath],
    output: StrPath,
    include_dirs: Iterable[StrPath] = (),
    extra_flags: Sequence[str] = (),
    libs: Sequence[str] = (),
) -> Path:
    """Compile and link a host executable with the strict flags.

    Parameters
    ----------
    sources : iterable of path
        C files (one of them defines ``main``).
    output : path
        Executable to write; its objects go to ``<output>.obj/``.
    include_dirs : iterable of path
        ``-I`` folders.
    extra_flags : sequence of str
        Extra compile flags.
    libs : sequence of str
        Link arguments after the objects, e.g. ``("-lm",)``.

    Returns
    -------
    Path
        The executable.

    Raises
    ------
    ToolchainError
        On any compile or link error, with the tool's stderr.
    """
    out = Path(output)
    objects = host_compile_objects(sources, _obj_dir(out), include_dirs, extra_flags)
    cmd = [HOST_CC, *HOST_FLAGS, *map(str, objects), "-o", str(out), *libs]
    _run(cmd, f"linking {out}")
    return out


def host_build_shared_library(
    sources: Iterable[StrPath],
    output: StrPath,
    include_dirs: Iterable[StrPath] = (),
    extra_flags: Sequence[str] = (),
) -> Path:
    """Compile and link a host shared library (for ``ctypes``) with the strict flags.

    Parameters
    ----------
    sources : iterable of path
        C files.
    output : path
        Library to write, e.g. ``libobserver.so``; objects go to ``<output>.obj/``.
    include_dirs : iterable of path
        ``-I`` folders.
    extra_flags : sequence of str
        Extra compile flags (``-fPIC`` is always added).

    Returns
    -------
    Path
        The shared library.

    Raises
    ------
    ToolchainError
        On any compile or link error, with the tool's stderr.
    """
    out = Path(output)
    flags = ["-fPIC", *extra_flags]
    objects = host_compile_objects(sources, _obj_dir(out), include_dirs, flags)
    _run([HOST_CC, "-shared", *map(str, objects), "-o", str(out)], f"linking {out}")
    return out


def _obj_dir(output: Path) -> Path:
    return output.with_name(output.name + ".obj")


def arm_compile_objects(
    sources: Iterable[StrPath],
    out_dir: StrPath,
    include_dirs: Iterable[StrPath] = (),
    extra_flags: Sequence[str] = (),
    analysis: bool = True,
) -> list[Path]:
    """Cross-compile C files for the Cortex-M4F with the strict flags (L2).

    Parameters
    ----------
    sources : iterable of path
        C files, each compiled separately.
    out_dir : path
        Folder for the objects (created if needed); with ``analysis`` each ``<stem>.o``
        gets a ``<stem>.su`` stack-usage file beside it.
    include_dirs : iterable of path
        ``-I`` folders.
    extra_flags : sequence of str
        Appended after the standard flags.
    analysis : bool
        Add :data:`ARM_ANALYSIS_FLAGS` (sections per function, ``-fstack-usage``).

    Returns
    -------
    list[Path]
        The object files, in source order.

    Raises
    ------
    ToolchainError
        On any compile error or warning, with the compiler's stderr.
    """
    flags = [*COMMON_FLAGS, *ARM_FLAGS]
    if analysis:
        flags += ARM_ANALYSIS_FLAGS
    flags += extra_flags
    return _compile_objects(ARM_CC, flags, sources, out_dir, include_dirs)


def baremetal_port_dir() -> Path:
    """Folder of the bare-metal port (startup, linker script, semihosting, counter).

    Returns
    -------
    Path
        ``ports/baremetal`` of :func:`tflm_codegen.emit.resources.template_dir`.
    """
    return template_dir() / "ports" / "baremetal"


def baremetal_sources(port_dir: StrPath | None = None) -> list[Path]:
    """C files of the bare-metal port, sorted by name.

    Parameters
    ----------
    port_dir : path, optional
        Port folder; default :func:`baremetal_port_dir`.

    Returns
    -------
    list[Path]
        ``bm_*.c`` files (startup, semihosting, instruction counter).
    """
    return sorted(Path(port_dir or baremetal_port_dir()).glob("bm_*.c"))


def arm_link_semihosted(
    objects: Iterable[StrPath],
    output: StrPath,
    linker_script: StrPath | None = None,
    extra_flags: Sequence[str] = (),
    map_file: bool = True,
) -> Path:
    """Link Cortex-M4F objects into a bare-metal ELF for ``qemu-system-arm -M mps2-an386``.

    The objects must include the port's startup (see :func:`arm_build_semihosted`). Linked
    with :data:`ARM_LINK_FLAGS` and ``-lgcc`` (compiler helpers only; no libc).

    Parameters
    ----------
    objects : iterable of path
        Object files.
    output : path
        ELF to write; with ``map_file`` a ``<output>.map`` beside it.
    linker_script : path, optional
        Default ``mps2_an386.ld`` of the port.
    extra_flags : sequence of str
        Extra link flags.
    map_file : bool
        Write a linker map.

    Returns
    -------
    Path
        The ELF.

    Raises
    ------
    ToolchainError
        On a link error (undefined symbol, memory overflow), with the linker's stderr.
    """
    out = Path(output)
    script = Path(linker_script) if linker_script else baremetal_port_dir() / "mps2_an386.ld"
    cmd = [ARM_CC, *ARM_FLAGS, *ARM_LINK_FLAGS, f"-T{script}", *extra_flags]
    if map_file:
        cmd.append(f"-Wl,-Map={out.with_name(out.name + '.map')}")
    cmd += [*map(str, objects), "-lgcc", "-o", str(out)]
    _run(cmd, f"linking {out}")
    return out


def arm_build_semihosted(
    sources: Iterable[StrPath],
    output: StrPath,
    include_dirs: Iterable[StrPath] = (),
    extra_flags: Sequence[str] = (),
    port_dir: StrPath | None = None,
) -> ArmImage:
    """Cross-compile C files together with the bare-metal port and link a semihosted ELF.

    Parameters
    ----------
    sources : iterable of path
        The caller's C files (one defines ``int main(void)``).
    output : path
        ELF to write; objects and ``.su`` files go to ``<output>.obj/``.
    include_dirs : iterable of path
        ``-I`` folders (the port folder is always added).
    extra_flags : sequence of str
        Extra compile flags.
    port_dir : path, optional
        Port folder; default :func:`baremetal_port_dir`.

    Returns
    -------
    ArmImage
        ELF, objects and stack-usage files.

    Raises
    ------
    ToolchainError
        On any compile warning/error or link error.
    """
    out = Path(output)
    port = Path(port_dir) if port_dir else baremetal_port_dir()
    srcs = [*map(Path, sources), *baremetal_sources(port)]
    objects = arm_compile_objects(srcs, _obj_dir(out), [*include_dirs, port], extra_flags)
    elf = arm_link_semihosted(objects, out, port / "mps2_an386.ld")
    return ArmImage(elf, objects, [o.with_suffix(".su") for o in objects])


def arm_size(path: StrPath) -> dict[str, int]:
    """Section sizes of a Cortex-M object or ELF (``arm-none-eabi-size``, Berkeley format).

    Parameters
    ----------
    path : path
        Object file, archive member or ELF.

    Returns
    -------
    dict[str, int]
        ``{"text": bytes, "data": bytes, "bss": bytes}``; for several objects (an archive)
        the sums. Flash use is text + data, RAM use data + bss.

    Raises
    ------
    ToolchainError
        If the tool fails (missing or non-ELF file).
    """
    lines = _run([ARM_SIZE, "-B", str(path)], f"sizing {path}").splitlines()
    totals = {"text": 0, "data": 0, "bss": 0}
    for line in lines[1:]:
        fields = line.split()
        if len(fields) >= 3:
            for key, value in zip(("text", "data", "bss"), fields[:3], strict=True):
                totals[key] += int(value)
    return totals


def _parse_su_line(line: str) -> tuple[str, int, str] | None:
    """Parse ``file.c:12:6:func<TAB>bytes<TAB>qualifier``; None for blank lines."""
    fields = line.rstrip("\n").split("\t")
    if len(fields) < 3 or not fields[1].strip().isdigit():
        return None
    function = fields[0].rsplit(":", 1)[-1]
    return function, int(fields[1]), fields[2].strip()


def _su_entries(su_files: Iterable[StrPath]) -> list[tuple[str, int, str]]:
    entries = []
    for su in su_files:
        for line in Path(su).read_text().splitlines():
            entry = _parse_su_line(line)
            if entry is None and line.strip():
                raise ToolchainError(f"unparsable stack-usage line in {su}: {line!r}")
            if entry is not None:
                entries.append(entry)
    return entries


def stack_usage(su_files: Iterable[StrPath]) -> dict[str, int]:
    """Per-function stack frames from ``-fstack-usage`` files.

    Parameters
    ----------
    su_files : iterable of path
        ``.su`` files written by :func:`arm_compile_objects` (or any gcc ``-fstack-usage``).

    Returns
    -------
    dict[str, int]
        Function name -> frame size in bytes (the function's own frame, not including
        callees). A name defined in several files (static functions) keeps the largest.
        See :func:`dynamic_stack_functions` for frames gcc could not bound.

    Raises
    ------
    ToolchainError
        On a line that is not in gcc's ``.su`` format.
    """
    usage: dict[str, int] = {}
    for function, size, _ in _su_entries(su_files):
        usage[function] = max(size, usage.get(function, 0))
    return usage


def dynamic_stack_functions(su_files: Iterable[StrPath]) -> list[str]:
    """Functions whose stack frame gcc reports as ``dynamic`` (VLA, alloca).

    Parameters
    ----------
    su_files : iterable of path
        ``.su`` files.

    Returns
    -------
    list[str]
        Sorted names; their :func:`stack_usage` value is a lower bound (or, when
        ``dynamic,bounded``, a bound gcc proved).
    """
    return sorted({f for f, _, q in _su_entries(su_files) if q.startswith("dynamic")})


def _nm(path: StrPath, *options: str) -> list[tuple[str, str]]:
    """(name, type letter) pairs of ``arm-none-eabi-nm -P`` for an object or ELF."""
    out = _run([ARM_NM, "-P", *options, str(path)], f"listing symbols of {path}")
    pairs = []
    for line in out.splitlines():
        fields = line.split()
        if len(fields) >= 2 and not line.endswith(":"):
            pairs.append((fields[0], fields[1]))
    return pairs


def undefined_symbols(obj: StrPath) -> set[str]:
    """Symbols an object (or ELF) references but does not define.

    Parameters
    ----------
    obj : path
        Cortex-M object file or ELF.

    Returns
    -------
    set[str]
        Names of type ``U`` (and weak undefined ``w``/``v``).
    """
    return {name for name, kind in _nm(obj, "-u") if kind in {"U", "w", "v"}}


def defined_symbols(obj: StrPath, include_local: bool = False) -> set[str]:
    """Symbols an object (or ELF) defines.

    Parameters
    ----------
    obj : path
        Cortex-M object file or ELF.
    include_local : bool
        Also list file-local symbols (``static`` functions and variables).

    Returns
    -------
    set[str]
        Defined names (code, data, bss, read-only data, absolute).
    """
    options = () if include_local else ("-g",)
    return {
        name
        for name, kind in _nm(obj, "--defined-only", *options)
        if include_local or kind.isupper() or kind in {"w", "v"}
    }


def symbol_table(elf: StrPath) -> dict[str, Symbol]:
    """Defined global symbols of an ELF with their addresses and sizes (``nm -P -S``).

    Parameters
    ----------
    elf : path
        Linked image (or object file).

    Returns
    -------
    dict[str, Symbol]
        Name -> address and size, for code, data and absolute (linker-script) symbols.
    """
    out = _run([ARM_NM, "-P", "-S", "-g", "--defined-only", str(elf)],
               f"listing symbols of {elf}")
    table = {}
    for line in out.splitlines():
        fields = line.split()
        if len(fields) >= 3 and not line.endswith(":"):
            size = int(fields[3], 16) if len(fields) > 3 else 0
            table[fields[0]] = Symbol(int(fields[2], 16), size)
    return table


def forbidden_double_symbols(obj: StrPath) -> set[str]:
    """Soft-float double-precision helpers referenced or linked into a Cortex-M4F binary.

    The FPU of the Cortex-M4F is single precision only: any ``double`` arithmetic,
    float<->double conversion or double comparison becomes a call to a libgcc helper.

    Parameters
    ----------
    obj : path
        Object file or ELF.

    Returns
    -------
    set[str]
        Matching names, defined or undefined: ``__aeabi_d*`` (e.g. ``__aeabi_dmul``,
        ``__aeabi_d2f``, ``__aeabi_d2iz``), ``__aeabi_cd*`` (compares), ``__aeabi_*2d``
        (``__aeabi_f2d``, ``__aeabi_i2d``, ``__aeabi_ui2d``, ``__aeabi_l2d``) and the
        generic libgcc names of the same helpers (``__adddf3``, ``__extendsfdf2``,
        ``__truncdfsf2``, ``__floatsidf``, ``__fixdfsi``, ...). Empty for clean float32
        code.
    """
    return {name for name, _ in _nm(obj) if _DOUBLE_HELPER.match(name)}


def disassemble(obj: StrPath, function: str) -> list[Instruction]:
    """Thumb instructions of one function (``arm-none-eabi-objdump -d``).

    Parameters
    ----------
    obj : path
        Object file or ELF.
    function : str
        Symbol name.

    Returns
    -------
    list[Instruction]
        In address order; literal-pool words (``.word``) excluded.

    Raises
    ------
    ToolchainError
        If objdump fails or the function is not in the file.
    """
    out = _run([ARM_OBJDUMP, "-d", "--no-show-raw-insn", str(obj)], f"disassembling {obj}")
    insns: list[Instruction] | None = None
    for line in out.splitlines():
        head = _DISASM_FUNCTION.match(line)
        if head:
            if insns is not None:
                break
            insns = [] if head.group("name") == function else None
            continue
        if insns is not None:
            insn = _parse_disasm_line(line)
            if insn is not None:
                insns.append(insn)
    if insns is None:
        raise ToolchainError(f"function {function} not found in {obj}")
    return insns


def _parse_disasm_line(line: str) -> Instruction | None:
    """``   1c:\tvldmia\tr0!, {s14}`` -> Instruction; None for other lines and data."""
    head, sep, rest = line.partition(":\t")
    if not sep or not re.fullmatch(r"\s*[0-9a-f]+", head):
        return None
    text = re.split(r"\s[@;]", rest, maxsplit=1)[0].strip()
    mnemonic, _, operands = text.partition("\t")
    if not mnemonic or mnemonic.startswith("."):
        return None
    return Instruction(int(head, 16), mnemonic.strip(), operands.strip())


def _strip_comments(text: str) -> str:
    """Remove C comments, keeping newlines so line numbers stay valid."""
    text = _BLOCK_COMMENT.sub(lambda m: "\n" * m.group(0).count("\n"), text)
    return _LINE_COMMENT.sub("", text)


def includes_of(c_file: StrPath) -> list[Include]:
    """The ``#include`` lines of a C or header file (comments ignored).

    Parameters
    ----------
    c_file : path
        C source or header.

    Returns
    -------
    list[Include]
        In file order.
    """
    text = _strip_comments(Path(c_file).read_text())
    return [
        Include(m.group(2).strip(), m.group(1) == "<", text.count("\n", 0, m.start()) + 1)
        for m in _INCLUDE.finditer(text)
    ]


def disallowed_includes(
    c_file: StrPath,
    own_headers: Iterable[str] | None = None,
    allowed_system: Iterable[str] = ALLOWED_SYSTEM_INCLUDES,
) -> list[Include]:
    """Includes that break the dependency-free rule of generated C.

    Allowed are ``<stdint.h>``, ``<stddef.h>``, ``<stdbool.h>`` and quoted own headers.

    Parameters
    ----------
    c_file : path
        C source or header.
    own_headers : iterable of str, optional
        Names a quoted include may use; default: any ``.h`` file in ``c_file``'s folder.
    allowed_system : iterable of str
        Permitted ``<...>`` headers.

    Returns
    -------
    list[Include]
        Offending includes (system headers not allowed, quoted headers that are not own
        headers); empty if the file is clean.
    """
    path = Path(c_file)
    own = set(own_headers) if own_headers is not None else {h.name for h in path.parent.glob("*.h")}
    system_ok = set(allowed_system)
    return [
        inc
        for inc in includes_of(path)
        if (inc.system and inc.name not in system_ok) or (not inc.system and inc.name not in own)
    ]
