"""The generated CAN application at C level, driven through ctypes
(tflm_codegen.firmware_sim.toolchain.can_app).

Frames come from the Python codec (cantools + tflm_codegen.can.e2e on the generated DBC); every
frame the C application sends is checked and decoded the same way. The reference of the
estimates is the observer alone (ports/host/<name>_replay.c) on the same quantized inputs.

``TFLM_CAN_SANITIZE=1`` builds the application with AddressSanitizer and UBSan
(tests/toolchain/test_can_sanitize.py reruns this whole file that way).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

import can
import numpy as np
import pytest
from cantools.autosar.end_to_end import check_profile2_crc, compute_profile2_crc

from helpers.can_plant import Plant
from helpers.faults import RxModel
from tflm_codegen.can.e2e import frame_crc
from tflm_codegen.can.layout import STATUS_PAGES, STEP_SIGNAL
from tflm_codegen.config.document import Config, load_config
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec, E2EReceiver
from tflm_codegen.firmware_sim.toolchain import programs, replay
from tflm_codegen.firmware_sim.toolchain.can_app import CanApp, build_app_library
from tflm_codegen.sim.scenario import simulate_truth

pytestmark = pytest.mark.toolchain

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
SANITIZE = os.environ.get("TFLM_CAN_SANITIZE") == "1"
PERIOD_US = 1000
SEPARATE_FD = ("can:\n  fd: true\n  frames:\n    force: {id: 0x101}\n"
               "    status: {id: 0x18FF0300, extended: true}\n")


@dataclass
class Built:
    """A generated folder, its application library and the observer-only replay."""

    config: Config
    out: Path
    app: CanApp
    codec: CanCodec
    observer_replay: Path
    work: Path

    @property
    def separate_force(self) -> bool:
        return any(m.name == "ForceCommand" for m in self.codec.db.messages)


@pytest.fixture(scope="module", params=["classic_shared", "fd_separate_force"])
def built(request, tmp_path_factory) -> Built:
    work = tmp_path_factory.mktemp(request.param)
    path = EXAMPLE
    if request.param == "fd_separate_force":
        path = work / "fd.yaml"
        path.write_text(EXAMPLE.read_text() + SEPARATE_FD)
    out = generate(path, work / "out")
    library = build_app_library(out, work / "lib", sanitize=SANITIZE)
    return Built(load_config(path), out, CanApp(library, out), CanCodec.from_folder(out),
                 programs.build_host(programs.OBSERVER_REPLAY, out, work / "replay"), work)


def _records(config: Config, duration: float) -> np.ndarray:
    cfg = replace(config, scenario=replace(config.scenario, duration=duration))
    truth = simulate_truth(cfg)
    return np.column_stack((truth.force, truth.measurements))


def _estimates(frames: list, codec: CanCodec) -> dict[str, float]:
    """The estimate signals of one step's frames (EstStep and the counters aside)."""
    values: dict[str, float] = {}
    for frame in frames:
        if frame.name.startswith("Estimate"):
            values.update(frame.signals)
    values.pop(STEP_SIGNAL, None)
    return values


def _answers(frames: list) -> list[tuple[int, int]]:
    """(alive counter, EstStep) of each estimate set among ``frames``."""
    return [(f.counter, f.signals[STEP_SIGNAL]) for f in frames if STEP_SIGNAL in f.signals]


def _expected(built: Built, row: np.ndarray) -> dict[str, float]:
    """Estimate signals the observer computed, clamped into their DBC ranges."""
    names = ["EstSliderPosition", "EstSliderVelocity", "EstTipDeflection",
             *(f"EstDeflection{i + 1}" for i in range(len(row) - 3))]
    expected = {}
    for name, value in zip(names, row, strict=True):
        signal = next(m.get_signal_by_name(name) for m in built.codec.db.messages
                      if m.name.startswith("Estimate") and name in [s.name for s in m.signals])
        expected[name] = min(max(float(value), signal.minimum), signal.maximum)
    return expected


def _assert_close(built: Built, decoded: dict[str, float], expected: dict[str, float]) -> None:
    assert decoded.keys() == expected.keys()
    for name, value in expected.items():
        scale = next(m.get_signal_by_name(name).scale for m in built.codec.db.messages
                     if m.name.startswith("Estimate") and name in [s.name for s in m.signals])
        assert abs(decoded[name] - value) <= 0.5 * scale + 2e-7 * abs(value) + 1e-12, name


