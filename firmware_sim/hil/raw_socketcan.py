"""A lean SocketCAN transport for the plant side of the vcan lane.

python-can's ``socketcan`` interface spends several system calls per frame: ``send`` reads
the clock and polls the socket (``select``) before writing, ``recv`` polls before reading.
On a kernel where a system call is cheap that is nothing, but inside User-Mode Linux
(every system call trapped by the host; no vDSO) it measured 348 µs per ``send`` against
65 µs for the write alone, and as much again per received frame, so a 1 kHz realtime run
(one sensor frame out, three frames in per sample) needed more than the one CPU the guest
has. :class:`RawSocketcanBus` is a python-can :class:`can.BusABC` (only ``send`` and
``_recv_internal``, python-can's extension points) doing one system call per frame where
it can: ``send`` is a single non-blocking write; ``_recv_internal`` reads without waiting
first and polls only when nothing is there. Received frames carry the kernel's receive
timestamp (``SO_TIMESTAMP``), so a frame read late keeps the time it arrived. The receive
buffer is enlarged (``SO_RCVBUFFORCE`` when allowed, e.g. as root inside UML; else
``SO_RCVBUF`` up to the system's limit); when it is granted in full (:attr:`holds_frames`)
a realtime run's frames can wait there while the plant is busy sending, and are read after
the paced loop.
"""

from __future__ import annotations

import errno
import select
import socket
import struct
from typing import Any

import can

__all__ = ["RECEIVE_BUFFER", "RawSocketcanBus"]

RECEIVE_BUFFER = 32 * 1024 * 1024
"""Bytes of receive buffer asked for (a 2,000-sample run brings ~6,400 frames)."""

_FRAME = struct.Struct("=IBBBB64s")
"""``struct canfd_frame``: can_id, len, flags, two reserved bytes, data (CANFD_MTU 72)."""
_CLASSIC_MTU = 16
_FD_MTU = _FRAME.size
_TIMEVAL = struct.Struct("@ll")
_EFF_FLAG, _RTR_FLAG, _ERR_FLAG = 0x80000000, 0x40000000, 0x20000000
_EFF_MASK, _SFF_MASK = 0x1FFFFFFF, 0x7FF
_BRS, _ESI = 0x01, 0x02
_SO_RCVBUFFORCE = getattr(socket, "SO_RCVBUFFORCE", 33)
_SO_TIMESTAMP = getattr(socket, "SO_TIMESTAMP", 29)
_CAN_RAW_FD_FRAMES = getattr(socket, "CAN_RAW_FD_FRAMES", 5)


class RawSocketcanBus(can.BusABC):
    """Classic and FD frames on a SocketCAN interface, one system call per frame.

    Parameters
    ----------
    channel : str
        The interface, e.g. ``vcan0``.

    Raises
    ------
    OSError
        The interface cannot be opened (no CAN support, no such interface).
    """

    def __init__(self, channel: str, **kwargs: Any) -> None:
        self.channel = channel
        self.socket = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        try:
            self.socket.setsockopt(socket.SOL_CAN_RAW, _CAN_RAW_FD_FRAMES, 1)
            self.socket.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMP, 1)
            try:
                self.socket.setsockopt(socket.SOL_SOCKET, _SO_RCVBUFFORCE, RECEIVE_BUFFER)
            except PermissionError:
                self.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
            granted = self.socket.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
            self.socket.bind((channel,))
            self.socket.setblocking(False)
        except OSError:
            self.socket.close()
            raise
        self.channel_info = f"raw SocketCAN on {channel}"
        self.holds_frames = granted >= RECEIVE_BUFFER
        """The receive buffer holds a whole run's frames (Linux reports twice the size
        asked for; ``SO_RCVBUF`` alone is capped by ``net.core.rmem_max``)."""
        super().__init__(channel=channel, **kwargs)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Write ``msg`` at once (``timeout`` is not used: a full queue is an error)."""
        del timeout
        can_id = msg.arbitration_id | (_EFF_FLAG if msg.is_extended_id else 0)
        data = bytes(msg.data)
        flags = (_BRS if msg.bitrate_switch else 0) | (_ESI if msg.error_state_indicator
                                                       else 0)
        frame = _FRAME.pack(can_id, len(data), flags, 0, 0, data)
        try:
            self.socket.send(frame if msg.is_fd else frame[:_CLASSIC_MTU])
        except OSError as exc:
            raise can.CanOperationError(f"{self.channel_info}: send failed: {exc}",
                                        exc.errno) from None

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        msg = self._read()
        if msg is None and timeout != 0:
            readable, _, _ = select.select([self.socket], [], [], timeout)
            if readable:
                msg = self._read()
        return msg, False

    def _read(self) -> can.Message | None:
        """One waiting frame, or None when there is none (error and remote frames too)."""
        try:
            data, ancillary, _, _ = self.socket.recvmsg(_FD_MTU, socket.CMSG_SPACE(
                _TIMEVAL.size))
        except BlockingIOError:
            return None
        except OSError as exc:
            if exc.errno == errno.EAGAIN:
                return None
            raise can.CanOperationError(f"{self.channel_info}: receive failed: {exc}",
                                        exc.errno) from None
        can_id, length, flags = struct.unpack_from("=IBB", data)
        if can_id & (_ERR_FLAG | _RTR_FLAG):
            return None
        stamp = 0.0
        for level, kind, value in ancillary:
            if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMP:
                seconds, micros = _TIMEVAL.unpack_from(value)
                stamp = seconds + micros * 1e-6
        extended = bool(can_id & _EFF_FLAG)
        return can.Message(timestamp=stamp, channel=self.channel,
                           arbitration_id=can_id & (_EFF_MASK if extended else _SFF_MASK),
                           is_extended_id=extended, is_fd=len(data) == _FD_MTU,
                           bitrate_switch=bool(flags & _BRS),
                           error_state_indicator=bool(flags & _ESI),
                           data=data[8:8 + length], check=False)

    def shutdown(self) -> None:
        super().shutdown()
        self.socket.close()
