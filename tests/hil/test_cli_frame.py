"""``tflm-codegen frame``: one frame of a generated folder's map as can-utils write it.

``encode`` gives the ``ID#DATA`` text cansend takes (the E2E counter and CRC filled in), the
same as the frame part of the candump line the log writer writes for that frame; ``decode``
checks and decodes such a text as the firmware's receive path does; bad input is one
``error:`` line with exit status 2, a frame that fails its check exit status 1.
(tests/vcan/test_can_utils.py sends an encoded frame with cansend itself.)
"""

from __future__ import annotations

from pathlib import Path

import can
import cantools
import pytest
from cantools.autosar.end_to_end import apply_profile2_crc, check_profile2_crc

from tflm_codegen.cli import main
from tflm_codegen.firmware_sim.hil.bus_log import log_writer
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
SENSOR = ["SliderPosition=0.25", "TipDeflection=-0.0012", "Force=3.5"]


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("frame") / "fw"
    assert main([str(EXAMPLE), "-o", str(out)]) == 0
    return out


def _out(capsys, argv: list[str], status: int = 0) -> str:
    assert main(argv) == status
    captured = capsys.readouterr()
    assert captured.err == ""
    return captured.out


def test_encode_gives_the_candump_text_of_the_protected_frame(folder: Path, capsys,
                                                              tmp_path: Path) -> None:
    capsys.readouterr()
    text = _out(capsys, ["frame", str(folder), "encode", "Sensor", *SENSOR, "--counter", "7"])
    codec = CanCodec.from_folder(folder)
    msg = codec.encode("Sensor", {"SliderPosition": 0.25, "TipDeflection": -0.0012,
                                  "Force": 3.5}, 7)
    msg.timestamp, msg.channel = 1.0, "vcan0"
    log = tmp_path / "one.log"
    writer = log_writer(log)
    writer.on_message_received(msg)
    writer.stop()
    assert text == log.read_text().split()[-1] + "\n"
    decoded = _out(capsys, ["frame", str(folder), "decode", text.strip()])
    lines = decoded.splitlines()
    assert lines[0] == "Sensor (0x100), counter 7, CRC ok"
    values = dict(line.strip().split(" = ") for line in lines[1:])
    assert set(values) == {"SliderPosition", "TipDeflection", "Force"}
    assert float(values["SliderPosition"]) == pytest.approx(0.25, abs=2e-6)
    assert float(values["TipDeflection"]) == pytest.approx(-0.0012, abs=2e-6)
    assert float(values["Force"]) == pytest.approx(3.5, abs=0.01)


def _dbc_data_ids(folder: Path, name: str) -> list[int]:
    """The frame's DataIDList as the DBC states it, read by cantools alone."""
    message = cantools.database.load_file(folder / "tflm.dbc").get_message_by_name(name)
    return [int(item, 16) for item in message.dbc.attributes["E2EDataIDList"].value.split(",")]


def test_encoded_frames_pass_cantools_profile2_check(folder: Path, capsys) -> None:
    """What ``frame encode`` prints (for cansend) is a valid AUTOSAR E2E profile 2 frame."""
    capsys.readouterr()
    for name, values in (("Sensor", SENSOR), ("Command", ["Reset=RESET", "Mode=0",
                                                          "ResetPosition=0.1"])):
        data_ids = _dbc_data_ids(folder, name)
        for counter in (0, 7, 15):
            text = _out(capsys, ["frame", str(folder), "encode", name, *values, "--counter",
                                 str(counter)]).strip()
            payload = bytes.fromhex(text.split("#")[1])
            assert payload[1] & 0x0F == counter
            assert check_profile2_crc(payload, data_ids[counter]) is True, (name, counter)
            flipped = bytes([payload[0], payload[1], payload[2] ^ 0x10, *payload[3:]])
            assert check_profile2_crc(flipped, data_ids[counter]) is False