def _step_one(built: Built, plant: Plant, record, now_us: int) -> list:
    for msg in plant.frames(*record):
        assert built.app.rx(msg, now_us) == "ACCEPTED"
    return built.app.sent()


def test_lockstep_frames_decode_to_the_values_the_observer_computed(built: Built) -> None:
    """Event mode, 1,000 samples of the section 4 scenario: Python-encoded frames are all
    accepted; every frame the application sends passes the Python E2E check; the estimates
    equal the observer's own (observer-only replay on the same float32 inputs) within half
    a resolution step; every estimate set answers its sample (its alive counter is the
    sensor's) with an UPDATE."""
    records = _records(built.config, 1.0)
    plant = Plant(built.codec)
    receiver = E2EReceiver(built.codec)
    app = built.app
    app.init("event", 0.0)
    decoded_steps, statuses = [], []
    for k, record in enumerate(records):
        frames = [receiver.receive(m) for m in _step_one(built, plant, record, k * PERIOD_US)]
        assert _answers(frames) == [(k % 16, 0)]
        decoded_steps.append(_estimates(frames, built.codec))
        statuses += [f for f in frames if f.name == "Status"]
    counters = app.counters()
    assert counters["steps"] == len(records) and counters["state"] == "RUNNING"
    assert counters["ACCEPTED"] == len(records) * (2 if built.separate_force else 1)
    quantized = np.array([plant.quantized(*r) for r in records], dtype=np.float32)
    path = replay.write_input(built.work / "lockstep.bin", 0.0, quantized)
    reference = replay.parse_output(programs.run_host(built.observer_replay, [path]),
                                    built.config.state_dim)
    assert np.array_equal(app.xhat(), reference.states[-1])      # same observer, bit for bit
    for decoded, row in zip(decoded_steps, reference.estimates, strict=True):
        _assert_close(built, decoded, _expected(built, row))
    # status every 10 ms (GenMsgCycleTime), RUNNING from the first step on
    assert len(statuses) == len(records) // 10
    assert {s.signals["State"] for s in statuses[1:]} == {1}
    pages = len(STATUS_PAGES)
    assert [s.signals["Page"] for s in statuses[:pages + 1]] == [*range(pages), 0]


def test_status_reports_config_hash_and_counters(built: Built) -> None:
    """Each page carries the values of the moment it was sent (one unknown frame per ms)."""
    app, plant = built.app, Plant(built.codec)
    app.init("event", 0.0)
    receiver = E2EReceiver(built.codec)
    pages: dict[int, list[tuple[int, dict]]] = {}
    unknown = can.Message(arbitration_id=0x123, is_extended_id=False, data=bytes(8))
    for k in range(10 * len(STATUS_PAGES)):
        sent = _step_one(built, plant, (1.0, 0.01, 0.0), k * PERIOD_US)   # status goes here
        for frame in map(receiver.receive, sent):
            if frame.name == "Status":
                pages.setdefault(frame.signals["Page"], []).append((k, frame.signals))
        assert app.rx(unknown, k * PERIOD_US) == "UNKNOWN_ID"
    assert sorted(pages) == list(range(len(STATUS_PAGES)))
    report_hash = json.loads((built.out / "report.json").read_text())["config_hash"]
    assert report_hash == built.config.config_hash
    assert all(s["ConfigHash"] == int(report_hash[:8], 16) for _, s in pages[0])
    assert [(k, s["RejectedUnknownId"]) for k, s in pages[3]] == [(30, 30)]
    assert all(s["RejectedDlc"] == s["RejectedCrc"] == 0 for _, s in pages[1])
    assert all(s["Timeouts"] == s["TxFailed"] == 0 for _, s in pages[4])
    assert all(s["RejectedLate"] == s["LateSamples"] == 0 for _, s in pages[5])
    assert all(s["PredictedSamples"] == s["Restarts"] == 0 for _, s in pages[6])
    assert all(s["State"] == 1 and s["StatusMode"] == 1 and s["Cause"] == 0    # k = 0: maybe INIT
               for page in pages.values() for k, s in page if k > 0)


# ----------------------------------------------------------------------------- rejections


def _prime(built: Built) -> Plant:
    """Application in event mode after 5 accepted samples."""
    plant = Plant(built.codec)
    built.app.init("event", 0.0)
    for k in range(5):
        _step_one(built, plant, (2.0, 0.001 * k, 1e-4), k * PERIOD_US)
    return plant


