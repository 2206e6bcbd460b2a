"""The processor-in-the-loop image of a generated folder and the emulator running it (rung L5).

:func:`build_pil` cross-compiles the PIL port of a generated folder (``ports/pil``: the
application port ``<name>_pil.c`` with the slcan transport, board support and profile
rings) together with the application objects exactly as for flashing: the Cortex-M4F flags
of :mod:`~tflm_codegen.firmware_sim.toolchain.toolchain`, the startup ``bm_startup.c`` and the
linker script ``mps2_an386.ld`` of ``ports/baremetal``.

:class:`PilMachine` runs such an image on ``qemu-system-arm -M mps2-an386 -cpu cortex-m4
-icount shift=0`` with UART0 on a TCP socket (``-chardev socket,...,server=on,wait=off,
nodelay=on``; without ``nodelay`` Nagle's algorithm holds every line back) and a QMP
monitor on a Unix socket, through which it pauses, resets and quits the machine and reads
its memory (``pmemsave``). The host side opens the UART as
``can.Bus(interface="slcan", channel=machine.channel, sleep_after_open=0)``.

:class:`PilProfile` reads the image's execution profile (``pil_profile.h``: exact
instruction counts of every receive, process and sample) and its stack high-water mark
(``pil_board.h``: the unused stack keeps the paint word) out of the guest's memory.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tflm_codegen.firmware_sim.toolchain import qemu, toolchain
from tflm_codegen.firmware_sim.toolchain.programs import app_sources, folder_name

__all__ = ["PIL_DIR", "PROFILE_MAGIC", "STACK_PAINT", "PilMachine", "PilProfile",
           "build_pil", "pil_runtime_sources"]

PIL_DIR = Path("ports") / "pil"
"""The PIL port inside a generated folder."""

STACK_PAINT = 0xC5C5C5C5
"""``PIL_STACK_PAINT`` of ``pil_board.h``."""

PROFILE_MAGIC = 0x50494C50
"""``PIL_PROFILE_MAGIC`` of ``pil_profile.h``."""

_PROFILE_HEADER = ("magic", "capacity", "rx_calls", "process_calls", "samples", "idle_calls",
                   "idle_max", "invalid", "pending", "steps", "state")
"""Header words of ``pil_profile_t``, in order (``PIL_PROFILE_WORDS``)."""

_START_TIMEOUT_S = 10.0


def pil_runtime_sources(out: Path) -> list[Path]:
    """The PIL runtime of a generated folder: ``ports/pil/pil_*.c``, sorted."""
    return sorted((Path(out) / PIL_DIR).glob("pil_*.c"))


def build_pil(out: Path, build_dir: Path, main: Path | None = None) -> toolchain.ArmImage:
    """Cross-compile and link the PIL image of a generated folder.

    Parameters
    ----------
    out : Path
        Generated folder.
    build_dir : Path
        The image ``<name>_pil.elf`` (or ``<main stem>.elf``) and its objects go here.
    main : Path, optional
        Another main linked with the PIL and bare-metal runtimes but without the
        application (the throughput benchmark's floor image); default the folder's
        ``ports/pil/<name>_pil.c`` with the application objects.

    Returns
    -------
    toolchain.ArmImage
        ELF, objects and stack-usage files.

    Raises
    ------
    toolchain.ToolchainError
        On any warning or error of the strict build.
    """
    out = Path(out)
    pil = out / PIL_DIR
    if main is None:
        name = folder_name(out)
        sources = [*app_sources(out), pil / f"{name}_pil.c"]
        elf = Path(build_dir) / f"{name}_pil.elf"
    else:
        sources, elf = [Path(main)], Path(build_dir) / f"{Path(main).stem}.elf"
    return toolchain.arm_build_semihosted([*sources, *pil_runtime_sources(out)], elf,
                                          include_dirs=[out, pil],
                                          port_dir=out / "ports" / "baremetal")


class PilMachine:
    """One ``qemu-system-arm`` running a PIL image, UART0 on a local TCP port.

    Parameters
    ----------
    elf : Path
        From :func:`build_pil`.

    Attributes
    ----------
    port : int
        The TCP port of UART0 (chosen by the system when the machine starts).
    """

    def __init__(self, elf: Path) -> None:
        self.elf = Path(elf).resolve()           # qemu runs in a folder of its own
        self.port = 0
        self._proc: subprocess.Popen[bytes] | None = None
        self._dir: Path | None = None
        self._qmp: Any = None
        self._sock: socket.socket | None = None

    @property
    def channel(self) -> str:
        """python-can slcan channel of UART0: ``socket://127.0.0.1:PORT``."""
        return f"socket://127.0.0.1:{self.port}"

    @property
    def running(self) -> bool:
        """Whether the qemu process is alive."""
        return self._proc is not None and self._proc.poll() is None

    def start(self) -> PilMachine:
        """Boot the image; returns once the UART socket listens (the guest is running).

        Raises
        ------
        QemuError
            qemu failed to start (its stderr in the message) or did not come up in 10 s.
        """
        self._dir = Path(tempfile.mkdtemp(prefix="tflm-pil-"))
        monitor = self._dir / "qmp.sock"
        chardev = "socket,id=s0,host=127.0.0.1,port=0,server=on,wait=off,nodelay=on"
        cmd = qemu.qemu_command(self.elf, serial="chardev:s0",
                                extra=["-chardev", chardev,
                                       "-qmp", f"unix:{monitor},server=on,wait=off"])
        exe = toolchain.require_tool(qemu.QEMU)
        with (self._dir / "stdout").open("wb") as out, (self._dir / "stderr").open("wb") as err:
            self._proc = subprocess.Popen([exe, *cmd[1:]], stdin=subprocess.DEVNULL,
                                          stdout=out, stderr=err, cwd=self._dir)
        deadline = time.monotonic() + _START_TIMEOUT_S
        self._sock = socket.socket(socket.AF_UNIX)
        while True:                       # the monitor's socket exists before it listens
            try:
                self._sock.connect(str(monitor))
                break
            except (FileNotFoundError, ConnectionRefusedError):
                if self._proc.poll() is not None or time.monotonic() > deadline:
                    raise qemu.QemuError("qemu did not start the PIL image", cmd,
                                         stderr=self.close()) from None
                time.sleep(0.005)
        self._qmp = self._sock.makefile("rw")
        try:
            self._qmp.readline()                                # the greeting
            self.command("qmp_capabilities")
            chardevs = {c["label"]: c["filename"] for c in self.command("query-chardev")}
        except OSError:                          # qemu quit: the image did not load
            raise qemu.QemuError("qemu did not start the PIL image", cmd,
                                 stderr=self.close()) from None
        # "disconnected:tcp:127.0.0.1:PORT,server=on"
        self.port = int(chardevs["s0"].split(",")[0].rsplit(":", 1)[1])
        return self

    def command(self, name: str, **arguments: Any) -> Any:
        """Run one QMP command; returns its ``return`` value.

        Raises
        ------
        QemuError
            qemu answered with an error or went away.
        """
        if self._qmp is None:
            raise qemu.QemuError(f"qmp {name}: the machine is not running", [str(self.elf)])
        request = {"execute": name, **({"arguments": arguments} if arguments else {})}
        self._qmp.write(json.dumps(request) + "\n")
        self._qmp.flush()
        while True:
            line = self._qmp.readline()
            if not line:
                raise qemu.QemuError(f"qmp {name}: qemu closed the monitor", [str(self.elf)],
                                     stderr=self._stderr)
            answer = json.loads(line)
            if "event" in answer:
                continue
            if "error" in answer:
                raise qemu.QemuError(f"qmp {name}: {answer['error'].get('desc')}",
                                     [str(self.elf)], stderr=self._stderr)
            return answer.get("return")

    def pause(self) -> None:
        """Stop the guest's CPU (QMP ``stop``): a powered-off board."""
        self.command("stop")

    def resume(self) -> None:
        """Let the guest's CPU run again (QMP ``cont``)."""
        self.command("cont")

    def reset(self) -> None:
        """Reset the board (QMP ``system_reset``): the image boots from its reset vector."""
        self.command("system_reset")

    def read(self, address: int, size: int) -> bytes:
        """``size`` bytes of guest memory from ``address`` (QMP ``pmemsave``)."""
        assert self._dir is not None
        dump = self._dir / "memory.bin"
        self.command("pmemsave", val=address, size=size, filename=str(dump))
        return dump.read_bytes()

    def close(self) -> str:
        """Quit qemu (QMP ``quit``; killed if it does not go); returns its stderr."""
        stderr = ""
        if self._proc is not None:
            if self._proc.poll() is None and self._qmp is not None:
                with contextlib.suppress(OSError, qemu.QemuError):
                    self.command("quit")
            try:
                self._proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
            stderr = self._stderr
        if self._sock is not None:
            self._sock.close()
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
        self._proc = self._qmp = self._sock = self._dir = None
        return stderr

    @property
    def _stderr(self) -> str:
        path = self._dir / "stderr" if self._dir is not None else None
        return path.read_text(errors="replace") if path and path.exists() else ""

    def __enter__(self) -> PilMachine:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class PilProfile:
    """Execution profile of a PIL image (exact instruction counts, ``pil_profile.h``).

    Attributes
    ----------
    rx : ndarray of int
        Instructions of each ``<name>_app_rx`` call (UART receive interrupt).
    process : ndarray of int
        Instructions of each ``<name>_app_process`` call that stepped (step, packing,
        slcan lines queued).
    sample : ndarray of int
        Instructions of all rx and process calls of each sample (up to its step).
    idle_calls, idle_max : int
        Process calls that did not step (supervision, status frames) and the most
        instructions of one of them.
    invalid : int
        Counts the counter could not take (not run under ``-icount shift=0``).
    steps, state : int
        The application's step count and state at the last measured call.
    stack_high_water : int
        Bytes of stack ever used (from the top of SRAM down to the lowest word that lost
        the paint).
    stack_size : int
        The stack reserved by the linker script, bytes.
    """

    rx: np.ndarray
    process: np.ndarray
    sample: np.ndarray
    idle_calls: int
    idle_max: int
    invalid: int
    steps: int
    state: int
    stack_high_water: int
    stack_size: int

    @classmethod
    def read(cls, machine: PilMachine, elf: Path) -> PilProfile:
        """Read the profile and the stack of the (paused) machine running ``elf``."""
        symbols = toolchain.symbol_table(elf)
        profile = symbols["pil_profile"]
        top, size = symbols["_estack"].address, symbols["BM_STACK_SIZE"].address
        return cls.parse(machine.read(profile.address, profile.size),
                         machine.read(top - size, size))

    @classmethod
    def parse(cls, profile: bytes, stack: bytes) -> PilProfile:
        """Decode the bytes of ``pil_profile`` and of the stack region (bottom first)."""
        words = np.frombuffer(profile, dtype="<u4")
        header = dict(zip(_PROFILE_HEADER, (int(w) for w in words), strict=False))
        if header.get("magic") != PROFILE_MAGIC:
            raise ValueError("pil_profile: no profile in the image's memory (bad magic)")
        capacity = header["capacity"]
        rings = np.split(words[len(_PROFILE_HEADER):], [2 * capacity, 3 * capacity])
        painted = np.frombuffer(stack, dtype="<u4") != STACK_PAINT
        used = np.flatnonzero(painted)
        high_water = len(stack) - 4 * int(used[0]) if used.size else 0
        return cls(rx=_ring(rings[0], header["rx_calls"]),
                   process=_ring(rings[1], header["process_calls"]),
                   sample=_ring(rings[2], header["samples"]),
                   idle_calls=header["idle_calls"], idle_max=header["idle_max"],
                   invalid=header["invalid"], steps=header["steps"], state=header["state"],
                   stack_high_water=high_water, stack_size=len(stack))

    def merged(self, later: PilProfile) -> PilProfile:
        """This profile and that of a later lifetime of the image (after a reset), as one."""
        return PilProfile(
            rx=np.concatenate([self.rx, later.rx]),
            process=np.concatenate([self.process, later.process]),
            sample=np.concatenate([self.sample, later.sample]),
            idle_calls=self.idle_calls + later.idle_calls,
            idle_max=max(self.idle_max, later.idle_max),
            invalid=self.invalid + later.invalid, steps=later.steps, state=later.state,
            stack_high_water=max(self.stack_high_water, later.stack_high_water),
            stack_size=later.stack_size)

    def summary(self, cpu_hz: float, sample_time: float, load_warning: float) -> dict[str, Any]:
        """JSON-ready figures: per kind calls, max, p99, median; stack; CPU load.

        The load is instructions per sample / (``cpu_hz`` x ``sample_time``): one cycle per
        instruction, a lower bound on a real Cortex-M4 (loads take 2 cycles, a taken
        branch 2-4, wait states more). ``warning`` is set when the worst-case load passes
        ``load_warning`` (a share of the sample time).
        """
        def stats(values: np.ndarray) -> dict[str, int] | None:
            if values.size == 0:
                return None
            return {"calls": int(values.size), "max": int(values.max()),
                    "p99": int(np.percentile(values, 99, method="higher")),
                    "median": int(np.percentile(values, 50, method="higher")),
                    "min": int(values.min())}

        budget = cpu_hz * sample_time
        sample = stats(self.sample)
        load = None if sample is None else {"max": sample["max"] / budget,
                                            "p99": sample["p99"] / budget}
        warning = None
        if load is not None and load["max"] > load_warning:
            warning = (f"worst-case CPU load {load['max']:.1%} of the sample time at "
                       f"{cpu_hz / 1e6:g} MHz is above pil.load_warning = {load_warning:g}")
        return {"unit": "instructions (exact, qemu -icount shift=0)", "rx": stats(self.rx),
                "process": stats(self.process), "sample": sample,
                "idle_process": {"calls": self.idle_calls, "max": self.idle_max},
                "invalid_counts": self.invalid,
                "stack": {"high_water_bytes": self.stack_high_water,
                          "size_bytes": self.stack_size},
                "cpu_hz": cpu_hz, "sample_time_s": sample_time, "load": load,
                "load_warning": load_warning, "warning": warning}


def _ring(ring: np.ndarray, recorded: int) -> np.ndarray:
    """The entries of a ring that ``recorded`` values went into (the last ones kept)."""
    if recorded <= ring.size:
        return ring[:recorded].astype(np.int64)
    return ring.astype(np.int64)
