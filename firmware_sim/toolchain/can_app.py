"""Drive the generated CAN application from Python: host library (ctypes) and replays.

* :class:`CanApp` loads ``<name>_app.c`` with the observer and the cantools codecs as a host
  shared library (:func:`build_app_library`, optionally with sanitizers) and a capture
  port that records every frame the application sends; tests call ``rx`` (a received
  frame: ``<name>_app_rx`` then ``<name>_app_process``, as a port does), ``receive``
  (``<name>_app_rx`` alone: the interrupt) and ``process`` (the task, e.g. its timer) and
  read the observer state and the counters back.
* The replay programs of the generated folder (``ports/host/<name>_can_replay.c`` and the
  bare-metal ``ports/baremetal/<name>_can_replay_bm.c``, built and run as
  :data:`tflm_codegen.firmware_sim.toolchain.programs.CAN_REPLAY`) read the same event file
  (:func:`write_events`) and print the same lines (:func:`parse_replay`), so a host run and
  an emulated Cortex-M4 run compare byte for byte.

Frames are python-can :class:`can.Message` objects (see
:mod:`tflm_codegen.firmware_sim.hil.can_codec`).
"""

from __future__ import annotations

import ctypes
import re
import struct
import subprocess
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np

from tflm_codegen.firmware_sim.toolchain import toolchain
from tflm_codegen.firmware_sim.toolchain.programs import app_sources, folder_name
from tflm_codegen.firmware_sim.toolchain.scheduling import Scheduling

__all__ = [
    "EVENT_RECORD",
    "MODES",
    "SANITIZE_FLAGS",
    "STATES",
    "VERDICTS",
    "CanApp",
    "Event",
    "ReplayLog",
    "build_app_library",
    "parse_replay",
    "write_events",
]

VERDICTS = ("ACCEPTED", "BAD_DLC", "BAD_CRC", "REPEATED_COUNTER", "JUMPED_COUNTER",
            "OUT_OF_RANGE", "UNKNOWN_ID", "LATE_COUNTER")
"""``<name>_app_rx_t`` values in order."""

MODES: dict[Scheduling, int] = {"event": 1, "periodic": 2}
"""``<name>_app_mode_t`` values."""

STATES = ("INIT", "RUNNING", "DEGRADED", "FAULT")
"""``<name>_app_state_t`` values in order."""

SANITIZE_FLAGS = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                  "-fno-omit-frame-pointer")
"""Compile and link flags of the sanitizer build of :func:`build_app_library`."""

EVENT_RECORD = struct.Struct("<IBBBBI64s")
"""One replay event: time_us, kind (0 frame, 1 tick), flags, len, reserved, id, data[64].

A frame goes to ``<name>_app_rx`` and then ``<name>_app_process``; a tick to
``<name>_app_process`` alone."""

FLAG_EXTENDED, FLAG_FD = 0x01, 0x02

_HARNESS = """\
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "{name}_app.h"

/* Capture port of tflm_codegen.firmware_sim.toolchain.can_app: records the frames the
   application sends. */
typedef struct {{
    uint32_t capacity;
    uint32_t count;
    uint32_t fail;
    {name}_frame_t *frames;
}} harness_capture_t;

size_t harness_app_size(void);
size_t harness_frame_size(void);
size_t harness_state_dim(void);
void harness_counters(const {name}_app_t *app, uint32_t *out);
void harness_xhat(const {name}_app_t *app, float *out);
void harness_set_xhat({name}_app_t *app, int index, float value);

bool {name}_port_send(void *port, const {name}_frame_t *frame)
{{
    harness_capture_t *capture = (harness_capture_t *)port;
    if (capture->fail != 0u) {{
        return false;
    }}
    if (capture->count < capture->capacity) {{
        capture->frames[capture->count] = *frame;
    }}
    ++capture->count;
    return true;
}}

size_t harness_app_size(void)
{{
    return sizeof({name}_app_t);
}}

size_t harness_frame_size(void)
{{
    return sizeof({name}_frame_t);
}}

size_t harness_state_dim(void)
{{
    return (size_t){NAME}_NX;
}}

void harness_counters(const {name}_app_t *app, uint32_t *out)
{{
    int i;
    for (i = 0; i < {NAME}_APP_RX_NRESULTS; ++i) {{
        out[i] = app->mailbox.rx_count[i];
    }}
    out += {NAME}_APP_RX_NRESULTS;
    out[0] = app->timeouts;
    out[1] = app->tx_failed;
    out[2] = app->steps;
    out[3] = (uint32_t)app->state;
    out[4] = (uint32_t)app->mode;
    out[5] = (uint32_t)app->cause;
    out[6] = app->innovation_samples;
    out[7] = app->predicted;
    out[8] = app->late_samples;
    out[9] = app->restarts;
}}

void harness_xhat(const {name}_app_t *app, float *out)
{{
    int i;
    for (i = 0; i < {NAME}_NX; ++i) {{
        out[i] = app->observer.xhat[i];
    }}
}}

void harness_set_xhat({name}_app_t *app, int index, float value)
{{
    app->observer.xhat[index] = value;
}}
"""


