"""Bus log files: reading one, writing one, and the checks every reader of a log makes.

Reading (:func:`read_frames`): any format :class:`can.LogReader` reads (candump ``-L``
``.log``, ``.asc``, ``.blf``, ``.csv``, ``.trc``, ``.db``, ``.mf4`` with the optional package
asammdf, and the text ones gzip-compressed: ``.log.gz`` ...), data frames only, with
finite timestamps spanning at most :data:`MAX_SPAN_S`, optionally of one channel.

Writing (:func:`log_writer`): python-can's writer of the file's suffix, except for candump
``-L`` (``.log``, ``.log.gz``): :class:`CandumpWriter` writes the lines exactly as can-utils'
``candump -L`` does, without the `` R``/`` T`` direction mark python-can's writer appends
(some importers refuse it; the direction is kept by the formats that define it: ``.asc``,
``.blf``, ``.trc``, ``.mf4``). Timestamps never step backwards in a written log: a frame
stamped before the previous one (a sender's clock against the receiver's) is written at the
previous time.

:func:`check_config_hash`: the observer's ``Status`` frames carry the first 32 bits of the
config hash of the firmware that sent them; a log of another config's firmware is refused.
"""

from __future__ import annotations

import copy
import gzip
import importlib
import math
import sqlite3
import struct
import zlib
from collections.abc import Iterable
from pathlib import Path
from typing import Any, TextIO

import can
from can.io.blf import BLFParseError
from can.io.generic import TextIOMessageWriter

from tflm_codegen.errors import TflmError
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec, E2EError
from tflm_codegen.firmware_sim.hil.modes import log_suffixes_text, missing_log_package

__all__ = ["MAX_SPAN_S", "BusLogError", "CandumpWriter", "check_config_hash", "frame_text",
           "log_writer", "read_frames"]

MAX_SPAN_S = 600.0
"""Longest log a reader takes, s: a replay's ticks (one per status or sample period) and the
firmware's answers are held in memory (a 1 h log took 340 MB), and the firmware's µs clock
compares differences below 2^31 µs (36 min) only."""

_READER_ERRORS: tuple[type[Exception], ...] = (
    OSError, ValueError, TypeError, IndexError, KeyError, EOFError, struct.error, zlib.error,
    sqlite3.Error, BLFParseError, can.CanError, NotImplementedError)
"""What python-can's readers raise on junk."""


def _optional_reader_errors(path: Path) -> tuple[type[Exception], ...]:
    """What the optional package behind the reader of ``path`` raises on junk: asammdf's
    ``MdfException`` for ``.mf4`` (already imported by python-can when installed)."""
    if path.suffix.lower() != ".mf4":
        return ()
    return (importlib.import_module("asammdf.blocks.utils").MdfException,)


class BusLogError(TflmError):
    """A bus log cannot be used: unreadable, bad timestamps, no frame of the channel, or
    recorded with another config's firmware."""


def read_frames(path: Path, channel: str | None = None) -> list[can.Message]:
    """Every data frame of the log at ``path`` (error and remote frames left out).

    Parameters
    ----------
    path : Path
        The log; its suffix names the format.
    channel : str, optional
        Keep only the frames of this channel, as the log names it (``vcan0`` in a candump
        log; ASC, TRC and MF4 number their channels: ``0``, ``1`` ...).

    Raises
    ------
    BusLogError
        Unreadable or unknown format (or its optional reader absent), a non-finite
        timestamp, too long a span, no frame of ``channel``.
    """
    package = missing_log_package(path.name)
    if package is not None:
        raise BusLogError(f"{path}: reading a {path.suffix} log needs the optional package "
                          f"{package}, which is not installed (pip install {package}); another "
                          "format (.log, .asc, .blf, .csv, .trc, .db) is allowed")
    try:
        frames = [msg for msg in can.LogReader(path)
                  if not msg.is_error_frame and not msg.is_remote_frame]
    except (*_READER_ERRORS, *_optional_reader_errors(path)) as exc:
        raise BusLogError(f"{path}: cannot be read as a bus log ({exc}); a log python-can "
                          f"reads ({log_suffixes_text()}) is allowed") from None
    if channel is not None:
        found = sorted({str(msg.channel) for msg in frames})
        frames = [msg for msg in frames if str(msg.channel) == channel]
        if not frames:
            raise BusLogError(f"{path}: holds no frame on channel {channel!r}; its channels "
                              f"({', '.join(found) or 'none'}) are allowed")
    if frames:
        _check_times(frames, path)
    return frames


