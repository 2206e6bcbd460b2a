"""Run semihosted Cortex-M4F images on ``qemu-system-arm -M mps2-an386`` (rung L3).

An image built with :func:`tflm_codegen.firmware_sim.toolchain.toolchain.arm_build_semihosted`
reads its inputs from host files and prints its results through ARM semihosting;
:func:`run_semihosted` runs it headless and returns its standard output and exit status
(the value ``main`` returned, passed through ``SYS_EXIT_EXTENDED``).

Instruction counting
--------------------
qemu does not emulate the DWT cycle counter. With ``-icount shift=0`` (the default here)
each guest instruction advances the virtual clock by exactly :math:`2^0` ns, so SysTick,
clocked from the 25 MHz MPS2 SYSCLK, ticks every :func:`instructions_per_tick` = 40
instructions, deterministically. The port's ``bm_counter_start()``/``bm_counter_read()``
(``templates/ports/baremetal/bm_counter.c``) refine that to one instruction with a vernier
read around a tick and return exact instruction counts; ``bm_counter_report()`` prints them
as ``bm-count <label> <count>`` lines that :func:`parse_counts` reads back. Raw
``bm_counter_ticks()`` values convert with :func:`ticks_to_instructions`.

The counts are emulated instructions, not cycles: a Cortex-M4 takes at least one cycle per
instruction, so :func:`instructions_to_seconds` gives a lower bound of the run time at a
given core clock (multiply by a cycles-per-instruction estimate for a better guess).
"""

from __future__ import annotations

import re
import subprocess
import time
from collections.abc import Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

from tflm_codegen.firmware_sim.toolchain.toolchain import require_tool

__all__ = [
    "COUNTER_INVALID",
    "COUNTER_WRAP",
    "FAULT_EXIT_STATUS",
    "QEMU",
    "SYSCLK_HZ",
    "QemuError",
    "SemihostResult",
    "instructions_per_tick",
    "instructions_to_seconds",
    "parse_counts",
    "qemu_command",
    "run_semihosted",
    "ticks_to_instructions",
]

QEMU = "qemu-system-arm"
SYSCLK_HZ = 25_000_000
"""SYSCLK of the MPS2 board in qemu (Hz); SysTick's core clock source."""

SYSTICK_MODULUS = 1 << 24
COUNTER_WRAP = 40 * SYSTICK_MODULUS
"""Period of ``bm_counter_read()`` in instructions (``BM_COUNTER_WRAP``)."""

COUNTER_INVALID = 0xFFFF_FFFF
"""``BM_COUNTER_INVALID``: an inconsistent sample (image not run under ``-icount shift=0``)."""

FAULT_EXIT_STATUS = 70
"""Exit status of the port's fault handlers (``BM_FAULT_EXIT_STATUS`` in bm_startup.c)."""

_COUNT_LINE = re.compile(r"^bm-count (\S+) (\d+)$", re.MULTILINE)
_QEMU_ERROR = re.compile(r"^qemu(-system-arm)?: ", re.MULTILINE)


class QemuError(RuntimeError):
    """qemu could not run the image (bad option, unloadable ELF, timeout).

    Parameters
    ----------
    message : str
        What went wrong.
    cmd : Sequence[str]
        The qemu command line.
    stdout, stderr : str
        Whatever qemu and the guest printed until then.
    """

    def __init__(self, message: str, cmd: Sequence[str], stdout: str = "", stderr: str = ""):
        self.cmd = list(cmd)
        self.stdout = stdout
        self.stderr = stderr
        details = f"\ncommand: {' '.join(self.cmd)}"
        if stderr.strip():
            details += f"\nstderr:\n{stderr.rstrip()}"
        super().__init__(message + details)


