"""Bus lanes of the hardware-in-the-loop runs, all behind python-can's :class:`can.BusABC`.

:func:`open_lane` builds the firmware of a generated folder for a lane and yields the
plant side's bus and the running firmware; the harness (plant node, recorder, fault
injectors) only ever sees a ``can.BusABC`` and an object with ``start``/``stop``/``kill``
(:class:`Firmware`):

* ``vcan``: kernel SocketCAN. The plant side is a
  :class:`~tflm_codegen.firmware_sim.hil.raw_socketcan.RawSocketcanBus` on the channel (a
  python-can bus doing one system call per frame: inside UML python-can's own socketcan
  interface costs several per frame, more than the guest's CPU has at 1 kHz); the firmware
  is the generated SocketCAN
  port (``ports/socketcan``) built by the folder's Makefile fragment and run as its own
  process (:mod:`tflm_codegen.firmware_sim.toolchain.firmware`).
* ``uml``: the vcan lane inside User-Mode Linux, for kernels without CAN. It cannot be
  opened from this process (the guest's vcan0 is not reachable from the host): the ``hil``
  command re-executes itself inside UML with ``--lane vcan``
  (:func:`tflm_codegen.firmware_sim.hil.run.run_in_uml_lane`).
* ``inproc``: the same C built as a shared library in this process on a python-can
  ``virtual`` channel (:mod:`tflm_codegen.firmware_sim.hil.inproc`); for fast tests and tuning,
  never a substitute for vcan.
* ``pil``: processor in the loop, the Cortex-M4F image (built as for flashing) on the
  emulated board, CAN as slcan lines over its UART0; the plant side is python-can's
  ``slcan`` interface on the UART's socket (:mod:`tflm_codegen.firmware_sim.hil.pil`).

The plant's bus is an :class:`EchoBus`: it hands back its own frames too, so one reader
(the plant node's loop, or a :class:`can.Notifier`) sees the whole bus traffic and a
:class:`can.Logger` beside the plant node records every frame that went on the bus (after
any fault injector between the node and the bus).

Example
-------
>>> with open_lane("vcan", out, build_dir) as (bus, firmware):   # doctest: +SKIP
...     bus.send(msg)
...     firmware.kill(); firmware.start()                          # power cycle
"""

from __future__ import annotations

import contextlib
import itertools
import os
import subprocess
import time
from collections import deque
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Protocol

import can
from can.interfaces.virtual import VirtualBus

from tflm_codegen.errors import TflmError
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec
from tflm_codegen.firmware_sim.hil.modes import LANES, Lane
from tflm_codegen.firmware_sim.hil.raw_socketcan import RawSocketcanBus
from tflm_codegen.firmware_sim.toolchain.firmware import (
    FirmwareError,
    FirmwareProcess,
    FirmwareResult,
    build_socketcan_port,
)
from tflm_codegen.firmware_sim.toolchain.scheduling import SCHEDULINGS, Scheduling
from tflm_codegen.firmware_sim.toolchain.toolchain import ToolchainError

__all__ = ["LANES", "EchoBus", "Firmware", "HilError", "LaneError", "SampleClock",
           "build_firmware", "lane_bus", "open_lane", "wall_clock"]

_inproc_channels = itertools.count()


class HilError(TflmError):
    """A hardware-in-the-loop run cannot go on; the message is the one-line reason."""


class LaneError(HilError):
    """A lane cannot be opened here (unknown name, no vcan interface, uml in-process)."""


class Firmware(Protocol):
    """What every lane's firmware offers (``FirmwareProcess``, ``InprocFirmware``)."""

    @property
    def running(self) -> bool: ...

    def start(self) -> Firmware: ...

    def stop(self) -> FirmwareResult: ...

    def kill(self) -> FirmwareResult: ...


