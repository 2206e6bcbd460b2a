"""End-to-end protection of the CAN frames: CRC-8 SAE J1850 and the 4-bit alive counter.

The one Python definition of the protection, used by the generator (the CRC table of the
C application, :func:`crc8_table`) and by the plant/test-side codec
(:mod:`tflm_codegen.firmware_sim.hil.can_codec`), so that Python and C cannot disagree silently.

In the spirit of AUTOSAR E2E profiles 1 and 11 (not claimed bit-compatible with either):

* byte 0 of every protected frame is the CRC, the low nibble of byte 1 the alive counter;
* the CRC is CRC-8/SAE-J1850 (polynomial 0x1D, initial value 0xFF, no reflection, final
  XOR 0xFF; check value 0x4B for the ASCII bytes ``123456789``) over the 16-bit data ID,
  low byte first, followed by the payload bytes 1 .. len-1 (all but the CRC byte);
* the counter counts 0..15 and wraps; a receiver accepts a frame when
  ``1 <= (received - last) mod 16 <= max_counter_delta``, calls a difference of 0 a
  repetition, one of ``16 - late_window(max_counter_delta)`` .. 15 a late frame (behind the
  last accepted one: reordered or delayed on the bus; the reference stays) and anything
  between a jump. The first frame after start-up (or after a timeout) is accepted whatever
  its counter; after a jump the received counter becomes the new reference (the frame
  itself is rejected), so one lost burst does not lock a stream out.
"""

from __future__ import annotations

from collections.abc import Iterable
from enum import Enum

__all__ = [
    "COUNTER_MODULUS",
    "CRC_CHECK_VALUE",
    "CRC_INIT",
    "CRC_POLYNOMIAL",
    "CRC_XOR_OUT",
    "CounterCheck",
    "check_counter",
    "crc8_sae_j1850",
    "crc8_table",
    "frame_crc",
    "late_window",
    "next_counter",
]

CRC_POLYNOMIAL = 0x1D
"""x^8 + x^4 + x^3 + x^2 + 1 (SAE J1850)."""

CRC_INIT = 0xFF
"""Initial register value."""

CRC_XOR_OUT = 0xFF
"""Final XOR."""

CRC_CHECK_VALUE = 0x4B
"""CRC-8/SAE-J1850 of ``b"123456789"`` (the catalogue check value)."""

COUNTER_MODULUS = 16
"""The alive counter is 4 bits wide."""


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


def crc8_sae_j1850(data: Iterable[int]) -> int:
    """CRC-8/SAE-J1850 of a byte string.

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
    >>> hex(crc8_sae_j1850(b"123456789"))
    '0x4b'
    """
    register = CRC_INIT
    for byte in data:
        register = _TABLE[register ^ byte]
    return register ^ CRC_XOR_OUT


def frame_crc(data_id: int, payload: bytes | bytearray) -> int:
    """The E2E CRC of a frame: over the data ID (low byte first) and ``payload[1:]``.

    Parameters
    ----------
    data_id : int
        16-bit E2E data ID of the frame (from the DBC attribute ``E2EDataID``).
    payload : bytes or bytearray
        The whole frame payload; byte 0 (the CRC itself) is not covered.

    Returns
    -------
    int
        The value that belongs in byte 0.

    Raises
    ------
    ValueError
        If ``data_id`` is not 16 bits or the payload is empty.
    """
    if not 0 <= data_id <= 0xFFFF:
        raise ValueError(f"data ID {data_id} is not a 16-bit value")
    if not payload:
        raise ValueError("an E2E-protected frame has at least the CRC byte")
    return crc8_sae_j1850(bytes((data_id & 0xFF, data_id >> 8)) + bytes(payload[1:]))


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
