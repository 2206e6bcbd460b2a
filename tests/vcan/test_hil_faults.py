"""HIL fault suite: the real firmware process on vcan0, the section 4 scenario in lockstep.

One lockstep run of the whole scenario (2,500 samples,
:class:`tflm_codegen.firmware_sim.hil.plant_node. PlantNode` on the vcan lane of
:func:`tflm_codegen.firmware_sim.hil.lanes.open_lane`) with ten fault windows (:func:`_windows`),
injected by :class:`helpers.faults.FaultInjector` between the plant node and the bus (the node's
``send`` hook); the tests read that one run:

* every estimate frame on the bus passes its CRC check, carries the counter of a sample
  the firmware answers (each once) and decodes to finite values;
* the firmware answers exactly the samples that :class:`helpers.faults.RxModel` (the RX
  validation and sample rules of the application's header) says it answers, at once or by
  a prediction bridging a gap: its own step count, the estimate frames and the plant's
  log agree;
* every status frame's counters lie between what the firmware must have counted (all
  frames up to the last answered sample) and what was sent so far; each window adds
  exactly its hand-derived increments, and after it every counter page reports them;
* windows that reject frames show up as DEGRADED with the right cause (INVALID_INPUT,
  TIMEOUT), dropped frames and a flood of foreign identifiers leave the firmware RUNNING,
  FAULT never appears, Mode and ConfigHash are right;
* the estimate error against the FE truth is back within :data:`RECOVERY_BOUND`
  :data:`RECOVERY_SAMPLES` samples after each window (and meets it without faults).

A sample that the firmware will not answer is not waited for, and no sensor frame goes
out sooner than one sample time after the previous one (:class:`helpers.faults.FaultyBus`),
so a window takes the real time it would take on the machine and the 80 samples between
the outage and the restart span the 7-page status cycle (70 ms) however fast the host. The
firmware is built from the paper's example with ``can.timeout_ms: 200`` (default 10): a
window of 12 to 15 rejected frames (12-15 ms, more on a loaded host) then outlasts the
10 ms status cycle, so a status frame reports it as DEGRADED, without being a timeout,
and the outage (250 ms) outlasts the timeout. (With so long a timeout a
window of 12 or more frames rejected before their counter was taken (CRC, length) lets
the 4-bit alive counter wrap: the sample after it is taken for the one the observer
expects, 16 samples earlier, or as late; the default 10 ms ends such a window with a
timeout and a restart instead. Frames rejected after it (range) move the application's
sequence number on, so the sample after them is a gap of its true length.)
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import can
import numpy as np
import pytest

from helpers import faults
from helpers.faults import FaultInjector, FaultyBus, FaultySend
from helpers.timing import without_collector_pauses
from tflm_codegen.config.document import Config, load_config
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec, DecodedFrame, E2EReceiver
from tflm_codegen.firmware_sim.hil.lanes import build_firmware, open_lane
from tflm_codegen.firmware_sim.hil.plant_node import PlantLog, PlantNode, estimate_signals

pytestmark = pytest.mark.vcan

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_section4.yaml"
"""The paper's design and scenario: the bounds below are its (CO vs ILO, 0.3 m offset)."""
TIMEOUT_MS = 200
ANSWER_TIMEOUT_S = 0.5
RUNNING, DEGRADED, FAULT = 1, 2, 3
INVALID_INPUT, TIMEOUT = 2, 1

RECOVERY_SAMPLES = 50
"""Samples (50 ms) after a window's end from which the estimate must be back within the
bound, until the next window starts."""

RECOVERY_BOUND = {"SliderPosition": 3e-3, "TipDeflection": 2e-4, "Deflection": 2e-4}
"""|estimate − FE truth| after recovery, m: Ẑ; ω̂(L); ω̂ at the observer's points (worst).
The deflections peak at 2.2 mm in this scenario; the fault-free stretch from
:data:`FAULT_FREE_FROM` to the first window must meet the bound too."""