@dataclass(frozen=True)
class SemihostResult:
    """Outcome of one emulator run.

    Attributes
    ----------
    stdout : str
        Guest output written to ``:tt`` (``bm_puts``).
    stderr : str
        Guest diagnostics (``bm_eputs``, ``SYS_WRITE0``) and qemu messages.
    exit_code : int
        The guest's exit status (``main``'s return value; :data:`FAULT_EXIT_STATUS` after a
        fault).
    wall_time : float
        Host wall-clock duration of the run (s).
    """

    stdout: str
    stderr: str
    exit_code: int
    wall_time: float


def _semihosting_arg(arg: str | PathLike[str]) -> str:
    """One guest command-line word; paths become absolute, commas are escaped for qemu."""
    text = str(Path(arg).resolve()) if isinstance(arg, PathLike) else str(arg)
    if not text or any(c.isspace() for c in text):
        raise ValueError(f"semihosting argument must be non-empty without spaces: {text!r}")
    return text.replace(",", ",,")


def qemu_command(
    elf: str | PathLike[str],
    args: Sequence[str | PathLike[str]] = (),
    icount: bool = True,
    serial: str = "null",
    extra: Sequence[str] = (),
) -> list[str]:
    """The qemu command line that runs a semihosted image.

    Parameters
    ----------
    elf : path
        Image to load with ``-kernel``.
    args : sequence of str or path
        Guest command-line words after the image name (``bm_get_cmdline``); path objects
        are passed as absolute paths.
    icount : bool
        Add ``-icount shift=0`` (deterministic timing, 1 ns per instruction; needed by the
        instruction counter).
    serial : str
        Where UART0 goes (``-serial``), e.g. ``chardev:s0`` for a chardev of ``extra``.
    extra : sequence of str
        More options before ``-kernel`` (``-chardev``, ``-qmp``).

    Returns
    -------
    list[str]
        Arguments, starting with ``qemu-system-arm``.
    """
    semi = ["enable=on", "target=native", f"arg={_semihosting_arg(Path(elf).name)}"]
    semi += [f"arg={_semihosting_arg(a)}" for a in args]
    cmd = [QEMU, "-M", "mps2-an386", "-cpu", "cortex-m4", "-nographic", "-monitor", "none"]
    cmd += ["-serial", serial, "-semihosting-config", ",".join(semi)]
    if icount:
        cmd += ["-icount", "shift=0"]
    return [*cmd, *extra, "-kernel", str(elf)]


def run_semihosted(
    elf: str | PathLike[str],
    args: Sequence[str | PathLike[str]] = (),
    timeout: float = 60.0,
    icount: bool = True,
    cwd: str | PathLike[str] | None = None,
    check: bool = False,
) -> SemihostResult:
    """Run a semihosted Cortex-M4F image on the emulated MPS2 AN386 board.

    Parameters
    ----------
    elf : path
        Image built against the bare-metal port.
    args : sequence of str or path
        Guest command-line words (e.g. input and output files); paths are made absolute.
    timeout : float
        Wall-clock limit (s).
    icount : bool
        Run with ``-icount shift=0`` (see :func:`qemu_command`).
    cwd : path, optional
        Working folder of qemu, against which relative guest paths resolve; default the
        image's folder.
    check : bool
        Raise :class:`QemuError` when the guest exits with a non-zero status.

    Returns
    -------
    SemihostResult
        Guest output and exit status.

    Raises
    ------
    FileNotFoundError
        If the image does not exist.
    ToolNotFoundError
        If qemu-system-arm is not installed.
    QemuError
        On a timeout, on qemu's own errors (bad option, unloadable image, a core lockup
        such as a fault without a handler, which aborts qemu), or on a non-zero guest status
        with ``check``.
    """
    image = Path(elf)
    if not image.is_file():
        raise FileNotFoundError(f"firmware image not found: {image}")
    cmd = qemu_command(image, args, icount)
    exe = require_tool(QEMU)
    start = time.monotonic()
    try:
        proc = subprocess.run(
            [exe, *cmd[1:]],
            capture_output=True,
            text=True,
            timeout=timeout,
            cwd=cwd or image.parent,
            stdin=subprocess.DEVNULL,
            check=False,
        )
    except subprocess.TimeoutExpired as exc:
        raise QemuError(
            f"qemu did not finish within {timeout} s", cmd, _text(exc.stdout), _text(exc.stderr)
        ) from exc
    result = SemihostResult(proc.stdout, proc.stderr, proc.returncode, time.monotonic() - start)
    if proc.returncode < 0:
        raise QemuError(
            f"qemu failed to run the image (killed by signal {-proc.returncode})",
            cmd,
            proc.stdout,
            proc.stderr,
        )
    if proc.returncode != 0 and _QEMU_ERROR.search(proc.stderr):
        raise QemuError("qemu failed to run the image", cmd, proc.stdout, proc.stderr)
    if check and proc.returncode != 0:
        raise QemuError(
            f"guest exited with status {proc.returncode}", cmd, proc.stdout, proc.stderr
        )
    return result


