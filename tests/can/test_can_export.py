"""The DBC through canmatrix's AUTOSAR (ARXML) and KCD exports, loaded back with cantools.

Every signal name is unique across the DBC (tflm_codegen.can.layout), which AUTOSAR needs:
with a ``CRC`` in every frame canmatrix's ARXML was rejected by cantools ("multiple
elements with path '/Cluster/CAN/CAN/CRC'"). What survives each export, per frame:

* ARXML (canmatrix 1.3 writing AUTOSAR 3.2.3): identifier, length, format, and every
  signal's name, start bit and width. canmatrix's ARXML writer carries neither the
  multiplexer of ``Status`` (cantools then sees its pages overlap, so it is loaded with
  ``strict=False``) nor scaling, signedness and ranges in a form cantools reads. For a CAN
  FD frame it writes ``CAN-FRAME-RX-BEHAVIOR`` twice where the second is the
  ``CAN-FRAME-TX-BEHAVIOR`` (a canmatrix bug, corrected here before loading); the FD flag
  then survives.
* KCD: identifier, length, format, and every signal's name, layout, scale, offset,
  signedness and [min, max]; KCD's schema defaults are min = 0 and max = 1, which
  canmatrix leaves out and cantools reads as absent, so they are applied before
  comparing. KCD has no CAN FD flag.
"""

from __future__ import annotations

import re
from pathlib import Path

import canmatrix.formats
import cantools
import pytest

from tflm_codegen.emit.pipeline import generate

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
FD = "can:\n  fd: true\n  frames:\n    force: {id: 0x101}\n"


@pytest.fixture(scope="module", params=["classic", "fd"])
def dbc(request, tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp(request.param)
    config = EXAMPLE
    if request.param == "fd":
        config = work / "fd.yaml"
        config.write_text(EXAMPLE.read_text() + FD)
    return generate(config, work / "out") / "tflm.dbc"


def _export(dbc: Path, suffix: str, **options) -> Path:
    target = dbc.with_suffix(suffix)
    canmatrix.formats.dumpp({"": canmatrix.formats.loadp_flat(str(dbc))}, str(target),
                            **options)
    return target


def _arxml(dbc: Path) -> Path:
    """canmatrix's AUTOSAR 3.2.3 export, its doubled RX behaviour of FD frames corrected."""
    path = _export(dbc, ".arxml", arVersion="3.2.3")
    rx = r"<CAN-FRAME-RX-BEHAVIOR>([\w-]+)</CAN-FRAME-RX-BEHAVIOR>"
    path.write_text(re.sub(rf"({rx}\s*)<CAN-FRAME-RX-BEHAVIOR>([\w-]+)</CAN-FRAME-RX-BEHAVIOR>",
                           r"\1<CAN-FRAME-TX-BEHAVIOR>\3</CAN-FRAME-TX-BEHAVIOR>",
                           path.read_text()))
    return path


def _by_id(db: cantools.database.can.Database) -> dict[int, cantools.database.can.Message]:
    return {m.frame_id: m for m in db.messages}


def test_signal_names_are_unique_across_the_dbc(dbc: Path) -> None:
    names = [s.name for m in cantools.database.load_file(dbc).messages for s in m.signals]
    assert len(names) == len(set(names))


def test_arxml_export_loads_back_with_the_same_frames_and_signals(dbc: Path) -> None:
    original = _by_id(cantools.database.load_file(dbc))
    loaded = _by_id(cantools.database.load_file(_arxml(dbc), strict=False))
    assert loaded.keys() == original.keys()
    for frame_id, message in original.items():
        back = loaded[frame_id]
        assert back.name == f"FRAME_{message.name}"            # canmatrix's frame naming
        assert (back.length, back.is_extended_frame, back.is_fd) == (
            message.length, message.is_extended_frame, message.is_fd)
        assert {s.name: (s.start, s.length) for s in back.signals} == {
            s.name: (s.start, s.length) for s in message.signals}


def test_kcd_export_keeps_layout_scaling_and_ranges(dbc: Path) -> None:
    original = _by_id(cantools.database.load_file(dbc))
    loaded = _by_id(cantools.database.load_file(_export(dbc, ".kcd")))
    assert loaded.keys() == original.keys()
    for frame_id, message in original.items():
        back = loaded[frame_id]
        assert (back.name, back.length, back.is_extended_frame) == (
            message.name, message.length, message.is_extended_frame)
        assert sorted(s.name for s in back.signals) == sorted(s.name for s in message.signals)
        for signal in message.signals:
            other = back.get_signal_by_name(signal.name)
            assert (other.start, other.length, other.byte_order, other.is_signed,
                    other.scale, other.offset) == (signal.start, signal.length,
                                                   signal.byte_order, signal.is_signed,
                                                   signal.scale, signal.offset), signal.name
            minimum = 0 if other.minimum is None else other.minimum      # KCD defaults
            maximum = 1 if other.maximum is None else other.maximum
            assert (minimum, maximum) == (signal.minimum, signal.maximum), signal.name
