"""A subset of the HIL fault suite on the pil lane: the Cortex-M4F image on the emulated board.

One lockstep run (:data:`STEPS` samples of the section 4 scenario) against the PIL image
(``tflm-codegen`` output built as for flashing, on ``qemu-system-arm -M mps2-an386
-icount shift=0``, python-can slcan over its UART) with five fault windows injected by
:class:`helpers.faults.FaultInjector` in the plant node's ``send`` hook, as
``tests/vcan/test_hil_faults.py`` does on vcan: a dropped frame (every 2nd of a window), a
corrupted CRC, a frozen alive counter, a sensor timeout (the sensor silent for 150 ms > the
100 ms ``can.timeout_ms`` of this build) and a restart as a board reset (QMP ``stop``, the
frames of the window not delivered, then ``system_reset``; the controller then sends
``Command`` Reset at the measured Z). The tests read that one run:

* the firmware answers exactly the samples the RX model says it answers (at once, or by
  a prediction when the next frame bridges a gap): its estimate frames and the plant's log
  agree;
* each window adds the status counters written here by hand (checked on the model), and
  every status frame of the quiet stretch after a window reports the model's counters
  exactly; the outage is reported as DEGRADED with cause TIMEOUT, the restart starts
  every counter from 0;
* the observer is back within the bounds of the vcan fault suite 50 samples after each
  window.

A sample the firmware will not answer is held for one sample time (real time), so that the
outage lasts 150 ms of the board's clock too (qemu's virtual clock follows the host's while
the guest sleeps, and never runs ahead of it). The long timeout keeps a stall of the
loaded host (a plant node held up for 50 ms) from counting as a timeout.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from helpers import faults
from helpers.faults import FaultInjector, FaultyBus, FaultySend
from helpers.timing import without_collector_pauses
from tflm_codegen.config.document import load_config
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec, DecodedFrame
from tflm_codegen.firmware_sim.hil.lanes import open_lane
from tflm_codegen.firmware_sim.hil.plant_node import PlantLog, PlantNode, estimate_signals

pytestmark = pytest.mark.toolchain

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_section4.yaml"
"""The paper's design and scenario: the bounds below are its (CO vs ILO, 0.3 m offset)."""
STEPS = 1500
TIMEOUT_MS = 100
ANSWER_TIMEOUT_S = 0.5
RUNNING, DEGRADED = 1, 2
TIMEOUT = 1
QUIET_AFTER = 20
"""Samples after a window's end from which status frames must report the window settled."""
RECOVERY_SAMPLES = 50
RECOVERY_BOUND = {"SliderPosition": 3e-3, "TipDeflection": 2e-4, "Deflection": 2e-4}
"""|estimate − FE truth| after recovery, m (the bounds of tests/vcan/test_hil_faults.py)."""


@dataclass(frozen=True)
class Window:
    """A fault window, the status counters it adds and the samples it leaves unanswered."""

    name: str
    fault: faults.Fault
    increments: dict[str, int]
    lost: int


def _windows(kill, restart) -> tuple[Window, ...]:
    return (
        # every 2nd frame lost: a counter step of 2 <= E2EMaxDeltaCounter = 4, so each lost
        # sample is predicted when the next comes
        Window("drop", faults.Drop(300, 320, every=2), {"PredictedSamples": 10}, 0),
        # 5 rejected frames leave the reference: the next counter is 6 ahead, a jump; the
        # frame after it restarts the observer
        Window("crc", faults.CorruptCrc(500, 505),
               {"RejectedCrc": 5, "RejectedJumped": 1, "Restarts": 1}, 6),
        Window("frozen_counter", faults.FreezeCounter(700, 705), {"RejectedRepeated": 5}, 5),
        # silent for 150 ms > timeout_ms; the first frame afterwards resynchronizes and
        # restarts the observer
        Window("outage", faults.Outage(900, 1050), {"Timeouts": 1, "Restarts": 1}, 150),
        Window("restart", faults.Restart(1250, 1280, kill=kill, restart=restart), {}, 30),
    )