def _max_len(out: Path) -> int:
    header = (Path(out) / f"{folder_name(out)}_port.h").read_text()
    match = re.search(r"#define \w+_FRAME_MAX_LEN (\d+)", header)
    if match is None:
        raise ValueError(f"no FRAME_MAX_LEN in the port header of {out}")
    return int(match.group(1))


def build_app_library(out: Path, build_dir: Path, sanitize: bool = False) -> Path:
    """Compile the application with the capture port into a host shared library.

    Parameters
    ----------
    out : Path
        Generated folder.
    build_dir : Path
        Where the library and its objects go.
    sanitize : bool
        Build with :data:`SANITIZE_FLAGS` (AddressSanitizer and UBSan, aborting on the
        first report). The library then needs the ASan runtime loaded first
        (``LD_PRELOAD=$(gcc -print-file-name=libasan.so)``).

    Returns
    -------
    Path
        The ``.so`` file.
    """
    name = folder_name(out)
    build_dir = Path(build_dir)
    build_dir.mkdir(parents=True, exist_ok=True)
    harness = build_dir / f"{name}_harness.c"
    harness.write_text(_HARNESS.format(name=name, NAME=name.upper()))
    flags = ["-fPIC", "-g", *(SANITIZE_FLAGS if sanitize else ())]
    library = build_dir / f"lib{name}_app{'_san' if sanitize else ''}.so"
    objects = toolchain.host_compile_objects([*app_sources(out), harness],
                                             build_dir / (library.name + ".obj"), [out], flags)
    subprocess.run(["gcc", "-shared", *flags, *map(str, objects), "-o", str(library)],
                   check=True, capture_output=True, text=True)
    return library


