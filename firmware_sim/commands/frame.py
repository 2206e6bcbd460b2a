"""``tflm-codegen frame OUT encode NAME [SIGNAL=VALUE ...] [--counter N]`` and
``tflm-codegen frame OUT decode ID#DATA``: one CAN frame of a generated folder's map, in the
text can-utils use.

OUT is a generated firmware folder (its DBC is the map). ``encode`` prints the frame as
``cansend`` takes it and ``candump`` prints it (``100#D8E1A11E...``: 3 hex digits of an
11-bit identifier or 8 of a 29-bit one, ``##<flags>`` before a CAN FD payload), with the E2E
alive counter (``--counter``, default 0) and CRC filled in; every signal of the message but
those two is given as ``SIGNAL=VALUE`` in SI units (the DBC's unit; a choice by its number
or name; the multiplexed ``Status`` frame takes ``Page`` and that page's signals), e.g.
``cansend vcan0 $(tflm-codegen frame OUT encode Sensor SliderPosition=0.25
TipDeflection=-0.0012 Force=3.5 --counter 7)``. ``decode`` checks such a frame (identifier,
length, format and E2E CRC, as the firmware's receive path does) and prints its name,
counter and signals.

Exit 0; ``decode``: 1 when the frame fails its check (the reason printed); 2 on bad input.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from tflm_codegen.commands.helpers import choice_option, integer_option
from tflm_codegen.errors import ConfigError

if TYPE_CHECKING:
    from tflm_codegen.firmware_sim.hil.can_codec import CanCodec

__all__ = ["add_subparser", "parse_frame_text"]

_ACTIONS: tuple[Literal["encode", "decode"], ...] = ("encode", "decode")
_FRAME = re.compile(r"(?P<id>[0-9A-Fa-f]{3}|[0-9A-Fa-f]{8})#(?P<fd>#[0-9A-Fa-f])?"
                    r"(?P<data>(?:[0-9A-Fa-f]{2}\.?)*)")
"""A frame as ``cansend`` takes it (can-utils lib.c ``parse_canframe``; no remote frames)."""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("frame", help="encode or check one CAN frame of a generated "
                                   "folder's map (cansend/candump text)", description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folder", metavar="OUT", help="generated firmware folder")
    parser.add_argument("action", metavar="ACTION", help="encode or decode")
    parser.add_argument("items", metavar="ARG", nargs="+",
                        help="encode: NAME SIGNAL=VALUE ...; decode: ID#DATA")
    parser.add_argument("--counter", default="0", help="encode: E2E alive counter 0..15 "
                        "(default 0)")
    parser.set_defaults(func=_run)


def parse_frame_text(text: str) -> tuple[int, bool, bool, bytes]:
    """(identifier, extended, fd, payload) of ``ID#DATA``.

    Raises
    ------
    ConfigError
        Not a frame cansend takes: an 11-bit id over 0x7FF, an odd number of hex digits,
        more than 8 bytes (64 for CAN FD), a remote frame.
    """
    allowed = ("ID#DATA as cansend takes it (3 hex digits of an 11-bit id or 8 of a 29-bit "
               "one, then up to 8 data bytes in hex, or ID##<flags> and up to 64) is allowed")
    found = _FRAME.fullmatch(text.strip())
    if found is None:
        raise ConfigError("ID#DATA", f"{text!r} is not a CAN frame", allowed)
    extended = len(found["id"]) == 8
    ident = int(found["id"], 16)
    data = bytes.fromhex(found["data"].replace(".", ""))
    fd = found["fd"] is not None
    if (ident > 0x1FFFFFFF) if extended else (ident > 0x7FF):
        raise ConfigError("ID#DATA", f"identifier 0x{ident:X} does not fit "
                          f"{29 if extended else 11} bits", allowed)
    if len(data) > (64 if fd else 8):
        raise ConfigError("ID#DATA", f"{len(data)} data bytes", allowed)
    return ident, extended, fd, data


def _run(args: argparse.Namespace) -> int:
    action = choice_option("ACTION", args.action, _ACTIONS)
    counter = integer_option("--counter", args.counter, (0, 15))
    codec = _codec(Path(args.folder))
    if action == "encode":
        print(_encode(codec, args.items, counter))
        return 0
    if len(args.items) != 1:
        raise ConfigError("decode", f"{len(args.items)} arguments", "one ID#DATA is allowed")
    return _decode(codec, args.items[0])


def _codec(folder: Path) -> CanCodec:
    from tflm_codegen.emit.output import settle_folder
    from tflm_codegen.firmware_sim.hil.can_codec import CanCodec

    settle_folder(folder, "OUT")
    try:
        return CanCodec.from_folder(folder)
    except (OSError, ValueError, KeyError, TypeError):
        raise ConfigError("OUT", f"{folder} is not a generated firmware folder (no readable "
                          "report.json and DBC)", "a folder written by tflm-codegen is "
                          "allowed") from None


def _encode(codec: CanCodec, items: list[str], counter: int) -> str:
    import cantools

    from tflm_codegen.can.layout import counter_signal, crc_signal

    name, *assignments = items
    names = sorted(m.name for m in codec.db.messages)
    if name not in names:
        raise ConfigError("NAME", f"{name!r} is not a frame of this map", f"one of "
                          f"{', '.join(names)} is allowed")
    values: dict[str, float | str] = {}
    for item in assignments:
        signal, equals, text = item.partition("=")
        if not equals or not signal:
            raise ConfigError(name, f"{item!r} is not SIGNAL=VALUE", "SIGNAL=VALUE (SI units) "
                              "is allowed")
        try:
            values[signal] = float(text)
        except ValueError:
            values[signal] = text                 # a choice by its name
    try:
        msg = codec.encode(name, values, counter)
    except (cantools.database.EncodeError, KeyError, ValueError, TypeError) as exc:
        header = (crc_signal(name), counter_signal(name))
        given = ", ".join(s.name for s in codec.message(name).signals if s.name not in header)
        reason = str(exc).rstrip(".")
        raise ConfigError(name, f"cannot be encoded ({reason})", f"a value within its DBC "
                          f"range for each of its signals ({given}) is allowed") from None
    from tflm_codegen.firmware_sim.hil.bus_log import frame_text

    return frame_text(msg)


def _decode(codec: CanCodec, text: str) -> int:
    import can

    from tflm_codegen.firmware_sim.hil.can_codec import E2EError

    ident, extended, fd, data = parse_frame_text(text)
    msg = can.Message(arbitration_id=ident, is_extended_id=extended, is_fd=fd, data=data,
                      check=False)
    try:
        frame = codec.decode(msg)
    except E2EError as exc:
        print(f"rejected: {exc}")
        return 1
    print(f"{frame.name} (0x{ident:X}), counter {frame.counter}, CRC ok")
    for signal, value in frame.signals.items():
        print(f"  {signal} = {value:.9g}")
    return 0