def build_firmware(lane: Lane, out: Path, build_dir: Path) -> Path:
    """Build what ``lane`` runs: the SocketCAN port (vcan), the app library (inproc) or the
    Cortex-M4F image (pil).

    Parameters
    ----------
    lane : Lane
        ``vcan``, ``inproc`` or ``pil``.
    out : Path
        Generated folder.
    build_dir : Path
        Objects and the result go here.

    Returns
    -------
    Path
        The executable, the shared library or the ELF.

    Raises
    ------
    LaneError
        The build failed (first lines of the compiler's message).
    """
    _check(lane)
    try:
        if lane == "inproc":
            from tflm_codegen.firmware_sim.toolchain.can_app import build_app_library

            return build_app_library(Path(out), Path(build_dir))
        if lane == "pil":
            from tflm_codegen.firmware_sim.toolchain.pil import build_pil

            return build_pil(Path(out), Path(build_dir)).elf
        return build_socketcan_port(Path(out), Path(build_dir))
    except (FirmwareError, ToolchainError, subprocess.CalledProcessError) as exc:
        raise LaneError(f"building the {lane} firmware of {out} failed: "
                        f"{_first_line(exc)}") from None


def wall_clock(msg: can.Message) -> float:
    """``time.time()`` (s): when ``msg`` is sent, on the clock of SocketCAN's timestamps."""
    del msg
    return time.time()


class SampleClock:
    """Simulated time of a lockstep run: t_k = k T for the frames of sample k (s).

    Sample k's frames are the ones up to and including its k-th ``Sensor`` frame (a
    separate force frame goes before its sensor frame).

    Parameters
    ----------
    sensor_id : int
        Identifier of the ``Sensor`` frame.
    sample_time : float
        T in s.
    """

    def __init__(self, sensor_id: int, sample_time: float) -> None:
        self.sensor_id = sensor_id
        self.sample_time = sample_time
        self._sensors = 0

    def __call__(self, msg: can.Message) -> float:
        stamp = self._sensors * self.sample_time
        if msg.arbitration_id == self.sensor_id:
            self._sensors += 1
        return stamp


class EchoBus(can.BusABC):
    """A bus that also hands back its own frames, like ``receive_own_messages=True``.

    Every frame sent (after it was accepted by the inner bus) is queued and received next,
    before anything the inner bus received, with ``is_rx = False``; frames from the inner
    bus come with ``is_rx = True`` (python-can's socketcan marks every frame created on the
    local host, so every vcan frame, as not received). So one reader (a
    :class:`can.Notifier`, or the plant node's loop) sees the whole traffic and a
    :class:`can.Logger` records it. Cheaper than the kernel's own-message loopback: no
    second trip through the socket. The order of the frames is the reader's: an echo comes
    before frames that were already waiting in the inner bus.

    Only python-can's documented extension points are implemented (``send``,
    ``_recv_internal``, ``shutdown``); the inner bus is read through its public ``recv``,
    which applies the inner bus's filters, and this bus's own filters (``set_filters``)
    apply to both kinds of frame. :attr:`holds_frames` tells a realtime run whether the
    frames may wait in the inner bus until the paced loop is over (python-can's ``virtual``
    queue is unbounded; a :class:`RawSocketcanBus` says so when its buffer was granted).

    Parameters
    ----------
    inner : can.BusABC
        The lane's real bus (socketcan or virtual).
    clock : callable
        ``clock(msg) -> float`` (s): the timestamp put on each frame sent (and its echo)
        just before it goes out. Default :func:`wall_clock` (``time.time()``, the clock of
        SocketCAN's receive timestamps); the inproc lockstep lane uses a
        :class:`SampleClock`.
    after_send : callable, optional
        Called after each send (inproc event mode: the firmware processes the frame now);
        also an attribute.
    channel : str, optional
        Channel name put on every frame returned (what a Logger writes); default the inner
        bus's.
    """

    def __init__(self, inner: can.BusABC, clock: Callable[[can.Message], float] | None = None,
                 after_send: Callable[[], object] | None = None,
                 channel: str | None = None) -> None:
        self.inner = inner
        self._channel = channel if channel is not None else getattr(inner, "channel", None)
        self._own: deque[can.Message] = deque()
        self._clock = clock or wall_clock
        self.after_send = after_send
        self.channel_info = f"echo of {inner.channel_info}"
        self.holds_frames = bool(getattr(inner, "holds_frames", isinstance(inner, VirtualBus)))
        # BusABC does not use the channel; an echo of a bus without one passes None
        super().__init__(channel=self._channel)  # type: ignore[arg-type]

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        msg.timestamp = stamp = self._clock(msg)
        self.inner.send(msg, timeout)              # (the receiver may answer before it returns)
        self._own.append(can.Message(
            timestamp=stamp,
            arbitration_id=msg.arbitration_id, is_extended_id=msg.is_extended_id,
            is_remote_frame=msg.is_remote_frame, is_error_frame=msg.is_error_frame,
            dlc=msg.dlc, data=msg.data, is_fd=msg.is_fd, bitrate_switch=msg.bitrate_switch,
            channel=self._channel, is_rx=False, check=False))
        if self.after_send is not None:
            self.after_send()

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self._own:
            return self._own.popleft(), False
        msg = self.inner.recv(timeout)
        if msg is not None:
            msg.channel = self._channel
            msg.is_rx = True
        return msg, False

    def shutdown(self) -> None:
        super().shutdown()
        self.inner.shutdown()


