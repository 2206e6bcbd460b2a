"""End-to-end protection of the CAN frames: AUTOSAR E2E profile 2 and the receiver's counter rule.

The one Python definition of the protection, used by the generator (the DataIDList of each
frame in the DBC, :func:`data_id_list`; the CRC table of the C application,
:func:`crc8_table`) and by the plant/test-side codec
(:mod:`tflm_codegen.firmware_sim.hil.can_codec`), so that Python and C cannot disagree silently.

What is AUTOSAR E2E profile 2 (checked against cantools'
``cantools.autosar.end_to_end.check_profile2_crc``):

* byte 0 of every protected frame is the CRC, the low nibble of byte 1 the counter
  (0..15, +1 per frame sent, wrapping);
* the CRC is CRC-8H2F (the AUTOSAR CRC-8: polynomial 0x2F, initial value 0xFF, no
  reflection, final XOR 0xFF; check value 0xDF for the ASCII bytes ``123456789``) over the
  payload bytes 1 .. len-1 followed by one data-ID byte, ``DataIDList[counter]``;
* the DataIDList is 16 bytes per frame. Here it is derived from the frame's 16-bit data ID
  (``can.frames.<role>.data_id``, DBC ``E2EDataID``), :func:`data_id_list`:
  ``DataIDList[c]`` = CRC-8H2F of (data ID low byte, data ID high byte, c). The 16 entries of
  one list are distinct, and the lists of two data IDs are either equal (their XOR is a
  multiple of the polynomial 0x12F, which the config refuses) or differ at every counter.

What is this project's own (the receiver's state machine, in the spirit of profile 2's
``MaxDeltaCounter`` but not its ``E2E_P02Check`` status machine): a receiver accepts a frame
when ``1 <= (received - last) mod 16 <= max_counter_delta``, calls a difference of 0 a
repetition, one of ``16 - late_window(max_counter_delta)`` .. 15 a late frame (behind the
last accepted one: reordered or delayed on the bus; the reference stays) and anything
between a jump. The first frame after start-up (or after a timeout) is accepted whatever
its counter; after a jump the received counter becomes the new reference (the frame
itself is rejected), so one lost burst does not lock a stream out.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from enum import Enum

__all__ = [
    "COUNTER_MODULUS",
    "CRC_CHECK_VALUE",
    "CRC_INIT",
    "CRC_POLYNOMIAL",
    "CRC_XOR_OUT",
    "PROFILE",
    "CounterCheck",
    "check_counter",
    "crc8_h2f",
    "crc8_table",
    "data_id_list",
    "frame_crc",
    "late_window",
    "next_counter",
]

PROFILE = "PROFILE_02"
"""The AUTOSAR E2E profile of every frame (DBC ``E2EProfile``; the ARXML category name)."""

CRC_POLYNOMIAL = 0x2F
"""x^8 + x^5 + x^3 + x^2 + x + 1 (CRC-8H2F, the AUTOSAR CRC-8 of profile 2)."""

CRC_INIT = 0xFF
"""Initial register value."""

CRC_XOR_OUT = 0xFF
"""Final XOR."""

CRC_CHECK_VALUE = 0xDF
"""CRC-8H2F (CRC-8/AUTOSAR) of ``b"123456789"`` (the catalogue check value)."""

COUNTER_MODULUS = 16
"""The counter is 4 bits wide; the DataIDList has one entry per counter value."""


class CounterCheck(Enum):
    """Outcome of the alive-counter check of one received frame."""

    ACCEPTED = "accepted"
    REPEATED = "repeated"
    LATE = "late"
    JUMPED = "jumped"


def crc8_table() -> tuple[int, ...]:
    """The 256-entry lookup table of CRC-8 with :data:`CRC_POLYNOMIAL` (MSB first).

    Returns
    -------
    tuple of int
        ``table[b]`` is the register after shifting the byte ``b`` through the polynomial
        division, so ``crc = table[crc ^ byte]`` processes one byte.
    """
    table = []
    for byte in range(256):
        register = byte
        for _ in range(8):
            register = ((register << 1) ^ CRC_POLYNOMIAL) if register & 0x80 else register << 1
            register &= 0xFF
        table.append(register)
    return tuple(table)


_TABLE = crc8_table()


def crc8_h2f(data: Iterable[int]) -> int:
    """CRC-8H2F (CRC-8/AUTOSAR) of a byte string.

    Parameters
    ----------
    data : iterable of int
        Bytes (0..255).

    Returns
    -------
    int
        The CRC (0..255), initial value :data:`CRC_INIT`, final XOR :data:`CRC_XOR_OUT`.

    Examples
    --------
    >>> hex(crc8_h2f(b"123456789"))
    '0xdf'
    """
    register = CRC_INIT
    for byte in data:
        register = _TABLE[register ^ byte]
    return register ^ CRC_XOR_OUT


def data_id_list(data_id: int) -> tuple[int, ...]:
    """The profile 2 DataIDList of a frame with the 16-bit data ID ``data_id``.

    Parameters
    ----------
    data_id : int
        The frame's data ID (0..0xFFFF; DBC ``E2EDataID``).

    Returns
    -------
    tuple of int
        16 bytes; entry ``c`` (the data ID of a frame with counter ``c``) is
        ``crc8_h2f((data_id & 0xFF, data_id >> 8, c))``.

    Raises
    ------
    ValueError
        If ``data_id`` is not 16 bits.
    """
    if not 0 <= data_id <= 0xFFFF:
        raise ValueError(f"data ID {data_id} is not a 16-bit value")
    return tuple(crc8_h2f((data_id & 0xFF, data_id >> 8, counter))
                 for counter in range(COUNTER_MODULUS))


def frame_crc(data_ids: Sequence[int], payload: bytes | bytearray) -> int:
    """The profile 2 CRC of a frame: over ``payload[1:]`` and ``data_ids[counter]``.

    Parameters
    ----------
    data_ids : sequence of int
        The frame's DataIDList (16 bytes, DBC ``E2EDataIDList``).
    payload : bytes or bytearray
        The whole frame payload (at least 2 bytes); byte 0 (the CRC itself) is not covered,
        the low nibble of byte 1 is the counter that picks the data ID.

    Returns
    -------
    int
        The value that belongs in byte 0.

    Raises
    ------
    ValueError
        If ``data_ids`` is not 16 bytes or the payload is shorter than 2 bytes.
    """
    if len(data_ids) != COUNTER_MODULUS or not all(0 <= d <= 0xFF for d in data_ids):
        raise ValueError(f"a DataIDList is {COUNTER_MODULUS} bytes, not {list(data_ids)}")
    if len(payload) < 2:
        raise ValueError("a profile 2 frame has at least the CRC and counter bytes")
    return crc8_h2f(bytes(payload[1:]) + bytes((data_ids[payload[1] & 0x0F],)))


def next_counter(counter: int) -> int:
    """The alive counter of the next frame: ``(counter + 1) mod 16``."""
    return (counter + 1) % COUNTER_MODULUS


def late_window(max_delta: int) -> int:
    """How far behind the last accepted counter a frame is late rather than a jump.

    ``min(max_delta, 15 - max_delta)``: as far back as a frame may step forward, and never
    overlapping the forward window (1..``max_delta``), so no difference mod 16 is both.
    """
    return min(max_delta, COUNTER_MODULUS - 1 - max_delta)


def check_counter(last: int | None, received: int, max_delta: int) -> CounterCheck:
    """Classify a received alive counter against the last accepted one.

    Parameters
    ----------
    last : int or None
        Counter of the last accepted frame of this stream; None before the first frame
        (and after a timeout), when any counter is accepted.
    received : int
        Counter of the frame (0..15).
    max_delta : int
        Largest accepted difference (1..14); 1 allows no lost frame.

    Returns
    -------
    CounterCheck
        ``ACCEPTED`` for ``1 <= (received - last) mod 16 <= max_delta``, ``REPEATED`` for
        a difference of 0, ``LATE`` for one of ``16 - late_window(max_delta)`` .. 15,
        ``JUMPED`` otherwise.
    """
    if last is None:
        return CounterCheck.ACCEPTED
    delta = (received - last) % COUNTER_MODULUS
    if delta == 0:
        return CounterCheck.REPEATED
    if delta >= COUNTER_MODULUS - late_window(max_delta):
        return CounterCheck.LATE
    return CounterCheck.ACCEPTED if delta <= max_delta else CounterCheck.JUMPED