def _resign(built: Built, msg: can.Message, data: bytes) -> can.Message:
    """``msg`` with payload ``data`` and a correct CRC (so only the intended check fails)."""
    name = built.codec.db.get_message_by_frame_id(msg.arbitration_id).name
    data = bytearray(data)
    data[0] = frame_crc(built.codec.data_ids(name), bytes(data))
    return can.Message(arbitration_id=msg.arbitration_id, is_extended_id=msg.is_extended_id,
                       is_fd=msg.is_fd, data=bytes(data))


def _assert_rejected(built: Built, msg: can.Message, verdict: str, now_us: int) -> None:
    app = built.app
    before, counters = app.xhat(), app.counters()
    assert app.rx(msg, now_us) == verdict
    after = app.counters()
    assert np.array_equal(app.xhat(), before)                # observer state unchanged
    assert after[verdict] == counters[verdict] + 1
    assert after["steps"] == counters["steps"]
    assert not [m for m in app.sent() if m.arbitration_id != built.codec.message(
        "Status").frame_id]                                   # no estimate frame
    if verdict != "UNKNOWN_ID":
        assert after["state"] == "DEGRADED" and after["cause"] == 2   # INVALID_INPUT


def _next_sensor(built: Built, plant: Plant) -> can.Message:
    return plant.frames(2.0, 0.005, 1e-4)[-1]


def test_bad_dlc_is_rejected(built: Built) -> None:
    plant = _prime(built)
    msg = _next_sensor(built, plant)
    short = _resign(built, msg, bytes(msg.data)[:-1])
    _assert_rejected(built, short, "BAD_DLC", 5000)
    wrong_format = can.Message(arbitration_id=msg.arbitration_id, is_extended_id=False,
                               is_fd=not msg.is_fd, data=bytes(msg.data))
    _assert_rejected(built, wrong_format, "BAD_DLC", 5000)


def test_an_overlong_payload_is_a_bad_length_not_its_length_modulo_256(built: Built) -> None:
    plant = _prime(built)
    msg = _next_sensor(built, plant)
    for size in (264, 256 + len(msg.data)):
        overlong = can.Message(arbitration_id=msg.arbitration_id, is_extended_id=False,
                               is_fd=msg.is_fd, data=bytes(msg.data) * 40)
        overlong.data = overlong.data[:size]
        overlong.dlc = size
        _assert_rejected(built, overlong, "BAD_DLC", 5000)


def test_bad_crc_is_rejected(built: Built) -> None:
    plant = _prime(built)
    msg = _next_sensor(built, plant)
    data = bytearray(msg.data)
    data[3] ^= 0x10
    _assert_rejected(built, can.Message(arbitration_id=msg.arbitration_id, is_fd=msg.is_fd,
                                        is_extended_id=msg.is_extended_id, data=bytes(data)),
                     "BAD_CRC", 5000)


def _dbc_data_ids(built: Built, name: str) -> list[int]:
    """The frame's profile 2 DataIDList as the DBC text states it (not through the codec)."""
    message = built.codec.message(name)
    return [int(item, 16) for item in message.dbc.attributes["E2EDataIDList"].value.split(",")]


def test_the_c_crc_routine_has_the_catalogue_check_value(built: Built) -> None:
    # CRC-8H2F over data[1..8] = "12345678" and DataIDList[counter]: data[1] = '1' picks
    # counter 1, whose entry is '9', so the routine sees "123456789": check value 0xDF
    data_ids = [0] * 16
    data_ids[1] = ord("9")
    assert built.app.e2e_crc(b"\x00" + b"12345678", data_ids) == 0xDF
    rng = np.random.default_rng(5)
    for length in (2, 5, 8, 64):
        payload = bytes(rng.integers(0, 256, length, dtype=np.uint8))
        ids = [int(v) for v in rng.integers(0, 256, 16)]
        assert built.app.e2e_crc(payload, ids) == compute_profile2_crc(payload,
                                                                       ids[payload[1] & 15])


