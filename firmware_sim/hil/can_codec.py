"""Plant/test-side codec of the observer's CAN frames, from the generated ``<name>.dbc``.

Signals are encoded and decoded by cantools from the same DBC the C codecs are generated
from, and the E2E protection (AUTOSAR profile 2, the DataIDList of each frame read from that
DBC) comes from :mod:`tflm_codegen.can.e2e`, the one Python definition of it, so Python and C
cannot disagree silently. Frames are python-can :class:`can.Message`
objects, ready for any :class:`can.BusABC`.

Example
-------
>>> codec = CanCodec.from_folder(out)                               # doctest: +SKIP
>>> sender = E2ESender()                                            # doctest: +SKIP
>>> msg = codec.encode("Sensor", {"SliderPosition": 0.1, "TipDeflection": 0.0,
...                               "Force": 2.0}, sender.next("Sensor"))  # doctest: +SKIP
>>> codec.decode(msg).signals["SliderPosition"]                      # doctest: +SKIP
0.1
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import can
from cantools.database.can import Database, Message

from tflm_codegen.can.dbc import load_dbc, message_attribute, message_data_id_list
from tflm_codegen.can.e2e import CounterCheck, check_counter, frame_crc, next_counter
from tflm_codegen.can.layout import counter_signal, crc_signal
from tflm_codegen.firmware_sim.toolchain.programs import folder_name

__all__ = ["CanCodec", "DecodedFrame", "E2EError", "E2EReceiver", "E2ESender"]


class E2EError(ValueError):
    """A frame failed the E2E or format check (message names the frame and the reason)."""


@dataclass(frozen=True)
class DecodedFrame:
    """A checked, decoded frame.

    Attributes
    ----------
    name : str
        DBC message name.
    counter : int
        E2E alive counter (0..15).
    signals : dict of str to float or int
        Physical values (SI units of the DBC); choices as their raw numbers. For the
        multiplexed ``Status`` frame only the signals of its ``Page``.
    """

    name: str
    counter: int
    signals: dict[str, float | int]


class CanCodec:
    """Encode and check the frames of one generated folder.

    Parameters
    ----------
    dbc : path or str or Database
        ``<name>.dbc`` file, its text, or a parsed database.
    """

    def __init__(self, dbc: str | PathLike[str] | Database) -> None:
        if isinstance(dbc, Database):
            self.db = dbc
        elif isinstance(dbc, PathLike) or (isinstance(dbc, str) and dbc.endswith(".dbc")):
            self.db = load_dbc(Path(dbc).read_text(encoding="utf-8"))
        else:
            self.db = load_dbc(dbc)
        self._data_ids: dict[str, tuple[int, ...]] = {}

    @classmethod
    def from_folder(cls, out: str | PathLike[str]) -> CanCodec:
        """The codec of a generated folder (its ``report.json`` names the DBC)."""
        return cls(Path(out) / f"{folder_name(Path(out))}.dbc")

    def message(self, name: str) -> Message:
        """The DBC message ``name`` (e.g. ``Sensor``, ``Estimate1``, ``Status``)."""
        return self.db.get_message_by_name(name)

    def frame_ids_from(self, node: str) -> frozenset[int]:
        """Identifiers of the frames ``node`` sends (DBC senders, e.g. ``Observer``)."""
        return frozenset(m.frame_id for m in self.db.messages if node in m.senders)

    def data_ids(self, name: str) -> tuple[int, ...]:
        """The AUTOSAR E2E profile 2 DataIDList of a frame (DBC attribute ``E2EDataIDList``):
        16 bytes, entry ``c`` is the data ID a frame with counter ``c`` is protected with.
        Parsed from the DBC once per frame, not on every encode and decode."""
        if name not in self._data_ids:
            self._data_ids[name] = message_data_id_list(self.message(name))
        return self._data_ids[name]

    def encode(self, name: str, values: Mapping[str, float | int | str], counter: int,
               strict: bool = True) -> can.Message:
        """A protected frame: signals from ``values``, then counter and CRC.

        Parameters
        ----------
        name : str
            DBC message name.
        values : mapping
            Physical value of every signal but the E2E header (``<name>CRC``,
            ``<name>Counter``; SI units, or a choice by its name; for the
            status frame ``Page`` and that page's signals).
        counter : int
            Alive counter (0..15).
        strict : bool
            Refuse values outside the DBC range (False: encode them anyway, e.g. to test
            the receiver's range check; they must still fit the raw width).

        Returns
        -------
        can.Message
            Identifier, extended and FD flags and payload as the DBC says.

        Raises
        ------
        cantools.database.EncodeError
            A value outside its DBC range, or a missing signal.
        """
        message = self.message(name)
        header = {crc_signal(name): 0, counter_signal(name): counter}
        payload = bytearray(message.encode({**values, **header}, scaling=True, strict=strict))
        payload[0] = frame_crc(self.data_ids(name), payload)
        return can.Message(arbitration_id=message.frame_id,
                           is_extended_id=message.is_extended_frame, is_fd=message.is_fd,
                           data=bytes(payload))

    def decode(self, msg: can.Message) -> DecodedFrame:
        """Check format and CRC of a received frame and decode it.

        Raises
        ------
        E2EError
            Unknown identifier, length or FD flag not as in the DBC, or a CRC mismatch.
        """
        try:
            message = self.db.get_message_by_frame_id(msg.arbitration_id)
        except KeyError:
            raise E2EError(f"0x{msg.arbitration_id:X}: unknown identifier") from None
        data = bytes(msg.data)
        if (len(data) != message.length or bool(msg.is_fd) != message.is_fd
                or bool(msg.is_extended_id) != message.is_extended_frame):
            raise E2EError(f"{message.name}: {len(data)} bytes, fd={msg.is_fd}, "
                           f"extended={msg.is_extended_id}; the DBC says {message.length} "
                           f"bytes, fd={message.is_fd}, extended={message.is_extended_frame}")
        expected = frame_crc(self.data_ids(message.name), data)
        if data[0] != expected:
            raise E2EError(f"{message.name}: CRC 0x{data[0]:02X}, expected 0x{expected:02X}")
        # cantools' hint covers container frames too; a plain frame decoded without choices
        # gives a number per signal
        signals: dict[str, float | int] = dict(
            message.decode(data, decode_choices=False, scaling=True))  # type: ignore[arg-type]
        counter = int(signals.pop(counter_signal(message.name)))
        signals.pop(crc_signal(message.name))
        return DecodedFrame(message.name, counter, signals)


class E2ESender:
    """Alive counters of the frames one node sends (each frame its own, from 0)."""

    def __init__(self) -> None:
        self._counters: dict[str, int] = {}

    def next(self, name: str) -> int:
        """The counter for the next ``name`` frame (0, 1, .., 15, 0, ..)."""
        counter = self._counters.get(name, 0)
        self._counters[name] = next_counter(counter)
        return counter


class E2EReceiver:
    """Checks frames like the C application: CRC, then the alive counter per frame.

    Parameters
    ----------
    codec : CanCodec
        Codec of the folder.
    max_delta : int, optional
        Largest accepted counter step; default the DBC's ``E2EMaxDeltaCounter`` of each
        frame, or 1 for frames that do not carry it (sent by the observer).
    """

    def __init__(self, codec: CanCodec, max_delta: int | None = None) -> None:
        self.codec = codec
        self.max_delta = max_delta
        self._last: dict[str, int] = {}

    def receive(self, msg: can.Message) -> DecodedFrame:
        """Check and decode one frame; the counter becomes the reference for the next.

        Raises
        ------
        E2EError
            On a format or CRC error, a repeated or late counter (the reference stays) or a
            jump beyond the delta (it becomes the reference).
        """
        frame = self.codec.decode(msg)
        limit = self.max_delta
        if limit is None:
            try:
                limit = message_attribute(self.codec.message(frame.name), "E2EMaxDeltaCounter")
            except KeyError:                # a DBC without the attribute: a delta of 1
                limit = 1
        verdict = check_counter(self._last.get(frame.name), frame.counter, limit)
        if verdict in (CounterCheck.ACCEPTED, CounterCheck.JUMPED):
            self._last[frame.name] = frame.counter
        if verdict is not CounterCheck.ACCEPTED:
            raise E2EError(f"{frame.name}: counter {frame.counter} {verdict.value}")
        return frame