@dataclass
class PilFaultRun:
    """What the faulted run produced."""

    codec: CanCodec
    windows: tuple[Window, ...]
    log: PlantLog
    injector: FaultInjector
    status: list[tuple[int, DecodedFrame]]
    restart_at: int
    board: str
    """What the board and the plant counted (in failure messages)."""

    def window(self, name: str) -> Window:
        return next(w for w in self.windows if w.name == name)


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> PilFaultRun:
    work = tmp_path_factory.mktemp("pil_faults")
    path = work / "faults.yaml"
    path.write_text(EXAMPLE.read_text() + f"can:\n  timeout_ms: {TIMEOUT_MS}\n")
    config = load_config(path)
    out = generate(path, work / "tflm")
    codec = CanCodec.from_folder(out)
    injector = FaultInjector(codec)
    status: list[tuple[int, DecodedFrame]] = []
    restart_at: list[int] = []
    with open_lane("pil", out, work / "build") as (bus, firmware):
        def restart() -> None:
            restart_at.append(injector.k)
            firmware.start()
            z = float(node.loop.sample().measurements[0])
            hook(codec.encode("Command", {"Reset": 1, "Mode": 0, "ResetPosition": z}, 0))

        windows = _windows(firmware.kill, restart)
        injector.faults = [w.fault for w in windows]
        faulty = FaultyBus(bus, injector, pace_s=config.observer.sample_time)
        hook = FaultySend(faulty, codec.message("Sensor").frame_id, ANSWER_TIMEOUT_S)
        node = PlantNode(config, codec, bus, answer_timeout=ANSWER_TIMEOUT_S)
        node.status_listeners.append(lambda t, frame: status.append((injector.k, frame)))
        hook.node, node.send = node, hook
        try:
            with without_collector_pauses():
                log = node.run_lockstep(STEPS)
        finally:
            faulty.shutdown()
    profile = firmware.profile
    board = (f"board (all lifetimes): {profile.steps} steps at the end, {profile.rx.size} "
             f"receive calls, state {profile.state}; plant: {log.counts}"
             if profile is not None else f"no profile; plant: {log.counts}")
    return PilFaultRun(codec, windows, log, injector, status, restart_at[0], board)


def test_firmware_answers_exactly_the_samples_the_rx_model_answers(run: PilFaultRun) -> None:
    expected = np.zeros(STEPS, dtype=bool)
    expected[sorted(run.injector.answered_samples)] = True
    assert STEPS - np.count_nonzero(expected) == sum(w.lost for w in run.windows)
    answered_rows = np.isfinite(run.log.estimates[1:]).all(axis=1)
    assert np.array_equal(answered_rows, expected), (np.flatnonzero(answered_rows != expected),
                                                     run.board)
    # the estimate frames name their sample: only the status frame's counter starts over
    # at 0 after the reset, and the plant's own E2E check (not reset; max delta 1) drops
    # the first status frame after it (a jump, or a repeat when the last counter was 0;
    # none after 15) and the second one too when the last counter before the reset was 1
    # (0 is late, then 1 a repeat): the reset's timing against the 10 ms status cycle
    # decides which, as in tests/vcan/test_hil_faults.py (measured: 2 in one CI run)
    assert run.log.counts["rejected"] <= 2 and run.log.counts["answered_twice"] == 0


@pytest.mark.parametrize("name", ["drop", "crc", "frozen_counter", "outage", "restart"])
def test_status_reports_the_fault(run: PilFaultRun, name: str) -> None:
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
    following = min((w.fault.start for w in run.windows if w.fault.start > fault.start),
                    default=STEPS)
    quiet = [frame for k, frame in run.status if fault.stop + QUIET_AFTER <= k < following]
    pages = {int(frame.signals["Page"]) for frame in quiet}
    assert pages >= {1, 2, 3, 4, 5, 6}, f"pages seen after {name}: {sorted(pages)}; {run.board}"
    unsettled = [(k, frame.signals) for k, frame in run.status
                 if fault.stop + QUIET_AFTER <= k < following
                 and (frame.signals["State"], frame.signals["Cause"]) != (RUNNING, 0)]
    assert not unsettled, (len(unsettled), len(quiet), unsettled[:3], unsettled[-1:], run.board)
    for frame in quiet:
        for signal, value in after.items():
            if signal in frame.signals:
                assert frame.signals[signal] == value, (signal, frame)
    if name == "outage":
        # status frames sent during the outage are read with the first answer after it:
        # python-can's slcan reads one byte per recv(0), the node's call for an unanswered
        # sample
        during = {(frame.signals["State"], frame.signals["Cause"])
                  for k, frame in run.status if fault.start < k <= fault.stop + 2}
        assert (DEGRADED, TIMEOUT) in during


@pytest.mark.parametrize("name", ["drop", "crc", "frozen_counter", "outage", "restart"])
def test_observer_recovers_after_the_fault(run: PilFaultRun, name: str) -> None:
    log, points = run.log, len(estimate_signals(run.codec)) - 3
    est = log.estimates[1:-1]                 # columns: Z, dZ/dt, w(L), w(x_1..x_n)
    errors = {
        "SliderPosition": np.abs(est[:, 0] - log.truth.slider_position[1:]),
        "TipDeflection": np.abs(est[:, 2] - log.truth.tip_deflection[1:]),
        "Deflection": np.abs(est[:, 3:3 + points] - log.truth.deflection[1:]).max(axis=1),
    }
    fault = run.window(name).fault
    following = min((w.fault.start for w in run.windows if w.fault.start > fault.start),
                    default=STEPS)
    checked = slice(fault.stop + RECOVERY_SAMPLES, following - 1)
    for signal, bound in RECOVERY_BOUND.items():
        values = errors[signal][checked]
        assert values.size >= 20 and np.isfinite(values).all()
        assert values.max() <= bound, (signal, values.max())
