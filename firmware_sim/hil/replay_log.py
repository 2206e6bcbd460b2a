"""Offline replay of a recorded bus log through the host-built firmware (``tflm-codegen replay``).

The frames of a log (any format :class:`can.LogReader` reads: candump ``.log``, ``.asc``,
``.blf``, ...) that the ``Observer`` node does not send itself (sensor, force, command, and
any foreign identifier) go, with their recorded times, into the generated folder's own
CAN replay port (``ports/host/<name>_can_replay.c``, built with the strict flags by
:func:`tflm_codegen.firmware_sim.toolchain.programs.build_host_once`, once per content in a
process): the same application C and
the same ``<name>_app_rx`` path as the live firmware, only with the time taken from the log. This
port was chosen over the in-process library because it is the shipped program, prints its
frames exactly, and is the one the emulated Cortex-M4 replay is compared with.

Scheduling as the SocketCAN port does it: ``event`` mode (default; as live lockstep runs):
a tick every status period (``Status`` cycle time) between the frames, the observer steps
on each complete fresh sample; ``periodic`` mode: a tick every sample time from the first
frame (the live firmware's own tick phase is not in the log, so a periodic replay is an
approximation of a realtime run, not a copy). Each estimate frame depends only on the
accepted inputs before it, so an event-mode replay of a lockstep log reproduces the live
estimate frames byte for byte (tests/vcan/test_hil_replay.py).

Outputs: the frames the replay sent as a candump log (``replay.log``: the recorded start
time plus the replay's µs clock, the log's channel) and ``estimates.csv`` (one row per
complete estimate set: time, the counter of the sample it answers, how it was made
(``EstStep``: UPDATE, PREDICT, RESTART), every estimate signal, SI units).
"""

from __future__ import annotations

import io
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import can

from tflm_codegen.can.layout import STEP_CHOICES, STEP_SIGNAL
from tflm_codegen.errors import TflmError
from tflm_codegen.firmware_sim.hil.bus_log import check_config_hash, log_writer, read_frames
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec, E2EError
from tflm_codegen.firmware_sim.hil.plant_node import estimate_signals
from tflm_codegen.firmware_sim.toolchain.can_app import (
    Event,
    ReplayLog,
    parse_replay,
    write_events,
)
from tflm_codegen.firmware_sim.toolchain.programs import (
    CAN_REPLAY,
    build_host_once,
    folder_config_hash,
    run_host,
)
from tflm_codegen.firmware_sim.toolchain.scheduling import Scheduling
from tflm_codegen.firmware_sim.toolchain.toolchain import ToolchainError

__all__ = ["REPLAY_FILES", "ReplayError", "ReplayResult", "input_frames",
           "replay_log"]

REPLAY_FILES = ("replay.log", "estimates.csv")
"""Files :func:`replay_log` produces."""

_US_WRAP = 1 << 32


class ReplayError(TflmError):
    """The log cannot be replayed (no input frame in it, or the replay program failed)."""


@dataclass(frozen=True)
class ReplayResult:
    """A replay: what the firmware printed and the files made from it.

    Attributes
    ----------
    inputs : int
        Frames fed to the firmware.
    replay : ReplayLog
        Verdicts and frames sent (with the replay's µs times), final state.
    frames : list of can.Message
        The frames sent, with absolute timestamps (s).
    files : dict of str to bytes
        ``replay.log`` and ``estimates.csv``.
    """

    inputs: int
    replay: ReplayLog
    frames: list[can.Message]
    files: dict[str, bytes]


def input_frames(codec: CanCodec, path: Path, channel: str | None = None,
                 config_hash: str | None = None) -> list[can.Message]:
    """The frames of the log at ``path`` (of ``channel`` when given) that the ``Observer``
    node did not send.

    Parameters
    ----------
    codec : CanCodec
        The firmware's CAN map.
    path : Path
        The log.
    channel : str, optional
        Only the frames of this channel, as the log names it.
    config_hash : str, optional
        The firmware's config hash: a log whose Status frames carry another is refused.

    Raises
    ------
    BusLogError
        Unreadable or unknown format, bad timestamps, no frame of ``channel``, or Status
        frames of another config.
    ReplayError
        No frame for the observer in it.
    """
    observer = codec.frame_ids_from("Observer")
    frames = read_frames(path, channel)
    if config_hash is not None:
        check_config_hash(codec, frames, config_hash, path)
    frames = [msg for msg in frames if msg.arbitration_id not in observer]
    if not frames:
        raise ReplayError(f"{path}: holds no frame for the observer; a log with sensor "
                          "(and force) frames is allowed")
    return frames