FAULT_FREE_FROM = 250
"""First sample of the fault-free reference stretch (after the start-up transient from
the scenario's 0.3 m initial offset)."""


@dataclass(frozen=True)
class Window:
    """One fault window and what the firmware's status must say about it.

    Attributes
    ----------
    name : str
        Test id.
    fault : faults.Fault
        The injected fault (samples ``fault.start`` .. ``fault.stop - 1``).
    increments : dict
        Status counters the window adds (a restart zeroes them instead).
    lost : int
        Samples the firmware does not step on.
    state : tuple of (int, int) or str or None
        (State, Cause) some status frame reports during the window; ``"running"``: every
        status frame during the window says RUNNING (and there is one); None: no check
        (a single rejected frame is DEGRADED only until the next sample, 1 ms, which the
        10 ms status cycle does not catch; the restarted firmware has no "during").
    """

    name: str
    fault: faults.Fault
    increments: dict[str, int]
    lost: int
    state: tuple[int, int] | str | None


def _windows(kill, restart) -> tuple[Window, ...]:
    degraded = (DEGRADED, INVALID_INPUT)
    return (
        # every 2nd frame lost: a counter step of 2 <= E2EMaxDeltaCounter = 4, so each lost
        # sample is predicted when the next comes; nothing is rejected
        Window("drop", faults.Drop(400, 440, every=2), {"PredictedSamples": 20}, 0, "running"),
        # 3 lost in a row: the next counter is 4 ahead, still bridged by 3 predictions
        Window("drop_burst", faults.Drop(600, 603), {"PredictedSamples": 3}, 0, None),
        # rejected frames do not move the reference: after 15 of them the next counter is
        # 16 = 0 (mod 16) ahead, a repetition (lost too); the one after that is accepted and
        # taken for the sample the observer expects (the counter wrapped)
        Window("crc", faults.CorruptCrc(800, 815),
               {"RejectedCrc": 15, "RejectedRepeated": 1}, 16, degraded),
        Window("frozen_counter", faults.FreezeCounter(1000, 1015), {"RejectedRepeated": 15},
               15, degraded),
        # each jump becomes the new reference; the frame after the window continues the
        # stream and restarts the observer
        Window("jumping_counter", faults.JumpCounter(1200, 1215, jump=5),
               {"RejectedJumped": 15, "Restarts": 1}, 15, degraded),
        # after 12 rejected frames the next counters are 13, 14, 15 ahead: behind the last
        # accepted one by 3, 2, 1 (late), then a repetition; the next is accepted
        Window("wrong_dlc", faults.WrongDlc(1400, 1412),
               {"RejectedDlc": 12, "RejectedLate": 3, "RejectedRepeated": 1}, 16, degraded),
        # a rejected range takes the counter (rx's sequence number goes on): the sample
        # after the window is 15 ahead of the one the observer expects, more than
        # predictions bridge, and restarts it (its 4-bit counter alone would say 1 behind)
        Window("out_of_range", faults.OutOfRange(1600, 1615),
               {"RejectedRange": 15, "Restarts": 1}, 15, degraded),
        Window("flood", faults.Flood(1800, 1830, per_frame=20), {"RejectedUnknownId": 600},
               0, "running"),
        # silent for 250 ms > timeout_ms; the first frame afterwards resynchronizes and
        # restarts the observer (its counter is 250 = 10 (mod 16) ahead)
        Window("outage", faults.Outage(2000, 2250), {"Timeouts": 1, "Restarts": 1}, 250,
               (DEGRADED, TIMEOUT)),
        Window("restart", faults.Restart(2330, 2380, kill=kill, restart=restart), {}, 50, None),
    )


@dataclass
class Seen:
    """One frame from the firmware as the recorder saw it."""

    lifetime: int
    sample: int
    answered: int
    frame: DecodedFrame
    low: dict[str, int] = field(default_factory=dict)
    high: dict[str, int] = field(default_factory=dict)