def test_frames_the_c_application_sends_pass_cantools_profile2_check(built: Built) -> None:
    plant = _prime(built)
    sent = []
    for k in range(5, 25):              # counters run past a wrap of the 16 data IDs
        sent += _step_one(built, plant, (2.0, 0.001 * k, 1e-4), k * PERIOD_US)
        built.app.process(k * PERIOD_US + 500)
        sent += built.app.sent()
    names = {built.codec.db.get_message_by_frame_id(m.arbitration_id).name for m in sent}
    assert names == {m.name for m in built.codec.db.messages if "Observer" in m.senders}
    counters = set()
    for msg in sent:
        name = built.codec.db.get_message_by_frame_id(msg.arbitration_id).name
        data, data_ids = bytes(msg.data), _dbc_data_ids(built, name)
        counters.add(data[1] & 0x0F)
        assert check_profile2_crc(data, data_ids[data[1] & 0x0F]) is True, name
        flipped = bytes([data[0] ^ 0x04, *data[1:]])
        assert check_profile2_crc(flipped, data_ids[data[1] & 0x0F]) is False
    assert counters == set(range(16))


def test_repeated_counter_is_rejected(built: Built) -> None:
    plant = _prime(built)
    last = Plant(built.codec)        # a fresh sender repeats counters 0.. of the primed stream
    for _ in range(4):
        last.frames(0, 0, 0)
    repeat = last.frames(2.0, 0.004, 1e-4)[-1]               # counter 4 = the last accepted
    _assert_rejected(built, repeat, "REPEATED_COUNTER", 5000)
    assert built.app.rx(_next_sensor(built, plant), 5000) == "ACCEPTED"


def test_jumped_counter_is_rejected_and_the_next_sample_restarts(built: Built) -> None:
    plant = _prime(built)
    name = "Sensor"
    delta = built.config.can.max_counter_delta
    assert delta == 4                             # the default: 3 missing samples are bridged
    for _ in range(delta):    # counters 5..8 lost: a step of 5 > E2EMaxDeltaCounter = 4
        plant.sender.next(name)
    jump = _next_sensor(built, plant)
    _assert_rejected(built, jump, "JUMPED_COUNTER", 5000)
    # the jumped counter is the new reference: the next frame continues the stream, and the
    # observer restarts at its slider position (the gap is past what predictions bridge)
    frames = [built.codec.decode(m) for m in _step_one(built, plant, (2.0, 0.005, 1e-4), 6000)]
    assert _answers(frames) == [(10, 2)]                  # sample counter 10, RESTART
    counters = built.app.counters()
    assert counters["restarts"] == 1 and counters["state"] == "RUNNING"
    assert abs(float(built.app.xhat()[0]) - 0.005) < 1e-3


def test_out_of_range_signal_is_rejected(built: Built) -> None:
    plant = _prime(built)
    message = built.codec.message("Sensor")
    values = {"SliderPosition": 1.02, "TipDeflection": 0.0}       # beyond [-1, 1] m
    if not built.separate_force:
        values["Force"] = 0.0
    msg = built.codec.encode("Sensor", values, plant.sender.next("Sensor"), strict=False)
    assert message.get_signal_by_name("SliderPosition").maximum == 1.0
    _assert_rejected(built, msg, "OUT_OF_RANGE", 5000)


def test_unknown_identifier_is_rejected(built: Built) -> None:
    _prime(built)
    _assert_rejected(built, can.Message(arbitration_id=0x7FF, is_extended_id=False,
                                        data=bytes(8)), "UNKNOWN_ID", 5000)
    status = built.codec.message("Status")            # its own output is not an input
    own = can.Message(arbitration_id=status.frame_id, is_extended_id=status.is_extended_frame,
                      is_fd=status.is_fd, data=bytes(status.length))
    _assert_rejected(built, own, "UNKNOWN_ID", 5000)
    assert built.app.counters()["state"] == "RUNNING"   # others' frames do not degrade