def _text(data: str | bytes | None) -> str:
    if data is None:
        return ""
    return data.decode(errors="replace") if isinstance(data, bytes) else data


def instructions_per_tick(shift: int = 0, clock_hz: float = SYSCLK_HZ) -> float:
    """Emulated instructions per SysTick tick under ``-icount shift=<shift>``.

    Parameters
    ----------
    shift : int
        icount shift: each instruction takes :math:`2^{shift}` ns of virtual time.
    clock_hz : float
        SysTick clock (Hz); the MPS2 SYSCLK by default.

    Returns
    -------
    float
        :math:`10^9 / 2^{shift} / f` (40.0 for the defaults).
    """
    return 1e9 / (2**shift) / clock_hz


def ticks_to_instructions(ticks: int, shift: int = 0, clock_hz: float = SYSCLK_HZ) -> float:
    """Convert raw SysTick ticks (``bm_counter_ticks()`` differences) to instructions.

    Parameters
    ----------
    ticks : int
        Tick difference, taken modulo :math:`2^{24}` (SysTick's width).
    shift : int
        icount shift of the run.
    clock_hz : float
        SysTick clock (Hz).

    Returns
    -------
    float
        Instruction count; the resolution is one tick (:func:`instructions_per_tick`, i.e.
        40 instructions at shift 0), so the true count lies within
        ``[result - 40, result + 40)``. Use ``bm_counter_read()`` for exact counts.
    """
    return (ticks % SYSTICK_MODULUS) * instructions_per_tick(shift, clock_hz)


def instructions_to_seconds(
    instructions: int, core_hz: float, cycles_per_instruction: float = 1.0
) -> float:
    """Estimated run time on a real Cortex-M4F from an emulated instruction count.

    Parameters
    ----------
    instructions : int
        Count from ``bm_counter_read()``.
    core_hz : float
        Core clock of the target (Hz), e.g. 168e6.
    cycles_per_instruction : float
        Average CPI; 1.0 (the default) gives a lower bound, as no Cortex-M4 instruction
        takes less than one cycle.

    Returns
    -------
    float
        Time (s).
    """
    return instructions * cycles_per_instruction / core_hz


def parse_counts(stdout: str) -> dict[str, int]:
    """Read the ``bm-count <label> <count>`` lines of ``bm_counter_report()``.

    Parameters
    ----------
    stdout : str
        Guest standard output.

    Returns
    -------
    dict[str, int]
        Label -> instruction count (a repeated label keeps its last value).

    Raises
    ------
    ValueError
        If a count is :data:`COUNTER_INVALID` (the run lacked ``-icount shift=0``).
    """
    counts = {m.group(1): int(m.group(2)) for m in _COUNT_LINE.finditer(stdout)}
    invalid = sorted(label for label, value in counts.items() if value == COUNTER_INVALID)
    if invalid:
        raise ValueError(
            f"invalid instruction counts for {', '.join(invalid)} (run with -icount shift=0)"
        )
    return counts