class Recorder(can.Listener):
    """Checks and keeps every frame the firmware sends, per firmware lifetime.

    ``sample`` is the last sample sent when the frame arrived, ``answered`` the last sample
    whose complete estimate set had arrived (in this lifetime; -1 none); a status frame
    also gets the counter bounds of that moment (``low``: all frames up to ``answered``,
    ``high``: all frames sent).
    """

    def __init__(self, codec: CanCodec, injector: FaultInjector) -> None:
        self.codec, self.injector = codec, injector
        observer = [m for m in codec.db.messages if "Observer" in m.senders]
        self.ids = {(m.frame_id, m.is_extended_frame): m.name for m in observer}
        self.estimates = sorted(m.name for m in observer if m.name.startswith("Estimate"))
        self.seen: list[Seen] = []
        self.errors: list[str] = []
        self.lifetime = 0
        self._restart()

    def _restart(self) -> None:
        self.receiver = E2EReceiver(self.codec)
        self.answered = -1
        self._parts: dict[int, set[str]] = {}

    def new_lifetime(self) -> None:
        """The firmware restarts: counters and E2E references start over."""
        self.lifetime += 1
        self._restart()

    def on_message_received(self, msg: can.Message) -> None:
        if (msg.arbitration_id, bool(msg.is_extended_id)) not in self.ids:
            return
        sample = self.injector.k - 1
        try:
            # estimate frames carry the counter of the sample they answer (a restart skips
            # ahead): their CRC and format are checked; status frames count on
            estimate = self.codec.message(self.ids[msg.arbitration_id, bool(msg.is_extended_id)]
                                          ).name.startswith("Estimate")
            frame = self.codec.decode(msg) if estimate else self.receiver.receive(msg)
        except ValueError as exc:
            self.errors.append(f"lifetime {self.lifetime}, sample {sample}: {exc}")
            return
        seen = Seen(self.lifetime, sample, self.answered, frame)
        if frame.name in self.estimates:
            parts = self._parts.setdefault(frame.counter, set())
            parts.add(frame.name)
            if len(parts) == len(self.estimates):       # (the sample's own set comes last)
                self.answered = sample
                del self._parts[frame.counter]
                seen.answered = sample
        else:
            seen.low = (self.injector.expected_after(self.answered)
                        if self.answered >= 0 else dict.fromkeys(self.injector.expected(), 0))
            seen.high = self.injector.expected()
        self.seen.append(seen)


@dataclass
class FaultRun:
    """Everything one faulted HIL run produced."""

    config: Config
    codec: CanCodec
    out: Path
    windows: tuple[Window, ...]
    log: PlantLog
    recorder: Recorder
    injector: FaultInjector
    lifetimes: list[int]
    stderr: str
    node_rejected: int

    def statuses(self) -> list[Seen]:
        return [s for s in self.recorder.seen if s.frame.name == "Status"]

    def window(self, name: str) -> Window:
        return next(w for w in self.windows if w.name == name)


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> FaultRun:
    work = tmp_path_factory.mktemp("hil_faults")
    path = work / "faults.yaml"
    path.write_text(EXAMPLE.read_text() + f"can:\n  timeout_ms: {TIMEOUT_MS}\n")
    config = load_config(path)
    out = generate(path, work / "tflm")
    executable = build_firmware("vcan", out, work / "build")
    codec = CanCodec.from_folder(out)
    injector = FaultInjector(codec)
    recorder = Recorder(codec, injector)
    lifetimes: list[int] = []
    with open_lane("vcan", out, work / "build", firmware_file=executable) as (bus, firmware):
        def kill() -> None:
            firmware.kill()

        def restart() -> None:
            recorder.new_lifetime()
            lifetimes.append(injector.k)
            firmware.start()
            # the controller re-initializes the restarted observer at the encoder position
            # (the SocketCAN port starts it at 0 m)
            z = float(node.loop.sample().measurements[0])
            hook(codec.encode("Command", {"Reset": 1, "Mode": 0, "ResetPosition": z}, 0))

        windows = _windows(kill, restart)
        injector.faults = [w.fault for w in windows]
        faulty = FaultyBus(bus, injector, pace_s=config.observer.sample_time)
        hook = FaultySend(faulty, codec.message("Sensor").frame_id, ANSWER_TIMEOUT_S)
        node = PlantNode(config, codec, bus, listeners=[recorder],
                         answer_timeout=ANSWER_TIMEOUT_S)
        hook.node, node.send = node, hook
        try:
            with without_collector_pauses():
                log = node.run_lockstep()
        finally:
            faulty.shutdown()
        stderr = firmware.stop().stderr
    return FaultRun(config, codec, out, windows, log, recorder, injector, lifetimes, stderr,
                    log.counts["rejected"])