def test_decode_accepts_a_frame_protected_by_cantools_alone(folder: Path, capsys) -> None:
    """A Sensor frame packed and protected with cantools only (no project code) passes."""
    message = cantools.database.load_file(folder / "tflm.dbc").get_message_by_name("Sensor")
    payload = message.encode({"SensorCRC": 0, "SensorCounter": 9, "SliderPosition": -0.5,
                              "TipDeflection": 0.01, "Force": -20.0})
    protected = apply_profile2_crc(payload, _dbc_data_ids(folder, "Sensor")[9])
    capsys.readouterr()
    lines = _out(capsys, ["frame", str(folder), "decode", f"100#{protected.hex()}"]).splitlines()
    assert lines[0] == "Sensor (0x100), counter 9, CRC ok"
    assert float(lines[1].split(" = ")[1]) == pytest.approx(-0.5, abs=2e-6)


def test_the_multiplexed_status_frame_takes_its_page_and_choice_names(folder: Path,
                                                                      capsys) -> None:
    capsys.readouterr()
    text = _out(capsys, ["frame", str(folder), "encode", "Status", "State=RUNNING", "Page=0",
                         "StatusMode=1", "Cause=0", "ConfigHash=305419896", "--counter", "3"])
    codec = CanCodec.from_folder(folder)
    ident, data = text.strip().split("#")
    frame = codec.decode(can.Message(arbitration_id=int(ident, 16), is_extended_id=False,
                                     data=bytes.fromhex(data)))
    assert frame.name == "Status" and frame.counter == 3
    assert frame.signals["ConfigHash"] == 305419896 and frame.signals["State"] == 1


def test_a_frame_that_fails_its_check_is_exit_status_1(folder: Path, capsys) -> None:
    capsys.readouterr()
    text = _out(capsys, ["frame", str(folder), "encode", "Sensor", *SENSOR]).strip()
    ident, data = text.split("#")
    crc = int(data[:2], 16)
    flipped = f"{ident}#{crc ^ 0x01:02X}{data[2:]}"
    assert _out(capsys, ["frame", str(folder), "decode", flipped], 1) == (
        f"rejected: Sensor: CRC 0x{crc ^ 0x01:02X}, expected 0x{crc:02X}\n")
    assert _out(capsys, ["frame", str(folder), "decode", f"{ident}#{data[:6]}"], 1) == (
        "rejected: Sensor: 3 bytes, fd=False, extended=False; the DBC says 8 bytes, fd=False, "
        "extended=False\n")
    assert _out(capsys, ["frame", str(folder), "decode", "123#00"], 1) == (
        "rejected: 0x123: unknown identifier\n")


@pytest.mark.parametrize(("argv", "message"), [
    (["encode", "Bogus"], "error: NAME: 'Bogus' is not a frame of this map; one of Command, "
                          "Estimate1, Estimate2, Sensor, Status is allowed"),
    (["encode", "Sensor", "SliderPosition=0.25"], "error: Sensor: cannot be encoded (The "
     "signal \"TipDeflection\" is required for encoding); a value within its DBC range for "
     "each of its signals (SliderPosition, TipDeflection, Force) is allowed"),
    (["encode", "Sensor", "SliderPosition=9", "TipDeflection=0", "Force=0"],
     "error: Sensor: cannot be encoded (Expected signal \"SliderPosition\" value smaller than "
     "or equal to 1.0 in message \"Sensor\", but got 9.0)"),
    (["encode", "Sensor", "SliderPosition"], "error: Sensor: 'SliderPosition' is not "
                                             "SIGNAL=VALUE"),
    (["encode", "Sensor", *SENSOR, "--counter", "16"], "error: --counter: 16 is out of range"),
    (["decode", "800#00"], "error: ID#DATA: identifier 0x800 does not fit 11 bits"),
    (["decode", "100#0"], "error: ID#DATA: '100#0' is not a CAN frame"),
    (["decode", "100#" + "00" * 9], "error: ID#DATA: 9 data bytes"),
    (["decode", "100#00", "100#01"], "error: decode: 2 arguments; one ID#DATA is allowed"),
    (["send", "x"], "error: ACTION: 'send' is not allowed; one of encode, decode is allowed"),
])
def test_bad_input_is_one_line(folder: Path, capsys, argv: list[str], message: str) -> None:
    capsys.readouterr()
    assert main(["frame", str(folder), *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1
    assert captured.err.startswith(message), captured.err


def test_a_folder_tflm_codegen_did_not_write_is_refused(tmp_path: Path, capsys) -> None:
    assert main(["frame", str(tmp_path), "decode", "100#00"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: OUT: {tmp_path} is not a generated firmware folder")
