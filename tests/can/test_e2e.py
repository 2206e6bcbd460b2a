"""E2E protection (tflm_codegen.can.e2e): CRC-8 SAE J1850 and the alive-counter classification."""

from __future__ import annotations

import pytest

from tflm_codegen.can import e2e
from tflm_codegen.can.e2e import CounterCheck, check_counter, crc8_sae_j1850, frame_crc


def _crc_bitwise(data: bytes) -> int:
    """Textbook MSB-first CRC-8, poly 0x1D, init 0xFF, xorout 0xFF (independent of the table)."""
    register = 0xFF
    for byte in data:
        register ^= byte
        for _ in range(8):
            register = ((register << 1) ^ 0x1D) & 0xFF if register & 0x80 else (register << 1)
    return register ^ 0xFF


def test_crc_matches_the_catalogue_check_value() -> None:
    # CRC-8/SAE-J1850 in the CRC catalogue: check = 0x4B for "123456789"
    assert crc8_sae_j1850(b"123456789") == 0x4B == e2e.CRC_CHECK_VALUE


@pytest.mark.parametrize("data", [b"", b"\x00", b"\xff" * 8, bytes(range(64)), b"\x12\x34\x56"])
def test_table_driven_crc_equals_the_bitwise_definition(data: bytes) -> None:
    assert crc8_sae_j1850(data) == _crc_bitwise(data)


def test_frame_crc_covers_the_data_id_and_every_byte_but_the_first() -> None:
    payload = bytes([0xAA, 0x03, 0x10, 0x20])
    assert frame_crc(0x0123, payload) == _crc_bitwise(bytes([0x23, 0x01, 0x03, 0x10, 0x20]))
    assert frame_crc(0x0123, bytes([0x55]) + payload[1:]) == frame_crc(0x0123, payload)
    assert frame_crc(0x0124, payload) != frame_crc(0x0123, payload)
    for i in range(1, len(payload)):        # any single-bit flip of a covered byte is caught
        for bit in range(8):
            flipped = bytearray(payload)
            flipped[i] ^= 1 << bit
            assert frame_crc(0x0123, bytes(flipped)) != frame_crc(0x0123, payload)
    with pytest.raises(ValueError, match="16-bit"):
        frame_crc(0x10000, payload)
    with pytest.raises(ValueError, match="at least the CRC byte"):
        frame_crc(1, b"")


def test_counter_check_classes() -> None:
    assert check_counter(None, 9, 2) is CounterCheck.ACCEPTED
    assert check_counter(3, 4, 2) is CounterCheck.ACCEPTED
    assert check_counter(3, 5, 2) is CounterCheck.ACCEPTED
    assert check_counter(3, 6, 2) is CounterCheck.JUMPED
    assert check_counter(3, 3, 2) is CounterCheck.REPEATED
    assert check_counter(15, 0, 1) is CounterCheck.ACCEPTED      # wraps at 16
    assert check_counter(15, 1, 1) is CounterCheck.JUMPED
    # behind the last accepted counter by up to min(delta, 15 - delta): late, not a jump
    assert check_counter(3, 2, 2) is CounterCheck.LATE           # a step of 15
    assert check_counter(3, 1, 2) is CounterCheck.LATE           # 14
    assert check_counter(3, 0, 2) is CounterCheck.JUMPED         # 13: beyond the window
    assert [check_counter(8, c, 4).value for c in (12, 13, 3, 4, 7)] == [
        "accepted", "jumped", "jumped", "late", "late"]
    assert check_counter(4, 3, 14) is CounterCheck.LATE          # window min(14, 1) = 1
    assert check_counter(4, 2, 14) is CounterCheck.ACCEPTED      # 14 ahead
    assert [e2e.late_window(d) for d in (1, 2, 4, 7, 8, 14)] == [1, 2, 4, 7, 7, 1]
    assert [e2e.next_counter(c) for c in (0, 14, 15)] == [1, 15, 0]