class CanApp:
    """The C application in this process (one ``<name>_app_t``), with a capture port.

    Parameters
    ----------
    library : Path
        From :func:`build_app_library`.
    out : Path
        The generated folder it was built from.
    capacity : int
        Frames the capture port keeps between two :meth:`sent` calls.
    """

    def __init__(self, library: Path, out: Path, capacity: int = 4096) -> None:
        self.name = folder_name(out)
        self.max_len = _max_len(out)
        self._lib = ctypes.CDLL(str(library))
        self._lib.harness_state_dim.restype = ctypes.c_size_t
        self.nx = int(self._lib.harness_state_dim())
        max_len = self.max_len

        class Frame(ctypes.Structure):
            _fields_ = [("id", ctypes.c_uint32), ("flags", ctypes.c_uint8),
                        ("len", ctypes.c_uint8), ("data", ctypes.c_uint8 * max_len)]

        class Capture(ctypes.Structure):
            _fields_ = [("capacity", ctypes.c_uint32), ("count", ctypes.c_uint32),
                        ("fail", ctypes.c_uint32), ("frames", ctypes.POINTER(Frame))]

        self._Frame = Frame
        lib = self._lib
        lib.harness_app_size.restype = ctypes.c_size_t
        lib.harness_frame_size.restype = ctypes.c_size_t
        if lib.harness_frame_size() != ctypes.sizeof(Frame):
            raise RuntimeError("frame layout of the library differs from the ctypes mirror")
        self._app = ctypes.create_string_buffer(lib.harness_app_size())
        self._frames = (Frame * capacity)()
        self._capture = Capture(capacity, 0, 0, ctypes.cast(self._frames, ctypes.POINTER(Frame)))
        self._init = getattr(lib, f"{self.name}_app_init")
        self._init.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_float, ctypes.c_void_p]
        self._rx = getattr(lib, f"{self.name}_app_rx")
        self._rx.argtypes = [ctypes.c_void_p, ctypes.POINTER(Frame), ctypes.c_uint32]
        self._rx.restype = ctypes.c_int
        self._process = getattr(lib, f"{self.name}_app_process")
        self._process.argtypes = [ctypes.c_void_p, ctypes.c_uint32]
        self._reset = getattr(lib, f"{self.name}_app_reset")
        self._reset.argtypes = [ctypes.c_void_p, ctypes.c_float]
        self._e2e_crc = getattr(lib, f"{self.name}_app_e2e_crc")
        self._e2e_crc.argtypes = [ctypes.POINTER(ctypes.c_uint8), ctypes.c_uint8,
                                  ctypes.POINTER(ctypes.c_uint8)]
        self._e2e_crc.restype = ctypes.c_uint8

    def init(self, mode: Scheduling = "event", slider_pos0: float = 0.0) -> None:
        """``<name>_app_init`` (and forget the frames captured so far)."""
        self._capture.count = 0
        self._init(self._app, MODES[mode], slider_pos0, ctypes.byref(self._capture))

    def rx(self, msg: can.Message, now_us: int) -> str:
        """A received frame as a port handles it: :meth:`receive`, then :meth:`process`."""
        verdict = self.receive(msg, now_us)
        self.process(now_us)
        return verdict

    def receive(self, msg: can.Message, now_us: int) -> str:
        """``<name>_app_rx`` alone (the RX interrupt); returns the verdict (:data:`VERDICTS`)."""
        frame = self._Frame()
        frame.id = msg.arbitration_id
        frame.flags = (FLAG_EXTENDED if msg.is_extended_id else 0) | (FLAG_FD if msg.is_fd
                                                                     else 0)
        frame.len = _frame_len(msg)
        for i, byte in enumerate(bytes(msg.data)[:self.max_len]):
            frame.data[i] = byte
        return VERDICTS[self._rx(self._app, ctypes.byref(frame), now_us & 0xFFFF_FFFF)]

    def process(self, now_us: int) -> None:
        """``<name>_app_process`` (the task: a timer tick, or after :meth:`receive`)."""
        self._process(self._app, now_us & 0xFFFF_FFFF)

    def reset(self, slider_pos: float) -> None:
        """``<name>_app_reset``."""
        self._reset(self._app, slider_pos)

    def e2e_crc(self, payload: bytes, data_ids: Sequence[int]) -> int:
        """``<name>_app_e2e_crc``: the C routine's AUTOSAR E2E profile 2 CRC of ``payload``
        (up to 255 bytes) with the DataIDList ``data_ids`` (16 bytes)."""
        ids = (ctypes.c_uint8 * 16)(*data_ids)
        data = (ctypes.c_uint8 * max(1, len(payload)))(*payload)
        return int(self._e2e_crc(data, len(payload), ids))

    def set_xhat(self, index: int, value: float) -> None:
        """Overwrite one observer state (fault injection, e.g. a NaN)."""
        self._lib.harness_set_xhat.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_float]
        self._lib.harness_set_xhat(self._app, index, value)

    def fail_tx(self, fail: bool) -> None:
        """Make the capture port refuse (True) or accept (False) every frame."""
        self._capture.fail = 1 if fail else 0

    def sent(self) -> list[can.Message]:
        """Frames sent since the last call (or since :meth:`init`); the capture starts over."""
        count = min(self._capture.count, self._capture.capacity)
        frames = [can.Message(arbitration_id=frame.id,
                              is_extended_id=bool(frame.flags & FLAG_EXTENDED),
                              is_fd=bool(frame.flags & FLAG_FD), data=bytes(frame.data[:frame.len]))
                  for frame in self._frames[:count]]
        if self._capture.count > self._capture.capacity:
            raise RuntimeError("capture port overflowed; call sent() more often")
        self._capture.count = 0
        return frames

    def xhat(self) -> np.ndarray:
        """Observer state (float32, state order)."""
        out = (ctypes.c_float * self.nx)()
        self._lib.harness_xhat(self._app, out)
        return np.array(out, dtype=np.float32)

    def counters(self) -> dict[str, int | str]:
        """``rx_count`` per verdict, ``timeouts``, ``tx_failed``, ``steps`` (updates and
        predictions), ``state``, ``mode``, ``cause`` (numbers), ``innovation_samples``,
        ``predicted``, ``late_samples``, ``restarts``."""
        names = ("timeouts", "tx_failed", "steps", "state", "mode", "cause",
                 "innovation_samples", "predicted", "late_samples", "restarts")
        out = (ctypes.c_uint32 * (len(VERDICTS) + len(names)))()
        self._lib.harness_counters(self._app, out)
        values: dict[str, int | str] = {v: out[i] for i, v in enumerate(VERDICTS)}
        values.update(zip(names, out[len(VERDICTS):], strict=True))
        values["state"] = STATES[int(values["state"])]
        return values


