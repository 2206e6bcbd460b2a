"""The plant node of a HIL run: the FE truth plant under the slider controller, on CAN.

:class:`PlantNode` wraps :class:`tflm_codegen.sim.scenario.ClosedLoop` (FE truth plant + PD
controller, sample by sample) as a python-can :class:`can.Listener`. During a run it reads
the lane's bus itself and hands each frame to itself and to the listeners it was given
(e.g. a :class:`can.Logger`) in the calling thread, like a :class:`can.Notifier` without
its thread. It sends the sensor frame of sample k (with the force, or a separate ``Force``
frame first when the DBC has one) protected by
:class:`tflm_codegen.firmware_sim.hil.can_codec.E2ESender`, checks every frame from the
``Observer`` node and logs, per sample k, the truth against the firmware's estimate
(:class:`PlantLog`).

Estimates are aligned by content: the firmware's estimate frames carry the ``SensorCounter``
of the sample they answer, so each set is put in the row of that sample
(:class:`tflm_codegen.firmware_sim.hil.answers.AnswerBook`), whenever it came.

Modes:

* **lockstep** (:meth:`PlantNode.run_lockstep`, firmware in ``event`` mode): send sample k,
  advance the plant and compute sample k + 1 while the firmware computes, then receive
  until the answer to k is there (:meth:`on_message_received` assembles it), go on. An
  answer that does not come within ``answer_timeout`` leaves its row empty
  (``unanswered``) and the run goes on; an answer to an earlier sample that comes later
  (the firmware bridged a gap) still fills its row.
* **realtime** (:meth:`PlantNode.run_realtime`, firmware on its own timer in ``periodic``
  mode, or stepping on each frame in ``event`` mode): the plant is run ahead
  (:meth:`PlantNode.plan`; its trajectory does not depend on the observer), then the frames
  go out at the times of a :class:`~tflm_codegen.firmware_sim.hil.bus_model.BusModel` (the
  sensor node's drifting clock, jitter, loss, duplicates, reordering) on
  ``time.perf_counter``, late ones at once; every frame that comes back is kept and, after
  the paced loop, checked, decoded and handed to the listeners (``status_listeners``
  included) in the order of the bus timestamps. Recorded: lateness of each sample's first send,
  latency from a sample's sensor frame to the frame completing its answer, and deadline
  misses (a sample sent one period T or more after its time).

Estimate rows follow :mod:`tflm_codegen.sim.scenario`: row k is x̂[k], compared with the truth
at t_k. The firmware answers sample k with x̂[k + 1], so row k + 1 comes from the answer to
sample k; row 0 is the firmware's initial state (x̂ = 0; its ports start the slider at 0 m).
:attr:`PlantLog.steps_kind` says how each answer was made (UPDATE, PREDICT, RESTART).

Hooks for fault injection (tests/vcan/test_hil_faults.py):

* every frame goes out through ``node.send`` (default the bus's ``send``): replace (wrap)
  it to drop, corrupt, delay or duplicate frames, or to send foreign identifiers;
  ``node.listeners`` get every frame that went on the bus, including the node's own;
* ``node.status_listeners``: callables ``f(t, frame)`` called with each accepted
  ``Status`` frame (``t`` its bus timestamp, s), in lockstep as it is received, in
  realtime after the paced loop, in order; ``node.status`` keeps them all;
* the lane's ``firmware`` can be killed and restarted while a run goes on: unanswered
  samples are counted and the run continues (keep ``answer_timeout`` short for that).
"""

from __future__ import annotations

import contextlib
import gc
import itertools
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field

import can
import numpy as np
from cantools.database import EncodeError

from tflm_codegen.can.layout import ESTIMATE_PREFIX, STATE_CHOICES, STEP_CHOICES, STEP_SIGNAL
from tflm_codegen.config.document import Config
from tflm_codegen.firmware_sim.hil.answers import AnswerBook, CompletedSet
from tflm_codegen.firmware_sim.hil.bus_model import BusModel, ScheduledFrame
from tflm_codegen.firmware_sim.hil.can_codec import (
    CanCodec,
    DecodedFrame,
    E2EError,
    E2EReceiver,
    E2ESender,
)
from tflm_codegen.firmware_sim.hil.lanes import HilError
from tflm_codegen.firmware_sim.hil.modes import Mode
from tflm_codegen.sim.scenario import ClosedLoop, Sample, Trajectory