def lane_bus(lane: Lane, channel: str) -> can.BusABC:
    """The real plant-side bus of ``lane`` on ``channel`` (without the echo)."""
    _check(lane)
    if lane == "inproc":
        return can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
    try:
        return RawSocketcanBus(channel)
    except (OSError, can.CanError) as exc:
        raise LaneError(f"--channel: {channel} cannot be opened ({exc}); an existing, up "
                        f"vcan interface is allowed (native vcan, as root: modprobe vcan; ip "
                        f"link add dev {channel} type vcan; ip link set up {channel}), or "
                        "--lane uml (kernel SocketCAN inside User-Mode Linux) or --lane inproc"
                        ) from None


@contextlib.contextmanager
def open_lane(lane: Lane, out: Path, build_dir: Path, channel: str = "vcan0",
              mode: Scheduling = "event", firmware_file: Path | None = None,
              sample_time: float = 1e-3, realtime: bool | None = None
              ) -> Iterator[tuple[can.BusABC, Firmware]]:
    """Open a lane: yields ``(bus, firmware)`` with the firmware started.

    Parameters
    ----------
    lane : Lane
        ``vcan``, ``inproc`` or ``pil`` (``uml`` raises :class:`LaneError`: see the module
        doc).
    out : Path
        Generated folder.
    build_dir : Path
        Build folder (used unless ``firmware_file`` is given).
    channel : str
        CAN interface (vcan); for inproc the prefix of a fresh virtual channel name; for
        pil the channel name written into the bus log.
    mode : Scheduling
        Firmware scheduling: ``event`` (one step per sample, lockstep) or ``periodic``
        (own timer, realtime; not on the pil lane).
    firmware_file : Path, optional
        A ready :func:`build_firmware` result (skips the build).
    sample_time : float
        T in s: tick period of the inproc firmware in periodic mode, and the step of its
        simulated clock in a lockstep run (:class:`SampleClock`).
    realtime : bool, optional
        A paced run (default: for the periodic mode): the inproc lane stamps frames with
        the wall clock even in event mode, instead of the simulated clock of lockstep.

    Yields
    ------
    tuple of (can.BusABC, Firmware)
        The plant side's bus (an :class:`EchoBus`: its own frames come back too) and the
        running firmware. Both are shut down on exit (the firmware stopped if still
        running). Inproc in event mode: the firmware handles each frame sent on ``bus``
        before ``send`` returns (single thread, deterministic); frames sent by other buses
        on its channel wait for the next send or :meth:`InprocFirmware.pump`.

    Raises
    ------
    LaneError
        Unknown lane or ``uml``, a channel that cannot be opened, a failed build, or a
        firmware that does not start.
    """
    _check(lane)
    if mode not in SCHEDULINGS:
        raise ValueError(f"mode: {mode!r}; event or periodic is allowed")
    if lane == "pil":
        if mode != "event":
            raise LaneError("the pil lane runs lockstep only (firmware in event mode): under "
                            "-icount the emulated board's clock follows the host's only while "
                            "it sleeps")
        with _open_pil(out, build_dir, channel, firmware_file) as opened:
            yield opened
        return
    if lane == "inproc":
        virtual = f"{channel}-inproc-{os.getpid()}-{next(_inproc_channels)}"
        clock: Callable[[can.Message], float] = wall_clock
        if not (mode == "periodic" if realtime is None else realtime):
            clock = SampleClock(CanCodec.from_folder(out).message("Sensor").frame_id,
                                sample_time)
        bus = EchoBus(lane_bus(lane, virtual), clock=clock, channel=channel)
    else:
        bus = EchoBus(lane_bus(lane, channel))     # a missing channel fails before the build
    try:
        built = firmware_file or build_firmware(lane, out, build_dir)
        firmware = _firmware(lane, built, out, channel, mode, sample_time, bus)
        firmware.start()
    except BaseException as exc:
        bus.shutdown()
        if isinstance(exc, FirmwareError):
            raise LaneError(f"the {lane} firmware did not start: {_first_line(exc)}") from None
        raise
    try:
        yield bus, firmware
    finally:
        try:
            if firmware.running:
                firmware.stop()
        finally:
            bus.shutdown()