def test_missing_samples_are_predicted_then_lost_then_a_timeout_restarts(built: Built) -> None:
    """Periodic mode, one sample at 0 and then silence: the tick at 1 ms updates with it;
    the next sample is overdue 2 ms after it arrived, so the ticks at 2, 3 and 4 ms predict
    samples 1, 2, 3 (can.max_counter_delta - 1 = 3 in a row) and the next overdue tick
    (5 ms) steps no more (DEGRADED, LOST_SAMPLES); past timeout_ms = 10 ms it is a timeout;
    the next sample, with whatever counter, restarts the observer at its position."""
    app, plant = built.app, Plant(built.codec)
    app.init("periodic", 0.01)
    for msg in plant.frames(2.0, 0.01, 1e-4):
        assert app.rx(msg, 0) == "ACCEPTED"     # process at 0 starts the grid: ticks at 1 ms..
    answers = []
    for k in range(1, 6):
        app.process(k * PERIOD_US)
        answers += _answers([built.codec.decode(m) for m in app.sent()])
    assert answers == [(0, 0), (1, 1), (2, 1), (3, 1)]          # UPDATE, PREDICT x 3
    counters = app.counters()
    assert counters["steps"] == 4 and counters["predicted"] == 3
    assert counters["state"] == "DEGRADED" and counters["cause"] == 5       # LOST_SAMPLES
    held = app.xhat()
    for k in range(6, 30):                       # no more steps; older than 10 ms: timeout
        app.process(k * PERIOD_US)
    counters = app.counters()
    assert counters["steps"] == 4 and counters["timeouts"] == 1
    assert counters["state"] == "DEGRADED" and counters["cause"] == 1       # TIMEOUT
    assert np.array_equal(app.xhat(), held)
    sent = [built.codec.decode(m) for m in app.sent()]
    assert sent and {f.name for f in sent} == {"Status"}
    # the stream resumes with whatever counter it has (resynchronized after the timeout)
    for _ in range(7):
        plant.frames(0, 0, 0)
    for msg in plant.frames(2.0, 0.02, 1e-4):    # the RX interrupt alone; the timer steps
        assert app.receive(msg, 30 * PERIOD_US + 200) == "ACCEPTED"
    app.process(31 * PERIOD_US)
    frames = [built.codec.decode(m) for m in app.sent()]
    assert _answers(frames) == [(8, 2)]                   # sample counter 8, RESTART at 0.02 m
    counters = app.counters()
    assert counters["steps"] == 5 and counters["restarts"] == 1
    assert counters["state"] == "RUNNING"
    assert abs(float(app.xhat()[0]) - 0.02) < 1e-3


def test_event_mode_timeout_is_detected_in_process(built: Built) -> None:
    _prime(built)
    app = built.app
    app.process(4000 + 10_000)               # exactly timeout_ms: still valid
    assert app.counters()["timeouts"] == 0
    app.process(4000 + 10_001)
    assert app.counters()["timeouts"] == 1 and app.counters()["state"] == "DEGRADED"


def test_periodic_mode_steps_with_the_latest_valid_sample(built: Built) -> None:
    app, plant = built.app, Plant(built.codec)
    records = _records(built.config, 0.2)
    app.init("periodic", 0.0)
    app.process(0)                           # the port's timer starts: grid deadlines 1, 2, .. ms
    for k, record in enumerate(records):
        for msg in plant.frames(*record):
            assert app.rx(msg, k * PERIOD_US + 300) == "ACCEPTED"
        assert app.counters()["steps"] == k      # rx, and process before the deadline: no step
        app.process((k + 1) * PERIOD_US)
    quantized = np.array([plant.quantized(*r) for r in records], dtype=np.float32)
    path = replay.write_input(built.work / "periodic.bin", 0.0, quantized)
    reference = replay.parse_output(programs.run_host(built.observer_replay, [path]),
                                    built.config.state_dim)
    assert np.array_equal(app.xhat(), reference.states[-1])


# ----------------------------------------------------------------------------- faults, commands


def test_innovation_beyond_the_bound_for_n_samples_is_a_fault(built: Built) -> None:
    app, plant = built.app, Plant(built.codec)
    app.init("event", 0.0)
    limit = built.config.can.fault.samples
    for k in range(limit + 5):   # Z = +-0.9 m alternating: the innovation stays near 0.9 m
        _step_one(built, plant, (0.0, 0.9 * (-1) ** k, 0.0), k * PERIOD_US)
        if k == limit - 2:
            assert app.counters()["state"] == "RUNNING"
    counters = app.counters()
    assert counters["state"] == "FAULT" and counters["cause"] == 3            # INNOVATION
    assert counters["steps"] < limit
    frozen = app.xhat()
    frames = [built.codec.decode(m) for m in _step_one(built, plant, (0.0, 0.9, 0.0), 200_000)]
    assert np.array_equal(app.xhat(), frozen)
    assert all(not f.name.startswith("Estimate") for f in frames)
    # a reset command clears the fault: INIT, then RUNNING from the next sample
    assert app.rx(plant.command(reset=1, position=0.9), 201_000) == "ACCEPTED"
    assert app.counters()["state"] == "INIT"
    assert abs(float(app.xhat()[0]) - 0.9) <= 1e-6
    _step_one(built, plant, (0.0, 0.9, 0.0), 202_000)
    assert app.counters()["state"] == "RUNNING"