# ----------------------------------------------------------------------------- the tests


def _expected_answers(run: FaultRun) -> np.ndarray:
    expected = np.zeros(run.log.steps, dtype=bool)
    expected[sorted(run.injector.answered_samples)] = True
    return expected


def test_every_estimate_frame_passes_its_check_and_is_finite(run: FaultRun) -> None:
    estimates = [s for s in run.recorder.seen if s.frame.name.startswith("Estimate")]
    assert run.recorder.errors == []
    # two estimate frames per answered sample (predictions included)
    assert len(estimates) == 2 * np.count_nonzero(_expected_answers(run))
    for seen in estimates:
        assert all(math.isfinite(v) for v in seen.frame.signals.values()), seen
    # the plant node's own E2E check (not reset at the restart) drops the status frames of
    # the restart, whose counter starts over at 0 (max delta 1): the first one (a jump, or
    # a repeat when the last counter was 0; none after 15), and the second one too when
    # the last counter before the kill was 1 (0 is late, then 1 a repeat); the kill's
    # timing against the 10 ms status cycle decides which, so up to 2 and never more
    assert run.node_rejected <= 2 and run.log.counts["answered_twice"] == 0


def test_firmware_answers_exactly_the_samples_the_rx_model_answers(run: FaultRun) -> None:
    expected = _expected_answers(run)
    assert run.log.steps - np.count_nonzero(expected) == sum(w.lost for w in run.windows)
    restart = run.lifetimes[0]
    steps = int(re.match(r"stopped: (\d+) steps", run.stderr).group(1))
    assert steps == np.count_nonzero(expected[restart:])
    answered_rows = np.isfinite(run.log.estimates[1:]).all(axis=1)
    assert np.array_equal(answered_rows, expected), np.flatnonzero(answered_rows != expected)


@pytest.mark.parametrize("name", ["drop", "drop_burst", "crc", "frozen_counter",
                                  "jumping_counter", "wrong_dlc", "out_of_range", "flood",
                                  "outage", "restart"])
def test_status_reports_the_fault(run: FaultRun, name: str) -> None:
    window = run.window(name)
    fault = window.fault
    before = run.injector.expected_after(fault.start - 1)
    # the counters once the firmware answers again (the frames up to that sample included)
    after = run.injector.expected_after(min(k for k in run.injector.answered_samples
                                            if k >= fault.stop))
    if name == "restart":
        assert all(v == 0 for v in after.values())
    else:
        increments = {k: after[k] - before[k] for k in after if after[k] != before[k]}
        assert increments == window.increments, (increments, before, after)
    # after the window, each page reports exactly `after` (bounds closed: low == high)
    settled = [s for s in run.statuses()
               if fault.stop <= s.answered and s.low == s.high == after]
    pages = {int(s.frame.signals["Page"]) for s in settled}
    assert pages >= {1, 2, 3, 4, 5, 6}, f"pages seen after {name}: {sorted(pages)}"
    for seen in settled:
        for signal, value in after.items():
            if signal in seen.frame.signals:
                assert seen.frame.signals[signal] == value, (signal, seen)
    during = [s for s in run.statuses() if fault.start <= s.sample and s.answered < fault.start
              and s.lifetime == _lifetime(run, fault.start)]
    if isinstance(window.state, tuple):
        assert window.state in {(s.frame.signals["State"], s.frame.signals["Cause"])
                                for s in during}
    elif window.state == "running":
        span = [s for s in run.statuses() if fault.start <= s.sample < fault.stop]
        assert span and all(s.frame.signals["State"] == RUNNING for s in span)


