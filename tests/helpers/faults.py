"""Fault injection between a plant node and the CAN bus, with the verdicts the firmware owes.

Test-only code (``tests/vcan/test_hil_faults.py``, ``tests/hil/test_pil_faults.py``), kept out
of the wheel; pytest finds it
through the ``pythonpath`` setting in ``pyproject.toml``.

A :class:`FaultInjector` rewrites the frames the plant/controller side sends, sample by
sample (sample k = the k-th ``Sensor`` frame), according to a list of :class:`Fault`
windows: dropped frames, corrupted CRC, frozen or jumping alive counters, wrong length,
out-of-range signals, a flood of unrelated identifiers, a sensor outage longer than the
timeout, and a firmware restart. :class:`FaultyBus` puts it in front of any
:class:`can.BusABC`; :class:`FaultySend` is a plant node's ``send`` through it.

Every frame that reaches the bus is also classified by :class:`RxModel`, a Python model of
the generated application in event mode, written from the rules of its header: the RX
validation (unknown identifier, length/FD, CRC, repeated, late or jumped counter, range, in
that order; from the DBC and :mod:`tflm_codegen.can.e2e`) and the samples (an update for
the expected one, predictions bridging a gap of up to ``E2EMaxDeltaCounter`` - 1, a late
one dropped, a restart past the bound, after a jump or after a timeout). So the injector
knows what the firmware's status frames must report (:meth:`FaultInjector.expected`),
whether the firmware answers sample k when its frame comes (:attr:`FaultInjector.answered`)
and which samples it answers at all (:attr:`FaultInjector.answered_samples`, predictions
included). A lockstep node waits for the estimate frames of a sample answered at once
only; the sensor frames go out no faster than the sample period (:class:`FaultyBus`), as
the plant would send them on a real bus, so the firmware's timers (status cycle, timeout)
see the real time of a fault window however fast the host answers.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import can

from tflm_codegen.can.e2e import (
    COUNTER_MODULUS,
    CounterCheck,
    check_counter,
    frame_crc,
    late_window,
)
from tflm_codegen.can.layout import counter_signal, crc_signal
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec
from tflm_codegen.firmware_sim.hil.plant_node import PlantNode
from tflm_codegen.firmware_sim.toolchain.can_app import VERDICTS

__all__ = [
    "STATUS_COUNTERS",
    "CorruptCrc",
    "Drop",
    "Fault",
    "FaultInjector",
    "FaultyBus",
    "FaultySend",
    "Flood",
    "FreezeCounter",
    "JumpCounter",
    "OutOfRange",
    "Outage",
    "Restart",
    "RxModel",
    "WrongDlc",
]

STATUS_COUNTERS = {"BAD_DLC": "RejectedDlc", "BAD_CRC": "RejectedCrc",
                   "REPEATED_COUNTER": "RejectedRepeated", "JUMPED_COUNTER": "RejectedJumped",
                   "OUT_OF_RANGE": "RejectedRange", "UNKNOWN_ID": "RejectedUnknownId",
                   "LATE_COUNTER": "RejectedLate"}
"""RX verdict → the ``Status`` signal that counts it."""

SAMPLE_COUNTERS = {"predicted": "PredictedSamples", "late": "LateSamples",
                   "restarts": "Restarts"}
""":class:`RxModel` sample counter → the ``Status`` signal that counts it."""


class RxModel:
    """What the generated application does with each received frame (event mode).

    Parameters
    ----------
    codec : CanCodec
        Codec of the generated folder; frames whose receivers include ``Observer`` are its
        inputs.

    Attributes
    ----------
    predicted, late, restarts : int
        Predict-only steps, late samples dropped, restarts so far (the status counters).
    """

    def __init__(self, codec: CanCodec) -> None:
        self.codec = codec
        self._inputs = {(m.frame_id, m.is_extended_frame): m for m in codec.db.messages
                        if "Observer" in m.receivers}
        self._last: dict[str, int | None] = {m.name: None for m in self._inputs.values()}
        # the counter of the last accepted frame (kept across a resync) and the sequence
        # number rx gives it: the counter steps summed (see <name>_app.h, Samples)
        self._reference = {m.name: 0 for m in self._inputs.values()}
        self._sequence = {m.name: 0 for m in self._inputs.values()}
        self._separate_force = any(m.name == "ForceCommand" for m in codec.db.messages)
        self._force_fresh = False
        self.max_gap = int(codec.message("Sensor").dbc.attributes["E2EMaxDeltaCounter"].value) - 1
        self._window = late_window(self.max_gap + 1)
        self._next: int | None = None          # sequence number the observer expects
        self._restart_pending = False
        self.predicted = self.late = self.restarts = 0

    def resync(self) -> None:
        """A sensor timeout: sensor and force streams accept any counter next; the next
        sample resumes the sequence or restarts the observer. A separate force stream that
        kept coming stays fresh (the application clears a stream's freshness only when that
        stream itself times out, and no fault here silences the force)."""
        self._last.update({name: None for name in self._last if name != "Command"})
        self._lose_sequence()

    def _lose_sequence(self) -> None:
        self._restart_pending = self._next is not None

    def classify(self, msg: can.Message) -> tuple[str, list[str]]:
        """Verdict of ``msg`` (one of
        :data:`tflm_codegen.firmware_sim.toolchain.can_app.VERDICTS`) and the steps it makes
        the application take, in order (``predict`` for each bridged sample before it,
        then ``update`` or ``restart`` for its own; none for a frame it does not use)."""
        message = self._inputs.get((msg.arbitration_id, bool(msg.is_extended_id)))
        if message is None:
            return "UNKNOWN_ID", []
        data = bytes(msg.data)
        if len(data) != message.length or bool(msg.is_fd) != message.is_fd:
            return "BAD_DLC", []
        if data[0] != frame_crc(self.codec.data_ids(message.name), data):
            return "BAD_CRC", []
        counter = data[1] & 0x0F
        verdict = check_counter(self._last[message.name], counter,
                                int(message.dbc.attributes["E2EMaxDeltaCounter"].value))
        if verdict is CounterCheck.REPEATED:
            return "REPEATED_COUNTER", []
        if verdict is CounterCheck.LATE:
            return "LATE_COUNTER", []
        step = (counter - self._reference[message.name]) % COUNTER_MODULUS
        if step >= COUNTER_MODULUS - self._window:    # (only unsynced: after a resync)
            step -= COUNTER_MODULUS
        self._sequence[message.name] += step
        self._reference[message.name] = counter
        self._last[message.name] = counter
        if verdict is CounterCheck.JUMPED:
            if message.name == "Sensor":
                self._lose_sequence()
            return "JUMPED_COUNTER", []
        values = message.decode(data, decode_choices=False, scaling=True)
        if any(not s.minimum <= values[s.name] <= s.maximum for s in message.signals
               if s.minimum is not None and s.maximum is not None):
            return "OUT_OF_RANGE", []
        if message.name == "Command":
            if values["Reset"] == 1:                   # INIT: the next sample starts over
                self._next, self._restart_pending, self._force_fresh = None, False, False
            return "ACCEPTED", []
        if message.name != "Sensor":
            self._force_fresh = True
            return "ACCEPTED", []
        if self._separate_force and not self._force_fresh:
            return "ACCEPTED", []          # waits for its force (lockstep sends it first)
        self._force_fresh = False
        return "ACCEPTED", self._use(self._sequence["Sensor"])

    def _use(self, sequence: int) -> list[str]:
        """The steps of an accepted sensor sample with sequence number ``sequence``: by
        the exact distance to the expected one, by the 4-bit counter's after a timeout or
        a jump."""
        if self._next is None:                        # the first after init or a reset
            self._next = sequence + 1
            return ["update"]
        gap = sequence - self._next
        if self._restart_pending:
            gap %= COUNTER_MODULUS
            late = gap >= COUNTER_MODULUS - self._window
        else:
            late = gap < 0
        if late:
            self.late += 1
            return []
        self._next = sequence + 1
        if gap > self.max_gap or (self._restart_pending and gap):
            self._restart_pending = False
            self.restarts += 1
            return ["restart"]
        self._restart_pending = False
        self.predicted += gap
        return ["predict"] * gap + ["update"]


@dataclass
class _Context:
    """What a fault may read and change while it rewrites one frame."""

    codec: CanCodec
    name: str
    k: int
    offsets: dict[str, int]
    last_counter: dict[str, int]

    def with_counter(self, msg: can.Message, counter: int) -> can.Message:
        data = bytearray(msg.data)
        data[1] = (data[1] & 0xF0) | (counter % 16)
        return self.resign(msg, bytes(data))

    def resign(self, msg: can.Message, data: bytes) -> can.Message:
        """``msg`` with payload ``data`` and the right CRC (only the intended check fails)."""
        data = bytearray(data)
        data[0] = frame_crc(self.codec.data_ids(self.name), bytes(data))
        return _like(msg, bytes(data))


def _like(msg: can.Message, data: bytes, arbitration_id: int | None = None,
          is_extended_id: bool | None = None) -> can.Message:
    """A frame like ``msg`` (format, timestamp: the inproc lane's clock) with ``data``."""
    return can.Message(
        arbitration_id=msg.arbitration_id if arbitration_id is None else arbitration_id,
        is_extended_id=msg.is_extended_id if is_extended_id is None else is_extended_id,
        is_fd=msg.is_fd if arbitration_id is None else False, data=data,
        timestamp=msg.timestamp)


@dataclass(frozen=True)
class Fault:
    """A fault on the plant's ``Sensor`` frames of samples ``start <= k < stop``.

    Subclasses override :meth:`apply`; :meth:`begin` and :meth:`end` run before the first
    frame of the window and before the first frame after it.
    """

    start: int
    stop: int

    def covers(self, k: int) -> bool:
        """Whether sample ``k`` lies in the window."""
        return self.start <= k < self.stop

    def apply(self, ctx: _Context, msg: can.Message) -> list[can.Message]:
        """The frames that go on the bus instead of ``msg`` (none: dropped)."""
        return [msg]

    def begin(self, injector: FaultInjector) -> None:
        """Hook before the window's first frame."""

    def end(self, injector: FaultInjector) -> None:
        """Hook before the first frame after the window."""


@dataclass(frozen=True)
class Drop(Fault):
    """Every ``every``-th frame of the window is lost (every=1: a burst)."""

    every: int = 1

    def apply(self, ctx: _Context, msg: can.Message) -> list[can.Message]:
        return [] if ctx.k % self.every == 0 else [msg]


@dataclass(frozen=True)
class CorruptCrc(Fault):
    """One bit of the CRC byte flipped."""

    def apply(self, ctx: _Context, msg: can.Message) -> list[can.Message]:
        data = bytearray(msg.data)
        data[0] ^= 0x01
        return [_like(msg, bytes(data))]


@dataclass(frozen=True)
class FreezeCounter(Fault):
    """The alive counter sticks at its last value; afterwards it goes on from there + 1."""

    def apply(self, ctx: _Context, msg: can.Message) -> list[can.Message]:
        ctx.offsets[ctx.name] -= 1
        return [ctx.with_counter(msg, ctx.last_counter.get(ctx.name, 0))]


@dataclass(frozen=True)
class JumpCounter(Fault):
    """Each frame's counter is ``jump`` past the previous one (> E2EMaxDeltaCounter)."""

    jump: int = 5

    def apply(self, ctx: _Context, msg: can.Message) -> list[can.Message]:
        ctx.offsets[ctx.name] += self.jump - 1
        return [ctx.with_counter(msg, (msg.data[1] & 0x0F) + self.jump - 1)]


@dataclass(frozen=True)
class WrongDlc(Fault):
    """The frame truncated to one of ``lengths`` bytes in turn (CRC recomputed)."""

    lengths: tuple[int, ...] = (7, 4, 2)

    def apply(self, ctx: _Context, msg: can.Message) -> list[can.Message]:
        length = self.lengths[ctx.k % len(self.lengths)]
        return [ctx.resign(msg, bytes(msg.data)[:length])]


@dataclass(frozen=True)
class OutOfRange(Fault):
    """One signal set beyond its DBC range, the signals of ``values`` in turn."""

    values: tuple[tuple[str, float], ...] = (("SliderPosition", 1.03),
                                             ("TipDeflection", -0.062), ("Force", 310.0))

    def apply(self, ctx: _Context, msg: can.Message) -> list[can.Message]:
        message = ctx.codec.message(ctx.name)
        signals = dict(message.decode(bytes(msg.data), decode_choices=False, scaling=True))
        name, value = self.values[ctx.k % len(self.values)]
        signals[name] = value
        counter = int(signals.pop(counter_signal(ctx.name)))
        signals.pop(crc_signal(ctx.name))
        encoded = ctx.codec.encode(ctx.name, signals, counter, strict=False)
        return [_like(msg, bytes(encoded.data))]


@dataclass(frozen=True)
class Flood(Fault):
    """``per_frame`` frames with identifiers the observer does not know after each frame."""

    per_frame: int = 20
    ids: tuple[tuple[int, bool], ...] = ((0x7FF, False), (0x101, False), (0x400, False),
                                         (0x100, True), (0x18FF0300, True), (0x000, False))

    def apply(self, ctx: _Context, msg: can.Message) -> list[can.Message]:
        base = ctx.k * self.per_frame
        flood = [_like(msg, bytes((i + base + j) & 0xFF for j in range(8)), ident, extended)
                 for i in range(self.per_frame)
                 for ident, extended in (self.ids[(base + i) % len(self.ids)],)]
        return [msg, *flood]


@dataclass(frozen=True)
class Outage(Fault):
    """The sensor falls silent for the window (which must outlast ``timeout_ms``).

    The firmware then counts one timeout, reports DEGRADED (cause TIMEOUT) and accepts the
    first frame afterwards whatever its counter.
    """

    def apply(self, ctx: _Context, msg: can.Message) -> list[can.Message]:
        return []

    def begin(self, injector: FaultInjector) -> None:
        injector.timeouts += 1

    def end(self, injector: FaultInjector) -> None:
        injector.model.resync()


@dataclass(frozen=True)
class Restart(Fault):
    """The firmware is down over the window: ``kill`` at its start, ``restart`` after it.

    Frames of the window go on the bus unanswered; the restarted firmware starts with
    fresh counters (the injector's model and tallies restart too) before ``restart``
    runs, so that it may send a command (e.g. a reset) through the bus.
    """

    kill: Callable[[], object] = field(default=lambda: None, compare=False)
    restart: Callable[[], object] = field(default=lambda: None, compare=False)

    def begin(self, injector: FaultInjector) -> None:
        self.kill()
        injector.down = True

    def end(self, injector: FaultInjector) -> None:
        injector.reset()
        self.restart()


class FaultInjector:
    """Rewrites the plant's outgoing frames per sample and tallies what the firmware owes.

    Parameters
    ----------
    codec : CanCodec
        Codec of the generated folder.
    faults : sequence of Fault
        Fault windows (may overlap; applied in order).

    Attributes
    ----------
    k : int
        Index of the next sample (``Sensor`` frames seen so far).
    answered : bool
        Whether the firmware answers the last ``Sensor`` frame's sample when it comes (an
        update or a restart, with its estimate frames).
    answered_samples : set of int
        Every sample the firmware answers: at once, or by a prediction when a later frame
        bridges the gap.
    applied : collections.Counter
        Frames each fault class rewrote, dropped or added, by class name.
    """

    def __init__(self, codec: CanCodec, faults: Sequence[Fault] = ()) -> None:
        self.codec = codec
        self.faults = list(faults)
        self.sensor_id = codec.message("Sensor").frame_id
        self.k = 0
        self.answered = False
        self.answered_samples: set[int] = set()
        self.applied: Counter[str] = Counter()
        self._offsets: dict[str, int] = {"Sensor": 0, "Force": 0}
        self._last_counter: dict[str, int] = {}
        self._history: list[dict[str, int]] = []
        self.reset()

    def reset(self) -> None:
        """A new firmware process: fresh RX model and zero tallies."""
        self.model = RxModel(self.codec)
        self.tally: Counter[str] = Counter()
        self.timeouts = 0
        self.down = False

    def expected(self) -> dict[str, int]:
        """Status counters the firmware must report after every frame sent so far."""
        counts = {signal: self.tally[verdict] for verdict, signal in STATUS_COUNTERS.items()}
        samples = {signal: getattr(self.model, name) for name, signal in SAMPLE_COUNTERS.items()}
        return {**counts, **samples, "Timeouts": self.timeouts}

    def expected_after(self, k: int) -> dict[str, int]:
        """:meth:`expected` right after the ``Sensor`` frame of sample ``k`` was sent."""
        return self._history[k]

    def active(self, k: int) -> list[Fault]:
        """Faults whose window covers sample ``k``."""
        return [f for f in self.faults if f.covers(k)]

    def __call__(self, msg: can.Message) -> list[can.Message]:
        """The frames to put on the bus for the plant's ``msg``."""
        try:
            name = self.codec.db.get_message_by_frame_id(msg.arbitration_id).name
        except KeyError:
            name = ""
        if name not in self._offsets:
            return self._classified([msg], name, sensor=False)
        k = self.k
        for fault in self.faults:
            if fault.stop == k and name == "Sensor":
                fault.end(self)
            if fault.start == k and name == "Sensor":
                fault.begin(self)
        if self._offsets[name]:
            ctx = self._context(name, k)
            msg = ctx.with_counter(msg, (msg.data[1] & 0x0F) + self._offsets[name])
        frames = [msg]
        for fault in self.active(k):
            ctx = self._context(name, k)
            frames = [out for frame in frames for out in fault.apply(ctx, frame)]
            self.applied[type(fault).__name__] += 1
        if name == "Sensor":
            self.k += 1
        return self._classified(frames, name, sensor=name == "Sensor")

    def _context(self, name: str, k: int) -> _Context:
        return _Context(self.codec, name, k, self._offsets, self._last_counter)

    def _classified(self, frames: list[can.Message], name: str,
                    sensor: bool) -> list[can.Message]:
        """Tally the verdict of each frame; ``frames[0]`` is the plant's own (rewritten)."""
        answered = False
        k = self.k - 1                              # the sample of these frames
        for i, frame in enumerate(frames):
            if i == 0 and name and len(frame.data) > 1:
                self._last_counter[name] = frame.data[1] & 0x0F
            verdict, steps = self.model.classify(frame)
            assert verdict in VERDICTS
            self.tally[verdict] += 1
            if steps and not self.down:
                answered = True
                self.answered_samples.update(range(k - len(steps) + 1, k + 1))
            if i == 0 and sensor:
                self._history.append(self.expected())
        if sensor:
            if not frames:
                self._history.append(self.expected())
            self.answered = answered
        return frames


class FaultyBus(can.BusABC):
    """A bus that passes what the plant sends through a :class:`FaultInjector`.

    Parameters
    ----------
    bus : can.BusABC
        The real bus (e.g. socketcan on vcan0); received frames come from it unchanged.
    injector : FaultInjector
        Rewrites every sent frame.
    pace_s : float
        Sensor frames go out at least this far apart, s (the sample time; on an absolute
        schedule while the plant keeps up), so that faults take real time as on the
        machine, and a fault-free stretch as many status cycles as it would there.
    """

    def __init__(self, bus: can.BusABC, injector: FaultInjector, pace_s: float = 0.001) -> None:
        self.bus, self.injector, self.pace_s = bus, injector, pace_s
        self._next_sensor = 0.0
        super().__init__(channel=getattr(bus, "channel_info", "faulty"))
        self.channel_info = f"faults over {bus.channel_info}"

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Send the injector's frames for ``msg``, a sensor frame not before its slot."""
        if msg.arbitration_id == self.injector.sensor_id and not msg.is_extended_id:
            start = time.perf_counter()
            while (left := self._next_sensor - time.perf_counter()) > 0:
                time.sleep(left)
            self._next_sensor = max(self._next_sensor, start) + self.pace_s
        for frame in self.injector(msg):
            self.bus.send(frame, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self.bus.recv(timeout), False

    def shutdown(self) -> None:
        """Shut the wrapper down (the wrapped bus stays open: its owner closes it)."""
        super().shutdown()


class FaultySend:
    """A plant node's ``send`` through a :class:`FaultyBus`; no wait for a lost answer.

    After each sensor frame the node waits ``answer_timeout`` s for the estimate set when
    the injector says the firmware answers that sample, else not at all. Set :attr:`node`
    to the node before its run.

    Attributes
    ----------
    answered : list of bool
        Per sensor frame sent, whether the firmware answers it.
    """

    def __init__(self, bus: FaultyBus, sensor_id: int, answer_timeout: float) -> None:
        self.bus, self.sensor_id, self.answer_timeout = bus, sensor_id, answer_timeout
        self.node: PlantNode | None = None
        self.answered: list[bool] = []

    def __call__(self, msg: can.Message) -> None:
        self.bus.send(msg)
        if msg.arbitration_id == self.sensor_id and self.node is not None:
            answered = self.bus.injector.answered
            self.answered.append(answered)
            self.node.answer_timeout = self.answer_timeout if answered else 0.0