def test_non_finite_state_is_a_fault_and_never_reaches_the_bus(built: Built) -> None:
    app, plant = built.app, _prime(built)
    app.set_xhat(1, math.nan)
    frames = [built.codec.decode(m) for m in _step_one(built, plant, (0.0, 0.0, 0.0), 10_000)]
    assert app.counters()["state"] == "FAULT" and app.counters()["cause"] == 4   # NON_FINITE
    assert all(f.name == "Status" for f in frames)
    app.process(20_000)
    status = [built.codec.decode(m) for m in app.sent()]
    assert [(f.name, f.signals["State"], f.signals["Cause"]) for f in status] == [
        ("Status", 3, 4)]
    app.set_xhat(1, math.inf)
    for k in range(11, 40):
        frames = [built.codec.decode(m) for m in _step_one(built, plant, (0, 0, 0), k * 1000)]
        assert all(f.name == "Status" for f in frames)


def test_command_switches_the_scheduling_mode(built: Built) -> None:
    app, plant = built.app, _prime(built)
    assert app.rx(plant.command(mode=2), 5000) == "ACCEPTED"      # PERIODIC
    assert app.counters()["mode"] == 2
    steps = app.counters()["steps"]
    _step_one(built, plant, (2.0, 0.005, 1e-4), 5100)
    assert app.counters()["steps"] == steps           # the grid started at 5000: no step yet
    app.process(6000)
    assert app.counters()["steps"] == steps + 1
    out_of_range = built.codec.encode("Command", {"Reset": 0, "Mode": 3, "ResetPosition": 0},
                                      plant.sender.next("Command"), strict=False)
    assert app.rx(out_of_range, 6100) == "OUT_OF_RANGE"
    assert app.counters()["mode"] == 2 and app.counters()["state"] == "RUNNING"


def test_dropped_frames_count_as_tx_failed_and_keep_the_alive_counter(built: Built) -> None:
    app, plant = built.app, Plant(built.codec)
    app.init("event", 0.0)
    _step_one(built, plant, (1.0, 0.0, 0.0), 0)
    app.fail_tx(True)
    _step_one(built, plant, (1.0, 0.0, 0.0), 1000)
    failed = app.counters()["tx_failed"]
    assert failed == len([m for m in built.codec.db.messages if m.name.startswith("Estimate")])
    app.fail_tx(False)
    receiver = E2EReceiver(built.codec, max_delta=1)      # consecutive counters: nothing skipped
    for k in range(2, 30):
        for msg in _step_one(built, plant, (1.0, 0.0, 0.0), k * 1000):
            receiver.receive(msg)


def test_the_fault_suites_model_follows_the_app_through_a_sensor_outage(built: Built) -> None:
    """``helpers.faults.RxModel`` (what the fault suites expect of the firmware) takes the
    same steps as the C application, frame by frame, across a sensor outage longer than the
    timeout while the force stream goes on, and the first sample after it arrives before
    its force frame: the force is still fresh, so the sample restarts the observer at once
    (the model cleared both streams' freshness there and waited for a force)."""
    plant = Plant(built.codec)
    model = RxModel(built.codec)
    app = built.app
    app.init("event", 0.0)
    timeout_samples = built.config.can.timeout_ms * 1000 // PERIOD_US

    def deliver(msg: can.Message, k: int) -> None:
        steps_before = app.counters()["steps"]
        verdict, steps = model.classify(msg)
        assert app.rx(msg, k * PERIOD_US) == verdict
        assert app.counters()["steps"] - steps_before == len(steps), (k, verdict, steps)

    # past the timeout, and a counter gap (mod 16) past the bound but not in the late window
    outage = range(5, 5 + max(timeout_samples + 1, 22))
    for k in range(outage.stop + 3):
        frames = plant.frames(2.0, 0.001 * k, 1e-4)
        if k in outage:
            frames = frames[:-1]                 # the sensor is silent, a force frame goes on
        elif k == outage.stop:
            model.resync()                       # as faults.Outage.end does
            frames = frames[::-1]                # this sample's sensor before its force
        for msg in frames:
            deliver(msg, k)
        app.process(k * PERIOD_US)
        app.sent()
    counters = app.counters()
    assert counters["timeouts"] == 1 and counters["restarts"] == model.restarts == 1