@dataclass(frozen=True)
class Event:
    """One replay event at ``time_us``: a received frame (``msg``: rx, then process) or a tick
    (``msg`` None: process alone)."""

    time_us: int
    msg: can.Message | None = None


def _frame_len(msg: can.Message) -> int:
    """The frame's length for the C frame's ``uint8_t len``: a longer payload than 255
    bytes (no bus carries one; a log or a test can) is 255, still a wrong length that rx
    rejects, not its length modulo 256 (264 bytes would pass as 8)."""
    return min(len(msg.data), 0xFF)


def write_events(path: Path, events: Iterable[Event]) -> Path:
    """Write the binary event file the replay programs read (:data:`EVENT_RECORD`)."""
    records = []
    for event in events:
        if event.msg is None:
            records.append(EVENT_RECORD.pack(event.time_us, 1, 0, 0, 0, 0, b""))
            continue
        msg = event.msg
        flags = (FLAG_EXTENDED if msg.is_extended_id else 0) | (FLAG_FD if msg.is_fd else 0)
        records.append(EVENT_RECORD.pack(event.time_us, 0, flags, _frame_len(msg), 0,
                                         msg.arbitration_id, bytes(msg.data)))
    Path(path).write_bytes(b"".join(records))
    return Path(path)


@dataclass(frozen=True)
class ReplayLog:
    """What a replay printed.

    Attributes
    ----------
    verdicts : list of str
        Verdict of each received frame, in order.
    sent : list of tuple of (int, can.Message)
        Time and frame of everything the application sent.
    state : str
        Final state.
    steps : int
        Observer steps.
    xhat : ndarray float32
        Final observer state.
    text : str
        The raw output.
    """

    verdicts: list[str]
    sent: list[tuple[int, can.Message]]
    state: str
    steps: int
    xhat: np.ndarray
    text: str


def parse_replay(text: str) -> ReplayLog:
    """Parse the output of a CAN replay (host or bare-metal)."""
    verdicts, sent = [], []
    state, steps, xhat = "", 0, np.zeros(0, dtype=np.float32)
    for line in text.splitlines():
        words = line.split()
        if not words:
            continue
        if words[0] == "rx":
            verdicts.append(VERDICTS[int(words[3])])
        elif words[0] == "tx":
            flags, data = int(words[3]), bytes.fromhex(words[5]) if len(words) > 5 else b""
            sent.append((int(words[1]), can.Message(
                arbitration_id=int(words[2], 16), is_extended_id=bool(flags & FLAG_EXTENDED),
                is_fd=bool(flags & FLAG_FD), data=data)))
        elif words[0] == "end":
            state, steps = STATES[int(words[1])], int(words[2])
            xhat = np.array([int(w, 16) for w in words[3:]], dtype=np.uint32).view(np.float32)
    return ReplayLog(verdicts, sent, state, steps, xhat, text)
