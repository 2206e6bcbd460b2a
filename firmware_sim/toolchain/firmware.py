"""The generated firmware as a host process: build it, start it on a CAN channel, stop it.

The SocketCAN port of a generated folder (``ports/socketcan/<name>_socketcan.c``) is
built with the folder's own Makefile fragment (``<name>.mk``, target
``$(<NAME>_SOCKETCAN)``) under the strict warning flags, exactly as an integrator's build
would include it, not with a private compile line. The process prints
``ready IFACE MODE`` once its socket is bound, runs the application in ``event`` or
``periodic`` mode, and on SIGTERM/SIGINT exits 0 after printing
``stopped: N steps, state S ...`` on stderr.
"""

from __future__ import annotations

import json
import selectors
import signal
import subprocess
from dataclasses import dataclass
from pathlib import Path

from tflm_codegen.firmware_sim.toolchain import toolchain
from tflm_codegen.firmware_sim.toolchain.scheduling import SCHEDULINGS, Scheduling

__all__ = ["FirmwareError", "FirmwareProcess", "FirmwareResult", "build_socketcan_port"]

_READY_TIMEOUT_S = 10.0


class FirmwareError(RuntimeError):
    """The firmware failed to build, to start, or to stop cleanly."""


def build_socketcan_port(out: Path, build_dir: Path) -> Path:
    """Build ``<name>_socketcan`` from ``out`` with its Makefile fragment; return the path.

    ``build_dir`` receives the objects (``<NAME>_OBJDIR``) and a two-line consumer Makefile.
    """
    out, build_dir = Path(out).resolve(), Path(build_dir).resolve()
    name = json.loads((out / "report.json").read_text())["name"]
    upper = name.upper()
    build_dir.mkdir(parents=True, exist_ok=True)
    makefile = build_dir / "Makefile"
    makefile.write_text(f"include {out}/{name}.mk\nsocketcan: $({upper}_SOCKETCAN)\n")
    command = ["make", "-s", "-C", str(build_dir), f"{upper}_OBJDIR={build_dir}",
               f"CC={toolchain.require_tool('gcc')}",
               "CFLAGS=" + " ".join((*toolchain.COMMON_FLAGS, *toolchain.HOST_FLAGS)),
               "socketcan"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    if result.returncode != 0:
        raise FirmwareError(f"building {name}_socketcan failed:\n{result.stderr}")
    return build_dir / f"{name}_socketcan"


@dataclass(frozen=True)
class FirmwareResult:
    """How a firmware run ended: exit status and the port's stderr (its step summary)."""

    returncode: int
    stderr: str


class FirmwareProcess:
    """One run of the SocketCAN port; a context manager that always stops it.

    Parameters
    ----------
    executable : Path
        From :func:`build_socketcan_port`.
    channel : str
        CAN interface, e.g. ``vcan0``.
    mode : Scheduling
        ``event`` (one step per complete fresh sample set) or ``periodic`` (own timer).
    """

    def __init__(self, executable: Path, channel: str, mode: Scheduling = "event") -> None:
        if mode not in SCHEDULINGS:
            raise ValueError(f"mode: {mode!r} is not a mode; event or periodic is allowed")
        self.command = [str(executable), channel, "--mode", mode]
        self._proc: subprocess.Popen[str] | None = None

    def start(self) -> FirmwareProcess:
        """Start the process and wait until its socket is bound (``ready`` line)."""
        self._proc = subprocess.Popen(self.command, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True)
        assert self._proc.stdout is not None
        try:
            line = _read_line(self._proc, _READY_TIMEOUT_S)
        except TimeoutError:
            self.kill()
            raise FirmwareError(f"{self.command[0]} did not report ready within "
                                f"{_READY_TIMEOUT_S:g} s") from None
        if not line.startswith("ready "):
            stderr = self.kill().stderr
            raise FirmwareError(f"{self.command[0]} failed to start: {line.strip()} {stderr}")
        return self

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def stop(self, signum: int = signal.SIGTERM, timeout: float = 10.0) -> FirmwareResult:
        """Ask the process to stop (SIGTERM by default) and collect its exit status."""
        if self._proc is None:
            raise FirmwareError("firmware was never started")
        if self._proc.poll() is None:
            self._proc.send_signal(signum)
        try:
            _, stderr = self._proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            return self.kill()
        return FirmwareResult(self._proc.returncode, stderr)

    def kill(self) -> FirmwareResult:
        """Kill the process at once (SIGKILL), as a crash or power loss would."""
        if self._proc is None:
            raise FirmwareError("firmware was never started")
        if self._proc.poll() is None:
            self._proc.kill()
        _, stderr = self._proc.communicate()
        return FirmwareResult(self._proc.returncode, stderr)

    def __enter__(self) -> FirmwareProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        if self.running:
            self.stop()


def _read_line(proc: subprocess.Popen[str], timeout: float) -> str:
    """First stdout line of ``proc`` within ``timeout`` seconds (TimeoutError otherwise)."""
    assert proc.stdout is not None
    with selectors.DefaultSelector() as selector:
        selector.register(proc.stdout, selectors.EVENT_READ)
        if not selector.select(timeout):
            raise TimeoutError
    return proc.stdout.readline()