@contextlib.contextmanager
def _open_pil(out: Path, build_dir: Path, channel: str,
              firmware_file: Path | None) -> Iterator[tuple[can.BusABC, Firmware]]:
    """The pil lane: boot the image, then open slcan on its UART; qemu quits last."""
    from tflm_codegen.firmware_sim.hil.pil import PilBus, PilFirmware

    firmware = PilFirmware(firmware_file or build_firmware("pil", out, build_dir))
    try:
        firmware.start()
        bus = EchoBus(PilBus(firmware), channel=channel)
    except FirmwareError as exc:
        firmware.close()
        raise LaneError(f"the pil firmware did not start: {_first_line(exc)}") from None
    except BaseException:
        firmware.close()
        raise
    try:
        yield bus, firmware
    finally:
        try:
            if firmware.running:
                firmware.stop()
            bus.shutdown()
        finally:
            firmware.close()


def _firmware(lane: Lane, built: Path, out: Path, channel: str, mode: Scheduling,
              sample_time: float, bus: EchoBus) -> Firmware:
    """The lane's firmware object (not started); inproc event mode pumps on ``bus`` sends."""
    if lane != "inproc":
        return FirmwareProcess(built, channel, mode)
    from tflm_codegen.firmware_sim.hil.inproc import InprocFirmware

    inner = bus.inner
    assert isinstance(inner, VirtualBus) and isinstance(inner.channel_id, str), \
        "the inproc lane runs on a named channel of python-can's virtual bus"
    firmware = InprocFirmware(built, Path(out), inner.channel_id, mode, sample_time)
    if mode == "event":
        bus.after_send = firmware.pump
    return firmware


def _first_line(exc: BaseException) -> str:
    lines = [line for line in str(exc).splitlines() if line.strip()]
    return " ".join(lines[:2]) if lines else type(exc).__name__


def _check(lane: str) -> None:
    if lane == "uml":
        raise LaneError("--lane uml: the uml lane runs the vcan lane inside User-Mode Linux "
                        "(tflm-codegen hil --lane uml); it cannot be opened in this process")
    if lane not in LANES:
        raise LaneError(f"--lane: {lane!r} is not a lane; one of {', '.join(LANES)} is allowed")
