"""The plant node of a HIL run: the FE truth plant under the slider controller, on CAN.

:class:`PlantNode` wraps :class:`tflm_codegen.sim.scenario.ClosedLoop` (FE truth plant + PD
controller, sample by sample) as a python-can :class:`can.Listener`. During a run it reads
the lane's bus itself and hands each frame to itself and to the listeners it was given
(e.g. a :class:`can.Logger`) in the calling thread, like a :class:`can.Notifier` without
its thread. It sends the sensor frame of sample k (with the force, or a separate ``Force``
frame first when the DBC has one) protected by
:class:`tflm_codegen.firmware_sim.hil.can_codec.E2ESender`, checks every frame from the ``Observer``
node with :class:`~tflm_codegen.firmware_sim.hil.can_codec.E2EReceiver` and logs, per sample k, the
truth against the firmware's estimate (:class:`PlantLog`).

Modes:

* **lockstep** (:meth:`PlantNode.run_lockstep`, firmware in ``event`` mode): send sample k,
  advance the plant and compute sample k + 1 while the firmware computes, then receive
  until the estimate set answering k is complete (:meth:`on_message_received` assembles
  it), go on. An answer that does not come within ``answer_timeout`` is counted
  ``unanswered`` (row NaN) and the run goes on.
* **realtime** (:meth:`PlantNode.run_realtime`, firmware in ``periodic`` mode on its own
  timer): the plant is run ahead (:meth:`PlantNode.plan`; its trajectory does not depend
  on the observer), then sample k goes out at the deadline t_0 + k T
  (``time.perf_counter``; never skipped, late ones go out at once). The estimate of row
  k + 1 is the latest complete set received before sample k + 1 is sent (``stale`` when
  it is older than sample k's sensor frame: with the firmware on its own timer that is
  the phase of its tick, not a loss). Recorded: lateness of each send (jitter), latency
  from sending k to the first complete set after it, and deadline misses (a sample sent
  one period T or more after its deadline).

Estimate rows follow :mod:`tflm_codegen.sim.scenario`: row k is x̂[k], compared with the truth at
t_k. The firmware answers sample k with x̂[k + 1], so row k + 1 comes from the answer to
sample k; row 0 is the firmware's initial state (x̂ = 0; its ports start the slider at 0 m).

Hooks for fault injection (tests/vcan/test_hil_faults.py):

* every frame goes out through ``node.send`` (default the bus's ``send``): replace (wrap)
  it to drop, corrupt, delay or duplicate frames, or to send foreign identifiers;
  ``node.listeners`` get every frame that went on the bus, including the node's own;
* ``node.status_listeners``: callables ``f(t, frame)`` called with each accepted
  ``Status`` frame as it is received (``t`` its bus timestamp, s); ``node.status`` keeps
  them all;
* the lane's ``firmware`` can be killed and restarted while a run goes on: unanswered
  samples are counted and the run continues (keep ``answer_timeout`` short for that).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field

import can
import numpy as np
from cantools.database import EncodeError

from tflm_codegen.can.layout import ESTIMATE_PREFIX
from tflm_codegen.config.document import Config
from tflm_codegen.firmware_sim.hil.can_codec import (
    CanCodec,
    DecodedFrame,
    E2EError,
    E2EReceiver,
    E2ESender,
)
from tflm_codegen.firmware_sim.hil.lanes import HilError
from tflm_codegen.sim.scenario import ClosedLoop, Sample, Trajectory

__all__ = ["ESTIMATE_SIGNALS", "PlantLog", "PlantNode", "Progress", "estimate_signals"]

Progress = Callable[[int, int], None]
"""``progress(done, total)`` in samples."""

ESTIMATE_SIGNALS = tuple(f"{ESTIMATE_PREFIX}{s}" for s in ("SliderPosition", "SliderVelocity",
                                                          "TipDeflection"))
"""Leading estimate signals (m, m/s, m); ``EstDeflection1..n`` (m) follow."""

_PROGRESS_CALLS = 200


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
    mode : str
        ``lockstep`` or ``realtime``.
    sample_time : float
        T in s.
    truth : Trajectory
        Truth of each sample (t_k, the force held over [t_k, t_k+1), Z, dZ/dt, w(L),
        w(x_l)) and the measurements [Z, w(L)] the sensors read, before quantization into
        the frame.
    sent : list of list of can.Message
        The frames of each sample as handed to ``send`` (the bus log has what went out).
    estimates : ndarray (N + 1, 3 + n_points)
        Firmware estimates x̂[k] (columns :func:`estimate_signals`); NaN where no valid
        answer came (unanswered, or a frame of the set rejected).
    send_time : ndarray (N,)
        Bus timestamp of sample k's sensor frame (its echo), s: ``time.time()`` at sending
        (vcan, inproc realtime) or t_k (inproc lockstep, simulated time).
    lateness : ndarray (N,)
        Send time minus deadline (realtime, ``time.perf_counter``; 0 in lockstep), s.
    latency : ndarray (N,)
        Bus timestamps: sample k's sensor frame to the frame completing the first estimate
        set after it (the kernel's receive time on vcan), s; NaN: none came. In inproc
        lockstep the firmware answers in simulated time: 0.
    elapsed : float
        Wall-clock time of the sample loop, s.
    plan_time : float
        Time spent running the plant ahead (:meth:`PlantNode.plan`) before the loop, s.
    counts : dict of str to int
        ``sent`` (frames that went on the bus from this side: the bus's echoes, so after any
        fault hook; :attr:`sent` has what the node handed to the hook), ``received``
        (accepted Observer frames), ``rejected`` (failed E2E), ``foreign`` (frames of other
        identifiers from other nodes), ``unanswered`` (samples without a complete estimate
        set after them), ``invalid`` (rows whose estimate set had a rejected frame: NaN),
        ``stale`` (realtime rows whose latest set
        is older than the previous sample's sensor frame: the firmware's tick came before
        that frame, so the estimate has not consumed it yet), ``deadline_misses``
        (realtime sends ≥ T late).
    status : list of tuple of (float, DecodedFrame)
        Accepted status frames with their bus timestamp (s).
    """

    mode: str
    sample_time: float
    truth: Trajectory
    sent: list[list[can.Message]]
    estimates: np.ndarray
    send_time: np.ndarray
    lateness: np.ndarray
    latency: np.ndarray
    elapsed: float = 0.0
    plan_time: float = 0.0
    counts: dict[str, int] = field(default_factory=dict)
    status: list[tuple[float, DecodedFrame]] = field(default_factory=list)

    @property
    def steps(self) -> int:
        return self.truth.steps

    @classmethod
    def empty(cls, mode: str, steps: int, points: int, columns: int,
              sample_time: float) -> PlantLog:
        return cls(mode=mode, sample_time=sample_time, truth=Trajectory.unfilled(steps, points),
                   sent=[], estimates=np.full((steps + 1, columns), np.nan),
                   send_time=np.full(steps, np.nan), lateness=np.zeros(steps),
                   latency=np.full(steps, np.nan))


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
        self._receiver = E2EReceiver(codec)
        observer = [m for m in codec.db.messages if "Observer" in m.senders]
        self._observer_ids = {(m.frame_id, m.is_extended_frame): m.name for m in observer}
        self._estimate_frames = frozenset(m.name for m in observer
                                          if m.name.startswith("Estimate"))
        self._separate_force = any(m.name == "ForceCommand" for m in codec.db.messages)
        self._sensor_id = codec.message("Sensor").frame_id
        self._sensor_stamp = np.nan
        self._inbox: list[can.Message] | None = None
        self._live_status = E2EReceiver(codec)
        self._wall_offset = time.time() - time.perf_counter()
        self._lock = threading.Lock()
        self._pending: dict[str, dict[str, float] | None] = {}
        self._answer: tuple[np.ndarray, float] | None = None
        self._sent_stamps: list[float] = []
        self._waiting: deque[int] = deque()
        self._latency: dict[int, float] = {}
        self._sets = 0
        self._counts = dict.fromkeys(("sent", "received", "rejected", "foreign"), 0)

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
            if msg.arbitration_id == self._sensor_id:
                self._sensor_stamp = msg.timestamp
            return
        name = self._observer_ids.get((msg.arbitration_id, msg.is_extended_id))
        if name is None:
            self._counts["foreign"] += 1
            return
        try:
            frame = self._receiver.receive(msg)
        except E2EError:
            self._counts["rejected"] += 1
            if name in self._estimate_frames:
                self._collect(name, None, msg.timestamp)
            return
        self._counts["received"] += 1
        if name in self._estimate_frames:
            self._collect(name, frame.signals, msg.timestamp)
        elif name == "Status":
            self.status.append((msg.timestamp, frame))
            for listener in self.status_listeners:
                listener(msg.timestamp, frame)

    def _collect(self, name: str, signals: dict[str, float] | None, stamp: float) -> None:
        with self._lock:
            if signals is None and self._pending.get(name) is not None:
                return                     # a rejected duplicate does not void a good frame
            self._pending[name] = signals
            if len(self._pending) < len(self._estimate_frames):
                return
            row = self._row(self._pending.values())
            self._pending = {}
            self._answer = (row, stamp)
            self._sets += 1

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
        log = self._new_log("lockstep", steps)
        every = max(1, steps // _PROGRESS_CALLS)
        planned = time.perf_counter()
        source = self._source(steps, precompute)
        current = next(source)
        start = time.perf_counter()
        log.plan_time = start - planned if precompute else 0.0
        for k in range(steps):
            sample, frames = current
            log.truth.store(k, sample)
            self._pending, self._answer, self._sensor_stamp = {}, None, np.nan
            for frame in frames:
                self.send(frame)
            log.sent.append(frames)
            current = next(source, None)
            self._await_answer()
            log.send_time[k] = self._sensor_stamp
            if self._answer is not None:
                log.estimates[k + 1], done = self._answer
                log.latency[k] = done - self._sensor_stamp
            if progress is not None and ((k + 1) % every == 0 or k + 1 == steps):
                progress(k + 1, steps)
        log.elapsed = time.perf_counter() - start
        return self._finish(log)

    def run_realtime(self, steps: int | None = None, progress: Progress | None = None,
                     lead: float = 0.05) -> PlantLog:
        """Real-time run: sample k goes out at t_0 + k T (t_0 = after the plan + ``lead`` s).

        The plant is run ahead (:meth:`plan`); the paced loop then only sends each sample's
        frames at its deadline and, until the next one, receives in this thread and keeps
        the frames (:meth:`_note`); they are checked, decoded and handed to the listeners
        in order after the loop (status frames at once to ``status_listeners``). Inside UML
        every system call costs ~25 µs, and a 1 kHz loop that decodes and logs as it goes
        (or uses a second reader thread) falls behind: its socket overflows and frames are
        lost.
        """
        steps = self._steps(steps)
        log = self._new_log("realtime", steps)
        T = self.loop.sample_time
        every = max(1, steps // _PROGRESS_CALLS)
        planned = time.perf_counter()
        source = self.plan(steps)
        seen = self._sets
        picked: list[tuple[int, ...] | None] = [None] * (steps + 1)
        self._sent_stamps, self._waiting, self._latency = [], deque(), {}
        self._inbox = []
        self._wall_offset = time.time() - time.perf_counter()
        start = time.perf_counter() + lead
        log.plan_time = start - lead - planned
        try:
            for k in range(steps + 1):
                deadline = start + k * T
                now = self._pump_until(deadline)
                if k > 0:
                    seen = self._take_latest(log, k, seen, picked)
                if k == steps:
                    break
                sample, frames = source[k]
                for frame in frames:
                    self.send(frame)
                log.sent.append(frames)
                log.lateness[k] = now - deadline
                log.truth.store(k, sample)
                if progress is not None and ((k + 1) % every == 0 or k + 1 == steps):
                    progress(k + 1, steps)
            log.elapsed = time.perf_counter() - start
            self._pump_until(time.perf_counter() + max(0.02, 2 * T))
        finally:
            inbox, self._inbox = self._inbox, None
        sent = self._sent_stamps[:steps]
        log.send_time[:len(sent)] = sent
        for k, latency in self._latency.items():
            if k < steps:
                log.latency[k] = latency
        decoded = [self._deliver(msg) for msg in inbox]
        invalid = 0
        for k, indices in enumerate(picked):
            if indices is not None:
                log.estimates[k] = self._row(decoded[i] for i in indices)
                invalid += k > 0 and not np.isfinite(log.estimates[k]).all()
        log.counts["deadline_misses"] = int(np.count_nonzero(log.lateness >= T))
        log = self._finish(log, drain=False)
        log.counts["invalid"] = invalid
        return log

    def _await_answer(self) -> None:
        """Receive and dispatch until the answer is complete or ``answer_timeout`` passed."""
        frames = 0
        deadline = None
        while self._answer is None:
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

    def _take_latest(self, log: PlantLog, k: int, seen: int,
                     picked: list[tuple[int, ...] | None]) -> int:
        """Realtime row k: the latest complete set (its frames); count it stale if older."""
        sent = self._sent_stamps[k - 1] if k - 1 < len(self._sent_stamps) else np.inf
        if self._answer is not None:
            picked[k] = self._answer[0]
        if self._answer is None or self._sets == seen or self._answer[1] < sent:
            log.counts["stale"] += 1
        return self._sets

    def _note(self, msg: can.Message) -> None:
        """Real-time bookkeeping of one frame: keep it, track estimate sets by identifier.

        Checking and decoding wait until after the paced loop (:meth:`_deliver`, same order,
        so the same E2E verdicts); only status frames are decoded at once, with a receiver
        of their own, when someone listens to them.
        """
        self._inbox.append(msg)
        if not msg.is_rx:
            if msg.arbitration_id == self._sensor_id:
                self._waiting.append(len(self._sent_stamps))
                self._sent_stamps.append(msg.timestamp)
            return
        name = self._observer_ids.get((msg.arbitration_id, msg.is_extended_id))
        if name in self._estimate_frames:
            self._pending[name] = len(self._inbox) - 1
            if len(self._pending) == len(self._estimate_frames):
                self._answer = (tuple(self._pending.values()), msg.timestamp)
                self._pending = {}
                self._sets += 1
                while self._waiting and self._sent_stamps[self._waiting[0]] <= msg.timestamp:
                    k = self._waiting.popleft()
                    self._latency[k] = msg.timestamp - self._sent_stamps[k]
        elif name == "Status" and self.status_listeners:
            try:
                frame = self._live_status.receive(msg)
            except E2EError:
                return
            for listener in self.status_listeners:
                listener(msg.timestamp, frame)

    def _deliver(self, msg: can.Message) -> dict[str, float] | None:
        """After a real-time run: check, count and decode one kept frame; the listeners get it.

        Returns the signals of an accepted estimate frame, else None.
        """
        for listener in self.listeners:
            listener.on_message_received(msg)
        name = self._observer_ids.get((msg.arbitration_id, msg.is_extended_id))
        if not msg.is_rx:
            self._counts["sent"] += 1
            return None
        if name is None:
            self._counts["foreign"] += 1
            return None
        try:
            frame = self._receiver.receive(msg)
        except E2EError:
            self._counts["rejected"] += 1
            return None
        self._counts["received"] += 1
        if name == "Status":
            self.status.append((msg.timestamp, frame))
            return None
        return frame.signals if name in self._estimate_frames else None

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

    def _new_log(self, mode: str, steps: int) -> PlantLog:
        log = PlantLog.empty(mode, steps, len(self.config.observer.points), len(self.columns),
                             self.loop.sample_time)
        log.estimates[0] = 0.0
        log.counts.update(stale=0, deadline_misses=0)
        return log

    def _finish(self, log: PlantLog, drain: bool = True) -> PlantLog:
        """Drain what is still arriving (status, late answers) for a moment; count."""
        if drain:
            self._pump_until(time.perf_counter() + max(0.02, 2 * self.loop.sample_time))
        log.counts.update(self._counts, unanswered=int(np.count_nonzero(np.isnan(log.latency))))
        bad_rows = ~np.isfinite(log.estimates[1:]).all(axis=1)
        log.counts["invalid"] = int(np.count_nonzero(bad_rows & np.isfinite(log.latency)))
        log.status = list(self.status)
        return log
