"""``tflm-codegen replay OUT LOGFILE [--out DIR] [--mode M] [--channel NAME] [--any-config]``:
a recorded bus log through the firmware.

OUT is the generated folder the log was recorded with (``<hil DIR>/firmware``); LOGFILE a
bus log in any format python-can reads (candump ``-L`` ``.log``, ``.asc``, ``.blf``,
``.mf4`` with asammdf, ``.log.gz`` ...). A log whose Status frames name another config than
OUT's is refused (``--any-config`` replays it anyway); ``--channel`` keeps the frames of one
channel of a log of several buses (as the log names it: ``vcan0`` in a candump log, ``0``,
``1`` ... in ASC, TRC and MF4). The frames of the log that the observer does not send itself
(sensor, force, command, foreign identifiers) run, at their recorded times, through the
folder's host CAN replay port (``ports/host/<name>_can_replay.c``, built here with the
strict flags): the same application C as the live firmware. Writes, atomically, into DIR
(default ``<LOGFILE without suffix>-replay`` beside it): ``replay.log`` (candump ``-L``:
every frame the firmware sent) and ``estimates.csv`` (one row per estimate set).
``--mode event`` (default; reproduces a lockstep run's estimate frames byte for byte) or
``periodic`` (ticks every sample time from the first frame; an approximation of a realtime
run). Exit 0; 2 on bad input (nothing written).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tflm_codegen.commands.helpers import choice_option
from tflm_codegen.errors import ConfigError
from tflm_codegen.firmware_sim.toolchain.scheduling import SCHEDULINGS

__all__ = ["add_subparser", "default_folder"]


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("replay", help="replay a recorded bus log through the "
                                   "host-built firmware", description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folder", metavar="OUT", help="generated firmware folder")
    parser.add_argument("logfile", metavar="LOGFILE", help="recorded bus log")
    parser.add_argument("--out", "-o", default=None,
                        help="output folder (default <LOGFILE without suffix>-replay)")
    parser.add_argument("--mode", default="event", help="event (default) or periodic")
    parser.add_argument("--channel", default=None,
                        help="only the frames of this channel, as the log names it")
    parser.add_argument("--any-config", action="store_true",
                        help="replay a log of firmware from another config (its Status "
                             "frames' ConfigHash differs from OUT's)")
    parser.set_defaults(func=_run)


def default_folder(logfile: Path) -> Path:
    """``<LOGFILE without suffix>-replay`` beside the log."""
    return logfile.with_name(f"{logfile.name.split('.')[0]}-replay")


def _run(args: argparse.Namespace) -> int:
    from tflm_codegen.emit.output import check_output, write_folder
    from tflm_codegen.firmware_sim.hil.replay_log import REPLAY_FILES, replay_log

    mode = choice_option("--mode", args.mode, SCHEDULINGS)
    folder, logfile = Path(args.folder), Path(args.logfile)
    _check_firmware(folder)
    if not logfile.is_file():
        raise ConfigError("LOGFILE", f"{logfile} is not a file", "a recorded bus log is "
                          "allowed")
    out = Path(args.out) if args.out is not None else default_folder(logfile)
    check_output(out, REPLAY_FILES, "--out")
    result = replay_log(folder, logfile, mode, args.channel, args.any_config)
    write_folder(out, result.files, "--out")
    verdicts = {v: result.replay.verdicts.count(v) for v in sorted(set(result.replay.verdicts))}
    sets = result.files["estimates.csv"].count(b"\n") - 1
    print(f"replayed {result.inputs} input frames ({mode} mode): "
          + ", ".join(f"{v} {n}" for v, n in verdicts.items()))
    print(f"firmware: {result.replay.steps} steps, {sets} estimate sets, "
          f"{len(result.frames)} frames sent, final state {result.replay.state}")
    print(f"wrote {out} ({', '.join(REPLAY_FILES)})")
    return 0


def _check_firmware(folder: Path) -> None:
    from tflm_codegen.emit.output import settle_folder
    from tflm_codegen.firmware_sim.toolchain.programs import folder_name

    settle_folder(folder, "OUT")                # a generate killed while writing it
    try:
        folder_name(folder)
    except (OSError, ValueError, KeyError, TypeError):
        raise ConfigError("OUT", f"{folder} is not a generated firmware folder (no readable "
                          "report.json with a name tflm-codegen writes)", "a folder written "
                          "by tflm-codegen (e.g. <hil DIR>/firmware) is allowed") from None
