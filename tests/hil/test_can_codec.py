"""The plant/test-side codec (tflm_codegen.firmware_sim.hil.can_codec) speaks AUTOSAR E2E
profile 2: every frame it encodes passes cantools' own ``check_profile2_crc`` with the data
ID the DBC's ``E2EDataIDList`` gives for the frame's counter (the list read here from the DBC
text, not through the codec), and a frame with one flipped bit fails both cantools' check and
the codec's decode.
"""

from __future__ import annotations

from pathlib import Path

import can
import pytest
from cantools.autosar.end_to_end import check_profile2_crc
from cantools.database.can import Message

from tflm_codegen.can.layout import counter_signal, crc_signal
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec, E2EError

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"


@pytest.fixture(scope="module")
def codec(tmp_path_factory: pytest.TempPathFactory) -> CanCodec:
    return CanCodec.from_folder(generate(EXAMPLE, tmp_path_factory.mktemp("codec") / "tflm"))


def _dbc_data_ids(message: Message) -> list[int]:
    """The DataIDList the DBC text states for ``message`` (``BA_ "E2EDataIDList" ...``)."""
    return [int(item, 16) for item in message.dbc.attributes["E2EDataIDList"].value.split(",")]


def _values(message: Message) -> dict[str, float]:
    """A valid value of every signal but the E2E header (page 0 of a multiplexed frame)."""
    header = (crc_signal(message.name), counter_signal(message.name))
    return {s.name: min(max(0.0, s.minimum), s.maximum) for s in message.signals
            if s.name not in header and s.multiplexer_ids in (None, [0])}


def test_every_frame_at_every_counter_passes_cantools_profile2_check(codec: CanCodec) -> None:
    assert len(codec.db.messages) == 5
    for message in codec.db.messages:
        data_ids = _dbc_data_ids(message)
        assert len(data_ids) == 16
        for counter in range(16):
            payload = bytes(codec.encode(message.name, _values(message), counter).data)
            assert payload[1] & 0x0F == counter
            assert check_profile2_crc(payload, data_ids[counter]) is True, (message.name,
                                                                              counter)
            # another counter's data ID (each list's 16 entries are distinct) fails
            assert check_profile2_crc(payload, data_ids[(counter + 1) % 16]) is False


def test_a_flipped_bit_fails_cantools_check_and_the_codec(codec: CanCodec) -> None:
    message = codec.message("Sensor")
    data_ids = _dbc_data_ids(message)
    msg = codec.encode("Sensor", {"SliderPosition": 0.25, "TipDeflection": -0.0012,
                                  "Force": 3.5}, 7)
    for i in range(len(msg.data)):
        for bit in range(8):
            flipped = bytearray(msg.data)
            flipped[i] ^= 1 << bit
            assert check_profile2_crc(bytes(flipped), data_ids[flipped[1] & 0x0F]) is False
            with pytest.raises(E2EError, match="Sensor: CRC"):
                codec.decode(can.Message(arbitration_id=msg.arbitration_id,
                                         is_extended_id=False, data=bytes(flipped)))