def _lifetime(run: FaultRun, sample: int) -> int:
    return sum(1 for k in run.lifetimes if k <= sample)


def test_every_status_frame_lies_within_what_was_sent(run: FaultRun) -> None:
    statuses = run.statuses()
    assert len(statuses) >= run.log.elapsed / 0.010 * 0.5          # 10 ms cycle, roughly
    report = json.loads((run.out / "report.json").read_text())
    for seen in statuses:
        signals = seen.frame.signals
        for name, value in signals.items():
            if name in seen.high:
                assert seen.low[name] <= value <= seen.high[name], (name, seen)
        assert signals["StatusMode"] == 1 and signals["State"] != FAULT
        if signals["Page"] == 0:
            assert signals["ConfigHash"] == int(report["config_hash"][:8], 16)
    quiet = [s for s in statuses if 0 <= s.answered and s.low == s.high
             and not any(run.injector.active(k) for k in range(s.answered, s.sample + 1))]
    assert len(quiet) > len(statuses) // 2
    assert {(s.frame.signals["State"], s.frame.signals["Cause"]) for s in quiet} \
        == {(RUNNING, 0)}


def _errors(run: FaultRun) -> dict[str, np.ndarray]:
    """|estimate − truth| per sample k + 1 (row k + 1 answers sample k), NaN: no answer."""
    log, names = run.log, estimate_signals(run.codec)
    est = log.estimates[1:-1]
    col = {n: i for i, n in enumerate(names)}
    return {
        "SliderPosition": np.abs(est[:, col["EstSliderPosition"]]
                                 - log.truth.slider_position[1:]),
        "TipDeflection": np.abs(est[:, col["EstTipDeflection"]] - log.truth.tip_deflection[1:]),
        "Deflection": np.abs(est[:, [col[n] for n in names[3:]]]
                             - log.truth.deflection[1:]).max(axis=1),
    }


@pytest.mark.parametrize("name", ["drop", "drop_burst", "crc", "frozen_counter",
                                  "jumping_counter", "wrong_dlc", "out_of_range", "flood",
                                  "outage", "restart"])
def test_observer_recovers_after_the_fault(run: FaultRun, name: str) -> None:
    errors = _errors(run)
    starts = sorted(w.fault.start for w in run.windows)
    fault = run.window(name).fault
    end = next((s for s in starts if s > fault.start), run.log.steps) - 1
    checked = slice(fault.stop + RECOVERY_SAMPLES, end)
    for signal, bound in RECOVERY_BOUND.items():
        values = errors[signal][checked]
        assert values.size >= 20 and np.isfinite(values).all()
        print(f"{name}: max |{signal} error| after recovery {values.max():.3e} m")
        assert values.max() <= bound, (signal, values.max())


def test_fault_free_stretch_is_within_the_bound(run: FaultRun) -> None:
    errors = _errors(run)
    first = min(w.fault.start for w in run.windows)
    for signal, bound in RECOVERY_BOUND.items():
        values = errors[signal][FAULT_FREE_FROM: first - 1]
        print(f"fault-free: max |{signal} error| {values.max():.3e} m")
        assert np.isfinite(values).all() and values.max() <= bound