def _events(frames: list[can.Message], period_us: int) -> list[Event]:
    """Frames at their µs offsets from the first, with a tick every ``period_us`` between."""
    t0 = frames[0].timestamp
    events: list[Event] = []
    next_tick = period_us
    for msg in frames:
        t_us = max(0, round((msg.timestamp - t0) * 1e6))
        while next_tick <= t_us:
            events.append(Event(next_tick % _US_WRAP))
            next_tick += period_us
        events.append(Event(t_us % _US_WRAP, msg))
    return events


def replay_log(out: Path, path: Path, mode: Scheduling = "event", channel: str | None = None,
               any_config: bool = False) -> ReplayResult:
    """Replay the log ``path`` through the host build of the folder ``out``.

    Parameters
    ----------
    out : Path
        The generated folder the log was recorded with (``<hil DIR>/firmware``).
    path : Path
        The bus log.
    mode : Scheduling
        ``event`` or ``periodic`` (see the module doc).
    channel : str, optional
        Replay only the frames of this channel (as the log names it).
    any_config : bool
        Replay a log whose Status frames carry another config hash than the folder's.

    Returns
    -------
    ReplayResult

    Raises
    ------
    BusLogError
        Bad log, no frame of ``channel``, or (unless ``any_config``) another config's log.
    ReplayError
        No input frame, or the replay program failed.
    """
    codec = CanCodec.from_folder(out)
    frames = input_frames(codec, Path(path), channel,
                          None if any_config else folder_config_hash(out))
    message = "Status" if mode == "event" else "Sensor"
    period_ms = codec.message(message).cycle_time
    assert period_ms is not None, "the layout gives the Status and Sensor frames a cycle time"
    period_us = period_ms * 1000
    with tempfile.TemporaryDirectory(prefix="tflm-replay-") as tmp:
        events = write_events(Path(tmp) / "events.bin", _events(frames, period_us))
        try:
            program = build_host_once(CAN_REPLAY, out)
            replay = parse_replay(run_host(program, [events, mode]))
        except (subprocess.CalledProcessError, subprocess.TimeoutExpired,
                ToolchainError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ReplayError(f"{out}: the host CAN replay failed ({first}); a folder "
                              "written by tflm-codegen is allowed") from None
    t0 = frames[0].timestamp
    log_channel = frames[0].channel or "vcan0"
    sent = []
    for t_us, msg in replay.sent:
        sent.append(can.Message(timestamp=t0 + t_us * 1e-6, arbitration_id=msg.arbitration_id,
                                is_extended_id=msg.is_extended_id, is_fd=msg.is_fd,
                                data=msg.data, channel=log_channel))
    files = {"replay.log": _candump(sent), "estimates.csv": _estimates_csv(codec, sent)}
    return ReplayResult(len(frames), replay, sent, files)


def _candump(frames: list[can.Message]) -> bytes:
    """Frames as candump ``-L`` text."""
    with tempfile.TemporaryDirectory(prefix="tflm-replay-log-") as tmp:
        target = Path(tmp) / "replay.log"
        writer = log_writer(target)
        for msg in frames:
            writer.on_message_received(msg)
        writer.stop()
        return target.read_bytes()


def _estimates_csv(codec: CanCodec, frames: list[can.Message]) -> bytes:
    """One row per complete estimate set: time (s), the sample counter it answers, its step
    kind, the signals (SI)."""
    columns = estimate_signals(codec)
    parts = {m.name for m in codec.db.messages if m.name.startswith("Estimate")}
    buffer = io.StringIO()
    buffer.write(",".join(["t_s", "sample_counter", "step", *columns]) + "\n")
    values: dict[str, float] = {}
    seen: set[str] = set()
    for msg in frames:
        try:
            frame = codec.decode(msg)
        except E2EError:
            continue
        if frame.name not in parts:
            continue
        values.update(frame.signals)
        seen.add(frame.name)
        if seen == parts:
            buffer.write(",".join([f"{msg.timestamp:.6f}", str(frame.counter),
                                   STEP_CHOICES[int(values[STEP_SIGNAL])],
                                   *(f"{values[c]:.9g}" for c in columns)]) + "\n")
            seen, values = set(), {}
    return buffer.getvalue().encode()
