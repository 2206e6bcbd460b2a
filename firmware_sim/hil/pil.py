"""The ``pil`` lane: the Cortex-M4F image on the emulated board, CAN as slcan over its UART.

:class:`PilFirmware` boots the PIL image of a generated folder
(:func:`tflm_codegen.firmware_sim.toolchain.pil.build_pil`) on
:class:`~tflm_codegen.firmware_sim.toolchain.pil.PilMachine` and has the ``start``/``stop``/
``kill`` interface of the other lanes' firmware:

* ``kill`` is a power loss: the guest's CPU stops (QMP ``stop``) and the frames sent to it
  meanwhile are not delivered (:class:`PilBus` drops them, as a powered-off node does not
  hear the bus; delivered later, qemu's UART would hand them to the restarted image);
* ``start`` after a ``kill`` is the restart: a board reset (QMP ``system_reset``), the image
  boots from its reset vector (counters, E2E references and the observer start over) with
  its slcan channel closed, so :class:`PilBus` opens it again before its next frame;
* ``stop`` reads the execution profile and the stack out of the guest's memory
  (:attr:`PilFirmware.profile`, all lifetimes merged) and pauses the board; qemu quits
  when the lane closes (:meth:`PilFirmware.close`, after the bus).

The plant side's bus is ``can.Bus(interface="slcan", channel="socket://127.0.0.1:PORT",
sleep_after_open=0)`` (python-can's slcan interface over pyserial's socket URL), inside a
:class:`PilBus`. After each boot it asks the version (``V``, slcanBus.get_version) until
the image answers, then opens the channel (``O``, slcanBus.open): a run starts only on a
board known to hear the bus, and an image that does not answer is an error at once
(:data:`BOOT_TIMEOUT_S`), not a run of unanswered samples.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import can

from tflm_codegen.firmware_sim.toolchain.firmware import FirmwareError, FirmwareResult
from tflm_codegen.firmware_sim.toolchain.pil import PilMachine, PilProfile
from tflm_codegen.firmware_sim.toolchain.qemu import QemuError

__all__ = ["PilBus", "PilFirmware"]

BOOT_TIMEOUT_S = 10.0
"""Longest wait, s, for a booted image to answer the version request."""
VERSION_ATTEMPT_S = 0.05
"""Wait for one version answer, s, before asking again."""


class PilFirmware:
    """The PIL image on qemu as a lane's firmware.

    Parameters
    ----------
    elf : Path
        The PIL image (its application runs in event mode: lockstep).
    """

    def __init__(self, elf: Path) -> None:
        self.elf = Path(elf)
        self.machine = PilMachine(self.elf)
        self.profile: PilProfile | None = None
        self.lifetime = 0
        self._up = False

    @property
    def running(self) -> bool:
        return self._up

    @property
    def channel(self) -> str:
        """The slcan channel of the board's UART0 (valid once started)."""
        return self.machine.channel

    def start(self) -> PilFirmware:
        """Power on: boot qemu the first time, reset the board after a :meth:`kill`."""
        if self._up:
            raise FirmwareError("the PIL image is already running")
        try:
            if self.machine.running:
                self.machine.reset()
                self.machine.resume()
            else:
                self.machine.start()
        except QemuError as exc:
            raise FirmwareError(str(exc)) from None
        self._up = True
        self.lifetime += 1
        return self

    def stop(self, signum: int = signal.SIGTERM, timeout: float = 10.0) -> FirmwareResult:
        """Pause the board and read its profile; the summary line is the SocketCAN port's."""
        del signum, timeout
        if not self._up:
            raise FirmwareError("the PIL image is not running")
        profile = self._power_off()
        return FirmwareResult(0, f"stopped: {profile.steps} steps, state {profile.state}\n")

    def kill(self) -> FirmwareResult:
        """Power loss: the board stops at once (its profile so far is kept)."""
        if not self._up:
            raise FirmwareError("the PIL image is not running")
        self._power_off()
        return FirmwareResult(-signal.SIGKILL, "")

    def close(self) -> str:
        """Quit qemu; returns its stderr (fault messages of the image)."""
        self._up = False
        return self.machine.close()

    def _power_off(self) -> PilProfile:
        try:
            self.machine.pause()
            lifetime = PilProfile.read(self.machine, self.elf)
        except QemuError as exc:
            raise FirmwareError(str(exc)) from None
        finally:
            self._up = False
        self.profile = lifetime if self.profile is None else self.profile.merged(lifetime)
        return lifetime


class PilBus(can.BusABC):
    """python-can slcan on the board's UART; frames to a powered-off board are not delivered.

    Only python-can's documented extension points (``send``, ``_recv_internal``,
    ``shutdown``); the slcan bus is used through its public ``send``/``recv``.

    Parameters
    ----------
    firmware : PilFirmware
        The started firmware (its :attr:`PilFirmware.channel`).
    """

    def __init__(self, firmware: PilFirmware) -> None:
        from can.interfaces.slcan import slcanBus  # what can.Bus imports for "slcan"

        self.firmware = firmware
        slcan = can.Bus(interface="slcan", channel=firmware.channel, sleep_after_open=0)
        assert isinstance(slcan, slcanBus), "interface='slcan' opens python-can's slcan bus"
        self.slcan = slcan
        super().__init__(channel=firmware.channel)
        self.channel_info = f"slcan on the emulated UART0 at {firmware.channel}"
        try:
            self._open_when_booted()
        except FirmwareError:
            self.shutdown()
            raise
        self._lifetime = firmware.lifetime

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if not self.firmware.running:
            return
        if self._lifetime != self.firmware.lifetime:          # the board was reset
            self._open_when_booted()
            self._lifetime = self.firmware.lifetime
        self.slcan.send(msg, timeout)

    def _open_when_booted(self) -> None:
        """Ask the version until the image answers (it hears the bus), then open the channel.

        Raises
        ------
        FirmwareError
            No answer within :data:`BOOT_TIMEOUT_S`.
        """
        deadline = time.monotonic() + BOOT_TIMEOUT_S
        while self.slcan.get_version(VERSION_ATTEMPT_S)[0] is None:
            if time.monotonic() > deadline:
                raise FirmwareError(f"the PIL image did not answer on {self.firmware.channel} "
                                    f"within {BOOT_TIMEOUT_S:g} s of its boot")
        self.slcan.open()

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self.slcan.recv(timeout), False

    def shutdown(self) -> None:
        super().shutdown()
        self.slcan.shutdown()
