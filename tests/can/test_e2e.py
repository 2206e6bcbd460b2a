"""E2E protection (tflm_codegen.can.e2e): AUTOSAR E2E profile 2 and the alive-counter rule.

The independent truths are the CRC catalogue's check value of CRC-8/AUTOSAR (0xDF), the
``crccheck`` package's ``Crc8Autosar`` and cantools' own profile 2 functions
(``cantools.autosar.end_to_end``), none of which this project's code feeds.
"""

from __future__ import annotations

import random

import pytest
from cantools.autosar.end_to_end import (
    apply_profile2_crc,
    check_profile2_crc,
    compute_profile2_crc,
)
from crccheck.crc import Crc8Autosar

from tflm_codegen.can import e2e
from tflm_codegen.can.e2e import CounterCheck, check_counter, crc8_h2f, data_id_list, frame_crc


def test_crc_matches_the_catalogue_check_value() -> None:
    # CRC-8/AUTOSAR (CRC-8H2F) in the CRC catalogue: check = 0xDF for "123456789"
    assert crc8_h2f(b"123456789") == 0xDF == e2e.CRC_CHECK_VALUE


@pytest.mark.parametrize("data", [b"", b"\x00", b"\xff" * 8, bytes(range(64)), b"\x12\x34\x56"])
def test_table_driven_crc_equals_crccheck_crc8_autosar(data: bytes) -> None:
    assert crc8_h2f(data) == Crc8Autosar().calc(data)


def test_data_id_list_is_the_documented_derivation_and_separates_lists() -> None:
    for data_id in (0x0000, 0x0101, 0x0120, 0xABCD, 0xFFFF):
        ids = data_id_list(data_id)
        assert ids == tuple(Crc8Autosar().calc(bytes((data_id & 0xFF, data_id >> 8, c)))
                            for c in range(16))
        assert len(set(ids)) == 16                      # one data ID per counter value
    rng = random.Random(17)
    for _ in range(2000):       # two lists are equal or differ at every counter
        a, b = data_id_list(rng.randrange(0x10000)), data_id_list(rng.randrange(0x10000))
        assert sum(x == y for x, y in zip(a, b, strict=True)) in (0, 16)
    # equal when the XOR (0x2F01), read as the bytes low then high (0x01 0x2F), is a
    # multiple of the polynomial 0x12F: which the config refuses (tests/can/test_can_map.py)
    assert data_id_list(0x0101) == data_id_list(0x2E00)
    with pytest.raises(ValueError, match="16-bit"):
        data_id_list(0x10000)


def test_frame_crc_is_cantools_profile2_crc_at_every_counter() -> None:
    ids = data_id_list(0x0123)
    rng = random.Random(2)
    for counter in range(16):
        payload = bytes([0xAA, 0x30 | counter]) + rng.randbytes(6)
        crc = frame_crc(ids, payload)
        assert crc == compute_profile2_crc(payload, ids[counter])
        protected = bytes([crc]) + payload[1:]
        assert check_profile2_crc(protected, ids[counter]) is True
        assert apply_profile2_crc(payload, ids[counter]) == bytearray(protected)
        assert frame_crc(ids, bytes([0x55]) + payload[1:]) == crc    # byte 0 not covered
        other = data_id_list(0x0124)
        assert check_profile2_crc(bytes([frame_crc(other, payload)]) + payload[1:],
                                  ids[counter]) is False


def test_any_single_bit_flip_fails_cantools_check() -> None:
    ids = data_id_list(0x0101)
    payload = bytearray([0, 0x07, 0x10, 0x20, 0x30, 0x40, 0x50, 0x60])
    payload[0] = frame_crc(ids, payload)
    assert check_profile2_crc(bytes(payload), ids[7]) is True
    for i in range(len(payload)):
        for bit in range(8):
            flipped = bytearray(payload)
            flipped[i] ^= 1 << bit
            # a flip in the counter nibble also changes the data ID the receiver picks
            assert check_profile2_crc(bytes(flipped), ids[flipped[1] & 0x0F]) is False


def test_frame_crc_refuses_a_bad_list_or_payload() -> None:
    with pytest.raises(ValueError, match="16 bytes"):
        frame_crc((1, 2, 3), b"\x00\x00")
    with pytest.raises(ValueError, match="16 bytes"):
        frame_crc((0x100,) * 16, b"\x00\x00")
    with pytest.raises(ValueError, match="at least the CRC and counter"):
        frame_crc(data_id_list(1), b"\x00")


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