__all__ = ["ESTIMATE_SIGNALS", "NO_ANSWER", "PlantLog", "PlantNode", "Progress",
           "estimate_signals"]

Progress = Callable[[int, int], None]
"""``progress(done, total)`` in samples."""

ESTIMATE_SIGNALS = tuple(f"{ESTIMATE_PREFIX}{s}" for s in ("SliderPosition", "SliderVelocity",
                                                          "TipDeflection"))
"""Leading estimate signals (m, m/s, m); ``EstDeflection1..n`` (m) follow."""

NO_ANSWER = -1
""":attr:`PlantLog.steps_kind` of a sample without a valid answer."""

_PROGRESS_CALLS = 200

_DRAIN_QUIET_S = 0.05
"""After a realtime run's last frame the node reads until the bus has been quiet this long
(or 4 sample times if longer): a firmware task the host held up answers its last samples
late (4 ms of quiet ended the reading before them on a loaded machine)."""


def estimate_signals(codec: CanCodec) -> tuple[str, ...]:
    """Estimate signal names in column order: Ẑ, dẐ/dt, ω̂(L), ω̂(x_1..x_n)."""
    names = {s.name for m in codec.db.messages if m.name.startswith("Estimate")
             for s in m.signals}
    point = f"{ESTIMATE_PREFIX}Deflection"
    points = sorted((n for n in names if n.startswith(point)), key=lambda n: int(n[len(point):]))
    return (*ESTIMATE_SIGNALS, *points)


@dataclass
class PlantLog:
    """What the plant node saw, per sample k = 0..N-1.

    Attributes
    ----------
    mode : Mode
        ``lockstep`` or ``realtime``.
    sample_time : float
        T in s.
    truth : Trajectory
        Truth of each sample (t_k, the force held over [t_k, t_k+1), Z, dZ/dt, w(L),
        w(x_l)) and the measurements [Z, w(L)] the sensors read, before quantization into
        the frame.
    sent : list of list of can.Message
        The frames of each sample as the node made them (before the send hook or the bus
        model; the bus log has what went out).
    estimates : ndarray (N + 1, 3 + n_points)
        Firmware estimates x̂[k] (columns :func:`estimate_signals`); row k + 1 is the
        answer to sample k, NaN where none came or a frame of it was rejected.
    steps_kind : ndarray of int (N,)
        ``EstStep`` of the answer to sample k (0 UPDATE, 1 PREDICT, 2 RESTART;
        :data:`NO_ANSWER` for none).
    send_time : ndarray (N,)
        Bus timestamp of sample k's (first) sensor frame, s: ``time.time()`` at sending
        (vcan, inproc realtime) or t_k (inproc lockstep, simulated time); NaN when it never
        went out.
    lateness : ndarray (N,)
        Realtime: send time of sample k's first frame minus its time in the schedule
        (``time.perf_counter``), s (NaN: every frame of the sample was lost); 0 in
        lockstep.
    latency : ndarray (N,)
        Bus timestamps: sample k's sensor frame to the frame completing its answer (the
        kernel's receive time on vcan), s; NaN: no answer, or the sample never went out.
        In inproc lockstep the firmware answers in simulated time: 0.
    elapsed : float
        Wall-clock time of the sample loop, s.
    plan_time : float
        Time spent running the plant ahead (:meth:`PlantNode.plan`) before the loop, s.
    counts : dict of str to int
        ``sent`` (frames that went on the bus from this side: the bus's echoes, so after any
        fault hook and the bus model), ``received`` (accepted Observer frames), ``rejected``
        (failed their check), ``foreign`` (frames of other identifiers from other nodes),
        ``unanswered`` (samples without an answer), ``invalid`` (samples whose answer had a
        rejected frame), ``answered_twice`` (answers to a sample that had one: none from a
        correct firmware), ``deadline_misses`` (realtime sends ≥ T late); realtime also
        ``bus_lost``, ``bus_duplicated`` and ``bus_reordered`` (what the bus model did).
    status : list of tuple of (float, DecodedFrame)
        Accepted status frames with their bus timestamp (s).
    bus_model : BusModel or None
        The bus of a realtime run.
    """

    mode: Mode
    sample_time: float
    truth: Trajectory
    sent: list[list[can.Message]]
    estimates: np.ndarray
    steps_kind: np.ndarray
    send_time: np.ndarray
    lateness: np.ndarray
    latency: np.ndarray
    elapsed: float = 0.0
    plan_time: float = 0.0
    counts: dict[str, int] = field(default_factory=dict)
    status: list[tuple[float, DecodedFrame]] = field(default_factory=list)
    bus_model: BusModel | None = None

    @property
    def steps(self) -> int:
        return self.truth.steps

    @classmethod
    def empty(cls, mode: Mode, steps: int, points: int, columns: int,
              sample_time: float) -> PlantLog:
        return cls(mode=mode, sample_time=sample_time, truth=Trajectory.unfilled(steps, points),
                   sent=[], estimates=np.full((steps + 1, columns), np.nan),
                   steps_kind=np.full(steps, NO_ANSWER), send_time=np.full(steps, np.nan),
                   lateness=np.zeros(steps), latency=np.full(steps, np.nan))