def _check_times(frames: list[can.Message], path: Path) -> None:
    """Finite timestamps spanning at most :data:`MAX_SPAN_S`."""
    for number, msg in enumerate(frames, 1):
        if not math.isfinite(msg.timestamp):
            raise BusLogError(f"{path}: frame {number} has the timestamp {msg.timestamp}; "
                              "finite timestamps (s) are allowed")
    span = max(msg.timestamp for msg in frames) - frames[0].timestamp
    if span > MAX_SPAN_S:
        raise BusLogError(f"{path}: spans {span:.6g} s from its first frame; a log of at "
                          f"most {MAX_SPAN_S:g} s is allowed (cut it into pieces)")


def check_config_hash(codec: CanCodec, frames: Iterable[can.Message], expected: str,
                      path: Path) -> int:
    """Refuse a log whose observer ``Status`` frames name another config.

    Parameters
    ----------
    codec : CanCodec
        The CAN map the log is decoded with.
    frames : iterable of can.Message
        The log's frames.
    expected : str
        The config hash (hex SHA-256) of the firmware or config the log is used with.
    path : Path
        The log (for the message).

    Returns
    -------
    int
        Status frames checked (0: the log has none, nothing could be checked).

    Raises
    ------
    BusLogError
        A Status frame (CRC intact) carries another hash.
    """
    want = int(expected[:8], 16)
    status_id = codec.message("Status").frame_id
    checked = 0
    for msg in frames:
        if msg.arbitration_id != status_id:
            continue
        try:
            found = codec.decode(msg).signals.get("ConfigHash")
        except E2EError:
            continue
        if found is None:
            continue
        if int(found) != want:
            raise BusLogError(f"{path}: its Status frames carry the config hash "
                              f"{int(found):08x}, this config's is {want:08x}; a log of "
                              "firmware generated from this config is allowed")
        checked += 1
    return checked


def frame_text(msg: can.Message) -> str:
    """The frame as ``cansend`` takes it and ``candump`` prints it: ``ID#DATA`` (3 hex digits
    of an 11-bit id, 8 of a 29-bit one), ``ID##<flags>DATA`` for CAN FD (1 BRS, 2 ESI),
    ``ID#R`` for a remote frame."""
    ident = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
    if msg.is_remote_frame:
        return f"{ident}#R"
    if msg.is_fd:
        flags = (1 if msg.bitrate_switch else 0) | (2 if msg.error_state_indicator else 0)
        return f"{ident}##{flags:X}{msg.data.hex().upper()}"
    return f"{ident}#{msg.data.hex().upper()}"


class CandumpWriter(TextIOMessageWriter):
    """candump ``-L`` lines as can-utils writes them: ``(seconds) channel id#data``
    (``id##<flags>data`` for CAN FD, ``id#R`` for a remote frame; 3 hex digits for an
    11-bit id, 8 for a 29-bit one). Error frames are left out."""

    def __init__(self, file: Path | TextIO, channel: str = "vcan0", **kwargs: Any) -> None:
        super().__init__(file, mode="w")
        self.channel = channel

    def on_message_received(self, msg: can.Message) -> None:
        if msg.is_error_frame:
            return
        channel = msg.channel if msg.channel is not None else self.channel
        if isinstance(channel, int) or str(channel).isdigit():
            channel = f"can{channel}"
        self.file.write(f"({msg.timestamp:.6f}) {channel} {frame_text(msg)}\n")


class _Monotonic(can.Listener):
    """Forwards frames to ``writer`` with timestamps that never step backwards."""

    def __init__(self, writer: can.Listener) -> None:
        self._writer = writer
        self._last = -math.inf

    def on_message_received(self, msg: can.Message) -> None:
        if msg.timestamp < self._last:
            msg = copy.copy(msg)
            msg.timestamp = self._last
        self._last = msg.timestamp
        self._writer.on_message_received(msg)

    def stop(self) -> None:
        self._writer.stop()


def log_writer(path: Path) -> can.Listener:
    """The writer of the log file ``path`` (its suffix names the format; module doc)."""
    name = path.name.lower()
    if name.endswith(".log"):
        return _Monotonic(CandumpWriter(path))
    if name.endswith(".log.gz"):
        return _Monotonic(CandumpWriter(gzip.open(path, "wt", encoding="ascii")))
    return _Monotonic(can.Logger(path))