class PlantNode(can.Listener):
    """ClosedLoop on the bus; a python-can Listener for the firmware's frames.

    The runs read ``bus`` in the calling thread and hand every frame to the node and to
    ``listeners`` in order (a Notifier without its thread: no hand-over between threads per
    frame, worth 20-30 % of the lockstep rate inside UML; see :meth:`run_realtime`). Do
    not put another reader on the same bus object while a run goes on; outside runs the
    node is an ordinary Listener (thread-safe, e.g. on a :class:`can.Notifier`).

    Parameters
    ----------
    config : Config
        The validated config (scenario, sample time).
    codec : CanCodec
        Codec of the generated folder.
    bus : can.BusABC
        The lane's bus (:func:`tflm_codegen.firmware_sim.hil.lanes.open_lane`; its own frames come
        back).
    listeners : sequence of can.Listener
        Also get every frame, e.g. a :class:`can.Logger`.
    loop : ClosedLoop, optional
        Truth plant and controller; default a fresh ``ClosedLoop(config)``.
    answer_timeout : float
        Lockstep: how long to wait for the answer to one sample, s.

    Attributes
    ----------
    send : callable
        ``send(msg)`` puts one frame on the bus (default ``bus.send``): the fault hook.
    status_listeners : list of callable
        ``f(t, frame)`` for each accepted ``Status`` frame (``t`` its bus timestamp, s).
    """

    def __init__(self, config: Config, codec: CanCodec, bus: can.BusABC,
                 listeners: Sequence[can.Listener] = (), loop: ClosedLoop | None = None,
                 answer_timeout: float = 0.5) -> None:
        self.config = config
        self.codec = codec
        self.bus = bus
        self.send: Callable[[can.Message], None] = bus.send
        self.listeners = list(listeners)
        self.loop = loop if loop is not None else ClosedLoop(config)
        self.answer_timeout = answer_timeout
        self.columns = estimate_signals(codec)
        self.status_listeners: list[Callable[[float, DecodedFrame], None]] = []
        self.status: list[tuple[float, DecodedFrame]] = []
        self._column = {name: i for i, name in enumerate(self.columns)}
        self._sender = E2ESender()
        self._status_receiver = E2EReceiver(codec)
        observer = [m for m in codec.db.messages if "Observer" in m.senders]
        self._observer_ids = {(m.frame_id, m.is_extended_frame): m.name for m in observer}
        self._estimate_frames = frozenset(m.name for m in observer
                                          if m.name.startswith("Estimate"))
        self._separate_force = any(m.name == "ForceCommand" for m in codec.db.messages)
        sensor = codec.message("Sensor")
        self._sensor_key = (sensor.frame_id, sensor.is_extended_frame)
        self._inbox: list[can.Message] | None = None
        self._wall_offset = time.time() - time.perf_counter()
        self._lock = threading.Lock()
        self._answers: AnswerBook[dict[str, float]] = AnswerBook(self._estimate_frames)
        self._answered: set[int] = set()
        self._log: PlantLog | None = None
        self._current = 0
        self._counts = dict.fromkeys(("sent", "received", "rejected", "foreign",
                                      "answered_twice", "invalid"), 0)

    # ------------------------------------------------------------------ frames

    def frames(self, sample: Sample, k: int) -> list[can.Message]:
        """The protected frames of sample k (force frame first when separate).

        Raises
        ------
        HilError
            A value does not fit its DBC range (``can.signals`` of the config).
        """
        z, w = (float(v) for v in sample.measurements)
        sensor = {"SliderPosition": z, "TipDeflection": w}
        wanted = [("Sensor", sensor)]
        if self._separate_force:
            wanted.insert(0, ("ForceCommand", {"Force": sample.force}))
        else:
            sensor["Force"] = sample.force
        frames = []
        for name, values in wanted:
            try:
                frames.append(self.codec.encode(name, values, self._sender.next(name)))
            except EncodeError as exc:
                raise HilError(f"sample {k} (t = {sample.time:g} s): {name} frame: "
                               f"{str(exc).rstrip('.')}; values inside the can.signals "
                               "ranges are allowed") from None
        return frames

    def on_message_received(self, msg: can.Message) -> None:
        if not msg.is_rx:                              # our own frame, echoed by the bus
            self._counts["sent"] += 1
            log = self._log
            if self._is_sensor(msg) and log is not None \
                    and log.mode == "lockstep":
                self._on_sensor(self._current, msg)     # (realtime: _process_kept places it)
            return
        name = self._observer_ids.get((msg.arbitration_id, msg.is_extended_id))
        if name is None:
            self._counts["foreign"] += 1
        elif name in self._estimate_frames:
            try:
                signals = self.codec.decode(msg).signals
            except E2EError:
                self._counts["rejected"] += 1
                signals = None
            else:
                self._counts["received"] += 1
            with self._lock:
                done = self._answers.add(name, _counter(msg), signals, msg.timestamp)
                if done is not None:
                    self._record(done)
        elif name == "Status":
            self._receive_status(msg)

    def _is_sensor(self, msg: can.Message) -> bool:
        """A ``Sensor`` frame (its identifier and format: a 29-bit 0x100 is another frame)."""
        return (msg.arbitration_id, bool(msg.is_extended_id)) == self._sensor_key

    def _receive_status(self, msg: can.Message) -> None:
        try:
            frame = self._status_receiver.receive(msg)
        except E2EError:
            self._counts["rejected"] += 1
            return
        self._counts["received"] += 1
        self.status.append((msg.timestamp, frame))
        if STATE_CHOICES.get(int(frame.signals.get("State", -1))) == "INIT":  # no step yet
            with self._lock:
                self._answers.on_firmware_start()
        for listener in self.status_listeners:
            listener(msg.timestamp, frame)

    def _on_sensor(self, k: int, msg: can.Message) -> None:
        """Sample k's sensor frame went on the bus (its first copy stamps the sample)."""
        log = self._log
        assert log is not None
        if 0 <= k < log.steps and np.isnan(log.send_time[k]):
            log.send_time[k] = msg.timestamp
        with self._lock:
            self._answers.on_sensor(k, _counter(msg))

    def _record(self, done: CompletedSet[dict[str, float]]) -> None:
        """Put a complete answer in the row of the sample it answers."""
        log, k = self._log, done.sample
        if log is None or not 0 <= k < log.steps:
            return
        if k in self._answered:
            self._counts["answered_twice"] += 1
            return
        self._answered.add(k)
        if done.rejected:
            self._counts["invalid"] += 1
            return
        log.estimates[k + 1] = self._row(done.parts)
        log.steps_kind[k] = int(next(part[STEP_SIGNAL] for part in done.parts
                                     if part is not None and STEP_SIGNAL in part))
        log.latency[k] = done.stamp - log.send_time[k]

    def _dispatch(self, msg: can.Message) -> None:
        if self._inbox is not None:
            self._note(msg)
            return
        self.on_message_received(msg)
        for listener in self.listeners:
            listener.on_message_received(msg)

    # ------------------------------------------------------------------ runs

    def plan(self, steps: int) -> list[tuple[Sample, list[can.Message]]]:
        """Run the plant ahead: samples k..k + steps - 1 and their frames (E2E in order).

        Valid because the controller reads the measured Z, never the estimates: the
        trajectory does not depend on the observer, so computing it before the paced or
        lockstep loop gives the same samples and frames as computing it in the loop.
        """
        planned = []
        for _ in range(steps):
            sample = self.loop.sample()
            planned.append((sample, self.frames(sample, self.loop.k)))
            self.loop.advance()
        return planned

    def _source(self, steps: int, precompute: bool
                ) -> Iterator[tuple[Sample, list[can.Message]]]:
        """Samples and frames in order: from :meth:`plan`, or computed one by one."""
        if precompute:
            yield from self.plan(steps)
            return
        for _ in range(steps):
            sample = self.loop.sample()
            frames = self.frames(sample, self.loop.k)
            yield sample, frames
            self.loop.advance()

    def run_lockstep(self, steps: int | None = None, progress: Progress | None = None,
                     precompute: bool = False) -> PlantLog:
        """Lockstep run of ``steps`` samples (default the rest of the scenario).

        Live (default), the plant computes sample k + 1 and its frames after sending k,
        while the firmware answers; ``precompute=True`` runs it ahead first (:meth:`plan`,
        its time is in :attr:`PlantLog.plan_time`, not in :attr:`PlantLog.elapsed`).
        """
        steps = self._steps(steps)
        log = self._start("lockstep", steps)
        every = max(1, steps // _PROGRESS_CALLS)
        planned = time.perf_counter()
        source = self._source(steps, precompute)
        current: tuple[Sample, list[can.Message]] | None = next(source)
        start = time.perf_counter()
        log.plan_time = start - planned if precompute else 0.0
        for k in range(steps):
            assert current is not None, "the source yields a sample for every step"
            sample, frames = current
            log.truth.store(k, sample)
            self._current = k
            for frame in frames:
                self.send(frame)
            log.sent.append(frames)
            current = next(source, None)
            self._await_answer(log, k)
            if progress is not None and ((k + 1) % every == 0 or k + 1 == steps):
                progress(k + 1, steps)
        log.elapsed = time.perf_counter() - start
        self._pump_until(time.perf_counter() + max(0.02, 2 * self.loop.sample_time))
        return self._finish(log)

    def run_realtime(self, steps: int | None = None, progress: Progress | None = None,
                     lead: float = 0.05, bus_model: BusModel | None = None) -> PlantLog:
        """Real-time run: the frames go out at the times of ``bus_model`` (default an ideal
        bus: sample k at t_0 + k T), t_0 = after the plan + ``lead`` s.

        The plant is run ahead (:meth:`plan`); the paced loop then only sends each frame at
        its time. What comes back is kept as it is read and processed after the loop, in
        the order of the bus timestamps (the kernel's receive times on vcan; the node's own
        frames stamped when sent): checked, decoded, assembled into answers by content and
        handed to the listeners. When the lane's bus holds a run's frames
        (``bus.holds_frames``: an unbounded in-process queue, or a socket receive buffer
        granted in full) nothing is read during the loop at all: inside UML every system
        call costs 15-130 µs and reading three frames per sample as they come takes more
        than the guest's one CPU has at 1 kHz. Otherwise the loop reads while it waits for
        the next send. The cyclic garbage collector is paused during the loop.
        ``status_listeners`` hear the status frames after the loop, in order. After the last
        frame the node reads until the bus has been quiet for 4 sample times or
        :data:`_DRAIN_QUIET_S`, whichever is longer, so the last answers (due 2 T after
        their sample in periodic mode) are in.
        """
        bus_model = bus_model or BusModel()
        steps = self._steps(steps)
        log = self._start("realtime", steps)
        log.bus_model = bus_model
        T = self.loop.sample_time
        every = max(1, steps // _PROGRESS_CALLS)
        planned = time.perf_counter()
        source = self.plan(steps)
        for sample_no, (sample, frames) in enumerate(source):
            log.truth.store(sample_no, sample)
            log.sent.append(frames)
        schedule = bus_model.schedule(log.sent, T)
        self._count_bus_model(log, schedule)
        hold = bool(getattr(self.bus, "holds_frames", False))
        wait = self._sleep_until if hold else self._pump_until
        sensor_sends: list[int] = []
        self._inbox = []
        self._wall_offset = time.time() - time.perf_counter()
        start = time.perf_counter() + lead
        log.plan_time = start - lead - planned
        log.lateness[:] = np.nan
        reported = 0
        try:
            with _collector_paused():
                for send in schedule:
                    due = start + send.time
                    now = wait(due)
                    self.send(send.frame)
                    k = send.sample
                    if self._is_sensor(send.frame):
                        sensor_sends.append(k)
                    if np.isnan(log.lateness[k]):
                        log.lateness[k] = max(now - due, 0.0)
                    if progress is not None and (k + 1) // every > reported:
                        reported = (k + 1) // every
                        progress(k + 1, steps)
            log.elapsed = time.perf_counter() - start
            self._drain(max(4 * T, _DRAIN_QUIET_S), limit=max(2.0, 2.0 * log.elapsed))
        finally:
            inbox, self._inbox = self._inbox, None
        if progress is not None:
            progress(steps, steps)
        self._process_kept(inbox, sensor_sends)
        log.counts["deadline_misses"] = int(np.count_nonzero(log.lateness >= T))
        return self._finish(log)

    def _sleep_until(self, deadline: float) -> float:
        """Wait without reading until ``deadline`` (``time.perf_counter()`` s); the time then."""
        now = time.perf_counter()
        while now < deadline:
            time.sleep(deadline - now)
            now = time.perf_counter()
        return now

    def _drain(self, quiet: float, limit: float) -> None:
        """Read until the bus has been quiet for ``quiet`` s (at most ``limit`` s)."""
        end = time.perf_counter() + limit
        while (msg := self.bus.recv(quiet)) is not None:
            self._dispatch(msg)
            if time.perf_counter() > end:
                return

    def _process_kept(self, inbox: list[can.Message], sensor_sends: list[int]) -> None:
        """The frames of a realtime run, in bus-timestamp order: the sensor frames (the i-th
        own sensor frame is the i-th sent, of sample ``sensor_sends[i]``) place the
        answers, which go into their rows; every frame is counted and goes to the
        listeners."""
        samples = iter(sensor_sends)
        tagged = []
        for order, msg in enumerate(inbox):
            k = (next(samples, None) if not msg.is_rx and self._is_sensor(msg)
                 else None)
            tagged.append((msg.timestamp, order, msg, k))
        tagged.sort(key=lambda item: (item[0], item[1]))
        for _, _, msg, k in tagged:
            if k is not None:
                self._on_sensor(k, msg)
            self.on_message_received(msg)
            for listener in self.listeners:
                listener.on_message_received(msg)

    def _count_bus_model(self, log: PlantLog, schedule: Sequence[ScheduledFrame]) -> None:
        """What the bus model did to the planned frames (``bus_*`` counts)."""
        planned = sum(len(frames) for frames in log.sent)
        copies: dict[int, int] = {}
        for send in schedule:
            copies[id(send.frame)] = copies.get(id(send.frame), 0) + 1
        order = [send.sample for send in schedule]
        log.counts.update(
            bus_lost=planned - len(copies),
            bus_duplicated=sum(n - 1 for n in copies.values()),
            bus_reordered=sum(1 for a, b in itertools.pairwise(order) if b < a))

    def _await_answer(self, log: PlantLog, k: int) -> None:
        """Receive and dispatch until sample k is answered or ``answer_timeout`` passed."""
        frames = 0
        deadline = None
        while k not in self._answered:
            msg = self.bus.recv(self.answer_timeout)
            if msg is None:
                return
            self._dispatch(msg)
            frames += 1
            if frames % 8 == 0:                # a stream of other frames: bound the wait
                now = time.perf_counter()
                deadline = deadline or now + self.answer_timeout
                if now > deadline:
                    return

    def _pump_until(self, deadline: float) -> float:
        """Receive and dispatch in this thread until ``deadline``; returns the time then.

        Times are ``time.perf_counter()`` s. The clock is read when ``recv`` timed out; after
        a frame the time is taken from its bus timestamp (on the wall clock, mapped with
        the offset measured at the start; a system call less per frame, ~25 µs in UML),
        never going backwards. A frame that waited in the socket makes this estimate early
        by its wait, so the deadline can be overshot by that much; the lateness recorded is
        the estimate's. The clock itself confirms the deadline before the wait ends.
        """
        offset = self._wall_offset
        now = time.perf_counter()
        frames = 0
        while now < deadline:
            msg = self.bus.recv(deadline - now)
            frames += 1
            if msg is None or frames % 16 == 0:     # (timestamps on another clock: inproc)
                now = time.perf_counter()
            if msg is not None:
                self._dispatch(msg)
                if msg.is_rx:
                    now = max(now, msg.timestamp - offset)
            if now >= deadline:
                # one clock read per deadline: a timestamp ahead of this clock (the wall
                # clock mapped with the start's offset) must not end the wait early
                now = time.perf_counter()
        return now

    def _note(self, msg: can.Message) -> None:
        """Real-time bookkeeping of one frame: keep it for :meth:`_process_kept`."""
        assert self._inbox is not None
        self._inbox.append(msg)

    def _row(self, parts: Iterable[dict[str, float] | None]) -> np.ndarray:
        """Estimate row from the signals of one set's frames (NaN for a rejected frame)."""
        row = np.full(len(self.columns), np.nan)
        for values in parts:
            for signal, value in (values or {}).items():
                if signal in self._column:
                    row[self._column[signal]] = value
        return row

    def _steps(self, steps: int | None) -> int:
        remaining = self.loop.steps - self.loop.k
        steps = remaining if steps is None else steps
        if not 1 <= steps <= remaining:
            raise HilError(f"--steps: {steps} samples; 1..{remaining} (scenario.duration / "
                           "observer.sample_time) is allowed")
        return steps

    def _start(self, mode: Mode, steps: int) -> PlantLog:
        """A new log, bound to the node for the run; the answer book starts over."""
        log = PlantLog.empty(mode, steps, len(self.config.observer.points), len(self.columns),
                             self.loop.sample_time)
        log.estimates[0] = 0.0
        log.counts.update(deadline_misses=0)
        self._log = log
        if mode == "realtime":          # answers in sequence: a held-up task answers late
            self._answers = AnswerBook(self._estimate_frames, in_sequence=True,
                                       restarted=_restarted)
        else:
            self._answers = AnswerBook(self._estimate_frames)
        self._answered = set()
        return log

    def _finish(self, log: PlantLog) -> PlantLog:
        """The counts of the run; the node lets go of the log."""
        answered = int(np.count_nonzero(log.steps_kind != NO_ANSWER))
        log.counts.update(self._counts)
        log.counts["unanswered"] = log.steps - answered - self._counts["invalid"]
        log.status = list(self.status)
        self._log = None
        return log


@contextlib.contextmanager
def _collector_paused() -> Iterator[None]:
    """No cyclic garbage collection in the block (the paced loop): a full collection of a
    process holding casadi, scipy and cantools took 50 ms, fifty sample periods, in the
    middle of a realtime run; the loop itself allocates a few objects per frame."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _restarted(parts: tuple[dict[str, float] | None, ...]) -> bool:
    """An estimate set of a restart (``EstStep`` RESTART)."""
    return any(part is not None and STEP_CHOICES.get(int(part.get(STEP_SIGNAL, -1))) == "RESTART"
               for part in parts)


def _counter(msg: can.Message) -> int:
    """The alive counter of a frame (low nibble of byte 1; E2E header of every frame)."""
    data = bytes(msg.data)
    return data[1] & 0x0F if len(data) > 1 else 0
